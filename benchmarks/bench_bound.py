"""Speed of the optimal-control bound (optimize.bound), printed as JSON: the transcription and the QP
solve of the paper's 10-s bump case (5-ms forces) with HPIPM at several stage sizes (control
intervals per QP stage: the partial condensing), and the solvers compared on a 1-s case (HPIPM with
the stage structure; OSQP and qpOASES on the same sparse QP), each with its objective, so that the
choice in optimize/bound.py (SOLVERS, STAGE_INTERVALS) rests on measurement.

    python benchmarks/bench_bound.py [--quick]

--quick: the 1-s comparison only. Wall times on a shared 2-core machine vary by ±50 %.
"""
from __future__ import annotations

import json
import sys
import time

import numpy as np

from activegear.models.parameters import load_parameters
from activegear.models.runway import PAPER_BUMPS, PaperBumps, TimedBump
from activegear.models.simulation import TimeGrid
from activegear.optimize import bound as B


def case(duration: float):
    params = load_parameters("fokker_paper")
    runway = PaperBumps(PAPER_BUMPS if duration >= 6 else (TimedBump("left", 0.03, 0.3, 0.2),))
    grid = TimeGrid(duration, 0.001)
    limits = B.Limits.of(0.25 * params.static_state()["strut_load"], params)
    return params, runway, grid, limits


def run(duration: float, solver: str, stage_intervals: int | None = None, options=None) -> dict:
    params, runway, grid, limits = case(duration)
    tic = time.perf_counter()
    qp = B.transcribe(params.vector(), B.runway_cubics(grid, runway), grid, 0.005, np.zeros(12), B.Weights(), limits,
                      stage_intervals=stage_intervals)
    build = time.perf_counter() - tic
    solution = B.solve(qp, solver, options) if solver in B.SOLVERS else _plain(qp, solver)
    s = solution.solver
    return {"duration_s": duration, "solver": solver, "stage_intervals": qp.stage_intervals, "stages": qp.n_stages,
            "variables": qp.n_variables, "build_s": build, "solve_wall_s": s["wall_s"], "total_s": build + s["wall_s"],
            "iterations": s["iterations"], "status": s["status"], "success": s["success"],
            "objective": solution.objective}


def _plain(qp, solver):
    """A conic plugin without the bound's structure options (qpOASES: dense active set)."""
    import casadi as ca
    a, lba, uba, _ = qp.constraint_matrix(np.zeros((qp.grid.n_intervals + 1, 6), bool))
    lbx, ubx = qp.bounds()
    tic = time.perf_counter()
    f = ca.conic("bench", solver, {"h": qp.H.sparsity(), "a": a.sparsity()}, {"error_on_fail": False, "printLevel": "none"}
                 if solver == "qpoases" else {"error_on_fail": False})
    out = f(h=qp.H, g=qp.g, a=a, lba=lba, uba=uba, lbx=lbx, ubx=ubx)
    stats = f.stats()
    record = {"wall_s": time.perf_counter() - tic, "iterations": stats.get("iter_count"),
              "status": str(stats.get("return_status")), "success": bool(stats.get("success"))}
    return B.BoundSolution(qp.forces_of(np.array(out["x"]).ravel()), (float(out["cost"]) + qp.constant) / qp.scale, record)


def main(quick: bool) -> dict:
    rows = [run(1.0, "hpipm"), run(1.0, "osqp", options={"max_iter": 20000}), run(1.0, "qpoases")]
    if not quick:
        rows += [run(10.0, "hpipm", p) for p in (10, 20, 40)]
    return {"benchmark": "bench_bound", "case": "paper bump case (1-s: one 30 mm bump), forces held 5 ms",
            "runs": rows}


if __name__ == "__main__":
    print(json.dumps(main("--quick" in sys.argv), indent=2))
