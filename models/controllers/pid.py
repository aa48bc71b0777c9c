"""The PID servo law of docs/model.md §4–5 (paper eqs 17–21) per gear, and the closed loop
(plant + controller states + derivative filter + valve lag) as one symbolic `System`, built once per
structure (coupling, lag or not) with every number — plant parameters, gains, servo gain, limits,
time constants, valve sign — a symbolic parameter. No simulation, no file I/O.

The law on the strut deflection s_i (extension +) and a reference r_i(t) (0 by default):

    e_i = ṙ_i − ṡ_i                                   velocity error (the paper's e)
    u_i = kp e_i + I_i + kd (e_i − v_i)/τ_d             I_i: "integral" term = ki (r_i − s_i)
    İ_i = ki e_i + (ū_i − u_i)/T_t                      back-calculation anti-windup (if ki > 0)
    τ_d v̇_i = e_i − v_i                                 first-order filter: (e − v)/τ_d ≈ ė
    l_cmd = σ u_i,  ū_i = σ sat(l_cmd)                   σ = valve_sign, sat at the valve limit
    τ_v l̇_i = sat(l_cmd) − l_i   (or l_i = sat(l_cmd))    valve lag
    F_i = G_i l_i |l_i|

The derivative acts on the filtered velocity error, so the loop is an explicit ODE (s̈ depends on F
itself: differentiating it directly would be an algebraic loop). The force limit is carried as the
equivalent stroke √(F_max/G): within it, F = G l|l| never exceeds F_max.

Registered as the gear type `pid` (`LAW`); its servo gain can be swept by the compare kind.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ..actuator import ActuatorSettings, servo_force
from ..parameters import AircraftParameters
from ..plant import (N_COORDS, N_STATES, PLANT_OUTPUT_NAMES, PLANT_PARAMETER_NAMES, kinematic_matrix, plant_function,
                     plant_output_function)
from ..simulation import System
from .law import (GEARS, ClosedLoop, LawParameter, LawSpec, ServoGainSweep, Tunable, gathered, make_system, named_entries,
                  register_system)
DEFAULT_DERIVATIVE_FILTER = 0.002  # s: τ_d, well above the 0.125 ms RK4 step, below the 5 Hz body modes
DEFAULT_TRACKING_TIME = 0.05  # s: T_t of the anti-windup

# Tables 2 and 3 (kp, ki, kd): nose gear, main gears.
GAIN_PRESETS = {
    "zn_paper": {"nose": (0.1, 1.0, 0.0025), "main": (0.6, 190.0, 0.0001)},
    "zn_paper_pi": {"nose": (0.1, 1.0, 0.0), "main": (0.6, 190.0, 0.0)},
    "zn_paper_p": {"nose": (0.1, 0.0, 0.0), "main": (0.6, 0.0, 0.0)},
}

CONTROLLER_PARAMETER_NAMES = tuple(
    [f"{k}_{g}" for k in ("kp", "ki", "kd", "servo_gain", "valve_stroke_limit") for g in GEARS]
    + ["derivative_filter", "valve_lag", "valve_sign", "tracking_time"])
PID_PARAMETER_NAMES = PLANT_PARAMETER_NAMES + CONTROLLER_PARAMETER_NAMES
"""The parameter vector of every `pid_system`, entry by entry (its System's parameter_names)."""
CLOSED_LOOP_OUTPUT_NAMES = PLANT_OUTPUT_NAMES + tuple(
    f"{q}_{g}" for q in ("valve", "valve_cmd", "pid_integral") for g in GEARS)


@dataclass(frozen=True)
class PidGains:
    """kp, ki, kd per gear (nose, left, right), unit-free as in the paper."""

    kp: tuple
    ki: tuple
    kd: tuple

    @classmethod
    def preset(cls, name: str) -> "PidGains":
        if name not in GAIN_PRESETS:
            raise ValueError(f"unknown gain preset {name!r} (allowed: {', '.join(GAIN_PRESETS)})")
        nose, main = GAIN_PRESETS[name]["nose"], GAIN_PRESETS[name]["main"]
        return cls(*(tuple(float(v) for v in (nose[i], main[i], main[i])) for i in range(3)))

    @classmethod
    def from_table(cls, table: dict) -> "PidGains":
        """{'nose': {kp, ki, kd}, 'main': {...}} or {'nose': ..., 'left': ..., 'right': ...}."""
        rows = [table["nose"], table.get("left", table.get("main")), table.get("right", table.get("main"))]
        return cls(*(tuple(float(row.get(k, 0.0)) for row in rows) for k in ("kp", "ki", "kd")))

    def as_table(self) -> dict:
        return {g: {"kp": self.kp[i], "ki": self.ki[i], "kd": self.kd[i]} for i, g in enumerate(GEARS)}


SERVO_FORMS = ("quadratic", "linear")
SATURATIONS = ("hard", "smooth")
# The smooth valve limit of the optimiser (issue 11): sat_ε(c) = (√((c+L)²+ε²) − √((c−L)²+ε²))/2
# with ε = SMOOTH_SATURATION·L. It is odd, increasing and C∞; |sat_ε(c) − clip(c, ±L)| ≤ ε/2 for
# every c (the largest gap is at |c| = L; docs/model.md §13.1), i.e. 1 % of the valve limit. The
# optimiser solves on it and the result is re-simulated with the hard clip.
SMOOTH_SATURATION = 0.02
# System (by its structure_key, never its name alone) -> (coupling, valve_lag, servo form, saturation),
# filled by pid_system.
_PID_STRUCTURE: dict = {}


@lru_cache(maxsize=None)
def pid_system(coupling: str = "consistent", valve_lag: bool = True, servo: str = "quadratic",
               saturation: str = "hard") -> System:
    """The closed loop. States: plant (12), integral terms I (3), derivative filters v (3) and, with
    `valve_lag`, valve strokes l (3). Inputs w: runway elevation (3, m) and strut reference r (3, m).
    Parameters: the plant's (PLANT_PARAMETER_NAMES) then CONTROLLER_PARAMETER_NAMES, named so
    (PID_PARAMETER_NAMES).
    `servo`: `quadratic` is the servo law F = G l|l|; `linear` is F = G l, the twin used for the
    describing-function linearisation (its servo_gain entries then hold N(A), N per valve unit).
    `saturation`: `hard` clips the valve command at its limit; `smooth` is the optimiser's twin
    (SMOOTH_SATURATION): same parameters, same names, a valve target within 1 % of the limit of the
    hard one everywhere."""
    if servo not in SERVO_FORMS:
        raise ValueError(f"servo must be one of {SERVO_FORMS}, got {servo!r}")
    if saturation not in SATURATIONS:
        raise ValueError(f"saturation must be one of {SATURATIONS}, got {saturation!r}")
    plant, plant_out = plant_function(coupling), plant_output_function(coupling)
    n_ctrl = 6 + (3 if valve_lag else 0)
    x = ca.SX.sym("x", N_STATES + n_ctrl)
    w, w_rate = ca.SX.sym("w", 6), ca.SX.sym("w_rate", 6)
    p = ca.SX.sym("p", len(PID_PARAMETER_NAMES))
    v = named_entries(p, PID_PARAMETER_NAMES)
    p_plant = gathered(v, PLANT_PARAMETER_NAMES)
    kp, ki, kd, gain, stroke_limit = (gathered(v, [f"{k}_{g}" for g in GEARS])
                                      for k in ("kp", "ki", "kd", "servo_gain", "valve_stroke_limit"))
    tau_d, tau_v, sign, tracking = (v[n] for n in ("derivative_filter", "valve_lag", "valve_sign", "tracking_time"))

    x_plant = x[:N_STATES]
    integral = x[N_STATES:N_STATES + 3]
    filtered = x[N_STATES + 3:N_STATES + 6]
    ground, ground_rate = w[:3], w_rate[:3]
    reference_rate = w_rate[3:6]

    T = kinematic_matrix(p_plant)
    strut_rate = T @ x_plant[N_COORDS:N_COORDS + 3] - x_plant[N_COORDS + 3:N_STATES]
    error = reference_rate - strut_rate
    command = kp * error + integral + kd * (error - filtered) / tau_d
    valve_cmd = sign * command
    if saturation == "hard":
        valve_target = ca.fmax(-stroke_limit, ca.fmin(stroke_limit, valve_cmd))
    else:
        eps2 = (SMOOTH_SATURATION * stroke_limit) ** 2
        valve_target = (ca.sqrt((valve_cmd + stroke_limit) ** 2 + eps2) - ca.sqrt((valve_cmd - stroke_limit) ** 2 + eps2)) / 2
    achieved = sign * valve_target
    valve = x[N_STATES + 6:] if valve_lag else valve_target
    force = servo_force(valve, gain) if servo == "quadratic" else gain * valve

    xdot = ca.vertcat(
        plant(x_plant, ground, ground_rate, force, p_plant),
        # back-calculation only where there is integral action: with ki = 0 there is nothing to wind up
        ki * error + ca.if_else(ki > 0, 1.0, 0.0) * (achieved - command) / tracking,
        (error - filtered) / tau_d,
        (valve_target - valve) / tau_v if valve_lag else ca.SX(0, 1),
    )
    y = ca.vertcat(plant_out(x_plant, ground, ground_rate, force, p_plant), valve, valve_cmd, integral)
    name = (f"pid_{coupling}_{'lag' if valve_lag else 'nolag'}" + ("" if servo == "quadratic" else "_linear")
            + ("" if saturation == "hard" else "_smooth"))
    ode = ca.Function(f"{name}_ode", [x, w, w_rate, p], [xdot])
    outputs = ca.Function(f"{name}_outputs", [x, w, w_rate, p], [ca.densify(y)])
    system = make_system(name, ode, outputs, x.numel(), 6, PID_PARAMETER_NAMES,
                         ("ug_nose", "ug_left", "ug_right", "ref_nose", "ref_left", "ref_right"), CLOSED_LOOP_OUTPUT_NAMES)
    _PID_STRUCTURE[system] = (coupling, valve_lag, servo, saturation)
    return register_system("pid", system)


def pid_parameter_vector(params: AircraftParameters, gains: PidGains, actuator: ActuatorSettings,
                         derivative_filter: float = DEFAULT_DERIVATIVE_FILTER,
                         tracking_time: float = DEFAULT_TRACKING_TIME) -> np.ndarray:
    """Numbers for `pid_system`'s parameter vector, in its order (PID_PARAMETER_NAMES)."""
    controller = np.concatenate([gains.kp, gains.ki, gains.kd, actuator.servo_gain,
                                 actuator.effective_valve_limit(),
                                 [derivative_filter, actuator.valve_lag, actuator.valve_sign, tracking_time]])
    return np.concatenate([params.vector(), np.asarray(controller, dtype=float)])


_SERVO_GAINS = tuple(f"servo_gain_{g}" for g in GEARS)
_VALVE_LIMITS = tuple(f"valve_stroke_limit_{g}" for g in GEARS)


def _slots(names) -> list[int]:
    """Positions of `names` in every pid_system's vector (for hooks that get a vector, no System)."""
    return [PID_PARAMETER_NAMES.index(n) for n in names]


def integral_mode_count(system: System) -> int:
    """Exact zero eigenvalues of a PID loop's linearisation: one per gear. With ki > 0 the gear
    conserves I + ki·s while its valve is inside its limit (İ = ki(ṙ − ṡ)); with ki = 0 its I stays
    at its initial value. Either way that eigenvalue is the free constant of the integral term, not
    a mode that can grow, and the verdict sets it aside."""
    return 3 if system in _PID_STRUCTURE else 0


def describing_function_twin(system: System, vector: np.ndarray, amplitude) -> tuple[System, np.ndarray] | None:
    """The PID loop with each gear's F = G l|l| replaced by its describing-function slope
    N(A) = 8·G·A/(3π) at valve amplitude A (valve units, per gear), as a linear-servo System and
    its parameter vector; None for systems that are not a quadratic-servo PID loop. The quadratic
    law has zero slope at l = 0, so the small-signal linearisation cannot see what the loop does at
    a finite valve stroke (a negative spring from ki with valve sign −1, for one)."""
    structure = _PID_STRUCTURE.get(system)
    if structure is None or structure[2] != "quadratic":
        return None
    twin = pid_system(structure[0], structure[1], "linear", structure[3])
    gains = system.parameter_indices(_SERVO_GAINS)
    out = np.array(vector, dtype=float)
    out[gains] = 8.0 * out[gains] * np.broadcast_to(np.asarray(amplitude, float), (3,)) / (3.0 * np.pi)
    return twin, out


def valve_stroke_limit(system: System, vector: np.ndarray) -> np.ndarray | None:
    """The effective valve stroke limit per gear of a PID loop's parameter vector (None otherwise)."""
    if system not in _PID_STRUCTURE:
        return None
    return np.asarray(vector, float)[system.parameter_indices(_VALVE_LIMITS)]


def smooth_twin(system: System) -> System | None:
    """The loop with the smooth valve limit (SMOOTH_SATURATION) in place of the clip: the same
    parameter vector drives both. None for a System that is not a hard-limited PID loop."""
    structure = _PID_STRUCTURE.get(system)
    if structure is None or structure[3] != "hard":
        return None
    return pid_system(structure[0], structure[1], structure[2], "smooth")


def system_for(actuator: ActuatorSettings) -> System:
    return pid_system(actuator.coupling, actuator.valve_lag > 0)


# ------------------------------------------------------------------------------------------------
# The PID law as a registered gear type

def build(aircraft: AircraftParameters, options: dict) -> ClosedLoop:
    """The closed loop of the study's options: `gains` (PidGains), `actuator` (ActuatorSettings),
    `derivative_filter` and `tracking_time` (s)."""
    gains, settings = options["gains"], options["actuator"]
    vector = pid_parameter_vector(aircraft, gains, settings, options["derivative_filter"], options["tracking_time"])
    gain = np.asarray(settings.servo_gain, dtype=float)
    stroke = settings.effective_valve_limit()
    force_limit = np.asarray(settings.force_limit, dtype=float)
    static_load = aircraft.static_state()["strut_load"]
    description = {"type": "pid", "gains": gains.as_table(),
                   "servo_gain": dict(zip(GEARS, gain)), "valve_stroke_limit": dict(zip(GEARS, stroke)),
                   "force_limit": dict(zip(GEARS, force_limit)), "valve_lag_s": settings.valve_lag,
                   "valve_sign": settings.valve_sign, "coupling": settings.coupling,
                   "peak_force_at_limit": dict(zip(GEARS, gain * stroke ** 2)),
                   "peak_force_over_static_load": dict(zip(GEARS, gain * stroke ** 2 / static_load))}
    return ClosedLoop(system_for(settings), vector, description, linear=False)


def summary(d: dict) -> dict:
    """The report's columns for a pid gear (gains, servo gain, valve, reach)."""
    g = d["gains"]
    return {"gains kp/ki/kd": f"nose {g['nose']['kp']:g}/{g['nose']['ki']:g}/{g['nose']['kd']:g}, "
                              f"main {g['left']['kp']:g}/{g['left']['ki']:g}/{g['left']['kd']:g}",
            "G nose / main": f"{d['servo_gain']['nose']:.3g} / {d['servo_gain']['left']:.3g} N",
            "valve sign, coupling, lag": f"{d['valve_sign']:+d}, {d['coupling']}, τ_v {d['valve_lag_s']:g} s",
            "peak force / static load (nose / main)": f"{100 * d['peak_force_over_static_load']['nose']:.0f} % / "
                                                      f"{100 * d['peak_force_over_static_load']['left']:.0f} %"}


def _scaled(vector: np.ndarray, factor: float, sign: int) -> np.ndarray:
    out = np.array(vector, dtype=float)
    out[_slots(_SERVO_GAINS)] *= factor
    out[_slots(["valve_sign"])] = sign
    return out


def _servo_gain(vector: np.ndarray) -> np.ndarray:
    return np.asarray(vector, float)[_slots(_SERVO_GAINS)]


LAW = LawSpec(
    name="pid",
    doc="the PID servo law of eqs 17-21 on the strut velocity error, through the servo valve F = G l|l|",
    parameters=(
        LawParameter("gains", "pid_gains", doc="Tables 2-3 preset or per-gear {kp, ki, kd}", default="zn_paper",
                     presets=GAIN_PRESETS),
        LawParameter("actuator", "servo_actuator", doc="the servo valve (models.actuator)", default={}),
        LawParameter("derivative_filter", "number", "s", "τ_d of the derivative filter",
                     default=DEFAULT_DERIVATIVE_FILTER, gt=0, time_constant=True),
        LawParameter("tracking_time", "number", "s", "T_t of the back-calculation anti-windup",
                     default=DEFAULT_TRACKING_TIME, gt=0),
    ),
    build=build,
    linear=False,
    integral_modes=lambda system: integral_mode_count(system),
    describing_function_twin=lambda system, vector, amplitude: describing_function_twin(system, vector, amplitude),
    valve_stroke_limit=lambda system, vector: valve_stroke_limit(system, vector),
    smooth_twin=lambda system: smooth_twin(system),
    # Bounds as the first optimize_pid's: kp, kd unit-free, ki in 1/s (the paper's gains are inside).
    tunable=(Tunable("kp_{gear}", "", 0.0, 100.0), Tunable("ki_{gear}", "1/s", 0.0, 1000.0),
             Tunable("kd_{gear}", "s", 0.0, 10.0)),
    summary=summary,
    servo_gain_sweep=ServoGainSweep(system=lambda coupling, d: pid_system(coupling, d["valve_lag_s"] > 0),
                                    scaled=_scaled, servo_gain=_servo_gain),
)
