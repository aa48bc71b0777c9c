"""The costs of the LQR, the MPC and the optimal-control bound weigh what their weights name
(issue 19, item 4). Every other test uses equal bounce/pitch/roll weights, so a pitch weight acting
on the roll row, a dropped strut weight or a force weight missing its per-sample factor would pass
them; here the weights are unequal (and one at a time) and each cost is held against one assembled
by hand from an independent record:

- the record: tests/oracle.py's plant (M, C, K, B_a written from the model's specification) with
  the forces held over each control interval, discretised here by SciPy's matrix exponential
  (exact for a held force on flat ground), its outputs by oracle_outputs;
- the cost: per output sample w_z·(a_wz)² + w_θ·(0.40·a_wθ)² + w_φ·(0.63·a_wφ)² + w_s·Σ_g s_g²
  + w_F·Σ_g (F_g/F_max,g)² (+ w_Ḟ·Σ_g (Δv_g)² for the MPC/LQR), a_w the accelerations through
  ISO 2631-1's Wk (bounce) and We (pitch, roll) by models.comfort.weight_signal (the SOS filter,
  not the QP's filter states), 0.40 and 0.63 m/rad ISO 2631-1's seated pitch and roll factors;
  summed over the samples (LQR/MPC stage cost) or averaged over the record's N + 1 (the bound).

The MPC is held to the bound (full preview over the record: one QP), and the shortcut of the MPC
(optimize.mpc._shortcut) to the soft rows its plan must keep.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from activegear.models import comfort as C
from activegear.models.controllers.sampled import RunwayPreview
from activegear.models.parameters import GEARS, GRAVITY, load_parameters
from activegear.models.runway import PaperBumps, TimedBump
from activegear.models.simulation import TimeGrid
from activegear.optimize import bound as B
from activegear.optimize import lqr as L
from activegear.optimize import mpc as M
from tests.oracle import _model, oracle_outputs

SAMPLE_DT = 0.002  # s
CONTROL_DT = 0.01  # s: m = 5 samples per control interval
M_SAMPLES = 5
# ISO 2631-1 (1997), seated person: the rotational accelerations (rad/s²) count as translations by
# these multiplying factors (m/rad; pitch 0.40, roll 0.63). The weighting of each axis: Wk vertical,
# We rotational.
AXES = (("bounce", "Wk", "bounce_acc", 1.0), ("pitch", "We", "pitch_acc", 0.40), ("roll", "We", "roll_acc", 0.63))
# Both sides of every cost comparison below are exact for the case (a matrix exponential of the same
# linear plant with the force held; the same ISO filter as state-space recursion and as SOS
# sections): they differ by round-off, measured ≤ 4e-13 relative. The tolerance is a margin of
# 2500× over that, and far below what a mutated weight changes in the set that weighs it (≥ 10 %).
EXACT_RTOL = 1e-9

WEIGHT_SETS = {  # (bounce, pitch, roll, strut, force): one term at a time, then all of them unequal
    "bounce_only": (1.0, 0.0, 0.0, 0.0, 1e-9),
    "pitch_only": (0.0, 1.0, 0.0, 0.0, 1e-9),
    "roll_only": (0.0, 0.0, 1.0, 0.0, 1e-9),
    "strut_only": (0.0, 0.0, 0.0, 1.0, 1e-9),
    "force_only": (0.0, 0.0, 0.0, 0.0, 1.0),
    "mixed": (0.5, 3.0, 0.2, 10.0, 1e-2),
}


@pytest.fixture(scope="module")
def aircraft():
    return load_parameters("fokker_paper")


def displaced():
    """A state off equilibrium that excites all three body axes, pitch and roll unequally: bounce
    rate 10 mm/s, pitch 2 mrad and 10 mrad/s, roll −4 mrad and −20 mrad/s."""
    x0 = np.zeros(12)
    x0[1], x0[2], x0[6], x0[7], x0[8] = 0.002, -0.004, 0.01, 0.01, -0.02
    return x0


def oracle_record(values, x0, held, dt):
    """The oracle plant from x0 on flat ground with the force held[k] (N, 3) over sample interval
    k (and acting at sample k): its exact zero-order-hold map by scipy's expm, outputs at every
    sample (oracle_outputs) plus the total tyre force (static tyre load + kt·δ + ct·δ̇)."""
    model = _model(values)
    b = np.zeros((12, 3))
    b[6:] = model["inv_mass"][:, None] * model["B_a"]
    aug = np.zeros((15, 15))
    aug[:12, :12], aug[:12, 12:] = model["A"] * dt, b * dt
    e = sla.expm(aug)
    phi, gamma = e[:12, :12], e[:12, 12:]
    held = np.asarray(held, float)
    x = np.zeros((len(held), 12))
    x[0] = x0
    for k in range(len(held) - 1):
        x[k + 1] = phi @ x[k] + gamma @ held[k]
    t = np.arange(len(held)) * dt
    out = oracle_outputs(values, PaperBumps(()), t, x, force=lambda tt: held[int(round(tt / dt))])
    v = values
    weight = v["M"] * GRAVITY  # the static loads by the moment balance about the CG (docs/model.md §2.4)
    strut_load = np.array([weight * v["b"], weight * v["a"] * v["e"] / (v["d"] + v["e"]),
                           weight * v["a"] * v["d"] / (v["d"] + v["e"])]) / (v["a"] + v["b"])
    for i, g in enumerate(GEARS):  # the wheel's state: q[3 + i], its rate x[9 + i]; flat ground
        static = strut_load[i] + GRAVITY * v[f"m{i + 1}"]
        out[f"tyre_force_{g}"] = static + v[f"kt{i + 1}"] * out[f"tyre_compression_{g}"] - v[f"ct{i + 1}"] * x[:, 9 + i]
    return out


def hand_cost(out, dt, force_limit, weights) -> np.ndarray:
    """The cost integrand at every sample of a record (module docstring), weights (bounce, pitch,
    roll, strut, force)."""
    w_z, w_p, w_r, w_s, w_f = weights
    per_sample = np.zeros(len(out["t"]))
    for w, (_, name, column, factor) in zip((w_z, w_p, w_r), AXES):
        per_sample += w * (factor * C.weight_signal(name, np.asarray(out[column]), dt)) ** 2
    per_sample += w_s * sum(np.square(out[f"strut_{g}"]) for g in GEARS)
    per_sample += w_f * sum(np.square(out[f"force_{g}"] / force_limit[i]) for i, g in enumerate(GEARS))
    return per_sample


# -- the LQR (and the MPC's stage cost: the same matrices) ------------------------------------------------------------
@pytest.mark.parametrize("name", list(WEIGHT_SETS))
def test_the_lqr_stage_cost_is_the_hand_assembled_cost(aircraft, name):
    """optimize.lqr.extended_cost's ℓ = z̃ᵀQz̃ + 2z̃ᵀNv + vᵀRv summed along a fixed force sequence
    (20 intervals of 10 ms, random forces to half the limit, all gears, the force-rate weight on
    in `mixed`) from a displaced state equals the hand-assembled sum over the record's 100 samples
    of the oracle's outputs (EXACT_RTOL). Weights one term at a time: the weight named pitch acts on
    the pitch acceleration × 0.40 through We, the strut weight on the struts, the force weight on
    every sample of the interval (m per interval)."""
    weights = WEIGHT_SETS[name]
    force_rate = 0.1 if name == "mixed" else 0.0
    limit = 0.25 * aircraft.static_state()["strut_load"]
    model = L.lifted_step(aircraft.vector(), SAMPLE_DT, M_SAMPLES, limit)
    cost = L.extended_cost(model, L.MpcWeights(*weights, force_rate=force_rate))
    v = np.random.default_rng(7).uniform(-0.5, 0.5, (20, 3))
    z = np.zeros(model.n_z + 3)  # the filters at rest, the previous force 0
    z[:12] = displaced()
    total = 0.0
    for vk in v:
        total += z @ cost["Q"] @ z + 2 * z @ cost["N"] @ vk + vk @ cost["R"] @ vk
        z = cost["A"] @ z + cost["B"] @ vk
    held = np.repeat(v * limit[None, :], M_SAMPLES, axis=0)
    out = oracle_record(aircraft.values, displaced(), held, SAMPLE_DT)
    steps = np.diff(np.vstack([np.zeros(3), v]), axis=0)  # v_k − v_{k−1}, seen at each sample of interval k
    expected = float(np.sum(hand_cost(out, SAMPLE_DT, limit, weights))
                     + force_rate * M_SAMPLES * np.sum(np.square(steps)))
    assert expected > 0
    assert abs(total - expected) <= EXACT_RTOL * expected, (total, expected)


# -- the bound ------------------------------------------------------------------------------------------------------
# HPIPM stops with every residual ≤ 1e-10 (optimize.bound.HPIPM_OPTIONS), on a QP scaled so that its
# gradient and multipliers are of order one: the objective at its iterate is then within about
# 1e-10 per residual component (~300 here: 204 variables, 76 dynamics rows) of the cost of its forces,
# 3e-8 against a summed objective ≥ 0.0145 (pitch_only: 151 samples × 9.6e-5), 2e-6 relative. The
# tolerance is 5× that (measured ≤ 4.5e-13); a swapped or dropped weight changes the objective ≥ 10 %.
BOUND_RTOL = 1e-5


@pytest.mark.parametrize("name", ["pitch_only", "roll_only", "mixed"])
def test_the_bound_objective_is_the_hand_assembled_cost_of_its_forces(aircraft, name):
    """optimize.bound on a flat runway from a displaced state (0.3 s, 10-ms control intervals of
    2-ms samples): the QP's optimal objective equals the hand-assembled mean over the N + 1 samples
    of the oracle's record of its forces (the final sample holding the last force, as the
    simulator), BOUND_RTOL; objective_terms scores that record the same, and predicted_objective
    the forces on the QP's model (EXACT_RTOL)."""
    weights = WEIGHT_SETS[name]
    grid = TimeGrid(0.3, SAMPLE_DT)
    limit = 0.25 * aircraft.static_state()["strut_load"]
    qp = B.transcribe(aircraft.vector(), np.zeros((12, grid.n_intervals)), grid, CONTROL_DT, displaced(),
                      B.Weights(*weights), B.Limits.of(limit, aircraft))
    solution = B.solve(qp)
    assert solution.solver["success"]
    held = np.repeat(solution.forces, M_SAMPLES, axis=0)
    held = np.vstack([held, held[-1:]])
    out = oracle_record(aircraft.values, displaced(), held, SAMPLE_DT)
    expected = float(np.mean(hand_cost(out, SAMPLE_DT, limit, weights)))
    assert abs(solution.objective - expected) <= BOUND_RTOL * expected, (solution.objective, expected)
    scored = B.objective_terms(out, SAMPLE_DT, B.Weights(*weights), limit)["total"]
    assert abs(scored - expected) <= EXACT_RTOL * expected
    predicted = B.predicted_objective(qp, solution.forces)["total"]  # on the QP's model, by its filter states
    assert abs(predicted - expected) <= EXACT_RTOL * expected


# -- the MPC with full preview over the record: the bound, with unequal weights ---------------------------------------
def hpipm_force_tolerance(law, bound_qp) -> float:
    """An error estimate of the bound's forces (units of F_max) from HPIPM's stated stationarity
    tolerance (res_g_max = 1e-10, ∞-norm per row): the reduced gradient is Zᵀr with Z = [∂z/∂u; I]
    the dynamics' null space (‖∂z/∂u‖ ≤ ‖S‖, S the MPC's condensed state map of the same plant), so
    ‖δu‖ ≤ ‖H_c⁻¹‖·(1 + ‖S‖)·√n·1e-10 (H_c the condensed Hessian of the same QP; a face of the box
    only shrinks ‖H⁻¹‖). A margin of 10 on it covers the complementarity tolerance at the active
    bounds. The MPC's plan itself is exact (the shortcut's KKT certificate) to round-off."""
    condensed = law.qp.parts["condensed"]
    h_inv = np.linalg.norm(condensed["H_inv"], 2)
    s = np.linalg.norm(condensed["S_flat"], 2)
    return 10 * h_inv * (1 + s) * np.sqrt(bound_qp.n_variables) * B.HPIPM_OPTIONS["res_g_max"]


def test_the_full_preview_mpc_is_the_bound_with_unequal_weights(aircraft):
    """A 30 mm bump under the left main (it excites pitch and roll), 0.3 s, weights bounce 0.5,
    pitch 3, roll 0.2, strut 10, force 1e-2, force limit 25 % of the static strut load (active at
    some samples): the MPC's first plan with the horizon the record, full preview and
    terminal='sample' is the bound's force history within hpipm_force_tolerance (3.1e-7 of F_max;
    measured 2.7e-9), no slack used.
    The bound with pitch and roll weights swapped lies far outside that tolerance (measured: 1.0 of
    F_max apart; the comparison sees a swap), and the bound itself is held to the hand-assembled
    cost above."""
    duration = 0.3
    grid = TimeGrid(duration, SAMPLE_DT)
    runway = PaperBumps((TimedBump("left", 0.03, 0.05, 0.2),))
    limit = 0.25 * aircraft.static_state()["strut_load"]
    limits = B.Limits.of(limit, aircraft)
    weights = WEIGHT_SETS["mixed"]
    swapped = (weights[0], weights[2], weights[1], *weights[3:])
    coeffs = B.runway_cubics(grid, runway)

    def bound(w):
        qp = B.transcribe(aircraft.vector(), coeffs, grid, CONTROL_DT, np.zeros(12), B.Weights(*w), limits)
        solution = B.solve(qp)
        assert solution.solver["success"]
        return qp, solution.forces / limit[None, :]

    qp, v_bound = bound(weights)
    n = int(round(duration / CONTROL_DT))
    law = M.MpcLaw(aircraft.vector(), CONTROL_DT, n, L.MpcWeights(*weights),
                   M.MpcLimits(limits.force, limits.extension, limits.compression), sample_dt=SAMPLE_DT,
                   preview="full", terminal="sample")
    law.start(0.0, np.zeros(12), None)
    preview = RunwayPreview("full", 0.0, runway.elevation(np.zeros(1))[0], runway.elevation, end=duration)
    x, outcome = M._solve(law, law.state_estimate(np.zeros(12)), law.runway_stages(0.0, preview))
    assert outcome != "failed"
    stages = x[:n * law.qp.stride].reshape(n, law.qp.stride)
    v_mpc, slack = stages[:, law.qp.nx:law.qp.nx + 3], stages[:, law.qp.nx + 3:]
    tolerance = hpipm_force_tolerance(law, qp)
    assert tolerance < 1e-5  # the estimate is tight enough to mean something
    assert np.max(np.abs(v_mpc - v_bound)) <= tolerance
    assert np.max(slack) <= 1e-9
    at_bound = np.abs(v_bound) >= 1 - 1e-6
    assert at_bound.any() and not at_bound.all()  # some forces free: the weights shape them
    _, v_swapped = bound(swapped)
    assert np.max(np.abs(v_swapped - v_bound)) > 1e3 * tolerance


# -- the MPC's shortcut never takes a plan that breaks a soft row ---------------------------------------------------
SHORTCUT_CASES = {  # (bounce rate m/s, extension m, compression m, least tyre force as a fraction of the nose's static)
    "compression": (-0.1, None, 0.0025, 0.0),
    "extension": (0.1, 0.003, None, 0.0),
    "tyre": (0.1, None, None, 0.98),
}


@pytest.mark.parametrize("case", list(SHORTCUT_CASES))
def test_the_shortcut_is_not_taken_when_the_unconstrained_plan_breaks_a_soft_row(aircraft, case):
    """The body moving at 0.1 m/s on flat ground, the force limit the static strut load (the
    unconstrained plan stays inside it), horizon 10 × 10 ms, terminal cost the LQR's P: the
    unconstrained plan is the LQR closed loop (computed here by the Riccati gain on the lifted
    model), and on the oracle it breaks a soft row — the compression travel cut to 2.5 mm, the
    extension to 3 mm, or the least tyre force 98 % of the nose's static tyre load — by a
    margin. The law's step must not return it: the QP solver takes the step (outcome 'solved') and
    on the oracle's record of its plan every constrained sample (all but the current one) keeps
    its row, slack counted (−comp − σ·travel ≤ s ≤ ext + σ·travel, tyre ≥ min − σ·static load), to
    1e-8 of the row's scale: HPIPM's 1e-10 row tolerance on the scaled rows with a margin of 100."""
    rate, extension, compression, tyre_fraction = SHORTCUT_CASES[case]
    load = aircraft.static_state()["strut_load"]
    travel = aircraft.strut_travel()
    ext = np.full(3, extension) if extension else travel["extension"]
    comp = np.full(3, compression) if compression else travel["compression"]
    tyre_static = aircraft.static_state()["tyre_load"]
    least = tyre_fraction * tyre_static[0]
    limits = M.MpcLimits(tuple(load), tuple(ext), tuple(comp), tyre_force_min=least)
    horizon = 10
    law = M.MpcLaw(aircraft.vector(), CONTROL_DT, horizon, L.MpcWeights(strut=1.0), limits, sample_dt=SAMPLE_DT)
    x0 = np.zeros(12)
    x0[6] = rate
    z = law.state_estimate(x0)
    model = law.model

    def rows(v):
        """The constrained samples of the oracle's record of a plan v (horizon × 3, units of F_max)."""
        out = oracle_record(aircraft.values, x0, np.repeat(v * model.force_limit[None, :], model.m, axis=0),
                            SAMPLE_DT)
        strut = np.column_stack([out[f"strut_{g}"] for g in GEARS])[1:]
        tyre = np.column_stack([out[f"tyre_force_{g}"] for g in GEARS])[1:]
        return strut, tyre

    # the unconstrained plan: the LQR closed loop on the lifted model (terminal P: the MPC's own optimum)
    zz, plan = z.copy(), []
    for _ in range(horizon):
        v = -law.anchor.K_scaled @ zz
        plan.append(v)
        zz = np.concatenate([model.A @ zz[:model.n_z] + model.B @ v + model.e, v])
    plan = np.array(plan)
    assert np.max(np.abs(plan)) < 1.0  # inside the force box: nothing but a soft row can bind
    strut, tyre = rows(plan)
    broken = {"compression": np.min(strut + comp) / np.max(comp), "extension": np.min(ext - strut) / np.max(ext),
              "tyre": np.min(tyre - least) / tyre_static[0]}
    assert broken[case] < -0.01, broken  # broken by over 1 % of its scale, 1e6 × the tolerance below

    x, outcome = M._solve(law, z, law.runway_stages(0.0, None))
    assert outcome in ("active_set", "solved")  # the condensed QP by the dual active-set method, or HPIPM
    qp = law.qp
    stages = x[:horizon * qp.stride].reshape(horizon, qp.stride)
    v, slack = stages[:, qp.nx:qp.nx + 3], stages[:, qp.nx + 3:]
    assert np.all(slack >= -1e-10)
    scale = np.maximum(ext, comp)
    sigma = np.repeat(slack, model.m, axis=0)[1:]  # the slack of each sample's stage
    strut, tyre = rows(v)
    assert np.all(strut >= -comp - sigma[:, :3] * scale - 1e-8 * scale)
    assert np.all(strut <= ext + sigma[:, :3] * scale + 1e-8 * scale)
    assert np.all(tyre >= least - sigma[:, 3:] * tyre_static - 1e-8 * tyre_static)
