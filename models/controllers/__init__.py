"""Control laws as plug-ins: one module per law, each with its `LAW` (a models.controllers.law
LawSpec that builds the closed-loop System), and the registry `LAWS` of this package's laws, which
the app's registry of gear types (activegear.gear.GEAR_LAWS) includes. Adding a law is its module
and its name in LAW_MODULES below: nothing else in the tool names a law. The generic hooks (integral_mode_count, describing_function_twin,
valve_stroke_limit) find the law that built a System. Re-exports what code imported from the
former single module `models.controllers` (the PID law's names); every other law's names are
imported from its own module. No simulation, no file I/O.
"""
from __future__ import annotations

from importlib import import_module

import numpy as np

from ..simulation import System
from .law import REQUIRED, ClosedLoop, LawOptionError, LawParameter, LawSpec, ServoGainSweep, law_name_of
from .pid import (CLOSED_LOOP_OUTPUT_NAMES, CONTROLLER_PARAMETER_NAMES, DEFAULT_DERIVATIVE_FILTER,
                  DEFAULT_TRACKING_TIME, GAIN_PRESETS, GEARS, SERVO_FORMS, PidGains, pid_parameter_vector,
                  pid_system, system_for)

LAW_MODULES = ("passive", "pid", "skyhook", "state_feedback")
"""The registered laws' modules, in the order the gear types are listed to the user."""
REGISTERED = tuple(import_module(f"{__name__}.{module}").LAW for module in LAW_MODULES)
LAWS: dict[str, LawSpec] = {law.name: law for law in REGISTERED}
"""gear type name -> LawSpec, the laws of models.controllers only; nothing outside adds to it (the
app layer composes its own registry with the optimisation layer's laws: activegear.gear.GEAR_LAWS)."""
LAW_NAMES = tuple(LAWS)
"""The names of the laws of models.controllers."""


def law_of(system: System) -> LawSpec | None:
    """The registered law that built `system` (None for a System built outside any law)."""
    name = law_name_of(system)
    return LAWS.get(name) if name else None


def integral_mode_count(system: System) -> int:
    """Exact zero eigenvalues of the loop's linearisation that are the free constants of integral
    terms, not modes (the PID: one per gear; every other law: none). See pid.integral_mode_count."""
    law = law_of(system)
    return law.integral_modes(system) if law else 0


def describing_function_twin(system: System, vector: np.ndarray, amplitude) -> tuple[System, np.ndarray] | None:
    """The loop with its nonlinear servo replaced by the describing function at valve amplitude
    `amplitude` (pid.describing_function_twin); None for a law without one (every linear law)."""
    law = law_of(system)
    return law.describing_function_twin(system, vector, amplitude) if law else None


def valve_stroke_limit(system: System, vector: np.ndarray) -> np.ndarray | None:
    """The effective valve stroke limit per gear of a loop with a servo valve (None otherwise)."""
    law = law_of(system)
    return law.valve_stroke_limit(system, vector) if law else None


def smooth_twin(system: System) -> System | None:
    """The loop with its kinked limits smoothed (LawSpec.smooth_twin); None when it has none (a law
    without hard limits is already smooth)."""
    law = law_of(system)
    return law.smooth_twin(system) if law else None


__all__ = ["smooth_twin", 
    "LAWS", "LAW_MODULES", "LAW_NAMES", "REGISTERED", "REQUIRED", "ClosedLoop", "LawOptionError", "LawParameter", "LawSpec",
    "ServoGainSweep", "law_of", "integral_mode_count", "describing_function_twin", "valve_stroke_limit",
    "CLOSED_LOOP_OUTPUT_NAMES", "CONTROLLER_PARAMETER_NAMES", "DEFAULT_DERIVATIVE_FILTER", "DEFAULT_TRACKING_TIME",
    "GAIN_PRESETS", "GEARS", "SERVO_FORMS", "PidGains", "pid_parameter_vector", "pid_system", "system_for",
]
