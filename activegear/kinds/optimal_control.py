"""`optimal_control`: the optimal-control bound (optimize.bound) on the study's runway — the force
history per gear that minimises the study's comfort objective with full knowledge of the runway,
within the force, stroke and tyre-contact limits, one convex QP on the linear plant — set beside
the controllers the study lists (`controllers:`, gear sections as compare's cases: passive, PID-ZN,
sky-hook, …), every one simulated with CVODES on the same scenario and scored by the same objective
(optimize.bound.objective_terms, through models.comfort). Writes optimization.json
(../shared/spec/CONTRACT.md), metrics.json and timeseries.csv of the bound's re-simulation at the top,
cases/<controller>/ for each controller, report.md and figures. No physics here.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from activegear.models.actuator import DEFAULT_FORCE_FRACTION, default_force_reach
from activegear.models.controllers.sampled import forced_plant_system
from activegear.models.exact import is_affine
from activegear.models.parameters import GEARS
from activegear.models.plant import COUPLINGS, ground_equilibrium_state
from activegear.models.sampled_simulation import control_steps
from activegear.models.simulation import TimeGrid
from activegear.models.stability import assess
from activegear.optimize import bound as B
from activegear.optimize import exact_cost as X
from activegear.optimize import records as R

from ..report import _save, image, stability_section, subplots, table
from ..report_bound import exact_section
from ..report_bound import section as comfort_comparison_section
from ..gear import GEAR, PerGearNumber, build_gear, per_gear
from ..results import CaseResult, StudyResult
from ..scenario import case_metrics, case_settings, run_case
from ..schema import Choice, ListOf, Number, Section, Text
from ..study import SAFE_NAME, Study
from .kind import Kind

CONTROLLER = Section(fields={"name": Text(), "gear": GEAR})
DEFAULT_CONTROLLERS = [
    {"name": "passive", "gear": {"type": "passive"}},
    {"name": "zn_paper", "gear": {"type": "pid", "gains": "zn_paper"}},
]
# Most control intervals one QP takes (its size: ~50 variables each; 2000 for the 10-s bump case).
MAX_INTERVALS = 20000
FIELDS = {
    "bound": Section(fields={
        "control_interval": Number(0.005, gt=0, unit="s",
                                   doc="the force is held over each interval: a whole number of output_dt dividing the duration"),
        "force_limit": PerGearNumber(None, gt=0, unit="N",
                                     doc="|F| per gear; default the default actuator's reach G·l_max² "
                                         f"({DEFAULT_FORCE_FRACTION:g} × the static strut load)"),
        "tyre_force_min": Number(0.0, ge=0, unit="N", doc="least total tyre force (contact)"),
        "coupling": Choice("consistent", options=COUPLINGS),
        "solver": Choice("hpipm", options=B.SOLVERS),
        "weights": Section(fields={
            "bounce": Number(1.0, ge=0, doc="on (k_z a_wz)², Wk"),
            "pitch": Number(1.0, ge=0, doc="on (k_pitch a_w,pitch)², We, k = 0.40 m/rad"),
            "roll": Number(1.0, ge=0, doc="on (k_roll a_w,roll)², We, k = 0.63 m/rad"),
            "strut": Number(0.0, ge=0, unit="(m/s²)²/m²", doc="on the mean square strut deflection, per gear"),
            "force": Number(B.DEFAULT_FORCE_WEIGHT, gt=0, unit="(m/s²)²",
                            doc="on the mean (F/F_max)², per gear: keeps the QP strictly convex"),
        }),
    }),
    "controllers": ListOf(DEFAULT_CONTROLLERS, item=CONTROLLER, min_length=1,
                          doc="gear sections simulated beside the bound (name + gear, as compare's cases)"),
}


def plain_controller_name(name) -> bool:
    """A controller's name names its folder and its row beside the bound: a plain name, not 'bound'."""
    return isinstance(name, str) and bool(SAFE_NAME.fullmatch(name)) and name != "bound"


def force_limits(section: dict, parameters) -> np.ndarray:
    """F_max per gear (N): the study's, else the default actuator's G·l_max²."""
    if section["force_limit"] is not None:
        return per_gear(section["force_limit"])
    return default_force_reach(parameters.static_state()["strut_load"])


def check_bound_interval(section: dict, grid: TimeGrid, checker, key: str) -> None:
    """The bound's control interval against the grid, by arithmetic only (nothing is built): a
    multiple of the output step that divides the record, and at most MAX_INTERVALS of them."""
    try:
        m = control_steps(section["control_interval"], grid)
    except (TypeError, ValueError) as exc:
        checker.error(key, str(exc))
        return
    if grid.n_intervals % m:
        checker.error(key, f"{section['control_interval']:g} s does not divide the duration {grid.duration:g} s")
    elif grid.n_intervals // m > MAX_INTERVALS:
        checker.error(key, f"{grid.n_intervals // m} control intervals; at most {MAX_INTERVALS} in one QP")


def prepare(data: dict, parameters, checker) -> dict:
    section = data["bound"]
    sim = data["simulation"]
    if sim["integrator"] not in ("auto", "cvodes"):
        checker.error("simulation.integrator", f"optimal_control simulates every case with CVODES (auto or cvodes), "
                                               f"got {sim['integrator']!r}")
    w = section["weights"]
    if all(isinstance(w[k], float) for k in w) and w["bounce"] + w["pitch"] + w["roll"] + w["strut"] == 0:
        checker.error("bound.weights", "all weights on the objective are zero (bounce, pitch, roll, strut): "
                                       "nothing to minimise")
    try:
        grid = TimeGrid(float(sim["duration"]), float(sim["output_dt"]))
    except (TypeError, ValueError) as exc:
        checker.error("bound.control_interval", str(exc))
    else:
        check_bound_interval(section, grid, checker, "bound.control_interval")
    if section["coupling"] and not is_affine(forced_plant_system(section["coupling"])):
        checker.error("bound.coupling", "the forced plant is not linear under this coupling: no exact QP")
    controllers, names = [], [c["name"] for c in data["controllers"]]
    for i, entry in enumerate(data["controllers"]):
        key = f"controllers[{i}]"
        if not plain_controller_name(entry["name"]):
            checker.error(f"{key}.name", f"must be a plain name other than 'bound', got {entry['name']!r}")
        elif names.count(entry["name"]) > 1 and names.index(entry["name"]) == i:
            checker.error(f"{key}.name", f"duplicate controller name {entry['name']!r}")
        gear = build_gear(entry["gear"], parameters, checker, key=f"{key}.gear")
        controllers.append((entry["name"], gear))
    return {"controllers": controllers}


def _x0(parameters, runway) -> np.ndarray:
    """Static equilibrium on the profile under the wheels at t = 0 (as every case starts)."""
    return ground_equilibrium_state(parameters.vector(), runway.elevation(np.zeros(1))[0])


def compute_bound(section: dict, params, scenario, progress, integrator: str = "cvodes") -> dict:
    """The bound of one scenario from a `bound` section (this kind's, or compare's optimal_control):
    the QP built and solved, its forces re-simulated on the forced plant with `integrator`, and
    that record scored (score: optimize.records.BoundScore). {weights, f_max, limits, qp, solution, run, score}."""
    grid = scenario.grid
    weights = B.Weights(**section["weights"])
    f_max = force_limits(section, params)
    limits = B.Limits.of(f_max, params, section["tyre_force_min"])
    x0 = _x0(params, scenario.runway)
    progress.begin("building the bound's QP", after=1.0)
    qp = B.transcribe(params.vector(), B.runway_cubics(grid, scenario.runway), grid, section["control_interval"], x0,
                      weights, limits, section["coupling"])
    progress.stage(f"QP built in {qp.build_s:.2f} s ({qp.n_variables} variables, {qp.n_stages} stages of "
                   f"{qp.stage_intervals} control intervals)")
    progress.begin(f"solving the bound's QP ({section['solver']})")
    solution = B.solve(qp, section["solver"])
    s = solution.solver
    progress.stage(f"bound: {s['name']} {s['status']} after {s['iterations']} iterations in {s['wall_s']:.2f} s, "
                   f"J = {solution.objective:.6g} (m/s²)²")
    run = B.resimulate(solution.forces, section["control_interval"], params.vector(), scenario.runway, grid, x0,
                       section["coupling"], integrator=integrator)
    return {"weights": weights, "f_max": f_max, "limits": limits, "qp": qp, "solution": solution, "run": run,
            "score": B.objective_score(run.columns, grid.output_dt, weights, f_max), "x0": x0,
            "coeffs": B.runway_cubics(grid, scenario.runway)}


def exact_objective(section: dict, params, scenario, computed: dict, records: dict, progress) -> dict:
    """Issue 20 item 4 beside the sampled J: the bound solved again with the exact objective
    (optimize.bound cost="exact": the integral over every held interval, analogue ISO filters, and
    the tail of the free response after the record), and every record — each controller's and the
    sampled bound's re-simulation — scored by the same exact J (optimize.exact_cost.score_record).
    {definition, unit, bound: {J, J_record, tail_share, solver status}, cases: {name: {J, J_record,
    tail_share, J_sampled}}, bound_not_above}."""
    grid, weights, f_max, x0, coeffs = scenario.grid, computed["weights"], computed["f_max"], computed["x0"], computed["coeffs"]
    progress.begin(f"solving the bound with the exact objective ({section['solver']})")
    # padded to the sampled QP's state: the same structure, so the same HPIPM solver (built once,
    # optimize.bound.conic_solver; 2.2–2.6 s of set-up saved on the main job's 10-s bump case)
    qp = B.transcribe(params.vector(), coeffs, grid, section["control_interval"], x0, weights, computed["limits"],
                      section["coupling"], cost="exact", pad_states_to=computed["qp"].n_z)
    solution = B.solve(qp, section["solver"])
    detail = solution.detail
    progress.stage(f"exact bound: {solution.solver['status']}, J = {solution.objective:.6g} (m/s²)², "
                   f"tail {100 * detail['tail_share']:.2g} % of it")
    progress.begin("scoring every record by the exact objective", after=1.0)
    scored = {name: (X.score_record(params.vector(), weights, f_max, grid, coeffs, columns, x0, section["coupling"]),
                     j_sampled) for name, (columns, j_sampled) in records.items()}
    return R.exact_objective(solution, scored).to_dict()


def run(study: Study, progress) -> StudyResult:
    scenario, params = study.scenario(), study.parameters
    section = study.data["bound"]
    dt = study.grid.output_dt
    bound = compute_bound(section, params, scenario, progress)
    weights, f_max, limits, qp = bound["weights"], bound["f_max"], bound["limits"], bound["qp"]
    solution, bound_run, resim = bound["solution"], bound["run"], bound["score"]
    s = solution.solver
    predicted = B.predicted_objective(qp, solution.forces)
    constraints = B.constraint_report(bound_run.columns, limits)

    objective, terms, verdicts, results = {}, {}, {}, {}
    for name, gear in study.built["controllers"]:
        result = run_case(scenario, gear, integrator="cvodes")
        metrics = case_metrics(scenario, result, params, study.name, "optimal_control", gear)
        metrics.update({"case": name, "part_of": "optimal_control"})
        score = B.objective_score(result.columns, dt, weights, f_max)
        objective[name], terms[name] = score.total, score.terms.to_dict()
        verdicts[name] = {k: metrics["stability"][k] for k in ("stable", "reasons", "spectral_abscissa", "end_offset")}
        metrics["objective"] = score.to_dict()
        results[name] = CaseResult.of(result, metrics, {**case_settings(scenario, gear), "case": name},
                                      folder=f"cases/{name}")
        progress.stage(f"{name}: J = {score.total:.6g} (m/s²)² (CVODES, {result.solver['wall_s']:.2f} s)")
    objective["bound"], terms["bound"] = resim.total, resim.terms.to_dict()

    system = forced_plant_system(section["coupling"])
    metrics = case_metrics(scenario, bound_run, params, study.name, "optimal_control")
    metrics["stability"] = assess(system, params.vector(), bound_run, params)
    stability = {k: metrics["stability"][k] for k in ("stable", "reasons", "spectral_abscissa", "end_offset",
                                                       "drift_rate", "stroke_used")}
    exact = exact_objective(section, params, scenario, bound, {
        **{name: (case.columns, objective[name]) for name, case in results.items()},
        "bound (sampled QP)": (bound_run.columns, resim.total)}, progress)
    comforts = {**{name: case.metrics["comfort"] for name, case in results.items()}, "bound": metrics["comfort"]}
    reference = "passive" if "passive" in comforts else next(iter(comforts))
    motions = {**{name: B.record_motion(case.columns) for name, case in results.items()},
               "bound": B.record_motion(bound_run.columns)}
    comparison = B.comfort_comparison(comforts, objective, reference, motions)
    record = R.optimal_control_result(section, qp, solution, objective, terms, comparison, resim.total,
                                      predicted["total"], exact, constraints, stability, verdicts,
                                      scenario.runway.describe(), f_max)
    optimization = record.to_dict()
    metrics["optimization"] = record.summary()
    code = 0
    if not s["success"]:
        progress.always(f"error: the QP solver did not succeed ({s['name']}: {s['status']}); see optimization.json")
        code = 1
    settings = {**case_settings(study.data), "bound": section}
    cases = {"bound": CaseResult.of(bound_run, metrics, settings, folder="")}
    cases.update(results)
    return StudyResult(study.data, "optimal_control", code, metrics, cases, write,
                       documents={"optimization.json": optimization}, context={"windows": scenario.windows})


def _percent(value, reference):
    return "–" if value is None or not reference else f"{100 * (value - reference) / reference:+.1f} %"


def write(out: Path, result: StudyResult) -> None:
    """report.md: the comfort table (a_v and a_w per axis of every case and the bound, their
    changes, J beside them as a mean square; the headline in a_v), the objective table (every
    case by the same objective, CVODES), the bound's
    solver record and agreement, the constraints on its re-simulation (each violation with its
    size), the verdicts, and overlaid bounce acceleration and force per gear."""
    opt = R.OptimalControlResult.from_dict(result.documents["optimization.json"])
    study = result.study
    cases = {name: case for name, case in result.cases.items() if name != "bound"}
    bound = result.cases["bound"]
    objective, terms = opt.objective, opt.objective["terms"]
    reference = objective.get("passive")
    names = [*cases, "bound"]

    fig, ax = subplots(figsize=(8, 3.4))
    for name in names:
        case = result.cases[name]
        ax.plot(case.t, case["bounce_acc"], lw=1.4 if name == "bound" else 0.8, label=name)
    ax.set(xlabel="time (s)", ylabel="bounce acc. (m/s²)", title="Bounce acceleration (CVODES)")
    ax.legend(fontsize=8)
    acc = _save(fig, out / "figures" / "bounce_acc.png")
    fig, axes = subplots(3, 1, figsize=(8, 6.4), sharex=True)
    for ax, g in zip(axes, GEARS):
        for name in names:
            case = result.cases[name]
            ax.plot(case.t, 1e-3 * case[f"force_{g}"], lw=1.2 if name == "bound" else 0.8, label=name)
        limit = opt.force_history.force_limit[g]
        ax.axhline(1e-3 * limit, color="k", lw=0.6, ls=":")
        ax.axhline(-1e-3 * limit, color="k", lw=0.6, ls=":")
        ax.set(ylabel=f"F {g} (kN)")
    axes[0].legend(fontsize=8, ncol=len(names))
    axes[-1].set(xlabel="time (s)")
    axes[0].set(title="Actuator force per gear (dotted: the force limit)")
    force = _save(fig, out / "figures" / "force.png")

    verdicts = opt.controller_stability

    def verdict(name):
        v = opt.stability if name == "bound" else verdicts.get(name)
        return "–" if v is None else ("accepted" if v["stable"] else "**rejected**: " + "; ".join(v["reasons"]))

    rows = [[name, objective[name], *(terms[name][k] for k in ("bounce", "pitch", "roll", "strut", "force")),
             _percent(objective[name], reference), verdict(name)] for name in names]
    s = opt.solver
    parts = [f"# {study['name']}", "", study.get("description") or "", "",
             "The optimal-control bound: the force history per gear (held over each control interval of "
             f"{1e3 * opt.force_history.control_interval_s:g} ms) that minimises the objective below over the "
             "whole record with full knowledge of the runway, within the force, stroke and tyre-contact limits: "
             "one convex QP on the linear plant, transcribed exactly (docs/optimal_control.md). Every row is "
             "simulated with CVODES on the same scenario and scored by the same code (models.comfort).", "",
             f"Objective ({objective['unit']}): {objective['definition']}; weights "
             + ", ".join(f"{k} {v:g}" for k, v in objective["weights"].items()) + ".", "",
             "## Comfort: a_v and the weighted RMS per axis", "",
             *comfort_comparison_section(opt.comfort_comparison),
             "## Objective J (mean square, (m/s²)²)", "",
             "J term by term (each a mean square), the QP's objective; its change is not the comfort reduction "
             "(that is a_v's, above).", "",
             table(["case", "J (mean square)", "bounce", "pitch", "roll", "strut", "force", "J (mean square) vs passive",
                    "stability verdict"], rows), "",
             ("The bound's J is below every controller's (the objective the QP minimises)." if opt.bound_not_above.holds else
              "**Controllers below the bound** (the bound is over forces held per control interval): "
              + ", ".join(f"{k} {v:.6g}" for k, v in opt.bound_not_above.controllers_below_bound.items())), "",
             *exact_section(opt.exact_objective),
             "## The QP", "",
             table(["solver", "status", "iterations", "wall (s)", "QP objective", "re-simulated (CVODES)", "relative difference"],
                   [[s["name"], s["status"], s["iterations"], s["wall_s"], opt.qp_objective, opt.resimulated_objective,
                     opt.agreement.qp_vs_resimulated_relative]]), "",
             f"{s['details']['n_variables']} variables in {s['details']['n_stages']} stages of "
             f"{s['details']['stage_intervals']} control intervals; {s['details']['constraint_rows']} of "
             f"{s['details']['constraint_rows_total']} stroke and tyre rows brought in by constraint generation "
             f"({len(s['details']['rounds'])} round(s)); build wall time {s['details']['build_s']:.2f} s.", "",
             "## Constraints on the CVODES re-simulation of the bound", "",
             table(["constraint", "value", "limit", "satisfied", "violation", "meaning"],
                   [[name, c["value"], c["limit"], "yes" if c["violation"] == 0 else "**no**", c["violation"], c["meaning"]]
                    for name, c in opt.constraints.items()]), ""]
    if opt.violations:
        parts += ["**Violations**: " + ", ".join(f"{k} by {v:.3g}" for k, v in opt.violations.items()), ""]
    parts += stability_section({"bound": result.metrics.get("stability"),
                                **{name: case.metrics.get("stability") for name, case in cases.items()}})
    parts += image("bounce acceleration", acc) + image("force per gear", force)
    (out / "report.md").write_text("\n".join(parts))


KIND = Kind("optimal_control", FIELDS, prepare, run, "the optimal-control bound (one QP) beside the listed controllers")
