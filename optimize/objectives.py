"""What an optimiser minimises and what it must respect, over one record's outputs: each objective
metric and each constraint both as a CasADi expression of the symbolic outputs (what the NLP
differentiates) and as a NumPy value of a simulated record (what the re-simulation reports), from
one definition, so the two agree to round-off (tests/optimize/test_objectives.py).

Metrics (METRICS; SI units, each over the whole record, all samples t_0 … t_N):
    a_w_z, a_w_pitch, a_w_roll   ISO 2631-1 weighted RMS of the bounce (Wk, m/s²), pitch and roll
                                 (We, rad/s²) accelerations. The weighting is a filter whose states
                                 run inside the same Function (models.comfort.state_space), from
                                 rest, equal to models.comfort.weight_signal.
    a_v                          the seated point vibration total value √Σ(k·a_w)² over z, pitch,
                                 roll (m/s², ISO 2631-1 §8.2, factors comfort.SEATED_FACTORS).
    vdv_z                        vibration dose value of the Wk-weighted bounce (m/s^1.75).
    rms_bounce_acc, rms_pitch_acc, rms_roll_acc    unweighted RMS accelerations.
    strut_travel_rms             RMS strut deflection over the three struts (m).
    force_rms                    RMS actuator force over the three gears (N).
    power_rms                    RMS of the actuator power Σ F_g ṡ_g (W).
Peak-to-peak values are not offered: a maximum is not differentiable (a constraint on it is, by
the aggregate below).

Constraints (CONSTRAINTS), each "value ≤ limit":
    stroke         largest fraction of the strut's travel used (extension to top-out N_i/ks_i,
                   compression to bottom-out stroke − N_i/ks_i; symbolic in ks, so a strut design
                   sees its own travel); limit 1.
    tyre_contact   largest −F_tyre/(N_i + m_i g): the tyre force in units of its static load,
                   negated; limit −margin (0: the tyre never leaves the ground).
    valve          largest |valve command| / valve limit (laws with a servo valve): limit 1 keeps
                   the loop off its limit, where the hard and smooth saturations agree.
    end_offset     largest |mean offset| or |drift over the window| of a strut in the end window of
                   models.stability (m); limit 1 mm by default: an optimum that drifts or latches
                   is not an optimum.
In the NLP each is one smooth aggregate, the log-sum-exp max_ρ(v) = (1/ρ) log Σ e^{ρ v_i} over every
sample (and gear, and scenario), which bounds the true maximum from above with an error of at most
log(n)/ρ; ρ is chosen so that this error is AGGREGATE_TOLERANCE of the constraint's scale. So an
NLP point that satisfies the aggregate satisfies every sample, and is at most that tolerance
conservative. The exact maxima are what the re-simulation reports.

No simulation, no file I/O.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from activegear.models import comfort
from activegear.models.parameters import GEARS, static_loads
from activegear.models.plant import PLANT_PARAMETER_NAMES
from activegear.models.stability import END_FRACTION, MIN_END_S


@dataclass(frozen=True)
class Metric:
    doc: str
    unit: str


METRICS = {
    "a_w_z": Metric("ISO 2631-1 Wk-weighted RMS bounce acceleration", "m/s²"),
    "a_w_pitch": Metric("ISO 2631-1 We-weighted RMS pitch acceleration", "rad/s²"),
    "a_w_roll": Metric("ISO 2631-1 We-weighted RMS roll acceleration", "rad/s²"),
    "a_v": Metric("ISO 2631-1 seated point vibration total value over z, pitch, roll", "m/s²"),
    "vdv_z": Metric("vibration dose value of the Wk-weighted bounce acceleration", "m/s^1.75"),
    "rms_bounce_acc": Metric("RMS bounce acceleration (unweighted)", "m/s²"),
    "rms_pitch_acc": Metric("RMS pitch acceleration (unweighted)", "rad/s²"),
    "rms_roll_acc": Metric("RMS roll acceleration (unweighted)", "rad/s²"),
    "strut_travel_rms": Metric("RMS strut deflection over the three struts", "m"),
    "force_rms": Metric("RMS actuator force over the three gears", "N"),
    "power_rms": Metric("RMS actuator power, sum over the gears of force × strut rate", "W"),
}
CONSTRAINTS = {
    "stroke": ("largest fraction of the strut travel used", 1.0),
    "tyre_contact": ("largest negated tyre force over its static load (≤ −margin keeps contact)", 0.0),
    "valve": ("largest |valve command| over the valve limit", 1.0),
    "end_offset": ("largest end offset or drift of a strut over the end window (m)", 1e-3),
}
"""name -> (what its value is, its default limit)."""
AGGREGATE_TOLERANCE = {"stroke": 5e-3, "tyre_contact": 5e-3, "valve": 5e-3, "end_offset": 2e-5}
"""Largest amount (in the constraint's own unit) by which the NLP's aggregate may exceed the true
maximum: 0.5 % of the travel, of the static tyre load, of the valve limit; 0.02 mm of offset."""
_AXES = {"z": ("bounce_acc", "Wk"), "pitch": ("pitch_acc", "We"), "roll": ("roll_acc", "We")}
_TINY = 1e-30  # under the square root: an RMS of an identically zero signal has a finite gradient


def _row(system, y, name):
    return y[system.output_names.index(name), :]


@lru_cache(maxsize=None)
def weighting_filter(name: str, dt: float, n: int) -> ca.Function:
    """(1×n row of samples) -> (1×n weighted row): the ISO weighting `name` as filter states run by
    `mapaccum` from rest, equal to models.comfort.weight_signal."""
    a, b, c, d = comfort.state_space(name, dt)
    s, u = ca.SX.sym("s", a.shape[0]), ca.SX.sym("u")
    step = ca.Function(f"{name}_step", [s, u], [ca.DM(a) @ s + ca.DM(b) @ u, ca.DM(c) @ s + ca.DM(d) @ u])
    run = step.mapaccum(f"{name}_filter_{n}", n, [0], [0])
    x = ca.MX.sym("x", 1, n)
    _, y = run(ca.DM.zeros(a.shape[0]), x)
    return ca.Function(f"{name}_weighting_{n}", [x], [y])


def _rms(row):
    return ca.sqrt(ca.sumsqr(row) / row.numel() + _TINY)


def metric_expressions(system, y: ca.MX, dt: float, names) -> dict:
    """{metric: scalar expression} of the record y (System outputs × samples, every sample), dt the
    output step (s)."""
    out, weighted = {}, {}
    n = y.shape[1]

    def weighted_axis(axis):
        if axis not in weighted:
            column, weighting = _AXES[axis]
            weighted[axis] = weighting_filter(weighting, float(dt), n)(_row(system, y, column))
        return weighted[axis]

    for name in names:
        if name not in METRICS:
            raise KeyError(name)
        if name.startswith("a_w_"):
            out[name] = _rms(weighted_axis(name[4:]))
        elif name == "a_v":
            out[name] = ca.sqrt(sum(comfort.SEATED_FACTORS[a] ** 2 * (ca.sumsqr(weighted_axis(a)) / n) for a in _AXES)
                                + _TINY)
        elif name == "vdv_z":
            out[name] = (ca.sum2(weighted_axis("z") ** 4) * dt + _TINY) ** 0.25
        elif name.startswith("rms_"):
            out[name] = _rms(_row(system, y, name[4:]))
        elif name == "strut_travel_rms":
            out[name] = _rms(ca.horzcat(*(_row(system, y, f"strut_{g}") for g in GEARS)))
        elif name == "force_rms":
            out[name] = _rms(ca.horzcat(*(_row(system, y, f"force_{g}") for g in GEARS)))
        elif name == "power_rms":
            out[name] = _rms(sum(_row(system, y, f"force_{g}") * _row(system, y, f"strut_rate_{g}") for g in GEARS))
    return out


def metric_values(columns: dict, dt: float, names) -> dict:
    """{metric: value} of a simulated record (`columns`: name -> samples, as SimulationResult and
    CaseResult hold them), the NumPy twin of metric_expressions."""
    out, weighted = {}, {}

    def weighted_axis(axis):
        if axis not in weighted:
            column, weighting = _AXES[axis]
            weighted[axis] = comfort.weight_signal(weighting, np.asarray(columns[column], float), dt)
        return weighted[axis]

    def rms(values):
        return float(np.sqrt(np.mean(np.square(values))))

    for name in names:
        if name not in METRICS:
            raise KeyError(name)
        if name.startswith("a_w_"):
            out[name] = rms(weighted_axis(name[4:]))
        elif name == "a_v":
            out[name] = float(np.sqrt(sum(comfort.SEATED_FACTORS[a] ** 2 * np.mean(weighted_axis(a) ** 2) for a in _AXES)))
        elif name == "vdv_z":
            out[name] = float(np.sum(weighted_axis("z") ** 4) * dt) ** 0.25
        elif name.startswith("rms_"):
            out[name] = rms(columns[name[4:]])
        elif name == "strut_travel_rms":
            out[name] = rms(np.concatenate([columns[f"strut_{g}"] for g in GEARS]))
        elif name == "force_rms":
            out[name] = rms(np.concatenate([columns[f"force_{g}"] for g in GEARS]))
        elif name == "power_rms":
            out[name] = rms(sum(np.asarray(columns[f"force_{g}"]) * columns[f"strut_rate_{g}"] for g in GEARS))
    return out


# --- constraints --------------------------------------------------------------------------------

def _plant_values(system, parameters) -> dict:
    """{Table 1 symbol: entry} of a System's parameter vector (numbers or expressions)."""
    return {name: parameters[system.parameter_index(name)] for name in PLANT_PARAMETER_NAMES}


def end_window_weights(n: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(mean weights, drift weights) over n samples t_k = k·dt: w·y is the mean of y over the end
    window of models.stability and d·y its least-squares slope times the window's length (m)."""
    t = np.arange(n) * dt
    span = max(MIN_END_S, END_FRACTION * t[-1])
    window = t >= t[-1] - span - 1e-12
    centred = t[window] - t[window].mean()
    mean = np.where(window, 1.0 / window.sum(), 0.0)
    drift = np.zeros(n)
    drift[window] = centred / np.sum(centred ** 2) * (centred[-1] - centred[0])
    return mean, drift


def constraint_samples(system, y, dt: float, parameters, stroke, name: str, valve_limit=None) -> list:
    """The samples whose maximum is constraint `name`'s value, as a list of rows (CasADi or NumPy,
    as y and parameters are): y outputs × samples, `parameters` the System's parameter vector,
    `stroke` the strokes (m, nose, left, right; not in the vector), `valve_limit` the valve limits
    (valve units) for `valve`."""
    numeric = isinstance(y, np.ndarray)
    row = (lambda n: y[system.output_names.index(n)]) if numeric else (lambda n: _row(system, y, n))
    values = _plant_values(system, parameters)
    strut_load, tyre_load = static_loads(values)
    rows = []
    for i, g in enumerate(GEARS):
        if name == "stroke":
            extension = strut_load[i] / values[f"ks{i + 1}"]
            compression = stroke[i] - extension
            s = row(f"strut_{g}")
            rows += [s / extension, -s / compression]
        elif name == "tyre_contact":
            rows.append(-row(f"tyre_force_{g}") / tyre_load[i])
        elif name == "valve":
            c = row(f"valve_cmd_{g}")
            rows += [c / valve_limit[i], -c / valve_limit[i]]
        elif name == "end_offset":
            mean, drift = end_window_weights(y.shape[1], dt)
            s = row(f"strut_{g}")
            if numeric:
                m, d = float(s @ mean), float(s @ drift)
            else:
                m, d = ca.mtimes(s, ca.DM(mean)), ca.mtimes(s, ca.DM(drift))
            rows += [m, -m, d, -d]
        else:
            raise KeyError(name)
    return rows


def constraint_value(system, columns_or_y, dt, parameters, stroke, name, valve_limit=None) -> float:
    """The exact value (the maximum) of constraint `name` on a simulated record: `columns_or_y` a
    dict of columns (SimulationResult.columns) or an outputs × samples array."""
    y = columns_or_y
    if isinstance(y, dict):
        y = np.vstack([np.asarray(y[n], float) for n in system.output_names])
    rows = constraint_samples(system, y, dt, np.asarray(parameters, float), stroke, name, valve_limit)
    return float(max(np.max(np.atleast_1d(r)) for r in rows))


def aggregate(rows: list, tolerance: float) -> ca.MX:
    """Smooth upper bound of the maximum of every entry of `rows` (list of CasADi rows or scalars):
    log-sum-exp with ρ = log(n)/tolerance, so max ≤ aggregate ≤ max + tolerance. Shifted by the
    (non-differentiated) maximum for range, which does not change its value or gradient."""
    v = ca.horzcat(*[ca.reshape(r, 1, -1) for r in rows])
    n = v.numel()
    rho = max(np.log(n), np.log(2.0)) / tolerance
    shift = ca.mmax(v)
    return shift + ca.log(ca.sum2(ca.exp(rho * (v - shift)))) / rho
