"""Typed records of the numbers a run computes, each field with its unit.

What it is for: the metrics of a case (per window, over the record, the static state), the stability
verdict and a sweep's row are built here as dataclasses whose fields carry their unit
(`field(metadata={"unit": ...})`, read by `units_of`), at the place the numbers are computed
(models.metrics, models.stability, activegear.sweep_cases). `to_dict()` gives the plain dict the
output files hold, key for key and in the same order (the JSON written is unchanged), and
`unit_of(path)` the unit of any dotted path of a case's metrics.json, so the tables built from them
(activegear.results) and the timeseries.csv sidecar (activegear.formats) name their units from one
source (docs/results.md).

Units are written as text: SI symbols ("m", "m/s²", "rad/s²", "N", "W", "s", "1/s"), "1" for a
dimensionless number (a ratio, a fraction, a count), "" for a value that is not a quantity (a
flag, a name, a sentence). A path this module does not know has unit None: unknown, never guessed.

What it must not do: compute anything (the numbers come from their modules), read or write files,
or import the app (activegear.*): it is the data model the app reads.
"""
from __future__ import annotations

import fnmatch
import math
from functools import lru_cache
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any

from .parameters import GEARS, SYMBOL_BY_NAME

DIMENSIONLESS = "1"
NOT_A_QUANTITY = ""


def quantity(unit: str, doc: str = "", **kwargs):
    """A dataclass field with its unit (and a short description) in its metadata."""
    return field(metadata={"unit": unit, "doc": doc}, **kwargs)


class Record:
    """Base of the records: `to_dict()` by field order (nested records become dicts), and
    `from_dict()` back from that dict (a metrics.json read from a file, or a mapping holding the
    record's keys among others: only the record's own are read)."""

    def to_dict(self) -> dict:
        # a sweep makes this call per case and record: the field names are looked up once per class,
        # nested records recurse, every other value (numbers, text, plain lists and dicts) is given as it is
        out = {}
        for name in _names(type(self)):
            value = getattr(self, name)
            out[name] = value.to_dict() if isinstance(value, Record) else value
        return out

    @classmethod
    def from_dict(cls, data: dict):
        """The record of `data` (its fields' keys; nested records and per-gear mappings rebuilt)."""
        values = {}
        for f in fields(cls):
            value = data[f.name]
            kind = _field_type(f)
            if value is not None and kind is not None and is_dataclass(kind):
                value = kind.of(value) if kind is PerGear else kind.from_dict(value)
            values[f.name] = value
        return cls(**values)

    @classmethod
    def unit(cls, name: str) -> str | None:
        """The unit of one field (`WindowMetrics.unit("bounce_acc_p2p")` → "m/s²")."""
        return next(f.metadata.get("unit") for f in fields(cls) if f.name == name)

    @classmethod
    def label(cls, name: str, text: str) -> str:
        """`text (unit)` for a table heading, the unit from the field (just `text` when it has none)."""
        unit = cls.unit(name)
        return f"{text} ({unit})" if unit not in (None, NOT_A_QUANTITY, DIMENSIONLESS) else text


_FIELD_NAMES: dict = {}


def _names(cls) -> tuple:
    names = _FIELD_NAMES.get(cls)
    if names is None:
        names = _FIELD_NAMES[cls] = tuple(f.name for f in fields(cls))
    return names


def _field_type(f):
    return f.type if isinstance(f.type, type) else _TYPES.get(str(f.type).split(" ")[0].strip("'\""))


def units_of(cls, prefix: str = "") -> dict:
    """{dotted path: unit} of a record class's fields; a PerGear field gives one path per gear, a
    nested record its own paths (a field typed as a plain dict or list gives its own path only)."""
    out = {}
    for f in fields(cls):
        path = f"{prefix}{f.name}"
        kind = _field_type(f)
        unit = f.metadata.get("unit")
        if kind is PerGear:
            out.update({f"{path}.{g}": unit for g in GEARS})
        elif kind is not None and is_dataclass(kind):
            out.update(units_of(kind, path + "."))
        else:
            out[path] = unit
    return out


@dataclass
class PerGear(Record):
    """One value per gear (models.parameters.GEARS: nose, left main, right main); the unit is the
    containing field's."""

    nose: Any
    left: Any
    right: Any

    @classmethod
    def of(cls, values) -> "PerGear":
        """From a mapping by gear name or a sequence in GEARS order."""
        if isinstance(values, dict):
            return cls(*(values[g] for g in GEARS))
        return cls(*values)

    def values(self) -> tuple:
        return (self.nose, self.left, self.right)

    def to_dict(self) -> dict:
        return {"nose": self.nose, "left": self.left, "right": self.right}


# ------------------------------------------------------------------------------------------------
# Case metrics (models.metrics)

@dataclass
class SettlingRule(Record):
    signal: str = quantity(NOT_A_QUANTITY, "the column whose settling is timed")
    band: float = quantity(DIMENSIONLESS, "fraction of the window's peak-to-peak")
    from_s: float = quantity("s", "the time settling is measured from")


@dataclass
class WindowMetrics(Record):
    """One window of metrics.json `windows` (docs/model.md §9)."""

    t: list = quantity("s", "[start, end] of the window")
    bounce_acc_p2p: float = quantity("m/s²", "peak-to-peak bounce acceleration")
    bounce_p2p: float = quantity("m", "peak-to-peak bounce")
    pitch_acc_p2p: float = quantity("rad/s²", "peak-to-peak pitch acceleration")
    roll_acc_p2p: float = quantity("rad/s²", "peak-to-peak roll acceleration")
    pitch_p2p: float = quantity("rad", "peak-to-peak pitch")
    roll_p2p: float = quantity("rad", "peak-to-peak roll")
    strut_p2p: PerGear = quantity("m", "peak-to-peak strut deflection")
    wheel_p2p: PerGear = quantity("m", "peak-to-peak unsprung displacement")
    settling_time: float | None = quantity("s", "settling time from the window's event (None: nothing to settle)")
    settling: SettlingRule = quantity(NOT_A_QUANTITY, "the settling rule")


@dataclass
class RmsMetrics(Record):
    bounce_acc: float = quantity("m/s²", "RMS bounce acceleration over the record")
    pitch_acc: float = quantity("rad/s²", "RMS pitch acceleration")
    roll_acc: float = quantity("rad/s²", "RMS roll acceleration")
    bounce: float = quantity("m", "RMS bounce about its mean")
    pitch: float = quantity("rad", "RMS pitch about its mean")
    roll: float = quantity("rad", "RMS roll about its mean")
    strut: PerGear = quantity("m", "RMS strut deflection")


@dataclass
class MeanMetrics(Record):
    bounce: float = quantity("m", "mean bounce over the record")
    pitch: float = quantity("rad", "mean pitch")
    roll: float = quantity("rad", "mean roll")


@dataclass
class PeakMetrics(Record):
    tyre_force_min: PerGear = quantity("N", "smallest total tyre force (≤ 0: lift-off)")
    strut_abs_max: PerGear = quantity("m", "largest |strut deflection|")
    force_abs_max: PerGear = quantity("N", "largest |active force|")
    bounce_acc_abs_max: float = quantity("m/s²", "largest |bounce acceleration|")


@dataclass
class PowerSummary(Record):
    """The actuator's mechanical power P = F·ṡ (W)."""

    rms: float = quantity("W", "RMS of P")
    peak: float = quantity("W", "largest |P|")
    mean: float = quantity("W", "mean of P (net work per second)")


@dataclass
class GearPower(Record):
    nose: PowerSummary = quantity("W")
    left: PowerSummary = quantity("W")
    right: PowerSummary = quantity("W")


@dataclass
class RecordMetrics(Record):
    """The record-wide part of metrics.json (models.metrics.record_metrics)."""

    rms: RmsMetrics = quantity(NOT_A_QUANTITY)
    mean: MeanMetrics = quantity(NOT_A_QUANTITY)
    peaks: PeakMetrics = quantity(NOT_A_QUANTITY)
    lift_off: PerGear = quantity(NOT_A_QUANTITY, "the tyre lost contact (total force ≤ 0)")
    actuator_power_W: GearPower = quantity("W")


@dataclass
class StaticState(Record):
    """metrics.json `static`: the static equilibrium (docs/model.md §2.4)."""

    strut_load: PerGear = quantity("N", "static strut load")
    strut_compression: PerGear = quantity("m", "static strut compression")
    tyre_load: PerGear = quantity("N", "static tyre load")
    tyre_deflection: PerGear = quantity("m", "static tyre deflection")

    @classmethod
    def of(cls, static: dict) -> "StaticState":
        """From AircraftParameters.static_state() ({name: per-gear vector}), keeping its key order."""
        return cls(**{name: PerGear.of(v) for name, v in static.items()})

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name).to_dict() for f in fields(self)}


# ------------------------------------------------------------------------------------------------
# Comfort (models.comfort, ISO 2631-1; metrics.json `comfort`)

@dataclass
class ComfortAxis(Record):
    """One translational axis (z) of the comfort summary: values in the axis's own units."""

    weighting: str = quantity(NOT_A_QUANTITY, "ISO 2631-1 frequency weighting (Wk, We)")
    factor: float = quantity(DIMENSIONLESS, "the seated multiplying factor k")
    a_w: float = quantity("m/s²", "frequency-weighted RMS")
    k_a_w: float = quantity("m/s²", "k·a_w")
    mtvv: float = quantity("m/s²", "maximum transient vibration value (τ = 1 s)")
    vdv: float = quantity("m/s^1.75", "vibration dose value")
    crest_factor: float = quantity(DIMENSIONLESS)
    mtvv_ratio: float = quantity(DIMENSIONLESS, "MTVV / a_w")
    vdv_ratio: float = quantity(DIMENSIONLESS, "VDV / (a_w T^¼)")
    basic_method_sufficient: bool = quantity(NOT_A_QUANTITY)


@dataclass
class RotationalComfortAxis(ComfortAxis):
    """A rotational axis (pitch, roll): the weighted values in rad/s², the factor in m/rad, so
    k·a_w is in m/s² on every axis (ISO 2631-1 §8.2.3)."""

    factor: float = quantity("m/rad", "the seated multiplying factor k")
    a_w: float = quantity("rad/s²", "frequency-weighted RMS")
    mtvv: float = quantity("rad/s²", "maximum transient vibration value (τ = 1 s)")
    vdv: float = quantity("rad/s^1.75", "vibration dose value")


@dataclass
class ComfortAxes(Record):
    z: ComfortAxis = quantity(NOT_A_QUANTITY)
    pitch: RotationalComfortAxis = quantity(NOT_A_QUANTITY)
    roll: RotationalComfortAxis = quantity(NOT_A_QUANTITY)


@dataclass
class ComfortTotal(Record):
    a_v: float = quantity("m/s²", "point vibration total value (Σ (k·a_w)²)^½")
    comfort_reaction: list = quantity(NOT_A_QUANTITY, "ISO 2631-1 Annex C likely reactions")


@dataclass
class ComfortLimits(Record):
    crest_factor: float = quantity(DIMENSIONLESS)
    mtvv_ratio: float = quantity(DIMENSIONLESS)
    vdv_ratio: float = quantity(DIMENSIONLESS)


@dataclass
class ThirdOctave(Record):
    centre_hz: list = quantity("Hz")
    nominal_hz: list = quantity("Hz")
    bounce_acc_rms: list = quantity("m/s²", "RMS of the bounce acceleration in each band")
    below_fatigue_line: dict = quantity(NOT_A_QUANTITY, "per exposure (1h, 4h, 8h, 24h)")
    longest_exposure_met_h: float | None = quantity("h")


@dataclass
class ComfortSummary(Record):
    """metrics.json `comfort`."""

    dt: float = quantity("s")
    duration: float = quantity("s")
    axes: ComfortAxes = quantity(NOT_A_QUANTITY)
    total: ComfortTotal = quantity(NOT_A_QUANTITY)
    limits: ComfortLimits = quantity(DIMENSIONLESS)
    third_octave: ThirdOctave = quantity(NOT_A_QUANTITY)


# ------------------------------------------------------------------------------------------------
# The stability verdict (models.stability)

@dataclass
class BounceAndStruts(Record):
    bounce: float = quantity("m", "bounce relative to the ground's rigid-body equilibrium")
    strut: PerGear = quantity("m", "strut deflection")


@dataclass
class BounceAndStrutRates(Record):
    bounce: float = quantity("m/s")
    strut: PerGear = quantity("m/s")


@dataclass
class StrokeUse(Record):
    """One strut's travel against the travel it has."""

    extension_max: float = quantity("m")
    compression_max: float = quantity("m")
    extension_travel: float = quantity("m")
    compression_travel: float = quantity("m")
    stroke: float = quantity("m")
    used: float = quantity(DIMENSIONLESS, "fraction of the travel used (> 1: tops or bottoms out)")
    within: bool = quantity(NOT_A_QUANTITY)


@dataclass
class GearStroke(Record):
    nose: StrokeUse = quantity(NOT_A_QUANTITY)
    left: StrokeUse = quantity(NOT_A_QUANTITY)
    right: StrokeUse = quantity(NOT_A_QUANTITY)


@dataclass
class Verdict(Record):
    """metrics.json `stability` (models.stability): whether a result is a result at all."""

    stable: bool = quantity(NOT_A_QUANTITY)
    accepted: bool = quantity(NOT_A_QUANTITY, "the same verdict, under the name rankings read")
    reasons: list = quantity(NOT_A_QUANTITY, "why not, in words")
    reason_codes: list = quantity(NOT_A_QUANTITY, "models.stability.REASON_CODES present")
    warnings: list = quantity(NOT_A_QUANTITY)
    spectral_abscissa: float = quantity("1/s", "largest real part of the linearised loop's eigenvalues")
    linearised: dict = quantity(NOT_A_QUANTITY, "eigenvalues (1/s) of the loop at equilibrium")
    describing_function: list = quantity(NOT_A_QUANTITY, "the loop at the record-peak and full valve amplitudes")
    end_offset: BounceAndStruts = quantity("m")
    drift_rate: BounceAndStrutRates = quantity("m/s")
    return_to_equilibrium: dict = quantity(NOT_A_QUANTITY, "offsets (m), drift rates (m/s), limits (m)")
    valve_at_limit_fraction: PerGear | None = quantity(DIMENSIONLESS, "fraction of samples at the valve limit")
    stroke_used: PerGear = quantity(DIMENSIONLESS, "fraction of the strut's travel used")
    stroke: GearStroke = quantity(NOT_A_QUANTITY)


# ------------------------------------------------------------------------------------------------
# A sweep's row (activegear.sweep_cases.row)

@dataclass
class SweepRow(Record):
    """One line of sweep.csv: the case number (-1 the base), its key, the axis values (by study
    key), status and reason, the chosen metrics flattened to their leaves (by dotted metrics path)
    and the derived columns. Units: `units()` (parameters by `parameter_unit`, metrics by
    `unit_of`)."""

    case: int = quantity(NOT_A_QUANTITY)
    key: str = quantity(NOT_A_QUANTITY)
    parameters: dict = quantity(NOT_A_QUANTITY, "study key -> value; unit by parameter_unit")
    status: str = quantity(NOT_A_QUANTITY)
    reason: str = quantity(NOT_A_QUANTITY)
    metrics: dict = quantity(NOT_A_QUANTITY, "metrics path -> value; unit by unit_of")
    stroke_used_max: float | None = quantity(DIMENSIONLESS, "largest share of a strut's stroke used")
    tyre_unloading_max: float | None = quantity(DIMENSIONLESS, "largest tyre-force drop over its static load")
    accepted: bool = quantity(NOT_A_QUANTITY, "stable, returned, within stroke and in contact")
    verdict: str = quantity(NOT_A_QUANTITY, "the reasons when not accepted")

    DERIVED = ("stroke_used_max", "tyre_unloading_max", "accepted", "verdict")

    def to_dict(self) -> dict:
        """The row as sweep.csv and result.context["rows"] hold it (one flat dict, in column order)."""
        return {"case": self.case, "key": self.key, **self.parameters, "status": self.status,
                "reason": self.reason, **self.metrics, **{name: getattr(self, name) for name in self.DERIVED}}

    def units(self) -> dict:
        """{column: unit} of to_dict()'s columns (None where not known)."""
        out = {"case": NOT_A_QUANTITY, "key": NOT_A_QUANTITY}
        out.update({k: parameter_unit(k) for k in self.parameters})
        out.update({"status": NOT_A_QUANTITY, "reason": NOT_A_QUANTITY})
        out.update({k: unit_of(k) for k in self.metrics})
        units = units_of(SweepRow)
        out.update({name: units[name] for name in self.DERIVED})
        return out


def admissibility(metrics: dict | None) -> dict:
    """SweepRow's derived columns of one case's metrics.json: `stroke_used_max` (the largest share
    of a strut's stroke used, stability.stroke_used: 1 = the stroke limit), `tyre_unloading_max`
    (the largest drop of a tyre's force below its static load, as a fraction of it: 1 = the tyre
    unloads fully, lift-off), `accepted` (the stability verdict's — stable, returns to
    equilibrium, within the stroke — and every tyre keeps contact) and `verdict` (the reasons when it
    is not). No metrics (a failed case): not accepted."""
    if not metrics:
        return {"stroke_used_max": None, "tyre_unloading_max": None, "accepted": False, "verdict": ""}
    verdict = metrics.get("stability") or {}
    used = verdict.get("stroke_used") or {}
    static = (metrics.get("static") or {}).get("tyre_load") or {}
    minimum = (metrics.get("peaks") or {}).get("tyre_force_min") or {}
    drops = [1.0 - minimum[g] / static[g] for g in static if g in minimum and static[g]]
    reasons = list(verdict.get("reasons") or [])
    lifted = [g for g, v in (metrics.get("lift_off") or {}).items() if v]
    if lifted:
        reasons.append(f"lift-off: the {', '.join(lifted)} tyre(s) lose contact")
    return {"stroke_used_max": max(used.values()) if used else None,
            "tyre_unloading_max": max(drops) if drops else None,
            "accepted": bool(verdict.get("accepted", False)) and not lifted, "verdict": "; ".join(reasons)}


def sweep_column_units(columns: list, axis_keys: list) -> dict:
    """{column: unit} of sweep.csv's columns (SweepRow.to_dict()'s, plus `stage` where a refine ran):
    the axes by parameter_unit, the derived columns by SweepRow's fields, the metrics by unit_of."""
    own = units_of(SweepRow)
    out = {}
    for name in columns:
        if name in axis_keys:
            out[name] = parameter_unit(name)
        elif name in ("case", "key", "status", "reason", "stage"):
            out[name] = NOT_A_QUANTITY
        elif name in SweepRow.DERIVED:
            out[name] = own[name]
        else:
            out[name] = unit_of(name)
    return out


# sensitivity.csv's columns whose unit changes from row to row, and the column that holds it. SALib's
# Morris effects are differences of the metric over steps of the unit hypercube: the metric's unit.
SENSITIVITY_UNIT_COLUMNS = {"value": "parameter_unit", "lower": "parameter_unit", "upper": "parameter_unit",
                            "metric_value": "metric_unit", "derivative": "derivative_unit", "mu": "metric_unit",
                            "mu_star": "metric_unit", "mu_star_conf": "metric_unit", "sigma": "metric_unit"}


def quotient(numerator: str | None, denominator: str | None) -> str | None:
    """The unit numerator/denominator as text ("m/s²/(N/m)"), None if either is unknown."""
    if numerator is None or denominator is None:
        return None
    return f"{numerator}/{denominator if denominator.isalnum() else f'({denominator})'}"


def sensitivity_units(sensitivity: dict, metric_units: dict, columns: list | None = None) -> dict:
    """The units of a sensitivity study's table (metrics.json `sensitivity`, sensitivity.csv):
    `metrics` {metric: unit} (from `metric_units`, optimize.objectives.METRICS'), `parameters`
    {parameter: unit} (parameter_unit), `columns` {column: unit} of the columns whose unit is the
    same on every row, and `unit_columns` {column: the column holding its unit row by row}
    (SENSITIVITY_UNIT_COLUMNS). Sobol indices are dimensionless. `columns`: the table's, default the
    rows' keys."""
    rows = sensitivity.get("rows") or []
    names = list(columns) if columns is not None else list(dict.fromkeys(k for r in rows for k in r))
    fixed = {"metric": NOT_A_QUANTITY, "parameter": NOT_A_QUANTITY, "how": NOT_A_QUANTITY,
             "elasticity": DIMENSIONLESS}
    if sensitivity.get("method") == "sobol":
        fixed.update({c: DIMENSIONLESS for c in names if c not in fixed and c not in SENSITIVITY_UNIT_COLUMNS})
    return {"metrics": {m: metric_units.get(m) for m in sensitivity.get("metrics", [])},
            "parameters": {p: parameter_unit(p) for p in sensitivity.get("parameters", [])},
            "columns": {c: fixed.get(c) for c in names if c not in SENSITIVITY_UNIT_COLUMNS},
            "unit_columns": {c: u for c, u in SENSITIVITY_UNIT_COLUMNS.items() if c in names}}


def sensitivity_path_unit(path: str, sensitivity: dict, metric_units: dict) -> str | None:
    """The unit of a path inside metrics.json `sensitivity` (`values.ks2` → "N/m",
    `metric_values.a_w_z` → its metric's, `elasticities.*.*` → "1", `rows.3.derivative` → the row's
    metric over its parameter); None where not known. `metric_units`: {metric: unit}."""
    parts = path.split(".")
    head, last = parts[0], parts[-1]
    if head == "rows" and len(parts) == 3 and parts[1].isdigit() and int(parts[1]) < len(sensitivity.get("rows", [])):
        row = sensitivity["rows"][int(parts[1])]
        per_row = {"parameter_unit": parameter_unit(row.get("parameter", "")),
                   "metric_unit": metric_units.get(row.get("metric"))}
        per_row["derivative_unit"] = quotient(per_row["metric_unit"], per_row["parameter_unit"])
        if last in SENSITIVITY_UNIT_COLUMNS:
            return per_row[SENSITIVITY_UNIT_COLUMNS[last]]
        return sensitivity_units({**sensitivity, "rows": [row]}, metric_units)["columns"].get(last)
    if head in ("elasticities", "rejected") or path.startswith("nominal.relative_gap."):
        return DIMENSIONLESS
    if head in ("values", "bounds") and len(parts) >= 2:
        return parameter_unit(parts[1])
    if head == "metric_values" or path.startswith(("nominal.metrics.", "nominal.fixed_path_metrics.")) \
            or (head == "metric_range" and len(parts) >= 2):
        return metric_units.get(parts[1] if head in ("metric_values", "metric_range") else last)
    if last in ("spectral_abscissa", "largest_spectral_abscissa"):
        return "1/s"
    if last in ("cases", "samples", "seed", "levels", "confidence"):
        return DIMENSIONLESS
    if last == "cases_per_s":
        return "1/s"
    return _by_suffix(last)


_TYPES = {cls.__name__: cls for cls in (PerGear, SettlingRule, WindowMetrics, RmsMetrics, MeanMetrics, PeakMetrics,
                                        PowerSummary, GearPower, RecordMetrics, StaticState, BounceAndStruts,
                                        ComfortAxis, RotationalComfortAxis, ComfortAxes, ComfortTotal, ComfortLimits,
                                        ThirdOctave, ComfortSummary,
                                        BounceAndStrutRates, StrokeUse, GearStroke, Verdict)}
_TYPES["PerGear | None"] = PerGear


# ------------------------------------------------------------------------------------------------
# Units by path

# Paths outside the typed records (the modes, the solver record, the gear as built, …), by pattern
# (fnmatch: * matches any text, dots included).
PATTERN_UNITS = {
    "comfort.third_octave.below_fatigue_line.*": NOT_A_QUANTITY,
    "modes.*.frequency_hz": "Hz", "modes.*.damped_frequency_hz": "Hz", "modes.*.damping_ratio": DIMENSIONLESS,
    "modes.*.eigenvalue": "1/s", "modes.*.shape.*": DIMENSIONLESS, "modes.*.kind": NOT_A_QUANTITY,
    "solver.wall_s": "s", "solver.build_s": "s", "solver.reltol": DIMENSIONLESS, "solver.abstol": DIMENSIONLESS,
    "solver.restarts": DIMENSIONLESS, "solver.integrator": NOT_A_QUANTITY, "solver.max_step": "s",
    "study": NOT_A_QUANTITY, "kind": NOT_A_QUANTITY, "loop_margins.reason": NOT_A_QUANTITY,
    "stability.linearised.spectral_abscissa": "1/s", "stability.linearised.eigenvalues": "1/s",
    "stability.linearised.neutral_integral_modes": DIMENSIONLESS,
    "stability.return_to_equilibrium.signals.*.offset": "m",
    "stability.return_to_equilibrium.signals.*.drift_rate": "m/s",
    "stability.return_to_equilibrium.signals.*.limit": "m",
    "stability.describing_function.*.amplitude.*": "valve unit",
    "stability.describing_function.*.spectral_abscissa": "1/s", "stability.describing_function.*.eigenvalues": "1/s",
    "stability.describing_function.*.neutral_integral_modes": DIMENSIONLESS,
    "stability.describing_function.*.control_interval": "s", "stability.linearised.control_interval": "s",
    # the gear as built (docs/study_format.md, metrics.json `gear`); the PID acts on the strut velocity
    # error e (m/s): u = kp·e + ki·∫e + kd·ė in valve units
    "gear.gains.*.kp": "valve unit·s/m", "gear.gains.*.ki": "valve unit/m", "gear.gains.*.kd": "valve unit·s²/m",
    "gear.servo_gain.*": "N/(valve unit)²", "gear.valve_stroke_limit.*": "valve unit", "gear.force_limit.*": "N",
    "gear.valve_sign": DIMENSIONLESS, "gear.peak_force_at_limit.*": "N",
    "gear.peak_force_over_static_load.*": DIMENSIONLESS, "gear.c_sky.*": "N·s/m", "gear.control_interval": "s",
    "controller.control_interval": "s", "controller.solve_ms.*": "ms",
    # the paper's Table 4 / Table 6 beside the model (models.analysis)
    **{f"reproduction.rows.bounce_acc_p2p.*.{k}": "m/s²" for k in ("paper", "model", "tolerance")},
    **{f"reproduction.rows.bounce_p2p.*.{k}": "m" for k in ("paper", "model", "tolerance")},
    **{f"reproduction.rows.{q}.{k}": u for q, u in (("bounce_acc", "m/s²"), ("bounce", "m"), ("suspension_travel", "m"))
       for k in ("paper", "model")},
    **{f"reproduction.strut_travel.*.{k}": "m"
       for k in ("paper", "strut_deflection_p2p", "wheel_p2p", "attachment_p2p", "bounce_p2p")},
    "reproduction.strut_travel.*.paper_over_*": DIMENSIONLESS,
    "stability.return_to_equilibrium.window_s": "s", "stability.return_to_equilibrium.ground_motion_m": "m",
}


# ------------------------------------------------------------------------------------------------
# Loop margins (metrics.json `loop_margins`; computed in models.margins)

INFINITE_WHEN_NULL = ("gain_margin", "gain_margin_db", "phase_margin_deg")
"""Fields whose null in to_dict() is +∞ (no crossover on the grid: an infinite margin); every other
float field's null is nan (no such frequency)."""

LOOP = "open at each gear's actuator force, the other gears closed (models.linearise loop 'open')"
CONVENTION = "L = loop_return/force_in, negative feedback (closing force_in = -loop_return restores the loop)"
SAMPLED_REASON = "a sampled (discrete) law: its loop is discrete and is not linearised"
NO_CONTROL_REASON = "python-control is not installed (pip install 'activegear[control]'): no margins"


def _finite_or_none(value):
    return value if not isinstance(value, float) or math.isfinite(value) else None


@dataclass
class GearLoopMargins(Record):
    """The margins of one gear's broken loop L (loop_margins)."""

    gain_margin: float = quantity(DIMENSIONLESS, "gain margin, a ratio (∞: the phase never crosses −180° on the grid)")
    gain_margin_db: float = quantity("dB", "20·log10 of the gain margin")
    phase_crossover_rad_s: float = quantity("rad/s", "where the phase of L crosses −180° (nan: nowhere)")
    phase_margin_deg: float = quantity("deg", "phase margin (∞: |L| never crosses 1 on the grid)")
    gain_crossover_rad_s: float = quantity("rad/s", "where |L| crosses 1 (nan: nowhere)")
    stability_margin: float = quantity(DIMENSIONLESS, "min |1 + L(jω)| over the grid")
    stability_margin_rad_s: float = quantity("rad/s", "where min |1 + L(jω)| is reached")
    open_loop_unstable_poles: int = quantity(DIMENSIONLESS, "L's own poles in the right half plane (> 0: the "
                                                            "margins alone certify nothing)")

    @classmethod
    def of(cls, margins: dict) -> "GearLoopMargins":
        """From loop_margins' dict (its omega, response and notes are left out)."""
        return cls(**{f.name: margins[f.name] for f in fields(cls)})

    def to_dict(self) -> dict:
        return {name: _finite_or_none(value) for name, value in super().to_dict().items()}

    @classmethod
    def from_dict(cls, data: dict) -> "GearLoopMargins":
        values = {}
        for f in fields(cls):
            value = data[f.name]
            if value is None:
                value = math.inf if f.name in INFINITE_WHEN_NULL else math.nan
            values[f.name] = int(value) if f.name == "open_loop_unstable_poles" else float(value)
        return cls(**values)


@dataclass
class GearsLoopMargins(Record):
    nose: GearLoopMargins = quantity(NOT_A_QUANTITY)
    left: GearLoopMargins = quantity(NOT_A_QUANTITY)
    right: GearLoopMargins = quantity(NOT_A_QUANTITY)


@dataclass
class FrequencyGrid(Record):
    min_rad_s: float = quantity("rad/s", "lowest frequency of the grid L(jω) is evaluated on")
    max_rad_s: float = quantity("rad/s", "highest frequency")
    points: int = quantity(DIMENSIONLESS, "number of log-spaced frequencies")


@dataclass
class CaseLoopMargins(Record):
    """metrics.json `loop_margins` of an active continuous case: every gear's loop broken at its
    actuator force (the other gears closed), the servo as it entered, the grid, notes."""

    linearised: bool = quantity(NOT_A_QUANTITY, "True: the loop was linearised and its margins computed")
    loop: str = quantity(NOT_A_QUANTITY, "which loop L is")
    convention: str = quantity(NOT_A_QUANTITY, "the sign convention of L")
    servo: str = quantity(NOT_A_QUANTITY, "how the servo entered the linear loop")
    valve_amplitude: PerGear = quantity("valve unit", "the describing function's amplitude per gear "
                                                             "(the record's valve peak; null: no quadratic servo)")
    frequency_grid: FrequencyGrid = quantity(NOT_A_QUANTITY)
    gears: GearsLoopMargins = quantity(NOT_A_QUANTITY)
    notes: list = quantity(NOT_A_QUANTITY, "sentences the reader must know")

    @classmethod
    def from_dict(cls, data: dict) -> "CaseLoopMargins":
        amplitude = data["valve_amplitude"]
        return cls(data["linearised"], data["loop"], data["convention"], data["servo"],
                   None if amplitude is None else PerGear.of(amplitude), FrequencyGrid.from_dict(data["frequency_grid"]),
                   GearsLoopMargins(*(GearLoopMargins.from_dict(data["gears"][g]) for g in GEARS)), list(data["notes"]))


@dataclass
class LoopNotLinearised(Record):
    """metrics.json `loop_margins` of an active case whose loop is not linearised (one short entry)."""

    linearised: bool = quantity(NOT_A_QUANTITY, "False")
    reason: str = quantity(NOT_A_QUANTITY, "why not")


def loop_margins_from_dict(data: dict):
    """The record of a metrics.json `loop_margins` entry (CaseLoopMargins or LoopNotLinearised)."""
    return (CaseLoopMargins if data.get("linearised") else LoopNotLinearised).from_dict(data)


_TYPES.update({cls.__name__: cls for cls in (GearLoopMargins, GearsLoopMargins, FrequencyGrid, CaseLoopMargins,
                                             LoopNotLinearised)})


def _typed_units() -> dict:
    out = {"windows.*." + k: u for k, u in units_of(WindowMetrics).items()}
    out.update(units_of(RecordMetrics))
    out.update(units_of(StaticState, "static."))
    out.update(units_of(ComfortSummary, "comfort."))
    out.update(units_of(Verdict, "stability."))
    out.update(units_of(CaseLoopMargins, "loop_margins."))
    return out


METRIC_UNITS = _typed_units()
"""{dotted metrics.json path (a window's name as *): unit} from the typed records."""


@lru_cache(maxsize=8192)  # a sweep asks the same paths for every case
def unit_of(path: str) -> str | None:
    """The unit of a dotted metrics.json path (`rms.bounce_acc` → "m/s²", `windows.nose.strut_p2p.left`
    → "m"), from the records' field metadata, else PATTERN_UNITS; None when it is not known. A
    list index in the path (`modes.0.frequency_hz`) matches *, and the elements of a list have the
    list's unit (`windows.nose.t.1` → "s")."""
    parts = path.split(".")
    while parts:
        candidate = ".".join(parts)
        for table in (METRIC_UNITS, PATTERN_UNITS):
            if candidate in table:
                return table[candidate]
            for pattern, unit in table.items():
                if "*" in pattern and fnmatch.fnmatchcase(candidate, pattern):
                    return unit
        if not parts[-1].isdigit():
            break
        parts.pop()
    return _by_suffix(parts[-1]) if parts else None


# A key named with its unit (`height_m`, `valve_lag_s`, `wall_s`, `sigma_m`, `frequency_hz`): the
# project's rule for keys outside the records ("Units in names").
SUFFIX_UNITS = {"_m": "m", "_s": "s", "_hz": "Hz", "_pct": "%", "_ms": "ms", "_W": "W", "_N": "N", "_h": "h",
                "_rad": "rad", "_m_s": "m/s", "_rad_s": "rad/s", "_deg": "deg", "_db": "dB"}


def _by_suffix(name: str) -> str | None:
    for suffix in sorted(SUFFIX_UNITS, key=len, reverse=True):
        if name.endswith(suffix) and len(name) > len(suffix):
            return SUFFIX_UNITS[suffix]
    return None


# The timeseries.csv columns (docs/study_format.md; CONTRACT.md's units for the required ones), by
# prefix before the gear name.
COLUMN_UNITS = {
    "t": "s", "bounce": "m", "pitch": "rad", "roll": "rad", "bounce_acc": "m/s²", "pitch_acc": "rad/s²",
    "roll_acc": "rad/s²", "ug": "m", "wheel": "m", "strut": "m", "force": "N", "strut_rate": "m/s",
    "tyre_compression": "m", "tyre_force": "N", "force_cmd": "N", "attachment_velocity": "m/s",
    "ref": "m", "valve": "valve unit", "valve_cmd": "valve unit", "pid_integral": "valve unit",
}


def column_unit(name: str) -> str | None:
    """The unit of a timeseries column (`strut_rate_left` → "m/s"); None for a column not listed."""
    if name in COLUMN_UNITS:
        return COLUMN_UNITS[name]
    for gear in GEARS:
        if name.endswith("_" + gear) and name[: -len(gear) - 1] in COLUMN_UNITS:
            return COLUMN_UNITS[name[: -len(gear) - 1]]
    return None


# Study keys a sweep or a sensitivity study varies, beyond the Table 1 symbols.
PARAMETER_UNITS = {
    "runway.speed": "m/s", "runway.seed": NOT_A_QUANTITY, "runway.sigma": "m", "runway.alpha": "1/m",
    "gear.c_sky": "N·s/m", "gear.F_max": "N", "gear.tau": "s", "gear.actuator.G": "N/(valve unit)²",
    "gear.actuator.F_max": "N", "gear.actuator.l_max": "valve unit", "gear.actuator.tau_v": "s",
    "gear.actuator.valve_sign": DIMENSIONLESS, "simulation.duration": "s", "simulation.output_dt": "s",
    "speed": "m/s", "windows": "s", "settling.band": DIMENSIONLESS,
}


def parameter_unit(key: str) -> str | None:
    """The unit of a study key a sweep varies (`aircraft.overrides.ks2` → "N/m", the Table 1
    symbol's, models.parameters) or of a sensitivity study's parameter (a symbol, a tied group such
    as `ks_main` → its members' "N/m", `speed`); None where not known (a law's gains: their unit
    depends on the law)."""
    name = key.rsplit(".", 1)[-1].split(" ")[0]  # "M (wheelbase)": the wheelbase term of M
    if key.startswith("aircraft.overrides.") or "." not in key:
        if name in SYMBOL_BY_NAME:
            return SYMBOL_BY_NAME[name].unit
        family, _, members = name.partition("_")
        if members in ("nose", "main", "all") and f"{family}1" in SYMBOL_BY_NAME:
            return SYMBOL_BY_NAME[f"{family}1"].unit
    return PARAMETER_UNITS.get(key)
