"""`simulation.integrator: exact` and `auto` in a study (docs/study_format.md): `auto` is the default
and runs a linear gear on the exact path and any other on the fixed path; `exact` on a loop that is
not linear (pid, a limited sky-hook, a sampled law; the sweep's pid case) is invalid input, refused
at validation with the key named; a law's `linear` agrees with the System's own affinity."""
from __future__ import annotations

import json

import pytest

from activegear.loader import load_study
from activegear.models.exact import is_affine
from activegear.scenario import integrator_for
from activegear.schema import StudyError

BUMPS = {"type": "paper_bumps", "speed": 55.5}
SKYHOOK = {"type": "skyhook", "c_sky": {"nose": 7.6e4, "main": 8.4e4}}
GEARS = {
    "passive": {"type": "passive"},
    "pid": {"type": "pid", "gains": "zn_paper"},
    "skyhook": SKYHOOK,
    "skyhook_limited": {**SKYHOOK, "F_max": {"nose": 1.08e4, "main": 2.16e4}},
    "state_feedback": {"type": "state_feedback", "K": "skyhook"},
    "state_feedback_sampled": {"type": "state_feedback", "K": "skyhook", "control_interval": 0.005},
}


def simulate_study(gear: dict, **simulation) -> dict:
    return {"name": "t", "kind": "simulate", "gear": gear, "runway": BUMPS,
            "simulation": {"duration": 10.0, **simulation}}


@pytest.mark.parametrize("name", list(GEARS))
def test_auto_is_the_default_and_follows_the_gear(name):
    study = load_study(simulate_study(GEARS[name]))
    assert study.data["simulation"]["integrator"] == "auto"
    gear = study.built["gear"]
    expected = "exact" if name in ("passive", "skyhook", "state_feedback") else "fixed"
    assert integrator_for(gear, "auto") == expected
    if gear.sampled is None:  # the law's declaration agrees with the System's own Jacobians
        assert gear.linear == is_affine(gear.system)


@pytest.mark.parametrize("name, reason", [
    ("pid", "gear.type pid is not linear"),
    ("skyhook_limited", "gear.type skyhook is not linear with these options"),
    ("state_feedback_sampled", "gear.control_interval makes the state_feedback law sampled"),
])
def test_exact_on_a_loop_that_is_not_linear_is_refused(name, reason):
    with pytest.raises(StudyError) as info:
        load_study(simulate_study(GEARS[name], integrator="exact"))
    message = str(info.value)
    assert "simulation.integrator: exact needs a linear loop; " + reason in message, message
    assert "use auto, fixed or cvodes" in message


def test_exact_seed_reruns_and_sweep_on_pid_are_refused():
    random = {"type": "random", "class": "E", "speed": 5.0}
    with pytest.raises(StudyError, match=r"variability.integrator: exact needs a linear loop; gear.type pid"):
        load_study({"name": "t", "kind": "simulate", "gear": GEARS["pid"], "runway": random,
                    "simulation": {"duration": 2.0, "integrator": "cvodes"},
                    "variability": {"seeds": 2, "integrator": "exact"}})
    with pytest.raises(StudyError, match=r"servo_gain_sweep.integrator: exact needs a linear loop; cases\[1\].gear"):
        load_study({"name": "t", "kind": "compare", "runway": BUMPS, "simulation": {"duration": 2.0},
                    "cases": [{"name": "passive", "gear": GEARS["passive"]}, {"name": "pid", "gear": GEARS["pid"]}],
                    "servo_gain_sweep": {"enabled": True, "integrator": "exact", "factors": [1.0]}})


def test_exact_on_a_linear_gear_is_accepted():
    for name in ("passive", "skyhook", "state_feedback"):
        assert load_study(simulate_study(GEARS[name], integrator="exact")).data["simulation"]["integrator"] == "exact"


def test_a_passive_run_takes_the_exact_path_by_default(cli, tmp_path):
    path = tmp_path / "passive.json"
    path.write_text(json.dumps(simulate_study(GEARS["passive"])))
    code, _, err = cli("run", path, "--out", tmp_path / "out", "--quiet")
    assert code == 0, err
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["solver"]["integrator"] == "exact"


def test_seed_reruns_record_the_path_taken():
    """`variability.integrator` defaults to `auto`; the record names the path it took (exact here)."""
    import activegear

    study = activegear.load({"name": "t", "kind": "simulate", "gear": GEARS["passive"],
                             "runway": {"type": "random", "class": "E", "speed": 5.0},
                             "simulation": {"duration": 1.0}, "variability": {"seeds": 2}})
    result = activegear.run(study, jobs=1)
    assert result.metrics["solver"]["integrator"] == "exact"
    assert result.metrics["variability"]["integrator"] == "exact"
