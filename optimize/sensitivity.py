"""Sensitivities of a run's metrics to the named parameters of a System: one CasADi Function from
chosen parameters (every Table 1 symbol, any gain of an active law, tied groups such as ks2 = ks3)
and the runway input to optimize.objectives' metrics, its exact Jacobian by reverse-mode AD, the
normalised elasticities (p/m)·∂m/∂p, and a batched evaluator over many parameter vectors for the
global methods (Sobol, Morris) of the app layer.

    F(q, c, g0) -> m     q: values of the named parameters (units of each), c: the runway input
                         cubics (models.simulation.input_cubics, 4·n_inputs × N), g0: the ground
                         elevation under nose, left, right at t = 0 (m); m: the metrics (SI units,
                         optimize.objectives.METRICS), over the whole record t_0 … t_N.

The record is the fixed path the NLP differentiates (optimize.pid.nlp_integrator: the compiled RK4
map with its compiled adjoint), so what is differentiated is the discrete map's metric exactly; the
initial state is static equilibrium on g0 (models.plant.ground_equilibrium_state), written
symbolically in the parameters, so a parameter that moves the equilibrium (a, b, d, e on a profile
that does not start at zero) is differentiated through it too.

Runway parameters (speed, and the wheelbase a + b of bumps placed in space) are not System
parameters: they change the input c. Their derivative is the chain rule ∂m/∂c · ∂c/∂θ, ∂m/∂c from
the same reverse sweep and ∂c/∂θ exact: the cubics are linear in the input samples, and a runway
given in space is read at distance V·t − x, so ∂u/∂V = (t/V)·u̇ and ∂u_main/∂(a + b) = −u̇/V
(`speed_input`, `wheelbase_input`). No finite difference anywhere.

Built once per (System, grid, metric list, parameter names): nothing here is rebuilt per case. The
batched evaluator is `F.map(chunk, "thread", 2)` with c and g0 shared. No file I/O, no YAML.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from activegear.models.plant import PLANT_PARAMETER_NAMES, matrices_function
from activegear.models.simulation import DEFAULT_MAX_STEP, System, TimeGrid, input_cubics

from .nlp import stability_abscissa
from .objectives import METRICS, metric_expressions
from .pid import nlp_integrator

# Cases per call of the batched evaluator: the map is built for this many and a last, short batch
# is padded with copies of its first case (the map's cost is per case, not per build).
BATCH = 32
THREADS = 2  # the machine's cores (docs: the 2-core target)


def _symbolic_x0(system: System, p: ca.MX, g0: ca.MX) -> ca.MX:
    """models.plant.ground_equilibrium_state in CasADi: [T⁻¹ g0; g0; 0] for the plant, 0 for the rest."""
    plant = ca.vertcat(*(p[i] for i in system.parameter_indices(PLANT_PARAMETER_NAMES)))
    T = matrices_function()(plant)[5]
    head = ca.vertcat(ca.solve(T, g0), g0, ca.MX.zeros(6))
    rest = system.n_states - 12
    return ca.vertcat(head, ca.MX.zeros(rest)) if rest else head


@dataclass
class Sensitivity:
    """The built Functions of one sensitivity problem (module docstring). `groups`: {name: System
    parameters it sets} in the order of q; `metrics`: names of METRICS in the order of m."""

    system: System
    base: np.ndarray
    groups: dict
    metrics: tuple
    grid: TimeGrid
    function: ca.Function
    jacobian: ca.Function
    build_s: float = 0.0
    _maps: dict = field(default_factory=dict)

    @property
    def names(self) -> tuple:
        return tuple(self.groups)

    def nominal(self) -> np.ndarray:
        """q at the base vector: each group's value (the mean of its members, equal when tied)."""
        return np.array([np.mean([self.system.parameter_value(self.base, n) for n in members])
                         for members in self.groups.values()])

    def vector(self, q) -> np.ndarray:
        """The System's parameter vector of q (numeric twin of the Function's own)."""
        return self.system.parameter_vector(self.base, {n: float(v) for members, v in zip(self.groups.values(), q)
                                                        for n in members})

    def values(self, q, coeffs, g0) -> np.ndarray:
        """m at q (one case)."""
        return np.array(self.function(np.asarray(q, float), coeffs, np.asarray(g0, float))).ravel()

    def gradient(self, q, coeffs, g0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(m, ∂m/∂q [n_m × n_q], ∂m/∂c [n_m × c.size, column-major as CasADi], ∂m/∂g0 [n_m × 3]) by
        reverse-mode AD: one adjoint sweep per metric."""
        q, g0 = np.asarray(q, float), np.asarray(g0, float)
        m = self.values(q, coeffs, g0)
        dq, dc, dg = self.jacobian(q, coeffs, g0, 0)
        return m, np.array(dq), np.array(dc), np.array(dg)

    def batch(self, Q, coeffs, g0) -> np.ndarray:
        """m for every column of Q (n_q × n cases) -> (n_m × n), BATCH cases a call on THREADS threads."""
        Q = np.atleast_2d(np.asarray(Q, float))
        n = Q.shape[1]
        size = min(BATCH, n)
        if size not in self._maps:
            self._maps[size] = self.function.map(f"{self.function.name()}_map{size}", "thread", size, [1, 2], [],
                                                 {"max_num_threads": THREADS})
        mapped = self._maps[size]
        out = np.empty((len(self.metrics), n))
        for start in range(0, n, size):
            block = Q[:, start:start + size]
            k = block.shape[1]
            if k < size:
                block = np.hstack([block, np.repeat(block[:, :1], size - k, axis=1)])
            out[:, start:start + k] = np.array(mapped(block, coeffs, np.asarray(g0, float)))[:, :k]
        return out

    def abscissae(self, Q) -> np.ndarray:
        """The worst spectral abscissa (1/s) of the loop linearised at equilibrium for every column
        of Q (optimize.nlp.stability_abscissa: with the describing-function twin at full valve for a
        quadratic servo): > 0 is an unstable loop."""
        Q = np.atleast_2d(np.asarray(Q, float))
        return np.array([stability_abscissa(self.system, self.vector(Q[:, j])) for j in range(Q.shape[1])])


def build(system: System, base, groups: dict, grid: TimeGrid, metrics, max_step: float = DEFAULT_MAX_STEP,
          jit: bool = True) -> Sensitivity:
    """The Function F(q, c, g0) -> m and its reverse-mode Jacobian, built once. `groups`: {name:
    tuple of System parameter names it sets} (a Table 1 symbol, a gain, or a tied group)."""
    began = time.perf_counter()
    metrics = tuple(metrics)
    for name in metrics:
        if name not in METRICS:
            raise KeyError(f"unknown metric {name!r} (allowed: {', '.join(METRICS)})")
    groups = {name: tuple(members) for name, members in groups.items()}
    for members in groups.values():
        system.parameter_indices(members)  # raises ParameterNameError naming the close names
    base = system.parameter_vector(base)
    q = ca.MX.sym("q", len(groups))
    entries = [ca.MX(float(v)) for v in base]
    for i, members in enumerate(groups.values()):
        for name in members:
            entries[system.parameter_index(name)] = q[i]
    p = ca.vertcat(*entries)
    n = grid.n_intervals
    c = ca.MX.sym("c", 4 * system.n_inputs, n)
    g0 = ca.MX.sym("g0", 3)
    integrate = nlp_integrator(system, grid, max_step, jit)
    ends, y = integrate(_symbolic_x0(system, p, g0), c, p)
    # The last sample (t_N) from the last state and the last cubic at s = 1, as simulate adds it.
    k = system.n_inputs
    last = c[:, n - 1]
    w_end = last[0:k] + last[k:2 * k] + last[2 * k:3 * k] + last[3 * k:4 * k]
    w_rate_end = (last[k:2 * k] + 2 * last[2 * k:3 * k] + 3 * last[3 * k:4 * k]) / grid.output_dt
    y = ca.horzcat(y, system.outputs(ends[:, -1], w_end, w_rate_end, p))
    values = metric_expressions(system, y, grid.output_dt, metrics)
    m = ca.vertcat(*(values[name] for name in metrics))
    # Reverse mode (ad_weight 1): a few metrics against many parameters and the whole input, and
    # the compiled block carries only its adjoint (optimize.pid, NLP_DERIVATIVES).
    function = ca.Function(f"sensitivity_{system.name}", [q, c, g0], [m], ["q", "c", "g0"], ["m"],
                           {"ad_weight": 1.0, "ad_weight_sp": 1.0})
    jacobian = function.jacobian()
    return Sensitivity(system, base, groups, metrics, grid, function, jacobian, time.perf_counter() - began)


def elasticities(values, metrics, gradient) -> np.ndarray:
    """(p/m)·∂m/∂p: `values` the parameters (n_q), `metrics` m (n_m), `gradient` ∂m/∂p (n_m × n_q).
    A metric that is exactly zero has no elasticity (NaN)."""
    m = np.asarray(metrics, float)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(m != 0, np.asarray(gradient, float) * np.asarray(values, float)[None, :] / m, np.nan)


def speed_input(grid: TimeGrid, rate, speed: float) -> np.ndarray:
    """∂c/∂V (cubics of input_cubics' shape) of a runway given in space, where every gear reads the
    profile at a distance V·t + constant: u_g(t; V) = z_g(V t − x_g), so ∂u_g/∂V = (t/V)·u̇_g(t),
    exact; the cubics are linear in the samples. `rate(t) -> (len(t), n_inputs)`: u̇ (m/s)."""
    return input_cubics(grid, lambda t: (np.asarray(t, float) / speed)[:, None] * np.asarray(rate(t), float))


def wheelbase_input(grid: TimeGrid, rate, speed: float) -> np.ndarray:
    """∂c/∂(a + b) of runway bumps placed in space: the mains read z(V t − (a + b) − x), so their
    ∂u/∂(a + b) = −u̇/V; the nose's is 0 (columns nose, left, right, then any zero input)."""
    def signal(t):
        out = -np.asarray(rate(t), float) / speed
        out[:, 0] = 0.0
        out[:, 3:] = 0.0
        return out
    return input_cubics(grid, signal)


def chain(dc: np.ndarray, d_input: np.ndarray) -> np.ndarray:
    """∂m/∂θ of a runway parameter θ: ∂m/∂c · ∂c/∂θ (dc: n_m × c.size, column-major as CasADi's
    Jacobian; d_input: ∂c/∂θ in c's shape). The ground at t = 0 is at distance 0 whatever V."""
    return dc @ np.asarray(d_input, float).ravel(order="F")


def local(problem: Sensitivity, coeffs, g0, input_terms: dict | None = None) -> dict:
    """Local sensitivities at the base point: {"names", "values", "metrics", "gradient" (∂m/∂p,
    n_m × n_p), "elasticities", "how"}. `input_terms`: {name: (value θ, ∂c/∂θ, index)} of parameters
    that act through the runway input: `index` None for one that is no System parameter (speed:
    a column of its own), else the position in q of the parameter whose plant term it adds to (a, b
    move the mains' bumps too)."""
    q = problem.nominal()
    m, dq, dc, _ = problem.gradient(q, coeffs, g0)
    names, values = list(problem.names), list(q)
    columns, how = [dq[:, j] for j in range(len(q))], ["AD"] * len(q)
    for name, (theta, d_input, index) in (input_terms or {}).items():
        column = chain(dc, d_input)
        if index is None:
            names.append(name)
            values.append(theta)
            columns.append(column)
            how.append("AD through the input")
        else:
            columns[index] = columns[index] + column
            how[index] = "AD (plant and input)"
    gradient = np.column_stack(columns)
    return {"names": names, "values": np.array(values, float), "metrics": m, "gradient": gradient,
            "elasticities": elasticities(values, m, gradient), "how": how}


# Global methods: SALib's samplers and estimators (never hand-written ones), imported when used
# (SALib is the optional `sensitivity` extra). `problem`: SALib's {num_vars, names, bounds}.
GLOBAL_METHODS = ("sobol", "morris")


def salib_problem(names, bounds) -> dict:
    return {"num_vars": len(names), "names": list(names), "bounds": [list(map(float, b)) for b in bounds]}


def global_sample(method: str, problem: dict, samples: int, seed: int, levels: int = 4) -> np.ndarray:
    """The design (cases × parameters): Saltelli's (SALib.sample.sobol, N·(D + 2) cases, no second
    order), Morris trajectories (SALib.sample.morris, N·(D + 1) cases on `levels` levels) or a Latin
    hypercube (SALib.sample.latin, N cases: a sweep's design)."""
    if method == "latin":
        from SALib.sample import latin
        return latin.sample(problem, samples, seed=seed)
    if method == "sobol":
        from SALib.sample import sobol
        return sobol.sample(problem, samples, calc_second_order=False, seed=seed)
    if method == "morris":
        from SALib.sample import morris
        return morris.sample(problem, samples, num_levels=levels, seed=seed)
    raise KeyError(method)


def global_indices(method: str, problem: dict, X: np.ndarray, y: np.ndarray, confidence: float, seed: int,
                   levels: int = 4) -> dict:
    """{parameter: indices} of one output y over the design X: Sobol S1, S1_conf, ST, ST_conf
    (SALib.analyze.sobol, bootstrap intervals at `confidence`), or Morris mu, mu_star, mu_star_conf,
    sigma (SALib.analyze.morris)."""
    y = np.asarray(y, float)
    if method == "sobol":
        from SALib.analyze import sobol
        si = sobol.analyze(problem, y, calc_second_order=False, conf_level=confidence, seed=seed)
        keys = ("S1", "S1_conf", "ST", "ST_conf")
    elif method == "morris":
        from SALib.analyze import morris
        si = morris.analyze(problem, X, y, conf_level=confidence, num_levels=levels, seed=seed)
        keys = ("mu", "mu_star", "mu_star_conf", "sigma")
    else:
        raise KeyError(method)
    return {n: {k: float(si[k][j]) for k in keys} for j, n in enumerate(problem["names"])}
