"""`runway.analysis: covariance` in a simulate study (docs/covariance.md): end to end it writes
metrics.json with the stationary RMS of models.covariance (no timeseries), report.md and the
transmissibility figure; invalid combinations are exit 2 naming the key, nothing written."""
from __future__ import annotations

import json

import pytest
import yaml

from activegear.loader import load_study
from activegear.models import covariance as cv
from activegear.models.runway_random import SHAPING_ALPHA
from activegear.schema import StudyError

RANDOM = {"type": "random", "class": "E", "speed": 5.0, "mapping": "independent", "analysis": "covariance"}
SKYHOOK = {"type": "skyhook", "c_sky": {"nose": 7.6e4, "main": 8.4e4}}


def write(tmp_path, data: dict):
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def study(gear=None, runway=None, **extra) -> dict:
    return {"name": "cov", "kind": "simulate", "gear": gear or {"type": "passive"}, "runway": runway or RANDOM,
            "simulation": {"duration": 1.0}, **extra}


def test_default_is_simulation():
    loaded = load_study(study(runway={"type": "random", "class": "E"}))
    assert loaded.data["runway"]["analysis"] == "simulation"


@pytest.mark.slow
def test_end_to_end_skyhook(cli, tmp_path):
    out = tmp_path / "out"
    code, _, err = cli("run", write(tmp_path, study(gear=SKYHOOK)), "--out", out, "--quiet")
    assert code == 0, err
    assert not (out / "timeseries.csv").exists()
    assert (out / "figures" / "transmissibility.png").exists()
    metrics = json.loads((out / "metrics.json").read_text())
    cov = metrics["covariance"]
    assert metrics["analysis"] == "covariance" and cov["mapping"] == "independent" and cov["pade_order"] is None
    loaded = load_study(study(gear=SKYHOOK))
    gear = loaded.built["gear"]
    expected = cv.stationary_rms(gear.system, gear.parameters, 5.0, 0.032, SHAPING_ALPHA, "independent")
    assert cov["rms"]["bounce_acc"] == pytest.approx(expected["rms"]["bounce_acc"], rel=1e-12)
    assert cov["a_w"]["z"] == pytest.approx(expected["a_w"]["z"], rel=1e-12)
    assert cov["rms"]["tyre_force_left"] is None and "tyre_force_left" in cov["infinite"]
    assert cov["interpolated"]["rms"]["tyre_force_left"] > 0  # finite for the interpolated knots
    assert set(cov["transmissibility"]["curves"]) == {"skyhook", "passive"}
    report = (out / "report.md").read_text()
    assert "Stationary RMS" in report and "transmissibility.png" in report


@pytest.mark.parametrize("data, key, fragment", [
    (study(gear={"type": "pid", "gains": "zn_paper"}), "runway.analysis",
     "covariance needs a linear continuous loop; gear.type pid is not linear"),
    (study(gear={**SKYHOOK, "F_max": {"nose": 1.0e4, "main": 2.0e4}}), "runway.analysis", "not linear"),
    (study(runway={"type": "iso8608", "analysis": "covariance"}), "runway.analysis", "unknown key"),
    (study(runway={"type": "paper_bumps", "analysis": "covariance"}), "runway.analysis", "unknown key"),
    (study(variability={"seeds": 3}), "variability.seeds", "has no effect with runway.analysis: covariance"),
    (study(windows={"a": [0.0, 0.5]}), "windows", "have no effect with runway.analysis: covariance"),
])
def test_invalid_covariance_studies_exit_2(cli, tmp_path, data, key, fragment):
    path = write(tmp_path, data)
    out = tmp_path / "out"
    code, stdout, stderr = cli("run", path, "--out", out, "--quiet")
    assert code == 2, stderr
    lines = stderr.splitlines()
    assert any(line.startswith(f"error: {path}: {key}: ") and fragment in line for line in lines), stderr
    assert "Traceback" not in stderr and not out.exists()


def test_compare_scenario_refuses_covariance():
    data = {"name": "cmp", "kind": "compare", "cases": [{"name": "p", "gear": {"type": "passive"}}],
            "scenarios": [{"name": "r", "runway": RANDOM, "simulation": {"duration": 1.0}}]}
    with pytest.raises(StudyError, match=r"scenarios\[0\]\.runway\.analysis: covariance is the simulate kind"):
        load_study(data)
