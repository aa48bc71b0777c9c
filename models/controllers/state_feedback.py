"""Constant-gain full-state feedback F = −K x on the plant state, and its closed loop as one
symbolic `System` per coupling with every number — plant parameters and the 36 entries of K — a
symbolic parameter. Registered as the gear type `state_feedback` (`LAW`); linear. K is given, not
designed here (an LQR design belongs to the optimisation layer). No simulation, no file I/O.

    F = −K x,  x = [u, θ, φ, u1, u2, u3, u̇, θ̇, φ̇, u̇1, u̇2, u̇3]   (STATE_NAMES)

K is 3 × 12: row i the force on gear i (nose, left, right; N, + extends the strut), column j in N
per unit of state j (N/m, N/rad, N·s/m, N·s/rad). The force is ideal: no lag, no limit. x is the
model's state, deviations from static equilibrium on level ground at elevation 0: on a runway that
does not start at 0 the displacement columns of K see the start's offset as an error (F = −K x₀ ≠ 0
at t = 0); a K on rates only (the `skyhook` preset) does not.
"""
from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from ..parameters import AircraftParameters, plausible_range
from ..plant import (COORDINATE_NAMES, COUPLINGS, N_STATES, PLANT_OUTPUT_NAMES, PLANT_PARAMETER_NAMES, numeric_matrices,
                     plant_function, plant_output_function)
from ..simulation import System
from .sampled import GAIN_SHAPE, SampledStateFeedback, forced_plant_system
from .law import GEARS, ClosedLoop, LawParameter, LawSpec, Tunable, gathered, make_system, named_entries, register_system
from .skyhook import design_damping

STATE_NAMES = COORDINATE_NAMES + tuple(f"{c}_rate" for c in COORDINATE_NAMES)
STATE_FEEDBACK_PARAMETER_NAMES = tuple(f"K_{g}_{s}" for g in GEARS for s in STATE_NAMES)  # row by row
STATE_FEEDBACK_SYSTEM_PARAMETER_NAMES = PLANT_PARAMETER_NAMES + STATE_FEEDBACK_PARAMETER_NAMES
"""The parameter vector of every `state_feedback_system`, entry by entry (its System's parameter_names)."""


@lru_cache(maxsize=None)
def state_feedback_system(coupling: str = "consistent") -> System:
    """The closed loop. States: the plant's (12). Inputs w: runway elevation (3, m). Parameters:
    the plant's (PLANT_PARAMETER_NAMES) then K row by row (STATE_FEEDBACK_PARAMETER_NAMES). Outputs: the
    plant's (force_* is F = −K x)."""
    if coupling not in COUPLINGS:
        raise ValueError(f"coupling must be one of {COUPLINGS}, got {coupling!r}")
    plant, plant_out = plant_function(coupling), plant_output_function(coupling)
    x = ca.SX.sym("x", N_STATES)
    w, w_rate = ca.SX.sym("w", 3), ca.SX.sym("w_rate", 3)
    p = ca.SX.sym("p", len(STATE_FEEDBACK_SYSTEM_PARAMETER_NAMES))
    v = named_entries(p, STATE_FEEDBACK_SYSTEM_PARAMETER_NAMES)
    p_plant = gathered(v, PLANT_PARAMETER_NAMES)
    gain = ca.vertcat(*(gathered(v, [f"K_{g}_{s}" for s in STATE_NAMES]).T for g in GEARS))  # K (3 × 12), row i gear i
    force = -gain @ x
    name = f"state_feedback_{coupling}"
    ode = ca.Function(f"{name}_ode", [x, w, w_rate, p], [plant(x, w, w_rate, force, p_plant)])
    outputs = ca.Function(f"{name}_outputs", [x, w, w_rate, p], [ca.densify(plant_out(x, w, w_rate, force, p_plant))])
    return register_system("state_feedback", make_system(
        name, ode, outputs, N_STATES, 3, STATE_FEEDBACK_SYSTEM_PARAMETER_NAMES,
        ("ug_nose", "ug_left", "ug_right"), PLANT_OUTPUT_NAMES))


def state_feedback_parameter_vector(aircraft: AircraftParameters, gain) -> np.ndarray:
    """Numbers for `state_feedback_system`'s parameter vector: the plant's, then K (3 × 12) row by row."""
    gain = np.asarray(gain, dtype=float)
    if gain.shape != GAIN_SHAPE:
        raise ValueError(f"K must be {GAIN_SHAPE[0]} × {GAIN_SHAPE[1]}, got shape {gain.shape}")
    return np.concatenate([aircraft.vector(), gain.ravel()])


def skyhook_gain(aircraft: AircraftParameters, c_sky=None) -> np.ndarray:
    """The ideal sky-hook (models.controllers.skyhook, no lag, no limit) as a state-feedback gain:
    K = [0 | 0 | diag(c_sky) T | 0] (N·s/m on the body rates through the attachments). c_sky per
    gear (N·s/m); default the sky-hook's design damping (skyhook.design_damping)."""
    c_sky = design_damping(aircraft) if c_sky is None else np.broadcast_to(np.asarray(c_sky, dtype=float), (3,))
    gain = np.zeros(GAIN_SHAPE)
    gain[:, 6:9] = np.diag(c_sky) @ numeric_matrices(aircraft)["T"]
    return gain


def zero_gain(aircraft: AircraftParameters) -> np.ndarray:
    """K = 0: the passive gear written as state feedback (a check)."""
    return np.zeros(GAIN_SHAPE)


GAIN_PRESETS = {
    "zero": zero_gain,
    "skyhook": skyhook_gain,
}
"""Named K, each a function of the AircraftParameters: `zero` (the passive gear, a check) and
`skyhook` (the sky-hook law at its design damping, written as state feedback)."""


def build(aircraft: AircraftParameters, options: dict) -> ClosedLoop:
    """The closed loop of the options: K (3 × 12, N per state unit, or a GAIN_PRESETS name), coupling."""
    preset = options["K"] if isinstance(options["K"], str) else None
    gain = GAIN_PRESETS[preset](aircraft) if preset else np.asarray(options["K"], dtype=float)
    coupling = options.get("coupling", "consistent")
    description = {"type": "state_feedback", "K": gain.tolist(), "state_names": list(STATE_NAMES),
                   "coupling": coupling, "linear": True}
    if preset:
        description["K_preset"] = preset
    interval = options.get("control_interval")
    if interval is not None:  # sampled: F = −K x(t_k) held over each interval (zero-order hold)
        description["control_interval"] = float(interval)
        return ClosedLoop(forced_plant_system(coupling), aircraft.vector(), description, linear=True,
                          sampled=SampledStateFeedback(gain, float(interval)))
    return ClosedLoop(state_feedback_system(coupling), state_feedback_parameter_vector(aircraft, gain), description,
                      linear=True)


def summary(d: dict) -> dict:
    gain = np.asarray(d["K"], dtype=float)
    return {"K": (f"preset `{d['K_preset']}`, " if d.get("K_preset") else "")
            + f"{np.count_nonzero(gain)} nonzero of {gain.size}, largest entry {np.max(np.abs(gain)):.3g}",
            "coupling": d["coupling"],
            **({"control": f"sampled every {1e3 * d['control_interval']:g} ms"} if d.get("control_interval") else {})}


LAW = LawSpec(
    name="state_feedback",
    doc="constant-gain full-state feedback F = -K x on the plant state",
    parameters=(
        # le: |K| entries within the plausible stiffness range (N/m on a displacement, the largest of the
        # ranges of aircraft.overrides): a larger gain is no gear (1e300 overflows the loop's matrices)
        LawParameter("K", "matrix", "N per state unit", "3 × 12 gain, rows nose, left, right; columns STATE_NAMES",
                     shape=GAIN_SHAPE, presets=GAIN_PRESETS, le=plausible_range("stiffness")[1]),
        LawParameter("coupling", "choice", doc="B_a of docs/model.md §2", default="consistent", options=COUPLINGS),
        LawParameter("control_interval", "number", "s", "sample-and-hold interval of the law (a whole number of "
                     "output steps); none: continuous", default=None, gt=0),
    ),
    build=build,
    linear=True,
    summary=summary,
    # every gain entry; the bounds are wide: a study gives its own (optimize.bounds)
    tunable=tuple(Tunable(f"K_{{gear}}_{s}", "N per state unit", -1e8, 1e8) for s in STATE_NAMES),
)
