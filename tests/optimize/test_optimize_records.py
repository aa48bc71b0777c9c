"""optimize.records: the optimisation result and the bound's score as typed records. Their plain
dicts are optimization.json's and metrics.json's content key for key (the oracle: the keys and
order docs/study_format.md §7.6b lists, dataclasses.asdict for a holding item, closed forms for the
gap and the share of the bound), and every field has a unit."""
from __future__ import annotations

import dataclasses
import types

import numpy as np
import pytest

from activegear.models.records import units_of
from activegear.optimize import bound as B
from activegear.optimize import records as R
from activegear.optimize.holding import LIMITING, Holding, bound_limited
from activegear.optimize.nlp import Decision

DECISIONS = (Decision("kp_main", ("kp_left", "kp_right"), 0.0, 100.0, 1.0, "", None, "a stop"),
             Decision("kd_main", ("kd_left", "kd_right"), 0.0, 10.0, 0.1, "s"))
BOUND = Holding("bound", "kp_main", "lower", 0.0, 0.0, 0.02, -0.02, LIMITING, None, "")


def _outcome():
    check = {"constraints": {"stroke": {"value": 0.43, "limit": 1.0}}}
    best = {"start": "zn_paper", "start_values": {"kp_main": 0.6, "kd_main": 1e-3}, "values": {"kp_main": 0.0,
            "kd_main": 2.26}, "objective": 0.25, "resimulated_objective": 0.2525, "status": "Solve_Succeeded",
            "success": True, "iterations": 20, "wall_s": 1.0, "accepted": True, "reasons": [], "holding": (BOUND,),
            "vector": np.zeros(3), "check": check}
    failed = {"start": "random_1", "status": "Invalid_Number_Detected", "iterations": 0, "accepted": False,
              "reasons": ["Invalid_Number_Detected"]}
    return {"problem": types.SimpleNamespace(build_s=2.5), "runs": [best, failed], "best": best}


def _evaluated():
    return {"optimized": {"objective": 0.2525, "per_runway": [{"runway": "runway", "a_w_z": 0.2525}], "stable": True,
                          "reasons": [], "violated": [], "accepted": True},
            "passive": {"objective": 0.30, "per_runway": [{"runway": "runway", "a_w_z": 0.30}], "stable": False,
                        "reasons": ["runway: no_return"]}}


def test_the_optimisation_record_is_optimization_json_key_for_key():
    doc = R.optimization_result(DECISIONS, _outcome(), _evaluated(), {"a_w_z": 1}, ["runway"], True, 3.0).to_dict()
    assert list(doc) == ["decisions", "holding", "bound_limited", "holding_tolerances", "objective",
                         "objective_definition", "per_runway", "runways", "nlp_objective", "resimulated_objective",
                         "nlp_relative_gap", "constraints", "candidate_stability", "solver"]
    assert doc["decisions"]["kp_main"] == {"value": 0.0, "start": 0.6, "lower": 0.0, "upper": 100.0, "unit": "",
                                           "sets": ["kp_left", "kp_right"],
                                           "limit_reasons": {"lower": None, "upper": "a stop"}}
    assert doc["holding"] == [dataclasses.asdict(BOUND)] and doc["bound_limited"] is True
    # the candidates not run are None, in the documented order, then the run ones
    assert doc["objective"] == {"optimized": 0.2525, "zn_paper": None, "zn_model": None, "passive": 0.30}
    assert doc["objective_definition"] == {"weights": {"a_w_z": 1.0}, "runways": "mean over runways"}
    assert doc["nlp_relative_gap"] == pytest.approx(0.2525 / 0.25 - 1.0, rel=1e-12)
    assert doc["constraints"] == {"stroke": {"value": 0.43, "limit": 1.0}}
    assert doc["candidate_stability"] == {"optimized": {"accepted": True, "reasons": []},
                                          "passive": {"accepted": False, "reasons": ["runway: no_return"]}}
    solver = doc["solver"]
    assert list(solver) == ["status", "iterations", "wall_s", "build_s", "starts", "hessian", "transcription", "smooth"]
    assert (solver["status"], solver["iterations"], solver["wall_s"], solver["build_s"]) == ("Solve_Succeeded", 20, 3.0, 2.5)
    first, second = solver["starts"]
    assert "vector" not in first and "check" not in first  # no arrays, no re-simulation record
    assert first["holding"] == [dataclasses.asdict(BOUND)] and first["bound_limited"] is True
    assert second == {"start": "random_1", "status": "Invalid_Number_Detected", "iterations": 0, "accepted": False,
                      "reasons": ["Invalid_Number_Detected"]}


def test_no_accepted_start_gives_empty_optimum():
    outcome = {**_outcome(), "best": None}
    doc = R.optimization_result(DECISIONS, outcome, {}, {"a_w_z": 1.0}, ["runway"], False, 1.0).to_dict()
    assert doc["decisions"] is None and doc["holding"] is None and doc["bound_limited"] is None
    assert doc["nlp_objective"] is None and doc["nlp_relative_gap"] is None and doc["constraints"] == {}
    assert doc["solver"]["status"] == "no accepted start" and doc["solver"]["iterations"] == 0


def test_every_field_has_a_unit_and_the_time_ones_are_seconds():
    for cls in (R.OptimizationResult, R.OptimumDecision, R.BoundScore, R.BoundComparison, Holding):
        units = units_of(cls)
        assert all(u is not None for u in units.values()), cls
    assert units_of(R.OptimizationResult)["solver.wall_s"] == "s"
    assert units_of(R.OptimizationResult)["nlp_relative_gap"] == "1"
    assert units_of(R.BoundScore)["terms.bounce"] == "(m/s²)²"
    assert units_of(R.BoundComparison)["control_interval"] == "s"
    assert R.constraint_unit("end_offset") == "m" and R.constraint_unit("stability") == "1/s"
    assert R.constraint_unit("no_such") is None


def test_the_bound_score_is_the_sum_of_its_terms_and_objective_terms_its_dict():
    t = np.arange(2001) * 1e-3
    columns = {"bounce_acc": np.sin(2 * np.pi * 4 * t), "pitch_acc": 0.1 * np.sin(2 * np.pi * 2 * t),
               "roll_acc": 0.01 * np.cos(2 * np.pi * 3 * t)}
    for i, g in enumerate(("nose", "left", "right")):
        columns[f"strut_{g}"] = 0.01 * (i + 1) * np.ones_like(t)
        columns[f"force_{g}"] = 1e3 * (i + 1) * np.ones_like(t)
    weights, limit = B.Weights(strut=2.0), [1e4, 2e4, 2e4]
    score = B.objective_score(columns, 1e-3, weights, limit)
    terms = score.terms
    assert score.total == pytest.approx(sum(terms.to_dict().values()), rel=1e-15)
    # closed forms of the two plain mean squares: constant strut deflections and forces
    assert terms.strut == pytest.approx(2.0 * (0.01 ** 2 + 0.02 ** 2 + 0.03 ** 2), rel=1e-12)
    assert terms.force == pytest.approx(B.DEFAULT_FORCE_WEIGHT * (0.1 ** 2 + 0.1 ** 2 + 0.15 ** 2), rel=1e-12)
    as_dict = B.objective_terms(columns, 1e-3, weights, limit)
    assert list(as_dict) == ["total", "terms", "unit"] and list(as_dict["terms"]) == ["bounce", "pitch", "roll",
                                                                                     "strut", "force"]
    assert as_dict == score.to_dict() and as_dict["unit"] == "(m/s²)²"


def test_the_share_of_the_bound_is_its_closed_form():
    share = R.share_of_bound({"passive": 4.0, "skyhook": 3.0, "pid": 5.0}, "passive", 2.0)
    assert share == {"passive": 0.0, "skyhook": 0.5, "pid": -0.5}
    assert R.share_of_bound({"passive": 1.0, "x": 0.5}, "passive", 1.0) == {"passive": None, "x": None}


def test_bound_limited_reads_records_and_their_dicts_alike():
    assert bound_limited([BOUND]) is bound_limited([BOUND.to_dict()]) is True


def test_the_force_history_summary_and_the_bound_not_above_are_their_closed_forms():
    forces = np.array([[1.0, -2.0, 0.5], [-1.0, 2.0, 0.25], [0.5, 1.0, -0.5], [0.0, 0.0, 0.0]])
    summary = R.force_history_summary(forces, [1.0, 2.0, 4.0], 0.005, 4).to_dict()
    assert summary == {"control_interval_s": 0.005, "intervals": 4,
                       "force_abs_max": {"nose": 1.0, "left": 2.0, "right": 0.5},
                       "force_limit": {"nose": 1.0, "left": 2.0, "right": 4.0},
                       "at_limit_fraction": {"nose": 0.5, "left": 0.5, "right": 0.0}}
    solution = types.SimpleNamespace(forces=forces, objective=0.9, solver={
        "name": "hpipm", "status": 0, "iterations": 3, "wall_s": 0.1, "success": True})
    constraints = {"force_nose": {"value": 1.0, "limit": 1.0, "violation": 0.0},
                   "force_left": {"value": 2.5, "limit": 2.0, "violation": 0.5}}
    record = R.optimal_control_result({"control_interval": 0.005, "weights": {"bounce": 1.0}},
                                      types.SimpleNamespace(n_intervals=4), solution,
                                      {"passive": 2.0, "odd": 0.5, "bound": 1.0}, {}, {}, 1.0, 0.95, {}, constraints,
                                      {}, {}, {}, [1.0, 2.0, 4.0])
    doc = record.to_dict()
    assert doc["bound_not_above"] == {"holds": False, "controllers_below_bound": {"odd": 0.5}}
    assert doc["violations"] == {"force_left": 0.5}
    assert doc["agreement"]["qp_vs_resimulated_relative"] == pytest.approx(0.1, rel=1e-12)
    assert list(doc["objective"])[:4] == ["name", "unit", "definition", "weights"]
    assert doc["objective"]["optimized"] == 1.0 and doc["objective"]["zn_model"] is None
    assert list(record.summary()) == ["objective", "comfort_comparison", "resimulated_objective", "solver"]


def test_the_pid_record_is_optimization_json_key_for_key():
    from activegear.optimize.pid import GAIN_ORDER, gains_table

    gains = np.arange(1.0, 7.0)
    best = {"start": "zn_paper", "gains": gains, "objective_rms": 0.27, "status": "Solve_Succeeded", "iterations": 9,
            "holding": (BOUND,), "stability": {"stable": True, "reasons": []}, "success": True}
    bad = {"start": "zn_model", "gains": gains, "status": "Solve_Succeeded", "iterations": 3, "holding": (),
           "stability": {"stable": False, "reasons": ["no_return"]}, "success": True}
    doc = R.pid_optimization_result(best, [best, bad], GAIN_ORDER, 10 * gains, {"optimized": 0.28, "passive": 0.3},
                                    {}, {"tyre_contact": (-5.0, 0.0)}, gains_table, 2.0, {"type": "paper_bumps"}).to_dict()
    assert list(doc) == ["gains", "upper_bounds", "rejected_starts", "objective", "candidate_stability",
                         "resimulated_objective", "nlp_objective", "constraints", "holding", "bound_limited",
                         "holding_tolerances", "solver", "scenario"]
    assert doc["gains"] == gains_table(gains) and doc["upper_bounds"] == dict(zip(GAIN_ORDER, 10 * gains))
    assert doc["rejected_starts"] == [{"start": "zn_model", "reasons": ["no_return"]}]
    assert doc["objective"] == {"name": "rms_bounce_acc", "unit": "m/s²", "optimized": 0.28, "passive": 0.3}
    assert doc["constraints"]["tyre_contact"]["value"] == -5.0 and doc["constraints"]["tyre_contact"]["limit"] == 0.0
    assert doc["holding"] == [dataclasses.asdict(BOUND)] and doc["bound_limited"] is True
    assert doc["solver"]["starts"][0]["gains"] == gains_table(gains) and doc["solver"]["starts"][1]["holding"] == []


def test_the_exact_objective_record_keeps_the_keys_and_says_when_a_record_is_below_the_bound():
    solution = types.SimpleNamespace(objective=1.0, detail={"J_record": 0.9, "tail_share": 0.1},
                                     solver={"status": 0, "success": True})
    scored = {"passive": ({"J": 2.0, "J_record": 1.8, "tail_share": 0.1, "terms": {}}, 1.9),
              "bound (sampled QP)": ({"J": 1.0 + 1e-12, "J_record": 0.9, "tail_share": 0.1}, 1.05)}
    doc = R.exact_objective(solution, scored).to_dict()
    assert list(doc) == ["definition", "unit", "bound", "cases", "bound_not_above"]
    assert doc["bound"] == {"J": 1.0, "J_record": 0.9, "tail_share": 0.1, "status": 0, "success": True}
    assert doc["cases"]["passive"] == {"J": 2.0, "J_record": 1.8, "tail_share": 0.1, "J_sampled": 1.9}
    assert doc["bound_not_above"] is True and doc["unit"] == "(m/s²)²"
    below = R.exact_objective(solution, {"odd": ({"J": 0.99, "J_record": 0.9, "tail_share": 0.1}, 1.0)})
    assert below.bound_not_above is False
    assert R.ExactObjective.from_dict(doc).cases["passive"].J_sampled == 1.9
