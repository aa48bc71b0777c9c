"""The active gear: servo law, PID with filtered derivative and anti-windup, the closed loop on both
integrator paths, and the checks that tie it to the passive model."""
import numpy as np
import pytest

from activegear.models.actuator import ActuatorSettings, default_servo_gain, servo_force, servo_gain
from activegear.models.controllers import GAIN_PRESETS, PidGains, pid_parameter_vector, system_for
from activegear.models.runway import GearTrack, PaperBumps
from activegear.models.runway_random import ShapingFilterRunway
from activegear.models.simulation import passive_system, simulate

PLANT_COLUMNS = ("bounce", "pitch", "roll", "bounce_acc", "pitch_acc", "roll_acc", "wheel_nose", "wheel_left",
                 "wheel_right", "strut_nose", "strut_left", "strut_right", "tyre_force_nose", "tyre_force_left",
                 "tyre_force_right")
CONTRACT_COLUMNS = PLANT_COLUMNS[:12] + ("force_nose", "force_left", "force_right")


def with_reference(runway):
    return lambda t: np.hstack([runway.elevation(t), np.zeros((np.size(t), 3))])


def actuator(fokker, **changes):
    settings = dict(servo_gain=tuple(default_servo_gain(fokker.static_state()["strut_load"])))
    settings.update(changes)
    return ActuatorSettings(**settings)


def run(fokker, grid, act, gains="zn_paper", integrator="cvodes", runway=None, **kw):
    runway = runway or PaperBumps()
    gains = PidGains.preset(gains) if isinstance(gains, str) else gains
    return simulate(system_for(act), with_reference(runway), pid_parameter_vector(fokker, gains, act, **kw), grid,
                    integrator, breakpoints=runway.breakpoints())


def peak_error(a, b):
    scale = np.max(np.abs(b))
    return np.max(np.abs(a - b)) / scale if scale > 0 else np.max(np.abs(a - b))


def test_servo_gain_formula_and_laws():
    g = servo_gain(ka=2.0e9, Cd=0.61, w=2e-5, p_accum=20.7e6, p_res=0.34e6, rho=850.0)
    assert g == pytest.approx(2.0e9 * (0.61 * 2e-5) ** 2 * (20.7e6 - 0.34e6) / 850.0, rel=1e-14)
    assert servo_gain(2.0e9, 0.61, 2e-5, 20.7e6, 0.34e6, 850.0, law="orifice") == pytest.approx(2 * g)
    with pytest.raises(ValueError):
        servo_gain(1.0, 0.6, 1e-5, 1e6, 2e6, 850.0)
    assert servo_force(np.array([-2.0, 0.5]), 10.0) == pytest.approx([-40.0, 2.5])


def test_default_servo_gain_matches_its_physical_reading(fokker):
    """actuator.py's worked example: 20 mm² port, 3000 psi supply, ka from a strut orifice law."""
    main_load = fokker.static_state()["strut_load"][1]
    piston, orifice, cd, rho = main_load / 10e6, 4.0358e-5, 0.61, 850.0
    ka = piston * rho / (2 * cd ** 2 * orifice ** 2)
    assert ka == pytest.approx(6.05e9, rel=1e-3)
    g = servo_gain(ka, cd, 2e-5, 20.7e6, 0.34e6, rho)
    assert g == pytest.approx(default_servo_gain(fokker.static_state()["strut_load"])[1], rel=1e-3)


def test_presets_are_the_papers_tables():
    gains = PidGains.preset("zn_paper")
    assert gains.kp == (0.1, 0.6, 0.6) and gains.ki == (1.0, 190.0, 190.0) and gains.kd == (0.0025, 1e-4, 1e-4)
    assert PidGains.preset("zn_paper_pi").kd == (0.0, 0.0, 0.0)
    assert PidGains.preset("zn_paper_p").ki == (0.0, 0.0, 0.0)
    assert set(GAIN_PRESETS) == {"zn_paper", "zn_paper_p", "zn_paper_pi"}
    assert PidGains.from_table({"nose": {"kp": 1}, "left": {"ki": 2}, "right": {"kd": 3}}).as_table()["right"]["kd"] == 3


@pytest.mark.slow
@pytest.mark.parametrize("integrator, tolerance", [("fixed", 1e-12), ("cvodes", 1e-7)])
def test_zero_servo_gain_reproduces_the_passive_gear(fokker, grid, integrator, tolerance):
    """G = 0: the controller runs but no force acts. The fixed path is the same arithmetic (measured
    ≤ 1e-15); CVODES differs only by its error control over the extra states (measured 2.1e-8, the
    size of CVODES's own error against the SciPy oracle, 2.0e-8 in test_plant.py)."""
    passive = simulate(passive_system(), PaperBumps().elevation, fokker.vector(), grid, integrator,
                       breakpoints=PaperBumps().breakpoints())
    active = run(fokker, grid, actuator(fokker, servo_gain=(0.0, 0.0, 0.0)), integrator=integrator)
    assert np.all(active.gear("force") == 0.0)
    worst = max(peak_error(active[c], passive[c]) for c in PLANT_COLUMNS)
    assert worst <= tolerance, worst


@pytest.mark.slow
@pytest.mark.parametrize("runway_name", ["bumps", "random"])
def test_fixed_path_matches_cvodes_for_the_closed_loop(fokker, grid, runway_name):
    """Every timeseries column and the valve stroke within 1e-4 of their peaks at the default step.
    Measured: bumps 2.3e-8; class E at 5 m/s 1.6e-5 (valve)."""
    runway = PaperBumps() if runway_name == "bumps" else ShapingFilterRunway(
        sigma=0.032, track=GearTrack(5.0, 9.7), seed=1, duration=10.0, mapping="delayed")
    act = actuator(fokker)
    ref = run(fokker, grid, act, runway=runway)
    fast = run(fokker, grid, act, runway=runway, integrator="fixed")
    columns = CONTRACT_COLUMNS + ("valve_nose", "valve_left", "valve_right")
    errors = {c: peak_error(fast[c], ref[c]) for c in columns if np.max(np.abs(ref[c])) > 1e-8}
    worst = max(errors, key=errors.get)
    assert errors[worst] < 1e-4, (worst, errors[worst])
    assert np.max(np.abs(ref.gear("force"))) > 1e3  # the actuator really acts


@pytest.mark.slow  # ≈ 7 s on 2 cores: the fast tier stays under 5 min
def test_limits_hold(fokker, grid):
    act = actuator(fokker, valve_limit=(0.2, 0.2, 0.2), force_limit=(np.inf, 500.0, 500.0))
    result = run(fokker, grid, act, integrator="fixed")
    gain = np.array(act.servo_gain)
    stroke = act.effective_valve_limit()
    assert stroke[1] == pytest.approx(np.sqrt(500.0 / gain[1]))
    assert np.all(np.abs(result.gear("valve")) <= stroke + 1e-12)
    assert np.max(np.abs(result["force_left"])) <= 500.0 * (1 + 1e-9)
    assert np.max(np.abs(result["force_left"])) > 0.99 * 500.0  # the limit is reached, so it was tested
    assert np.max(np.abs(result["force_nose"])) <= gain[0] * 0.2 ** 2 * (1 + 1e-9)


def test_anti_windup_keeps_the_integral_near_the_limit(fokker, grid):
    """With the valve saturated, back-calculation (T_t = 0.05 s) holds the integral term near what
    the valve can deliver; with tracking switched off (T_t huge) it winds up."""
    act = actuator(fokker, valve_limit=(0.05, 0.05, 0.05))
    tracked = run(fokker, grid, act, integrator="fixed")
    wound = run(fokker, grid, act, integrator="fixed", tracking_time=1e9)
    assert np.max(np.abs(tracked["valve_cmd_left"])) < 0.5 * np.max(np.abs(wound["valve_cmd_left"]))
    assert np.max(np.abs(tracked.gear("pid_integral"))) < np.max(np.abs(wound.gear("pid_integral")))


@pytest.mark.slow
@pytest.mark.parametrize("sign", [1, -1])
def test_valve_sign_decides_whether_the_force_dissipates(fokker, grid, sign):
    """P-only, no valve lag, consistent coupling: F = σ G kp² ṡ|ṡ|·(−1), so with σ = +1 the actuator
    always opposes the strut's motion (F·ṡ ≤ 0, added damping, docs/model.md §4–5) and with σ = −1 feeds it."""
    act = actuator(fokker, valve_lag=0.0, valve_sign=sign)
    gains = PidGains(kp=(10.0, 10.0, 10.0), ki=(0.0, 0.0, 0.0), kd=(0.0, 0.0, 0.0))
    result = run(fokker, grid, act, gains=gains, integrator="fixed")
    power = result.gear("force") * result.gear("strut_rate")
    assert np.all(sign * power <= 1e-12)
    assert np.max(np.abs(power)) > 100.0  # W: the actuator does real work


def test_closed_loop_is_built_once_per_structure(fokker):
    a = system_for(actuator(fokker))
    b = system_for(actuator(fokker, servo_gain=(1.0, 2.0, 3.0), valve_sign=-1))
    c = system_for(actuator(fokker, valve_lag=0.0))
    assert a is b and a is not c
    assert a.n_parameters == len(pid_parameter_vector(fokker, PidGains.preset("zn_paper"), actuator(fokker)))
