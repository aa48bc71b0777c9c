"""The exact path (models.exact): the discrete map of a linear System over one output interval with
the cubic input, against CVODES (the reference) on bumps and random runways, against an
independent closed form (scipy's expm over the whole time) for an input the cubics represent
exactly; its refusal of a nonlinear System; `auto`; and the map's cache."""
import numpy as np
import pytest
from scipy import linalg

from activegear.models import exact
from activegear.models.actuator import ActuatorSettings
from activegear.models.controllers import PidGains, pid_parameter_vector, system_for
from activegear.models.controllers.skyhook import design_damping, skyhook_parameter_vector, skyhook_system
from activegear.models.controllers.state_feedback import (skyhook_gain, state_feedback_parameter_vector,
                                                          state_feedback_system)
from activegear.models.runway import GearTrack, PaperBumps
from activegear.models.runway_random import ShapingFilterRunway
from activegear.models.simulation import TimeGrid, passive_system, simulate

WHEELBASE = 7.76 + 1.94
TOLERANCE = 1e-6  # of each column's peak, against CVODES (measured: ≤ 2e-8 on every case here)


def worst_error(result, reference, floor=1e-8):
    """(column, |result − reference| / peak) of the worst column over every column of the reference;
    a column whose peak is below `floor` (zero by symmetry) is compared absolutely."""
    errors = {}
    for name, ref in reference.columns.items():
        peak = np.max(np.abs(ref))
        diff = np.max(np.abs(result[name] - ref))
        errors[name] = diff / peak if peak > floor else diff
    worst = max(errors, key=errors.get)
    return worst, errors[worst]


def against_cvodes(system, signal, vector, grid, breakpoints=None):
    ref = simulate(system, signal, vector, grid, "cvodes", breakpoints=breakpoints)
    result = simulate(system, signal, vector, grid, "exact")
    assert result.solver["integrator"] == "exact" and result.solver["method"] == exact.METHOD
    assert set(result.columns) == set(ref.columns)
    return worst_error(result, ref)


def test_passive_on_the_paper_bumps_matches_cvodes(fokker, grid):
    """10 s, 1 ms. Measured worst 2.0e-8 of peak (roll_acc)."""
    runway = PaperBumps()
    column, error = against_cvodes(passive_system(), runway.elevation, fokker.vector(), grid, runway.breakpoints())
    assert error < TOLERANCE, (column, error)


@pytest.mark.parametrize("mapping", ["delayed", "independent"])
def test_passive_on_a_class_e_random_runway_matches_cvodes(fokker, mapping):
    """Class E at 5 m/s (slope kinks every 10 ms, where the fixed path needs its 0.125 ms step):
    the exact path has no step. 4 s of record, seed 2."""
    runway = ShapingFilterRunway(sigma=0.032, track=GearTrack(5.0, WHEELBASE), seed=2, duration=4.0, mapping=mapping)
    column, error = against_cvodes(passive_system(), runway.elevation, fokker.vector(), TimeGrid(4.0, 0.001),
                                   runway.breakpoints())
    assert error < TOLERANCE, (column, error)


def test_linear_skyhook_with_its_lag_matches_cvodes(fokker, grid):
    system = skyhook_system("consistent", True, False)
    vector = skyhook_parameter_vector(fokker, design_damping(fokker), None, 0.004)
    runway = PaperBumps()
    column, error = against_cvodes(system, runway.elevation, vector, grid, runway.breakpoints())
    assert error < TOLERANCE, (column, error)


def test_state_feedback_skyhook_preset_matches_cvodes(fokker, grid):
    system = state_feedback_system("consistent")
    vector = state_feedback_parameter_vector(fokker, skyhook_gain(fokker))
    runway = PaperBumps()
    column, error = against_cvodes(system, runway.elevation, vector, grid, runway.breakpoints())
    assert error < TOLERANCE, (column, error)


def closed_form(system, vector, coefficients, times):
    """Outputs at `times` of the System from rest under w(t) = Σ_j a_j t^j (a_j: coefficients[j],
    one per input, degree ≤ 3), in closed form: the input's derivatives (w, w', w'', w''') in t are
    a chain of integrators, so [x; u](t) = expm(Z t) [0; u(0)] with scipy's expm, one per time."""
    terms = exact.affine_terms(system, vector)
    n, m = system.n_states, system.n_inputs
    z = np.zeros((n + 4 * m, n + 4 * m))
    z[:n, :n], z[:n, n:n + m], z[:n, n + m:n + 2 * m] = terms["A"], terms["B_w"], terms["B_wdot"]
    for i in range(3):
        z[n + i * m:n + (i + 1) * m, n + (i + 1) * m:n + (i + 2) * m] = np.eye(m)
    a = np.asarray(coefficients, dtype=float)  # (4, m)
    u0 = np.concatenate([a[0], a[1], 2 * a[2], 6 * a[3]])  # w and its t-derivatives at t = 0
    out = []
    for t in times:
        state = linalg.expm(z * t) @ np.concatenate([np.zeros(n), u0])
        x, w, w_rate = state[:n], state[n:n + m], state[n + m:n + 2 * m]
        out.append(terms["C"] @ x + terms["D"] @ w + terms["D_wdot"] @ w_rate + terms["y0"])
    return np.array(out).T


def test_a_cubic_input_is_represented_exactly(fokker):
    """A runway that is a cubic in t under every gear (different per gear) is the per-interval cubic
    exactly, so the record equals the closed form to round-off. Measured: ≤ 1.4e-10 of each peak
    (pitch, the smallest column, after 100 steps)."""
    coefficients = np.array([[0.0, 0.0, 0.0], [0.02, -0.01, 0.015], [-0.3, 0.2, 0.25], [1.0, -0.8, 0.6]])
    signal = lambda t: np.polyval(coefficients[::-1], np.asarray(t)[:, None])  # noqa: E731
    grid = TimeGrid(0.5, 0.005)
    result = simulate(passive_system(), signal, fokker.vector(), grid, "exact")
    expected = closed_form(passive_system(), fokker.vector(), coefficients, grid.times)
    for name, column in zip(passive_system().output_names, expected):
        peak = np.max(np.abs(column))
        assert np.max(np.abs(result[name] - column)) <= 1e-9 * peak, name
    assert np.max(np.abs(result["bounce"])) > 1e-4  # the input moved the aircraft


def test_nonlinear_loops_are_refused_by_name(fokker):
    settings = ActuatorSettings(servo_gain=(1e4,) * 3)
    pid = system_for(settings)
    assert not exact.is_affine(pid)
    with pytest.raises(ValueError, match=rf"System {pid.name!r} is not linear.*use the fixed or cvodes"):
        simulate(pid, lambda t: np.zeros((np.size(t), pid.n_inputs)),
                 pid_parameter_vector(fokker, PidGains.preset("zn_paper"), settings), TimeGrid(0.01, 0.001), "exact")
    limited = skyhook_system("consistent", True, True)
    assert not exact.is_affine(limited)
    with pytest.raises(ValueError, match=limited.name):
        exact.affine_terms(limited, skyhook_parameter_vector(fokker, design_damping(fokker), np.full(3, 1e4), 0.004))
    for linear in (passive_system(), skyhook_system("consistent", True, False), state_feedback_system("consistent")):
        assert exact.is_affine(linear), linear.name


def test_auto_is_exact_for_passive_and_fixed_for_pid(fokker):
    grid = TimeGrid(0.02, 0.001)
    runway = PaperBumps()
    passive = simulate(passive_system(), runway.elevation, fokker.vector(), grid, "auto")
    assert passive.solver["integrator"] == "exact"
    settings = ActuatorSettings(servo_gain=(1e4,) * 3)
    pid = system_for(settings)
    result = simulate(pid, lambda t: np.zeros((np.size(t), pid.n_inputs)),
                      pid_parameter_vector(fokker, PidGains.preset("zn_paper"), settings), grid, "auto", jit=False)
    assert result.solver["integrator"] == "fixed"


def test_the_map_is_built_once_per_parameters(fokker):
    """Repeated runs with the same p reuse the map (the LRU of (system, output_dt, p)); a new p
    builds one more; the result is the same."""
    system, grid, runway = passive_system(), TimeGrid(0.3, 0.001), PaperBumps()
    vector = system.parameter_vector(fokker.vector(), m1=fokker["m1"] * 1.001)  # a p no other test uses
    before = exact.map_builds()
    first = simulate(system, runway.elevation, vector, grid, "exact")
    assert exact.map_builds() == before + 1 and first.solver["build_s"] > 0
    for _ in range(3):
        again = simulate(system, runway.elevation, vector.copy(), grid, "exact")
        assert again.solver["build_s"] == 0.0
        np.testing.assert_array_equal(again["bounce_acc"], first["bounce_acc"])
    assert exact.map_builds() == before + 1
    simulate(system, runway.elevation, system.parameter_vector(vector, m1=fokker["m1"] * 1.002), grid, "exact")
    assert exact.map_builds() == before + 2


def test_discrete_map_matches_scipy_for_a_held_input(fokker):
    """E_0 + e₀ of a constant input is the zero-order hold Γ (Van Loan), and A_d = e^{AΔt}: both
    against scipy's expm."""
    terms = exact.affine_terms(passive_system(), fokker.vector())
    d = exact.discrete_matrices(terms, 0.002)
    n, m = terms["A"].shape[0], terms["B_w"].shape[1]
    np.testing.assert_allclose(d["A_d"], linalg.expm(terms["A"] * 0.002), rtol=0, atol=1e-12)
    vl = np.zeros((n + m, n + m))
    vl[:n, :n], vl[:n, n:] = terms["A"] * 0.002, terms["B_w"] * 0.002
    gamma = linalg.expm(vl)[:n, n:]
    np.testing.assert_allclose(d["E"][:, :m], gamma, rtol=0, atol=1e-12 * np.max(np.abs(gamma)))


def test_a_diverging_linear_loop_is_a_divergence_at_cvodes_time(fokker):
    """Negative sky-hook damping (K = −3 × the preset) makes the loop unstable: the exact record
    is refused by the same check, at the same time and column as CVODES's (0.911 s, strut_nose)."""
    from activegear.models.errors import DivergenceError

    system, runway = state_feedback_system("consistent"), PaperBumps()
    vector = state_feedback_parameter_vector(fokker, -3 * skyhook_gain(fokker))
    failures = []
    for integrator in ("exact", "cvodes"):
        with pytest.raises(DivergenceError) as info:
            simulate(system, runway.elevation, vector, TimeGrid(2.0, 0.001), integrator,
                     breakpoints=runway.breakpoints())
        failures.append(info.value)
    assert failures[0].time_s == pytest.approx(failures[1].time_s) and "strut_nose reached" in str(failures[0])
