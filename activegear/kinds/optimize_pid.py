"""`optimize_pid`: PID gains that minimise the RMS bounce acceleration on the study's runway
(optimize.pid, IPOPT with exact gradients through the fixed path), from several starts, compared —
all re-simulated with CVODES on the same scenario — with the paper's Ziegler–Nichols gains, the
model's own Ziegler–Nichols gains (where the loop has an ultimate gain) and the passive gear.
Writes optimization.json (docs/study_format.md) beside the usual outputs of the optimised case, with
what holds the optimum (`holding`; a valve-sign −1 cap is a physical limit, the zero lower bounds
are not unless `optimize.limit_reasons` says so).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from activegear.models import metrics as M
from activegear.models.controllers import GAIN_PRESETS
from activegear.models.simulation import input_cubics, passive_system
from activegear.models.stability import assess
from activegear.models.tuning import zn_gains
from activegear.optimize import records as R
from activegear.optimize.pid import (END_LIMIT, GAIN_ORDER, NEGATIVE_SPRING_MARGIN, build_problem, gains_table,
                                     sign_minus_caps, solve, with_gains)

from .. import optimization as O
from .. import report
from ..results import CaseResult, StudyResult
from ..gear import GEAR, GearModel, build_gear
from ..scenario import case_metrics, case_settings, initial_state, run_case
from ..schema import Free, Integer, ListOf, Number, Section, Text
from ..study import Study
from .kind import Kind
from .zn_tune import gear_ultimate_gain

STARTS = ("zn_paper", "zn_paper_pi", "zn_paper_p", "zn_model")
FIELDS = {
    "gear": GEAR,
    "optimize": Section(fields={
        "starts": ListOf(["zn_paper", "zn_model"], item=Text(), min_length=1,
                         doc=f"initial gains: {', '.join(STARTS)}"),
        "upper_bounds": Section(fields={"kp": Number(100.0, gt=0), "ki": Number(1000.0, gt=0),
                                        "kd": Number(10.0, gt=0)}),
        "max_iter": Integer(60, ge=1, le=O.MAX_ITERATIONS),
        "limit_reasons": Free({}, doc="gain: the reason its bounds are physical limits, one text for both or "
                                      "{lower: text, upper: text}"),
    }),
}


def prepare(data: dict, parameters, checker) -> dict:
    if data["gear"]["type"] != "pid":
        checker.error("gear.type", f"optimize_pid needs an active gear (type: pid); got {data['gear']['type']!r}")
        return {}
    for i, start in enumerate(data["optimize"]["starts"]):
        if start not in STARTS:
            checker.error(f"optimize.starts[{i}]", f"unknown value {start!r} (allowed: {', '.join(STARTS)})")
    reasons = O.check_limit_reasons(data["optimize"], GAIN_ORDER, checker)
    gear = build_gear(data["gear"], parameters, checker)
    return {"gear": gear, "limit_reasons": reasons} if gear is not None else {}


def preset_gains(name: str) -> np.ndarray:
    nose, main = GAIN_PRESETS[name]["nose"], GAIN_PRESETS[name]["main"]
    return np.array([*nose, *main], dtype=float)


def model_zn_gains(study: Study, gear: GearModel) -> np.ndarray | None:
    """The classic PID rule on the model's ultimate gains (nose, left main); None without a finite Ku."""
    rows = []
    for g in ("nose", "left"):
        result = gear_ultimate_gain(study.parameters, gear, g)
        if not result.finite:
            return None
        rows.append(zn_gains(result)["PID"])
    return np.array([rows[0]["kp"], rows[0]["ki"], rows[0]["kd"], rows[1]["kp"], rows[1]["ki"], rows[1]["kd"]])


def run(study: Study, progress) -> StudyResult:
    began = time.perf_counter()
    scenario, gear = study.scenario(), study.built["gear"]
    settings = study.data["optimize"]
    zn_model = model_zn_gains(study, gear)
    candidates = {"zn_paper": preset_gains("zn_paper"), "zn_model": zn_model}
    starts = []
    for name in settings["starts"]:
        gains = zn_model if name == "zn_model" else preset_gains(name)
        if gains is None:
            progress.stage(f"start {name}: skipped (the model's loop has no finite ultimate gain)")
            continue
        starts.append((name, gains))
    bounds = settings["upper_bounds"]
    upper = np.array([bounds[k.split("_")[0]] for k in GAIN_ORDER])
    d = gear.description
    caps = sign_minus_caps(study.parameters, list(d["servo_gain"].values()), list(d["valve_stroke_limit"].values()),
                           d["valve_sign"])
    reasons = {name: dict(why) for name, why in study.built.get("limit_reasons", {}).items()}
    for i, name in enumerate(GAIN_ORDER):
        if name in caps and caps[name] < upper[i]:
            upper[i] = caps[name]
            # The cap is the model's own limit (optimize.pid.sign_minus_caps), unless the study says otherwise.
            what = "stiffness" if name.startswith("ki") else "damping"
            reasons.setdefault(name, {"lower": None, "upper": None})
            reasons[name]["upper"] = reasons[name].get("upper") or (
                f"with valve sign −1 a larger value leaves the strut's net {what} negative at full valve "
                f"({NEGATIVE_SPRING_MARGIN:g} of the {'ks' if name.startswith('ki') else 'cs'}/N cap)")
            progress.stage(f"{name} bounded by {caps[name]:.4g}: with valve sign -1 a larger value is a negative "
                           f"{'spring' if name.startswith('ki') else 'damper'} at full valve")
    first = starts[0][1] if starts else preset_gains("zn_paper")
    scale = np.where(first > 0, np.minimum(first, upper), 1e-2 * upper)
    # The NLP integrates through its own compiled block with the block's adjoint (optimize.pid); the
    # plain simulation block is not needed here (the candidates are re-simulated with CVODES).
    built = time.perf_counter()
    progress.begin(f"building the NLP (6 gains, {len(starts)} start(s))")
    coeffs = input_cubics(study.grid, gear.signal(scenario.runway))
    problem = build_problem(gear.system, gear.parameters, coeffs, study.grid, scale, upper,
                            study.data["simulation"]["max_step"], {"max_iter": settings["max_iter"]},
                            x0=initial_state(gear, scenario.runway))
    progress.stage(f"NLP built in {time.perf_counter() - built:.1f} s (fixed path, exact gradients; struts' end offset "
                   f"and drift within ±{1e3 * END_LIMIT:g} mm)")

    def resimulate(vector, system=None):
        model = GearModel(system or gear.system, vector, gear.description)
        return run_case(scenario, model, integrator="cvodes")

    runs = []
    for name, gains in progress.iterate(starts, "starts"):
        outcome = solve(problem, np.clip(gains, 0, upper), reasons)
        vector = with_gains(gear.parameters, outcome["gains"], gear.system)
        verdict = assess(gear.system, vector, resimulate(vector), study.parameters)
        outcome["stability"] = {k: verdict[k] for k in ("stable", "reasons", "spectral_abscissa", "end_offset",
                                                        "drift_rate", "stroke_used")}
        runs.append({"start": name, "start_gains": gains_table(gains), **outcome})
        progress.stage(f"start {name}: {outcome['status']} after {outcome['iterations']} iterations, "
                       f"RMS {outcome['objective_rms']:.4g} m/s², "
                       + ("stable" if verdict["stable"] else "REJECTED: " + "; ".join(verdict["reasons"])))
    # Only a converged, stable optimum is a result: the others stay listed in solver.starts.
    accepted = [r for r in runs if r["stability"]["stable"] and r["success"]]
    best = min(accepted, key=lambda r: r["objective_rms"]) if accepted else None

    evaluated = {}
    results = {}
    for name, gains in (("optimized", best["gains"] if best else None), *candidates.items()):
        if gains is not None:
            results[name] = resimulate(with_gains(gear.parameters, gains, gear.system))
    results["passive"] = resimulate(study.parameters.vector(), passive_system())
    for name in ("optimized", "zn_paper", "zn_model", "passive"):
        evaluated[name] = M.rms(results[name]["bounce_acc"]) if name in results else None
    # every candidate with its verdict: a lower RMS from a latching loop is not a better result
    vectors = {"optimized": with_gains(gear.parameters, best["gains"], gear.system) if best else None,
               "zn_paper": with_gains(gear.parameters, candidates["zn_paper"], gear.system),
               "zn_model": with_gains(gear.parameters, zn_model, gear.system) if zn_model is not None else None}
    verdicts = {}
    for name, vector in vectors.items():
        if vector is not None and name in results:
            v = assess(gear.system, vector, results[name], study.parameters)
            verdicts[name] = {"stable": v["stable"], "reasons": v["reasons"]}
    v = assess(passive_system(), study.parameters.vector(), results["passive"], study.parameters)
    verdicts["passive"] = {"stable": v["stable"], "reasons": v["reasons"]}

    final = results.get("optimized", results["zn_paper"])
    limits = np.array(list(gear.description["valve_stroke_limit"].values()))
    constraints = {"tyre_contact": (-min(np.min(final[f"tyre_force_{g}"]) for g in M.GEARS), 0.0),
                   "valve_stroke": (round(float(np.max(np.abs(final.gear("valve")) / limits)), 9), 1.0)}
    optimization = R.pid_optimization_result(best, runs, GAIN_ORDER, upper, evaluated, verdicts, constraints, gains_table,
                                             time.perf_counter() - began, scenario.runway.describe()).to_dict()
    if best:
        table = gains_table(best["gains"])
        final_gear = GearModel(gear.system, with_gains(gear.parameters, best["gains"], gear.system),
                               {**gear.description, "gains": {"nose": table["nose"], "left": table["main"],
                                                              "right": table["main"]}})
    else:
        final_gear = gear
    metrics = case_metrics(scenario, final, study.parameters, study.name, "optimize_pid", final_gear)
    optimization["stability"] = metrics["stability"]
    metrics["optimization"] = {k: optimization[k] for k in ("gains", "objective", "solver")}
    code = 0
    if not runs or not any(r["success"] for r in runs):
        progress.always("error: IPOPT did not converge from any start (see optimization.json solver.starts)")
        code = 1
    elif best is None:
        progress.always("error: no start gave a stable optimum (every one is rejected; see optimization.json "
                        "rejected_starts)")
        code = 1
    cases = {"final": CaseResult.of(final, metrics, case_settings(study.data, final_gear), folder="")}
    cases.update({name: CaseResult.of(r, folder=None) for name, r in results.items()})  # the candidates
    return StudyResult(study.data, "optimize_pid", code, metrics, cases, write,
                       documents={"optimization.json": optimization})


def write(out: Path, result: StudyResult) -> None:
    candidates = {name: case for name, case in result.cases.items() if case.folder is None}
    report.write_optimize_report(out, result.study, candidates, result.metrics, result.documents["optimization.json"])


KIND = Kind("optimize_pid", FIELDS, prepare, run, "PID gains by NLP (IPOPT, exact gradients)")
