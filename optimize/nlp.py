"""One NLP over named parameters of any System: the controller gains of a registered law
(`optimize_gains`) or the aircraft's strut design (`optimize_design`) are the same problem with
different names. Single shooting through the fixed path (models.simulation.fixed_integrator), exact
gradients by reverse-mode AD, IPOPT with a limited-memory Hessian; objective and constraints from
optimize.objectives, so what the NLP minimises is what the re-simulation reports.

    decisions   Decision(name, parameters, lower, upper, scale): one NLP variable that sets every
                System parameter in `parameters` (tied: `kp_main` sets kp_left and kp_right);
                the NLP works on z = value / scale in [lower/scale, upper/scale].
    scenarios   Scenario(label, coeffs, x0, grid, weight): the runway input cubics, initial state
                and grid of each record; the objective is their weighted mean.
    objective   Σ_m w_m · metric_m (optimize.objectives.METRICS), per scenario.
    constraints {name: limit} of optimize.objectives.CONSTRAINTS, each one log-sum-exp aggregate over
                every sample, gear and scenario (its error bound in objectives.AGGREGATE_TOLERANCE),
                plus `stability`: the spectral abscissa of the loop linearised at equilibrium and,
                for a law with a nonlinear servo, of its describing-function twin at full valve
                (models.stability), ≤ −margin. Eigenvalues are no CasADi expression: it is a
                Callback with finite-difference derivatives (an 18×18 eigenproblem per direction).

The exact Hessian would differentiate tens of thousands of RK4 steps twice; L-BFGS is the choice
(measured in docs/model.md §14). Built once per problem; every start of a multi-start reuses the
solver; a failed start is recorded, not raised. No file I/O.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from activegear.models.controllers import describing_function_twin, integral_mode_count, valve_stroke_limit
from activegear.models.simulation import DEFAULT_MAX_STEP, System, TimeGrid, fixed_integrator
from activegear.models.stability import linearised_eigenvalues, spectral_abscissa

from .objectives import AGGREGATE_TOLERANCE, CONSTRAINTS, aggregate, constraint_samples, metric_expressions

# The gradient's cost (issue 10, item 5): reverse mode, the block's adjoint compiled into its
# library in the persistent cache, mapaccum base 40 (optimize.pid documents the measurements).
NLP_DERIVATIVES = ("reverse",)
NLP_MAP_BASE = 40
DEFAULT_IPOPT = {"max_iter": 100, "tol": 1e-6, "acceptable_tol": 1e-4, "acceptable_iter": 5,
                 "hessian_approximation": "limited-memory", "print_level": 0, "sb": "yes"}


@dataclass(frozen=True)
class Decision:
    """One NLP variable: `name` (as the study and report call it), the System `parameters` it sets
    (all to its value), its bounds and its scale (the NLP's variable is value/scale)."""

    name: str
    parameters: tuple
    lower: float
    upper: float
    scale: float = 1.0

    def __post_init__(self):
        if not self.lower <= self.upper:
            raise ValueError(f"{self.name}: lower bound {self.lower} above upper bound {self.upper}")
        if not self.scale > 0:
            raise ValueError(f"{self.name}: scale must be positive, got {self.scale}")


@dataclass
class Scenario:
    """One record of the objective: input cubics `coeffs` (models.simulation.input_cubics), initial
    state `x0`, `grid`, and its weight in the mean."""

    label: str
    coeffs: np.ndarray
    x0: np.ndarray
    grid: TimeGrid
    weight: float = 1.0


@dataclass
class ProblemSpec:
    """Everything the NLP is built from (module docstring). `system`: the System integrated (a smooth
    twin, where the study chose it); `base`: its parameter vector, the decisions written in by name;
    `stroke`: strut strokes (m, nose, left, right)."""

    system: System
    base: np.ndarray
    decisions: tuple
    scenarios: tuple
    weights: dict
    constraints: dict = field(default_factory=dict)
    stroke: np.ndarray | None = None
    stability_margin: float | None = None
    max_step: float = DEFAULT_MAX_STEP
    ipopt: dict = field(default_factory=dict)
    jit: bool = True


def stability_abscissa(system: System, vector) -> float:
    """The loop's worst spectral abscissa (1/s): linearised at equilibrium and, for a loop with a
    nonlinear servo, its describing-function twin at full valve (integral modes set aside)."""
    vector = np.asarray(vector, float).ravel()
    worst = spectral_abscissa(linearised_eigenvalues(system, vector), integral_mode_count(system))[0]
    limit = valve_stroke_limit(system, vector)
    if limit is not None and np.all(np.isfinite(limit)) and np.any(limit > 0):
        twin = describing_function_twin(system, vector, limit)
        if twin is not None:
            worst = max(worst, spectral_abscissa(linearised_eigenvalues(*twin), integral_mode_count(twin[0]))[0])
    return float(worst)


class _StabilityCallback(ca.Callback):
    """p -> stability_abscissa(system, p), derivatives by finite differences."""

    def __init__(self, system: System):
        ca.Callback.__init__(self)
        self.system = system
        self.construct(f"stability_{system.name}", {"enable_fd": True, "fd_method": "central"})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.system.n_parameters, 1)

    def eval(self, arg):
        return [stability_abscissa(self.system, np.array(arg[0]).ravel())]


@dataclass
class Problem:
    """The built NLP: `solver` (IPOPT over z), `objective(z)`, `terms(z)` (metric × scenario),
    `constraints(z)` (the aggregates, in `constraint_names` order), `parameters(z)` (the System's
    parameter vector), `lower`/`upper` (bounds on z), and the spec."""

    spec: ProblemSpec
    solver: ca.Function | None
    objective: ca.Function
    terms: ca.Function
    constraints: ca.Function
    parameters: ca.Function
    constraint_names: tuple
    limits: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    scale: np.ndarray
    build_s: float = 0.0
    keep: list = field(default_factory=list)  # Callbacks must outlive the Functions that call them

    def to_z(self, values) -> np.ndarray:
        return np.asarray(values, float) / self.scale

    def values(self, z) -> dict:
        """{decision name: value} of NLP point z."""
        return {d.name: float(v) for d, v in zip(self.spec.decisions, np.asarray(z, float).ravel() * self.scale)}


def parameter_expression(system: System, base, decisions, values) -> ca.MX:
    """`base` with each decision's value (entries of `values`, symbolic) in every parameter it sets."""
    entries = [ca.MX(float(v)) for v in system.parameter_vector(base)]
    for d, v in zip(decisions, [values[i] for i in range(len(decisions))]):
        for name in d.parameters:
            entries[system.parameter_index(name)] = v
    return ca.vertcat(*entries)


def parameter_vector(system: System, base, decisions, values) -> np.ndarray:
    """The numeric twin of parameter_expression."""
    return system.parameter_vector(base, {name: float(v) for d, v in zip(decisions, values) for name in d.parameters})


def build(spec: ProblemSpec, solver: bool = True) -> Problem:
    """The NLP of `spec`, built once. `solver=False`: its Functions without IPOPT (to evaluate or check)."""
    began = time.perf_counter()
    system, decisions = spec.system, tuple(spec.decisions)
    scale = np.array([d.scale for d in decisions], float)
    z = ca.MX.sym("z", len(decisions))
    p = parameter_expression(system, spec.base, decisions, z * ca.DM(scale))
    names = [m for m, w in spec.weights.items() if w != 0]
    total_weight = sum(s.weight for s in spec.scenarios)
    integrators = {}
    objective, terms, samples = 0, [], {name: [] for name in spec.constraints if name in CONSTRAINTS}
    valve_limit = valve_stroke_limit(system, spec.base)
    for scenario in spec.scenarios:
        key = (scenario.grid.duration, scenario.grid.output_dt)
        if key not in integrators:
            integrators[key] = fixed_integrator(system, scenario.grid, spec.max_step, spec.jit, None,
                                                NLP_DERIVATIVES, NLP_MAP_BASE)
        ends, y = integrators[key](ca.DM(scenario.x0), ca.DM(scenario.coeffs), p)
        # The last sample (t_N) from the last state, as models.simulation.simulate adds it.
        c = scenario.coeffs.reshape(4, system.n_inputs, -1)[:, :, -1]
        w_end, w_rate_end = c.sum(axis=0), (c[1] + 2 * c[2] + 3 * c[3]) / scenario.grid.output_dt
        y = ca.horzcat(y, system.outputs(ends[:, -1], ca.DM(w_end), ca.DM(w_rate_end), p))
        values = metric_expressions(system, y, scenario.grid.output_dt, names)
        terms.append(ca.vertcat(*(values[m] for m in names)))
        objective += scenario.weight / total_weight * sum(spec.weights[m] * values[m] for m in names)
        for name in samples:
            limit = None if name != "valve" else valve_limit
            samples[name] += constraint_samples(system, y, scenario.grid.output_dt, p, spec.stroke, name, limit)
    g, limits, keep = [], [], []
    for name, rows in samples.items():
        g.append(aggregate(rows, AGGREGATE_TOLERANCE[name]))
        limits.append(float(spec.constraints[name]))
    constraint_names = tuple(samples)
    if spec.stability_margin is not None:
        callback = _StabilityCallback(system)
        keep.append(callback)
        g.append(callback(p))
        limits.append(-float(spec.stability_margin))
        constraint_names += ("stability",)
    g = ca.vertcat(*g) if g else ca.MX(0, 1)
    lower = np.array([d.lower for d in decisions]) / scale
    upper = np.array([d.upper for d in decisions]) / scale
    nlp = None
    if solver:
        ipopt = {**DEFAULT_IPOPT, **spec.ipopt}
        # IPOPT's tol is absolute: scaled by the objective at the base point it is relative to the
        # objective's size (on a quarter car with f ≈ 5e-3 the unscaled default stopped 1.8e-4 off
        # the closed-form optimum, 5e-8 scaled). IPOPT reports the unscaled objective.
        if "obj_scaling_factor" not in ipopt:
            z_base = np.clip(np.array([spec.system.parameter_value(spec.base, d.parameters[0]) for d in decisions])
                             / scale, lower, upper)
            f_base = abs(float(ca.Function("f_base", [z], [objective])(z_base)))
            if np.isfinite(f_base) and f_base > 0:
                ipopt["obj_scaling_factor"] = 1.0 / f_base
        options = {"ipopt": ipopt, "print_time": False}
        # Reverse mode for the constraint Jacobian too (ad_weight 1): a few aggregate rows against
        # the decisions, and the compiled block carries only its adjoint (forward mode through it
        # measured 8.5 s a Jacobian against 0.6 s reverse on a 3-s record).
        oracle = ca.Function(f"nlp_{system.name}", [z, ca.MX.sym("p", 0)], [objective, g], ["x", "p"], ["f", "g"],
                             {"ad_weight": 1.0, "ad_weight_sp": 1.0})
        nlp = ca.nlpsol(f"nlp_{system.name}", "ipopt", oracle, options)
    return Problem(spec, nlp, ca.Function("objective", [z], [objective]),
                   ca.Function("terms", [z], [ca.horzcat(*terms)]), ca.Function("constraints", [z], [g]),
                   ca.Function("parameters", [z], [p]), constraint_names, np.array(limits), lower, upper, scale,
                   time.perf_counter() - began, keep)


def solve(problem: Problem, start: dict | np.ndarray, label: str = "") -> dict:
    """One IPOPT run from `start` ({decision: value} or values in decision order), clipped into the
    bounds. Never raises for a failed solve: the record says what happened."""
    names = [d.name for d in problem.spec.decisions]
    values = np.array([start[n] for n in names], float) if isinstance(start, dict) else np.asarray(start, float)
    z0 = np.clip(problem.to_z(values), problem.lower, problem.upper)
    began = time.perf_counter()
    record = {"start": label, "start_values": dict(zip(names, map(float, z0 * problem.scale)))}
    try:
        result = problem.solver(x0=z0, lbx=problem.lower, ubx=problem.upper, ubg=problem.limits,
                                lbg=-np.inf * np.ones(problem.limits.size))
    except RuntimeError as exc:
        return {**record, "status": f"failed: {str(exc).splitlines()[-1]}", "success": False, "iterations": 0,
                "wall_s": time.perf_counter() - began}
    stats = problem.solver.stats()
    # IPOPT may end a hair outside a bound (bound_relax_factor): the optimum is its point in the box.
    z = np.clip(np.array(result["x"]).ravel(), problem.lower, problem.upper)
    g = np.array(problem.constraints(z)).ravel()
    history = stats.get("iterations", {})
    return {**record, "values": problem.values(z), "z": z.tolist(), "objective": float(problem.objective(z)),
            "constraints": {n: {"value": float(v), "limit": float(l)}
                            for n, v, l in zip(problem.constraint_names, g, problem.limits)},
            "status": stats["return_status"], "success": bool(stats["success"]),
            "iterations": int(stats["iter_count"]), "wall_s": time.perf_counter() - began,
            "history": {"objective": [float(v) for v in history.get("obj", [])],
                        "infeasibility": [float(v) for v in history.get("inf_pr", [])]}}
