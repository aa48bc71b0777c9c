"""The optimisation reports' "What holds the optimum" (activegear.report_holding) from
optimization.json's `holding` records: each sentence comes from its record (change the record, the
sentence changes), a point with a limiting bound is "bound-limited" and the word "optimum" is not
used for it anywhere in the report, and the study's `optimize.limit_reasons` is checked."""
from __future__ import annotations

import copy
import re

import pytest

from activegear import report_holding, report_optimize
from activegear.optimization import HOLDING_TOLERANCES, check_limit_reasons
from activegear.optimize.holding import bound_limited
from activegear.report import drawing, table
from activegear.schema import Checker

LIMITING = {"kind": "bound", "name": "kp_main", "side": "lower", "value": 0.0, "limit": 0.0, "multiplier": 0.031,
            "gradient": 0.031, "classification": "limiting", "reason": None, "unit": "N·s/m"}
CONSTRAINT = {"kind": "constraint", "name": "stroke", "side": "upper", "value": 1.0, "limit": 1.0,
              "multiplier": 0.42, "gradient": None, "classification": "holding", "reason": None, "unit": ""}
PHYSICAL = {**LIMITING, "name": "ks_main", "value": 2.5e5, "limit": 2.5e5, "classification": "physical limit",
            "reason": "below it the static load bottoms the strut out", "unit": "N/m"}
GEARS = ("nose", "left", "right")


def test_the_sentence_comes_from_the_record():
    """The example wording of issue 20 from its record, and every field that changes changes it."""
    assert report_holding.sentence(LIMITING) == ("set by the bound kp_main ≥ 0: the objective still falls beyond it "
                                                 "(∂J/∂kp_main = 0.031 per N·s/m, multiplier 0.031)")
    assert report_holding.sentence(CONSTRAINT).startswith("held by the constraint stroke ≤ 1 (value 1, multiplier 0.42")
    changed = {**LIMITING, "name": "ki_nose", "side": "upper", "limit": 20.0, "value": 20.0, "gradient": -2.5e-3,
               "multiplier": 2.5e-3, "unit": "1/s"}
    assert report_holding.sentence(changed) == ("set by the bound ki_nose ≤ 20: the objective still falls beyond it "
                                                "(∂J/∂ki_nose = -0.0025 per 1/s, multiplier 0.0025)")
    physical = report_holding.sentence(PHYSICAL)
    assert physical.startswith("at the bound ks_main ≥ 250000, a physical limit: below it the static load bottoms")
    assert "falls beyond" not in physical
    off = report_holding.sentence({**LIMITING, "classification": "not stationary", "multiplier": -0.031})
    assert "falls into the box" in off and "multiplier -0.031" in off
    flat = report_holding.sentence({**LIMITING, "classification": "flat"})
    assert "flat across it" in flat and "does not hold" in flat


def _metrics():
    per_gear = {g: 0.01 for g in GEARS}
    power = {g: {"rms": 10.0, "peak": 30.0, "mean": 1.0} for g in GEARS}
    # a whole record's metrics (models.records.RecordMetrics: every field, as a run writes them)
    return {"rms": {"bounce_acc": 0.3, "pitch_acc": 0.1, "roll_acc": 0.01, "bounce": 0.02, "pitch": 0.001,
                    "roll": 0.0, "strut": per_gear},
            "mean": {"bounce": 0.0, "pitch": 0.0, "roll": 0.0},
            "peaks": {"strut_abs_max": per_gear, "tyre_force_min": {g: 1e4 for g in GEARS},
                      "force_abs_max": {g: 0.0 for g in GEARS}, "bounce_acc_abs_max": 0.9},
            "lift_off": {g: False for g in GEARS}, "actuator_power_W": power}


def _optimization(holding):
    """optimization.json's shared part with every key of optimize.records.OptimizationResult (the
    report reads it as one)."""
    reasons = {"lower": None, "upper": None}
    decisions = {"kp_main": {"value": 0.0, "start": 0.6, "lower": 0.0, "upper": 100.0, "unit": "", "sets":
                             ["kp_left", "kp_right"], "limit_reasons": reasons},
                 "kd_main": {"value": 2.26, "start": 1e-4, "lower": 0.0, "upper": 10.0, "unit": "s", "sets":
                             ["kd_left", "kd_right"], "limit_reasons": reasons}}
    start = {"start": "zn_paper", "status": "Solve_Succeeded", "iterations": 20, "objective": 0.2873,
             "resimulated_objective": 0.2873, "wall_s": 1.0, "accepted": True, "reasons": [], "history": {}}
    return {"decisions": decisions, "holding": holding, "bound_limited": None if holding is None else bound_limited(holding),
            "holding_tolerances": HOLDING_TOLERANCES,
            "objective": {"optimized": 0.2873, "zn_paper": 0.3312, "passive": 0.3068},
            "objective_definition": {"weights": {"a_v": 1.0}, "runways": "mean over runways"},
            "per_runway": {}, "runways": ["runway"], "nlp_objective": 0.2873,
            "resimulated_objective": 0.2873, "nlp_relative_gap": 1e-5,
            "constraints": {"stroke": {"value": 0.43, "limit": 1.0}},
            "candidate_stability": {"optimized": {"accepted": True, "reasons": []}},
            "solver": {"status": "Solve_Succeeded", "iterations": 20, "wall_s": 1.0, "build_s": 0.5, "starts": [start],
                       "hessian": "limited-memory (L-BFGS)", "transcription": "single shooting, fixed-step RK4",
                       "smooth": True}}


def _report(tmp_path, holding) -> str:
    with drawing(False), pytest.warns(UserWarning, match="No artists"):  # no candidate curves: an empty legend
        report_optimize.write(tmp_path, {"name": "holding_test", "description": "A synthetic study."}, {}, _metrics(),
                              _optimization(holding), "Gains by NLP.")
    return (tmp_path / "report.md").read_text()


def test_a_bound_limited_point_is_never_called_an_optimum(tmp_path):
    """With a limiting bound the report heads its section "What holds the bound-limited point",
    says "Bound-limited", words the bound from its record, lists it in the table, and has no
    "optimum" anywhere (headings, columns, sentences); with the bound marked physical instead, the
    same report says "What holds the optimum" and "a physical limit"."""
    text = _report(tmp_path, [LIMITING, CONSTRAINT])
    assert "## What holds the bound-limited point" in text and "**Bound-limited.**" in text
    assert f"- kp_main: {report_holding.sentence(LIMITING)}." in text
    assert f"- stroke: {report_holding.sentence(CONSTRAINT)}." in text
    assert "| bound | kp_main | lower | 0 | 0 | 0.031 | 0.031 | limiting |" in text
    assert not re.search("optimum", text, re.IGNORECASE), [l for l in text.splitlines() if "ptimum" in l]
    text = _report(tmp_path, [PHYSICAL, CONSTRAINT])
    assert "## What holds the optimum" in text and "Bound-limited" not in text
    assert "Optimum, held by the physical limit ks_main ≥ 250000; the constraint stroke ≤ 1." in text
    assert f"- ks_main: {report_holding.sentence(PHYSICAL)}." in text


def test_changing_the_record_changes_the_report(tmp_path):
    """The same report with the record's multiplier and limit changed shows the new numbers, and
    with no record at all says the optimum is interior."""
    text = _report(tmp_path, [LIMITING])
    changed = copy.deepcopy(LIMITING)
    changed.update(limit=-5.0, value=-5.0, multiplier=0.0123, gradient=0.0123)
    other = _report(tmp_path, [changed])
    assert "kp_main ≥ -5: the objective still falls beyond it (∂J/∂kp_main = 0.0123 per N·s/m, multiplier 0.0123)" \
        in other and "0.0123" not in text
    interior = _report(tmp_path, [])
    assert "Interior optimum: no decision is at a bound" in interior and "| bound |" not in interior


def test_limit_reasons_are_checked():
    """`optimize.limit_reasons`: a text for both bounds or {lower, upper}; unknown decisions or
    sides and empty texts are errors naming the key."""
    checker = Checker("study.yaml")
    got = check_limit_reasons({"limit_reasons": {"a": "why", "b": {"upper": "cap"}}}, ["a", "b"], checker)
    assert got == {"a": {"lower": "why", "upper": "why"}, "b": {"lower": None, "upper": "cap"}}
    assert not checker.errors
    checker = Checker("study.yaml")
    check_limit_reasons({"limit_reasons": {"z": "why", "a": {"middle": "x"}, "b": {"lower": ""}, "c": " "}},
                        ["a", "b", "c"], checker)
    assert checker.failed_keys == ["optimize.limit_reasons.z", "optimize.limit_reasons.a.middle",
                                   "optimize.limit_reasons.b.lower", "optimize.limit_reasons.c"], checker.errors


def test_the_section_table_has_every_record():
    parts = report_holding.section([LIMITING, PHYSICAL, CONSTRAINT], table)
    assert parts[0] == "## What holds the bound-limited point"
    assert sum(line.startswith("| bound |") or line.startswith("| constraint |") for line in parts[4].splitlines()) == 3


@pytest.mark.parametrize("data, key", [
    ({"kind": "optimize_gains", "gear": {"type": "pid"}, "optimize": {"limit_reasons": {"kq_main": "x"}}},
     "optimize.limit_reasons.kq_main: unknown decision"),
    ({"kind": "optimize_design", "gear": {"type": "passive"},
      "optimize": {"bounds": {"cs_main": [1e4, 1e6]}, "limit_reasons": {"ks_main": "x"}}},
     "optimize.limit_reasons.ks_main: unknown decision (allowed: cs_main)"),
    ({"kind": "optimize_pid", "gear": {"type": "pid"}, "optimize": {"limit_reasons": {"kp_main": {"below": "x"}}}},
     "optimize.limit_reasons.kp_main.below: unknown side"),
])
def test_every_optimize_kind_checks_its_limit_reasons(data, key):
    """Each optimize kind's prepare checks `optimize.limit_reasons` against its own decisions (a
    design's: the bounds it names)."""
    import activegear
    from activegear.schema import StudyError

    with pytest.raises(StudyError, match=re.escape(key)):
        activegear.load({"name": "limit_reasons_test", **data})
