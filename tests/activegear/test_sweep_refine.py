"""A sweep finds its edge (issue 20): every grid says whether its best admissible case lies on an
axis end, and a rejected case is never that best; `refine:` extends the axis in log steps and stops
when the best is inside, when the case beyond is inadmissible (naming the verdict's reason) or after
max_steps; its local NLP ends no worse than the grid's best and names what holds it; bad `refine:`
input is exit 2 naming the file and key, nothing written. The base is a 6-s two-bump case (long
enough for the verdict's return to equilibrium at these dampers) with the
main gear's ks = 2.45e5 N/m (a_v against cs2 has its minimum near 4e4 N·s/m there) or cs = 4e4 N·s/m
(a_v falls as ks2 falls, until the strut runs out of stroke near 2.25e5 N/m)."""
from __future__ import annotations

import copy
import csv

import pytest
import yaml

import activegear
from activegear import report_sweep
from activegear.cli import main
from activegear.parallel import set_jobs

BUMPS = {"type": "paper_bumps", "bumps": [{"gear": "nose", "height": 0.04, "start": 0.2, "duration": 0.8},
                                          {"gear": "right", "height": 0.06, "start": 1.2, "duration": 0.8}]}
KS, CS = "aircraft.overrides.ks2", "aircraft.overrides.cs2"
TIE = [[KS, "aircraft.overrides.ks3"], [CS, "aircraft.overrides.cs3"]]
METRICS = ["comfort.total.a_v", "stability.stroke_used"]


def base(**overrides):
    return {"name": "base", "kind": "simulate", "gear": {"type": "passive"}, "aircraft": {"overrides": overrides},
            "runway": copy.deepcopy(BUMPS), "simulation": {"duration": 6.0, "output_dt": 0.001, "integrator": "auto"}}


def study(axes, refine=None, **overrides):
    keys = {a["key"] for a in axes}
    data = {"name": "sw", "kind": "sweep", "base": base(**overrides),
            "sweep": {"axes": axes, "tie": [t for t in TIE if t[0] in keys], "metrics": list(METRICS)}}
    if refine is not None:
        data["refine"] = refine
    return data


@pytest.fixture(autouse=True)
def one_job():
    set_jobs(1)
    yield
    set_jobs(None)


def cs_axis(values):
    return [{"key": CS, "values": values}]


def test_edge_flagged_on_an_axis_end_and_not_for_a_bracketing_grid():
    ends = activegear.run(activegear.load(study(cs_axis([8e4, 1.6e5, 3.2e5]), ks2=2.45e5, ks3=2.45e5)))
    best = ends.metrics["sweep"]["best"]
    rows = ends.context["rows"]
    assert best["parameters"][CS] == 8e4 and best["on_edge"] == {CS: "low"} and not best["brackets"]
    assert best["value"] == min(r["comfort.total.a_v"] for r in rows)
    assert "does not bracket the optimum" in report_sweep.edge_text(best, ends.context["base_row"])
    inside = activegear.run(activegear.load(study(cs_axis([2e4, 4e4, 8e4]), ks2=2.45e5, ks3=2.45e5)))
    best = inside.metrics["sweep"]["best"]
    assert best["parameters"][CS] == 4e4 and best["on_edge"] == {CS: None} and best["brackets"]
    assert best["rejected_neighbours"] == {}
    assert "brackets it." in report_sweep.edge_text(best, inside.context["base_row"])


def test_a_rejected_case_is_never_the_best():
    result = activegear.run(activegear.load(study([{"key": KS, "values": [2.246e5, 2.358e5, 2.6e5]}],
                                                  cs2=4e4, cs3=4e4)))
    rows = {r[KS]: r for r in result.context["rows"]}
    assert not rows[2.246e5]["accepted"] and "over-stroke" in rows[2.246e5]["verdict"]
    assert rows[2.246e5]["comfort.total.a_v"] < rows[2.358e5]["comfort.total.a_v"]  # better, but rejected
    best = result.metrics["sweep"]["best"]
    assert best["parameters"][KS] == 2.358e5 and best["on_edge"] == {KS: None}
    assert "over-stroke" in best["rejected_neighbours"][KS]["low"]["verdict"]
    assert result.metrics["sweep"]["rejected"] == 1


def test_extension_stops_when_the_case_beyond_is_inadmissible_and_names_it():
    data = study([{"key": KS, "values": [2.6e5, 3.0e5, 3.5e5]}], {"extend": {"factor": 1.05, "max_steps": 6},
                                                                  "local": False}, cs2=4e4, cs3=4e4)
    result = activegear.run(activegear.load(data))
    refine = result.metrics["sweep"]["refine"]
    assert result.metrics["sweep"]["best"]["on_edge"] == {KS: "low"}
    stop = refine["extension"]["stopped"][KS]
    assert stop["reason"] == "inadmissible" and stop["step"] == 3 and "over-stroke" in stop["detail"]
    assert stop["at"] == pytest.approx(2.6e5 / 1.05 ** 3, rel=1e-15)
    extra = result.context["extra_rows"]
    assert [r["stage"] for r in extra] == ["extension 1", "extension 2", "extension 3"]
    assert [r["accepted"] for r in extra] == [True, True, False]
    after = refine["extension"]["best"]
    assert after["parameters"][KS] == pytest.approx(2.6e5 / 1.05 ** 2, rel=1e-15)
    assert after["value"] < result.metrics["sweep"]["best"]["value"]
    assert refine["local"] is None and refine["refined"] is None


def test_extension_stops_inside_or_after_max_steps():
    axis = cs_axis([1.6e5, 3.2e5, 6.4e5])
    one = activegear.run(activegear.load(study(axis, {"extend": {"max_steps": 1}, "local": False},
                                               ks2=2.45e5, ks3=2.45e5)))
    ext = one.metrics["sweep"]["refine"]["extension"]
    assert ext["stopped"] == {CS: {"reason": "max_steps", "steps": 1}} and ext["best"]["on_edge"] == {CS: "low"}
    full = activegear.run(activegear.load(study(axis, {"extend": {"max_steps": 5}, "local": False},
                                                ks2=2.45e5, ks3=2.45e5)))
    ext = full.metrics["sweep"]["refine"]["extension"]
    assert [s["added"][CS] for s in ext["steps"]] == [8e4, 4e4, 2e4]
    assert ext["stopped"] == {CS: {"reason": "interior"}} and ext["best"]["parameters"][CS] == 4e4
    assert ext["best"]["brackets"]


@pytest.mark.slow  # the local NLP: its IPOPT solve on a 6-s record (≈ 10 s with the build)
def test_refined_optimum_is_no_worse_than_the_grid_best_and_names_what_holds_it(tmp_path):
    axes = [{"key": KS, "values": [2.6e5, 3.0e5, 3.5e5]}, {"key": CS, "values": [4e4, 8e4]}]
    data = study(axes, {"extend": {"factor": 1.05, "max_steps": 3}})
    # on a bump runway the NLP also holds the struts' end offset to 1 mm (optimize_design's default
    # there), which the 6-s record meets (a 3-s one does not: 2.6 mm at the start point)
    result = activegear.run(activegear.load(data))
    summary = result.metrics["sweep"]
    refine = summary["refine"]
    local, refined = refine["local"], refine["refined"]
    assert local is not None and local["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert refined["accepted"], refined["verdict"]
    extended_best = refine["extension"]["best"]["value"]
    assert refined["value"] <= extended_best < summary["best"]["value"]
    # the NLP's CVODES re-simulation and the sweep case on the exact path are one quantity (their
    # integrators' tolerances, rtol ≤ 1e-8, keep them within 1e-6 relative)
    assert refined["value"] == pytest.approx(local["resimulated_objective"], rel=1e-6)
    items = local["holding"]
    if items:
        assert any(h["classification"] in ("holding", "limiting", "physical limit") and h["multiplier"] > 0
                   for h in items), items
    else:  # interior: IPOPT's stationarity is the zero gradient
        assert local["success"]
    assert refine["moved"]["from_grid_best"]["change_pct"] < 0
    out = result.save(tmp_path / "out")
    stages = [r["stage"] for r in csv.DictReader(open(out / "sweep.csv"))]
    assert stages.count("refined") == 1 and stages.count("grid") == 6
    report = (out / "report.md").read_text()
    assert "## Refinement" in report and ("What holds it" in report or "Nothing holds it" in report)
    assert (out / "figures" / "contour.png").is_file()


BAD = {
    "unknown_key": ({"extend": {"steps": 3}}, "refine.extend.steps", "unknown key"),
    "factor_one": ({"extend": {"factor": 1.0}}, "refine.extend.factor", "must be > 1"),
    "negative_steps": ({"extend": {"max_steps": -1}}, "refine.extend.max_steps", "must be >= 0"),
    "metric_not_swept": ({"metric": "rms.bounce_acc"}, "refine.metric", "must be one of sweep.metrics"),
    "metric_not_for_nlp": ({"metric": "stability.stroke_used"}, "refine.metric", "the local NLP minimises"),
    "local_not_a_flag": ({"local": "yes"}, "refine.local", "expected true or false"),
    "not_a_mapping": ([1, 2], "refine", "expected a mapping"),
}


def write(tmp_path, data):
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def check_exit_2(tmp_path, capsys, data, key, fragment):
    path = write(tmp_path, data)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert any(line.startswith(f"error: {path}: {key}: ") and fragment in line for line in lines), lines
    assert not out.exists() and not (tmp_path / ".out.activegear-journal").exists()


@pytest.mark.parametrize("name", BAD)
def test_bad_refine_input_is_exit_2_naming_the_key(name, tmp_path, capsys):
    refine, key, fragment = BAD[name]
    check_exit_2(tmp_path, capsys, study(cs_axis([4e4, 8e4]), refine), key, fragment)


def test_refine_needs_a_grid_of_positive_aircraft_parameters(tmp_path, capsys):
    data = study(cs_axis([4e4, 8e4]), {})
    data["sweep"].update({"design": "latin", "n": 4, "axes": [{"key": CS, "bounds": [4e4, 8e4]}]})
    pytest.importorskip("SALib")
    check_exit_2(tmp_path, capsys, data, "refine", "refines a grid design only")
    speed = study([{"key": "runway.speed", "values": [40.0, 55.5]}], {})
    check_exit_2(tmp_path, capsys, speed, "refine.local", "the local NLP varies aircraft parameters only")
    zero = study([{"key": "gear.actuator.G", "linspace": [0.0, 1.0, 3]}], {"local": False})
    zero["base"]["gear"] = {"type": "pid"}
    check_exit_2(tmp_path, capsys, zero, "sweep.axes[0]", "needs values > 0")


def test_extension_builds_no_function_per_case():
    from activegear.models import simulation

    axis = cs_axis([1.6e5, 3.2e5])
    activegear.run(activegear.load(study(axis, {"extend": {"max_steps": 1}, "local": False}, ks2=2.45e5, ks3=2.45e5)))
    before = simulation._builds()
    result = activegear.run(activegear.load(study(cs_axis([1.5e5, 3.0e5]), {"extend": {"max_steps": 3},
                                                                            "local": False}, ks2=2.45e5, ks3=2.45e5)))
    assert result.metrics["sweep"]["refine"]["extension_cases"] == 3
    assert simulation._builds() == before
