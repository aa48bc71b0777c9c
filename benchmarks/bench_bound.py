"""Speed of the optimal-control bound (optimize.bound), printed as JSON: the transcription and the QP
solve of the paper's 10-s bump case (5-ms forces) with HPIPM at several stage sizes (control
intervals per QP stage: the partial condensing), and the solvers compared on a 1-s case (HPIPM with
the stage structure; OSQP and qpOASES on the same sparse QP), each with its objective, so that the
choice in optimize/bound.py (SOLVERS, STAGE_INTERVALS) rests on measurement.

"reuse": the conic solver built once per structure (optimize.bound.conic_solver, `solve`) against
the way before it (`solve_rebuilding` below: a new conic Function every round and every QP), in one
process, on the main job's two QPs (the 10-s bump case, sampled and exact objective: one round each)
and on a case whose constraints bind (2-s bump, least nose tyre force raised: several rounds of
constraint generation), each solved twice in a row (the second solve of a structure finds its
solver built); set-up and solve times, rounds, and the objectives' relative difference.

    python benchmarks/bench_bound.py [--quick] [--reuse]

--quick: the 1-s comparison and the reuse comparison only; --reuse: the reuse comparison only.
Wall times on a shared 2-core machine vary by ±50 %: compare the columns of one run.
"""
from __future__ import annotations

import json
import sys
import time

import casadi as ca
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


def solve_rebuilding(qp, solver: str = "hpipm", options=None, max_rounds: int = B.MAX_ROUNDS) -> dict:
    """optimize.bound.solve as it was before the solver cache: the same constraint generation, a new
    conic Function each round on that round's rows only (each row's own nonzeros). What it returns:
    objective, forces and the rounds' set-up and solve times."""
    mask = B.constraint_values(qp, np.zeros((qp.n_intervals, 3))) > -B.SCREEN_FRACTION
    lbx, ubx = qp.bounds()
    rounds, x = [], None
    for _ in range(max_rounds):
        a, lba, uba, ng = qp.constraint_matrix(mask)
        tic = time.perf_counter()
        f = ca.conic("bound", solver, {"h": qp.H.sparsity(), "a": a.sparsity()},
                     B._conic_options(qp, solver, ng, options))
        setup = time.perf_counter() - tic
        tic = time.perf_counter()
        args = {"h": qp.H, "g": qp.g, "a": a, "lba": lba, "uba": uba, "lbx": lbx, "ubx": ubx}
        if x is not None:
            args["x0"] = x
        out = f(**args)
        wall = time.perf_counter() - tic
        stats = f.stats()
        x = np.array(out["x"]).ravel()
        forces = qp.forces_of(x)
        beyond = B.constraint_values(qp, forces)
        violated = beyond > B.ROW_TOLERANCE
        rounds.append({"rows": int(mask.sum()), "setup_wall_s": setup, "solve_wall_s": wall,
                       "iterations": stats.get("iter_count"), "success": bool(stats.get("success", False)),
                       "violated_rows": int(violated.sum())})
        if not violated.any() or not rounds[-1]["success"]:
            break
        grown = violated.copy()
        for shift in range(1, qp.control_steps + 1):
            grown[shift:] |= violated[:-shift]
            grown[:-shift] |= violated[shift:]
        mask |= grown
    return {"objective": (float(out["cost"]) + qp.constant) / qp.scale, "forces": forces, "rounds": rounds}


def _summary(rounds: list, objective: float, forces, ref=None) -> dict:
    out = {"setup_s": sum(r["setup_wall_s"] for r in rounds), "solve_s": sum(r["solve_wall_s"] for r in rounds),
           "rounds": len(rounds), "solvers_built": sum(not r.get("solver_reused", False) for r in rounds),
           "rows": rounds[-1]["rows"], "iterations": sum(r["iterations"] or 0 for r in rounds),
           "success": rounds[-1]["success"], "objective": objective}
    if ref is not None:
        out["objective_rel_diff"] = abs(objective - ref["objective"]) / abs(ref["objective"])
        out["force_max_abs_diff_N"] = float(np.max(np.abs(forces - ref["forces"])))
    return out


def _old(qp, options=None) -> dict:
    o = solve_rebuilding(qp, options=options)
    return {**_summary(o["rounds"], o["objective"], o["forces"]), "forces": o["forces"]}


def _new(qp, ref, options=None) -> dict:
    n = B.solve(qp, options=options)
    return _summary(n.solver["rounds"], n.objective, n.forces, ref) | {"capacity_rows": n.solver["rounds"][-1]["capacity_rows"]}


def _strip(rows: list) -> list:
    return [{k: v for k, v in r.items() if k != "forces"} for r in rows]


def reuse() -> list:
    """The solver built once per structure against the way before, in one process (the cache
    cleared before each "after"): set-up and solve seconds summed over the rounds.

    main job: its two bound QPs as the compare kind solves them (10-s bump, 5-ms forces; the sampled
    QP, then the exact one — before: its own 32 states, after: padded to the sampled's 38 so that it
    reuses the sampled's solver), then both again (a second scenario or study in the process).
    rounds: a 2-s bump case with every strut travel 0.9 of what the free bound uses (two rounds of
    constraint generation; HPIPM 'balance' mode, in which both old and new converge), twice."""
    params, runway, grid, limits = case(10.0)
    coeffs = B.runway_cubics(grid, runway)
    sampled = B.transcribe(params.vector(), coeffs, grid, 0.005, np.zeros(12), B.Weights(), limits)
    exact = B.transcribe(params.vector(), coeffs, grid, 0.005, np.zeros(12), B.Weights(), limits, cost="exact")
    padded = B.transcribe(params.vector(), coeffs, grid, 0.005, np.zeros(12), B.Weights(), limits, cost="exact",
                          pad_states_to=sampled.n_z)
    before = [_old(q) for q in (sampled, exact, sampled, exact)]
    B.clear_solver_cache()
    after = [_new(q, ref) for q, ref in zip((sampled, padded, sampled, padded), before)]
    rows = [{"case": "main job: 10-s bump, sampled then exact QP, twice", "stages": sampled.n_stages,
             "variables": [sampled.n_variables, exact.n_variables, padded.n_variables],
             "before": _strip(before), "after": after,
             "total_before_s": sum(r["setup_s"] + r["solve_s"] for r in before[:2]),
             "total_after_s": sum(r["setup_s"] + r["solve_s"] for r in after[:2])}]

    params, runway, grid, limits = case(2.0)
    coeffs = B.runway_cubics(grid, runway)
    free = B.transcribe(params.vector(), coeffs, grid, 0.005, np.zeros(12), B.Weights(), limits)
    y = B.predict(free, B.solve(free).forces)
    ext = tuple(0.9 * float(np.max(y[f"strut_{g}"])) for g in ("nose", "left", "right"))
    comp = tuple(0.9 * float(-np.min(y[f"strut_{g}"])) for g in ("nose", "left", "right"))
    tight = B.transcribe(params.vector(), coeffs, grid, 0.005, np.zeros(12), B.Weights(),
                         B.Limits(limits.force, ext, comp), )
    opts = {"mode": "balance"}
    before = [_old(tight, opts) for _ in range(2)]
    B.clear_solver_cache()
    after = [_new(tight, ref, opts) for ref in before]
    rows.append({"case": "rounds: 2-s bump, strut travel 0.9 of the free bound's, twice", "stages": tight.n_stages,
                 "variables": tight.n_variables, "before": _strip(before), "after": after})
    return rows


def main(quick: bool, only_reuse: bool) -> dict:
    out = {"benchmark": "bench_bound", "case": "paper bump case (1-s, 2-s: one 30 mm bump), forces held 5 ms"}
    out["reuse"] = reuse()
    if only_reuse:
        return out
    rows = [run(1.0, "hpipm"), run(1.0, "osqp", options={"max_iter": 20000}), run(1.0, "qpoases")]
    if not quick:
        rows += [run(10.0, "hpipm", p) for p in (10, 20, 40)]
    out["runs"] = rows
    return out


if __name__ == "__main__":
    print(json.dumps(main("--quick" in sys.argv, "--reuse" in sys.argv), indent=2))
