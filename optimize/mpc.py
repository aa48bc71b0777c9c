"""Model-predictive control of the active force (issue 12, item 1): one constrained QP per control
interval over a receding horizon, for the three gears at once, as a sampled law
(models.controllers.sampled.SampledLaw) the sampled simulator calls.

Prediction model: optimize.lqr.lifted_step — the forced plant (ideal force actuator: no valve lag
in the prediction) discretised exactly over the sample step Δt_s (optimize.bound.augmented_step:
matrix exponential, the runway as per-interval cubics), the force held over each control interval
Δt_c = m·Δt_s, the ISO 2631 weightings as filter states, the previous force as a state. Decision:
v_k = F_k/F_max per gear over the horizon k = 0 … N−1, and one slack per soft constraint and stage.

Cost (a sum over the horizon's samples; weights optimize.lqr.MpcWeights): the stage cost of
optimize.lqr (weighted accelerations, strut deflection, force, force rate), a terminal cost
z̃_Nᵀ P z̃_N with P the LQR's Riccati solution (`terminal="lqr"`, the default: with no active
constraint the MPC is then the LQR exactly, at any horizon) or none, and the exact L1 penalty
ρ·Σσ (+ a tiny quadratic SLACK_QUADRATIC·σ², for strict convexity) on the slacks.

Constraints: |F_g| ≤ F_max,g (box on v, hard); |F_k − F_{k−1}| ≤ Ḟ_max·Δt_c (hard; optional);
soft at every sample of the horizon after the current one: −compression ≤ strut_g ≤ extension
(− σ_g / + σ_g), total tyre force_g ≥ tyre_force_min − σ_{3+g}. The rows are scaled by the travel
and the static tyre load, so ρ is per unit of that scale. Soft constraints keep the QP feasible
whatever the state; a step whose applied stage has a slack above SLACK_ACTIVE is reported.

The QP is built once (its Hessian and constraint matrix do not change) through CasADi `conic`,
solver `hpipm` (stage structure passed, as optimize.bound), `osqp` or `qpoases` (the same sparse
QP); per call only the bounds (the current state, the previous force), the dynamics' runway drift,
the constraint offsets and the cost's linear term (the runway preview) change. The previous plan,
shifted one stage, is the warm start.

State: full-state feedback of the 12 plant states is assumed. The filter states (and the previous
force) are the law's own: at every call after the first, the filter part of the prediction the law
made one control interval earlier (with the force it applied and the runway it assumed then) is
kept and the plant part replaced by the measurement. With the true runway known over that interval
(`full` preview, or a flat runway) this is the filters run on the model's accelerations; otherwise
an estimate. The filters start from rest at `start`.

What not: no file I/O, no YAML, no study logic, no simulation; only models.* and optimize.* are
imported.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from activegear.models.controllers.sampled import PREVIEWS
from activegear.models.parameters import GEARS
from activegear.models.simulation import TimeGrid, input_cubics

from .bound import HPIPM_INF, N_PLANT, N_RUNWAY
from .lqr import N_FORCE, MpcWeights, lifted_step, lqr

QP_SOLVERS = ("hpipm", "osqp", "qpoases")
TERMINALS = ("lqr", "none")
N_SOFT = 6  # slacks per stage: strut per gear, tyre contact per gear
DEFAULT_SLACK_PENALTY = 1e4  # ρ: per unit of scaled violation (travel; static tyre load), cost units
SLACK_QUADRATIC = 1e-6  # the slacks' quadratic weight: strict convexity, negligible against ρ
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
    (m, > 0), the least total tyre force (N; 0: contact)."""

    force: tuple
    extension: tuple
    compression: tuple
    force_rate: tuple = (np.inf, np.inf, np.inf)
    tyre_force_min: float = 0.0

    def __post_init__(self):
        for name in ("force", "extension", "compression", "force_rate"):
            value = np.broadcast_to(np.asarray(getattr(self, name), float), (3,))
            if np.any(np.isnan(value)) or np.any(value <= 0):
                raise ValueError(f"limits.{name} must be > 0 per gear, got {value.tolist()}")
            if name != "force_rate" and not np.all(np.isfinite(value)):
                raise ValueError(f"limits.{name} must be finite, got {value.tolist()}")
            object.__setattr__(self, name, tuple(map(float, value)))

    @classmethod
    def of(cls, parameters, force, force_rate=np.inf, tyre_force_min: float = 0.0) -> "MpcLimits":
        """The limits of an aircraft (AircraftParameters: its strut travel) and force limits (N)."""
        travel = parameters.strut_travel()
        return cls(force, tuple(travel["extension"]), tuple(travel["compression"]), force_rate, tyre_force_min)


@dataclass
class MpcQP:
    """The built QP and its per-call data (see the module docstring); `stride` = nx + 3 + N_SOFT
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
                 solver_options: dict | None = None):
        began = time.perf_counter()
        if preview not in PREVIEWS:
            raise ValueError(f"preview must be one of {PREVIEWS}, got {preview!r}")
        if solver not in QP_SOLVERS:
            raise ValueError(f"solver must be one of {QP_SOLVERS}, got {solver!r}")
        if terminal not in TERMINALS:
            raise ValueError(f"terminal must be one of {TERMINALS}, got {terminal!r}")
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
        self.model = lifted_step(parameters, sample_dt, m, limits.force, coupling)
        self.anchor = lqr(self.model, weights)
        self.qp = _build(self, solver, solver_options)
        self.build_s = time.perf_counter() - began
        self.start(0.0, np.zeros(N_PLANT), None)

    # -- memory --------------------------------------------------------------------------------
    def start(self, t0, x0, parameters) -> None:
        self._z = None  # the predicted extended state at the next call (n_z), filters included
        self._v = np.zeros(N_FORCE)  # the applied force / F_max
        self._warm = None
        self.solve_s, self.slack_steps, self.failed, self.forces, self.times = [], [], [], [], []
        self.inaccurate = []
        self.plans = []
        self.keep_plans = getattr(self, "keep_plans", False)

    def state_estimate(self, x) -> np.ndarray:
        """The extended state z̃ = [x; filters; F⁻/F_max] the QP starts from (module docstring)."""
        z = np.zeros(self.model.n_z + N_FORCE)
        if self._z is not None:
            z[:self.model.n_z] = self._z
        z[:N_PLANT] = np.asarray(x, float)[:N_PLANT]
        z[self.model.n_z:] = self._v
        return z

    def runway_stages(self, t, preview) -> np.ndarray:
        """The runway cubics per stage (horizon × 12m) from the preview at t: the values the law may
        know at the horizon's sample times, fitted per sample interval as the simulator does."""
        n = self.horizon * self.m
        if preview is None or preview.kind == "none":
            measured = np.zeros(N_RUNWAY) if preview is None else np.asarray(preview.measured, float)[:N_RUNWAY]
            coeffs = np.zeros((4 * N_RUNWAY, n))
            coeffs[:N_RUNWAY] = measured[:, None]
        else:
            grid = TimeGrid(n * self.sample_dt, self.sample_dt)
            coeffs = input_cubics(grid, lambda tau: np.asarray(preview(t + tau), float)[:, :N_RUNWAY])
        return coeffs.T.reshape(self.horizon, self.m * 4 * N_RUNWAY)

    def __call__(self, t, x, preview) -> np.ndarray:
        z = self.state_estimate(x)
        r = self.runway_stages(t, preview)
        tic = time.perf_counter()
        solution, outcome = _solve(self, z, r)
        self.solve_s.append(time.perf_counter() - tic)
        qp = self.qp
        nx = qp.nx
        if outcome == "inaccurate":
            self.inaccurate.append(float(t))
        if outcome != "failed":
            v = solution[nx:nx + N_FORCE]
            slack = solution[nx + N_FORCE:qp.stride]
            self._warm = _shifted(qp, solution)
            if self.keep_plans:
                self.plans.append(solution.copy())
        else:  # fall back on the LQR force, clipped to the limits and the rate
            self.failed.append(float(t))
            v = np.clip(-self.anchor.K_scaled @ z, -1.0, 1.0)
            slack = np.zeros(N_SOFT)
            self._warm = None
        # the hard limits hold exactly on the applied force (the solver's tolerance, an inaccurate
        # iterate or the fallback aside): the box, then the rate about the previous force
        rate = self.qp.parts["rate"]
        v = np.clip(np.clip(v, -1.0, 1.0), self._v - rate, self._v + rate)
        if np.max(slack) > SLACK_ACTIVE:
            self.slack_steps.append({"t": float(t), "slack": dict(zip(_SOFT_NAMES, map(float, slack)))})
        model = self.model
        self._z = model.A @ z[:model.n_z] + model.B @ v + model.Br @ r[0] + model.e
        self._v = v.copy()
        force = model.force_limit * v
        self.forces.append(force.copy())
        self.times.append(float(t))
        return force

    def record(self) -> dict:
        """The run's controller record: type, control_interval (s), horizon, solver, preview,
        solve_ms {median, p95, max}, slack_active_steps (count, and the steps), failed_solves (the
        LQR force, clipped, applied instead), inaccurate_solves (HPIPM's iteration limit: its last
        iterate applied)."""
        ms = 1e3 * np.asarray(self.solve_s) if self.solve_s else np.full(1, np.nan)
        return {"type": "mpc", "control_interval": self.control_dt, "horizon": self.horizon,
                "horizon_s": self.horizon * self.control_dt, "solver": self.solver_name, "preview": self.preview,
                "solve_ms": {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)),
                             "max": float(np.max(ms))},
                "slack_active_steps": len(self.slack_steps), "slack_steps": list(self.slack_steps),
                "failed_solves": len(self.failed), "inaccurate_solves": len(self.inaccurate), "build_s": self.build_s}

    def describe(self) -> dict:
        return {"type": "mpc", "control_dt_s": self.control_dt, "horizon": self.horizon, "preview": self.preview,
                "solver": self.solver_name, "terminal": self.terminal}


_SOFT_NAMES = tuple(f"strut_{g}" for g in GEARS) + tuple(f"tyre_{g}" for g in GEARS)


def _build(law: MpcLaw, solver: str, options: dict | None) -> MpcQP:
    """The QP's constant matrices and the maps of its per-call data; the conic Function."""
    began = time.perf_counter()
    model, weights, limits, N = law.model, law.weights, law.limits, law.horizon
    cost = law.anchor.cost
    n_z, m = model.n_z, model.m
    nx = n_z + N_FORCE
    nu = N_FORCE + N_SOFT
    stride = nx + nu
    n_var = N * stride + nx
    w = weights.output_weights()

    # stage Hessian (½ξᵀHξ): 2·[[Q N 0]; [Nᵀ R 0]; [0 0 εI]]
    hs = np.zeros((stride, stride))
    hs[:nx, :nx] = 2 * cost["Q"]
    hs[:nx, nx:nx + N_FORCE] = 2 * cost["N"]
    hs[nx:nx + N_FORCE, :nx] = 2 * cost["N"].T
    hs[nx:nx + N_FORCE, nx:nx + N_FORCE] = 2 * cost["R"]
    hs[nx + N_FORCE:, nx + N_FORCE:] = 2 * SLACK_QUADRATIC * np.eye(N_SOFT)
    terminal = 2 * law.anchor.P if law.terminal == "lqr" else np.zeros((nx, nx))
    blocks = [hs] * N + [terminal]
    offs = [k * stride for k in range(N)] + [N * stride]
    rows, cols, vals = [], [], []
    for off, blk in zip(offs, blocks):
        bi, bj = np.nonzero(np.ones_like(blk, dtype=bool))
        rows.append(off + bi), cols.append(off + bj), vals.append(0.5 * (blk + blk.T)[bi, bj])
    hess = ca.DM.triplet(np.concatenate(rows).tolist(), np.concatenate(cols).tolist(), ca.DM(np.concatenate(vals)),
                         n_var, n_var)

    # the linear cost term per stage from the runway: g = 2 Σ_i [G_i, 0, H_i]ᵀ W (J_i r + c_i)
    gz_r = 2 * sum(model.G[i].T @ (w[:, None] * model.J[i]) for i in range(m))
    gv_r = 2 * sum(model.H[i].T @ (w[:, None] * model.J[i]) for i in range(m))
    gz_c = 2 * sum(model.G[i].T @ (w * model.c[i]) for i in range(m))
    gv_c = 2 * sum(model.H[i].T @ (w * model.c[i]) for i in range(m))

    # constraint rows
    ext, comp = np.asarray(limits.extension), np.asarray(limits.compression)
    travel = np.maximum(ext, comp)
    tyre_scale = np.abs(model.c[0, 6:9])  # the static tyre load per gear (N)
    tyre_scale = np.where(tyre_scale > 0, tyre_scale, 1.0)
    rate = np.asarray(limits.force_rate) * law.control_dt / model.force_limit  # in units of v per interval
    has_rate = np.isfinite(rate)
    positions = [list(range(1, m)) if k == 0 else list(range(m)) for k in range(N)]
    dyn = np.hstack([cost["A"], cost["B"], np.zeros((nx, N_SOFT))])
    di, dj = np.nonzero(dyn)
    a_rows, a_cols, a_vals, ng = [], [], [], []
    row = 0
    for k in range(N):
        off = k * stride
        a_rows += [row + di, row + np.arange(nx)]
        a_cols += [off + dj, off + stride + np.arange(nx)]
        a_vals += [dyn[di, dj], -np.ones(nx)]
        row += nx
        count = 0
        for i in positions[k]:
            for g in range(3):
                base = np.zeros(stride)
                base[:n_z] = model.G[i][3 + g] / travel[g]
                base[nx:nx + N_FORCE] = model.H[i][3 + g] / travel[g]
                for sign in (+1.0, -1.0):  # lower row: y + σ ≥ lo; upper row: y − σ ≤ hi
                    vec = base.copy()
                    vec[nx + N_FORCE + g] = sign
                    nz = np.flatnonzero(vec)
                    a_rows.append(row + np.zeros(nz.size, int)), a_cols.append(off + nz), a_vals.append(vec[nz])
                    row += 1
                    count += 1
            for g in range(3):
                vec = np.zeros(stride)
                vec[:n_z] = model.G[i][6 + g] / tyre_scale[g]
                vec[nx:nx + N_FORCE] = model.H[i][6 + g] / tyre_scale[g]
                vec[nx + N_FORCE + 3 + g] = 1.0
                nz = np.flatnonzero(vec)
                a_rows.append(row + np.zeros(nz.size, int)), a_cols.append(off + nz), a_vals.append(vec[nz])
                row += 1
                count += 1
        for g in np.flatnonzero(has_rate):  # v_g − v⁻_g
            a_rows.append(np.array([row, row])), a_cols.append(off + np.array([nx + g, n_z + g]))
            a_vals.append(np.array([1.0, -1.0]))
            row += 1
            count += 1
        ng.append(count)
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
    parts = {"gz_r": gz_r, "gv_r": gv_r, "gz_c": gz_c, "gv_c": gv_c, "travel": travel, "tyre_scale": tyre_scale,
             "rate": rate, "has_rate": has_rate, "ext": ext, "comp": comp}
    return MpcQP(f, solver, N, nx, stride, n_var, hess, amat, ng, positions, parts, time.perf_counter() - began)


def qp_arguments(law: MpcLaw, z: np.ndarray, r: np.ndarray) -> dict:
    """The conic call's arguments {h, a, g, lbx, ubx, lba, uba} (and x0, the warm start) of the QP
    at extended state z (nx) and runway stages r (N × 12m)."""
    qp, model, limits = law.qp, law.model, law.limits
    N, nx, stride, m, n_z = qp.horizon, qp.nx, qp.stride, model.m, model.n_z
    p = qp.parts
    g = np.zeros(qp.n_var)
    gz = p["gz_r"] @ r.T + p["gz_c"][:, None]  # n_z × N
    gv = p["gv_r"] @ r.T + p["gv_c"][:, None]
    lbx = np.full(qp.n_var, -np.inf)
    ubx = np.full(qp.n_var, np.inf)
    lbx[:nx] = ubx[:nx] = z
    drift = model.Br @ r.T + model.e[:, None]  # n_z × N
    lba, uba = [], []
    for k in range(N):
        off = k * stride
        g[off:off + n_z] = gz[:, k]
        g[off + nx:off + nx + N_FORCE] = gv[:, k]
        g[off + nx + N_FORCE:off + stride] = law.slack_penalty
        lbx[off + nx:off + nx + N_FORCE] = -1.0
        ubx[off + nx:off + nx + N_FORCE] = 1.0
        lbx[off + nx + N_FORCE:off + stride] = 0.0
        d = np.concatenate([-drift[:, k], np.zeros(N_FORCE)])
        lba.append(d), uba.append(d)
        for i in qp.constraint_positions[k]:
            h = model.J[i] @ r[k] + model.c[i]
            for gi in range(3):
                y = h[3 + gi] / p["travel"][gi]
                lba += [np.array([-p["comp"][gi] / p["travel"][gi] - y]), np.array([-np.inf])]
                uba += [np.array([np.inf]), np.array([p["ext"][gi] / p["travel"][gi] - y])]
            y = h[6:9] / p["tyre_scale"]
            lba.append(limits.tyre_force_min / p["tyre_scale"] - y)
            uba.append(np.full(3, np.inf))
        lba.append(-p["rate"][p["has_rate"]])
        uba.append(p["rate"][p["has_rate"]])
    args = {"h": qp.H, "a": qp.A, "g": g, "lbx": lbx, "ubx": ubx, "lba": np.concatenate(lba),
            "uba": np.concatenate(uba)}
    if law._warm is not None:
        args["x0"] = law._warm
        args["x0"][:nx] = z
    return args


def _solve(law: MpcLaw, z: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, str]:
    """One QP at extended state z (nx) and runway stages r (N × 12m): (solution vector, outcome:
    solved | inaccurate | failed)."""
    qp = law.qp
    out = qp.solver(**qp_arguments(law, z, r))
    stats = qp.solver.stats()
    x = np.array(out["x"]).ravel()
    if not np.all(np.isfinite(x)):
        return x, "failed"
    if stats.get("success", False):
        return x, "solved"
    # HPIPM at its iteration limit (status 1) with a finite iterate: taken, and counted as inaccurate
    # (with an active slack its multipliers are of order ρ, and the absolute stationarity tolerance
    # is then beyond reach, though the iterate no longer moves)
    return x, "inaccurate" if qp.solver_name == "hpipm" and stats.get("return_status") == 1 else "failed"


def _shifted(qp: MpcQP, solution: np.ndarray) -> np.ndarray:
    """The plan one stage on: stage k+1's variables as stage k's, the last stage repeated."""
    s = qp.stride
    out = solution.copy()
    out[:(qp.horizon - 1) * s] = solution[s:qp.horizon * s]
    out[qp.horizon * s:] = solution[qp.horizon * s:]
    return out


__all__ = ["DEFAULT_SLACK_PENALTY", "QP_SOLVERS", "TERMINALS", "MpcLaw", "MpcLimits", "MpcQP", "MpcWeights"]
