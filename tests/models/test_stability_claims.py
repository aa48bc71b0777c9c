"""The README's "an unstable loop is not a result", on the describing-function branch of the verdict
(models.stability.assess): a record whose loop, linearised through the describing function of
F = G l|l| at the valve amplitude the record reached, is unstable is rejected with that reason, and
an instability only at full valve (where the record never went) is a warning, not a reason.

Which loop is unstable at which amplitude is decided here by the independent oracle
(tests/oracle.py: the analytic closed-loop Jacobian, written from the equations, at the valve
stroke l0 whose slope 2 G l0 is the describing function N(A) = 8 G A / (3π)), never by the code under
test. The records are synthetic: struts that decay back to equilibrium well inside their travel, so
the describing-function branch is the only thing that can reject them.
"""
import numpy as np
import pytest

from activegear.models.controllers import DEFAULT_DERIVATIVE_FILTER, DEFAULT_TRACKING_TIME, PidGains
from activegear.models.parameters import load_parameters
from activegear.models.stability import assess
from tests.models.test_stability import pid_gear, synthetic
from tests.oracle import closed_loop_jacobian_function

GEARS = ("nose", "left", "right")
# The twin's eigenvalues agree with the oracle's to 1e-7 relative
# (test_stability.test_describing_function_twin_matches_the_oracle_jacobian). An amplitude is used
# below only where the oracle's abscissa is this far from 0 (1/s): over 100 × that agreement times the
# loop's largest |λ| (2.7e3 1/s: 2.7e-4 1/s), so the oracle and the code cannot disagree on its sign.
SIGN_MARGIN = 0.05


@pytest.fixture(scope="module")
def fokker():
    return load_parameters()


def oracle_abscissa(fokker, act, sign, amplitude):
    """(spectral abscissa, largest |λ|) of the oracle's closed loop linearised with the servo at its
    describing function at valve amplitude `amplitude` (one per gear), the three integral constants
    (exact zero eigenvalues: I + ki·s conserved) set aside."""
    actuator = {"servo_gain": act.servo_gain, "stroke_limit": act.valve_limit, "force_limit": None,
                "valve_lag": act.valve_lag, "valve_sign": sign, "coupling": "consistent",
                "derivative_filter": DEFAULT_DERIVATIVE_FILTER, "tracking_time": DEFAULT_TRACKING_TIME}
    gains = PidGains.preset("zn_paper")
    jac = closed_loop_jacobian_function(fokker.values, {"kp": gains.kp, "ki": gains.ki, "kd": gains.kd}, actuator)
    y = np.zeros(21)  # with the valve lag: plant 12, integral 3, filter 3, valve 3
    y[18:21] = 4.0 * amplitude / (3.0 * np.pi)  # l0 = N(A) / (2G)
    eigs = np.linalg.eigvals(jac(0.0, y))
    scale = float(np.max(np.abs(eigs)))
    order = np.argsort(np.abs(eigs))
    assert np.all(np.abs(eigs[order[:3]]) <= 1e-9 * scale)  # the integral constants, and only three
    return float(np.max(np.delete(eigs, order[:3]).real)), scale


def settled_record(valve_peak):
    """10 s that return to equilibrium: struts decaying from 1 mm (far inside their travel), the
    valve decaying from `valve_peak` at t = 0 (its largest |value|: the record's amplitude)."""
    t = np.linspace(0.0, 10.0, 10001)
    decaying = np.exp(-t) * np.cos(10.0 * t)
    record = synthetic(t, [1e-3 * decaying] * 3)
    for g in GEARS:
        record.columns[f"valve_{g}"] = valve_peak * decaying
    return record


def test_a_loop_unstable_at_the_reached_valve_amplitude_is_rejected_for_it(fokker):
    """Valve sign −1 (the ki term a negative spring): the oracle's loop is stable at equilibrium
    (the quadratic servo has zero slope at l = 0) and unstable at the describing function of
    amplitude 0.5. A settled record that reached 0.5 is therefore not a result: not accepted, the
    reason the describing function at the record's peak, coded "unstable"; nothing else is wrong
    with it. With sign +1 (the oracle: stable at 0.5) the same record is accepted."""
    system, vector, act = pid_gear(fokker, sign=-1)
    small, scale = oracle_abscissa(fokker, act, -1, 0.0)
    at_peak, _ = oracle_abscissa(fokker, act, -1, 0.5)
    assert small < -SIGN_MARGIN and at_peak > SIGN_MARGIN and 100 * 1e-7 * scale < SIGN_MARGIN
    verdict = assess(system, vector, settled_record(0.5), fokker)
    assert not verdict["accepted"] and not verdict["stable"]
    assert verdict["reason_codes"] == ["unstable"]
    assert len(verdict["reasons"]) == 1
    assert "record peak valve amplitude is unstable" in verdict["reasons"][0]
    assert "describing function" in verdict["reasons"][0]
    entry = next(e for e in verdict["describing_function"] if e["at"] == "record peak")
    assert entry["amplitude"] == {g: 0.5 for g in GEARS}  # the record's own peak, exactly
    assert entry["spectral_abscissa"] == pytest.approx(at_peak, abs=1e-7 * scale)  # the oracle's loop

    good_system, good_vector, good_act = pid_gear(fokker, sign=1)
    assert oracle_abscissa(fokker, good_act, 1, 0.5)[0] < -SIGN_MARGIN
    assert oracle_abscissa(fokker, good_act, 1, 1.0)[0] < -SIGN_MARGIN
    good = assess(good_system, good_vector, settled_record(0.5), fokker)
    assert good["accepted"] and good["reasons"] == [] and good["reason_codes"] == []


def test_an_instability_only_at_full_valve_is_a_warning_not_a_reason(fokker):
    """Valve sign −1, a record that reached only 0.05 of the valve: the oracle's loop is stable at
    that amplitude and unstable at full valve (1). The record never went there: accepted, with
    the full-valve instability as a warning."""
    system, vector, act = pid_gear(fokker, sign=-1)
    assert oracle_abscissa(fokker, act, -1, 0.05)[0] < -SIGN_MARGIN
    assert oracle_abscissa(fokker, act, -1, float(act.valve_limit[0]))[0] > SIGN_MARGIN
    verdict = assess(system, vector, settled_record(0.05), fokker)
    assert verdict["accepted"] and verdict["reasons"] == [] and verdict["reason_codes"] == []
    assert any("full valve valve amplitude is unstable" in w for w in verdict["warnings"])
