"""Aircraft parameter sets: the shipped presets (with units and source), overrides by symbol,
validation at load, and the static state derived from them (docs/model.md §2.4).

Pure data and arithmetic: no file I/O, no CasADi.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GRAVITY = 9.81  # m/s², docs/model.md §2.4
# The aircraft's gears, in the order of every per-gear vector and column of the tool (the Table 1
# symbols' indices 1, 2, 3: m1 nose, m2 left main, m3 right main). Defined here only; imported.
GEARS = ("nose", "left", "right")


@dataclass(frozen=True)
class Symbol:
    name: str
    unit: str
    description: str
    kind: str  # mass | inertia | stiffness | damping | length: decides the validation rule


# Order is the order of the CasADi parameter vector: never reorder without bumping the plant.
SYMBOLS = (
    Symbol("M", "kg", "fuselage (sprung) mass", "mass"),
    Symbol("Iyy", "kg·m²", "pitch moment of inertia", "inertia"),
    Symbol("Ixx", "kg·m²", "roll moment of inertia", "inertia"),
    Symbol("m1", "kg", "nose gear unsprung mass", "mass"),
    Symbol("m2", "kg", "left main gear unsprung mass", "mass"),
    Symbol("m3", "kg", "right main gear unsprung mass", "mass"),
    Symbol("ks1", "N/m", "nose strut stiffness", "stiffness"),
    Symbol("ks2", "N/m", "left main strut stiffness", "stiffness"),
    Symbol("ks3", "N/m", "right main strut stiffness", "stiffness"),
    Symbol("cs1", "N·s/m", "nose strut damping", "damping"),
    Symbol("cs2", "N·s/m", "left main strut damping", "damping"),
    Symbol("cs3", "N·s/m", "right main strut damping", "damping"),
    Symbol("kt1", "N/m", "nose tyre stiffness", "stiffness"),
    Symbol("kt2", "N/m", "left main tyre stiffness", "stiffness"),
    Symbol("kt3", "N/m", "right main tyre stiffness", "stiffness"),
    Symbol("ct1", "N·s/m", "nose tyre damping", "damping"),
    Symbol("ct2", "N·s/m", "left main tyre damping", "damping"),
    Symbol("ct3", "N·s/m", "right main tyre damping", "damping"),
    Symbol("a", "m", "CG to nose gear (longitudinal)", "length"),
    Symbol("b", "m", "CG to main gear axis (longitudinal)", "length"),
    Symbol("d", "m", "CG to left main gear (lateral)", "length"),
    Symbol("e", "m", "CG to right main gear (lateral)", "length"),
)
SYMBOL_NAMES = tuple(s.name for s in SYMBOLS)

# Per-gear data that do not enter the equations of motion (so not in the CasADi parameter vector):
# the total shock-strut stroke, against which every result's strut travel is judged.
LIMIT_SYMBOLS = (
    Symbol("stroke1", "m", "nose shock-strut total stroke", "length"),
    Symbol("stroke2", "m", "left main shock-strut total stroke", "length"),
    Symbol("stroke3", "m", "right main shock-strut total stroke", "length"),
)
LIMIT_NAMES = tuple(s.name for s in LIMIT_SYMBOLS)
SYMBOL_BY_NAME = {s.name: s for s in SYMBOLS + LIMIT_SYMBOLS}
# Default stroke (m). The paper gives none. Currey, "Aircraft Landing Gear Design: Principles and
# Practices" (AIAA, 1988), ch. 5, sizes the stroke as S = V²/(2 g η N) for the limit sink speed
# V = 3.05 m/s (10 ft/s, FAR 25.473), an oleo-pneumatic efficiency η = 0.8 and a gear load factor
# N = 1.5: S = 0.395 m; rounded to 0.40 m for every gear.
DEFAULT_STROKE = 0.40
STROKE_SOURCE = ("stroke: Currey (1988), Aircraft Landing Gear Design, ch. 5: V²/(2gηN) at V = 3.05 m/s, "
                 "η = 0.8, N = 1.5 (0.395 m, rounded)")

FOKKER_PAPER = {
    "source": "Sivakumar & Haran (2015), J. Vibration and Control 21(2), Table 1 (Fokker aircraft); "
              "ct = 2·0.1·sqrt(kt·m2) per the paper's §3; " + STROKE_SOURCE,
    "values": {
        "M": 22000.0, "Iyy": 100e3, "Ixx": 65e3,
        "m1": 130.0, "m2": 260.0, "m3": 260.0,
        "ks1": 6.73e5, "ks2": 4.08e5, "ks3": 4.08e5,
        "cs1": 1.43e5, "cs2": 6.25e5, "cs3": 6.25e5,
        "kt1": 1.59e6, "kt2": 1.59e6, "kt3": 1.59e6,
        "ct1": 4066.0, "ct2": 4066.0, "ct3": 4066.0,
        "a": 7.76, "b": 1.94, "d": 3.8425, "e": 3.8425,
        "stroke1": DEFAULT_STROKE, "stroke2": DEFAULT_STROKE, "stroke3": DEFAULT_STROKE,
    },
}
PRESETS = {"fokker_paper": FOKKER_PAPER}


class ParameterError(ValueError):
    """Invalid parameter input. `lines` holds each problem as '<dotted.key>: <what is wrong>'."""

    def __init__(self, lines: list[str]):
        super().__init__("\n".join(lines))
        self.lines = list(lines)


@dataclass(frozen=True)
class AircraftParameters:
    """A validated parameter set; `values` maps every Table 1 symbol to its SI value."""

    values: dict
    preset: str
    source: str

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def vector(self) -> np.ndarray:
        """Values in the order of SYMBOLS: the parameter vector of the CasADi plant."""
        return np.array([self.values[n] for n in SYMBOL_NAMES], dtype=float)

    def strut_travel(self) -> dict:
        """Travel (m) available from static equilibrium, per gear (nose, left, right): `extension`
        until the linear strut spring is unloaded (its static compression N_i/ks_i: the strut tops
        out there, it cannot pull) and `compression` until it bottoms out (stroke − N_i/ks_i)."""
        static = self.static_state()["strut_compression"]
        stroke = np.array([self.values[n] for n in LIMIT_NAMES])
        return {"stroke": stroke, "extension": static, "compression": stroke - static}

    def static_state(self) -> dict:
        """Static strut loads N_i (N), strut compressions N_i/ks_i (m), tyre loads N_i + m_i g (N)
        and tyre deflections (m), gear order nose, left, right (docs/model.md §2.4)."""
        v = self.values
        strut_load, tyre_load = (np.array(loads) for loads in static_loads(v))
        ks = np.array([v["ks1"], v["ks2"], v["ks3"]])
        kt = np.array([v["kt1"], v["kt2"], v["kt3"]])
        return {"strut_load": strut_load, "strut_compression": strut_load / ks,
                "tyre_load": tyre_load, "tyre_deflection": tyre_load / kt}


def static_loads(values) -> tuple[list, list]:
    """The static strut loads N_i and tyre loads N_i + m_i g (N), gear order GEARS (docs/model.md
    §2.4): the fuselage weight M g split by the moment balance about the CG, nose ahead by a, mains
    behind by b, left and right of it by d and e. `values` maps the Table 1 symbols to numbers or to
    CasADi expressions: the one formula of the static loads, for AircraftParameters.static_state
    and for the plant's symbolic total tyre force alike."""
    a, b, d, e = values["a"], values["b"], values["d"], values["e"]
    weight = values["M"] * GRAVITY
    mains = weight * a / (a + b)
    strut = [weight * b / (a + b), mains * e / (d + e), mains * d / (d + e)]
    tyre = [load + GRAVITY * values[m] for load, m in zip(strut, ("m1", "m2", "m3"))]
    return strut, tyre


def parameter_value_problems(name: str, value, key: str) -> list[str]:
    """The problems of `value` for Table 1 symbol `name` (its sign and plausible_range), as lines
    '<key>: <problem>'; [] when it is a value of that parameter. The one check of aircraft.overrides,
    applied also to optimisation and sensitivity bounds (a bound is a value the run will use)."""
    return _check_value(name, value, key)


def bound_problems(symbols, lower: float, upper: float) -> list[str]:
    """The problems of a [lower, upper] bound over Table 1 `symbols` (the ones it sets; others are
    skipped), each '<lower|upper> bound: <problem>': parameter_value_problems of both ends. The one
    check the optimisation and sensitivity bounds share."""
    return [f"{side} bound: " + line.split(": ", 1)[1] for side, v in (("lower", lower), ("upper", upper))
            for symbol in symbols if symbol in SYMBOL_BY_NAME for line in parameter_value_problems(symbol, v, symbol)]


def _check_value(name: str, value, key: str) -> list[str]:
    kind = SYMBOL_BY_NAME[name].kind
    unit = SYMBOL_BY_NAME[name].unit
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return [f"{key}: expected a number ({unit}), got {value!r}"[:200]]
    try:
        value = float(value)  # a YAML integer beyond the float range is not a parameter either
    except OverflowError:
        return [f"{key}: must be finite, got an integer of {len(str(abs(value)))} digits"]
    if not np.isfinite(value):
        return [f"{key}: must be finite, got {value!r}"]
    if kind == "damping":
        if value < 0:
            return [f"{key}: damping must be >= 0 {unit}, got {value!r}"]
    elif value <= 0:
        return [f"{key}: {kind} must be > 0 {unit}, got {value!r}"]
    low, high, why = plausible_range(kind)
    if not low <= value <= high:
        return [f"{key}: {kind} must lie within [{low:g}, {high:g}] {unit} ({why}), got {value:g}"]
    return []


def plausible_range(kind: str) -> tuple[float, float, str]:
    """(lowest, highest, why) value of a parameter kind that is still an aircraft on its gears.

    Sign alone lets `ks1: 1e300` through, and such a value overflows the matrices (M⁻¹K), makes the
    modal analysis non-finite and the static state nonsense, long before it reaches the integrator.
    Each range spans several decades around every real aircraft, so no real data set is refused:
    masses from a 1-kg wheel to 1000 t (the heaviest aircraft built, the An-225, was 640 t);
    inertias to 1e10 kg·m² (An-225 pitch inertia ≈ 1e8); stiffnesses 1e3–1e10 N/m (struts and tyres
    are 1e5–1e7; 1e10 is a rigid link); damping up to 1e9 N·s/m (a locked strut: the Fokker's is
    6e5); lengths up to 100 m (the largest wheelbase, A380, is 33 m). Within these bounds every
    pole is finite (|λ| ≲ 1.5e5 s⁻¹ for stiffness, up to 1e9 s⁻¹ for damping over mass): CVODES
    integrates it; whether the fixed path's RK4 step resolves it is checked with the step
    (activegear.study)."""
    return {"mass": (1.0, 1e6, "1 kg to 1000 t"),
            "inertia": (1.0, 1e10, "up to 1e10 kg·m², 100 × the largest aircraft's"),
            "stiffness": (1e3, 1e10, "struts and tyres are 1e5–1e7 N/m; 1e10 is a rigid link"),
            "damping": (0.0, 1e9, "1e9 N·s/m is a locked strut"),
            "length": (1e-3, 100.0, "1 mm to 100 m; the largest wheelbase is 33 m")}[kind]


def load_parameters(preset: str = "fokker_paper", overrides: dict | None = None,
                    key: str = "aircraft") -> AircraftParameters:
    """Preset values with `overrides` by Table 1 symbol. Raises ParameterError listing every
    problem (one per line) with its dotted key under `key`."""
    if preset not in PRESETS:
        raise ParameterError([f"{key}.preset: unknown preset {preset!r} (allowed: {', '.join(PRESETS)})"])
    overrides = overrides or {}
    errors = []
    for name, value in overrides.items():
        if name not in SYMBOL_BY_NAME:
            errors.append(f"{key}.overrides.{name}: unknown parameter (allowed: {', '.join(SYMBOL_NAMES + LIMIT_NAMES)})")
        else:
            errors += _check_value(name, value, f"{key}.overrides.{name}")
    if errors:
        raise ParameterError(errors)
    values = dict(PRESETS[preset]["values"])
    values.update({n: float(v) for n, v in overrides.items()})
    params = AircraftParameters(values=values, preset=preset, source=PRESETS[preset]["source"])
    travel = params.strut_travel()
    for i, name in enumerate(LIMIT_NAMES):
        if travel["compression"][i] <= 0:
            errors.append(f"{key}.overrides.{name}: the stroke ({values[name]:g} m) must exceed the strut's static "
                          f"compression N/ks ({travel['extension'][i]:.4g} m)")
    if errors:
        raise ParameterError(errors)
    return params
