"""Cold and warm builds through the cache of compiled code (models/compiled.py, issue 10 items 1
and 5): each case runs in a fresh process, twice, on one new temporary cache folder: the first
compiles (cold), the second loads (warm). Cases: the fixed path's RK4 block of the 10-s paper bump
case (passive, 1 ms output), and the PID NLP of studies/optimize_pid_right_bump.yaml (its block with
the adjoint), with the cost of its gradient against its objective.

Run from the repository root:  python -m benchmarks.bench_compile_cache [--no-nlp] [--out FILE.json]
Prints JSON: per case, cold and warm build seconds and the compiler invocations and cache hits of
each process.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile

BLOCK = '''
import json, time
from activegear.models import compiled as C
from activegear.models.simulation import TimeGrid, passive_system, prepare
start = time.perf_counter()
prepare(passive_system(), TimeGrid(10.0, 0.001), "fixed")
print(json.dumps({"build_s": time.perf_counter() - start, **C.counters()}))
'''
NLP = '''
import json, time
import casadi as ca, numpy as np
from activegear.loader import load_study
from activegear.models import compiled as C
from activegear.models.simulation import input_cubics
from activegear.optimize.pid import build_problem
study = load_study("studies/optimize_pid_right_bump.yaml")
gear = study.built["gear"]
coeffs = input_cubics(study.grid, gear.signal(study.runway))
start = time.perf_counter()
problem = build_problem(gear.system, gear.parameters, coeffs, study.grid, np.array([0.1, 1.0, 0.0025, 0.6, 190.0, 1e-4]),
                        np.array([20, 300, 1] * 2), solver=False)
z = ca.MX.sym("z", 6)
gradient = ca.Function("g", [z], [ca.gradient(problem.objective(z), z)])
build = time.perf_counter() - start
z0 = np.ones(6)
def timed(f, n=5):
    f(z0)
    t = time.perf_counter()
    for _ in range(n):
        f(z0)
    return (time.perf_counter() - t) / n
objective_s, gradient_s = timed(problem.objective), timed(gradient)
print(json.dumps({"build_s": build, "objective_ms": 1e3 * objective_s, "gradient_ms": 1e3 * gradient_s,
                  "gradient_over_objective": gradient_s / objective_s, **C.counters()}))
'''


def case(script: str, folder: str) -> dict:
    out = {}
    for run in ("cold", "warm"):
        done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True,
                              env={**os.environ, "ACTIVEGEAR_CACHE_DIR": folder})
        out[run] = json.loads(done.stdout.strip().splitlines()[-1])
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-nlp", action="store_true", help="the RK4 block only (the NLP's compile takes ~30 s)")
    parser.add_argument("--out", help="also write the JSON to this file")
    args = parser.parse_args(argv)
    folder = tempfile.mkdtemp(prefix="activegear-bench-cache-")
    try:
        result = {"passive_10s_rk4_block": case(BLOCK, folder)}
        if not args.no_nlp:
            result["optimize_pid_right_bump_nlp"] = case(NLP, folder)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    text = json.dumps(result, indent=2)
    print(text)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
