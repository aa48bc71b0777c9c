"""Ride comfort after ISO 2631-1:1997 (docs/model.md §7): the frequency weightings Wk, Wd, We, their
digital filters for sampled signals, the basic and additional evaluation metrics (weighted RMS,
running RMS and MTVV, VDV, crest factor), the seated point vibration total value and its comfort
reaction, 1/3-octave band RMS, and the exposure-time lines of the older ISO 2631 that the paper's
Figs 18 and 24 draw.

NumPy and SciPy on arrays the caller passes in: no simulation, no file I/O, no plotting. The
biquads run through scipy.signal.sosfilt (direct form II transposed, compiled): 0.2 ms for 10 001
samples through Wk against 15 ms for the Python loop it replaced, to the same bits
(benchmarks/bench_numerics.py). The tests check the designs against the analogue formulas.
Each metric has a `*_rows` form over K records (K × N arrays, every filter and reduction one pass
along the last axis) that the one-record function calls with K = 1: a sweep's batch gets a single
run's numbers.

Units: frequencies in Hz, times in s, translational accelerations in m/s², rotational in rad/s²;
the seated multiplying factors of rotations are in m/rad, so k·a_w is in m/s² on every axis.

Digital weighting filters. Each weighting is a cascade of analogue second-order sections (H_h, H_l,
H_t, and H_s for Wk only), each discretised on its own into one biquad; the biquads are run in direct
form II transposed. The plain bilinear transform compresses the frequency axis (Ω = (2/Δt)·tan(ωΔt/2))
and reads 3.4 % low at 80 Hz at 1 kHz sampling (docs/model.md §7). Pre-warping each section at its own
characteristic frequency does not cure this: H_t falls as 1/f from f4 (1–12.5 Hz) up to 80 Hz, so a
pre-warp at f4 leaves the warp of its 1/f asymptote untouched, and the cascade still reads 1.4 % low
at 80 Hz (method "prewarped", kept for comparison). Hence, by default (method "matched"):
  * H_h (0.4 Hz) and H_s (2.37/3.35 Hz) — flat above their corner, where warping does not matter —
    by the bilinear transform pre-warped at f1 and at √(f5·f6); this keeps H_h's double zero at DC.
  * H_t and H_l — those that shape the response up to 80 Hz — by a matched design after
    M. Vicanek, "Matched Second Order Digital Filters" (2016): poles mapped exactly, z = e^{pΔt}
    (impulse invariance of the poles), and the numerator chosen so that the digital power response
    |H(e^{jωΔt})|² equals the analogue |H(jω)|² at three frequencies: DC, the section's own corner
    (f4, resp. f2), and 80 Hz, the top of the ISO 2631-1 comfort band (Vicanek uses the Nyquist
    frequency as the third; 80 Hz is used here because it is where the accuracy is wanted). The
    numerator is the minimum-phase factor of that power response.
  * one pure delay z⁻¹: the matched biquads feed through instantly (b0 ≠ 0) where the analogue
    H_l·H_t does not, so they lead the analogue phase by ≈ 1.1 samples, nearly a pure time shift
    (32° at 80 Hz at 1 kHz); the delay leaves 0.1–0.2 samples (≤ 3.5° at 80 Hz at 1 kHz).
Measured against the analogue formula over 0.5–80 Hz (tests/models/test_comfort.py): worst
magnitude error 0.005 % at Δt = 1 ms, 0.05 % at 2 ms, 0.3 % at 4 ms. Sampling slower than
MIN_SAMPLE_RATE is refused.

Filters start from rest (zero state): the signal is taken to be zero before its first sample, as
the aircraft's accelerations are at the static start of a simulation. A signal that starts abruptly
away from zero (a sinusoid switched on) gives a start-up transient that decays to 0.5 % within
≈ 3 s (slowest pole: H_h, decay rate 2π·0.4/√2 ≈ 1.8 s⁻¹) but can set the peak and the MTVV; discard
it, or use records long against it.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

# ISO 2631-1:1997 Annex A, Table A.2 (the same parameters in ISO 8041:2005 / ISO 8041-1:2017,
# Annex B); docs/model.md §7. Frequencies in Hz; math.inf removes the section (H_t: no zero / no pole,
# H_s: no step); Q of a removed section is None. Band limiting Q1 = Q2 = 1/√2 for all weightings.
WEIGHTINGS = {
    "Wk": {"use": "vertical (z), seated", "f1": 0.4, "f2": 100.0, "f3": 12.5, "f4": 12.5, "Q4": 0.63,
           "f5": 2.37, "Q5": 0.91, "f6": 3.35, "Q6": 0.91},
    "Wd": {"use": "horizontal (x, y)", "f1": 0.4, "f2": 100.0, "f3": 2.0, "f4": 2.0, "Q4": 0.63,
           "f5": math.inf, "Q5": None, "f6": math.inf, "Q6": None},
    "We": {"use": "rotational (roll, pitch, yaw)", "f1": 0.4, "f2": 100.0, "f3": 1.0, "f4": 1.0, "Q4": 0.63,
           "f5": math.inf, "Q5": None, "f6": math.inf, "Q6": None},
}
BAND_LIMIT_Q = 1 / math.sqrt(2)  # Q1 = Q2

# ISO 2631-1:1997 §8.2.3 (comfort, seated, seat surface): multiplying factors, m/rad for rotations.
SEATED_FACTORS = {"z": 1.0, "roll": 0.63, "pitch": 0.40, "yaw": 0.20}
AXIS_WEIGHTING = {"z": "Wk", "roll": "We", "pitch": "We", "yaw": "We"}

# ISO 2631-1:1997 §6.2.1 and §6.3.3: the basic (RMS) method is normally sufficient for crest factors
# up to 9; the additional methods are advised when MTVV/a_w > 1.5 or VDV/(a_w·T^¼) > 1.75.
CREST_FACTOR_LIMIT = 9.0
MTVV_RATIO_LIMIT = 1.5
VDV_RATIO_LIMIT = 1.75

# ISO 2631-1:1997 Annex C (C.2.3): likely reactions to the overall vibration total value, m/s².
# The bands overlap; each is taken half-open, [low, high).
COMFORT_REACTIONS = (
    ("not uncomfortable", 0.0, 0.315),
    ("a little uncomfortable", 0.315, 0.63),
    ("fairly uncomfortable", 0.5, 1.0),
    ("uncomfortable", 0.8, 1.6),
    ("very uncomfortable", 1.25, 2.5),
    ("extremely uncomfortable", 2.0, math.inf),
)

METHODS = ("matched", "prewarped")
UPPER_MATCH_HZ = 80.0  # third match frequency of the matched sections: top of the 0.5–80 Hz band
ONE_SAMPLE_DELAY = np.array([0.0, 1.0, 0.0, 1.0, 0.0, 0.0])  # z⁻¹ as an sos row
MIN_SAMPLE_RATE = 250.0  # Hz; Nyquist 125 Hz must lie above f2 = 100 Hz and the 80 Hz match point


def _weighting(name: str) -> dict:
    if name not in WEIGHTINGS:
        raise ValueError(f"unknown weighting {name!r}; expected one of {', '.join(WEIGHTINGS)}")
    return WEIGHTINGS[name]


def frequency_response(name: str, f) -> np.ndarray:
    """Complex response W(j2πf) = H_h·H_l·H_t·H_s of the analogue weighting `name` ('Wk', 'Wd',
    'We') at frequencies f (Hz, scalar or array); the formulas of ISO 2631-1 Annex A (docs/model.md §7)."""
    w = _weighting(name)
    s = 2j * np.pi * np.asarray(f, dtype=float)
    w1, w2, w3, w4 = (2 * np.pi * w[k] for k in ("f1", "f2", "f3", "f4"))
    q = BAND_LIMIT_Q
    h_h = s**2 / (s**2 + w1 * s / q + w1**2)
    h_l = w2**2 / (s**2 + w2 * s / q + w2**2)
    h_t = (1 + s / w3) / (1 + s / (w["Q4"] * w4) + s**2 / w4**2)
    if math.isinf(w["f5"]):
        h_s = 1.0
    else:
        w5, w6 = 2 * np.pi * w["f5"], 2 * np.pi * w["f6"]
        h_s = (s**2 + w5 * s / w["Q5"] + w5**2) / (s**2 + w6 * s / w["Q6"] + w6**2)
    return h_h * h_l * h_t * h_s


def analogue_sections(name: str) -> list[tuple[str, np.ndarray, np.ndarray, float]]:
    """The sections of weighting `name` as (label, numerator, denominator, corner frequency Hz),
    polynomials in s with the highest power first; label in 'h', 'l', 't', 's'. Removed sections
    (f = ∞) are left out."""
    w = _weighting(name)
    w1, w2, w3, w4 = (2 * np.pi * w[k] for k in ("f1", "f2", "f3", "f4"))
    q = BAND_LIMIT_Q
    sections = [
        ("h", np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / q, w1**2]), w["f1"]),
        ("l", np.array([0.0, 0.0, w2**2]), np.array([1.0, w2 / q, w2**2]), w["f2"]),
        ("t", np.array([0.0, 1 / w3, 1.0]), np.array([1 / w4**2, 1 / (w["Q4"] * w4), 1.0]), w["f4"]),
    ]
    if not math.isinf(w["f5"]):
        w5, w6 = 2 * np.pi * w["f5"], 2 * np.pi * w["f6"]
        sections.append(("s", np.array([1.0, w5 / w["Q5"], w5**2]), np.array([1.0, w6 / w["Q6"], w6**2]),
                         math.sqrt(w["f5"] * w["f6"])))
    return sections


def _bilinear_biquad(num: np.ndarray, den: np.ndarray, f_warp: float, dt: float) -> np.ndarray:
    """Bilinear transform s = K(1 − z⁻¹)/(1 + z⁻¹), K = ω/tan(ωΔt/2): exact at f_warp (Hz)."""
    omega = 2 * np.pi * f_warp
    k = omega / math.tan(omega * dt / 2)

    def digital(p):
        p2, p1, p0 = p
        return np.array([p2 * k**2 + p1 * k + p0, 2 * (p0 - p2 * k**2), p2 * k**2 - p1 * k + p0])

    b, a = digital(num), digital(den)
    return np.concatenate([b, a]) / a[0]


def _matched_biquad(num: np.ndarray, den: np.ndarray, f_corner: float, f_upper: float, dt: float) -> np.ndarray:
    """Poles z = e^{pΔt}; numerator whose power response equals the analogue one at 0, f_corner and
    f_upper (Hz), minimum phase (Vicanek 2016). The power response of b0 + b1 z⁻¹ + b2 z⁻² is
    B0·φ0 + B1·φ1 + B2·φ2 with φ1 = sin²(ωΔt/2), φ0 = 1 − φ1, φ2 = 4φ0φ1, B0 = (b0+b1+b2)²,
    B1 = (b0−b1+b2)², B2 = −4·b0·b2: linear in (B0, B1, B2)."""
    z_poles = np.exp(np.roots(den) * dt)
    a = np.real(np.poly(z_poles))

    def analogue_power(f):
        s = 2j * np.pi * f
        return abs(np.polyval(num, s) / np.polyval(den, s)) ** 2

    def phis(f):
        phi1 = math.sin(math.pi * f * dt) ** 2
        return 1 - phi1, phi1, 4 * (1 - phi1) * phi1

    def pole_power(f):
        return abs(np.prod(np.exp(2j * np.pi * f * dt) - z_poles)) ** 2

    big_b0 = analogue_power(0.0) * abs(np.prod(-np.expm1(np.roots(den) * dt))) ** 2
    rows, rhs = [], []
    for f in (f_corner, f_upper):
        phi0, phi1, phi2 = phis(f)
        rows.append([phi1, phi2])
        rhs.append(analogue_power(f) * pole_power(f) - big_b0 * phi0)
    big_b1, big_b2 = np.linalg.solve(np.array(rows), np.array(rhs))
    w0, w1 = math.sqrt(big_b0), math.sqrt(max(big_b1, 0.0))
    mean = (w0 + w1) / 2
    discriminant = mean**2 + big_b2
    if big_b1 < 0 or discriminant < 0:
        raise ArithmeticError("matched biquad not realisable at this sampling interval")
    b0 = (mean + math.sqrt(discriminant)) / 2
    b = np.array([b0, (w0 - w1) / 2, -big_b2 / (4 * b0)])
    return np.concatenate([b, a])


def sos(name: str, dt: float, method: str = "matched") -> np.ndarray:
    """Second-order sections of the digital weighting `name` for sampling interval dt (s), shape
    (n_sections, 6), rows [b0, b1, b2, 1, a1, a2] as in scipy.signal's sos format. method 'matched'
    (default; see the module docstring; its last row is a one-sample delay) or 'prewarped' (every section by the bilinear transform
    pre-warped at its own corner frequency; 1.4 % low at 80 Hz at 1 kHz, kept for comparison).
    Designed once per (name, dt, method): the design costs 4× the filtering of a 10-s record."""
    return _sos(name, float(dt), method).copy()


@lru_cache(maxsize=64)
def _sos(name: str, dt: float, method: str) -> np.ndarray:
    """The cached design behind `sos`: never handed out (`sos` copies it); writable because
    scipy.signal.sosfilt takes only writable buffers."""
    _weighting(name)
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    if not dt > 0 or 1 / dt < MIN_SAMPLE_RATE:
        raise ValueError(f"dt = {dt} s: sampling must be at least {MIN_SAMPLE_RATE:g} Hz for the weightings")
    rows = []
    for label, num, den, f_corner in analogue_sections(name):
        if method == "matched" and label in ("t", "l"):
            rows.append(_matched_biquad(num, den, f_corner, UPPER_MATCH_HZ, dt))
        else:
            rows.append(_bilinear_biquad(num, den, f_corner, dt))
    if method == "matched":
        rows.append(ONE_SAMPLE_DELAY)
    return np.array(rows)


def weight_signal(name: str, signal, dt: float) -> np.ndarray:
    """The 1-D signal (sampled every dt s) through the digital weighting `name`, from rest."""
    x = np.asarray(signal, dtype=float)
    if x.ndim != 1:
        raise ValueError("weight_signal expects a 1-D signal")
    return weight_rows(name, x, dt)


def weight_rows(name: str, signals: np.ndarray, dt: float) -> np.ndarray:
    """Each row of `signals` (… × N, sampled every dt s) through the weighting `name`, from rest:
    one sosfilt call along the last axis (row by row, the same arithmetic as one signal)."""
    # imported on first use: scipy.signal brings scipy.stats with it (≈ 1 s), which `validate` never needs
    from scipy.signal import sosfilt

    return sosfilt(_sos(name, float(dt), "matched"), np.asarray(signals, dtype=float), axis=-1)


def state_space(name: str, dt: float, method: str = "matched") -> tuple[np.ndarray, ...]:
    """The digital weighting `name` at sampling interval dt (s) as one discrete state-space filter
    (A, B, C, D): s_{k+1} = A s_k + B x_k, y_k = C s_k + D x_k, from rest (s_0 = 0). The cascade of
    `sos` sections in series, each section's direct-form-II-transposed state (z1, z2) as two states,
    so it gives weight_signal's numbers (to round-off) and can be carried as filter states by a
    simulation, an NLP or a QP (optimize/): what they differentiate is what the report shows."""
    sections = sos(name, dt, method)
    n = 2 * len(sections)
    a, b, c = np.zeros((n, n)), np.zeros(n), np.zeros(n)
    d = 1.0
    # Section j sees as input the cascade so far: x_j = c_prev·s + d_prev·x.
    for j, (b0, b1, b2, _, a1, a2) in enumerate(sections.tolist()):
        i = 2 * j
        feed = np.array([b1 - a1 * b0, b2 - a2 * b0])
        a[i:i + 2, i:i + 2] = [[-a1, 1.0], [-a2, 0.0]]
        a[i:i + 2, :] += np.outer(feed, c)
        b[i:i + 2] = feed * d
        c = b0 * c
        c[i] += 1.0
        d = b0 * d
    return a, b.reshape(n, 1), c.reshape(1, n), np.array([[d]])


# --- metrics (ISO 2631-1 §6) ---------------------------------------------------------------------

def weighted_rms(a_w) -> float:
    """a_w = (mean of a_w²)^½ over the record (ISO 2631-1 eq. 1), in the signal's units."""
    a = np.asarray(a_w, dtype=float)
    return float(np.sqrt(np.mean(np.square(a))))


def running_rms(a_w, dt: float, tau: float = 1.0) -> np.ndarray:
    """Running RMS with linear integration over the last τ s (ISO 2631-1 eq. 5): at each sample n,
    (Σ of a_w² over the m = round(τ/dt) samples ending at n, times dt, / τ)^½. The signal is taken as
    zero before its first sample, so the first m − 1 values integrate what exists, divided by τ.
    (Hence MTVV ≥ a_w is guaranteed when the record holds a whole number of τ windows.)"""
    a = np.asarray(a_w, dtype=float)
    m = max(1, int(round(tau / dt)))
    cumulative = np.concatenate([[0.0], np.cumsum(np.square(a))])
    upper = np.arange(1, a.size + 1)
    window_sum = cumulative[upper] - cumulative[np.maximum(upper - m, 0)]
    return np.sqrt(np.maximum(window_sum, 0.0) / m)


def mtvv(a_w, dt: float, tau: float = 1.0) -> float:
    """Maximum transient vibration value: the largest running RMS (ISO 2631-1 eq. 6)."""
    return float(np.max(running_rms(a_w, dt, tau)))


def vdv(a_w, dt: float) -> float:
    """Vibration dose value (∫ a_w⁴ dt)^¼ (ISO 2631-1 eq. 8), each sample standing for dt s (the
    record lasts N·dt); units m/s^1.75 for a_w in m/s²."""
    a = np.asarray(a_w, dtype=float)
    return float((np.sum(a**4) * dt) ** 0.25)


def crest_factor(a_w) -> float:
    """max |a_w| / a_w (ISO 2631-1 §6.2.1); NaN for an all-zero signal."""
    a = np.asarray(a_w, dtype=float)
    r = weighted_rms(a)
    return float(np.max(np.abs(a)) / r) if r > 0 else float("nan")


def comfort_reaction(a_w_total: float) -> list[str]:
    """Labels of ISO 2631-1 Annex C whose band [low, high) holds the vibration total value
    (m/s²); the bands overlap, so one value may carry two labels (0.55 → a little and fairly)."""
    value = float(a_w_total)
    if not value >= 0:
        raise ValueError(f"comfort_reaction needs a non-negative value, got {a_w_total!r}")
    return [label for label, low, high in COMFORT_REACTIONS if low <= value < high]


def _finite_or_none(value: float):
    return float(value) if math.isfinite(value) else None


def _uniform_step(t: np.ndarray) -> float:
    steps = np.diff(t)
    if t.ndim != 1 or t.size < 2 or np.any(steps <= 0):
        raise ValueError("t must be a 1-D increasing time grid of at least two samples")
    dt = float(np.mean(steps))
    if np.max(np.abs(steps - dt)) > 1e-6 * dt:
        raise ValueError("comfort metrics need a uniform time grid")
    return dt


def axis_metrics(axis: str, acceleration, dt: float) -> dict:
    """Basic and additional ISO 2631-1 metrics of one axis ('z', 'roll', 'pitch', 'yaw'):
    a_w, MTVV (τ = 1 s), VDV in the axis's own units (rad/s² for rotations), k·a_w in m/s², and the
    crest factor and ratios MTVV/a_w, VDV/(a_w·T^¼), T = N·dt, with their ISO limits. Undefined
    ratios (zero signal) are None."""
    return axis_metrics_rows(axis, np.asarray(acceleration, dtype=float)[None, :], dt)[0]


def axis_metrics_rows(axis: str, accelerations: np.ndarray, dt: float) -> list[dict]:
    """`axis_metrics` of each row of `accelerations` (K × N), the filter and every reduction one
    pass along the last axis (the formulas of weighted_rms, running_rms, vdv and crest_factor)."""
    name = AXIS_WEIGHTING[axis]
    a = weight_rows(name, accelerations, dt)
    duration = a.shape[-1] * dt
    a_rms = np.sqrt(np.mean(np.square(a), axis=-1))
    m = max(1, int(round(1.0 / dt)))  # MTVV's τ = 1 s (running_rms)
    # running_rms's window sums by slices (no index arrays): sample u sums u − m + 1 … u, and the
    # first m samples the whole record so far
    cumulative = np.cumsum(np.square(a), axis=-1)
    window_sum = cumulative.copy()
    if cumulative.shape[-1] > m:  # (a record shorter than τ has only whole-record-so-far sums)
        window_sum[:, m:] -= cumulative[:, :cumulative.shape[-1] - m]
    a_mtvv = np.max(np.sqrt(np.maximum(window_sum, 0.0) / m), axis=-1)
    a_vdv = (np.sum(a**4, axis=-1) * dt) ** 0.25
    peak = np.max(np.abs(a), axis=-1)
    out = []
    for k in range(a.shape[0]):
        positive = a_rms[k] > 0
        r, mt, vd = float(a_rms[k]), float(a_mtvv[k]), float(a_vdv[k])
        mtvv_ratio = mt / r if positive else float("nan")
        vdv_ratio = vd / (r * duration**0.25) if positive else float("nan")
        crest = float(peak[k]) / r if positive else float("nan")
        out.append({
            "weighting": name,
            "factor": SEATED_FACTORS[axis],
            "a_w": r,
            "k_a_w": SEATED_FACTORS[axis] * r,
            "mtvv": mt,
            "vdv": vd,
            "crest_factor": _finite_or_none(crest),
            "mtvv_ratio": _finite_or_none(mtvv_ratio),
            "vdv_ratio": _finite_or_none(vdv_ratio),
            "basic_method_sufficient": bool(positive and crest <= CREST_FACTOR_LIMIT
                                            and mtvv_ratio <= MTVV_RATIO_LIMIT and vdv_ratio <= VDV_RATIO_LIMIT),
        })
    return out


def comfort_metrics(t, bounce_acc, pitch_acc, roll_acc) -> dict:
    """Seated comfort of the record (ISO 2631-1 §6, §8.2): bounce acceleration (m/s²) through Wk,
    pitch and roll accelerations (rad/s²) through We, each per `axis_metrics`; the point vibration
    total value a_v = (Σ (k·a_w)²)^½ over z, pitch, roll (m/s², eq. 9 with the factors of §8.2.3)
    and its Annex C comfort reaction labels. t: uniform time grid (s). JSON-ready."""
    t = np.asarray(t, dtype=float)
    signals = {"z": bounce_acc, "pitch": pitch_acc, "roll": roll_acc}
    rows = {}
    for axis, values in signals.items():
        values = np.asarray(values, dtype=float)
        if values.shape != t.shape:
            raise ValueError(f"{axis} acceleration has shape {values.shape}, t has {t.shape}")
        rows[axis] = values[None, :]
    return comfort_metrics_rows(t, rows["z"], rows["pitch"], rows["roll"])[0]


def comfort_metrics_rows(t, bounce_acc: np.ndarray, pitch_acc: np.ndarray, roll_acc: np.ndarray) -> list[dict]:
    """`comfort_metrics` of K records on one grid t (each acceleration K × len(t)), a list in order."""
    t = np.asarray(t, dtype=float)
    dt = _uniform_step(t)
    axes = {axis: axis_metrics_rows(axis, np.asarray(values, dtype=float), dt)
            for axis, values in (("z", bounce_acc), ("pitch", pitch_acc), ("roll", roll_acc))}
    out = []
    for k in range(np.shape(bounce_acc)[0]):
        mine = {axis: entries[k] for axis, entries in axes.items()}
        total = math.sqrt(sum(entry["k_a_w"] ** 2 for entry in mine.values()))
        out.append({
            "dt": dt,
            "duration": t.size * dt,
            "axes": mine,
            "total": {"a_v": total, "comfort_reaction": comfort_reaction(total)},
            "limits": {"crest_factor": CREST_FACTOR_LIMIT, "mtvv_ratio": MTVV_RATIO_LIMIT,
                       "vdv_ratio": VDV_RATIO_LIMIT},
        })
    return out


# --- 1/3-octave analysis -------------------------------------------------------------------------

# ISO 266 / IEC 61260 preferred (nominal) values of the base-ten 1/3-octave series, one decade.
_NOMINAL_MANTISSAS = (1.0, 1.25, 1.6, 2.0, 2.5, 3.15, 4.0, 5.0, 6.3, 8.0)
BAND_HALF_WIDTH = 10 ** (1 / 20)  # base-ten band edges centre·10^(±1/20): adjacent bands tile exactly


def third_octave_centres(f_min: float = 0.5, f_max: float = 80.0) -> tuple[np.ndarray, list[float]]:
    """The base-ten 1/3-octave bands whose nominal frequency lies in [f_min, f_max] (Hz):
    (exact centres 10^(n/10) Hz, nominal values 0.5, 0.63, 0.8, 1, …, 80 for labels)."""
    n_low = math.floor(10 * math.log10(f_min)) - 1
    n_high = math.ceil(10 * math.log10(f_max)) + 1
    exact, nominal = [], []
    for n in range(n_low, n_high + 1):
        label = round(_NOMINAL_MANTISSAS[n % 10] * 10 ** (n // 10), 10)
        if f_min * (1 - 1e-9) <= label <= f_max * (1 + 1e-9):
            exact.append(10 ** (n / 10))
            nominal.append(label)
    return np.array(exact), nominal


def third_octave_rms(signal, dt: float, centres) -> np.ndarray:
    """RMS of the signal (sampled every dt s) in each 1/3-octave band of the given exact centres
    (Hz), band edges centre·10^(±1/20) (IEC 61260-1 base ten; ≈ centre·2^(±1/6)).
    Method: one FFT of the whole record, no window. By Parseval, the mean square of the record is
    Σ_k c_k·|X_k|²/N² over the one-sided bins k (c = 1 at DC and at an even N's Nyquist bin, else 2);
    a band's mean square is that sum over the bins whose frequency k/(N·dt) lies in [lower, upper)
    edge. So squares of band RMS add up exactly to the variance when the bands cover every bin but
    DC. Resolution 1/(N·dt): a band narrower than a few bins (e.g. 0.5 Hz band, 0.115 Hz wide, on a
    10-s record) is coarse, and a sinusoid between bins leaks into neighbouring bands."""
    return third_octave_rms_rows(np.asarray(signal, dtype=float)[None, :], dt, centres)[0]


def third_octave_rms_rows(signals: np.ndarray, dt: float, centres) -> np.ndarray:
    """`third_octave_rms` of each row of `signals` (K × N): (K × bands), one FFT along the last axis."""
    x = np.asarray(signals, dtype=float)
    n = x.shape[-1]
    power = np.abs(np.fft.rfft(x, axis=-1)) ** 2 / n**2
    power[:, 1:] *= 2
    if n % 2 == 0:
        power[:, -1] /= 2
    f = np.fft.rfftfreq(n, dt)
    out = np.empty((x.shape[0], np.atleast_1d(centres).size))
    for j, centre in enumerate(np.atleast_1d(np.asarray(centres, dtype=float))):
        # the band's bins are one run of the increasing grid f; summed row by row (NumPy sums a small
        # contiguous block of rows in another order than one row, and a case's numbers must not
        # depend on its batch)
        low, high = np.searchsorted(f, centre / BAND_HALF_WIDTH, "left"), np.searchsorted(f, centre * BAND_HALF_WIDTH, "left")
        out[:, j] = [math.sqrt(float(np.sum(row[low:high]))) for row in power]
    return out


# --- exposure lines of the older ISO 2631 --------------------------------------------------------

# ISO 2631:1978 (and ISO 2631/1:1985), vertical (a_z) "fatigue-decreased proficiency" boundary,
# RMS acceleration (m/s²) on the flat 4–8 Hz part, by exposure time in hours (docs/model.md §7; the curves
# are reproduced in M.J. Griffin, Handbook of Human Vibration, Academic Press 1990). Only the exposure
# times docs/model.md states are carried.
FATIGUE_FLAT_LEVELS = {1: 1.18, 4: 0.53, 8: 0.315, 24: 0.14}
EXPOSURE_HOURS = tuple(FATIGUE_FLAT_LEVELS)  # the exposure times (h) with a line: 1, 4, 8, 24
BOUNDARY_FACTORS = {"fatigue": 1.0, "comfort": 1 / 3.15, "exposure": 2.0}  # reduced comfort −10 dB, exposure limit +6 dB
EXPOSURE_BAND = (1.0, 80.0)  # Hz, where the 1978 curves are defined


def exposure_limit(f, hours: float = 8, boundary: str = "fatigue") -> np.ndarray:
    """ISO 2631:1978 vertical exposure line (m/s² RMS per 1/3-octave band or of a sinusoid) at
    frequencies f (Hz): the flat level L of `hours` between 4 and 8 Hz, L·(4/f)^½ from 1 to 4 Hz,
    L·f/8 from 8 to 80 Hz; NaN outside 1–80 Hz. boundary 'fatigue' (fatigue-decreased proficiency),
    'comfort' (reduced comfort = fatigue / 3.15) or 'exposure' (exposure limit = fatigue × 2)."""
    if hours not in FATIGUE_FLAT_LEVELS:
        raise ValueError(f"exposure time {hours!r} h not tabulated; expected one of {sorted(FATIGUE_FLAT_LEVELS)}")
    if boundary not in BOUNDARY_FACTORS:
        raise ValueError(f"unknown boundary {boundary!r}; expected one of {', '.join(BOUNDARY_FACTORS)}")
    f = np.asarray(f, dtype=float)
    level = FATIGUE_FLAT_LEVELS[hours] * BOUNDARY_FACTORS[boundary]
    with np.errstate(divide="ignore", invalid="ignore"):
        shape = np.where(f < 4.0, np.sqrt(4.0 / f), np.where(f > 8.0, f / 8.0, 1.0))
    inside = (f >= EXPOSURE_BAND[0]) & (f <= EXPOSURE_BAND[1])
    return np.where(inside, level * shape, np.nan)
