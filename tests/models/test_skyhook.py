"""The sky-hook closed loop (models.controllers.skyhook) against the independent NumPy loop of
tests/oracle.py (A − B K_sky built by hand from oracle_matrices): the right-hand side at random
states (with and without lag and force limit, both couplings), the eigenvalues, a short bump
response to 1e-8, and what the stability verdict sees of it."""
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from activegear.models.controllers import LAWS, describing_function_twin, integral_mode_count, law_of, valve_stroke_limit
from activegear.models.controllers.skyhook import (SKYHOOK_PARAMETER_NAMES, design_damping, skyhook_parameter_vector,
                                        skyhook_system)
from activegear.models.parameters import GRAVITY
from activegear.models.runway import PaperBumps, TimedBump
from activegear.models.simulation import TimeGrid, simulate
from activegear.models.stability import assess, linearised_eigenvalues
from tests.oracle import (_attachment_matrix, first_order_matrices, linear_closed_loop, lti_bump_response,
                          oracle_accelerations, skyhook_gain_matrix)

GEARS = ("nose", "left", "right")
C_SKY = np.array([7.6e4, 8.4e4, 9.1e4])  # distinct per gear, so a swapped gear fails
LAG = 0.004


def oracle_skyhook_rhs(values, x, ground, ground_rate, c_sky, force_limit, lag, coupling):
    """ẋ of the sky-hook loop from its docstring: v = T [u̇, θ̇, φ̇], F_cmd = −c v, sat, lag."""
    fo = first_order_matrices(values, coupling)
    y = x[:12]
    command = -c_sky * (_attachment_matrix(values) @ y[6:9])
    target = np.clip(command, -force_limit, force_limit)
    force = x[12:15] if lag > 0 else target
    ydot = fo["A"] @ y + fo["B"] @ force + fo["B_g"] @ ground + fo["B_r"] @ ground_rate
    return np.concatenate([ydot, (target - force) / lag]) if lag > 0 else ydot


STRUCTURES = [  # (coupling, lag s, force limit N or None)
    ("consistent", LAG, None),
    ("consistent", 0.0, None),
    ("consistent", LAG, np.array([3e3, 5e3, 4e3])),
    ("paper", 0.0, np.array([3e3, 5e3, 4e3])),
]


@pytest.mark.parametrize("coupling, lag, limit", STRUCTURES)
def test_skyhook_ode_equals_oracle_at_random_states(fokker, coupling, lag, limit):
    """ẋ of skyhook_system against the oracle at 200 random states and runway inputs, the limit
    binding in part of them. Measured: ≤ 3.5e-15 of each block's largest entry."""
    system = skyhook_system(coupling, lag > 0, limit is not None)
    vector = skyhook_parameter_vector(fokker, C_SKY, limit, lag)
    assert system.n_states == 12 + (3 if lag > 0 else 0) and system.n_inputs == 3
    assert vector.size == system.n_parameters == 22 + len(SKYHOOK_PARAMETER_NAMES)
    rng = np.random.default_rng(11)
    bound = np.full(3, np.inf) if limit is None else limit
    saturated = np.zeros(3, int)
    for _ in range(200):
        x = rng.normal(size=system.n_states) * np.concatenate([[0.05, 0.01, 0.01], [0.02] * 3, [0.1, 0.02, 0.02],
                                                               [0.2] * 3, [5e3] * (system.n_states - 12)])
        ground, ground_rate = rng.normal(size=3) * 0.05, rng.normal(size=3) * 0.5
        expected = oracle_skyhook_rhs(fokker.values, x, ground, ground_rate, C_SKY, bound, lag, coupling)
        got = np.array(system.ode(x, ground, ground_rate, vector)).ravel()
        for block in (slice(0, 6), slice(6, 12), slice(12, system.n_states)):
            if block.start >= system.n_states:
                continue
            scale = np.max(np.abs(expected[block]))
            assert np.max(np.abs(got[block] - expected[block])) <= 1e-12 * scale
        saturated += np.abs(C_SKY * (_attachment_matrix(fokker.values) @ x[6:9])) > bound
    if limit is not None:
        assert np.all(saturated >= 20) and np.all(saturated <= 180), saturated


def _matched(got: np.ndarray, expected: np.ndarray) -> np.ndarray:
    """|got − expected| per eigenvalue after pairing them one to one (least total distance)."""
    cost = np.abs(got[:, None] - expected[None, :])
    rows, cols = linear_sum_assignment(cost)
    return cost[rows, cols], expected[cols]


@pytest.mark.parametrize("lag", [LAG, 0.0])
@pytest.mark.parametrize("coupling", ["consistent", "paper"])
def test_linear_skyhook_eigenvalues_equal_the_hand_built_loop(fokker, lag, coupling):
    """Eigenvalues of the System's Jacobian (what the stability verdict uses) equal eig(A − B K_sky)
    (and of the lagged loop [[A, B], [−K/τ, −I/τ]]) within 1e-8 of each |λ| (measured ≤ 4.4e-13)."""
    system = skyhook_system(coupling, lag > 0, False)
    got = linearised_eigenvalues(system, skyhook_parameter_vector(fokker, C_SKY, None, lag))
    loop = linear_closed_loop(fokker.values, skyhook_gain_matrix(fokker.values, C_SKY), lag, coupling)
    expected = np.linalg.eigvals(loop["A"])
    assert got.size == expected.size == loop["n"]
    distance, paired = _matched(got, expected)
    assert np.all(distance <= 1e-8 * np.maximum(1.0, np.abs(paired))), distance.max()


def test_skyhook_moves_the_body_out_of_the_tyre_mode(fokker):
    """What the law does to the linear aircraft (consistent coupling, no lag): the fuselage's share
    of the 2.2 Hz body-on-tyres mode (its largest coordinate against the wheels') falls as c_sky
    grows, and the loop stays stable."""
    shares = []
    for scale in (0.0, 0.5, 1.0, 2.0):
        loop = linear_closed_loop(fokker.values, skyhook_gain_matrix(fokker.values, scale * C_SKY))
        values, vectors = np.linalg.eig(loop["A"])
        assert np.max(values.real) < 0
        oscillatory = [(abs(v), vec[:6]) for v, vec in zip(values, vectors.T) if v.imag > 1e-6]
        _, shape = min(oscillatory)  # the slowest oscillatory mode: the body on the tyres
        shares.append(abs(shape[0]) / np.max(np.abs(shape[3:6])))
    assert all(b < a for a, b in zip(shares, shares[1:])), shares


BUMPS = ((0, 0.04, 0.1, 0.4), (1, 0.06, 0.3, 0.4))  # (gear index, height m, start s, duration s)
COMPARED = ("bounce", "pitch", "roll", "bounce_acc", "pitch_acc", "roll_acc") + tuple(
    f"{q}_{g}" for q in ("wheel", "strut", "force", "attachment_velocity") for g in GEARS)


@pytest.mark.parametrize("lag", [LAG, 0.0])
def test_short_bump_response_matches_the_exact_linear_response(fokker, lag):
    """1 s, two bumps (nose, left main), CVODES against the exact response of the hand-built loop
    (matrix exponentials of the loop and the bumps' exosystems; the same loop by Radau at rtol 1e-12
    agrees with it to 1e-12): every displacement, rate and force column within 1e-8 of its peak
    (measured ≤ 2.2e-9 without lag, ≤ 5.1e-9 with it: CVODES's own error at rtol 1e-10), the body
    accelerations within 2e-8 (measured ≤ 9.7e-9: M⁻¹(K q + C q̇) of nearly cancelling terms
    amplifies the state error)."""
    runway = PaperBumps(tuple(TimedBump(GEARS[g], h, s, d) for g, h, s, d in BUMPS))
    grid = TimeGrid(1.0, 0.001)
    result = simulate(skyhook_system("consistent", lag > 0, False), runway.elevation,
                      skyhook_parameter_vector(fokker, C_SKY, None, lag), grid, "cvodes",
                      breakpoints=runway.breakpoints())
    gain = skyhook_gain_matrix(fokker.values, C_SKY)
    states = lti_bump_response(linear_closed_loop(fokker.values, gain, lag), BUMPS, grid.times)
    y = states[:, :12]
    force = states[:, 12:15] if lag > 0 else -y @ gain.T
    ground, ground_rate = runway.elevation(grid.times), runway.elevation_rate(grid.times)
    qddot = oracle_accelerations(fokker.values, y[:, :6], y[:, 6:], ground, ground_rate, force)
    T = _attachment_matrix(fokker.values)
    expected = {"bounce": y[:, 0], "pitch": y[:, 1], "roll": y[:, 2], "bounce_acc": qddot[:, 0],
                "pitch_acc": qddot[:, 1], "roll_acc": qddot[:, 2]}
    for i, g in enumerate(GEARS):
        expected[f"wheel_{g}"] = y[:, 3 + i]
        expected[f"strut_{g}"] = y[:, :3] @ T[i] - y[:, 3 + i]
        expected[f"force_{g}"] = force[:, i]
        expected[f"attachment_velocity_{g}"] = y[:, 6:9] @ T[i]
    errors = {c: np.max(np.abs(result[c] - expected[c])) / np.max(np.abs(expected[c])) for c in COMPARED}
    for column, error in errors.items():
        assert error <= (2e-8 if column.endswith("_acc") else 1e-8), (column, error)
    assert np.max(np.abs(expected["force_left"])) > 1e3  # the law acts
    np.testing.assert_allclose(result["force_cmd_left"], -C_SKY[1] * expected["attachment_velocity_left"],
                               rtol=0, atol=1e-8 * np.max(np.abs(expected["force_left"])))


def test_force_limit_holds_and_the_lag_lags(fokker):
    """With a 2 kN limit the delivered force never exceeds it while the command goes well past it;
    the lagged force trails the command (its first-order response)."""
    runway = PaperBumps(tuple(TimedBump(GEARS[g], h, s, d) for g, h, s, d in BUMPS))
    grid = TimeGrid(1.0, 0.001)
    limit = np.full(3, 2e3)
    result = simulate(skyhook_system("consistent", True, True), runway.elevation,
                      skyhook_parameter_vector(fokker, C_SKY, limit, LAG), grid, "cvodes", breakpoints=runway.breakpoints())
    for g in GEARS:
        assert np.max(np.abs(result[f"force_{g}"])) <= 2e3 * (1 + 1e-9)
    assert np.max(np.abs(result["force_cmd_left"])) > 3 * 2e3
    assert np.max(np.abs(result["force_left"])) > 0.99 * 2e3


def test_design_damping_is_the_textbook_formula(fokker):
    """c = 2ζ√(ks m), m the static strut load over g: 7.62e4 (nose) and 8.39e4 N·s/m (mains) at ζ = 0.7,
    the values studies/skyhook_bumps.yaml rounds."""
    load = fokker.static_state()["strut_load"]
    c = design_damping(fokker, 0.7)
    np.testing.assert_allclose(c, 1.4 * np.sqrt(np.array([fokker["ks1"], fokker["ks2"], fokker["ks3"]]) * load / GRAVITY),
                               rtol=1e-14)
    np.testing.assert_allclose(c, [7.618e4, 8.389e4, 8.389e4], rtol=1e-3)


def test_the_verdict_sees_a_linear_loop_without_integral_modes_or_valve(fokker):
    """integral_mode_count is 0, there is no describing-function twin and no valve limit; the
    verdict's spectral abscissa is the hand-built loop's, and the law is registered as linear."""
    system = skyhook_system("consistent", True, False)
    vector = skyhook_parameter_vector(fokker, C_SKY, None, LAG)
    assert law_of(system) is LAWS["skyhook"] and LAWS["skyhook"].linear and LAWS["skyhook"].active
    assert integral_mode_count(system) == 0
    assert describing_function_twin(system, vector, np.ones(3)) is None
    assert valve_stroke_limit(system, vector) is None
    runway = PaperBumps(tuple(TimedBump(GEARS[g], h, s, d) for g, h, s, d in BUMPS))
    result = simulate(system, runway.elevation, vector, TimeGrid(3.0, 0.001), "cvodes", breakpoints=runway.breakpoints())
    verdict = assess(system, vector, result, fokker)
    loop = linear_closed_loop(fokker.values, skyhook_gain_matrix(fokker.values, C_SKY), LAG)
    assert verdict["spectral_abscissa"] == pytest.approx(np.max(np.linalg.eigvals(loop["A"]).real), rel=1e-9)
    assert verdict["linearised"]["neutral_integral_modes"] == 0
    assert verdict["describing_function"] == [] and verdict["valve_at_limit_fraction"] is None
    assert verdict["spectral_abscissa"] < 0


def test_parameter_names_are_read_as_they_say(fokker):
    """Each named slot of the vector does what its name says: c_sky of one gear scales only that
    gear's command, force_limit of one gear clips only that gear, force_lag is τ."""
    system = skyhook_system("consistent", True, True)
    base = dict(zip(SKYHOOK_PARAMETER_NAMES, [1e4, 2e4, 3e4, 1e9, 1e9, 1e9, 0.01]))
    x = np.zeros(system.n_states)
    x[6:9] = (0.1, 0.02, -0.01)  # body rates
    v = _attachment_matrix(fokker.values) @ x[6:9]

    def call(**changes):
        vector = np.concatenate([fokker.vector(), [{**base, **changes}[n] for n in SKYHOOK_PARAMETER_NAMES]])
        y = np.array(system.outputs(x, np.zeros(3), np.zeros(3), vector)).ravel()
        xdot = np.array(system.ode(x, np.zeros(3), np.zeros(3), vector)).ravel()
        return dict(zip(system.output_names, y)), xdot[12:15]

    out, force_rate = call()
    np.testing.assert_allclose([out[f"force_cmd_{g}"] for g in GEARS], -np.array([1e4, 2e4, 3e4]) * v, rtol=1e-14)
    np.testing.assert_allclose(force_rate, -np.array([1e4, 2e4, 3e4]) * v / 0.01, rtol=1e-14)
    _, clipped = call(force_limit_left=10.0)
    assert clipped[1] == pytest.approx(np.sign(-v[1]) * 10.0 / 0.01, rel=1e-14)
    np.testing.assert_allclose(clipped[[0, 2]], force_rate[[0, 2]], rtol=1e-14)
    _, slower = call(force_lag=0.02)
    np.testing.assert_allclose(slower, force_rate / 2, rtol=1e-14)
