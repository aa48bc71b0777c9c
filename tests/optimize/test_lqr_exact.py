"""The LQR baseline as posed in issue 20 (optimize.lqr.exact_lqr, optimize.laws.LqrLaw): its gain
does not depend on the output step, it does not fight the runway's height (deviation coordinates),
its Riccati cost-to-go is the exact continuous cost of its closed loop (scored by
optimize.exact_cost, assembled independently), its forces are −K z̃ with SciPy's Riccati solution,
and it counts its clipped steps per gear."""
from __future__ import annotations

import numpy as np
import pytest

from activegear.models.controllers.sampled import RunwayPreview
from activegear.models.parameters import load_parameters
from activegear.optimize import exact_cost as X
from activegear.optimize import laws as L
from activegear.optimize.lqr import MpcWeights, exact_lqr


@pytest.fixture(scope="module")
def aircraft():
    return load_parameters("fokker_paper")


def options(**changes):
    out = {p.name: p.default for p in L.LAW_LQR.parameters}
    out.update(changes)
    return out


def reach(aircraft):
    return 0.25 * aircraft.static_state()["strut_load"]


def weights(aircraft):
    return MpcWeights(strut=L.bryson_strut_weight(aircraft), force=L.BRYSON_FORCE_WEIGHT)


def test_the_gain_does_not_depend_on_the_output_step(aircraft):
    """Issue 20's criterion: the gain at output (sample) steps of 1 and 2 ms, one 10-ms control
    interval, differs by < 1 % relative (the cost is the continuous one's exact integral: the
    sample step does not enter, so the two are the same to round-off)."""
    k1 = L.LAW_LQR.build(aircraft, options(sample_dt=0.001)).sampled.anchor.K_scaled
    k2 = L.LAW_LQR.build(aircraft, options(sample_dt=0.002)).sampled.anchor.K_scaled
    assert np.linalg.norm(k1 - k2) <= 1e-12 * np.linalg.norm(k1)


def _preview(r):
    return RunwayPreview("none", 0.0, np.asarray(r, float))


def test_at_the_runway_following_equilibrium_the_law_demands_no_force(aircraft):
    """On a runway held at different heights under the three wheels, the aircraft at rest on it (the
    plant at X r: struts at static) is at the law's equilibrium: no force, to 1e-12 of F_max. (An
    LQR on absolute heights pushes here: it would regulate the bounce back to 0.)"""
    law = L.LAW_LQR.build(aircraft, options()).sampled
    r = np.array([0.04, -0.02, 0.01])
    x = law.anchor.model.X @ r
    law.start(0.0, x, None)
    for k in range(3):
        force = law(0.01 * k, x, _preview(r))
        assert np.max(np.abs(force)) <= 1e-12 * np.min(law.force_limit)
    # and a bounce displacement from that position is pushed back
    x2 = x.copy()
    x2[0] += 0.01
    law.start(0.0, x2, None)
    assert np.max(np.abs(law(0.0, x2, _preview(r)))) > 1e-3 * np.min(law.force_limit)


def test_the_riccati_cost_to_go_is_the_exact_cost_of_the_closed_loop(aircraft):
    """δᵀPδ equals the continuous cost of the closed loop from δ, its forces held over each 10-ms
    interval, scored by optimize.exact_cost.score (its own generator with the runway chain and the
    tail) over 20 s: to 1e-9 relative (the tail left is below 1e-12 of it; measured 1.5e-13)."""
    w = weights(aircraft)
    sol = exact_lqr(aircraft.vector(), 0.01, w, reach(aircraft))
    model = X.continuous_model(aircraft.vector(), w, reach(aircraft))
    rng = np.random.default_rng(5)
    delta = np.zeros(sol.n_delta)
    delta[:12] = rng.standard_normal(12) * np.r_[1e-2, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 0.1, 0.01, 0.01, 0.1, 0.1, 0.1]
    expected = float(delta @ sol.P @ delta)
    n = 2000
    forces, z = np.empty((n, 3)), delta.copy()
    for k in range(n):
        v = -sol.K_scaled @ z
        forces[k] = v * model.force_limit
        z = sol.A @ z + sol.B_v @ v
    cost = X.interval_cost(model, 0.01)
    scored = X.score(cost, X.tail_matrix(model), model, delta, np.zeros((12, n)), forces)
    assert scored["tail"] < 1e-12 * scored["integral"]
    assert scored["integral"] == pytest.approx(expected, rel=1e-9)


def test_the_laws_forces_are_the_scipy_riccati_feedback(aircraft):
    """From a displaced state on a flat runway, the law's forces along its own exact model are −K z̃
    with K from SciPy's solve_discrete_are (an independent oracle), to 1e-6 of their peak (the two
    gains differ by the equation's conditioning; measured far below), none clipped."""
    scipy_linalg = pytest.importorskip("scipy.linalg")
    law = L.LAW_LQR.build(aircraft, options()).sampled
    a = law.anchor
    c = a.cost
    p = scipy_linalg.solve_discrete_are(c["A"], c["B"], c["Q"], c["R"], s=c["N"])
    k = np.linalg.solve(c["R"] + c["B"].T @ p @ c["B"], c["B"].T @ p @ c["A"] + c["N"].T)
    law.start(0.0, None, None)
    z = np.zeros(a.n_delta)
    z[6] = 0.05  # bounce rate 50 mm/s
    got, want = [], []
    for step in range(30):
        force = law(step * law.control_dt, z[:12], _preview(np.zeros(3)))
        got.append(force)
        want.append(-(k @ z) * law.force_limit)
        z = a.A @ z + a.B_v @ (force / law.force_limit)
    got, want = np.array(got), np.array(want)
    assert np.max(np.abs(want)) < np.min(law.force_limit)
    assert np.max(np.abs(got - want)) <= 1e-6 * np.max(np.abs(want))
    assert law.record()["clip_share"] == {"nose": 0.0, "left": 0.0, "right": 0.0}


def test_clipped_steps_are_counted_per_gear(aircraft):
    """From a state far out (bounce rate 5 m/s, roll rate 2 rad/s) every gear's demand is beyond its
    reach: clip share 1 per gear, and the force applied is ±F_max."""
    law = L.LAW_LQR.build(aircraft, options()).sampled
    law.start(0.0, None, None)
    x = np.zeros(12)
    x[6], x[8] = 5.0, 2.0
    for step in range(4):
        force = law(step * law.control_dt, x, _preview(np.zeros(3)))
        np.testing.assert_array_equal(np.abs(force), law.force_limit)
    record = law.record()
    assert record["clip_share"] == {"nose": 1.0, "left": 1.0, "right": 1.0} and record["steps"] == 4


def test_brysons_defaults(aircraft):
    """The defaults are Bryson's rule at 0.315 m/s² (ISO 2631-1 Annex C): w_F = 0.315², and w_s such
    that the least static compression costs the same; the description carries them."""
    loop = L.LAW_LQR.build(aircraft, options())
    w = loop.description["weights"]
    assert w["force"] == pytest.approx(0.315 ** 2, rel=1e-15)
    travel = np.min(aircraft.strut_travel()["extension"])
    assert w["strut"] * travel ** 2 == pytest.approx(0.315 ** 2, rel=1e-12)
    assert loop.description["coordinates"] == "deviation" and loop.description["cost"] == "exact"


def test_with_a_force_rate_weight_the_cost_to_go_adds_the_rate_term(aircraft):
    """w_Ḟ > 0 extends the state by v⁻: z̃ᵀPz̃ equals the exact continuous cost of the closed loop
    plus Δt_c·w_Ḟ Σ_k |v_k − v_{k−1}|², to 1e-9 relative; the loop is stable."""
    base = weights(aircraft)
    w = MpcWeights(strut=base.strut, force=base.force, force_rate=0.5)
    sol = exact_lqr(aircraft.vector(), 0.01, w, reach(aircraft))
    assert sol.A.shape[0] == sol.n_delta + 3 and sol.spectral_radius < 1
    model = X.continuous_model(aircraft.vector(), w, reach(aircraft))
    z = np.zeros(sol.A.shape[0])
    z[6], z[9] = 0.05, 0.1  # bounce rate (m/s), nose wheel rate (m/s)
    z[-3:] = [0.2, -0.1, 0.05]  # the previous force / F_max
    expected = float(z @ sol.P @ z)
    start, n = z[:sol.n_delta].copy(), 2000
    forces, rate = np.empty((n, 3)), 0.0
    for k in range(n):
        v = -sol.K_scaled @ z
        rate += 0.01 * w.force_rate * float(np.sum((v - z[-3:]) ** 2))
        forces[k] = v * model.force_limit
        z = sol.A @ z + sol.B_v @ v
    scored = X.score(X.interval_cost(model, 0.01), X.tail_matrix(model), model, start, np.zeros((12, n)), forces)
    assert scored["integral"] + rate == pytest.approx(expected, rel=1e-9)
