"""The MPC's own objective terms (optimize.mpc_terms): an output term's interval cost is the exact
integral of the output's square (an ODE integration of the CasADi plant and Simpson's rule, not Van
Loan); the built-in cost written as terms is the built-in MPC (its cost matrices to round-off, its
forces within the condensed solve's round-off bound) in a loop on the exact discrete map with a
runway; bad terms are refused by name."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import simpson, solve_ivp

from activegear.models.comfort import SEATED_FACTORS
from activegear.models.controllers.sampled import RunwayPreview, forced_plant_system
from activegear.models.parameters import load_parameters
from activegear.optimize import mpc as M
from activegear.optimize import mpc_terms as T
from activegear.optimize.lqr import MpcWeights

CONTROL_DT, SAMPLE_DT = 0.01, 0.002
EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def aircraft():
    return load_parameters("fokker_paper")


def limits(aircraft, **kw):
    return M.MpcLimits.of(aircraft, 0.25 * aircraft.static_state()["strut_load"], **kw)


@pytest.mark.parametrize("output", ["pitch_acc", "tyre_force_nose", "bounce"])
def test_an_output_term_is_the_exact_integral_of_its_deviation_squared(aircraft, output):
    """ξᵀQ_dξ of a lone term (every built-in weight 0 but the force's, subtracted in closed form)
    against the term's integral over one control interval computed independently: the CasADi plant
    integrated by DOP853 (rtol 1e-12) from x0 with the runway r0 + ṙt and the force held, the output
    from the plant's own output Function, its equilibrium value y_eq(r) from the plant at rest on
    r (fsolve on the ODE), Simpson's rule on 2001 points (error ≈ (λ_max·Δ)⁴/180 with λ_max ≈ 3e3 1/s,
    Δ = 5 µs: 2e-10 relative). Agreement within 1e-7 of the integral."""
    vector = aircraft.vector()
    w_f = 1e-9
    weight = 0.7
    law_limits = limits(aircraft)
    model = T.exact_step_with_terms(vector, SAMPLE_DT, 5, MpcWeights(bounce=0, pitch=0, roll=0, strut=0, force=w_f),
                                    law_limits.force, terms=[(output, weight)])
    rng = np.random.default_rng(3)
    n = model.n_z
    x0 = np.concatenate([rng.normal(0, 0.01, 6), rng.normal(0, 0.05, 6)])
    r0, rdot = np.array([0.01, -0.004, 0.006]), np.array([0.3, -0.2, 0.1])
    v = np.array([0.3, -0.5, 0.2])
    delta = np.zeros(n)
    delta[:12] = x0 - model.X @ r0
    xi = np.concatenate([delta, v, rdot])
    cost = xi @ model.q_d @ xi - CONTROL_DT * w_f * v @ v

    system = forced_plant_system("consistent")
    force = model.force_limit * v
    j = list(system.output_names).index(output)

    def w(t):
        return np.concatenate([r0 + rdot * t, force]), np.concatenate([rdot, np.zeros(3)])

    def rhs(t, x):
        ww, wr = w(t)
        return np.asarray(system.ode(x, ww, wr, vector)).ravel()

    def rest(r):  # the plant at rest on the runway r: f(x) = 0, the ODE affine in x (its columns by unit vectors)
        def f(x):
            return np.asarray(system.ode(x, np.concatenate([r, np.zeros(3)]), np.zeros(6), vector)).ravel()
        f0 = f(np.zeros(12))
        jac = np.column_stack([f(e) - f0 for e in np.eye(12)])
        x = np.linalg.solve(jac, -f0)
        return x - np.linalg.solve(jac, f(x))  # one refinement step

    def y_of(x, t, zero_rate=False):
        ww, wr = w(t)
        if zero_rate:
            ww, wr = np.concatenate([ww[:3], np.zeros(3)]), np.zeros(6)
        return float(np.asarray(system.outputs(x, ww, wr, vector)).ravel()[j])

    times = np.linspace(0.0, CONTROL_DT, 2001)
    sol = solve_ivp(rhs, (0.0, CONTROL_DT), x0, method="DOP853", rtol=1e-12, atol=1e-14, t_eval=times)
    assert sol.success
    x_a, x_b = rest(r0), rest(r0 + rdot * CONTROL_DT)  # y_eq is linear in r: the ends' values, interpolated
    y_eq = np.interp(times, [0.0, CONTROL_DT], [y_of(x_a, 0.0, True), y_of(x_b, CONTROL_DT, True)])
    y = np.array([y_of(sol.y[:, i], t) for i, t in enumerate(times)]) - y_eq
    oracle = weight * simpson(y ** 2, x=times)
    assert abs(cost - oracle) <= 1e-7 * oracle, (cost, oracle)


def builtin_as_terms(strut: float) -> list:
    """The built-in response terms (bounce, pitch, roll at weight 1 with the seated factors, the
    strut weight on each strut) as output terms."""
    return ([("a_w_bounce", SEATED_FACTORS["z"] ** 2), ("a_w_pitch", SEATED_FACTORS["pitch"] ** 2),
             ("a_w_roll", SEATED_FACTORS["roll"] ** 2)] + [(f"strut_{g}", strut) for g in ("nose", "left", "right")])


def runway_loop(law, bump, steps):
    """The plant in the law's own exact discrete map in deviation coordinates, δ⁺ = A δ + B v + B_ṙ ṙ,
    on a runway linear between control instants (r_k = bump(t_k), the ramp to the next: the map is
    exact for it), the law fed the absolute state x = δ + X r and a full preview of that runway. The
    forces (N), step by step."""
    model = law.model
    t = CONTROL_DT * np.arange(steps + law.horizon + 2)
    r = bump(t)

    def signal(times):
        times = np.atleast_1d(times)
        return np.column_stack([np.interp(times, t, r[:, i]) for i in range(3)])
    z = np.zeros(model.n_z)
    forces = []
    for k in range(steps):
        x = z[:12] + model.X @ r[k]
        f = law(t[k], x, RunwayPreview("full", t[k], r[k], signal))
        v = f / model.force_limit
        z = model.A @ z + model.B @ v + model.Br[:, 3:] @ ((r[k + 1] - r[k]) / CONTROL_DT)
        forces.append(f)
    return np.array(forces)


def bump(height):
    def f(t):
        nose = np.where((t > 0.02) & (t < 0.22), 0.5 * height * (1 - np.cos(2 * np.pi * (t - 0.02) / 0.2)), 0.0)
        main = np.where((t > 0.2) & (t < 0.4), 0.5 * height * (1 - np.cos(2 * np.pi * (t - 0.2) / 0.2)), 0.0)
        return np.column_stack([nose, main, main])
    return f


@pytest.mark.parametrize("terminal, travel", [("lqr", None), ("tail", None), ("lqr", 0.01)],
                         ids=["lqr", "tail", "lqr-10mm-travel"])
def test_the_builtin_cost_written_as_terms_is_the_builtin_mpc(aircraft, terminal, travel):
    """Weights (1, 1, 1, strut) against weights 0 with the same five terms as output terms (a_w rows
    × the seated factors², the strut rows): the interval cost Q_d, the LQR's P and the condensed
    Hessian agree to round-off (1e3·ε relative; the rows are summed in another order), and over a
    40-mm bump with full preview (the force box binding; with 10 mm of travel the stroke rows too,
    the dual active-set path) the forces agree within 1e3·cond(H_c)·ε of the force limit (the
    condensed solve's round-off on data that differ by O(ε); measured: 0 and 4e-12 N against a bound
    of 4e-9 N); both take the same path every step (no QP-solver step, which has its own tolerance)."""
    strut, w_f = 24.1, 0.315 ** 2
    lim = limits(aircraft)
    if travel is not None:
        lim = M.MpcLimits(lim.force, (travel,) * 3, (travel,) * 3)
    common = dict(sample_dt=SAMPLE_DT, preview="full", terminal=terminal)
    builtin = M.MpcLaw(aircraft.vector(), CONTROL_DT, 10, MpcWeights(strut=strut, force=w_f), lim, **common)
    terms = M.MpcLaw(aircraft.vector(), CONTROL_DT, 10, MpcWeights(bounce=0, pitch=0, roll=0, strut=0, force=w_f),
                     lim, terms=builtin_as_terms(strut), **common)
    for a, b in ((builtin.model.q_d, terms.model.q_d), (builtin.anchor.P, terms.anchor.P),
                 (builtin.qp.parts["condensed"]["H_inv"], terms.qp.parts["condensed"]["H_inv"])):
        assert np.max(np.abs(a - b)) <= 1e3 * EPS * np.max(np.abs(a))
    h_inv = builtin.qp.parts["condensed"]["H_inv"]
    cond = np.linalg.cond(h_inv)
    f_a, f_b = runway_loop(builtin, bump(0.04), 40), runway_loop(terms, bump(0.04), 40)
    assert builtin.outcomes == terms.outcomes
    assert "solved" not in builtin.outcomes and "failed" not in builtin.outcomes
    assert {"box", "active_set"} & set(builtin.outcomes)  # a limit binds: not only the unconstrained minimiser
    if travel is not None:
        assert "active_set" in builtin.outcomes
    tol = 1e3 * cond * EPS * builtin.model.force_limit
    assert np.all(np.abs(f_a - f_b) <= tol[None, :]), (np.max(np.abs(f_a - f_b), axis=0), tol)


def test_a_zero_weight_term_changes_nothing_and_describe_lists_the_terms(aircraft):
    """A term of weight 0 adds a zero row: the same cost bit for bit would not be the claim (another
    Van Loan block), so within 1e3·ε of it; describe() lists the terms."""
    w = MpcWeights(strut=24.1, force=0.1)
    a = M.MpcLaw(aircraft.vector(), CONTROL_DT, 3, w, limits(aircraft), sample_dt=SAMPLE_DT)
    b = M.MpcLaw(aircraft.vector(), CONTROL_DT, 3, w, limits(aircraft), sample_dt=SAMPLE_DT,
                 terms=[{"output": "pitch_acc", "weight": 0.0}])
    assert np.max(np.abs(a.model.q_d - b.model.q_d)) <= 1e3 * EPS * np.max(np.abs(a.model.q_d))
    assert b.describe()["objective"] == [{"output": "pitch_acc", "weight": 0.0}]
    assert a.describe()["objective"] == []


@pytest.mark.parametrize("term, message", [
    (("pich_acc", 1.0), "unknown output 'pich_acc' (allowed: bounce, "),
    (("pitch_acc", -1.0), "the weight of pitch_acc must be a finite number >= 0, got -1.0"),
    (("pitch_acc", float("nan")), "the weight of pitch_acc must be a finite number >= 0"),
    ({"output": "pitch_acc"}, "objective[0]: expected the keys output and weight"),
])
def test_bad_terms_are_refused_by_name(term, message):
    with pytest.raises(ValueError) as err:
        T.as_terms([term])
    assert message in str(err.value) and "\n" not in str(err.value)


def test_terms_on_the_lifted_model_are_refused(aircraft):
    with pytest.raises(ValueError, match="objective terms need model='exact'"):
        M.MpcLaw(aircraft.vector(), CONTROL_DT, 3, MpcWeights(), limits(aircraft), sample_dt=SAMPLE_DT,
                 model="lifted", terms=[("pitch_acc", 1.0)])


# -- output bounds (optimize.mpc_terms.OutputBound, MpcLimits.outputs) -------------------------------------------------
BOUNDED = ("pitch_acc", "bounce", "tyre_compression_nose", "strut_rate_left")


def test_the_output_bounds_rows_are_the_plant(aircraft):
    """The rows appended for bounded outputs (with_output_rows: G, H, J, c after OUTPUT_ROWS) at every
    2-ms sample, a random force held over 10-ms intervals and a runway ramping between 10-ms knots,
    equal CVODES on the forced plant within 1e-6 of each column's peak (as the strut and tyre rows'
    test in test_mpc.py; CVODES at reltol 1e-10)."""
    from activegear.models.sampled_simulation import simulate_sampled
    from activegear.models.simulation import TimeGrid
    from activegear.optimize import bound as B
    from tests.optimize.test_mpc import ramp_runway

    lim0 = limits(aircraft)
    lim = M.MpcLimits(lim0.force, lim0.extension, lim0.compression, outputs=[(name, None, 1e3) for name in BOUNDED])
    law = M.MpcLaw(aircraft.vector(), CONTROL_DT, 3, MpcWeights(), lim, sample_dt=SAMPLE_DT)
    model, steps = law.model, 30
    assert model.G.shape[1] == 9 + len(BOUNDED)
    rng = np.random.default_rng(7)
    v = rng.uniform(-0.8, 0.8, (steps, 3))
    knots_t = CONTROL_DT * np.arange(steps + 1)
    knots_r = np.vstack([np.zeros(3), np.cumsum(rng.uniform(-2e-3, 2e-3, (steps, 3)), axis=0)])
    runway = ramp_runway(knots_t, knots_r)
    grid = TimeGrid(steps * CONTROL_DT, SAMPLE_DT)
    result = simulate_sampled(forced_plant_system(), B.ForceHistory(v * model.force_limit[None, :], CONTROL_DT),
                              runway.elevation, aircraft.vector(), grid, "cvodes", breakpoints=runway.breakpoints())
    z, rows = np.zeros(model.n_z), []
    for k in range(steps):
        rho = np.concatenate([knots_r[k], (knots_r[k + 1] - knots_r[k]) / CONTROL_DT])
        for i in range(model.m):
            rows.append(model.G[i] @ z + model.H[i] @ v[k] + model.J[i] @ rho + model.c[i])
        z = model.A @ z + model.B @ v[k] + model.Br @ rho
    predicted = np.array(rows)
    for j, name in enumerate(BOUNDED):
        series = np.asarray(result.columns[name], float)[:predicted.shape[0]]
        peak = np.max(np.abs(series - series[0])) or 1.0
        assert np.max(np.abs(predicted[:, 9 + j] - series)) <= 1e-6 * peak, name


def test_strut_bounds_given_as_output_bounds_are_the_builtin_stroke_limit(aircraft):
    """10 mm of travel as the built-in stroke limit (extension = compression = 10 mm) against the
    aircraft's own travel (64–336 mm: never reached here) with ±10 mm as output bounds on the three
    struts: the same rows (to 1e3·ε), the same scale (the larger side) and penalty, one more slack
    that stays 0; over the 40-mm bump with full preview (the stroke rows binding: the dual
    active-set path in most steps) the forces agree within 1e3·cond(H_c)·ε of the force limit
    (measured: 0, the same rows solved alike)."""
    lim0 = limits(aircraft)
    travel = 0.01
    builtin = M.MpcLimits(lim0.force, (travel,) * 3, (travel,) * 3)
    bounded = M.MpcLimits(lim0.force, lim0.extension, lim0.compression,
                          outputs=[(f"strut_{g}", -travel, travel) for g in ("nose", "left", "right")])
    w = MpcWeights(strut=24.1, force=0.315 ** 2)
    a = M.MpcLaw(aircraft.vector(), CONTROL_DT, 10, w, builtin, sample_dt=SAMPLE_DT, preview="full")
    b = M.MpcLaw(aircraft.vector(), CONTROL_DT, 10, w, bounded, sample_dt=SAMPLE_DT, preview="full")
    for block in ("G", "H", "J"):
        x, y = getattr(a.model, block)[:, 3:6], getattr(b.model, block)[:, 9:12]
        assert np.max(np.abs(x - y)) <= 1e3 * EPS * np.max(np.abs(x)), block
    f_a, f_b = runway_loop(a, bump(0.04), 40), runway_loop(b, bump(0.04), 40)
    assert a.outcomes == b.outcomes and a.outcomes.count("active_set") > 20
    assert a.record()["slack_active_steps"] == b.record()["slack_active_steps"] == 0
    tol = 1e3 * np.linalg.cond(a.qp.parts["condensed"]["H_inv"]) * EPS * a.model.force_limit
    assert np.all(np.abs(f_a - f_b) <= tol[None, :])
    assert b.describe()["output_bounds"][0] == {"output": "strut_nose", "min": -travel, "max": travel}


@pytest.mark.parametrize("bound, message", [
    (("pich_acc", None, 1.0), "output_bounds: unknown output 'pich_acc' (allowed: bounce, "),
    (("pitch_acc", None, None), "output_bounds: pitch_acc needs a finite min or max"),
    (("pitch_acc", 2.0, 1.0), "output_bounds: the min of pitch_acc must be below its max, got 2 >= 1"),
    ({"output": "pitch_acc", "top": 1.0}, "output_bounds[0]: expected the keys output, min, max"),
])
def test_bad_output_bounds_are_refused_by_name(aircraft, bound, message):
    lim0 = limits(aircraft)
    with pytest.raises(ValueError) as err:
        M.MpcLimits(lim0.force, lim0.extension, lim0.compression, outputs=[bound])
    assert message in str(err.value) and "\n" not in str(err.value)


def test_output_bounds_on_the_lifted_model_are_refused(aircraft):
    lim0 = limits(aircraft)
    lim = M.MpcLimits(lim0.force, lim0.extension, lim0.compression, outputs=[("pitch_acc", None, 1.0)])
    with pytest.raises(ValueError, match="output bounds need model='exact'"):
        M.MpcLaw(aircraft.vector(), CONTROL_DT, 3, MpcWeights(), lim, sample_dt=SAMPLE_DT, model="lifted")


@pytest.mark.slow  # ~40 s: qpOASES on the full QP at every step
@pytest.mark.parametrize("travel", [0.005, 0.003])
def test_a_working_set_as_large_as_the_forces_takes_a_dual_step_not_an_index_error(aircraft, travel):
    """Found with the 5-mm stroke on the 40-mm full-preview bump: the dual active-set method's working
    set had grown past the forces (3N + 1 rows) and round-off left a primal step, one row beyond its
    storage (IndexError). Now such a step is dual only. Against qpOASES solving every step's full QP
    (shortcut off): the forces within 1e-6 of F_max (the slack steps go to HPIPM at its ρ-scaled
    tolerances, 1e-10·ρ = 1e-6; measured 1.9e-8 and 7.7e-9), no failed solve on either."""
    lim0 = limits(aircraft)
    lim = M.MpcLimits(lim0.force, (travel,) * 3, (travel,) * 3)
    w = MpcWeights(strut=24.1, force=0.315 ** 2)
    a = M.MpcLaw(aircraft.vector(), CONTROL_DT, 10, w, lim, sample_dt=SAMPLE_DT, preview="full")
    b = M.MpcLaw(aircraft.vector(), CONTROL_DT, 10, w, lim, sample_dt=SAMPLE_DT, preview="full", solver="qpoases",
                 shortcut=False)
    f_a, f_b = runway_loop(a, bump(0.04), 40), runway_loop(b, bump(0.04), 40)
    assert a.record()["failed_solves"] == b.record()["failed_solves"] == 0
    assert "active_set" in a.outcomes
    assert np.max(np.abs(f_a - f_b) / a.model.force_limit) <= 1e-6
