"""NLP over the PID gains: minimise the mean-square bounce acceleration of one scenario through the
fixed-step path, with exact gradients by algorithmic differentiation through `mapaccum`, solved by
IPOPT (limited-memory Hessian: the exact one would differentiate 80 000 RK4 steps twice).

Decision variables: kp, ki, kd of the nose gear and of the main gears (left = right), scaled to
order one by the start's magnitudes (STYLE.md §11); each sets the closed loop's parameters by name
(GAIN_PARAMETERS, through System.parameter_index), never by position. The problem is built once;
every start of a multi-start reuses the same solver. No file I/O.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from activegear.models.controllers import GEARS, pid_system
from activegear.models.simulation import DEFAULT_MAX_STEP, System, TimeGrid, fixed_integrator

from .iterations import IterationCallback
from .holding import active_set, flat_threshold, stationarity_tolerance
from .objectives import end_window_weights

# The decision list: each decision variable, in the order of the NLP's vector, and the named
# parameters of the closed loop (models.controllers.pid, PID_PARAMETER_NAMES) it sets. The mains
# share their gains: kp_main sets kp_left and kp_right.
GAIN_PARAMETERS = {
    "kp_nose": ("kp_nose",), "ki_nose": ("ki_nose",), "kd_nose": ("kd_nose",),
    "kp_main": ("kp_left", "kp_right"), "ki_main": ("ki_left", "ki_right"), "kd_main": ("kd_left", "kd_right"),
}
GAIN_ORDER = tuple(GAIN_PARAMETERS)
# Return to equilibrium in the NLP: over the end window of models.stability (the last END_FRACTION
# of the record), each strut's mean offset and its drift (least-squares slope × window) beyond
# ±END_LIMIT is penalised quadratically, END_WEIGHT per m² (1 mm beyond costs as much as
# 0.1 m/s² of RMS acceleration). Without it the optimum latches: with valve sign −1 the ki term is a
# negative spring, and the lowest acceleration is a strut held at its valve limit (issue 8). A
# penalty, not a constraint: a constraint Jacobian would JIT-compile six more derivative blocks of
# the RK4 map (minutes of gcc); the stability verdict on the CVODES re-simulation decides anyway.
END_LIMIT = 1e-3  # m
END_WEIGHT = 1e4  # (m/s²)² per m²
# tol on the scaled problem (objective ~0.1–1 m²/s⁴); 'acceptable' ends L-BFGS's slow tail.
DEFAULT_IPOPT = {"max_iter": 60, "tol": 1e-6, "acceptable_tol": 1e-4, "acceptable_iter": 3,
                 "hessian_approximation": "limited-memory", "print_level": 0, "sb": "yes"}


# Valve sign −1 turns the loop's ki term into a spring of stiffness −N·ki on each strut and its kp
# term into a damper of −N·kp (N = 8·G·A/(3π), the describing gain of F = G l|l| at valve amplitude
# A). Past ks/N and cs/N the strut's net static stiffness or damping is negative at that amplitude
# and the strut latches at the valve limit (issue 8: the first optimum had ki_main = 76 > ks/N = 22).
# The upper bounds are capped at this fraction of those limits, at full valve: necessary, not
# sufficient; the stability verdict on the re-simulation decides.
NEGATIVE_SPRING_MARGIN = 0.9


def sign_minus_caps(parameters, servo_gain, valve_limit, valve_sign: int) -> dict:
    """{gain name of GAIN_ORDER: cap} for valve sign −1 (empty for +1): ki ≤ margin·ks/N, kp ≤
    margin·cs/N per gear group, N = 8·G·l_max/(3π) (N per valve unit), the mains' smallest."""
    if valve_sign != -1:
        return {}
    gain = 8.0 * np.asarray(servo_gain, float) * np.asarray(valve_limit, float) / (3.0 * np.pi)
    ks = np.array([parameters[f"ks{i}"] for i in (1, 2, 3)])
    cs = np.array([parameters[f"cs{i}"] for i in (1, 2, 3)])
    with np.errstate(divide="ignore"):
        ki_cap, kp_cap = NEGATIVE_SPRING_MARGIN * ks / gain, NEGATIVE_SPRING_MARGIN * cs / gain
    return {"ki_nose": float(ki_cap[0]), "ki_main": float(min(ki_cap[1:])),
            "kp_nose": float(kp_cap[0]), "kp_main": float(min(kp_cap[1:]))}


def gain_indices(system: System | None = None) -> dict:
    """{decision variable of GAIN_ORDER: positions in `system`'s parameter vector of the gains it
    sets}, by name. `system`: the closed loop (default the PID loop: every pid_system has the same
    parameter names)."""
    system = pid_system() if system is None else system
    return {name: system.parameter_indices(GAIN_PARAMETERS[name]) for name in GAIN_ORDER}


def named_gains(gains) -> dict:
    """{parameter name: value} that the six decision values `gains` (GAIN_ORDER) set."""
    gains = list(gains)
    if len(gains) != len(GAIN_ORDER):
        raise ValueError(f"expected {len(GAIN_ORDER)} gains ({', '.join(GAIN_ORDER)}), got {len(gains)}")
    return {parameter: value for name, value in zip(GAIN_ORDER, gains) for parameter in GAIN_PARAMETERS[name]}


def with_gains(base: np.ndarray, gains: np.ndarray, system: System | None = None) -> np.ndarray:
    """The closed-loop parameter vector `base` with the six gains of GAIN_ORDER written in by name.
    `system`: the System `base` belongs to (default the PID loop, whose names every PID loop has)."""
    system = pid_system() if system is None else system
    return system.parameter_vector(base, named_gains(gains))


def decision_parameters(system: System, base: np.ndarray, gains) -> ca.MX:
    """The parameter vector of `system` as a CasADi column: `base` with the decision gains `gains`
    (symbolic, GAIN_ORDER) in the entries they set by name: the vector the NLP integrates."""
    base = system.parameter_vector(base)  # checks the length
    entries = [ca.MX(float(v)) for v in base]
    symbolic = [gains[i] for i in range(len(GAIN_ORDER))]
    for name, value in named_gains(symbolic).items():
        entries[system.parameter_index(name)] = value
    return ca.vertcat(*entries)


def gains_table(gains: np.ndarray) -> dict:
    g = dict(zip(GAIN_ORDER, map(float, gains)))
    return {"nose": {k: g[f"{k}_nose"] for k in ("kp", "ki", "kd")},
            "main": {k: g[f"{k}_main"] for k in ("kp", "ki", "kd")}}


@dataclass
class PidProblem:
    """The NLP and its pieces: `objective(gains)` (mean-square bounce acceleration, m²/s⁴) and the
    IPOPT solver over scaled gains z = gains / scale within [0, upper]."""

    solver: ca.Function | None  # None when built with solver=False
    objective: ca.Function
    scale: np.ndarray
    upper: np.ndarray
    end_offsets: ca.Function | None = None  # z -> struts' end mean and drift (m), nose, left, right
    parameters: ca.Function | None = None  # z -> the closed loop's parameter vector the NLP integrates
    penalised_gradient: ca.Function | None = None  # z -> ∂(what IPOPT minimises)/∂z, (m/s²)² per unit of z
    ipopt: dict | None = None  # the IPOPT options used
    iterations: object = None  # the solver's iteration callback (optimize.nlp: progress only); must outlive it


# The NLP's gradient (issue 10, item 5): reverse mode through the RK4 map, the block's adjoint
# (adj1_<block>) compiled into the block's own library in the persistent cache (models.compiled),
# so it is compiled once per machine (block + adjoint, -O3 -march=native: ≈ 30 s on the 2-core
# machine, ≈ 1 s to load from the cache) instead of JIT-compiled by nlpsol in every process (20 s).
# Measured on optimize_pid_right_bump (6 variables, 1500 blocks of 2 × 8 RK4 steps, z = 1):
#   objective 13.5–14.5 ms; reverse gradient 92–94 ms (6.8–6.9×) with mapaccum base 40, 106 ms
#   (7.4×) with CasADi's default base 10 (each level of mapaccum's tower of Functions evaluates its
#   part of the record again in the reverse sweep; base 1500, one level, builds in 112 s);
#   the adjoint is 61 241 instructions against the block's 21 326 (2.9×); forward mode needs the
#   6-direction block (244 451 instructions, 11.5×; CasADi takes it only beside fwd1_): compiled,
#   173 s to compile and the gradient 26× the objective; interpreted, forward and reverse cost the
#   same (5.6× and 5.7×). Reverse, compiled, is the choice. -O1 instead of -O3 -march=native
#   halves the compile but makes the gradient 2.4× slower. A flat chain of the 1500 block calls
#   instead of mapaccum (inlined, nothing evaluated twice) gives 4.8× against 6.3× in the same
#   process, the same iterates to the last digit, but building nlpsol over it takes 8 s against
#   0.3 s (CasADi's reverse over 1500 call nodes): a loss unless a run takes > 150 gradients.
NLP_DERIVATIVES = ("reverse",)
NLP_MAP_BASE = 40


@lru_cache(maxsize=None)
def nlp_integrator(system: System, grid: TimeGrid, max_step: float = DEFAULT_MAX_STEP, jit: bool = True,
                   derivatives: tuple = NLP_DERIVATIVES) -> ca.Function:
    """models.simulation.fixed_integrator with the compiled block's `derivatives` compiled with it
    (a compiled block has no others) and the measured mapaccum base: the same block, steps and
    signature, so the same numbers."""
    return fixed_integrator(system, grid, max_step, jit, None, tuple(derivatives), NLP_MAP_BASE)


def build_problem(system: System, base: np.ndarray, coeffs: np.ndarray, grid: TimeGrid, scale: np.ndarray,
                  upper: np.ndarray, max_step: float = DEFAULT_MAX_STEP, ipopt: dict | None = None,
                  x0: np.ndarray | None = None, jit: bool = True, solver: bool = True) -> PidProblem:
    """One NLP for one scenario: the input cubics `coeffs` and the initial state `x0` (default 0,
    static equilibrium on flat ground) are numbers, the gains symbolic. `jit`: JIT-compile the RK4
    block (models.simulation); `solver=False` builds the NLP's Functions without IPOPT (whose
    derivative build takes most of the time), to evaluate or check them."""
    scale = np.asarray(scale, dtype=float)
    z = ca.MX.sym("z", len(GAIN_ORDER))
    gains = z * ca.DM(scale)
    parameters = decision_parameters(system, base, gains)
    integrate = nlp_integrator(system, grid, max_step, jit)
    x0 = np.zeros(system.n_states) if x0 is None else np.asarray(x0, dtype=float)
    _, outputs = integrate(ca.DM(x0), ca.DM(coeffs), parameters)
    acceleration = outputs[system.output_names.index("bounce_acc"), :]
    mean_square = ca.sumsqr(acceleration) / acceleration.numel()
    # outputs are at the start of each interval: t_0 … t_{N−1}
    mean_weights, drift_weights = end_window_weights(grid.n_intervals, grid.output_dt)
    end = []
    for g in GEARS:
        strut = outputs[system.output_names.index(f"strut_{g}"), :]
        end += [ca.mtimes(strut, ca.DM(mean_weights)), ca.mtimes(strut, ca.DM(drift_weights))]
    end = ca.vertcat(*end)
    excess = ca.fmax(0, ca.fabs(end) - END_LIMIT)
    penalised = mean_square + END_WEIGHT * ca.sumsqr(excess)
    options = {"ipopt": {**DEFAULT_IPOPT, **(ipopt or {})}, "print_time": False}
    # The iteration callback reports progress (optimize.nlp.iteration_listeners) and never steers.
    callback = IterationCallback("pid_gains_iterations", z.numel(), 0) if solver else None
    nlp = ca.nlpsol("pid_gains", "ipopt", {"x": z, "f": penalised},
                    {**options, "iteration_callback": callback, "iteration_callback_ignore_errors": True}) \
        if solver else None
    objective = ca.Function("pid_objective", [z], [mean_square])
    end_values = ca.Function("pid_end_offsets", [z], [end])
    vector = ca.Function("pid_parameters", [z], [parameters])
    gradient = ca.Function("pid_penalised_gradient", [z], [ca.gradient(penalised, z)])
    return PidProblem(nlp, objective, scale, np.asarray(upper, dtype=float), end_values, vector, gradient,
                      options["ipopt"], callback)


# The units of GAIN_ORDER's gains (models.controllers.pid's tunables).
GAIN_UNITS = {"kp": "", "ki": "1/s", "kd": "s"}


def solve(problem: PidProblem, start: np.ndarray, reasons: dict | None = None) -> dict:
    """One IPOPT run from `start` (unscaled gains). `holding`: the gains at a bound with IPOPT's
    multiplier and the derivative of what IPOPT minimised (the mean square plus the end penalty,
    (m/s²)² per unit of the gain), optimize.holding; `reasons` {gain: {lower, upper}} names the
    bounds that are physical limits."""
    began = time.perf_counter()
    if problem.iterations is not None:
        problem.iterations.count = 0  # IPOPT's iteration numbers for the progress listeners
    result = problem.solver(x0=np.asarray(start) / problem.scale, lbx=np.zeros(len(GAIN_ORDER)),
                            ubx=problem.upper / problem.scale)
    stats = problem.solver.stats()
    gains = np.array(result["x"]).ravel() * problem.scale
    z = np.array(result["x"]).ravel()
    ipopt = problem.ipopt or DEFAULT_IPOPT
    tol = stationarity_tolerance(ipopt, stats["return_status"])
    items = active_set(GAIN_ORDER, [GAIN_UNITS[n.split("_")[0]] for n in GAIN_ORDER], gains, np.zeros(len(GAIN_ORDER)),
                       problem.upper, problem.scale, np.array(problem.penalised_gradient(z)).ravel(),
                       np.array(result["lam_x"]).ravel(), reasons=reasons,
                       flat_z=flat_threshold(tol, ipopt.get("obj_scaling_factor", 1.0)))
    return {"gains": gains, "objective_rms": float(np.sqrt(float(problem.objective(z)))),
            "penalised_objective": float(result["f"]), "status": stats["return_status"],
            "end_offsets_m": [float(v) for v in np.array(problem.end_offsets(z)).ravel()],
            "success": bool(stats["success"]), "iterations": int(stats["iter_count"]),
            "wall_s": time.perf_counter() - began, "holding": items}
