"""The compare kind scores every case, every controller beside the bound and the bound itself by the
exact J with its tail, as the optimal_control kind does (issue 20 item 4: "for the bound and for
every controller alike"): one record per case in metrics.json, the exact bound below all of them,
and the section in the report."""
import json

import pytest

STUDY = """kind: compare
runway: {type: bumps, bumps: [{position: 5, length: 2, height: 0.02}]}
simulation: {duration: 1.0}
cases: [{name: passive, gear: {type: passive}}, {name: sky, gear: {type: skyhook, c_sky: 3.0e4}}]
optimal_control: {enabled: true, controllers: [{name: lqr, gear: {type: lqr}}]}
"""


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from activegear.cli import main

    folder = tmp_path_factory.mktemp("exact")
    (folder / "s.yaml").write_text(STUDY)
    assert main(["run", str(folder / "s.yaml"), "--out", str(folder / "out"), "--quiet"]) == 0
    return folder / "out"


def test_every_record_is_scored_exactly_and_the_exact_bound_is_below_them(run):
    m = json.loads((run / "metrics.json").read_text())
    exact = m["scenarios"]["main"]["optimal_control"]["exact_objective"]
    assert set(exact["cases"]) == {"passive", "sky", "lqr", "bound (sampled QP)"}
    assert exact["bound"]["success"] and exact["bound_not_above"]
    for name, c in exact["cases"].items():
        assert c["J"] >= exact["bound"]["J"]
        assert 0.0 <= c["tail_share"] < 1.0 and c["J"] >= c["J_record"]  # a tail adds, never removes
    # J (sampled) is the comparison table's J, so the two scores sit side by side on the same records
    objective = m["scenarios"]["main"]["optimal_control"]["objective"]
    assert exact["cases"]["sky"]["J_sampled"] == objective["sky"]


def test_the_report_shows_the_exact_score(run):
    report = (run / "report.md").read_text()
    assert "#### Objective J scored exactly ((m/s²)²)" in report and "| bound (exact QP) |" in report
