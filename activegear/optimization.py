"""What the optimisation kinds (`optimize_gains`, `optimize_design`) share, in the app layer: the
`optimize:` section of the study, its checks, the scenarios the objective runs over (the study's
runway, other seeds, other speeds), the multi-start over one NLP (activegear.optimize.nlp), the
CVODES re-simulation of every start's optimum and of every candidate with the hard limits, the
stability verdict, and optimization.json with what holds each start's point (`holding`, the
study's `limit_reasons`), its record composed by activegear.optimize.records. No physics here:
the NLP, the metrics, the constraints and the result's record are activegear.optimize's; the
verdict is activegear.models.stability's.
"""
from __future__ import annotations

import time

import numpy as np

from activegear.models.controllers import smooth_twin, valve_stroke_limit
from activegear.models.errors import DivergenceError, SolverError
from activegear.models.simulation import input_cubics
from activegear.models.stability import assess
from activegear.optimize import nlp
from activegear.optimize.records import HOLDING_TOLERANCES, holding_records, optimization_result, start_record  # noqa: F401
from activegear.optimize.objectives import CONSTRAINTS, METRICS, constraint_value, metric_values

from .gear import GearModel
from .runways import MAX_SPEED
from .scenario import initial_state, run_case
from .schema import Flag, Free, Integer, ListOf, Number, Section, Text

# Each start is a full IPOPT solve with a CVODES re-simulation (seconds to minutes): more than this
# many is a typo; so is an iteration cap beyond what any of these problems has needed (≤ 250).
MAX_RANDOM_STARTS = 64
MAX_ITERATIONS = 10000

CONSTRAINT_FIELDS = {
    "stroke": Number(1.0, gt=0, doc="largest fraction of the strut travel used"),
    "tyre_contact": Number(0.0, le=0, doc="largest −tyre force / static tyre load (0: contact kept)"),
    "end_offset": Number(None, gt=0, unit="m", doc="largest strut end offset or drift over the end window; "
                                                  "default 1 mm on bump runways, off on rough ones"),
    "valve": Number(None, gt=0, doc="largest |valve command| / valve limit (laws with a valve; off by default)"),
    "stability_margin": Number(0.0, ge=0, unit="1/s", doc="spectral abscissa of the linearised loop ≤ −margin"),
}


def section(starts_doc: str, default_starts: list) -> Section:
    """The `optimize:` section of an optimisation kind."""
    return Section(fields={
        "objective": Free({"a_w_z": 1.0}, doc=f"metric: weight ({', '.join(METRICS)})"),
        "constraints": Section(fields=CONSTRAINT_FIELDS),
        "bounds": Free({}, doc="decision: [lower, upper]"),
        "limit_reasons": Free({}, doc="decision: the reason its bounds are physical limits, one text for both or "
                                      "{lower: text, upper: text}; an unnamed bound the optimum sits on is limiting"),
        "starts": ListOf(default_starts, item=Text(), min_length=1, doc=starts_doc),
        "random_starts": Integer(0, ge=0, le=MAX_RANDOM_STARTS, doc="seeded random starts inside the bounds"),
        "seed": Integer(1, ge=0, doc="seed of the random starts"),
        "smooth": Flag(True, doc="solve on the law's smooth twin (limits smoothed, ≤ 1 % of a limit), "
                                 "then re-simulate with the hard limits"),
        "max_iter": Integer(100, ge=1, le=MAX_ITERATIONS),
        "seeds": ListOf([], item=Integer(ge=0), doc="random-runway seeds the objective averages over "
                                                    "(default: the runway's own)"),
        "speeds": ListOf([], item=Number(gt=0, le=MAX_SPEED, unit="m/s"), doc="taxi speeds the objective averages over "
                                                                 "(default: the runway's own)"),
    })


def check_section(settings: dict, runway: dict, checker, key: str = "optimize") -> None:
    """Cross-field checks of the `optimize:` section (each error names its key)."""
    objective = settings.get("objective")
    if isinstance(objective, dict):
        if not objective:
            checker.error(f"{key}.objective", "needs at least one metric")
        for name, weight in objective.items():
            if name not in METRICS:
                checker.error(f"{key}.objective.{name}", f"unknown metric (allowed: {', '.join(METRICS)})")
            elif isinstance(weight, bool) or not isinstance(weight, (int, float)) or not np.isfinite(weight) \
                    or weight < 0:
                checker.error(f"{key}.objective.{name}", f"weight must be a number >= 0, got {weight!r}")
        if objective and all(isinstance(w, (int, float)) and w == 0 for w in objective.values()):
            checker.error(f"{key}.objective", "all weights are zero: there is nothing to minimise")
    if settings.get("seeds") and runway.get("type") != "random":
        checker.error(f"{key}.seeds", f"seeds need a random runway (runway.type: random), got {runway.get('type')!r}")
    if settings.get("speeds") and "speed" not in runway:
        checker.error(f"{key}.speeds", f"runway type {runway.get('type')!r} has no speed")


def check_bounds(settings: dict, allowed: dict, checker, key: str = "optimize.bounds", allowed_text: str = "") -> dict:
    """{decision: (lower, upper)} from `optimize.bounds` over the defaults `allowed`
    ({decision: (lower, upper)}); unknown names and lower > upper are errors."""
    out = dict(allowed)
    for name, value in (settings.get("bounds") or {}).items():
        if name not in allowed:
            checker.error(f"{key}.{name}", f"unknown decision (allowed: {allowed_text or ', '.join(allowed)})")
            continue
        if (not isinstance(value, (list, tuple)) or len(value) != 2
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) for v in value)):
            checker.error(f"{key}.{name}", f"expected [lower, upper], got {value!r}")
            continue
        if value[0] > value[1]:
            checker.error(f"{key}.{name}", f"lower bound {value[0]:g} is above the upper bound {value[1]:g}")
            continue
        out[name] = (float(value[0]), float(value[1]))
    return out


def check_limit_reasons(settings: dict, allowed, checker, key: str = "optimize.limit_reasons") -> dict:
    """{decision: {"lower": reason or None, "upper": reason or None}} from `optimize.limit_reasons`:
    per decision one non-empty text (both bounds) or {lower: text, upper: text}; unknown decisions
    and sides are errors. A bound named here is reported as a physical limit (optimize.holding)."""
    out = {}
    for name, value in (settings.get("limit_reasons") or {}).items():
        if name not in allowed:
            checker.error(f"{key}.{name}", f"unknown decision (allowed: {', '.join(allowed)})")
            continue
        if isinstance(value, str) and not value.strip():
            checker.error(f"{key}.{name}", "expected a non-empty text, got ''")
            continue
        sides = {"lower": value, "upper": value} if isinstance(value, str) else value
        if not isinstance(sides, dict) or not sides:
            checker.error(f"{key}.{name}", f"expected a text or {{lower: text, upper: text}}, got {value!r}"[:200])
            continue
        good = {}
        for side, reason in sides.items():
            if side not in ("lower", "upper"):
                checker.error(f"{key}.{name}.{side}", "unknown side (allowed: lower, upper)")
            elif not isinstance(reason, str) or not reason.strip():
                checker.error(f"{key}.{name}.{side}", f"expected a non-empty text, got {reason!r}"[:200])
            else:
                good[side] = reason.strip()
        out[name] = {"lower": good.get("lower"), "upper": good.get("upper")}
    return out


def runways(study) -> list:
    """[(label, runway)] the objective averages over: the study's runway, or one per seed / speed."""
    scenario, settings = study.scenario(), study.data["optimize"]
    seeds, speeds = settings["seeds"], settings["speeds"]
    if not seeds and not speeds:
        return [("runway", scenario.runway)]
    out = []
    for seed in seeds or [None]:
        for speed in speeds or [None]:
            overrides = {**({"seed": seed} if seed is not None else {}), **({"speed": speed} if speed is not None else {})}
            label = ", ".join(f"{k} {v:g}" for k, v in overrides.items())
            out.append((label, scenario.rebuild_runway(**overrides)))
    return out


def strokes(study) -> np.ndarray:
    """The struts' strokes (m, nose, left, right): limits, not in any parameter vector."""
    return np.array([study.parameters.values[f"stroke{i}"] for i in (1, 2, 3)])


def objective_of(metrics_by_runway: list, weights: dict) -> float:
    """The study's objective from each runway's metric values (equal weights over runways)."""
    return float(np.mean([sum(w * m[name] for name, w in weights.items() if w) for m in metrics_by_runway]))


def evaluate(study, gear: GearModel, constraint_limits: dict, aircraft=None) -> dict:
    """Re-simulate `gear` with CVODES on every runway of the objective; the metrics, the objective,
    the exact constraint values (maxima over every sample) and the stability verdict of each.
    `aircraft`: the AircraftParameters `gear` was built for (default the study's; a strut design
    changes the static state and the strut travel the verdict measures against)."""
    aircraft = aircraft or study.parameters
    scenario, weights = study.scenario(), study.data["optimize"]["objective"]
    names = [n for n, w in weights.items() if w]
    stroke = strokes(study)
    valve = valve_stroke_limit(gear.system, gear.parameters)
    per, results, failures = [], [], []
    worst = {}
    verdicts = []
    for label, runway in runways(study):
        try:
            result = run_case(scenario, gear, runway=runway, integrator="cvodes")
        except (DivergenceError, SolverError) as exc:
            failures.append(f"{label}: {exc}")
            continue
        results.append((label, result))
        per.append({"runway": label, **metric_values(result.columns, scenario.grid.output_dt, names)})
        for name in constraint_limits:
            if name == "valve" and valve is None:
                continue
            value = constraint_value(gear.system, result.columns, scenario.grid.output_dt, gear.parameters, stroke,
                                     name, valve)
            worst[name] = max(worst.get(name, -np.inf), value)
        verdicts.append(assess(gear.system, gear.parameters, result, aircraft))
    if failures:
        return {"objective": None, "failed": failures, "results": results, "per_runway": per,
                "stable": False, "reasons": failures, "verdicts": verdicts}
    constraints = {n: {"value": float(v), "limit": float(constraint_limits[n])} for n, v in worst.items()}
    margin = study.data["optimize"]["constraints"]["stability_margin"]
    if margin is not None and gear.law.active:
        constraints["stability"] = {"value": nlp.stability_abscissa(gear.system, gear.parameters), "limit": -margin}
    reasons = [f"{label}: {r}" for (label, _), v in zip(results, verdicts) for r in v["reasons"]]
    violated = [f"constraint {n}: {c['value']:.4g} > {c['limit']:.4g}" for n, c in constraints.items()
                if c["value"] > c["limit"]]
    return {"objective": objective_of(per, weights), "per_runway": per, "results": results,
            "constraints": constraints, "verdicts": verdicts, "stable": not reasons, "reasons": reasons,
            "violated": violated, "accepted": not reasons and not violated}


# Runways that are flat after their last bump, so the struts must come back to rest by the end of
# the record: there end_offset is on by default. On a rough runway (random, ISO 8608, a measured
# profile) the struts are still moving at the end and their end-window mean is a random number of a
# few mm: the verdict's relative return test (models.stability) judges those records.
FLAT_ENDING_RUNWAYS = ("paper_bumps", "bumps")


def constraint_limits(settings: dict, system, vector, runway_type: str = "paper_bumps") -> dict:
    """{constraint: limit} the study asks for (valve only where set and the law has a valve;
    end_offset by default where the runway ends flat)."""
    c = dict(settings["constraints"])
    if c.get("end_offset") is None and runway_type in FLAT_ENDING_RUNWAYS:
        c["end_offset"] = CONSTRAINTS["end_offset"][1]
    out = {name: c[name] for name in CONSTRAINTS if c.get(name) is not None}
    if "valve" in out and valve_stroke_limit(system, vector) is None:
        del out["valve"]
    return out


def scenarios_for_nlp(study, gear: GearModel) -> tuple:
    """The NLP's scenarios: each runway's input cubics and its static start."""
    out = []
    for label, runway in runways(study):
        coeffs = input_cubics(study.grid, gear.signal(runway))
        out.append(nlp.Scenario(label, coeffs, initial_state(gear, runway), study.grid))
    return tuple(out)


def multistart(study, gear: GearModel, decisions: tuple, starts: list, progress, aircraft=None) -> dict:
    """Build the NLP once (on the law's smooth twin unless `optimize.smooth` is false), run every
    start, re-simulate each optimum with CVODES and the hard limits; the best accepted one wins.
    `aircraft(values)`: the AircraftParameters of decision values {name: value} (a design's; default
    the study's). Returns {"problem", "runs", "best", "limits"}; a failed start is a record, never
    an exception."""
    settings = study.data["optimize"]
    limits = constraint_limits(settings, gear.system, gear.parameters, study.data["runway"]["type"])
    system = (smooth_twin(gear.system) or gear.system) if settings["smooth"] else gear.system
    stroke = strokes(study)
    spec = nlp.ProblemSpec(system, gear.parameters, decisions, scenarios_for_nlp(study, gear),
                           {n: float(w) for n, w in settings["objective"].items()}, limits, stroke,
                           settings["constraints"]["stability_margin"], study.data["simulation"]["max_step"],
                           {"max_iter": settings["max_iter"]}, study.data["simulation"]["jit"])
    began = time.perf_counter()
    problem = nlp.build(spec)
    progress.stage(f"NLP built in {time.perf_counter() - began:.1f} s: {len(decisions)} decisions, "
                   f"{len(spec.scenarios)} scenario(s), constraints {', '.join(problem.constraint_names) or 'none'}"
                   + (f", on the smooth twin {system.name}" if system is not gear.system else ""))
    runs = []
    for label, values in progress.iterate(starts, "starts"):
        run = nlp.solve(problem, values, label)
        if "values" in run:
            vector = nlp.parameter_vector(gear.system, gear.parameters, decisions, [run["values"][d.name] for d in decisions])
            check = evaluate(study, GearModel(gear.system, vector, gear.description), limits,
                             aircraft(run["values"]) if aircraft else None)
            run["resimulated_objective"] = check["objective"]
            run["accepted"] = bool(run["success"] and check.get("accepted", False))
            run["reasons"] = check["reasons"] + check.get("violated", []) + ([] if run["success"] else
                                                                              [f"IPOPT: {run['status']}"])
            run["vector"] = vector
            run["check"] = check
        else:
            run["accepted"], run["reasons"] = False, [run["status"]]
        runs.append(run)
        progress.stage(f"start {label}: {run['status']}, {run['iterations']} iterations, objective "
                       + (f"{run['objective']:.5g} (CVODES {run.get('resimulated_objective') or float('nan'):.5g})"
                          if "objective" in run else "–")
                       + (", accepted" if run["accepted"] else ", REJECTED: " + "; ".join(run["reasons"])))
    accepted = [r for r in runs if r["accepted"]]
    best = min(accepted, key=lambda r: r["resimulated_objective"]) if accepted else None
    return {"problem": problem, "runs": runs, "best": best, "limits": limits}


def random_starts(bounds: dict, scales: dict, count: int, seed: int) -> list:
    """`count` seeded starts, each decision uniform in [lower, min(upper, lower + 4·scale)]: inside
    the bounds and on the scale of the named starts (a 0–1000 range would put them all far out)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        values = {}
        for name, (lower, upper) in bounds.items():
            top = min(upper, lower + 4 * scales[name]) if np.isfinite(lower) else upper
            low = lower if np.isfinite(lower) else top - 8 * scales[name]
            values[name] = float(rng.uniform(low, top))
        out.append((f"random_{i + 1}", values))
    return out


def document(study, decisions: tuple, outcome: dict, evaluated: dict, began: float) -> dict:
    """optimization.json of an optimisation kind (docs/study_format.md §7.6b), without the kind's
    own `gains` / `parameters`: the record optimize.records.optimization_result composes (the
    optimum's decisions, every candidate's objective and verdict, the NLP-versus-CVODES gap, the
    constraints on the re-simulation, the solver record per start) as its plain dict."""
    settings = study.data["optimize"]
    return optimization_result(decisions, outcome, evaluated, settings["objective"],
                               [label for label, _ in runways(study)], settings["smooth"],
                               time.perf_counter() - began).to_dict()
