"""Linearisation of a built closed-loop `System` (models.simulation) at its operating point: the
passive plant with the per-gear active forces as inputs, the closed loop of a law, or the loop
broken at one gear's actuator force — as named state-space matrices with units (docs/state_space.md).

What it is for: control design and analysis of the model as it is simulated (the Jacobians are
CasADi's automatic derivatives of the very Functions the integrators run, built once per System and
cached), for python-control or any other linear tool. What it must not do: no file I/O, no study or
YAML logic, no import of the app layer (activegear.*), no import of python-control (the app layer
turns a `LinearModel` into a control.StateSpace).

Operating point. The static equilibrium on the profile under the wheels at t = 0 (the state every
run starts from: models.plant.ground_equilibrium_state, law states at rest), the runway held at its
elevation there, every other input (a PID's strut reference) and every input rate zero. Every signal
of the model is a deviation from that point (`operating_point` holds x0, w0 and y0: a tyre force's
y0 is its static load). Limits. A law's saturations (a valve stroke or force limit) are linearised
in their linear region, inside the limit, which is where the equilibrium lies: the state space is
the loop for disturbances small enough never to reach a limit. A quadratic servo F = G·l|l| has zero
slope at l = 0: linearised at equilibrium it passes no force, so the small-signal loop is open
(the servo's loop gain is zero). `valve_amplitude` replaces it by its describing function
N(A) = 8·G·A/(3π) at valve amplitude A (the stability verdict's own twin, models.controllers), the
loop seen by a disturbance that drives the valve to ±A.

Inputs. The runway enters the plant as Kt·u_g + Ct·u̇_g, so a runway input u_g (m) comes with its
rate u̇_g (m/s) as an input of its own (`ug_rate_<gear>`); a law's further inputs likewise (a PID's
strut reference r and ṙ: its law acts on ṙ). Loops (LOOPS):
- `plant`: the passive aircraft, inputs the active force per gear `force_<gear>` (N, + extends the
  strut) then the runway inputs and their rates; outputs the plant's (models.plant).
- `closed`: the study's law closed, inputs its System's (runway, reference) and their rates, outputs
  the System's.
- `open` at gear g: the loop broken at gear g's actuator force, the other gears closed. Input
  `force_in_<g>` (N): the force that enters the plant at gear g (in place of the law's); output
  `loop_return_<g>` (N): minus the force gear g's law returns, so that L(s) = loop_return/force_in is
  the loop transfer function in the negative-feedback convention (closing force_in = −loop_return
  restores the loop; its gain and phase margins are the loop's at that gear's actuator). The other
  inputs and outputs are the closed loop's with gear g's force replaced by force_in.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from .controllers import describing_function_twin, law_of
from .parameters import GEARS
from .plant import (COUPLINGS, N_STATES, PLANT_OUTPUT_NAMES, PLANT_PARAMETER_NAMES, ground_equilibrium_state,
                    plant_function, plant_output_function)

LOOPS = ("plant", "closed", "open")

PLANT_STATE_NAMES = ("bounce", "pitch", "roll", "wheel_nose", "wheel_left", "wheel_right",
                     "bounce_rate", "pitch_rate", "roll_rate", "wheel_rate_nose", "wheel_rate_left", "wheel_rate_right")
PLANT_STATE_UNITS = ("m", "rad", "rad", "m", "m", "m", "m/s", "rad/s", "rad/s", "m/s", "m/s", "m/s")

# Units of signals by name (the plant's outputs and the laws' further outputs), longest prefix first;
# a name not listed has unit "" (said so in its record).
_UNIT_PREFIXES = (
    ("tyre_compression_", "m"), ("tyre_force_", "N"), ("strut_rate_", "m/s"), ("strut_", "m"),
    ("wheel_rate_", "m/s"), ("wheel_", "m"), ("force_in_", "N"), ("force_cmd_", "N"), ("force_", "N"),
    ("loop_return_", "N"), ("ug_rate_", "m/s"), ("ug_", "m"), ("ref_rate_", "m/s"), ("ref_", "m"),
    ("attachment_velocity_", "m/s"), ("valve_cmd_", "valve units"), ("valve_", "valve units"),
    ("pid_integral_", "valve units"),
    ("bounce_acc", "m/s²"), ("pitch_acc", "rad/s²"), ("roll_acc", "rad/s²"),
    ("bounce_rate", "m/s"), ("pitch_rate", "rad/s"), ("roll_rate", "rad/s"),
    ("bounce", "m"), ("pitch", "rad"), ("roll", "rad"),
)
# Round-off bound of the check that a law's `force_<gear>` output is the force its plant sees
# (`_check_force_outputs`): both sides are the same few products and sums of the plant's entries
# (≲ 10 flops a term), so they agree to ≲ 100 ε of the largest entry of the block; 1e-12 relative
# leaves a margin of ≈ 50.
FORCE_CHECK_RTOL = 1e-12


class LinearisationError(ValueError):
    """A loop or gear that cannot be linearised as asked (one line: what, and what is allowed)."""


def unit_of(name: str) -> str:
    """The unit of a signal by its name (the plant's and the laws' naming), "" when not known."""
    for prefix, unit in _UNIT_PREFIXES:
        if name.startswith(prefix):
            return unit
    return ""


@dataclass(frozen=True)
class LinearModel:
    """ẋ = A x + B u, y = C x + D u about the operating point (deviations from it), with names and
    units of every state, input and output. `loop`: LOOPS; `gear`: the broken gear (`open`), else
    None; `operating_point`: {"x": x0, "w": w0, "y": y0, "residual": |ẋ(x0, w0)|_∞}; `notes`:
    sentences the user must know (a servo whose small-signal loop gain is zero, a describing function)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_names: tuple
    input_names: tuple
    output_names: tuple
    state_units: tuple
    input_units: tuple
    output_units: tuple
    loop: str
    gear: str | None = None
    operating_point: dict = field(default_factory=dict)
    notes: tuple = ()

    def select(self, inputs=None, outputs=None) -> "LinearModel":
        """The same model with only the inputs and outputs named (in the order given; None: all).
        Raises LinearisationError naming an unknown name and the allowed ones."""
        def pick(names, allowed, what):
            if names is None:
                return list(range(len(allowed)))
            if isinstance(names, str):
                names = [names]
            out = []
            for n in names:
                if n not in allowed:
                    raise LinearisationError(f"{what}: unknown {what[:-1]} {n!r} (allowed: {', '.join(allowed)})")
                out.append(allowed.index(n))
            return out

        i, o = pick(inputs, self.input_names, "inputs"), pick(outputs, self.output_names, "outputs")
        return LinearModel(self.A, self.B[:, i], self.C[o], self.D[np.ix_(o, i)], self.state_names,
                           tuple(self.input_names[k] for k in i), tuple(self.output_names[k] for k in o),
                           self.state_units, tuple(self.input_units[k] for k in i),
                           tuple(self.output_units[k] for k in o), self.loop, self.gear, self.operating_point,
                           self.notes)

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of A (1/s)."""
        return np.linalg.eigvals(self.A)

    def frequency_response(self, omega) -> np.ndarray:
        """C (jωI − A)⁻¹ B + D at each ω (rad/s): array (len(ω), outputs, inputs), complex."""
        omega = np.atleast_1d(np.asarray(omega, float))
        pencil = 1j * omega[:, None, None] * np.eye(self.A.shape[0]) - self.A  # one batched LU solve
        return self.C @ np.linalg.solve(pencil, np.broadcast_to(self.B, (omega.size,) + self.B.shape)) + self.D


@lru_cache(maxsize=None)
def jacobian_function(system) -> ca.Function:
    """(x, w, ẇ, p) -> (∂ẋ/∂x, ∂ẋ/∂w, ∂ẋ/∂ẇ, ∂y/∂x, ∂y/∂w, ∂y/∂ẇ, ẋ, y) of `system`: built once per
    System (cached by its structure), never per case."""
    x = ca.SX.sym("x", system.n_states)
    w, w_rate = ca.SX.sym("w", system.n_inputs), ca.SX.sym("w_rate", system.n_inputs)
    p = ca.SX.sym("p", system.n_parameters)
    xdot, y = system.ode(x, w, w_rate, p), system.outputs(x, w, w_rate, p)
    parts = [ca.jacobian(f, v) for f in (xdot, y) for v in (x, w, w_rate)]
    return ca.Function(f"{system.name}_state_space", [x, w, w_rate, p], [ca.densify(e) for e in parts] + [xdot, y])


@lru_cache(maxsize=None)
def force_jacobian_function(coupling: str) -> ca.Function:
    """(x, u_g, u̇_g, F, p_plant) -> (∂ẋ/∂x, ∂ẋ/∂u_g, ∂ẋ/∂u̇_g, ∂ẋ/∂F, ∂y/∂x, ∂y/∂u_g, ∂y/∂u̇_g, ∂y/∂F) of the
    forced plant (models.plant), y its PLANT_OUTPUT_NAMES."""
    if coupling not in COUPLINGS:
        raise LinearisationError(f"coupling: unknown {coupling!r} (allowed: {', '.join(COUPLINGS)})")
    plant, out = plant_function(coupling), plant_output_function(coupling)
    x = ca.SX.sym("x", N_STATES)
    ug, ug_rate, force = ca.SX.sym("ug", 3), ca.SX.sym("ug_rate", 3), ca.SX.sym("force", 3)
    p = ca.SX.sym("p", len(PLANT_PARAMETER_NAMES))
    xdot, y = plant(x, ug, ug_rate, force, p), out(x, ug, ug_rate, force, p)
    parts = [ca.jacobian(f, v) for f in (xdot, y) for v in (x, ug, ug_rate, force)]
    return ca.Function(f"forced_plant_{coupling}_state_space", [x, ug, ug_rate, force, p],
                       [ca.densify(e) for e in parts])


def _numbers(values) -> list[np.ndarray]:
    return [np.array(v, dtype=float) for v in values]


def operating_point(system, vector, ground0) -> tuple[np.ndarray, np.ndarray]:
    """(x0, w0): the static equilibrium on ground elevations `ground0` (m, nose, left, right: the
    profile under the wheels at t = 0), the law's states at rest; w0 the ground, further inputs 0."""
    x0 = np.zeros(system.n_states)
    x0[:N_STATES] = ground_equilibrium_state(vector, ground0, system)
    w0 = np.zeros(system.n_inputs)
    w0[:3] = np.asarray(ground0, float).reshape(3)
    return x0, w0


def _rate_names(names) -> tuple:
    out = []
    for n in names:
        head, _, gear = n.rpartition("_")
        out.append(f"{head}_rate_{gear}" if gear in GEARS and head else f"{n}_rate")
    return tuple(out)


def plant_model(plant_vector, ground0=(0.0, 0.0, 0.0), coupling: str = "consistent") -> LinearModel:
    """The passive aircraft (F = 0 at equilibrium) with the active forces as inputs: inputs
    force_<gear> (N), ug_<gear> (m), ug_rate_<gear> (m/s); outputs PLANT_OUTPUT_NAMES. `plant_vector`:
    the plant's parameters (PLANT_PARAMETER_NAMES order); the plant is linear, so the matrices are the
    same on any ground (`ground0` sets only the operating point)."""
    p = np.asarray(plant_vector, float)[:len(PLANT_PARAMETER_NAMES)]
    x0 = ground_equilibrium_state(p, ground0)
    g0, zero = np.asarray(ground0, float).reshape(3), np.zeros(3)
    ax, aug, augr, af, cx, cug, cugr, cf = _numbers(force_jacobian_function(coupling)(x0, g0, zero, zero, p))
    xdot = np.array(plant_function(coupling)(x0, g0, zero, zero, p), float).ravel()
    y0 = np.array(plant_output_function(coupling)(x0, g0, zero, zero, p), float).ravel()
    inputs = tuple(f"force_{g}" for g in GEARS) + tuple(f"ug_{g}" for g in GEARS) + tuple(f"ug_rate_{g}" for g in GEARS)
    return LinearModel(ax, np.hstack([af, aug, augr]), cx, np.hstack([cf, cug, cugr]), PLANT_STATE_NAMES, inputs,
                       PLANT_OUTPUT_NAMES, PLANT_STATE_UNITS, tuple(map(unit_of, inputs)),
                       tuple(map(unit_of, PLANT_OUTPUT_NAMES)), "plant",
                       operating_point={"x": x0, "w": g0, "y": y0, "residual": float(np.max(np.abs(xdot)))})


def _state_names(system, c, d_all, output_names) -> tuple[tuple, tuple]:
    """Names and units of the System's states: the plant's, then each further state named by the
    output that is exactly it (a row of C that is a unit vector, no feed-through: a PID's valve_<gear>,
    pid_integral_<gear>; a lagged sky-hook's force_<gear>), else <law>_state_<k>."""
    law = law_of(system)
    names, units = list(PLANT_STATE_NAMES), list(PLANT_STATE_UNITS)
    for k in range(N_STATES, system.n_states):
        unit_row = np.zeros(system.n_states)
        unit_row[k] = 1.0
        match = next((n for i, n in enumerate(output_names)
                      if np.array_equal(c[i], unit_row) and not np.any(d_all[i])), None)
        names.append(match or f"{law.name if law else system.name}_state_{k}")
        units.append(unit_of(match) if match else "")
    return tuple(names), tuple(units)


def _check_force_outputs(system, coupling, a, c, force_rows, plant_a, plant_af) -> None:
    """The break at a gear's force is exact only if the System's `force_<gear>` outputs are the
    forces its plant sees: then the plant rows of A are the passive plant's plus ∂ẋ/∂F·∂F/∂x."""
    expected = plant_a + plant_af @ c[force_rows][:, :N_STATES]
    scale = max(1.0, float(np.max(np.abs(a[:N_STATES, :N_STATES]))))
    gap = float(np.max(np.abs(a[:N_STATES, :N_STATES] - expected)))
    tail = a[:N_STATES, N_STATES:] - plant_af @ c[force_rows][:, N_STATES:]
    gap = max(gap, float(np.max(np.abs(tail))) if tail.size else 0.0)
    if gap > FORCE_CHECK_RTOL * scale:
        raise LinearisationError(
            f"loop: the outputs force_<gear> of System {system.name!r} are not the forces its plant sees "
            f"(coupling {coupling!r}: plant rows differ by {gap:.3g}): the loop cannot be broken at the actuator")


def loop_model(system, vector, ground0=(0.0, 0.0, 0.0), coupling: str = "consistent", loop: str = "closed",
               gear: str | None = None, valve_amplitude=None) -> LinearModel:
    """The closed loop of `system` (a continuous law's System, its parameter vector `vector`), or with
    `loop="open"` the loop broken at gear `gear`'s actuator force (module docstring). `coupling`: the
    law's B_a (its description's `coupling`). `valve_amplitude` (valve units, one or per gear): a
    quadratic servo replaced by its describing function at that amplitude; None: the small-signal loop
    at equilibrium (the servo passes no force there: said in `notes`)."""
    if loop not in ("closed", "open"):
        raise LinearisationError(f"loop: unknown {loop!r} for a law's loop (allowed: closed, open)")
    if loop == "open" and gear not in GEARS:
        raise LinearisationError(f"gear: unknown {gear!r} (allowed: {', '.join(GEARS)})")
    notes = []
    vector = np.asarray(vector, float)
    twin = describing_function_twin(system, vector, 1.0)
    if twin is not None:  # a quadratic servo
        if valve_amplitude is None:
            notes.append("the servo F = G·l|l| has zero slope at l = 0: linearised at equilibrium it passes no "
                         "force (the small-signal loop gain is zero); give valve_amplitude for its describing function")
        else:
            amplitude = np.broadcast_to(np.asarray(valve_amplitude, float), (3,))
            if not np.all(np.isfinite(amplitude)) or np.any(amplitude <= 0):
                raise LinearisationError(f"valve_amplitude: {valve_amplitude!r} (allowed: a positive number of valve "
                                         "units, one or one per gear)")
            system, vector = describing_function_twin(system, vector, amplitude)
            notes.append("the servo F = G·l|l| replaced by its describing function N(A) = 8·G·A/(3π) at valve "
                         f"amplitude A = {', '.join(f'{a:.4g}' for a in amplitude)} (nose, left, right)")
    elif valve_amplitude is not None:
        raise LinearisationError("valve_amplitude: only for a law with a quadratic servo (F = G·l|l|); this loop "
                                 "is linear in its force already (allowed: None)")
    x0, w0 = operating_point(system, vector, ground0)
    zero = np.zeros(system.n_inputs)
    a, bw, bwr, c, dw, dwr, xdot, y0 = _numbers(jacobian_function(system)(x0, w0, zero, vector))
    xdot, y0 = xdot.ravel(), y0.ravel()
    output_names = tuple(system.output_names)
    rate_names = _rate_names(system.input_names)
    input_names = tuple(system.input_names) + rate_names
    b, d = np.hstack([bw, bwr]), np.hstack([dw, dwr])
    states, state_units = _state_names(system, c, d, output_names)
    point = {"x": x0, "w": w0, "y": y0, "residual": float(np.max(np.abs(xdot)))}
    if loop == "open":
        missing = [f"force_{g}" for g in GEARS if f"force_{g}" not in output_names]
        if missing:
            raise LinearisationError(f"loop: System {system.name!r} has no outputs {', '.join(missing)} (the forces its "
                                     "plant sees): the loop cannot be broken at the actuator (allowed: closed)")
        force_rows = [output_names.index(f"force_{g}") for g in GEARS]
        p_plant = vector[system.parameter_indices(PLANT_PARAMETER_NAMES)]
        pa, _, _, paf, _, _, _, pcf = _numbers(force_jacobian_function(coupling)(x0[:N_STATES], w0[:3], np.zeros(3),
                                                                                np.zeros(3), p_plant))
        _check_force_outputs(system, coupling, a, c, force_rows, pa, paf)
        j = GEARS.index(gear)
        row = force_rows[j]
        fx, fu = c[row].copy(), d[row].copy()  # the law's force at gear g: ∂F/∂x, ∂F/∂(w, ẇ)
        b_force = np.zeros(system.n_states)
        b_force[:N_STATES] = paf[:, j]
        y_force = np.zeros(len(output_names))  # how the plant's outputs see the force at gear g
        y_force[:len(PLANT_OUTPUT_NAMES)] = pcf[:, j]
        a = a - np.outer(b_force, fx)
        b = np.hstack([b_force[:, None], b - np.outer(b_force, fu)])
        c_open = c - np.outer(y_force, fx)
        d_open = np.hstack([y_force[:, None], d - np.outer(y_force, fu)])
        c = np.vstack([-fx[None, :], c_open])
        d = np.vstack([np.hstack([[[0.0]], -fu[None, :]]), d_open])
        input_names = (f"force_in_{gear}",) + input_names
        output_names = (f"loop_return_{gear}",) + output_names
    return LinearModel(a, b, c, d, states, input_names, output_names, state_units, tuple(map(unit_of, input_names)),
                       tuple(map(unit_of, output_names)), loop, gear if loop == "open" else None, point, tuple(notes))
