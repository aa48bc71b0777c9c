"""The CasADi closed loop (models.controllers.pid_system) against the independent NumPy closed loop of
tests/oracle.py, written from the controllers.py docstring (docs/model.md §4–5): the right-hand side and its
Jacobian at random states, and the 10-s paper-bump response on the CVODES path."""
import numpy as np
import pytest
import casadi as ca

from activegear.models.actuator import ActuatorSettings, default_servo_gain
from activegear.models.controllers import (CLOSED_LOOP_OUTPUT_NAMES, CONTROLLER_PARAMETER_NAMES, DEFAULT_DERIVATIVE_FILTER,
                                DEFAULT_TRACKING_TIME, PidGains, pid_parameter_vector, pid_system, system_for)
from activegear.models.parameters import load_parameters
from activegear.models.runway import PaperBumps
from activegear.models.simulation import TimeGrid, simulate
from tests.oracle import (closed_loop_jacobian_function, closed_loop_state_size, oracle_closed_loop_rhs,
                          oracle_closed_loop_simulate)

GEARS = ("nose", "left", "right")
COMPARED = ("bounce", "pitch", "roll", "bounce_acc", "pitch_acc", "roll_acc") + tuple(
    f"{q}_{g}" for q in ("wheel", "strut", "strut_rate", "tyre_compression", "force", "valve", "valve_cmd",
                         "pid_integral") for g in GEARS)


@pytest.fixture(scope="module")
def fokker():
    return load_parameters()


def actuator(fokker, **changes):
    settings = dict(servo_gain=tuple(default_servo_gain(fokker.static_state()["strut_load"])))
    settings.update(changes)
    return ActuatorSettings(**settings)


def oracle_actuator(act: ActuatorSettings, derivative_filter=DEFAULT_DERIVATIVE_FILTER,
                    tracking_time=DEFAULT_TRACKING_TIME) -> dict:
    """The oracle's actuator dict from the raw settings: the oracle works out the effective stroke
    (min of l_max and √(F_max/G)) itself."""
    return {"servo_gain": act.servo_gain, "stroke_limit": act.valve_limit, "force_limit": act.force_limit,
            "valve_lag": act.valve_lag, "valve_sign": act.valve_sign, "coupling": act.coupling,
            "derivative_filter": derivative_filter, "tracking_time": tracking_time}


def gain_dict(gains: PidGains) -> dict:
    return {"kp": gains.kp, "ki": gains.ki, "kd": gains.kd}


def peak_error(value, reference):
    scale = np.max(np.abs(reference))
    return np.max(np.abs(value - reference)) / scale if scale > 0 else np.max(np.abs(value - reference))


class ConstantRunway:
    """Fixed u_g and u̇_g (a stand-in for a runway at one instant)."""

    def __init__(self, ground, ground_rate):
        self.ground, self.ground_rate = np.asarray(ground, float), np.asarray(ground_rate, float)

    def elevation(self, t):
        return np.tile(self.ground, (np.size(t), 1))

    def elevation_rate(self, t):
        return np.tile(self.ground_rate, (np.size(t), 1))

    def breakpoints(self):
        return np.empty(0)


# ---------------------------------------------------------------- right-hand side at random states

RHS_CASES = [  # (coupling, valve lag s, valve sign, gains): every structure, both signs, ki = 0 somewhere
    ("consistent", 0.004, 1, PidGains.preset("zn_paper")),
    ("paper", 0.004, -1, PidGains.preset("zn_paper")),
    ("consistent", 0.0, -1, PidGains(kp=(0.1, 2.0, 0.6), ki=(0.0, 190.0, 0.0), kd=(0.0025, 0.0, 1e-4))),
    ("paper", 0.0, 1, PidGains.preset("zn_paper_p")),
]


def random_states(rng, n_states, n):
    scale = np.concatenate([[0.05, 0.01, 0.01], [0.02] * 3, [0.1, 0.02, 0.02], [0.2] * 3,  # plant
                            [0.15] * 3, [0.1] * 3, [0.3] * (n_states - 18)])  # I, v, l
    return rng.normal(size=(n, n_states)) * scale


@pytest.mark.parametrize("coupling, lag, sign, gains", RHS_CASES)
def test_pid_ode_equals_oracle_rhs_at_random_states(fokker, coupling, lag, sign, gains):
    """ẋ of pid_system against oracle_closed_loop_rhs at 200 random states, runway inputs and
    reference rates, the limits (valve 0.3, force 1 kN on the left main: stroke 0.215) binding in part of them;
    states whose command lies within 1e-6 of the limit (the kink) are skipped.
    Measured: ≤ 7.5e-15 of each block's largest entry (plant rates, accelerations, İ, v̇, l̇), with
    10–131 of the 200 commands past the limit per gear."""
    act = actuator(fokker, valve_lag=lag, valve_sign=sign, coupling=coupling, valve_limit=(0.3, 0.3, 0.3),
                   force_limit=(np.inf, 1000.0, np.inf))
    system = system_for(act)
    assert system is pid_system(coupling, lag > 0)
    p = pid_parameter_vector(fokker, gains, act)
    oracle_act = oracle_actuator(act)
    stroke = act.effective_valve_limit()
    assert stroke[1] < 0.3  # the force limit is the one that binds on the left main
    first_cmd = CLOSED_LOOP_OUTPUT_NAMES.index("valve_cmd_nose")
    rng = np.random.default_rng(7)
    n_states = closed_loop_state_size(oracle_act)
    assert system.n_states == n_states
    checked, worst = 0, 0.0
    saturated = np.zeros(3, int)
    for x in random_states(rng, n_states, 200):
        ground, ground_rate = rng.normal(size=3) * 0.05, rng.normal(size=3) * 0.5
        reference, reference_rate = rng.normal(size=3) * 0.01, rng.normal(size=3) * 0.1
        w = np.concatenate([ground, reference])  # r itself enters only through its rate (I carries ki·r)
        w_rate = np.concatenate([ground_rate, reference_rate])
        expected = oracle_closed_loop_rhs(0.0, x, fokker.values, ConstantRunway(ground, ground_rate), gain_dict(gains),
                                          oracle_act, reference_rate=lambda t: np.tile(reference_rate, (np.size(t), 1)))
        # the valve command σu, to skip the kinks of the saturation
        command = np.array(system.outputs(x, w, w_rate, p)).ravel()[first_cmd:first_cmd + 3]
        if np.any(np.abs(np.abs(command) - stroke) < 1e-6):
            continue
        saturated += np.abs(command) > stroke
        got = np.array(system.ode(x, w, w_rate, p)).ravel()
        blocks = [slice(0, 6), slice(6, 12), slice(12, 15), slice(15, 18)] + ([slice(18, 21)] if lag else [])
        for block in blocks:
            scale = np.max(np.abs(expected[block]))
            difference = np.max(np.abs(got[block] - expected[block]))
            if scale == 0.0:  # İ with ki = 0 on every gear
                assert difference == 0.0
                continue
            worst = max(worst, difference / scale)
        checked += 1
    print(f"worst {worst:.1e}, {checked} states, saturated per gear {saturated}")
    assert checked > 150 and np.all(saturated >= 5) and np.all(checked - saturated > 20), (checked, saturated)
    assert worst <= 1e-10, worst


@pytest.mark.parametrize("coupling, lag, sign, gains", RHS_CASES)
def test_oracle_jacobian_equals_casadi_jacobian(fokker, coupling, lag, sign, gains):
    """The oracle's analytic Jacobian (what its Radau runs use) against CasADi's exact one of the
    same ODE, at random states. Measured: ≤ 1e-16 of the largest entry."""
    act = actuator(fokker, valve_lag=lag, valve_sign=sign, coupling=coupling, valve_limit=(0.3, 0.3, 0.3))
    system = system_for(act)
    x, w, w_rate, p = (ca.SX.sym(n, system.ode.size1_in(i)) for i, n in enumerate("xwrp"))
    jacobian = ca.Function("closed_loop_jacobian", [x, w, w_rate, p], [ca.jacobian(system.ode(x, w, w_rate, p), x)])
    oracle_jac = closed_loop_jacobian_function(fokker.values, gain_dict(gains), oracle_actuator(act))
    values = pid_parameter_vector(fokker, gains, act)
    rng = np.random.default_rng(3)
    for state in random_states(rng, system.n_states, 20):
        expected = oracle_jac(0.0, state)
        got = np.array(jacobian(state, np.zeros(6), np.zeros(6), values))
        assert np.max(np.abs(got - expected)) <= 1e-13 * np.max(np.abs(expected))


# ---------------------------------------------------------------- the paper bump response

BUMP_CASES = {
    # the default actuator: G from the static strut loads, valve lag 4 ms, sign +1, consistent coupling
    "default": {},
    "sign_minus_paper_coupling": {"valve_sign": -1, "coupling": "paper"},
    # a 0.2 valve limit: the main gears' valves saturate, the anti-windup acts
    "saturating": {"valve_limit": (0.2, 0.2, 0.2)},
}


@pytest.fixture(scope="module", params=list(BUMP_CASES))
def bump_pair(request, fokker):
    """(case, settings, CasADi CVODES result, oracle result) for the 10-s paper bump case at 1 ms with
    the paper's gains. Oracle: Radau, rtol 1e-10, atol 1e-12, analytic Jacobian, split at the bump
    ends (≈ 10 s each)."""
    act = actuator(fokker, **BUMP_CASES[request.param])
    gains = PidGains.preset("zn_paper")
    runway, grid = PaperBumps(), TimeGrid(10.0, 0.001)
    signal = lambda t: np.hstack([runway.elevation(t), np.zeros((np.size(t), 3))])
    result = simulate(system_for(act), signal, pid_parameter_vector(fokker, gains, act), grid, "cvodes",
                      breakpoints=runway.breakpoints())
    oracle = oracle_closed_loop_simulate(fokker.values, runway, grid.times, gain_dict(gains), oracle_actuator(act),
                                         method="Radau", rtol=1e-10, atol=1e-12)
    return request.param, act, result, oracle


@pytest.mark.slow
def test_paper_bump_closed_loop_matches_oracle(bump_pair):
    """Every compared column within 1e-6 of its peak (the requirement is 1e-5). Measured, worst
    column: default 2.3e-8 (roll_acc), sign −1 with the paper's coupling 1.8e-8 (valve_cmd_nose),
    saturating 1.5e-8 (roll_acc) — the size of CVODES's own error on the passive plant (2.0e-8,
    test_plant.py); a Radau oracle at rtol 1e-11 moves by 5e-10."""
    case, act, result, oracle = bump_pair
    errors = {c: peak_error(result[c], oracle[c]) for c in COMPARED}
    worst = max(errors, key=errors.get)
    assert errors[worst] < 1e-6, (case, worst, errors[worst])
    np.testing.assert_allclose(result.t, oracle["t"], rtol=0, atol=1e-12)
    assert np.max(np.abs(oracle["force_left"])) > 500.0  # the actuator acts


@pytest.mark.slow
def test_saturating_case_exercises_the_limit_and_the_anti_windup(bump_pair):
    """In the saturating case the mains' commands go well past the 0.2 limit (so sat and the
    back-calculation term are on the trajectory), the valves sit at the limit and the force at
    G·0.2²; in the other cases the valves stay inside the limit of 1."""
    case, act, result, oracle = bump_pair
    stroke = act.effective_valve_limit()
    for i, gear in enumerate(GEARS):
        assert np.max(np.abs(oracle[f"valve_{gear}"])) <= stroke[i] * (1 + 1e-9)
        assert np.max(np.abs(result[f"valve_{gear}"])) <= stroke[i] * (1 + 1e-9)
    commanded = max(np.max(np.abs(oracle[f"valve_cmd_{g}"])) for g in ("left", "right"))
    if case == "saturating":
        assert commanded > 2.0 * stroke[1]
        saturated = np.abs(oracle["valve_cmd_left"]) > stroke[1]
        assert saturated.mean() > 0.01  # ≥ 100 ms of the record with the valve saturated
        assert np.max(np.abs(result["force_left"])) == pytest.approx(act.servo_gain[1] * 0.2 ** 2, rel=1e-6)
    else:
        assert commanded < stroke[1]


# A distinct value for every named controller slot (and τ_d, T_t off their defaults), by meaning.
NAMED_SETTINGS = {"kp": (0.3, 1.7, 2.9), "ki": (4.0, 120.0, 75.0), "kd": (0.004, 0.0007, 0.0019),
                  "servo_gain": (9.0e3, 2.1e4, 2.6e4), "valve_stroke_limit": (0.35, 0.25, 0.3)}


@pytest.mark.parametrize("coupling, lag", [("consistent", 0.006), ("paper", 0.003), ("consistent", 0.0)])
def test_every_named_controller_parameter_is_read_as_its_name_says(fokker, coupling, lag):
    """zn_tune and the NLP write values into the parameter vector by name (CONTROLLER_PARAMETER_NAMES).
    With every slot filled by its name from NAMED_SETTINGS, the ODE of pid_system equals the oracle's
    given the same values by meaning (gains, G, stroke, τ_d, τ_v, σ, T_t), at random states, some
    past the limit; and pid_parameter_vector builds exactly that vector."""
    tau_d, sign, tracking = 0.0031, -1.0, 0.083
    by_name = {f"{k}_{g}": v[i] for k, v in NAMED_SETTINGS.items() for i, g in enumerate(GEARS)}
    by_name.update(derivative_filter=tau_d, valve_lag=lag, valve_sign=sign, tracking_time=tracking)
    assert set(by_name) == set(CONTROLLER_PARAMETER_NAMES)
    vector = np.concatenate([fokker.vector(), [by_name[name] for name in CONTROLLER_PARAMETER_NAMES]])
    gains = PidGains(kp=NAMED_SETTINGS["kp"], ki=NAMED_SETTINGS["ki"], kd=NAMED_SETTINGS["kd"])
    act = ActuatorSettings(servo_gain=NAMED_SETTINGS["servo_gain"], valve_limit=NAMED_SETTINGS["valve_stroke_limit"],
                           valve_lag=lag, valve_sign=int(sign), coupling=coupling)
    np.testing.assert_array_equal(pid_parameter_vector(fokker, gains, act, tau_d, tracking), vector)
    oracle_act = {"servo_gain": NAMED_SETTINGS["servo_gain"], "stroke_limit": NAMED_SETTINGS["valve_stroke_limit"],
                  "valve_lag": lag, "valve_sign": sign, "coupling": coupling, "derivative_filter": tau_d,
                  "tracking_time": tracking}
    system = pid_system(coupling, lag > 0)
    rng = np.random.default_rng(13)
    saturated = 0
    for x in random_states(rng, system.n_states, 30):
        ground, ground_rate = rng.normal(size=3) * 0.05, rng.normal(size=3) * 0.5
        expected = oracle_closed_loop_rhs(0.0, x, fokker.values, ConstantRunway(ground, ground_rate),
                                          {k: NAMED_SETTINGS[k] for k in ("kp", "ki", "kd")}, oracle_act)
        w, w_rate = np.concatenate([ground, np.zeros(3)]), np.concatenate([ground_rate, np.zeros(3)])
        command = np.array(system.outputs(x, w, w_rate, vector)).ravel()[
            CLOSED_LOOP_OUTPUT_NAMES.index("valve_cmd_nose"):][:3]
        saturated += int(np.any(np.abs(command) > NAMED_SETTINGS["valve_stroke_limit"]))
        got = np.array(system.ode(x, w, w_rate, vector)).ravel()
        for block in (slice(0, 12), slice(12, 15), slice(15, 18), slice(18, None)):
            if got[block].size:
                np.testing.assert_allclose(got[block], expected[block], rtol=0,
                                           atol=1e-12 * np.max(np.abs(expected[block])))
    assert 0 < saturated < 30, saturated
