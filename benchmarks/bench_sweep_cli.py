"""Sweep throughput through the command line (issue 22 item 3): `activegear run` of a passive
one-axis sweep (ks2 = ks3 varied, 10-s paper bumps, Fokker preset, 1 ms output, exact path) and of
the same sweep with the PID law (paper gains, fixed path), on the local pool of 2 worker processes,
for several sizes, in two ways side by side in this run:

- `batched`: the default chunks (about four per worker, at most 50 cases): each worker simulates
  its chunk's cases one by one and computes their metrics in one batch (kinds.simulate.run_metrics:
  one NumPy pass per column for the chunk);
- `per_case`: `--set sweep.chunk=1`: every case's metrics computed on its own (the way before the
  batch), the same numbers.

Each row is one fresh `activegear run … --no-figures` process (a warm compile cache: a warm-up
run first); `cases_per_s` is the cases over the sweep stage's wall time (metrics.json sweep.wall_s:
from the first case sent to the workers to the last back), `command_s` the whole command.
Run from the repository root:  python -m benchmarks.bench_sweep_cli [--sizes 10 100 1000] [--out F]
Prints JSON; the machine and its load average are recorded with it.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml


# the console script beside this interpreter (the command a user runs)
COMMAND = str(Path(sys.executable).parent / "activegear")


def study(n: int, gear: str, offset: float) -> dict:
    """n cases of ks2 = ks3 from 3.06e5 to 6.12e5 N/m (+ offset, so that no case repeats another run's)."""
    return {"name": f"bench_sweep_cli_{gear}_{n}", "kind": "sweep",
            "base": {"kind": "simulate", "gear": {"type": gear}, "simulation": {"duration": 10.0}},
            "sweep": {"axes": [{"key": "aircraft.overrides.ks2", "linspace": [3.06e5 + offset, 6.12e5 + offset, n]}],
                      "tie": [["aircraft.overrides.ks2", "aircraft.overrides.ks3"]], "max_cases": 100000}}


def run(folder: Path, n: int, gear: str, offset: float, extra: list[str]) -> dict:
    path = folder / f"{gear}_{n}_{offset:g}.yaml"
    path.write_text(yaml.safe_dump(study(n, gear, offset), sort_keys=False))
    out = folder / f"out_{gear}_{n}_{offset:g}"
    start = time.perf_counter()
    done = subprocess.run([COMMAND, "run", str(path), "--out", str(out), "--no-figures",
                           "--quiet", "--jobs", "2", *extra], capture_output=True, text=True)
    command = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(done.stderr)
    sweep = json.loads((out / "metrics.json").read_text())["sweep"]
    shutil.rmtree(out)
    return {"cases": n, "sweep_wall_s": sweep["wall_s"], "cases_per_s": n / sweep["wall_s"],
            "ms_per_case": 1e3 * sweep["wall_s"] / n, "command_s": command}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000])
    parser.add_argument("--pid-sizes", type=int, nargs="+", default=[10, 100])
    parser.add_argument("--out")
    args = parser.parse_args(argv)
    result = {"case": "10-s paper bumps, Fokker preset, 1 ms output; ks2 = ks3 varied; 2 worker processes",
              "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform(),
                          "load_average_at_start": os.getloadavg()}}
    with tempfile.TemporaryDirectory(prefix="bench_sweep_cli_") as tmp:
        folder = Path(tmp)
        for gear, sizes in (("passive", args.sizes), ("pid", args.pid_sizes)):
            run(folder, 4, gear, 0.5, [])  # warm-up: the compile cache
            rows = {}
            for i, n in enumerate(sizes):
                rows[str(n)] = {"batched": run(folder, n, gear, 1.0 + i, []),
                                "per_case": run(folder, n, gear, 100.0 + i, ["--set", "sweep.chunk=1"])}
                print(json.dumps({gear: rows[str(n)]}), flush=True)
            result[gear] = rows
    result["targets"] = {"passive_cases_per_s": 100, "pid_cases_per_s": 30}
    result["load_average_at_end"] = os.getloadavg()
    text = json.dumps(result, indent=2)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")
    return result


if __name__ == "__main__":
    main()
