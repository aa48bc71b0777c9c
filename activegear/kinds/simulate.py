"""`simulate`: one aircraft, one gear configuration, one runway. Writes timeseries.csv, metrics.json,
figures and report.md; compares with the paper's Tables 4 and 6 when the runway and aircraft are
the paper's (else `paper_case` says how they differ).
With `runway.analysis: covariance` (random runway, linear gear) it simulates nothing: metrics.json
holds the stationary RMS (activegear.report_covariance, models.covariance).
"""
from __future__ import annotations

from pathlib import Path

from .. import report, report_covariance
from ..gear import GEAR, build_gear, is_active
from ..results import CaseResult, StudyResult
from ..scenario import (build_stage, case_metrics, case_settings, contact_outcome, paper_case, paper_reproduction,
                        run_case, seed_spread, sigma_equivalence)
from ..study import Study
from .kind import Kind

FIELDS = {"gear": GEAR}


def prepare(data: dict, parameters, checker) -> dict:
    gear = build_gear(data["gear"], parameters, checker)
    if gear is not None and report_covariance.requested(data):
        report_covariance.check(data, gear, checker)
    return {"gear": gear} if gear is not None else {}


def run(study: Study, progress) -> StudyResult:
    if report_covariance.requested(study.data):  # runway.analysis: covariance: no simulation
        return report_covariance.run(study, progress, report_covariance.write_report)
    scenario, gear = study.scenario(), study.built["gear"]
    build_s = build_stage(scenario, gear, progress)
    result = run_case(scenario, gear)
    total = f" (total {build_s + result.solver['wall_s']:.2f} s with the build)" if build_s > 0 else ""
    progress.stage(f"simulated {study.grid.duration:g} s with {result.solver['integrator']} "
                   f"in {result.solver['wall_s']:.3f} s{total}")
    metrics = case_metrics(scenario, result, study.parameters, study.name, study.data["kind"], gear)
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
    code = contact_outcome({"": metrics}, study.data["simulation"]["require_contact"], progress)
    case = CaseResult.of(result, metrics, case_settings(study.data, gear), folder="")
    return StudyResult(study.data, "simulate", code, metrics, {"main": case}, write, context={"runway": study.runway})


def write(out: Path, result: StudyResult) -> None:
    report.write_simulate_report(out, result.study, result.context["runway"], result.case, result.metrics)


KIND = Kind("simulate", FIELDS, prepare, run, "one gear configuration on one runway")
