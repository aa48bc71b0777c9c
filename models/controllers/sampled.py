"""Sampled control laws (issue 9, item 3): a law that runs at a control interval Δt_c instead of
inside the ODE. The simulator (models.sampled_simulation.simulate_sampled) holds the law's output
constant over each interval [t_k, t_k + Δt_c) and calls the law between intervals with the
measured state x(t_k), the time t_k and the runway preview the law is allowed to know. The MPC of a
later issue is such a law: one controller for the three gears, seeing the whole aircraft.

What a sampled law is (`SampledLaw`, a protocol):

    control_dt   Δt_c (s), a positive multiple of the output step (checked by the simulator)
    n_outputs    how many values it outputs: the last n_outputs exogenous inputs of the System it
                 drives (3 forces, N, nose/left/right, for `forced_plant_system`)
    preview      what it may know of the runway: one of PREVIEWS (see RunwayPreview)
    __call__(t, x, preview) -> array (n_outputs,)    the output held over [t, t + Δt_c)
    start(t0, x0, parameters)                        optional: called once before the first call
                                                     (a law with memory, e.g. an MPC's warm start,
                                                     resets here; `parameters` is the System's
                                                     parameter vector)

The two laws here are memoryless: `ConstantForce` (a check: it equals the continuous simulation
with that force as an input) and `SampledStateFeedback`, F_k = −K x(t_k) held (the zero-order-hold
twin of models.controllers.state_feedback, same K, same sign: + extends the strut).

`forced_plant_system`: the plant with the actuator force as three more exogenous inputs, the System
a force-output law drives. A force held constant is represented exactly by the simulator's
per-interval input cubics (c0 = F, c1 = c2 = c3 = 0).

Not a registered gear type: nothing here is in models.controllers.LAWS (the app layer decides how
a study selects a sampled law). The law must not integrate, write files or keep references to the
simulator's arrays; it gets copies. No simulation, no file I/O.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Callable, Protocol, runtime_checkable

import casadi as ca
import numpy as np

from ..parameters import SYMBOL_NAMES
from ..plant import COUPLINGS, N_STATES, PLANT_OUTPUT_NAMES, plant_function, plant_output_function
from ..simulation import System
from .law import GEARS, make_system

GAIN_SHAPE = (3, N_STATES)  # K of a state-feedback law: a force per gear from the 12 plant states

PREVIEWS = ("none", "wheelbase", "full")
"""What a sampled law may know of the runway ahead (RunwayPreview)."""
RUNWAY_INPUT_NAMES = tuple(f"ug_{g}" for g in GEARS)
FORCE_INPUT_NAMES = tuple(f"force_{g}" for g in GEARS)
"""The held inputs of `forced_plant_system`: the actuator force per gear (N), named as every law's
`force_*` output column (PLANT_OUTPUT_NAMES), which the forced plant outputs unchanged."""


@runtime_checkable
class SampledLaw(Protocol):
    """A law called once per control interval (see the module docstring)."""

    control_dt: float
    n_outputs: int
    preview: str

    def __call__(self, t: float, x: np.ndarray, preview: "RunwayPreview") -> np.ndarray:
        ...


@dataclass(frozen=True)
class RunwayPreview:
    """What a sampled law called at time `t` may know of the exogenous inputs (the runway under
    nose, left, right, then any further inputs of the System). `measured`: their values at t.
    `preview(times)` gives them at times ≥ t (shape (len(times), n)), by `kind`:

    - `none`: every input held at its measured value;
    - `wheelbase`: the nose held; each main at time τ gets what the nose rolled over at
      τ − main_delay while that is in the past and not before the record (0 ≤ τ − d ≤ t), the nose's
      value at t beyond (the last point of the track the nose has seen), its own measured value
      before the record started (τ − d < 0: nothing seen); further inputs held. Exact on a one-track
      runway (`delayed` mapping, full-width bumps), a guess on any other;
    - `full`: the true inputs, held at their value at `end` (the record's end) beyond it.

    Times before t raise ValueError: the preview is of the future (a law that wants its past keeps
    it itself)."""

    kind: str
    t: float
    measured: np.ndarray
    signal: Callable = field(repr=False, default=None)
    main_delay: float | None = None
    end: float = np.inf

    def __call__(self, times) -> np.ndarray:
        times = np.atleast_1d(np.asarray(times, dtype=float))
        if times.size and np.min(times) < self.t - 1e-12:
            raise ValueError(f"the runway preview at t = {self.t:.6g} s covers t ≥ {self.t:.6g} s only, "
                             f"asked for {np.min(times):.6g} s")
        held = np.tile(self.measured, (times.size, 1))
        if self.kind == "none" or times.size == 0:
            return held
        if self.kind == "full":
            return np.asarray(self.signal(np.minimum(times, self.end)), dtype=float).reshape(times.size, -1)
        # wheelbase: the mains follow the nose's track main_delay later
        lagged = times - self.main_delay
        seen = lagged >= 0.0
        nose = np.full(times.size, self.measured[0])
        if seen.any():
            nose[seen] = np.asarray(self.signal(np.minimum(lagged[seen], self.t)), dtype=float).reshape(seen.sum(), -1)[:, 0]
        held[seen, 1] = nose[seen]
        held[seen, 2] = nose[seen]
        return held


@dataclass(frozen=True)
class ConstantForce:
    """The same force (N, per gear nose/left/right, + extends the strut) at every call: the
    sampled loop is then the continuous simulation with that constant force input (a check)."""

    force: tuple
    control_dt: float
    preview: str = "none"
    n_outputs: int = 3

    def __post_init__(self):
        force = np.broadcast_to(np.asarray(self.force, dtype=float), (self.n_outputs,))
        object.__setattr__(self, "force", tuple(float(f) for f in force))

    def __call__(self, t, x, preview) -> np.ndarray:
        return np.array(self.force)

    def describe(self) -> dict:
        return {"type": "constant_force", "force": dict(zip(GEARS, self.force)), "control_dt_s": self.control_dt}


@dataclass(frozen=True, eq=False)
class SampledStateFeedback:
    """F_k = −K x(t_k), held over [t_k, t_k + Δt_c): the zero-order hold of
    models.controllers.state_feedback (K 3 × 12, rows nose, left, right; columns its STATE_NAMES;
    N per state unit). Reads the plant part x[:12] of the measured state; no preview."""

    gain: np.ndarray
    control_dt: float
    preview: str = "none"
    n_outputs: int = 3

    def __post_init__(self):
        gain = np.array(self.gain, dtype=float)
        if gain.shape != GAIN_SHAPE:
            raise ValueError(f"K must be {GAIN_SHAPE[0]} × {GAIN_SHAPE[1]}, got shape {gain.shape}")
        gain.setflags(write=False)
        object.__setattr__(self, "gain", gain)

    def __call__(self, t, x, preview) -> np.ndarray:
        return -self.gain @ np.asarray(x, dtype=float)[:N_STATES]

    def describe(self) -> dict:
        return {"type": "sampled_state_feedback", "K": self.gain.tolist(), "control_dt_s": self.control_dt}

    def linear_gain(self) -> np.ndarray:
        """K of F = −K x: the law is linear, so its loop has an exact discrete map (models.stability)."""
        return self.gain


def forced_plant_system(coupling: str = "consistent") -> System:
    """The plant with the actuator force as exogenous inputs. States: the plant's (12). Inputs w:
    runway elevation (3, m, `ug_*`), then the force F_a per gear (3, N, `force_*`). Parameters: the
    plant's (SYMBOL_NAMES; the vector is AircraftParameters.vector()). Outputs: the plant's
    (PLANT_OUTPUT_NAMES; `force_*` is the force input)."""
    if coupling not in COUPLINGS:
        raise ValueError(f"coupling must be one of {COUPLINGS}, got {coupling!r}")
    return _forced_plant_system(coupling)


@lru_cache(maxsize=None)
def _forced_plant_system(coupling: str) -> System:
    plant, plant_out = plant_function(coupling), plant_output_function(coupling)
    x = ca.SX.sym("x", N_STATES)
    w, w_rate = ca.SX.sym("w", 6), ca.SX.sym("w_rate", 6)
    p = ca.SX.sym("p", len(SYMBOL_NAMES))
    ground, ground_rate, force = w[:3], w_rate[:3], w[3:]
    name = f"forced_plant_{coupling}"
    ode = ca.Function(f"{name}_ode", [x, w, w_rate, p], [plant(x, ground, ground_rate, force, p)])
    outputs = ca.Function(f"{name}_outputs", [x, w, w_rate, p], [ca.densify(plant_out(x, ground, ground_rate, force, p))])
    return make_system(name, ode, outputs, N_STATES, 6, SYMBOL_NAMES, RUNWAY_INPUT_NAMES + FORCE_INPUT_NAMES,
                       PLANT_OUTPUT_NAMES)


__all__ = ["PREVIEWS", "FORCE_INPUT_NAMES", "RUNWAY_INPUT_NAMES", "SampledLaw", "RunwayPreview", "ConstantForce",
           "SampledStateFeedback", "forced_plant_system"]
