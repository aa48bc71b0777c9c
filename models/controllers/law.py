"""What a control law is to the rest of the tool: a `LawSpec` (its name, its options with units,
defaults and ranges, a builder of the closed-loop `System`, whether it is linear, and the hooks the
stability verdict and the servo-gain sweep need), the `ClosedLoop` a builder returns, and the
record of which law built which System. Declarations only: no law, no simulation, no YAML, no
file I/O (the app layer turns `LawParameter`s into study keys).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import casadi as ca
import numpy as np

from ..parameters import GEARS
from ..simulation import System


class _Required:
    def __repr__(self):
        return "REQUIRED"


REQUIRED = _Required()
"""The default of a LawParameter that has none: the study must give it."""

PARAMETER_FORMS = ("number", "per_gear", "choice", "matrix", "pid_gains", "servo_actuator", "terms", "bounds")
"""How a LawParameter's value is given (the app layer has one study-key spec per form):
`number` a scalar; `per_gear` a number for every gear (one, or {nose, main}, or {nose, left,
right}), passed to the builder as an array (3,) in gear order; `choice` one of `options`;
`matrix` a list of rows of `shape` (passed as an ndarray), or the name of one of `presets` (each a
function of the AircraftParameters giving the matrix; passed as the name, the builder resolves
it); `pid_gains` a preset name of models.controllers.pid or a per-gear {kp, ki, kd} table, passed
as a PidGains; `servo_actuator` the servo-valve actuator of
models.actuator, passed as an ActuatorSettings (its valve lag is a time constant of the law);
`terms` a list of {output, weight}, `output` one of `options`, `weight` a number within ge/gt/le
(an objective's weighted output terms), passed as that list of mappings; `bounds` a list of
{output, min, max}, `output` one of `options`, min and max numbers (either may be left out, not
both; min < max), passed as that list of mappings.
The builder gets every option with its default filled in; a `per_gear` option whose default is
None is passed as None when not given."""


@dataclass(frozen=True)
class LawParameter:
    """One option of a law, as its builder takes it (and as the study's gear section names it)."""

    name: str
    form: str
    unit: str = ""
    doc: str = ""
    default: Any = REQUIRED
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    options: tuple = ()
    shape: tuple = ()
    presets: dict = field(default_factory=dict)
    time_constant: bool = False  # a time constant (s) of the law's own dynamics: the fixed path must resolve 1/τ

    def __post_init__(self):
        if self.form not in PARAMETER_FORMS:
            raise ValueError(f"LawParameter {self.name!r}: form must be one of {PARAMETER_FORMS}, got {self.form!r}")


@dataclass(frozen=True)
class ClosedLoop:
    """A built law: the System, the numbers of its parameter vector, a JSON-able description of
    the settings (its `type` is the law's name) and whether this loop is linear in its state and
    inputs (a law that is linear becomes nonlinear with a saturation). `sampled`: for a law that
    acts at a control interval, the law object the sampled simulator calls
    (models.controllers.sampled.SampledLaw) — `system` is then the plant with the law's held
    outputs as its last inputs; None for a continuous law."""

    system: System
    parameters: np.ndarray
    description: dict
    linear: bool
    sampled: Any = None


@dataclass(frozen=True)
class ServoGainSweep:
    """What the servo-gain sweep needs of a law that offers it: the System of another coupling
    (same structure otherwise) and a parameter vector with the servo gains scaled and the valve
    sign set, and the servo gains (N per valve unit², per gear) of a vector."""

    system: Callable[[str, dict], System]  # (coupling, description) -> System
    scaled: Callable[[np.ndarray, float, int], np.ndarray]  # (vector, factor, valve sign) -> vector
    servo_gain: Callable[[np.ndarray], np.ndarray]


class LawOptionError(ValueError):
    """A law's builder refusing a combination of its options that no single option's range can
    say (a horizon that is not a whole number of control intervals): `option` names the option,
    the app layer turns it into the study key's error."""

    def __init__(self, option: str, message: str):
        super().__init__(f"{option}: {message}")
        self.option, self.message = option, message


def _no_twin(system, vector, amplitude):
    return None


def _no_limit(system, vector):
    return None


def _no_integral(system) -> int:
    return 0


def _no_smooth_twin(system):
    return None


def _no_size_problems(options: dict) -> list:
    return []


def _no_summary(description: dict) -> dict:
    return {}


@dataclass(frozen=True)
class Tunable:
    """A law parameter an optimiser may tune, one per gear: `pattern` names the System parameter of
    each gear ("kp_{gear}"), with its unit and default bounds (a study may narrow them)."""

    pattern: str
    unit: str
    lower: float
    upper: float


@dataclass(frozen=True)
class LawSpec:
    """A registered gear type.

    name: the `gear.type` that selects it; doc: one line; parameters: its options (LawParameter);
    build(aircraft, options) -> ClosedLoop, options keyed by parameter name with every default
    filled in; linear: the law is linear in the state (a saturation added by an option makes the
    built loop nonlinear: see ClosedLoop.linear); active: it puts a force on the struts (False only
    for the passive gear, the base every active case is compared with).
    Hooks (defaults: none of it): integral_modes(system), the exact zero eigenvalues of its
    linearisation that are free constants, not modes; describing_function_twin(system, vector,
    amplitude) -> (System, vector) | None, the loop with a nonlinear servo replaced by its
    describing function; valve_stroke_limit(system, vector) -> array | None;
    summary(description) -> {column label: text}, a few words per setting for report tables;
    servo_gain_sweep: a ServoGainSweep if the compare kind may sweep its servo gain;
    tunable: its Tunable parameters (optimize_gains; none: nothing to tune);
    size_problems(options) -> [(option, message)]: what is too large to build, by arithmetic on the
    options alone (a horizon of 1e3 control intervals, a sample step of 1e-9 s), checked before
    build is called, so that validation never builds what it must refuse."""

    name: str
    doc: str
    parameters: tuple
    build: Callable[[Any, dict], ClosedLoop]
    linear: bool
    active: bool = True
    integral_modes: Callable[[System], int] = _no_integral
    describing_function_twin: Callable = _no_twin
    valve_stroke_limit: Callable = _no_limit
    smooth_twin: Callable = _no_smooth_twin
    summary: Callable[[dict], dict] = _no_summary
    servo_gain_sweep: ServoGainSweep | None = None
    tunable: tuple = ()
    size_problems: Callable[[dict], list] = _no_size_problems

    def parameter(self, name: str) -> LawParameter:
        return next(p for p in self.parameters if p.name == name)

    def defaults(self) -> dict:
        """The options that have a default, by name."""
        return {p.name: p.default for p in self.parameters if p.default is not REQUIRED}


# System (keyed by its structure_key: its graph, not its name) -> law name, filled by the laws'
# System builders.
_SYSTEM_LAW: dict[System, str] = {}


def register_system(law: str, system: System) -> System:
    """Record that `law` built `system` (so hooks can be found from a System); returns it."""
    _SYSTEM_LAW[system] = law
    return system


def law_name_of(system: System) -> str | None:
    """The name of the law that built `system`, or None (a System built outside any law)."""
    return _SYSTEM_LAW.get(system) if isinstance(system, System) else None


def make_system(name: str, ode, outputs, n_states: int, n_inputs: int, parameter_names: tuple,
                input_names: tuple, output_names: tuple) -> System:
    """A System whose parameter vector is `parameter_names`, entry by entry (its length is
    n_parameters): the names every caller sets and reads the vector by."""
    return System(name=name, ode=ode, outputs=outputs, n_states=n_states, n_inputs=n_inputs,
                  n_parameters=len(parameter_names), input_names=tuple(input_names),
                  output_names=tuple(output_names), parameter_names=tuple(parameter_names))


def named_entries(p, names: tuple) -> dict:
    """{name: p[i]} of a symbolic parameter vector p whose entries are `names`, in order: a System's
    builder reads its own parameters by the names it gives the System, so the names are the entries
    the expressions use."""
    if p.numel() != len(names):
        raise ValueError(f"{len(names)} parameter names for a parameter vector of {p.numel()}")
    return {name: p[i] for i, name in enumerate(names)}


def gathered(entries: dict, names) -> Any:
    """The entries `names` of `named_entries`, stacked as a column (e.g. one per gear, GEARS order)."""
    return ca.vertcat(*(entries[n] for n in names))


def per_gear_text(values: dict, fmt: str = "{:.3g}") -> str:
    """'nose / main' values, or 'nose / left / right' when the mains differ (report tables)."""
    if values["left"] == values["right"]:
        return " / ".join(fmt.format(values[g]) for g in ("nose", "left"))
    return " / ".join(fmt.format(values[g]) for g in GEARS)
