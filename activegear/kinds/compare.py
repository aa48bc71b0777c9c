"""`compare`: several gear configurations (cases) on one or more runways (scenarios), side by side.

Every case runs on every scenario with the same simulator settings; each pair writes
cases/<case>/ (one scenario) or cases/<scenario>-<case>/ with its timeseries.csv and metrics.json.
The top-level metrics.json holds the `cases` map, per-scenario comparisons against the reference case,
the paper's Tables 4 and 6 rebuilt side by side where a scenario and its aircraft are the paper's
(scenario.paper_case; otherwise `paper_case` says how they differ), and an optional
servo-gain sweep (one System, its G entries varied: nothing is rebuilt per point) of a case whose
law offers one. Gear types are handled through the law registry (activegear.gear.GEAR_LAWS): no line
here names one.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from activegear.models import coupling_audit as CA
from activegear.models import metrics as M
from activegear.models.errors import RunFailure
from activegear.models.plant import COUPLINGS
from activegear.models.analysis import (RMS_QUANTITIES, WINDOW_QUANTITIES, best_point, bump_claims,  # noqa: F401
                                        case_comparison as comparison, curve_end, displacement_score,
                                        mean_window_change, point_score, preview_effect, random_claims, strut_mean,
                                        table4_side_by_side, table6_side_by_side, paper_side_by_side,
                                        BUMP_SHORT, RANDOM_SHORT, STABILITY_KEYS, sweep_metric, sweep_point_verdict)
from activegear.models.records import RecordMetrics
from activegear.models.simulation import INTEGRATORS
from activegear.models.stability import assess

from .. import report_compare
from ..results import CaseResult, StudyResult
from ..gear import GEAR, GEAR_LAWS, build_gear, check_control_interval, check_preview, is_active
from ..scenario import (Scenario, build_stage, case_settings, initial_state, case_metrics, contact_outcome,
                        paper_aircraft_differences, paper_case, paper_reproduction, run_case, seed_spread,
                        sigma_equivalence)
from ..schema import Choice, Flag, Free, ListOf, MapOf, Number, Pair, Section, Text
from ..parallel import jobs, ordered_map
from ..runways import RUNWAY, build_runway
from ..study import (COMMON_FIELDS, SAFE_NAME, Study, build_parameters, check_name, check_simulation, check_variability,
                     check_windows)
from .kind import Kind
from .optimal_control import CONTROLLER as BOUND_CONTROLLER
from .optimal_control import FIELDS as BOUND_FIELDS
from .optimal_control import check_bound_interval, compute_bound, exact_objective, plain_controller_name

CASE = Section(fields={"name": Text(), "gear": GEAR, "aircraft": Section(fields={
    "preset": Choice(None, options=COMMON_FIELDS["aircraft"].fields["preset"].options), "overrides": Free(None)})})
SIMULATION_OVERRIDES = Section(fields={k: type(v)(**{**v.__dict__, "default": None})
                                       for k, v in COMMON_FIELDS["simulation"].fields.items()})
SCENARIO = Section(fields={
    "name": Text(),
    "runway": RUNWAY,
    "simulation": SIMULATION_OVERRIDES,
    "windows": MapOf(None, item=Pair()),
    "variability": Section(fields={k: type(v)(**{**v.__dict__, "default": None})
                                   for k, v in COMMON_FIELDS["variability"].fields.items()}),
})
DEFAULT_FACTORS = [0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0]
SWEEP = Section(fields={
    "enabled": Flag(False),
    "case": Text(None, doc="the case whose servo gain is swept (its law must offer the sweep); default: the "
                          "first such case"),
    "factors": ListOf(DEFAULT_FACTORS, item=Number(ge=0), min_length=1,
                      doc="multiples of the case's G (G = 0, the passive gear, is always run: it is the base)"),
    "extend": Flag(True, doc="past the last factor, keep doubling G while the curve still improves on "
                             "accepted points (until the score turns, a point is rejected, or max_factor)"),
    "max_factor": Number(1024.0, gt=0, doc="the largest G factor `extend` goes to"),
    "valve_signs": ListOf([1, -1], item=Choice(options=(1, -1)), min_length=1),
    "couplings": ListOf(list(COUPLINGS), item=Choice(options=COUPLINGS), min_length=1),
    "integrator": Choice("fixed", options=INTEGRATORS),
})
OPTIMAL_CONTROL = Section(fields={
    "enabled": Flag(False, doc="compute the optimal-control bound (optimize/bound.py) on one scenario and score "
                               "every case against it"),
    "scenario": Text(None, doc="the scenario it is computed on; default: the first"),
    "integrator": Choice("fixed", options=("fixed", "cvodes"),
                         doc="the re-simulation of the bound's force history (optimal_control itself: CVODES)"),
    **BOUND_FIELDS["bound"].fields,
    "controllers": ListOf([], item=BOUND_CONTROLLER,
                          doc="further gear sections (name + gear, as a case) run on the bound's scenario only and "
                              "scored against the bound: a costly law (an MPC) beside the cases without running it "
                              "on every scenario and seed"),
})
FIELDS = {
    "cases": ListOf(item=CASE, min_length=1),
    "optimal_control": OPTIMAL_CONTROL,
    "reference_case": Text(None, doc="the case others are compared with; default: the first"),
    "scenarios": ListOf([], item=SCENARIO, doc="runways to run every case on; default: the top-level runway"),
    "servo_gain_sweep": SWEEP,
}


def _merge(base: dict, override: dict | None) -> dict:
    return {k: (override[k] if override and override.get(k) is not None else v) for k, v in base.items()}


def prepare(data: dict, parameters, checker) -> dict:
    cases = []
    names = [c["name"] for c in data["cases"]]
    for i, case in enumerate(data["cases"]):
        key = f"cases[{i}]"
        check_name(case["name"], checker, key=f"{key}.name")  # it names the case's folder
        if names.count(case["name"]) > 1 and names.index(case["name"]) == i:
            checker.error(f"{key}.name", f"duplicate case name {case['name']!r}")
        aircraft = _merge(data["aircraft"], case["aircraft"])
        case["aircraft"] = aircraft
        params = build_parameters(aircraft, checker, key=f"{key}.aircraft")
        gear = build_gear(case["gear"], params, checker, key=f"{key}.gear") if params is not None else None
        cases.append((case["name"], params, gear))
    reference = data["reference_case"] or names[0]
    if reference not in names:
        checker.error("reference_case", f"unknown case {reference!r} (allowed: {', '.join(names)})")
    data["reference_case"] = reference

    scenarios = []
    raw = data["scenarios"] or [{"name": "main", "runway": data["runway"], "simulation": None, "windows": None,
                                 "variability": None}]
    seen = set()
    for i, entry in enumerate(raw):
        key = f"scenarios[{i}]" if data["scenarios"] else ""
        if not SAFE_NAME.fullmatch(entry["name"]) or entry["name"] in seen:
            checker.error(f"{key}.name", f"must be a unique plain name, got {entry['name']!r}")
        seen.add(entry["name"])
        simulation = _merge(data["simulation"], entry["simulation"])
        variability = _merge(data["variability"], entry["variability"])
        entry["simulation"], entry["variability"] = simulation, variability
        check_variability(variability, entry["runway"], checker, key=f"{key}.variability".lstrip("."))
        grid = check_simulation(simulation, checker, key=f"{key}.simulation".lstrip("."))
        if grid is None:
            continue
        runway = build_runway(entry["runway"], parameters, grid.duration, checker.base_dir, checker,
                              key=f"{key}.runway".lstrip("."))
        windows = entry["windows"] if entry["windows"] is not None else (data["windows"] if not data["scenarios"] else {})
        holder = {"windows": windows, "runway": entry["runway"]}
        check_windows(holder, grid, checker, key=f"{key}.windows".lstrip("."))
        entry["windows"] = holder["windows"]
        if runway is not None:
            scenarios.append(Scenario(entry["name"], entry["runway"], runway, grid, simulation, holder["windows"],
                                      data["settling"], variability, parameters, checker.base_dir,
                                      checker.source))
    sweep = data["servo_gain_sweep"]
    if sweep["enabled"]:
        sweepable = [n for n, c in zip(names, data["cases"]) if GEAR_LAWS[c["gear"]["type"]].servo_gain_sweep]
        laws = " or ".join(name for name, law in GEAR_LAWS.items() if law.servo_gain_sweep)
        sweep["case"] = sweep["case"] or (sweepable[0] if sweepable else None)
        if sweep["case"] not in sweepable:
            checker.error("servo_gain_sweep.case", f"needs a {laws} case ({laws} cases: {', '.join(sweepable) or 'none'})")
    bound = data["optimal_control"]
    if bound["enabled"]:
        known = [sc.name for sc in scenarios]
        bound["scenario"] = bound["scenario"] or (known[0] if known else None)
        if known and bound["scenario"] not in known:
            checker.error("optimal_control.scenario", f"unknown scenario {bound['scenario']!r} (allowed: {', '.join(known)})")
        chosen = next((sc for sc in scenarios if sc.name == bound["scenario"]), None)
        if chosen is not None:
            check_bound_interval(bound, chosen.grid, checker, "optimal_control.control_interval")
        w = bound["weights"]
        if all(isinstance(w[k], float) for k in w) and w["bounce"] + w["pitch"] + w["roll"] + w["strut"] == 0:
            checker.error("optimal_control.weights", "all weights on the objective are zero (bounce, pitch, roll, "
                                                     "strut): nothing to minimise")
    extra = _bound_controllers(bound, names, parameters, next((sc for sc in scenarios if sc.name == bound["scenario"]),
                                                              None), checker)
    return {"cases": cases, "scenarios": scenarios, "bound_controllers": extra}


def _bound_controllers(bound: dict, case_names: list, parameters, scenario, checker) -> list:
    """(name, GearModel) of optimal_control.controllers, checked against the bound's scenario."""
    out, names = [], [c["name"] for c in bound["controllers"]]
    if bound["controllers"] and not bound["enabled"]:
        checker.error("optimal_control.controllers", "needs optimal_control.enabled: true (they are scored against "
                                                     "the bound)")
        return out
    for i, entry in enumerate(bound["controllers"]):
        key = f"optimal_control.controllers[{i}]"
        name = entry["name"]
        if not plain_controller_name(name):
            checker.error(f"{key}.name", f"must be a plain name other than 'bound', got {name!r}")
            continue
        if name in case_names or names.index(name) != i:
            checker.error(f"{key}.name", f"duplicate name {name!r} (the cases' and controllers' names must differ)")
            continue
        gear = build_gear(entry["gear"], parameters, checker, key=f"{key}.gear")
        if gear is None or scenario is None:
            continue
        check_control_interval(entry["gear"], scenario.grid, checker, f"{key}.gear")
        check_preview(entry["gear"], scenario.runway_data, checker, f"{key}.gear")
        out.append((name, gear))
    return out


def optimal_control_entry(study: Study, scenario: Scenario, results: dict, single: bool, progress) -> dict:
    """The optimal-control bound on `scenario` (optimize.bound: one QP, forces held over the control
    interval, full runway knowledge) and every case's score on the same objective (the same code,
    optimize.bound.objective_terms), with the share of the bound's improvement over the reference
    case each one reaches; and every case and the bound in a_v and a_w per axis with their changes
    (optimize.bound.comfort_comparison). The bound's force history is re-simulated on the forced plant."""
    from activegear.optimize import bound as B
    from activegear.optimize import records as R

    section = study.data["optimal_control"]
    began = time.perf_counter()
    computed = compute_bound(section, study.parameters, scenario, progress, section["integrator"])
    weights, f_max, solution, run = computed["weights"], computed["f_max"], computed["solution"], computed["run"]
    bound, limits, dt = computed["score"], computed["limits"], scenario.grid.output_dt
    reference = study.data["reference_case"]
    scores, comforts, motions = {}, {}, {}
    for name, _, gear in study.built["cases"]:
        case = results[case_folder(scenario, name, single)]
        scores[name] = B.objective_score(case.columns, dt, weights, f_max).total
        comforts[name] = case.metrics["comfort"]
        motions[name] = B.record_motion(case.columns)
    controllers, bound_records = {}, {}
    for name, gear in study.built.get("bound_controllers", []):
        build_stage(scenario, gear, progress)
        result = run_case(scenario, gear)
        metrics = case_metrics(scenario, result, study.parameters, study.name, "simulate", gear)
        scores[name] = B.objective_score(result.columns, dt, weights, f_max).total
        comforts[name] = metrics["comfort"]
        motions[name] = B.record_motion(result.columns)
        bound_records[name] = result.columns
        controllers[name] = {k: metrics[k] for k in ("gear", "stability", "controller", "peaks", "actuator_power_W",
                                                     "comfort", "lift_off", "solver") if k in metrics}
        progress.stage(f"{scenario.name}: {name} beside the bound, J = {scores[name]:.6g} (m/s²)² "
                       f"({result.solver['integrator']}, {result.solver['wall_s']:.2f} s)")
    comforts["bound"] = B.record_comfort(run.t, run.columns)
    motions["bound"] = B.record_motion(run.columns)
    # every record and the bound scored by the exact J with its tail, as the optimal_control kind does
    records = {name: (results[case_folder(scenario, name, single)].columns, scores[name])
               for name, _, _ in study.built["cases"]}
    records.update({name: (columns, scores[name]) for name, columns in bound_records.items()})
    records["bound (sampled QP)"] = (run.columns, bound.total)
    exact = exact_objective(section, study.parameters, scenario, computed, records, progress)
    comparison = B.comfort_comparison(comforts, {**scores, "bound": bound.total}, reference, motions)
    return R.bound_comparison(scenario.name, scores, bound, comparison, section, f_max, reference, solution,
                              run.solver["integrator"], time.perf_counter() - began,
                              B.constraint_report(run.columns, limits), controllers, exact).to_dict()


def case_folder(scenario: Scenario, case: str, single: bool) -> str:
    return case if single else f"{scenario.name}-{case}"


def reproduction_side_by_side(scenario: Scenario, per_case: dict, gears: dict, reference: str) -> dict | None:
    """Paper passive | model passive | paper active | each active case (any law but the passive
    gear), for Tables 4 or 6 (the record: models.analysis.paper_side_by_side)."""
    passive = [n for n, g in gears.items() if not is_active(g)]
    active = [n for n, g in gears.items() if is_active(g)]
    if not passive or not (scenario.is_paper_bumps() or scenario.is_paper_random()):
        return None
    base = passive[0] if reference not in passive else reference
    return paper_side_by_side("table4" if scenario.is_paper_bumps() else "table6", per_case, base, active)


def paper_case_of_cases(scenario: Scenario, cases: list, gears: dict, reference: str) -> dict | None:
    """Whether the paper's table applies to this scenario's cases (scenario.paper_case, by value): the
    runway must be the paper's, and the passive column needs a passive case on the paper's aircraft
    (the reference case if it is one); active cases on another aircraft are left out of the table,
    each with its differences. None for a runway the paper has no table for. Returns the
    paper_case record with `cases` (those the table is rebuilt for) and `excluded_cases`."""
    runway = scenario.paper_runway_differences()
    if runway is None:
        return None
    aircraft = {name: paper_aircraft_differences(params) for name, params, _ in cases}
    passive = [n for n, _, _ in cases if not is_active(gears[n])]
    usable = [n for n in passive if not aircraft[n]]
    differences = list(runway)
    if not passive:
        differences.append("no passive case (the paper's passive column needs one)")
    elif not usable:
        base = reference if reference in passive else passive[0]
        differences += [f"{d} in case `{base}`" for d in aircraft[base]]
    eligible = [n for n, _, _ in cases if not aircraft[n]]
    return {"table": "Table 4" if scenario.runway_data["type"] == "paper_bumps" else "Table 6",
            "paper_case": not differences, "differences": differences,
            "cases": eligible if not differences else [],
            "excluded_cases": {n: d for n, d in aircraft.items() if d}}


def passive_reproduction(scenario: Scenario, metrics: dict, result) -> None:
    """A passive case on the paper's scenario gets the simulate kind's reproduction block: the
    strut-travel evidence (Table 4) or the σ equivalence over its seeds (Table 6). Only a passive
    (linear) gear: the σ scaling does not hold for a saturating loop."""
    reproduction = paper_reproduction(scenario, metrics, result, "passive")
    if reproduction is None:
        return
    reproduction["kind"] = "table4" if scenario.is_paper_bumps() else "table6"
    if reproduction["kind"] == "table6" and "variability" in metrics:
        reproduction["sigma_equivalent_m"] = sigma_equivalence(reproduction, metrics["variability"],
                                                               reproduction["sigma_m"])
    metrics["reproduction"] = reproduction




def _finite(result) -> float | None:
    """The first output time at which a state column is not finite (None if all are)."""
    bad = np.zeros(result.t.size, dtype=bool)
    for column in ("bounce", "pitch", "roll", "strut_nose", "strut_left", "strut_right"):
        bad |= ~np.isfinite(result[column])
    return float(result.t[np.argmax(bad)]) if bad.any() else None


def scored_quantities(scenario: Scenario, result, rec: dict | None = None) -> dict:
    """What a sweep point's score is computed from (models.analysis.sweep_score): per window the
    peak-to-peak bounce acceleration and bounce, and the record's RMS bounce acceleration and bounce
    (about its mean, as models.metrics.record_metrics gives it). The one definition for the sweep's
    points and the coupling audit's replays, so that their scores compare like with like. `rec`:
    record_metrics(result) if already computed."""
    out = {}
    if scenario.windows:
        w = M.window_metrics(result, scenario.windows, scenario.event_starts())
        out["windows"] = {k: {"bounce_acc_p2p": v["bounce_acc_p2p"], "bounce_p2p": v["bounce_p2p"]} for k, v in w.items()}
    rec = M.record_metrics(result) if rec is None else rec
    out["rms"] = {"bounce_acc": rec["rms"]["bounce_acc"], "bounce": rec["rms"]["bounce"]}
    return out


def sweep_point(scenario: Scenario, model, params, factor: float, integrator: str) -> tuple[dict, object]:
    """Simulate one point and give its metrics and verdict (without the score, which needs G = 0)."""
    servo_gain = model.law.servo_gain_sweep.servo_gain(model.parameters)
    point = {"factor": float(factor), "servo_gain": dict(zip(M.GEARS, servo_gain))}
    try:
        result = run_case(scenario, model, integrator=integrator)
    except RunFailure as exc:
        result = None
        diverged = f"diverged: {exc}"
    else:
        at = _finite(result)
        diverged = None if at is None else f"diverged: non-finite state at t = {at:.3f} s"
    if diverged:
        point.update({"diverged": True, "accepted": False, "reasons": [diverged], "reason_codes": ["diverged"],
                      "lift_off": None,
                      "force_abs_max": {g: None for g in M.GEARS}, "stability": {"accepted": False, "reasons": [diverged]}})
        return point, None
    rec = M.record_metrics(result)
    point.update(scored_quantities(scenario, result, rec))
    verdict = assess(model.system, model.parameters, result, params, model.sampled)
    point.update(sweep_point_verdict(RecordMetrics.from_dict(rec), verdict))
    return point, result


def _sweep_model(gear, system, factor: float, sign: int):
    """The case's gear on `system` with its servo gains × factor and valve sign `sign` (its law's
    ServoGainSweep)."""
    vector = gear.law.servo_gain_sweep.scaled(gear.parameters, factor, sign)
    return type(gear)(system, vector, gear.description, gear.linear)


def sweep_factors(sweep: dict) -> list[float]:
    """The listed factors, sorted, with G = 0 (the base of every score) first."""
    return sorted({0.0, *map(float, sweep["factors"])})


def sweeps_on(study: Study, scenario: Scenario) -> bool:
    """Whether the servo-gain sweep runs on `scenario`: enabled, and the paper's bump or random case
    or the study's only scenario."""
    return bool(study.data["servo_gain_sweep"]["enabled"]) and (
        scenario.is_paper_bumps() or scenario.is_paper_random() or len(study.built["scenarios"]) == 1)


def sweep_system(scenario: Scenario, gear, coupling: str, sweep: dict, progress):
    """The sweep's closed-loop System under `coupling`, its simulation built (compiled) for `scenario`."""
    system = gear.law.servo_gain_sweep.system(coupling, gear.description)
    progress.begin(f"{scenario.name}: building the G sweep's loop ({coupling} coupling)", after=1.0)
    build_stage(scenario, _sweep_model(gear, system, 1.0, sweep["valve_signs"][0]), progress, sweep["integrator"])
    return system


def servo_gain_sweep(study: Study, scenario: Scenario, progress) -> dict:
    """The paper's metric (or the RMS change without windows) against multiples of the case's G,
    for each valve sign and coupling: one closed-loop System per (coupling, lag) structure,
    parameters varied per point. Every point carries its stability verdict; rejected points are
    kept, with their reasons, and never chosen as a curve's best. With `extend`, a curve goes on
    doubling G past the last factor while it still improves on accepted points."""
    sweep = study.data["servo_gain_sweep"]
    name, params, gear = next(c for c in study.built["cases"] if c[0] == sweep["case"])
    start = time.perf_counter()
    factors = sweep_factors(sweep)
    # built (compiled) here, before the workers start: they inherit it
    systems = {coupling: sweep_system(scenario, gear, coupling, sweep, progress) for coupling in sweep["couplings"]}
    tasks = [(coupling, sign) for coupling in sweep["couplings"] for sign in sweep["valve_signs"]]
    bar = progress.counter(len(tasks), f"G sweep ({scenario.name}: {len(factors)} factors × {len(tasks)} curves)")
    curves = ordered_map(sweep_curve, (scenario, gear, params, sweep, factors, systems), tasks, bar)
    return {"case": name, "scenario": scenario.name, "integrator": sweep["integrator"],
            "metric": sweep_metric(bool(scenario.windows)), "score_unit": "%",
            "metric_short": BUMP_SHORT if scenario.windows else RANDOM_SHORT,
            "base_servo_gain": dict(zip(M.GEARS, gear.law.servo_gain_sweep.servo_gain(gear.parameters))),
            "curves": curves,
            "wall_s": time.perf_counter() - start}


def sweep_curve(context, task) -> dict:
    """One curve of the servo-gain sweep (a task of activegear.parallel): every listed factor, then
    the extension while it still improves (a curve is sequential: each doubling looks at the last)."""
    scenario, gear, params, sweep, factors, systems = context
    coupling, sign = task
    system = systems[coupling]
    points = [sweep_point(scenario, _sweep_model(gear, system, factor, sign), params, factor, sweep["integrator"])[0]
              for factor in factors]
    base = points[0]
    for p in points:
        p["score"], p["displacement_score"] = point_score(p, base), displacement_score(p, base)
    end = curve_end(points) or {"reason": "still improving at the last listed factor", "factor": points[-1]["factor"]}
    if sweep["extend"]:
        end = _extend(points, base, scenario, gear, system, params, sign, sweep)
    return {"coupling": coupling, "valve_sign": sign, "points": points, "best": best_point(points), "ends": end}


def _extend(points, base, scenario, gear, system, params, sign, sweep) -> dict:
    """Double G past the last point until the run of improvement ends (curve_end) or max_factor."""
    while (stop := curve_end(points)) is None:
        factor = points[-1]["factor"] * 2 if points[-1]["factor"] > 0 else 1.0
        if factor > sweep["max_factor"]:
            return {"reason": "max_factor", "factor": points[-1]["factor"]}
        point = sweep_point(scenario, _sweep_model(gear, system, factor, sign), params, factor, sweep["integrator"])[0]
        point["score"], point["displacement_score"] = point_score(point, base), displacement_score(point, base)
        point["extended"] = True
        points.append(point)
    return stop


def coupling_audit(study: Study, scenario: Scenario, sweep: dict) -> dict | None:
    """For the paper-coupling point of the sweep that the paper's claim rests on (the best accepted
    point of the `paper` curves): the net external force its actuators put on the aircraft, and the
    same force histories replayed open loop under both couplings (docs/model.md §2; models.coupling_audit)."""
    paper_curves = [c for c in sweep["curves"] if c["coupling"] == "paper"]
    if not paper_curves:
        return None
    name, params, gear = next(c for c in study.built["cases"] if c[0] == sweep["case"])
    out = {"metric": sweep["metric"], "signs": {}}
    for curve in paper_curves:
        out["signs"][f"{curve['valve_sign']:+d}"] = CA.curve_verdicts(curve)
    chosen = [c for c in paper_curves if c["best"] is not None]
    if not chosen:
        out["audited"] = None
        return out
    curve = min(chosen, key=lambda c: c["best"]["score"])
    factor = curve["best"]["factor"]
    closed = _sweep_model(gear, gear.law.servo_gain_sweep.system("paper", gear.description), factor, curve["valve_sign"])
    result = run_case(scenario, closed, integrator=sweep["integrator"])
    # The closed loop they are checked against runs on the fixed path (its RK4 error, ~1e-6 of peak,
    # is far below the interpolation error the check estimates). The replays run on the exact map
    # (`auto`): the forced plant is linear and the linearly interpolated forces are one straight piece
    # over each output interval, a cubic the map integrates exactly, so no RK4 block is compiled for them.
    if result.solver["integrator"] != "fixed":
        result = run_case(scenario, closed, integrator="fixed")
    forces = result.gear("force")
    base_point = curve["points"][0]
    closed_point = scored_quantities(scenario, result)
    audited = {"coupling": "paper", "valve_sign": curve["valve_sign"], "factor": factor,
               "closed_loop_score": curve["best"]["score"],
               "closed_loop_displacement_score": curve["best"].get("displacement_change_pct"),
               "net_force": CA.net_force_summary(forces, params, "paper"),
               "net_force_if_consistent": CA.net_force_summary(forces, params, "consistent")}
    replayed_record = {"score": point_score(closed_point, base_point),
                       "displacement_score": displacement_score(closed_point, base_point)}
    x0 = _initial_plant_state(gear, scenario)
    sim = scenario.simulation
    # Each replay twice: with the forces at every output sample, and at every other one. Linear
    # interpolation's error is O(h²), so the change halving the samples makes is three times the
    # replay's own error (models.coupling_audit.replay_agreement).
    halved = CA.halved_samples(result.t.size)
    for coupling in COUPLINGS:
        scores = []
        for keep in (slice(None), halved):
            replayed = CA.replay(scenario.runway, forces[keep], result.t[keep], params, scenario.grid, coupling,
                                 integrator="auto", max_step=sim["max_step"], jit=sim["jit"], x0=x0)
            point = {"factor": factor, **scored_quantities(scenario, replayed)}
            scores.append({"score": point_score(point, base_point),
                           "displacement_score": displacement_score(point, base_point)})
        audited[f"replay_{coupling}"] = {**scores[0], "net_force": CA.net_force_summary(forces, params, coupling),
                                         "halved_samples": scores[1]}
    audited["replay_check"] = CA.replay_agreement(replayed_record, audited["replay_paper"],
                                                  audited["replay_paper"]["halved_samples"])
    audited["replay_check"]["closed_loop_integrator"] = result.solver["integrator"]
    audited["reduction_from_missing_reaction_pct_points"] = CA.missing_reaction(audited["closed_loop_score"],
                                                                               audited["replay_consistent"]["score"])
    out["audited"] = audited
    return out


def _initial_plant_state(gear, scenario):
    """The plant part of the state the sweep's runs start from (the same as run_case's)."""
    return np.asarray(initial_state(gear, scenario.runway), float)[:12]


def blocks_ahead(study: Study) -> list:
    """Builders of the compiled blocks this run needs after its first cases (activegear.compile_ahead):
    the servo-gain sweep's closed loops under each coupling, the controllers beside the bound and the
    bound's re-simulation on the forced plant. The first cases' own blocks are left to the run, which
    needs them at once."""
    from activegear.models.sampled_simulation import prepare_sampled
    from activegear.optimize.bound import forced_plant_system

    from ..progress import Progress

    quiet = Progress(quiet=True)
    scenarios = study.built["scenarios"]
    builders = []
    sweep = study.data["servo_gain_sweep"]
    scenario = next((sc for sc in scenarios if sweeps_on(study, sc)), None)
    if scenario is not None:
        _, _, gear = next(c for c in study.built["cases"] if c[0] == sweep["case"])
        for coupling in reversed(sweep["couplings"]):  # the case's own coupling last: the run builds it first
            # bound now, not at call time: `scenario` and `gear` are reassigned below
            builders.append(lambda coupling=coupling, scenario=scenario, gear=gear:
                            sweep_system(scenario, gear, coupling, sweep, quiet))
    section = study.data["optimal_control"]
    if section["enabled"]:
        scenario = next(sc for sc in scenarios if sc.name == section["scenario"])
        if section["integrator"] in ("fixed", "auto"):
            builders.append(lambda scenario=scenario: prepare_sampled(
                forced_plant_system(section["coupling"]), scenario.grid, section["control_interval"],
                section["integrator"], scenario.simulation["max_step"], scenario.simulation["jit"]))
        for _, gear in study.built.get("bound_controllers", []):
            builders.append(lambda gear=gear, scenario=scenario: build_stage(scenario, gear, quiet))
    return builders


def run(study: Study, progress) -> StudyResult:
    from ..compile_ahead import compiling_ahead

    with compiling_ahead(blocks_ahead(study), enabled=jobs() > 1 and _compiles(study)):
        return _run(study, progress)


def _compiles(study: Study) -> bool:
    """Whether the run compiles blocks at all (jit on, a C compiler found)."""
    from activegear.models.simulation import compiler_available

    return compiler_available() and all(sc.simulation["jit"] for sc in study.built["scenarios"])


def _run(study: Study, progress) -> StudyResult:
    scenarios, cases = study.built["scenarios"], study.built["cases"]
    single = len(scenarios) == 1
    top = {"study": study.name, "kind": "compare", "cases": {}, "scenarios": {}}
    gears = {name: gear.description for name, _, gear in cases}
    results, bode = {}, {}
    for scenario in scenarios:
        per_case = {}
        for name, params, gear in cases:
            progress.begin(f"{scenario.name}: building {name}'s integrator", after=1.0)
            build_stage(scenario, gear, progress)
            progress.begin(f"{scenario.name}: simulating {name} and judging it", after=1.0)
            result = run_case(scenario, gear)
            metrics = case_metrics(scenario, result, params, study.name, "simulate", gear)
            metrics.update({"case": name, "scenario": scenario.name, "part_of": "compare"})
            if is_active(gear.description):  # issue 23: loop margins beside the verdict; Bode data to the context
                from .simulate import loop_margins_entry

                metrics["loop_margins"], bode[(scenario.name, name)] = loop_margins_entry(gear, metrics, scenario.runway)
            if scenario.variability["seeds"]:
                build_stage(scenario, gear, progress, scenario.variability["integrator"])
                metrics["variability"] = seed_spread(scenario, gear, progress, params)  # judged on the case's aircraft
            case_data = next(c for c in study.data["cases"] if c["name"] == name)
            if not is_active(gear.description) and (paper_case(scenario, params) or {}).get("paper_case"):
                passive_reproduction(scenario, metrics, result)
            folder = case_folder(scenario, name, single)
            top["cases"][folder] = metrics
            per_case[name] = metrics
            settings = {**case_settings(scenario, gear, case_data["aircraft"]), "scenario": scenario.name,
                        "case": name}
            results[folder] = CaseResult.of(result, metrics, settings, folder=f"cases/{folder}")
            progress.stage(f"{scenario.name}: {name} simulated ({result.solver['integrator']}, "
                           f"{result.solver['wall_s']:.2f} s)")
        entry = {"cases": list(per_case), "comparison": comparison(per_case, study.data["reference_case"])}
        check = paper_case_of_cases(scenario, cases, gears, study.data["reference_case"])
        if check is not None:
            entry["paper_case"] = check
        if check is not None and check["paper_case"]:
            eligible = check["cases"]
            rep = reproduction_side_by_side(scenario, {n: per_case[n] for n in eligible},
                                            {n: gears[n] for n in eligible}, study.data["reference_case"])
            if rep:
                entry["reproduction"] = rep
        if sweeps_on(study, scenario):
            entry["servo_gain_sweep"] = servo_gain_sweep(study, scenario, progress)
            audit = coupling_audit(study, scenario, entry["servo_gain_sweep"])
            if audit is not None:
                entry["coupling_audit"] = audit
        top["scenarios"][scenario.name] = entry
    if study.data["optimal_control"]["enabled"]:
        scenario = next(sc for sc in scenarios if sc.name == study.data["optimal_control"]["scenario"])
        top["scenarios"][scenario.name]["optimal_control"] = optimal_control_entry(study, scenario, results, single,
                                                                                   progress)
    for scenario in scenarios:
        entry = top["scenarios"][scenario.name]
        comforts = {name: top["cases"][case_folder(scenario, name, single)]["comfort"] for name in entry["cases"]}
        effect = preview_effect(gears, comforts, (entry.get("optimal_control") or {}).get("objective"))
        if effect:
            entry["preview_effect"] = effect
    code = contact_outcome(top["cases"], study.data["simulation"]["require_contact"], progress)
    return StudyResult(study.data, "compare", code, top, results, write,
                       context={"scenarios": scenarios, "gears": gears, "parameters": study.parameters, "bode": bode})


def write(out: Path, result: StudyResult) -> None:
    overlays = {(c.settings["scenario"], c.settings["case"]): c for c in result.cases.values()}
    report_compare.write_compare_report(out, result.study, result.context["scenarios"], overlays, result.metrics,
                                        result.context["gears"], result.context["parameters"],
                                        bode=result.context.get("bode"))


def has_scenarios(data: dict) -> bool:
    """A compare study with `scenarios` runs on them, not on the top-level runway."""
    return bool(data["scenarios"])


KIND = Kind("compare", FIELDS, prepare, run, "several gear configurations side by side on one or more runways",
            own_runways=has_scenarios)
