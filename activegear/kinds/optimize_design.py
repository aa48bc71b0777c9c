"""`optimize_design`: the passive strut design — ks and cs per gear group, or any other named
aircraft parameter of Table 1 within bounds the study gives — for the same objectives and
constraints as optimize_gains (activegear.optimization, activegear.optimize.nlp). The optimum is
re-simulated with CVODES and judged by the stability verdict with its own static state and strut
travel, and reported beside the study's aircraft (the Fokker 100 values by default), with what holds
it (`holding`, docs/model.md §14.7; `optimize.limit_reasons` names the bounds that are physical).
"""
from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from activegear.models.parameters import GEARS, SYMBOL_BY_NAME, bound_problems, static_loads
from activegear.models.plant import PLANT_PARAMETER_NAMES
from activegear.optimize import nlp

from .. import optimization as O
from .. import report_optimize
from ..gear import GEAR, GearModel, build_gear, refuse_sampled
from ..results import CaseResult, StudyResult
from ..scenario import case_metrics, case_settings
from ..study import Study
from .kind import Kind

# Per-gear symbols (ks1 nose, ks2 left, ks3 right) may be named by group: ks_nose, ks_main (ks2 and
# ks3 tied), ks_left, ks_right.
GROUP_MEMBERS = {"nose": (1,), "main": (2, 3), "left": (2,), "right": (3,)}
PER_GEAR = tuple(sorted({n[:-1] for n in PLANT_PARAMETER_NAMES if n[-1] in "123" and f"{n[:-1]}1" in PLANT_PARAMETER_NAMES
                         and f"{n[:-1]}3" in PLANT_PARAMETER_NAMES}))
FIELDS = {
    "gear": GEAR,
    "optimize": O.section("initial points: study (the study's aircraft)", ["study"]),
}


def design_names() -> dict:
    """{decision name: the Table 1 symbols it sets}: every symbol alone, and the per-gear ones by group."""
    out = {name: (name,) for name in PLANT_PARAMETER_NAMES}
    for stem in PER_GEAR:
        for group, members in GROUP_MEMBERS.items():
            out[f"{stem}_{group}"] = tuple(f"{stem}{i}" for i in members)
    return out


def prepare(data: dict, parameters, checker) -> dict:
    gear = build_gear(data["gear"], parameters, checker)
    settings = data["optimize"]
    O.check_section(settings, data["runway"], checker)
    for i, start in enumerate(settings["starts"]):
        if start != "study":
            checker.error(f"optimize.starts[{i}]", f"unknown value {start!r} (allowed: study)")
    names = design_names()
    if not settings.get("bounds"):
        checker.error("optimize.bounds", "name at least one design parameter with [lower, upper] "
                                         "(e.g. ks_main: [5.0e5, 2.0e6]; Table 1 symbols or ks/cs/kt/ct/m by group "
                                         "_nose, _main, _left, _right)")
        return {}
    bounds = O.check_bounds(settings, {n: (-np.inf, np.inf) for n in names}, checker,
                            allowed_text="a Table 1 symbol such as ks2, or " + ", ".join(PER_GEAR)
                                         + " by group: _nose, _main, _left, _right")
    chosen = {n: bounds[n] for n in settings["bounds"] if n in names}
    for name, (lower, upper) in list(chosen.items()):
        if lower <= 0:
            checker.error(f"optimize.bounds.{name}", f"a design parameter is positive: lower bound must be > 0, "
                                                    f"got {lower:g}")
            continue
        # a bound is a value the run will use: the range aircraft.overrides takes applies to it
        problems = bound_problems(names[name][:1], lower, upper)
        if problems:
            checker.error(f"optimize.bounds.{name}", problems[0])
            chosen.pop(name)
    # A strut whose static compression N/ks reaches its stroke is bottomed out before it moves: the
    # lower bound of a stiffness must keep N_i/ks_i below the stroke at the study's loads.
    strut_load = static_loads(parameters.values)[0]
    for name, (lower, _) in chosen.items():
        for symbol in names[name]:
            if symbol.startswith("ks") and lower > 0:
                i = int(symbol[2:]) - 1
                stroke = parameters.values[f"stroke{i + 1}"]
                if strut_load[i] / lower >= stroke:
                    checker.error(f"optimize.bounds.{name}",
                                  f"lower bound {lower:g} N/m lets the {GEARS[i]} strut bottom out under its static "
                                  f"load (N/ks = {strut_load[i] / lower:.3g} m ≥ stroke {stroke:g} m): it must be > "
                                  f"{strut_load[i] / stroke:.4g} N/m")
                    break
    reasons = O.check_limit_reasons(settings, chosen, checker)
    if gear is None or refuse_sampled(data["gear"], gear, checker, "for the design NLP"):
        return {}
    return {"gear": gear, "bounds": chosen, "limit_reasons": reasons}


def aircraft_with(study: Study, decisions: tuple):
    """values {decision: value} -> the study's AircraftParameters with the decisions written in."""
    base = study.parameters

    def build(values: dict):
        new = dict(base.values)
        for d in decisions:
            for name in d.parameters:
                new[name] = float(values[d.name])
        return dataclasses.replace(base, values=new)
    return build


def run(study: Study, progress) -> StudyResult:
    began = time.perf_counter()
    gear, bounds = study.built["gear"], study.built["bounds"]
    names = design_names()
    decisions = []
    for name, (lower, upper) in bounds.items():
        members = names[name]
        value = float(np.mean([gear.system.parameter_value(gear.parameters, n) for n in members]))
        why = study.built.get("limit_reasons", {}).get(name) or {}
        unit = getattr(SYMBOL_BY_NAME.get(members[0]), "unit", "")
        decisions.append(nlp.Decision(name, members, lower, upper, abs(value) or 1.0, unit, why.get("lower"),
                                      why.get("upper")))
    decisions = tuple(decisions)
    settings = study.data["optimize"]
    starts = [("study", {d.name: float(np.mean([gear.system.parameter_value(gear.parameters, n) for n in d.parameters]))
                         for d in decisions})]
    starts += O.random_starts({d.name: (d.lower, d.upper) for d in decisions}, {d.name: d.scale for d in decisions},
                              settings["random_starts"], settings["seed"])
    aircraft = aircraft_with(study, decisions)
    progress.begin(f"building the NLP ({len(decisions)} decisions, {len(starts)} start(s))")
    outcome = O.multistart(study, gear, decisions, starts, progress, aircraft)
    best, limits = outcome["best"], outcome["limits"]
    evaluated = {}
    if best is not None:
        evaluated["optimized"] = best["check"]
    evaluated["study"] = O.evaluate(study, gear, limits)
    optimization = document(study, decisions, outcome, evaluated, began)
    final_gear = GearModel(gear.system, best["vector"], gear.description, gear.linear) if best else gear
    final_aircraft = aircraft(best["values"]) if best else study.parameters
    first = (evaluated["optimized"] if best else evaluated["study"])["results"]
    final = first[0][1] if first else None
    code = 0 if best is not None else 1
    if best is None:
        progress.always("error: no start gave an accepted design (see optimization.json solver.starts)")
    cases, metrics = {}, {}
    if final is not None:
        metrics = case_metrics(study.scenario(), final, final_aircraft, study.name, "optimize_design",
                               final_gear if gear.law.active else None)
        if "stability" in metrics:
            optimization["stability"] = metrics["stability"]
        metrics["optimization"] = {k: optimization[k] for k in ("objective", "parameters", "solver")}
        aircraft_section = {**(study.data.get("aircraft") or {}),
                            "overrides": {**((study.data.get("aircraft") or {}).get("overrides") or {}),
                                          **{n: final_aircraft.values[n] for d in decisions for n in d.parameters}}}
        cases["final"] = CaseResult.of(final, metrics, case_settings(study.data, final_gear, aircraft_section), folder="")
    for name, e in evaluated.items():
        if e["results"]:
            cases[name] = CaseResult.of(e["results"][0][1], folder=None)
    return StudyResult(study.data, "optimize_design", code, metrics, cases, write,
                       documents={"optimization.json": optimization})


def document(study, decisions, outcome, evaluated, began) -> dict:
    """optimization.json (docs/study_format.md §7.6b): the shared record, the optimum as
    `parameters` {decision: value}, `passive` the study's own passive aircraft."""
    best = outcome["best"]
    out = {"gains": None,  # a design has no gains: its optimum is "parameters"
           "parameters": dict(best["values"]) if best else None,
           **O.document(study, decisions, outcome, evaluated, began)}
    if not study.built["gear"].law.active:
        out["objective"]["passive"] = evaluated["study"]["objective"]
    return out


def write(out: Path, result: StudyResult) -> None:
    report_optimize.write_result(out, result, "Strut design by NLP: the named aircraft parameters minimising the "
                                 "objective under the constraints, IPOPT on the fixed-step path with exact gradients; "
                                 "'study' is the study's own aircraft (the Fokker 100 of Table 1 unless overridden).")


KIND = Kind("optimize_design", FIELDS, prepare, run, "passive strut design (ks, cs, … per gear group) by NLP")
