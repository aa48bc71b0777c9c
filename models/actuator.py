"""The servo-valve actuator of docs/model.md §4–5 (paper eqs 15–16): F = G·l·|l|, with the servo gain G
given lumped or computed from the valve and supply data; valve-stroke and force limits; an optional
first-order valve lag. Data and symbolic helpers only: no simulation, no file I/O.

The paper gives no numbers for ka, Cd, w, the pressures or ρ, and prints its PID gains unit-free,
so l is a valve command in "valve units" and G (N per valve unit²) absorbs the unknown scaling.
Defaults (documented in `ActuatorSettings`) are chosen from the aircraft, never from the paper's
results: at full valve command (l = l_max = 1) the servo delivers 25 % of the gear's static strut
load — 10.8 kN nose, 21.6 kN per main gear for the Fokker preset — well inside what a 20.7 MPa
(3000 psi) aircraft supply can push through a strut piston sized by its static load at ~10 MPa
(≈ 2 × the static load), and small enough that the gear stays a suspension, not a jack.

In physical terms (eq. 16 as printed, l = 1 the valve fully open): a main-gear servo valve with a
20 mm² port (w = 2e-5 m²) passes Q = Cd·w·√(Δp/ρ) = 1.89e-3 m³/s (113 L/min) at Δp = 20.4 MPa,
and ka = G/Q² = 6.1e9 N·s²/m⁶ is the orifice law F = A_p ρ Q²/(2 Cd² A_o²) of a strut with an
86 cm² piston (its static load at 10 MPa) and a 40 mm² (7.2 mm) metering orifice; the nose gear, half
the load, the same valve and ka = 3.0e9. `tests/models/test_controllers.py` checks these numbers.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

SERVO_LAWS = ("printed", "orifice")
DEFAULT_FORCE_FRACTION = 0.25   # of the static strut load, at l = l_max
DEFAULT_VALVE_LIMIT = 1.0       # valve units
DEFAULT_VALVE_LAG = 0.004       # s: a 40 Hz servo valve (aircraft servo valves: 30–100 Hz)

# Representative physical data for `servo_gain` (MIL-PRF-5606 fluid, 3000 psi system): used in the
# README's worked example and as the defaults of the physical key set.
PHYSICAL_DEFAULTS = {"Cd": 0.61, "p_accum": 20.7e6, "p_res": 0.34e6, "rho": 850.0}


def servo_gain(ka: float, Cd: float, w: float, p_accum: float, p_res: float, rho: float,
               law: str = "printed") -> float:
    """G (N per valve unit²) of F = G l|l| from eq. 15–16: Q = Cd·w·l·√(Δp/ρ) ('printed') or
    Cd·w·l·√(2Δp/ρ) ('orifice'), F = ka·Q|Q|, Δp = p_accum − p_res (Pa). ka in N·s²/m⁶, w in m²
    per valve unit, ρ in kg/m³."""
    if law not in SERVO_LAWS:
        raise ValueError(f"law must be one of {SERVO_LAWS}, got {law!r}")
    pressure_drop = p_accum - p_res
    if pressure_drop <= 0:
        raise ValueError(f"p_accum must exceed p_res, got {p_accum} <= {p_res}")
    factor = 2.0 if law == "orifice" else 1.0
    return ka * (Cd * w) ** 2 * factor * pressure_drop / rho


@dataclass(frozen=True)
class ActuatorSettings:
    """Per-gear actuator data, gear order nose, left, right.

    servo_gain: G (N per valve unit²); valve_limit: l_max (valve units, > 0); force_limit: F_max (N,
    > 0); valve_lag: τ_v (s, ≥ 0; 0 = the valve follows its command instantly); valve_sign: +1 or −1
    (docs/model.md §4–5: +1 makes a compressing strut push back, i.e. adds damping); coupling: 'consistent'
    or 'paper' (docs/model.md §2)."""

    servo_gain: tuple
    valve_limit: tuple = (DEFAULT_VALVE_LIMIT,) * 3
    force_limit: tuple = (np.inf,) * 3
    valve_lag: float = DEFAULT_VALVE_LAG
    valve_sign: int = 1
    coupling: str = "consistent"

    def effective_valve_limit(self) -> np.ndarray:
        """The stroke at which either limit binds: min(l_max, √(F_max/G)) (valve units)."""
        gain = np.asarray(self.servo_gain, dtype=float)
        with np.errstate(divide="ignore"):
            force_stroke = np.where(gain > 0, np.sqrt(np.asarray(self.force_limit, float) / np.where(gain > 0, gain, 1.0)),
                                    np.inf)
        return np.minimum(np.asarray(self.valve_limit, float), force_stroke)


def default_servo_gain(static_strut_load: np.ndarray, valve_limit=DEFAULT_VALVE_LIMIT,
                       fraction: float = DEFAULT_FORCE_FRACTION) -> np.ndarray:
    """G such that full command gives `fraction` of the static strut load (N per valve unit²)."""
    return fraction * np.asarray(static_strut_load, dtype=float) / np.asarray(valve_limit, float) ** 2


def default_force_reach(static_strut_load: np.ndarray) -> np.ndarray:
    """|F| at full valve of the default servo (N per gear): G·l_max² with G = default_servo_gain,
    DEFAULT_FORCE_FRACTION of the static strut load — the force limit of the laws that command a
    force (the bound, the LQR, the MPC) when a study gives none."""
    return default_servo_gain(static_strut_load, DEFAULT_VALVE_LIMIT) * DEFAULT_VALVE_LIMIT ** 2


def servo_force(valve, gain):
    """F = G·l·|l| (N), positive extends the strut. Works on CasADi and NumPy values."""
    if isinstance(valve, (ca.SX, ca.MX, ca.DM)):
        return gain * valve * ca.fabs(valve)
    return np.asarray(gain) * np.asarray(valve) * np.abs(valve)
