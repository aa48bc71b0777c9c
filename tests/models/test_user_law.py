"""A user's law as a LawSpec (models.controllers.user). Oracles: the signals against tests/oracle.py's
kinematics (T from the aircraft's geometry, strut = T q − q_w, tyre = u_g − q_w); an expression law
that restates the sky-hook has the built-in sky-hook's right-hand side and Jacobian; a passive extra
damper F = −c ṡ is the passive aircraft with cs_i + c (another System, another parameter vector); a
sampled user sky-hook is SampledStateFeedback with the `skyhook` preset's K (the same held law through
another code path) and converges to the continuous law at first order; the adapter's failures are one
line each."""
import casadi as ca
import numpy as np
import pytest

from activegear.models.controllers.sampled import SampledStateFeedback, forced_plant_system
from activegear.models.controllers.skyhook import design_damping, skyhook_parameter_vector, skyhook_system
from activegear.models.controllers.state_feedback import skyhook_gain
from activegear.models.controllers.law import LawParameter
from activegear.models.controllers.user import (SIGNAL_NAMES, SIGNAL_UNITS, LawFailure, UserLawError, UserSampledLaw,
                                                expression_law, expression_system, sampled_law, signal_function,
                                                signal_matrices)
from activegear.models.runway import PaperBumps, TimedBump
from activegear.models.sampled_simulation import simulate_sampled
from activegear.models.simulation import TimeGrid, passive_system, simulate
from activegear.models.stability import linearisation
from tests.oracle import _attachment_matrix

GEARS = ("nose", "left", "right")
EPS = np.finfo(float).eps
C = LawParameter("c", "per_gear", "N·s/m", default=8e4, ge=0)
BUMPS = PaperBumps((TimedBump("right", 0.06, 0.1, 0.4),))
GRID = TimeGrid(0.6, 0.001)


def skyhook_law(s, p):
    return -p["c"] * ca.vertcat(*(s[f"attachment_velocity_{g}"] for g in GEARS))


def damper_law(s, p):
    return -p["c"] * ca.vertcat(*(s[f"strut_rate_{g}"] for g in GEARS))


def test_signals_are_the_plant_kinematics(fokker):
    """Every signal against the oracle's kinematics at a random state and runway (round-off: a few
    products of numbers of order one, 8 ulps of the largest term)."""
    rng = np.random.default_rng(3)
    x, w = rng.normal(scale=0.05, size=12), rng.normal(scale=0.02, size=3)
    values = dict(zip(SIGNAL_NAMES, np.array(signal_function()(x, w, fokker.vector())).ravel()))
    t = _attachment_matrix(fokker.values)
    q, qdot = x[:6], x[6:]
    expected = {**dict(zip(SIGNAL_NAMES[:12], x))}
    for i, g in enumerate(GEARS):
        expected[f"strut_{g}"] = (t @ q[:3])[i] - q[3 + i]
        expected[f"strut_rate_{g}"] = (t @ qdot[:3])[i] - qdot[3 + i]
        expected[f"tyre_compression_{g}"] = w[i] - q[3 + i]
        expected[f"attachment_velocity_{g}"] = (t @ qdot[:3])[i]
        expected[f"ug_{g}"] = w[i]
    assert set(expected) == set(SIGNAL_NAMES) == set(SIGNAL_UNITS)
    scale = 8 * EPS * np.max(np.abs(t)) * np.max(np.abs(x))
    for name in SIGNAL_NAMES:
        assert abs(values[name] - expected[name]) <= scale, name
    s_x, s_w = (np.array(m) for m in signal_matrices()(fokker.vector()))
    assert np.max(np.abs(s_x @ x + s_w @ w - np.array([values[n] for n in SIGNAL_NAMES]))) <= scale
    assert SIGNAL_UNITS["pitch_rate"] == "rad/s" and SIGNAL_UNITS["strut_rate_left"] == "m/s"


def test_an_expression_skyhook_is_the_builtin_skyhook(fokker):
    """Right-hand side and Jacobian of the user's sky-hook against skyhook_system without lag or limit,
    at random states and runway rates: the same expression in another order (8 ulps of the
    largest term of ẋ: a sum of at most a dozen products)."""
    user, linear = expression_system("restated_sky", skyhook_law, (C,))
    builtin = skyhook_system("consistent", force_lag=False, force_limit=False)
    c = design_damping(fokker)
    p_user, p_sky = np.concatenate([fokker.vector(), c]), skyhook_parameter_vector(fokker, c, None, 0.0)
    assert linear and user.n_states == builtin.n_states == 12
    rng = np.random.default_rng(5)
    for _ in range(5):
        x, w, wr = rng.normal(scale=0.05, size=12), rng.normal(scale=0.02, size=3), rng.normal(scale=0.5, size=3)
        a, b = (np.array(f(x, w, wr, p)).ravel() for f, p in ((user.ode, p_user), (builtin.ode, p_sky)))
        assert np.max(np.abs(a - b)) <= 8 * EPS * np.max(np.abs(b)) * 12
    zero_x, zero_w = np.zeros(12), np.zeros(3)
    a_user = np.array(linearisation(user)(zero_x, zero_w, p_user)[0])
    a_sky = np.array(linearisation(builtin)(zero_x, zero_w, p_sky)[0])
    assert np.max(np.abs(a_user - a_sky)) <= 16 * EPS * np.max(np.abs(a_sky))


def test_a_passive_extra_damper_is_the_passive_gear_with_more_strut_damping(fokker):
    """F = −c ṡ on each strut (consistent coupling: the force acts on the fuselage at the attachment
    and on the wheel) is the passive aircraft with cs_i + c: the Jacobians agree to round-off, and
    so do fixed-path runs over a bump (N·substeps RK4 steps of round-off-level differences, 16 ulps
    each, relative to each column's peak)."""
    extra = 2e4
    user, linear = expression_system("extra_damper", damper_law, (C,))
    stiffer = fokker.values | {f"cs{i}": fokker[f"cs{i}"] + extra for i in (1, 2, 3)}
    from activegear.models.parameters import SYMBOL_NAMES

    p_user = np.concatenate([fokker.vector(), np.full(3, extra)])
    p_passive = np.array([stiffer[n] for n in SYMBOL_NAMES])
    a_user = np.array(linearisation(user)(np.zeros(12), np.zeros(3), p_user)[0])
    a_passive = np.array(linearisation(passive_system())(np.zeros(12), np.zeros(3), p_passive)[0])
    assert linear and np.max(np.abs(a_user - a_passive)) <= 16 * EPS * np.max(np.abs(a_passive))
    r_user = simulate(user, BUMPS.elevation, p_user, GRID, "fixed", jit=False)
    r_passive = simulate(passive_system(), BUMPS.elevation, p_passive, GRID, "fixed", jit=False)
    steps = GRID.n_intervals * 8  # 1-ms output step, RK4 at 0.125 ms
    for column in ("bounce", "bounce_acc", "pitch_acc", "roll_acc", "strut_right", "tyre_force_right"):
        peak = np.max(np.abs(r_passive[column]))
        assert np.max(np.abs(r_user[column] - r_passive[column])) <= steps * 16 * EPS * peak, column


def test_linearity_is_read_from_the_expression():
    assert expression_system("lin", lambda s, p: -p["c"] * ca.vertcat(s["strut_nose"], s["ug_left"], 0), (C,))[1]
    assert expression_system("const", lambda s, p: p["c"], (C,))[1]  # a constant force: affine
    limited = lambda s, p: ca.fmin(p["c"], ca.vertcat(*(s[f"strut_rate_{g}"] for g in GEARS)))  # noqa: E731
    assert not expression_system("lim", limited, (C,))[1]
    assert not expression_law("lim2", limited, (C,)).linear


@pytest.mark.parametrize("law, message", [
    (lambda s, p: ca.vertcat(s["strut_nose"], s["strut_left"]), "must return 3 forces .* got shape 2×1"),
    (lambda s, p: ca.MX.sym("f", 3), "must return an SX expression"),
    (lambda s, p: ca.SX.sym("k") * ca.vertcat(s["strut_nose"], 0, 0), "neither signals nor its parameters: k"),
    (lambda s, p: s["bounce_acc"], "raised KeyError: 'bounce_acc'"),
    (lambda s, p: "force", "must return 3 forces .* got str"),
])
def test_a_bad_expression_law_is_one_line(law, message):
    with pytest.raises(UserLawError, match=message) as info:
        expression_law("bad", law, (C,))
    assert "\n" not in str(info.value)


class Skyhook:
    def __init__(self, c):
        self.c = np.asarray(c, float)

    def step(self, t, measurement, preview):
        return -self.c * np.array([measurement[f"attachment_velocity_{g}"] for g in GEARS])


def test_a_sampled_user_skyhook_is_the_sampled_state_feedback_of_the_skyhook_gain(fokker):
    """The user's object through the adapter against SampledStateFeedback(K_skyhook) on the same
    simulator: the forces differ by the round-off of S_x x against K x (8 ulps of the largest
    product), and the records by that, propagated (taken as the same bound on each column's peak
    times the record's output steps)."""
    c = design_damping(fokker)
    spec = sampled_law("user_sky", Skyhook, (C,), control_interval=0.004)
    closed = spec.build(fokker, {"c": c, "control_interval": 0.004, "preview": "none", "coupling": "consistent"})
    assert closed.sampled.n_outputs == 3 and not closed.linear
    user = simulate_sampled(closed.system, closed.sampled, BUMPS.elevation, closed.parameters, GRID, "fixed", jit=False)
    reference = simulate_sampled(forced_plant_system(), SampledStateFeedback(skyhook_gain(fokker, c), 0.004),
                                 BUMPS.elevation, fokker.vector(), GRID, "fixed", jit=False)
    for column in ("bounce", "bounce_acc", "strut_right", "force_right", "force_nose"):
        peak = np.max(np.abs(reference[column]))
        assert np.max(np.abs(user[column] - reference[column])) <= GRID.n_intervals * 8 * EPS * peak, column
    assert user.solver["law_calls"] == 150


def test_a_sampled_user_law_converges_to_its_expression_twin_at_first_order(fokker):
    """The held sky-hook at Δt_c = 4, 2, 1 ms against the continuous expression sky-hook: the worst
    displacement column falls as Δt_c¹ (the zero-order hold), successive orders within 0.8–1.2. Measured:
    1.15e-2, 5.8e-3, 2.9e-3 of peak, orders 0.997 and 0.996."""
    c = design_damping(fokker)
    continuous, _ = expression_system("cont_sky", skyhook_law, (C,))
    exact = simulate(continuous, BUMPS.elevation, np.concatenate([fokker.vector(), c]), GRID, "fixed", jit=False)
    spec = sampled_law("held_sky", Skyhook, (C,))
    errors = []
    for dt in (0.004, 0.002, 0.001):
        closed = spec.build(fokker, {"c": c, "control_interval": dt, "preview": "none", "coupling": "consistent"})
        held = simulate_sampled(closed.system, closed.sampled, BUMPS.elevation, closed.parameters, GRID, "fixed",
                                jit=False)
        errors.append(max(np.max(np.abs(held[k] - exact[k])) / np.max(np.abs(exact[k]))
                          for k in ("bounce", "pitch", "roll", "strut_nose", "strut_right")))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 0.8) & (orders < 1.2)), (errors, orders)


class Broken:
    def __init__(self, mode):
        self.mode = mode

    def step(self, t, measurement, preview):
        if self.mode == "size":
            return [1.0, 2.0]
        if self.mode == "nan":
            return [np.nan, 0, 0]
        if self.mode == "text":
            return "push"
        raise ZeroDivisionError("division by zero\nin my law")


@pytest.mark.parametrize("mode, message", [
    ("size", "step returned 2 value\\(s\\) at t = 0 s; it must return 3 forces"),
    ("nan", "forces that are not finite"), ("text", "a value that is not numbers"),
    ("raise", "step raised ZeroDivisionError at t = 0 s: division by zero in my law"),
])
def test_a_failing_sampled_law_is_a_one_line_run_failure(fokker, mode, message):
    law = UserSampledLaw("broken", lambda: Broken(mode), 0.01, "none", "consistent", fokker.vector())
    with pytest.raises(LawFailure, match=message) as info:
        simulate_sampled(forced_plant_system(), law, BUMPS.elevation, fokker.vector(), GRID, "fixed", jit=False)
    assert "\n" not in str(info.value)


def test_each_run_gets_a_fresh_object(fokker):
    """An object with memory: start() makes it anew (a deep copy of the registered object), so two
    runs of one built law give the same record, and the registered object is never touched."""

    class Counter:
        calls = 0

        def step(self, t, measurement, preview):
            self.calls += 1
            return np.full(3, 100.0 * self.calls)

    registered = Counter()
    spec = sampled_law("counter", registered, ())
    closed = spec.build(fokker, {"control_interval": 0.01, "preview": "none", "coupling": "consistent"})
    runs = [simulate_sampled(closed.system, closed.sampled, BUMPS.elevation, closed.parameters, GRID, "fixed", jit=False)
            for _ in range(2)]
    assert np.array_equal(runs[0]["force_nose"], runs[1]["force_nose"]) and registered.calls == 0
    assert runs[0]["force_nose"][-1] == 100.0 * 60
