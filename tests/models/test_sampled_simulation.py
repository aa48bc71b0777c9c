"""The sampled-controller seam (models.controllers.sampled, models.sampled_simulation): a law called
every Δt_c with the measured state, its output held. A constant force equals the continuous
simulation with that force (an independent System with the force in its parameter vector, and the
forced plant fed the force as an input to `simulate`); the loop equals a chain of one-interval
`simulate` calls; sampled state feedback converges to the continuous law at first order (the
zero-order hold); bad control intervals are refused; the fixed path builds one block per
(system, interval); the runway preview gives what each kind allows."""
import casadi as ca
import numpy as np
import pytest

from activegear.models.controllers.sampled import (FORCE_INPUT_NAMES, ConstantForce, RunwayPreview, SampledLaw,
                                                   SampledStateFeedback, forced_plant_system)
from activegear.models.controllers.law import make_system
from activegear.models.controllers.state_feedback import GAIN_PRESETS, state_feedback_parameter_vector, state_feedback_system
from activegear.models.errors import DivergenceError
from activegear.models.parameters import SYMBOL_NAMES
from activegear.models.plant import PLANT_OUTPUT_NAMES, plant_function, plant_output_function
from activegear.models.runway import GearTrack, PaperBumps, PhysicalBumps, PlacedBump, TimedBump
from activegear.models.sampled_simulation import control_steps, prepare_sampled, simulate_sampled
from activegear.models.simulation import System, TimeGrid, fixed_integrator, rk4_block, simulate

GEARS = ("nose", "left", "right")
BUMPS = PaperBumps(tuple(TimedBump(GEARS[g], h, s, d) for g, h, s, d in ((0, 0.04, 0.1, 0.4), (2, 0.06, 0.3, 0.4))))
FORCE = np.array([2e3, -1e3, 1.5e3])  # N, + extends the strut
GRID = TimeGrid(1.0, 0.001)
STATE_COLUMNS = ("bounce", "pitch", "roll", "wheel_nose", "wheel_left", "wheel_right",
                 "strut_nose", "strut_left", "strut_right")


def constant_force_system(with_state: bool = False) -> System:
    """An independent construction: the plant with a constant force taken from the parameter
    vector [plant symbols, F (3)], the runway its only input; `with_state`: the state x (12) as
    further outputs `state_0` … `state_11`."""
    plant, out = plant_function("consistent"), plant_output_function("consistent")
    x, w, w_rate = ca.SX.sym("x", 12), ca.SX.sym("w", 3), ca.SX.sym("w_rate", 3)
    p = ca.SX.sym("p", len(SYMBOL_NAMES) + 3)
    p_plant, force = p[:len(SYMBOL_NAMES)], p[len(SYMBOL_NAMES):]
    y = out(x, w, w_rate, force, p_plant)
    names = PLANT_OUTPUT_NAMES + (tuple(f"state_{i}" for i in range(12)) if with_state else ())
    name = "test_constant_force" + ("_state" if with_state else "")
    ode = ca.Function(f"{name}_ode", [x, w, w_rate, p], [plant(x, w, w_rate, force, p_plant)])
    outputs = ca.Function(f"{name}_outputs", [x, w, w_rate, p], [ca.densify(ca.vertcat(y, x) if with_state else y)])
    return make_system(name, ode, outputs, 12, 3, SYMBOL_NAMES + tuple(f"F_{g}" for g in GEARS),
                       ("ug_nose", "ug_left", "ug_right"), names)


def worst(result, reference, columns=None):
    """(column, largest |result − reference| over it in units of its peak) of the worst column."""
    columns = columns or [c for c in reference.columns if np.max(np.abs(reference[c])) > 0]
    errors = {c: np.max(np.abs(result[c] - reference[c])) / np.max(np.abs(reference[c])) for c in columns}
    column = max(errors, key=errors.get)
    return column, errors[column]


def control_instants(grid, control_dt):
    return np.arange(control_steps(control_dt, grid), grid.n_intervals, control_steps(control_dt, grid)) * grid.output_dt


@pytest.mark.parametrize("grid, control_dt", [(GRID, 0.004), (TimeGrid(0.25, 0.001), 0.004)], ids=["whole", "remainder"])
@pytest.mark.parametrize("integrator", ["cvodes", "fixed"])
def test_a_constant_force_equals_the_continuous_simulation_with_that_force(fokker, integrator, grid, control_dt):
    """ConstantForce held every 4 ms equals, in every column (in units of its peak):
    - the independent constant-force System, F in its parameters: ≤ 1e-12 (measured 0.0 on both
      paths; CVODES restarting at the same instants, the control instants among them);
    - the forced plant with F fed to `simulate` as an input (its cubic: c0 = F, and c1 … c3 not
      exactly 0 but ≈ 4e-15·F from the cubic fit's rounding): fixed path ≤ 1e-12 (measured
      1.2e-14); CVODES ≤ 1e-8 (measured 8.0e-10, pitch/roll_acc: CVODES at reltol 1e-10 turns the
      1e-15 perturbation into ≤ 3e-9 of peak in the accelerations for other forces; restarting only
      at the runway's breakpoints changes its record by 1.3e-8 (1 s) and 1.8e-8 (0.25 s), as much
      as it changes the continuous run's).
    "remainder": 0.25 s is 62 intervals of 4 ms and one of 2 ms (the fixed path pads its block)."""
    system, p = forced_plant_system(), fokker.vector()
    restarts = np.concatenate([BUMPS.breakpoints(), control_instants(grid, control_dt)])
    sampled = simulate_sampled(system, ConstantForce(FORCE, control_dt), BUMPS.elevation, p, grid, integrator,
                               jit=False, breakpoints=BUMPS.breakpoints())
    independent = simulate(constant_force_system(), BUMPS.elevation, np.concatenate([p, FORCE]), grid, integrator,
                           jit=False, breakpoints=restarts)
    column, error = worst(sampled, independent)
    assert error <= 1e-12, (column, error)
    as_input = simulate(system, lambda t: np.hstack([BUMPS.elevation(t), np.tile(FORCE, (np.size(t), 1))]), p, grid,
                        integrator, jit=False, breakpoints=restarts)
    column, error = worst(sampled, as_input)
    assert error <= (1e-12 if integrator == "fixed" else 1e-8), (column, error)
    for i, g in enumerate(GEARS):  # the held force is a column, named as every law's force
        np.testing.assert_array_equal(sampled[f"force_{g}"], FORCE[i])
    steps = control_steps(control_dt, grid)
    assert sampled.solver["law_calls"] == -(-grid.n_intervals // steps)
    assert sampled.solver["control_dt"] == pytest.approx(control_dt) and sampled.solver["control_steps"] == steps
    assert sampled.solver["law_wall_s"] >= 0 and sampled.solver["preview"] == "none"


@pytest.mark.slow
def test_a_jit_compiled_fixed_path_equals_the_continuous_one(fokker):
    """The same with the compiled RK4 blocks (one for the control interval, one for the record's
    continuous run; a few seconds each to compile): ≤ 1e-12 of peak."""
    system, p, control_dt = forced_plant_system(), fokker.vector(), 0.004
    sampled = simulate_sampled(system, ConstantForce(FORCE, control_dt), BUMPS.elevation, p, GRID, "fixed", jit=True)
    independent = simulate(constant_force_system(), BUMPS.elevation, np.concatenate([p, FORCE]), GRID, "fixed", jit=True)
    column, error = worst(sampled, independent)
    assert error <= 1e-12, (column, error)
    assert sampled.solver["jit"] in (True, False)


def test_the_loop_is_a_chain_of_one_interval_simulations(fokker):
    """Sampled state feedback over 0.1 s (25 intervals of 4 ms) equals a hand-made loop: from the
    state at t_k, F_k = −K x_k, one `simulate` of the constant-force System over [t_k, t_k + Δt_c]
    on the runway shifted by t_k: every column within 1e-12 of its peak (fixed path)."""
    gain, control_dt, grid = GAIN_PRESETS["skyhook"](fokker), 0.004, TimeGrid(0.1, 0.001)
    sampled = simulate_sampled(forced_plant_system(), SampledStateFeedback(gain, control_dt), BUMPS.elevation,
                               fokker.vector(), grid, "fixed", jit=False)
    interval, steps = TimeGrid(control_dt, grid.output_dt), control_steps(control_dt, grid)
    x, pieces = np.zeros(12), []
    for k0 in range(0, grid.n_intervals, steps):
        t_k = k0 * grid.output_dt
        force = -gain @ x
        piece = simulate(constant_force_system(with_state=True), lambda t, t_k=t_k: BUMPS.elevation(t + t_k),
                         np.concatenate([fokker.vector(), force]), interval, "fixed", jit=False)
        pieces.append(piece)
        x = np.array([piece[f"state_{i}"][-1] for i in range(12)])
    for column in STATE_COLUMNS + ("bounce_acc", "force_nose", "force_left", "force_right"):
        chain = np.concatenate([piece[column][:-1] for piece in pieces] + [pieces[-1][column][-1:]])
        peak = np.max(np.abs(chain))
        assert np.max(np.abs(sampled[column] - chain)) <= 1e-12 * peak, column
    assert sampled.solver["law_calls"] == 25


@pytest.mark.parametrize("integrator", ["fixed", pytest.param("cvodes", marks=pytest.mark.slow)])
def test_b_sampled_state_feedback_converges_to_the_continuous_law_at_first_order(fokker, integrator):
    """F_k = −K x(t_k) held (K: the `skyhook` preset) at Δt_c = 8, 4, 2, 1 × 1 ms over the bump
    runway, against the continuous F = −K x System on the same path: the worst state column
    (displacements and struts, in units of its peak) falls as Δt_c¹. Measured (cvodes, fixed the
    same to 3 digits): 3.0e-2, 1.5e-2, 7.7e-3, 3.9e-3; fitted order 0.99 (successive 1.00, 0.99,
    0.99). The accelerations and the force converge faster at the output times (at Δt_c = 1 step
    every output time is a control instant), so they are not in the fit."""
    gain = GAIN_PRESETS["skyhook"](fokker)
    continuous = simulate(state_feedback_system(), BUMPS.elevation, state_feedback_parameter_vector(fokker, gain), GRID,
                          integrator, jit=False, breakpoints=BUMPS.breakpoints())
    factors = np.array([8, 4, 2, 1])
    errors = []
    for m in factors:
        sampled = simulate_sampled(forced_plant_system(), SampledStateFeedback(gain, m * GRID.output_dt), BUMPS.elevation,
                                   fokker.vector(), GRID, integrator, jit=False, breakpoints=BUMPS.breakpoints())
        errors.append(worst(sampled, continuous, STATE_COLUMNS)[1])
    errors = np.array(errors)
    order = np.polyfit(np.log(factors * GRID.output_dt), np.log(errors), 1)[0]
    successive = np.log2(errors[:-1] / errors[1:])
    assert 0.9 <= order <= 1.1, (order, errors)
    assert np.all((successive > 0.9) & (successive < 1.1)), successive
    assert errors[-1] < 5e-3  # and small: the 1-ms hold is within 0.5 % of the continuous law


@pytest.mark.parametrize("control_dt, message", [
    (0.0015, "not a multiple of the output step 0.001 s (1.5 steps): take e.g. 0.001 s or 0.002 s"),
    (0.0, "must be positive"), (-0.004, "must be positive"), (np.nan, "must be positive"), (np.inf, "must be positive"),
    ("fast", "must be a number"), (0.3, "longer than the run (0.25 s)"), (0.0004, "not a multiple"),
])
def test_c_a_bad_control_interval_is_refused(fokker, control_dt, message):
    grid = TimeGrid(0.25, 0.001)
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)").replace(".", r"\.")):
        control_steps(control_dt, grid)
    with pytest.raises(ValueError, match="control interval"):
        simulate_sampled(forced_plant_system(), ConstantForce(FORCE, control_dt), BUMPS.elevation, fokker.vector(), grid,
                         jit=False)


def test_c_control_intervals_within_the_tolerance_are_whole_steps():
    grid = TimeGrid(0.25, 0.001)
    assert control_steps(0.003 * (1 + 5e-10), grid) == 3
    assert control_steps(0.25, grid) == 250  # the whole run is one interval
    with pytest.raises(ValueError, match="not a multiple"):
        control_steps(0.003 * (1 + 1e-8), grid)


def test_c_other_bad_settings_are_refused(fokker):
    grid, p, system = TimeGrid(0.02, 0.001), fokker.vector(), forced_plant_system()
    law = ConstantForce(FORCE, 0.004)
    with pytest.raises(ValueError, match="signal"):  # the force columns are the law's, not the signal's
        simulate_sampled(system, law, lambda t: np.zeros((np.size(t), 6)), p, grid, jit=False)
    with pytest.raises(ValueError, match="wheelbase.*delay"):
        simulate_sampled(system, law, BUMPS.elevation, p, grid, jit=False, preview="wheelbase")
    with pytest.raises(ValueError, match="preview must be one of"):
        simulate_sampled(system, law, BUMPS.elevation, p, grid, jit=False, preview="some")
    with pytest.raises(ValueError, match="integrator"):
        simulate_sampled(system, law, BUMPS.elevation, p, grid, "euler")
    with pytest.raises(ValueError, match="must output 3 values"):
        simulate_sampled(system, _Recording(0.004, output=np.zeros(2)), BUMPS.elevation, p, grid, jit=False)
    with pytest.raises(ValueError, match="K must be 3 × 12"):
        SampledStateFeedback(np.zeros((3, 6)), 0.004)


def test_d_the_fixed_path_builds_one_block_per_system_and_interval(fokker):
    """Builder caches, not timings: a run of 7 control intervals of 7 ms and a shorter last one
    (50 ms) builds exactly one fixed_integrator (the interval's, on its TimeGrid) and at most one
    RK4 block; a second run with another law and another runway of the same interval builds
    nothing; a run at another interval builds one more. (max_step 1e-4 keeps these keys unique to
    this test.)"""
    system, grid, step = forced_plant_system(), TimeGrid(0.05, 0.001), 1e-4
    before = fixed_integrator.cache_info().misses, rk4_block.cache_info().misses
    first = simulate_sampled(system, ConstantForce(FORCE, 0.007), BUMPS.elevation, fokker.vector(), grid, "fixed",
                             max_step=step, jit=False)
    after = fixed_integrator.cache_info().misses, rk4_block.cache_info().misses
    assert after[0] - before[0] == 1 and after[1] - before[1] <= 1
    assert first.solver["law_calls"] == 8 and first.solver["build_s"] > 0 and first.solver["step_s"] == pytest.approx(1e-4)
    other = PhysicalBumps((PlacedBump(0.5, 1.0, 0.01),), GearTrack(20.0, 9.7))
    again = simulate_sampled(system, SampledStateFeedback(GAIN_PRESETS["skyhook"](fokker), 0.007), other.elevation,
                             fokker.vector(), grid, "fixed", max_step=step, jit=False)
    assert (fixed_integrator.cache_info().misses, rk4_block.cache_info().misses) == after
    assert again.solver["build_s"] == 0.0
    assert prepare_sampled(system, grid, 0.007, "fixed", step, False) == 0.0
    simulate_sampled(system, ConstantForce(FORCE, 0.005), BUMPS.elevation, fokker.vector(), grid, "fixed",
                     max_step=step, jit=False)
    assert fixed_integrator.cache_info().misses == after[0] + 1


class _Recording:
    """A sampled law that records its calls (t, x, the preview at a few times) and outputs a
    given force; `start` counts its calls."""

    def __init__(self, control_dt, preview="none", output=np.zeros(3), ahead=(0.0, 0.05, 0.2)):
        self.control_dt, self.preview, self.n_outputs = control_dt, preview, 3
        self.output, self.ahead, self.calls, self.starts = output, np.asarray(ahead), [], 0

    def start(self, t0, x0, parameters):
        self.starts += 1

    def __call__(self, t, x, preview):
        self.calls.append((t, x, preview.measured, preview(t + self.ahead)))
        return self.output


def test_the_law_sees_the_time_the_state_and_the_preview_it_is_allowed(fokker):
    """A law is called at t_k = 0, Δt_c, … with x(t_k) (the record's state there: its bounce is
    the record's) and the runway preview of its kind; `start` once. On a one-track runway (physical
    full-width bumps: each main meets the nose's input (a + b)/V later) `wheelbase` is exact up to
    the delay ahead, `full` exact everywhere, `none` the measured value held."""
    track = GearTrack(20.0, 9.7)  # mains 0.485 s behind the nose
    runway = PhysicalBumps((PlacedBump(1.0, 4.0, 0.02), PlacedBump(8.0, 3.0, 0.03)), track)
    grid, control_dt = TimeGrid(1.0, 0.002), 0.02
    for kind in ("none", "wheelbase", "full"):
        law = _Recording(control_dt, kind)
        result = simulate_sampled(forced_plant_system(), law, runway.elevation, fokker.vector(), grid, jit=False,
                                  breakpoints=runway.breakpoints(), main_delay=track.main_delay)
        assert law.starts == 1 and len(law.calls) == 50 and result.solver["preview"] == kind
        for j, (t, x, measured, ahead) in enumerate(law.calls):
            assert t == pytest.approx(j * control_dt)
            assert x[0] == result["bounce"][10 * j]
            np.testing.assert_array_equal(measured, runway.elevation(np.array([t]))[0])
            truth = runway.elevation(np.minimum(t + law.ahead, grid.duration))
            if kind == "none":
                np.testing.assert_array_equal(ahead, np.tile(measured, (3, 1)))
            elif kind == "full":
                np.testing.assert_allclose(ahead, truth, rtol=0, atol=1e-15)
            else:
                np.testing.assert_array_equal(ahead[:, 0], measured[0])  # the nose: held
                exact = (t + law.ahead >= track.main_delay)  # the nose has rolled over it (≤ delay ahead)
                truth = runway.elevation(t + law.ahead)  # not held at the record's end: the nose saw it
                np.testing.assert_allclose(ahead[exact, 1:], truth[exact, 1:], rtol=0, atol=1e-15)
                np.testing.assert_array_equal(ahead[~exact, 1:], np.tile(measured[1:], (np.sum(~exact), 1)))


def test_a_wheelbase_preview_beyond_the_delay_holds_the_last_point_the_nose_saw():
    signal = PhysicalBumps((PlacedBump(1.0, 4.0, 0.02),), GearTrack(20.0, 9.7)).elevation
    t = 0.6
    view = RunwayPreview("wheelbase", t, signal(np.array([t]))[0], signal, 0.485, 1.0)
    ahead = view(np.array([t, t + 0.4, t + 0.485, t + 0.6, t + 2.0]))
    np.testing.assert_allclose(ahead[:3, 1], signal(np.array([t, t + 0.4, t + 0.485]) - 0.485)[:, 0], atol=1e-15)
    np.testing.assert_array_equal(ahead[3:, 1], signal(np.array([t]))[0, 0])  # beyond: the nose's value at t
    with pytest.raises(ValueError, match="covers t ≥ 0.6 s only"):
        view(np.array([0.5]))


def test_a_diverging_sampled_loop_is_a_divergence_not_a_record(fokker):
    """Sky-hook with its sign reversed and 1e3 times its gain, held every 10 ms: the sampled loop
    explodes; the run fails with DivergenceError at a time within the record, and a law that
    returns nan fails at its call."""
    gain = -1e3 * GAIN_PRESETS["skyhook"](fokker)
    grid = TimeGrid(1.0, 0.002)
    for integrator in ("cvodes", "fixed"):
        with pytest.raises(DivergenceError) as info:
            simulate_sampled(forced_plant_system(), SampledStateFeedback(gain, 0.01), BUMPS.elevation, fokker.vector(),
                             grid, integrator, jit=False, breakpoints=BUMPS.breakpoints())
        assert 0 < info.value.time_s <= 1.0
    with pytest.raises(DivergenceError, match="not finite") as info:
        simulate_sampled(forced_plant_system(), _Recording(0.01, output=np.full(3, np.nan)), BUMPS.elevation,
                         fokker.vector(), grid, jit=False)
    assert info.value.time_s == 0.0


def test_the_laws_are_sampled_laws_and_the_forced_plant_names_its_inputs(fokker):
    for law in (ConstantForce(1e3, 0.004), SampledStateFeedback(np.zeros((3, 12)), 0.004)):
        assert isinstance(law, SampledLaw) and law.n_outputs == 3 and law.preview == "none"
    assert ConstantForce(1e3, 0.004).force == (1e3, 1e3, 1e3)
    system = forced_plant_system()
    assert system.input_names[3:] == FORCE_INPUT_NAMES == ("force_nose", "force_left", "force_right")
    assert set(FORCE_INPUT_NAMES) <= set(system.output_names)
    assert system.n_parameters == len(SYMBOL_NAMES)
    if hasattr(system, "parameter_names"):
        assert tuple(system.parameter_names) == SYMBOL_NAMES
    x = np.random.default_rng(1).normal(size=12)
    # K @ x (BLAS) against x.sum() (pairwise): each within 12·eps·Σ|x| = 12·eps·2.3|Σx| ≈ 6e-15 relative.
    np.testing.assert_allclose(SampledStateFeedback(np.ones((3, 12)), 0.004)(0.0, x, None), -np.full(3, x.sum()), rtol=1e-14)
