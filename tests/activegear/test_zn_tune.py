"""The zn_tune kind end to end: Ku and Pu against an independent Nyquist computation on the oracle's
matrices, the simulation check at 0.8 and 1.25 Ku (and what it finds), the classic PID rule, and the
README's zn_tune numbers."""
import json
import re
from pathlib import Path

import numpy as np
import pytest

from activegear.cli import main
from activegear.kinds.zn_tune import gear_ultimate_gain
from activegear.loader import load_study
from activegear.models.parameters import load_parameters
from tests.models.test_tuning import nyquist_ultimate

ROOT = Path(__file__).resolve().parents[2]
STUDIES = ROOT / "studies"
G_N = 9.81


def default_servo_gains(values: dict) -> dict:
    """README: G = 0.25 × the gear's static strut load per valve unit². The struts carry the fuselage
    weight M g, split by the moment balance about the CG (nose ahead by a, mains behind by b, d = e):
    nose M g b/(a + b), each main M g a/(2(a + b))."""
    a, b, mass = values["a"], values["b"], values["M"]
    return {"nose": 0.25 * mass * G_N * b / (a + b), "left": 0.25 * mass * G_N * a / (a + b) / 2}


@pytest.fixture(scope="module")
def expected():
    """(Ku, Pu) per tuned gear of the sign −1 study (default actuator: 4-ms lag, amplitude 1), by Nyquist."""
    values = load_parameters().values
    assert values["d"] == values["e"]
    gains = default_servo_gains(values)
    out = {}
    for name, gear in (("nose", "nose"), ("main", "left")):
        ku, omega = nyquist_ultimate(values, gear, gains[gear], 1.0, 0.004, -1)
        out[name] = (ku, 2 * np.pi / omega)
    return out


@pytest.fixture(scope="module")
def sign_minus_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("zn") / "out"
    assert main(["run", str(STUDIES / "zn_tune_sign_minus.yaml"), "--out", str(out), "--quiet"]) == 0
    return json.loads((out / "metrics.json").read_text())["zn_tune"], (out / "report.md").read_text()


def test_static_loads_behind_the_default_servo_gain():
    """The hand formula above against the README's 43.2 kN / 86.3 kN (10.8 / 21.6 kN at full valve)."""
    gains = default_servo_gains(load_parameters().values)
    assert 4 * gains["nose"] == pytest.approx(43164.0, rel=1e-4)
    assert 4 * gains["left"] == pytest.approx(86328.0, rel=1e-4)


@pytest.mark.slow
def test_ultimate_gain_and_period_equal_nyquist(sign_minus_run, expected):
    zn, _ = sign_minus_run
    for name, (ku, pu) in expected.items():
        entry = zn["gears"][name]
        assert entry["finite"], entry["reason"]
        assert entry["ku"] == pytest.approx(ku, rel=1e-7)
        assert entry["pu_s"] == pytest.approx(pu, rel=1e-7)


@pytest.mark.slow
def test_simulation_check_runs_at_0_8_and_1_25_ku(sign_minus_run, expected):
    """The P loop at 0.8 Ku decays (valve RMS over the last second < 1 % of its peak: measured
    0.08 % nose, 0.05 % main), at 1.25 Ku it oscillates at the valve limit (measured RMS 0.96–0.99
    of the unit stroke, the limit's sine-to-square RMS is between 0.71 and 1)."""
    zn, report = sign_minus_run
    for name, (ku, _) in expected.items():
        check = zn["gears"][name]["simulation_check"]
        assert set(check) == {"0.8Ku", "1.25Ku"}
        below, above = check["0.8Ku"], check["1.25Ku"]
        assert below["kp"] == pytest.approx(0.8 * ku, rel=1e-7)
        assert above["kp"] == pytest.approx(1.25 * ku, rel=1e-7)
        assert below["valve_rms_last_second"] < 0.01 * below["valve_peak"] and not below["sustained"]
        assert above["valve_rms_last_second"] > 0.7 and above["sustained"]
        assert above["valve_peak"] == pytest.approx(1.0, rel=1e-9)  # held by the unit valve limit
    assert "## Check by simulation" in report


@pytest.mark.slow
def test_pid_rule_and_the_readme_numbers(sign_minus_run, expected):
    """Classic PID rule kp = 0.6 Ku, Ti = Pu/2, Td = Pu/8 on the Nyquist Ku, Pu; and the README's
    sentence 'Ku ≈ 16 (nose) and 34 (main) …, PID gains of about kp 10 / ki 58 / kd 0.42 (nose) and
    21 / 45 / 2.4 (main)', each within half a unit of its last printed digit."""
    zn, _ = sign_minus_run
    readme = (ROOT / "README.md").read_text()
    found = re.search(r"Ku ≈ (\S+) \(nose\) and (\S+) \(main\).*?kp (\S+) / ki (\S+) / kd (\S+) \(nose\) and "
                      r"(\S+) / (\S+) / (\S+) \(main\)", readme, re.S)
    assert found, "README zn_tune sentence not found"
    printed = found.groups()
    rounded = []
    for name in ("nose", "main"):
        ku, pu = expected[name]
        kp = 0.6 * ku
        rule = {"kp": kp, "ki": kp / (pu / 2), "kd": kp * pu / 8}
        assert zn["gears"][name]["rules"]["PID"] == pytest.approx(rule, rel=1e-6)
        rounded.append([ku, rule["kp"], rule["ki"], rule["kd"]])
    model = [rounded[0][0], rounded[1][0], *rounded[0][1:], *rounded[1][1:]]
    for text, value in zip(printed, model):
        decimals = len(text.split(".")[1]) if "." in text else 0
        assert abs(float(text) - value) <= 0.5 * 10.0 ** -decimals, (text, value)


def test_damping_sign_has_no_ultimate_gain():
    """README: with valve sign +1 (zn_tune_paper_actuator) the P loop has no finite ultimate gain,
    and the Nyquist plot of either gear never crosses the negative real axis."""
    study = load_study(STUDIES / "zn_tune_paper_actuator.yaml")
    gear = study.built["gear"]
    assert gear.description["valve_sign"] == 1
    for g in ("nose", "left"):
        assert not gear_ultimate_gain(study.parameters, gear, g).finite
        assert nyquist_ultimate(study.parameters.values, g, gear.description["servo_gain"][g], 1.0,
                                gear.description["valve_lag_s"], 1) is None
