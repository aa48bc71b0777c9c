"""optimize_gains and optimize_design end to end on short records (docs/model.md §14): the optimum
beats the paper's gains with every constraint held on the CVODES re-simulation and the CVODES
objective within 1 % of the NLP's; an optimum that latches is never accepted (valve sign −1, the
ki bound uncapped); a design's static state and travel are its own; several runways average;
a failed start is recorded, not fatal."""
from __future__ import annotations

import copy
import json

import numpy as np
import pytest

import activegear
from activegear.models.parameters import static_loads

RIGHT_BUMP = {"type": "paper_bumps", "bumps": [{"gear": "right", "height": 0.03, "start": 0.2, "duration": 0.8}]}
PID = {
    "name": "optimize_gains_test", "kind": "optimize_gains",
    "gear": {"type": "pid", "gains": "zn_paper"},
    "runway": RIGHT_BUMP, "simulation": {"duration": 2.5, "output_dt": 0.001},
    "optimize": {"objective": {"a_w_z": 1.0}, "starts": ["zn_paper"], "max_iter": 40},
}
DESIGN = {
    "name": "optimize_design_test", "kind": "optimize_design", "gear": {"type": "passive"},
    "runway": RIGHT_BUMP, "simulation": {"duration": 2.5, "output_dt": 0.001},
    "optimize": {"objective": {"a_w_z": 1.0}, "bounds": {"ks_main": [2.5e5, 1.6e6], "cs_main": [1.5e5, 2.5e6]},
                 "limit_reasons": {"ks_main": {"lower": "the test says so"}}, "max_iter": 40},
}


def _run(data, **changes):
    data = copy.deepcopy(data)
    for dotted, value in changes.items():
        *path, last = dotted.split("__")
        node = data
        for key in path:
            node = node.setdefault(key, {})
        node[last] = value
    return activegear.run(activegear.load(data))


@pytest.fixture(scope="module")
def pid_result():
    return _run(PID)


@pytest.mark.slow
def test_optimised_gains_beat_the_paper_gains_under_every_constraint(pid_result):
    o = pid_result.documents["optimization.json"]
    assert pid_result.exit_code == 0
    # Beats the paper's ZN gains on the study's own objective, both re-simulated with CVODES.
    assert o["objective"]["optimized"] < o["objective"]["zn_paper"]
    assert o["objective"]["optimized"] <= o["objective"]["passive"] * (1 + 1e-6)
    # Every constraint holds on the re-simulation, the stability one included.
    assert {"stroke", "tyre_contact", "end_offset", "stability"} <= set(o["constraints"])
    for name, c in o["constraints"].items():
        assert c["value"] <= c["limit"], name
    # The CVODES objective (hard limit) within 1 % of the NLP's (fixed path, smooth limit).
    assert abs(o["nlp_relative_gap"]) < 0.01
    assert o["stability"]["stable"]
    # Contract keys (docs/study_format.md §7.6b).
    assert set(o["gains"]) == {"nose", "main"} and set(o["gains"]["main"]) == {"kp", "ki", "kd"}
    assert {"optimized", "zn_paper", "zn_model", "passive"} <= set(o["objective"])
    start = o["solver"]["starts"][0]
    assert start["accepted"] and start["history"]["objective"]
    json.dumps(o)  # plain data


@pytest.mark.slow
def test_the_optimum_values_are_inside_their_bounds(pid_result):
    o = pid_result.documents["optimization.json"]
    for name, d in o["decisions"].items():
        assert d["lower"] <= d["value"] <= d["upper"], name


@pytest.mark.slow
def test_what_holds_the_point_is_recorded_and_reported(pid_result, tmp_path):
    """optimization.json's `holding` (issue 20, item 1) of the chosen start: every decision within
    1e-4 of its scale of a bound is listed with its side; a bound's ∂J/∂value is −side·multiplier
    when no constraint holds the point (stationarity); bound_limited is true iff a bound is
    limiting; the report heads its section with the same verdict and has a sentence per record."""
    from activegear import report_holding
    from activegear.optimize.holding import BOUND_TOL

    o = pid_result.documents["optimization.json"]
    records = o["holding"]
    assert records is not None and o["solver"]["starts"][0]["holding"] is not None
    listed = {(r["name"], r["side"]) for r in records if r["kind"] == "bound"}
    for name, d in o["decisions"].items():
        scale = max(abs(d["start"]), 1e-2 * (d["upper"] - d["lower"])) or 1.0
        for side in ("lower", "upper"):
            assert (abs(d["value"] - d[side]) <= BOUND_TOL * max(scale, abs(d[side]))) == ((name, side) in listed), \
                (name, side, d)
    held = any(r["kind"] == "constraint" and r["classification"] == "holding" for r in records)
    for r in records:
        if r["kind"] == "bound" and not held and r["classification"] != "flat":
            sign = -1.0 if r["side"] == "lower" else 1.0
            assert r["gradient"] == pytest.approx(-sign * r["multiplier"], rel=1e-2), r
    assert o["bound_limited"] == any(r["kind"] == "bound" and r["classification"] == "limiting" for r in records)
    pid_result.save(tmp_path / "out", figures=False)
    text = (tmp_path / "out" / "report.md").read_text()
    assert f"## What holds the {report_holding.point_word(records)}" in text
    for r in records:
        assert report_holding.sentence(r) in text
    if o["bound_limited"]:
        assert "optimum" not in text.lower()


@pytest.mark.slow
def test_resimulated_objective_is_what_the_metric_code_gives(pid_result):
    """The objective reported is a_w_z of the written record, recomputed from its columns by the
    comfort module: a report that scored another record (or another metric) fails."""
    from activegear.models import comfort

    case = pid_result.cases["final"]
    a_w = comfort.weighted_rms(comfort.weight_signal("Wk", case["bounce_acc"], 0.001))
    assert a_w == pytest.approx(pid_result.documents["optimization.json"]["resimulated_objective"], rel=1e-12)


@pytest.mark.slow
def test_a_latching_optimum_is_never_accepted():
    """Valve sign −1 with ki uncapped: the ki term is a negative spring, and the lowest
    acceleration is a strut held at its valve limit (the first optimize_pid's −43.5 mm). With the
    end-offset and stability constraints the NLP's optimum must return to equilibrium; whatever a
    start ends at, an accepted one passes the verdict and every constraint on the CVODES record."""
    result = _run(PID, gear__actuator={"valve_sign": -1},
                  optimize__bounds={"ki_main": [0.0, 1000.0], "ki_nose": [0.0, 1000.0]},
                  optimize__starts=["zn_paper"], optimize__random_starts=1)
    o = result.documents["optimization.json"]
    for start in o["solver"]["starts"]:
        if start["accepted"]:
            assert all(c["value"] <= c["limit"] for c in start["constraints"].values())
    if result.exit_code == 0:
        stability = o["stability"]
        assert stability["stable"], stability["reasons"]
        for g, used in stability["stroke_used"].items():
            assert used <= 1.0
        for g, offset in stability["end_offset"]["strut"].items():
            assert abs(offset) <= 1e-3 + 2e-5, g
    else:
        assert all(not s["accepted"] and s["reasons"] for s in o["solver"]["starts"])


@pytest.mark.slow
def test_design_optimum_is_judged_with_its_own_strut():
    result = _run(DESIGN)
    o = result.documents["optimization.json"]
    assert result.exit_code == 0
    assert o["objective"]["optimized"] < o["objective"]["study"]
    for name, c in o["constraints"].items():
        assert c["value"] <= c["limit"], name
    assert abs(o["nlp_relative_gap"]) < 0.01
    ks = o["parameters"]["ks_main"]
    # The written metrics' static state is the optimum's: strut compression N/ks with ks optimised.
    fokker = activegear.load(DESIGN).parameters
    load = static_loads(fokker.values)[0][1]
    assert result.metrics["static"]["strut_compression"]["left"] == pytest.approx(load / ks, rel=1e-12)
    settings = result.cases["final"].settings
    assert settings["aircraft"]["overrides"]["ks2"] == pytest.approx(ks)
    # A bound the study names a physical limit (optimize.limit_reasons) is never 'limiting'.
    for r in o["holding"]:
        if (r["name"], r["side"]) == ("ks_main", "lower"):
            assert (r["classification"], r["reason"]) == ("physical limit", "the test says so")
    assert o["decisions"]["ks_main"]["limit_reasons"] == {"lower": "the test says so", "upper": None}
    print("design holding:", o["holding"])


@pytest.mark.slow
def test_several_runways_average_and_each_is_listed():
    data = copy.deepcopy(PID)
    data["gear"] = {"type": "skyhook", "c_sky": {"nose": 7.6e4, "main": 8.4e4}}
    data["runway"] = {"type": "random", "class": "E", "speed": 5.0, "seed": 1, "spacing": 0.05}
    data["simulation"] = {"duration": 1.5, "output_dt": 0.001}
    data["optimize"] = {"objective": {"a_w_z": 1.0, "force_rms": 1e-6}, "seeds": [1, 2], "max_iter": 30}
    result = activegear.run(activegear.load(data))
    o = result.documents["optimization.json"]
    assert o["runways"] == ["seed 1", "seed 2"]
    rows = o["per_runway"]["optimized"]
    mean = np.mean([r["a_w_z"] + 1e-6 * r["force_rms"] for r in rows])
    assert o["objective"]["optimized"] == pytest.approx(mean, rel=1e-12)
    assert rows[0]["a_w_z"] != pytest.approx(rows[1]["a_w_z"], rel=1e-3)  # two different runways
    assert abs(o["nlp_relative_gap"]) < 0.01


@pytest.mark.slow
def test_a_start_that_fails_is_recorded_and_the_run_says_so():
    result = _run(PID, optimize__max_iter=1)
    o = result.documents["optimization.json"]
    start = o["solver"]["starts"][0]
    assert not start["accepted"]
    assert any("IPOPT" in r for r in start["reasons"])
    assert result.exit_code == 1
    assert o["decisions"] is None and o["objective"]["zn_paper"] is not None  # candidates still evaluated
