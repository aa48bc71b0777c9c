"""The exact path against its own floor: the passive 10-s paper-bump case (Fokker preset, 1 ms output)
by `simulate(..., "auto")` (the exact path, docs/model.md §8.8), by the fixed path and by CVODES,
and by a plain recursion of the same discrete map (the matrix models.exact builds) written in 20
lines of C (compiled here with gcc -O3 -march=native, called through ctypes; a NumPy loop when no C
compiler is found), with the same input sampling (`input_cubics`) in front of it, all in this process.

Run from the repository root:  python -m benchmarks.bench_exact [--repeats N]
Prints JSON: best and median wall times (s) of each, the ratios the issue sets (`auto` within 1.5× of
the reference recursion, ≥ 10× faster than CVODES) and the worst column error of each against CVODES.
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

from activegear.models import exact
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
    step = exact.discrete_map(system, grid.output_dt, p)
    recursion = c_recursion()
    reference_kind = "C (gcc -O3 -march=native, ctypes)" if recursion else "NumPy loop (no C compiler)"
    recursion = recursion or numpy_recursion

    def reference():  # the same input sampling, the same map, a plain loop
        coeffs = input_cubics(grid, runway.elevation)
        inputs = exact.step_inputs(coeffs, system.n_inputs)[:, :grid.n_intervals + 1]
        return recursion(step, inputs, system.n_states)

    calls = {"auto": lambda: simulate(system, runway.elevation, p, grid, "auto"),
             "reference_recursion": reference,
             "fixed": lambda: simulate(system, runway.elevation, p, grid, "fixed"),
             "cvodes": lambda: simulate(system, runway.elevation, p, grid, "cvodes", breakpoints=runway.breakpoints())}
    repeats = {name: args.repeats if name != "cvodes" else max(3, args.repeats // 3) for name in calls}
    results, times = timed(calls, repeats)
    assert results["auto"].solver["integrator"] == "exact"
    reference_y = dict(zip(system.output_names, results["reference_recursion"]))
    errors = {}
    for name in ("auto", "fixed"):
        worst = max((np.max(np.abs(results[name][c] - results["cvodes"][c])) / np.max(np.abs(results["cvodes"][c])),
                     c) for c in system.output_names if np.max(np.abs(results["cvodes"][c])) > 1e-8)
        errors[name] = {"column": worst[1], "of_peak": worst[0]}
    same = max(np.max(np.abs(results["auto"][c] - reference_y[c])) for c in system.output_names)
    out = {"case": "passive, paper bumps, 10 s at 1 ms", "reference": reference_kind, "times": times,
           "ratios": {"auto_over_reference_best": times["auto"]["best_s"] / times["reference_recursion"]["best_s"],
                      "cvodes_over_auto_best": times["cvodes"]["best_s"] / times["auto"]["best_s"],
                      "fixed_over_auto_best": times["fixed"]["best_s"] / times["auto"]["best_s"]},
           "error_vs_cvodes": errors, "auto_vs_reference_max_abs": same}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
