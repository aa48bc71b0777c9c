"""Figures of merit computed from a SimulationResult: peak-to-peak per window, RMS over the record,
settling time, peaks (docs/model.md §9). Pure NumPy on the results object: no simulation, no I/O.

Every metric is computed on a `RecordStack` — K records on one time grid, each column a (K, N)
array — along the last axis, one NumPy pass per column for all K records; the one-record functions
(`window_metrics`, `record_metrics`) are the stack of one. So a sweep that computes its cases'
metrics in batch (activegear.kinds.sweep) gets, per case, the numbers a single run gets: each
reduction runs row by row over contiguous memory, the same arithmetic whatever K (tested to the
bit in tests/models/test_metric_stacks.py). The numbers are built as the typed records of
models.records (`window_records_stack`, `record_records_stack`: each field with its unit); the
dict functions give their `to_dict()`, what metrics.json holds.
"""
from __future__ import annotations

import numpy as np

from .parameters import GEARS  # noqa: F401  (re-exported: per-gear metrics are keyed by it)
from .records import (GearPower, MeanMetrics, PeakMetrics, PerGear, PowerSummary, RecordMetrics, RmsMetrics,
                      SettlingRule, WindowMetrics)
from .simulation import SimulationResult

PAPER_WINDOWS = {"nose": (0.0, 2.6), "right": (2.6, 5.0), "left": (5.0, 10.0)}
SETTLING_BAND = 0.02  # fraction of the window's peak-to-peak (docs/model.md §9)


class RecordStack:
    """K SimulationResults on one time grid, read column by column as (K, N) arrays (stacked once
    per column, on first use). `t` is the shared grid (s); `results` the records, in order."""

    def __init__(self, results: list):
        if not results:
            raise ValueError("a RecordStack needs at least one record")
        t = results[0].t
        for r in results[1:]:
            if r.t.shape != t.shape or not np.array_equal(r.t, t):
                raise ValueError("the records of a RecordStack must share one time grid")
        self.t, self.results, self._columns = t, list(results), {}

    def __len__(self) -> int:
        return len(self.results)

    def __contains__(self, name: str) -> bool:
        return all(name in r.columns for r in self.results)

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._columns:
            self._columns[name] = np.stack([np.asarray(r[name], dtype=float) for r in self.results])
        return self._columns[name]

    def window(self, start: float, end: float, closed: bool = False) -> slice:
        """The samples of start ≤ t < end (≤ end if closed) as a slice (a view, no copy): the grid
        is increasing, so SimulationResult.window's mask is one contiguous run."""
        found = np.flatnonzero(self.results[0].window(start, end, closed))
        return slice(int(found[0]), int(found[-1]) + 1) if found.size else slice(0, 0)


def stack_of(result_or_stack) -> RecordStack:
    return result_or_stack if isinstance(result_or_stack, RecordStack) else RecordStack([result_or_stack])


def peak_to_peak_rows(values: np.ndarray) -> np.ndarray:
    """max − min along the last axis (NaN for an empty axis)."""
    if values.shape[-1] == 0:
        return np.full(values.shape[:-1], np.nan)
    return np.max(values, axis=-1) - np.min(values, axis=-1)


def rms_rows(values: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(np.square(values), axis=-1))


def peak_to_peak(values: np.ndarray) -> float:
    return float(np.max(values) - np.min(values)) if values.size else float("nan")


def rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def settling_time(t: np.ndarray, y: np.ndarray, start: float, band: float = SETTLING_BAND) -> float | None:
    """Time (s) from `start` until |y − y_final| stays within band·(max − min of y), where y_final is
    y's last value (docs/model.md §9). t, y cover one window. None if y never leaves the band after start
    (nothing to settle) — 0 would claim an instant settling the data do not show."""
    y_final = y[-1]
    tolerance = band * peak_to_peak(y)
    if tolerance == 0.0:
        return None
    outside = np.nonzero((np.abs(y - y_final) > tolerance) & (t >= start))[0]
    if outside.size == 0:
        return None
    last = outside[-1]
    if last + 1 >= t.size:
        return float(t[-1] - start)  # still outside at the window's end: not settled within it
    return float(t[last + 1] - start)



def settling_times(t: np.ndarray, y: np.ndarray, start: float, band: float = SETTLING_BAND) -> list:
    """`settling_time` of each row of y (K × len(t)), in one pass: the same rule, row by row."""
    y_final = y[:, -1:]
    tolerance = band * peak_to_peak_rows(y)
    outside = (np.abs(y - y_final) > tolerance[:, None]) & (t >= start)[None, :]
    any_outside = outside.any(axis=1)
    last = t.size - 1 - np.argmax(outside[:, ::-1], axis=1)
    out = []
    for k in range(y.shape[0]):
        if tolerance[k] == 0.0 or not any_outside[k]:
            out.append(None)
        elif last[k] + 1 >= t.size:
            out.append(float(t[-1] - start))  # still outside at the window's end: not settled within it
        else:
            out.append(float(t[last[k] + 1] - start))
    return out


def window_metrics(result, windows: dict, event_starts: dict | None = None,
                   settling_signal: str = "bounce_acc", band: float = SETTLING_BAND) -> dict:
    """Per window: peak-to-peak of bounce, pitch/roll accelerations and strut deflections, and the
    settling time of `settling_signal` measured from the window's event (bump) start, else its start.
    The last window (by end time) is closed so that the final sample belongs to it."""
    return window_metrics_stack(stack_of(result), windows, event_starts, settling_signal, band)[0]


def window_metrics_stack(stack: RecordStack, windows: dict, event_starts: dict | None = None,
                         settling_signal: str = "bounce_acc", band: float = SETTLING_BAND) -> list[dict]:
    """`window_metrics` of each record of the stack (a list, in its order): `window_records_stack`
    as metrics.json holds it."""
    return [{name: w.to_dict() for name, w in case.items()}
            for case in window_records_stack(stack, windows, event_starts, settling_signal, band)]


def window_records_stack(stack: RecordStack, windows: dict, event_starts: dict | None = None,
                         settling_signal: str = "bounce_acc", band: float = SETTLING_BAND) -> list[dict]:
    """Per record of the stack, {window name: models.records.WindowMetrics} (the typed window
    metrics, each field with its unit)."""
    event_starts = event_starts or {}
    last_end = max(end for _, end in windows.values())
    per_window = {}
    for name, (start, end) in windows.items():
        mask = stack.window(start, end, closed=(end == last_end))
        t = stack.t[mask]
        p2p = {column: peak_to_peak_rows(stack[column][:, mask])
               for column in ("bounce_acc", "bounce", "pitch_acc", "roll_acc", "pitch", "roll")}
        struts = [peak_to_peak_rows(stack[f"strut_{g}"][:, mask]) for g in GEARS]
        wheels = [peak_to_peak_rows(stack[f"wheel_{g}"][:, mask]) for g in GEARS]
        event = event_starts.get(name, start)
        settle = settling_times(t, stack[settling_signal][:, mask], event, band)
        per_window[name] = (start, end, p2p, struts, wheels, event, settle)
    out = []
    for k in range(len(stack)):
        case = {}
        for name, (start, end, p2p, struts, wheels, event, settle) in per_window.items():
            case[name] = WindowMetrics(
                t=[float(start), float(end)], **{f"{column}_p2p": float(v[k]) for column, v in p2p.items()},
                strut_p2p=PerGear(*(float(v[k]) for v in struts)), wheel_p2p=PerGear(*(float(v[k]) for v in wheels)),
                settling_time=settle[k], settling=SettlingRule(settling_signal, band, float(event)))
        out.append(case)
    return out


# Body displacements: their RMS is taken about the record's mean. On a random runway the aircraft
# rides the profile's mean elevation over the record (a datum: seed 1 of the class-E runway sits
# 29 mm low), which is not a vibration. Accelerations and strut deflections are plain RMS: both
# have zero mean about equilibrium, and a non-zero mean is a drift that the stability verdict
# (models.stability) reports.
DISPLACEMENTS_ABOUT_MEAN = ("bounce", "pitch", "roll")


def rms_about_mean(values: np.ndarray) -> float:
    return rms(np.asarray(values) - np.mean(values))


def record_metrics(result) -> dict:
    """RMS over the whole record (displacements about their mean, `mean` gives it) and the peaks
    the report and limits need."""
    return record_metrics_stack(stack_of(result))[0]


def record_metrics_stack(stack: RecordStack) -> list[dict]:
    """`record_metrics` of each record of the stack (a list, in its order): `record_records_stack`
    as metrics.json holds it."""
    return [r.to_dict() for r in record_records_stack(stack)]


def record_records_stack(stack: RecordStack) -> list[RecordMetrics]:
    """Per record of the stack, its models.records.RecordMetrics (RMS, means, peaks, lift-off,
    actuator power; each field with its unit)."""
    rms_of = {c: rms_rows(stack[c]) for c in ("bounce_acc", "pitch_acc", "roll_acc")}
    means = {c: np.mean(stack[c], axis=-1) for c in DISPLACEMENTS_ABOUT_MEAN}
    rms_of.update({c: rms_rows(stack[c] - means[c][:, None]) for c in DISPLACEMENTS_ABOUT_MEAN})
    strut_rms = [rms_rows(stack[f"strut_{g}"]) for g in GEARS]
    tyre_min = [np.min(stack[f"tyre_force_{g}"], axis=-1) for g in GEARS]
    strut_max = [np.max(np.abs(stack[f"strut_{g}"]), axis=-1) for g in GEARS]
    force_max = [np.max(np.abs(stack[f"force_{g}"]), axis=-1) for g in GEARS]
    bounce_max = np.max(np.abs(stack["bounce_acc"]), axis=-1)
    power = [power_summary_rows(stack[f"force_{g}"], stack[f"strut_rate_{g}"]) for g in GEARS]

    def gears(vectors, k, kind=float):
        return PerGear(*(kind(v[k]) for v in vectors))

    out = []
    for k in range(len(stack)):
        out.append(RecordMetrics(
            rms=RmsMetrics(**{c: float(v[k]) for c, v in rms_of.items()}, strut=gears(strut_rms, k)),
            mean=MeanMetrics(**{c: float(v[k]) for c, v in means.items()}),
            peaks=PeakMetrics(tyre_force_min=gears(tyre_min, k), strut_abs_max=gears(strut_max, k),
                              force_abs_max=gears(force_max, k), bounce_acc_abs_max=float(bounce_max[k])),
            lift_off=PerGear(*(bool(v[k] <= 0.0) for v in tyre_min)),
            actuator_power_W=GearPower(*(PowerSummary(**{name: float(v[k]) for name, v in p.items()})
                                         for p in power))))
    return out


def power_summary(force, strut_rate) -> dict:
    """The actuator's mechanical power P = F·ṡ (W; F + extends the strut, ṡ + extending: P > 0 when
    the actuator does work on the strut): RMS, peak |P| and mean (the net work per second)."""
    return {name: float(v) for name, v in power_summary_rows(np.asarray(force, float),
                                                             np.asarray(strut_rate, float)).items()}


def power_summary_rows(force: np.ndarray, strut_rate: np.ndarray) -> dict:
    """`power_summary` along the last axis: {rms, peak, mean} arrays."""
    power = force * strut_rate
    return {"rms": rms_rows(power), "peak": np.max(np.abs(power), axis=-1), "mean": np.mean(power, axis=-1)}
