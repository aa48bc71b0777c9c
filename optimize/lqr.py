"""The LQR anchor of the MPC (issue 12, item 2): the infinite-horizon discrete LQR of the forced
plant, the force per gear held over each control interval Δt_c = m·Δt (Δt the output step), with
the comfort objective of optimize.bound as output weights on the ISO 2631 weighted accelerations
carried as filter states (the lifted model, the MPC's `model="lifted"`); and the exact LQR in
deviation coordinates with the exact cost (below), whose model, cost and P the MPC shares by default.
The reference an MPC with no active constraint must equal.

Lifted model (`lifted_step`). optimize.bound.augmented_step gives the exact map over one output
interval of the augmented state z = [x (12 plant states); s (filter states)] with the force held
(z_{i+1} = Ā z_i + B̄_F F + B̄_r r_i + ē, o_i = C̄ z_i + D̄_F F + D̄_r r_i + ō). Over a control
interval the force is held for m output intervals, so the map is z⁺ = Ā^m z + Q_m F + (runway), and
the m output samples i = 0 … m−1 of the interval are o_i = G_i z + H_i F + (runway), G_i = C̄ Ā^i,
H_i = C̄ Q_i + D̄_F. The state is extended by the previous force F⁻ (so that a force-rate weight is a
stage cost): z̃ = [z; F⁻/F_max], input v = F/F_max (order one).

Cost per control interval (a sum over its m output samples, as the bound's objective is a sum over
samples; the same weights, `MpcWeights`):

    ℓ = Σ_i o_iᵀ W o_i + m·w_F Σ_g v_g² + m·w_Ḟ Σ_g (v_g − v⁻_g)²,

W diagonal: w·k² on the three weighted accelerations (k the seated factors), w_s on the strut
deflections, 0 on the tyre forces. Stacking the m samples, Q = CᵀWC, N = CᵀWD, R = DᵀWD + R_F.

The discrete algebraic Riccati equation is solved by the structure-preserving doubling algorithm
(`solve_dare`; Chu, Fan, Lin, Wang 2004), quadratically convergent, in NumPy. Kept rather than
scipy.linalg.solve_discrete_are because it wins where it runs: on the 32-state exact LQR it takes
2.5 ms against SciPy's 7.6 ms, with a residual of 3e-15 of ‖P‖ against SciPy's 4e-14
(benchmarks/bench_numerics.py). The tests check it against the equation's residual and closed forms. F = −K z̃ (N) with K = (R + BᵀPB)⁻¹(BᵀPA + Nᵀ)
in scaled units, rescaled to N.

Valve lag (`valve_lag` τ > 0): a first-order lag on each force, ḟ = (u − f)/τ, as three more
states discretised with the plant (`lagged_augmented_step`); the input is then the demanded force.

Exact LQR (`exact_lqr`, issue 20 item 3: the gear type `lqr`). The LQR posed on the comfort
problem itself: deviation coordinates δ = [x − X r; s] about the runway-following equilibrium (X r:
the plant at rest on the runway r under the wheels; optimize.exact_cost.ContinuousModel), the
analogue ISO filters s of the true accelerations, and the stage cost the continuous cost's exact
integral over the control interval (optimize.exact_cost.van_loan), so the gain depends on Δt_c
alone, never on a sample step. The MPC (optimize.mpc, its default model) predicts with the same
model (`exact_step_model`: the same interval exponential, `deviation_interval`, plus the strut and
tyre rows at its constraint samples and the cost's cross terms with a previewed ṙ) and takes its
Riccati P as terminal cost; the lifted LQR above is the anchor of the MPC's `model="lifted"`.

What not: no constraints (the LQR is the unconstrained anchor), no simulation, no file I/O; only
models.*, optimize.bound and optimize.exact_cost are imported.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from activegear.models.controllers.sampled import forced_plant_system
from activegear.models.discretise import balanced_expm
from activegear.models.exact import affine_terms, discrete_matrices
from activegear.models.parameters import GEARS

from .bound import AXES, N_PLANT, N_RUNWAY, OUTPUT_ROWS, augmented_step, runway_feedthrough, with_filters
from .exact_cost import continuous_model, van_loan

N_FORCE = 3
SDA_TOLERANCE = 1e-13  # relative change of the Riccati iterate at which the doubling stops
SDA_MAX_ITER = 100  # doubling steps (each squares the horizon: 100 is far beyond any need)


@dataclass(frozen=True)
class MpcWeights:
    """Weights of the MPC's and the LQR's cost (module docstring): bounce, pitch, roll on (k·a_w)²
    (dimensionless), strut in (m/s²)² per m² of strut deflection, per gear; force in (m/s²)² per
    unit (F/F_max)², per gear (> 0: R positive definite); force_rate in (m/s²)² per unit
    ((F_k − F_{k−1})/F_max)², per gear and control interval. Unlike optimize.bound.Weights all the
    response weights may be 0 (then the optimum is no force: the passive gear)."""

    bounce: float = 1.0
    pitch: float = 1.0
    roll: float = 1.0
    strut: float = 0.0
    force: float = 1e-6
    force_rate: float = 0.0

    def __post_init__(self):
        for name in ("bounce", "pitch", "roll", "strut", "force", "force_rate"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0:
                raise ValueError(f"weights.{name} must be a finite number ≥ 0, got {value!r}")
        if self.force <= 0:
            raise ValueError(f"weights.force must be > 0 (it makes the problem strictly convex), got {self.force!r}")

    def output_weights(self) -> np.ndarray:
        """The diagonal of W over OUTPUT_ROWS (weighted bounce, pitch, roll; strut ×3; tyre ×3)."""
        w = np.zeros(len(OUTPUT_ROWS))
        for j, (key, _, _, factor) in enumerate(AXES):
            w[j] = getattr(self, key) * factor ** 2
        w[3:6] = self.strut
        return w


@dataclass(frozen=True)
class LiftedStep:
    """The per-control-interval model (module docstring), in the scaled input v = F/F_max.
    n_z: augmented state without F⁻; A (n_z × n_z) = Ā^m; B (n_z × 3) on v; Br (n_z × 12m) on the
    interval's runway cubics (12 per output interval, c0..c3 of nose/left/right, interval after
    interval); e (n_z) the drift; G (m × n_o × n_z), H (m × n_o × 3), J (m × n_o × 12m), c (m × n_o):
    the outputs OUTPUT_ROWS at the interval's samples i = 0 … m−1. force_limit (N, per gear)."""

    m: int
    output_dt: float
    n_z: int
    A: np.ndarray
    B: np.ndarray
    Br: np.ndarray
    e: np.ndarray
    G: np.ndarray
    H: np.ndarray
    J: np.ndarray
    c: np.ndarray
    force_limit: np.ndarray

    @property
    def control_dt(self) -> float:
        return self.m * self.output_dt


def lagged_augmented_step(parameters, output_dt: float, coupling: str, valve_lag: float) -> dict:
    """optimize.bound.augmented_step with a first-order lag on each force, ḟ = (u − f)/τ (τ =
    valve_lag s > 0): the state [x (12); f (3, N); filters], the input u the demanded force, held;
    one matrix exponential of the plant with its lag states (models.exact.discrete_matrices), so
    exact as the bound's. The same keys (n_z counts the lag states)."""
    tau = float(valve_lag)
    terms = affine_terms(forced_plant_system(coupling), parameters)
    n, f = N_PLANT, slice(N_PLANT, N_PLANT + N_FORCE)
    forces = slice(N_RUNWAY, N_RUNWAY + N_FORCE)  # the force columns of the plant's inputs
    if np.any(terms["B_wdot"][:, forces]) or np.any(terms["D_wdot"][:, forces]):
        raise ValueError("the forced plant depends on the force's rate: a lag state cannot replace its input")
    lag = {"A": np.zeros((n + N_FORCE, n + N_FORCE)), "B_w": np.zeros((n + N_FORCE, 6)),
           "B_wdot": np.zeros((n + N_FORCE, 6)), "f0": np.concatenate([terms["f0"], np.zeros(N_FORCE)])}
    lag["A"][:n, :n] = terms["A"]
    lag["A"][:n, f] = terms["B_w"][:, forces]
    lag["A"][f, f] = -np.eye(N_FORCE) / tau
    lag["B_w"][:n, :N_RUNWAY] = terms["B_w"][:, :N_RUNWAY]
    lag["B_w"][f, forces] = np.eye(N_FORCE) / tau
    lag["B_wdot"][:n, :N_RUNWAY] = terms["B_wdot"][:, :N_RUNWAY]
    d = discrete_matrices(lag, output_dt)
    c_y = np.hstack([terms["C"], terms["D"][:, forces]])  # the outputs see the lagged force

    def out_rows(rows):
        return (c_y[rows], np.zeros((len(rows), N_FORCE)),
                runway_feedthrough(terms["D"], terms["D_wdot"], rows, output_dt), terms["y0"][rows])

    return with_filters(d["A_d"], d["E"][:, [N_RUNWAY + i for i in range(N_FORCE)]],
                        d["E"][:, [j * 6 + i for j in range(4) for i in range(N_RUNWAY)]], d["e0"], out_rows,
                        list(forced_plant_system(coupling).output_names), output_dt)


def lifted_step(parameters, output_dt: float, m: int, force_limit, coupling: str = "consistent",
                valve_lag: float = 0.0) -> LiftedStep:
    """The lifted model over a control interval of m output steps of output_dt (s), force limit
    F_max (N, per gear or one for all) scaling the input. parameters: AircraftParameters.vector().
    valve_lag (s, ≥ 0): a first-order lag on each force (`lagged_augmented_step`; its three states
    follow the plant's in z); 0: none (the force acts as demanded)."""
    if int(m) != m or m < 1:
        raise ValueError(f"the control interval must be a whole number ≥ 1 of output steps, got {m!r}")
    m = int(m)
    f_lim = np.broadcast_to(np.asarray(force_limit, float), (N_FORCE,)).copy()
    if np.any(~np.isfinite(f_lim)) or np.any(f_lim <= 0):
        raise ValueError(f"the force limit must be finite and > 0 per gear, got {f_lim}")
    if not np.isfinite(valve_lag) or valve_lag < 0:
        raise ValueError(f"the valve lag must be ≥ 0 s, got {valve_lag!r}")
    step = (lagged_augmented_step(parameters, output_dt, coupling, valve_lag) if valve_lag > 0
            else augmented_step(parameters, output_dt, coupling))
    a, c_out = step["A"], step["C"]
    bf = step["B_F"] * f_lim[None, :]
    df = step["D_F"] * f_lim[None, :]
    n_z, n_o, n_r = step["n_z"], c_out.shape[0], 4 * N_RUNWAY
    G = np.empty((m, n_o, n_z))
    H = np.empty((m, n_o, N_FORCE))
    J = np.zeros((m, n_o, n_r * m))
    c = np.empty((m, n_o))
    power = np.eye(n_z)
    q_u = np.zeros((n_z, N_FORCE))  # z_i's dependence on v
    q_r = np.zeros((n_z, n_r * m))  # on the runway cubics
    drift = np.zeros(n_z)
    for i in range(m):
        G[i] = c_out @ power
        H[i] = c_out @ q_u + df
        J[i] = c_out @ q_r
        J[i][:, i * n_r:(i + 1) * n_r] += step["D_r"]
        c[i] = c_out @ drift + step["o"]
        power = a @ power
        q_u = a @ q_u + bf
        q_r = a @ q_r
        q_r[:, i * n_r:(i + 1) * n_r] += step["B_r"]
        drift = a @ drift + step["e"]
    return LiftedStep(m, float(output_dt), n_z, power, q_u, q_r, drift, G, H, J, c, f_lim)


def extended_cost(model: LiftedStep, weights: MpcWeights) -> dict:
    """The stage cost ℓ(z̃, v) = [z̃; v]ᵀ [[Q, N], [Nᵀ, R]] [z̃; v] of the module docstring on the
    extended state z̃ = [z; v⁻] (n_z + 3) and v (3): {Q, N, R}; and the extended dynamics
    {A, B} (z̃⁺ = A z̃ + B v, runway aside)."""
    w = weights.output_weights()
    n_z, m = model.n_z, model.m
    nx = n_z + N_FORCE
    q = np.zeros((nx, nx))
    cross = np.zeros((nx, N_FORCE))
    r = np.zeros((N_FORCE, N_FORCE))
    for i in range(m):
        q[:n_z, :n_z] += model.G[i].T @ (w[:, None] * model.G[i])
        cross[:n_z] += model.G[i].T @ (w[:, None] * model.H[i])
        r += model.H[i].T @ (w[:, None] * model.H[i])
    r += m * weights.force * np.eye(N_FORCE)
    if weights.force_rate:  # m·w_Ḟ |v − v⁻|²
        wr = m * weights.force_rate
        q[n_z:, n_z:] += wr * np.eye(N_FORCE)
        cross[n_z:] -= wr * np.eye(N_FORCE)
        r += wr * np.eye(N_FORCE)
    a = np.zeros((nx, nx))
    a[:n_z, :n_z] = model.A
    b = np.zeros((nx, N_FORCE))
    b[:n_z] = model.B
    b[n_z:] = np.eye(N_FORCE)
    sym = lambda x: 0.5 * (x + x.T)  # noqa: E731
    return {"Q": sym(q), "N": cross, "R": sym(r), "A": a, "B": b}


def solve_dare(a, b, q, r, s=None, tolerance: float = SDA_TOLERANCE, max_iter: int = SDA_MAX_ITER) -> np.ndarray:
    """P of the discrete algebraic Riccati equation
    P = AᵀPA − (AᵀPB + S)(R + BᵀPB)⁻¹(BᵀPA + Sᵀ) + Q by the structure-preserving doubling
    algorithm on the cross-term-free form (A − BR⁻¹Sᵀ, Q − SR⁻¹Sᵀ). Needs R > 0, (A, B) stabilisable
    and the unobservable modes of (Q − SR⁻¹Sᵀ, A − BR⁻¹Sᵀ) inside the unit circle. Raises
    ValueError when the doubling does not converge in max_iter steps."""
    a, b, q, r = (np.asarray(v, float) for v in (a, b, q, r))
    n = a.shape[0]
    s = np.zeros((n, b.shape[1])) if s is None else np.asarray(s, float)
    r_inv_st = np.linalg.solve(r, s.T)
    a_k = a - b @ r_inv_st
    h_k = q - s @ r_inv_st
    h_k = 0.5 * (h_k + h_k.T)
    g_k = b @ np.linalg.solve(r, b.T)
    g_k = 0.5 * (g_k + g_k.T)
    eye = np.eye(n)
    for _ in range(max_iter):
        w = eye + g_k @ h_k
        w_a = np.linalg.solve(w, a_k)  # (I + G H)⁻¹ A
        w_g = np.linalg.solve(w, g_k)  # (I + G H)⁻¹ G
        h_next = h_k + a_k.T @ h_k @ w_a
        g_k = g_k + a_k @ w_g @ a_k.T
        a_k = a_k @ w_a
        h_next = 0.5 * (h_next + h_next.T)
        g_k = 0.5 * (g_k + g_k.T)
        change = np.linalg.norm(h_next - h_k) / max(np.linalg.norm(h_next), np.finfo(float).tiny)
        h_k = h_next
        if change < tolerance:
            return h_k
    raise ValueError(f"the Riccati doubling did not converge in {max_iter} steps (last relative change {change:.3g}): "
                     "is the plant stabilisable and the cost detectable?")


@dataclass(frozen=True)
class LqrSolution:
    """The LQR on the extended state z̃ = [z; F⁻/F_max]: P (Riccati solution, scaled units; the
    cost-to-go z̃ᵀPz̃ in the sum-over-samples units of the stage cost), K_scaled (v = −K_scaled z̃)
    and K (N: F = −K z̃, F_max·K_scaled), the closed-loop spectral radius of A − B K_scaled, and the
    model and cost matrices it was computed from."""

    P: np.ndarray
    K_scaled: np.ndarray
    K: np.ndarray
    spectral_radius: float
    model: LiftedStep
    cost: dict


def lqr(model: LiftedStep, weights: MpcWeights) -> LqrSolution:
    """The infinite-horizon discrete LQR of the lifted model with the weights (module docstring)."""
    cost = extended_cost(model, weights)
    a, b, q, r, s = cost["A"], cost["B"], cost["Q"], cost["R"], cost["N"]
    p = solve_dare(a, b, q, r, s)
    k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a + s.T)
    rho = float(np.max(np.abs(np.linalg.eigvals(a - b @ k))))
    return LqrSolution(p, k, model.force_limit[:, None] * k, rho, model, cost)


@dataclass(frozen=True)
class ExactLqr:
    """The LQR posed in deviation coordinates with the exact cost (module docstring, "Exact LQR").
    State z̃ = [δ (n_z: x − X r on the plant, the analogue filter states); v⁻ (3, only with a force-rate
    weight)], input v = F/F_max held over control_dt (s). A, B_v, B_rdot: the exact map over the
    interval (z̃⁺ = A z̃ + B_v v + B_rdot ṙ, ṙ (m/s) the runway's rate held over the interval: its
    ramp); cost {Q, N, R} in (m/s²)²·s per interval (the integral of the continuous cost, Van Loan);
    P the Riccati solution, K_scaled (v = −K_scaled z̃), K (N), spectral_radius of A − B_v K_scaled;
    model the optimize.exact_cost.ContinuousModel (X, force_limit)."""

    control_dt: float
    A: np.ndarray
    B_v: np.ndarray
    B_rdot: np.ndarray
    cost: dict
    P: np.ndarray
    K_scaled: np.ndarray
    K: np.ndarray
    spectral_radius: float
    model: object
    n_delta: int


def exact_lqr(parameters, control_dt: float, weights: MpcWeights, force_limit, coupling: str = "consistent") -> ExactLqr:
    """The discrete LQR whose stage cost is the continuous cost's exact integral over the control
    interval (no output step enters: the gain depends on control_dt only). Deviation coordinates
    about the runway-following equilibrium (the plant at X r, struts static, accelerations and
    filters at rest), so the runway's height is never fought; only its rate drives δ."""
    h = float(control_dt)
    model = continuous_model(parameters, weights, force_limit, coupling)
    n = model.n_z
    phi, q_d, _ = deviation_interval(model, h)
    a_d, b_v, b_r = phi[:n, :n], phi[:n, n:n + N_FORCE], phi[:n, n + N_FORCE:]
    q, cross, r = q_d[:n, :n], q_d[:n, n:n + N_FORCE], q_d[n:n + N_FORCE, n:n + N_FORCE]
    if weights.force_rate:  # h·w_Ḟ |v − v⁻|² per interval: the state carries v⁻
        wr = h * weights.force_rate
        nx = n + N_FORCE
        a = np.zeros((nx, nx))
        a[:n, :n] = a_d
        b = np.vstack([b_v, np.eye(N_FORCE)])
        br = np.vstack([b_r, np.zeros((N_FORCE, N_RUNWAY))])
        qq = np.zeros((nx, nx))
        qq[:n, :n] = q
        qq[n:, n:] = wr * np.eye(N_FORCE)
        cc = np.vstack([cross, -wr * np.eye(N_FORCE)])
        q, cross, r, a_d, b_v, b_r = qq, cc, r + wr * np.eye(N_FORCE), a, b, br
    sym = lambda x: 0.5 * (x + x.T)  # noqa: E731
    q, r = sym(q), sym(r)
    p = solve_dare(a_d, b_v, q, r, cross)
    k = np.linalg.solve(r + b_v.T @ p @ b_v, b_v.T @ p @ a_d + cross.T)
    rho = float(np.max(np.abs(np.linalg.eigvals(a_d - b_v @ k))))
    return ExactLqr(h, a_d, b_v, b_r, {"A": a_d, "B": b_v, "Q": q, "N": cross, "R": r}, p, k,
                    model.force_limit[:, None] * k, rho, model, n)


def deviation_generator(model, control_dt: float) -> np.ndarray:
    """G ((n_z + 6)²) of ξ = [δ; v; ṙ] in s = t/h (h = control_dt s): δ̇ = A δ + B_v v + (B_ṙ − [X; 0]) ṙ,
    v and ṙ held (the runway's ramp over the interval) — the exact LQR's and the MPC's interval."""
    h = float(control_dt)
    n = model.n_z
    x_eq = np.zeros((n, N_RUNWAY))
    x_eq[:N_PLANT] = model.X
    size = n + 2 * N_FORCE
    g = np.zeros((size, size))
    g[:n, :n] = h * model.A
    g[:n, n:n + N_FORCE] = h * model.B_v
    g[:n, n + N_FORCE:] = h * (model.B_rdot - x_eq)
    return g


def deviation_interval(model, control_dt: float, rate_rows: bool = False) -> tuple:
    """(Φ, Q_d, G) over one control interval on ξ = [δ; v; ṙ] (`deviation_generator`): Φ = e^G and
    Q_d = ∫ ξᵀ Q_c ξ dt ((m/s²)²·s), Q_c the cost rows on δ and v (the exact LQR's); with rate_rows
    also the rows' ṙ columns (the strut rows' D_ṙ: the MPC's linear term in a previewed ṙ; the
    δ and v blocks of Q_d are the same either way, ṙ being held)."""
    h = float(control_dt)
    n = model.n_z
    l_z = np.vstack([model.rows[t][0] for t in model.rows])
    l_v = np.vstack([model.rows[t][3] for t in model.rows])
    parts = [l_z, l_v]
    if rate_rows:
        parts.append(np.vstack([model.rows[t][2] for t in model.rows]))
    big = np.hstack(parts)
    size = n + 2 * N_FORCE
    g = deviation_generator(model, h)
    q_c = np.zeros((size, size))
    q_c[:big.shape[1], :big.shape[1]] = h * big.T @ big
    phi, q_d = van_loan(g, q_c)
    return phi, q_d, g


@dataclass(frozen=True)
class ExactStep(LiftedStep):
    """The MPC's per-control-interval model in deviation coordinates (the exact LQR's, module
    docstring "Exact LQR"), in the fields of LiftedStep: n_z = n_δ (plant deviation x − X r, analogue
    filters); A, B (on v = F/F_max) the exact map over control_dt = m·output_dt (s); Br (n_z × 6) on
    the stage's runway data ρ = [r (m, at the interval's start); ṙ (m/s, its ramp over the
    interval)] (only ṙ drives δ); e = 0. G, H, J (on ρ), c: OUTPUT_ROWS at the interval's samples
    i·output_dt, i = 0 … m−1 (a_w rows: the filters'; strut and tyre rows: the plant's outputs with
    x = δ + X(r + i·output_dt·ṙ), exact). q_d: the interval's Van Loan cost on [δ; v; ṙ]
    ((m/s²)²·s, ṙ rows included); X (12 × 3); force_limit (N)."""

    q_d: np.ndarray
    X: np.ndarray
    continuous: object


N_STAGE_RUNWAY = 2 * N_RUNWAY  # ρ = [r; ṙ] per stage of ExactStep


def exact_step_model(parameters, output_dt: float, m: int, weights: MpcWeights, force_limit,
                     coupling: str = "consistent") -> ExactStep:
    """ExactStep over a control interval of m output steps of output_dt (s) (its docstring)."""
    if int(m) != m or m < 1:
        raise ValueError(f"the control interval must be a whole number ≥ 1 of output steps, got {m!r}")
    m, h = int(m), m * float(output_dt)
    model = continuous_model(parameters, weights, force_limit, coupling)
    n = model.n_z
    phi, q_d, g = deviation_interval(model, h, rate_rows=True)
    system = forced_plant_system(coupling)
    terms = affine_terms(system, parameters)
    names = list(system.output_names)
    factors = np.array([a[3] for a in AXES])
    rows_c = np.zeros((len(OUTPUT_ROWS), n))
    rows_c[:3] = factors[:, None] * model.a_w_rows
    idx = [names.index(f"strut_{gg}") for gg in GEARS] + [names.index(f"tyre_force_{gg}") for gg in GEARS]
    c_y, d_r = terms["C"][idx], terms["D"][idx][:, :N_RUNWAY]
    d_rdot, d_f, y0 = terms["D_wdot"][idx][:, :N_RUNWAY], terms["D"][idx][:, N_RUNWAY:], terms["y0"][idx]
    at_r = c_y @ model.X + d_r  # the outputs' dependence on the runway at the equilibrium (0 for struts, tyres)
    n_o = len(OUTPUT_ROWS)
    G = np.zeros((m, n_o, n))
    H = np.zeros((m, n_o, N_FORCE))
    J = np.zeros((m, n_o, N_STAGE_RUNWAY))
    c = np.zeros((m, n_o))
    for i in range(m):
        e_i = balanced_expm(g * (i / m)) if i else np.eye(g.shape[0])
        G[i, :3] = rows_c[:3] @ e_i[:n, :n]
        H[i, :3] = rows_c[:3] @ e_i[:n, n:n + N_FORCE]
        J[i, :3, N_RUNWAY:] = rows_c[:3] @ e_i[:n, n + N_FORCE:]
        G[i, 3:] = c_y @ e_i[:N_PLANT, :n]
        H[i, 3:] = c_y @ e_i[:N_PLANT, n:n + N_FORCE] + d_f * model.force_limit[None, :]
        J[i, 3:, :N_RUNWAY] = at_r
        J[i, 3:, N_RUNWAY:] = c_y @ e_i[:N_PLANT, n + N_FORCE:] + i * float(output_dt) * at_r + d_rdot
        c[i, 3:] = y0
    br = np.zeros((n, N_STAGE_RUNWAY))
    br[:, N_RUNWAY:] = phi[:n, n + N_FORCE:]
    return ExactStep(m, float(output_dt), n, phi[:n, :n], phi[:n, n:n + N_FORCE], br, np.zeros(n), G, H, J, c,
                     model.force_limit, q_d, model.X, model)


__all__ = ["MpcWeights", "LiftedStep", "LqrSolution", "ExactLqr", "ExactStep", "exact_lqr", "exact_step_model", "deviation_interval", "extended_cost", "lagged_augmented_step", "lifted_step", "lqr",
           "solve_dare",
           "N_PLANT", "N_FORCE"]
