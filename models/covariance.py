"""Random runways without Monte Carlo: the stationary covariance of a linear closed loop driven by the
paper's shaping-filter runway, from one continuous Lyapunov equation (docs/covariance.md).

What. The runway of models.runway_random (`ShapingFilterRunway`, eqs 25–26) is, seen in time at
speed V, the Ornstein–Uhlenbeck process ż = −αV z + σ√(2αV) ν (ν unit white noise; stationary
variance σ², one-sided PSD `shaping_psd`). A System that models.exact accepts as affine (passive,
sky-hook without a force limit, continuous state feedback) is ẋ = A x + B_w w + B_ẇ ẇ,
y = C x + D w + D_ẇ ẇ about its static equilibrium. With the runway's states r (ṙ = F r + L ν,
w = G r, so ẇ = G F r + G L ν) the plant and the filter are one linear system on white noise,

    Ẋ = Ā X + B̄ ν,   Ā = [[F, 0], [B_w G + B_ẇ G F, A]],   B̄ = [L; B_ẇ G L],   X = [r; x]
    y = C̄ X + D̄ ν,   C̄ = [D G + D_ẇ G F, C],   D̄ = D_ẇ G L,

whose stationary covariance P solves Ā P + P Āᵀ + B̄ B̄ᵀ = 0; the variance of output i is
(C̄ P C̄ᵀ)_ii when row i of D̄ is zero and infinite otherwise. Gear mappings (models.runway_random):
`same` (one r, G = [1; 1; 1]) and `independent` (three r, G = I) exactly; `delayed` (the mains see
the nose's profile (a + b)/V later) by a rational approximant of that delay of order `pade_order`
(n states, default DEFAULT_PADE_ORDER): the delay cut into ⌈n/4⌉ equal parts, each by its Padé
approximant of order ≤ 4, in series (`pade_delay`; its error against the exact delay is measured
by `spectral_rms`, docs/covariance.md).

Which outputs are finite. The runway's rate ẇ carries the white noise (the filter's profile has
no derivative), so an output with a direct ẇ feedthrough — the tyre forces, through ct·u̇_g — has
infinite stationary variance under the shaping filter: `stationary_rms` gives them as inf and lists
them in `infinite`. Everything else (body and wheel motion, strut deflections and rates, tyre
compressions, accelerations of the fuselage, actuator forces) is finite. A simulation reads the
profile as the linear interpolant of knots Δξ apart (`runway.spacing`): its slope is piecewise
constant with variance ≈ 2σ²α/Δξ, finite, so a simulated tyre-force RMS is finite, its ct·u̇_g part
grows as Δξ^(−1/2), and it is a property of the knot spacing, not of the shaping filter. The finite outputs
of the interpolated profile differ from the filter's by the part of the spectrum above the knot
frequency V/Δξ: the strut rates and the accelerations feel it (the strut damper passes the wheel's
response to ct·u̇_g up to cs/m ≈ 2400 s⁻¹, above the knot frequency), the displacements hardly.
`interpolated_rms` is the exact stationary RMS of the interpolated profile (sampled-data, Stein
equation), the one a long simulation estimates; docs/covariance.md gives both against simulation
(tests/models/test_covariance.py).

Comfort. The ISO 2631-1 weighted accelerations (Wk on bounce_acc, We on pitch_acc and roll_acc)
come from the analogue weightings (models.comfort.analogue_sections; the digital filters of
models.comfort.state_space match them within 0.005 % at 1 ms, test_comfort.py), realised as
continuous state space and appended to the loop: a_w of each axis, k·a_w with the seated factors,
and a_v = (Σ (k·a_w)²)^½, as models.comfort.comfort_metrics reports them for a record.

Paths. `stationary_rms` / `stationary_rms_batch` (NumPy, the fast path): one batched eigen-
decomposition of Ā per case, the Lyapunov solution in modal coordinates (P̃_ab = −Q̃_ab/(λ_a + λ̄_b)),
the weighting filters appended through their constant modal form (block-triangular, so no
further decomposition). A case with a nearly defective Ā (eigenvectors nearly parallel), or a loop mode on a weighting
filter's, falls back to dense solves of the same equations (SciPy's Bartels–Stewart on balanced matrices,
models.discretise). `covariance_function` (CasADi, differentiable):
the same equations as MX linear solves of their vec–Kronecker forms, staged by the block-triangular
structure (loop, then each weighting filter's Sylvester and Lyapunov blocks), so ∂RMS/∂p comes by
AD. `spectral_rms` is an independent check by quadrature of |H(jω)|²Φ(ω) with the exact delay
e^{−jωτ}, and `transmissibility` the frequency response from runway elevation to outputs.

What not. No simulation, no file I/O, no SciPy at run time (a test oracle only). A System that is
not affine is refused by models.exact (ValueError naming it). Means: the runway has zero mean and
the loop is about its static equilibrium, so every RMS here is the RMS of the deviation from the
static value (a tyre force's RMS is that of its dynamic part, not of N_i + m_i g plus it).
"""
from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca
import numpy as np

from .comfort import SEATED_FACTORS, analogue_sections, frequency_response as weighting_response
from .discretise import balance, lyapunov, sylvester
from .exact import affine_terms, discrete_matrices, require_affine
from .runway_random import GEAR_MAPPINGS, shaping_psd

MAPPINGS = GEAR_MAPPINGS
DEFAULT_PADE_ORDER = 16
MAX_PADE_ORDER = 200
PADE_SECTION = 4  # largest Padé order of one section of the delay's cascade (`pade_delay`)
RUNWAY_INPUTS = 3  # the first three inputs of every System are the runway elevations (nose, left, right)
# ISO 2631-1 axes: (System output, weighting). Seated factors from models.comfort.SEATED_FACTORS.
WEIGHTED_AXES = {"z": ("bounce_acc", "Wk"), "pitch": ("pitch_acc", "We"), "roll": ("roll_acc", "We")}
# Relative gap |λ_i − μ_k| / (|λ_i| + |μ_k|) between a loop mode and a weighting filter's mode below
# which the filter's modal coupling (which divides by it) is not used: that case's a_w is solved by
# the dense staged path instead. And eigenvectors more parallel than 1 − PARALLEL_EIGENVECTORS
# (a nearly defective Ā): the whole case by the dense path.
COINCIDENT_MODES = 1e-7
PARALLEL_EIGENVECTORS = 1e-6
METHOD = "stationary covariance by a continuous Lyapunov equation (loop augmented with the shaping filter)"


# --- the runway as a linear filter on white noise -------------------------------------------------

def _series(first: tuple, second: tuple) -> tuple:
    """(A, B, C, D) of `second` fed by `first` (single input, single output)."""
    a1, b1, c1, d1 = first
    a2, b2, c2, d2 = second
    k = a1.shape[0]
    a = np.zeros((k + a2.shape[0], k + a2.shape[0]))
    a[:k, :k] = a1
    a[k:, :k] = b2 @ c1
    a[k:, k:] = a2
    return a, np.vstack([b1, b2 @ d1]), np.hstack([d2 @ c1, c2]), d2 @ d1


def _pade_section(order: int) -> tuple:
    """The [q/q] Padé approximant of e^{−s}: Q(−s)/Q(s), Q(s) = Σ_k c_k s^k,
    c_k = (2q−k)! q! / ((2q)! k! (q−k)!), as real all-pass factors in series (one state per real
    pole: (−s − λ)/(s − λ) = −1 − 2λ/(s − λ); two per complex pair λ = a ± jb:
    (s² + 2a s + |λ|²)/(s² − 2a s + |λ|²))."""
    q = order
    coeffs = [math.factorial(2 * q - k) * math.factorial(q) / (math.factorial(2 * q) * math.factorial(k)
                                                               * math.factorial(q - k)) for k in range(q + 1)]
    poles = np.roots(coeffs[::-1])  # highest power first
    out = (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[1.0]]))
    for lam in sorted(poles[poles.imag >= -1e-12 * np.abs(poles)], key=lambda z: (abs(z.imag) > 0, z.real)):
        if abs(lam.imag) <= 1e-9 * abs(lam):
            lr = lam.real
            section = (np.array([[lr]]), np.array([[1.0]]), np.array([[-2.0 * lr]]), np.array([[-1.0]]))
        else:
            a, m2 = lam.real, abs(lam) ** 2
            section = (np.array([[0.0, 1.0], [-m2, 2.0 * a]]), np.array([[0.0], [1.0]]),
                       np.array([[0.0, 4.0 * a]]), np.array([[1.0]]))
        out = _series(out, section)
    return out


@lru_cache(maxsize=None)
def pade_delay(order: int) -> tuple:
    """(A, B, C, D) of an order-n rational approximant of the unit delay e^{−s} (n states): the delay
    split into ⌈n/PADE_SECTION⌉ equal parts, each by its [q/q] Padé approximant (q ≤ PADE_SECTION,
    the orders as equal as possible, summing to n), in series. A single high-order Padé loses
    accuracy fast when ωτ is large (the wheelbase delay at taxi speed is ≈ 2 s against body modes
    of ≈ 1 Hz) and its poles come from an ill-conditioned polynomial; the cascade's error falls
    steadily with n (docs/covariance.md). For a delay τ the realisation is (A/τ, B/τ, C, D).
    Read-only arrays."""
    if not (isinstance(order, (int, np.integer)) and not isinstance(order, bool) and 1 <= order <= MAX_PADE_ORDER):
        raise ValueError(f"pade_order must be an integer in 1…{MAX_PADE_ORDER}, got {order!r}")
    n = int(order)
    parts = -(-n // PADE_SECTION)
    orders = [n // parts + (1 if i < n % parts else 0) for i in range(parts)]
    out = (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[1.0]]))
    for q in orders:
        a, b, c, d = _pade_section(q)
        out = _series(out, (a * parts, b * parts, c, d))  # a delay of 1/parts
    for m in out:
        m.setflags(write=False)
    return out


def runway_filter(mapping: str, speed, sigma, alpha, delay=None, pade_order: int = DEFAULT_PADE_ORDER,
                  lib=np) -> dict:
    """The runway as ṙ = F r + L ν, w = G r (w: elevation under nose, left, right, m; ν: unit white
    noise): {F, L, G}. speed V (m/s), sigma σ (m), alpha α (rad/m); delay τ = (a + b)/V (s) for
    `delayed`. `lib` np (arrays) or ca (CasADi expressions: speed, sigma, alpha, delay symbolic)."""
    if mapping not in MAPPINGS:
        raise ValueError(f"unknown mapping {mapping!r} (allowed: {', '.join(MAPPINGS)})")
    pole = -alpha * speed
    gain = sigma * (2.0 * alpha * speed) ** 0.5
    if mapping == "same":
        return {"F": _mat(lib, [[pole]]), "L": _mat(lib, [[gain]]), "G": np.ones((3, 1))}
    if mapping == "independent":
        eye = np.eye(3)
        return {"F": pole * eye if lib is np else pole * ca.DM(eye), "L": gain * eye if lib is np else gain * ca.DM(eye),
                "G": eye}
    if delay is None:
        raise ValueError("the delayed mapping needs the delay (a + b)/V")
    a_p, b_p, c_p, d_p = pade_delay(pade_order)
    n = a_p.shape[0]
    if lib is np:
        f = np.zeros((1 + n, 1 + n))
        f[0, 0] = pole
        f[1:, 0] = b_p[:, 0] / delay
        f[1:, 1:] = a_p / delay
        ell = np.zeros((1 + n, 1))
        ell[0, 0] = gain
    else:
        f = ca.blockcat([[pole, ca.MX.zeros(1, n) if isinstance(pole, ca.MX) else ca.DM.zeros(1, n)],
                         [ca.DM(b_p) / delay, ca.DM(a_p) / delay]])
        ell = ca.vertcat(gain, ca.DM.zeros(n, 1))
    g = np.zeros((3, 1 + n))
    g[0, 0] = 1.0
    g[1:, 0] = d_p[0, 0]
    g[1:, 1:] = c_p
    return {"F": f, "L": ell, "G": g}


def _mat(lib, rows):
    return np.array(rows, dtype=float) if lib is np else ca.vertcat(*[ca.horzcat(*r) for r in rows])


# --- ISO 2631 weightings as continuous state space ------------------------------------------------

@lru_cache(maxsize=None)
def weighting_state_space(name: str) -> tuple:
    """(A, B, C, D) of the analogue ISO 2631-1 weighting `name` (Wk, Wd, We): its sections
    (models.comfort.analogue_sections), each in controllable canonical form, in series. D = 0 (the
    band limit H_l is strictly proper). Read-only arrays."""
    a_m, b_m, c_m, d_m = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[1.0]])
    for _, num, den, _ in analogue_sections(name):
        num, den = np.asarray(num, float) / den[0], np.asarray(den, float) / den[0]
        b0, b1, b2 = num
        _, a1, a2 = den
        a_s = np.array([[0.0, 1.0], [-a2, -a1]])
        b_s = np.array([[0.0], [1.0]])
        c_s = np.array([[b2 - b0 * a2, b1 - b0 * a1]])
        d_s = np.array([[b0]])
        a_m, b_m, c_m, d_m = _series((a_m, b_m, c_m, d_m), (a_s, b_s, c_s, d_s))
    # diagonal scaling (powers of 2 from models.discretise.balance): the sections' states differ by
    # ω² ≈ 4e5 (H_l at 100 Hz); a similarity transform, the response is unchanged
    d = balance(np.block([[a_m, b_m], [c_m, d_m]]))[:a_m.shape[0]]
    a_m, b_m, c_m = a_m * d[None, :] / d[:, None], b_m / d[:, None], c_m * d[None, :]
    for m in (a_m, b_m, c_m, d_m):
        m.setflags(write=False)
    return a_m, b_m, c_m, d_m


@lru_cache(maxsize=None)
def _weighting_modes(name: str) -> tuple:
    """(μ, W⁻¹B, C W) of the weighting's state space in modal coordinates (constant)."""
    a_f, b_f, c_f, _ = weighting_state_space(name)
    mu, w = np.linalg.eig(a_f)
    return mu, np.linalg.solve(w, b_f[:, 0]), c_f[0] @ w


# --- the augmented loop ---------------------------------------------------------------------------

def _delay_of(system, parameters, speed):
    p = np.asarray(parameters, float)
    return (p[system.parameter_index("a")] + p[system.parameter_index("b")]) / speed


def augmented(system, parameters, speed: float, sigma: float, alpha: float, mapping: str = "same",
              pade_order: int = DEFAULT_PADE_ORDER, terms: dict | None = None) -> dict:
    """{A, B, C, D}: Ā, B̄, C̄, D̄ of the loop augmented with the runway filter (module docstring),
    numeric, at these parameters (a System's parameter vector), speed V (m/s), σ (m), α (rad/m).
    States: runway filter first, then the System's. `terms`: models.exact.affine_terms if known."""
    t = affine_terms(system, parameters) if terms is None else terms
    delay = _delay_of(system, parameters, speed) if mapping == "delayed" else None
    r = runway_filter(mapping, speed, sigma, alpha, delay, pade_order)
    return _augment(t, r)


def _augment(t: dict, r: dict) -> dict:
    f, ell, g = r["F"], r["L"], r["G"]
    n, nr = t["A"].shape[0], f.shape[0]
    bw, bwd = t["B_w"][:, :RUNWAY_INPUTS], t["B_wdot"][:, :RUNWAY_INPUTS]
    dw, dwd = t["D"][:, :RUNWAY_INPUTS], t["D_wdot"][:, :RUNWAY_INPUTS]
    a = np.zeros((nr + n, nr + n))
    a[:nr, :nr] = f
    a[nr:, :nr] = bw @ g + bwd @ g @ f
    a[nr:, nr:] = t["A"]
    b = np.vstack([ell, bwd @ g @ ell])
    c = np.hstack([dw @ g + dwd @ g @ f, t["C"]])
    d = dwd @ g @ ell
    return {"A": a, "B": b, "C": c, "D": d}


def _check(system, speed, sigma, alpha, mapping, pade_order):
    if mapping not in MAPPINGS:
        raise ValueError(f"unknown mapping {mapping!r} (allowed: {', '.join(MAPPINGS)})")
    for name, value in (("speed", speed), ("sigma", sigma), ("alpha", alpha)):
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be > 0, got {value}")
    if system.n_inputs < RUNWAY_INPUTS:
        raise ValueError(f"System {system.name!r} has {system.n_inputs} inputs; the runway needs {RUNWAY_INPUTS}")
    if mapping == "delayed":
        pade_delay(pade_order)  # validates the order


# --- the fast NumPy path ----------------------------------------------------------------------------

class UnstableLoop(ValueError):
    """The loop (or its runway filter) has a mode with Re λ ≥ 0: no stationary covariance."""


def _modal_variances(lam, b_m, c_m):
    """Variances of y = C̃ z of ż = Λ z + B̃ ν (modal, complex), batched over the leading axis:
    Σ_j Σ_ab u_ya ū_yb · (−1/(λ_a + λ̄_b)), u_ya = C̃_ya B̃_aj (one batched matrix product per noise
    input j). lam (K, N), b_m (K, N, nν), c_m (K, ny, N) -> (K, ny)."""
    h = -1.0 / (lam[:, :, None] + np.conj(lam[:, None, :]))  # (K, N, N)
    var = np.zeros(c_m.shape[:2])
    for j in range(b_m.shape[2]):
        u = c_m * b_m[:, None, :, j]  # (K, ny, N)
        var += np.einsum("kya,kya->ky", u @ h, np.conj(u)).real
    return var


def _defective(v: np.ndarray) -> np.ndarray:
    """Per case (K, N, N eigenvector matrices, unit columns) whether two eigenvectors are nearly
    parallel (|v_iᴴ v_j| > 1 − PARALLEL_EIGENVECTORS): Ā (nearly) defective, its modal form
    ill-conditioned. A repeated but semisimple mode (the three equal runway poles of `independent`)
    has independent eigenvectors and passes."""
    gram = np.abs(np.conj(np.swapaxes(v, 1, 2)) @ v)
    n = v.shape[1]
    gram[:, np.arange(n), np.arange(n)] = 0.0
    return np.max(gram, axis=(1, 2)) > 1.0 - PARALLEL_EIGENVECTORS


def _solve_batch(aug_list, rows_out: list, weighted: dict, dense: bool = False, stacked: dict | None = None):
    """Variances (K, len(rows_out)) and weighted variances {axis: (K,)} for a list of augmented
    systems of equal size, batched. Modes coincident (or the solve ill-posed): dense fallback;
    dense=True: every case by the dense staged solves (`_dense_case`)."""
    if dense:
        for s in aug_list:
            lam = np.linalg.eigvals(s["A"])
            if np.any(lam.real >= 0):
                raise UnstableLoop(f"the loop has a mode with Re λ = {lam.real.max():.3g} ≥ 0 s⁻¹: no stationary "
                                   f"covariance")
        results = [_dense_case(s, rows_out, weighted) for s in aug_list]
        return (np.array([r[0] for r in results]),
                {axis: np.array([r[1][axis] for r in results]) for axis in weighted})
    if stacked is None:
        stacked = {key: np.stack([s[key] for s in aug_list]) for key in ("A", "B", "C")}
    # one diagonal similarity for the batch (models.discretise.balance of its first case): forces of 1e4 N
    # beside displacements of mm would make distinct modes' eigenvectors look parallel
    d = balance(stacked["A"][0])
    a = stacked["A"] * (d[None, None, :] / d[None, :, None])
    b, c = stacked["B"] / d[None, :, None], stacked["C"] * d[None, None, :]
    lam, v = np.linalg.eig(a)
    if np.any(lam.real >= 0):
        bad = int(np.flatnonzero(np.any(lam.real >= 0, axis=1))[0])
        raise UnstableLoop(f"case {bad}: the loop has a mode with Re λ = {lam[bad].real.max():.3g} ≥ 0 s⁻¹: "
                           f"no stationary covariance")
    b_m = np.linalg.solve(v, b)  # (K, N, nν): V⁻¹ B̄
    c_m = c @ v  # (K, ny, N)
    var = _modal_variances(lam, b_m, c_m[:, rows_out, :])
    out_w = {}
    near = {}  # per weighting: cases whose loop modes nearly meet the filter's
    for axis, (row, name) in weighted.items():
        mu, wb, wc = _weighting_modes(name)
        gap = lam[:, None, :] - mu[None, :, None]  # (K, nf, N)
        if name not in near:
            scale = np.abs(lam[:, None, :]) + np.abs(mu[None, :, None])
            near[name] = np.min(np.abs(gap) / scale, axis=(1, 2)) < COINCIDENT_MODES
        g = c_m[:, row, :]  # (K, N): the weighted signal in the loop's modal coordinates
        r = wb[None, :, None] * g[:, None, :] / gap  # (K, nf, N)
        lam_c = np.concatenate([lam, np.broadcast_to(mu, (lam.shape[0], mu.size))], axis=1)
        b_c = np.concatenate([b_m, -r @ b_m], axis=1)
        c_c = np.concatenate([(wc[None, None, :] @ r), np.broadcast_to(wc, (lam.shape[0], 1, mu.size))], axis=2)
        out_w[axis] = _modal_variances(lam_c, b_c, c_c)[:, 0]
        for k in np.flatnonzero(near[name]):
            out_w[axis][k] = _dense_weighted(aug_list[k], row, name)
    fall = _defective(v) | ~np.all(np.isfinite(var), axis=1)
    for k in np.flatnonzero(fall):
        p = lyapunov(aug_list[k]["A"], aug_list[k]["B"] @ aug_list[k]["B"].T)
        cc = aug_list[k]["C"][rows_out]
        var[k] = np.einsum("ij,jk,ik->i", cc, p, cc)
    return var, out_w


def _dense_weighted(aug: dict, row: int, name: str, p_cov: np.ndarray | None = None) -> float:
    """Variance of the weighted output `row` through weighting `name`, staged as the CasADi path:
    the loop's P (given or solved), then A_f X + X Āᵀ + B_f c P = 0 and the filter's own Lyapunov."""
    a_f, b_f, c_f, _ = weighting_state_space(name)
    p_cov = lyapunov(aug["A"], aug["B"] @ aug["B"].T) if p_cov is None else p_cov
    coupling = b_f @ aug["C"][row:row + 1]
    p_fx = sylvester(a_f, aug["A"], coupling @ p_cov)
    q_ff = coupling @ p_fx.T
    p_ff = lyapunov(a_f, q_ff + q_ff.T)
    return float((c_f @ p_ff @ c_f.T)[0, 0])


def _dense_case(aug: dict, rows_out: list, weighted: dict):
    """Variances and weighted variances of one case by the dense staged solves (no eigenvectors:
    right for a defective Ā, e.g. the delay's cascade of equal Padé sections)."""
    p_cov = lyapunov(aug["A"], aug["B"] @ aug["B"].T)
    cc = aug["C"][rows_out]
    return (np.einsum("ij,jk,ik->i", cc, p_cov, cc),
            {axis: _dense_weighted(aug, row, name, p_cov) for axis, (row, name) in weighted.items()})


@lru_cache(maxsize=None)
def _terms_map(system, count: int) -> ca.Function:
    """The System's affine terms, densified, mapped over `count` parameter vectors (built once)."""
    terms = require_affine(system)
    p = ca.SX.sym("p", system.n_parameters)
    dense = ca.Function(f"{terms.name()}_dense", [p], [ca.densify(o) for o in terms(p)], ["p"], terms.name_out())
    return dense.map(count)


def batch_terms(system, parameter_vectors: np.ndarray) -> dict:
    """models.exact.affine_terms for each row of parameter_vectors (K × n_parameters), stacked:
    {name: array (K, rows, cols)}, by one mapped call of the System's affine-terms Function (built
    once per System and K) through a FunctionBuffer (no DM conversion)."""
    from .simulation import call_buffered  # models.simulation imports models.exact, not this module
    p = np.atleast_2d(np.asarray(parameter_vectors, float))
    k = p.shape[0]
    f = _terms_map(system, k)
    out = {}
    for name, value in zip(f.name_out(), call_buffered(f, p.T)):
        rows, cols = value.shape[0], value.shape[1] // k
        out[name] = np.ascontiguousarray(value.reshape(rows, k, cols).transpose(1, 0, 2))
    return out


def _augment_batch(t: dict, f, ell, g) -> dict:
    """`_augment` over a stack: t from `batch_terms` (K, ·, ·), f (K, nr, nr), ell (K, nr, nν), g (3, nr)."""
    k, n = t["A"].shape[0], t["A"].shape[1]
    nr = f.shape[1]
    bw, bwd = t["B_w"][:, :, :RUNWAY_INPUTS] @ g, t["B_wdot"][:, :, :RUNWAY_INPUTS] @ g
    dw, dwd = t["D"][:, :, :RUNWAY_INPUTS] @ g, t["D_wdot"][:, :, :RUNWAY_INPUTS] @ g
    a = np.zeros((k, nr + n, nr + n))
    a[:, :nr, :nr] = f
    a[:, nr:, :nr] = bw + bwd @ f
    a[:, nr:, nr:] = t["A"]
    b = np.concatenate([np.broadcast_to(ell, (k,) + ell.shape[1:]), bwd @ ell], axis=1)
    c = np.concatenate([dw + dwd @ f, t["C"]], axis=2)
    return {"A": a, "B": b, "C": c, "D": dwd @ ell}


def stationary_rms_batch(system, parameter_vectors, speed, sigma: float, alpha: float, mapping: str = "same",
                         pade_order: int = DEFAULT_PADE_ORDER, threads: int = 1) -> dict:
    """Stationary RMS of every output of `system` for each row of `parameter_vectors` (K × n_p),
    at speed V (m/s; a scalar or one per row), σ (m), α (rad/m) and gear mapping.
    Returns {"rms": {output: array (K,)} (inf where the variance is infinite), "a_w": {z, pitch,
    roll: array (K,)} (m/s², rad/s²), "k_a_w": {...} (m/s²), "a_v": array (K,), "infinite":
    [outputs infinite in any case]}. One mapped CasADi call for the Jacobians, then NumPy;
    `threads` > 1 splits the NumPy part (LAPACK and BLAS release the GIL) over that many threads,
    with the same numbers."""
    p = np.atleast_2d(np.asarray(parameter_vectors, float))
    k = p.shape[0]
    speeds = np.broadcast_to(np.asarray(speed, float), (k,))
    for v in set(speeds.tolist()):
        _check(system, v, sigma, alpha, mapping, pade_order)
    terms = batch_terms(system, p)
    filters = []
    for i in range(k) if mapping == "delayed" else ():
        delay = _delay_of(system, p[i], speeds[i])
        filters.append(runway_filter(mapping, speeds[i], sigma, alpha, delay, pade_order))
    if mapping == "delayed":
        f = np.stack([r["F"] for r in filters])
        ell, g = np.stack([r["L"] for r in filters]), filters[0]["G"]
    else:  # F = −αV, L = σ√(2αV) per case, one track
        f = (-alpha * speeds)[:, None, None] * np.ones((1, 1, 1))
        ell = (sigma * np.sqrt(2.0 * alpha * speeds))[:, None, None] * np.ones((1, 1, 1))
        g = np.ones((3, 1))
    if mapping == "independent":  # three independent tracks: the variances add, one gear at a time
        # (a triple runway pole of one 3-track system has an eigenbasis LAPACK may return nearly
        # parallel; each single-track system has a simple one)
        parts = [_stationary_parts(system, terms, f, ell, np.eye(3)[:, [j]], threads) for j in range(3)]
        var = sum(part[0] for part in parts)
        var_w = {axis: sum(part[1][axis] for part in parts) for axis in parts[0][1]}
        feed = np.any([part[2] for part in parts], axis=0)
    else:
        var, var_w, feed = _stationary_parts(system, terms, f, ell, g, threads, dense=mapping == "delayed")
    return _rms_result(system, var, var_w, feed)


def _stationary_parts(system, terms, f, ell, g, threads: int, dense: bool = False):
    """(var (K, n_y), var_w {axis: (K,)}, feed (K, n_y)) of the loop under the runway filter (f, ell, g)."""
    k = f.shape[0]
    stacked = _augment_batch(terms, f, ell, g)
    aug = [{key: stacked[key][i] for key in stacked} for i in range(k)]
    names = list(system.output_names)
    feed = np.any(stacked["D"] != 0.0, axis=2)  # (K, ny): white-noise feedthrough
    rows = list(range(len(names)))
    weighted = {axis: (names.index(output), wname) for axis, (output, wname) in WEIGHTED_AXES.items()
                if output in names}
    if threads > 1 and k >= 2 * threads:
        from concurrent.futures import ThreadPoolExecutor
        bounds = np.linspace(0, k, threads + 1).astype(int)
        chunks = [(lo, hi) for lo, hi in zip(bounds[:-1], bounds[1:])]
        with ThreadPoolExecutor(threads) as pool:
            done = list(pool.map(lambda b: _solve_batch(aug[b[0]:b[1]], rows, weighted, dense,
                                                        {key: v[b[0]:b[1]] for key, v in stacked.items()}), chunks))
        var = np.concatenate([d[0] for d in done])
        var_w = {axis: np.concatenate([d[1][axis] for d in done]) for axis in weighted}
    else:
        var, var_w = _solve_batch(aug, rows, weighted, dense=dense, stacked=stacked)
    return var, var_w, feed


def _rms_result(system, var, var_w, feed) -> dict:
    names = list(system.output_names)
    k = var.shape[0]
    var = np.where(feed, np.inf, np.maximum(var, 0.0))
    rms = {name: np.sqrt(var[:, i]) for i, name in enumerate(names)}
    a_w, k_a_w = {}, {}
    for axis, (output, _) in WEIGHTED_AXES.items():
        if output not in names or axis not in var_w:
            continue
        row = names.index(output)
        value = np.where(feed[:, row], np.inf, np.sqrt(np.maximum(var_w[axis], 0.0)))
        a_w[axis] = value
        k_a_w[axis] = SEATED_FACTORS[axis] * value
    a_v = np.sqrt(sum(v**2 for v in k_a_w.values())) if k_a_w else np.full(k, np.nan)
    return {"rms": rms, "a_w": a_w, "k_a_w": k_a_w, "a_v": a_v,
            "infinite": [n for i, n in enumerate(names) if feed[:, i].any()]}


def stationary_rms(system, parameters, speed: float, sigma: float, alpha: float, mapping: str = "same",
                   pade_order: int = DEFAULT_PADE_ORDER) -> dict:
    """Stationary RMS of one case, plain floats: {"rms": {output: value (inf if infinite)},
    "a_w": {z, pitch, roll}, "k_a_w": {...}, "a_v", "infinite": [...], "mapping", "pade_order"
    (None unless delayed), "method"}. Arguments as `stationary_rms_batch` (one parameter vector)."""
    batch = stationary_rms_batch(system, np.asarray(parameters, float)[None, :], speed, sigma, alpha, mapping,
                                 pade_order)
    return {"rms": {n: float(v[0]) for n, v in batch["rms"].items()},
            "a_w": {n: float(v[0]) for n, v in batch["a_w"].items()},
            "k_a_w": {n: float(v[0]) for n, v in batch["k_a_w"].items()},
            "a_v": float(batch["a_v"][0]), "infinite": batch["infinite"], "mapping": mapping,
            "pade_order": int(pade_order) if mapping == "delayed" else None, "method": METHOD}


# --- the differentiable CasADi path --------------------------------------------------------------

def _kron_solve(a, b, q):
    """X of A X + X Bᵀ + Q = 0 (MX), by the vec–Kronecker linear system (I ⊗ A + B ⊗ I) vec X = −vec Q."""
    na, nb = a.size1(), b.size1()
    k = ca.kron(ca.DM.eye(nb), a) + ca.kron(b, ca.DM.eye(na))
    return ca.reshape(ca.solve(k, -ca.vec(q), "lapacklu", {}), na, nb)


@lru_cache(maxsize=None)
def covariance_function(system, mapping: str = "same", pade_order: int = DEFAULT_PADE_ORDER) -> ca.Function:
    """CasADi Function (p, speed, sigma, alpha) -> (var[n_y], var_w[3]): the stationary variances of
    the System's outputs (those with a structural white-noise feedthrough — a symbolically nonzero
    row of D̄ — as +inf) and of the weighted accelerations (z, pitch, roll; NaN for an axis the
    System lacks). Built once per (System, mapping, Padé order); differentiable in every input by
    CasADi AD (the Lyapunov and Sylvester equations as MX linear solves), so ∂RMS/∂p is
    `jacobian` of its square root. Slower than the NumPy path (dense LU of n² unknowns per call)."""
    if mapping not in MAPPINGS:
        raise ValueError(f"unknown mapping {mapping!r} (allowed: {', '.join(MAPPINGS)})")
    terms = require_affine(system)
    p = ca.MX.sym("p", system.n_parameters)
    speed, sigma, alpha = ca.MX.sym("speed"), ca.MX.sym("sigma"), ca.MX.sym("alpha")
    t = dict(zip(terms.name_out(), terms(p)))
    delay = None
    if mapping == "delayed":
        delay = (p[system.parameter_index("a")] + p[system.parameter_index("b")]) / speed
    r = runway_filter(mapping, speed, sigma, alpha, delay, pade_order, lib=ca)
    f, ell, g = ca.MX(r["F"]), ca.MX(r["L"]), ca.DM(r["G"])
    n = system.n_states
    nr = f.size1()
    bw, bwd = t["B_w"][:, :RUNWAY_INPUTS], t["B_wdot"][:, :RUNWAY_INPUTS]
    dw, dwd = t["D"][:, :RUNWAY_INPUTS], t["D_wdot"][:, :RUNWAY_INPUTS]
    a = ca.blockcat([[f, ca.MX.zeros(nr, n)], [bw @ g + bwd @ g @ f, t["A"]]])
    b = ca.vertcat(ell, bwd @ g @ ell)
    c = ca.horzcat(dw @ g + dwd @ g @ f, t["C"])
    # structural feedthrough: which rows of D_ẇ (times G) are symbolically nonzero
    dwd_sx = _feedthrough_rows(system)
    p_cov = _kron_solve(a, a, b @ b.T)
    p_cov = 0.5 * (p_cov + p_cov.T)
    var = ca.diag(c @ p_cov @ c.T)
    inf = ca.DM([np.inf if row else 0.0 for row in dwd_sx])
    var = ca.if_else(inf > 0, inf, var) if any(dwd_sx) else var
    names = list(system.output_names)
    var_w = []
    for axis, (output, wname) in WEIGHTED_AXES.items():
        if output not in names:
            var_w.append(ca.MX(np.nan))
            continue
        row = names.index(output)
        a_f, b_f, c_f, _ = (ca.DM(m) for m in weighting_state_space(wname))
        coupling = b_f @ c[row, :]
        p_fx = _kron_solve(a_f, a, coupling @ p_cov)  # A_f X + X Āᵀ + B_f c P = 0
        q_ff = coupling @ p_fx.T
        p_ff = _kron_solve(a_f, a_f, q_ff + q_ff.T)
        var_w.append(c_f @ p_ff @ c_f.T)
    return ca.Function(f"covariance_{system.name}_{mapping}_{pade_order}", [p, speed, sigma, alpha],
                       [var, ca.vertcat(*var_w)], ["p", "speed", "sigma", "alpha"], ["var", "var_w"])


@lru_cache(maxsize=None)
def _feedthrough_rows(system) -> tuple:
    """Per output: whether its Jacobian w.r.t. the runway rates (D_ẇ, first three inputs) is
    structurally nonzero (the output sees the filter's white noise)."""
    x = ca.SX.sym("x", system.n_states)
    w = ca.SX.sym("w", system.n_inputs)
    wd = ca.SX.sym("wd", system.n_inputs)
    p = ca.SX.sym("p", system.n_parameters)
    f = system.outputs.expand() if system.outputs.is_a("MXFunction") else system.outputs
    jac = ca.jacobian(f(x, w, wd, p), wd[:RUNWAY_INPUTS])
    sp = jac.sparsity()
    rows = set(sp.row())
    return tuple(i in rows for i in range(len(system.output_names)))


# --- the runway as the simulation reads it: knots Δξ apart, linearly interpolated -----------------

def _knot_tracks(mapping: str, rho: float, kick: float, lag_knots: int | None):
    """Z_{k+1} = R Z_k + S ε_k (the knots of every track a gear reads, ε unit normal), w_k = G Z_k."""
    if mapping == "same":
        return np.array([[rho]]), np.array([[kick]]), np.ones((3, 1))
    if mapping == "independent":
        return rho * np.eye(3), kick * np.eye(3), np.eye(3)
    n = lag_knots + 1  # Z = (z_k, z_{k−1}, …, z_{k−N}): the mains read z_{k−N}
    r = np.zeros((n, n))
    r[0, 0] = rho
    r[1:, :-1] = np.eye(n - 1)
    s = np.zeros((n, 1))
    s[0, 0] = kick
    g = np.zeros((3, n))
    g[0, 0] = 1.0
    g[1:, -1] = 1.0
    return r, s, g


def stein_doubling(a: np.ndarray, q: np.ndarray, max_doublings: int = 60) -> np.ndarray:
    """P = Σ_j A^j Q (A^j)ᵀ (the solution of P = A P Aᵀ + Q for a Schur-stable A) by doubling:
    P ← P + A P Aᵀ, A ← A², until A is below round-off. ValueError if it does not converge."""
    p, ak = np.array(q, float), np.array(a, float)
    for _ in range(max_doublings):
        p = p + ak @ p @ ak.T
        ak = ak @ ak
        if np.max(np.abs(ak)) < 1e-18:
            return 0.5 * (p + p.T)
    raise ValueError("the discrete map is not stable enough for a stationary covariance (doubling did not converge)")


def interpolated_rms(system, parameters, speed: float, sigma: float, alpha: float, spacing: float,
                     mapping: str = "same", nodes: int | None = None) -> dict:
    """Stationary RMS of every output under the runway as `ShapingFilterRunway` generates it: the
    exact AR(1) knots z_{k+1} = ρ z_k + σ√(1 − ρ²) ε (ρ = e^{−αΔξ}) Δξ = `spacing` apart, read
    through their linear interpolant (so u̇_g is piecewise constant and every output is finite),
    the quantity a long simulation's RMS estimates. Exact sampled-data analysis: at the knot times
    (Δt = Δξ/V apart) the loop and the knots are one discrete linear system (models.exact's map of
    one interval under the linear input), whose stationary covariance solves a Stein equation
    (`stein_doubling`); within an interval every output is linear in the interval's start state and
    its innovation, and its variance is averaged over the interval by Gauss–Legendre quadrature
    (`nodes` points, default scaled with the fastest mode × Δt). `delayed` needs (a + b)/Δξ to be a
    whole number of knots (the mains then read the nose's knots (a + b)/Δξ steps later, a delay line
    of that many states); otherwise ValueError. {"rms": {output: value}, "a_w": None (the weighted
    accelerations are the continuous path's: `stationary_rms`), "spacing_m", "mapping"}."""
    _check(system, speed, sigma, alpha, mapping, DEFAULT_PADE_ORDER)
    if not (np.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing must be > 0 m, got {spacing}")
    p = np.asarray(parameters, float)
    t = affine_terms(system, p)
    lag_knots = None
    if mapping == "delayed":
        ratio = (p[system.parameter_index("a")] + p[system.parameter_index("b")]) / spacing
        lag_knots = int(round(ratio))
        if abs(ratio - lag_knots) > 1e-6 or lag_knots < 1:
            raise ValueError(f"delayed: the wheelbase is {ratio:.6g} knots of {spacing:g} m, not a whole number: the "
                             f"mains read between the nose's knots")
    rho = math.exp(-alpha * spacing)
    kick = sigma * math.sqrt(-math.expm1(-2.0 * alpha * spacing))
    r, s_in, g = _knot_tracks(mapping, rho, kick, lag_knots)
    dt = spacing / speed
    n, nz, ne, m = system.n_states, r.shape[0], s_in.shape[1], system.n_inputs
    lift = np.zeros((m, 3))
    lift[:RUNWAY_INPUTS] = np.eye(3)  # runway elevations are the first three inputs; the rest are 0
    gz = lift @ g  # (m, nz): inputs at a knot from the track state
    dz_z, dz_e = gz @ (r - np.eye(nz)), gz @ s_in  # Δw over an interval: from Z_k and from ε

    def interval(frac):
        """(x-part, y-part) maps of [x_k; Z_k; ε] at fraction `frac` of the interval."""
        if frac == 0.0:
            ad, e0, e1 = np.eye(n), np.zeros((n, m)), np.zeros((n, m))
        else:
            d = discrete_matrices(t, frac * dt)
            ad, e0, e1 = d["A_d"], d["E"][:, :m], d["E"][:, m:2 * m] * frac  # c₁ of the sub-interval: frac·Δw
        hx = np.hstack([ad, e0 @ gz + e1 @ dz_z, e1 @ dz_e])
        w_part = np.hstack([np.zeros((m, n)), gz + frac * dz_z, frac * dz_e])
        wd_part = np.hstack([np.zeros((m, n)), dz_z / dt, dz_e / dt])
        hy = t["C"] @ hx + t["D"] @ w_part + t["D_wdot"] @ wd_part
        return hx, hy

    hx1, _ = interval(1.0)
    a_d = np.vstack([hx1[:, :n + nz], np.hstack([np.zeros((nz, n)), r])])
    b_d = np.vstack([hx1[:, n + nz:], s_in])
    if np.max(np.abs(np.linalg.eigvals(a_d[:n, :n]))) >= 1.0:
        raise UnstableLoop("the loop has a mode with |e^{λΔt}| ≥ 1: no stationary covariance")
    p_knots = stein_doubling(a_d, b_d @ b_d.T)
    cov = np.zeros((n + nz + ne, n + nz + ne))
    cov[:n + nz, :n + nz] = p_knots
    cov[n + nz:, n + nz:] = np.eye(ne)
    if nodes is None:
        fastest = np.max(np.abs(np.linalg.eigvals(t["A"]))) * dt
        nodes = int(min(1024, 16 + 4 * math.ceil(fastest)))
    xg, wg = np.polynomial.legendre.leggauss(nodes)
    var = np.zeros(len(system.output_names))
    for xi, wi in zip(0.5 * (xg + 1.0), 0.5 * wg):
        _, hy = interval(float(xi))
        var += wi * np.einsum("ij,jk,ik->i", hy, cov, hy)
    return {"rms": {name: float(np.sqrt(max(v, 0.0))) for name, v in zip(system.output_names, var)},
            "spacing_m": float(spacing), "mapping": mapping, "nodes": nodes,
            "method": "sampled-data covariance of the linearly interpolated AR(1) knots (Stein equation)"}


# --- frequency domain: transmissibility and the spectral check ------------------------------------

def _frequency_matrix(t: dict, omega: np.ndarray) -> np.ndarray:
    """H(jω) (n_ω, n_y, 3) from the runway elevations to the outputs: C (jωI − A)⁻¹ (B_w + jω B_ẇ) + D + jω D_ẇ."""
    a, n = t["A"], t["A"].shape[0]
    lam, v = np.linalg.eig(a)
    vinv = np.linalg.inv(v)
    s = 1j * np.asarray(omega, float)
    bw, bwd = t["B_w"][:, :RUNWAY_INPUTS], t["B_wdot"][:, :RUNWAY_INPUTS]
    dw, dwd = t["D"][:, :RUNWAY_INPUTS], t["D_wdot"][:, :RUNWAY_INPUTS]
    cv = t["C"] @ v  # (ny, n)
    vb, vbd = vinv @ bw, vinv @ bwd  # (n, 3)
    out = np.empty((s.size, t["C"].shape[0], RUNWAY_INPUTS), dtype=complex)
    chunk = 4096
    for lo in range(0, s.size, chunk):
        sc = s[lo:lo + chunk]
        resolvent = 1.0 / (sc[:, None] - lam[None, :])  # (m, n)
        inner = resolvent[:, :, None] * (vb[None] + sc[:, None, None] * vbd[None])  # (m, n, 3)
        out[lo:lo + chunk] = np.einsum("yn,mnk->myk", cv, inner) + dw[None] + sc[:, None, None] * dwd[None]
    return out


def transmissibility(system, parameters, frequencies_hz, speed: float, mapping: str = "same",
                     outputs=("bounce_acc", "pitch_acc", "strut_nose", "strut_left", "strut_right")) -> dict:
    """|H(j2πf)| from runway elevation to each output in `outputs` (per metre of elevation: m/s² per
    m, rad/s² per m, m per m), at frequencies f (Hz). `same`: one elevation under all gears;
    `delayed`: the mains see it (a + b)/V later (the exact delay e^{−jωτ}, no Padé); `independent`:
    three independent unit inputs, the power sum (Σ_i |H_i|²)^½. {output: array (n_f,)}."""
    if mapping not in MAPPINGS:
        raise ValueError(f"unknown mapping {mapping!r} (allowed: {', '.join(MAPPINGS)})")
    t = affine_terms(system, parameters)
    f = np.asarray(frequencies_hz, float)
    omega = 2 * np.pi * f
    h = _frequency_matrix(t, omega)
    names = list(system.output_names)
    unknown = [o for o in outputs if o not in names]
    if unknown:
        raise ValueError(f"System {system.name!r} has no output {unknown[0]!r}")
    if mapping == "independent":
        mag = np.sqrt(np.sum(np.abs(h) ** 2, axis=2))
    else:
        lag = _delay_of(system, parameters, speed) if mapping == "delayed" else 0.0
        gears = np.stack([np.ones_like(omega), np.exp(-1j * omega * lag), np.exp(-1j * omega * lag)], axis=1)
        mag = np.abs(np.einsum("myk,mk->my", h, gears))
    return {o: mag[:, names.index(o)] for o in outputs}


def spectral_rms(system, parameters, speed: float, sigma: float, alpha: float, mapping: str = "delayed",
                 omega_max: float = 2e4, points_per_rad: float = 40.0) -> dict:
    """Independent check of `stationary_rms` by quadrature: var_y = ∫₀^∞ |Σ_i H_yi(jω) g_i(ω)|² Φ(ω) dω
    (Φ: `shaping_psd`; g = 1 under every gear for `same`, the exact e^{−jωτ} under the mains for
    `delayed`; `independent`: Σ_i |H_yi|² Φ). Trapezoid on a uniform grid to omega_max (rad/s,
    points_per_rad points per rad/s: the delay's cross term oscillates with period 2π/τ), plus the
    tail to ∞ of the non-oscillating terms from their asymptote |H|² → h∞ (constant) ·Φ ∝ ω⁻²
    (the oscillating cross term's tail is dropped: it is O(1/(τ ω_max²))). Outputs with white-noise
    feedthrough diverge: they come out as inf. {output: rms}."""
    t = affine_terms(system, parameters)
    omega = np.linspace(0.0, omega_max, int(omega_max * points_per_rad) + 1)
    phi = shaping_psd(omega, sigma, alpha, speed)
    names = list(system.output_names)
    var = np.zeros(len(names))
    lag = _delay_of(system, parameters, speed) if mapping == "delayed" else 0.0
    chunk = 200_000
    h_end = None
    for lo in range(0, omega.size, chunk):
        om = omega[lo:lo + chunk]
        h = _frequency_matrix(t, om)
        if mapping == "independent":
            power = np.sum(np.abs(h) ** 2, axis=2)
        else:
            gears = np.stack([np.ones_like(om), np.exp(-1j * om * lag), np.exp(-1j * om * lag)], axis=1)
            power = np.abs(np.einsum("myk,mk->my", h, gears)) ** 2
        integrand = power * shaping_psd(om, sigma, alpha, speed)[:, None]
        w = np.full(om.size, omega[1] - omega[0])
        if lo == 0:
            w[0] *= 0.5
        if lo + chunk >= omega.size:
            w[-1] *= 0.5
        var += w @ integrand
        h_end = h[-1]
    # tail: the non-oscillating part Σ_i |H_yi|² (plus same-mapping cross terms) at ω_max, Φ ~ c/ω²
    if mapping == "same":
        tail_power = np.abs(h_end.sum(axis=1)) ** 2
    else:  # delayed: |H_n|² + |H_l + H_r|² (the nose–main cross term oscillates); independent: Σ|H_i|²
        tail_power = (np.abs(h_end[:, 0]) ** 2 + np.abs(h_end[:, 1] + h_end[:, 2]) ** 2 if mapping == "delayed"
                      else np.sum(np.abs(h_end) ** 2, axis=1))
    var += tail_power * shaping_psd(omega_max, sigma, alpha, speed) * omega_max  # ∫_W^∞ c/ω² = c/W
    feed = np.any(t["D_wdot"][:, :RUNWAY_INPUTS] != 0.0, axis=1)
    return {n: (math.inf if feed[i] else float(np.sqrt(var[i]))) for i, n in enumerate(names)}


def weighting_magnitude_check(name: str, f) -> float:
    """Largest relative difference between |C(j2πf − A)⁻¹B| of `weighting_state_space` and the ISO
    formula of models.comfort.frequency_response at frequencies f (Hz) (a self-check for tests)."""
    a_f, b_f, c_f, d_f = weighting_state_space(name)
    f = np.asarray(f, float)
    h = np.array([(c_f @ np.linalg.solve(2j * np.pi * fi * np.eye(a_f.shape[0]) - a_f, b_f) + d_f)[0, 0] for fi in f])
    ref = weighting_response(name, f)
    return float(np.max(np.abs(np.abs(h) - np.abs(ref)) / np.abs(ref)))


def covariance_summary(system, parameters, runway, pade_order: int = DEFAULT_PADE_ORDER) -> dict:
    """metrics.json's `covariance` entry for one linear System on a ShapingFilterRunway: the shaping
    filter's stationary RMS (each output in its timeseries column's unit) (`rms`, null where infinite; `infinite` names them), a_w, k·a_w and a_v;
    and `interpolated`: the RMS of the profile as the simulation reads it (knots `spacing_m` apart,
    linearly interpolated), or the reason it is not available."""
    speed = runway.track.speed
    cov = stationary_rms(system, parameters, speed, runway.sigma, runway.alpha, runway.mapping, pade_order)
    out = {"method": cov["method"], "mapping": runway.mapping, "pade_order": cov["pade_order"], "speed_m_s": speed,
           "sigma_m": runway.sigma, "alpha_rad_m": runway.alpha,
           "rms": {k: (v if np.isfinite(v) else None) for k, v in cov["rms"].items()}, "infinite": cov["infinite"],
           "a_w": cov["a_w"], "k_a_w": cov["k_a_w"], "a_v": cov["a_v"]}
    try:
        knots = interpolated_rms(system, parameters, speed, runway.sigma, runway.alpha, runway.spacing,
                                   runway.mapping)
        out["interpolated"] = {"method": knots["method"], "spacing_m": knots["spacing_m"], "rms": knots["rms"]}
    except ValueError as exc:
        out["interpolated"] = {"spacing_m": runway.spacing, "rms": None, "reason": str(exc)}
    return out
