"""The MPC law (optimize.mpc): with no active constraint it is the exact LQR's closed loop
(optimize.lqr.exact_lqr: its deviation state, Van Loan cost and Riccati P as terminal cost) step
for step; its prediction model's constraint rows are the plant's; with full preview over the record
it is the exact bound (optimize.bound, cost="exact") of the runway it sees; with no response weight
it is the passive gear; its constraints hold on the CVODES-simulated plant or the steps are listed;
the wheelbase preview is never worse than none on a full-width bump; bad settings are refused by
name. The lifted model (model="lifted": absolute state, digital filters, sampled cost) keeps its
own tests: the final-sample terminal cost against the sampled bound, the valve lag."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from activegear.models import comfort as C
from activegear.models.actuator import default_servo_gain
from activegear.models.controllers.law import make_system
from activegear.models.controllers.sampled import FORCE_INPUT_NAMES, RUNWAY_INPUT_NAMES
from activegear.models.parameters import SYMBOL_NAMES
from activegear.models.plant import PLANT_OUTPUT_NAMES, plant_function, plant_output_function

from activegear.models.controllers.sampled import ConstantForce, RunwayPreview, forced_plant_system
from activegear.models.parameters import GEARS, load_parameters
from activegear.models.runway import GearTrack, PaperBumps, PhysicalBumps, PlacedBump, TimedBump
from activegear.models.sampled_simulation import simulate_sampled
from activegear.models.simulation import TimeGrid
from activegear.optimize import bound as B
from activegear.optimize import mpc as M
from activegear.optimize.lqr import MpcWeights, exact_lqr
from tests.optimize.test_cost_claims import hpipm_force_tolerance

CONTROL_DT = 0.01  # s
SAMPLE_DT = 0.002  # s: the prediction's sample step (5 per control interval)


@pytest.fixture(scope="module")
def aircraft():
    return load_parameters("fokker_paper")


def limits(aircraft, **kw):
    return M.MpcLimits.of(aircraft, 0.25 * aircraft.static_state()["strut_load"], **kw)


def exact_loop(law, z0, steps, gain=None):
    """The plant on the exact LQR's model (flat runway: δ = the state, filters included), from z0
    (n_δ): under the law (gain None; it sees the 12 plant states, its filters its own) or under
    v = −gain δ. The forces (N), step by step."""
    model = law.model
    z, v_prev, forces = z0.copy(), np.zeros(3), []
    for k in range(steps):
        if gain is None:
            v = law(k * law.control_dt, z[:12], None) / model.force_limit
        else:
            v = -gain @ (np.concatenate([z, v_prev]) if gain.shape[1] > z.size else z)
        z = model.A @ z + model.B @ v
        v_prev = v
        forces.append(model.force_limit * v)
    return np.array(forces)


@pytest.mark.parametrize("shortcut", [True, False], ids=["shortcut", "hpipm"])
@pytest.mark.parametrize("weights", [MpcWeights(force=0.315 ** 2, strut=24.1),
                                     MpcWeights(strut=10.0, force=0.1, force_rate=1e-2)], ids=["bryson", "rate"])
@pytest.mark.parametrize("horizon", [3, 15])
def test_with_no_active_constraint_the_mpc_is_the_exact_lqr_closed_loop(aircraft, weights, horizon, shortcut):
    """From a displaced state on a flat runway, forces well inside every limit: the MPC's force
    sequence (terminal cost the exact LQR's P, its state and Van Loan cost) equals the closed loop of
    optimize.lqr.exact_lqr (built here on its own, not the law's anchor) at any horizon — P is its
    own Riccati fixed point, so the first move is −K z̃ up to the DARE's convergence (1e-13). By the
    shortcut (the condensed solve) within 1e3·cond(H_c)·ε of the peak force (measured ≈ 1e-14); by
    HPIPM within 1e-6 (its stationarity tolerance 1e-10 on a cost of order 1e-2…1: measured ≈ 1e-9);
    no slack active, no failed solve."""
    law = M.MpcLaw(aircraft.vector(), CONTROL_DT, horizon, weights, limits(aircraft), sample_dt=SAMPLE_DT,
                   shortcut=shortcut)
    anchor = exact_lqr(aircraft.vector(), CONTROL_DT, weights, law.limits.force)
    z0 = np.zeros(law.model.n_z)
    z0[6], z0[7] = 0.005, 0.002  # bounce rate 5 mm/s, pitch rate 2 mrad/s
    mpc, lqr = exact_loop(law, z0, 25), exact_loop(law, z0, 25, anchor.K_scaled)
    assert np.all(np.abs(lqr) < 0.5 * law.model.force_limit[None, :])  # no force limit near
    assert np.max(np.abs(lqr)) > 1e-3 * np.min(law.model.force_limit)  # a test that moves
    if shortcut:
        tolerance = 1e3 * np.linalg.cond(law.qp.parts["condensed"]["H_inv"]) * np.finfo(float).eps
        assert tolerance < 1e-6
    else:
        tolerance = 1e-6
    assert np.max(np.abs(mpc - lqr)) <= tolerance * np.max(np.abs(lqr))
    record = law.record()
    assert record["slack_active_steps"] == 0 and record["failed_solves"] == 0
    assert record["shortcut_steps"] == (25 if shortcut else 0)
    assert record["solve_ms"]["median"] <= record["solve_ms"]["p95"] <= record["solve_ms"]["max"]


def ramp_runway(knots_t, knots_r):
    """A runway linear between knots (s; m per gear, rows): the exact model's own runway."""
    knots_t, knots_r = np.asarray(knots_t, float), np.asarray(knots_r, float)

    class Ramp:
        def elevation(self, t):
            t = np.atleast_1d(np.asarray(t, float))
            return np.stack([np.interp(t, knots_t, knots_r[:, g]) for g in range(3)], axis=1)

        def breakpoints(self):
            return knots_t.copy()
    return Ramp()


def test_the_exact_models_constraint_rows_are_the_plant(aircraft):
    """The exact model's strut and tyre rows at every 2-ms sample (ExactStep G, H, J, c on the
    deviation δ, the force and the stage's runway [r; ṙ]), a random force held over 10-ms intervals
    and a runway ramping between 10-ms knots, equal CVODES on the forced plant within 1e-6 of each
    column's peak (measured ≤ 1e-9)."""
    law = M.MpcLaw(aircraft.vector(), CONTROL_DT, 3, MpcWeights(), limits(aircraft), sample_dt=SAMPLE_DT)
    model, steps = law.model, 30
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
    columns = result.columns
    for j, name in enumerate([f"strut_{g}" for g in GEARS] + [f"tyre_force_{g}" for g in GEARS]):
        series = np.asarray(columns[name], float)[:predicted.shape[0]]
        peak = np.max(np.abs(series - series[0])) or 1.0
        assert np.max(np.abs(predicted[:, 3 + j] - series)) <= 1e-6 * peak, name


def small_bump():
    return PaperBumps((TimedBump("left", 0.01, 0.1, 0.2),))


def test_with_no_response_weight_the_mpc_is_the_passive_gear(aircraft):
    """Zero comfort and strut weights, force weight 1: the optimum is no force at every step, and
    the CVODES record equals the forced plant with a zero force (the passive gear) to 1e-8 of each
    column's peak — CVODES's own sensitivity to a held input that is not exactly zero, the bound
    test_sampled_simulation holds the forced plant to (measured: forces ≤ 6e-10 N, columns ≤ 3.7e-9)."""
    grid = TimeGrid(0.6, 0.001)
    runway = small_bump()
    law = M.MpcLaw(aircraft.vector(), CONTROL_DT, 5, MpcWeights(0.0, 0.0, 0.0, 0.0, 1.0), limits(aircraft),
                   sample_dt=SAMPLE_DT)
    system, p = forced_plant_system(), aircraft.vector()
    mpc = simulate_sampled(system, law, runway.elevation, p, grid, "cvodes", breakpoints=runway.breakpoints())
    passive = simulate_sampled(system, ConstantForce(0.0, CONTROL_DT), runway.elevation, p, grid, "cvodes",
                               breakpoints=runway.breakpoints())
    assert np.max(np.abs(np.array(law.forces))) <= 1e-6
    for column in ("bounce_acc", "pitch_acc", "roll_acc", "strut_left", "tyre_force_left"):
        peak = np.max(np.abs(passive[column] - np.mean(passive[column]))) or 1.0
        assert np.max(np.abs(mpc[column] - passive[column])) <= 1e-8 * max(peak, np.max(np.abs(passive[column]))), column
    assert law.record()["slack_active_steps"] == 0


@pytest.mark.slow  # ~23 s: 150 QPs and a CVODES run
def test_every_constraint_holds_on_the_cvodes_plant_or_its_steps_are_listed(aircraft):
    """A 30 mm bump under the left main with the force limit at 5 % of the static load, a
    force-rate limit and strut travel cut to 4 mm extension, 2.5 mm compression (the passive gear
    compresses the left strut 3.6 mm): on the CVODES record the force and its rate never exceed
    their limits (hard), no QP fails, and the stroke limit the record exceeds (the force cannot
    prevent it) is exceeded in a run whose law listed its slack-active steps; the report
    (optimize.bound.constraint_report) gives each violation's size (measured, the exact model: nose extension
    0.61 mm, nose compression 0.21 mm, left 0.09 mm, right 0.003 mm beyond; 13 steps listed; 49 of
    the 150 steps solved by the shortcut, 28 of them with a force bound active; 70 by the condensed
    QP's dual active-set method; 31, those needing a slack, by HPIPM at its ρ-scaled tolerances
    (optimize.mpc._slack_solver), none at an iteration cap, none failed)."""
    grid = TimeGrid(1.5, 0.001)
    runway = PaperBumps((TimedBump("left", 0.03, 0.3, 0.2),))
    force = 0.05 * aircraft.static_state()["strut_load"]
    rate = 2.0 * force / 0.1  # N/s: full force in 50 ms
    lim = M.MpcLimits(tuple(force), (0.004,) * 3, (0.0025,) * 3, force_rate=rate)
    law = M.MpcLaw(aircraft.vector(), CONTROL_DT, 10, MpcWeights(strut=1.0), lim, sample_dt=SAMPLE_DT, preview="full")
    result = simulate_sampled(forced_plant_system(), law, runway.elevation, aircraft.vector(), grid, "cvodes",
                              breakpoints=runway.breakpoints())
    forces = np.array(law.forces)
    assert np.all(np.abs(forces) <= np.asarray(force) * (1 + 1e-9))
    assert np.all(np.abs(np.diff(forces, axis=0)) <= rate * CONTROL_DT * (1 + 1e-6))
    report = B.constraint_report(result.columns, B.Limits(tuple(force), lim.extension, lim.compression))
    violated = {k: v["violation"] for k, v in report.items() if v["violation"] > 1e-6}
    record = law.record()
    assert record["failed_solves"] == 0
    assert violated and record["slack_active_steps"] > 0, (violated, record["slack_active_steps"])
    assert set(violated) <= {f"strut_{side}_{g}" for side in ("extension", "compression") for g in GEARS}
    assert all(step["slack"][name] >= 0 for step in record["slack_steps"] for name in step["slack"])


@pytest.mark.slow  # ~2–5 s: two closed-loop runs of 100 steps (all by the shortcut)
def test_wheelbase_preview_is_never_worse_than_none(aircraft):
    """A full-width 20 mm bump met by the nose then, (a + b)/V later, by the mains: the closed-loop
    objective (optimize.bound.objective_terms of the CVODES record, the MPC's weights) with the
    wheelbase preview is at most that without preview (measured, the exact model: 0.213 against
    0.265 (m/s²)², 19 % less; horizon 0.15 s)."""
    track = GearTrack(40.0, 9.7)
    runway = PhysicalBumps((PlacedBump(4.0, 4.0, 0.02),), track)
    grid = TimeGrid(1.0, 0.001)
    weights = MpcWeights(strut=1.0)
    lim = limits(aircraft)
    out = {}
    for preview in ("none", "wheelbase"):
        law = M.MpcLaw(aircraft.vector(), CONTROL_DT, 15, weights, lim, sample_dt=SAMPLE_DT, preview=preview)
        result = simulate_sampled(forced_plant_system(), law, runway.elevation, aircraft.vector(), grid, "cvodes",
                                  breakpoints=runway.breakpoints(), main_delay=track.main_delay)
        out[preview] = B.objective_terms(result.columns, grid.output_dt,
                                         B.Weights(weights.bounce, weights.pitch, weights.roll, weights.strut,
                                                   weights.force), lim.force)["total"]
        assert law.record()["failed_solves"] == 0
    assert out["wheelbase"] <= out["none"], out


@pytest.mark.parametrize("change, message", [
    ({"horizon": 0}, "horizon"),
    ({"horizon": -3}, "horizon"),
    ({"solver": "gurobi"}, "solver"),
    ({"preview": "psychic"}, "preview"),
    ({"terminal": "maybe"}, "terminal"),
    ({"control_dt": 0.0105}, "control interval"),
    ({"slack_penalty": 0.0}, "slack penalty"),
    ({"constraint_stride": 0}, "constraint stride"),
    ({"valve_lag": -0.004}, "valve lag"),
    ({"model": "analogue"}, "model"),
    ({"model": "exact", "terminal": "sample"}, "lifted"),
    ({"model": "exact", "valve_lag": 0.004}, "lifted"),
    ({"model": "lifted", "terminal": "tail"}, "exact"),
])
def test_bad_settings_are_refused_by_name(aircraft, change, message):
    settings = {"control_dt": CONTROL_DT, "horizon": 3, "weights": MpcWeights(), "limits": limits(aircraft),
                "sample_dt": SAMPLE_DT}
    settings.update(change)
    with pytest.raises(ValueError, match=message):
        M.MpcLaw(aircraft.vector(), **settings)


def test_bad_limits_and_weights_are_refused_by_name(aircraft):
    with pytest.raises(ValueError, match="limits.force"):
        M.MpcLimits.of(aircraft, 0.0)
    with pytest.raises(ValueError, match="limits.force_rate"):
        M.MpcLimits.of(aircraft, 1e4, force_rate=-1.0)
    with pytest.raises(ValueError, match="weights.bounce"):
        MpcWeights(bounce=-1.0)


def test_a_sample_step_satisfies_the_kkt_conditions(aircraft):
    """One QP (HPIPM, through the law's conic Function) of a step with active constraints: the
    body falling at 0.3 m/s onto struts cut to 4 mm / 2.5 mm of travel, the force limited to 5 % of
    the static load. Stationarity H x + g + Aᵀλ_a + λ_x = 0 to 1e-6 of ‖g‖∞, every row and bound
    within 1e-8 of its limits, multipliers zero (1e-6 of their largest) where no limit is active
    and of the right sign where one is; a slack and a force bound are active."""
    force = 0.05 * aircraft.static_state()["strut_load"]
    lim = M.MpcLimits(tuple(force), (0.004,) * 3, (0.0025,) * 3)
    law = M.MpcLaw(aircraft.vector(), CONTROL_DT, 10, MpcWeights(strut=1.0), lim, sample_dt=SAMPLE_DT)
    x0 = np.zeros(12)
    x0[6] = -0.3  # bounce rate (m/s), downward
    z = law.state_estimate(x0)
    args = M.qp_arguments(law, z, law.runway_stages(0.0, None))
    out = law.qp.solver(**args)
    x = np.array(out["x"]).ravel()
    lam_a, lam_x = np.array(out["lam_a"]).ravel(), np.array(out["lam_x"]).ravel()
    h, a = np.array(args["h"]), np.array(args["a"])
    g = np.asarray(args["g"])
    stationarity = h @ x + g + a.T @ lam_a + lam_x
    assert np.max(np.abs(stationarity)) <= 1e-6 * np.max(np.abs(g))
    ax = a @ x
    for value, low, up, lam in ((ax, args["lba"], args["uba"], lam_a), (x, args["lbx"], args["ubx"], lam_x)):
        assert np.all(value >= low - 1e-8) and np.all(value <= up + 1e-8)
        scale = np.max(np.abs(lam)) or 1.0
        at_low, at_up = np.abs(value - low) <= 1e-7, np.abs(value - up) <= 1e-7
        free = ~at_low & ~at_up
        assert np.all(np.abs(lam[free]) <= 1e-6 * scale)
        assert np.all(lam[at_low & ~at_up] <= 1e-6 * scale)  # CasADi's sign: λ ≤ 0 at a lower limit
        assert np.all(lam[at_up & ~at_low] >= -1e-6 * scale)
    qp = law.qp
    slack = np.concatenate([x[k * qp.stride + qp.nx + 3:(k + 1) * qp.stride] for k in range(law.horizon)])
    forces = np.concatenate([x[k * qp.stride + qp.nx:k * qp.stride + qp.nx + 3] for k in range(law.horizon)])
    assert np.max(slack) > 1e-6 and np.max(np.abs(forces)) > 1 - 1e-6  # active: the check covers them


# -- full preview over the whole record: the optimal-control bound --------------------------------------------------
BOUND_T, BOUND_DT = 0.6, 0.002  # s: a 0.6-s record of 2-ms samples (the prediction's samples the same)


def bound_case(aircraft, force_fraction, compression=None):
    """A 30 mm, 0.2 s bump under the left main at 0.1 s; the force limit a fraction of the static
    strut load; the compression travel cut to `compression` (m; None: the aircraft's)."""
    runway = PaperBumps((TimedBump("left", 0.03, 0.1, 0.2),))
    force = tuple(force_fraction * aircraft.static_state()["strut_load"])
    travel = aircraft.strut_travel()
    comp = tuple(travel["compression"]) if compression is None else (compression,) * 3
    return runway, B.Limits(force, tuple(travel["extension"]), comp)


def first_plan(law, runway, x0, end=BOUND_T):
    """The law's first QP at t = 0 with the full preview of a record ending at `end` (s): (forces (N;
    horizon × 3), slacks, outcome)."""
    law.start(0.0, x0, None)
    preview = RunwayPreview("full", 0.0, runway.elevation(np.zeros(1))[0], runway.elevation, end=end)
    x, outcome = M._solve(law, law.state_estimate(x0, preview.measured), law.runway_stages(0.0, preview))
    qp = law.qp
    stages = x[:law.horizon * qp.stride].reshape(law.horizon, qp.stride)
    return stages[:, qp.nx:qp.nx + 3] * law.model.force_limit[None, :], stages[:, qp.nx + 3:], outcome


@pytest.mark.slow  # ~5 s: two QPs of 60 stages and their build
@pytest.mark.parametrize("force_fraction, compression", [(0.05, None), (0.25, 0.004)], ids=["force", "force+stroke"])
def test_full_preview_over_the_record_is_the_optimal_control_bound(aircraft, force_fraction, compression):
    """Horizon = the record (60 intervals of 10 ms), full preview, the bound's weights (no
    force-rate weight) and limits, terminal='sample' (the record's final sample, as the bound's
    sum over all N + 1 samples): the MPC's first plan is the bound's force history (optimize.bound,
    its own stage structure, hard rows by constraint generation) within 1e-6 of the peak force
    (measured 9e-8 with the force limit active 99 % of the time; 3e-12 with the force and the 4 mm
    compression limit active), its objective on the bound's model equal within 1e-9 relative
    (measured ≤ 2e-13), no slack used (the exact penalty: where the hard problem is feasible the
    soft one has its solution)."""
    runway, lim = bound_case(aircraft, force_fraction, compression)
    grid = TimeGrid(BOUND_T, BOUND_DT)
    weights = B.Weights(strut=1.0)
    x0 = np.zeros(12)  # static equilibrium: the runway is flat at t = 0
    qp = B.transcribe(aircraft.vector(), B.runway_cubics(grid, runway), grid, CONTROL_DT, x0, weights, lim)
    bound = B.solve(qp)
    n = int(round(BOUND_T / CONTROL_DT))
    law = M.MpcLaw(aircraft.vector(), CONTROL_DT, n, MpcWeights(strut=1.0), M.MpcLimits(lim.force, lim.extension,
                   lim.compression), sample_dt=BOUND_DT, preview="full", terminal="sample",
                   model="lifted")
    forces, slacks, outcome = first_plan(law, runway, x0)
    assert outcome != "failed"
    peak = np.max(np.abs(bound.forces))
    assert np.max(np.abs(forces - bound.forces)) <= 1e-6 * peak
    assert np.max(slacks) <= 1e-9
    mpc_objective = B.predicted_objective(qp, forces)["total"]
    assert abs(mpc_objective - bound.objective) <= 1e-9 * bound.objective
    # the check covers active limits: forces at their bound, and with the cut travel a strut at it
    assert np.mean(np.abs(bound.forces) >= np.asarray(lim.force) * (1 - 1e-6)) > 0.5
    if compression is not None:
        y = B.predict(qp, bound.forces)
        assert min(np.min(y[f"strut_{g}"]) for g in GEARS) <= -compression * (1 - 1e-6)


REDUCED_T = 0.3  # s: the fast tier's record, 30 intervals (the bump's whole 0.2 s)


def test_full_preview_over_a_short_record_is_the_optimal_control_bound(aircraft):
    """The `force` case of the test above on a 0.3-s record (30 stages; fast): the MPC's first plan
    with horizon the record, full preview and terminal='sample' is the bound's force history within
    the error estimate of HPIPM's stated tolerances on the bound
    (tests/optimize/test_cost_claims.hpipm_force_tolerance: 1.3e-3 of F_max here; measured 1.2e-7);
    the MPC's step goes by its shortcut, exact to round-off (its KKT certificate), or by HPIPM (then
    twice the estimate). No slack used; the force limit binds. (The `force+stroke` case stays in the
    slow tier: with a stroke row active the MPC's HPIPM stops at its iteration limit, 'inaccurate',
    the slack bounds' multipliers being of order ρ = 1e4, so no stated tolerance holds for its plan.)"""
    runway, lim = bound_case(aircraft, 0.05)
    grid = TimeGrid(REDUCED_T, BOUND_DT)
    x0 = np.zeros(12)
    qp = B.transcribe(aircraft.vector(), B.runway_cubics(grid, runway), grid, CONTROL_DT, x0, B.Weights(strut=1.0), lim)
    bound = B.solve(qp)
    assert bound.solver["success"]
    n = int(round(REDUCED_T / CONTROL_DT))
    law = M.MpcLaw(aircraft.vector(), CONTROL_DT, n, MpcWeights(strut=1.0), M.MpcLimits(lim.force, lim.extension,
                   lim.compression), sample_dt=BOUND_DT, preview="full", terminal="sample",
                   model="lifted")
    forces, slacks, outcome = first_plan(law, runway, x0, end=REDUCED_T)
    assert outcome in ("shortcut", "box", "active_set", "solved")
    tolerance = (2 if outcome == "solved" else 1) * hpipm_force_tolerance(law, qp)
    limit = np.asarray(lim.force)
    assert tolerance < 1e-2  # an estimate tight enough to mean something (1 % of F_max)
    assert np.max(np.abs(forces - bound.forces) / limit[None, :]) <= tolerance
    assert np.max(slacks) <= 1e-9
    assert np.mean(np.abs(bound.forces) >= limit * (1 - 1e-6)) > 0.3  # the force limit binds


EXACT_BOUND_RES = 1e-11  # the exact bound's HPIPM residual tolerances here (its default 1e-10)


def ramp_cubics(runway, grid):
    """The runway as the exact MPC sees it with the full preview: linear between the control
    knots (grid.output_dt = the control interval), as optimize.bound's per-interval cubics
    (c0 = r_k, c1 = r_k+1 − r_k, c2 = c3 = 0)."""
    knots = runway.elevation(grid.output_dt * np.arange(grid.n_intervals + 1))
    coeffs = np.zeros((12, grid.n_intervals))
    coeffs[:3], coeffs[3:6] = knots[:-1].T, np.diff(knots, axis=0).T
    return coeffs


@pytest.mark.parametrize("force_fraction, compression", [(0.05, None), (0.25, 0.004)], ids=["force", "force+stroke"])
def test_the_exact_mpc_with_full_preview_over_the_record_is_the_exact_bound(aircraft, force_fraction, compression):
    """The shipped MPC (the exact LQR's state and Van Loan cost), horizon the 0.3-s record (30 × 10
    ms), full preview, terminal='tail' (the free response's cost after the record, the bound's
    tail): its first plan is the force history of the bound with the exact objective
    (optimize.bound.transcribe(cost="exact"), J = (∫ + tail)/T, its own transcription: absolute
    state, cubic runway, hard rows by constraint generation) on the runway the MPC sees — linear
    between the 10-ms knots (ramp_cubics; the bound of the true cosine differs by that
    interpolation) — and the constraints at the knots (sample_dt = the control interval, the
    bound's output step). Within twice hpipm_force_tolerance (its estimate from the bound's HPIPM
    residuals, here 1e-11, on the bound's Hessian; twice: the MPC's HPIPM where it solves;
    estimate 2.6e-3 and 1.5e-3 of F_max; measured 7e-10 with the force limit active 99 % of the
    time, 1.3e-6 with the 4 mm compression limit active too, there by the MPC's HPIPM); J on the bound's model equal within 1e-9 relative
    (measured ≤ 4e-13); no slack used."""
    runway, lim = bound_case(aircraft, force_fraction, compression)
    grid = TimeGrid(REDUCED_T, CONTROL_DT)
    x0 = np.zeros(12)
    weights = B.Weights(strut=1.0)
    qp = B.transcribe(aircraft.vector(), ramp_cubics(runway, grid), grid, CONTROL_DT, x0, weights, lim, cost="exact")
    bound = B.solve(qp, options={key: EXACT_BOUND_RES for key in ("res_g_max", "res_b_max", "res_d_max", "res_m_max")})
    assert bound.solver["success"]
    n = grid.n_intervals
    law = M.MpcLaw(aircraft.vector(), CONTROL_DT, n, MpcWeights(strut=1.0, force=weights.force),
                   M.MpcLimits(lim.force, lim.extension, lim.compression), sample_dt=CONTROL_DT, preview="full",
                   terminal="tail")
    assert law.formulation == "exact"
    forces, slacks, outcome = first_plan(law, runway, x0, end=REDUCED_T)
    assert outcome in ("shortcut", "box", "active_set", "solved")
    limit = np.asarray(lim.force)
    # hpipm_force_tolerance's estimate at the residuals used here, on the bound's Hessian: the exact
    # bound divides its cost by the output step (optimize.bound._exact_cost), the MPC's is the
    # integral itself, so ‖H_bound⁻¹‖ = Δt·‖H_c⁻¹‖
    tolerance = 2 * hpipm_force_tolerance(law, qp) * grid.output_dt * EXACT_BOUND_RES / B.HPIPM_OPTIONS["res_g_max"]
    assert tolerance < 1e-2
    assert np.max(np.abs(forces - bound.forces) / limit[None, :]) <= tolerance
    assert np.max(slacks) <= 1e-9
    objective = B.predicted_objective(qp, forces)["total"]
    assert abs(objective - bound.objective) <= 1e-9 * bound.objective
    assert np.mean(np.abs(bound.forces) >= limit * (1 - 1e-6)) > 0.5  # the force limit binds
    if compression is not None:  # and the stroke: a strut at its cut travel
        y = B.predict(qp, bound.forces)
        assert min(np.min(y[f"strut_{g}"]) for g in GEARS) <= -compression * (1 - 1e-6)


@pytest.mark.slow  # ~2–5 s: the bound and three closed loops on CVODES
def test_no_controller_beats_the_bound(aircraft):
    """The bound's force history re-simulated on CVODES (optimize.bound.resimulate) scores at most
    every closed loop on the same 0.6-s bump, force limit 5 % of the static load (active), the
    aircraft's travel (no stroke limit near): the passive gear, the MPC without preview and with
    full preview (horizons 0.15 and 0.2 s). Each score is optimize.bound.objective_terms of the
    CVODES record; the bound's re-simulation equals its QP objective within 1e-6 relative
    (measured 3e-9). Measured (the MPCs on the exact model, scored by the sampled
    objective): bound 0.7262, MPC full 0.7504 (+3.3 %), MPC none 0.7540 (+3.8 %), passive 0.8556
    (m/s²)² (+18 %)."""
    runway, lim = bound_case(aircraft, 0.05)
    grid = TimeGrid(BOUND_T, BOUND_DT)
    weights = B.Weights(strut=1.0)
    x0 = np.zeros(12)
    qp = B.transcribe(aircraft.vector(), B.runway_cubics(grid, runway), grid, CONTROL_DT, x0, weights, lim)
    bound = B.solve(qp)
    p = aircraft.vector()
    run = B.resimulate(bound.forces, CONTROL_DT, p, runway, grid, x0)
    score = B.objective_terms(run.columns, grid.output_dt, weights, lim.force)["total"]
    assert abs(score - bound.objective) <= 1e-6 * bound.objective  # the QP's model is CVODES's
    mlim = M.MpcLimits(lim.force, lim.extension, lim.compression)
    laws = {"passive": ConstantForce(0.0, CONTROL_DT),
            "mpc_none": M.MpcLaw(p, CONTROL_DT, 15, MpcWeights(strut=1.0), mlim, sample_dt=BOUND_DT),
            "mpc_full": M.MpcLaw(p, CONTROL_DT, 20, MpcWeights(strut=1.0), mlim, sample_dt=BOUND_DT, preview="full")}
    scores = {}
    for name, law in laws.items():
        result = simulate_sampled(forced_plant_system(), law, runway.elevation, p, grid, "cvodes",
                                  breakpoints=runway.breakpoints())
        scores[name] = B.objective_terms(result.columns, grid.output_dt, weights, lim.force)["total"]
    assert all(value >= score * (1 - 1e-9) for value in scores.values()), (score, scores)


# -- the shortcut: the condensed problem on the force box, taken only with a KKT certificate ------------------------
def test_a_step_with_a_force_bound_active_is_solved_by_the_shortcut_at_the_qp_optimum(aircraft):
    """The body falling at 0.1 m/s, force limit 5 % of the static load, the aircraft's travel: some
    force bounds bind, no stroke row. The law's step goes by the shortcut (`box_qp` on the condensed
    problem) and its solution satisfies the full sparse QP's KKT conditions, checked independently
    in NumPy: the multipliers of the dynamics rows and of the active bounds (the initial state, the
    forces at ±1, the slacks at 0) found by least squares make H x + g + Aᵀλ_a + λ_x vanish to
    1e-8 of ‖g‖∞, with λ ≥ 0 at an upper and ≤ 0 at a lower bound (CasADi's sign), and every row
    holds. Its QP objective is at most HPIPM's on the same QP (measured: lower by ~1e-11; the
    forces agree within HPIPM's tolerance, ~1e-6)."""
    force = 0.05 * aircraft.static_state()["strut_load"]
    law = M.MpcLaw(aircraft.vector(), CONTROL_DT, 15, MpcWeights(strut=1.0), M.MpcLimits.of(aircraft, force),
                   sample_dt=SAMPLE_DT)
    x0 = np.zeros(12)
    x0[6] = -0.1
    law.plan_states = True  # the solution vector with the plan's states (the law itself reads only the forces)
    z, r = law.state_estimate(x0), law.runway_stages(0.0, None)
    x, outcome = M._solve(law, z, r)
    assert outcome == "box"
    args = M.qp_arguments(law, z, r)
    h, a, g = np.array(args["h"]), np.array(args["a"]), np.asarray(args["g"])
    lbx, ubx, lba, uba = (np.asarray(args[k]) for k in ("lbx", "ubx", "lba", "uba"))
    ax = a @ x
    assert np.all(ax >= lba - 1e-9) and np.all(ax <= uba + 1e-9) and np.all(x >= lbx) and np.all(x <= ubx)
    rows = np.flatnonzero((np.abs(ax - lba) <= 1e-9) | (np.abs(ax - uba) <= 1e-9))  # the dynamics, no soft row
    assert rows.size == np.sum(lba == uba)
    at_low, at_up = (np.abs(x - lbx) <= 1e-12), (np.abs(x - ubx) <= 1e-12)
    bounds = np.flatnonzero(at_low | at_up)
    qp = law.qp
    forces = np.concatenate([np.arange(k * qp.stride + qp.nx, k * qp.stride + qp.nx + 3) for k in range(law.horizon)])
    assert np.any(at_up[forces] | at_low[forces])  # a force bound is active: the check covers one
    basis = np.hstack([a[rows].T, np.eye(x.size)[:, bounds]])
    lam, *_ = np.linalg.lstsq(basis, -(h @ x + g), rcond=None)
    assert np.max(np.abs(basis @ lam + h @ x + g)) <= 1e-8 * np.max(np.abs(g))
    lam_x = lam[rows.size:]
    fixed = at_low[bounds] & at_up[bounds]  # the initial state: either sign
    scale = np.max(np.abs(lam_x))
    assert np.all(lam_x[at_up[bounds] & ~fixed] >= -1e-9 * scale)
    assert np.all(lam_x[at_low[bounds] & ~fixed] <= 1e-9 * scale)
    reference = np.array(law.qp.solver(**args)["x"]).ravel()
    objective = lambda y: 0.5 * y @ h @ y + g @ y  # noqa: E731
    assert objective(x) <= objective(reference) + 1e-9 * abs(objective(reference))
    assert np.max(np.abs(x[forces] - reference[forces])) <= 1e-5


@pytest.mark.parametrize("max_iter", [M.BOX_MAX_ITER, 0], ids=["active_set", "primal_only"])
def test_box_qp_satisfies_its_kkt_conditions(max_iter):
    """Random strictly convex box QPs (n = 60, about half the unconstrained minimiser outside the
    box), by the primal-dual active-set method (its primal fallback where the sets cycle) and by
    the primal active-set method alone: every answer keeps the box and, with μ = −(Hv + g)
    computed here from H and g, μ ≥ 0 where v = 1, ≤ 0 where v = −1, |μ| ≤ 1e-9·‖g‖ elsewhere."""
    rng = np.random.default_rng(3)
    solved = 0
    for _ in range(20):
        q = rng.standard_normal((60, 60))
        h = q @ q.T + 0.5 * np.eye(60)
        g = 3.0 * rng.standard_normal(60) * np.sqrt(np.diag(h))
        h_inv = np.linalg.inv(h)
        found = M.box_qp(h_inv, -h_inv @ g, float(np.median(np.diag(h))), max_iter=max_iter)
        assert found is not None
        solved += 1
        v = found[0]
        mu = -(h @ v + g)
        assert np.all(np.abs(v) <= 1.0)
        upper, lower = v == 1.0, v == -1.0
        free = ~(upper | lower)
        assert np.all(mu[upper] >= 0) and np.all(mu[lower] <= 0)
        assert np.max(np.abs(mu[free]), initial=0.0) <= 1e-9 * np.max(np.abs(g))
        assert np.any(upper | lower)


# -- the valve lag in the prediction ----------------------------------------------------------------------------------
def lagged_plant(tau, gain=None):
    """The forced plant with a first-order lag on its force input: linear on the force
    (ḟ = (u − f)/τ) with gain None, else the servo valve of models/actuator.py — the valve command
    l_c = sign(u)·√(|u|/G) lagged, l̇ = (l_c − l)/τ, F = G·l·|l| (G N per valve unit², per gear).
    15 states: the plant's, then f (N) or l; outputs the plant's (`force_*` the acting force)."""
    plant, out = plant_function(), plant_output_function()
    x, w, w_rate = ca.SX.sym("x", 15), ca.SX.sym("w", 6), ca.SX.sym("w_rate", 6)
    p = ca.SX.sym("p", len(SYMBOL_NAMES))
    lag = x[12:15]
    if gain is None:
        force, target = lag, w[3:6]
    else:
        g = ca.DM(gain)
        force, target = g * lag * ca.fabs(lag), ca.sign(w[3:6]) * ca.sqrt(ca.fabs(w[3:6]) / g)
    name = f"{'linear' if gain is None else 'valve'}_lag_{int(round(tau * 1e6))}us"
    ode = ca.Function(f"{name}_ode", [x, w, w_rate, p],
                      [ca.vertcat(plant(x[:12], w[:3], w_rate[:3], force, p), (target - lag) / tau)])
    outputs = ca.Function(f"{name}_out", [x, w, w_rate, p], [ca.densify(out(x[:12], w[:3], w_rate[:3], force, p))])
    return make_system(name, ode, outputs, 15, 6, SYMBOL_NAMES, RUNWAY_INPUT_NAMES + FORCE_INPUT_NAMES,
                       PLANT_OUTPUT_NAMES)


def test_the_lagged_prediction_model_is_the_lagged_plant(aircraft):
    """valve_lag τ = 4 ms: the lifted model's outputs at every 2-ms sample (the weighted bounce,
    pitch and roll accelerations by its filter states, the struts, the tyre forces), the demanded
    forces held over 10-ms intervals (a fixed sequence), equal CVODES on the plant with the linear
    force lag (the accelerations weighted by models.comfort.weight_signal, the ISO filters on the
    samples) within 1e-6 of each column's peak (measured ≤ 3e-9)."""
    tau, dt, steps = 0.004, SAMPLE_DT, 30
    law = M.MpcLaw(aircraft.vector(), CONTROL_DT, 3, MpcWeights(), limits(aircraft), sample_dt=dt, valve_lag=tau)
    model = law.model
    rng = np.random.default_rng(5)
    v = rng.uniform(-0.8, 0.8, (steps, 3))
    grid = TimeGrid(steps * CONTROL_DT, dt)
    history = B.ForceHistory(v * model.force_limit[None, :], CONTROL_DT)
    flat = PaperBumps(())
    result = simulate_sampled(lagged_plant(tau), history, flat.elevation, aircraft.vector(), grid, "cvodes")
    z, rows = np.zeros(model.n_z), []
    for k in range(steps):
        for i in range(model.m):
            rows.append(model.G[i] @ z + model.H[i] @ v[k] + model.c[i])
        z = model.A @ z + model.B @ v[k] + model.e
    predicted = np.array(rows)  # samples 0 … N − 1, OUTPUT_ROWS
    columns = result.columns
    measured = [C.weight_signal(name, np.asarray(columns[col], float), dt) * factor
                for _, name, col, factor in B.AXES]
    measured += [np.asarray(columns[f"strut_{g}"]) for g in GEARS]
    measured += [np.asarray(columns[f"tyre_force_{g}"]) for g in GEARS]
    for j, series in enumerate(measured):
        series = series[:predicted.shape[0]]
        scale = B.AXES[j][3] if j < 3 else 1.0
        peak = np.max(np.abs(series - series[0])) or 1.0
        assert np.max(np.abs(predicted[:, j] * scale - series)) <= 1e-6 * peak, B.OUTPUT_ROWS[j]


@pytest.mark.slow  # ~3 s: two closed loops of 100 steps on CVODES
def test_with_the_valve_lag_modelled_the_closed_loop_on_the_valve_plant_is_no_worse(aircraft):
    """The servo valve of models/actuator.py (the default 4 ms lag, G giving 25 % of the static
    strut load at full valve) on the plant; the 30 mm bump under the left main, 1 s, horizon 0.15 s,
    force limit 25 %: the closed-loop objective (optimize.bound.objective_terms of the CVODES record,
    the acting force) with valve_lag = 4 ms in the prediction is at most that without (measured:
    0.2663 against 0.3043 (m/s²)², 12.5 % less); every step by the shortcut or HPIPM, none failed."""
    tau = 0.004
    load = aircraft.static_state()["strut_load"]
    system = lagged_plant(tau, default_servo_gain(load))
    runway = PaperBumps((TimedBump("left", 0.03, 0.1, 0.2),))
    grid = TimeGrid(1.0, 0.001)
    force = 0.25 * load
    scores = {}
    for lag in (0.0, tau):
        law = M.MpcLaw(aircraft.vector(), CONTROL_DT, 15, MpcWeights(strut=1.0), M.MpcLimits.of(aircraft, force),
                       sample_dt=SAMPLE_DT, valve_lag=lag)
        result = simulate_sampled(system, law, runway.elevation, aircraft.vector(), grid, "cvodes",
                                  breakpoints=runway.breakpoints())
        scores[lag] = B.objective_terms(result.columns, grid.output_dt, B.Weights(strut=1.0), force)["total"]
        assert law.record()["failed_solves"] == 0
    assert scores[tau] <= scores[0.0], scores
