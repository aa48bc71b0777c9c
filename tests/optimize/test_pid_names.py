"""The PID-gain NLP picks its decision variables by name (issue 9, item 2): the decision list
(GAIN_PARAMETERS, in GAIN_ORDER) writes each gain into the closed-loop parameters it names, in
`with_gains` and in the NLP's own parameter vector alike, and a decision list with two names
exchanged fails these checks. Numbers typed here, all distinct, so any exchange shows."""
import casadi as ca
import numpy as np
import pytest

from activegear.models.actuator import ActuatorSettings
from activegear.models.controllers import PidGains, pid_parameter_vector, pid_system
from activegear.models.simulation import ParameterNameError, TimeGrid, input_cubics, simulate
from activegear.optimize import pid as nlp
from tests.oracle import oracle_closed_loop_rhs

GEARS = ("nose", "left", "right")
# The NLP's variables in their documented order (module docstring, README): nose kp, ki, kd, then
# main kp, ki, kd (both mains). Typed here, not read from GAIN_ORDER.
DOCUMENTED_ORDER = ("kp_nose", "ki_nose", "kd_nose", "kp_main", "ki_main", "kd_main")
TRIAL_GAINS = np.array([0.7, 11.0, 0.013, 3.1, 170.0, 0.0042])
# What the trial point means, parameter by parameter of the closed loop.
TRIAL_NAMED = {"kp_nose": 0.7, "ki_nose": 11.0, "kd_nose": 0.013, "kp_left": 3.1, "kp_right": 3.1,
               "ki_left": 170.0, "ki_right": 170.0, "kd_left": 0.0042, "kd_right": 0.0042}
TRIAL_TABLE = {"kp": (0.7, 3.1, 3.1), "ki": (11.0, 170.0, 170.0), "kd": (0.013, 0.0042, 0.0042)}
ACTUATOR = ActuatorSettings(servo_gain=(1.2e5, 2.1e5, 2.1e5), valve_limit=(0.8, 0.9, 0.9), valve_sign=-1)


@pytest.fixture(scope="module")
def base(fokker):
    return pid_parameter_vector(fokker, PidGains.preset("zn_paper"), ACTUATOR)


def intended(base, system=None):
    system = system or pid_system()
    return system.parameter_vector(base, **TRIAL_NAMED)


def nlp_vector(system, base, gains):
    """The parameter vector the NLP integrates at decision values `gains` (its own mapping)."""
    z = ca.MX.sym("z", len(nlp.GAIN_ORDER))
    return np.array(ca.Function("p", [z], [nlp.decision_parameters(system, base, z)])(gains)).ravel()


def test_the_decision_list_is_the_documented_one():
    assert nlp.GAIN_ORDER == DOCUMENTED_ORDER
    assert nlp.gains_table(TRIAL_GAINS) == {"nose": {"kp": 0.7, "ki": 11.0, "kd": 0.013},
                                            "main": {"kp": 3.1, "ki": 170.0, "kd": 0.0042}}
    system = pid_system()
    assert nlp.gain_indices(system) == {name: [system.parameter_index(p) for p in params]
                                        for name, params in zip(DOCUMENTED_ORDER, (
                                            ["kp_nose"], ["ki_nose"], ["kd_nose"], ["kp_left", "kp_right"],
                                            ["ki_left", "ki_right"], ["kd_left", "kd_right"]))}


@pytest.mark.parametrize("structure", [("consistent", True), ("paper", False)])
def test_with_gains_and_the_nlp_set_the_gains_by_name(structure, base):
    """with_gains and the NLP's vector both equal the base with the trial gains set by name, and
    nothing else changed; for any PID loop (every one has the same names)."""
    system = pid_system(*structure)
    expected = intended(base, system)
    np.testing.assert_array_equal(nlp.with_gains(base, TRIAL_GAINS, system), expected)
    np.testing.assert_array_equal(nlp.with_gains(base, TRIAL_GAINS), expected)  # default system: same names
    np.testing.assert_array_equal(nlp_vector(system, base, TRIAL_GAINS), expected)
    changed = {system.parameter_names[i] for i in np.flatnonzero(expected != base)}
    assert changed == set(TRIAL_NAMED)


def test_the_gains_are_where_the_loop_reads_them(base, fokker):
    """The loop with the NLP's vector at the trial point is the oracle's loop with the trial gains
    per gear (tests/oracle.py, written from docs/model.md): the names the decision list writes
    are the gains the equations use. Off the valve limits, at random states."""
    system = pid_system()
    vector = nlp_vector(system, base, TRIAL_GAINS)
    actuator = {"servo_gain": ACTUATOR.servo_gain, "stroke_limit": ACTUATOR.effective_valve_limit(),
                "valve_lag": ACTUATOR.valve_lag, "valve_sign": ACTUATOR.valve_sign, "coupling": ACTUATOR.coupling,
                "derivative_filter": system.parameter_value(vector, "derivative_filter"),
                "tracking_time": system.parameter_value(vector, "tracking_time")}

    class Flat:
        def elevation(self, t):
            return np.zeros((np.size(t), 3))

        elevation_rate = elevation

    rng = np.random.default_rng(11)
    for _ in range(5):
        x = rng.normal(size=system.n_states) * 1e-3
        expected = oracle_closed_loop_rhs(0.0, x, fokker.values, Flat(), TRIAL_TABLE, actuator)
        got = np.array(system.ode(x, np.zeros(6), np.zeros(6), vector)).ravel()
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12 * np.max(np.abs(expected)))


EXCHANGES = [("kp_main", "ki_main"), ("kp_nose", "kd_nose"), ("kd_nose", "kd_main")]


@pytest.mark.parametrize("first,second", EXCHANGES)
def test_an_exchanged_decision_list_fails_these_checks(first, second, base, monkeypatch):
    """Two names exchanged in the decision list — in its order or in the parameters an entry sets —
    give vectors that differ from the intended one (so the tests above fail)."""
    system = pid_system()
    expected = intended(base, system)
    order = list(nlp.GAIN_ORDER)
    i, j = order.index(first), order.index(second)
    order[i], order[j] = order[j], order[i]
    with monkeypatch.context() as m:
        m.setattr(nlp, "GAIN_ORDER", tuple(order))
        assert not np.array_equal(nlp.with_gains(base, TRIAL_GAINS, system), expected)
        assert not np.array_equal(nlp_vector(system, base, TRIAL_GAINS), expected)
    swapped = dict(nlp.GAIN_PARAMETERS)
    swapped[first], swapped[second] = swapped[second], swapped[first]
    with monkeypatch.context() as m:
        m.setattr(nlp, "GAIN_PARAMETERS", swapped)
        assert not np.array_equal(nlp.with_gains(base, TRIAL_GAINS, system), expected)
        assert not np.array_equal(nlp_vector(system, base, TRIAL_GAINS), expected)


def test_wrong_sizes_and_names_are_refused(base, monkeypatch):
    with pytest.raises(ValueError, match="expected 6 gains"):
        nlp.with_gains(base, TRIAL_GAINS[:5])
    with pytest.raises(ValueError, match="41 entries"):
        nlp.with_gains(base[:40], TRIAL_GAINS)
    monkeypatch.setitem(nlp.GAIN_PARAMETERS, "kp_main", ("kp_main",))
    with pytest.raises(ParameterNameError, match="no parameter 'kp_main'"):
        nlp.with_gains(base, TRIAL_GAINS)


def _bump(t):
    """A 10-mm, 40-ms cosine bump under the nose at 20 ms and under both mains 40 ms later (m);
    no strut reference."""
    t = np.atleast_1d(np.asarray(t, float))

    def one(start):
        s = np.clip((t - start) / 0.04, 0.0, 1.0)
        return 0.005 * (1 - np.cos(2 * np.pi * s))

    nose, mains = one(0.02), one(0.06)
    return np.column_stack([nose, mains, mains, np.zeros((t.size, 3))])


def test_the_nlp_objective_is_the_loop_with_the_gains_set_by_name(base):
    """The NLP's Functions (built without IPOPT and without JIT, to be quick) on a short record
    (0.2 s): its parameter vector at the trial point is the one
    set by name, and its objective is the mean-square bounce acceleration (samples t_0 … t_{N−1})
    of the same fixed path run with that vector, not through the NLP's mapping; at the trial point
    with kp_nose and kd_nose exchanged, the objective moves far beyond that agreement."""
    system = pid_system()
    grid = TimeGrid(0.2, 0.002)
    problem = nlp.build_problem(system, base, input_cubics(grid, _bump), grid, TRIAL_GAINS,
                                np.array([20.0, 300.0, 1.0] * 2), jit=False, solver=False)
    ones = np.ones(len(nlp.GAIN_ORDER))
    np.testing.assert_array_equal(np.array(problem.parameters(ones)).ravel(), intended(base, system))
    result = simulate(system, _bump, intended(base, system), grid, "fixed", jit=False)
    expected = float(np.mean(result["bounce_acc"][:-1] ** 2))
    assert float(problem.objective(ones)) == pytest.approx(expected, rel=1e-10)
    exchanged = TRIAL_GAINS[[2, 1, 0, 3, 4, 5]] / TRIAL_GAINS
    assert abs(float(problem.objective(exchanged)) / expected - 1) > 1e-3
