"""Typed records (models/records.py): every field has a unit, the units agree with the columns they
are computed from and with CONTRACT.md, and `to_dict()` is the JSON content the dict functions gave
before the records existed.

The oracle for "the JSON is unchanged" is the pre-record implementation of models.metrics'
window and record metrics and of activegear.sweep_cases.row, copied below verbatim from the commit
before the change: the same NumPy reductions in the same order, so the values are compared for
equality (the same computation is the claim) and the key order as lists.
"""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from activegear.models import metrics as M
from activegear.models import records as R
from activegear.models.parameters import GEARS
from activegear.models.simulation import SimulationResult

# ------------------------------------------------------------------------------------------------
# the pre-record implementation (models/metrics.py and activegear/sweep_cases.py at 0f286da)


def _old_window_metrics_stack(stack, windows, event_starts=None, settling_signal="bounce_acc", band=M.SETTLING_BAND):
    event_starts = event_starts or {}
    last_end = max(end for _, end in windows.values())
    per_window = {}
    for name, (start, end) in windows.items():
        mask = stack.window(start, end, closed=(end == last_end))
        t = stack.t[mask]
        p2p = {column: M.peak_to_peak_rows(stack[column][:, mask])
               for column in ("bounce_acc", "bounce", "pitch_acc", "roll_acc", "pitch", "roll")}
        struts = {g: M.peak_to_peak_rows(stack[f"strut_{g}"][:, mask]) for g in GEARS}
        wheels = {g: M.peak_to_peak_rows(stack[f"wheel_{g}"][:, mask]) for g in GEARS}
        event = event_starts.get(name, start)
        settle = M.settling_times(t, stack[settling_signal][:, mask], event, band)
        per_window[name] = (start, end, p2p, struts, wheels, event, settle)
    out = []
    for k in range(len(stack)):
        case = {}
        for name, (start, end, p2p, struts, wheels, event, settle) in per_window.items():
            entry = {"t": [float(start), float(end)]}
            for column, values in p2p.items():
                entry[f"{column}_p2p"] = float(values[k])
            entry["strut_p2p"] = {g: float(v[k]) for g, v in struts.items()}
            entry["wheel_p2p"] = {g: float(v[k]) for g, v in wheels.items()}
            entry["settling_time"] = settle[k]
            entry["settling"] = {"signal": settling_signal, "band": band, "from_s": float(event)}
            case[name] = entry
        out.append(case)
    return out


def _old_record_metrics_stack(stack):
    rms_of = {c: M.rms_rows(stack[c]) for c in ("bounce_acc", "pitch_acc", "roll_acc")}
    means = {c: np.mean(stack[c], axis=-1) for c in M.DISPLACEMENTS_ABOUT_MEAN}
    rms_of.update({c: M.rms_rows(stack[c] - means[c][:, None]) for c in M.DISPLACEMENTS_ABOUT_MEAN})
    strut_rms = {g: M.rms_rows(stack[f"strut_{g}"]) for g in GEARS}
    tyre_min = {g: np.min(stack[f"tyre_force_{g}"], axis=-1) for g in GEARS}
    strut_max = {g: np.max(np.abs(stack[f"strut_{g}"]), axis=-1) for g in GEARS}
    force_max = {g: np.max(np.abs(stack[f"force_{g}"]), axis=-1) for g in GEARS}
    bounce_max = np.max(np.abs(stack["bounce_acc"]), axis=-1)
    power = {g: M.power_summary_rows(stack[f"force_{g}"], stack[f"strut_rate_{g}"]) for g in GEARS}
    out = []
    for k in range(len(stack)):
        out.append({
            "rms": {**{c: float(v[k]) for c, v in rms_of.items()},
                    "strut": {g: float(v[k]) for g, v in strut_rms.items()}},
            "mean": {c: float(v[k]) for c, v in means.items()},
            "peaks": {
                "tyre_force_min": {g: float(v[k]) for g, v in tyre_min.items()},
                "strut_abs_max": {g: float(v[k]) for g, v in strut_max.items()},
                "force_abs_max": {g: float(v[k]) for g, v in force_max.items()},
                "bounce_acc_abs_max": float(bounce_max[k]),
            },
            "lift_off": {g: bool(v[k] <= 0.0) for g, v in tyre_min.items()},
            "actuator_power_W": {g: {name: float(v[k]) for name, v in p.items()} for g, p in power.items()},
        })
    return out


def _old_derived(metrics):
    from activegear.sweep_cases import metric_value

    if not metrics:
        return {"stroke_used_max": None, "tyre_unloading_max": None, "accepted": False, "verdict": ""}
    used = metric_value(metrics, "stability.stroke_used") or {}
    static = metric_value(metrics, "static.tyre_load") or {}
    minimum = metric_value(metrics, "peaks.tyre_force_min") or {}
    drops = [1.0 - minimum[g] / static[g] for g in static if g in minimum and static[g]]
    verdict = metric_value(metrics, "stability") or {}
    reasons = list(verdict.get("reasons") or [])
    lifted = [g for g, v in (metric_value(metrics, "lift_off") or {}).items() if v]
    if lifted:
        reasons.append(f"lift-off: the {', '.join(lifted)} tyre(s) lose contact")
    return {"stroke_used_max": max(used.values()) if used else None,
            "tyre_unloading_max": max(drops) if drops else None,
            "accepted": bool(verdict.get("accepted", False)) and not lifted, "verdict": "; ".join(reasons)}


def _old_row(index, key, parameters, outcome, metric_paths):
    from activegear import sweep_cases as S

    out = {"case": index, "key": key}
    out.update({k: v for k, v in parameters.items()})
    out["status"], out["reason"] = outcome["status"], outcome["reason"]
    metrics = outcome["metrics"]
    for path in metric_paths:
        out.update(S.flatten(path, S.metric_value(metrics, path)))
    out.update(_old_derived(metrics))
    return out


# ------------------------------------------------------------------------------------------------

COLUMNS = ("ug", "wheel", "strut", "force", "strut_rate", "tyre_compression", "tyre_force")


def synthetic(seed: int, n: int = 601, lift_off: bool = False) -> SimulationResult:
    """A record with every column the metrics read: random smooth signals on 0 … 3 s."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 3.0, n)
    columns = {}
    for name in ("bounce", "pitch", "roll", "bounce_acc", "pitch_acc", "roll_acc"):
        a, f, phase = rng.uniform(0.1, 1.0), rng.uniform(0.5, 5.0), rng.uniform(0, 2 * np.pi)
        columns[name] = a * np.sin(2 * np.pi * f * t + phase) * np.exp(-t)
    for prefix in COLUMNS:
        for g in GEARS:
            columns[f"{prefix}_{g}"] = rng.normal(size=n).cumsum() * 1e-3
    for g in GEARS:
        columns[f"tyre_force_{g}"] = 5e4 + 1e3 * rng.normal(size=n) - (6e4 if lift_off and g == "left" else 0.0)
    return SimulationResult(t, columns, {"integrator": "synthetic"})


WINDOWS = {"nose": (0.0, 1.0), "right": (1.0, 2.0), "left": (2.0, 3.0)}


def test_window_and_record_to_dict_are_the_dicts_of_before_the_records():
    stack = M.RecordStack([synthetic(1), synthetic(2, lift_off=True), synthetic(3)])
    events = {"right": 1.2}
    old_w = _old_window_metrics_stack(stack, WINDOWS, events)
    new_w = [{n: w.to_dict() for n, w in case.items()} for case in M.window_records_stack(stack, WINDOWS, events)]
    # same keys in the same order (json.dumps keeps the order) and the same numbers (same computation)
    assert [json.dumps(c) for c in new_w] == [json.dumps(c) for c in old_w]
    assert M.window_metrics_stack(stack, WINDOWS, events) == old_w
    old_r = _old_record_metrics_stack(stack)
    new_r = [r.to_dict() for r in M.record_records_stack(stack)]
    assert [json.dumps(c) for c in new_r] == [json.dumps(c) for c in old_r]
    assert new_r[1]["lift_off"] == {"nose": False, "left": True, "right": False}


def test_sweep_row_to_dict_is_the_row_of_before():
    from activegear import sweep_cases as S

    metrics = {"rms": {"bounce_acc": 0.3, "strut": {"nose": 1e-3, "left": 2e-3, "right": 3e-3}},
               "stability": {"accepted": True, "reasons": [], "stroke_used": {"nose": 0.1, "left": 0.2, "right": 0.3}},
               "static": {"tyre_load": {"nose": 4e4, "left": 8e4, "right": 8e4}},
               "peaks": {"tyre_force_min": {"nose": 3e4, "left": 6e4, "right": 7e4}},
               "lift_off": {"nose": False, "left": False, "right": False}}
    paths = ["rms.bounce_acc", "rms.strut", "stability.stroke_used"]
    rejected = {**metrics, "lift_off": {"nose": False, "left": True, "right": False},
                "stability": {"accepted": False, "reasons": ["over-stroke: the nose strut uses 120 % of its travel"],
                              "stroke_used": {"nose": 1.2, "left": 0.2, "right": 0.3}}}
    for outcome in ({"status": "ok", "reason": "", "metrics": metrics},
                    {"status": "ok", "reason": "", "metrics": rejected},
                    {"status": "failed", "reason": "diverged at 1.2 s", "metrics": None}):
        params = {"aircraft.overrides.ks2": 4.0e5, "runway.speed": 30.0}
        old, new = _old_row(3, "abc", params, outcome, paths), S.row(3, "abc", params, outcome, paths)
        assert list(new.items()) == list(old.items())
    units = S.row_record(3, "abc", params, {"status": "ok", "reason": "", "metrics": metrics}, paths).units()
    assert units["aircraft.overrides.ks2"] == "N/m" and units["runway.speed"] == "m/s"
    assert units["rms.strut.left"] == "m" and units["stroke_used_max"] == "1" and units["accepted"] == ""


RECORDS = (R.WindowMetrics, R.RecordMetrics, R.RmsMetrics, R.MeanMetrics, R.PeakMetrics, R.PowerSummary,
           R.GearPower, R.StaticState, R.Verdict, R.BounceAndStruts, R.BounceAndStrutRates, R.StrokeUse,
           R.GearStroke, R.SettlingRule, R.SweepRow, R.ComfortAxis, R.RotationalComfortAxis, R.ComfortAxes,
           R.ComfortTotal, R.ComfortLimits, R.ThirdOctave, R.ComfortSummary)


@pytest.mark.parametrize("cls", RECORDS, ids=lambda c: c.__name__)
def test_every_field_states_its_unit(cls):
    missing = [f.name for f in dataclasses.fields(cls) if "unit" not in f.metadata]
    assert not missing, f"{cls.__name__}: fields without a unit: {missing}"


def test_units_agree_with_the_columns_they_are_computed_from():
    """A p2p, RMS, mean or peak of a column has the column's unit: two tables, one rule."""
    for name, unit in R.units_of(R.WindowMetrics).items():
        column = name.split(".")[0].removesuffix("_p2p")
        if name.endswith(tuple(GEARS)) and column in ("strut", "wheel"):
            assert unit == R.column_unit(f"{column}_{name.split('.')[-1]}"), name
        elif name.endswith("_p2p"):
            assert unit == R.column_unit(column), name
    for name, unit in R.units_of(R.RmsMetrics).items():
        assert unit == R.column_unit(name.replace(".", "_")), name
    for name, unit in R.units_of(R.MeanMetrics).items():
        assert unit == R.column_unit(name), name
    peaks = R.units_of(R.PeakMetrics)
    for g in GEARS:
        assert peaks[f"tyre_force_min.{g}"] == R.column_unit(f"tyre_force_{g}")
        assert peaks[f"strut_abs_max.{g}"] == R.column_unit(f"strut_{g}")
        assert peaks[f"force_abs_max.{g}"] == R.column_unit(f"force_{g}")
    # P = F·ṡ: N × m/s = W
    assert (R.column_unit("force_nose"), R.column_unit("strut_rate_nose")) == ("N", "m/s")
    assert set(R.units_of(R.PowerSummary).values()) == {"W"}


# CONTRACT.md, "timeseries.csv", transcribed: s; m (ug_*, bounce, wheel_*, strut_*); rad (pitch,
# roll); m/s² (bounce_acc); rad/s² (pitch_acc, roll_acc); N (force_*)
CONTRACT_UNITS = {"t": "s", "bounce": "m", "pitch": "rad", "roll": "rad", "bounce_acc": "m/s²",
                  "pitch_acc": "rad/s²", "roll_acc": "rad/s²",
                  **{f"{p}_{g}": u for p, u in (("ug", "m"), ("wheel", "m"), ("strut", "m"), ("force", "N"))
                     for g in GEARS}}


def test_column_units_are_the_contracts():
    from activegear.formats import TIMESERIES_COLUMNS

    assert set(TIMESERIES_COLUMNS) == set(CONTRACT_UNITS)
    assert {c: R.column_unit(c) for c in TIMESERIES_COLUMNS} == CONTRACT_UNITS
    assert R.column_unit("no_such_column") is None


@pytest.mark.parametrize("path, unit", [
    ("rms.bounce_acc", "m/s²"), ("rms.strut.left", "m"), ("windows.right.pitch_acc_p2p", "rad/s²"),
    ("windows.nose.t.1", "s"), ("windows.left.settling.from_s", "s"), ("peaks.tyre_force_min.nose", "N"),
    ("actuator_power_W.left.mean", "W"), ("static.strut_load.right", "N"), ("stability.spectral_abscissa", "1/s"),
    ("stability.end_offset.strut.nose", "m"), ("stability.drift_rate.bounce", "m/s"),
    ("stability.stroke.left.compression_travel", "m"), ("stability.stroke_used.nose", "1"),
    ("stability.linearised.eigenvalues.3.1", "1/s"), ("comfort.axes.pitch.a_w", "rad/s²"),
    ("comfort.axes.pitch.k_a_w", "m/s²"), ("comfort.axes.z.vdv", "m/s^1.75"), ("comfort.total.a_v", "m/s²"),
    ("modes.4.frequency_hz", "Hz"), ("solver.wall_s", "s"), ("runway.bumps.0.height_m", "m"),
    ("gear.servo_gain.nose", "N/(valve unit)²"), ("no.such.metric", None),
])
def test_unit_of_paths(path, unit):
    assert R.unit_of(path) == unit


@pytest.mark.parametrize("key, unit", [
    ("aircraft.overrides.ks2", "N/m"), ("aircraft.overrides.M", "kg"), ("ks_main", "N/m"), ("cs_nose", "N·s/m"),
    ("M (wheelbase)", "kg"), ("runway.speed", "m/s"), ("speed", "m/s"), ("gear.gains.nose.kp", None),
])
def test_parameter_units(key, unit):
    assert R.parameter_unit(key) == unit


def test_per_gear_and_static_state():
    assert R.PerGear.of({"right": 3, "nose": 1, "left": 2}).to_dict() == {"nose": 1, "left": 2, "right": 3}
    static = {"strut_load": [1.0, 2.0, 3.0], "strut_compression": [0.1, 0.2, 0.3], "tyre_load": [4.0, 5.0, 6.0],
              "tyre_deflection": [0.01, 0.02, 0.03]}
    assert R.StaticState.of(static).to_dict() == {k: dict(zip(GEARS, v)) for k, v in static.items()}
