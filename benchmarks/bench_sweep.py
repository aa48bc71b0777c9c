"""Sweep throughput (issue 13): 10-s paper-bump simulations (Fokker preset, 1 ms output) of many
parameter vectors (main-gear ks2 = ks3 and cs2 = cs3 varied), passive (the exact path) and with the
PID loop (paper gains, default actuator: the fixed JIT-compiled RK4 path), in cases per second:

- `loop`: a Python loop of activegear.scenario.run_case (simulate) over the cases — the same cached
  Functions every case, in one process;
- `batched_threads_T`: activegear.models.batch_simulation.simulate_batch, one Function `map`-ed over the cases on
  T threads (groups of at most GROUP cases per call, so that the records fit in memory);
- `pool_2`: the loop split in chunks over 2 worker processes (activegear.parallel.ordered_map, as the
  sweep kind's local executor runs its cases);
- `solve_ivp`: a loop of SciPy solve_ivp (RK45, rtol 1e-6, atol 1e-9) on the NumPy oracle of
  tests/oracle.py, the independent reference (a few cases: it is slow);
- `sweep_kind`: the whole `sweep` kind (every case validated, simulated and its full metrics.json
  computed: ISO 2631 filters, stability verdict, …) with the local executor (2 processes) and with
  Dask (a LocalCluster of 2 single-threaded worker processes), whose difference per case is the
  Dask overhead.

Run from the repository root:  python -m benchmarks.bench_sweep [--out docs/bench_sweep.json] [--quick]
Timings are time.perf_counter around the calls after one warm-up (builds and JIT compilation are not
in them); the load average of the machine is recorded with them (other work on the machine slows
every figure, the ratios less).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np
from scipy import integrate

import activegear
from activegear.parallel import ordered_map, set_jobs
from activegear.scenario import initial_state, run_case
from activegear.models.batch_simulation import simulate_batch
from tests.oracle import closed_loop_rhs_function, closed_loop_state_size, oracle_rhs

GROUP = 100  # cases per batched call (10 001 samples × 24 outputs × 100 cases ≈ 190 MB of record)
RK45 = {"method": "RK45", "rtol": 1e-6, "atol": 1e-9}


def setup(gear: dict, n: int):
    """The study's scenario, its gear model and n parameter vectors (ks2 = ks3 and cs2 = cs3 from 0.75
    to 1.5 × the paper's) with their initial states."""
    study = activegear.load({"kind": "simulate", "gear": gear, "simulation": {"duration": 10.0, "output_dt": 0.001}})
    scenario, model = study.scenario(), study.built["gear"]
    system = model.system
    ks = np.linspace(0.75, 1.5, n) * 4.08e5
    cs = np.linspace(1.5, 0.75, n) * 6.25e5
    vectors = np.array([system.parameter_vector(model.parameters, ks2=k, ks3=k, cs2=c, cs3=c) for k, c in zip(ks, cs)])
    models = [type(model)(system, p, model.description, model.linear, model.sampled) for p in vectors]
    x0 = np.array([initial_state(m, scenario.runway) for m in models])
    return study, scenario, model, vectors, models, x0


def timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def loop_task(context, chunk):
    scenario, models = context
    for i in chunk:
        run_case(scenario, models[i])
    return len(chunk)


def throughput(gear: dict, sizes: list[int]) -> dict:
    out = {}
    for n in sizes:
        study, scenario, model, vectors, models, x0 = setup(gear, n)
        signal = model.signal(scenario.runway)
        run_case(scenario, models[0])  # warm-up: builds and JIT compiles
        simulate_batch(model.system, signal, vectors[:2], scenario.grid, "auto", x0[:2], threads=2)
        row = {"cases": n}
        row["loop_s"] = timed(lambda: [run_case(scenario, m) for m in models])
        for threads in (1, 2):
            row[f"batched_threads_{threads}_s"] = timed(lambda: [
                simulate_batch(model.system, signal, vectors[i:i + GROUP], scenario.grid, "auto", x0[i:i + GROUP],
                               threads=threads) for i in range(0, n, GROUP)])
        set_jobs(2)
        try:
            chunks = [list(range(i, min(n, i + max(1, n // 8)))) for i in range(0, n, max(1, n // 8))]
            row["pool_2_s"] = timed(lambda: ordered_map(loop_task, (scenario, models), chunks))
        finally:
            set_jobs(None)
        for key in [k for k in row if k.endswith("_s")]:
            row[key.replace("_s", "_cases_per_s")] = n / row[key]
        row["integrator"] = run_case(scenario, models[0]).solver["integrator"]
        out[str(n)] = row
        print(json.dumps({gear["type"]: row}), flush=True)
    return out


def solve_ivp_rate(gear: dict, n: int) -> dict:
    """Cases per second of a solve_ivp loop on the oracle (RK45), the same parameter vectors."""
    study, scenario, model, vectors, models, x0 = setup(gear, n)
    runway, times = scenario.runway, scenario.grid.times
    base = dict(study.parameters.values)
    cases = []
    for k, c in zip(np.linspace(0.75, 1.5, n) * 4.08e5, np.linspace(1.5, 0.75, n) * 6.25e5):
        cases.append({**base, "ks2": k, "ks3": k, "cs2": c, "cs3": c})
    if gear["type"] == "passive":
        def one(values):
            sol = integrate.solve_ivp(oracle_rhs, (0.0, times[-1]), np.zeros(12), t_eval=times, args=(values, runway),
                                      **RK45)
            assert sol.success, sol.message
    else:
        from activegear.models.actuator import ActuatorSettings, default_servo_gain
        from activegear.models.controllers import DEFAULT_DERIVATIVE_FILTER, DEFAULT_TRACKING_TIME, PidGains

        gains = PidGains.preset("zn_paper")
        oracle_gains = {"kp": gains.kp, "ki": gains.ki, "kd": gains.kd}
        settings = ActuatorSettings(servo_gain=tuple(default_servo_gain(study.parameters.static_state()["strut_load"])))
        actuator = {"servo_gain": settings.servo_gain, "stroke_limit": settings.valve_limit,
                    "force_limit": settings.force_limit, "valve_lag": settings.valve_lag,
                    "valve_sign": settings.valve_sign, "coupling": settings.coupling,
                    "derivative_filter": DEFAULT_DERIVATIVE_FILTER, "tracking_time": DEFAULT_TRACKING_TIME}

        def one(values):
            rhs = closed_loop_rhs_function(values, runway, oracle_gains, actuator)
            sol = integrate.solve_ivp(rhs, (0.0, times[-1]), np.zeros(closed_loop_state_size(actuator)), t_eval=times,
                                      **RK45)
            assert sol.success, sol.message
    seconds = timed(lambda: [one(v) for v in cases])
    return {"cases": n, "s": seconds, "cases_per_s": n / seconds, **{k: v for k, v in RK45.items()},
            "rhs": "tests/oracle.py (NumPy)"}


def sweep_study(n: int, executor: str, address: str | None = None, offset: float = 0.0) -> dict:
    """A passive ks2 = ks3 sweep of n cases (`offset` shifts the range, so that no case repeats one
    of an earlier run's: every case is simulated)."""
    dask = {"address": address} if address else {"workers": 2}
    return {"name": "bench_sweep", "kind": "sweep",
            "base": {"kind": "simulate", "gear": {"type": "passive"}, "simulation": {"duration": 10.0}},
            "sweep": {"axes": [{"key": "aircraft.overrides.ks2", "linspace": [3.06e5 + offset, 6.12e5 + offset, n]}],
                      "tie": [["aircraft.overrides.ks2", "aircraft.overrides.ks3"]], "executor": executor,
                      **(dask if executor == "dask" else {})}}


def sweep_kind(sizes: list[int], dask: bool) -> dict:
    """The sweep kind, local (2 processes) and on Dask: a cold LocalCluster the kind starts itself
    (its start-up and the workers' first builds included), and a warm one (2 worker processes that
    have run a case before: the steady-state overhead per case against the local pool)."""
    out = {}
    set_jobs(2)
    cluster = None
    try:
        activegear.run(activegear.load(sweep_study(2, "local")))  # warm-up
        if dask:
            from distributed import LocalCluster

            cold = activegear.run(activegear.load(sweep_study(10, "dask", offset=1.0)))
            out["dask_cold_10"] = cold.metrics["sweep"]["execution"]
            cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=40)
            activegear.run(activegear.load(sweep_study(4, "dask", cluster.scheduler_address, offset=2.0)))  # warm-up
        for n in sizes:
            row = {"cases": n}
            tic = time.perf_counter()
            study = activegear.load(sweep_study(n, "local"))
            row["validate_s"] = time.perf_counter() - tic
            result = activegear.run(study)
            row["local_wall_s"] = result.metrics["sweep"]["wall_s"]
            row["local_cases_per_s"] = n / row["local_wall_s"]
            if dask:
                result = activegear.run(activegear.load(sweep_study(n, "dask", cluster.scheduler_address, offset=3.0)))
                ex = result.metrics["sweep"]["execution"]
                row.update({"dask_warm_connect_s": ex["startup_wall_s"], "dask_warm_wall_s": ex["wall_s"],
                            "dask_warm_cases_per_s": n / ex["wall_s"],
                            "dask_overhead_per_case_s": (ex["wall_s"] - row["local_wall_s"]) / n})
            out[str(n)] = row
            print(json.dumps({"sweep_kind": row}), flush=True)
    finally:
        set_jobs(None)
        if cluster is not None:
            cluster.close()
    return out


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="write the JSON here (e.g. docs/bench_sweep.json)")
    parser.add_argument("--quick", action="store_true", help="10 and 100 cases only, fewer solve_ivp cases")
    parser.add_argument("--no-dask", action="store_true")
    args = parser.parse_args(argv)
    passive_sizes = [10, 100] if args.quick else [10, 100, 1000]
    result = {"case": "10-s paper bumps, Fokker preset, 1 ms output; ks2 = ks3, cs2 = cs3 varied",
              "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform(),
                          "load_average_at_start": os.getloadavg()}}
    result["passive"] = throughput({"type": "passive"}, passive_sizes)
    result["pid"] = throughput({"type": "pid"}, [10, 100] if not args.quick else [10])
    result["solve_ivp"] = {"passive": solve_ivp_rate({"type": "passive"}, 2),
                           "pid": solve_ivp_rate({"type": "pid"}, 2)}
    print(json.dumps({"solve_ivp": result["solve_ivp"]}), flush=True)
    result["sweep_kind"] = sweep_kind([10, 40] if args.quick else [10, 100], not args.no_dask)
    best = {g: max(max(r[k] for k in r if k.endswith("cases_per_s") and not k.startswith("loop"))
                   for r in result[g].values()) for g in ("passive", "pid")}
    result["summary"] = {
        "best_batched_cases_per_s": best,
        "vs_solve_ivp": {g: best[g] / result["solve_ivp"][g]["cases_per_s"] for g in ("passive", "pid")},
        "targets": {"passive_cases_per_s": 200, "pid_cases_per_s": 50, "vs_solve_ivp": 500},
        "load_average_at_end": os.getloadavg()}
    text = json.dumps(result, indent=2)
    print(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")
    return result


if __name__ == "__main__":
    main()
