"""The gear section takes its types from the app's law registry (activegear.gear.GEAR_LAWS): each law's keys
and errors, `simulate` and `compare` with every registered law beside passive and pid (tiny
studies: 1 s, CVODES), their reports, the paper comparison with any active law, and the shipped
studies of the laws."""
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from activegear.cli import main
from activegear.gear import GEAR, GEAR_TYPES, GEARS, build_gear, is_active, time_constants
from activegear.kinds.compare import reproduction_side_by_side
from activegear.report_compare import cases_table, reproduction_tables
from activegear.schema import Checker, load_yaml
from activegear.loader import load_study
from activegear.gear import GEAR_LAWS as LAWS
from activegear.models.controllers.skyhook import design_damping
from tests.markdown_tables import check_report

ROOT = Path(__file__).resolve().parents[2]
TINY = """
simulation: {duration: 1.0, integrator: cvodes}
windows: {nose: [0.0, 1.0]}
runway:
  type: paper_bumps
  bumps: [{gear: nose, height: 0.04, start: 0.2, duration: 0.6}]
"""
RATE_ROW = "[0, 0, 0, 0, 0, 0, 5e4, 0, 0, 0, 0, 0]"
BODY_RATE_FEEDBACK = f"{{type: state_feedback, K: [{RATE_ROW}, {RATE_ROW}, {RATE_ROW}]}}"  # 50 kN·s/m on u̇, each gear
SKYHOOK = "{type: skyhook, c_sky: {nose: 7.6e4, main: 8.4e4}}"
COMPARED_CASES = [
    "{name: passive, gear: {type: passive}}",
    "{name: pid, gear: {type: pid}}",
    "{name: feedback_zero, gear: {type: state_feedback, K: zero}}",
    f"{{name: feedback, gear: {BODY_RATE_FEEDBACK}}}",
    f"{{name: sky, gear: {SKYHOOK}}}",
    "{name: sky_limited, gear: {type: skyhook, c_sky: 8e4, F_max: 5e3}}",
    "{name: feedback_sky, gear: {type: state_feedback, K: skyhook}}",
    "{name: lqr, gear: {type: lqr}}",
    "{name: mpc, gear: {type: mpc, horizon: 0.05}}",
]


def _write(tmp_path, text, name="study.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_the_gear_types_are_the_registry():
    assert GEAR_TYPES == tuple(LAWS)
    assert {"passive", "pid", "state_feedback"} <= set(LAWS)
    assert GEAR.fields["type"].options == tuple(LAWS)
    assert set(GEAR.variants) == {name for name, law in LAWS.items() if law.parameters}
    assert [name for name, law in LAWS.items() if not law.active] == ["passive"]
    assert [name for name, law in LAWS.items() if law.servo_gain_sweep] == ["pid"]


def test_unknown_type_lists_the_registered_ones(tmp_path, cli):
    code, _, err = cli("validate", _write(tmp_path, "kind: simulate\ngear: {type: h_infinity}\n"))
    assert code == 2
    assert f"gear.type: unknown value 'h_infinity' (allowed: {', '.join(LAWS)})" in err
    assert "passive, pid" in err and "state_feedback" in err


BAD = {  # study gear section -> (key, words of the message)
    "missing_K": ("{type: state_feedback}", "gear.K: ", "missing (required)"),
    "unknown_K_preset": ("{type: state_feedback, K: lqr}", "gear.K: ", "unknown value 'lqr' (allowed: zero"),
    "K_wrong_rows": ("{type: state_feedback, K: [[1, 2]]}", "gear.K: ", "expected 3 rows of 12 numbers"),
    "K_short_row": (f"{{type: state_feedback, K: [{RATE_ROW}, {RATE_ROW}, [1, 2]]}}",
                    "gear.K[2]: ", "expected a row of 12 numbers"),
    "K_not_a_number": (f"{{type: state_feedback, K: [{RATE_ROW}, [0,0,0,0,0,0,0,0,0,0,0,x], {RATE_ROW}]}}",
                       "gear.K[1][11]: ", "expected a number"),
    "K_bad_coupling": ("{type: state_feedback, K: zero, coupling: momentum}", "gear.coupling: ",
                       "unknown value 'momentum' (allowed: consistent, paper)"),
    "negative_c_sky": ("{type: skyhook, c_sky: {nose: -1.0, main: 8.4e4}}", "gear.c_sky.nose: ", "must be >= 0"),
    "negative_c_sky_scalar": ("{type: skyhook, c_sky: -5}", "gear.c_sky: ", "must be >= 0"),
    "missing_c_sky": ("{type: skyhook}", "gear.c_sky: ", "missing (required)"),
    "c_sky_bad_gears": ("{type: skyhook, c_sky: {nose: 1, left: 2}}", "gear.c_sky: ", "expected the keys nose and main"),
    "zero_force_limit": ("{type: skyhook, c_sky: 1e4, F_max: 0}", "gear.F_max: ", "must be > 0"),
    "negative_lag": ("{type: skyhook, c_sky: 1e4, tau_v: -0.001}", "gear.tau_v: ", "must be >= 0"),
    "skyhook_with_pid_keys": ("{type: skyhook, c_sky: 1e4, gains: zn_paper}", "gear.gains: ",
                              "unknown key (allowed: type, c_sky, F_max, tau_v, coupling)"),
    # a sampled law's control interval (the study's output_dt is 1 ms, its duration 10 s)
    "control_interval_not_a_multiple": ("{type: state_feedback, K: skyhook, control_interval: 0.0015}",
                                        "gear.control_interval: ",
                                        "the control interval 0.0015 s is not a multiple of the output step 0.001 s"),
    "control_interval_zero": ("{type: state_feedback, K: skyhook, control_interval: 0}", "gear.control_interval: ",
                              "must be > 0"),
    "control_interval_negative": ("{type: state_feedback, K: skyhook, control_interval: -0.004}",
                                  "gear.control_interval: ", "must be > 0"),
    "control_interval_beyond_the_run": ("{type: state_feedback, K: skyhook, control_interval: 12}",
                                        "gear.control_interval: ", "is longer than the run (10 s)"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_law_parameters_exit_2_naming_the_key(tmp_path, cli, case):
    gear, key, words = BAD[case]
    path = _write(tmp_path, f"kind: simulate\ngear: {gear}\n")
    code, out, err = cli("run", path, "--out", tmp_path / "out")
    assert code == 2, err
    assert f"{path}: {key}" in err and words in err, err
    assert not (tmp_path / "out").exists()  # nothing written


def test_control_interval_is_checked_against_each_compare_scenario(tmp_path, cli):
    path = _write(tmp_path, "kind: compare\ncases: [{name: k, gear: {type: state_feedback, K: skyhook, "
                            "control_interval: 0.004}}]\nscenarios: [{name: fine, runway: {type: paper_bumps}}, "
                            "{name: coarse, runway: {type: paper_bumps}, simulation: {output_dt: 0.0025}}]\n")
    code, _, err = cli("validate", path)
    assert code == 2 and "cases[0].gear.control_interval: the control interval 0.004 s is not a multiple of the " \
                         "output step 0.0025 s" in err, err


def test_a_sampled_case_runs_and_carries_its_discrete_verdict(tmp_path, cli):
    path = _write(tmp_path, "kind: simulate\nsimulation: {duration: 1.0}\ngear: {type: state_feedback, K: skyhook, "
                            "control_interval: 0.004}\nrunway: {type: bumps, bumps: [{position: 5, length: 2, "
                            "height: 0.01}]}\n")
    code, _, err = cli("run", path, "--out", tmp_path / "out")
    assert code == 0, err
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["solver"]["control_dt"] == 0.004 and metrics["solver"]["law_calls"] == 250
    linearised = metrics["stability"]["linearised"]
    assert linearised["control_interval"] == 0.004 and linearised["sampled_map"] is True
    assert metrics["stability"]["stable"] and metrics["gear"]["control_interval"] == 0.004
    forces = np.loadtxt(tmp_path / "out" / "timeseries.csv", delimiter=",", skiprows=1,
                        usecols=[16])  # force_nose: held, so constant over each 4-sample interval
    assert np.all(forces[:-1].reshape(-1, 4) == forces[:-1].reshape(-1, 4)[:, :1])


def test_a_sweep_needs_a_law_that_has_one(tmp_path, cli):
    path = _write(tmp_path, f"kind: compare\ncases: [{{name: k, gear: {BODY_RATE_FEEDBACK}}}]\n"
                            "servo_gain_sweep: {enabled: true}\n")
    code, _, err = cli("validate", path)
    assert code == 2 and "servo_gain_sweep.case: needs a pid case (pid cases: none)" in err


def test_build_gear_dispatches_through_the_registry(fokker):
    checker = Checker("inline")
    section = GEAR.check(checker, "gear", load_yaml(BODY_RATE_FEEDBACK))
    model = build_gear(section, fokker, checker)
    assert model.system.name == "state_feedback_consistent" and model.linear and is_active(model.description)
    assert model.law is LAWS["state_feedback"] and model.system.parameter_value(model.parameters, "K_nose_bounce_rate") == 5e4
    passive = build_gear(GEAR.check(checker, "gear", {"type": "passive"}), fokker, checker)
    assert not is_active(passive.description) and passive.linear and passive.law is LAWS["passive"]
    pid = build_gear(GEAR.check(checker, "gear", {"type": "pid"}), fokker, checker)
    assert pid.system.name == "pid_consistent_lag" and not pid.linear and pid.description["type"] == "pid"
    assert time_constants(section) == []
    assert time_constants(GEAR.check(checker, "gear", {"type": "pid"})) == [("gear.actuator.tau_v", 0.004),
                                                                           ("gear.derivative_filter", 0.002)]
    assert not checker.errors


def test_build_gear_builds_the_skyhook_structures(fokker):
    checker = Checker("inline")
    section = GEAR.check(checker, "gear", load_yaml(SKYHOOK))
    model = build_gear(section, fokker, checker)
    assert model.system.name == "skyhook_consistent_lag_linear" and model.linear and is_active(model.description)
    np.testing.assert_array_equal([model.system.parameter_value(model.parameters, f"c_sky_{g}") for g in GEARS],
                                  [7.6e4, 8.4e4, 8.4e4])
    assert model.description["force_lag_s"] == 0.004 and model.law is LAWS["skyhook"]
    limited = build_gear(GEAR.check(checker, "gear", {"type": "skyhook", "c_sky": 1e4, "F_max": {"nose": 5e3, "main": 9e3},
                                                      "tau_v": 0}), fokker, checker)
    assert limited.system.name == "skyhook_consistent_nolag_limited" and not limited.linear
    np.testing.assert_array_equal([limited.system.parameter_value(limited.parameters, f"force_limit_{g}") for g in GEARS],
                                  [5e3, 9e3, 9e3])
    assert time_constants(section) == [("gear.tau_v", 0.004)]
    assert not checker.errors


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    folder = tmp_path_factory.mktemp("laws_compare")
    cases = "".join(f"  - {case}\n" for case in COMPARED_CASES)
    path = _write(folder, f"kind: compare\n{TINY}cases:\n{cases}")
    assert main(["run", str(path), "--out", str(folder / "out"), "--quiet"]) == 0
    return folder / "out", json.loads((folder / "out" / "metrics.json").read_text())


def test_compare_runs_every_registered_law_side_by_side(compared):
    out, metrics = compared
    names = list(metrics["cases"])
    assert sorted(p.name for p in (out / "cases").iterdir()) == sorted(names)
    assert {metrics["cases"][n]["gear"]["type"] for n in names} == set(LAWS)
    acc = metrics["scenarios"]["main"]["comparison"]["windows"]["nose"]["bounce_acc_p2p"]
    assert abs(acc["feedback_zero"]["change_pct"]) < 1e-9  # K = 0 is the passive gear
    assert acc["feedback"]["change_pct"] < -1  # damping the bounce rate acts
    active = [n for n in names if n != "passive"]
    for name in active:
        assert "stability" in metrics["cases"][name]
    report = (out / "report.md").read_text()
    assert all(f"| {name} |" in report for name in names)
    assert "3 nonzero of 36" in report and "preset `zero`" in report
    stability = report.split("### Stability", 1)[1].split("###", 1)[0]
    assert all(f"| {name} |" in stability for name in active) and "| passive |" not in stability
    assert check_report(report) >= 5


def test_compare_runs_the_skyhook_beside_passive_and_pid(compared):
    out, metrics = compared
    acc = metrics["scenarios"]["main"]["comparison"]["windows"]["nose"]["bounce_acc_p2p"]
    assert acc["sky"]["change_pct"] < -10  # the sky-hook acts (and damps the body)
    assert metrics["cases"]["sky_limited"]["peaks"]["force_abs_max"]["nose"] <= 5e3 * (1 + 1e-9)
    assert metrics["cases"]["sky"]["gear"]["linear"] and not metrics["cases"]["sky_limited"]["gear"]["linear"]
    assert metrics["cases"]["sky"]["stability"]["linearised"]["neutral_integral_modes"] == 0
    assert "7.6e+04 / 8.4e+04" in (out / "report.md").read_text()


def test_compare_state_feedback_preset_skyhook_is_near_the_lagged_skyhook(compared):
    """K = skyhook (no lag) is the ideal sky-hook at its design damping: near the lagged one."""
    out, metrics = compared
    acc = metrics["scenarios"]["main"]["comparison"]["windows"]["nose"]["bounce_acc_p2p"]
    assert acc["feedback_sky"]["change_pct"] == pytest.approx(acc["sky"]["change_pct"], abs=3.0)
    assert "preset `skyhook`" in (out / "report.md").read_text()


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """simulate, 1 s, one run per registered active law (its first case of COMPARED_CASES)."""
    folder = tmp_path_factory.mktemp("laws_simulate")
    outs = {}
    for case in COMPARED_CASES:
        gear = load_yaml(case)["gear"]
        if gear["type"] in outs or not LAWS[gear["type"]].active:
            continue
        text = case.split("gear: ", 1)[1][:-1]  # the gear mapping as written
        path = _write(folder, f"kind: simulate\n{TINY}gear: {text}\n", f"{gear['type']}.yaml")
        assert main(["run", str(path), "--out", str(folder / gear["type"]), "--quiet"]) == 0
        outs[gear["type"]] = folder / gear["type"]
    return outs


@pytest.mark.slow  # its fixture runs and reports every active law (≈ 14 s)
def test_every_active_law_runs_in_simulate_and_its_report_renders(simulated):
    assert set(simulated) == {name for name, law in LAWS.items() if law.active}
    for name, out in simulated.items():
        metrics = json.loads((out / "metrics.json").read_text())
        assert metrics["gear"]["type"] == name and "spectral_abscissa" in metrics["stability"]
        report = (out / "report.md").read_text()
        assert f"gear `{name}`" in report and "## Stability" in report and f"| {name} |" in report
        assert check_report(report) >= 5


@pytest.mark.slow  # the same fixture as the test above
def test_skyhook_simulate_record_and_verdict(simulated):
    out = simulated["skyhook"]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["gear"]["linear"] is True and metrics["gear"]["c_sky"] == {"nose": 7.6e4, "left": 8.4e4, "right": 8.4e4}
    stability = metrics["stability"]
    assert stability["linearised"]["neutral_integral_modes"] == 0 and stability["describing_function"] == []
    assert stability["spectral_abscissa"] < 0
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert {"attachment_velocity_left", "force_cmd_left", "force_left"} <= set(header)


def test_the_paper_comparison_takes_any_active_law():
    """Tables 4 and 6 rebuilt list every active case (any registered law but the passive gear)
    beside the passive one, whatever its type, and its report table renders."""
    gears = {name: {"type": name} for name in LAWS}
    windows = {w: {"bounce_acc_p2p": 1.0, "bounce_p2p": 0.01, "settling_time": 2.0} for w in ("nose", "right", "left")}
    per_case = {name: {"windows": {w: {k: v * (1 - 0.1 * i) for k, v in q.items()} for w, q in windows.items()}}
                for i, name in enumerate(gears)}
    scenario = SimpleNamespace(is_paper_bumps=lambda: True, is_paper_random=lambda: False)
    rep = reproduction_side_by_side(scenario, per_case, gears, "passive")
    active = [name for name in LAWS if name != "passive"]
    assert rep["passive_case"] == "passive" and rep["active_cases"] == active
    last = active[-1]
    assert rep["claims"][last]["acceleration_p2p_change_pct"] == pytest.approx(-10.0 * len(active))
    text = "\n".join(reproduction_tables(rep, {last: {"accepted": True, "reasons": []}}))
    assert all(f"model {name}" in text for name in active) and check_report(text) == 2


def test_cases_table_columns_come_from_each_law(fokker):
    checker = Checker("inline")
    cases = {name: build_gear(GEAR.check(checker, "gear", section), fokker, checker).description
             for name, section in (("p", {"type": "passive"}), ("k", load_yaml(BODY_RATE_FEEDBACK)))}
    lines = cases_table(cases)
    assert lines[0].splitlines()[0] == "| case | gear | K | coupling |"
    assert "| p | passive | – | – |" in lines[0]
    assert "| k | state_feedback | 3 nonzero of 36, largest entry 5e+04 | consistent |" in lines[0]


def test_shipped_skyhook_study_uses_the_design_damping():
    """studies/skyhook_bumps.yaml compares passive, pid and the sky-hook on the paper's bumps, with
    c_sky the ζ = 0.7 design (models.controllers.skyhook.design_damping) to two figures."""
    study = load_study(ROOT / "studies" / "skyhook_bumps.yaml")
    types = [c["gear"]["type"] for c in study.data["cases"]]
    assert types[:3] == ["passive", "pid", "skyhook"] and study.data["kind"] == "compare"
    assert study.data["runway"]["type"] == "paper_bumps" and study.grid.duration == 10.0
    design = design_damping(study.parameters, 0.7)
    for case in study.data["cases"]:
        if case["gear"]["type"] == "skyhook":
            c = case["gear"]["c_sky"]
            np.testing.assert_allclose([c["nose"], c["main"]], design[:2], rtol=0.01)
