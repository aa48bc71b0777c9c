"""The NLP (optimize.nlp: IPOPT, exact gradients through the fixed path) against a derivative-free
baseline (SciPy Nelder–Mead on a simulation of the same objective), on two small cases:

  quarter_car  the quarter-car of tests/optimize/test_nlp_oracles.py released from 50 mm, decisions
               k and c, objective rms_bounce_acc + 300·strut_travel_rms; the baseline simulates
               with the exact discrete map (NumPy/SciPy).
  pid_bump     the shipped optimize_pid_right_bump case (3 s, 1 ms, 30 mm bump under the right main,
               valve sign −1) on the smooth twin, decisions kp_main and ki_main (both mains, bounds
               of the study), objective rms_bounce_acc, no constraints; the baseline simulates with
               CVODES (models.simulation.simulate) and metric_values.

Both optimisers start from the same point, with the same bounds. Each optimum is re-evaluated by
the baseline's own simulation, so the two objectives are compared on one yardstick.
`to_same_objective`: the evaluations (and time) Nelder–Mead needed before its best value first came
within `--rtol` of the NLP's. Times are wall clock on this machine; nothing is asserted.

Run from the repository root:  python -m benchmarks.bench_nlp_vs_dfo [--cases quarter_car pid_bump]
Prints JSON.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import scipy.optimize

ROOT = Path(__file__).resolve().parents[1]


def _nelder_mead(f, z0, bounds, target, rtol, options):
    """Nelder–Mead with a trace: (result, wall_s, evaluations and seconds to within rtol of target)."""
    trace = {"best": np.inf, "n": 0, "reached": None}
    began = time.perf_counter()

    def counted(z):
        value = f(z)
        trace["n"] += 1
        trace["best"] = min(trace["best"], value)
        if trace["reached"] is None and trace["best"] <= target * (1 + rtol):
            trace["reached"] = (trace["n"], time.perf_counter() - began)
        return value

    result = scipy.optimize.minimize(counted, z0, method="Nelder-Mead", bounds=bounds, options=options)
    wall = time.perf_counter() - began
    reached = trace["reached"]
    return result, wall, {"evaluations": reached[0] if reached else None, "wall_s": reached[1] if reached else None}


def quarter_car(rtol: float) -> dict:
    sys.path.insert(0, str(ROOT))
    from activegear.optimize import nlp
    from tests.optimize.test_nlp_oracles import (DFO_DECISIONS, DFO_START, DFO_WEIGHTS, _qc_problem,
                                                 numpy_objective)

    began = time.perf_counter()
    problem = _qc_problem(DFO_WEIGHTS, DFO_DECISIONS, (0.05, 0.0), {"tol": 1e-10, "acceptable_tol": 1e-10})
    build_s = time.perf_counter() - began
    run = nlp.solve(problem, DFO_START, "start")
    nlp_value = numpy_objective(np.array(run["z"]))
    z0 = problem.to_z([DFO_START[d.name] for d in DFO_DECISIONS])
    result, wall, reached = _nelder_mead(numpy_objective, z0, list(zip(problem.lower, problem.upper)), nlp_value, rtol,
                                         {"xatol": 1e-8, "fatol": 1e-12, "maxfev": 4000})
    return _summary(run, build_s, nlp_value, result, wall, reached, "exact discrete map (NumPy/SciPy)")


def pid_bump(rtol: float, max_evaluations: int) -> dict:
    import activegear
    from activegear.models.controllers.pid import smooth_twin
    from activegear.models.errors import DivergenceError, SolverError
    from activegear.models.simulation import input_cubics, simulate
    from activegear.optimize import nlp
    from activegear.optimize.objectives import metric_values

    study = activegear.load(ROOT / "studies" / "optimize_pid_right_bump.yaml")
    gear = study.built["gear"]
    system = smooth_twin(gear.system)
    decisions = (nlp.Decision("kp_main", ("kp_left", "kp_right"), 0.0, 20.0, 1.0),
                 nlp.Decision("ki_main", ("ki_left", "ki_right"), 0.0, 300.0, 100.0))
    weights = {"rms_bounce_acc": 1.0}
    signal = gear.signal(study.runway)
    scenario = nlp.Scenario("bump", input_cubics(study.grid, signal), np.zeros(system.n_states), study.grid)
    spec = nlp.ProblemSpec(system, gear.parameters, decisions, (scenario,), weights,
                           max_step=study.data["simulation"]["max_step"], jit=study.data["simulation"]["jit"])
    began = time.perf_counter()
    problem = nlp.build(spec)
    build_s = time.perf_counter() - began
    p = system.parameter_values(gear.parameters)
    start = {"kp_main": p["kp_left"], "ki_main": p["ki_left"]}
    run = nlp.solve(problem, start, "zn_paper")

    def cvodes_objective(z):
        vector = nlp.parameter_vector(system, gear.parameters, decisions, np.asarray(z) * problem.scale)
        try:
            result = simulate(system, signal, vector, study.grid, "cvodes")
        except (DivergenceError, SolverError):
            return 1e6
        values = metric_values(result.columns, study.grid.output_dt, list(weights))
        return sum(w * values[m] for m, w in weights.items())

    nlp_value = cvodes_objective(np.array(run["z"]))
    z0 = problem.to_z([start[d.name] for d in decisions])
    result, wall, reached = _nelder_mead(cvodes_objective, z0, list(zip(problem.lower, problem.upper)), nlp_value,
                                         rtol, {"xatol": 1e-4, "fatol": 1e-9, "maxfev": max_evaluations})
    out = _summary(run, build_s, nlp_value, result, wall, reached, "CVODES (smooth twin) + metric_values")
    out["nlp"]["objective_fixed_path"] = run["objective"]
    return out


def _summary(run, build_s, nlp_value, result, wall, reached, baseline) -> dict:
    iterations = max(run["iterations"], 1)
    nlp_part = {"status": run["status"], "iterations": run["iterations"], "solve_wall_s": run["wall_s"],
                "wall_s_per_iteration": run["wall_s"] / iterations, "build_s": build_s,
                "objective": nlp_value, "values": run["values"]}
    nm = {"simulation": baseline, "evaluations": int(result.nfev), "iterations": int(result.nit), "wall_s": wall,
          "objective": float(result.fun), "message": str(result.message), "to_same_objective": reached}
    ratio = None if reached["wall_s"] is None else reached["wall_s"] / run["wall_s"]
    return {"nlp": nlp_part, "nelder_mead": nm,
            "nelder_mead_minus_nlp_relative": (float(result.fun) - nlp_value) / abs(nlp_value),
            "speedup_to_same_objective": ratio, "speedup_total": wall / run["wall_s"]}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", default=["quarter_car", "pid_bump"], choices=["quarter_car", "pid_bump"])
    parser.add_argument("--rtol", type=float, default=1e-6, help="'same objective': within this of the NLP's")
    parser.add_argument("--max-evaluations", type=int, default=300, help="Nelder–Mead cap on the PID case")
    args = parser.parse_args(argv)
    out = {"rtol": args.rtol}
    if "quarter_car" in args.cases:
        out["quarter_car"] = quarter_car(args.rtol)
    if "pid_bump" in args.cases:
        out["pid_bump"] = pid_bump(args.rtol, args.max_evaluations)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
