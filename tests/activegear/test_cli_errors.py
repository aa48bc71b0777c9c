"""Invalid input (docs/study_format.md): exit code 2, one stderr line per error in the form
`error: <file or --set>: <dotted.key>: <problem>`, never a traceback, nothing written to --out."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from activegear.cli import main
from activegear.schema import load_yaml

STUDIES = Path(__file__).resolve().parents[2] / "studies"
BUMP_STUDY = STUDIES / "paper_bump_passive.yaml"
RANDOM_STUDY = STUDIES / "paper_random_passive.yaml"

FILE = object()  # placeholder for the study file's path in the expected lines

VALID = "kind: simulate\n"  # every other key has a default: the paper bump case

# id -> (study text (None: no file), data files {name: text}, --set arguments,
#        expected lines [(origin, head, fragment)]: a line starting `error: <origin>: <head>`, containing fragment)
CASES = {
    "yaml_syntax": (
        "kind: simulate\nsimulation:\n  duration: 10\n   output_dt: 0.1\n", {}, [],
        [(FILE, "line 4, column 13: ", "invalid YAML")]),
    "not_utf8": (
        b"kind: simulate\nname: caf\xe9\n", {}, [],
        [(FILE, "cannot read study file", "UTF-8")]),
    "unsafe_name": (
        "kind: simulate\nname: ../elsewhere\n", {}, [],
        [(FILE, "name: ", "must be a plain folder name")]),
    "unknown_top_level_key": (
        "kind: simulate\nfoo: 1\n", {}, [],
        [(FILE, "foo: ", "unknown key (allowed: name, kind, description, aircraft, runway, simulation")]),
    "unknown_nested_key": (
        "kind: simulate\nsimulation:\n  dt: 0.001\n", {}, [],
        [(FILE, "simulation.dt: ", "unknown key (allowed: duration, output_dt, integrator")]),
    "wrong_type": (
        'kind: simulate\nsimulation:\n  duration: "ten"\n', {}, [],
        [(FILE, "simulation.duration: ", "expected a number > 0 s, got a string 'ten'")]),
    "unknown_preset": (
        "kind: simulate\naircraft:\n  preset: boeing_747\n", {}, [],
        [(FILE, "aircraft.preset: ", "unknown value 'boeing_747' (allowed: fokker_paper)")]),
    "negative_mass": (
        "kind: simulate\naircraft:\n  overrides: {M: -1}\n", {}, [],
        [(FILE, "aircraft.overrides.M: ", "> 0")]),
    "zero_mass": (
        "kind: simulate\naircraft:\n  overrides: {M: 0}\n", {}, [],
        [(FILE, "aircraft.overrides.M: ", "> 0")]),
    "unknown_gain_preset": (
        "kind: simulate\ngear: {type: pid, gains: zn_fast}\n", {}, [],
        [(FILE, "gear.gains: ", "unknown value 'zn_fast' (allowed: zn_paper, zn_paper_pi, zn_paper_p")]),
    "infinite_gain": (  # negative gains are allowed (a negative damper or spring; the verdict judges them)
        "kind: simulate\ngear: {type: pid, gains: {nose: {kp: 0.1}, main: {kp: -.inf}}}\n", {}, [],
        [(FILE, "gear.gains.main.kp: ", "must be finite")]),
    "gains_bad_keys": (
        "kind: simulate\ngear: {type: pid, gains: {front: {kp: 0.1}}}\n", {}, [],
        [(FILE, "gear.gains: ", "expected the keys nose and main, or nose, left and right")]),
    "missing_servo_data": (
        "kind: simulate\ngear: {type: pid, actuator: {ka: 2.0e9}}\n", {}, [],
        [(FILE, "gear.actuator.w: ", "missing servo data")]),
    "servo_gain_and_physical_set": (
        "kind: simulate\ngear: {type: pid, actuator: {G: 1.0e4, ka: 2.0e9, w: 1.0e-5}}\n", {}, [],
        [(FILE, "gear.actuator.G: ", "give either G or the physical set")]),
    "valve_limit_zero": (
        "kind: simulate\ngear: {type: pid, actuator: {l_max: 0}}\n", {}, [],
        [(FILE, "gear.actuator.l_max: ", "must be > 0")]),
    "valve_limit_negative_per_gear": (
        "kind: simulate\ngear: {type: pid, actuator: {l_max: {nose: 1, main: -2}}}\n", {}, [],
        [(FILE, "gear.actuator.l_max.main: ", "must be > 0")]),
    "force_limit_zero": (
        "kind: simulate\ngear: {type: pid, actuator: {F_max: 0}}\n", {}, [],
        [(FILE, "gear.actuator.F_max: ", "must be > 0")]),
    "bad_valve_sign": (
        "kind: simulate\ngear: {type: pid, actuator: {valve_sign: 2}}\n", {}, [],
        [(FILE, "gear.actuator.valve_sign: ", "unknown value 2 (allowed: 1, -1)")]),
    "zn_tune_on_passive_gear": (
        "kind: zn_tune\ngear: {type: passive}\n", {}, [],
        [(FILE, "gear.type: ", "zn_tune needs an active gear (type: pid)")]),
    "pid_key_on_passive_gear": (
        "kind: simulate\ngear: {type: passive, gains: zn_paper}\n", {}, [],
        [(FILE, "gear.gains: ", "unknown key (allowed: type)")]),
    "compare_duplicate_case": (
        "kind: compare\ncases: [{name: a, gear: {type: passive}}, {name: a, gear: {type: passive}}]\n", {}, [],
        [(FILE, "cases[0].name: ", "duplicate case name 'a'")]),
    "compare_no_cases": (
        "kind: compare\ncases: []\n", {}, [],
        [(FILE, "cases: ", "needs at least 1 item(s)")]),
    "compare_unknown_reference": (
        "kind: compare\ncases: [{name: a, gear: {type: passive}}]\nreference_case: b\n", {}, [],
        [(FILE, "reference_case: ", "unknown case 'b' (allowed: a)")]),
    "compare_scenario_bad_runway": (
        "kind: compare\ncases: [{name: a, gear: {type: passive}}]\n"
        "scenarios: [{name: s, runway: {type: random, class: Z}}]\n", {}, [],
        [(FILE, "scenarios[0].runway.class: ", "unknown value 'Z'")]),
    "compare_sweep_without_pid": (
        "kind: compare\ncases: [{name: a, gear: {type: passive}}]\nservo_gain_sweep: {enabled: true}\n", {}, [],
        [(FILE, "servo_gain_sweep.case: ", "needs a pid case")]),
    "optimize_pid_on_passive_gear": (
        "kind: optimize_pid\ngear: {type: passive}\n", {}, [],
        [(FILE, "gear.type: ", "optimize_pid needs an active gear (type: pid)")]),
    "optimize_pid_unknown_start": (
        "kind: optimize_pid\ngear: {type: pid}\noptimize: {starts: [best]}\n", {}, [],
        [(FILE, "optimize.starts[0]: ", "unknown value 'best' (allowed: zn_paper, zn_paper_pi, zn_paper_p, zn_model)")]),
    "optimize_gains_unknown_metric": (
        "kind: optimize_gains\ngear: {type: pid}\noptimize: {objective: {comfort: 1.0}}\n", {}, [],
        [(FILE, "optimize.objective.comfort: ", "unknown metric (allowed: a_w_z, a_w_pitch")]),
    "optimize_gains_all_weights_zero": (
        "kind: optimize_gains\ngear: {type: pid}\noptimize: {objective: {a_w_z: 0, force_rms: 0}}\n", {}, [],
        [(FILE, "optimize.objective: ", "all weights are zero")]),
    "optimize_gains_negative_weight": (
        "kind: optimize_gains\ngear: {type: pid}\noptimize: {objective: {a_w_z: -1}}\n", {}, [],
        [(FILE, "optimize.objective.a_w_z: ", "weight must be a number >= 0")]),
    "optimize_gains_bounds_reversed": (
        "kind: optimize_gains\ngear: {type: pid}\noptimize: {bounds: {kp_main: [2.0, 1.0]}}\n", {}, [],
        [(FILE, "optimize.bounds.kp_main: ", "lower bound 2 is above the upper bound 1")]),
    "optimize_gains_unknown_decision": (
        "kind: optimize_gains\ngear: {type: pid}\noptimize: {bounds: {kq_main: [0, 1]}}\n", {}, [],
        [(FILE, "optimize.bounds.kq_main: ", "unknown decision (allowed: kp_nose, kp_main, ki_nose")]),
    "optimize_gains_nothing_to_tune": (
        "kind: optimize_gains\ngear: {type: passive}\n", {}, [],
        [(FILE, "gear.type: ", "gear type 'passive' has no tunable parameters")]),
    "optimize_gains_unknown_constraint": (
        "kind: optimize_gains\ngear: {type: pid}\noptimize: {constraints: {lift: 1}}\n", {}, [],
        [(FILE, "optimize.constraints.lift: ", "unknown key (allowed: stroke, tyre_contact")]),
    "optimize_gains_zn_start_on_skyhook": (
        "kind: optimize_gains\ngear: {type: skyhook, c_sky: 1.0e4}\noptimize: {starts: [zn_paper]}\n", {}, [],
        [(FILE, "optimize.starts[0]: ", "zn_paper needs a PID gear")]),
    "optimize_gains_seeds_on_bumps": (
        "kind: optimize_gains\ngear: {type: pid}\noptimize: {seeds: [1, 2]}\n", {}, [],
        [(FILE, "optimize.seeds: ", "seeds need a random runway")]),
    "optimize_design_without_bounds": (
        "kind: optimize_design\ngear: {type: passive}\n", {}, [],
        [(FILE, "optimize.bounds: ", "name at least one design parameter")]),
    "optimize_design_unknown_parameter": (
        "kind: optimize_design\ngear: {type: passive}\noptimize: {bounds: {kz_main: [1, 2]}}\n", {}, [],
        [(FILE, "optimize.bounds.kz_main: ", "unknown decision")]),
    "optimize_design_nonpositive_bound": (
        "kind: optimize_design\ngear: {type: passive}\noptimize: {bounds: {cs_main: [0, 2.0e5]}}\n", {}, [],
        [(FILE, "optimize.bounds.cs_main: ", "lower bound must be > 0")]),
    "optimize_design_strut_bottomed_out": (
        "kind: optimize_design\ngear: {type: passive}\noptimize: {bounds: {ks_main: [1.0e5, 1.0e6]}}\n", {}, [],
        [(FILE, "optimize.bounds.ks_main: ", "lets the left strut bottom out under its static load")]),
    "compare_bound_unknown_scenario": (
        "kind: compare\ncases: [{name: a, gear: {type: passive}}]\noptimal_control: {enabled: true, scenario: z}\n",
        {}, [], [(FILE, "optimal_control.scenario: ", "unknown scenario 'z' (allowed: main)")]),
    "mpc_horizon_zero": (
        "kind: simulate\ngear: {type: mpc, horizon: 0}\n", {}, [], [(FILE, "gear.horizon: ", "> 0 s")]),
    "mpc_horizon_not_whole": (
        "kind: simulate\ngear: {type: mpc, horizon: 0.105}\n", {}, [],
        [(FILE, "gear.horizon: ", "must be a whole number ≥ 1 of control intervals (0.01 s)")]),
    "mpc_interval_not_output_multiple": (
        "kind: simulate\ngear: {type: mpc, control_interval: 0.0105, sample_dt: 0.0015, horizon: 0.105}\n", {}, [],
        [(FILE, "gear.control_interval: ", "output step")]),
    "mpc_sample_not_dividing": (
        "kind: simulate\ngear: {type: mpc, sample_dt: 0.003}\n", {}, [],
        [(FILE, "gear.sample_dt: ", "must divide the control interval 0.01 s")]),
    "mpc_unknown_solver": (
        "kind: simulate\ngear: {type: mpc, solver: gurobi}\n", {}, [],
        [(FILE, "gear.solver: ", "unknown value 'gurobi' (allowed: hpipm, osqp, qpoases)")]),
    "mpc_negative_weight": (
        "kind: simulate\ngear: {type: mpc, weight_pitch: -1}\n", {}, [], [(FILE, "gear.weight_pitch: ", ">= 0")]),
    "mpc_zero_force_weight": (
        "kind: simulate\ngear: {type: lqr, weight_force: 0}\n", {}, [], [(FILE, "gear.weight_force: ", "> 0")]),
    "mpc_zero_force_limit": (
        "kind: simulate\ngear: {type: mpc, force_limit: {nose: 0, main: 1e4}}\n", {}, [],
        [(FILE, "gear.force_limit.nose: ", "> 0")]),
    "mpc_negative_rate_limit": (
        "kind: simulate\ngear: {type: mpc, force_rate_limit: -5}\n", {}, [],
        [(FILE, "gear.force_rate_limit: ", "> 0")]),
    "mpc_wheelbase_on_paper_bumps": (
        "kind: simulate\ngear: {type: mpc, preview: wheelbase}\n", {}, [],
        [(FILE, "gear.preview: ", "`wheelbase` needs a runway along a track")]),
    "mpc_in_compare_case": (
        "kind: compare\ncases: [{name: a, gear: {type: passive}}, {name: m, gear: {type: mpc, horizon: -1}}]\n",
        {}, [], [(FILE, "cases[1].gear.horizon: ", "> 0")]),
    "covariance_outside_simulate": (
        "kind: compare\ncases: [{name: a, gear: {type: passive}}]\n"
        "runway: {type: random, class: E, analysis: covariance}\n", {}, [],
        [(FILE, "runway.analysis: ", "`covariance` is the simulate kind's analysis")]),
    "unknown_bump_gear": (
        "kind: simulate\nrunway:\n  type: paper_bumps\n"
        "  bumps: [{gear: tail, height: 0.04, start: 0.2, duration: 0.8}]\n", {}, [],
        [(FILE, "runway.bumps[0].gear: ", "unknown value 'tail' (allowed: nose, left, right)")]),
    "zero_duration": (
        "kind: simulate\nsimulation: {duration: 0}\n", {}, [],
        [(FILE, "simulation.duration: ", "must be > 0 s")]),
    "negative_duration": (
        "kind: simulate\nsimulation: {duration: -1}\n", {}, [],
        [(FILE, "simulation.duration: ", "must be > 0 s")]),
    "zero_output_dt": (
        "kind: simulate\nsimulation: {output_dt: 0}\n", {}, [],
        [(FILE, "simulation.output_dt: ", "must be > 0 s")]),
    "negative_output_dt": (
        "kind: simulate\nsimulation: {output_dt: -0.001}\n", {}, [],
        [(FILE, "simulation.output_dt: ", "must be > 0 s")]),
    "output_dt_above_duration": (
        "kind: simulate\nsimulation: {duration: 10, output_dt: 20}\n", {}, [],
        [(FILE, "simulation.output_dt: ", "must be <= simulation.duration")]),
    "output_dt_not_dividing_duration": (
        "kind: simulate\nsimulation: {duration: 10, output_dt: 0.003}\n", {}, [],
        [(FILE, "simulation.output_dt: ", "whole samples")]),
    "bump_after_end": (
        "kind: simulate\nrunway:\n  type: paper_bumps\n"
        "  bumps: [{gear: nose, height: 0.04, start: 12.0, duration: 0.8}]\n", {}, [],
        [(FILE, "runway.bumps[0].start: ", "after the end of the run (10 s)")]),
    "bump_at_end": (
        "kind: simulate\nrunway:\n  type: paper_bumps\n"
        "  bumps: [{gear: nose, height: 0.04, start: 10.0, duration: 0.8}]\n", {}, [],
        [(FILE, "runway.bumps[0].start: ", "after the end of the run")]),
    "missing_profile_file": (
        "kind: simulate\nrunway: {type: profile, file: nope.csv}\n", {}, [],
        [(FILE, "runway.file: ", "not found")]),
    "profile_bad_header": (
        "kind: simulate\nrunway: {type: profile, file: profile.csv}\n",
        {"profile.csv": "distance,height\n0,0\n100,0.01\n"}, [],
        [(FILE, "runway.file: ", "header must be 'distance_m, elevation_m'")]),
    "profile_non_numeric_row": (
        "kind: simulate\nrunway: {type: profile, file: profile.csv}\n",
        {"profile.csv": "distance_m,elevation_m\n0,0\n100,abc\n200,0\n"}, [],
        [(FILE, "runway.file: ", "line 3: expected two numbers")]),
    "profile_non_increasing_distance": (
        "kind: simulate\nrunway: {type: profile, file: profile.csv}\n",
        {"profile.csv": "distance_m,elevation_m\n0,0\n100,0\n50,0\n"}, [],
        [(FILE, "runway.file: ", "strictly increasing")]),
    "unknown_runway_type": (
        "kind: simulate\nrunway: {type: bumpy}\n", {}, [],
        [(FILE, "runway.type: ", "unknown value 'bumpy' (allowed: paper_bumps, bumps, random, iso8608, profile)")]),
    "runway_type_not_a_scalar": (
        "kind: simulate\nrunway: {type: [paper_bumps]}\n", {}, [],
        [(FILE, "runway.type: ", "unknown value ['paper_bumps'] (allowed: paper_bumps,")]),
    "unknown_kind": (
        "kind: simulatte\n", {}, [],
        [(FILE, "kind: ", "unknown value 'simulatte' (allowed: simulate")]),
    "kind_not_a_scalar": (
        "kind: [simulate]\n", {}, [],
        [(FILE, "kind: ", "unknown value ['simulate'] (allowed: simulate")]),
    "missing_kind": (
        "description: no kind\n", {}, [],
        [(FILE, "kind: ", "missing (required)")]),
    "seeds_on_a_deterministic_runway": (
        "kind: simulate\nvariability: {seeds: 3}\n", {}, [],
        [(FILE, "variability.seeds: ", "only random and iso8608 runways have seeds")]),
    "missing_study_file": (
        None, {}, [],
        [(FILE, "cannot read study file", "No such file")]),
    "set_unknown_parameter": (
        VALID, {}, ["aircraft.overrides.kz=1"],
        [("--set", "aircraft.overrides.kz: ", "unknown parameter (allowed: M,")]),
    "set_unknown_top_level_key": (
        VALID, {}, ["foo=1"],
        [("--set", "foo: ", "unknown key (allowed: name, kind,")]),
    "set_unknown_nested_key": (
        VALID, {}, ["simulation.dt=0.01"],
        [("--set", "simulation.dt: ", "unknown key (allowed: duration,")]),
    "set_malformed": (
        VALID, {}, ["runway.seed"],
        [("--set", "runway.seed: ", "expected KEY=VALUE, got no '='")]),
    "set_malformed_key": (
        VALID, {}, ["runway..seed=7"],
        [("--set", "'runway..seed=7': ", "expected KEY=VALUE with a dotted KEY")]),
    "set_bad_value": (
        VALID, {}, ["simulation.duration=0"],
        [("--set", "simulation.duration: ", "must be > 0 s")]),
    "set_unreadable_value": (
        VALID, {}, ["runway.speed=[1"],
        [("--set", "runway.speed: ", "cannot read '[1' as a YAML value")]),
    "set_into_a_scalar": (
        VALID, {}, ["kind.name=x"],
        [("--set", "kind: ", "is not a mapping")]),
    "set_into_an_unknown_gain_preset": (
        "kind: simulate\ngear: {type: pid, gains: zn_fast}\n", {}, ["gear.gains.nose.kp=1"],
        [("--set", "gear.gains: ", "is 'zn_fast', not a mapping: cannot set gear.gains.nose.kp")]),
    "duplicate_key": (
        "kind: simulate\nrunway:\n  type: random\n  seed: 1\n  seed: 2\n", {}, [],
        [(FILE, "line 5, column 3: ", "invalid YAML (duplicate key 'seed' (first at line 4))")]),
    "duplicate_top_level_key": (
        "kind: simulate\nname: a\nkind: compare\n", {}, [],
        [(FILE, "line 3, column 1: ", "duplicate key 'kind' (first at line 1)")]),
    "alias_bomb": (
        "kind: simulate\na: &a [x, x, x, x, x, x, x, x, x, x]\n"
        + "".join(f"{c}: &{c} [{', '.join([f'*{p}'] * 10)}]\n" for p, c in zip("abcdefg", "bcdefgh"))
        + "description: *h\n", {}, [],
        [(FILE, "invalid YAML", "more than 1,000,000 values once its aliases are expanded")]),
    "long_value": (
        "kind: simulate\nsimulation: {integrator: " + "x" * 100_000 + "}\n", {}, [],
        [(FILE, "simulation.integrator: ", "unknown value 'xxx")]),
    "integer_too_long_for_python": (
        "kind: simulate\nrunway: {type: random, seed: " + "9" * 5000 + "}\n", {}, [],
        [(FILE, "line 2, column 30: ", "invalid YAML (an integer of 5000 characters is too long)")]),
    "integer_beyond_any_float": (
        "kind: simulate\nsimulation: {duration: 1" + "0" * 400 + "}\n", {}, [],
        [(FILE, "simulation.duration: ", "must be finite, got an integer of 401 digits")]),
    "window_beyond_any_float": (
        "kind: simulate\nwindows: {a: [0, 1" + "0" * 400 + "]}\n", {}, [],
        [(FILE, "windows.a: ", "got an integer beyond any float")]),
    "invalid_date": (
        "kind: simulate\ndescription: 2024-13-45\n", {}, [],
        [(FILE, "invalid YAML ", "cannot read a value: month must be in 1..12")]),
    "study_file_too_big": (
        "kind: simulate\n" + "# padding\n" * 110_000, {}, [],
        [(FILE, "the study file is larger than 1024 KiB", "")]),
    "several_errors": (
        "kind: simulate\n"
        "foo: 1\n"
        "aircraft:\n  overrides: {M: -1}\n"
        "runway:\n  bumps: [{gear: tail, height: 0.04, start: 0.2, duration: 0.8}]\n"
        "simulation:\n  duration: ten\n  dt: 0.001\n",
        {}, ["aircraft.overrides.kz=1"],
        [(FILE, "foo: ", "unknown key"),
         (FILE, "aircraft.overrides.M: ", "> 0"),
         ("--set", "aircraft.overrides.kz: ", "unknown parameter"),
         (FILE, "runway.bumps[0].gear: ", "unknown value 'tail'"),
         (FILE, "simulation.duration: ", "expected a number"),
         (FILE, "simulation.dt: ", "unknown key")]),
    "several_errors_after_the_schema": (
        "kind: simulate\n"
        "aircraft:\n  overrides: {M: 0}\n"
        "simulation: {output_dt: 20}\n", {}, [],
        [(FILE, "aircraft.overrides.M: ", "> 0"),
         (FILE, "simulation.output_dt: ", "must be <= simulation.duration")]),
}


def make_case(tmp_path: Path, name: str):
    """Write the case's files; returns (study path, --set arguments, expected lines with FILE filled in)."""
    text, files, sets, expected = CASES[name]
    study = tmp_path / "study.yaml"
    if isinstance(text, bytes):
        study.write_bytes(text)
    elif text is not None:
        study.write_text(text)
    for file_name, content in files.items():
        (tmp_path / file_name).write_text(content)
    expected = [(str(study) if origin is FILE else origin, head, fragment) for origin, head, fragment in expected]
    return study, [arg for s in sets for arg in ("--set", s)], expected


def assert_invalid(code: int, stdout: str, stderr: str, out: Path, expected) -> None:
    assert code == 2, stderr
    assert "Traceback" not in stderr
    assert stdout == ""
    lines = stderr.splitlines()
    assert all(len(line) < 400 for line in lines), "an error line embeds a long value"
    assert lines and all(line.startswith("error: ") for line in lines), stderr
    assert len(lines) == len(expected), stderr  # one line per error, every error of the file
    for origin, head, fragment in expected:
        prefix = f"error: {origin}: {head}"
        assert any(line.startswith(prefix) and fragment in line for line in lines), \
            f"no line starting {prefix!r} containing {fragment!r} in:\n{stderr}"
    assert not out.exists(), "invalid input must write nothing to --out"


@pytest.mark.parametrize("name", list(CASES))
def test_run_rejects_invalid_input(cli, tmp_path, name):
    study, sets, expected = make_case(tmp_path, name)
    out = tmp_path / "out"
    code, stdout, stderr = cli("run", study, "--out", out, "--quiet", *sets)
    assert_invalid(code, stdout, stderr, out, expected)


@pytest.mark.parametrize("name", ["yaml_syntax", "negative_mass", "profile_bad_header", "set_unknown_parameter",
                                  "several_errors"])
def test_validate_rejects_invalid_input(cli, tmp_path, name):
    study, sets, expected = make_case(tmp_path, name)
    code, stdout, stderr = cli("validate", study, *sets)
    assert_invalid(code, stdout, stderr, tmp_path / "out", expected)


def _console_script() -> list[str]:
    script = Path(sys.executable).with_name("activegear")
    if not script.exists():
        pytest.skip(f"console script not installed next to {sys.executable}")
    return [str(script)]


@pytest.mark.parametrize("name, command", [
    ("yaml_syntax", "module"),
    ("unknown_nested_key", "module"),
    ("set_unknown_parameter", "script"),
    ("missing_profile_file", "script"),
])
@pytest.mark.slow
def test_invalid_input_in_a_real_process(tmp_path, name, command):
    """The same checks through a real interpreter: nothing but the error lines reaches stderr."""
    study, sets, expected = make_case(tmp_path, name)
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "activegear.cli"] if command == "module" else _console_script()
    env = {k: v for k, v in os.environ.items() if k != "ACTIVEGEAR_DEBUG"}
    proc = subprocess.run(argv + ["run", str(study), "--out", str(out), *sets], capture_output=True, text=True,
                          cwd=tmp_path, env=env, timeout=120)
    assert_invalid(proc.returncode, proc.stdout, proc.stderr, out, expected)


def test_usage_error_is_one_line_and_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and len(err.splitlines()) == 1 and "study" in err


@pytest.mark.parametrize("study", sorted({BUMP_STUDY, RANDOM_STUDY, *STUDIES.glob("*.yaml")}), ids=lambda p: p.stem)
def test_validate_shipped_study(cli, study):
    code, stdout, stderr = cli("validate", study)
    assert code == 0, stderr
    assert stdout == f"ok: {study} ({load_yaml(study.read_text())['kind']})\n"
    assert stderr == ""


@pytest.mark.parametrize("study", [BUMP_STUDY, RANDOM_STUDY], ids=lambda p: p.stem)
def test_validate_paper_study_is_simulate(cli, study):
    assert cli("validate", study)[:2] == (0, f"ok: {study} (simulate)\n")


def test_validate_writes_nothing(cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    shutil.copy(BUMP_STUDY, tmp_path / "study.yaml")
    code, stdout, _ = cli("validate", "study.yaml", "--set", "simulation.integrator=fixed")
    assert code == 0 and stdout == "ok: study.yaml (simulate)\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study.yaml"]


def test_set_value_as_exponent_float(cli, tmp_path):
    """docs/study_format.md's own example `--set aircraft.overrides.ks2=4.5e5` (YAML 1.1 would read a string)."""
    study = tmp_path / "study.yaml"
    study.write_text("kind: simulate\naircraft:\n  overrides: {cs2: 5e5}\n")
    code, stdout, stderr = cli("validate", study, "--set", "aircraft.overrides.ks2=4.5e5")
    assert code == 0, stderr


# --- validate several files (issue 8, item 9) --------------------------------------------------

def test_validate_several_files(cli, tmp_path):
    good, bad, worse = tmp_path / "good.yaml", tmp_path / "bad.yaml", tmp_path / "worse.yaml"
    good.write_text(VALID)
    bad.write_text("kind: simulate\nfoo: 1\n")
    worse.write_text("kind: simulate\nfoo: 1\nsimulation: {duration: 0}\n")
    code, stdout, stderr = cli("validate", good, bad, BUMP_STUDY, worse, tmp_path / "missing.yaml")
    assert code == 2
    assert stdout == f"ok: {good} (simulate)\nok: {BUMP_STUDY} (simulate)\n"
    assert stderr.splitlines() == [
        f"error: {bad}: foo: unknown key (allowed: name, kind, description, aircraft, runway, simulation, windows, "
        "settling, variability, activegear_version, gear)",
        f"error: {worse}: foo: unknown key (allowed: name, kind, description, aircraft, runway, simulation, windows, "
        "settling, variability, activegear_version, gear)",
        f"error: {worse}: simulation.duration: must be > 0 s, got 0.0",
        f"error: {tmp_path / 'missing.yaml'}: cannot read study file (No such file or directory)"]


def test_validate_every_shipped_study_at_once(cli):
    studies = sorted(STUDIES.glob("*.yaml"))
    code, stdout, stderr = cli("validate", *studies)
    assert (code, stderr) == (0, "")
    assert [line.split(" ")[1] for line in stdout.splitlines()] == [str(s) for s in studies]


def test_validate_bad_set_is_reported_once(cli, tmp_path):
    (tmp_path / "a.yaml").write_text(VALID)
    code, stdout, stderr = cli("validate", tmp_path / "a.yaml", tmp_path / "a.yaml", "--set", "runway.seed")
    assert code == 2 and stdout == ""
    assert stderr == "error: --set: runway.seed: expected KEY=VALUE, got no '=' (e.g. runway.seed=7)\n"


def test_validate_needs_a_file(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["validate"])
    assert exc.value.code == 2 and capsys.readouterr().err.startswith("error: ")


# --- --set into a mapping (issue 8, item 15) ---------------------------------------------------

def test_set_one_gain_validates(cli, tmp_path):
    study = tmp_path / "pid.yaml"
    study.write_text("kind: simulate\ngear: {type: pid}\n")
    code, stdout, stderr = cli("validate", study, "--set", "gear.gains.nose.kp=1")
    assert (code, stderr) == (0, "") and stdout == f"ok: {study} (simulate)\n"


def test_set_one_gain_keeps_the_files_others(cli, tmp_path):
    study = tmp_path / "pid.yaml"
    study.write_text("kind: simulate\ngear:\n  type: pid\n  gains:\n    nose: {kp: 0.2, ki: 2.0, kd: 0.003}\n"
                     "    main: {kp: 0.7, ki: 150.0, kd: 0.0002}\n")
    from activegear.loader import load_study

    gains = load_study(study, ["gear.gains.main.ki=5"]).data["gear"]["gains"]
    assert gains == {"nose": {"kp": 0.2, "ki": 2.0, "kd": 0.003}, "main": {"kp": 0.7, "ki": 5, "kd": 0.0002}}
