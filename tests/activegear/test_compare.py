"""The compare kind: folders, the comparison against the reference case, the servo-gain sweep,
the paper-coupling audit, and the headline active-versus-passive change on the paper's metric."""
import json
from types import SimpleNamespace

import numpy as np
import pytest

from activegear.cli import main
from activegear.kinds.compare import mean_window_change, reproduction_side_by_side
from activegear.report_compare import reproduction_tables
from tests.markdown_tables import check_report

STUDY = """
kind: compare
simulation: {duration: 3.0, integrator: fixed}
windows: {nose: [0.0, 3.0]}
runway:
  type: paper_bumps
  bumps: [{gear: nose, height: 0.04, start: 0.2, duration: 0.8}]
cases:
  - {name: passive, gear: {type: passive}}
  - {name: pid_off, gear: {type: pid, actuator: {G: 0}}}
  - {name: pid_on, gear: {type: pid}}
  - {name: pid_paper_minus, gear: {type: pid, actuator: {coupling: paper, valve_sign: -1}}}
servo_gain_sweep: {enabled: true, case: pid_on, factors: [0, 1], valve_signs: [1, -1],
                   couplings: [consistent, paper], max_factor: 8}
"""


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    folder = tmp_path_factory.mktemp("compare")
    (folder / "study.yaml").write_text(STUDY)
    assert main(["run", str(folder / "study.yaml"), "--out", str(folder / "out"), "--quiet"]) == 0
    return folder / "out", json.loads((folder / "out" / "metrics.json").read_text())


@pytest.mark.slow
def test_one_folder_per_case(compared):
    out, metrics = compared
    assert sorted(p.name for p in (out / "cases").iterdir()) == ["passive", "pid_off", "pid_on", "pid_paper_minus"]
    assert set(metrics["cases"]) == {"passive", "pid_off", "pid_on", "pid_paper_minus"}
    for name in metrics["cases"]:
        assert (out / "cases" / name / "timeseries.csv").is_file()
        assert json.loads((out / "cases" / name / "metrics.json").read_text())["case"] == name


@pytest.mark.slow
def test_switched_off_servo_changes_nothing_and_the_active_one_does(compared):
    out, metrics = compared
    comparison = metrics["scenarios"]["main"]["comparison"]
    assert comparison["reference"] == "passive"
    acc = comparison["windows"]["nose"]["bounce_acc_p2p"]
    assert abs(acc["pid_off"]["change_pct"]) < 1e-9
    assert acc["passive"]["change_pct"] == 0.0
    assert metrics["cases"]["pid_on"]["peaks"]["force_abs_max"]["left"] > 0


def _curve(sweep, coupling, sign):
    return next(c for c in sweep["curves"] if c["coupling"] == coupling and c["valve_sign"] == sign)


@pytest.mark.slow
def test_sweep_points_are_the_cases_they_stand_for(compared):
    """G × 0 of every curve is the passive gear; G × 1 of (consistent, +1) is the pid_on case and of
    (paper, −1) the pid_paper_minus case, and the curves differ from each other: the sweep's factor,
    valve sign and coupling all act (a sweep that ignored any of them fails here)."""
    out, metrics = compared
    sweep = metrics["scenarios"]["main"]["servo_gain_sweep"]
    passive = metrics["cases"]["passive"]["windows"]["nose"]["bounce_acc_p2p"]
    for curve in sweep["curves"]:
        assert curve["points"][0]["factor"] == 0
        assert curve["points"][0]["windows"]["nose"]["bounce_acc_p2p"] == pytest.approx(passive, rel=1e-12)
        assert curve["points"][0]["score"] == 0.0
    for (coupling, sign), case in {("consistent", 1): "pid_on", ("paper", -1): "pid_paper_minus"}.items():
        one = next(p for p in _curve(sweep, coupling, sign)["points"] if p["factor"] == 1)
        value = metrics["cases"][case]["windows"]["nose"]["bounce_acc_p2p"]
        assert one["windows"]["nose"]["bounce_acc_p2p"] == pytest.approx(value, rel=1e-12)
        assert abs(value / passive - 1) > 1e-3  # the case really differs from the passive gear
        assert one["score"] == pytest.approx(100 * (value - passive) / passive, rel=1e-12)
    at_one = [next(p for p in c["points"] if p["factor"] == 1)["windows"]["nose"]["bounce_acc_p2p"]
              for c in sweep["curves"]]
    assert len({round(v, 9) for v in at_one}) == 4
    assert (out / "figures" / "main_servo_gain_sweep.png").is_file()


@pytest.mark.slow
def test_every_sweep_point_carries_its_verdict(compared):
    out, metrics = compared
    sweep = metrics["scenarios"]["main"]["servo_gain_sweep"]
    assert "per-window % change" in sweep["metric"]
    for curve in sweep["curves"]:
        for p in curve["points"]:
            assert isinstance(p["accepted"], bool) and isinstance(p["reasons"], list)
            assert p["accepted"] == (not p["reasons"])
            assert "spectral_abscissa" in p["stability"]
        if curve["best"] is not None:
            best = next(p for p in curve["points"] if p["factor"] == curve["best"]["factor"])
            assert best["accepted"]
            assert curve["best"]["score"] == min(p["score"] for p in curve["points"] if p["accepted"] and p["factor"] > 0)


@pytest.mark.slow
def test_sweep_extends_until_the_score_turns_or_a_constraint_ends_it(compared):
    """Listed factors stop at × 1; a curve still improving there goes on doubling G until its score
    turns, a point is rejected, or max_factor (8)."""
    out, metrics = compared
    for curve in metrics["scenarios"]["main"]["servo_gain_sweep"]["curves"]:
        points, end = curve["points"], curve["ends"]
        assert end["reason"] in ("turned", "rejected", "max_factor")
        assert points[-1]["factor"] <= 8
        at = next(i for i, p in enumerate(points) if p["factor"] == end["factor"])
        if end["reason"] == "turned":
            assert points[at]["accepted"] and points[at]["score"] >= points[at - 1]["score"]
        elif end["reason"] == "rejected":
            assert not points[at]["accepted"]
        else:
            assert points[-1]["factor"] * 2 > 8
        # before the end, every point was accepted and better than the one before
        for p, q in zip(points[:at], points[1:at]):
            assert q["accepted"] and q["score"] < p["score"]
        assert all(p.get("extended") for p in points if p["factor"] > 1)
        assert at == len(points) - 1 or not any(p.get("extended") for p in points)
    plus = _curve(metrics["scenarios"]["main"]["servo_gain_sweep"], "consistent", 1)
    assert plus["ends"] == {"reason": "turned", "factor": 1.0}  # +1 adds damping to a locked strut: worse at once


@pytest.mark.slow
def test_paper_coupling_audit(compared):
    """The audited paper-coupling point: a non-zero net external force; the same forces under
    consistent coupling have none; replayed under `paper` they reproduce the closed loop."""
    out, metrics = compared
    audit = metrics["scenarios"]["main"]["coupling_audit"]
    audited = audit["audited"]
    assert audited["coupling"] == "paper"
    assert audited["net_force"]["peak_N"] > 1.0
    assert audited["net_force_if_consistent"]["peak_N"] <= 1e-9 * audited["net_force"]["actuator_force_peak_N"]
    assert audited["replay_paper"]["score"] == pytest.approx(audited["closed_loop_score"], abs=0.05)
    report = (out / "report.md").read_text()
    assert "### What the paper's coupling does" in report
    assert "net external vertical force" in report
    assert check_report(report) >= 8  # every table of the compare report parses, pipes escaped
    assert "#### Every point of the sweep, with its verdict" in report and "### Stability" in report


def _stub_scenario(bumps: bool):
    return SimpleNamespace(is_paper_bumps=lambda: bumps, is_paper_random=lambda: not bumps)


def test_headline_change_is_the_mean_of_per_window_changes_with_its_sign():
    """The paper's −49.7 % is the mean of its per-window % changes (−42.2, −55.1, −52.1). The model's
    headline number must be the same average, with the sign of active minus passive: here −50, −50
    and −25 % give −41.67 % (the change of the mean peak-to-peak would be −35.7 %)."""
    windows = {"passive": {"nose": 1.0, "right": 2.0, "left": 4.0}, "pid": {"nose": 0.5, "right": 1.0, "left": 3.0}}
    disp = {"passive": {"nose": 0.01, "right": 0.04, "left": 0.05}, "pid": {"nose": 0.011, "right": 0.05, "left": 0.05}}
    per_case = {name: {"windows": {w: {"bounce_acc_p2p": windows[name][w], "bounce_p2p": disp[name][w],
                                       "settling_time": 2.0 if name == "passive" else 1.0}
                                   for w in ("nose", "right", "left")}} for name in windows}
    gears = {"passive": {"type": "passive"}, "pid": {"type": "pid"}}
    rep = reproduction_side_by_side(_stub_scenario(True), per_case, gears, "passive")
    assert rep["kind"] == "table4"
    claims = rep["claims"]["pid"]
    assert claims["acceleration_p2p_change_pct"] == pytest.approx(-125 / 3)
    assert claims["displacement_p2p_change_pct"] == pytest.approx((10 + 25 + 0) / 3)
    assert claims["settling_time_change_pct"] == pytest.approx(-50.0)
    assert "per-window % change" in rep["metrics"]["acceleration_p2p_change_pct"]
    # the paper's own table gives its own claim on the same metric
    from activegear.models.reference import TABLE4
    paper = mean_window_change(TABLE4["active"]["bounce_acc_p2p"], TABLE4["passive"]["bounce_acc_p2p"])
    assert paper == pytest.approx(-49.8, abs=0.05)
    text = "\n".join(reproduction_tables(rep, {"pid": {"accepted": True, "reasons": []}}))
    assert "-41.7 %" in text and "+11.7 %" in text and "-49.7 %" in text


def test_random_headline_change_has_its_sign():
    per_case = {"passive": {"rms": {"bounce_acc": 2.0, "bounce": 0.04, "strut": {"nose": 1e-3, "left": 1e-3, "right": 1e-3}}},
                "pid": {"rms": {"bounce_acc": 1.5, "bounce": 0.04, "strut": {"nose": 1e-3, "left": 1e-3, "right": 1e-3}}}}
    rep = reproduction_side_by_side(_stub_scenario(False), per_case,
                                    {"passive": {"type": "passive"}, "pid": {"type": "pid"}}, "passive")
    assert rep["kind"] == "table6"
    assert rep["claims"]["pid"]["acceleration_rms_change_pct"] == pytest.approx(-25.0)
    assert np.isclose(rep["rows"][0]["model"]["pid"], 1.5)


@pytest.mark.slow
def test_scenarios_name_the_folders(tmp_path):
    study = tmp_path / "two.yaml"
    study.write_text("""
kind: compare
simulation: {duration: 1.0, integrator: fixed}
cases: [{name: passive, gear: {type: passive}}]
scenarios:
  - {name: bump, runway: {type: paper_bumps, bumps: [{gear: nose, height: 0.04, start: 0.2, duration: 0.8}]}}
  - {name: rough, runway: {type: random, class: C}}
""")
    assert main(["run", str(study), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    assert sorted(p.name for p in (tmp_path / "out" / "cases").iterdir()) == ["bump-passive", "rough-passive"]
