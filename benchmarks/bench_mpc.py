"""How long one MPC step takes (optimize.mpc.MpcLaw), and the closed loop on the 10-s paper bump
case against the PID run's wall time (issue 12's speed targets: median < 2 ms and worst < 10 ms per
step at horizon 0.5 s / 10 ms control interval; closed loop within 20× the PID run; issue 22: a
constrained step p95 ≤ 10 ms, median ≤ 2 ms, no hit iteration cap applied).

    python -m benchmarks.bench_mpc [--parts study,stroke,steps,closed_loop] [--reference REV] [--studies a,b]
                                   [--steps 10] [--solvers hpipm,osqp,qpoases]
                                   [--stroke-steps 20] [--previous-steps 5]
                                   [--budget 120] [--model exact|lifted] [--out bench.json]

`--model`: the MPC's prediction model, `exact` (the default: the exact LQR's deviation state and
Van Loan cost) or `lifted` (the absolute lifted model, digital filters, sampled cost).

`steps`: per case (horizon, control interval, prediction sample step, constraint stride, shortcut)
and solver, the law run on its own prediction model (no simulation) from a displaced start on a
flat runway — no limit binds, so with the shortcut every step is the condensed unconstrained
optimum; with `shortcut: false` every step is the QP. A solver whose steps exceed the budget (s) is
stopped and marked `"stopped": true` (a single solve is not interrupted: run a slow solver under
`timeout`).

`stroke` (first): the constrained step side by side in the same run — the new path (the condensed
QP by the dual active-set method) and the previous one (the sparse QP by HPIPM) on the same steps of
a stroke-limited case (`stroke_steps`), median / p95 / max each.

`study` (issue 22 item 2's measure): the stress study `studies/mpc_stroke_limited.yaml` run through
`activegear run` in this process, every MPC step solved twice on the same inputs, in alternating
order — by the current code and by the reference (`optimize/mpc.py` as of git revision
`--reference`, loaded from git), each with its own memory (the warm working set, the box sets, the
kept rows of G), the current answer applied. Prints the binding steps' (a soft or rate row binds)
median / p95 / max per path, the binding share, iterations, cap hits and the largest difference of
the two paths' solution vectors (forces in units of F_max). `--studies` runs others the same way
(mpc_bump, mpc_random: the force differences).

`closed_loop`: the paper's three bumps (10 s, 1 ms output, CVODES, restarted at every control
instant), the MPC at horizon 0.5 s / 10 ms, force limit 25 % of the static strut load (the default
actuator's reach), per prediction sample step and constraint stride: the run's wall time, the MPC's
solve_ms, the steps the shortcut took, the closed-loop objective (optimize.bound.objective_terms,
the MPC's weights) and the worst strut excursion; beside them the PID (paper gains, default
actuator, CVODES; as benchmarks/bench_simulate.py) and a zero-force sampled run (the sampled
simulator's own cost). Prints one JSON line per result as it finishes; --out writes them all.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from activegear.models.actuator import ActuatorSettings, default_servo_gain
from activegear.models.controllers import PidGains, pid_parameter_vector, system_for
from activegear.models.controllers.sampled import ConstantForce, forced_plant_system
from activegear.models.parameters import GEARS, load_parameters
from activegear.models.runway import PaperBumps
from activegear.models.sampled_simulation import simulate_sampled
from activegear.models.simulation import TimeGrid, simulate
from activegear.optimize import bound as B
from activegear.optimize import mpc as M
from activegear.optimize.lqr import MpcWeights

# name: (control_dt s, horizon intervals, sample_dt s, constraint_stride, shortcut, force limit as a fraction of
# the static strut load, initial bounce rate m/s): 5 mm/s at 25 % binds nothing; 0.1 m/s at 5 % binds force limits
CASES = {"issue_0.5s_10ms_1ms": (0.01, 50, 0.001, 1, True, 0.25, 0.005),
         "issue_0.5s_10ms_1ms_force_bound": (0.01, 50, 0.001, 1, True, 0.05, -0.1),
         "issue_0.5s_10ms_1ms_qp": (0.01, 50, 0.001, 1, False, 0.25, 0.005),
         "issue_0.5s_10ms_1ms_stride10_qp": (0.01, 50, 0.001, 10, False, 0.25, 0.005),
         "issue_0.5s_10ms_2ms_stride5_qp": (0.01, 50, 0.002, 5, False, 0.25, 0.005),
         "small_0.1s_10ms_2ms_qp": (0.01, 10, 0.002, 1, False, 0.25, 0.005)}
# closed loop: (sample_dt s, constraint_stride)
CLOSED_LOOP = {"1ms_stride1": (0.001, 1), "1ms_stride10": (0.001, 10), "2ms_stride1": (0.002, 1),
               "2ms_stride5": (0.002, 5)}
FORCE_FRACTION = 0.25


def run(case, solver, steps, budget, model="exact"):
    control_dt, horizon, sample_dt, stride, shortcut, fraction, bounce_rate = CASES[case]
    aircraft = load_parameters("fokker_paper")
    limits = M.MpcLimits.of(aircraft, fraction * aircraft.static_state()["strut_load"])
    tic = time.perf_counter()
    law = M.MpcLaw(aircraft.vector(), control_dt, horizon, MpcWeights(), limits, sample_dt=sample_dt, solver=solver,
                   constraint_stride=stride, shortcut=shortcut, model=model)
    build = time.perf_counter() - tic
    model = law.model
    z = np.zeros(model.n_z + 3)
    z[6], z[7] = bounce_rate, 0.002
    began, done = time.perf_counter(), 0
    for k in range(steps):
        force = law(k * control_dt, z[:12], None)
        v = force / model.force_limit
        z = np.concatenate([model.A @ z[:model.n_z] + model.B @ v + model.e, v])
        done += 1
        if time.perf_counter() - began > budget:
            break
    record = law.record()
    return {"solver": solver, "model": law.formulation, "horizon": horizon, "control_dt_s": control_dt, "sample_dt_s": sample_dt,
            "constraint_stride": stride, "shortcut": shortcut, "force_fraction": fraction,
            "initial_bounce_rate_m_s": bounce_rate, "n_variables": law.qp.n_var, "n_constraint_rows": int(law.qp.A.size1()), "build_s": build,
            "steps": done, "stopped": done < steps, "solve_ms": record["solve_ms"],
            "shortcut_steps": record["shortcut_steps"], "box_steps": record["box_steps"],
            "failed_solves": record["failed_solves"], "binding_share": record["binding_share"],
            "constrained_solve_ms": record["constrained_solve_ms"]}


def _ms(seconds) -> dict:
    ms = 1e3 * np.asarray(seconds) if len(seconds) else np.full(1, np.nan)
    return {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)), "max": float(np.max(ms)), "steps": len(seconds)}


def stroke_steps(steps: int = 20, previous_steps: int = 5, travel: float = 0.003) -> dict:
    """The constrained step side by side in one run (issue 22, item 2): the MPC of
    studies/mpc_stroke_limited.yaml's shape (horizon 0.5 s, 10 ms, soft rows at every 2-ms sample,
    Bryson's weights, force 25 %), compression travel cut to `travel` m, on its own model from the
    body falling at 0.15 m/s: the stroke rows bind. Per step: the new path (shortcut, then the
    condensed QP by the dual active-set method) and, on the same (z̃, runway) of the first
    `previous_steps` steps, the previous path (the sparse QP by HPIPM, warm-started from the
    previous plan; its cap hits counted). Median / p95 / max per path, split by unconstrained and
    constrained steps, with the largest force difference between the paths (of F_max)."""
    from activegear.optimize import laws as L
    base = load_parameters("fokker_paper")
    ext = base.strut_travel()["extension"]
    aircraft = load_parameters("fokker_paper", {f"stroke{i + 1}": float(ext[i] + travel) for i in range(3)})
    options = {p.name: p.default for p in L.LAW_MPC.parameters}
    options.update(horizon=0.5, preview="none")
    law = L.LAW_MPC.build(aircraft, options).sampled
    old = L.LAW_MPC.build(aircraft, {**options}).sampled
    old.shortcut = old.active_set = False
    model = law.model
    z = np.zeros(model.n_z)
    z[6] = -0.15
    law.start(0.0, z[:12], None)
    old.start(0.0, z[:12], None)
    old_s, old_caps, diff = [], 0, 0.0
    for k in range(steps):
        zz, r = law.state_estimate(z[:12]), law.runway_stages(k * law.control_dt, None)
        if k < previous_steps:
            old._warm = None if k == 0 else old._warm
            tic = time.perf_counter()
            x, outcome = M._solve(old, zz, r)
            old_s.append(time.perf_counter() - tic)
            old_caps += outcome == "failed"
            if np.all(np.isfinite(x)):
                old._warm = M._shifted(old.qp, x)
        v = law(k * law.control_dt, z[:12], None) / model.force_limit
        if k < previous_steps:
            diff = max(diff, float(np.max(np.abs(x[old.qp.nx:old.qp.nx + 3] - v))))
        z = model.A @ z + model.B @ v
    record = law.record()
    outcomes = np.array(law.outcomes)
    solve = np.asarray(law.solve_s)
    return {"horizon": law.horizon, "sample_dt_s": law.sample_dt, "compression_travel_m": travel,
            "n_forces": 3 * law.horizon, "n_condensed_rows": int(law.qp.parts["rows"]["C"].shape[0]),
            "n_sparse_variables": law.qp.n_var, "n_sparse_rows": int(law.qp.A.size1()),
            "new": {"unconstrained": _ms(solve[np.isin(outcomes, ("shortcut",))]),
                    "constrained": _ms(solve[np.isin(outcomes, ("box", "active_set", "solved", "failed"))]),
                    "binding_share": record["binding_share"], "failed_solves": record["failed_solves"],
                    "active_set_iterations": record["active_set_iterations"]},
            "previous_hpipm": {"constrained": _ms(old_s), "iteration_cap_hits": int(old_caps),
                               "note": "a cap hit was applied as 'inaccurate' before; now a failed solve"},
            "max_force_difference_of_F_max": diff}


REFERENCE = "b08b300"  # optimize/mpc.py before issue 22 item 2's speed-up (the dual active-set method as it was)


def reference_module(rev: str = REFERENCE):
    """optimize/mpc.py as of git revision `rev`, loaded as a module beside the current one (its
    relative imports resolved in activegear.optimize); it is given its own GramRows (its rows of G
    formed when first read, as it built them)."""
    import subprocess
    import sys
    import types
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    src = subprocess.run(["git", "-C", str(root), "show", f"{rev}:optimize/mpc.py"], capture_output=True, text=True,
                         check=True).stdout
    module = types.ModuleType("activegear.optimize._mpc_reference")
    module.__package__ = "activegear.optimize"
    sys.modules[module.__name__] = module
    exec(compile(src, f"optimize/mpc.py@{rev}", "exec"), module.__dict__)
    return module


_MEMORY = ("_active_rows", "_box_sets", "_failure", "_last_iterations")


def study_side_by_side(study: str = "studies/mpc_stroke_limited.yaml", rev: str = REFERENCE) -> dict:
    """The study through `activegear run` (one process), each MPC step by both paths (the `study`
    part of the module docstring)."""
    import tempfile
    from activegear import cli
    ref = reference_module(rev)
    current = M._solve
    memory = {}  # per law and path: its own warm state and kept rows of G
    steps = []

    def both(law, z, r):
        rows = law.qp.parts.get("rows")
        mine = memory.setdefault(id(law), {name: {key: getattr(law, key, None) for key in _MEMORY}
                                           for name in ("old", "new")})
        if rows is not None:
            mine["new"].setdefault("G", rows["G"])
            mine["old"].setdefault("G", ref.GramRows(rows["C"], rows["M"]))
        order = (("new", current), ("old", ref._solve)) if len(steps) % 2 else (("old", ref._solve), ("new", current))
        out = {}
        for name, solve in order:
            for key in _MEMORY:
                setattr(law, key, mine[name][key])
            if rows is not None:
                rows["G"] = mine[name]["G"]
            tic = time.perf_counter()
            x, outcome = solve(law, z, r)
            out[name] = (time.perf_counter() - tic, x, outcome, law._last_iterations)
            mine[name].update({key: getattr(law, key, None) for key in _MEMORY})
        for key in _MEMORY:  # the current path's memory stays with the law (it is the one applied)
            setattr(law, key, mine["new"][key])
        if rows is not None:
            rows["G"] = mine["new"]["G"]
        x_old, x_new = out["old"][1], out["new"][1]
        finite = np.all(np.isfinite(x_old)) and np.all(np.isfinite(x_new))
        steps.append({"old_s": out["old"][0], "new_s": out["new"][0], "old": out["old"][2], "new": out["new"][2],
                      "old_it": out["old"][3], "new_it": out["new"][3],
                      "diff": float(np.max(np.abs(x_old - x_new))) if finite else float("nan"),
                      "rel": (float(np.max(np.abs(x_old - x_new)) / max(1e-300, np.max(np.abs(x_old))))
                              if finite else float("nan"))})
        return x_new, out["new"][2]

    M._solve = both
    try:
        with tempfile.TemporaryDirectory() as tmp:
            code = cli.main(["run", study, "--out", f"{tmp}/run", "--no-figures", "--jobs", "1", "--quiet"])
    finally:
        M._solve = current
    binding = [s for s in steps if s["new"] in ("active_set", "solved", "failed")]
    agree = sum(s["old"] == s["new"] for s in steps)
    diffs = [s["diff"] for s in steps if np.isfinite(s["diff"])]
    rels = [s["rel"] for s in steps if np.isfinite(s["rel"])]
    its = lambda key: {"median": float(np.median([s[key] for s in binding])) if binding else None,  # noqa: E731
                       "max": int(max(s[key] for s in binding)) if binding else None}
    return {"study": study, "exit_code": code, "reference": rev, "steps": len(steps), "binding_steps": len(binding),
            "binding_share": len(binding) / len(steps) if steps else 0.0,
            "binding_ms": {"old": _ms([s["old_s"] for s in binding]), "new": _ms([s["new_s"] for s in binding])},
            "all_steps_ms": {"old": _ms([s["old_s"] for s in steps]), "new": _ms([s["new_s"] for s in steps])},
            "iterations": {"old": its("old_it"), "new": its("new_it")},
            "failed": {name: sum(s[name] == "failed" for s in steps) for name in ("old", "new")},
            "outcomes_agree": f"{agree} of {len(steps)}",
            "max_solution_difference": max(diffs, default=0.0), "max_relative_difference": max(rels, default=0.0)}


def pid_wall(repeats: int = 3) -> dict:
    """The PID closed loop on the 10-s paper bumps (bench_simulate's CVODES case): median wall (s)."""
    params = load_parameters()
    runway = PaperBumps()
    grid = TimeGrid(10.0, 1e-3)
    actuator = ActuatorSettings(servo_gain=tuple(default_servo_gain(params.static_state()["strut_load"])))
    p = pid_parameter_vector(params, PidGains.preset("zn_paper"), actuator)
    system = system_for(actuator)

    def signal(t):
        return np.hstack([runway.elevation(t), np.zeros((np.size(t), 3))])

    simulate(system, signal, p, grid, "cvodes", breakpoints=runway.breakpoints())  # build, cache
    times = []
    for _ in range(repeats):
        tic = time.perf_counter()
        simulate(system, signal, p, grid, "cvodes", breakpoints=runway.breakpoints())
        times.append(time.perf_counter() - tic)
    return {"controller": "pid zn_paper (default actuator)", "wall_s": statistics.median(times), "repeats": repeats}


def closed_loop(name, preview="none", model="exact") -> dict:
    sample_dt, stride = CLOSED_LOOP[name]
    params = load_parameters("fokker_paper")
    runway = PaperBumps()
    grid = TimeGrid(10.0, 1e-3)
    force = FORCE_FRACTION * params.static_state()["strut_load"]
    weights = MpcWeights()
    limits = M.MpcLimits.of(params, force)
    tic = time.perf_counter()
    law = M.MpcLaw(params.vector(), 0.01, 50, weights, limits, sample_dt=sample_dt, preview=preview,
                   constraint_stride=stride, model=model)
    build = time.perf_counter() - tic
    tic = time.perf_counter()
    result = simulate_sampled(forced_plant_system(), law, runway.elevation, params.vector(), grid, "cvodes",
                              breakpoints=runway.breakpoints())
    wall = time.perf_counter() - tic
    score = B.objective_terms(result.columns, grid.output_dt, B.Weights(weights.bounce, weights.pitch, weights.roll,
                                                                         weights.strut, weights.force), force)
    record = law.record()
    report = B.constraint_report(result.columns, B.Limits(tuple(force), limits.extension, limits.compression))
    return {"case": name, "model": law.formulation, "preview": preview, "sample_dt_s": sample_dt, "constraint_stride": stride,
            "build_s": build, "wall_s": wall, "solve_ms": record["solve_ms"], "steps": len(law.solve_s),
            "shortcut_steps": record["shortcut_steps"], "box_steps": record["box_steps"],
            "solve_total_s": float(np.sum(law.solve_s)),
            "slack_active_steps": record["slack_active_steps"], "failed_solves": record["failed_solves"],
            "binding_share": record["binding_share"], "constrained_solve_ms": record["constrained_solve_ms"],
            "objective": score["total"],
            "force_abs_max_fraction": float(np.max(np.abs(np.array(law.forces)) / force[None, :])),
            "violations": {k: v["violation"] for k, v in report.items() if v["violation"] > 0}}


def zero_force_wall() -> dict:
    params = load_parameters("fokker_paper")
    runway = PaperBumps()
    grid = TimeGrid(10.0, 1e-3)
    tic = time.perf_counter()
    simulate_sampled(forced_plant_system(), ConstantForce(0.0, 0.01), runway.elevation, params.vector(), grid,
                     "cvodes", breakpoints=runway.breakpoints())
    return {"controller": "zero force, sampled at 10 ms", "wall_s": time.perf_counter() - tic}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parts", default="study,stroke,steps,closed_loop")
    parser.add_argument("--studies", default="studies/mpc_stroke_limited.yaml", help="studies the `study` part runs")
    parser.add_argument("--reference", default=REFERENCE, help="git revision of optimize/mpc.py the `study` part compares")
    parser.add_argument("--stroke-steps", type=int, default=20)
    parser.add_argument("--previous-steps", type=int, default=5, help="steps the previous (HPIPM) path also solves")
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--solvers", default="hpipm")
    parser.add_argument("--budget", type=float, default=120.0, help="seconds per case and solver")
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--closed-loop", default=",".join(CLOSED_LOOP))
    parser.add_argument("--model", default="exact", choices=M.MODELS,
                        help="the MPC's prediction model (optimize.mpc.MODELS)")
    parser.add_argument("--out")
    args = parser.parse_args(argv)
    out = {}

    def emit(key, value, append=True):
        if append:
            out.setdefault(key, []).append(value)
        else:
            out[key] = value
        print(json.dumps({key: value}), flush=True)  # one line per result as it comes

    parts = args.parts.split(",")
    if "study" in parts:
        for study in args.studies.split(","):
            emit("study", study_side_by_side(study, args.reference))
    if "stroke" in parts:
        emit("stroke_limited", stroke_steps(args.stroke_steps, args.previous_steps), append=False)
    if "steps" in parts:
        for case in args.cases.split(","):
            for solver in args.solvers.split(","):
                emit(case, run(case, solver, args.steps, args.budget, args.model))
    if "closed_loop" in parts:
        emit("pid", pid_wall(), append=False)
        emit("zero_force_sampled", zero_force_wall(), append=False)
        for name in args.closed_loop.split(","):
            result = closed_loop(name, model=args.model)
            result["over_pid"] = result["wall_s"] / out["pid"]["wall_s"]
            emit("closed_loop", result)
    if args.out:
        with open(args.out, "w") as f:
            f.write(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
