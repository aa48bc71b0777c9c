"""`simulate`: one aircraft, one gear configuration, one runway. Writes timeseries.csv, metrics.json,
figures and report.md; compares with the paper's Tables 4 and 6 when the runway and aircraft are
the paper's (else `paper_case` says how they differ).
With `runway.analysis: covariance` (random runway, linear gear) it simulates nothing: metrics.json
holds the stationary RMS (activegear.report_covariance, models.covariance).
"""
from __future__ import annotations

import json
from pathlib import Path

from .. import formats, report, report_covariance, report_margins
from ..gear import GEAR, build_gear, is_active
from ..results import CaseResult, StudyResult
from ..scenario import (build_stage, case_metrics, case_metrics_batch, case_settings, contact_outcome, paper_case,
                        paper_reproduction, run_case, seed_spread, sigma_equivalence)
from ..study import Study
from .kind import Kind

FIELDS = {"gear": GEAR}


def prepare(data: dict, parameters, checker) -> dict:
    gear = build_gear(data["gear"], parameters, checker)
    if gear is not None and report_covariance.requested(data):
        report_covariance.check(data, gear, checker)
    return {"gear": gear} if gear is not None else {}


def run(study: Study, progress, margins: bool = True) -> StudyResult:
    """`margins`: compute an active gear's loop margins (metrics.json `loop_margins`, the Bode data in
    the context); run_metrics (a sweep's cases) passes False, so that no case of a sweep has them."""
    if report_covariance.requested(study.data):  # runway.analysis: covariance: no simulation
        return report_covariance.run(study, progress, report_covariance.write_report)
    scenario, gear = study.scenario(), study.built["gear"]
    result = _simulated(study, scenario, gear, progress)
    progress.begin("metrics, comfort and the stability verdict", after=1.0)
    metrics = case_metrics(scenario, result, study.parameters, study.name, study.data["kind"], gear)
    code = _finish(study, scenario, gear, result, metrics, progress)
    context = {"runway": study.runway}
    if margins and is_active(gear.description):
        progress.begin("loop margins at each gear's actuator", after=1.0)
        metrics["loop_margins"], context["bode"] = loop_margins_entry(gear, metrics, scenario.runway)
    case = CaseResult.of(result, metrics, case_settings(study.data, gear), folder="")
    return StudyResult(study.data, "simulate", code, metrics, {"main": case}, write, context=context)


def loop_margins_entry(gear, metrics: dict, runway) -> tuple[dict, dict | None]:
    """(metrics.json `loop_margins`, Bode data {gear: (ω, L(jω))} or None) of an active case, its
    servo at the valve amplitude its verdict took, linearised where activegear.linearise does (the
    profile under the wheels at t = 0): models.margins.case_loop_margins."""
    import numpy as np

    from activegear.models.margins import case_loop_margins

    ground0 = np.asarray(runway.elevation(np.zeros(1)), float)[0]
    record, bode = case_loop_margins(gear, metrics.get("stability"), ground0)
    return record.to_dict(), bode


def _simulated(study: Study, scenario, gear, progress):
    progress.begin("building the integrator", after=1.0)
    build_s = build_stage(scenario, gear, progress)
    progress.begin(f"simulating {study.grid.duration:g} s", after=1.0)
    result = run_case(scenario, gear)
    total = f" (total {build_s + result.solver['wall_s']:.2f} s with the build)" if build_s > 0 else ""
    progress.stage(f"simulated {study.grid.duration:g} s with {result.solver['integrator']} "
                   f"in {result.solver['wall_s']:.3f} s{total}")
    return result


def _finish(study: Study, scenario, gear, result, metrics: dict, progress) -> int:
    """The case metrics completed as run() writes them (the paper's case and reproduction, the
    seeds' spread); returns the exit code of the tyre-contact rule."""
    column = "active" if is_active(gear.description) else "passive"
    check = paper_case(scenario, study.parameters)  # the paper's runway and aircraft, by value
    if check is not None:
        metrics["paper_case"] = check
    reproduction = paper_reproduction(scenario, metrics, result, column, study.parameters)
    if reproduction:
        metrics["reproduction"] = reproduction
    if scenario.variability["seeds"]:
        build_stage(scenario, gear, progress, scenario.variability["integrator"])
        metrics["variability"] = seed_spread(scenario, gear, progress)
        # the σ at which the model meets the paper's passive column: the passive gear only (linear in
        # the runway; a saturating servo is not, and the active column is another question)
        if reproduction and reproduction["kind"] == "table6" and not is_active(gear.description):
            reproduction["sigma_equivalent_m"] = sigma_equivalence(reproduction, metrics["variability"],
                                                                   reproduction["sigma_m"])
    return contact_outcome({"": metrics}, study.data["simulation"]["require_contact"], progress)


def batchable(study: Study) -> bool:
    """Whether run_metrics can take this study into a batch: a simulation (not the covariance
    analysis), no seed spread (its own parallel map), a continuous law (a sampled law's record is its own)."""
    gear = study.built.get("gear")
    return (gear is not None and gear.sampled is None and not report_covariance.requested(study.data)
            and not study.scenario().variability["seeds"])


def _batch_key(study: Study) -> str:
    """Cases that may share a batch: one System object, one grid, windows, settling rule and runway."""
    scenario = study.scenario()
    return json.dumps([id(study.built["gear"].system), scenario.grid.duration, scenario.grid.output_dt,
                       scenario.windows, scenario.event_starts(), scenario.settling,
                       formats._jsonable(scenario.runway.describe())], sort_keys=True, default=str)


def run_metrics(studies: list, progress) -> list:
    """What run(study).metrics gives for each study, or the RunFailure that stopped its run, in order.
    Studies that `batchable` admits and that share a batch key are simulated one by one and their
    metrics computed together (scenario.case_metrics_batch: one NumPy pass per column for all of
    them, the numbers a single run gives); the others are run() on their own. For the sweep kind,
    whose cases differ only in overrides."""
    from activegear.models.errors import RunFailure

    out: list = [None] * len(studies)
    groups: dict = {}
    for i, study in enumerate(studies):
        if batchable(study):
            groups.setdefault(_batch_key(study), []).append(i)
        else:
            try:
                out[i] = run(study, progress, margins=False).metrics
            except RunFailure as exc:
                out[i] = exc
    for members in groups.values():
        done = []
        for i in members:
            study, scenario = studies[i], studies[i].scenario()
            try:
                done.append((i, scenario, _simulated(study, scenario, study.built["gear"], progress)))
            except RunFailure as exc:
                out[i] = exc
        if not done:
            continue
        first = studies[done[0][0]]
        metrics = case_metrics_batch(done[0][1], [r for _, _, r in done], [studies[i].parameters for i, _, _ in done],
                                     first.name, first.data["kind"], [studies[i].built["gear"] for i, _, _ in done])
        for (i, scenario, result), case in zip(done, metrics):
            study = studies[i]
            case["study"] = study.name
            _finish(study, scenario, study.built["gear"], result, case, progress)
            out[i] = case
    return out


def write(out: Path, result: StudyResult) -> None:
    name, bode = result.study["gear"]["type"], result.context.get("bode")
    margins = report_margins.margins_section(out, {name: result.metrics}, bode and {name: bode}, level="##")
    report.write_simulate_report(out, result.study, result.context["runway"], result.case, result.metrics, margins)


KIND = Kind("simulate", FIELDS, prepare, run, "one gear configuration on one runway")
