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
solver; a constraint far from its limit is left out until a solve violates it (constraint
generation, NEAR); a failed start is recorded, not raised. Every solve records what holds its point
(`holding`: optimize.holding.Holding, the active bounds and constraints with IPOPT's multipliers and
∂J/∂value in physical units). No file I/O.

Progress (to report only, never to steer): `iteration_listeners` is a list of callables
`listener(info)` the app layer registers (activegear.progress); every IPOPT iteration of `solve`
calls them with {"iteration": IPOPT's iteration number (0 the start point), "objective": the
unscaled objective at the iterate}, through nlpsol's `iteration_callback`, which reads the iterate
and returns "go on" (a listener's error is ignored), so the iterates are the same with or without it.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .iterations import IterationCallback as _IterationCallback, iteration_listeners  # noqa: F401 (re-exported)

from activegear.models.controllers import describing_function_twin, integral_mode_count, valve_stroke_limit
from activegear.models.simulation import DEFAULT_MAX_STEP, System, TimeGrid
from activegear.models.stability import linearised_eigenvalues, spectral_abscissa

# The integrator with the block's compiled adjoint and the measured mapaccum base (optimize.pid).
from .pid import nlp_integrator
from .holding import active_set, flat_threshold, stationarity_tolerance
from .objectives import AGGREGATE_TOLERANCE, CONSTRAINTS, aggregate, constraint_samples, metric_expressions

# L-BFGS on these problems reaches its objective in a few tens of iterations and then creeps
# (the 10-s bump PID case: 0.294898 at iteration 18, 0.294876 at 60, never meeting tol): 'acceptable'
# stops once the objective has changed by less than 1e-6 relatively for 5 iterations in a row.
# The L-BFGS start matrix: IPOPT's default (scalar1, s'y/s's) left the 10-s bump PID case creeping
# along nearly flat directions with steps equal to the gradient (60 iterations, 0.30619, not
# converged); a constant B0 = 1e-3·I on the scaled problem (objective ≈ 1 at the study's point,
# decisions of order one) takes long first steps: Solve_Succeeded in 21 iterations at 0.28724.
DEFAULT_IPOPT = {"max_iter": 100, "tol": 1e-6, "acceptable_tol": 1e-3, "acceptable_iter": 5,
                 "acceptable_obj_change_tol": 1e-6,
                 "hessian_approximation": "limited-memory", "limited_memory_initialization": "constant",
                 "limited_memory_init_val": 1e-3, "print_level": 0, "sb": "yes"}


@dataclass(frozen=True)
class Decision:
    """One NLP variable: `name` (as the study and report call it), the System `parameters` it sets
    (all to its value), its bounds and its scale (the NLP's variable is value/scale), its `unit`,
    and per bound the study's reason when that bound is a physical limit (`lower_reason`,
    `upper_reason`; None: the bound is a choice, and if the optimum sits on it, it is limiting)."""

    name: str
    parameters: tuple
    lower: float
    upper: float
    scale: float = 1.0
    unit: str = ""
    lower_reason: str | None = None
    upper_reason: str | None = None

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
    """z -> stability_abscissa(system, p(z)), derivatives by central finite differences in the
    decisions (2 eigenproblems per decision; through p's length it would be 2 per parameter)."""

    def __init__(self, system: System, parameters: ca.Function):
        ca.Callback.__init__(self)
        self.system, self.parameters = system, parameters
        self.construct(f"stability_{system.name}", {"enable_fd": True, "fd_method": "central"})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.parameters.size1_in(0), 1)

    def eval(self, arg):
        return [stability_abscissa(self.system, np.array(self.parameters(arg[0])).ravel())]


# Constraint generation: a constraint whose value at the start is further than NEAR below its limit
# is left out of the NLP (each aggregate row costs a reverse sweep through the record per IPOPT
# iteration: measured 0.55 s a row against 0.7 s for the objective's gradient on the 10-s bump
# case); after the solve every constraint is evaluated, any violated one is added and the NLP
# re-solved from there. A point that satisfies every constraint and is optimal with the rest is
# optimal for the whole problem (the left-out constraints are inactive there).
NEAR = {"stroke": 0.1, "tyre_contact": 0.1, "valve": 0.1, "end_offset": 5e-4, "stability": 0.1}
MAX_ROUNDS = 4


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
    parts: tuple | None = None  # (z, objective, constraint rows, IPOPT options, name): subset NLPs
    solvers: dict = field(default_factory=dict)  # active constraints (tuple of indices) -> nlpsol
    ipopt: dict = field(default_factory=dict)  # the IPOPT options used (tol, obj_scaling_factor, …)
    derivatives: dict = field(default_factory=dict)  # lazily built ∂J/∂z, ∂g/∂z Functions
    callbacks: dict = field(default_factory=dict)  # active constraints -> its solver's _IterationCallback

    def objective_gradient(self, z) -> np.ndarray:
        """∂J/∂z at z by reverse AD of the same `objective` Function IPOPT minimises (J's unit per z)."""
        if "objective" not in self.derivatives:
            x = ca.MX.sym("z", len(self.spec.decisions))
            self.derivatives["objective"] = ca.Function("objective_gradient", [x], [ca.gradient(self.objective(x), x)])
        return np.array(self.derivatives["objective"](z)).ravel()

    def constraint_gradient(self, z, index: int) -> np.ndarray:
        """∂g_index/∂z at z (the constraint's unit per z)."""
        if index not in self.derivatives:
            x = ca.MX.sym("z", len(self.spec.decisions))
            self.derivatives[index] = ca.Function(f"constraint_gradient_{index}", [x],
                                                  [ca.gradient(self.constraints(x)[index], x)])
        return np.array(self.derivatives[index](z)).ravel()

    def solver_for(self, active: tuple) -> ca.Function:
        """IPOPT over the constraints `active` (indices into constraint_names), built once."""
        active = tuple(sorted(active))
        if active not in self.solvers:
            z, objective, rows, options, name = self.parts
            g = ca.vertcat(*(rows[i] for i in active)) if active else ca.MX(0, 1)
            # Reverse mode for the constraint Jacobian too (ad_weight 1): a few aggregate rows
            # against the decisions, and the compiled block carries only its adjoint (forward mode
            # through it measured 8.5 s a Jacobian against 0.6 s reverse on a 3-s record).
            oracle = ca.Function(f"nlp_{name}", [z, ca.MX.sym("p", 0)], [objective, g], ["x", "p"], ["f", "g"],
                                 {"ad_weight": 1.0, "ad_weight_sp": 1.0})
            callback = _IterationCallback(f"nlp_{name}_iterations_{len(self.solvers)}", z.numel(), g.numel())
            self.callbacks[active] = callback  # outlives its solver (Problem.keep's reason)
            self.solvers[active] = ca.nlpsol(f"nlp_{name}", "ipopt", oracle,
                                             {**options, "iteration_callback": callback,
                                              "iteration_callback_ignore_errors": True})
        return self.solvers[active]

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
            integrators[key] = nlp_integrator(system, scenario.grid, spec.max_step, spec.jit)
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
    rows, limits, keep = [], [], []
    for name, samples_of in samples.items():
        rows.append(aggregate(samples_of, AGGREGATE_TOLERANCE[name]))
        limits.append(float(spec.constraints[name]))
    constraint_names = tuple(samples)
    parameters = ca.Function("parameters", [z], [p])
    if spec.stability_margin is not None:
        callback = _StabilityCallback(system, parameters)
        keep.append(callback)
        rows.append(callback(z))
        limits.append(-float(spec.stability_margin))
        constraint_names += ("stability",)
    g = ca.vertcat(*rows) if rows else ca.MX(0, 1)
    lower = np.array([d.lower for d in decisions]) / scale
    upper = np.array([d.upper for d in decisions]) / scale
    parts = None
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
        parts = (z, objective, rows, {"ipopt": ipopt, "print_time": False}, system.name)
    problem = Problem(spec, None, ca.Function("objective", [z], [objective]),
                      ca.Function("terms", [z], [ca.horzcat(*terms)]), ca.Function("constraints", [z], [g]),
                      parameters, constraint_names, np.array(limits), lower, upper, scale, 0.0, keep, parts,
                      ipopt=dict(ipopt) if solver else {})
    if solver:
        problem.solver = problem.solver_for(tuple(range(len(rows))))  # the whole problem, for callers that want it
    problem.build_s = time.perf_counter() - began
    return problem


def solve(problem: Problem, start: dict | np.ndarray, label: str = "", generation: bool = True) -> dict:
    """IPOPT from `start` ({decision: value} or values in decision order), clipped into the bounds,
    with constraint generation (NEAR; `generation=False`: every constraint from the start). Never
    raises for a failed solve: the record says what happened, round by round."""
    names = [d.name for d in problem.spec.decisions]
    values = np.array([start[n] for n in names], float) if isinstance(start, dict) else np.asarray(start, float)
    z = np.clip(problem.to_z(values), problem.lower, problem.upper)
    began = time.perf_counter()
    record = {"start": label, "start_values": dict(zip(names, map(float, z * problem.scale)))}
    limits, n_g = problem.limits, len(problem.constraint_names)
    if generation:
        g0 = np.array(problem.constraints(z)).ravel()
        active = [i for i, n in enumerate(problem.constraint_names) if g0[i] > limits[i] - NEAR[n]]
    else:
        active = list(range(n_g))
    rounds, history = [], {"objective": [], "infeasibility": []}
    iterations, stats, g = 0, {}, np.zeros(n_g)
    for _ in range(MAX_ROUNDS):
        solver = problem.solver_for(tuple(active))
        chosen = sorted(active)
        problem.callbacks[tuple(chosen)].count = 0  # IPOPT's iteration numbers for the listeners
        try:
            result = solver(x0=z, lbx=problem.lower, ubx=problem.upper, ubg=limits[chosen],
                            lbg=-np.inf * np.ones(len(chosen)))
        except RuntimeError as exc:
            return {**record, "status": f"failed: {str(exc).splitlines()[-1]}", "success": False,
                    "iterations": iterations, "wall_s": time.perf_counter() - began, "rounds": rounds}
        stats = solver.stats()
        iterations += int(stats["iter_count"])
        for key, source in (("objective", "obj"), ("infeasibility", "inf_pr")):
            history[key] += [float(v) for v in stats.get("iterations", {}).get(source, [])]
        # IPOPT may end a hair outside a bound (bound_relax_factor): the optimum is its point in the box.
        z = np.clip(np.array(result["x"]).ravel(), problem.lower, problem.upper)
        g = np.array(problem.constraints(z)).ravel()
        added = [i for i in range(n_g) if i not in active and g[i] > limits[i]]
        rounds.append({"constraints": [problem.constraint_names[i] for i in chosen], "status": stats["return_status"],
                       "iterations": int(stats["iter_count"]),
                       "violated_after": [problem.constraint_names[i] for i in added]})
        if not added or not stats["success"]:
            break
        active += added
    problem.solver = solver
    success = bool(stats["success"]) and not any(g[i] > limits[i] for i in range(n_g) if i not in active)
    lam_g = np.zeros(n_g)
    lam_g[chosen] = np.array(result["lam_g"]).ravel()
    items = holding_of(problem, z, np.array(result["lam_x"]).ravel(), g, lam_g, stats["return_status"])
    return {**record, "values": problem.values(z), "z": z.tolist(), "objective": float(problem.objective(z)),
            "holding": items,
            "constraints": {n: {"value": float(v), "limit": float(l)}
                            for n, v, l in zip(problem.constraint_names, g, limits)},
            "status": stats["return_status"], "success": success, "iterations": iterations,
            "wall_s": time.perf_counter() - began, "rounds": rounds, "history": history}


def holding_of(problem: Problem, z, lam_x, g, lam_g, status: str) -> tuple:
    """optimize.holding.active_set of the solution z with nlpsol's lam_x (per decision) and lam_g (per
    constraint of constraint_names; 0 for one left out): what holds it, in physical units. The flat
    threshold is IPOPT's stationarity tolerance on its scaled objective, tol / obj_scaling_factor."""
    decisions = problem.spec.decisions
    flat = flat_threshold(stationarity_tolerance(problem.ipopt, status), problem.ipopt.get("obj_scaling_factor", 1.0))
    reasons = {d.name: {"lower": d.lower_reason, "upper": d.upper_reason} for d in decisions}
    args = ([d.name for d in decisions], [d.unit for d in decisions], np.asarray(z, float) * problem.scale,
            [d.lower for d in decisions], [d.upper for d in decisions], problem.scale, problem.objective_gradient(z),
            lam_x, problem.constraint_names, g, problem.limits, lam_g, reasons, flat)
    first = active_set(*args)
    # ∂g/∂z only for the constraints at their limit (a reverse sweep through the record each).
    at_limit = [i for i, n in enumerate(problem.constraint_names)
                if any(h.kind == "constraint" and h.name == n for h in first)]
    if not at_limit:
        return first
    return active_set(*args, {problem.constraint_names[i]: problem.constraint_gradient(z, i) for i in at_limit})
