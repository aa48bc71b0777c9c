"""The optimal-control bound: the force history per gear (nose, left, right) that minimises a
quadratic comfort objective over the whole record, with full knowledge of the runway, subject to the
force, stroke and tyre-contact limits — one convex QP on the linear plant (issue 11, item 3).

Transcription (exact, no step to choose). The plant is `forced_plant_system` (the aircraft with the
three actuator forces as inputs; linear). Over each output interval Δt its discrete map, cubic
runway input included, is models.exact's (`affine_terms`, `discrete_matrices`); a force held over
the interval is the cubic with c0 = F only, so its columns are the zero-order hold ∫ e^{Aτ} B_F dτ.
The decision is the force per control interval Δt_c = m·Δt (held over m output intervals), scaled
by the force limit (u = F / F_max, order one). The ISO 2631 weightings are filter states run on the
output sequence (models.comfort.state_space, equal to weight_signal): the augmented state
z = [x (12 plant states); s (Wk on bounce_acc, We on pitch_acc, We on roll_acc)] steps as

    z_{k+1} = Ā z_k + B̄_F F_k + B̄_r r_k + ē,      o_k = C̄ z_k + D̄_F F_k + D̄_r r_k + ō,

r_k the runway cubic of interval k, o_k the outputs the QP uses (the weighted accelerations, the
strut deflections, the total tyre forces). One control interval is one stage of an optimal-control
QP: stage state z at its first sample, stage control u; every sample of the stage (m of them, the
last stage also the record's final sample, whose held input is the last force as in the
simulator) is a linear function of (z, u) — stage cost and stage constraints — and the stage's end
state another. That stage structure is what HPIPM solves by a Riccati recursion; the same matrices,
assembled as one sparse QP, go to OSQP (benchmarks/bench_bound.py measures both; docs/optimal_control.md).

Objective, a mean over the record's N + 1 output samples (what models.comfort reports):

    J = w_z·(k_z a_wz)² + w_θ·(k_θ a_wθ)² + w_φ·(k_φ a_wφ)²  +  w_s·Σ_g mean(s_g²)  +  w_F·Σ_g mean((F_g/F_max,g)²)

a_w the weighted RMS, k the seated factors (SEATED_FACTORS: 1, 0.40 m/rad, 0.63 m/rad): with w = 1
on the three axes the first three terms are the point vibration total a_v², in (m/s²)². w_s in
(m/s²)²/m², w_F in (m/s²)² at full force. w_F > 0 is required: it makes the QP strictly convex in
the forces (three forces, and the accelerations weight fewer directions than that at some
frequencies); its default 1e-6 (m/s²)² at full force changes the bound by ≤ 1e-6 (m/s²)² (stated in
every result as its own term). `objective_terms` scores any simulated record by the same formula from
its columns — the bound's CVODES re-simulation and every controller alike.

Constraints at every output sample: −(stroke − N/ks) ≤ s_g ≤ N/ks (models.stability.stroke_check:
the strut tops out at its static compression and bottoms out at the rest of its stroke), total
tyre force ≥ 0 (contact; the plant's `tyre_force_*`), and |F_g| ≤ F_max,g on every held force.

Exact objective (cost="exact", issue 20 item 4): the same QP with the state of optimize.exact_cost
(the analogue filters) and the objective J = (∫₀ᵀ cost dt + tail)/T, the integral exact over every
held interval (Van Loan) and the tail the free response's cost after the record (a Lyapunov
equation), instead of the mean over the 1-ms samples; `predicted_objective` reports J_record and
the tail's share.

What not: no file I/O, no YAML, no study logic; only models.* and optimize.exact_cost are imported. The plant is used as
models builds it (never rebuilt here).
"""
from __future__ import annotations

import json
import threading
import time
from collections import OrderedDict
from concurrent.futures import Future
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from activegear.models import comfort as C
from activegear.models.analysis import percent_change
from activegear.models.controllers.sampled import forced_plant_system
from activegear.models.exact import affine_terms, discrete_matrices
from activegear.models.metrics import rms
from activegear.models.parameters import GEARS
from activegear.models.sampled_simulation import control_steps, simulate_sampled
from activegear.models.simulation import TimeGrid, input_cubics

from . import exact_cost as X
from . import records as R

# The three comfort axes: (weight key, ISO weighting, plant output column, seated factor).
AXES = (("bounce", "Wk", "bounce_acc", C.SEATED_FACTORS["z"]),
        ("pitch", "We", "pitch_acc", C.SEATED_FACTORS["pitch"]),
        ("roll", "We", "roll_acc", C.SEATED_FACTORS["roll"]))
N_PLANT = 12
N_RUNWAY = 3
DEFAULT_FORCE_WEIGHT = 1e-6  # (m/s²)² at full force: small, and > 0 so the QP is strictly convex
SOLVERS = ("hpipm", "osqp")
# The QP's objective: "exact" (issue 20, item 4: the integral of the continuous cost over every held
# interval with the analogue ISO filters, plus the tail of the free response after the record, from
# optimize.exact_cost), or "sampled" (the mean over the N + 1 output samples of the digital filters'
# outputs, what `objective_terms` scores from a record's columns; the MPC's cost).
COSTS = ("exact", "sampled")
# HPIPM's residual tolerances on the QP scaled as below (objective a sum over samples, of order
# N·a_v² ≈ 1e2–1e3; forces order one): 1e-10 makes the KKT residuals negligible against the 1e-6
# agreement the re-simulation is held to. 'robust' mode; 200 iterations (the bump case takes ~20).
HPIPM_OPTIONS = {"mode": "robust", "iter_max": 200, "res_g_max": 1e-10, "res_b_max": 1e-10, "res_d_max": 1e-10,
                 "res_m_max": 1e-10}
# OSQP is first order: its default 1e-3 tolerances are far from a KKT check; tight ones and polish.
OSQP_OPTIONS = {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iter": 200000, "polish": True, "verbose": False}
# Control intervals per QP stage (partial condensing): fewer, larger stages. Measured
# (benchmarks/bench_bound.py): CasADi's HPIPM interface builds its block pattern in a time that
# grows faster than the stage count (4.4 s for 200 stages, 22 s for 400), so stages of 20 intervals.
STAGE_INTERVALS = 20
# Constraint generation (`solve`): round 1 takes the rows within this fraction of their row scale
# of the limit on the force-free response; a row is violated beyond ROW_TOLERANCE of its scale
# (1e-9 m of a 0.2 m travel, 1e-4 N of a 1e5 N tyre load: the model's round-off, not a tolerance
# on the physics).
SCREEN_FRACTION = 0.1
# CasADi boxes every QP state, an infinite bound replaced by `inf` (default 1e8): at 1e8 the
# complementarity residual never met the tolerance (200 iterations); the states here stay below 10
# (m, m/s, filter states in m/s²), so 1e3 is never active and HPIPM converges in 15–26 iterations.
HPIPM_INF = 1e3
ROW_TOLERANCE = 1e-9
MAX_ROUNDS = 8


@dataclass(frozen=True)
class Weights:
    """Weights of the objective (module docstring): bounce, pitch, roll on (k·a_w)² (dimensionless);
    strut in (m/s²)² per m² of mean square strut deflection, per gear; force in (m/s²)² per unit
    of mean (F/F_max)², per gear (> 0)."""

    bounce: float = 1.0
    pitch: float = 1.0
    roll: float = 1.0
    strut: float = 0.0
    force: float = DEFAULT_FORCE_WEIGHT

    def __post_init__(self):
        values = (self.bounce, self.pitch, self.roll, self.strut, self.force)
        if any(not np.isfinite(v) or v < 0 for v in values):
            raise ValueError(f"weights must be finite and ≥ 0, got {self}")
        if self.bounce + self.pitch + self.roll + self.strut == 0:
            raise ValueError("at least one of the bounce, pitch, roll and strut weights must be > 0")
        if self.force <= 0:
            raise ValueError("the force weight must be > 0 (it makes the QP strictly convex)")


@dataclass(frozen=True)
class Limits:
    """Per gear (nose, left, right): force limit F_max (N, > 0), strut extension and compression
    travel from static (m, > 0; models.parameters.AircraftParameters.strut_travel), and the least
    total tyre force (N; 0: contact)."""

    force: tuple
    extension: tuple
    compression: tuple
    tyre_force_min: float = 0.0

    @classmethod
    def of(cls, force, parameters, tyre_force_min: float = 0.0) -> "Limits":
        """The limits for an aircraft (AircraftParameters) and force limits (N per gear)."""
        travel = parameters.strut_travel()
        return cls(tuple(map(float, np.broadcast_to(force, 3))), tuple(map(float, travel["extension"])),
                   tuple(map(float, travel["compression"])), float(tyre_force_min))


def objective_terms(columns, output_dt: float, weights: Weights, force_limit) -> dict:
    """The objective of one record from its columns (bounce_acc, pitch_acc, roll_acc, strut_*,
    force_* over the N + 1 output samples; `columns[name]` arrays), every term by models.comfort's
    weighting and mean square: {"total", "terms": {bounce, pitch, roll, strut, force}, "unit"}.
    What the QP minimises, evaluated the same way for any simulated record (objective_score's
    record as its plain dict)."""
    return objective_score(columns, output_dt, weights, force_limit).to_dict()


def objective_score(columns, output_dt: float, weights: Weights, force_limit) -> R.BoundScore:
    """objective_terms as its typed record (optimize.records.BoundScore, J and its terms in (m/s²)²)."""
    terms = {}
    for key, name, column, factor in AXES:
        a_w = C.weight_signal(name, np.asarray(columns[column], float), output_dt)
        terms[key] = getattr(weights, key) * (factor * C.weighted_rms(a_w)) ** 2
    terms["strut"] = weights.strut * sum(float(np.mean(np.square(columns[f"strut_{g}"]))) for g in GEARS)
    limit = np.broadcast_to(np.asarray(force_limit, float), 3)
    terms["force"] = weights.force * sum(float(np.mean(np.square(np.asarray(columns[f"force_{g}"]) / limit[i])))
                                         for i, g in enumerate(GEARS))
    return R.BoundScore(float(sum(terms.values())), R.ObjectiveTerms(**{k: float(v) for k, v in terms.items()}),
                        R.J_UNIT)


# The ISO 2631 values every case and the bound are compared in (models.comfort.comfort_metrics):
# (axis of its record, key stem, unit). a_v is the point vibration total value, an RMS like the
# others; J (a mean square, (m/s²)²) is carried beside them, never as their reduction.
COMFORT_VALUES = (("a_v", "a_v_m_s2", "m/s²"), ("z", "a_w_z_m_s2", "m/s²"), ("pitch", "a_w_pitch_rad_s2", "rad/s²"),
                  ("roll", "a_w_roll_rad_s2", "rad/s²"))


def record_comfort(t, columns) -> dict:
    """models.comfort.comfort_metrics of a record (the bound's re-simulation where no case metrics
    carry it): bounce_acc, pitch_acc, roll_acc columns on the uniform grid t (s)."""
    return C.comfort_metrics(t, columns["bounce_acc"], columns["pitch_acc"], columns["roll_acc"])


def record_motion(columns) -> dict:
    """What the ISO weightings hardly see, beside them (issue 20 item 5: a controller that buys J
    with quasi-static motion shows here): the unweighted pitch acceleration's RMS (rad/s²) and the
    largest strut deflection RMS over the gears (m, about static)."""
    return {"pitch_acc_rms_rad_s2": rms(np.asarray(columns["pitch_acc"], float)),
            "strut_rms_max_m": max(rms(np.asarray(columns[f"strut_{g}"], float)) for g in GEARS)}


def comfort_comparison(comforts: dict, objective: dict, reference: str, motions: dict | None = None) -> dict:
    """Every case and the bound in the ISO 2631 units users compare: per case (comforts: name ->
    models.comfort.comfort_metrics record; objective: name -> J) a_v (m/s²), a_w,z (m/s²), a_w,pitch
    and a_w,roll (rad/s²), each with its change against `reference` in %, and J beside them as the
    mean square it is ((m/s²)², its change labelled so). With a case named 'bound': the bound's a_v
    reduction against the reference and the share of it each case reaches (in a_v)."""
    values = {name: {"a_v": float(c["total"]["a_v"]), **{axis: float(c["axes"][axis]["a_w"]) for axis in ("z", "pitch", "roll")}}
              for name, c in comforts.items()}
    ref = values[reference]
    out = {}
    for name, v in values.items():
        row = {}
        for axis, key, _ in COMFORT_VALUES:
            stem = "a_v" if axis == "a_v" else f"a_w_{axis}"
            row[key] = v[axis]
            row[f"{stem}_change_pct"] = percent_change(v[axis], ref[axis])
        j = objective.get(name)
        row["J_mean_square_m2_s4"] = None if j is None else float(j)
        row["J_mean_square_change_pct"] = percent_change(j, objective.get(reference))
        if motions and name in motions and reference in motions:
            for key, value in motions[name].items():
                row[key] = value
                row[f"{key}_change_pct"] = percent_change(value, motions[reference][key])
        out[name] = row
    result = {"reference_case": reference, "units": {key: unit for _, key, unit in COMFORT_VALUES}
              | {"J_mean_square_m2_s4": "(m/s²)²", "pitch_acc_rms_rad_s2": "rad/s²", "strut_rms_max_m": "m"},
              "cases": out}
    if "bound" in out:
        base, best = ref["a_v"], out["bound"]["a_v_m_s2"]
        result["bound_a_v_change_pct"] = out["bound"]["a_v_change_pct"]
        result["share_of_bound_a_v_reduction"] = {
            name: ((base - row["a_v_m_s2"]) / (base - best) if base > best else None)
            for name, row in out.items() if name != "bound"}
    return result


def augmented_step(parameters, output_dt: float, coupling: str = "consistent") -> dict:
    """The augmented per-output-interval map of the module docstring, as arrays: Ā (n_z × n_z),
    B̄_F (n_z × 3), B̄_r (n_z × 12, on the runway cubic c0..c3 of nose/left/right), ē; and for the
    output rows `OUTPUT_ROWS` (weighted bounce/pitch/roll acceleration, strut ×3, tyre force ×3)
    C̄, D̄_F, D̄_r (on [value, rate·Δt, 0, 0] of the runway at the sample: see `sample_inputs`), ō."""
    system = forced_plant_system(coupling)
    terms = affine_terms(system, parameters)
    d = discrete_matrices(terms, output_dt)
    m = system.n_inputs  # 6: runway (3), force (3)
    c_y, d_y, dr_y, y0 = terms["C"], terms["D"], terms["D_wdot"], terms["y0"]

    def out_rows(rows):
        """(C, D_F, D_r, y0) of plant output rows: D_r acts on r = [c0, c1, c2, c3] of the runway,
        where the value at s = 0 is c0 and the rate c1/Δt."""
        return c_y[rows], d_y[rows][:, N_RUNWAY:], runway_feedthrough(d_y, dr_y, rows, output_dt), y0[rows]

    return with_filters(d["A_d"], d["E"][:, [N_RUNWAY + i for i in range(3)]],
                        d["E"][:, [j * m + i for j in range(4) for i in range(N_RUNWAY)]], d["e0"], out_rows,
                        list(system.output_names), output_dt)


def runway_feedthrough(d_y: np.ndarray, dr_y: np.ndarray, rows, output_dt: float) -> np.ndarray:
    """D_r of output rows on r = [c0, c1, c2, c3] of the runway (value c0, rate c1/Δt at s = 0)."""
    d_r = np.zeros((len(rows), 4 * N_RUNWAY))
    d_r[:, :N_RUNWAY] = d_y[rows, :N_RUNWAY]
    d_r[:, N_RUNWAY:2 * N_RUNWAY] = dr_y[rows, :N_RUNWAY] / output_dt
    return d_r


def with_filters(a_plant, b_force, b_runway, e_plant, out_rows, names: list, output_dt: float) -> dict:
    """The discrete plant part (its first n_p states: x, and any states of its own such as a force
    lag) augmented with the ISO 2631 weighting filters driven by its acceleration outputs, in the
    keys of `augmented_step`. out_rows(rows) -> (C on the n_p states, D_F, D_r, y0) of output rows;
    names: the plant's output names."""
    n_p = a_plant.shape[0]
    acc = [names.index(column) for _, _, column, _ in AXES]
    filters = [C.state_space(name, output_dt) for _, name, _, _ in AXES]
    n_f = sum(f[0].shape[0] for f in filters)
    n_z = n_p + n_f
    a, b_f = np.zeros((n_z, n_z)), np.zeros((n_z, 3))
    b_r, e = np.zeros((n_z, 4 * N_RUNWAY)), np.zeros(n_z)
    a[:n_p, :n_p], b_f[:n_p], b_r[:n_p], e[:n_p] = a_plant, b_force, b_runway, e_plant
    ca_, da_f, da_r, y0_a = out_rows(acc)
    weighted = {"C": np.zeros((3, n_z)), "D_F": np.zeros((3, 3)), "D_r": np.zeros((3, 4 * N_RUNWAY)), "o": np.zeros(3)}
    at = n_p
    for i, (fa, fb, fc, fd) in enumerate(filters):
        sl = slice(at, at + fa.shape[0])
        # s_{k+1} = A_f s_k + B_f y_k, with y_k = C x_k + D_F F + D_r r + y0 the unweighted acceleration
        a[sl, sl] = fa
        a[sl, :n_p] = fb @ ca_[i:i + 1]
        b_f[sl] = fb @ da_f[i:i + 1]
        b_r[sl] = fb @ da_r[i:i + 1]
        e[sl] = fb[:, 0] * y0_a[i]
        # a_w,k = C_f s_k + D_f y_k
        weighted["C"][i, sl] = fc[0]
        weighted["C"][i, :n_p] = fd[0, 0] * ca_[i]
        weighted["D_F"][i] = fd[0, 0] * da_f[i]
        weighted["D_r"][i] = fd[0, 0] * da_r[i]
        weighted["o"][i] = fd[0, 0] * y0_a[i]
        at += fa.shape[0]
    rows = [weighted]
    for group in ([names.index(f"strut_{g}") for g in GEARS], [names.index(f"tyre_force_{g}") for g in GEARS]):
        c_g, df_g, dr_g, y_g = out_rows(group)
        pad = np.zeros((len(group), n_z))
        pad[:, :n_p] = c_g
        rows.append({"C": pad, "D_F": df_g, "D_r": dr_g, "o": y_g})
    return {"A": a, "B_F": b_f, "B_r": b_r, "e": e, "n_z": n_z, "n_filter": n_f,
            "C": np.vstack([r["C"] for r in rows]), "D_F": np.vstack([r["D_F"] for r in rows]),
            "D_r": np.vstack([r["D_r"] for r in rows]), "o": np.concatenate([r["o"] for r in rows])}


OUTPUT_ROWS = ("a_w_bounce", "a_w_pitch", "a_w_roll", *(f"strut_{g}" for g in GEARS),
               *(f"tyre_force_{g}" for g in GEARS))


def sample_inputs(coeffs: np.ndarray) -> np.ndarray:
    """The runway input r_k (12 × N+1) the outputs see at each sample: the interval's cubic
    (c0..c3) for k < N; at the final sample the last cubic re-expanded at s = 1 (value, s-rate),
    as models.exact.step_inputs does."""
    c = np.asarray(coeffs, float).reshape(4, N_RUNWAY, -1)
    n = c.shape[2]
    out = np.zeros((4 * N_RUNWAY, n + 1))
    out[:, :n] = coeffs
    out[:N_RUNWAY, n] = c[:, :, -1].sum(axis=0)
    out[N_RUNWAY:2 * N_RUNWAY, n] = c[1, :, -1] + 2 * c[2, :, -1] + 3 * c[3, :, -1]
    return out


@dataclass
class BoundQP:
    """One transcribed problem. Variables stage by stage [z_0, u_0, z_1, u_1, …, z_S]: a stage is
    `stage_intervals` control intervals (its u: their forces / F_max, 3 per interval), its state z
    the augmented state at its first sample. The cost (H, g, constant) is fixed; the constraint rows
    at the samples in a mask are assembled by `constraint_matrix`. `scale`: QP objective = scale·J."""

    grid: TimeGrid
    control_steps: int
    n_intervals: int
    stage_intervals: int
    n_stages: int
    n_z: int
    H: ca.DM
    g: np.ndarray
    constant: float
    scale: float
    force_limit: np.ndarray
    sample_G: list = field(repr=False)  # per position i in a stage (0 … M): o_i = G_i z + H_i u + h_k
    sample_H: list = field(repr=False)
    sample_h: np.ndarray = field(repr=False)  # n_o × (N + 1)
    dynamics: tuple = field(repr=False)  # (P_M, Q_M, drift n_z × S)
    step: dict = field(repr=False)
    runway: np.ndarray = field(repr=False)  # r_k, 12 × (N + 1)
    z0: np.ndarray = field(repr=False)
    weights: Weights = Weights()
    limits: Limits | None = None
    build_s: float = 0.0
    exact: dict | None = field(default=None, repr=False)  # {model, cost, tail} of optimize.exact_cost, cost="exact"

    @property
    def stride(self) -> int:
        return self.n_z + 3 * self.stage_intervals

    @property
    def n_variables(self) -> int:
        return int(self.g.size)

    def forces_of(self, solution: np.ndarray) -> np.ndarray:
        """The forces (N; n_intervals × 3, nose/left/right) in a solution vector."""
        s, p = self.stride, self.stage_intervals
        u = np.concatenate([solution[j * s + self.n_z:(j + 1) * s] for j in range(self.n_stages)])
        return u.reshape(self.n_stages * p, 3) * self.force_limit[None, :]

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lbx, ubx): z_0 fixed (the plant at x0, the filters at rest), |u| ≤ 1, the rest free."""
        lbx = np.full(self.n_variables, -np.inf)
        ubx = np.full(self.n_variables, np.inf)
        lbx[:self.n_z] = ubx[:self.n_z] = self.z0
        for j in range(self.n_stages):
            lbx[j * self.stride + self.n_z:(j + 1) * self.stride] = -1.0
            ubx[j * self.stride + self.n_z:(j + 1) * self.stride] = 1.0
        return lbx, ubx

    def constraint_limits(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lower, upper, row scale) of the 6 constraint outputs (strut ×3 in m, tyre force ×3 in N)."""
        lim = self.limits
        lower = np.concatenate([-np.asarray(lim.compression), np.full(3, lim.tyre_force_min)])
        upper = np.concatenate([np.asarray(lim.extension), np.full(3, np.inf)])
        # rows in units of their travel and of the static tyre load: order one, like the forces
        scale = np.concatenate([np.maximum(lim.extension, lim.compression), self.step["o"][6:9]])
        return lower, upper, scale

    def constraint_matrix(self, mask: np.ndarray, capacity=None):
        """(A, lba, uba, ng per stage) with the dynamics and the constraint rows of the samples in
        `mask` ((N + 1) × 6 bools: strut ×3, tyre ×3 per sample), stage by stage as HPIPM wants
        them, each row scaled to order one (`constraint_limits`). capacity (per stage, ≥ its rows
        in the mask): every constraint row structurally dense over its stage's [z, u] and the stage
        filled up to `capacity` rows with zero rows of infinite bounds, so that A's sparsity depends
        on the capacities only, not on which rows the mask holds (`solve` reuses one solver across
        rounds of constraint generation); None: each row's own nonzeros, exactly `mask`'s rows."""
        s, n_z, S = self.stride, self.n_z, self.n_stages
        M = self.control_steps * self.stage_intervals
        p_m, q_m, drift = self.dynamics
        lower, upper, scale = self.constraint_limits()
        dyn = np.hstack([p_m, q_m])
        di, dj = np.nonzero(np.ones_like(dyn, dtype=bool))
        rows, cols, vals, lba, uba, ng = [], [], [], [], [], []
        row = 0
        for j in range(S):
            zc, zn = j * s, (j + 1) * s
            rows += [row + di, row + np.arange(n_z)]
            cols += [zc + dj, zn + np.arange(n_z)]
            vals += [dyn[di, dj], -np.ones(n_z)]
            lba.append(-drift[:, j])
            uba.append(-drift[:, j])
            row += n_z
            count = 0
            positions = range(M + 1) if j == S - 1 else range(M)
            for i in positions:
                k = j * M + i
                picked = np.flatnonzero(mask[k])
                if picked.size == 0:
                    continue
                out = 3 + picked  # OUTPUT_ROWS index of strut/tyre rows
                blk = np.hstack([self.sample_G[i][out], self.sample_H[i][out]]) / scale[picked, None]
                if capacity is None:
                    bi, bj = np.nonzero(blk)
                else:  # the whole stage's columns, zeros kept: any row fits any slot
                    bi, bj = np.nonzero(np.ones_like(blk, dtype=bool))
                rows.append(row + bi)
                cols.append(zc + bj)
                vals.append(blk[bi, bj])
                h = self.sample_h[out, k]
                lba.append((lower[picked] - h) / scale[picked])
                uba.append((upper[picked] - h) / scale[picked])
                row += picked.size
                count += picked.size
            if capacity is not None:
                spare = int(capacity[j]) - count
                if spare < 0:
                    raise ValueError(f"stage {j} holds {count} constraint rows, more than its capacity {capacity[j]}")
                if spare:
                    bi, bj = np.divmod(np.arange(spare * s), s)
                    rows.append(row + bi)
                    cols.append(zc + bj)
                    vals.append(np.zeros(spare * s))
                    lba.append(np.full(spare, -np.inf))
                    uba.append(np.full(spare, np.inf))
                    row += spare
                    count += spare
            ng.append(count)
        ng.append(0)
        a = ca.DM.triplet(np.concatenate(rows).tolist(), np.concatenate(cols).tolist(),
                          ca.DM(np.concatenate(vals)), row, self.n_variables)
        return a, np.concatenate(lba), np.concatenate(uba), ng


def stage_intervals_for(n_intervals: int, target: int) -> int:
    """The largest divisor of n_intervals that is at most `target`: control intervals per QP stage."""
    return max(d for d in range(1, max(1, min(target, n_intervals)) + 1) if n_intervals % d == 0)


def exact_step(parameters, output_dt: float, coupling: str, weights: Weights, force_limit) -> dict:
    """The augmented per-output-interval map in the keys of `augmented_step`, on the state of
    optimize.exact_cost (the plant and the analogue ISO filters, continuous, discretised exactly
    with the cubic runway and the held force): the a_w rows read the filter states (no
    feedthrough), the strut and tyre rows the plant's outputs. Also {model, cost, tail}: the
    exact interval cost and the tail's Lyapunov matrix of these weights."""
    model, cost, tail = X.scorer(parameters, weights, force_limit, output_dt, coupling)
    system = forced_plant_system(coupling)
    terms = affine_terms(system, parameters)
    names = list(system.output_names)
    n_z, mm = model.n_z, cost.M
    f_lim = model.force_limit
    rows = [{"C": model.a_w_rows, "D_F": np.zeros((3, 3)), "D_r": np.zeros((3, 4 * N_RUNWAY)), "o": np.zeros(3)}]
    for group in ([names.index(f"strut_{g}") for g in GEARS], [names.index(f"tyre_force_{g}") for g in GEARS]):
        pad = np.zeros((len(group), n_z))
        pad[:, :N_PLANT] = terms["C"][group]
        rows.append({"C": pad, "D_F": terms["D"][group][:, N_RUNWAY:],
                     "D_r": runway_feedthrough(terms["D"], terms["D_wdot"], group, output_dt), "o": terms["y0"][group]})
    at = n_z + 4 * N_RUNWAY
    step = {"A": mm[:, :n_z], "B_F": mm[:, at:at + 3] / f_lim[None, :], "B_r": mm[:, n_z:at], "e": mm[:, -1],
            "n_z": n_z, "n_filter": n_z - N_PLANT,
            "C": np.vstack([r["C"] for r in rows]), "D_F": np.vstack([r["D_F"] for r in rows]),
            "D_r": np.vstack([r["D_r"] for r in rows]), "o": np.concatenate([r["o"] for r in rows])}
    return {"step": step, "model": model, "cost": cost, "tail": tail}


def padded_step(step: dict, n_z: int) -> dict:
    """`step` (augmented_step's or exact_step's keys) with its state padded by zero states to n_z:
    no dynamics (their rows and columns of Ā zero), no input, read by no output — from a zero
    start they stay zero."""
    k = step["n_z"]
    pad = n_z - k
    a = np.zeros((n_z, n_z))
    a[:k, :k] = step["A"]
    out = dict(step, A=a, n_z=n_z)
    for key in ("B_F", "B_r"):
        out[key] = np.vstack([step[key], np.zeros((pad, step[key].shape[1]))])
    out["e"] = np.concatenate([step["e"], np.zeros(pad)])
    out["C"] = np.hstack([step["C"], np.zeros((step["C"].shape[0], pad))])
    return out


def _embed(block: np.ndarray, k: int, n_z: int, nu: int) -> np.ndarray:
    """A stage Hessian on [z (k); u] placed in the padded stage [z (n_z); u]."""
    idx = np.r_[0:k, n_z:n_z + nu]
    out = np.zeros((n_z + nu, n_z + nu))
    out[np.ix_(idx, idx)] = block
    return out


def _embed_g(g: np.ndarray, k: int, n_z: int, nu: int, S: int) -> np.ndarray:
    """The gradient over [z_0 (k), u_0, …, z_S (k)] placed in the padded variables."""
    stride_k, stride = k + nu, n_z + nu
    out = np.zeros(S * stride + n_z)
    idx = np.r_[0:k, n_z:n_z + nu]
    for j in range(S):
        out[j * stride + idx] = g[j * stride_k:(j + 1) * stride_k]
    out[S * stride:S * stride + k] = g[S * stride_k:]
    return out


def _sampled_cost(weights, sample_G, sample_H, held, h_all, n_z, nu, M, S, n):
    """The "sampled" objective's (stage Hessian, last stage's, gradient, constant, scale, stride,
    n_var): the mean over the N + 1 samples of the weighted rows, as a sum (scale N + 1)."""
    # Cost rows: the weighted axes × w k², the struts × w_s; the force term w_F per sample.
    row_w = np.zeros(len(OUTPUT_ROWS))
    for j, (key, _, _, factor) in enumerate(AXES):
        row_w[j] = getattr(weights, key) * factor ** 2
    row_w[3:6] = weights.strut
    cost = row_w > 0
    # J is a mean over the N + 1 samples; the QP holds the sum (scale N + 1), whose gradient and
    # residuals are of order one for the solver's absolute tolerances
    wc = row_w[cost]

    def quad(i):  # ½ [z; u]ᵀ Hs [z; u] of sample i's cost rows
        gh = np.hstack([sample_G[i][cost], sample_H[i][cost]])
        hs = 2 * gh.T @ (wc[:, None] * gh)
        held_i = held(min(i, M - 1))
        hs[n_z:, n_z:] += 2 * weights.force * held_i.T @ held_i
        return hs, gh

    blocks = [quad(i) for i in range(M + 1)]
    stage_h = sum(b[0] for b in blocks[:M])
    last_h = stage_h + blocks[M][0]
    stride = n_z + nu
    n_var = S * stride + n_z
    g = np.zeros(n_var)
    constant = 0.0
    for i in range(M + 1):
        ks = np.arange(i, n, M) if i < M else np.array([n])
        js = np.arange(S) if i < M else np.array([S - 1])
        hc = h_all[cost][:, ks]
        grad = 2 * blocks[i][1].T @ (wc[:, None] * hc)  # stride × len(ks)
        for col, jj in enumerate(js):
            g[jj * stride:(jj + 1) * stride] += grad[:, col]
        constant += float(np.sum(wc[:, None] * hc ** 2))
    return stage_h, last_h, g, constant, float(n + 1), stride, n_var


def _exact_cost(exact, powers, q_u, drifts, drift_end, held, r_int, r_end, n_z, nu, M, S, grid):
    """The "exact" objective's (stage Hessian, last stage's, gradient, constant, scale): per output
    interval i of a stage, p_i = [z_i; c_i; v_i; 1] = L_i [z; u] + l_i (z_i from the stage's maps,
    c_i the runway cubic, v_i the held force) and its cost p_iᵀ Q p_i (optimize.exact_cost); at the
    record's end the tail (z_N − z_eq(r_N))ᵀ P (z_N − z_eq(r_N)). Divided by Δt (scale T/Δt = N), so
    the QP's numbers are of the order of the sampled sum's."""
    cost, tail, model = exact["cost"], exact["tail"], exact["model"]
    dt = grid.output_dt
    q = cost.Q / dt
    p_tail = tail / dt
    stride = n_z + nu
    n_p = cost.n_p
    at_v = n_z + 4 * N_RUNWAY
    stage_h = np.zeros((stride, stride))
    g = np.zeros(S * stride + n_z)
    constant = 0.0
    for i in range(M):
        lift = np.zeros((n_p, stride))
        lift[:n_z, :n_z] = powers[i]
        lift[:n_z, n_z:] = q_u[i]
        lift[at_v:at_v + 3, n_z:] = held(i)
        rest = np.zeros((n_p, S))
        rest[:n_z] = drifts[i]
        rest[n_z:at_v] = r_int[:, :, i]
        rest[-1] = 1.0
        qlift = q @ lift
        stage_h += 2 * lift.T @ qlift
        grad = 2 * qlift.T @ rest  # stride × S
        g[:S * stride] += grad.T.ravel()
        constant += float(np.einsum("ij,ik,kj->", rest, q, rest))
    end = np.hstack([powers[M], q_u[M]])
    offset = drift_end[:, -1] - model.equilibrium(r_end[:N_RUNWAY])
    last_h = stage_h + 2 * end.T @ p_tail @ end
    g[(S - 1) * stride:S * stride] += 2 * end.T @ p_tail @ offset
    constant += float(offset @ p_tail @ offset)
    return stage_h, last_h, g, constant, float(grid.n_intervals)


def transcribe(parameters, coeffs: np.ndarray, grid: TimeGrid, control_dt: float, x0, weights: Weights,
               limits: Limits, coupling: str = "consistent", stage_intervals: int | None = None,
               cost: str = "sampled", pad_states_to: int | None = None) -> BoundQP:
    """The QP of the bound. parameters: the plant's parameter vector (AircraftParameters.vector());
    coeffs: the runway's per-interval cubics (12 × N, `runway_cubics`); control_dt (s): a whole
    number of output steps dividing the duration; x0: the plant's initial state (12; static
    equilibrium on the profile); stage_intervals: control intervals per QP stage (default: the
    divisor of their number nearest below STAGE_INTERVALS). Raises ValueError on a control
    interval that does not fit the grid. cost: one of COSTS ("exact": the objective J = (∫₀ᵀ + tail)/T
    of optimize.exact_cost, the QP's state the analogue filters'; "sampled": the mean over the
    samples, the digital filters' state). pad_states_to: where the model has fewer states, the QP's
    stage state padded to this size with states fixed at zero (no dynamics, no cost): a QP so padded
    has the structure of another of that state size and shares its solver (`conic_solver`) — the
    main job's exact QP (32 states) with its sampled one (38): one HPIPM set-up of 2.2–2.6 s instead
    of two, for a solve of ~18 iterations at stride 98 instead of ~19 at 92 (benchmarks/bench_bound.py);
    its optimum moves within HPIPM's tolerance (J by 3.5e-10 relative on the 10-s bump case)."""
    began = time.perf_counter()
    if cost not in COSTS:
        raise ValueError(f"cost must be one of {', '.join(COSTS)}, got {cost!r}")
    m = control_steps(control_dt, grid)
    n = grid.n_intervals
    if n % m:
        raise ValueError(f"the control interval {control_dt:g} s does not divide the duration {grid.duration:g} s")
    n_c = n // m
    p = stage_intervals_for(n_c, stage_intervals or STAGE_INTERVALS)
    S, M = n_c // p, m * p
    f_lim = np.asarray(limits.force, float)
    exact = exact_step(parameters, grid.output_dt, coupling, weights, f_lim) if cost == "exact" else None
    step = exact["step"] if exact else augmented_step(parameters, grid.output_dt, coupling)
    n_model = step["n_z"]
    if pad_states_to is not None and pad_states_to > n_model:
        step = padded_step(step, int(pad_states_to))
    n_z = step["n_z"]
    r = sample_inputs(coeffs)
    f_lim = np.asarray(limits.force, float)
    scaled_bf = step["B_F"] * f_lim[None, :]  # u = F / F_max
    scaled_df = step["D_F"] * f_lim[None, :]
    a, c = step["A"], step["C"]
    nu = 3 * p

    def held(i):  # the stage's u entries that hold at sample i (its control interval's forces)
        e = np.zeros((3, nu))
        e[:, 3 * min(i // m, p - 1):3 * min(i // m, p - 1) + 3] = np.eye(3)
        return e

    # Within a stage, sample i (0 ≤ i ≤ M): z_i = P_i z + Q_i u + drift_i (the runway, per stage).
    powers, q_u = [np.eye(n_z)], [np.zeros((n_z, nu))]
    for i in range(M):
        powers.append(a @ powers[-1])
        q_u.append(a @ q_u[-1] + scaled_bf @ held(i))
    r_int = r[:, :n].reshape(4 * N_RUNWAY, S, M)  # [row, stage, i]
    drift = np.zeros((n_z, S))
    drifts = []
    h_all = np.zeros((len(OUTPUT_ROWS), n + 1))
    for i in range(M):
        drifts.append(drift)
        h_all[:, i:n:M] = c @ drift + step["D_r"] @ r_int[:, :, i] + step["o"][:, None]
        drift = a @ drift + step["B_r"] @ r_int[:, :, i] + step["e"][:, None]
    # The final sample N belongs to the last stage (position M): z_N from its end map, the held
    # input the last force, as the simulator's final sample.
    h_all[:, n] = c @ drift[:, -1] + step["D_r"] @ r[:, n] + step["o"]
    sample_G = [c @ powers[i] for i in range(M + 1)]
    sample_H = [c @ q_u[i] + scaled_df @ held(min(i, M - 1)) for i in range(M + 1)]

    if exact:
        k = n_model  # the cost reads the model's states; the padding's are zero and cost nothing
        stage_h, last_h, g, constant, scale = _exact_cost(
            exact, [q[:k, :k] for q in powers], [q[:k] for q in q_u], [d[:k] for d in drifts], drift[:k], held,
            r_int, r[:, n], k, nu, M, S, grid)
        stride = n_z + nu
        n_var = S * stride + n_z
        if k < n_z:
            stage_h, last_h, g = _embed(stage_h, k, n_z, nu), _embed(last_h, k, n_z, nu), _embed_g(g, k, n_z, nu, S)
    else:
        stage_h, last_h, g, constant, scale, stride, n_var = _sampled_cost(
            weights, sample_G, sample_H, held, h_all, n_z, nu, M, S, n)
    ii, jj = np.meshgrid(np.arange(stride), np.arange(stride), indexing="ij")
    h_rows = np.concatenate([(j * stride + ii).ravel() for j in range(S)])
    h_cols = np.concatenate([(j * stride + jj).ravel() for j in range(S)])
    h_vals = np.concatenate([0.5 * (b + b.T).ravel() for b in [stage_h] * (S - 1) + [last_h]])
    hess = ca.DM.triplet(h_rows.tolist(), h_cols.tolist(), ca.DM(h_vals), n_var, n_var)
    z0 = np.zeros(n_z)
    z0[:N_PLANT] = np.asarray(x0, float)[:N_PLANT]
    return BoundQP(grid, m, n_c, p, S, n_z, hess, g, constant, scale, f_lim, sample_G, sample_H, h_all,
                   (powers[M], q_u[M], drift), step, r, z0, weights, limits,
                   time.perf_counter() - began, exact)


@dataclass
class BoundSolution:
    """A solved bound: forces (N; n_intervals × 3), the QP's objective J (mean over the record, as
    `objective_terms`; with cost="exact" the exact J with its tail), the solver's record (one entry
    per round of constraint generation); detail: `predicted_objective` of the forces (cost="exact":
    J_record, tail_share and the terms), None for "sampled"."""

    forces: np.ndarray
    objective: float
    solver: dict
    detail: dict | None = None


def _conic_options(qp: BoundQP, solver: str, ng: list, options: dict | None) -> dict:
    opts = {"error_on_fail": False}
    if solver == "hpipm":
        opts.update({"inf": HPIPM_INF, "N": qp.n_stages, "nx": [qp.n_z] * (qp.n_stages + 1),
                     "nu": [3 * qp.stage_intervals] * qp.n_stages + [0], "ng": ng})
        opts["hpipm"] = {**HPIPM_OPTIONS, **(options or {})}
    elif solver == "osqp":
        opts["osqp"] = {**OSQP_OPTIONS, **(options or {})}
    elif options:
        opts[solver] = dict(options)
    return opts


def constraint_values(qp: BoundQP, forces: np.ndarray) -> np.ndarray:
    """How far beyond its limit each constraint output is at every sample, in units of its row
    scale ((N + 1) × 6; ≤ 0 inside), on the QP's model."""
    y = predict(qp, forces)
    lower, upper, scale = qp.constraint_limits()
    values = np.column_stack([y[name] for name in OUTPUT_ROWS[3:]])
    with np.errstate(invalid="ignore"):
        beyond = np.maximum(lower[None, :] - values, values - upper[None, :])
    return beyond / scale[None, :]


def stage_rows(qp: BoundQP, mask: np.ndarray) -> np.ndarray:
    """The constraint rows of `mask` ((N + 1) × 6 bools) per QP stage (the last stage also holds
    the final sample's)."""
    per_stage = 6 * qp.control_steps * qp.stage_intervals
    counts = mask[:qp.grid.n_intervals].reshape(qp.n_stages, per_stage).sum(axis=1)
    counts[-1] += mask[qp.grid.n_intervals].sum()
    return counts


def grown_capacity(need: np.ndarray, capacity: np.ndarray | None, candidates: np.ndarray) -> np.ndarray:
    """Rows per stage of the next solver's structure: round 1 exactly what it needs (a solve of one
    round — the main job's — builds what it did before); past that, each stage's need rounded up
    to a power of two (never below its capacity, never above its candidate rows), so that the
    rounds after a rebuild mostly fit the structure and reuse its solver."""
    if capacity is None:
        return need.copy()
    want = np.where(need > 0, 2 ** np.ceil(np.log2(np.maximum(need, 1))), 0).astype(int)
    return np.minimum(candidates, np.maximum(capacity, want))


# CasADi's conic Functions by structure (plugin, options, H and A sparsity): the HPIPM plugin's
# set-up is CasADi's, not the solver's — perf on the 10-s bump QP (100 stages of 98 variables,
# 960 k Hessian nonzeros): 97 % of its 2.2–2.8 s in HpipmInterface::blocksparsity, which assigns
# every stage's block into one growing sparse matrix (Matrix::set → Sparsity::triplet), quadratic
# in the stage count (benchmarks/bench_bound.py); the numbers (H, g, A, bounds) are inputs of the
# Function. Kept for every later solve of the same structure in the process: the rounds of
# constraint generation, the same QP on other numbers (another scenario, a test). A few entries:
# one such Function holds its sparsity patterns and HPIPM's workspace (tens of MB).
SOLVER_CACHE_SIZE = 4
_SOLVER_CACHE: "OrderedDict[tuple, tuple]" = OrderedDict()
_SOLVER_LOCK = threading.Lock()


def clear_solver_cache() -> None:
    """Forget every cached conic Function (the benchmark's cold measurement)."""
    with _SOLVER_LOCK:
        _SOLVER_CACHE.clear()


def conic_solver(solver: str, h_sparsity: ca.Sparsity, a_sparsity: ca.Sparsity, opts: dict):
    """The conic Function of this structure, built once: (Function, seconds spent here, reused).
    Thread-safe: a second caller of a structure being built waits for it."""
    key = (solver, json.dumps(opts, sort_keys=True, default=str), h_sparsity.hash(), a_sparsity.hash())
    tic = time.perf_counter()
    with _SOLVER_LOCK:
        entry = _SOLVER_CACHE.get(key)
        build = entry is None or not (entry[0] == h_sparsity and entry[1] == a_sparsity)
        if build:
            entry = (h_sparsity, a_sparsity, Future())
            _SOLVER_CACHE[key] = entry
            while len(_SOLVER_CACHE) > SOLVER_CACHE_SIZE:
                _SOLVER_CACHE.popitem(last=False)
        else:
            _SOLVER_CACHE.move_to_end(key)
    future = entry[2]
    if build:
        try:
            future.set_result(ca.conic("bound", solver, {"h": h_sparsity, "a": a_sparsity}, opts))
        except BaseException as exc:
            future.set_exception(exc)
            with _SOLVER_LOCK:
                if _SOLVER_CACHE.get(key) is entry:
                    del _SOLVER_CACHE[key]
            raise
    return future.result(), time.perf_counter() - tic, not build


def solve(qp: BoundQP, solver: str = "hpipm", options: dict | None = None, max_rounds: int = MAX_ROUNDS) -> BoundSolution:
    """Solve the bound's QP through CasADi `conic` with `solver` (hpipm: the stage structure is
    passed; osqp and any other plugin: the same sparse QP). The stroke and tyre rows are brought in
    by constraint generation: round 1 holds the rows within SCREEN_FRACTION of their limit on the
    force-free response, each further round adds the rows the last solution violates (and their
    neighbours within a control interval), until none is violated beyond ROW_TOLERANCE — then the
    solution of the relaxed QP is feasible for the full one, so it is its optimum. The solver is
    built per structure (`conic_solver`): each stage has a capacity of constraint rows
    (`grown_capacity`), the rows not in use zero with infinite bounds, so a round whose rows fit
    the capacities changes only the numbers and reuses the last round's Function. `solver` record:
    name, status, success, iterations and wall_s (all rounds), rounds (each with its set-up time and
    whether it reused a solver), constraint rows used."""
    began = time.perf_counter()
    zero = np.zeros((qp.n_intervals, 3))
    mask = constraint_values(qp, zero) > -SCREEN_FRACTION
    lbx, ubx = qp.bounds()
    candidates = stage_rows(qp, np.ones_like(mask))
    capacity = None
    rounds, x, out, stats = [], None, None, {}
    for _ in range(max_rounds):
        need = stage_rows(qp, mask)
        if capacity is None or np.any(need > capacity):
            capacity = grown_capacity(need, capacity, candidates)
        a, lba, uba, ng = qp.constraint_matrix(mask, capacity)
        f, setup, reused = conic_solver(solver, qp.H.sparsity(), a.sparsity(), _conic_options(qp, solver, ng, options))
        tic = time.perf_counter()
        args = {"h": qp.H, "g": qp.g, "a": a, "lba": lba, "uba": uba, "lbx": lbx, "ubx": ubx}
        if x is not None:
            args["x0"] = x
        out = f(**args)
        wall = time.perf_counter() - tic
        stats = f.stats()
        x = np.array(out["x"]).ravel()
        forces = qp.forces_of(x)
        beyond = constraint_values(qp, forces)
        violated = beyond > ROW_TOLERANCE
        rounds.append({"rows": int(mask.sum()), "capacity_rows": int(capacity.sum()), "setup_wall_s": setup,
                       "solver_reused": reused, "solve_wall_s": wall,
                       "iterations": stats.get("iter_count"), "status": str(stats.get("return_status")),
                       "success": bool(stats.get("success", False)), "violated_rows": int(violated.sum()),
                       "largest_violation": float(np.max(beyond))})
        if not violated.any() or not rounds[-1]["success"]:
            break
        grown = violated.copy()
        for shift in range(1, qp.control_steps + 1):  # neighbours within a control interval
            grown[shift:] |= violated[:-shift]
            grown[:-shift] |= violated[shift:]
        mask |= grown
    cost = (float(out["cost"]) + qp.constant) / qp.scale
    last = rounds[-1]
    feasible = last["violated_rows"] == 0
    record = {"name": solver, "status": last["status"] if feasible else f"{last['status']} (constraints violated)",
              "success": bool(last["success"] and feasible),
              "iterations": int(sum(r["iterations"] or 0 for r in rounds)), "wall_s": time.perf_counter() - began,
              "build_s": qp.build_s, "rounds": rounds, "n_variables": qp.n_variables, "n_stages": qp.n_stages,
              "stage_intervals": qp.stage_intervals, "constraint_rows": int(mask.sum()),
              "constraint_rows_total": int(mask.size)}
    return BoundSolution(forces, cost, record, predicted_objective(qp, forces) if qp.exact else None)


def predict(qp: BoundQP, forces: np.ndarray) -> dict:
    """The outputs the QP's model gives for a force history (N; n_intervals × 3), by the augmented
    recursion sample after sample: {name: array over the N + 1 samples} for OUTPUT_ROWS and force_*."""
    step, m, n = qp.step, qp.control_steps, qp.grid.n_intervals
    held = np.repeat(np.asarray(forces, float), m, axis=0)  # per interval
    held = np.vstack([held, held[-1:]])  # the final sample sees the last force (as the simulator)
    # the state part of the recursion, vectorised over its inputs: z_{k+1} = A z_k + d_k
    d = step["B_F"] @ held[:n].T + step["B_r"] @ qp.runway[:, :n] + step["e"][:, None]
    z = np.empty((qp.n_z, n + 1))
    z[:, 0] = qp.z0
    a = step["A"]
    for k in range(n):
        z[:, k + 1] = a @ z[:, k] + d[:, k]
    out = step["C"] @ z + step["D_F"] @ held.T + step["D_r"] @ qp.runway + step["o"][:, None]
    columns = dict(zip(OUTPUT_ROWS, out))
    columns.update({f"force_{g}": held[:, i] for i, g in enumerate(GEARS)})
    return columns


def predicted_objective(qp: BoundQP, forces: np.ndarray) -> dict:
    """The objective of a force history on the QP's model, term by term (as `objective_terms`, the
    weighted accelerations taken from the filter states instead of weight_signal). With cost="exact":
    optimize.exact_cost.score's J = (∫₀ᵀ + tail)/T, its terms (the tail one of them), J_record and
    tail_share."""
    if qp.exact:
        e = qp.exact
        held = np.repeat(np.asarray(forces, float), qp.control_steps, axis=0)
        scored = X.score(e["cost"], e["tail"], e["model"], qp.z0[:e["model"].n_z], qp.runway[:, :qp.grid.n_intervals],
                         held)
        return {"total": scored["J"], "terms": scored["terms"], "J_record": scored["J_record"],
                "tail_share": scored["tail_share"], "unit": "(m/s²)²", "cost": "exact"}
    y = predict(qp, forces)
    w = qp.weights
    terms = {key: getattr(w, key) * factor ** 2 * float(np.mean(np.square(y[f"a_w_{key}"])))
             for key, _, _, factor in AXES}
    terms["strut"] = w.strut * sum(float(np.mean(np.square(y[f"strut_{g}"]))) for g in GEARS)
    terms["force"] = w.force * sum(float(np.mean(np.square(y[f"force_{g}"] / qp.force_limit[i])))
                                   for i, g in enumerate(GEARS))
    return {"total": float(sum(terms.values())), "terms": terms, "unit": "(m/s²)²"}


@dataclass(frozen=True, eq=False)
class ForceHistory:
    """A sampled law (models.controllers.sampled.SampledLaw) that plays back a force history
    (N; n_intervals × 3, nose/left/right), one row per control interval of control_dt s: the
    bound's forces, open loop, for the re-simulation."""

    forces: np.ndarray
    control_dt: float
    preview: str = "none"
    n_outputs: int = 3

    def __call__(self, t, x, preview) -> np.ndarray:
        k = min(int(round(t / self.control_dt)), len(self.forces) - 1)
        return np.array(self.forces[k], dtype=float)

    def describe(self) -> dict:
        return {"type": "force_history", "control_dt_s": self.control_dt, "intervals": int(len(self.forces))}


def resimulate(forces: np.ndarray, control_dt: float, parameters, runway, grid: TimeGrid, x0,
               coupling: str = "consistent", integrator: str = "cvodes"):
    """The force history on the forced plant (models.sampled_simulation.simulate_sampled, CVODES by
    default, restarted at every control instant and runway kink): a SimulationResult with the
    plant's columns and `force_*` the held forces."""
    return simulate_sampled(forced_plant_system(coupling), ForceHistory(np.asarray(forces, float), control_dt),
                            runway.elevation, parameters, grid, integrator, x0=x0, breakpoints=runway.breakpoints())


def runway_cubics(grid: TimeGrid, runway) -> np.ndarray:
    """The runway's per-interval cubics (12 × N) the QP sees: models.simulation.input_cubics of the
    elevation under nose, left, right, as the simulator builds them."""
    return input_cubics(grid, runway.elevation)


def constraint_report(columns, limits: Limits) -> dict:
    """Every constraint on a record, written so that satisfied means value ≤ limit:
    strut extension and compression per gear (m), minus the least tyre force per gear (N), |F| per
    gear (N). {name: {value, limit, violation (≥ 0, how far beyond), meaning}}."""
    out = {}
    for i, g in enumerate(GEARS):
        s = np.asarray(columns[f"strut_{g}"])
        out[f"strut_extension_{g}"] = {"value": float(np.max(s)), "limit": limits.extension[i],
                                       "meaning": "largest strut extension from static (m): tops out at N/ks"}
        out[f"strut_compression_{g}"] = {"value": float(-np.min(s)), "limit": limits.compression[i],
                                         "meaning": "largest strut compression from static (m): the rest of the stroke"}
        out[f"tyre_contact_{g}"] = {"value": float(-np.min(columns[f"tyre_force_{g}"])), "limit": -limits.tyre_force_min,
                                    "meaning": "minus the least total tyre force (N): satisfied while the tyre carries load"}
        out[f"force_{g}"] = {"value": float(np.max(np.abs(columns[f"force_{g}"]))), "limit": limits.force[i],
                             "meaning": "largest |F| (N) against the actuator's G·l_max² (or F_max)"}
    for entry in out.values():
        entry["violation"] = max(0.0, entry["value"] - entry["limit"])
    return out


__all__ = ["AXES", "COMFORT_VALUES", "COSTS", "exact_step", "DEFAULT_FORCE_WEIGHT", "OUTPUT_ROWS", "SOLVERS", "BoundQP", "BoundSolution", "ForceHistory",
           "Limits", "Weights", "augmented_step", "comfort_comparison", "constraint_report", "objective_score", "objective_terms", "predict",
           "predicted_objective", "record_comfort", "resimulate", "runway_cubics", "sample_inputs", "solve", "transcribe"]
