"""No shipped optimisation study calls a bound-limited point an optimum (issue 20): in the
optimization.json of every shipped optimisation study, every active bound is either a physical
limit the study names (`optimize.limit_reasons`, its reason carried into the record) or is reported
as limiting, and then the record says `bound_limited` and the report's heading says "bound-limited
point", never "the optimum". Reruns the shipped studies (the session's shared runs): slow tier."""
import json
from pathlib import Path

import pytest
import yaml

from activegear.optimize.holding import FLAT, HOLDING, LIMITING, NOT_STATIONARY, PHYSICAL

ROOT = Path(__file__).resolve().parents[1]
OPTIMISATION_KINDS = ("optimize_gains", "optimize_design", "optimize_pid")
STUDIES = sorted(p for p in (ROOT / "studies").glob("*.yaml")
                 if yaml.safe_load(p.read_text()).get("kind") in OPTIMISATION_KINDS)


def test_the_shipped_optimisation_studies_are_found():
    assert {p.stem for p in STUDIES} >= {"optimize_gains_bump", "optimize_design", "optimize_gains_random",
                                         "optimize_pid_right_bump"}


@pytest.mark.slow
@pytest.mark.parametrize("study", STUDIES, ids=[p.stem for p in STUDIES])
def test_every_active_bound_is_named_or_reported_as_limiting(study, shipped_run):
    code, out = shipped_run(study.stem)
    assert code == 0
    record = json.loads((out / "optimization.json").read_text())
    holding = record["holding"]
    assert holding is not None, "a shipped optimisation has a best point"
    reasons = yaml.safe_load(study.read_text()).get("optimize", {}).get("limit_reasons", {}) or {}
    for item in holding:
        assert item["classification"] in (PHYSICAL, LIMITING, FLAT, HOLDING), item  # a KKT point
        assert item["classification"] != NOT_STATIONARY
        if item["kind"] != "bound":
            continue
        if item["classification"] == PHYSICAL:
            assert item["name"] in reasons and item["reason"], item  # named in the study file
    limiting = [h for h in holding if h["kind"] == "bound" and h["classification"] == LIMITING]
    assert record["bound_limited"] == bool(limiting)
    report = (out / "report.md").read_text()
    if limiting:
        assert "bound-limited point" in report and "## What holds the optimum" not in report
        for h in limiting:
            assert h["name"] in report
    else:
        assert "## What holds the optimum" in report


def test_the_gain_studys_physical_limits_are_the_models_latch_caps():
    """optimize_gains_bump names its negative kp, ki bounds as the latch caps: they must be those caps
    (optimize.pid.sign_minus_caps for the Fokker and the default servo at full valve), rounded inward
    to the 3 digits written, so a change of the model or of the servo shows here."""
    from activegear.gear import GEAR, build_gear
    from activegear.models.controllers import valve_stroke_limit
    from activegear.models.parameters import load_parameters
    from activegear.optimize.pid import sign_minus_caps
    from activegear.schema import Checker

    study = yaml.safe_load((ROOT / "studies" / "optimize_gains_bump.yaml").read_text())
    fokker, checker = load_parameters(), Checker("inline")
    gear = build_gear(GEAR.check(checker, "gear", dict(study["gear"])), fokker, checker)
    caps = sign_minus_caps(fokker, list(gear.description["servo_gain"].values()),
                           list(valve_stroke_limit(gear.system, gear.parameters)), -1)
    reasons = study["optimize"]["limit_reasons"]
    for name, cap in caps.items():
        lower = study["optimize"]["bounds"][name][0]
        assert -cap <= lower <= -cap * (1 - 5e-3), (name, lower, cap)  # inside, by the last digit's rounding
        assert "cap" in reasons[name]["lower"]
