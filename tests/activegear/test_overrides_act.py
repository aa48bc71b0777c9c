"""Overrides that would do nothing are refused (issue 8, item 5): every key of every runway type
either changes the runway the study builds or is an exit-2 error naming it; keys that act only
with others (settling with windows, variability.integrator with seeds) are refused without them."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from activegear.formats import write_study
from activegear.schema import StudyError
from activegear.loader import load_study
from activegear.runways import RUNWAY

PROFILE = "distance_m,elevation_m\n" + "".join(f"{x},{0.01 * np.sin(x):.6f}\n" for x in range(0, 400, 2))
OTHER_PROFILE = "distance_m,elevation_m\n" + "".join(f"{x},{0.02 * np.cos(x):.6f}\n" for x in range(0, 400, 2))

# Per runway type: the base section, and for every key of the type a changed value. Every key of
# the schema must be listed (the test fails on a new key until it is shown to act or be refused).
BASE = {
    "paper_bumps": {"type": "paper_bumps"},
    "bumps": {"type": "bumps", "bumps": [{"position": 20.0, "length": 5.0, "height": 0.02}]},
    "random": {"type": "random"},
    "iso8608": {"type": "iso8608"},
    "profile": {"type": "profile", "file": "profile.csv"},
}
CHANGED = {
    "paper_bumps": {"speed": 30.0, "bumps": [{"gear": "left", "height": 0.03, "start": 0.5, "duration": 0.4}]},
    "bumps": {"speed": 30.0, "bumps": [{"position": 40.0, "length": 5.0, "height": 0.02}]},
    "random": {"speed": 10.0, "class": "D", "sigma": 0.01, "alpha": 0.2, "seed": 2, "mapping": "same",
               "spacing": 0.1, "analysis": "covariance"},
    "iso8608": {"speed": 10.0, "class": "D", "seed": 2, "mapping": "same", "band": [0.02, 2.0], "n_harmonics": 500},
    "profile": {"speed": 3.0, "file": "other.csv", "mapping": "same", "start_distance": 50.0},
}
# Changes that are refused, with the fragment of the one error line.
REFUSED = {("paper_bumps", "speed"): "use runway.type: bumps"}
# Changes that act on what is computed, not on the runway's input (the covariance analysis replaces
# the simulation: tests/activegear/test_covariance_study.py).
NOT_INPUT = {("random", "analysis")}


def write(tmp_path, runway: dict, extra: dict | None = None):
    (tmp_path / "profile.csv").write_text(PROFILE)
    (tmp_path / "other.csv").write_text(OTHER_PROFILE)
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump({"kind": "simulate", "runway": runway, "simulation": {"duration": 10.0},
                                    **(extra or {})}))
    return path


def inputs(study) -> np.ndarray:
    return study.runway.elevation(study.grid.sample_times())


def test_every_runway_key_is_listed():
    for kind, fields in RUNWAY.variants.items():
        assert set(fields) == set(CHANGED[kind]), kind


@pytest.mark.parametrize("kind, name", [(k, n) for k in CHANGED for n in CHANGED[k]])
def test_every_runway_key_acts_or_is_refused(tmp_path, kind, name):
    base = load_study(write(tmp_path, BASE[kind]))
    changed_path = write(tmp_path, {**BASE[kind], name: CHANGED[kind][name]})
    if (kind, name) in REFUSED:
        with pytest.raises(StudyError) as info:
            load_study(changed_path)
        (line,) = info.value.lines
        assert f": runway.{name}: " in line and REFUSED[kind, name] in line, line
        return
    changed = load_study(changed_path)
    if (kind, name) in NOT_INPUT:
        assert changed.data["runway"][name] != base.data["runway"][name]
        return
    assert not np.array_equal(inputs(changed), inputs(base)), f"runway.{name} changed nothing on {kind}"


def test_paper_bumps_speed_other_than_55_5_is_refused_and_55_5_accepted(cli, tmp_path):
    path = write(tmp_path, {"type": "paper_bumps", "speed": 55.5})
    assert cli("validate", path)[0] == 0
    code, _, err = cli("validate", path, "--set", "runway.speed=30")
    assert code == 2
    (line,) = err.splitlines()
    assert line.startswith("error: --set: runway.speed: ") and "55.5 m/s" in line and "runway.type: bumps" in line


def test_class_and_sigma_together_are_refused(tmp_path):
    with pytest.raises(StudyError) as info:
        load_study(write(tmp_path, {"type": "random", "class": "C", "sigma": 0.01}))
    (line,) = info.value.lines
    assert ": runway.sigma: " in line and "not both" in line


def test_sigma_alone_sets_the_runway_and_its_resolved_study_runs_again(tmp_path):
    study = load_study(write(tmp_path, {"type": "random", "sigma": 0.01}))
    assert study.data["runway"]["class"] is None
    assert study.runway.describe()["sigma_m"] == 0.01
    write_study(tmp_path / "resolved.yaml", study.data)
    again = load_study(tmp_path / "resolved.yaml")
    assert again.runway.describe()["sigma_m"] == 0.01


def test_class_defaults_to_e_without_sigma(tmp_path):
    study = load_study(write(tmp_path, {"type": "random"}))
    assert study.data["runway"]["class"] == "E" and study.runway.describe()["sigma_m"] == 0.032
    write_study(tmp_path / "resolved.yaml", study.data)
    assert load_study(tmp_path / "resolved.yaml").data["runway"]["class"] == "E"


@pytest.mark.parametrize("variability, key", [
    ({"integrator": "cvodes"}, "variability.integrator"),
    ({"mappings": ["same"]}, "variability.mappings"),
])
def test_variability_keys_without_seeds_are_refused(tmp_path, variability, key):
    with pytest.raises(StudyError) as info:
        load_study(write(tmp_path, {"type": "random"}, {"variability": variability}))
    (line,) = info.value.lines
    assert f": {key}: " in line and "seeds > 0" in line, line


def test_variability_integrator_acts_with_seeds_and_defaults_to_auto(tmp_path):
    given = load_study(write(tmp_path, {"type": "random"}, {"variability": {"seeds": 2, "integrator": "cvodes"}}))
    assert given.scenario().variability["integrator"] == "cvodes"
    default = load_study(write(tmp_path, {"type": "random"}, {"variability": {"seeds": 2}}))
    assert default.scenario().variability["integrator"] == "auto"  # exact on a linear gear, else fixed
    plain = load_study(write(tmp_path, {"type": "random"}))
    assert plain.data["variability"]["integrator"] is None  # no seeds: nothing to integrate
    write_study(tmp_path / "resolved.yaml", plain.data)
    load_study(tmp_path / "resolved.yaml")


@pytest.mark.parametrize("settling", [{"band": 0.05}, {"signal": "bounce"}])
def test_settling_without_windows_is_refused(tmp_path, settling):
    with pytest.raises(StudyError) as info:
        load_study(write(tmp_path, {"type": "random"}, {"settling": settling}))
    (line,) = info.value.lines
    assert f": settling.{next(iter(settling))}: " in line and "no windows" in line, line


def test_settling_with_windows_acts_and_defaults_are_filled_in(tmp_path):
    study = load_study(write(tmp_path, {"type": "random"}, {"windows": {"all": [0.0, 10.0]},
                                                             "settling": {"band": 0.05}}))
    assert study.scenario().settling == {"signal": "bounce_acc", "band": 0.05}
    paper = load_study(write(tmp_path, {"type": "paper_bumps"}))  # the paper's windows by default
    assert paper.data["settling"] == {"signal": "bounce_acc", "band": 0.02}
    plain = load_study(write(tmp_path, {"type": "random"}))
    assert plain.data["settling"] == {"signal": None, "band": None}
    write_study(tmp_path / "resolved.yaml", plain.data)
    load_study(tmp_path / "resolved.yaml")


COMPARE = """kind: compare
cases: [{name: passive, gear: {type: passive}}]
simulation: {duration: 1.0}
variability: {integrator: cvodes}
scenarios:
  - {name: rough, runway: {type: random}, variability: {seeds: %d}}
  - {name: bump, runway: {type: bumps, bumps: [{position: 10, length: 5, height: 0.02}]}}
"""


def test_compare_top_level_variability_integrator_needs_a_scenario_with_seeds(tmp_path):
    path = tmp_path / "study.yaml"
    path.write_text(COMPARE % 2)
    study = load_study(path)
    rough = next(s for s in study.built["scenarios"] if s.name == "rough")
    assert rough.variability["integrator"] == "cvodes"  # inherited, and it acts there
    path.write_text(COMPARE % 0)
    with pytest.raises(StudyError) as info:
        load_study(path)
    (line,) = info.value.lines
    assert ": variability.integrator: " in line and "no scenario" in line
