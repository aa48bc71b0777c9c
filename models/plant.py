"""The 6-DOF full-aircraft plant of docs/model.md §1–2 in T-matrix form, symbolic in CasADi.

Built once per coupling, with the Table 1 parameters symbolic, and reused by simulation, NLPs and
sweeps. Also the modal analysis of the same matrices. No file I/O, no study logic.
"""
from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from .parameters import SYMBOL_NAMES, AircraftParameters, static_loads

N_COORDS = 6  # u, θ, φ, u1, u2, u3
N_STATES = 12  # coordinates then their rates
COUPLINGS = ("consistent", "paper")
COORDINATE_NAMES = ("bounce", "pitch", "roll", "wheel_nose", "wheel_left", "wheel_right")
# The plant's parameter vector, entry by entry: the Table 1 symbols (models.parameters.SYMBOLS).
# Every System built on the plant starts its `parameter_names` with these; the strokes
# (LIMIT_NAMES) do not enter the equations of motion and are in no parameter vector.
PLANT_PARAMETER_NAMES = SYMBOL_NAMES

# The outputs of `plant_output_function`, in order, each three wide unless named singly.
PLANT_OUTPUT_NAMES = (
    "bounce", "pitch", "roll", "bounce_acc", "pitch_acc", "roll_acc",
    "wheel_nose", "wheel_left", "wheel_right",
    "strut_nose", "strut_left", "strut_right",
    "force_nose", "force_left", "force_right",
    "strut_rate_nose", "strut_rate_left", "strut_rate_right",
    "tyre_compression_nose", "tyre_compression_left", "tyre_compression_right",
    "tyre_force_nose", "tyre_force_left", "tyre_force_right",
)


def parameter_symbol() -> ca.SX:
    """A fresh symbolic parameter vector, ordered as models.parameters.SYMBOL_NAMES."""
    return ca.SX.sym("p", len(SYMBOL_NAMES))


def _unpack(p) -> dict:
    return {name: p[i] for i, name in enumerate(SYMBOL_NAMES)}


def kinematic_matrix(p) -> ca.SX:
    """T (3×3): body coordinates [u, θ, φ] to the vertical displacement of the nose, left and right
    gear attachments (docs/model.md §1). θ positive nose down, φ positive right side up."""
    v = _unpack(p)
    lateral_nose = v["d"] - v["e"]
    return ca.vertcat(
        ca.horzcat(1, -v["a"], -lateral_nose),
        ca.horzcat(1, v["b"], -v["d"]),
        ca.horzcat(1, v["b"], v["e"]),
    )


def system_matrices(p, coupling: str = "consistent") -> dict:
    """M, C, K (6×6), B_t (6×3, tyre input) and B_a (6×3, active force) of
    M ẍ + C ẋ + K x = B_t (Kt u_g + Ct u̇_g) + B_a F_a  (docs/model.md §2)."""
    if coupling not in COUPLINGS:
        raise ValueError(f"coupling must be one of {COUPLINGS}, got {coupling!r}")
    v = _unpack(p)
    T = kinematic_matrix(p)
    ks = ca.diag(ca.vertcat(v["ks1"], v["ks2"], v["ks3"]))
    cs = ca.diag(ca.vertcat(v["cs1"], v["cs2"], v["cs3"]))
    kt = ca.diag(ca.vertcat(v["kt1"], v["kt2"], v["kt3"]))
    ct = ca.diag(ca.vertcat(v["ct1"], v["ct2"], v["ct3"]))
    mass = ca.diag(ca.vertcat(v["M"], v["Iyy"], v["Ixx"], v["m1"], v["m2"], v["m3"]))

    def assemble(strut, tyre):
        return ca.vertcat(ca.horzcat(T.T @ strut @ T, -T.T @ strut),
                          ca.horzcat(-strut @ T, strut + tyre))

    eye = ca.SX.eye(3)
    b_tyre = ca.vertcat(ca.SX.zeros(3, 3), eye)
    # consistent: an internal force between fuselage and gear i enters the body as row i of Tᵀ;
    # paper: eqs 1–12 as printed, gear i's force in the i-th body equation (not momentum-consistent).
    b_active = ca.vertcat(T.T, -eye) if coupling == "consistent" else ca.vertcat(-eye, eye)
    return {"M": mass, "C": assemble(cs, ct), "K": assemble(ks, kt), "B_t": b_tyre, "B_a": b_active,
            "T": T, "Kt": kt, "Ct": ct}


@lru_cache(maxsize=None)
def matrices_function(coupling: str = "consistent") -> ca.Function:
    """CasADi Function p -> (M, C, K, B_t, B_a, T)."""
    p = parameter_symbol()
    m = system_matrices(p, coupling)
    names = ["M", "C", "K", "B_t", "B_a", "T"]
    return ca.Function(f"aircraft_matrices_{coupling}", [p], [m[n] for n in names], ["p"], names)


def _dynamics(x, ground, ground_rate, force, p, coupling):
    """Accelerations q̈ (6) and the strut/tyre kinematics, all symbolic."""
    m = system_matrices(p, coupling)
    q, qdot = x[:N_COORDS], x[N_COORDS:]
    rhs = (m["B_t"] @ (m["Kt"] @ ground + m["Ct"] @ ground_rate) + m["B_a"] @ force
           - m["C"] @ qdot - m["K"] @ q)
    # M is diagonal: divide instead of solving, so the expression stays sparse and cheap.
    qddot = rhs / ca.diag(m["M"])
    T = m["T"]
    strut = T @ q[:3] - q[3:]
    strut_rate = T @ qdot[:3] - qdot[3:]
    tyre = ground - q[3:]
    tyre_rate = ground_rate - qdot[3:]
    return qddot, strut, strut_rate, tyre, tyre_rate, m


def _static_tyre_load(p):
    """The static tyre loads N_i + m_i g (3), symbolic in p (models.parameters.static_loads)."""
    return ca.vertcat(*static_loads(_unpack(p))[1])


@lru_cache(maxsize=None)
def plant_function(coupling: str = "consistent") -> ca.Function:
    """CasADi Function (x[12], u_g[3] m, u̇_g[3] m/s, F_a[3] N, p) -> ẋ[12].
    x = [u, θ, φ, u1, u2, u3, and their rates], deviations from static equilibrium."""
    x = ca.SX.sym("x", N_STATES)
    ground, ground_rate, force = ca.SX.sym("ug", 3), ca.SX.sym("ug_rate", 3), ca.SX.sym("force", 3)
    p = parameter_symbol()
    qddot = _dynamics(x, ground, ground_rate, force, p, coupling)[0]
    return ca.Function(f"aircraft_plant_{coupling}", [x, ground, ground_rate, force, p],
                       [ca.vertcat(x[N_COORDS:], qddot)], ["x", "ug", "ug_rate", "force", "p"], ["xdot"])


@lru_cache(maxsize=None)
def plant_output_function(coupling: str = "consistent") -> ca.Function:
    """CasADi Function (x, u_g, u̇_g, F_a, p) -> y, ordered as PLANT_OUTPUT_NAMES. Accelerations come
    from the equation of motion itself; tyre force is the total N_i + m_i g + kt δ + ct δ̇ (N)."""
    x = ca.SX.sym("x", N_STATES)
    ground, ground_rate, force = ca.SX.sym("ug", 3), ca.SX.sym("ug_rate", 3), ca.SX.sym("force", 3)
    p = parameter_symbol()
    qddot, strut, strut_rate, tyre, tyre_rate, m = _dynamics(x, ground, ground_rate, force, p, coupling)
    tyre_force = _static_tyre_load(p) + m["Kt"] @ tyre + m["Ct"] @ tyre_rate
    y = ca.vertcat(x[:3], qddot[:3], x[3:6], strut, force, strut_rate, tyre, tyre_force)
    return ca.Function(f"aircraft_outputs_{coupling}", [x, ground, ground_rate, force, p], [y],
                       ["x", "ug", "ug_rate", "force", "p"], ["y"])


def numeric_matrices(params: AircraftParameters, coupling: str = "consistent") -> dict:
    """The matrices of `system_matrices` evaluated at a parameter set, as NumPy arrays."""
    f = matrices_function(coupling)
    return {name: np.array(value) for name, value in f.call({"p": params.vector()}).items()}


def ground_equilibrium_state(plant_vector: np.ndarray, ground: np.ndarray, system=None) -> np.ndarray:
    """The plant state (12) of static equilibrium on ground elevations `ground` (m, nose, left,
    right): every wheel on its ground (u_i = u_g,i), the fuselage the rigid body through the three
    gear attachments (T [u, θ, φ] = u_g), so that no strut or tyre is deflected from its static
    state and nothing moves. Three gears fix the three body coordinates exactly, so this is the
    equilibrium for any coupling and any law whose force is zero at rest. `plant_vector`: a
    parameter vector of `system` (a models.simulation.System), the plant's entries read by name;
    without `system`, the plant parameters in PLANT_PARAMETER_NAMES order (the head of the vector)."""
    ground = np.asarray(ground, dtype=float).reshape(3)
    vector = np.asarray(plant_vector, float)
    if system is not None:
        vector = vector[system.parameter_indices(PLANT_PARAMETER_NAMES)]
    T = np.array(matrices_function()(vector[:len(PLANT_PARAMETER_NAMES)])[5])
    return np.concatenate([np.linalg.solve(T, ground), ground, np.zeros(N_COORDS)])


def modal_analysis(params: AircraftParameters) -> list[dict]:
    """Eigen-analysis of the passive first-order system A = [0 I; −M⁻¹K −M⁻¹C].

    One entry per complex pair or real pole, sorted by frequency: `frequency_hz` is |λ|/2π (the
    undamped natural frequency of a pair; the pole's rate for a real one), `damping_ratio` −Re λ/|λ|
    (1 for a real pole), and `shape`, the displacement part of the eigenvector scaled to unit
    largest entry, over COORDINATE_NAMES."""
    m = numeric_matrices(params)
    mass_inv = np.linalg.inv(m["M"])
    a_matrix = np.block([[np.zeros((6, 6)), np.eye(6)], [-mass_inv @ m["K"], -mass_inv @ m["C"]]])
    eigenvalues, vectors = np.linalg.eig(a_matrix)
    modes = []
    for lam, vec in zip(eigenvalues, vectors.T):
        if lam.imag < -1e-9:
            continue  # keep one of each conjugate pair
        shape = vec[:6]
        shape = shape / shape[np.argmax(np.abs(shape))]
        modes.append({
            "kind": "oscillatory" if abs(lam.imag) > 1e-9 else "real",
            "frequency_hz": float(abs(lam) / (2 * np.pi)),
            "damped_frequency_hz": float(abs(lam.imag) / (2 * np.pi)),
            "damping_ratio": float(-lam.real / abs(lam)),
            "eigenvalue": [float(lam.real), float(lam.imag)],
            "shape": {name: float(np.real(s)) for name, s in zip(COORDINATE_NAMES, shape)},
        })
    return sorted(modes, key=lambda mode: mode["frequency_hz"])


def undamped_frequencies_hz(params: AircraftParameters) -> np.ndarray:
    """Natural frequencies (Hz) of the undamped limit: square roots of the eigenvalues of M⁻¹K."""
    m = numeric_matrices(params)
    eig = np.linalg.eigvals(np.linalg.solve(m["M"], m["K"]))
    return np.sort(np.sqrt(np.abs(eig.real))) / (2 * np.pi)
