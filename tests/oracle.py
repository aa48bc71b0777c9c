"""An independent NumPy/SciPy implementation of the model (docs/model.md §1–2), the reference the
CasADi plant and simulator are tested against. Written from the model's specification, element by
element, not from the code; it imports nothing from
models.plant or models.simulation. No file I/O.
"""
from __future__ import annotations

import numpy as np
from scipy import integrate, linalg

GEARS = ("nose", "left", "right")
COUPLINGS = ("consistent", "paper")


def _gear_triplets(values: dict, stem: str) -> tuple[float, float, float]:
    return values[f"{stem}1"], values[f"{stem}2"], values[f"{stem}3"]


def _assemble(strut: tuple, tyre: tuple, a: float, b: float, d: float, e: float) -> np.ndarray:
    """The 6×6 stiffness (or damping) matrix | Tᵀ S T  −Tᵀ S ; −S T  S + Tt | with S = diag(strut),
    Tt = diag(tyre), written out entry by entry (docs/model.md §2; the paper's R1…R6, with T rows
    (1, −a, −h), (1, b, −d), (1, b, e) and h = d − e)."""
    s1, s2, s3 = strut
    t1, t2, t3 = tyre
    h = d - e
    x = np.zeros((6, 6))
    # body–body block Tᵀ S T
    x[0, 0] = s1 + s2 + s3
    x[0, 1] = -a * s1 + b * s2 + b * s3
    x[0, 2] = -h * s1 - d * s2 + e * s3
    x[1, 1] = a * a * s1 + b * b * s2 + b * b * s3
    x[1, 2] = h * a * s1 - d * b * s2 + e * b * s3
    x[2, 2] = h * h * s1 + d * d * s2 + e * e * s3
    # body–wheel block −Tᵀ S: column i is −s_i times row i of T
    x[0, 3], x[0, 4], x[0, 5] = -s1, -s2, -s3
    x[1, 3], x[1, 4], x[1, 5] = a * s1, -b * s2, -b * s3
    x[2, 3], x[2, 4], x[2, 5] = h * s1, d * s2, -e * s3
    # wheel–wheel block S + Tt
    x[3, 3], x[4, 4], x[5, 5] = s1 + t1, s2 + t2, s3 + t3
    upper = np.triu_indices(6, 1)
    x[(upper[1], upper[0])] = x[upper]
    return x


def oracle_matrices(values: dict, coupling: str = "consistent"):
    """(M, C, K, B_t, B_a) of M ẍ + C ẋ + K x = B_t (Kt u_g + Ct u̇_g) + B_a F_a (docs/model.md §2)."""
    if coupling not in COUPLINGS:
        raise ValueError(f"coupling must be one of {COUPLINGS}, got {coupling!r}")
    v = values
    a, b, d, e = v["a"], v["b"], v["d"], v["e"]
    h = d - e
    mass = np.diag([v["M"], v["Iyy"], v["Ixx"], v["m1"], v["m2"], v["m3"]])
    stiffness = _assemble(_gear_triplets(v, "ks"), _gear_triplets(v, "kt"), a, b, d, e)
    damping = _assemble(_gear_triplets(v, "cs"), _gear_triplets(v, "ct"), a, b, d, e)
    b_tyre = np.zeros((6, 3))
    b_tyre[3, 0] = b_tyre[4, 1] = b_tyre[5, 2] = 1.0
    b_active = np.zeros((6, 3))
    if coupling == "consistent":
        # [Tᵀ ; −I]: the force of gear i pushes the fuselage up at gear i's attachment
        b_active[0] = (1.0, 1.0, 1.0)
        b_active[1] = (-a, b, b)
        b_active[2] = (-h, -d, e)
        b_active[3, 0] = b_active[4, 1] = b_active[5, 2] = -1.0
    else:
        # the paper's eqs 1–12: [−I ; I]
        b_active[0, 0] = b_active[1, 1] = b_active[2, 2] = -1.0
        b_active[3, 0] = b_active[4, 1] = b_active[5, 2] = 1.0
    return mass, damping, stiffness, b_tyre, b_active


_CACHE: dict = {}


def _model(values: dict, coupling: str = "consistent") -> dict:
    """Matrices plus the pieces the right-hand side needs, cached by parameter values."""
    key = (tuple(sorted(values.items())), coupling)
    if key not in _CACHE:
        mass, damping, stiffness, b_tyre, b_active = oracle_matrices(values, coupling)
        inv_mass = 1.0 / np.diag(mass)
        kt = np.array(_gear_triplets(values, "kt"))
        ct = np.array(_gear_triplets(values, "ct"))
        a_matrix = np.block([[np.zeros((6, 6)), np.eye(6)],
                             [-inv_mass[:, None] * stiffness, -inv_mass[:, None] * damping]])
        _CACHE[key] = {"M": mass, "C": damping, "K": stiffness, "B_t": b_tyre, "B_a": b_active,
                       "inv_mass": inv_mass, "kt": kt, "ct": ct, "A": a_matrix}
    return _CACHE[key]


def _force_at(force, t) -> np.ndarray:
    if force is None:
        return np.zeros(3)
    return np.asarray(force(t) if callable(force) else force, dtype=float)


def oracle_accelerations(values: dict, q, qdot, ground, ground_rate, force=None,
                         coupling: str = "consistent") -> np.ndarray:
    """q̈ = M⁻¹ (B_t (Kt u_g + Ct u̇_g) + B_a F − C q̇ − K q). Arrays may be (6,)/(3,) or (n, 6)/(n, 3)."""
    m = _model(values, coupling)
    force = np.zeros(3) if force is None else np.asarray(force, dtype=float)
    rhs = ((np.asarray(ground) * m["kt"] + np.asarray(ground_rate) * m["ct"]) @ m["B_t"].T
           + force @ m["B_a"].T - np.asarray(qdot) @ m["C"].T - np.asarray(q) @ m["K"].T)
    return rhs * m["inv_mass"]


def oracle_rhs(t, y, values: dict, runway, coupling: str = "consistent", force=None) -> np.ndarray:
    """ẏ for solve_ivp, y = [u, θ, φ, u1, u2, u3, rates]; the runway at the exact time t.
    `force`: None, a constant 3-vector (N) or a function of t."""
    tt = np.array([t], dtype=float)
    ground = runway.elevation(tt)[0]
    ground_rate = runway.elevation_rate(tt)[0]
    qddot = oracle_accelerations(values, y[:6], y[6:], ground, ground_rate, _force_at(force, t), coupling)
    return np.concatenate([y[6:], qddot])


def oracle_jacobian(values: dict, coupling: str = "consistent") -> np.ndarray:
    """∂ẏ/∂y = [0 I; −M⁻¹K −M⁻¹C] (the plant is linear)."""
    return _model(values, coupling)["A"].copy()


def _columns(values: dict, t, states, ground, ground_rate, forces, coupling) -> dict:
    """Named outputs (docs/model.md §1: strut s = T x_b − x_w extension positive, tyre δ = u_g − x_w)."""
    v = values
    a, b, d, e = v["a"], v["b"], v["d"], v["e"]
    h = d - e
    q, qdot = states[:, :6], states[:, 6:]
    qddot = oracle_accelerations(values, q, qdot, ground, ground_rate, forces, coupling)
    u, th, ph = q[:, 0], q[:, 1], q[:, 2]
    du, dth, dph = qdot[:, 0], qdot[:, 1], qdot[:, 2]
    attachment = np.column_stack([u - a * th - h * ph, u + b * th - d * ph, u + b * th + e * ph])
    attachment_rate = np.column_stack([du - a * dth - h * dph, du + b * dth - d * dph, du + b * dth + e * dph])
    out = {"t": np.asarray(t, dtype=float), "states": states,
           "bounce": u, "pitch": th, "roll": ph,
           "bounce_acc": qddot[:, 0], "pitch_acc": qddot[:, 1], "roll_acc": qddot[:, 2]}
    for i, gear in enumerate(GEARS):
        out[f"ug_{gear}"] = ground[:, i]
        out[f"wheel_{gear}"] = q[:, 3 + i]
        out[f"wheel_acc_{gear}"] = qddot[:, 3 + i]
        out[f"strut_{gear}"] = attachment[:, i] - q[:, 3 + i]
        out[f"strut_rate_{gear}"] = attachment_rate[:, i] - qdot[:, 3 + i]
        out[f"tyre_compression_{gear}"] = ground[:, i] - q[:, 3 + i]
        out[f"force_{gear}"] = forces[:, i]
    return out


def piecewise_solve(rhs, y0, t_eval, breakpoints, options: dict, label: str):
    """solve_ivp over t_eval, restarted at every breakpoint inside it (where the input is not smooth).
    Returns (states n × len(y0), nfev, njev)."""
    t0, t1 = t_eval[0], t_eval[-1]
    edges = [t0, *[tb for tb in np.asarray(breakpoints, dtype=float) if t0 < tb < t1], t1]
    y = np.asarray(y0, dtype=float)
    states, nfev, njev = np.empty((t_eval.size, y.size)), 0, 0
    start_index = 0
    for k in range(len(edges) - 1):
        ta, tb = edges[k], edges[k + 1]
        stop_index = t_eval.size if k == len(edges) - 2 else int(np.searchsorted(t_eval, tb, side="left"))
        points = np.clip(t_eval[start_index:stop_index], ta, tb)
        # always end the segment's output at tb: the state there starts the next segment
        extended = points if points.size and points[-1] == tb else np.append(points, tb)
        sol = integrate.solve_ivp(rhs, (ta, tb), y, t_eval=extended, **options)
        if not sol.success:
            raise RuntimeError(f"{label} solve_ivp failed on [{ta}, {tb}]: {sol.message}")
        states[start_index:stop_index] = sol.y.T[:points.size]
        y, nfev, njev = sol.y[:, -1], nfev + sol.nfev, njev + sol.njev
        start_index = stop_index
    return states, nfev, njev


def oracle_simulate(values: dict, runway, t_eval, method: str = "Radau", rtol: float = 1e-10,
                    atol: float = 1e-12, coupling: str = "consistent", force=None, y0=None) -> dict:
    """solve_ivp from rest (or y0), split at the runway's breakpoints (where u_g is not smooth), outputs
    at t_eval. Returns arrays by column name (bounce, pitch, roll, *_acc, wheel_*, strut_*, …) plus
    `states` (n × 12) and `nfev`."""
    t_eval = np.asarray(t_eval, dtype=float)
    options = {"method": method, "rtol": rtol, "atol": atol}
    if method in ("Radau", "BDF", "LSODA"):
        options["jac"] = oracle_jacobian(values, coupling)

    def rhs(t, y):
        return oracle_rhs(t, y, values, runway, coupling, force)

    states, nfev, _ = piecewise_solve(rhs, np.zeros(12) if y0 is None else y0, t_eval, runway.breakpoints(),
                                      options, "oracle")
    out = oracle_outputs(values, runway, t_eval, states, coupling, force)
    out["nfev"] = nfev
    return out


def oracle_outputs(values: dict, runway, t, states, coupling: str = "consistent", force=None) -> dict:
    """Named outputs (as `oracle_simulate` returns them) of states (n × 12) at times t, with the runway
    evaluated exactly at t: for callers that run solve_ivp themselves."""
    t = np.asarray(t, dtype=float)
    forces = np.array([_force_at(force, ti) for ti in t])
    return _columns(values, t, np.asarray(states, dtype=float), runway.elevation(t), runway.elevation_rate(t),
                    forces, coupling)


def oracle_simulate_held(values: dict, runway, output_dt: float, duration: float,
                         coupling: str = "consistent") -> dict:
    """The deliberately wrong reference: u_g and u̇_g held at the previous grid sample over each
    interval (a zero-order hold), integrated exactly (matrix exponential of the augmented system)."""
    m = _model(values, coupling)
    n = int(round(duration / output_dt))
    t = np.arange(n + 1) * output_dt
    b_input = np.zeros((12, 6))  # input w = [u_g, u̇_g]
    b_input[6:, :3] = m["inv_mass"][:, None] * (m["B_t"] * m["kt"][None, :])
    b_input[6:, 3:] = m["inv_mass"][:, None] * (m["B_t"] * m["ct"][None, :])
    augmented = np.zeros((18, 18))
    augmented[:12, :12] = m["A"]
    augmented[:12, 12:] = b_input
    transition = linalg.expm(augmented * output_dt)
    phi, gamma = transition[:12, :12], transition[:12, 12:]
    ground, ground_rate = runway.elevation(t), runway.elevation_rate(t)
    w = np.hstack([ground, ground_rate])
    states = np.zeros((n + 1, 12))
    for k in range(n):
        states[k + 1] = phi @ states[k] + gamma @ w[k]
    return _columns(values, t, states, ground, ground_rate, np.zeros((n + 1, 3)), coupling)


# ------------------------------------------------------------------------------------------------
# The closed loop of docs/model.md §4–5 (PID servo law, paper eqs 17–21), written from the equations in the
# models/controllers.py docstring, element by element; it imports nothing from models.controllers,
# models.actuator or models.plant. Per gear i (nose, left, right), strut s = T x_b − x_w:
#
#     e = ṙ − ṡ,  ṡ = T ẋ_b − ẋ_w               velocity error
#     u = kp e + I + kd (e − v)/τ_d             PID command (I: integral state, v: filter state)
#     l_cmd = σ u,  l̄ = sat(l_cmd)              σ = valve sign, sat = clip at ± the effective stroke
#     İ = ki e + [ki > 0] (σ l̄ − u)/T_t         back-calculation anti-windup
#     τ_d v̇ = e − v                             derivative filter
#     τ_v l̇ = l̄ − l   (l = l̄ when τ_v = 0)     valve lag
#     F = G l |l|                               servo force, + extends the strut
#
# State y = [plant 12, I (3), v (3), l (3, only with a valve lag)].

CLOSED_LOOP_ACTUATOR_KEYS = ("servo_gain", "stroke_limit", "valve_lag", "valve_sign", "coupling",
                             "derivative_filter", "tracking_time")


def _attachment_matrix(values: dict) -> np.ndarray:
    """T (docs/model.md §1): rows (1, −a, −h), (1, b, −d), (1, b, e), h = d − e."""
    a, b, d, e = values["a"], values["b"], values["d"], values["e"]
    return np.array([[1.0, -a, -(d - e)], [1.0, b, -d], [1.0, b, e]])


def _closed_loop_settings(values: dict, gains: dict, actuator: dict) -> dict:
    """Gains and actuator data as float arrays; the stroke limit is min(stroke_limit, √(F_max/G))
    when `force_limit` is given (F = G l|l| ≤ F_max ⇔ |l| ≤ √(F_max/G))."""
    missing = [k for k in CLOSED_LOOP_ACTUATOR_KEYS if k not in actuator]
    if missing:
        raise KeyError(f"actuator needs {missing}")
    gain = np.broadcast_to(np.asarray(actuator["servo_gain"], float), (3,)).copy()
    limit = np.broadcast_to(np.asarray(actuator["stroke_limit"], float), (3,)).copy()
    if actuator.get("force_limit") is not None:
        force_limit = np.broadcast_to(np.asarray(actuator["force_limit"], float), (3,))
        with np.errstate(divide="ignore"):
            limit = np.minimum(limit, np.where(gain > 0, np.sqrt(force_limit / np.where(gain > 0, gain, 1.0)), np.inf))
    ki = np.broadcast_to(np.asarray(gains["ki"], float), (3,)).copy()
    return {"kp": np.broadcast_to(np.asarray(gains["kp"], float), (3,)).copy(), "ki": ki,
            "kd": np.broadcast_to(np.asarray(gains["kd"], float), (3,)).copy(),
            "has_integral": (ki > 0).astype(float), "G": gain, "limit": limit,
            "tau_v": float(actuator["valve_lag"]), "sigma": float(actuator["valve_sign"]),
            "tau_d": float(actuator["derivative_filter"]), "T_t": float(actuator["tracking_time"]),
            "coupling": actuator["coupling"], "T": _attachment_matrix(values),
            "model": _model(values, actuator["coupling"])}


def closed_loop_state_size(actuator: dict) -> int:
    return 12 + 6 + (3 if float(actuator["valve_lag"]) > 0 else 0)


def _closed_loop_terms(values: dict, s: dict, y, ground, ground_rate, reference_rate) -> dict:
    """Every term of the law and the plant for states y (n × N) at once; returns arrays (n × ·)."""
    y = np.atleast_2d(y)
    q, qdot = y[:, :6], y[:, 6:12]
    integral, filtered = y[:, 12:15], y[:, 15:18]
    strut_rate = qdot[:, :3] @ s["T"].T - qdot[:, 3:6]
    error = np.asarray(reference_rate) - strut_rate
    command = s["kp"] * error + integral + s["kd"] * (error - filtered) / s["tau_d"]
    valve_cmd = s["sigma"] * command
    target = np.clip(valve_cmd, -s["limit"], s["limit"])
    valve = y[:, 18:21] if s["tau_v"] > 0 else target
    force = s["G"] * valve * np.abs(valve)
    m = s["model"]  # q̈ = M⁻¹ (B_t (Kt u_g + Ct u̇_g) + B_a F − C q̇ − K q), as oracle_accelerations
    qddot = ((np.asarray(ground) * m["kt"] + np.asarray(ground_rate) * m["ct"]) @ m["B_t"].T
             + force @ m["B_a"].T - qdot @ m["C"].T - q @ m["K"].T) * m["inv_mass"]
    integral_rate = s["ki"] * error + s["has_integral"] * (s["sigma"] * target - command) / s["T_t"]
    filter_rate = (error - filtered) / s["tau_d"]
    parts = [qdot, qddot, integral_rate, filter_rate]
    if s["tau_v"] > 0:
        parts.append((target - valve) / s["tau_v"])
    return {"ydot": np.hstack(parts), "q": q, "qdot": qdot, "qddot": qddot, "strut_rate": strut_rate,
            "error": error, "command": command, "valve_cmd": valve_cmd, "target": target, "valve": valve,
            "force": force, "integral": integral, "filtered": filtered}


def _reference_rate_at(reference_rate, t) -> np.ndarray:
    if reference_rate is None:
        return np.zeros((np.size(t), 3))
    return np.atleast_2d(np.asarray(reference_rate(np.atleast_1d(np.asarray(t, float))), dtype=float))


def oracle_closed_loop_rhs(t, y, values: dict, runway, gains: dict, actuator: dict,
                           reference_rate=None) -> np.ndarray:
    """ẏ of the closed loop for solve_ivp, runway (and ṙ, default 0) at the exact time t.
    gains: {'kp', 'ki', 'kd'} (3 each, nose/left/right); actuator: CLOSED_LOOP_ACTUATOR_KEYS
    (+ optional force_limit). Settings are rebuilt per call: for speed use `closed_loop_rhs_function`."""
    return closed_loop_rhs_function(values, runway, gains, actuator, reference_rate)(t, y)


def closed_loop_rhs_function(values: dict, runway, gains: dict, actuator: dict, reference_rate=None):
    """f(t, y) = `oracle_closed_loop_rhs` with the settings prepared once."""
    s = _closed_loop_settings(values, gains, actuator)

    def rhs(t, y):
        tt = np.array([t], dtype=float)
        terms = _closed_loop_terms(values, s, y, runway.elevation(tt), runway.elevation_rate(tt),
                                   _reference_rate_at(reference_rate, tt))
        return terms["ydot"][0]

    return rhs


def closed_loop_jacobian_function(values: dict, gains: dict, actuator: dict):
    """Analytic ∂ẏ/∂y (t, y) of the closed loop (the runway enters additively). The saturation's
    derivative is taken as 1 strictly inside the limit, 0 outside; F' = 2 G |l|."""
    s = _closed_loop_settings(values, gains, actuator)
    m = s["model"]
    lag = s["tau_v"] > 0
    n = 21 if lag else 18
    # de/dy: e = ṙ − (T ẋ_b − ẋ_w)
    de = np.zeros((3, n))
    de[:, 6:9] = -s["T"]
    de[:, 9:12] = np.eye(3)
    d_filtered = np.zeros((3, n))
    d_filtered[:, 15:18] = np.eye(3)
    d_integral = np.zeros((3, n))
    d_integral[:, 12:15] = np.eye(3)
    du = (s["kp"] + s["kd"] / s["tau_d"])[:, None] * de + d_integral - (s["kd"] / s["tau_d"])[:, None] * d_filtered
    base = np.zeros((n, n))
    base[:12, :12] = m["A"]
    base[15:18] = (de - d_filtered) / s["tau_d"]
    force_to_qddot = m["inv_mass"][:, None] * m["B_a"]  # (6, 3)

    def jac(t, y):
        terms = _closed_loop_terms(values, s, y, np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)))
        inside = (np.abs(terms["valve_cmd"][0]) < s["limit"]).astype(float)
        d_target = (inside * s["sigma"])[:, None] * du  # d sat(σu)/dy
        J = base.copy()
        J[12:15] = s["ki"][:, None] * de + s["has_integral"][:, None] * (s["sigma"] * d_target - du) / s["T_t"]
        d_force_d_valve = 2.0 * s["G"] * np.abs(terms["valve"][0])
        if lag:
            J[18:21] = (d_target - np.eye(3, n, 18)) / s["tau_v"]
            J[6:12, 18:21] += force_to_qddot * d_force_d_valve[None, :]
        else:
            J[6:12] += force_to_qddot @ (d_force_d_valve[:, None] * d_target)
        return J

    return jac


def oracle_closed_loop_outputs(values: dict, runway, t, states, gains: dict, actuator: dict,
                               reference_rate=None) -> dict:
    """Named outputs of the closed loop at times t (states n × N): the plant's columns as
    `oracle_outputs`, force_* = G l|l|, and valve_*, valve_cmd_* (σu), valve_target_* (sat σu),
    pid_integral_*, pid_filter_*, pid_error_*."""
    t = np.asarray(t, dtype=float)
    states = np.asarray(states, dtype=float)
    s = _closed_loop_settings(values, gains, actuator)
    ground, ground_rate = runway.elevation(t), runway.elevation_rate(t)
    terms = _closed_loop_terms(values, s, states, ground, ground_rate, _reference_rate_at(reference_rate, t))
    out = _columns(values, t, states[:, :12], ground, ground_rate, terms["force"], s["coupling"])
    out["states"] = states
    for i, gear in enumerate(GEARS):
        for name, key in (("valve", "valve"), ("valve_cmd", "valve_cmd"), ("valve_target", "target"),
                          ("pid_integral", "integral"), ("pid_filter", "filtered"), ("pid_error", "error")):
            out[f"{name}_{gear}"] = terms[key][:, i]
    return out


def oracle_closed_loop_simulate(values: dict, runway, t_eval, gains: dict, actuator: dict,
                                method: str = "Radau", rtol: float = 1e-10, atol: float = 1e-12,
                                reference_rate=None, y0=None, jacobian: str = "analytic",
                                split: bool = True) -> dict:
    """solve_ivp of the closed loop from rest (or y0), split at the runway's breakpoints (unless
    `split` is False), outputs at t_eval. Implicit methods get the analytic Jacobian
    (`jacobian='analytic'`) or SciPy's finite differences ('fd'). Returns `oracle_closed_loop_outputs`
    plus `nfev` and `njev`."""
    t_eval = np.asarray(t_eval, dtype=float)
    n = closed_loop_state_size(actuator)
    rhs = closed_loop_rhs_function(values, runway, gains, actuator, reference_rate)
    options = {"method": method, "rtol": rtol, "atol": atol}
    if method in ("Radau", "BDF", "LSODA") and jacobian == "analytic":
        options["jac"] = closed_loop_jacobian_function(values, gains, actuator)
    states, nfev, njev = piecewise_solve(rhs, np.zeros(n) if y0 is None else y0, t_eval,
                                         runway.breakpoints() if split else [], options, "closed-loop oracle")
    out = oracle_closed_loop_outputs(values, runway, t_eval, states, gains, actuator, reference_rate)
    out["nfev"], out["njev"] = nfev, njev
    return out


# ------------------------------------------------------------------------------------------------
# Linear closed loops built by hand from the matrices above (the sky-hook and state-feedback laws of
# models/controllers/skyhook.py and state_feedback.py, written from their docstrings; nothing is
# imported from models), and their exact response to one-minus-cosine bumps.
#
#     ẏ = A y + B F + B_g u_g + B_r u̇_g,   y = [q, q̇] (12),  A = [0 I; −M⁻¹K −M⁻¹C],  B = [0; M⁻¹B_a]
#     sky-hook:        F = −c ∘ (T [u̇, θ̇, φ̇]) = −K_sky y,  K_sky = [0 | 0 | diag(c) T | 0]
#     force lag τ:     τ Ḟ = −K y − F  (F a state)
#     state feedback:  F = −K y


def first_order_matrices(values: dict, coupling: str = "consistent") -> dict:
    """A (12×12), B (12×3, force in N), B_g and B_r (12×3: runway elevation u_g in m and its rate)."""
    m = _model(values, coupling)
    zeros = np.zeros((6, 3))
    inv_mass = m["inv_mass"][:, None]
    return {"A": m["A"].copy(), "B": np.vstack([zeros, inv_mass * m["B_a"]]),
            "B_g": np.vstack([zeros, inv_mass * (m["B_t"] * m["kt"][None, :])]),
            "B_r": np.vstack([zeros, inv_mass * (m["B_t"] * m["ct"][None, :])])}


def skyhook_gain_matrix(values: dict, c_sky) -> np.ndarray:
    """K_sky (3×12, N·s/m on the body rates): row i is c_i times row i of T on [u̇, θ̇, φ̇]."""
    gain = np.zeros((3, 12))
    gain[:, 6:9] = np.diag(np.broadcast_to(np.asarray(c_sky, float), (3,))) @ _attachment_matrix(values)
    return gain


def linear_closed_loop(values: dict, gain: np.ndarray, force_lag: float = 0.0, coupling: str = "consistent") -> dict:
    """The closed loop F = −K y (force_lag = 0) or τ Ḟ = −K y − F, as {A, B_g, B_r, n}: state y (12)
    or [y, F] (15)."""
    fo = first_order_matrices(values, coupling)
    gain = np.asarray(gain, dtype=float)
    if force_lag <= 0:
        return {"A": fo["A"] - fo["B"] @ gain, "B_g": fo["B_g"], "B_r": fo["B_r"], "n": 12}
    a = np.block([[fo["A"], fo["B"]], [-gain / force_lag, -np.eye(3) / force_lag]])
    pad = np.zeros((3, 3))
    return {"A": a, "B_g": np.vstack([fo["B_g"], pad]), "B_r": np.vstack([fo["B_r"], pad]), "n": 15}


def lti_bump_response(loop: dict, bumps, t) -> np.ndarray:
    """States (len(t) × n) of a linear loop from rest under one-minus-cosine bumps, exactly: on each
    output interval the bumps that are on are generated by their exosystems z = [1, cos ω(t − t0),
    sin ω(t − t0)] (u_g = H/2 (z0 − z1), u̇_g = H/2 ω z2), and the augmented autonomous system is
    propagated by its matrix exponential. `bumps`: (gear index, height m, start s, duration s);
    every bump start and end must lie on the uniform grid t (so no interval straddles an edge)."""
    t = np.asarray(t, dtype=float)
    dt = t[1] - t[0]
    assert np.allclose(np.diff(t), dt, rtol=0, atol=1e-12), "uniform grid only"
    for _, _, start, duration in bumps:
        for edge in (start, start + duration):
            assert abs(edge / dt - round(edge / dt)) < 1e-9, f"bump edge {edge} off the grid"
    n, nb = loop["n"], len(bumps)
    size = n + 3 * nb
    cache = {}

    def propagator(active):
        if active not in cache:
            a = np.zeros((size, size))
            a[:n, :n] = loop["A"]
            for b in active:
                gear, height, _, duration = bumps[b]
                omega = 2 * np.pi / duration
                z = slice(n + 3 * b, n + 3 * b + 3)
                a[n + 3 * b + 1, n + 3 * b + 2] = -omega  # d cos/dt = −ω sin
                a[n + 3 * b + 2, n + 3 * b + 1] = omega   # d sin/dt = ω cos
                drive = np.zeros((n, 3))
                drive[:, 0] = 0.5 * height * loop["B_g"][:, gear]
                drive[:, 1] = -0.5 * height * loop["B_g"][:, gear]
                drive[:, 2] = 0.5 * height * omega * loop["B_r"][:, gear]
                a[:n, z] = drive
            cache[active] = linalg.expm(a * dt)
        return cache[active]

    states = np.zeros((t.size, n))
    y = np.zeros(n)
    for k in range(t.size - 1):
        middle = 0.5 * (t[k] + t[k + 1])
        active = tuple(b for b, (_, _, s, d) in enumerate(bumps) if s < middle < s + d)
        aug = np.zeros(size)
        aug[:n] = y
        for b in active:
            _, _, start, duration = bumps[b]
            phase = 2 * np.pi * (t[k] - start) / duration
            aug[n + 3 * b:n + 3 * b + 3] = (1.0, np.cos(phase), np.sin(phase))
        y = (propagator(active) @ aug)[:n]
        states[k + 1] = y
    return states
