"""Simulator: the two paths on random runways, CVODES restarts, the input representation, and the
spatial-step convergence of the random runway's RMS metrics."""
import numpy as np
import pytest

from activegear.models.metrics import record_metrics
from activegear.models.runway import GearTrack, RunwayInput
from activegear.models.runway_random import ShapingFilterRunway
from activegear.models.simulation import (CUBIC_FIT, DEFAULT_MAX_STEP, TimeGrid, grid_inputs, input_cubics, passive_system,
                               restart_pieces, simulate)

CONTRACT_COLUMNS = ("ug_nose", "ug_left", "ug_right", "bounce", "pitch", "roll", "bounce_acc", "pitch_acc",
                    "roll_acc", "wheel_nose", "wheel_left", "wheel_right", "strut_nose", "strut_left",
                    "strut_right", "force_nose", "force_left", "force_right")
WHEELBASE = 7.76 + 1.94


def worst_column_error(fast, reference, columns=CONTRACT_COLUMNS, floor=1e-8):
    """Largest |fast − reference| over each column, in units of the column's peak. Columns that are
    zero by symmetry (roll under `same`: CVODES leaves ~1e-10 of round-off, RK4 exact zeros; peak
    below `floor`) are compared absolutely instead."""
    errors = {}
    for c in columns:
        peak = np.max(np.abs(reference[c]))
        diff = np.max(np.abs(fast[c] - reference[c]))
        errors[c] = diff / peak if peak > floor else diff
    return max(errors, key=errors.get), errors


def class_e(speed, mapping, seed=1):
    return ShapingFilterRunway(sigma=0.032, track=GearTrack(speed, WHEELBASE), seed=seed, duration=10.0,
                               mapping=mapping)


@pytest.mark.slow
@pytest.mark.parametrize("mapping", ["same", "delayed", "independent"])
def test_fixed_matches_cvodes_on_the_paper_random_case(fokker, grid, mapping):
    """Class E at 5 m/s, the default step: every timeseries column within 1e-4 of its peak.
    Measured worst (seed 1) at 0.125 ms: independent 2.7e-5 (pitch_acc); see DEFAULT_MAX_STEP."""
    runway = class_e(5.0, mapping)
    ref = simulate(passive_system(), runway.elevation, fokker.vector(), grid, "cvodes",
                   breakpoints=runway.breakpoints())
    fast = simulate(passive_system(), runway.elevation, fokker.vector(), grid, "fixed")
    assert fast.solver["step_s"] == pytest.approx(DEFAULT_MAX_STEP)
    column, errors = worst_column_error(fast, ref)
    assert errors[column] < 1e-4, (column, errors[column])
    extra = [c for c in ref.columns if c.startswith(("strut_rate", "tyre_"))]
    column, errors = worst_column_error(fast, ref, extra)
    assert errors[column] < 1e-4, (column, errors[column])


@pytest.mark.slow
def test_knots_off_the_grid_set_the_default_step(fokker, grid):
    """At 55.5 m/s the class-E knots (0.05 m) are 0.9 ms apart and off the 1 ms grid: measured worst
    2.2e-4 of peak at 0.2 ms, 3.2e-5 at the default 0.125 ms (documented in simulation.py)."""
    runway = class_e(55.5, "delayed")
    ref = simulate(passive_system(), runway.elevation, fokker.vector(), grid, "cvodes",
                   breakpoints=runway.breakpoints())
    coarse = simulate(passive_system(), runway.elevation, fokker.vector(), grid, "fixed", max_step=2e-4)
    fine = simulate(passive_system(), runway.elevation, fokker.vector(), grid, "fixed")
    column, errors = worst_column_error(coarse, ref)
    assert errors[column] > 1e-4, (column, errors[column])
    column, errors = worst_column_error(fine, ref)
    assert errors[column] < 1e-4, (column, errors[column])


@pytest.mark.slow
def test_cvodes_without_restarts_fails_on_kinks_and_with_them_agrees_with_fine_rk4(fokker, grid):
    """The reason for restart_pieces: CVODES does not restart where a control changes, and the
    class-E kinks make its error test fail. With restarts it matches RK4 at 0.05 ms to 1e-6."""
    runway = class_e(5.0, "same")
    with pytest.raises(RuntimeError):
        simulate(passive_system(), runway.elevation, fokker.vector(), TimeGrid(0.1, 0.001), "cvodes")
    ref = simulate(passive_system(), runway.elevation, fokker.vector(), grid, "cvodes",
                   breakpoints=runway.breakpoints())
    fine = simulate(passive_system(), runway.elevation, fokker.vector(), grid, "fixed", max_step=5e-5)
    column, errors = worst_column_error(fine, ref)
    assert errors[column] < 1e-6, (column, errors[column])


def test_restart_pieces_cover_the_grid_and_cut_at_breakpoints():
    pieces = restart_pieces(100, np.array([0.0105, 0.030, 0.2]), 0.001)
    covered = np.concatenate([np.arange(start, start + n) for start, n in pieces])
    np.testing.assert_array_equal(covered, np.arange(100))
    starts = {start for start, _ in pieces}
    assert {10, 11, 30} <= starts  # both sides of an off-grid breakpoint; an on-grid one once
    assert all(n & (n - 1) == 0 for _, n in pieces)  # powers of two: few integrators are built
    assert restart_pieces(8, np.empty(0), 1.0) == [(0, 8)]


def test_input_cubic_is_exact_for_cubics_and_continuous():
    grid = TimeGrid(1.0, 0.1)

    def signal(t):
        return np.column_stack([1 + 2 * t - t ** 2 + 0.5 * t ** 3, np.sin(3 * t)])

    coeffs = input_cubics(grid, signal)
    w, w_rate = grid_inputs(coeffs, 2, grid.output_dt)
    t = grid.times
    np.testing.assert_allclose(w[0], signal(t)[:, 0], atol=1e-13)
    np.testing.assert_allclose(w_rate[0], 2 - 2 * t + 1.5 * t ** 2, atol=1e-12)
    np.testing.assert_allclose(w[1], np.sin(3 * t), atol=1e-13)  # values are the samples themselves
    # Derivative of the 4-node interpolant at a node: error f''''·H³/4 with node spacing H = Δt/3
    # (from ω'(0) = −6H³ over 4!); f'''' ≤ 81 here, so 7.5e-4 — measured 7.48e-4.
    bound = 81 * (grid.output_dt / 3) ** 3 / 4
    np.testing.assert_allclose(w_rate[1], 3 * np.cos(3 * t), atol=1.01 * bound)
    np.testing.assert_allclose(CUBIC_FIT @ np.ones(4), [1, 0, 0, 0], atol=1e-14)


class KnotRunway(RunwayInput):
    """One profile z(ξ) (linear between knots) under all three gears at ground speed V."""

    def __init__(self, xi, z, speed):
        self.xi, self.z, self.speed = xi, z, speed

    def elevation(self, t):
        z = np.interp(self.speed * np.asarray(t), self.xi, self.z)
        return np.repeat(z[:, None], 3, axis=1)

    def breakpoints(self):
        return self.xi[self.xi >= 0] / self.speed


def bridge_refine(xi, z, sigma, alpha, rng):
    """Halve the spacing of an exact shaping-filter profile by sampling each midpoint from its
    Ornstein–Uhlenbeck bridge given the two neighbours: the finer profile is the same realisation."""
    half = (xi[1] - xi[0]) / 2
    rho = np.exp(-alpha * half)
    mean = rho * (z[:-1] + z[1:]) / (1 + rho ** 2)
    std = sigma * np.sqrt((1 - rho ** 2) / (1 + rho ** 2))
    fine_xi = np.empty(2 * xi.size - 1)
    fine_z = np.empty_like(fine_xi)
    fine_xi[::2], fine_z[::2] = xi, z
    fine_xi[1::2], fine_z[1::2] = xi[:-1] + half, mean + std * rng.standard_normal(mean.size)
    return fine_xi, fine_z


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_random_rms_converged_at_the_chosen_spacing(fokker, grid, seed):
    """Class E, 5 m/s, Δξ = 0.05 m (the default) against the same realisation refined to 0.0125 m.
    Measured (seeds 1–3): bounce RMS within 0.3 %, strut RMS within 1 %, bounce-acceleration RMS within
    2 %: the acceleration creeps up ≈ 0.5–1 % per halving because the profile's slope is white noise
    feeding ct·u̇_g (docs/model.md §3), which the report states."""
    sigma, alpha = 0.032, 0.127
    coarse = class_e(5.0, "same", seed)
    xi = coarse.knot_distances
    z = coarse.profile(xi)
    rng = np.random.default_rng(1000 + seed)
    fine_xi, fine_z = bridge_refine(*bridge_refine(xi, z, sigma, alpha, rng), sigma, alpha, rng)
    values = []
    for runway in (KnotRunway(xi, z, 5.0), KnotRunway(fine_xi, fine_z, 5.0)):
        rms = record_metrics(simulate(passive_system(), runway.elevation, fokker.vector(), grid, "fixed",
                                      max_step=1e-4))["rms"]
        values.append((rms["bounce"], np.mean(list(rms["strut"].values())), rms["bounce_acc"]))
    (b0, s0, a0), (b1, s1, a1) = values
    assert abs(b1 / b0 - 1) < 0.005
    assert abs(s1 / s0 - 1) < 0.015
    assert abs(a1 / a0 - 1) < 0.03


# ----------------------------------------------------------------------------------------------
# Bounded compiled blocks, build time, divergence and solver failures (issue 8, items 14, 18, 19)

from activegear.models.actuator import ActuatorSettings  # noqa: E402
from activegear.models.controllers import PidGains, pid_parameter_vector, system_for  # noqa: E402
from activegear.models.errors import DivergenceError, RunFailure, SolverError  # noqa: E402
from activegear.models.parameters import SYMBOL_NAMES  # noqa: E402
from activegear.models.runway import PaperBumps, PhysicalBumps, PlacedBump  # noqa: E402
from activegear.models.simulation import (MAX_BLOCK_STEPS, check_divergence, chunk_split, fixed_integrator, prepare,  # noqa: E402
                               rk4_block, rk4_chunk, rk4_interval)


@pytest.mark.parametrize("n_sub", [17, 37, 160, 4000, 4001])
def test_chunks_never_exceed_the_block_limit_and_cover_the_interval(n_sub):
    m, q, r = chunk_split(n_sub)
    assert m <= MAX_BLOCK_STEPS and r < m and q * m + r == n_sub


@pytest.mark.slow
@pytest.mark.parametrize("n_sub", [37, 48])  # with and without a remainder chunk
def test_chunked_interval_takes_exactly_the_unrolled_steps(fokker, n_sub):
    """An interval of more than MAX_BLOCK_STEPS steps is built from chunks, not unrolled; its RK4
    result is the unrolled block's to the last bit (the same steps, in the same order)."""
    system, dt = passive_system(), 0.005
    grid = TimeGrid(0.5, dt)
    coeffs = input_cubics(grid, PaperBumps().elevation)
    chunked, unrolled = rk4_interval(system, dt, n_sub, False), rk4_block(system, dt, n_sub, 1, False)
    x_a = x_b = np.zeros(system.n_states)
    for k in range(grid.n_intervals):
        x_a, y_a = (np.array(v) for v in chunked(x_a, coeffs[:, k], fokker.vector()))
        x_b, y_b = (np.array(v) for v in unrolled(x_b, coeffs[:, k], fokker.vector()))
        np.testing.assert_array_equal(x_a, x_b)
        np.testing.assert_array_equal(y_a, y_b)
    assert np.max(np.abs(x_a)) > 1e-4  # the bump moved the aircraft: the comparison is not of zeros


def test_long_output_interval_compiles_a_bounded_block(fokker):
    """output_dt 0.5 s at the default step is 4000 RK4 steps an interval: the compiled code is one
    chunk of ≤ MAX_BLOCK_STEPS steps (as large as the default 2 × 8 block), and the result agrees
    with CVODES."""
    system, grid = passive_system(), TimeGrid(2.0, 0.5)
    fixed_integrator(system, grid, DEFAULT_MAX_STEP, False)
    m, _, _ = chunk_split(4000)
    chunk = rk4_chunk(system, 0.5, 4000, m, False)
    default_block = rk4_block(system, 0.001, 8, 2, False)
    assert chunk.n_instructions() <= 1.1 * default_block.n_instructions()
    runway = PhysicalBumps((PlacedBump(10.0, 20.0, 0.02),))
    fast = simulate(system, runway.elevation, fokker.vector(), grid, "fixed", jit=False)
    ref = simulate(system, runway.elevation, fokker.vector(), grid, "cvodes", breakpoints=runway.breakpoints())
    assert fast.solver["step_s"] == pytest.approx(DEFAULT_MAX_STEP)
    column, errors = worst_column_error(fast, ref)
    assert errors[column] < 1e-4, (column, errors[column])


def test_build_time_is_recorded_once_per_setting(fokker):
    """`build_s`: the time spent building Functions on this call, 0 once they are cached;
    `prepare` builds ahead and returns the same."""
    system, grid = passive_system(), TimeGrid(0.037, 0.001)  # a grid no other test uses
    assert prepare(system, grid, "fixed", DEFAULT_MAX_STEP, False) > 0
    assert prepare(system, grid, "fixed", DEFAULT_MAX_STEP, False) == 0.0
    first = simulate(system, PaperBumps().elevation, fokker.vector(), TimeGrid(0.039, 0.001), "fixed", jit=False)
    again = simulate(system, PaperBumps().elevation, fokker.vector(), TimeGrid(0.039, 0.001), "fixed", jit=False)
    assert first.solver["build_s"] > 0 and again.solver["build_s"] == 0.0
    assert again.solver["wall_s"] >= 0


def paper_coupling_run(fokker, integrator, servo_gain=1e12, duration=0.1):
    """The audit's diverging case: G = 1e12 per gear under the paper's coupling (a force on the
    aircraft without its reaction) on a 20-mm bump."""
    act = ActuatorSettings(servo_gain=(servo_gain,) * 3, coupling="paper")
    runway = PhysicalBumps((PlacedBump(1.0, 5.0, 0.02),), GearTrack(55.5, WHEELBASE))
    signal = lambda t: np.hstack([runway.elevation(t), np.zeros((np.size(t), 3))])  # noqa: E731
    return simulate(system_for(act), signal, pid_parameter_vector(fokker, PidGains.preset("zn_paper"), act),
                    TimeGrid(duration, 0.001), integrator, jit=False, breakpoints=runway.breakpoints())


@pytest.mark.parametrize("integrator", ["cvodes", "fixed"])
def test_an_exploding_loop_is_a_divergence_with_its_time_and_column(fokker, integrator):
    with pytest.raises(DivergenceError) as info:
        paper_coupling_run(fokker, integrator)
    error = info.value
    assert isinstance(error, RunFailure) and 0.0 < error.time_s < 0.05
    message = str(error)
    assert "\n" not in message and f"t = {error.time_s:.6g} s" in message
    assert any(f"{c} reached" in message for c in ("bounce_acc", "bounce", "strut_nose", "pitch_acc")), message


def test_the_same_loop_at_a_physical_gain_is_not_a_divergence(fokker):
    result = paper_coupling_run(fokker, "cvodes", servo_gain=1e4)
    assert np.max(np.abs(result["bounce"])) < 0.1


def test_an_unstable_rk4_step_gives_a_divergence_not_a_finished_record(fokker):
    """A 1-g nose wheel on its tyre is a 4e4 1/s pole: RK4 at 0.125 ms (|hλ| = 5) blows up to
    overflow; the record is refused, never returned with inf/nan in it."""
    p = passive_system().parameter_vector(fokker.vector(), m1=1e-3)
    with pytest.raises(DivergenceError) as info:
        simulate(passive_system(), PaperBumps().elevation, p, TimeGrid(0.5, 0.001), "fixed", jit=False)
    assert 0.2 <= info.value.time_s < 0.25  # within a few RK4 steps of the nose bump's start (0.2 s)
    assert "(no aircraft on its gears gets there)" in str(info.value)


def test_divergence_bounds_follow_the_runway():
    t = np.arange(3) * 0.1
    check_divergence(t, {"bounce": np.array([0.0, 9.0, 12.0])}, runway_peak=5.0)  # within 10 m of the runway
    with pytest.raises(DivergenceError, match=r"t = 0.2 s: bounce reached 16 m, more than 10 m beyond"):
        check_divergence(t, {"bounce": np.array([0.0, 9.0, 16.0])}, runway_peak=5.0)
    with pytest.raises(DivergenceError, match=r"t = 0.1 s: valve_nose became nan \(non-finite\)"):
        check_divergence(t, {"strut_nose": np.array([0.0, 0.0, 11.0]), "valve_nose": np.array([0.0, np.nan, 0.0])})


def test_cvodes_failure_is_a_solver_error_with_casadis_message(fokker):
    runway = class_e(5.0, "same")
    with pytest.raises(SolverError) as info:
        simulate(passive_system(), runway.elevation, fokker.vector(), TimeGrid(0.1, 0.001), "cvodes")
    message = str(info.value)
    assert message.startswith("CVODES failed between t = ") and "CVode returned" in message
    assert "\n" not in message and ".cpp" not in message


def test_a_chattering_loop_stops_cvodes_with_a_solver_error_not_a_hang(fokker):
    """Gains 1e6 with valve sign −1 under paper coupling: the valve chatters on its limit and CVODES
    took 30 000 steps a millisecond (hours for a 10-s record). It now stops at the step budget with
    one line; the integral state's 1e6 (its anti-windup tracking the huge command) is not taken for
    a divergence."""
    act = ActuatorSettings(servo_gain=(1e4, 2e4, 2e4), valve_sign=-1, coupling="paper")
    gains = PidGains((1e6,) * 3, (1e6,) * 3, (1e6,) * 3)
    runway = PhysicalBumps((PlacedBump(1.0, 5.0, 0.05),), GearTrack(55.5, WHEELBASE))
    signal = lambda t: np.hstack([runway.elevation(t), np.zeros((np.size(t), 3))])  # noqa: E731
    with pytest.raises(SolverError) as info:
        simulate(system_for(act), signal, pid_parameter_vector(fokker, gains, act), TimeGrid(0.1, 0.001), "cvodes",
                 breakpoints=runway.breakpoints())
    assert "CV_TOO_MUCH_WORK" in str(info.value) and "\n" not in str(info.value)


def test_chunked_fixed_path_equals_the_whole_record_map(fokker):
    """simulate runs the fixed path chunk by chunk (fixed_chunk, the last one zero-padded): the
    same numbers as one fixed_integrator over the whole record, and a longer record builds
    nothing new."""
    from activegear.models.simulation import CHUNK_INTERVALS, call_buffered, fixed_chunk, fixed_integrator, input_cubics

    system, p = passive_system(), fokker.vector()
    grid = TimeGrid(2.5, 0.001)  # 2500 intervals: two chunks and a padded third
    assert grid.n_intervals % CHUNK_INTERVALS != 0
    result = simulate(system, PaperBumps().elevation, p, grid, "fixed", jit=False)
    coeffs = input_cubics(grid, PaperBumps().elevation)
    _, whole = call_buffered(fixed_integrator(system, grid, DEFAULT_MAX_STEP, False), np.zeros(12), coeffs, p)
    for i, name in enumerate(system.output_names):
        scale = max(1.0, float(np.max(np.abs(whole[i]))))
        assert np.max(np.abs(result[name][:-1] - whole[i])) <= 1e-12 * scale, name
    chunk = fixed_chunk(system, grid, DEFAULT_MAX_STEP, False)
    assert fixed_chunk(system, TimeGrid(100.0, 0.001), DEFAULT_MAX_STEP, False)[0] is chunk[0]
