"""`sensitivity`: how much each named parameter moves the chosen metrics of one gear on one runway.

    method local    ∂m/∂p at the study's point for every parameter named (every Table 1 symbol,
                    tied groups such as ks_main, the gains of an active law, and the runway speed),
                    exact by reverse-mode AD through the fixed path (activegear.optimize.sensitivity),
                    shown as elasticities (p/m)·∂m/∂p in a table and a tornado chart.
    method sobol    first-order and total Sobol indices with confidence intervals: Saltelli sampling
                    and estimators of SALib (SALib.sample.sobol, SALib.analyze.sobol) over bounds.
    method morris   Morris screening (μ*, σ) by SALib.sample.morris / SALib.analyze.morris.

The global methods evaluate every sample through one batched Function (map on both cores); every
sample's loop is judged stable or not by its spectral abscissa at equilibrium (models.stability via
optimize.nlp.stability_abscissa) and a rejected sample is named; the indices are computed only when
no sample was rejected. The study's own point is also simulated on its own integrator (the exact map
for a linear loop), for the record, its verdict, and the gap between that path's metrics and the
fixed path's that the sensitivities differentiate. No physics here.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from activegear.models.parameters import SYMBOL_BY_NAME, SYMBOL_NAMES, bound_problems
from activegear.models.simulation import TimeGrid, input_cubics
from activegear.optimize import sensitivity as S
from activegear.optimize.objectives import METRICS, metric_values

from .. import report_sensitivity
from ..gear import GEAR, build_gear, refuse_sampled
from ..results import CaseResult, StudyResult
from ..scenario import build_stage, case_metrics, case_settings, run_case
from ..schema import Choice, Free, Integer, ListOf, Number, Section, Text
from ..study import Study, check_fixed_path, uses_fixed_path
from .kind import Kind
from .optimize_design import design_names

METHODS = ("local", "sobol", "morris")
TABLE1 = "table1"
SPEED = "speed"
# Runways read in space at distance V·t (speed acts through the input); the paper's bumps are in time.
SPACE_RUNWAYS = ("bumps", "random", "iso8608", "profile")
DEFAULT_METRICS = ["a_w_z", "a_w_pitch", "strut_travel_rms"]
MAX_CASES = 20_000

FIELDS = {
    "gear": GEAR,
    "sensitivity": Section(fields={
        "method": Choice("local", options=METHODS),
        "parameters": ListOf([TABLE1], item=Text(), min_length=1,
                             doc="Table 1 symbols, groups (ks_main, cs_nose, …), gains of the law, speed, "
                                 "or table1 (every Table 1 symbol)"),
        "metrics": ListOf(list(DEFAULT_METRICS), item=Text(), min_length=1, doc=f"of {', '.join(METRICS)}"),
        "bounds": Free({}, doc="global methods: parameter: [lower, upper] (default nominal × (1 ± relative))"),
        "relative": Number(0.2, gt=0, doc="global methods: default half-width of the bounds, fraction of nominal (< 1)"),
        "samples": Integer(64, ge=1, doc="sobol: Saltelli base N (a power of 2); morris: trajectories"),
        "levels": Integer(4, ge=2, doc="morris: grid levels"),
        "seed": Integer(1, ge=0),
        "confidence": Number(0.95, gt=0, doc="confidence level of the intervals (< 1)"),
        "max_cases": Integer(MAX_CASES, ge=1, doc="refuse a global run of more cases than this"),
    }),
}


def group_names(system) -> dict:
    """{name a study may give: the System parameters it sets} for this System: its own parameters,
    the Table 1 groups of optimize_design (ks_main, cs_nose, …) and its per-gear parameters tied
    over the mains (kp_main sets kp_left and kp_right, as optimize.pid.GAIN_PARAMETERS)."""
    names = system.parameter_names
    out = {n: (n,) for n in names}
    out.update(design_names())
    # a loop's per-gear parameters tied over the mains: kp_main = kp_left and kp_right, c_sky_main, …
    out.update({n[:-len("_left")] + "_main": (n, n[:-len("_left")] + "_right") for n in names
                if n.endswith("_left") and n[:-len("_left")] + "_right" in names})
    return out


def case_count(method: str, samples: int, dimension: int) -> int:
    """Model evaluations of a method: Saltelli N·(D + 2) (no second order), Morris N·(D + 1), local 1."""
    return {"local": 1, "sobol": samples * (dimension + 2), "morris": samples * (dimension + 1)}[method]


def prepare(data: dict, parameters, checker) -> dict:
    gear = build_gear(data["gear"], parameters, checker)
    settings, runway = data["sensitivity"], data["runway"]
    method = settings["method"]
    if gear is None:
        return {}
    if refuse_sampled(data["gear"], gear, checker, "for the sensitivity"):
        return {}
    if data["variability"]["seeds"]:
        checker.error("variability.seeds", "has no effect in a sensitivity study (it reruns no seeds): remove it, "
                                           "or vary runway.seed by hand")
    check_own_fixed_path(data, gear, parameters, checker)
    known = group_names(gear.system)
    chosen = []
    for i, name in enumerate(settings["parameters"] or []):
        key = f"sensitivity.parameters[{i}]"
        if name is None:
            continue
        if name == TABLE1:
            chosen += [n for n in SYMBOL_NAMES if n not in chosen]
        elif name == SPEED:
            if runway["type"] not in SPACE_RUNWAYS:
                checker.error(key, f"speed changes nothing on runway.type {runway['type']} (the paper's bumps are "
                                   f"given in time); use runway.type bumps (bumps placed in space)")
            elif method != "local":
                checker.error(key, f"speed changes the runway input of every case: only method local takes it "
                                   f"(got method {method})")
            elif SPEED not in chosen:
                chosen.append(SPEED)
        elif name in known:
            if name not in chosen:
                chosen.append(name)
        else:
            checker.error(key, f"unknown parameter {name!r} (allowed: {TABLE1}, {SPEED}, a Table 1 symbol such as "
                               f"ks2, a group such as ks_main or cs_nose, or a parameter of the {gear.system.name} "
                               f"loop: {', '.join(n for n in gear.system.parameter_names if n not in SYMBOL_NAMES) or 'none'})")
    for i, name in enumerate(settings["metrics"] or []):
        if name is not None and name not in METRICS:
            checker.error(f"sensitivity.metrics[{i}]", f"unknown metric {name!r} (allowed: {', '.join(METRICS)})")
    if method != "local" and runway["type"] in SPACE_RUNWAYS:
        for name in chosen:
            if set(known.get(name, ())) & {"a", "b"}:
                checker.error("sensitivity.parameters", f"{name} moves the mains' input on runway.type "
                                                        f"{runway['type']}: the global methods hold the input fixed; "
                                                        f"use method local (or runway.type paper_bumps)")
    if method != "local":
        try:
            import SALib  # noqa: F401
        except ImportError:
            checker.error("sensitivity.method", f"method {method} needs SALib: pip install 'activegear[sensitivity]'")
    relative, confidence = settings["relative"], settings["confidence"]
    if relative is not None and relative >= 1:
        checker.error("sensitivity.relative", f"must be < 1 (bounds nominal × (1 ± relative) stay positive), "
                                              f"got {relative:g}")
    if confidence is not None and confidence >= 1:
        checker.error("sensitivity.confidence", f"must be < 1, got {confidence:g}")
    bounds = {}
    given = settings["bounds"] or {}
    if given and method == "local":
        checker.error("sensitivity.bounds", "only the global methods (sobol, morris) take bounds")
    for name, value in given.items():
        key = f"sensitivity.bounds.{name}"
        if name not in chosen:
            checker.error(key, f"not one of sensitivity.parameters ({', '.join(chosen) or 'none'})")
            continue
        if (not isinstance(value, (list, tuple)) or len(value) != 2
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) for v in value)):
            checker.error(key, f"expected [lower, upper], got {value!r}")
            continue
        lower, upper = float(value[0]), float(value[1])
        if not lower < upper:
            checker.error(key, f"lower bound {lower:g} must be below the upper bound {upper:g}")
            continue
        symbols = known[name]
        if lower <= 0 and all(s in SYMBOL_BY_NAME for s in symbols):
            checker.error(key, f"{name} is a positive physical parameter: lower bound must be > 0, got {lower:g}")
            continue
        if lower < 0:
            checker.error(key, f"lower bound must be >= 0, got {lower:g}")
            continue
        # a bound is a value the run will use: the range aircraft.overrides takes applies to it
        problems = bound_problems(symbols, lower, upper)
        if problems:
            checker.error(key, problems[0])
            continue
        bounds[name] = (lower, upper)
    samples = settings["samples"]
    if method == "sobol" and isinstance(samples, int) and samples & (samples - 1):
        checker.error("sensitivity.samples", f"Saltelli's base N must be a power of 2 (SALib's Sobol' sequence), "
                                             f"got {samples}")
    if method != "local" and isinstance(samples, int) and isinstance(settings["max_cases"], int):
        count = case_count(method, samples, len(chosen))
        if count > settings["max_cases"]:
            checker.error("sensitivity.samples", f"{samples} samples of {len(chosen)} parameters is {count} cases "
                                                 f"with method {method}, more than sensitivity.max_cases "
                                                 f"({settings['max_cases']}); raise max_cases to confirm "
                                                 f"(--set sensitivity.max_cases={count})")
    if method == "morris" and isinstance(settings["levels"], int) and settings["levels"] % 2:
        checker.error("sensitivity.levels", f"Morris needs an even number of levels, got {settings['levels']}")
    groups = {n: known[n] for n in chosen if n != SPEED}
    if not groups and chosen:
        checker.error("sensitivity.parameters", "speed alone: name at least one System parameter beside it")
    return {"gear": gear, "groups": groups, "speed": SPEED in chosen, "bounds": bounds}


def check_own_fixed_path(data: dict, gear, parameters, checker) -> None:
    """The sensitivities always run on the fixed RK4 path (whatever simulation.integrator says): its
    size and step stability, as activegear.study checks them for a study that uses it (once: not
    again when the study's integrator already takes that path)."""
    sim = data["simulation"]
    if uses_fixed_path(data, sim, data["variability"], gear.linear and gear.sampled is None):
        return  # activegear.study checks it
    duration, output_dt = sim["duration"], sim["output_dt"]
    n = duration / output_dt
    if not (0 < output_dt <= duration and abs(n - round(n)) <= 1e-9 * max(1.0, n)):
        return  # the grid's own error comes from activegear.study
    check_fixed_path(sim, TimeGrid(duration, output_dt), [("aircraft", parameters)], [("gear", data["gear"])],
                     checker)


def inputs(study: Study, gear) -> tuple[np.ndarray, np.ndarray]:
    """The runway input cubics of the study's gear and the ground under the wheels at t = 0."""
    coeffs = input_cubics(study.grid, gear.signal(study.runway))
    return coeffs, np.asarray(study.runway.elevation(np.zeros(1))[0], float)


def _rate(study: Study, gear):
    """u̇(t) in the gear's input columns (zeros beyond the three runway inputs)."""
    n = gear.system.n_inputs

    def rate(t):
        r = np.asarray(study.runway.elevation_rate(np.asarray(t, float)), float)
        return r if n == 3 else np.hstack([r, np.zeros((r.shape[0], n - 3))])
    return rate


def run(study: Study, progress) -> StudyResult:
    began = time.perf_counter()
    settings, built = study.data["sensitivity"], study.built
    gear, groups = built["gear"], built["groups"]
    scenario, sim = study.scenario(), study.data["simulation"]
    metrics_names = list(dict.fromkeys(settings["metrics"]))
    progress.begin(f"building the sensitivity Function ({len(groups)} parameters, fixed-path RK4 with its adjoint)")
    problem = S.build(gear.system, gear.parameters, groups, study.grid, metrics_names, sim["max_step"], sim["jit"])
    progress.stage(f"built the sensitivity Function ({len(groups)} parameters, {len(metrics_names)} metrics, "
                   f"fixed-path RK4 with its adjoint) in {problem.build_s:.1f} s")
    coeffs, g0 = inputs(study, gear)
    method = settings["method"]
    if method == "local":
        result = local(study, gear, problem, coeffs, g0, built["speed"])
    else:
        result = global_indices(study, problem, coeffs, g0, method, built["bounds"], progress)
    # The study's own point on the study's integrator: record, verdict, and the fixed path's gap to it.
    build_stage(scenario, gear, progress)
    nominal = run_case(scenario, gear)
    metrics = case_metrics(scenario, nominal, study.parameters, study.name, "sensitivity", gear)
    own = metric_values(nominal.columns, study.grid.output_dt, metrics_names)
    fixed = problem.values(problem.nominal(), coeffs, g0)
    result["nominal"] = {"integrator": nominal.solver["integrator"],
                         "metrics": {n: float(own[n]) for n in metrics_names},
                         "fixed_path_metrics": {n: float(v) for n, v in zip(metrics_names, fixed)},
                         "relative_gap": {n: float(v / own[n] - 1) if own[n] else None
                                          for n, v in zip(metrics_names, fixed)}}
    result["wall_s"] = time.perf_counter() - began
    result["build_s"] = problem.build_s
    verdict = metrics["stability"]  # models.stability.assess on the study's own record
    result["verdict"] = {"stable": bool(verdict["stable"]), "reasons": list(verdict["reasons"])}
    metrics["sensitivity"] = result
    code = 0
    if result.get("rejected", 0):
        code = 1
        progress.always(f"error: {result['rejected']} sample(s) rejected as unstable or diverged"
                        + (": no indices" if method != "local" else "")
                        + " (see metrics.json sensitivity.rejected_cases)")
    if not verdict["stable"]:
        code = 1
        progress.always("error: the study's point is rejected by its stability verdict: " + "; ".join(verdict["reasons"])
                        + " — its sensitivities describe no usable result")
    progress.stage(f"{method} sensitivities in {result['wall_s']:.1f} s")
    case = CaseResult.of(nominal, metrics, case_settings(study.data, gear), folder="")
    return StudyResult(study.data, "sensitivity", code, metrics, {"main": case}, write)


def local(study: Study, gear, problem: S.Sensitivity, coeffs, g0, speed: bool) -> dict:
    """Elasticities at the study's point; speed (and the wheelbase on bumps placed in space) through
    the input's exact derivative."""
    terms = {}
    runway = study.data["runway"]
    if runway["type"] in SPACE_RUNWAYS:
        V = float(runway["speed"])
        rate = _rate(study, gear)
        if speed:
            terms[SPEED] = (V, S.speed_input(study.grid, rate, V), None)
        if runway["type"] == "bumps":
            wheelbase = S.wheelbase_input(study.grid, rate, V)
            for i, (name, members) in enumerate(problem.groups.items()):
                share = sum(m in ("a", "b") for m in members)
                if share:
                    terms[f"{name} (wheelbase)"] = (None, share * wheelbase, i)
    began = time.perf_counter()
    out = S.local(problem, coeffs, g0, terms)
    wall = time.perf_counter() - began
    verdict = problem.abscissae(problem.nominal()[:, None])[0]
    rows = []
    for j, name in enumerate(out["names"]):
        for k, metric in enumerate(problem.metrics):
            rows.append({"metric": metric, "parameter": name, "value": float(out["values"][j]),
                         "metric_value": float(out["metrics"][k]), "derivative": float(out["gradient"][k, j]),
                         "elasticity": float(out["elasticities"][k, j]), "how": out["how"][j]})
    return {"method": "local", "parameters": out["names"], "metrics": list(problem.metrics),
            "values": {n: float(v) for n, v in zip(out["names"], out["values"])},
            "metric_values": {m: float(v) for m, v in zip(problem.metrics, out["metrics"])},
            "elasticities": {m: {n: float(out["elasticities"][k, j]) for j, n in enumerate(out["names"])}
                             for k, m in enumerate(problem.metrics)},
            "how": dict(zip(out["names"], out["how"])), "rows": rows, "gradient_wall_s": wall,
            "spectral_abscissa": float(verdict), "stable": bool(verdict < 0), "rejected": int(verdict >= 0),
            "rejected_cases": [] if verdict < 0 else [{"case": "nominal", "spectral_abscissa": float(verdict)}]}


def global_indices(study: Study, problem: S.Sensitivity, coeffs, g0, method: str, bounds: dict, progress) -> dict:
    """Sobol (Saltelli) or Morris by SALib over the bounds; every sample judged by its loop's stability."""
    settings = study.data["sensitivity"]
    nominal = problem.nominal()
    relative = settings["relative"]
    box = [list(bounds.get(n, (v * (1 - relative), v * (1 + relative)))) for n, v in zip(problem.names, nominal)]
    salib = S.salib_problem(problem.names, box)
    seed, N, level = settings["seed"], settings["samples"], settings["confidence"]
    X = S.global_sample(method, salib, N, seed, settings["levels"])
    began = time.perf_counter()
    abscissae = problem.abscissae(X.T)
    Y = problem.batch(X.T, coeffs, g0)
    wall = time.perf_counter() - began
    progress.stage(f"evaluated {X.shape[0]} cases in {wall:.1f} s ({X.shape[0] / wall:.0f} cases/s, batched on "
                   f"{S.THREADS} threads)")
    bad = [j for j in range(X.shape[0]) if abscissae[j] >= 0 or not np.all(np.isfinite(Y[:, j]))]
    rejected = [{"case": j, "values": dict(zip(problem.names, map(float, X[j]))),
                 "spectral_abscissa": float(abscissae[j]),
                 "reason": "unstable loop" if abscissae[j] >= 0 else "diverged (non-finite metric)"} for j in bad]
    out = {"method": method, "parameters": list(problem.names), "metrics": list(problem.metrics),
           "bounds": dict(zip(problem.names, box)), "cases": int(X.shape[0]), "samples": N, "seed": seed,
           "confidence": level, "evaluation_wall_s": wall, "cases_per_s": X.shape[0] / wall,
           "rejected": len(bad), "rejected_cases": rejected[:50],
           "largest_spectral_abscissa": float(np.max(abscissae)),
           "metric_range": {m: [float(np.min(Y[k])), float(np.max(Y[k]))] for k, m in enumerate(problem.metrics)},
           "indices": {}, "rows": []}
    if method == "morris":
        out["levels"] = settings["levels"]
    if bad:
        return out
    for k, metric in enumerate(problem.metrics):
        table = S.global_indices(method, salib, X, Y[k], level, seed, settings["levels"])
        out["indices"][metric] = table
        out["rows"] += [{"metric": metric, "parameter": n, "lower": box[j][0], "upper": box[j][1], **table[n]}
                        for j, n in enumerate(problem.names)]
    return out


def write(out: Path, result: StudyResult) -> None:
    report_sensitivity.write(out, result.study, result.metrics, result.case)


KIND = Kind("sensitivity", FIELDS, prepare, run,
            "local (exact AD elasticities) or global (Sobol, Morris by SALib) sensitivities of chosen metrics")
