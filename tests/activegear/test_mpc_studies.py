"""The MPC studies (issue 12) as shipped, read from the session's one run of each (the shipped_run
fixture): no controller beats the optimal-control bound, the wheelbase preview is never worse than
none on the same runway, every active result carries an accepted verdict, and each MPC run's
constraints hold on the simulated plant or its slack-active steps are listed. Plus the MPC and LQR
beside the bound in the main job, and `optimal_control.controllers`' errors."""
from __future__ import annotations

import json

import pytest

from activegear.gear import GEARS

MPC_STUDIES = ("mpc_bump", "mpc_random")
# The active results the verdict rejects, with their reason code, as the README states them: the
# PID tuned on the bumps (kp, ki on their latch caps) does not return on the random runway.
EXPECTED_REJECTED = {("mpc_random", "pid_optimised"): ["no_return"]}


def _metrics(shipped_run, stem):
    code, out = shipped_run(stem)
    return code, json.loads((out / "metrics.json").read_text()), out


@pytest.mark.slow
@pytest.mark.parametrize("stem", MPC_STUDIES)
def test_no_controller_beats_the_bound_and_preview_helps(shipped_run, stem):
    code, m, out = _metrics(shipped_run, stem)
    assert code == 0
    entry = m["scenarios"]["main"]
    oc = entry["optimal_control"]
    bound = oc["objective"]["bound"]
    assert oc["bound_not_above"] and all(j >= bound for j in oc["objective"].values())
    (effect,) = entry["preview_effect"]
    assert effect["with"] == "mpc_wheelbase" and effect["without"] == "mpc_none"
    assert effect["J"][1] <= effect["J"][0] and effect["J_change_pct"] <= 0
    assert effect["a_v_change_pct"] <= 0
    report = (out / "report.md").read_text()
    assert "**Runway preview**: `mpc_wheelbase` (wheelbase) against `mpc_none` (none)" in report
    assert "![main: share of the bound](figures/main_bound_share.png)" in report
    assert (out / "figures" / "main_bound_share.png").stat().st_size > 10_000


@pytest.mark.slow
@pytest.mark.parametrize("stem", MPC_STUDIES)
def test_every_active_case_is_judged_and_the_mpc_constraints_hold_or_are_listed(shipped_run, stem):
    code, m, out = _metrics(shipped_run, stem)
    for name, case in m["cases"].items():
        if case["gear"]["type"] == "passive":
            continue
        expected = EXPECTED_REJECTED.get((stem, name))
        if expected:
            assert not case["stability"]["accepted"] and case["stability"]["reason_codes"] == expected
            continue
        assert case["stability"]["accepted"], (name, case["stability"]["reasons"])
        if case["gear"]["type"] in ("mpc", "lqr"):
            record = case["controller"]
            assert {"type", "control_interval", "solve_ms", "slack_active_steps", "failed_solves"} <= set(record)
            assert record["control_interval"] == 0.01 and record["failed_solves"] == 0
            assert record["solve_ms"]["median"] <= record["solve_ms"]["p95"] <= record["solve_ms"]["max"]
            force = case["peaks"]["force_abs_max"]
            limit = case["gear"]["force_limit"]
            assert all(force[g] <= limit[g] * (1 + 1e-9) for g in GEARS)  # the hard limit, on the plant
        if case["gear"]["type"] == "mpc":
            record = case["controller"]
            assert record["slack_active_steps"] == len(record["slack_steps"])
            within = all(s["within"] for s in case["stability"]["stroke"].values())
            contact = min(case["peaks"]["tyre_force_min"].values()) > 0
            assert (within and contact) or record["slack_active_steps"] > 0
            assert record["slack_active_steps"] == 0  # the README: no soft constraint was active


@pytest.mark.slow
def test_main_job_runs_the_mpc_and_lqr_beside_the_bound(shipped_run):
    code, m, out = _metrics(shipped_run, "paper_reproduction")
    oc = m["scenarios"]["bump"]["optimal_control"]
    assert set(oc["controllers"]) == {"lqr", "mpc"}
    assert {"lqr", "mpc"} <= set(oc["objective"]) and oc["bound_not_above"]
    for name, entry in oc["controllers"].items():
        assert entry["stability"]["accepted"] and entry["controller"]["type"] == name
    assert "mpc" not in m["cases"] and "random-mpc" not in m["cases"]  # the bump scenario only
    report = (out / "report.md").read_text()
    assert "### MPC" in report and "| mpc | mpc |" in report


def test_bound_controllers_need_the_bound_and_unique_names(tmp_path, cli):
    cases = "cases: [{name: a, gear: {type: passive}}]\n"
    study = tmp_path / "s.yaml"
    study.write_text("kind: compare\n" + cases + "optimal_control:\n  controllers: [{name: m, gear: {type: lqr}}]\n")
    code, _, err = cli("validate", study)
    assert code == 2 and "optimal_control.controllers: needs optimal_control.enabled: true" in err
    study.write_text("kind: compare\n" + cases + "optimal_control:\n  enabled: true\n"
                     "  controllers: [{name: a, gear: {type: lqr}}]\n")
    code, _, err = cli("validate", study)
    assert code == 2 and "optimal_control.controllers[0].name: duplicate name 'a'" in err
    study.write_text("kind: compare\n" + cases + "optimal_control:\n  enabled: true\n"
                     "  controllers: [{name: m, gear: {type: mpc, preview: wheelbase}}]\n")
    code, _, err = cli("validate", study)
    assert code == 2 and "optimal_control.controllers[0].gear.preview: `wheelbase` needs a runway along a track" in err


@pytest.mark.slow
def test_the_stroke_limited_study_binds_in_most_steps_and_no_solve_fails(shipped_run):
    """studies/mpc_stroke_limited.yaml (issue 22, item 2): the stroke rows bind in most steps, every
    binding step solved (no failed solve, no iteration cap hit), its solve times reported (never
    asserted), and the MPC holds the cut compression travel on the simulated plant to within 1 %
    (the rows are held at the 2-ms prediction samples, the plant is recorded at 1 ms)."""
    code, m, _ = _metrics(shipped_run, "mpc_stroke_limited")
    assert code == 0
    case = m["cases"]["mpc_stroke"]
    record = case["controller"]
    assert record["binding_share"] > 0.5 and record["binding_steps"] == record["active_set_steps"] + record["qp_solver_steps"]
    assert record["failed_solves"] == 0 and record["iteration_cap_hits"] == 0 and record["failed_steps"] == []
    times = record["binding_solve_ms"]
    assert times["steps"] == record["binding_steps"] and times["median"] <= times["p95"] <= times["max"]
    for stroke in case["stability"]["stroke"].values():
        assert stroke["compression_max"] <= 1.01 * stroke["compression_travel"]
