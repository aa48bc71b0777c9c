"""optimize.exact_cost: the Van Loan interval cost against a scalar closed form and against SciPy's
expm with a Simpson quadrature of the continuous cost (its own Richardson error estimate as the
tolerance), the analogue filters against ISO 2631's formula, and the tail against SciPy's Lyapunov
solver and against the long free response scored interval by interval."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from activegear.models import comfort as C
from activegear.models.parameters import load_parameters
from activegear.optimize import bound as B
from activegear.optimize import exact_cost as X

EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def aircraft():
    return load_parameters("fokker_paper")


@pytest.fixture(scope="module")
def model(aircraft):
    return X.continuous_model(aircraft.vector(), B.Weights(strut=10.0, force=1e-2),
                              0.25 * aircraft.static_state()["strut_load"])


def test_van_loan_equals_the_scalar_closed_form():
    """ẋ = a x + b u, u held, cost ∫₀ʰ (q x² + 2 n x u + r u²) dt: the closed form of the integral
    (x = e^{at}x₀ + b(e^{at} − 1)/a·u) against Van Loan's Q_d, to 1e-12 relative (both exact; the
    expm of a 4 × 4 block to round-off, ≈ 10 eps here)."""
    a, b, q, n, r, h = -3.0, 2.0, 1.5, 0.4, 0.7, 0.05
    x0, u = 0.3, -1.1
    e1, e2 = np.expm1(a * h) / a, np.expm1(2 * a * h) / (2 * a)
    int_beta = b / a * (e1 - h)
    int_e_beta = b / a * (e2 - e1)
    int_beta2 = (b / a) ** 2 * (e2 - 2 * e1 + h)
    exact = (q * (x0 ** 2 * e2 + 2 * x0 * u * int_e_beta + u ** 2 * int_beta2)
             + 2 * n * (x0 * u * e1 + u ** 2 * int_beta) + r * u ** 2 * h)
    g = np.array([[a * h, b * h], [0.0, 0.0]])
    phi, q_d = X.van_loan(g, h * np.array([[q, n], [n, r]]))
    w = np.array([x0, u])
    assert float(w @ q_d @ w) == pytest.approx(exact, rel=1e-12)
    assert phi[0, 0] == pytest.approx(np.exp(a * h), rel=1e-14)


@pytest.mark.parametrize("name", ["Wk", "We"])
def test_the_analogue_filters_are_the_iso_weightings(name):
    """The state-space cascade's response equals models.comfort.frequency_response (ISO 2631-1
    Annex A's formula) from 0.1 to 400 Hz, to 1e-12 relative (measured 5e-16), and has no
    feedthrough (the cost then never sees the runway rate's impulse)."""
    a, b, c, d = X.analogue_filter(name)
    f = np.geomspace(0.1, 400.0, 40)
    got = np.array([(c @ np.linalg.solve(2j * np.pi * fi * np.eye(a.shape[0]) - a, b) + d)[0, 0] for fi in f])
    want = C.frequency_response(name, f)
    assert np.max(np.abs(got - want) / np.abs(want)) < 1e-12
    assert d[0, 0] == 0.0


def _generator(model, dt):
    """The interval's generator and the p -> ξ(0) map, rebuilt here from the model's matrices."""
    n_z, m = model.n_z, 6
    n = n_z + 4 * m + 1
    g = np.zeros((n, n))
    g[:n_z, :n_z] = dt * model.A
    g[:n_z, n_z:n_z + 3] = dt * model.B_r
    g[:n_z, n_z + 3:n_z + 6] = dt * model.B_v
    g[:n_z, n_z + 6:n_z + 9] = model.B_rdot
    for i in range(3):
        g[n_z + i * m:n_z + (i + 1) * m, n_z + (i + 1) * m:n_z + (i + 2) * m] = np.eye(m)
    return g


def test_the_interval_cost_is_the_integral_of_the_continuous_cost(model):
    """One 5-ms interval from a perturbed state, with a runway cubic and a held force: pᵀQp equals
    the cost integrated by composite Simpson over the trajectory e^{Gs}ξ₀ (SciPy's expm at each
    node: independent of the project's), the tolerance 10 × Richardson's estimate |S₂ₙ − Sₙ|/15 plus
    1e-12 of the value (the expm's round-off)."""
    dt = 0.005
    cost = X.interval_cost(model, dt)
    rng = np.random.default_rng(7)
    z = np.zeros(model.n_z)
    z[:12] = rng.standard_normal(12) * np.r_[1e-2, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 0.1, 0.01, 0.01, 0.1, 0.1, 0.1]
    z[12:] = rng.standard_normal(model.n_z - 12) * 0.1
    coeffs = rng.standard_normal(12) * 1e-3
    v = np.array([0.4, -0.7, 0.2])
    p = X.interval_inputs(z, coeffs, v)
    value = float(p @ cost.Q @ p)
    g = _generator(model, dt)
    xi0 = np.zeros(g.shape[0])
    xi0[:model.n_z] = z
    for j in range(4):  # u_j(0) = j!·c_j for the runway, u0 = v for the force
        xi0[model.n_z + 6 * j:model.n_z + 6 * j + 3] = [1, 1, 2, 6][j] * coeffs[3 * j:3 * j + 3]
    xi0[model.n_z + 3:model.n_z + 6] = v
    xi0[-1] = 1.0

    def integrand(s):
        xi = sla.expm(g * s) @ xi0
        zz, r, rdot, vv = xi[:model.n_z], xi[model.n_z:model.n_z + 3], xi[model.n_z + 6:model.n_z + 9] / dt, xi[
            model.n_z + 3:model.n_z + 6]
        total = 0.0
        for l_z, l_r, l_rd, l_v, l0 in model.rows.values():
            y = l_z @ zz + l_r @ r + l_rd @ rdot + l_v @ vv + l0
            total += float(y @ y)
        return total

    def simpson(n):
        s = np.linspace(0.0, 1.0, n + 1)
        f = np.array([integrand(si) for si in s])
        return dt * (f[0] + f[-1] + 4 * f[1:-1:2].sum() + 2 * f[2:-1:2].sum()) / (3 * n)

    coarse, fine = simpson(32), simpson(64)
    estimate = abs(fine - coarse) / 15
    assert abs(fine - value) <= 10 * estimate + 1e-12 * abs(value)
    assert estimate < 1e-6 * abs(value)  # the oracle is itself resolved
    # and the map is the state at the interval's end
    np.testing.assert_allclose(cost.M @ p, (sla.expm(g) @ xi0)[:model.n_z], rtol=0, atol=1e-12 * np.max(np.abs(z)))


@pytest.mark.parametrize("dt", [0.01, 0.05])
def test_the_tail_is_the_lyapunov_cost_of_the_free_response(model, dt):
    """tail_matrix P solves AᵀP + PA + Q = 0 (against SciPy's solve_continuous_lyapunov, within 10 ×
    the residuals' first-order forward errors), and δᵀPδ equals the free response (no force, the
    runway held at r) scored interval by interval over 40 s (its remainder below 1e-12 of it) to
    1e-10 relative (measured 2e-12 at 10 ms, 2e-13 at 50 ms; without van_loan's halving the stiff
    tyre modes cost 1e-8 at 10 ms and every digit at 50 ms)."""
    p = X.tail_matrix(model)
    q = sum(model.rows[t][0].T @ model.rows[t][0] for t in X.TERMS)
    p_ref = sla.solve_continuous_lyapunov(model.A.T, -q)
    res = model.A.T @ p + p @ model.A + q
    res_ref = model.A.T @ p_ref + p_ref @ model.A + q
    errors = [sla.solve_continuous_lyapunov(model.A.T, -rr) for rr in (res, res_ref)]
    assert np.linalg.norm(p - p_ref, 2) <= 10 * sum(np.linalg.norm(e, 2) for e in errors) + 10 * EPS * np.linalg.norm(p, 2)
    n = int(round(40.0 / dt))
    cost = X.interval_cost(model, dt)
    r = np.array([0.01, -0.02, 0.005])
    coeffs = np.zeros((12, n))
    coeffs[:3] = r[:, None]
    rng = np.random.default_rng(2)
    delta = np.zeros(model.n_z)
    delta[:12] = rng.standard_normal(12) * 1e-2
    z0 = model.equilibrium(r) + delta
    scored = X.score(cost, p, model, z0, coeffs, np.zeros((n, 3)))
    assert scored["tail"] < 1e-12 * scored["integral"]
    assert scored["integral"] == pytest.approx(float(delta @ p @ delta), rel=1e-10)


def test_the_cost_rows_vanish_at_the_runway_following_equilibrium(model):
    """On any held runway r the plant at X r has struts at static, no acceleration, filters at rest:
    every cost row is 0 there (so the tail and the LQR's deviation coordinates are well posed)."""
    r = np.array([0.03, -0.01, 0.02])
    z = model.equilibrium(r)
    assert np.max(np.abs(model.A @ z + model.B_r @ r + model.f)) < 1e-12
    for l_z, l_r, _, _, l0 in model.rows.values():
        assert np.max(np.abs(l_z @ z + l_r @ r + l0)) < 1e-12
