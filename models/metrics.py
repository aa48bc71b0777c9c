"""Figures of merit computed from a SimulationResult: peak-to-peak per window, RMS over the record,
settling time, peaks (docs/model.md §9). Pure NumPy on the results object: no simulation, no I/O.
"""
from __future__ import annotations

import numpy as np

from .parameters import GEARS  # noqa: F401  (re-exported: per-gear metrics are keyed by it)
from .simulation import SimulationResult

PAPER_WINDOWS = {"nose": (0.0, 2.6), "right": (2.6, 5.0), "left": (5.0, 10.0)}
SETTLING_BAND = 0.02  # fraction of the window's peak-to-peak (docs/model.md §9)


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


def window_metrics(result: SimulationResult, windows: dict, event_starts: dict | None = None,
                   settling_signal: str = "bounce_acc", band: float = SETTLING_BAND) -> dict:
    """Per window: peak-to-peak of bounce, pitch/roll accelerations and strut deflections, and the
    settling time of `settling_signal` measured from the window's event (bump) start, else its start.
    The last window (by end time) is closed so that the final sample belongs to it."""
    event_starts = event_starts or {}
    last_end = max(end for _, end in windows.values())
    out = {}
    for name, (start, end) in windows.items():
        mask = result.window(start, end, closed=(end == last_end))
        t = result.t[mask]
        entry = {"t": [float(start), float(end)]}
        for column in ("bounce_acc", "bounce", "pitch_acc", "roll_acc", "pitch", "roll"):
            entry[f"{column}_p2p"] = peak_to_peak(result[column][mask])
        entry["strut_p2p"] = {g: peak_to_peak(result[f"strut_{g}"][mask]) for g in GEARS}
        entry["wheel_p2p"] = {g: peak_to_peak(result[f"wheel_{g}"][mask]) for g in GEARS}
        event = event_starts.get(name, start)
        entry["settling_time"] = settling_time(t, result[settling_signal][mask], event, band)
        entry["settling"] = {"signal": settling_signal, "band": band, "from_s": float(event)}
        out[name] = entry
    return out


# Body displacements: their RMS is taken about the record's mean. On a random runway the aircraft
# rides the profile's mean elevation over the record (a datum: seed 1 of the class-E runway sits
# 29 mm low), which is not a vibration. Accelerations and strut deflections are plain RMS: both
# have zero mean about equilibrium, and a non-zero mean is a drift that the stability verdict
# (models.stability) reports.
DISPLACEMENTS_ABOUT_MEAN = ("bounce", "pitch", "roll")


def rms_about_mean(values: np.ndarray) -> float:
    return rms(np.asarray(values) - np.mean(values))


def record_metrics(result: SimulationResult) -> dict:
    """RMS over the whole record (displacements about their mean, `mean` gives it) and the peaks
    the report and limits need."""
    return {
        "rms": {
            **{c: rms(result[c]) for c in ("bounce_acc", "pitch_acc", "roll_acc")},
            **{c: rms_about_mean(result[c]) for c in DISPLACEMENTS_ABOUT_MEAN},
            "strut": {g: rms(result[f"strut_{g}"]) for g in GEARS},
        },
        "mean": {c: float(np.mean(result[c])) for c in DISPLACEMENTS_ABOUT_MEAN},
        "peaks": {
            "tyre_force_min": {g: float(np.min(result[f"tyre_force_{g}"])) for g in GEARS},
            "strut_abs_max": {g: float(np.max(np.abs(result[f"strut_{g}"]))) for g in GEARS},
            "force_abs_max": {g: float(np.max(np.abs(result[f"force_{g}"]))) for g in GEARS},
            "bounce_acc_abs_max": float(np.max(np.abs(result["bounce_acc"]))),
        },
        "lift_off": {g: bool(np.min(result[f"tyre_force_{g}"]) <= 0.0) for g in GEARS},
        "actuator_power_W": {g: power_summary(result[f"force_{g}"], result[f"strut_rate_{g}"]) for g in GEARS},
    }


def power_summary(force, strut_rate) -> dict:
    """The actuator's mechanical power P = F·ṡ (W; F + extends the strut, ṡ + extending: P > 0 when
    the actuator does work on the strut): RMS, peak |P| and mean (the net work per second)."""
    power = np.asarray(force, float) * np.asarray(strut_rate, float)
    return {"rms": rms(power), "peak": float(np.max(np.abs(power))), "mean": float(np.mean(power))}
