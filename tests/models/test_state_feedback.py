"""The constant-gain state-feedback loop F = −K x (models.controllers.state_feedback) against the
hand-built NumPy loop A − B K of tests/oracle.py: eigenvalues for an LQR gain (designed here with
SciPy as a test oracle only) and a random one, a short bump response, the presets, the named
parameters, and what the stability verdict sees of it."""
import numpy as np
import pytest
from scipy import linalg
from scipy.optimize import linear_sum_assignment

from activegear.models.controllers import LAWS, describing_function_twin, integral_mode_count, law_of, valve_stroke_limit
from activegear.models.controllers.skyhook import design_damping, skyhook_parameter_vector, skyhook_system
from activegear.models.controllers.state_feedback import (GAIN_PRESETS, STATE_FEEDBACK_PARAMETER_NAMES, STATE_NAMES, build,
                                               state_feedback_parameter_vector, state_feedback_system)
from activegear.models.runway import PaperBumps, TimedBump
from activegear.models.simulation import TimeGrid, passive_system, simulate
from activegear.models.stability import linearised_eigenvalues
from tests.oracle import first_order_matrices, linear_closed_loop, lti_bump_response

GEARS = ("nose", "left", "right")


def lqr_gain(values: dict, coupling: str = "consistent") -> np.ndarray:
    """A continuous LQR K (3 × 12) for the oracle's (A, B): body displacements weighted 1e4 per m²
    (rad²), body rates 1e6 per (m/s)², wheels not at all; R = 1e-4 per N² (a 1 kN force costs like
    0.01 m/s of body rate): forces of a few kN on the test's bumps. The design is the test's own:
    the law only takes K."""
    fo = first_order_matrices(values, coupling)
    q = np.diag([1e4, 1e4, 1e4, 0, 0, 0, 1e6, 1e6, 1e6, 0, 0, 0])
    r = np.eye(3) * 1e-4
    p = linalg.solve_continuous_are(fo["A"], fo["B"], q, r)
    return np.linalg.solve(r, fo["B"].T @ p)


def _matched_distance(got, expected):
    cost = np.abs(got[:, None] - expected[None, :])
    rows, cols = linear_sum_assignment(cost)
    return cost[rows, cols] / np.maximum(1.0, np.abs(expected[cols]))


@pytest.mark.parametrize("coupling", ["consistent", "paper"])
@pytest.mark.parametrize("which", ["lqr", "random"])
def test_eigenvalues_equal_those_of_a_minus_bk(fokker, coupling, which):
    """The System's Jacobian eigenvalues (what the stability verdict uses) equal eig(A − B_a K) of
    the oracle matrices (B_a in first-order form M⁻¹B_a) within 1e-8 of each |λ| (measured ≤ 1e-12),
    for an LQR gain (a stable loop) and a random one."""
    if which == "lqr":
        gain = lqr_gain(fokker.values, coupling)
    else:
        gain = np.random.default_rng(5).normal(size=(3, 12)) * np.concatenate([[1e5] * 6, [1e4] * 6])
    got = linearised_eigenvalues(state_feedback_system(coupling), state_feedback_parameter_vector(fokker, gain))
    expected = np.linalg.eigvals(linear_closed_loop(fokker.values, gain, coupling=coupling)["A"])
    assert np.max(_matched_distance(got, expected)) <= 1e-8
    if which == "lqr":
        assert np.max(expected.real) < 0


def test_lqr_loop_bump_response_matches_the_exact_linear_response(fokker):
    """1 s, two bumps, CVODES against the exact response of A − B K (matrix exponentials): every
    state column within 1e-8 of its peak (measured ≤ 3e-9), and the force F = −K x."""
    gain = lqr_gain(fokker.values)
    bumps = ((0, 0.04, 0.1, 0.4), (2, 0.06, 0.3, 0.4))
    runway = PaperBumps(tuple(TimedBump(GEARS[g], h, s, d) for g, h, s, d in bumps))
    grid = TimeGrid(1.0, 0.001)
    result = simulate(state_feedback_system(), runway.elevation, state_feedback_parameter_vector(fokker, gain), grid,
                      "cvodes", breakpoints=runway.breakpoints())
    states = lti_bump_response(linear_closed_loop(fokker.values, gain), bumps, grid.times)
    columns = ("bounce", "pitch", "roll", "wheel_nose", "wheel_left", "wheel_right")
    for i, column in enumerate(columns):
        error = np.max(np.abs(result[column] - states[:, i])) / np.max(np.abs(states[:, i]))
        assert error <= 1e-8, (column, error)
    force = -states @ gain.T
    for i, g in enumerate(GEARS):
        error = np.max(np.abs(result[f"force_{g}"] - force[:, i])) / np.max(np.abs(force[:, i]))
        assert error <= 1e-8, (g, error)
    assert np.max(np.abs(force)) > 1e3


def test_zero_preset_is_the_passive_aircraft(fokker):
    """K = `zero` gives exactly the passive aircraft's ODE at random states."""
    rng = np.random.default_rng(2)
    feedback = state_feedback_system()
    zero_vector = state_feedback_parameter_vector(fokker, GAIN_PRESETS["zero"](fokker))
    for _ in range(20):
        x, w, w_rate = rng.normal(size=12) * 0.05, rng.normal(size=3) * 0.05, rng.normal(size=3) * 0.5
        passive = np.array(passive_system().ode(x, w, w_rate, fokker.vector())).ravel()
        np.testing.assert_array_equal(np.array(feedback.ode(x, w, w_rate, zero_vector)).ravel(), passive)


def test_skyhook_preset_is_the_ideal_skyhook_law(fokker):
    """K = `skyhook` gives the ODE of the sky-hook law without lag or limit at its design damping,
    at random states (to 1e-12 of the largest entry)."""
    rng = np.random.default_rng(2)
    feedback = state_feedback_system()
    skyhook_vector = state_feedback_parameter_vector(fokker, GAIN_PRESETS["skyhook"](fokker))
    law = skyhook_system("consistent", False, False)
    law_vector = skyhook_parameter_vector(fokker, design_damping(fokker), None, 0.0)
    for _ in range(50):
        x, w, w_rate = rng.normal(size=12) * 0.05, rng.normal(size=3) * 0.05, rng.normal(size=3) * 0.5
        expected = np.array(law.ode(x, w, w_rate, law_vector)).ravel()
        got = np.array(feedback.ode(x, w, w_rate, skyhook_vector)).ravel()
        assert np.max(np.abs(got - expected)) <= 1e-12 * np.max(np.abs(expected))


def test_each_named_gain_acts_on_its_gear_and_state(fokker):
    """K_<gear>_<state> alone gives F_gear = −K·x_state and nothing on the other gears."""
    system = state_feedback_system()
    assert len(STATE_FEEDBACK_PARAMETER_NAMES) == 36 and len(STATE_NAMES) == 12
    x = np.arange(1, 13) * 1e-3
    for name in ("K_nose_bounce", "K_left_pitch_rate", "K_right_wheel_left", "K_left_roll"):
        _, gear, state = name.split("_", 2)
        gains = np.zeros(36)
        gains[STATE_FEEDBACK_PARAMETER_NAMES.index(name)] = 2.5e4
        y = np.array(system.outputs(x, np.zeros(3), np.zeros(3), np.concatenate([fokker.vector(), gains]))).ravel()
        forces = {g: y[system.output_names.index(f"force_{g}")] for g in GEARS}
        assert forces[gear] == pytest.approx(-2.5e4 * x[STATE_NAMES.index(state)], rel=1e-14)
        assert all(forces[g] == 0 for g in GEARS if g != gear)


def test_the_verdict_sees_a_linear_loop_and_the_builder_resolves_presets(fokker):
    """integral_mode_count 0, no describing-function twin, no valve; the law is linear; a preset
    name resolves to its matrix (and is recorded), a matrix is taken as given."""
    system = state_feedback_system()
    vector = state_feedback_parameter_vector(fokker, lqr_gain(fokker.values))
    assert law_of(system) is LAWS["state_feedback"] and LAWS["state_feedback"].linear
    assert integral_mode_count(system) == 0
    assert describing_function_twin(system, vector, np.ones(3)) is None
    assert valve_stroke_limit(system, vector) is None
    by_name = build(fokker, {"K": "zero", "coupling": "consistent"})
    np.testing.assert_array_equal([by_name.system.parameter_value(by_name.parameters, n)
                                   for n in STATE_FEEDBACK_PARAMETER_NAMES], np.zeros(36))
    assert by_name.description["K_preset"] == "zero" and by_name.linear
    given = build(fokker, {"K": np.ones((3, 12)), "coupling": "paper"})
    assert given.system is state_feedback_system("paper") and "K_preset" not in given.description
    with pytest.raises(ValueError, match="3 × 12"):
        state_feedback_parameter_vector(fokker, np.ones((12, 3)))
