"""Wall time of the 10-s paper-bump simulation (docs/model.md §3, Fokker preset, 1 ms output), passive and
with the PID closed loop (docs/model.md §4–5, the paper's gains, default actuator): CVODES, the JIT-compiled
fixed-step RK4 path, and SciPy's solve_ivp RK45 on the NumPy oracle (tests/oracle.py).

Run from the repository root:  python -m benchmarks.bench_simulate [--out FILE.json] [--figure FILE.png]
Prints JSON to stdout: the passive case at the top level, the closed loop under "pid". Timings are
time.perf_counter around the public call, end to end, medians of repeats after one warm-up call; the
one-off build (and JIT compilation) is timed separately.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

import casadi as ca
import numpy as np
import scipy
from scipy import integrate

from activegear.models.actuator import ActuatorSettings, default_servo_gain
from activegear.models.controllers import (DEFAULT_DERIVATIVE_FILTER, DEFAULT_TRACKING_TIME, PidGains, pid_parameter_vector,
                                system_for)
from activegear.models.parameters import load_parameters
from activegear.models.runway import PaperBumps
from activegear.models.simulation import TimeGrid, compiler_available, passive_system, simulate
from tests.oracle import (closed_loop_rhs_function, closed_loop_state_size, oracle_closed_loop_outputs, oracle_outputs,
                          oracle_rhs)

GEARS = ("nose", "left", "right")
# docs/study_format.md timeseries columns with a response in them (t, ug_* and force_* are compared too for
# the fixed path, where they are produced by the same code; the oracle has no notion of them).
RESPONSE_COLUMNS = ("bounce", "pitch", "roll", "bounce_acc", "pitch_acc", "roll_acc",
                    *(f"{q}_{g}" for q in ("wheel", "strut") for g in GEARS))
CONTRACT_COLUMNS = ("ug_nose", "ug_left", "ug_right", *RESPONSE_COLUMNS, *(f"force_{g}" for g in GEARS))
RK45_RTOL, RK45_ATOL = 1e-6, 1e-9
VALVE_COLUMNS = tuple(f"valve_{g}" for g in GEARS)
PID_RESPONSE_COLUMNS = (*RESPONSE_COLUMNS, *(f"force_{g}" for g in GEARS), *VALVE_COLUMNS)
PID_CONTRACT_COLUMNS = (*CONTRACT_COLUMNS, *VALVE_COLUMNS)
PID_GAINS = "zn_paper"


def peak_errors(values: dict, reference: dict, columns) -> dict:
    """max |value − reference| per column in units of the reference's peak (absolute if all zero)."""
    out = {}
    for c in columns:
        scale = float(np.max(np.abs(reference[c])))
        out[c] = float(np.max(np.abs(np.asarray(values[c]) - reference[c])) / (scale if scale > 0 else 1.0))
    return out


def worst(errors: dict) -> dict:
    column = max(errors, key=errors.get)
    return {"max": errors[column], "column": column}


def timed(function, repeats: int):
    """(list of end-to-end times, list of results)."""
    times, results = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        results.append(function())
        times.append(time.perf_counter() - start)
    return times, results


def time_paths(paths: dict):
    """For each name -> (function, repeats): one warm-up call (it builds, JIT-compiles, caches), then
    the timed repeats. Returns (warm-up s, times, results, medians), each keyed by name."""
    warmup, times, results = {}, {}, {}
    for name, (function, _) in paths.items():
        start = time.perf_counter()
        function()
        warmup[name] = time.perf_counter() - start
    for name, (function, repeats) in paths.items():
        times[name], results[name] = timed(function, repeats)
    return warmup, times, results, {name: statistics.median(t) for name, t in times.items()}


def measure(cvodes_run, fixed_run, scipy_run, repeats: tuple, contract_columns, response_columns,
            rhs_description: str) -> dict:
    """Time the three paths (repeats: fixed, cvodes, solve_ivp) and summarise: medians, ratios, the
    one-off build (first call − median, through the public API only), errors against CVODES."""
    repeats_fast, repeats_cvodes, repeats_scipy = repeats
    warmup, times, results, median = time_paths(
        {"cvodes": (cvodes_run, repeats_cvodes), "fixed": (fixed_run, repeats_fast),
         "solve_ivp_rk45": (scipy_run, repeats_scipy)})
    cvodes_results, fixed_results = results["cvodes"], results["fixed"]
    reference, fixed, oracle = cvodes_results[-1].columns, fixed_results[-1].columns, results["solve_ivp_rk45"][-1]
    fixed_errors = peak_errors(fixed, reference, contract_columns)
    scipy_errors = peak_errors(oracle, reference, response_columns)
    cvodes_solver, fixed_solver = cvodes_results[-1].solver, fixed_results[-1].solver
    return {
        "methods": {
            "cvodes": {"tolerances": {k: v for k, v in cvodes_solver.items() if k.endswith("tol")},
                       "restarts": cvodes_solver["restarts"]},
            "fixed": {"method": "rk4", "step_s": fixed_solver["step_s"], "jit": fixed_solver["jit"],
                      "compiler_available": compiler_available()},
            "solve_ivp_rk45": {"rtol": RK45_RTOL, "atol": RK45_ATOL, "nfev": int(oracle["nfev"]),
                               "rhs": rhs_description},
        },
        "repeats": {"cvodes": repeats_cvodes, "fixed": repeats_fast, "solve_ivp_rk45": repeats_scipy},
        # the first (warm-up) call builds and caches the integrator (for `fixed`: the RK4 block and
        # its JIT compilation)
        "build_s": {"cvodes_first_call_minus_median_s": warmup["cvodes"] - median["cvodes"],
                    "fixed_jit_first_call_minus_median_s": warmup["fixed"] - median["fixed"]},
        "warmup_call_s": warmup,
        "median_s": median,
        "times_s": times,
        "median_internal_wall_s": {"cvodes": statistics.median(r.solver["wall_s"] for r in cvodes_results),
                                   "fixed": statistics.median(r.solver["wall_s"] for r in fixed_results)},
        "ratios": {"solve_ivp_over_fixed": median["solve_ivp_rk45"] / median["fixed"],
                   "solve_ivp_over_cvodes": median["solve_ivp_rk45"] / median["cvodes"],
                   "cvodes_over_fixed": median["cvodes"] / median["fixed"]},
        "max_error_vs_cvodes": {"fixed": worst(fixed_errors), "solve_ivp_rk45": worst(scipy_errors),
                                "units": "max |y − y_cvodes| / max |y_cvodes| per column, worst column"},
        "errors_vs_cvodes": {"fixed": fixed_errors, "solve_ivp_rk45": scipy_errors},
    }


def run(repeats_fast: int = 20, repeats_cvodes: int = 5, repeats_scipy: int = 5) -> dict:
    params = load_parameters()
    runway = PaperBumps()
    grid = TimeGrid(10.0, 1e-3)
    p = params.vector()

    start = time.perf_counter()
    system = passive_system("consistent")
    plant_build = time.perf_counter() - start

    def cvodes_run():
        return simulate(system, runway.elevation, p, grid, "cvodes")

    def fixed_run():
        return simulate(system, runway.elevation, p, grid, "fixed")

    def scipy_run():
        sol = integrate.solve_ivp(oracle_rhs, (0.0, grid.duration), np.zeros(12), method="RK45",
                                  rtol=RK45_RTOL, atol=RK45_ATOL, t_eval=grid.times, args=(params.values, runway))
        if not sol.success:
            raise RuntimeError(sol.message)
        out = oracle_outputs(params.values, runway, sol.t, sol.y.T)
        out["nfev"] = sol.nfev
        return out

    out = measure(cvodes_run, fixed_run, scipy_run, (repeats_fast, repeats_cvodes, repeats_scipy),
                  CONTRACT_COLUMNS, RESPONSE_COLUMNS,
                  "tests/oracle.py oracle_rhs (NumPy, runway at the exact time)")
    out["build_s"] = {"plant_s": plant_build, **out["build_s"]}
    return {
        "case": {"runway": "paper_bumps", "preset": params.preset, "coupling": "consistent",
                 "duration_s": grid.duration, "output_dt_s": grid.output_dt},
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "casadi": ca.__version__,
                    "numpy": np.__version__, "scipy": scipy.__version__, "platform": platform.platform()},
        **out,
    }


def run_pid(repeats_fast: int = 20, repeats_cvodes: int = 5, repeats_scipy: int = 5) -> dict:
    """The same three paths on the PID closed loop: paper gains (Tables 2–3), default actuator (G from
    the static strut loads, 4 ms valve lag, sign +1, consistent coupling), strut reference 0."""
    params = load_parameters()
    runway = PaperBumps()
    grid = TimeGrid(10.0, 1e-3)
    gains = PidGains.preset(PID_GAINS)
    actuator = ActuatorSettings(servo_gain=tuple(default_servo_gain(params.static_state()["strut_load"])))
    p = pid_parameter_vector(params, gains, actuator)
    oracle_actuator = {"servo_gain": actuator.servo_gain, "stroke_limit": actuator.valve_limit,
                       "force_limit": actuator.force_limit, "valve_lag": actuator.valve_lag,
                       "valve_sign": actuator.valve_sign, "coupling": actuator.coupling,
                       "derivative_filter": DEFAULT_DERIVATIVE_FILTER, "tracking_time": DEFAULT_TRACKING_TIME}
    oracle_gains = {"kp": gains.kp, "ki": gains.ki, "kd": gains.kd}

    def signal(t):
        return np.hstack([runway.elevation(t), np.zeros((np.size(t), 3))])

    start = time.perf_counter()
    system = system_for(actuator)
    closed_loop_build = time.perf_counter() - start

    def cvodes_run():
        return simulate(system, signal, p, grid, "cvodes", breakpoints=runway.breakpoints())

    def fixed_run():
        return simulate(system, signal, p, grid, "fixed")

    def scipy_run():
        # the oracle's right-hand side with its settings prepared once (inside the timing)
        rhs = closed_loop_rhs_function(params.values, runway, oracle_gains, oracle_actuator)
        sol = integrate.solve_ivp(rhs, (0.0, grid.duration), np.zeros(closed_loop_state_size(oracle_actuator)),
                                  method="RK45", rtol=RK45_RTOL, atol=RK45_ATOL, t_eval=grid.times)
        if not sol.success:
            raise RuntimeError(sol.message)
        out = oracle_closed_loop_outputs(params.values, runway, sol.t, sol.y.T, oracle_gains, oracle_actuator)
        out["nfev"] = sol.nfev
        return out

    out = measure(cvodes_run, fixed_run, scipy_run, (repeats_fast, repeats_cvodes, repeats_scipy),
                  PID_CONTRACT_COLUMNS, PID_RESPONSE_COLUMNS,
                  "tests/oracle.py closed_loop_rhs_function (= oracle_closed_loop_rhs; NumPy, runway at the "
                  "exact time)")
    out["build_s"] = {"closed_loop_s": closed_loop_build, **out["build_s"]}
    return {
        "case": {"runway": "paper_bumps", "preset": params.preset, "controller": "pid", "gains": PID_GAINS,
                 "gains_table": gains.as_table(), "coupling": actuator.coupling,
                 "servo_gain_n": list(actuator.servo_gain), "valve_limit": list(actuator.valve_limit),
                 "valve_lag_s": actuator.valve_lag, "valve_sign": actuator.valve_sign,
                 "derivative_filter_s": DEFAULT_DERIVATIVE_FILTER, "tracking_time_s": DEFAULT_TRACKING_TIME,
                 "n_states": system.n_states, "duration_s": grid.duration, "output_dt_s": grid.output_dt},
        **out,
    }


def draw(result: dict, path: str) -> None:
    """Grouped bars (log scale): per path, the passive case and (if present) the PID closed loop."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    step_ms = 1e3 * result["methods"]["fixed"]["step_s"]
    labels = {"cvodes": "CVODES\n(simulate)", "fixed": f"RK4 {step_ms:g} ms, JIT\n(simulate, fixed)",
              "solve_ivp_rk45": "solve_ivp RK45\n(NumPy oracle)"}
    names = list(labels)
    cases = [("passive", result, "#4c72b0")]
    if "pid" in result:
        cases.append(("PID closed loop", result["pid"], "#dd8452"))
    width = 0.8 / len(cases)
    fig, ax = plt.subplots(figsize=(7.2, 4.6))
    positions = np.arange(len(names))
    every = []
    for k, (case, data, colour) in enumerate(cases):
        values = [data["median_s"][n] for n in names]
        every += values
        offset = (k - (len(cases) - 1) / 2) * width
        bars = ax.bar(positions + offset, values, width, label=case, color=colour)
        for bar, value in zip(bars, values):
            ax.annotate(f"{value * 1e3:.0f} ms" if value >= 1 else f"{value * 1e3:.1f} ms",
                        (bar.get_x() + bar.get_width() / 2, value), ha="center", va="bottom", fontsize=8)
    ax.set_xticks(positions, [labels[n] for n in names])
    ax.set_yscale("log")
    ax.set_ylabel("median wall time, end to end (s)")
    ax.set_title("10-s paper-bump simulation, 1 ms output")
    lines = []
    for case, data, _ in cases:
        r = data["ratios"]
        lines.append(f"{case}: solve_ivp / fixed = {r['solve_ivp_over_fixed']:.0f}×, "
                     f"solve_ivp / CVODES = {r['solve_ivp_over_cvodes']:.0f}×, "
                     f"RK4 JIT {data['build_s']['fixed_jit_first_call_minus_median_s']:.1f} s once")
    ax.text(0.02, 0.97, "\n".join(lines) + "\n(one-off RK4 build + JIT not in the bars)", transform=ax.transAxes,
            va="top", fontsize=8)
    ax.legend(loc="center left", fontsize=9)
    ax.set_ylim(min(every) / 3, max(every) * 30)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="also write the JSON to this file")
    parser.add_argument("--figure", help="draw grouped bars (log scale) of the medians to this PNG")
    parser.add_argument("--repeats", type=int, default=20, help="repeats of the fixed path (default 20)")
    parser.add_argument("--repeats-cvodes", type=int, default=5, help="repeats of CVODES (default 5)")
    parser.add_argument("--repeats-scipy", type=int, default=5, help="repeats of solve_ivp (default 5)")
    parser.add_argument("--no-pid", action="store_true", help="time the passive case only (no 'pid' section)")
    args = parser.parse_args(argv)
    if min(args.repeats, args.repeats_cvodes, args.repeats_scipy) < 1:
        parser.error("repeats must be >= 1")
    # An empty cache of compiled code (models/compiled.py), so that the warm-up call's build is the
    # one-off compilation, not a load from the user's cache (benchmarks/bench_compile_cache.py has both).
    import shutil
    import tempfile

    os.environ["ACTIVEGEAR_CACHE_DIR"] = cache = tempfile.mkdtemp(prefix="activegear-bench-cache-")
    try:
        result = run(args.repeats, args.repeats_cvodes, args.repeats_scipy)
        if not args.no_pid:
            result["pid"] = run_pid(args.repeats, args.repeats_cvodes, args.repeats_scipy)
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    text = json.dumps(result, indent=2)
    print(text)
    if args.out:
        with open(args.out, "w") as handle:
            handle.write(text + "\n")
    if args.figure:
        draw(result, args.figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
