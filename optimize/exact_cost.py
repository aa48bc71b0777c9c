"""The comfort objective scored exactly for held forces (issue 20, item 4): the integral over each
output interval of the squared ISO 2631 weighted accelerations (analogue Wk/We filters as states of
the true, continuous accelerations), strut deflections and forces, with the runway's cubic and the
held force as inputs — not the 1-ms samples — and the tail after the record (the free response's
cost from a Lyapunov equation). One place for the exact discretisation of the continuous cost, used
by the bound (optimize.bound), the LQR (optimize.lqr) and any record scored alike.

Van Loan (1978). For ξ' = G ξ (the plant, the filters, the chain of integrators carrying the
interval's cubic runway and held force, and a constant 1: the generator of models.exact in the
interval's time s = (t − t_k)/Δt, with the filters) and the cost ∫ ξᵀ Q_c ξ dt over the interval,
one exponential of [[−Gᵀ, Δt·Q_c], [0, G]] gives Φ = e^G (bottom right) and, with the top right
block E₁₂, Q_d = Φᵀ E₁₂ = ∫₀¹ e^{Gᵀs} Δt·Q_c e^{Gs} ds, exactly. The exponential is models.exact's
balanced NumPy expm (SciPy is only a test extra of this project, its independent oracle: the model
must not need it at run time; balancing because forces of 1e4 N sit beside filters of 600 rad/s).

Units: the integral in (m/s²)²·s; J = (record integral + tail) / T is a mean square in (m/s²)², the
weights of optimize.bound.Weights (w·k² on the weighted accelerations, w_s (m/s²)²/m² on each strut,
w_F (m/s²)² on each (F/F_max)²).

What not: no simulation of a nonlinear loop, no file I/O, no study logic; models.* only.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from math import factorial

import numpy as np

from activegear.models import comfort as C
from activegear.models.controllers.sampled import forced_plant_system
from activegear.models.discretise import balanced_expm, lyapunov
from activegear.models.exact import affine_terms
from activegear.models.parameters import GEARS

# (weight key, ISO weighting, plant output column, seated factor): as optimize.bound.AXES.
AXES = (("bounce", "Wk", "bounce_acc", C.SEATED_FACTORS["z"]),
        ("pitch", "We", "pitch_acc", C.SEATED_FACTORS["pitch"]),
        ("roll", "We", "roll_acc", C.SEATED_FACTORS["roll"]))
N_PLANT, N_RUNWAY, N_FORCE = 12, 3, 3
TERMS = ("bounce", "pitch", "roll", "strut", "force")


def analogue_filter(name: str) -> tuple[np.ndarray, ...]:
    """The analogue ISO 2631 weighting `name` (models.comfort.analogue_sections, Annex A) as one
    continuous state-space (A, B, C, D), the sections in series, each in controllable canonical
    form, the states then scaled (below): ṡ = A s + B a, a_w = C s + D a (a in m/s² or rad/s², a_w
    in the same unit)."""
    a = np.zeros((0, 0))
    b, c, d = np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
    for _, num, den, _ in C.analogue_sections(name):
        num, den = np.asarray(num, float) / den[0], np.asarray(den, float) / den[0]
        b0 = num[0]
        sa = np.array([[0.0, 1.0], [-den[2], -den[1]]])
        sb = np.array([[0.0], [1.0]])
        sc = np.array([[num[2] - den[2] * b0, num[1] - den[1] * b0]])
        n = a.shape[0]
        # the section's input is the cascade so far: u = c s + d a
        a_new = np.zeros((n + 2, n + 2))
        a_new[:n, :n] = a
        a_new[n:, n:] = sa
        a_new[n:, :n] = sb @ c
        b = np.vstack([b, sb @ d])
        c = np.hstack([b0 * c, sc])
        d = b0 * d
        a = a_new
    # Scaled so that every state, under white-noise input, has the output's variance (the
    # controllability Gramian's diagonal): the canonical form's states span 1e-6 … 1 of the input
    # otherwise (the 100-Hz low-pass's position ≈ input/ω²), which stalls the bound's QP solver.
    gram = lyapunov(a, b @ b.T)
    scale = np.sqrt(np.diag(gram) / float((c @ gram @ c.T)[0, 0]))
    return a * scale[None, :] / scale[:, None], b / scale[:, None], c * scale[None, :], d


def van_loan(generator: np.ndarray, q_c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Φ, Q_d) of ξ' = G ξ over s ∈ [0, 1] with the cost ∫₀¹ ξᵀ Q_c ξ ds (module docstring):
    Φ = e^G, Q_d = ∫₀¹ e^{Gᵀs} Q_c e^{Gs} ds. The block exponential holds e^{−Gᵀ}: with a stiff G
    (tyre modes of −2700 1/s over a 10-ms interval) its cancellation loses e^{‖G‖} of the digits
    (1e-8 relative at 10 ms, all of them at 50 ms, measured). So the interval is halved k times
    until ‖G‖₁/2^k ≤ 1, Van Loan is taken there, and the halves are joined back exactly:
    Q_d(2h) = Q_d(h) + Φ(h)ᵀ Q_d(h) Φ(h), Φ(2h) = Φ(h)² (each term a decaying, positive one)."""
    n = generator.shape[0]
    norm = np.linalg.norm(generator, 1)
    halvings = max(0, int(np.ceil(np.log2(norm)))) if norm > 1.0 else 0
    g = generator / 2.0 ** halvings
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n] = -g.T
    block[:n, n:] = q_c / 2.0 ** halvings
    block[n:, n:] = g
    e = balanced_expm(block)
    phi = e[n:, n:]
    q_d = phi.T @ e[:n, n:]
    q_d = 0.5 * (q_d + q_d.T)
    for _ in range(halvings):
        q_d = q_d + phi.T @ q_d @ phi
        q_d = 0.5 * (q_d + q_d.T)
        phi = phi @ phi
    return phi, q_d


@dataclass(frozen=True)
class ContinuousModel:
    """The forced plant with the analogue filters, continuous, in real time t (s):
    ż = A z + B_r r + B_ṙ ṙ + B_v v + f, z = [x (12); filter states], r the runway under nose, left,
    right (m), v = F/F_max per gear. Cost rows (each an output of z, r, ṙ, v and 1, already × √weight):
    `rows[term]` = (L_z, L_r, L_ṙ, L_v, l) for the TERMS. X (12 × 3): the plant's equilibrium on a
    runway r, x_eq = X r (the rigid runway-following position; struts at static, accelerations 0)."""

    A: np.ndarray
    B_r: np.ndarray
    B_rdot: np.ndarray
    B_v: np.ndarray
    f: np.ndarray
    rows: dict
    X: np.ndarray
    force_limit: np.ndarray
    n_z: int
    a_w_rows: np.ndarray  # 3 × n_z: the unweighted a_w of bounce, pitch, roll (m/s², rad/s²) from the filter states

    def equilibrium(self, r) -> np.ndarray:
        """z_eq (n_z) on a level-held runway r (m, 3): the plant at X r, the filters at rest."""
        z = np.zeros(self.n_z)
        z[:N_PLANT] = self.X @ np.asarray(r, float)
        return z


def _weights_of(weights) -> dict:
    w = {key: getattr(weights, key) * factor ** 2 for key, _, _, factor in AXES}
    w["strut"], w["force"] = weights.strut, weights.force
    return w


def continuous_model(parameters, weights, force_limit, coupling: str = "consistent") -> ContinuousModel:
    """The ContinuousModel of the aircraft (parameter vector), objective weights (optimize.bound.Weights
    or optimize.lqr.MpcWeights: bounce, pitch, roll, strut, force) and force limit (N, per gear)."""
    system = forced_plant_system(coupling)
    t = affine_terms(system, parameters)
    names = list(system.output_names)
    f_lim = np.broadcast_to(np.asarray(force_limit, float), (N_FORCE,)).copy()
    if np.any(t["B_wdot"][:, N_RUNWAY:]) or np.any(t["D_wdot"][:, N_RUNWAY:]):
        raise ValueError("the forced plant depends on the force's rate: a held force is not its input")
    filters = [analogue_filter(name) for _, name, _, _ in AXES]
    n_f = sum(f[0].shape[0] for f in filters)
    n_z = N_PLANT + n_f
    a = np.zeros((n_z, n_z))
    b_r, b_rd, b_v, f0 = (np.zeros((n_z, N_RUNWAY)), np.zeros((n_z, N_RUNWAY)), np.zeros((n_z, N_FORCE)),
                          np.zeros(n_z))
    r_cols, v_cols = slice(0, N_RUNWAY), slice(N_RUNWAY, N_RUNWAY + N_FORCE)
    a[:N_PLANT, :N_PLANT] = t["A"]
    b_r[:N_PLANT], b_rd[:N_PLANT] = t["B_w"][:, r_cols], t["B_wdot"][:, r_cols]
    b_v[:N_PLANT] = t["B_w"][:, v_cols] * f_lim[None, :]
    f0[:N_PLANT] = t["f0"]
    w = _weights_of(weights)
    rows = {}
    a_w_rows = np.zeros((len(AXES), n_z))
    at = N_PLANT
    for (key, _, column, _), (fa, fb, fc, fd) in zip(AXES, filters):
        if abs(fd[0, 0]) > 0:
            raise ValueError(f"the analogue weighting of {column} has a feedthrough: its cost needs ṙ's impulse")
        i = names.index(column)
        sl = slice(at, at + fa.shape[0])
        a[sl, sl] = fa
        a[sl, :N_PLANT] = fb @ t["C"][i:i + 1]
        b_r[sl] = fb @ t["D"][i:i + 1, r_cols]
        b_rd[sl] = fb @ t["D_wdot"][i:i + 1, r_cols]
        b_v[sl] = fb @ (t["D"][i:i + 1, v_cols] * f_lim[None, :])
        f0[sl] = fb[:, 0] * t["y0"][i]
        l_z = np.zeros((1, n_z))
        l_z[0, sl] = fc[0]
        a_w_rows[len(rows), sl] = fc[0]
        rows[key] = (np.sqrt(w[key]) * l_z, np.zeros((1, N_RUNWAY)), np.zeros((1, N_RUNWAY)),
                     np.zeros((1, N_FORCE)), np.zeros(1))
        at += fa.shape[0]
    strut = [names.index(f"strut_{g}") for g in GEARS]
    l_z = np.zeros((N_FORCE, n_z))
    l_z[:, :N_PLANT] = t["C"][strut]
    ws = np.sqrt(w["strut"])
    rows["strut"] = (ws * l_z, ws * t["D"][strut][:, r_cols], ws * t["D_wdot"][strut][:, r_cols],
                     ws * t["D"][strut][:, v_cols] * f_lim[None, :], ws * t["y0"][strut])
    rows["force"] = (np.zeros((N_FORCE, n_z)), np.zeros((N_FORCE, N_RUNWAY)), np.zeros((N_FORCE, N_RUNWAY)),
                     np.sqrt(w["force"]) * np.eye(N_FORCE), np.zeros(N_FORCE))
    x_eq = -np.linalg.solve(t["A"], t["B_w"][:, r_cols])
    if np.any(np.abs(t["f0"]) > 0):
        raise ValueError("the forced plant has a constant term: its equilibrium is not X·r")
    return ContinuousModel(a, b_r, b_rd, b_v, f0, rows, x_eq, f_lim, n_z, a_w_rows)


def _cost_matrix(model: ContinuousModel, terms=TERMS) -> np.ndarray:
    """Q_c on w = [z; r; ṙ; v; 1] (real time) of the chosen terms: Σ Lᵀ L."""
    q = 0.0
    for term in terms:
        big = np.hstack([*model.rows[term][:4], model.rows[term][4][:, None]])
        q = q + big.T @ big
    return q


@dataclass(frozen=True)
class IntervalCost:
    """The exact map and cost of one output interval of dt (s) on p = [z (n_z); c (12: the runway
    cubic c0..c3 of nose/left/right, optimize.bound's order); v (3, held); 1]: z⁺ = M p (M: n_z × n_p),
    ∫ cost dt = pᵀ Q p ((m/s²)²·s), per term in `terms`, and Q their sum."""

    dt: float
    M: np.ndarray
    Q: np.ndarray
    terms: dict
    n_z: int

    @property
    def n_p(self) -> int:
        return self.M.shape[1]


def interval_cost(model: ContinuousModel, dt: float, terms=TERMS) -> IntervalCost:
    """IntervalCost of the model over dt (s) (module docstring): one Van Loan exponential per term."""
    n_z = model.n_z
    m = N_RUNWAY + N_FORCE  # chain inputs: the runway (3) then the force (3)
    n = n_z + 4 * m + 1
    g = np.zeros((n, n))  # d/ds of [z; u0..u3; 1], u_j the j-th s-derivative of [r; v]
    g[:n_z, :n_z] = dt * model.A
    g[:n_z, n_z:n_z + N_RUNWAY] = dt * model.B_r
    g[:n_z, n_z + N_RUNWAY:n_z + m] = dt * model.B_v
    g[:n_z, n_z + m:n_z + m + N_RUNWAY] = model.B_rdot  # ṙ·dt = u1 of the runway
    g[:n_z, -1] = dt * model.f
    for i in range(3):
        g[n_z + i * m:n_z + (i + 1) * m, n_z + (i + 1) * m:n_z + (i + 2) * m] = np.eye(m)
    # w = [z; r; ṙ; v; 1] as a function of ξ: r = u0[:3], ṙ = u1[:3]/dt, v = u0[3:]
    sel = np.zeros((n_z + 3 * N_RUNWAY + 1, n))
    sel[:n_z, :n_z] = np.eye(n_z)
    sel[n_z:n_z + N_RUNWAY, n_z:n_z + N_RUNWAY] = np.eye(N_RUNWAY)
    sel[n_z + N_RUNWAY:n_z + 2 * N_RUNWAY, n_z + m:n_z + m + N_RUNWAY] = np.eye(N_RUNWAY) / dt
    sel[n_z + 2 * N_RUNWAY:n_z + 3 * N_RUNWAY, n_z + N_RUNWAY:n_z + m] = np.eye(N_FORCE)
    sel[-1, -1] = 1.0
    # p = [z; c (12); v (3); 1] -> ξ(0): the runway's u_j(0) = j!·c_j, the force's u0 = v
    n_p = n_z + 4 * N_RUNWAY + N_FORCE + 1
    t = np.zeros((n, n_p))
    t[:n_z, :n_z] = np.eye(n_z)
    for j in range(4):
        t[n_z + j * m:n_z + j * m + N_RUNWAY, n_z + j * N_RUNWAY:n_z + (j + 1) * N_RUNWAY] = factorial(j) * np.eye(N_RUNWAY)
    t[n_z + N_RUNWAY:n_z + m, n_z + 4 * N_RUNWAY:n_z + 4 * N_RUNWAY + N_FORCE] = np.eye(N_FORCE)
    t[-1, -1] = 1.0
    out = {}
    phi = None
    for term in terms:
        phi, q_d = van_loan(g, dt * sel.T @ _cost_matrix(model, (term,)) @ sel)
        out[term] = t.T @ q_d @ t
    m_map = (phi @ t)[:n_z]
    return IntervalCost(float(dt), m_map, sum(out.values()), out, n_z)


def tail_matrix(model: ContinuousModel, terms=TERMS) -> np.ndarray:
    """P (n_z × n_z) with δᵀ P δ = ∫₀^∞ cost dt of the free response (no force, runway held) from
    z = z_eq(r) + δ: the Lyapunov equation Aᵀ P + P A + L_zᵀ L_z = 0 (the cost rows vanish at z_eq,
    checked by the tests)."""
    q = sum(model.rows[t][0].T @ model.rows[t][0] for t in terms)
    if np.max(np.linalg.eigvals(model.A).real) >= 0:
        raise ValueError("the free plant is not asymptotically stable: its tail cost is unbounded")
    return lyapunov(model.A.T, q)  # Aᵀ P + P A + Q = 0


def interval_inputs(z: np.ndarray, coeffs: np.ndarray, v: np.ndarray) -> np.ndarray:
    """p = [z; c; v; 1] of one interval (IntervalCost)."""
    return np.concatenate([z, coeffs, v, [1.0]])


def score(cost: IntervalCost, tail: np.ndarray, model: ContinuousModel, z0, coeffs, forces) -> dict:
    """The exact objective of a held-force history on the model: z0 (n_z; the plant and filters at
    t = 0), coeffs (12 × N, the runway cubics per output interval, optimize.bound.runway_cubics),
    forces (N × 3, N, held over each output interval). {J, J_record, tail_share, integral, tail,
    terms (per TERMS the record's integral / T, and `tail` / T: they sum to J), duration_s, z_end,
    unit}: J = (∫₀ᵀ + tail)/T in (m/s²)², the integrals in (m/s²)²·s."""
    coeffs = np.asarray(coeffs, float)
    v = np.asarray(forces, float) / model.force_limit[None, :]
    n = coeffs.shape[1]
    if v.shape != (n, N_FORCE):
        raise ValueError(f"forces must be one row of 3 per output interval ({n}), got shape {v.shape}")
    p = np.empty((cost.n_p, n))
    p[cost.n_z:] = np.vstack([coeffs, v.T, np.ones((1, n))])
    z = np.asarray(z0, float).copy()
    a, rest = cost.M[:, :cost.n_z], cost.M[:, cost.n_z:] @ p[cost.n_z:]
    # the recursion z⁺ = M p (sequential), then every interval's cost at once
    for k in range(n):
        p[:cost.n_z, k] = z
        z = a @ z + rest[:, k]
    per_term = {term: float(np.einsum("ik,ij,jk->", p, q, p)) for term, q in cost.terms.items()}
    integral = sum(per_term.values())
    r_end = coeffs.reshape(4, N_RUNWAY, n)[:, :, -1].sum(axis=0)  # the runway at the record's end
    delta = z - model.equilibrium(r_end)
    tail = float(delta @ tail @ delta)
    duration = n * cost.dt
    terms = {k: v_ / duration for k, v_ in per_term.items()}
    terms["tail"] = tail / duration
    return {"J": (integral + tail) / duration, "J_record": integral / duration,
            "tail_share": tail / (integral + tail) if integral + tail > 0 else 0.0, "integral": integral,
            "tail": tail, "terms": terms, "duration_s": duration,
            "z_end": z, "unit": "(m/s²)²"}


@lru_cache(maxsize=8)
def _cached(parameters_key: bytes, weights, force_key: bytes, coupling: str, dt: float):
    parameters = np.frombuffer(parameters_key, dtype=float)
    model = continuous_model(parameters, weights, np.frombuffer(force_key, dtype=float), coupling)
    return model, interval_cost(model, dt), tail_matrix(model)


def scorer(parameters, weights, force_limit, dt: float, coupling: str = "consistent"):
    """(model, IntervalCost, tail P) for these parameters, weights (a frozen dataclass), force limit
    and output step: built once per distinct key (an LRU), so scoring many records never rebuilds."""
    p = np.ascontiguousarray(np.asarray(parameters, float).ravel()).tobytes()
    f = np.ascontiguousarray(np.broadcast_to(np.asarray(force_limit, float), (N_FORCE,))).tobytes()
    return _cached(p, weights, f, coupling, float(dt))


def initial_state(model: ContinuousModel, x0) -> np.ndarray:
    """z0: the plant at x0 (12), the filters at rest."""
    z = np.zeros(model.n_z)
    z[:N_PLANT] = np.asarray(x0, float)[:N_PLANT]
    return z


def score_forces(parameters, weights, force_limit, grid, coeffs, forces, x0, coupling: str = "consistent") -> dict:
    """`score` of a force history held over each output interval of `grid` (forces N × 3, one row per
    output interval; a control-interval history repeated with np.repeat) from the plant state x0."""
    model, cost, tail = scorer(parameters, weights, force_limit, grid.output_dt, coupling)
    return score(cost, tail, model, initial_state(model, x0), coeffs, forces)


def record_forces(columns, n_intervals: int) -> np.ndarray:
    """The forces of a record (force_nose/left/right columns, N; zeros where a gear has none, the
    passive gear) at its first n_intervals samples: one row per output interval, each held over it."""
    out = np.zeros((n_intervals, N_FORCE))
    for i, g in enumerate(GEARS):
        if f"force_{g}" in columns:
            out[:, i] = np.asarray(columns[f"force_{g}"], float)[:n_intervals]
    return out


def score_record(parameters, weights, force_limit, grid, coeffs, columns, x0, coupling: str = "consistent") -> dict:
    """`score_forces` of a simulated record's forces (`record_forces`), re-run on the linear plant
    from x0: the exact J of any controller alike, exact where its force is held over each output
    step (every sampled law: the bound, LQR, MPC); a continuously varying force (a PID through its
    servo, a sky-hook with its lag) is taken as held over each output step (its error of O(Δt))."""
    return score_forces(parameters, weights, force_limit, grid, coeffs, record_forces(columns, grid.n_intervals),
                        x0, coupling)


__all__ = ["AXES", "TERMS", "ContinuousModel", "IntervalCost", "analogue_filter", 
           "continuous_model", "initial_state", "interval_cost", "interval_inputs", "record_forces", "score", "score_forces",
           "score_record", "scorer",
           "tail_matrix", "van_loan"]
