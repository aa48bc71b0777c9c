"""The covariance analysis (models.covariance, docs/covariance.md) against the issue's target of
≥ 10 000 cases per second: stationary RMS of every output and the ISO 2631 a_w of the passive and
sky-hook loops on the class-E shaping-filter runway at 5 m/s, over many parameter vectors (ks2, cs2,
ks1, cs1 drawn ±50 % around the Fokker preset), in one process. Also: how the time per case
grows with the number of cases (10 … 10 000), two threads against one, the `delayed` mapping (Padé
cascade, dense solves), the differentiable CasADi Function (value, and value with the gradient
over every parameter) and the interpolated-knot analysis (per case), and — for scale — one 10-s
exact-path simulation of the same case.

The floor of the fast path is numpy.linalg.eig of the augmented matrix (13–18 states): the JSON
gives it beside the throughput, so that a loaded machine's numbers can be read as a ratio.

Run from the repository root:  python -m benchmarks.bench_covariance [--repeats N] [--write]
Prints JSON (best and median of the repeats); --write also writes docs/bench_covariance.json.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

from activegear.models import covariance as cv
from activegear.models.controllers.skyhook import skyhook_system
from activegear.models.parameters import load_parameters
from activegear.models.runway import GearTrack
from activegear.models.runway_random import SHAPING_ALPHA, ShapingFilterRunway
from activegear.models.simulation import TimeGrid, passive_system, simulate

SIGMA, SPEED = 0.032, 5.0
SWEPT = ("ks2", "cs2", "ks1", "cs1")


def vectors(system, base: np.ndarray, count: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = np.tile(base, (count, 1))
    for name in SWEPT:
        out[:, system.parameter_index(name)] *= rng.uniform(0.5, 1.5, count)
    return out


def timed(fn, repeats: int) -> dict:
    times = []
    for _ in range(repeats):
        tic = time.perf_counter()
        fn()
        times.append(time.perf_counter() - tic)
    return {"best_s": min(times), "median_s": statistics.median(times)}


def skyhook_vector(params) -> np.ndarray:
    from activegear.models.controllers.skyhook import SKYHOOK_SYSTEM_PARAMETER_NAMES
    values = dict(zip(SKYHOOK_SYSTEM_PARAMETER_NAMES, np.zeros(len(SKYHOOK_SYSTEM_PARAMETER_NAMES))))
    values.update(dict(zip(params_names(), params.vector())))
    values.update({"c_sky_nose": 7.6e4, "c_sky_left": 8.4e4, "c_sky_right": 8.4e4, "force_lag": 0.004,
                   "force_limit_nose": 1e9, "force_limit_left": 1e9, "force_limit_right": 1e9})
    return np.array([values[n] for n in SKYHOOK_SYSTEM_PARAMETER_NAMES])


def params_names():
    from activegear.models.plant import PLANT_PARAMETER_NAMES
    return PLANT_PARAMETER_NAMES


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--write", action="store_true", help="also write docs/bench_covariance.json")
    args = parser.parse_args(argv)
    params = load_parameters()
    loops = {"passive": (passive_system(), params.vector()),
             "skyhook": (skyhook_system(), skyhook_vector(params))}
    out = {"machine": {"cpus": os.cpu_count(), "load_average_1min_at_start": os.getloadavg()[0]},
           "case": f"class E (σ = {SIGMA} m), {SPEED} m/s; parameters {', '.join(SWEPT)} ±50 %", "throughput": {}}
    for loop, (system, base) in loops.items():
        for mapping in ("same", "independent"):
            rows = {}
            for count in (10, 100, 1000, 10000) if loop == "passive" else (10, 1000):
                print(f"{loop} {mapping} {count}", file=sys.stderr, flush=True)
                p = vectors(system, base, count)
                for threads in (1, 2):
                    if threads == 2 and count < 1000:
                        continue
                    cv.stationary_rms_batch(system, p, SPEED, SIGMA, SHAPING_ALPHA, mapping, threads=threads)  # builds
                    t = timed(lambda: cv.stationary_rms_batch(system, p, SPEED, SIGMA, SHAPING_ALPHA, mapping,
                                                              threads=threads), args.repeats)
                    rows[f"{count}_cases_{threads}_threads"] = {**t, "cases_per_s": count / t["best_s"],
                                                                "us_per_case": 1e6 * t["best_s"] / count}
                if count == 1000:  # the method's floor: one batched eigen-decomposition of Ā
                    aug = cv.augmented(system, base, SPEED, SIGMA, SHAPING_ALPHA, mapping)["A"]
                    stack = np.repeat(aug[None], count, axis=0) * (1.0 + 1e-3 * np.random.default_rng(2).random(
                        (count, 1, 1)))
                    t = timed(lambda: np.linalg.eig(stack), args.repeats)
                    rows["floor_numpy_eig_of_A_bar_1000"] = {**t, "us_per_case": 1e6 * t["best_s"] / count,
                                                              "size": aug.shape[0]}
            out["throughput"][f"{loop}_{mapping}"] = rows
    print("delayed", file=sys.stderr, flush=True)
    system, base = loops["passive"]
    p = vectors(system, base, 20)
    cv.stationary_rms_batch(system, p[:2], SPEED, SIGMA, SHAPING_ALPHA, "delayed")
    t = timed(lambda: cv.stationary_rms_batch(system, p, SPEED, SIGMA, SHAPING_ALPHA, "delayed"), 2)
    out["delayed_pade16_passive"] = {**t, "cases_per_s": 20 / t["best_s"]}
    print("casadi", file=sys.stderr, flush=True)
    f = cv.covariance_function(system, "same")
    sym = ca.MX.sym("p", system.n_parameters)
    var, var_w = f(sym, SPEED, SIGMA, SHAPING_ALPHA)
    row = system.output_names.index("bounce_acc")
    metric = ca.vertcat(ca.sqrt(var[row]), ca.sqrt(var_w[0]))
    grad = ca.Function("grad", [sym], [metric, ca.jacobian(metric, sym)])
    out["casadi_function_same_passive"] = {
        "value": timed(lambda: f(base, SPEED, SIGMA, SHAPING_ALPHA), args.repeats),
        "value_and_gradient_22_parameters": timed(lambda: grad(base), args.repeats)}
    print("interpolated", file=sys.stderr, flush=True)
    cv.interpolated_rms(system, base, SPEED, SIGMA, SHAPING_ALPHA, 0.05, "same")
    out["interpolated_knots_same_passive"] = timed(
        lambda: cv.interpolated_rms(system, base, SPEED, SIGMA, SHAPING_ALPHA, 0.05, "same"), 2)
    track = GearTrack(speed=SPEED, wheelbase=params["a"] + params["b"])
    runway = ShapingFilterRunway(sigma=SIGMA, alpha=SHAPING_ALPHA, track=track, seed=1, mapping="same", duration=10.0)
    simulate(system, runway.elevation, base, TimeGrid(10.0, 0.001), "exact")
    out["one_10s_exact_simulation_for_scale"] = timed(
        lambda: simulate(system, runway.elevation, base, TimeGrid(10.0, 0.001), "exact"), args.repeats)
    out["machine"]["load_average_1min_at_end"] = os.getloadavg()[0]
    text = json.dumps(out, indent=2)
    print(text)
    if args.write:
        (Path(__file__).resolve().parents[1] / "docs" / "bench_covariance.json").write_text(text + "\n")


if __name__ == "__main__":
    main()
