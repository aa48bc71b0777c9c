"""End to end, as a user meets it: whole commands with a cold and a warm cache of compiled code, the
exact path against its floor, a hundred cases on both cores, the build cost of a long record and the
memory of a long random run — all in one run, printed as JSON (issue 10's figures).

Run from the repository root:  python -m benchmarks.bench_end_to_end [--repeats N] [--out FILE.json]

- `main_job`: `activegear run studies/paper_reproduction.yaml` in a fresh process, first into an
  empty cache folder (`cold`: every block compiled), then again (`warm`: every block loaded), and
  warm with `--no-figures`; default `--jobs` (the cores available).
- `optimize_pid`: `activegear run studies/optimize_pid_right_bump.yaml`, cold and warm.
- `passive_bump`: the 10-s paper-bump case in this process — `auto` (exact), `fixed`, `cvodes` and the
  plain C (or NumPy) recursion of the same discrete map (benchmarks/bench_exact.py).
- `hundred_cases`: 100 passive 10-s bump cases, ks2 = ks3 swept over ±20 %, through the exact path,
  on one process and on every core (activegear.parallel), in cases per second.
- `build`: seconds to build (not run) the fixed path of a 10-s and of a 100-s record, each in a fresh
  process with a warm cache.
- `memory`: peak resident memory of a process running a 100-s class-E random-runway case.
Whole-command times are wall clock of the child process (medians of `--repeats` for warm runs);
the peak memory is the child's ru_maxrss. Nothing here is asserted: tests never time anything.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from activegear import parallel
from activegear.models.parameters import load_parameters
from activegear.models.runway import PaperBumps
from activegear.models.simulation import TimeGrid, passive_system, simulate

ROOT = Path(__file__).resolve().parents[1]


def run_child(args: list[str], env: dict) -> dict:
    """Wall time (s), exit code and peak RSS (MB) of one child process."""
    start = time.perf_counter()
    child = subprocess.Popen(args, env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    child.returncode = os.waitstatus_to_exitcode(status)
    err = child.stderr.read().decode(errors="replace")
    return {"wall_s": wall, "exit": child.returncode, "peak_rss_mb": usage.ru_maxrss / 1024.0,
            **({"stderr_tail": err.strip().splitlines()[-3:]} if child.returncode else {})}


def command_times(study: str, repeats: int, extra=()) -> dict:
    """Cold (empty cache) and warm runs of `activegear run study`."""
    cache = Path(tempfile.mkdtemp(prefix="ag_cache_"))
    out = Path(tempfile.mkdtemp(prefix="ag_out_")) / "out"
    env = {**os.environ, "ACTIVEGEAR_CACHE_DIR": str(cache)}
    command = [sys.executable, "-m", "activegear.cli", "run", str(ROOT / study), "--out", str(out), "--quiet",
               "--force"]
    try:
        cold = run_child(command, env)
        warm = [run_child(command, env) for _ in range(repeats)]
        quick = [run_child(command + ["--no-figures", *extra], env) for _ in range(repeats)]
    finally:
        shutil.rmtree(cache, ignore_errors=True)
        shutil.rmtree(out.parent, ignore_errors=True)
    return {"cold_s": cold["wall_s"], "warm_s": statistics.median(r["wall_s"] for r in warm),
            "warm_no_figures_s": statistics.median(r["wall_s"] for r in quick),
            "warm_runs_s": [r["wall_s"] for r in warm], "exit_codes": sorted({cold["exit"], *(r["exit"] for r in warm)}),
            "peak_rss_mb": max(r["peak_rss_mb"] for r in [cold, *warm])}


def passive_bump(repeats: int) -> dict:
    """benchmarks/bench_exact.py in a process of its own (its own warm-up; the cache is warm)."""
    done = subprocess.run([sys.executable, "-m", "benchmarks.bench_exact", "--repeats", str(repeats)], cwd=ROOT,
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def _sweep_case(context, ks):
    vector, grid = context
    system = passive_system()
    p = system.parameter_vector(vector, ks2=ks, ks3=ks)
    result = simulate(system, PaperBumps().elevation, p, grid, "auto")
    return float(np.sqrt(np.mean(result["bounce_acc"] ** 2)))


def hundred_cases() -> dict:
    aircraft = load_parameters()
    grid = TimeGrid(10.0, 0.001)
    base = aircraft.values["ks2"]
    values = list(base * np.linspace(0.8, 1.2, 100))
    _sweep_case((aircraft.vector(), grid), values[0])  # builds what every case needs, once
    out = {}
    for jobs in sorted({1, parallel.available_cores()}):
        parallel.set_jobs(jobs)
        start = time.perf_counter()
        rms = parallel.ordered_map(_sweep_case, (aircraft.vector(), grid), values)
        wall = time.perf_counter() - start
        out[f"jobs_{jobs}"] = {"cases": len(values), "wall_s": wall, "cases_per_s": len(values) / wall}
        out.setdefault("rms_bounce_acc_range", [min(rms), max(rms)])
    parallel.set_jobs(None)
    return out


BUILD_SCRIPT = """
import sys, time
from activegear.models.simulation import TimeGrid, passive_system, prepare
start = time.perf_counter()
prepare(passive_system(), TimeGrid(float(sys.argv[1]), 0.001), "fixed")
print(time.perf_counter() - start)
"""


def build_costs() -> dict:
    cache = Path(tempfile.mkdtemp(prefix="ag_cache_"))
    env = {**os.environ, "ACTIVEGEAR_CACHE_DIR": str(cache)}
    try:
        subprocess.run([sys.executable, "-c", BUILD_SCRIPT, "10"], env=env, cwd=ROOT, check=True, capture_output=True)
        out = {}
        for duration in ("10", "100"):
            done = subprocess.run([sys.executable, "-c", BUILD_SCRIPT, duration], env=env, cwd=ROOT, check=True,
                                  capture_output=True, text=True)
            out[f"fixed_{duration}s_build_s"] = float(done.stdout.strip())
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    out["ratio_100_over_10"] = out["fixed_100s_build_s"] / out["fixed_10s_build_s"]
    return out


def memory() -> dict:
    folder = Path(tempfile.mkdtemp(prefix="ag_mem_"))
    study = folder / "random_100s.yaml"
    study.write_text("kind: simulate\nsimulation: {duration: 100.0}\nrunway: {type: random, class: E, speed: 5.0}\n")
    try:
        child = run_child([sys.executable, "-m", "activegear.cli", "run", str(study), "--out", str(folder / "out"),
                           "--quiet", "--no-figures"], dict(os.environ))
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return {"random_100s_peak_rss_mb": child["peak_rss_mb"], "wall_s": child["wall_s"], "exit": child["exit"]}


def machine() -> dict:
    return {"cores": parallel.available_cores(), "processor": platform.processor() or platform.machine(),
            "python": platform.python_version(), "casadi": ca.__version__, "numpy": np.__version__,
            "platform": platform.platform()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", help="also write the JSON here")
    args = parser.parse_args(argv)
    report = {"machine": machine()}
    report["main_job"] = command_times("studies/paper_reproduction.yaml", args.repeats)
    report["optimize_pid"] = command_times("studies/optimize_pid_right_bump.yaml", args.repeats)
    report["passive_bump"] = passive_bump(max(5, args.repeats))
    report["hundred_cases"] = hundred_cases()
    report["build"] = build_costs()
    report["memory"] = memory()
    text = json.dumps(report, indent=2)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
