"""The LQR anchor (optimize.lqr): the doubling Riccati solver against SciPy's solve_discrete_are
(the independent oracle; SciPy is a test extra), the closed loop's stability, the cost-to-go
against a simulated closed loop, and the lifted model at one output step per control interval
against the independent discretisation of tests/optimize/test_bound.py (lqr_oracle)."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from activegear.models.parameters import load_parameters
from activegear.optimize import bound as B
from activegear.optimize import lqr as L
from tests.optimize.test_bound import lqr_oracle


@pytest.fixture(scope="module")
def aircraft():
    return load_parameters("fokker_paper")


def force_limit(params):
    return 0.25 * params.static_state()["strut_load"]


EPS = np.finfo(float).eps
RESIDUAL_MARGIN = 100  # × n·eps: the doubling measured ≤ 4.1 n·eps on these two problems (see the test)
FORWARD_MARGIN = 10  # × the first-order forward error estimate (see the test's docstring)


def riccati_terms(p, c):
    """(residual, scale) of P in the DARE of cost c: the residual AᵀPA − X(R + BᵀPB)⁻¹Xᵀ + Q − P
    (X = AᵀPB + N, symmetrised) and the scale ‖A‖²‖P‖ + ‖X‖²‖(R + BᵀPB)⁻¹‖ + ‖Q‖ + ‖P‖ (2-norms) of
    its terms: a P correct to round-off leaves a residual of O(n·eps) of this scale (rounding P
    itself moves AᵀPA by up to eps‖A‖²‖P‖; each product sums n terms)."""
    a, b, q, r, s = c["A"], c["B"], c["Q"], c["R"], c["N"]
    x = a.T @ p @ b + s
    g = r + b.T @ p @ b
    res = a.T @ p @ a - x @ np.linalg.solve(g, x.T) + q - p
    n2 = lambda m: np.linalg.norm(m, 2)  # noqa: E731
    scale = n2(a) ** 2 * n2(p) + n2(x) ** 2 * n2(np.linalg.inv(g)) + n2(q) + n2(p)
    return 0.5 * (res + res.T), scale


@pytest.mark.parametrize("weights", [L.MpcWeights(), L.MpcWeights(strut=10.0, force=1e-3, force_rate=1e-2)],
                         ids=["comfort", "strut_rate"])
def test_the_doubling_riccati_solution_equals_scipys(aircraft, weights):
    """P and K against scipy.linalg.solve_discrete_are (with the cross term) at Δt_c = 10 ms of
    1-ms samples, with tolerances from the equation's conditioning, never ours-vs-SciPy's round-off.

    (1) Our own residual: ‖Res(P)‖₂ ≤ 100·n·eps × the scale of its terms (riccati_terms). n·eps of
    the scale is what a P correct to round-off leaves; the doubling's error grows with the condition
    of its I + G_k H_k (here up to 5e9 on `comfort`: w_F = 1e-6 is nearly cheap control), measured
    4.1 n·eps (`comfort`), 0.07 n·eps (`strut_rate`): the margin 100 is 24× the worst.
    (2) Agreement: the residual is exactly a backward error in Q (P solves the DARE with Q − Res), and
    the derivative of the stabilising solution with respect to Q is L⁻¹, L(X) = X − A_cᵀXA_c with
    A_c = A − BK the closed loop: so E = L⁻¹(Res(P)) (one Stein solve) is each solution's first-order
    forward error, and ‖P − P_SciPy‖₂ ≤ ‖E‖ + ‖E_SciPy‖ to first order. The tolerance is 10× that
    sum: the margin covers the residuals' own evaluation round-off carried into E (the problem is
    ill-conditioned: E is ≈ 1e-8 of ‖P‖ here, measured sum/difference 1.15–1.3) and the second-order
    term. Worst-case bounds (‖L⁻¹‖·‖Res‖, or a condition number × eps) hold too but exceed ‖P‖ on
    `comfort`: the residual's error is not in L⁻¹'s worst direction.
    (3) K = (R + BᵀPB)⁻¹(BᵀPA + Nᵀ) moves by (R + BᵀPB)⁻¹Bᵀ ΔP A_c to first order: its tolerance is
    10 × the sum of that map applied to each E (the norm bound ‖(R + BᵀPB)⁻¹Bᵀ‖‖A_c‖ is 1e11 here)."""
    model = L.lifted_step(aircraft.vector(), 1e-3, 10, force_limit(aircraft))
    sol = L.lqr(model, weights)
    c = sol.cost
    a, b, q, r, s = c["A"], c["B"], c["Q"], c["R"], c["N"]
    n = a.shape[0]
    p_ref = sla.solve_discrete_are(a, b, q, r, s=s)
    k_ref = np.linalg.solve(r + b.T @ p_ref @ b, b.T @ p_ref @ a + s.T)
    res, scale = riccati_terms(sol.P, c)
    res_ref, _ = riccati_terms(p_ref, c)
    assert np.linalg.norm(res, 2) <= RESIDUAL_MARGIN * n * EPS * scale
    closed = a - b @ sol.K_scaled
    errors = [sla.solve_discrete_lyapunov(closed.T, rr) for rr in (res, res_ref)]  # E = L⁻¹(Res), each
    gain = np.linalg.solve(r + b.T @ sol.P @ b, b.T)
    tol_p = FORWARD_MARGIN * sum(np.linalg.norm(e, 2) for e in errors)
    tol_k = FORWARD_MARGIN * sum(np.linalg.norm(gain @ e @ closed, 2) for e in errors)
    # tol_p, tol_k measured 3e-7 of ‖P‖, 1.6e-7 of ‖K‖ (`comfort`); the differences 0.09, 0.07 of them.
    assert np.linalg.norm(sol.P - p_ref, 2) <= tol_p
    assert np.linalg.norm(sol.K_scaled - k_ref, 2) <= tol_k
    # The same product lqr forms (F_max·K_scaled): bitwise identity is the claim.
    np.testing.assert_array_equal(sol.K, model.force_limit[:, None] * sol.K_scaled)


def test_the_closed_loop_is_stable_and_its_cost_is_the_riccati_cost_to_go(aircraft):
    """ρ(A − BK) < 1, and the stage costs summed along the simulated closed loop from a perturbed
    state equal z̃₀ᵀPz̃₀ to 1e-8 relative (the loop is run until the tail is below 1e-14 of it)."""
    model = L.lifted_step(aircraft.vector(), 1e-3, 10, force_limit(aircraft))
    sol = L.lqr(model, L.MpcWeights(strut=1.0))
    assert sol.spectral_radius < 1
    c = sol.cost
    z = np.zeros(model.n_z + 3)
    z[6], z[7], z[1] = 0.05, 0.02, 0.001  # bounce and pitch rate (m/s, rad/s), pitch (rad)
    expected = float(z @ sol.P @ z)
    total = 0.0
    for _ in range(20000):
        v = -sol.K_scaled @ z
        total += float(z @ c["Q"] @ z + 2 * z @ c["N"] @ v + v @ c["R"] @ v)
        z = c["A"] @ z + c["B"] @ v
    assert float(z @ sol.P @ z) < 1e-14 * expected
    # The sum's round-off is ~20000 eps ≈ 4e-12; the difference is P's own forward error along z:
    # z̃ᵀL⁻¹(Res(P))z̃ (test above) estimates it at 7e-10 of z̃ᵀPz̃, measured 8e-10: 1e-8 is 12× that.
    assert total == pytest.approx(expected, rel=1e-8)


def test_one_sample_per_interval_equals_the_independent_discretisation(aircraft):
    """m = 1: the LQR's cost-to-go z̃ᵀPz̃ equals test_bound's lqr_oracle (the plant from M, C, K,
    B_a and SciPy's expm; its own filters and weights) for random states, to 1e-6 relative, at
    test_bound's setting (Δt = 2 ms, w_F = 1e-3; measured ≤ 7e-9 per state direction with the
    oracle's SciPy solution refined by a Newton step). With the
    default w_F = 1e-6 (nearly cheap control) the Riccati equation is ill-conditioned and the two
    differ by up to 3e-5 at 1 ms: not used as a check."""
    dt = 2e-3
    limit = force_limit(aircraft)
    weights = L.MpcWeights(force=1e-3)
    model = L.lifted_step(aircraft.vector(), dt, 1, limit)
    sol = L.lqr(model, weights)
    oracle = lqr_oracle(aircraft, dt, B.Weights(force=weights.force), limit)
    rng = np.random.default_rng(3)
    for _ in range(3):
        z = np.zeros(model.n_z + 3)
        z[:model.n_z] = rng.standard_normal(model.n_z) * 1e-2
        assert float(z @ sol.P @ z) == pytest.approx(oracle(z[:model.n_z]), rel=1e-6)


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="weights.strut"):
        L.MpcWeights(strut=-1.0)
    with pytest.raises(ValueError, match="weights.force"):
        L.MpcWeights(force=0.0)
    with pytest.raises(ValueError, match="force limit"):
        L.lifted_step(load_parameters("fokker_paper").vector(), 1e-3, 2, 0.0)
    with pytest.raises(ValueError, match="whole number"):
        L.lifted_step(load_parameters("fokker_paper").vector(), 1e-3, 0, 1e4)
