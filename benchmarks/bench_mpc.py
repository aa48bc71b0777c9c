"""How long one MPC step takes (optimize.mpc.MpcLaw), per QP solver, on the issue's benchmark size
(horizon 0.5 s at a 10 ms control interval, 1 ms prediction samples) and a small one, from a
displaced start on a flat runway, the law run on its own prediction model (no simulation).

    python -m benchmarks.bench_mpc [--steps 10] [--solvers hpipm,osqp,qpoases] [--budget 120] [--out bench.json]

Prints one JSON line per case and solver as it finishes:  the QP size, build time (s) and solve_ms {median, p95, max} over
the steps; a solver whose steps exceed the budget (s) is stopped and marked `"stopped": true` with
the steps it finished (a single solve is not interrupted: run a slow solver under `timeout`).
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from activegear.models.parameters import load_parameters
from activegear.optimize import mpc as M
from activegear.optimize.lqr import MpcWeights

CASES = {"issue_0.5s_10ms_1ms": (0.01, 50, 0.001), "small_0.1s_10ms_2ms": (0.01, 10, 0.002)}


def run(case, solver, steps, budget):
    control_dt, horizon, sample_dt = CASES[case]
    aircraft = load_parameters("fokker_paper")
    limits = M.MpcLimits.of(aircraft, 0.25 * aircraft.static_state()["strut_load"])
    tic = time.perf_counter()
    law = M.MpcLaw(aircraft.vector(), control_dt, horizon, MpcWeights(), limits, sample_dt=sample_dt, solver=solver)
    build = time.perf_counter() - tic
    model = law.model
    z = np.zeros(model.n_z + 3)
    z[6], z[7] = 0.005, 0.002
    began, done = time.perf_counter(), 0
    for k in range(steps):
        force = law(k * control_dt, z[:12], None)
        v = force / model.force_limit
        z = np.concatenate([model.A @ z[:model.n_z] + model.B @ v + model.e, v])
        done += 1
        if time.perf_counter() - began > budget:
            break
    record = law.record()
    return {"solver": solver, "horizon": horizon, "control_dt_s": control_dt, "sample_dt_s": sample_dt,
            "n_variables": law.qp.n_var, "n_constraint_rows": int(law.qp.A.size1()), "build_s": build,
            "steps": done, "stopped": done < steps, "solve_ms": record["solve_ms"],
            "failed_solves": record["failed_solves"], "inaccurate_solves": record["inaccurate_solves"]}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--solvers", default=",".join(M.QP_SOLVERS))
    parser.add_argument("--budget", type=float, default=120.0, help="seconds per case and solver")
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--out")
    args = parser.parse_args(argv)
    out = {}
    for case in args.cases.split(","):
        for solver in args.solvers.split(","):
            out.setdefault(case, []).append(run(case, solver, args.steps, args.budget))
            print(json.dumps({case: out[case][-1]}), flush=True)  # one line per result as it comes
    text = json.dumps(out, indent=2)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()
