"""The exact path against its own floor: the passive 10-s paper-bump case (Fokker preset, 1 ms output)
by `simulate(..., "exact")` (the exact path, docs/model.md §8.8), by the fixed path and by CVODES,
and by a plain recursion of the same discrete map (the matrix models.exact builds) written in 20
lines of C (compiled here with gcc -O3 -march=native, called through ctypes; a NumPy loop when no C
compiler is found), alone and with the same input sampling (`input_cubics`) in front of it; and the
exact path's recursion alone, compiled (models.exact.compiled_block) and interpreted, and batched
over 8 parameter vectors (`record_outputs_batch`), all in this process, round-robin.

Run from the repository root:  python -m benchmarks.bench_exact [--repeats N]
Prints JSON: best and median wall times (s) of each, the ratios the issue sets (simulate exact within
1.5× of the C loop with its input sampling, the recursion against the C loop alone, ≥ 10× faster
than CVODES), the seconds and count of compiling the block in this run (0 when the disk cache had
it), and the worst column error of each path against CVODES.
"""
from __future__ import annotations

import argparse
import ctypes
import json
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from activegear.models import compiled, exact
from activegear.models.parameters import load_parameters
from activegear.models.runway import PaperBumps
from activegear.models.simulation import TimeGrid, input_cubics, passive_system, simulate

C_SOURCE = r"""
/* [x_{k+1}; y_k] = M [x_k; c_k]: M (n + ny) × (n + nc) row-major, c N × nc, x (N+1) × n, y N × ny */
void recursion(int n, int nc, int ny, int N, const double *M, const double *c, double *x, double *y) {
    for (int k = 0; k < N; k++) {
        const double *xk = x + k * n, *ck = c + k * nc;
        double *xn = x + (k + 1) * n, *yk = y + k * ny;
        for (int i = 0; i < n + ny; i++) {
            const double *row = M + i * (n + nc);
            double s = 0.0;
            for (int j = 0; j < n; j++) s += row[j] * xk[j];
            for (int j = 0; j < nc; j++) s += row[n + j] * ck[j];
            if (i < n) xn[i] = s; else yk[i - n] = s;
        }
    }
}
"""


def c_recursion():
    """The C recursion as a Python callable (M, c[nc × N], n) -> y (ny × N); None without gcc."""
    if shutil.which("gcc") is None:
        return None
    folder = Path(tempfile.mkdtemp(prefix="bench_exact_"))
    (folder / "recursion.c").write_text(C_SOURCE)
    subprocess.run(["gcc", "-O3", "-march=native", "-shared", "-fPIC", "-o", str(folder / "recursion.so"),
                    str(folder / "recursion.c")], check=True)
    library = ctypes.CDLL(str(folder / "recursion.so"))
    pointer = ctypes.POINTER(ctypes.c_double)

    def run(m, c, n):
        ny, nc, count = m.shape[0] - n, c.shape[0], c.shape[1]
        rows, cols = np.ascontiguousarray(m), np.ascontiguousarray(c.T)
        x, y = np.zeros((count + 1, n)), np.empty((count, ny))
        library.recursion(n, nc, ny, count, rows.ctypes.data_as(pointer), cols.ctypes.data_as(pointer),
                          x.ctypes.data_as(pointer), y.ctypes.data_as(pointer))
        return y.T

    return run


def numpy_recursion(m, c, n):
    x, ys = np.zeros(n), []
    for k in range(c.shape[1]):
        z = m @ np.concatenate([x, c[:, k]])
        ys.append(z[n:])
        x = z[:n]
    return np.array(ys).T


def timed(calls: dict, repeats: dict) -> tuple[dict, dict]:
    """Each call once to warm up (builds), then round-robin, so that a load that comes and goes on a
    shared machine falls on every method alike: ({name: last output}, {name: best and median s})."""
    out = {name: call() for name, call in calls.items()}
    times = {name: [] for name in calls}
    for r in range(max(repeats.values())):
        for name, call in calls.items():
            if r < repeats[name]:
                start = time.perf_counter()
                out[name] = call()
                times[name].append(time.perf_counter() - start)
    return out, {name: {"best_s": min(t), "median_s": statistics.median(t)} for name, t in times.items()}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args(argv)
    params, system, grid, runway = load_parameters(), passive_system(), TimeGrid(10.0, 0.001), PaperBumps()
    p = params.vector()
    before = compiled.counters()
    start = time.perf_counter()
    block = exact.recursion_for(system)  # compiled, or loaded from the disk cache
    block_s = time.perf_counter() - start
    after = compiled.counters()
    interpreted = exact.recursion_for(system, compile=False)
    step = exact.discrete_map(system, grid.output_dt, p)
    recursion = c_recursion()
    reference_kind = "C (gcc -O3 -march=native, ctypes)" if recursion else "NumPy loop (no C compiler)"
    recursion = recursion or numpy_recursion
    coeffs = input_cubics(grid, runway.elevation)
    inputs = exact.step_inputs(coeffs, system.n_inputs)
    x0 = np.zeros(system.n_states)
    vectors = np.vstack([p * (1.0 + 0.01 * k) for k in range(8)])

    def c_loop_with_inputs():  # the same input sampling, the same map, a plain loop
        c = exact.step_inputs(input_cubics(grid, runway.elevation), system.n_inputs)[:, :grid.n_intervals + 1]
        return recursion(step, c, system.n_states)

    import activegear

    # the same case as a user runs it from Python: validated once, then activegear.run (the
    # simulation and every metric of metrics.json: ISO 2631, 1/3 octaves, the verdict, the modes)
    study = activegear.load({"kind": "simulate", "gear": {"type": "passive"},
                             "simulation": {"duration": 10.0, "output_dt": 0.001}})
    calls = {"exact_simulate": lambda: simulate(system, runway.elevation, p, grid, "exact"),
             "activegear_run": lambda: activegear.run(study),
             "c_loop_with_inputs": c_loop_with_inputs,
             "c_loop": lambda: recursion(step, inputs[:, :grid.n_intervals + 1], system.n_states),
             "exact_recursion": lambda: exact.run_recursion(block, step, inputs, x0),
             "exact_recursion_interpreted": lambda: exact.run_recursion(interpreted, step, inputs, x0),
             "exact_batch_8": lambda: exact.record_outputs_batch(system, coeffs, vectors, grid.output_dt),
             "fixed": lambda: simulate(system, runway.elevation, p, grid, "fixed"),
             "cvodes": lambda: simulate(system, runway.elevation, p, grid, "cvodes", breakpoints=runway.breakpoints())}
    slow = {"fixed", "cvodes", "exact_batch_8"}
    repeats = {name: args.repeats if name not in slow else max(3, args.repeats // 3) for name in calls}
    results, times = timed(calls, repeats)
    assert results["exact_simulate"].solver["integrator"] == "exact"
    reference_y = dict(zip(system.output_names, results["c_loop_with_inputs"]))
    errors = {}
    for name in ("exact_simulate", "fixed"):
        worst = max((np.max(np.abs(results[name][c] - results["cvodes"][c])) / np.max(np.abs(results["cvodes"][c])),
                     c) for c in system.output_names if np.max(np.abs(results["cvodes"][c])) > 1e-8)
        errors[name] = {"column": worst[1], "of_peak": worst[0]}
    same = max(np.max(np.abs(results["exact_simulate"][c] - reference_y[c])) for c in system.output_names)
    best = {name: t["best_s"] for name, t in times.items()}
    out = {"case": "passive, paper bumps, 10 s at 1 ms", "reference": reference_kind,
           "block": {"compiled": block.class_name() == "External", "name": block.name(),
                     "compiles": after["compiles"] - before["compiles"],
                     "compile_s": after["compile_s"] - before["compile_s"], "build_or_load_s": block_s},
           "times": times,
           "ratios": {"exact_simulate_over_c_loop_with_inputs_best":
                      best["exact_simulate"] / best["c_loop_with_inputs"],
                      "activegear_run_over_c_loop_with_inputs_best": best["activegear_run"] / best["c_loop_with_inputs"],
                      "exact_recursion_over_c_loop_best": best["exact_recursion"] / best["c_loop"],
                      "interpreted_recursion_over_c_loop_best": best["exact_recursion_interpreted"] / best["c_loop"],
                      "batch_8_per_case_over_exact_recursion_best": best["exact_batch_8"] / 8 / best["exact_recursion"],
                      "cvodes_over_exact_simulate_best": best["cvodes"] / best["exact_simulate"],
                      "fixed_over_exact_simulate_best": best["fixed"] / best["exact_simulate"]},
           "error_vs_cvodes": errors, "exact_vs_c_loop_max_abs": same}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
