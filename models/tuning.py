"""Ziegler–Nichols ultimate-gain tuning on the model (paper §5, Tables 2–3), by the linearised loop.

For one gear at a time (the others passive), the P-only loop l = σ kp (ṙ − ṡ_i) drives the servo,
F_i = G l|l|. That force law has zero slope at l = 0, so the small-signal loop is open: a linearised
ultimate gain only exists for a valve amplitude A, through the describing function of l|l|,
N(A) = 8GA/(3π) (N per valve unit). With it the loop is linear —

    ẋ = A_p x + B_i F,  F = N·l,  τ_v l̇ = l_cmd − l (or l = l_cmd),  l_cmd = −σ k ṡ_i

— and the ultimate gain Ku is the smallest k > 0 at which a closed-loop eigenvalue reaches the
imaginary axis (found by bracketing and bisection on the eigenvalues), Pu = 2π/ω there. Where no
k up to `k_max` destabilises the loop, or the crossing is real (no oscillation), there is no
Ziegler–Nichols point, and `UltimateGain.reason` says why. Linear algebra only: no I/O.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .parameters import GEARS, AircraftParameters
from .plant import numeric_matrices

GEAR_INDEX = {g: i for i, g in enumerate(GEARS)}

# Classic Ziegler–Nichols rules (ultimate-gain method): kp, Ti, Td as multiples of Ku and Pu.
ZN_RULES = {"P": (0.5, None, None), "PI": (0.45, 1 / 1.2, None), "PID": (0.6, 0.5, 0.125)}


@dataclass(frozen=True)
class UltimateGain:
    """Ku (the loop's gain unit), Pu (s) and ω (rad/s) of the critical pole pair; finite False with a
    reason when there is no Ziegler–Nichols point."""

    finite: bool
    ku: float | None = None
    pu: float | None = None
    omega: float | None = None
    reason: str = ""


def max_real_part(a: np.ndarray) -> float:
    return float(np.max(np.linalg.eigvals(a).real))


def ultimate_gain(closed_loop, k_max: float = 1e6, k_min: float = 1e-9, tolerance: float = 1e-10) -> UltimateGain:
    """Smallest k > 0 where `closed_loop(k)` (a state matrix) first has an eigenvalue with Re ≥ 0.
    The scan is logarithmic (20 points per decade) and the bracket is refined by bisection on log k."""
    if max_real_part(closed_loop(0.0)) >= 0:
        return UltimateGain(False, reason="the loop is unstable already at zero gain")
    ks = np.logspace(np.log10(k_min), np.log10(k_max), int(20 * np.log10(k_max / k_min)) + 1)
    previous = k_min
    for k in ks:
        if max_real_part(closed_loop(k)) >= 0:
            low, high = previous, k
            break
        previous = k
    else:
        return UltimateGain(False, reason=f"no gain up to {k_max:g} destabilises the loop")
    while high / low - 1 > tolerance:
        mid = np.sqrt(low * high)
        low, high = (mid, high) if max_real_part(closed_loop(mid)) < 0 else (low, mid)
    eigenvalues = np.linalg.eigvals(closed_loop(high))
    critical = eigenvalues[np.argmax(eigenvalues.real)]
    omega = abs(critical.imag)
    if omega < 1e-6 * max(1.0, abs(critical.real)) + 1e-9:
        return UltimateGain(False, ku=float(high), reason=f"at k = {high:.4g} a real pole crosses into the right "
                                                          "half-plane: the loop diverges without oscillating")
    return UltimateGain(True, ku=float(high), pu=float(2 * np.pi / omega), omega=float(omega))


def describing_gain(servo_gain: float, amplitude: float) -> float:
    """Fundamental-harmonic gain of F = G l|l| for l = A sin ωt: 8GA/(3π) (N per valve unit)."""
    return 8.0 * servo_gain * amplitude / (3.0 * np.pi)


def gear_loop(params: AircraftParameters, gear: str, servo_gain: float, amplitude: float, valve_lag: float,
              valve_sign: int = 1, coupling: str = "consistent"):
    """k -> closed-loop state matrix of the P-only loop on one gear (the others passive)."""
    m = numeric_matrices(params, coupling)
    mass_inv = np.linalg.inv(m["M"])
    n = 6
    a_plant = np.block([[np.zeros((n, n)), np.eye(n)], [-mass_inv @ m["K"], -mass_inv @ m["C"]]])
    i = GEAR_INDEX[gear]
    b_force = np.concatenate([np.zeros(n), mass_inv @ m["B_a"][:, i]])
    strut_rate = np.concatenate([np.zeros(n), m["T"][i], -np.eye(3)[i]])  # ṡ_i = T_i·[u̇ θ̇ φ̇] − u̇_i
    gain = describing_gain(servo_gain, amplitude)

    if valve_lag > 0:
        def closed_loop(k):
            top = np.hstack([a_plant, (b_force * gain)[:, None]])
            bottom = np.hstack([-valve_sign * k * strut_rate / valve_lag, [-1.0 / valve_lag]])
            return np.vstack([top, bottom])
    else:
        def closed_loop(k):
            return a_plant - valve_sign * k * gain * np.outer(b_force, strut_rate)
    return closed_loop


def zn_gains(result: UltimateGain) -> dict:
    """kp, ki, kd of the classic P, PI and PID rules from Ku and Pu (ki = kp/Ti, kd = kp·Td)."""
    if not result.finite:
        return {}
    out = {}
    for name, (kp_factor, ti_factor, td_factor) in ZN_RULES.items():
        kp = kp_factor * result.ku
        ki = kp / (ti_factor * result.pu) if ti_factor else 0.0
        kd = kp * td_factor * result.pu if td_factor else 0.0
        out[name] = {"kp": kp, "ki": ki, "kd": kd}
    return out
