"""`optimize_gains`: tune the named parameters of any registered control law that declares tunable
ones (PID kp/ki/kd, sky-hook c_sky, state-feedback K), per gear group (nose / main, or nose / left /
right), for the study's objective over its runways, under stroke, tyre-contact, end-offset, valve and
stability constraints (activegear.optimization, activegear.optimize.nlp). Every start's optimum
and every candidate — the study's own gains, the paper's and the model's Ziegler–Nichols gains for a
PID, the passive gear — is re-simulated with CVODES and the hard limits and judged by the stability
verdict; only an accepted optimum is a result. Writes optimization.json beside the optimum's outputs,
with what holds it (`holding`: active bounds and constraints with IPOPT's multipliers; a bound the
study's `optimize.limit_reasons` does not name is limiting, and the result is then "bound-limited").
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from activegear.models.controllers import GAIN_PRESETS, GEARS
from activegear.models.simulation import passive_system
from activegear.optimize import nlp

from .. import optimization as O
from .. import report_optimize
from ..gear import GEAR, GearModel, build_gear, tunable_types
from ..results import CaseResult, StudyResult
from ..scenario import case_metrics, case_settings
from ..schema import Choice
from ..study import Study
from .kind import Kind
from .optimize_pid import model_zn_gains

GROUPS = {"nose_main": {"nose": ("nose",), "main": ("left", "right")},
          "nose_left_right": {g: (g,) for g in GEARS}}
STARTS = ("study", "zn_paper", "zn_model")
FIELDS = {
    "gear": GEAR,
    "groups": Choice("nose_main", options=tuple(GROUPS), doc="gear groups that share their gains"),
    "optimize": O.section(f"initial points: {', '.join(STARTS)} (zn_*: a PID only)", ["study"]),
}


def decisions_for(gear: GearModel, groups: str, bounds: dict | None = None, reasons: dict | None = None) -> tuple:
    """The NLP's decisions of `gear`'s law: one per tunable parameter and gear group, named by the
    law's pattern with the group ("kp_main" sets kp_left and kp_right), scaled by the study's value
    or a hundredth of the range, whichever is larger, in the tunable's unit; `reasons` {decision:
    {lower, upper}} the study's limit_reasons (optimization.check_limit_reasons)."""
    vector, system = gear.parameters, gear.system
    out = []
    for tunable in gear.law.tunable:
        for group, members in GROUPS[groups].items():
            name = tunable.pattern.format(gear=group)
            lower, upper = (bounds or {}).get(name, (tunable.lower, tunable.upper))
            names = tuple(tunable.pattern.format(gear=g) for g in members)
            value = float(np.mean([system.parameter_value(vector, n) for n in names]))
            # Scale: the study's value, but never below a hundredth of the range. The paper's kd are
            # 1e-4–2.5e-3 against optima near 1: scaled by them, z ran to 1e4 and L-BFGS crawled.
            span = 1e-2 * (upper - lower) if np.isfinite(upper - lower) else 0.0
            scale = max(abs(value), span) or 1.0
            why = (reasons or {}).get(name) or {}
            out.append(nlp.Decision(name, names, lower, upper, scale, tunable.unit, why.get("lower"), why.get("upper")))
    return tuple(out)


def default_bounds(gear: GearModel, groups: str) -> dict:
    return {t.pattern.format(gear=group): (t.lower, t.upper) for t in gear.law.tunable for group in GROUPS[groups]}


def prepare(data: dict, parameters, checker) -> dict:
    gear = build_gear(data["gear"], parameters, checker)
    if gear is None:
        return {}
    if not gear.law.tunable:
        checker.error("gear.type", f"gear type {data['gear']['type']!r} has no tunable parameters "
                                   f"(laws with some: {', '.join(tunable_types())})")
        return {}
    if gear.sampled is not None:
        checker.error("gear.control_interval", "optimize_gains tunes continuous laws (no control_interval)")
        return {}
    settings = data["optimize"]
    O.check_section(settings, data["runway"], checker)
    for i, start in enumerate(settings["starts"]):
        if start not in STARTS:
            checker.error(f"optimize.starts[{i}]", f"unknown value {start!r} (allowed: {', '.join(STARTS)})")
        elif start.startswith("zn_") and data["gear"]["type"] != "pid":
            checker.error(f"optimize.starts[{i}]", f"{start} needs a PID gear, got {data['gear']['type']!r}")
    bounds = O.check_bounds(settings, default_bounds(gear, data["groups"]), checker)
    reasons = O.check_limit_reasons(settings, bounds, checker)
    return {"gear": gear, "bounds": bounds, "limit_reasons": reasons}


def _values_of(gear: GearModel, decisions: tuple, vector) -> dict:
    return {d.name: float(np.mean([gear.system.parameter_value(vector, n) for n in d.parameters])) for d in decisions}


def _pid_vector(gear: GearModel, gains: np.ndarray) -> np.ndarray:
    """`gear`'s vector with six gains (nose kp, ki, kd, then main) in place."""
    table = {"nose": gains[:3], "left": gains[3:], "right": gains[3:]}
    return gear.system.parameter_vector(gear.parameters, {f"{k}_{g}": float(table[g][i]) for g in GEARS
                                                          for i, k in enumerate(("kp", "ki", "kd"))})


def run(study: Study, progress) -> StudyResult:
    began = time.perf_counter()
    gear, bounds, settings = study.built["gear"], study.built["bounds"], study.data["optimize"]
    decisions = decisions_for(gear, study.data["groups"], bounds, study.built.get("limit_reasons"))
    candidates = {"study": gear.parameters}
    if study.data["gear"]["type"] == "pid":
        paper = GAIN_PRESETS["zn_paper"]
        candidates["zn_paper"] = _pid_vector(gear, np.array([*paper["nose"], *paper["main"]], float))
        zn_model = model_zn_gains(study, gear)
        if zn_model is not None:
            candidates["zn_model"] = _pid_vector(gear, zn_model)
        else:
            progress.stage("zn_model: the model's loop has no finite ultimate gain (no model ZN gains)")
    starts = []
    for name in settings["starts"]:
        if name in candidates:
            starts.append((name, _values_of(gear, decisions, candidates[name])))
        else:
            progress.stage(f"start {name}: skipped (no such gains for this loop)")
    scales = {d.name: d.scale for d in decisions}
    starts += O.random_starts({d.name: (d.lower, d.upper) for d in decisions}, scales, settings["random_starts"],
                              settings["seed"])
    progress.begin(f"building the NLP ({len(decisions)} decisions, {len(starts)} start(s))")
    outcome = O.multistart(study, gear, decisions, starts, progress)
    best, limits = outcome["best"], outcome["limits"]

    evaluated = {}
    if best is not None:
        evaluated["optimized"] = best["check"]
    for name, vector in candidates.items():
        evaluated[name] = O.evaluate(study, GearModel(gear.system, vector, gear.description), limits)
    passive = GearModel(passive_system(), study.parameters.vector(), {"type": "passive"}, linear=True)
    evaluated["passive"] = O.evaluate(study, passive, {})
    optimization = document(study, decisions, outcome, evaluated, began)
    final_vector = best["vector"] if best else gear.parameters
    final_gear = GearModel(gear.system, final_vector, {**gear.description, "optimized": optimization["decisions"]})
    first = (evaluated["optimized"] if best else evaluated["study"])["results"]
    final = first[0][1] if first else None
    code = 0 if best is not None else 1
    if best is None:
        progress.always("error: no start gave an accepted optimum (see optimization.json solver.starts for each "
                        "start's reasons)")
    cases = {}
    metrics = {}
    if final is not None:
        metrics = case_metrics(study.scenario(), final, study.parameters, study.name, "optimize_gains", final_gear)
        optimization["stability"] = metrics["stability"]
        metrics["optimization"] = {k: optimization[k] for k in ("objective", "decisions", "solver")}
        cases["final"] = CaseResult.of(final, metrics, case_settings(study.data, final_gear), folder="")
    for name, e in evaluated.items():
        if e["results"]:
            cases[name] = CaseResult.of(e["results"][0][1], folder=None)
    return StudyResult(study.data, "optimize_gains", code, metrics, cases, write,
                       documents={"optimization.json": optimization})


def document(study, decisions, outcome, evaluated, began) -> dict:
    """optimization.json (docs/study_format.md §7.6b): the shared record and the optimum's gains
    by group, {group: {kp, ki, kd}} (the law's tunables without their gear)."""
    best = outcome["best"]
    gains = None
    if best is not None:
        gains = {}
        for d in decisions:
            for t in study.built["gear"].law.tunable:
                for group in GROUPS[study.data["groups"]]:
                    if t.pattern.format(gear=group) == d.name:
                        gains.setdefault(group, {})[t.pattern.replace("_{gear}", "")] = best["values"][d.name]
    return {"gains": gains, **O.document(study, decisions, outcome, evaluated, began)}


def write(out: Path, result: StudyResult) -> None:
    report_optimize.write_result(out, result, "Gains of the study's control law by NLP: IPOPT on the fixed-step "
                                 "path with exact gradients (AD through the compiled RK4 map), limited-memory Hessian, "
                                 "one NLP for every start.")


KIND = Kind("optimize_gains", FIELDS, prepare, run, "control-law gains by NLP under stroke, tyre, stability limits")
