"""The sky-hook law (Karnopp, Crosby & Harwood 1974) per gear, and its closed loop as one symbolic
`System` per structure (coupling, force lag or not, force limit or not), every number — plant
parameters, sky-hook gains, force limits, lag — a symbolic parameter. Registered as the gear type
`skyhook` (`LAW`). No simulation, no file I/O.

The actuator force on gear i opposes the absolute vertical velocity of the fuselage at that gear's
attachment, as if a damper c_sky,i hung the fuselage from the sky:

    v_i = (T [u̇, θ̇, φ̇])_i                             attachment velocity (m/s, + up)
    F_cmd,i = −c_sky,i · v_i                           c_sky,i ≥ 0 (N·s/m); F + extends the strut
    F̄_i = sat(F_cmd,i) = clip(F_cmd,i, −F_max,i, F_max,i)   only when a force limit is given
    τ Ḟ_i = F̄_i − F_i   (or F_i = F̄_i when τ = 0)            the force lag

The actuator is the PID's servo valve where that makes sense (models.actuator): the law commands a
force, the valve delivers it (its quadratic F = G l|l| is inverted by the valve command l =
sgn F √(|F|/G), so it does not appear here), the servo valve's first-order lag becomes a lag on
the force (τ = tau_v, default the PID's 4 ms; 0 is the ideal law), and the force limit F_max is the
actuator's reach (default none: a linear law; with it the loop saturates and is not linear). There
is no valve stroke, hence no describing-function twin and no time at the valve limit.

Under `consistent` coupling a negative F pulls the fuselage down at the attachment (and the wheel
up): the law damps the fuselage against the inertial frame through the strut. Under `paper`
coupling F enters as eqs 1–12 print it (docs/model.md §2) and the law is not a sky-hook any more.
"""
from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from ..actuator import DEFAULT_VALVE_LAG
from ..parameters import GRAVITY, AircraftParameters, plausible_range
from ..plant import (COUPLINGS, N_COORDS, N_STATES, PLANT_OUTPUT_NAMES, PLANT_PARAMETER_NAMES, kinematic_matrix,
                     plant_function, plant_output_function)
from ..simulation import System
from .law import (GEARS, ClosedLoop, LawParameter, LawSpec, Tunable, gathered, make_system, named_entries, per_gear_text,
                  register_system)

SKYHOOK_PARAMETER_NAMES = tuple(f"c_sky_{g}" for g in GEARS) + tuple(f"force_limit_{g}" for g in GEARS) + ("force_lag",)
SKYHOOK_SYSTEM_PARAMETER_NAMES = PLANT_PARAMETER_NAMES + SKYHOOK_PARAMETER_NAMES
"""The parameter vector of every `skyhook_system`, entry by entry (its System's parameter_names)."""
SKYHOOK_OUTPUT_NAMES = PLANT_OUTPUT_NAMES + tuple(f"{q}_{g}" for q in ("attachment_velocity", "force_cmd") for g in GEARS)
DESIGN_DAMPING_RATIO = 0.7  # the textbook sky-hook target, ≈ 1/√2


def skyhook_system(coupling: str = "consistent", force_lag: bool = True, force_limit: bool = False) -> System:
    """The closed loop. States: plant (12) and, with `force_lag`, the actuator forces F (3, N).
    Inputs w: runway elevation (3, m). Parameters: the plant's (PLANT_PARAMETER_NAMES) then
    SKYHOOK_PARAMETER_NAMES: c_sky per gear (N·s/m), force limit per gear (N; used only with
    `force_limit`), force lag τ (s; used only with `force_lag`). Outputs: the plant's, then the
    attachment velocities v (m/s) and the commanded forces F_cmd = −c_sky v (N)."""
    return _skyhook_system(coupling, bool(force_lag), bool(force_limit))


@lru_cache(maxsize=None)
def _skyhook_system(coupling: str, force_lag: bool, force_limit: bool) -> System:
    if coupling not in COUPLINGS:
        raise ValueError(f"coupling must be one of {COUPLINGS}, got {coupling!r}")
    plant, plant_out = plant_function(coupling), plant_output_function(coupling)
    x = ca.SX.sym("x", N_STATES + (3 if force_lag else 0))
    w, w_rate = ca.SX.sym("w", 3), ca.SX.sym("w_rate", 3)
    p = ca.SX.sym("p", len(SKYHOOK_SYSTEM_PARAMETER_NAMES))
    v = named_entries(p, SKYHOOK_SYSTEM_PARAMETER_NAMES)
    p_plant = gathered(v, PLANT_PARAMETER_NAMES)
    c_sky, limit = (gathered(v, [f"{k}_{g}" for g in GEARS]) for k in ("c_sky", "force_limit"))
    tau = v["force_lag"]

    x_plant = x[:N_STATES]
    attachment_velocity = kinematic_matrix(p_plant) @ x_plant[N_COORDS:N_COORDS + 3]
    command = -c_sky * attachment_velocity
    target = ca.fmax(-limit, ca.fmin(limit, command)) if force_limit else command
    force = x[N_STATES:] if force_lag else target
    xdot = ca.vertcat(plant(x_plant, w, w_rate, force, p_plant),
                      (target - force) / tau if force_lag else ca.SX(0, 1))
    y = ca.vertcat(plant_out(x_plant, w, w_rate, force, p_plant), attachment_velocity, command)
    name = f"skyhook_{coupling}_{'lag' if force_lag else 'nolag'}_{'limited' if force_limit else 'linear'}"
    ode = ca.Function(f"{name}_ode", [x, w, w_rate, p], [xdot])
    outputs = ca.Function(f"{name}_outputs", [x, w, w_rate, p], [ca.densify(y)])
    return register_system("skyhook", make_system(name, ode, outputs, x.numel(), 3, SKYHOOK_SYSTEM_PARAMETER_NAMES,
                                                  ("ug_nose", "ug_left", "ug_right"), SKYHOOK_OUTPUT_NAMES))


def skyhook_parameter_vector(aircraft: AircraftParameters, c_sky, force_limit=None,
                             force_lag: float = DEFAULT_VALVE_LAG) -> np.ndarray:
    """Numbers for `skyhook_system`'s parameter vector, in its order. c_sky (N·s/m) and
    force_limit (N, None: no limit, carried as inf) per gear or one for all; force_lag τ (s)."""
    c_sky = np.broadcast_to(np.asarray(c_sky, dtype=float), (3,))
    limit = np.full(3, np.inf) if force_limit is None else np.broadcast_to(np.asarray(force_limit, dtype=float), (3,))
    return np.concatenate([aircraft.vector(), c_sky, limit, [float(force_lag)]])


def design_damping(aircraft: AircraftParameters, damping_ratio: float = DESIGN_DAMPING_RATIO) -> np.ndarray:
    """c_sky per gear (N·s/m) of the textbook sky-hook design: the sprung mass each gear carries
    (its static strut load over g) on its strut spring ks, damped to `damping_ratio` by the
    sky-hook alone, c = 2 ζ √(ks m). A starting point from the aircraft's data, not a tuning."""
    sprung_mass = aircraft.static_state()["strut_load"] / GRAVITY
    ks = np.array([aircraft[f"ks{i}"] for i in (1, 2, 3)])
    return 2.0 * damping_ratio * np.sqrt(ks * sprung_mass)


def build(aircraft: AircraftParameters, options: dict) -> ClosedLoop:
    """The closed loop of the options: c_sky (3, N·s/m), F_max (3, N, or None), tau_v (s), coupling."""
    c_sky = np.asarray(options["c_sky"], dtype=float)
    limit = options.get("F_max")
    tau = float(options.get("tau_v", DEFAULT_VALVE_LAG))
    coupling = options.get("coupling", "consistent")
    system = skyhook_system(coupling, tau > 0, limit is not None)
    vector = skyhook_parameter_vector(aircraft, c_sky, limit, tau)
    limits = np.full(3, np.inf) if limit is None else np.asarray(limit, dtype=float)
    description = {"type": "skyhook", "c_sky": dict(zip(GEARS, c_sky)), "force_limit": dict(zip(GEARS, limits)),
                   "force_lag_s": tau, "coupling": coupling, "linear": limit is None}
    return ClosedLoop(system, vector, description, linear=limit is None)


def summary(d: dict) -> dict:
    limit = d["force_limit"]
    limited = all(v is not None and np.isfinite(v) for v in limit.values())
    return {"c_sky nose / main (N·s/m)": per_gear_text(d["c_sky"]),
            "force limit nose / main": (per_gear_text(limit) + " N") if limited else "none (linear)",
            "coupling, lag": f"{d['coupling']}, τ {d['force_lag_s']:g} s"}


LAW = LawSpec(
    name="skyhook",
    doc="sky-hook: each gear's force opposes the fuselage's absolute vertical velocity at its attachment",
    parameters=(
        # le: the plausible damping range of aircraft.overrides (models.parameters.plausible_range)
        LawParameter("c_sky", "per_gear", "N·s/m", "sky-hook damping per gear", ge=0, le=plausible_range("damping")[1]),
        LawParameter("F_max", "per_gear", "N", "force limit per gear; none: a linear law", default=None, gt=0),
        LawParameter("tau_v", "number", "s", "the servo valve's lag, as a first-order lag on the force; 0: none",
                     default=DEFAULT_VALVE_LAG, ge=0, time_constant=True),
        LawParameter("coupling", "choice", doc="B_a of docs/model.md §2", default="consistent", options=COUPLINGS),
    ),
    build=build,
    linear=True,
    summary=summary,
    # up to 4× the ζ = 0.7 design damping of the main gears (8.4e4 N·s/m): a strut damper's order
    tunable=(Tunable("c_sky_{gear}", "N·s/m", 0.0, 4e5),),
)
