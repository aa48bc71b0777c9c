"""The optimal-control bound inside a compare study (the main job's "What optimisation changes"):
every case is scored by the bound's own objective code, none goes below the bound, the share of
the bound reached is what its definition says, and the report shows the table."""
from __future__ import annotations

import pytest

import activegear
from activegear.optimize import bound as B

STUDY = {
    "name": "compare_bound_test", "kind": "compare",
    "cases": [{"name": "passive", "gear": {"type": "passive"}},
              {"name": "skyhook", "gear": {"type": "skyhook", "c_sky": {"nose": 7.6e4, "main": 8.4e4},
                                           "F_max": {"nose": 1.08e4, "main": 2.16e4}}}],
    "runway": {"type": "paper_bumps", "bumps": [{"gear": "right", "height": 0.03, "start": 0.2, "duration": 0.8}]},
    "simulation": {"duration": 2.0, "output_dt": 0.001},
    "optimal_control": {"enabled": True},
}


@pytest.fixture(scope="module")
def result():
    return activegear.run(activegear.load(STUDY))


@pytest.mark.slow
def test_no_case_is_below_the_bound_and_each_is_scored_by_the_bound_code(result):
    entry = result.metrics["scenarios"]["main"]["optimal_control"]
    objective = entry["objective"]
    assert entry["bound_not_above"]
    for name in ("passive", "skyhook"):
        assert objective[name] > objective["bound"]
        case = result.cases[name]
        rescored = B.objective_terms(case.columns, 0.001, B.Weights(**entry["weights"]),
                                     [entry["force_limit"][g] for g in ("nose", "left", "right")])["total"]
        assert rescored == pytest.approx(objective[name], rel=1e-12)
    share = entry["share_of_bound_reached"]
    expected = (objective["passive"] - objective["skyhook"]) / (objective["passive"] - objective["bound"])
    assert share["skyhook"] == pytest.approx(expected, rel=1e-12) and share["passive"] == 0.0
    # The re-simulated bound equals the QP's optimum (same forces, exact transcription vs RK4 path).
    assert entry["qp_objective"] == pytest.approx(objective["bound"], rel=1e-4)
    for name, c in entry["constraints"].items():
        assert c["violation"] <= 1e-9 * max(1.0, abs(c["limit"])), name


@pytest.mark.slow
def test_the_report_has_the_section(result, tmp_path):
    result.save(tmp_path / "out", figures=False)
    report = (tmp_path / "out" / "report.md").read_text()
    assert "### What optimisation changes" in report
    assert "| bound |" in report
