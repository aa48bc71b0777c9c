"""Reports say what the study is (issue 20, item 6): every value that differs from the preset, the
study file or the shipped study is listed at the top of report.md and in metrics.json; the paper's
tables only when runway and aircraft are the paper's by value, else "Not the paper's case"; and the
coupling audit's replay is called a reproduction of the closed loop only when its numbers are."""
import json
import shutil
from pathlib import Path

import pytest
import yaml

import activegear
from activegear import report_compare
from activegear.changes import collect
from activegear.report import CHANGES_HEADING, changes_section

STUDIES = Path(__file__).resolve().parents[2] / "studies"

# The paper's bump case, passive against a linear active law (exact path: nothing to compile).
PAPER_COMPARE = """
name: paper_compare_small
kind: compare
cases:
  - {name: passive, gear: {type: passive}}
  - {name: skyhook, gear: {type: skyhook, c_sky: {nose: 7.6e4, main: 8.4e4}}}
runway: {type: paper_bumps}
simulation: {duration: 10.0}
"""


def _run(cli, tmp_path, text, *extra, name="study.yaml"):
    path = tmp_path / name
    path.write_text(text)
    out = tmp_path / f"out_{len(list(tmp_path.iterdir()))}"
    code, _, err = cli("run", path, "--out", out, "--quiet", "--no-figures", "--jobs", "1", *extra)
    assert code == 0, err
    return out, (out / "report.md").read_text(), json.loads((out / "metrics.json").read_text())


def _top(report: str) -> str:
    """The report's opening: everything before its second `## ` section (the changes come first)."""
    sections = report.split("\n## ")
    return "\n## ".join(sections[:2])


def test_a_set_on_the_strut_damping_is_named_at_the_top_and_the_paper_table_is_not_rebuilt(cli, tmp_path):
    """The issue's case: `--set aircraft.overrides.cs2=...` on the paper's compare study."""
    out, report, metrics = _run(cli, tmp_path, PAPER_COMPARE, "--set", "aircraft.overrides.cs2=5.0e5")
    assert report.index(CHANGES_HEADING) < report.index("\n## ", report.index(CHANGES_HEADING) + 1)
    first_section = report[report.index("\n## "):]
    assert first_section.lstrip("\n").startswith(CHANGES_HEADING)
    top = _top(report)
    assert "| `aircraft.overrides.cs2` | 625000 | 500000 | N·s/m | preset `fokker_paper` | --set |" in top
    assert "Table 4 rebuilt" not in report and "Reproduction of the paper's" not in report
    assert "Not the paper's case" in report and "cs2 = 500000 N·s/m (the paper's Table 1: 625000)" in report
    assert [c["key"] for c in metrics["study_changes"]["changes"]] == ["aircraft.overrides.cs2"]
    entry = metrics["scenarios"]["main"]
    assert "reproduction" not in entry and entry["paper_case"]["paper_case"] is False
    assert "reproduction" not in metrics["cases"]["passive"]


def test_the_unchanged_paper_study_still_rebuilds_the_paper_table(cli, tmp_path):
    out, report, metrics = _run(cli, tmp_path, PAPER_COMPARE)
    assert "### The paper's Table 4 rebuilt" in report and "Not the paper's case" not in report
    assert "Nothing: every value is as in preset `fokker_paper`." in _top(report)
    assert metrics["study_changes"]["changes"] == []
    assert metrics["scenarios"]["main"]["paper_case"] == {
        "table": "Table 4", "paper_case": True, "differences": [], "cases": ["passive", "skyhook"], "excluded_cases": {}}


def test_values_not_names_decide_the_paper_case(cli, tmp_path):
    """cs2 set to the preset's own value is the paper's case (listed as an override, not as a change);
    the same value on one active case only leaves that case out of the paper's table."""
    out, report, metrics = _run(cli, tmp_path, PAPER_COMPARE, "--set", "aircraft.overrides.cs2=625000")
    assert "### The paper's Table 4 rebuilt" in report
    assert metrics["study_changes"]["changes"] == []
    assert "`aircraft.overrides.cs2=625000` (--set)" in _top(report)
    other = PAPER_COMPARE.replace("c_sky: {nose: 7.6e4, main: 8.4e4}}}",
                                  "c_sky: {nose: 7.6e4, main: 8.4e4}}, aircraft: {overrides: {ks2: 5.0e5}}}")
    out, report, metrics = _run(cli, tmp_path, other, name="other.yaml")
    check = metrics["scenarios"]["main"]["paper_case"]
    assert check["paper_case"] and check["cases"] == ["passive"] and list(check["excluded_cases"]) == ["skyhook"]
    assert "skyhook" not in metrics["scenarios"]["main"]["reproduction"]["active_cases"]
    assert "Left out of the paper's table (not on the paper's aircraft): `skyhook`: aircraft ks2" in report
    assert "`cases[1].aircraft.overrides.ks2`" in _top(report)


def test_simulate_says_it_is_not_the_papers_case(cli, tmp_path):
    text = (STUDIES / "paper_bump_passive.yaml").read_text()
    out, report, metrics = _run(cli, tmp_path, text, "--set", "aircraft.overrides.cs2=5.0e5", name="x.yaml")
    assert "## Not the paper's case" in report and "Reproduction of the paper's Table 4" not in report
    assert "reproduction" not in metrics and metrics["paper_case"]["paper_case"] is False
    assert "`aircraft.overrides.cs2`" in _top(report)
    out, report, metrics = _run(cli, tmp_path, text, name="y.yaml")
    assert "## Reproduction of the paper's Table 4 (passive)" in report and metrics["paper_case"]["paper_case"]


def test_api_overrides_are_changes_too():
    study = activegear.load(STUDIES / "paper_bump_passive.yaml",
                            overrides={"aircraft.overrides.cs2": 5.0e5, "simulation.integrator": "fixed"})
    record = study.changes.to_json()
    rows = {c["key"]: c for c in record["changes"]}
    assert rows["aircraft.overrides.cs2"]["via"] == "overrides"
    assert rows["aircraft.overrides.cs2"]["reference"] == 625000.0
    assert rows["simulation.integrator"] == {"key": "simulation.integrator", "reference": "cvodes", "value": "fixed",
                                             "against": "the study file", "via": "overrides", "unit": ""}
    text = "\n".join(changes_section(record))
    assert "| `simulation.integrator` | cvodes | fixed |" in text


def test_a_copy_of_a_shipped_study_lists_its_differences_from_it(tmp_path):
    """A study named like a shipped one, in another file: every value that differs from the shipped
    study is listed (and a different bump is not the paper's case)."""
    data = yaml.safe_load((STUDIES / "paper_bump_passive.yaml").read_text())
    data["runway"]["bumps"] = [{"gear": "nose", "height": 0.05, "start": 0.5, "duration": 0.8}]
    path = tmp_path / "paper_bump_passive.yaml"
    path.write_text(yaml.safe_dump(data))
    study = activegear.load(path)
    rows = [c for c in study.changes.changes if c.against == "shipped `studies/paper_bump_passive.yaml`"]
    assert rows and all(c.key.startswith("runway.bumps") for c in rows)
    by_key = {c.key: c for c in rows}
    assert (by_key["runway.bumps[0].height"].reference, by_key["runway.bumps[0].height"].value) == (0.04, 0.05)
    assert by_key["runway.bumps[1].gear"].value is None  # the shipped study's second bump, absent here
    assert study.scenario().paper_runway_differences() == ["runway.bumps: not the paper's three bumps (eqs 22–24)"]
    shutil.copy(STUDIES / "paper_bump_passive.yaml", tmp_path / "copy.yaml")
    same = activegear.load(tmp_path / "copy.yaml")  # an unchanged copy (its `name` is the shipped one's)
    assert not same.changes
    assert same.changes.compared_with == ("preset `fokker_paper`", "shipped `studies/paper_bump_passive.yaml`")
    other = activegear.load({**data, "name": "mine"})  # another name: no shipped study to compare with
    assert other.changes.compared_with == ("preset `fokker_paper`",)
    assert not activegear.load(STUDIES / "paper_bump_passive.yaml").changes  # the shipped file itself


def test_the_random_case_is_the_papers_by_value():
    base = yaml.safe_load((STUDIES / "paper_random_passive.yaml").read_text())
    base["variability"] = {"seeds": 0, "mappings": []}
    base["name"] = "random_by_value"
    by_class = activegear.load(base).scenario()
    assert by_class.paper_runway_differences() == [] and by_class.is_paper_random()
    base["runway"] = {**base["runway"], "class": None, "sigma": 0.032}
    assert activegear.load(base).scenario().is_paper_random()
    base["runway"]["sigma"] = 0.0125
    assert activegear.load(base).scenario().paper_runway_differences() == [
        "runway σ: 0.0125 m (the paper's: 0.032 m)"]


def test_changes_of_a_dict_without_overrides_name_only_the_preset():
    record = collect({"aircraft": {"preset": "fokker_paper", "overrides": {"cs2": 6.25e5, "stroke1": 0.5}}},
                     {}, [])
    assert [(c.key, c.reference, c.value, c.via) for c in record.changes] == [
        ("aircraft.overrides.stroke1", 0.4, 0.5, "study file")]


AUDIT = """
name: audit_random
kind: compare
cases:
  - {name: passive, gear: {type: passive}}
  - {name: pid_zn, gear: {type: pid, gains: zn_paper}}
runway: {type: random, class: E, speed: 5.0, seed: 1, mapping: same}
simulation: {duration: 3.0, jit: false}
servo_gain_sweep: {enabled: true, factors: [0, 16], valve_signs: [-1], couplings: [paper], extend: false}
"""


@pytest.mark.slow  # ≈ 5 s on 2 cores: the fast tier stays under 5 min
def test_the_random_runway_replay_reproduces_the_closed_loop_and_says_so(cli, tmp_path):
    """The issue's "+31.9 % against −3.1 %": the replay's bounce score was the plain RMS against the
    sweep's RMS about the mean. Scored as the sweep scores, the `paper` replay reproduces the closed
    loop on both scores within the replay's own error estimate, and the report's label says so."""
    out, report, metrics = _run(cli, tmp_path, AUDIT)
    audited = metrics["scenarios"]["main"]["coupling_audit"]["audited"]
    check = audited["replay_check"]
    assert check["reproduces"], check
    for key, closed in (("score", audited["closed_loop_score"]),
                        ("displacement_score", audited["closed_loop_displacement_score"])):
        entry = check["scores"][key]
        assert entry["closed_loop"] == pytest.approx(closed, abs=1e-9)
        assert abs(audited["replay_paper"][key] - closed) <= entry["tolerance"] < 0.01
    assert "| replay, `paper` coupling (as the closed loop) |" in report
    assert "reproduces the closed loop, every score within its tolerance" in report
    assert "does not reproduce" not in report
    # 3 s, not the paper's 10: not its case, so no paper value beside the sweep
    assert metrics["scenarios"]["main"]["paper_case"]["differences"] == [
        "simulation.duration: 3 s (the paper's: 10 s)"]
    assert "(not the paper's case: no paper values drawn)" in report and "paper's claim dashed" not in report


def test_a_replay_that_misses_the_closed_loop_is_labelled_so():
    check = {"reproduces": False, "scores": {
        "score": {"closed_loop": -61.2, "replay": -61.2, "difference": 0.0, "tolerance": 1e-4, "within": True},
        "displacement_score": {"closed_loop": -3.1, "replay": 31.9, "difference": 35.0, "tolerance": 1e-4,
                               "within": False}}}
    net = {"coupling": "paper", "peak_N": 1e5, "rms_N": 3e4, "mean_N": 0.0, "weight_N": 2.2e5,
           "peak_over_weight": 0.45, "actuator_force_peak_N": 7e4}
    audit = {"metric": "m", "signs": {}, "audited": {
        "coupling": "paper", "valve_sign": -1, "factor": 16.0, "closed_loop_score": -61.2,
        "closed_loop_displacement_score": -3.1, "net_force": net, "net_force_if_consistent": {**net, "peak_N": 0.0},
        "replay_paper": {"score": -61.2, "displacement_score": 31.9}, "replay_consistent": {"score": 0.1,
                                                                                            "displacement_score": 30.0},
        "replay_check": check, "reduction_from_missing_reaction_pct_points": 61.3}}
    text = "\n".join(report_compare.coupling_audit_section(audit, None))
    assert "reproduces the closed loop, every" not in text
    assert "**does not reproduce** the closed loop: bounce acc. -61.2 % against -61.2 %" in text
    assert "bounce +31.9 % against -3.1 %, 35 points apart, tolerance 0.0001" in text
    assert "**The replay under `paper` coupling does not reproduce the closed loop**" in text


@pytest.mark.slow
def test_the_main_jobs_replays_reproduce_the_closed_loop(shipped_run):
    """studies/paper_reproduction.yaml, both scenarios: the audit's `paper` replay within its tolerance
    of the closed loop (docs/model.md §9.6), and the study is the paper's case on both."""
    code, out = shipped_run("paper_reproduction")
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    report = (out / "report.md").read_text()
    for name in ("bump", "random"):
        entry = metrics["scenarios"][name]
        assert entry["paper_case"]["paper_case"] and "reproduction" in entry
        assert entry["coupling_audit"]["audited"]["replay_check"]["reproduces"], name
    assert report.count("reproduces the closed loop, every score within its tolerance") == 2
    assert "Nothing: every value is as in preset `fokker_paper`." in report


def test_a_shipped_study_edited_in_its_checkout_is_compared_with_its_committed_version(tmp_path, monkeypatch):
    """A shipped study edited in place (its git checkout): what differs from the committed file is
    listed; the committed file itself, unedited, changes nothing."""
    import subprocess

    from activegear import changes

    if shutil.which("git") is None:
        pytest.skip("no git")
    folder = tmp_path / "studies"
    folder.mkdir()
    path = folder / "paper_bump_passive.yaml"
    shutil.copy(STUDIES / "paper_bump_passive.yaml", path)
    git = ["git", "-C", str(folder), "-c", "user.name=t", "-c", "user.email=t@t", "-c", "commit.gpgsign=false"]
    for args in (["init", "-q"], ["add", path.name], ["commit", "-q", "-m", "shipped"]):
        subprocess.run(git + args, check=True, capture_output=True)
    monkeypatch.setattr(changes, "SHIPPED_STUDIES", folder)
    assert not activegear.load(path).changes
    data = yaml.safe_load(path.read_text())
    data["aircraft"]["overrides"] = {"ks2": 4.5e5}
    data["simulation"]["integrator"] = "fixed"
    path.write_text(yaml.safe_dump(data))
    record = activegear.load(path).changes
    assert record.compared_with == ("preset `fokker_paper`", "shipped `studies/paper_bump_passive.yaml as committed`")
    rows = {(c.key, c.against): (c.reference, c.value) for c in record.changes}
    assert rows[("aircraft.overrides.ks2", "preset `fokker_paper`")] == (4.08e5, 4.5e5)
    assert rows[("simulation.integrator", "shipped `studies/paper_bump_passive.yaml as committed`")] == ("cvodes", "fixed")
