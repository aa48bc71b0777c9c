"""Model-predictive control of the active force (issue 12, item 1; issue 20 item 3): one constrained
QP per control interval over a receding horizon, for the three gears at once, as a sampled law
(models.controllers.sampled.SampledLaw) the sampled simulator calls.

Prediction model (`model`, default "exact"): the exact LQR's (optimize.lqr.exact_step_model, the
model of optimize.lqr.exact_lqr) — per control interval Δt_c the exact map of the deviation state
δ = [x − X r (the plant about its runway-following equilibrium); the analogue ISO 2631 filter
states of the true accelerations] with the force held and the runway's ramp ṙ_k over the interval
as input, the stage cost the continuous cost's Van Loan integral over the interval (the exact LQR's
Q, N, R, with its cross terms in a previewed ṙ), the terminal cost the exact LQR's Riccati P (with
no active constraint the MPC is then the exact LQR, at any horizon), the free response's tail
(`terminal="tail"`: optimize.exact_cost.tail_matrix, the exact bound's) or none. The runway per
stage is ρ_k = [r_k; ṙ_k] from the preview at the control instants. "lifted": the former model,
optimize.lqr.lifted_step (absolute state, digital filters, the force held over m samples of
Δt_s, the cost summed over the samples, terminal cost the lifted LQR's P about the equilibrium
(`terminal_offset`), or the final sample (`terminal="sample"`: the sampled bound's), optionally a
valve lag (`valve_lag` τ s > 0). Both extend the state by the previous force; decision
v_k = F_k/F_max per gear over the horizon k = 0 … N−1, and one slack per soft constraint and stage.

Cost: the stage cost, the terminal cost, and the exact L1 penalty ρ·Σσ (+ a tiny quadratic
SLACK_QUADRATIC·σ², for strict convexity) on the slacks. On the exact model the stage cost may carry
the law's own output terms (`terms`: w·(y − y_eq)² on any plant output or ISO-weighted acceleration,
optimize.mpc_terms), integrated exactly with the built-in ones; the anchor LQR and the tail include them.

Constraints: |F_g| ≤ F_max,g (box on v, hard); |F_k − F_{k−1}| ≤ Ḟ_max·Δt_c (hard; optional);
soft at every `constraint_stride`-th sample (step Δt_s = `sample_dt`) of the horizon after the
current one (default 1: all): −compression ≤ strut_g ≤ extension (− σ_g / + σ_g), total tyre
force_g ≥ tyre_force_min − σ_{3+g}, and per output bound j (MpcLimits.outputs, exact model) min_j − σ_{6+j}
≤ y_j ≤ max_j + σ_{6+j} on the model's appended rows (optimize.mpc_terms.with_output_rows) — on the exact model the plant's outputs at x = δ + X r(t), the
deviation plus the known runway. The rows are scaled by the travel and the static tyre load, so ρ
is per unit of that scale (an output bound's: the larger side's magnitude). Soft constraints keep the QP feasible whatever the state; a step whose
applied stage has a slack above SLACK_ACTIVE is reported.

The QP is built once (its Hessian and constraint matrix do not change) through CasADi `conic`,
solver `hpipm` (stage structure passed, as optimize.bound), `osqp` or `qpoases` (the same sparse
QP); per call only the bounds (the current state, the previous force), the dynamics' runway drift,
the constraint offsets and the cost's linear term (the runway preview) change. The previous plan,
shifted one stage, is the warm start.

The shortcut (`shortcut=True`, default): a step first solves the QP with every slack at zero on the
forces alone (the states eliminated once at build, `_condense`): the unconstrained minimiser, or
where it leaves the force box `box_qp` (active-set methods with a KKT certificate). If that keeps
every rate row and soft row with zero slack it satisfies the QP's KKT conditions and is the QP's
unique optimum; otherwise the QP solver takes the step. Exact, not an approximation; counted in
record()["shortcut_steps"] and ["box_steps"].

State: full-state feedback of the 12 plant states and the measured runway under the wheels are
assumed. The filter states (and the previous force) are the law's own. Exact model: the exact map
over the last interval from the deviation then, the force applied and the runway's ramp between the
two measurements (as the LQR law of optimize.laws). Lifted model: the filter part of the prediction
the law made one control interval earlier (with the force it applied and the runway it assumed
then) is kept and the plant part replaced by the measurement. The filters start from rest at
`start`.

What not: no file I/O, no YAML, no study logic, no simulation; only models.* and optimize.* are
imported.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy.linalg import lapack

from activegear.models.controllers.sampled import PREVIEWS, forced_plant_system
from activegear.models.exact import affine_terms
from activegear.models.parameters import GEARS
from activegear.models.simulation import TimeGrid, input_cubics

from .bound import HPIPM_INF, N_PLANT, N_RUNWAY
from .exact_cost import TERMS, tail_matrix
from .lqr import N_FORCE, LqrSolution, MpcWeights, lifted_step, lqr
from .mpc_terms import (as_bounds, as_terms, bounds_description, exact_lqr_with_terms, exact_step_with_terms,
                        terms_description, with_output_rows)

QP_SOLVERS = ("hpipm", "osqp", "qpoases")
TERMINALS = ("lqr", "none", "sample", "tail")
MODELS = ("exact", "lifted")  # the prediction model: deviation + exact cost (the exact LQR's), or the old lifted one
N_SOFT = 6  # slacks per stage: strut per gear, tyre contact per gear
DEFAULT_SLACK_PENALTY = 1e4  # ρ: per unit of scaled violation (travel; static tyre load), cost units
SLACK_QUADRATIC = 1e-6  # the slacks' quadratic weight: strict convexity, negligible against ρ
BOX_MAX_ITER = 20  # box_qp's primal-dual iterations from the unconstrained minimiser's sets (no warm sets)
BOX_WARM_ITER = 10  # … from the previous step's sets
# the dual active-set method's iteration cap (`dual_active_set`); hit: a failed solve. A cold start on a
# degenerate QP takes a few times its size (test_mpc's exact bound, 90 forces, 88 rows held: 304).
ACTIVE_SET_MAX_ITER = 1000
ACTIVE_SET_TOL = 1e-11  # its feasibility tolerance on a row C v ≥ b (scaled units: travel, static tyre load, v)
FALLBACK = ("a failed solve (an iteration cap hit) is not applied: the previous plan's next move (the plan shifted one "
            "stage; the LQR move without one), clipped to the force box and the rate")
SLACK_ACTIVE = 1e-7  # a slack above this (scaled units: 1e-7 of the travel) counts as active
# HPIPM's residual tolerances, as optimize.bound's: the stationarity one (res_g) sets how close the
# unconstrained MPC is to the LQR (1e-8: 1.3e-5 relative; 1e-10: 6e-9).
HPIPM_MPC_OPTIONS = {"mode": "robust", "iter_max": 100, "res_g_max": 1e-10, "res_b_max": 1e-10, "res_d_max": 1e-10,
                     "res_m_max": 1e-10}
OSQP_MPC_OPTIONS = {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 200000, "polish": True, "verbose": False}
QPOASES_MPC_OPTIONS = {"printLevel": "none", "sparse": True}


@dataclass(frozen=True)
class MpcLimits:
    """Per gear (nose, left, right): force limit F_max (N, > 0; the valve limit as a force bound),
    force rate limit (N/s, > 0; inf: none), strut extension and compression travel from static
    (m, > 0), the least total tyre force (N; 0: contact); `outputs`: further soft bounds
    min ≤ y ≤ max on named plant outputs (optimize.mpc_terms.OutputBound; exact model)."""

    force: tuple
    extension: tuple
    compression: tuple
    force_rate: tuple = (np.inf, np.inf, np.inf)
    tyre_force_min: float = 0.0
    outputs: tuple = ()  # optimize.mpc_terms.OutputBound: soft bounds on any plant output (exact model)

    def __post_init__(self):
        object.__setattr__(self, "outputs", as_bounds(self.outputs))
        for name in ("force", "extension", "compression", "force_rate"):
            value = np.broadcast_to(np.asarray(getattr(self, name), float), (3,))
            if np.any(np.isnan(value)) or np.any(value <= 0):
                raise ValueError(f"limits.{name} must be > 0 per gear, got {value.tolist()}")
            if name != "force_rate" and not np.all(np.isfinite(value)):
                raise ValueError(f"limits.{name} must be finite, got {value.tolist()}")
            object.__setattr__(self, name, tuple(map(float, value)))

    @classmethod
    def of(cls, parameters, force, force_rate=np.inf, tyre_force_min: float = 0.0, outputs=()) -> "MpcLimits":
        """The limits of an aircraft (AircraftParameters: its strut travel) and force limits (N)."""
        travel = parameters.strut_travel()
        return cls(force, tuple(travel["extension"]), tuple(travel["compression"]), force_rate, tyre_force_min,
                   outputs)


@dataclass
class MpcQP:
    """The built QP and its per-call data (see the module docstring); `stride` = nx + 3 + n_soft (law.n_soft: N_SOFT + one per output bound)
    variables per stage, nx = n_z + 3."""

    solver: ca.Function
    solver_name: str
    horizon: int
    nx: int
    stride: int
    n_var: int
    H: ca.DM
    A: ca.DM
    ng: list
    constraint_positions: list  # per stage, the sample positions constrained
    parts: dict = field(repr=False)
    build_s: float = 0.0


class MpcLaw:
    """The MPC as a sampled law: control_dt (s), n_outputs = 3 (force per gear, N, + extends the
    strut), preview (PREVIEWS). __call__(t, x, preview) -> forces; start(t0, x0, parameters) resets
    the memory (filter states, previous force, warm start, records). `record()` gives the run's
    solve times and counts."""

    n_outputs = N_FORCE

    def __init__(self, parameters, control_dt: float, horizon: int, weights: MpcWeights, limits: MpcLimits,
                 sample_dt: float = 1e-3, preview: str = "none", solver: str = "hpipm", terminal: str = "lqr",
                 slack_penalty: float = DEFAULT_SLACK_PENALTY, coupling: str = "consistent",
                 solver_options: dict | None = None, constraint_stride: int = 1, shortcut: bool = True,
                 valve_lag: float = 0.0, model: str | None = None, active_set: bool = True,
                 active_set_max_iter: int = ACTIVE_SET_MAX_ITER, terms=()):
        began = time.perf_counter()
        self.terms = as_terms(terms)  # the objective's own output terms (optimize.mpc_terms), exact model only
        if preview not in PREVIEWS:
            raise ValueError(f"preview must be one of {PREVIEWS}, got {preview!r}")
        if solver not in QP_SOLVERS:
            raise ValueError(f"solver must be one of {QP_SOLVERS}, got {solver!r}")
        if terminal not in TERMINALS:
            raise ValueError(f"terminal must be one of {TERMINALS}, got {terminal!r}")
        if model is None:  # the exact model unless a feature only the lifted one has is asked for
            model = "lifted" if terminal == "sample" or valve_lag else "exact"
        if model not in MODELS:
            raise ValueError(f"model must be one of {MODELS}, got {model!r}")
        if model == "exact" and (terminal == "sample" or valve_lag):
            raise ValueError("terminal 'sample' and a valve lag need model='lifted' (the exact model has the tail "
                             "terminal and no lag states)")
        if model == "lifted" and terminal == "tail":
            raise ValueError("terminal 'tail' needs model='exact'")
        if model == "lifted" and limits.outputs:
            raise ValueError("output bounds need model='exact' (the lifted model has rows for OUTPUT_ROWS only)")
        if model == "lifted" and self.terms:
            raise ValueError("objective terms need model='exact' (the lifted model's sampled cost has rows for "
                             "OUTPUT_ROWS only)")
        if int(horizon) != horizon or horizon < 1:
            raise ValueError(f"the horizon must be a whole number ≥ 1 of control intervals, got {horizon!r}")
        if not np.isfinite(slack_penalty) or slack_penalty <= 0:
            raise ValueError(f"the slack penalty must be > 0, got {slack_penalty!r}")
        if not np.isfinite(sample_dt) or sample_dt <= 0:
            raise ValueError(f"the sample step must be > 0 s, got {sample_dt!r}")
        ratio = control_dt / sample_dt
        m = int(round(ratio))
        if m < 1 or abs(ratio - m) > 1e-9 * ratio:
            raise ValueError(f"the control interval {control_dt:g} s is not a multiple of the sample step {sample_dt:g} s")
        self.control_dt, self.sample_dt, self.m, self.horizon = float(control_dt), float(sample_dt), m, int(horizon)
        self.preview, self.weights, self.limits = preview, weights, limits
        self.terminal, self.slack_penalty, self.solver_name = terminal, float(slack_penalty), solver
        if int(constraint_stride) != constraint_stride or constraint_stride < 1:
            raise ValueError(f"the constraint stride must be a whole number ≥ 1 of samples, got {constraint_stride!r}")
        self.constraint_stride = int(constraint_stride)
        self.shortcut = bool(shortcut)
        self.active_set = bool(active_set) and self.shortcut  # the condensed path needs the condensed problem
        if int(active_set_max_iter) != active_set_max_iter or active_set_max_iter < 0:
            raise ValueError(f"the active-set iteration cap must be a whole number ≥ 0, got {active_set_max_iter!r}")
        self.active_set_max_iter = int(active_set_max_iter)
        self.valve_lag = float(valve_lag)
        self.formulation = model
        self.runway_equilibrium = runway_equilibrium(parameters, coupling)
        if model == "exact":
            self.model = exact_step_with_terms(parameters, sample_dt, m, weights, limits.force, coupling, self.terms)
            self.exact = exact_lqr_with_terms(parameters, self.control_dt, weights, limits.force, coupling, self.terms)
            self.model = with_output_rows(self.model, parameters, limits.outputs, coupling)
            self.anchor = _padded_anchor(self.exact, self.model)
        else:
            self.model = lifted_step(parameters, sample_dt, m, limits.force, coupling, valve_lag=self.valve_lag)
            self.anchor = lqr(self.model, weights)
        # the soft rows' slacks per stage: strut and tyre per gear, then one per output bound
        self.n_soft = N_SOFT + len(limits.outputs)
        self.soft_names = _SOFT_NAMES + tuple(f"{b.output}" for b in limits.outputs)
        self.rows_per_sample = 9 + sum(int(np.isfinite(b.lower)) + int(np.isfinite(b.upper)) for b in limits.outputs)
        self.qp = _build(self, solver, solver_options)
        self.build_s = time.perf_counter() - began
        self.start(0.0, np.zeros(N_PLANT), None)

    # -- memory --------------------------------------------------------------------------------
    def start(self, t0, x0, parameters) -> None:
        if parameters is not None and "rows" in self.qp.parts:
            # a run starts (the simulator passes its parameters; the build's own call does not):
            # the constrained step's G formed now, outside any step's time, and not at the build,
            # which validation runs (a study's load stays small: 52 MB at the stress study's size)
            self.qp.parts["rows"]["G"].form()
        self._z = None  # the predicted extended state at the next call (n_z), filters included
        self._last = None  # exact model: (δ, v, r) of the last call
        self._v = np.zeros(N_FORCE)  # the applied force / F_max
        self._warm = None
        self._box_sets = None  # the force bounds active in the last shortcut step's plan, shifted
        self.solve_s, self.slack_steps, self.failed, self.forces, self.times = [], [], [], [], []
        self.inaccurate = []
        self.outcomes = []  # per step: shortcut | box | active_set | solved | failed
        self.iterations = []  # per active-set step: the dual active-set method's iterations
        self._active_rows = None  # the last active-set step's working set (rows of `_one_sided_rows`)
        self._last_iterations = 0
        self.shortcut_steps = 0  # steps solved without the QP solver (`_shortcut`)
        self.box_steps = 0  # of which a force limit bound (`box_qp`)
        self.plans = []
        self.keep_plans = getattr(self, "keep_plans", False)
        self.plan_states = getattr(self, "plan_states", False)  # the plan's states in solutions (`_full_solution`)

    def state_estimate(self, x, measured=None) -> np.ndarray:
        """The extended state z̃ the QP starts from (module docstring): lifted [x; filters; F⁻/F_max];
        exact [x − X r; analogue filters; F⁻/F_max], r the measured runway (m, 3; None: 0), the
        filters the exact map over the last interval from the state then, its force and the
        runway's ramp between the two measurements (as the exact LQR's law)."""
        z = np.zeros(self.model.n_z + N_FORCE)
        if self.formulation == "exact":
            r = np.zeros(N_RUNWAY) if measured is None else np.asarray(measured, float)[:N_RUNWAY]
            if self._last is not None:
                z_prev, v_prev, r_prev = self._last
                m = self.model
                predicted = m.A @ z_prev + m.B @ v_prev + m.Br[:, N_RUNWAY:] @ ((r - r_prev) / self.control_dt)
                z[N_PLANT:m.n_z] = predicted[N_PLANT:]
            z[:N_PLANT] = np.asarray(x, float)[:N_PLANT] - self.runway_equilibrium @ r
            z[self.model.n_z:] = self._v
            return z
        if self._z is not None:
            z[:self.model.n_z] = self._z
        z[:N_PLANT] = np.asarray(x, float)[:N_PLANT]
        z[self.model.n_z:] = self._v
        return z

    def runway_stages(self, t, preview) -> np.ndarray:
        """The runway cubics per stage (horizon × 12m) from the preview at t: the values the law may
        know at the horizon's sample times, fitted per sample interval as the simulator does."""
        n = self.horizon * self.m
        if self.formulation == "exact":  # ρ_k = [r(t + k·Δt_c); ṙ_k, the ramp to the next]
            measured = np.zeros(N_RUNWAY) if preview is None else np.asarray(preview.measured, float)[:N_RUNWAY]
            if preview is None or preview.kind == "none":
                values = np.tile(measured, (self.horizon + 1, 1))
            else:
                values = np.asarray(preview(t + self.control_dt * np.arange(self.horizon + 1)), float)[:, :N_RUNWAY]
                values[0] = measured
            return np.hstack([values[:-1], np.diff(values, axis=0) / self.control_dt])
        if preview is None or preview.kind == "none":
            measured = np.zeros(N_RUNWAY) if preview is None else np.asarray(preview.measured, float)[:N_RUNWAY]
            coeffs = np.zeros((4 * N_RUNWAY, n))
            coeffs[:N_RUNWAY] = measured[:, None]
        else:
            grid = TimeGrid(n * self.sample_dt, self.sample_dt)
            coeffs = input_cubics(grid, lambda tau: np.asarray(preview(t + tau), float)[:, :N_RUNWAY])
        return coeffs.T.reshape(self.horizon, self.m * 4 * N_RUNWAY)

    def __call__(self, t, x, preview) -> np.ndarray:
        measured = None if preview is None else np.asarray(preview.measured, float)[:N_RUNWAY]
        z = self.state_estimate(x, measured)
        r = self.runway_stages(t, preview)
        tic = time.perf_counter()
        solution, outcome = _solve(self, z, r)
        self.solve_s.append(time.perf_counter() - tic)
        qp = self.qp
        nx = qp.nx
        self.outcomes.append(outcome)
        if outcome == "active_set" or (outcome == "failed" and self._last_iterations):
            self.iterations.append(int(self._last_iterations))
        if outcome in ("shortcut", "box"):
            self.shortcut_steps += 1
            self.box_steps += outcome == "box"
        if outcome != "failed":
            v = solution[nx:nx + N_FORCE]
            slack = solution[nx + N_FORCE:qp.stride]
            self._warm = _shifted(qp, solution)
            if self.keep_plans:
                self.plans.append(solution.copy())
        else:  # FALLBACK: the previous plan's next move (the plan shifted one stage), else the LQR move
            self.failed.append({"t": float(t), "reason": self._failure or "no finite iterate"})
            if self._warm is not None:
                v = self._warm[nx:nx + N_FORCE].copy()
                self._warm = _shifted(qp, self._warm)
            else:
                v = -self.anchor.K_scaled @ z
            slack = np.zeros(self.n_soft)
            self._active_rows = None
        # the hard limits hold exactly on the applied force (the solver's tolerance, an inaccurate
        # iterate or the fallback aside): the box, then the rate about the previous force
        rate = self.qp.parts["rate"]
        v = np.clip(np.clip(v, -1.0, 1.0), self._v - rate, self._v + rate)
        if np.max(slack) > SLACK_ACTIVE:
            self.slack_steps.append({"t": float(t), "slack": dict(zip(self.soft_names, map(float, slack)))})
        model = self.model
        if self.formulation == "exact":
            self._last = (z[:model.n_z].copy(), v.copy(), np.zeros(N_RUNWAY) if measured is None else measured)
        else:
            self._z = model.A @ z[:model.n_z] + model.B @ v + model.Br @ r[0] + model.e
        self._v = v.copy()
        force = model.force_limit * v
        self.forces.append(force.copy())
        self.times.append(float(t))
        return force

    def record(self) -> dict:
        """The run's controller record: type, control_interval (s), horizon, solver, preview,
        solve_ms {median, p95, max} over every step; constrained_solve_ms over the steps where a
        limit binds (a force bound, a soft or rate row) and binding_solve_ms over those where a soft
        or rate row binds (None without such steps); binding_steps and binding_share (of all
        steps); active_set_steps (`_active_set_step`) with their iterations {median, max};
        qp_solver_steps (the sparse QP solver: a slack needed); slack_active_steps (count, and the
        steps); failed_solves (an iteration cap hit — counted in iteration_cap_hits — or no finite
        iterate; `fallback` says what is applied instead), inaccurate_solves (kept for the record's
        readers: always 0, a cap hit is a failed solve)."""
        ms = 1e3 * np.asarray(self.solve_s) if self.solve_s else np.full(1, np.nan)
        outcomes = np.array(self.outcomes, dtype=object)

        def stats(mask):
            if not mask.any():
                return None
            x = ms[mask]
            return {"median": float(np.median(x)), "p95": float(np.percentile(x, 95)), "max": float(np.max(x)),
                    "steps": int(mask.sum())}
        n = len(self.outcomes)
        # which steps bind is known where the shortcut tried them first (shortcut=False: every step is the QP)
        binding = np.isin(outcomes, ("active_set", "solved", "failed")) if n and self.shortcut else np.zeros(n, bool)
        constrained = binding | (outcomes == "box") if n else np.zeros(0, bool)
        iterations = np.asarray(self.iterations) if self.iterations else np.zeros(1)
        return {"type": "mpc", "control_interval": self.control_dt, "horizon": self.horizon,
                "horizon_s": self.horizon * self.control_dt, "solver": self.solver_name, "preview": self.preview,
                "solve_ms": {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)),
                             "max": float(np.max(ms))},
                "constrained_solve_ms": stats(constrained), "binding_solve_ms": stats(binding),
                "steps": n, "binding_steps": int(binding.sum()) if self.shortcut else None,
                "binding_share": (float(binding.mean()) if n else 0.0) if self.shortcut else None,
                "active_set_steps": int(np.sum(outcomes == "active_set")) if n else 0,
                "active_set_iterations": {"median": float(np.median(iterations)), "max": int(np.max(iterations))},
                "qp_solver_steps": int(np.sum(outcomes == "solved")) if n else 0,
                "slack_active_steps": len(self.slack_steps), "slack_steps": list(self.slack_steps),
                "failed_solves": len(self.failed), "failed_steps": list(self.failed),
                "iteration_cap_hits": sum("cap" in f["reason"] for f in self.failed), "fallback": FALLBACK,
                "inaccurate_solves": len(self.inaccurate), "build_s": self.build_s,
                "shortcut_steps": self.shortcut_steps, "box_steps": self.box_steps, "constraint_stride": self.constraint_stride,
                "sample_dt": self.sample_dt}

    def describe(self) -> dict:
        return {"type": "mpc", "control_dt_s": self.control_dt, "horizon": self.horizon, "preview": self.preview,
                "solver": self.solver_name, "terminal": self.terminal, "valve_lag_s": self.valve_lag,
                "model": self.formulation, "objective": terms_description(self.terms),
                "output_bounds": bounds_description(self.limits.outputs)}


def _padded_anchor(exact, model) -> LqrSolution:
    """The exact LQR (optimize.lqr.ExactLqr) on the MPC's extended state z̃ = [δ; v⁻] (n_δ + 3): as
    it is with a force-rate weight (its state then carries v⁻), else with v⁻ appended (A's block 0,
    B's the identity; Q, N, P, K zero on it): the same cost, Riccati P and gain."""
    n, nx = exact.n_delta, exact.n_delta + N_FORCE
    if exact.A.shape[0] == nx:
        cost = dict(exact.cost)
        return LqrSolution(exact.P, exact.K_scaled, exact.K, exact.spectral_radius, model, cost)
    pad = lambda a, rows, cols: np.pad(a, ((0, rows - a.shape[0]), (0, cols - a.shape[1])))  # noqa: E731
    a = pad(exact.A, nx, nx)
    b = np.vstack([exact.B_v, np.eye(N_FORCE)])
    cost = {"A": a, "B": b, "Q": pad(exact.cost["Q"], nx, nx), "N": pad(exact.cost["N"], nx, N_FORCE),
            "R": exact.cost["R"]}
    k = pad(exact.K_scaled, N_FORCE, nx)
    rho = float(np.max(np.abs(np.linalg.eigvals(a - b @ k))))
    return LqrSolution(pad(exact.P, nx, nx), k, model.force_limit[:, None] * k, rho, model, cost)


_SOFT_NAMES = tuple(f"strut_{g}" for g in GEARS) + tuple(f"tyre_{g}" for g in GEARS)


def _build(law: MpcLaw, solver: str, options: dict | None) -> MpcQP:
    """The QP's constant matrices and the maps of its per-call data; the conic Function."""
    began = time.perf_counter()
    model, weights, limits, N = law.model, law.weights, law.limits, law.horizon
    cost = law.anchor.cost
    n_z, m = model.n_z, model.m
    nx = n_z + N_FORCE
    nu = N_FORCE + law.n_soft
    stride = nx + nu
    n_var = N * stride + nx
    w = weights.output_weights()

    # stage Hessian (½ξᵀHξ): 2·[[Q N 0]; [Nᵀ R 0]; [0 0 εI]]
    hs = np.zeros((stride, stride))
    hs[:nx, :nx] = 2 * cost["Q"]
    hs[:nx, nx:nx + N_FORCE] = 2 * cost["N"]
    hs[nx:nx + N_FORCE, :nx] = 2 * cost["N"].T
    hs[nx:nx + N_FORCE, nx:nx + N_FORCE] = 2 * cost["R"]
    hs[nx + N_FORCE:, nx + N_FORCE:] = 2 * SLACK_QUADRATIC * np.eye(law.n_soft)
    terminal = np.zeros((nx, nx))
    if law.terminal == "lqr":
        terminal = 2 * law.anchor.P
    elif law.terminal == "tail":  # the free response's cost after the horizon (optimize.exact_cost.tail_matrix)
        rows = tuple(model.continuous.rows) if law.terms else TERMS  # the built-in terms, and the law's own
        terminal[:n_z, :n_z] = 2 * tail_matrix(model.continuous, rows)
    elif law.terminal == "sample":  # the horizon's final sample as one more stage sample (optimize.bound)
        t_out = np.hstack([model.G[0], model.H[0]])  # o_N = [C̄, D̄_F] z̃_N + (runway): v⁻ held
        terminal = 2 * t_out.T @ (w[:, None] * t_out)
        terminal[n_z:, n_z:] += 2 * weights.force * np.eye(N_FORCE)
    blocks = [hs] * N + [terminal]
    offs = [k * stride for k in range(N)] + [N * stride]
    rows, cols, vals = [], [], []
    for off, blk in zip(offs, blocks):
        bi, bj = np.nonzero(np.ones_like(blk, dtype=bool))
        rows.append(off + bi), cols.append(off + bj), vals.append(0.5 * (blk + blk.T)[bi, bj])
    hess = ca.DM.triplet(np.concatenate(rows).tolist(), np.concatenate(cols).tolist(), ca.DM(np.concatenate(vals)),
                         n_var, n_var)

    # the linear cost term per stage from the runway: g = 2 Σ_i [G_i, 0, H_i]ᵀ W (J_i r + c_i)
    if law.formulation == "exact":  # the exact cost's cross terms with the previewed ṙ: 2·Q_d[δ|v, ṙ] ṙ
        q_d, nr = model.q_d, N_RUNWAY
        gz_r, gv_r = np.zeros((n_z, 2 * nr)), np.zeros((N_FORCE, 2 * nr))
        gz_r[:, nr:] = 2 * q_d[:n_z, n_z + N_FORCE:]
        gv_r[:, nr:] = 2 * q_d[n_z:n_z + N_FORCE, n_z + N_FORCE:]
        gz_c, gv_c = np.zeros(n_z), np.zeros(N_FORCE)
    else:
        gz_r = 2 * sum(model.G[i].T @ (w[:, None] * model.J[i]) for i in range(m))
        gv_r = 2 * sum(model.H[i].T @ (w[:, None] * model.J[i]) for i in range(m))
        gz_c = 2 * sum(model.G[i].T @ (w * model.c[i]) for i in range(m))
        gv_c = 2 * sum(model.H[i].T @ (w * model.c[i]) for i in range(m))

    # constraint rows: per stage the dynamics (nx), the soft rows of its constrained samples, the rate rows
    ext, comp = np.asarray(limits.extension), np.asarray(limits.compression)
    travel = np.maximum(ext, comp)
    tyre_scale = np.abs(model.c[0, 6:9])  # the static tyre load per gear (N)
    tyre_scale = np.where(tyre_scale > 0, tyre_scale, 1.0)
    rate = np.asarray(limits.force_rate) * law.control_dt / model.force_limit  # in units of v per interval
    has_rate = np.isfinite(rate)
    positions = law.qp_positions = constrained_positions(N, m, law.constraint_stride)
    specs = [_soft_rows(model, p, travel, tyre_scale, limits) for p in positions]
    dyn = np.hstack([cost["A"], cost["B"], np.zeros((nx, law.n_soft))])
    di, dj = np.nonzero(dyn)
    rate_g = np.flatnonzero(has_rate)
    a_rows, a_cols, a_vals, ng, row_start = [], [], [], [], []
    row = 0
    for k in range(N):
        off = k * stride
        row_start.append(row)
        a_rows += [row + di, row + np.arange(nx)]
        a_cols += [off + dj, off + stride + np.arange(nx)]
        a_vals += [dyn[di, dj], -np.ones(nx)]
        row += nx
        spec = specs[k]
        blk = np.zeros((spec["n"], stride))
        blk[:, :n_z] = spec["Gz"]
        blk[:, nx:nx + N_FORCE] = spec["Hv"]
        blk[np.arange(spec["n"]), nx + N_FORCE + spec["slack"]] = spec["sign"]
        bi, bj = np.nonzero(blk)
        a_rows.append(row + bi), a_cols.append(off + bj), a_vals.append(blk[bi, bj])
        row += spec["n"]
        for g in rate_g:  # v_g − v⁻_g
            a_rows.append(np.array([row, row])), a_cols.append(off + np.array([nx + g, n_z + g]))
            a_vals.append(np.array([1.0, -1.0]))
            row += 1
        ng.append(spec["n"] + rate_g.size)
    ng.append(0)
    amat = ca.DM.triplet(np.concatenate(a_rows).tolist(), np.concatenate(a_cols).tolist(),
                         ca.DM(np.concatenate(a_vals)), row, n_var)
    opts = {"error_on_fail": False}
    if solver == "hpipm":
        opts.update({"inf": HPIPM_INF, "N": N, "nx": [nx] * (N + 1), "nu": [nu] * N + [0], "ng": ng,
                     "hpipm": {**HPIPM_MPC_OPTIONS, **(options or {})}})
    elif solver == "osqp":
        opts["osqp"] = {**OSQP_MPC_OPTIONS, **(options or {})}
    else:
        opts.update({**QPOASES_MPC_OPTIONS, **(options or {})})
    f = ca.conic("mpc", solver, {"h": hess.sparsity(), "a": amat.sparsity()}, opts)
    conic = {"h": hess.sparsity(), "a": amat.sparsity(), "opts": opts}
    condensed = _condense(law, cost, hs, terminal, specs) if law.shortcut else None
    parts = {"condensed": condensed, "terminal": terminal, "gz_r": gz_r, "gv_r": gv_r, "gz_c": gz_c, "gv_c": gv_c,
             "rate": rate, "has_rate": has_rate, "specs": specs,
             "row_start": np.array(row_start), "n_rows": row, "conic": conic}
    if law.terminal == "sample":
        t_out = np.hstack([model.G[0], model.H[0]])
        parts["terminal_r"] = 2 * t_out.T @ (w[:, None] * model.J[0][:, :4 * N_RUNWAY])
        parts["terminal_c"] = 2 * t_out.T @ (w * model.c[0])
    qp = MpcQP(f, solver, N, nx, stride, n_var, hess, amat, ng, positions, parts, 0.0)
    law.qp = qp
    if law.shortcut and law.formulation == "exact":
        parts["affine"] = _affine_free(law)
    if law.active_set:
        parts["rows"] = _one_sided_rows(law)
    qp.build_s = time.perf_counter() - began
    return qp


def constrained_positions(horizon: int, m: int, stride: int) -> list:
    """Per stage, the sample positions (0 … m−1) whose soft rows the QP holds: every `stride`-th
    sample of the horizon counted from the current one, the current sample (not a decision's
    consequence) excluded."""
    return [[i for i in range(m) if (k * m + i) % stride == 0 and k * m + i > 0] for k in range(horizon)]


def _soft_rows(model, positions, travel, tyre_scale, limits) -> dict:
    """The soft rows of one stage at sample positions `positions`, in the order: per position,
    strut lower/upper per gear, then the tyre rows, then each output bound's finite sides. Row r: Gz z + Hv v + sign·σ_slack against
    lo − (Jr r + cr) … up − (Jr r + cr) (scaled units)."""
    out, pos, scale, slack, sign, lo, up = [], [], [], [], [], [], []
    for i in positions:
        for g in range(3):
            for s, bounds in ((+1.0, (-limits.compression[g], np.inf)), (-1.0, (-np.inf, limits.extension[g]))):
                out.append(3 + g), pos.append(i), scale.append(travel[g]), slack.append(g), sign.append(s)
                lo.append(bounds[0] / travel[g]), up.append(bounds[1] / travel[g])
        for g in range(3):
            out.append(6 + g), pos.append(i), scale.append(tyre_scale[g]), slack.append(3 + g), sign.append(1.0)
            lo.append(limits.tyre_force_min / tyre_scale[g]), up.append(np.inf)
        for j, b in enumerate(limits.outputs):  # the model's rows 9 + j (optimize.mpc_terms.with_output_rows)
            for s, side in ((+1.0, b.lower), (-1.0, b.upper)):
                if np.isfinite(side):
                    out.append(9 + j), pos.append(i), scale.append(b.scale), slack.append(N_SOFT + j), sign.append(s)
                    lo.append(side / b.scale if s > 0 else -np.inf), up.append(side / b.scale if s < 0 else np.inf)
    out, pos, scale = np.array(out, int), np.array(pos, int), np.array(scale, float)
    return {"n": out.size, "Gz": model.G[pos, out] / scale[:, None], "Hv": model.H[pos, out] / scale[:, None],
            "Jr": model.J[pos, out] / scale[:, None], "cr": model.c[pos, out] / scale,
            "slack": np.array(slack, int), "sign": np.array(sign, float), "lo": np.array(lo), "up": np.array(up)}


def qp_arguments(law: MpcLaw, z: np.ndarray, r: np.ndarray) -> dict:
    """The conic call's arguments {h, a, g, lbx, ubx, lba, uba} (and x0, the warm start) of the QP
    at extended state z (nx) and runway stages r (N × 12m)."""
    qp, model = law.qp, law.model
    N, nx, stride, n_z = qp.horizon, qp.nx, qp.stride, model.n_z
    p = qp.parts
    g = np.zeros(qp.n_var)
    stages = g[:N * stride].reshape(N, stride)
    stages[:, :n_z] = (p["gz_r"] @ r.T + p["gz_c"][:, None]).T
    stages[:, nx:nx + N_FORCE] = (p["gv_r"] @ r.T + p["gv_c"][:, None]).T
    stages[:, nx + N_FORCE:] = law.slack_penalty
    if law.terminal == "sample":
        g[N * stride:] = p["terminal_r"] @ final_runway(r) + p["terminal_c"]
    g[N * stride:] += terminal_offset(law, r)
    lbx = np.full(qp.n_var, -np.inf)
    ubx = np.full(qp.n_var, np.inf)
    lbx[:nx] = ubx[:nx] = z
    lo, up = lbx[:N * stride].reshape(N, stride), ubx[:N * stride].reshape(N, stride)
    lo[:, nx:nx + N_FORCE], up[:, nx:nx + N_FORCE] = -1.0, 1.0
    lo[:, nx + N_FORCE:] = 0.0
    lba, uba = np.zeros(p["n_rows"]), np.zeros(p["n_rows"])
    drift = model.Br @ r.T + model.e[:, None]  # n_z × N
    rate = p["rate"][p["has_rate"]]
    for k in range(N):
        at = p["row_start"][k]
        lba[at:at + n_z] = uba[at:at + n_z] = -drift[:, k]
        at += nx
        spec = p["specs"][k]
        if spec["n"]:
            y = spec["Jr"] @ r[k] + spec["cr"]
            lba[at:at + spec["n"]] = spec["lo"] - y
            uba[at:at + spec["n"]] = spec["up"] - y
            at += spec["n"]
        lba[at:at + rate.size], uba[at:at + rate.size] = -rate, rate
    args = {"h": qp.H, "a": qp.A, "g": g, "lbx": lbx, "ubx": ubx, "lba": lba, "uba": uba}
    if law._warm is not None:
        args["x0"] = law._warm
        args["x0"][:nx] = z
    return args


def runway_equilibrium(parameters, coupling: str = "consistent") -> np.ndarray:
    """X (12 × 3): the forced plant at rest on a runway held at r (m) under nose, left, right is at
    X r (the rigid runway-following position, struts at static; X = −A⁻¹B_r)."""
    terms = affine_terms(forced_plant_system(coupling), parameters)
    return -np.linalg.solve(terms["A"], terms["B_w"][:, :N_RUNWAY])


def terminal_offset(law: "MpcLaw", r: np.ndarray) -> np.ndarray:
    """The terminal cost's linear term (nx) of terminal="lqr" in deviation coordinates: the LQR's
    P weighs z̃_N − z̃_eq, z̃_eq the plant at rest on the horizon's final runway (X r, filters and
    previous force 0), not z̃_N itself — else the terminal cost pulls the aircraft to the
    absolute heights of a flat runway and the MPC fights the runway's height (issue 20)."""
    out = np.zeros(law.qp.nx)
    if law.terminal != "lqr" or law.formulation == "exact":  # the exact model's state is the deviation itself
        return out
    z_eq = np.zeros(law.qp.nx)
    z_eq[:N_PLANT] = law.runway_equilibrium @ final_runway(r)[:N_RUNWAY]
    return -law.qp.parts["terminal"] @ z_eq


def final_runway(r: np.ndarray) -> np.ndarray:
    """The runway input at the horizon's final sample (12): the last sample interval's cubic
    re-expanded at its end (value, rate·Δt, 0, 0), as optimize.bound.sample_inputs."""
    c = np.asarray(r[-1, -4 * N_RUNWAY:], float).reshape(4, N_RUNWAY)
    out = np.zeros(4 * N_RUNWAY)
    out[:N_RUNWAY] = c.sum(axis=0)
    out[N_RUNWAY:2 * N_RUNWAY] = c[1] + 2 * c[2] + 3 * c[3]
    return out


def _condense(law: MpcLaw, cost: dict, hs: np.ndarray, terminal: np.ndarray, specs: list) -> dict:
    """The QP with every slack at zero and the states eliminated, on the forces v (3N) alone:
    z̃_k = X_k + S_k v (X_k the free response), cost ½vᵀH_c v + g_cᵀv, soft rows A_c v + offsets.
    H_c's inverse is kept (H_c ≥ 2·m·w_F·I: positive definite)."""
    N, nx, nv = law.horizon, cost["A"].shape[0], N_FORCE * law.horizon
    a, b = cost["A"], cost["B"]
    s = np.zeros((N + 1, nx, nv))
    for k in range(N):
        s[k + 1] = a @ s[k]
        s[k + 1][:, N_FORCE * k:N_FORCE * (k + 1)] += b
    hxx, hxv, hvv = hs[:nx, :nx], hs[:nx, nx:nx + N_FORCE], hs[nx:nx + N_FORCE, nx:nx + N_FORCE]
    h_c = np.einsum("kia,ij,kjb->ab", s[:N], hxx, s[:N], optimize=True) + s[N].T @ terminal @ s[N]
    cross = np.einsum("kia,ij->kaj", s[:N], hxv)  # N × nv × 3
    for k in range(N):
        sl = slice(N_FORCE * k, N_FORCE * (k + 1))
        h_c[:, sl] += cross[k]
        h_c[sl, :] += cross[k].T
        h_c[sl, sl] += hvv
    h_c = 0.5 * (h_c + h_c.T)
    # the soft rows, stages with the same constrained positions grouped (one product per group)
    groups, a_c, lo, up = {}, [], [], []
    for k in range(N):
        groups.setdefault(tuple(law.qp_positions[k]), []).append(k)
    group_data = []
    for stages in groups.values():
        spec = specs[stages[0]]
        if not spec["n"]:
            continue
        az = np.zeros((spec["n"], nx))
        az[:, :law.model.n_z] = spec["Gz"]
        for k in stages:
            ac = az @ s[k]
            ac[:, N_FORCE * k:N_FORCE * (k + 1)] += spec["Hv"]
            a_c.append(ac)
            lo.append(spec["lo"]), up.append(spec["up"])
        group_data.append((np.array(stages), az.T.copy(), spec["Jr"].T.copy(), spec["cr"]))
    empty = np.zeros((0, nv))
    return {"S": s, "S_flat": s[:N].reshape(N * nx, nv), "A_t": np.ascontiguousarray(a.T), "H_inv": np.linalg.inv(h_c),
            "c": float(np.median(np.diag(h_c))), "hxx": hxx, "hxv": hxv,
            "groups": group_data, "A_c": np.vstack(a_c) if a_c else empty,
            "lo": np.concatenate(lo) if lo else np.zeros(0), "up": np.concatenate(up) if up else np.zeros(0)}


class _Free:
    """The condensed problem's per-call data (`_free_response`): the linear term g_c (3N) of
    ½vᵀH_c v + g_cᵀv, the soft rows' offsets (A_c v + offsets is the rows' value, in the order of
    the condensed rows), and the free response x (N+1 × nx: no force), formed only when read."""

    __slots__ = ("g_c", "offsets", "_x", "_zr", "_affine")

    def __init__(self, g_c, offsets, x=None, zr=None, affine=None):
        self.g_c, self.offsets, self._x, self._zr, self._affine = g_c, offsets, x, zr, affine

    @property
    def x(self) -> np.ndarray:
        if self._x is None:
            a = self._affine
            self._x = (a["x"] @ self._zr + a["x0"]).reshape(a["x_shape"])
        return self._x


def _free_loop(law: MpcLaw, z: np.ndarray, r: np.ndarray):
    """(x, g_c, offsets) of `_Free` by the recursion itself (any model)."""
    qp, model = law.qp, law.model
    p, c = qp.parts, qp.parts["condensed"]
    N, nx, n_z = qp.horizon, qp.nx, model.n_z
    drift = np.zeros((N, nx))
    drift[:, :n_z] = r @ model.Br.T + model.e[None, :]
    x = np.empty((N + 1, nx))
    x[0] = z
    a_t = c["A_t"]
    for k in range(N):  # the free response (no force): z̃_{k+1} = A z̃_k + drift_k
        x[k + 1] = x[k] @ a_t + drift[k]
    gz = np.zeros((N, nx))
    gz[:, :n_z] = (p["gz_r"] @ r.T + p["gz_c"][:, None]).T
    gz += x[:N] @ c["hxx"]
    gv = x[:N] @ c["hxv"] + (p["gv_r"] @ r.T + p["gv_c"][:, None]).T
    g_end = p["terminal"] @ x[N] + terminal_offset(law, r)
    if law.terminal == "sample":
        g_end = g_end + p["terminal_r"] @ final_runway(r) + p["terminal_c"]
    g_c = c["S_flat"].T @ gz.ravel() + gv.ravel() + c["S"][N].T @ g_end
    offsets = (np.concatenate([(x[ks] @ az_t + r[ks] @ jr_t + cr).ravel() for ks, az_t, jr_t, cr in c["groups"]])
               if c["groups"] else np.zeros(0))
    return x, g_c, offsets


def _free_response(law: MpcLaw, z: np.ndarray, r: np.ndarray) -> _Free:
    """The condensed problem's per-call data at extended state z and runway stages r (`_Free`):
    on the exact model by the affine maps of [z; r] built once (`_affine_free`: two matrix-vector
    products, the free response only when read), else by the recursion (`_free_loop`)."""
    affine = law.qp.parts.get("affine")
    if affine is None:
        x, g_c, offsets = _free_loop(law, z, r)
        return _Free(g_c, offsets, x=x)
    zr = np.concatenate([z, r.ravel()])
    # the soft rows' offsets by their own affine map on the distinct rows (a strut's two sides are one
    # row of A_c twice): 1500 × 335 at a 0.5-s horizon of 2-ms samples, in place of the free response's
    # 1785 × 335 and the stage groups; the free response only when read
    offsets = (affine["o"] @ zr + affine["o0"])[affine["o_of"]]
    return _Free(affine["g"] @ zr + affine["g0"], offsets, zr=zr, affine=affine)


def _affine_free(law: MpcLaw) -> dict:
    """The free response x and g_c of `_free_loop` on the exact model (linear in z̃ and in its
    runway stages, N × 6) as affine maps of [z; r]: their columns from the recursion at the unit
    vectors (nx + 6N + 1 runs at build). The same numbers up to round-off (ε·‖map‖). Measured (0.5-s
    horizon, this 2-core machine): the recursion 0.5–1.2 ms, the maps 0.35 ms (x) + 0.02 ms (g_c);
    the soft rows' offsets from x by stage groups 0.14 ms (a map of all 2241 offsets: 0.65 ms). The
    offsets are now a map of their own on the 1500 distinct rows (`o`, `o_of`: A_c holds a strut's
    two sides as one row twice), so that a step forms neither x nor the groups: on the stress study
    (studies/mpc_stroke_limited.yaml, side by side in one run) a binding step 2.2–2.5 → 1.9–2.0 ms median."""
    N, nx = law.horizon, law.qp.nx
    n_in = nx + N * 2 * N_RUNWAY

    def run(zr):
        x, g_c, _ = _free_loop(law, zr[:nx], zr[nx:].reshape(N, 2 * N_RUNWAY))
        return x.ravel(), g_c
    x0, g0 = run(np.zeros(n_in))
    maps = [np.empty((x0.size, n_in)), np.empty((g0.size, n_in))]
    unit = np.zeros(n_in)
    for j in range(n_in):
        unit[j] = 1.0
        for target, value, base in zip(maps, run(unit), (x0, g0)):
            target[:, j] = value - base
        unit[j] = 0.0
    out = {"x": maps[0], "x0": x0, "x_shape": (N + 1, nx), "g": np.ascontiguousarray(maps[1]), "g0": g0}
    # the soft rows' offsets (as `_free_loop`'s, from x by stage groups) as a map of [z; r] too, on the
    # distinct rows only (identical rows of A_c with identical offset maps: a strut's two sides)
    groups = law.qp.parts["condensed"]["groups"]

    def offsets(zr):
        x = (maps[0] @ zr + x0).reshape(N + 1, nx)
        r = zr[nx:].reshape(N, 2 * N_RUNWAY)
        return (np.concatenate([(x[ks] @ az_t + r[ks] @ jr_t + cr).ravel() for ks, az_t, jr_t, cr in groups])
                if groups else np.zeros(0))
    o0 = offsets(np.zeros(n_in))
    o_map = np.empty((o0.size, n_in))
    for j in range(n_in):
        unit[j] = 1.0
        o_map[:, j] = offsets(unit) - o0
        unit[j] = 0.0
    a_c = law.qp.parts["condensed"]["A_c"]
    first, of = _distinct_rows(a_c, o_map, o0[:, None])
    out.update(o=np.ascontiguousarray(o_map[first]), o0=o0[first], o_of=of)
    return out


def _distinct_rows(*blocks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first, of): the first index of each distinct row of the blocks side by side, in order of
    appearance, and for every row the position of its own among them (rows[first][of] == rows). By
    each row's bytes in a dict: np.unique(…, axis=0) on the side-by-side rows (2241 × 486 at the
    stress study's size) sorted copies of them, 28 MB at its peak, while the study was only being
    validated."""
    seen: dict = {}
    of = np.empty(blocks[0].shape[0], int)
    for i in range(blocks[0].shape[0]):
        of[i] = seen.setdefault(b"".join(np.ascontiguousarray(block[i]).tobytes() for block in blocks), len(seen))
    first = np.empty(len(seen), int)
    first[of[::-1]] = np.arange(of.size)[::-1]  # the first row of each (the last write wins: reversed)
    return first, of


def _full_solution(law: MpcLaw, free: _Free, v: np.ndarray) -> np.ndarray:
    """The sparse QP's solution vector of forces v (3N), every slack 0; its states (x + S v) only
    with law.plan_states (the law reads the forces and slacks alone; tests read the states)."""
    qp, c = law.qp, law.qp.parts["condensed"]
    N, nx, stride = qp.horizon, qp.nx, qp.stride
    solution = np.zeros(qp.n_var)
    stages = solution[:N * stride].reshape(N, stride)
    stages[:, nx:nx + N_FORCE] = v.reshape(N, N_FORCE)
    if law.plan_states or law.keep_plans:
        states = free.x + c["S"] @ v
        stages[:, :nx] = states[:N]
        solution[N * stride:] = states[N]
    return solution


def _shortcut(law: MpcLaw, z: np.ndarray, r: np.ndarray, free=None):
    """The QP's optimum when no soft row and no rate row binds: the condensed problem (every slack
    zero) solved on the force box alone — its unconstrained minimiser, or, where that leaves the
    box, `box_qp`. Returned as (the full solution vector, whether a force bound is active) only
    if it keeps every rate row and soft row with zero slack: then it satisfies the QP's KKT
    conditions (zero multipliers on every row, ρ on the slacks' lower bounds, the box's own on the
    forces), so it is the QP's unique optimum. None otherwise (the QP solver takes the step)."""
    qp, model = law.qp, law.model
    p, c = qp.parts, qp.parts["condensed"]
    N, n_z = qp.horizon, model.n_z
    free = _free_response(law, z, r) if free is None else free
    v = -c["H_inv"] @ free.g_c
    box = np.max(np.abs(v)) > 1.0
    if box:  # some force limit binds: the box-constrained condensed QP
        found = box_qp(c["H_inv"], v, c["c"], start=law._box_sets)
        if found is None:
            return None
        v, mu = found
        law._box_sets = _shifted_sets(mu > 0, mu < 0)
    else:
        law._box_sets = None
    steps = np.diff(np.concatenate([z[n_z:], v]).reshape(N + 1, N_FORCE), axis=0)
    if np.any(np.abs(steps[:, p["has_rate"]]) > p["rate"][p["has_rate"]]):
        return None
    if c["groups"]:
        y = c["A_c"] @ v + free.offsets
        if np.any(y < c["lo"]) or np.any(y > c["up"]):
            return None
    return _full_solution(law, free, v), box


# -- the constrained step: the condensed QP by a dual active-set method ------------------------------------------
def _one_sided_rows(law: MpcLaw) -> dict:
    """Every limit of the condensed problem with its slacks at zero as a row C_i v ≥ b_i (built
    once): the soft rows' finite sides (b = lo − offset, or −(up − offset) with C = −A_c), the rate
    rows (stage 0 against the previous force), the force box (±v ≥ −1). M = C H_c⁻¹ (H_c⁻¹Cᵀ's
    rows), `shift` the row one stage earlier (−1: none), `slack` the slack column (6k + s) of a
    soft row (−1: a hard row)."""
    qp, c = law.qp, law.qp.parts["condensed"]
    p = qp.parts
    N, nv = qp.horizon, N_FORCE * qp.horizon
    stage_of, slack_of, local_of = [], [], []
    per_sample = law.rows_per_sample  # `_soft_rows`' order per sample position: strut lower/upper per gear, tyre, bounds
    for ks, *_ in c["groups"]:
        spec = p["specs"][ks[0]]
        for k in ks:
            positions = law.qp_positions[k]
            stage_of += [k] * spec["n"]
            slack_of += list(law.n_soft * k + spec["slack"])
            # a row's key: its sample position and kind, so that the shift maps it to the same instant
            local_of += [positions[i // per_sample] * per_sample + i % per_sample for i in range(spec["n"])]
    stage_of, slack_of, local_of = (np.array(a, int) for a in (stage_of, slack_of, local_of))
    lo_rows, up_rows = np.flatnonzero(np.isfinite(c["lo"])), np.flatnonzero(np.isfinite(c["up"]))
    blocks, keys, slack, kind = [c["A_c"][lo_rows], -c["A_c"][up_rows]], [], [], []
    keys += [("lo", stage_of[j], local_of[j]) for j in lo_rows] + [("up", stage_of[j], local_of[j]) for j in up_rows]
    slack += [slack_of[j] for j in lo_rows] + [slack_of[j] for j in up_rows]
    rate_g = np.flatnonzero(p["has_rate"])
    rate_rows = []
    for k in range(N):
        for g in rate_g:
            for sign in (1.0, -1.0):  # ±(v_k − v_{k−1}) ≥ −rate
                row = np.zeros(nv)
                row[N_FORCE * k + g] = sign
                if k:
                    row[N_FORCE * (k - 1) + g] = -sign
                rate_rows.append(row), keys.append(("rate", k, g, sign)), slack.append(-1)
    blocks.append(np.array(rate_rows).reshape(-1, nv))
    eye = np.eye(nv)
    blocks += [eye, -eye]
    keys += [("box", j // N_FORCE, j % N_FORCE, 1.0) for j in range(nv)]
    keys += [("box", j // N_FORCE, j % N_FORCE, -1.0) for j in range(nv)]
    slack += [-1] * (2 * nv)
    C = np.ascontiguousarray(np.vstack(blocks))
    index = {key: i for i, key in enumerate(keys)}
    shift = np.array([index.get((key[0], key[1] - 1) + key[2:], -1) if key[1] > 0 else -1 for key in keys], int)
    M = np.ascontiguousarray(C @ c["H_inv"])
    # G whole where it is small (2541 rows at a 0.5-s horizon of 2-ms samples: 52 MB, formed in 0.1–0.2 s
    # here): a binding step of the stress study formed ≈ 0.6 ms of its rows on first reading them.
    # Formed when a run starts (MpcLaw.start), not here: the build is part of a study's validation.
    whole = C.shape[0] <= GRAM_FULL_ROWS
    # C v from the distinct rows of A_c (a strut's two sides are one row twice) and the box's ±v:
    # 1500 × 150 in place of 2541 × 150 at a 0.5-s horizon of 2-ms samples
    a_u, first, of = np.unique(c["A_c"], axis=0, return_index=True, return_inverse=True)
    of = np.ravel(of)
    n_soft, n_rate = lo_rows.size + up_rows.size, len(rate_rows)
    parts_c = {"A_u": np.ascontiguousarray(c["A_c"][first]), "lo_of": of[lo_rows], "up_of": of[up_rows],
               "R": np.ascontiguousarray(C[n_soft:n_soft + n_rate]), "n": C.shape[0]}

    def values(v):
        y = parts_c["A_u"] @ v
        out = np.empty(parts_c["n"])
        n_lo = lo_rows.size
        out[:n_lo] = y[parts_c["lo_of"]]
        np.negative(y[parts_c["up_of"]], out=out[n_lo:n_soft])
        out[n_soft:n_soft + n_rate] = parts_c["R"] @ v
        out[n_soft + n_rate:n_soft + n_rate + nv] = v
        np.negative(v, out=out[n_soft + n_rate + nv:])
        return out
    return {"C": C, "M": M, "G": GramRows(C, M, whole), "values": values, "lo_rows": lo_rows, "up_rows": up_rows,
            "n_soft": lo_rows.size + up_rows.size, "rate_g": rate_g, "n_rate": len(rate_rows), "shift": shift,
            "slack": np.array(slack, int), "n_slack": law.n_soft * N}


def _row_bounds(law: MpcLaw, rows: dict, offsets: np.ndarray, v_prev: np.ndarray) -> np.ndarray:
    """b of the rows C v ≥ b (`_one_sided_rows`) at this call: the soft rows' offsets, the rate
    rows' limit (stage 0 about the previous force v⁻), the box."""
    if "b0" not in rows:  # the constant parts, once: [lo; −up] of the soft rows, −rate, the box's −1
        c, p = law.qp.parts["condensed"], law.qp.parts
        rate = p["rate"][rows["rate_g"]]
        rows["b0"] = np.concatenate([c["lo"][rows["lo_rows"]], -c["up"][rows["up_rows"]],
                                     np.tile(np.repeat(-rate, 2), law.horizon), -np.ones(2 * N_FORCE * law.horizon)])
        rows["soft_index"] = np.concatenate([rows["lo_rows"], rows["up_rows"]])
        rows["soft_sign"] = np.concatenate([np.ones(rows["lo_rows"].size), -np.ones(rows["up_rows"].size)])
    b = rows["b0"].copy()
    n_soft, rate_g = rows["n_soft"], rows["rate_g"]
    b[:n_soft] -= rows["soft_sign"] * offsets[rows["soft_index"]]  # lo − offset; −(up − offset)
    if rate_g.size:  # stage 0: ±v_0 ≥ ±v⁻ − rate
        b[n_soft:n_soft + 2 * rate_g.size] += np.ravel(np.column_stack([v_prev[rate_g], -v_prev[rate_g]]))
    return b


class GramRows:
    """Rows of G = C H⁻¹ Cᵀ = C Mᵀ (symmetric) as `dual_active_set` reads them: each formed when
    first read (C M[p]: one product) and kept, up to GRAM_ROWS_KEPT (then the kept ones are let
    go; the rows a call reads that are not kept are formed in one product, M[rows] Cᵀ). A working set
    reads few rows, and steps that follow each other mostly the same ones. `full`: G itself, or True
    for G formed whole instead, by `form` or on first reading (`_one_sided_rows` asks for it up to GRAM_FULL_ROWS rows;
    at a 0.5-s horizon of 1-ms samples, 6541 rows, it would be 342 MB)."""

    def __init__(self, C: np.ndarray, M: np.ndarray, full=None):
        # `full`: G itself (a matrix), True (form it whole when first needed), or None/False (by rows)
        given = full is not None and not isinstance(full, bool)
        self.C, self.M, self.kept = C, M, {}
        self.whole, self.full = bool(full) if not given else True, full if given else None

    def form(self) -> None:
        """Form G whole now, when it is to be whole and is not yet."""
        if self.whole and self.full is None:
            self.full = self.M @ self.C.T

    def row(self, p: int) -> np.ndarray:
        self.form()
        if self.full is not None:
            return self.full[p]
        out = self.kept.get(p)
        if out is None:
            if len(self.kept) >= GRAM_ROWS_KEPT:
                self.kept.clear()
            out = self.kept[p] = self.C @ self.M[p]
        return out

    def rows(self, W) -> np.ndarray:
        self.form()
        if self.full is not None:
            return self.full[np.asarray(W, int)]
        # the rows not kept formed in one product: C read once for them all
        missing = list(dict.fromkeys(int(w) for w in W if int(w) not in self.kept))
        if missing:
            if len(self.kept) + len(missing) > GRAM_ROWS_KEPT:
                self.kept.clear()
                missing = list(dict.fromkeys(int(w) for w in W))
            self.kept.update(zip(missing, self.M[missing] @ self.C.T))
        return np.array([self.row(int(w)) for w in W]).reshape(len(W), self.C.shape[0])

    def block(self, W) -> np.ndarray:
        W = np.asarray(W, int)
        self.form()
        if self.full is not None:
            return self.full[np.ix_(W, W)]
        return self.rows(W)[:, W]


_dgesv, _dgetrs = lapack.dgesv, lapack.dgetrs  # LU solve and re-solve (np.linalg.solve: ≈ 20 µs a call, dgesv ≈ 7)
GRAM_FULL_ROWS = 3000  # G formed whole up to this many rows (72 MB)
GRAM_ROWS_KEPT = 512  # rows of G that `GramRows` keeps (512 × 2541 doubles at a 0.5-s horizon: 10 MB)


def dual_active_set(C: np.ndarray, M: np.ndarray, v_free: np.ndarray, b: np.ndarray, start=None,
                    max_iter: int = ACTIVE_SET_MAX_ITER, tol: float = ACTIVE_SET_TOL, G=None, values=None):
    """min ½vᵀHv + gᵀv subject to C v ≥ b (H positive definite, given by M = C H⁻¹ and the
    unconstrained minimiser v_free = −H⁻¹g) by the dual active-set method of Goldfarb & Idnani
    (1983): from a dual-feasible working set W (the minimiser with W's rows held as equalities and
    their multipliers λ ≥ 0; empty: v_free) it adds the most violated row, each step keeping the
    rows of W held and λ ≥ 0, dropping the row whose multiplier reaches zero first. Warm start:
    `start`, the rows of the previous step's W (shifted one stage), held and, while a multiplier
    is negative, those with negative ones dropped (each a Schur-complement solve, counted as an
    iteration). Each iteration solves (C_W H⁻¹ C_Wᵀ) of W's size. Returns (v, W, λ, iterations,
    status): "optimal" (every row within tol, λ ≥ 0, v recomputed from W: Hv + g = C_Wᵀλ),
    G = C H⁻¹ Cᵀ (optional: a `GramRows` kept across calls, or the matrix; else formed row by row),
    "infeasible" (a violated row no step can satisfy), "cap" (max_iter hit: a failed solve).
    `values` (optional): v ↦ C v by the rows' structure (`_one_sided_rows`)."""
    it, W, lam = 0, [], np.zeros(0)
    if not isinstance(G, GramRows):
        G = GramRows(C, M, G)

    # every row's value at the unconstrained minimiser (`values`: C v by the rows' structure, optional)
    free_rows = (C @ v_free if values is None else values(v_free)) - b

    def held(rows):  # the minimiser with `rows` held: (v, λ), or None if C_W H⁻¹ C_Wᵀ is singular
        if not rows:
            return v_free.copy(), np.zeros(0)
        rows = np.asarray(rows)
        gram = G.block(rows)
        c_w, m_w, b_w = C[rows], M[rows], b[rows]
        # (a NaN from a near-singular system fails every test below: the rows are dropped or the step fails)
        lu, piv, lam_w, info = _dgesv(gram, b_w - c_w @ v_free)
        if info:
            return None
        v_w = v_free + lam_w @ m_w
        # one step of iterative refinement on the held rows' residual: the held system can be
        # conditioned far beyond H_c (88 rows held of 90 forces: 1e-7 in v without it); the LU reused
        correction, info = _dgetrs(lu, piv, b_w - c_w @ v_w)
        return v_w + correction @ m_w, lam_w + correction

    v, fresh = v_free.copy(), True  # fresh: v and λ as `held` gives them (no step taken since)
    if start is not None and len(start):
        W = list(dict.fromkeys(int(i) for i in start))
        while W and it < max_iter:
            it += 1
            found = held(W)
            if found is None:
                W = []
                break
            v, lam = found
            if (lam >= 0).all():
                break
            W = [w for w, negative in zip(W, lam < 0) if not negative]
        if not W or lam.size != len(W):  # none held, or the cap came between a drop and its solve
            W, v, lam = [], v_free.copy(), np.zeros(0)
    # every row's value C v − b, kept up to date: with W held, C v = C v_free + G[:, W] λ (G symmetric:
    # its rows G[W], kept in rows_g); along a step C z = G[p] − r G[W]. v itself is not followed along
    # the steps: it is v_free + M_Wᵀλ, formed afresh from W where the steps end (`held`)
    rows_g = np.empty((len(v_free) + 1, C.shape[0]))
    gram = np.empty((len(v_free) + 1, len(v_free) + 1))  # G[W][:, W], kept with rows_g
    if W:
        rows_g[:len(W)] = G.rows(W)
        gram[:len(W), :len(W)] = rows_g[:len(W)][:, W]
    s = free_rows + lam @ rows_g[:len(W)] if W else free_rows.copy()
    while True:
        q = int(s.argmin())
        if s[q] >= -tol:  # optimal: W's v and λ afresh (no accumulated round-off), every row checked
            found = held(W) if not fresh else (v, lam)
            if found is None:
                return v, W, lam, it, "infeasible"
            v, lam = found
            scale = max(1.0, float(np.max(np.abs(lam), initial=0.0)))
            if np.any(lam < -tol * scale):  # round-off made a held row's multiplier negative: drop it, go on
                W = [w for w, negative in zip(W, lam < -tol * scale) if not negative]
                lam = lam[lam >= -tol * scale]
                found = held(W)
                if found is None:
                    return v, W, lam, it, "infeasible"
                v, lam = found
                rows_g[:len(W)] = G.rows(W)
                gram[:len(W), :len(W)] = rows_g[:len(W)][:, W]
            lam = np.maximum(lam, 0.0)
            # every row afresh from v itself: optimal, or go on where round-off hid a violation. (From λ,
            # C v_free + G_Wᵀλ, is cheaper but carries λ's round-off: on test_mpc's tight-stroke case
            # with rate rows it re-added the same rows until the iteration cap, 3 steps)
            s = (C @ v if values is None else values(v)) - b
            fresh = True
            if np.all(s >= -tol):
                return v, W, lam, it, "optimal"
            continue
        p = q
        lam_p, fresh = 0.0, False
        g_p = G.row(p)
        while True:
            it += 1
            if it > max_iter:
                return v, W, lam, it - 1, "cap"
            k = len(W)
            if k:
                # solved afresh each step (an inverse kept by rank-one updates drifted on 88 held rows of
                # 90), by LAPACK's dgesv itself (np.linalg.solve's checks cost more than the solve here);
                # W's block of G is kept beside rows_g, a row and column appended or deleted per step
                rr, info = _dgesv(gram[:k, :k], g_p[W])[2:]
                if info:
                    return v, W, lam, it, "infeasible"
                cz = g_p - rr @ rows_g[:k]
            else:
                rr = np.zeros(0)
                cz = g_p.copy()
            nz = float(cz[q])
            # beyond as many rows held as there are forces the primal cannot move (their span is the whole
            # space): a dual step only, whatever round-off leaves in cz (else W outgrew rows_g, sized n + 1:
            # IndexError). At k = n the step is taken as before (the shipped studies' numbers unchanged)
            t1 = -float(s[q]) / nz if nz > 1e-14 * float(g_p[p]) and k <= len(v_free) else np.inf
            t2, j = np.inf, -1
            if k:
                high, low = float(rr.max()), float(rr.min())
                if high > 1e-12 * max(1.0, -low):
                    blocking = (rr > 1e-12 * max(1.0, high, -low)).nonzero()[0]
                    if blocking.size:
                        ratios = lam[blocking] / rr[blocking]
                        jj = int(ratios.argmin())
                        j, t2 = int(blocking[jj]), float(ratios[jj])
            if not math.isfinite(t1) and not math.isfinite(t2):
                return v, W, lam, it, "infeasible"
            if t2 < t1:  # a held row's multiplier reaches zero first: drop it
                s += t2 * cz
                lam = lam - t2 * rr
                lam = np.concatenate((lam[:j], lam[j + 1:]))  # (np.delete, np.append: ≈ 10 µs a call more)
                lam_p += t2
                del W[j]
                rows_g[j:k - 1] = rows_g[j + 1:k]
                gram[j:k - 1, :k] = gram[j + 1:k, :k]
                gram[:k - 1, j:k - 1] = gram[:k - 1, j + 1:k]
                continue
            s += t1 * cz
            s[q] = 0.0
            lam = np.concatenate((lam - t1 * rr, (lam_p + t1,)))
            rows_g[k] = g_p
            gram[k, :k] = g_p[W]
            gram[:k, k] = rows_g[:k, p]
            gram[k, k] = g_p[p]
            W.append(p)
            break


def _active_set_step(law: MpcLaw, z: np.ndarray, r: np.ndarray, free):
    """The constrained step (a soft or rate row binds): the condensed QP with every slack zero by
    `dual_active_set` from the previous constrained step's working set shifted. Its answer is the
    full QP's optimum when it is "optimal" and, per slack, the multipliers of the soft rows that
    slack relaxes sum to at most ρ (then σ = 0 satisfies the slacks' KKT conditions: the exact
    penalty; the slacks' quadratic weight has zero gradient at 0). Returns (solution vector or
    None, status, iterations): status "optimal", "slack" (the hard problem infeasible or a slack's
    multipliers above ρ: the sparse QP solver takes the step), or "cap" (the iteration cap: a
    failed solve)."""
    c = law.qp.parts["condensed"]
    rows = law.qp.parts["rows"]
    b = _row_bounds(law, rows, free.offsets, z[law.model.n_z:])
    start = None
    if law._active_rows is not None:
        shifted = rows["shift"][law._active_rows]
        start = shifted[shifted >= 0]
    v, W, lam, iterations, status = dual_active_set(rows["C"], rows["M"], -c["H_inv"] @ free.g_c, b, start,
                                                   law.active_set_max_iter, G=rows["G"], values=rows["values"])
    law._active_rows = None
    if status == "cap":
        return None, "cap", iterations
    if status != "optimal":
        return None, "slack", iterations
    W = np.array(W, int)
    law._active_rows = W
    soft = W[rows["slack"][W] >= 0]
    if soft.size:
        load = np.bincount(rows["slack"][soft], weights=lam[rows["slack"][W] >= 0], minlength=rows["n_slack"])
        if np.max(load) > law.slack_penalty:
            return None, "slack", iterations
    return _full_solution(law, free, v), "optimal", iterations


def _shifted_sets(upper: np.ndarray, lower: np.ndarray) -> tuple:
    """Active sets one stage on (the plan's shift): stage k+1's as stage k's, the last repeated."""
    return tuple(np.concatenate([s[N_FORCE:], s[-N_FORCE:]]) for s in (upper, lower))


def box_qp(h_inv: np.ndarray, v_free: np.ndarray, c: float, max_iter: int = BOX_MAX_ITER, start=None):
    """min ½vᵀHv + gᵀv over −1 ≤ v ≤ 1 (H positive definite; given by H⁻¹ and the unconstrained
    minimiser v_free = −H⁻¹g) by the primal-dual active-set (semismooth Newton) method of
    Hintermüller, Ito & Kunisch (2002) (`_primal_dual`): from the active sets `start` = (upper,
    lower) (booleans; the previous step's, shifted) for BOX_WARM_ITER iterations, or without them
    from those of v_free for max_iter; c > 0 its set-prediction constant. Where the sets cycle
    (the method's known weakness off M-matrices) the primal active-set method
    (`_primal_active_set`), which lowers the objective at every step, finishes from the minimiser
    with the `start` sets held (else v_free) projected on the box. (Measured on the 10-s paper
    bumps: the warm sets settle in ≤ 10 iterations in 84 % of the box steps, 1–7 mostly; after they
    cycle, the cold start settled in only 17 % of the cases, so it is not tried.) Returns (v, μ)
    (Hv + g + μ = 0) only with a KKT certificate — every v within the box, μ ≥ 0 where v = 1,
    μ ≤ 0 where v = −1, μ = 0 elsewhere — else None."""
    v_free = np.asarray(v_free, float)
    sets, iterations = ((v_free > 1.0, v_free < -1.0), max_iter) if start is None else (start, BOX_WARM_ITER)
    found = _primal_dual(h_inv, v_free, c, sets, iterations)
    if found is not None:
        return found
    begin = v_free if start is None else _held(h_inv, v_free, *start)[0]
    return _primal_active_set(h_inv, v_free, np.clip(begin, -1.0, 1.0), 4 * v_free.size)


def _primal_dual(h_inv, v_free, c, sets, max_iter):
    """The primal-dual active-set iterations of `box_qp` from the sets (upper, lower). Each solves
    the problem with the predicted active set A held at its bounds b by its Schur complement,
    ν = (H⁻¹)_AA⁻¹ (v_free,A − b), v = v_free − (H⁻¹)_:A ν, μ = ν on A. (v, μ) with the KKT
    certificate once the sets settle; None if they do not in max_iter iterations."""
    upper, lower = sets[0].copy(), sets[1].copy()
    for _ in range(max_iter):
        v, mu = _held(h_inv, v_free, upper, lower)
        new_upper, new_lower = mu + c * (v - 1.0) > 0, mu + c * (v + 1.0) < 0
        if np.array_equal(new_upper, upper) and np.array_equal(new_lower, lower):
            if np.all(np.abs(v) <= 1.0) and np.all(mu[upper] >= 0) and np.all(mu[lower] <= 0):
                return v, mu
            return None
        upper, lower = new_upper, new_lower
    return None


def _held(h_inv, v_free, upper, lower):
    """The minimiser with the variables in `upper` held at 1 and in `lower` at −1, and the
    multipliers μ of those bounds (zero elsewhere): the Schur complement on H⁻¹."""
    active = upper | lower
    mu = np.zeros(v_free.size)
    if not active.any():
        return v_free.copy(), mu
    b = np.where(upper[active], 1.0, -1.0)
    nu = np.linalg.solve(h_inv[np.ix_(active, active)], v_free[active] - b)
    v = v_free - h_inv[:, active] @ nu
    v[active] = b
    mu[active] = nu
    return v, mu


def _primal_active_set(h_inv, v_free, v, max_iter):
    """The primal active-set method on the box from a feasible v: each iteration goes towards the
    minimiser with the working set W (the variables held at a bound, `_held`) as far as the box
    allows and holds the bound that blocks, or — at that minimiser — frees every bound whose
    multiplier has the wrong sign (the objective falls at every step), until none has: the KKT
    certificate of `box_qp`. (v, μ), or None after max_iter iterations."""
    upper, lower = v >= 1.0, v <= -1.0
    v = v.copy()
    for _ in range(max_iter):
        target, mu = _held(h_inv, v_free, upper, lower)
        step = target - v
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(step > 0, (1.0 - v) / step, np.where(step < 0, (-1.0 - v) / step, np.inf))
        ratio[upper | lower] = np.inf
        j = int(np.argmin(ratio))
        if ratio[j] < 1.0:  # a bound blocks: go to it, hold it
            v += ratio[j] * step
            v[j] = 1.0 if step[j] > 0 else -1.0
            upper[j], lower[j] = step[j] > 0, step[j] < 0
            continue
        v = target
        wrong = (upper & (mu < 0)) | (lower & (mu > 0))  # the bound pulls the wrong way
        if not wrong.any():
            return v, mu
        upper &= ~wrong
        lower &= ~wrong
    return None


def _solve(law: MpcLaw, z: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, str]:
    """One QP at extended state z (nx) and runway stages r (N × 12m): (solution vector, outcome).
    Outcomes: shortcut (no limit binds: `_shortcut`), box (a force bound binds, `box_qp`),
    active_set (a soft or rate row binds: `_active_set_step`, the condensed QP with a KKT and
    exact-penalty certificate), solved (the sparse QP solver: a slack is needed), failed (an
    iteration cap hit — the active-set method's or the QP solver's — or no finite iterate: the
    solution is not applied; MpcLaw.__call__ applies its fallback)."""
    qp = law.qp
    law._last_iterations, law._failure = 0, None
    if law.shortcut:
        free = _free_response(law, z, r)
        warm = law.active_set and law._active_rows is not None  # the last step bound a row: its set, no shortcut
        found = None if warm else _shortcut(law, z, r, free)
        if found is not None:
            law._active_rows = None
            return found[0], "box" if found[1] else "shortcut"
        if law.active_set:
            solution, status, law._last_iterations = _active_set_step(law, z, r, free)
            if status == "optimal":
                rows = law.qp.parts["rows"]
                W = law._active_rows
                if not np.any(W < rows["n_soft"] + rows["n_rate"]):  # no soft or rate row held: not binding
                    law._active_rows = None
                    return solution, "box" if W.size else "shortcut"
                return solution, "active_set"
            if status == "cap":
                law._failure = "active-set iteration cap"
                return np.full(qp.n_var, np.nan), "failed"
    solver = _slack_solver(law) if law.shortcut and law.active_set else qp.solver
    out = solver(**qp_arguments(law, z, r))
    stats = solver.stats()
    x = np.array(out["x"]).ravel()
    if not np.all(np.isfinite(x)) or not stats.get("success", False):
        # HPIPM at its iteration limit (status 1) included: a cap hit is a failed solve, its iterate not applied
        capped = qp.solver_name == "hpipm" and stats.get("return_status") == 1
        law._failure = f"{qp.solver_name} iteration cap" if capped else f"{qp.solver_name}: {stats.get('return_status')}"
        return x, "failed"
    return x, "solved"


def _slack_solver(law: MpcLaw) -> ca.Function:
    """The sparse QP's solver for the steps the condensed path leaves to it (a slack needed: the hard
    rows cannot all hold, or a slack's multipliers exceed ρ). HPIPM with its stationarity, dual and
    complementarity tolerances scaled by ρ (HPIPM_MPC_OPTIONS' 1e-10 × ρ; the primal one kept): the
    slack bounds' multipliers are of order ρ, and at the unscaled tolerances HPIPM stops at its
    iteration cap in every such step (the tight-stroke case: 67 of 67; at the scaled ones it
    converges in 19–46 iterations, its forces within 4e-8 of qpOASES's). Built once, when first
    needed; other solvers: the law's own QP solver."""
    qp = law.qp
    if qp.solver_name != "hpipm":
        return qp.solver
    if "slack_solver" not in qp.parts:
        c = qp.parts["conic"]
        scale = max(1.0, law.slack_penalty)
        tolerances = {key: HPIPM_MPC_OPTIONS[key] * scale for key in ("res_g_max", "res_d_max", "res_m_max")}
        opts = {**c["opts"], "hpipm": {**c["opts"]["hpipm"], **tolerances}}
        qp.parts["slack_solver"] = ca.conic("mpc_slack", "hpipm", {"h": c["h"], "a": c["a"]}, opts)
    return qp.parts["slack_solver"]


def _shifted(qp: MpcQP, solution: np.ndarray) -> np.ndarray:
    """The plan one stage on: stage k+1's variables as stage k's, the last stage repeated."""
    s = qp.stride
    out = solution.copy()
    out[:(qp.horizon - 1) * s] = solution[s:qp.horizon * s]
    out[qp.horizon * s:] = solution[qp.horizon * s:]
    return out


__all__ = ["DEFAULT_SLACK_PENALTY", "MODELS", "QP_SOLVERS", "TERMINALS", "MpcLaw", "MpcLimits", "MpcQP", "MpcWeights"]
