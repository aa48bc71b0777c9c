"""The stability verdict (models.stability) and the start on the profile (models.plant
ground_equilibrium_state): each claim against an independent computation — the oracle's matrices
and analytic closed-loop Jacobian (tests/oracle.py), closed forms, synthetic records — and the
latching loop of issue 8 rejected by name."""
import numpy as np
import pytest

from activegear.models.actuator import ActuatorSettings, default_servo_gain
from activegear.models.controllers import (CONTROLLER_PARAMETER_NAMES, DEFAULT_DERIVATIVE_FILTER, DEFAULT_TRACKING_TIME,
                                PidGains, describing_function_twin, pid_parameter_vector, system_for)
from activegear.models.metrics import record_metrics
from activegear.models.parameters import GRAVITY, LIMIT_NAMES, SYMBOL_NAMES, load_parameters
from activegear.models.plant import ground_equilibrium_state
from activegear.models.runway import PaperBumps
from activegear.models.simulation import SimulationResult, TimeGrid, passive_system, simulate
from activegear.models.stability import (RETURN_TOLERANCE, assess, linearised_eigenvalues, return_to_equilibrium,
                              spectral_abscissa, stroke_check)
from tests.oracle import closed_loop_jacobian_function, oracle_jacobian

GEARS = ("nose", "left", "right")


@pytest.fixture(scope="module")
def fokker():
    return load_parameters()


def pid_gear(fokker, sign=1, factor=1.0, coupling="consistent", gains="zn_paper"):
    gain = tuple(factor * default_servo_gain(fokker.static_state()["strut_load"]))
    act = ActuatorSettings(servo_gain=gain, valve_sign=sign, coupling=coupling)
    return system_for(act), pid_parameter_vector(fokker, PidGains.preset(gains), act), act


def sorted_eigs(values):
    values = np.asarray(values)
    return values[np.lexsort((np.round(values.imag, 6), np.round(values.real, 6)))]


def test_stroke_travel_from_table1_by_hand(fokker):
    """Extension travel is the static compression N/ks (the linear spring unloads there);
    compression travel the rest of the stroke. Hand computation from Table 1."""
    w = 22000.0 * GRAVITY
    nose_load, main_load = w * 1.94 / 9.70, w * 7.76 / 9.70 / 2
    travel = fokker.strut_travel()
    np.testing.assert_allclose(travel["extension"], [nose_load / 6.73e5, main_load / 4.08e5, main_load / 4.08e5], rtol=1e-12)
    np.testing.assert_allclose(travel["compression"], 0.40 - travel["extension"], rtol=1e-12)
    assert set(LIMIT_NAMES) <= set(fokker.values) and not set(LIMIT_NAMES) & set(SYMBOL_NAMES)


def test_stroke_shorter_than_static_compression_is_refused():
    from activegear.models.parameters import ParameterError
    with pytest.raises(ParameterError, match="stroke2"):
        load_parameters(overrides={"stroke2": 0.1})  # main static compression is 0.21 m


def test_passive_spectral_abscissa_is_the_oracles_slowest_pole(fokker):
    eigs = linearised_eigenvalues(passive_system(), fokker.vector())
    oracle = np.linalg.eigvals(oracle_jacobian(fokker.values))
    np.testing.assert_allclose(sorted_eigs(eigs), sorted_eigs(oracle), rtol=1e-9, atol=1e-9)
    assert spectral_abscissa(eigs)[0] == pytest.approx(np.max(oracle.real), rel=1e-9)
    assert spectral_abscissa(eigs)[0] < 0


def test_integral_zero_eigenvalues_are_set_aside_and_only_those(fokker):
    system, vector, _ = pid_gear(fokker)
    eigs = linearised_eigenvalues(system, vector)
    assert np.sum(np.abs(eigs) < 1e-9) == 3  # one per gear: I + ki s conserved
    abscissa, dropped = spectral_abscissa(eigs, 3)
    assert dropped == 3 and abscissa < 0
    # a genuinely unstable eigenvalue is never set aside, whatever the count
    assert spectral_abscissa(np.array([0.0, 0.5, -1.0]), 3)[0] == 0.5


@pytest.mark.parametrize("sign", [1, -1])
def test_describing_function_twin_matches_the_oracle_jacobian(fokker, sign):
    """The twin (F = N l) against the oracle's analytic Jacobian of F = G l|l| at a valve stroke l0
    where its slope 2 G l0 equals N(A) = 8 G A / (3π): the same matrix, built independently."""
    system, vector, act = pid_gear(fokker, sign=sign)
    amplitude = 0.6
    twin, twin_vector = describing_function_twin(system, vector, amplitude)
    oracle_act = {"servo_gain": act.servo_gain, "stroke_limit": act.valve_limit, "force_limit": None,
                  "valve_lag": act.valve_lag, "valve_sign": sign, "coupling": "consistent",
                  "derivative_filter": DEFAULT_DERIVATIVE_FILTER, "tracking_time": DEFAULT_TRACKING_TIME}
    gains = PidGains.preset("zn_paper")
    jac = closed_loop_jacobian_function(fokker.values, {"kp": gains.kp, "ki": gains.ki, "kd": gains.kd}, oracle_act)
    y = np.zeros(21)
    y[18:21] = 8.0 * amplitude / (3.0 * np.pi) / 2.0  # l0 = N/(2G)
    oracle = np.linalg.eigvals(jac(0.0, y))
    np.testing.assert_allclose(sorted_eigs(linearised_eigenvalues(twin, twin_vector)), sorted_eigs(oracle),
                               rtol=1e-7, atol=1e-7)


def test_valve_sign_minus_one_with_integral_is_a_negative_spring(fokker):
    """With valve sign −1 the ki term pushes a compressed strut further in: the describing-function
    loop has a positive real eigenvalue; with +1 it does not."""
    for sign, unstable in ((1, False), (-1, True)):
        system, vector, _ = pid_gear(fokker, sign=sign)
        twin = describing_function_twin(system, vector, 0.5)
        abscissa = spectral_abscissa(linearised_eigenvalues(*twin), 3)[0]
        assert (abscissa > 0) is unstable


def test_ground_equilibrium_is_an_equilibrium_of_both_loops(fokker):
    ground = np.array([-0.126, 0.067, 0.02])
    x_plant = ground_equilibrium_state(fokker.vector(), ground)
    assert np.allclose(x_plant[3:6], ground) and np.allclose(x_plant[6:], 0)
    for system, vector in ((passive_system(), fokker.vector()), pid_gear(fokker)[:2],
                           pid_gear(fokker, sign=-1, coupling="paper")[:2]):
        x = np.zeros(system.n_states)
        x[:12] = x_plant
        w = np.concatenate([ground, np.zeros(system.n_inputs - 3)])
        xdot = np.array(system.ode(x, w, np.zeros(system.n_inputs), vector)).ravel()
        assert np.max(np.abs(xdot)) < 1e-9
        y = dict(zip(system.output_names, np.array(system.outputs(x, w, np.zeros(system.n_inputs), vector)).ravel()))
        for g in GEARS:
            assert abs(y[f"strut_{g}"]) < 1e-12 and abs(y[f"tyre_compression_{g}"]) < 1e-12


def synthetic(t, strut, bounce=None, ground=0.0):
    columns = {f"ug_{g}": np.full_like(t, ground) for g in GEARS}
    columns.update({f"strut_{g}": s for g, s in zip(GEARS, strut)})
    columns["bounce"] = np.full_like(t, ground) if bounce is None else bounce
    return SimulationResult(t, columns)


def test_return_to_equilibrium_on_synthetic_records(fokker):
    t = np.linspace(0, 10, 10001)
    decaying = 0.01 * np.exp(-t) * np.sin(10 * t)
    ok = return_to_equilibrium(synthetic(t, [decaying] * 3), fokker)
    assert ok["returned"]
    latched = 0.09 * (1 - np.exp(-t))  # runs away and is held: ends at ≈ its whole excursion
    bad = return_to_equilibrium(synthetic(t, [decaying, latched, -latched]), fokker)
    assert not bad["returned"] and bad["failing"] == ["strut_left", "strut_right"]
    creeping = 0.002 * t  # still moving at the end
    slow = return_to_equilibrium(synthetic(t, [decaying, decaying, creeping]), fokker)
    assert slow["signals"]["strut_right"]["drift_rate"] == pytest.approx(0.002, rel=1e-9)
    assert not slow["returned"]
    # the bounce is judged relative to the ground under the wheels: a level offset is equilibrium
    level = return_to_equilibrium(synthetic(t, [decaying] * 3, ground=-0.03), fokker)
    assert level["returned"] and abs(level["signals"]["bounce"]["offset"]) < 1e-12
    assert RETURN_TOLERANCE < 1


def test_stroke_check_flags_a_strut_beyond_its_travel(fokker):
    t = np.linspace(0, 1, 101)
    travel = fokker.strut_travel()
    strut = [0.5 * travel["extension"][0] * np.sin(6 * t), -1.1 * travel["compression"][1] * np.sin(3 * t) ** 2,
             np.zeros_like(t)]
    check = stroke_check(synthetic(t, strut), fokker)
    assert check["nose"]["within"] and not check["left"]["within"] and check["right"]["used"] == 0
    assert check["left"]["used"] == pytest.approx(1.1 * np.max(np.sin(3 * t) ** 2), rel=1e-9)


@pytest.fixture(scope="module")
def bump_grid():
    return TimeGrid(10.0, 0.001)


def run(system, vector, grid, runway=PaperBumps()):
    return simulate(system, lambda t: np.hstack([runway.elevation(t), np.zeros((np.size(t), system.n_inputs - 3))])
                    if system.n_inputs > 3 else runway.elevation(t), vector, grid, "cvodes",
                    breakpoints=runway.breakpoints())


@pytest.mark.slow
def test_the_latch_of_issue_8_is_rejected_and_the_paper_gains_are_not(fokker, bump_grid):
    """Valve sign −1, G × 2 (the servo-gain sweep's former 'best'): the main struts run away to the
    valve limit and stay there. Rejected, by name. The paper's gains with sign +1: accepted."""
    system, vector, _ = pid_gear(fokker, sign=-1, factor=2.0)
    verdict = assess(system, vector, run(system, vector, bump_grid), fokker)
    assert not verdict["stable"]
    text = " ".join(verdict["reasons"])
    assert "does not return to equilibrium: strut_left" in text and "strut_right" in text
    assert "describing function" in text
    assert verdict["reason_codes"] == ["unstable", "no_return"]  # what code branches on, not the text
    assert verdict["valve_at_limit_fraction"]["left"] > 0.3
    good_system, good_vector, _ = pid_gear(fokker, sign=1)
    good = assess(good_system, good_vector, run(good_system, good_vector, bump_grid), fokker)
    assert good["stable"] and good["reasons"] == [] and good["reason_codes"] == []
    assert max(good["stroke_used"].values()) < 0.2


def test_displacement_rms_is_about_the_mean():
    t = np.linspace(0, 1, 1001)
    columns = {c: np.zeros_like(t) for c in ("bounce_acc", "pitch_acc", "roll_acc")}
    columns.update(bounce=-0.029 + 0.01 * np.sin(2 * np.pi * 5 * t), pitch=np.full_like(t, 0.2), roll=np.zeros_like(t))
    for g in GEARS:
        columns[f"strut_{g}"] = np.zeros_like(t)
        columns[f"tyre_force_{g}"] = np.ones_like(t)
        columns[f"force_{g}"] = np.zeros_like(t)
        columns[f"strut_rate_{g}"] = np.zeros_like(t)
    m = record_metrics(SimulationResult(t, columns))
    assert m["rms"]["bounce"] == pytest.approx(0.01 / np.sqrt(2), rel=1e-3)
    assert m["mean"]["bounce"] == pytest.approx(-0.029, abs=1e-4)
    # a constant's mean is itself to pairwise summation's log₂(n)·eps of 0.2 (≤ 4.4e-16; measured 1 ulp)
    assert m["rms"]["pitch"] == pytest.approx(0.0, abs=1e-15)


def test_a_short_record_rejects_a_stable_linear_loop_and_a_servo_loop_alike(fokker):
    """The same unsettled record is rejected (`no_return`) for the passive (linear, stable) gear and
    for the quadratic-servo PID loop: one rule for every law. Only the words differ: the linear loop's
    reason says it is still moving at the end of the record (lengthen the record)."""
    t = np.linspace(0, 2, 2001)
    unsettled = 0.01 * (1 - np.exp(-t / 1.53))  # the passive 0.1 Hz pole still relaxing
    record = synthetic(t, [unsettled] * 3)
    passive = assess(passive_system(), fokker.vector(), record, fokker)
    assert not passive["stable"] and passive["reason_codes"] == ["no_return"]
    assert all("has not returned to equilibrium by the end of the record" in r for r in passive["reasons"])
    system, vector, _ = pid_gear(fokker)
    servo = assess(system, vector, record, fokker)
    assert not servo["stable"] and any("does not return to equilibrium" in r for r in servo["reasons"])
    assert servo["reason_codes"] == ["no_return"]


def test_a_strut_bottomed_out_by_its_static_load_has_used_its_whole_travel(fokker):
    """ks so soft that N/ks exceeds the stroke: no compression travel is left, so any record is
    over-stroke (a strut design may ask for such a strut; the fraction must not flip sign)."""
    import dataclasses

    from activegear.models.stability import stroke_check

    soft = dataclasses.replace(fokker, values={**fokker.values, "ks2": 1.0e5, "ks3": 1.0e5})
    record = {f"strut_{g}": np.array([0.0, -1e-3, 0.0]) for g in ("nose", "left", "right")}
    check = stroke_check(record, soft)
    assert check["left"]["used"] == float("inf") and not check["left"]["within"]
    assert check["nose"]["within"]


def test_on_ground_still_rough_at_the_end_only_the_offset_is_judged(fokker):
    """Where the ground under the wheels still moves over the end window (a rough runway), a strut
    swinging through it has a slope no drift test can tell from its response: the drift is not
    judged (said in the record), the mean offset still is."""
    t = np.linspace(0, 4, 4001)
    # a swing whose half period is the end window [3.2, 4] s: zero mean there, rising through it
    swing = 0.01 * np.sin(2 * np.pi * 0.625 * (t - 3.6))
    rough = 0.005 * np.sin(2 * np.pi * 1.3 * t)  # ground moving under every wheel
    still = return_to_equilibrium(synthetic(t, [swing] * 3), fokker)
    # the same strut record: judged on its slope on still ground, not on moving ground
    assert still["drift_judged"] and not still["returned"]
    record = synthetic(t, [swing] * 3)
    for g in GEARS:
        record.columns[f"ug_{g}"] = rough
    record.columns["bounce"] = rough
    moving = return_to_equilibrium(record, fokker)
    assert not moving["drift_judged"] and moving["returned"]
    assert moving["ground_motion_m"] == pytest.approx(np.ptp(rough[t >= 3.2 - 1e-12]), rel=1e-12)
    offset = synthetic(t, [swing + 0.01] * 3)  # the same swing 10 mm off equilibrium: the offset is judged
    for g in GEARS:
        offset.columns[f"ug_{g}"] = rough
    offset.columns["bounce"] = rough
    shifted = return_to_equilibrium(offset, fokker)
    assert not shifted["drift_judged"] and not shifted["returned"]
