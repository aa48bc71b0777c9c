"""The `gear` section of a study: its schema (passive | pid) and the builder that turns a resolved
section into the System, parameter vector and input signal the simulator needs. Shared by every
kind that simulates a gear configuration (simulate, compare, zn_tune, …).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.actuator import (DEFAULT_FORCE_FRACTION, DEFAULT_VALVE_LAG, DEFAULT_VALVE_LIMIT, PHYSICAL_DEFAULTS,
                             SERVO_LAWS, ActuatorSettings, default_servo_gain, servo_gain)
from models.controllers import (DEFAULT_DERIVATIVE_FILTER, DEFAULT_TRACKING_TIME, GAIN_PRESETS, PidGains,
                                pid_parameter_vector, system_for)
from models.plant import COUPLINGS
from models.simulation import passive_system

from .schema import Choice, Number, Section, Spec, _describe_type

GEAR_TYPES = ("passive", "pid")
GEARS = ("nose", "left", "right")
GAIN_NAMES = ("kp", "ki", "kd")


def _per_gear_table(checker, key, value, item_check):
    """{nose, main} or {nose, left, right} -> {nose, left, right}, each checked by item_check."""
    if not isinstance(value, dict):
        return None
    keys = set(value)
    if keys not in ({"nose", "main"}, {"nose", "left", "right"}):
        checker.error(key, f"expected the keys nose and main, or nose, left and right; got {', '.join(map(str, value))}")
        return None
    checked = {name: item_check(f"{key}.{name}", entry) for name, entry in value.items()}  # each once
    return {g: checked[g if g in checked else "main"] for g in GEARS}


class GainsSpec(Spec):
    """A preset name, or per-gear {kp, ki, kd} (each ≥ 0; a missing gain is 0)."""

    @staticmethod
    def expand(value, keys=()):
        """The table a preset name stands for, so that `--set gear.gains.nose.kp=1` changes one
        gain and keeps the preset's others: {nose, main} as the preset defines it, or {nose, left,
        right} when the override names left or right. None if `value` is not a preset."""
        if not isinstance(value, str) or value not in GAIN_PRESETS:
            return None
        preset = GAIN_PRESETS[value]
        rows = {gear: dict(zip(GAIN_NAMES, map(float, preset[gear]))) for gear in ("nose", "main")}
        if {"left", "right"} & set(keys):
            rows = {"nose": rows["nose"], "left": dict(rows["main"]), "right": dict(rows["main"])}
        return rows

    def check(self, checker, key, value):
        from .schema import short_repr

        allowed = ", ".join(GAIN_PRESETS)
        if isinstance(value, str):
            if value not in GAIN_PRESETS:
                checker.error(key, f"unknown value {short_repr(value)} (allowed: {allowed}, or a mapping "
                                   "{nose: {kp, ki, kd}, main: {kp, ki, kd}})")
                return None
            return value
        if not isinstance(value, dict):
            checker.error(key, f"expected a preset ({allowed}) or a mapping of gains, got {_describe_type(value)} {short_repr(value)}")
            return None

        def row(sub, entry):
            if not isinstance(entry, dict):
                checker.error(sub, f"expected a mapping {{kp, ki, kd}}, got {short_repr(entry)}")
                return None
            out = {}
            for name in entry:
                if name not in GAIN_NAMES:
                    checker.error(f"{sub}.{name}", f"unknown key (allowed: {', '.join(GAIN_NAMES)})")
            for name in GAIN_NAMES:
                out[name] = Number(0.0, ge=0).check(checker, f"{sub}.{name}", entry.get(name, 0.0))
            return out

        table = _per_gear_table(checker, key, value, row)
        return value if table is not None else None


class PerGearNumber(Spec):
    """A number for every gear, {nose, main} or {nose, left, right}; null where a default applies."""

    def __init__(self, default=None, ge=None, gt=None, unit="", doc=""):
        super().__init__(default, doc)
        self.number = Number(ge=ge, gt=gt, unit=unit)

    def check(self, checker, key, value):
        if isinstance(value, dict):
            return value if _per_gear_table(checker, key, value, lambda k, v: self.number.check(checker, k, v)) else None
        return self.number.check(checker, key, value)


def per_gear(value) -> np.ndarray:
    if isinstance(value, dict):
        return np.array([float(value.get(g, value.get("main"))) for g in GEARS])
    return np.full(3, float(value))


ACTUATOR = Section(fields={
    "G": PerGearNumber(None, ge=0, unit="N", doc="servo gain per valve unit²; default force_fraction × static load"),
    "force_fraction": Number(DEFAULT_FORCE_FRACTION, gt=0, doc="default G: this fraction of the static strut load at l_max"),
    "ka": Number(None, gt=0, unit="N·s²/m⁶"),
    "Cd": Number(None, gt=0, le=1),
    "w": Number(None, gt=0, unit="m² per valve unit"),
    "p_accum": Number(None, gt=0, unit="Pa"),
    "p_res": Number(None, ge=0, unit="Pa"),
    "rho": Number(None, gt=0, unit="kg/m³"),
    "servo_law": Choice("printed", options=SERVO_LAWS),
    "valve_sign": Choice(1, options=(1, -1)),
    "coupling": Choice("consistent", options=COUPLINGS),
    "l_max": PerGearNumber(DEFAULT_VALVE_LIMIT, gt=0, doc="valve stroke limit, valve units"),
    "F_max": PerGearNumber(None, gt=0, unit="N", doc="force limit; default none beyond G·l_max²"),
    "tau_v": Number(DEFAULT_VALVE_LAG, ge=0, unit="s"),
})

GEAR = Section(
    fields={"type": Choice("passive", options=GEAR_TYPES)},
    variant_key="type",
    variants={"pid": {
        "gains": GainsSpec("zn_paper"),
        "actuator": ACTUATOR,
        "derivative_filter": Number(DEFAULT_DERIVATIVE_FILTER, gt=0, unit="s"),
        "tracking_time": Number(DEFAULT_TRACKING_TIME, gt=0, unit="s"),
    }},
)

PHYSICAL_KEYS = ("ka", "Cd", "w", "p_accum", "p_res", "rho")


@dataclass
class GearModel:
    """What the simulator needs for one gear configuration."""

    system: object
    parameters: np.ndarray
    description: dict

    def signal(self, runway):
        """Inputs w(t) of the system: runway elevation, then (pid) the strut reference, zero."""
        if self.system.n_inputs == 3:
            return runway.elevation
        return lambda t: np.hstack([runway.elevation(t), np.zeros((np.size(t), self.system.n_inputs - 3))])


def resolve_servo_gain(actuator: dict, static_load: np.ndarray, checker, key: str):
    """G per gear from the section: given lumped, from the physical set, or the default fraction."""
    physical = {k: actuator[k] for k in PHYSICAL_KEYS if actuator[k] is not None}
    if physical and actuator["G"] is not None:
        checker.error(f"{key}.G", f"give either G or the physical set ({', '.join(PHYSICAL_KEYS)}), not both")
        return None
    if physical:
        missing = [k for k in ("ka", "w") if k not in physical]
        if missing:
            checker.error(f"{key}.{missing[0]}", f"missing servo data: the physical set needs ka and w "
                                                 f"(Cd, p_accum, p_res, rho default to {PHYSICAL_DEFAULTS})")
            return None
        data = {**PHYSICAL_DEFAULTS, **physical}
        if data["p_accum"] <= data["p_res"]:
            checker.error(f"{key}.p_accum", f"must exceed p_res ({data['p_res']:g} Pa), got {data['p_accum']:g}")
            return None
        return np.full(3, servo_gain(data["ka"], data["Cd"], data["w"], data["p_accum"], data["p_res"],
                                     data["rho"], actuator["servo_law"]))
    if actuator["G"] is not None:
        return per_gear(actuator["G"])
    return default_servo_gain(static_load, per_gear(actuator["l_max"]), actuator["force_fraction"])


def build_gear(section: dict, parameters, checker, key: str = "gear") -> GearModel | None:
    """The GearModel of a resolved gear section (errors go to checker; None if any)."""
    if section["type"] == "passive":
        return GearModel(passive_system("consistent"), parameters.vector(), {"type": "passive"})
    actuator = section["actuator"]
    gain = resolve_servo_gain(actuator, parameters.static_state()["strut_load"], checker, f"{key}.actuator")
    if gain is None:
        return None
    gains = PidGains.preset(section["gains"]) if isinstance(section["gains"], str) else \
        PidGains.from_table(section["gains"])
    force_limit = per_gear(actuator["F_max"]) if actuator["F_max"] is not None else np.full(3, np.inf)
    settings = ActuatorSettings(servo_gain=tuple(gain), valve_limit=tuple(per_gear(actuator["l_max"])),
                                force_limit=tuple(force_limit), valve_lag=actuator["tau_v"],
                                valve_sign=actuator["valve_sign"], coupling=actuator["coupling"])
    vector = pid_parameter_vector(parameters, gains, settings, section["derivative_filter"], section["tracking_time"])
    description = {"type": "pid", "gains": gains.as_table(),
                   "servo_gain": dict(zip(GEARS, gain)), "valve_stroke_limit": dict(zip(GEARS, settings.effective_valve_limit())),
                   "force_limit": dict(zip(GEARS, force_limit)), "valve_lag_s": settings.valve_lag,
                   "valve_sign": settings.valve_sign, "coupling": settings.coupling,
                   "peak_force_at_limit": dict(zip(GEARS, gain * settings.effective_valve_limit() ** 2)),
                   "peak_force_over_static_load": dict(zip(GEARS, gain * settings.effective_valve_limit() ** 2
                                                           / parameters.static_state()["strut_load"]))}
    return GearModel(system_for(settings), vector, description)
