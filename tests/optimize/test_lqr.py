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


def riccati_residual(p, c):
    a, b, q, r, s = c["A"], c["B"], c["Q"], c["R"], c["N"]
    x = a.T @ p @ b + s
    return np.max(np.abs(a.T @ p @ a - x @ np.linalg.solve(r + b.T @ p @ b, x.T) + q - p)) / np.max(np.abs(p))


@pytest.mark.parametrize("weights", [L.MpcWeights(), L.MpcWeights(strut=10.0, force=1e-3, force_rate=1e-2)],
                         ids=["comfort", "strut_rate"])
def test_the_doubling_riccati_solution_equals_scipys(aircraft, weights):
    """P and K against scipy.linalg.solve_discrete_are (with the cross term) at Δt_c = 10 ms of
    1-ms samples. The two differ by the equation's conditioning, not by either solver: the
    doubling's relative residual is at most SciPy's (measured 2.7e-10 vs 7.2e-10 on `comfort`),
    and P agrees to 1e-6 relative (measured 1.2e-7), K to 1e-6 (3.0e-8)."""
    model = L.lifted_step(aircraft.vector(), 1e-3, 10, force_limit(aircraft))
    sol = L.lqr(model, weights)
    c = sol.cost
    p_ref = sla.solve_discrete_are(c["A"], c["B"], c["Q"], c["R"], s=c["N"])
    k_ref = np.linalg.solve(c["R"] + c["B"].T @ p_ref @ c["B"], c["B"].T @ p_ref @ c["A"] + c["N"].T)
    assert riccati_residual(sol.P, c) <= max(riccati_residual(p_ref, c), 1e-12)
    assert np.max(np.abs(sol.P - p_ref)) <= 1e-6 * np.max(np.abs(p_ref))
    assert np.max(np.abs(sol.K_scaled - k_ref)) <= 1e-6 * np.max(np.abs(k_ref))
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
    assert total == pytest.approx(expected, rel=1e-8)


def test_one_sample_per_interval_equals_the_independent_discretisation(aircraft):
    """m = 1: the LQR's cost-to-go z̃ᵀPz̃ equals test_bound's lqr_oracle (the plant from M, C, K,
    B_a and SciPy's expm; its own filters and weights) for random states, to 1e-6 relative, at
    test_bound's setting (Δt = 2 ms, w_F = 1e-3; measured ≤ 1.2e-7 per state direction). With the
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
