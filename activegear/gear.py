"""The `gear` section of a study: its schema and the builder that turns a resolved section into
the System, parameter vector and input signal the simulator needs. Shared by every kind that
simulates a gear configuration (simulate, compare, zn_tune, …).

`gear.type` names a law of the app's registry `GEAR_LAWS`: the laws of models.controllers (LAWS)
and of the optimisation layer (optimize.laws: lqr, mpc), composed here without changing either
module's own (importing the app changes nothing in models/). Each law's keys are its declared
options (LawParameter), turned into study-key specs here by their form. Nothing in this module
names a law: a new law needs no line here. A law registered at run time (activegear.user_laws) is
added to GEAR_LAWS, GEAR_TYPES and the shared GEAR section by `add_law` and taken out by
`remove_law`. No physics beyond resolving the servo gain's data.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from activegear.models.actuator import (DEFAULT_FORCE_FRACTION, DEFAULT_VALVE_LAG, DEFAULT_VALVE_LIMIT, PHYSICAL_DEFAULTS,
                             SERVO_LAWS, ActuatorSettings, default_servo_gain, servo_gain)
from activegear.models.controllers import GAIN_PRESETS
from activegear.models.controllers import LAWS as MODEL_LAWS
from activegear.models.controllers import REQUIRED as LAW_REQUIRED
from activegear.models.controllers import LawOptionError, LawParameter, LawSpec, PidGains
from activegear.models.parameters import GEARS
from activegear.models.plant import COUPLINGS
from activegear.models.sampled_simulation import control_steps
from activegear.optimize.laws import OPTIMISATION_LAWS

from .schema import REQUIRED, Choice, Number, Section, Spec, _describe_type, short_repr

# gear type name -> LawSpec: the models' laws, then those of the optimisation layer (mpc, lqr).
GEAR_LAWS: dict[str, LawSpec] = {**MODEL_LAWS, **{law.name: law for law in OPTIMISATION_LAWS
                                                  if law.name not in MODEL_LAWS}}
GEAR_TYPES = tuple(GEAR_LAWS)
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
    """A preset name, or per-gear {kp, ki, kd} (each a finite number; a missing gain is 0). Negative
    gains are allowed: with valve sign +1 a negative kp is a negative damper on the strut and a
    negative ki a negative spring (studies/optimize_gains_bump.yaml's optimum has both); the
    stability verdict judges the loop they make."""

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
                out[name] = Number(0.0).check(checker, f"{sub}.{name}", entry.get(name, 0.0))
            return out

        table = _per_gear_table(checker, key, value, row)
        return value if table is not None else None


class PerGearNumber(Spec):
    """A number for every gear, {nose, main} or {nose, left, right}; null where a default applies."""

    def __init__(self, default=None, ge=None, gt=None, unit="", doc="", le=None):
        super().__init__(default, doc)
        self.number = Number(ge=ge, gt=gt, le=le, unit=unit)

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


class MatrixSpec(Spec):
    """A matrix of `shape` as a list of rows of numbers, or the name of one of `presets`."""

    def __init__(self, default=REQUIRED, shape=(), presets=None, unit="", doc="", magnitude=None):
        super().__init__(default, doc)
        self.shape, self.presets, self.unit, self.magnitude = tuple(shape), dict(presets or {}), unit, magnitude

    def check(self, checker, key, value):
        rows, cols = self.shape
        expected = f"{rows} rows of {cols} numbers ({self.unit})" + (
            f" or a preset ({', '.join(self.presets)})" if self.presets else "")
        if isinstance(value, str):
            if value not in self.presets:
                checker.error(key, f"unknown value {short_repr(value)} (allowed: {', '.join(self.presets) or 'no presets'}, "
                                   f"or {rows} rows of {cols} numbers)")
                return None
            return value
        if not isinstance(value, list) or len(value) != rows:
            checker.error(key, f"expected {expected}, got {_describe_type(value)} {short_repr(value)}")
            return None
        out = []
        for i, row in enumerate(value):
            if not isinstance(row, list) or len(row) != cols:
                checker.error(f"{key}[{i}]", f"expected a row of {cols} numbers, got {short_repr(row)}")
                return None
            bound = self.magnitude
            out.append([Number(unit=self.unit, ge=None if bound is None else -bound, le=bound).check(
                checker, f"{key}[{i}][{j}]", v) for j, v in enumerate(row)])
        return out


def _families(names) -> str:
    """Names with the per-gear ones grouped: 'strut_{nose,left,right}' for strut_nose, strut_left, strut_right."""
    out, seen = [], set()
    for name in names:
        stem = next((name[:-len(g) - 1] for g in GEARS if name.endswith("_" + g)), None)
        if stem is None:
            out.append(name)
        elif all(f"{stem}_{g}" in names for g in GEARS):
            if stem not in seen:
                seen.add(stem)
                out.append(f"{stem}_{{{','.join(GEARS)}}}")
        else:
            out.append(name)
    return ", ".join(out)


class TermsSpec(Spec):
    """A list of {output, weight}: `output` one of `outputs`, `weight` a Number of the given range."""

    def __init__(self, default=(), outputs=(), doc="", ge=None, gt=None, le=None, unit=""):
        super().__init__(list(default), doc)
        self.outputs, self.weight = tuple(outputs), Number(ge=ge, gt=gt, le=le, unit=unit)

    def check(self, checker, key, value):
        if not isinstance(value, (list, tuple)):
            checker.error(key, f"expected a list of {{output, weight}}, got {_describe_type(value)} {short_repr(value)}")
            return None
        out, failed = [], False
        for i, term in enumerate(value):
            sub = f"{key}[{i}]"
            if not isinstance(term, dict) or set(term) != {"output", "weight"}:
                got = ", ".join(map(str, term)) if isinstance(term, dict) else short_repr(term)
                checker.error(sub, f"expected a mapping with the keys output and weight, got {got}")
                failed = True
                continue
            if term["output"] not in self.outputs:
                checker.error(f"{sub}.output", f"unknown output {short_repr(term['output'])} (allowed: "
                                               f"{_families(self.outputs)})")
                failed = True
            weight = self.weight.check(checker, f"{sub}.weight", term["weight"])
            failed |= weight is None or checker.failed(f"{sub}.weight")
            out.append({"output": term["output"], "weight": weight})
        return None if failed else out


class BoundsSpec(Spec):
    """A list of {output, min, max}: `output` one of `outputs`, min and max numbers (either may be
    left out or null, not both; min < max)."""

    def __init__(self, default=(), outputs=(), doc=""):
        super().__init__(list(default), doc)
        self.outputs = tuple(outputs)

    def check(self, checker, key, value):
        if not isinstance(value, (list, tuple)):
            checker.error(key, f"expected a list of {{output, min, max}}, got {_describe_type(value)} {short_repr(value)}")
            return None
        out, failed = [], False
        for i, bound in enumerate(value):
            sub = f"{key}[{i}]"
            if not isinstance(bound, dict) or "output" not in bound or not set(bound) <= {"output", "min", "max"}:
                got = ", ".join(map(str, bound)) if isinstance(bound, dict) else short_repr(bound)
                checker.error(sub, f"expected a mapping with the keys output, min, max, got {got}")
                failed = True
                continue
            if bound["output"] not in self.outputs:
                checker.error(f"{sub}.output", f"unknown output {short_repr(bound['output'])} (allowed: "
                                               f"{_families(self.outputs)})")
                failed = True
            sides = {s: Number().check(checker, f"{sub}.{s}", bound[s]) for s in ("min", "max")
                     if bound.get(s) is not None}
            if any(v is None for v in sides.values()) or checker.failed(sub):
                failed = True
            elif not sides:
                checker.error(sub, "needs a min or a max")
                failed = True
            elif len(sides) == 2 and not sides["min"] < sides["max"]:
                checker.error(f"{sub}.min", f"must be below max ({sides['max']:g}), got {sides['min']:g}")
                failed = True
            out.append({"output": bound["output"], "min": sides.get("min"), "max": sides.get("max")})
        return None if failed else out


def _study_spec(parameter: LawParameter) -> Spec:
    """The study-key spec of a law's option, by its form (models.controllers.law.PARAMETER_FORMS)."""
    default = REQUIRED if parameter.default is LAW_REQUIRED else parameter.default
    p = parameter
    if p.form == "number":
        return Number(default, p.doc, gt=p.gt, ge=p.ge, le=p.le, unit=p.unit)
    if p.form == "per_gear":
        return PerGearNumber(default, ge=p.ge, gt=p.gt, unit=p.unit, doc=p.doc, le=p.le)
    if p.form == "choice":
        return Choice(default, p.doc, options=p.options)
    if p.form == "matrix":
        return MatrixSpec(default, p.shape, p.presets, p.unit, p.doc, magnitude=p.le)
    if p.form == "pid_gains":
        return GainsSpec(default, p.doc)
    if p.form == "servo_actuator":
        return ACTUATOR
    if p.form == "terms":
        return TermsSpec(default, p.options, p.doc, ge=p.ge, gt=p.gt, le=p.le, unit=p.unit)
    if p.form == "bounds":
        return BoundsSpec(default, p.options, p.doc)
    raise ValueError(f"no study-key spec for the form {p.form!r} of {p.name!r}")


def _in_worker() -> bool:
    """Whether this process is a worker another process started (a pool's, or a Dask worker's)."""
    import multiprocessing
    import sys

    if multiprocessing.parent_process() is not None:
        return True
    if "distributed" in sys.modules:
        try:
            sys.modules["distributed"].get_worker()
            return True
        except (ValueError, AttributeError):
            return False
    return False


class GearSection(Section):
    """The gear section. A law registered at run time (activegear.register_law) lives in the process
    that registered it and in the local workers forked from it, not in a spawned or remote worker (a
    Dask cluster's): there a type it does not know is one line that says so (not its keys too)."""

    def check(self, checker, key, value):
        chosen = value.get("type") if isinstance(value, dict) else None
        if isinstance(chosen, str) and chosen not in self.fields["type"].options and _in_worker():
            checker.error(f"{key}.type", f"unknown value {short_repr(chosen)} in this worker process: a law registered "
                                         "with activegear.register_law exists only in the process that registered it "
                                         "and in local workers forked from it (use sweep.executor: local on Linux, "
                                         "not dask)")
            return None
        return super().check(checker, key, value)


GEAR = GearSection(
    fields={"type": Choice("passive", options=GEAR_TYPES)},
    variant_key="type",
    variants={name: {p.name: _study_spec(p) for p in law.parameters} for name, law in GEAR_LAWS.items() if law.parameters},
)

PHYSICAL_KEYS = ("ka", "Cd", "w", "p_accum", "p_res", "rho")
BUILT_IN_TYPES = GEAR_TYPES  # the registry as imported: the laws a run-time law may not replace


def add_law(law: LawSpec) -> None:
    """Register `law` as a gear type at run time (activegear.user_laws): in GEAR_LAWS, GEAR_TYPES and
    the gear section's `type` options and variant keys, which every kind's study spec shares. A
    built-in name is refused (ValueError); the same name again replaces the earlier run-time law."""
    global GEAR_TYPES
    if law.name in BUILT_IN_TYPES:
        raise ValueError(f"{law.name!r} is a built-in gear type")
    GEAR_LAWS[law.name] = law
    GEAR_TYPES = tuple(GEAR_LAWS)
    GEAR.fields["type"].options = GEAR_TYPES
    GEAR.variants[law.name] = {p.name: _study_spec(p) for p in law.parameters}


def remove_law(name: str) -> bool:
    """Undo add_law (False if `name` is no run-time law); the built-in types stay as they were."""
    global GEAR_TYPES
    if name in BUILT_IN_TYPES or name not in GEAR_LAWS:
        return False
    del GEAR_LAWS[name]
    GEAR.variants.pop(name, None)
    GEAR_TYPES = tuple(GEAR_LAWS)
    GEAR.fields["type"].options = GEAR_TYPES
    return True


@dataclass
class GearModel:
    """What the simulator needs for one gear configuration: the closed-loop System, its parameter
    vector and the description of its settings (`type`: the law's name); `linear` says whether the
    loop is linear in state and inputs."""

    system: object
    parameters: np.ndarray
    description: dict
    linear: bool = False
    # a sampled law (models.controllers.sampled): called every control interval, its output held as
    # the System's last inputs (models.sampled_simulation); None for a continuous law
    sampled: object = None

    @property
    def law(self) -> LawSpec:
        return law_spec(self.description)

    def signal(self, runway):
        """Inputs w(t) of the system: runway elevation, then any further inputs (a pid's strut
        reference) zero. A sampled law's held outputs are not in it (the simulator adds them)."""
        if self.system.n_inputs == 3 or self.sampled is not None:
            return runway.elevation
        return lambda t: np.hstack([runway.elevation(t), np.zeros((np.size(t), self.system.n_inputs - 3))])


def law_spec(description: dict) -> LawSpec:
    """The registered law of a gear description (or of a case's metrics["gear"]); passive if none."""
    return GEAR_LAWS[(description or {}).get("type", "passive")]


def is_active(description: dict) -> bool:
    """Whether the gear of this description puts an actuator force on the struts (not passive)."""
    return law_spec(description).active


def time_constants(section: dict, key: str = "gear") -> list[tuple[str, float]]:
    """(key, τ in s) of every time constant of a resolved gear section's law (its options marked
    `time_constant`, and a servo actuator's valve lag): the fixed path's step must resolve 1/τ."""
    law = GEAR_LAWS.get((section or {}).get("type"))
    out = []
    for parameter in law.parameters if law else ():
        value = section.get(parameter.name)
        if parameter.time_constant:
            out.append((f"{key}.{parameter.name}", value))
        elif parameter.form == "servo_actuator":
            out.append((f"{key}.{parameter.name}.tau_v", (value or {}).get("tau_v")))
    return [(k, float(v)) for k, v in out if isinstance(v, (int, float)) and v > 0]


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


def servo_actuator(actuator: dict, static_load: np.ndarray, checker, key: str) -> ActuatorSettings | None:
    """The ActuatorSettings of a resolved actuator section (None after an error)."""
    gain = resolve_servo_gain(actuator, static_load, checker, key)
    if gain is None:
        return None
    force_limit = per_gear(actuator["F_max"]) if actuator["F_max"] is not None else np.full(3, np.inf)
    return ActuatorSettings(servo_gain=tuple(gain), valve_limit=tuple(per_gear(actuator["l_max"])),
                            force_limit=tuple(force_limit), valve_lag=actuator["tau_v"],
                            valve_sign=actuator["valve_sign"], coupling=actuator["coupling"])


def law_option(parameter: LawParameter, value, parameters, checker, key: str):
    """A validated study value as the law's builder takes it (models.controllers.law.PARAMETER_FORMS);
    None after an error (reported to checker)."""
    if parameter.form == "per_gear":
        return None if value is None else per_gear(value)
    if parameter.form == "matrix":
        return value if isinstance(value, str) else np.asarray(value, dtype=float)
    if parameter.form == "pid_gains":
        return PidGains.preset(value) if isinstance(value, str) else PidGains.from_table(value)
    if parameter.form == "servo_actuator":
        return servo_actuator(value, parameters.static_state()["strut_load"], checker, key)
    return value


def build_gear(section: dict, parameters, checker, key: str = "gear") -> GearModel | None:
    """The GearModel of a resolved gear section, built by its law (errors go to checker; None if any)."""
    law = GEAR_LAWS[section["type"]]
    options, failed = {}, False
    for parameter in law.parameters:
        option = law_option(parameter, section[parameter.name], parameters, checker, f"{key}.{parameter.name}")
        failed |= option is None and section[parameter.name] is not None
        options[parameter.name] = option
    if failed:
        return None
    problems = law.size_problems(options)  # arithmetic only: nothing too large is built to be refused
    for option, message in problems:
        checker.error(f"{key}.{option}", message)
    if problems:
        return None
    try:
        closed = law.build(parameters, options)
    except LawOptionError as exc:
        checker.error(f"{key}.{exc.option}", exc.message)
        return None
    return GearModel(closed.system, closed.parameters, closed.description, closed.linear,
                     getattr(closed, "sampled", None))


def continuous_types() -> tuple:
    """The gear types that act continuously (no control interval of their own): the laws whose
    options have no default control_interval, a registered expression law among them."""
    return tuple(n for n, law in GEAR_LAWS.items() if law.defaults().get("control_interval") is None)


def tunable_types() -> tuple:
    """The gear types with tunable parameters (optimize_gains): built-in, and registered expression laws with tunables."""
    return tuple(n for n, law in GEAR_LAWS.items() if law.tunable)


def refuse_sampled(section: dict, gear, checker, why: str, key: str = "gear") -> bool:
    """Refuse a sampled gear at load in a kind that differentiates a continuous loop (an NLP or AD
    through the fixed path): one line. A law sampled only because a control_interval was given
    (state_feedback) names that key; one sampled by its nature (lqr, mpc, a registered Python law)
    names `type` and the continuous types allowed. `why`: what the kind cannot do with it. True if refused."""
    if gear is None or gear.sampled is None:
        return False
    law = section["type"]
    if law_spec(section).defaults().get("control_interval") is None:
        checker.error(f"{key}.control_interval", f"a sampled law ({law} with control_interval) has no "
                                                 f"differentiable fixed path {why}; remove control_interval")
    else:
        checker.error(f"{key}.type", f"{law} is a sampled law (it acts at a control interval): it has no "
                                     f"differentiable fixed path {why}; use a continuous law (allowed: "
                                     f"{', '.join(continuous_types())})")
    return True


def control_interval(section: dict) -> float | None:
    """The control interval (s) of a resolved gear section whose law is sampled, else None."""
    value = (section or {}).get("control_interval")
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def check_control_interval(section: dict, grid, checker, key: str = "gear") -> None:
    """A sampled law's interval must be a whole number of output steps and at most the duration
    (models.sampled_simulation.control_steps says which)."""
    value = control_interval(section)
    if value is None or grid is None:
        return
    try:
        control_steps(value, grid)
    except ValueError as exc:
        checker.error(f"{key}.control_interval", str(exc))


def check_preview(section: dict, runway: dict, checker, key: str = "gear", runway_prefix: str = "") -> None:
    """A sampled law's `wheelbase` preview needs a runway laid along a track (the mains meet what the
    nose rolled over (a + b)/V later): the paper's bumps are given in time per gear, with no track."""
    if (section or {}).get("preview") == "wheelbase" and (runway or {}).get("type") == "paper_bumps":
        checker.error(f"{key}.preview", f"`wheelbase` needs a runway along a track ({runway_prefix}runway.type "
                                        "bumps, random, iso8608 or profile); the paper's bumps are given in time "
                                        "per gear (allowed here: none, full)")
