"""optimize.objectives against independent oracles: each CasADi metric against its NumPy twin on a
simulated record, each constraint's log-sum-exp aggregate against the exact maximum and its stated
error bound, and the PID's smooth valve limit against the hard clip and its closed form."""
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import activegear
from activegear.models.controllers.pid import SMOOTH_SATURATION, pid_system, smooth_twin
from activegear.models.parameters import static_loads
from activegear.models.stability import END_FRACTION, MIN_END_S
from activegear.models.simulation import simulate
from activegear.optimize.objectives import (AGGREGATE_TOLERANCE, CONSTRAINTS, METRICS, aggregate, constraint_samples,
                                            constraint_value, end_window_weights, metric_expressions, metric_values)

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "studies" / "optimize_pid_right_bump.yaml"
GEARS = ("nose", "left", "right")


@pytest.fixture(scope="module")
def record():
    """A 1-s PID record (CVODES, ≈ 0.3 s): a 60 mm bump under the right main gear, large enough that
    the right valve sits on its limit (valve_cmd_right peaks at ≈ 1.5 × the limit), so every metric
    and constraint sees a non-trivial signal (roll and pitch included)."""
    study = activegear.load(STUDY, overrides={
        "simulation.duration": 1.0, "windows.right": [0.0, 1.0],
        "runway.bumps": [{"gear": "right", "height": 0.06, "start": 0.1, "duration": 0.5}]})
    gear = study.built["gear"]
    result = simulate(gear.system, gear.signal(study.runway), gear.parameters, study.grid, "cvodes")
    stroke = np.array([study.parameters.values[f"stroke{i}"] for i in (1, 2, 3)])
    y = np.vstack([result.columns[n] for n in gear.system.output_names])
    return gear, result, y, study.grid.output_dt, stroke


def test_every_metric_expression_equals_its_numpy_twin(record):
    """Each METRICS entry as the NLP builds it (CasADi, the ISO weightings as mapaccum-ed filter
    states) evaluated on the record's outputs equals metric_values (NumPy, comfort.weight_signal's
    biquad cascade) to 1e-10 relative. Catches: a wrong column or axis factor, a mean over n−1 or
    over one strut instead of three, vdv without dt or the wrong power, a weighting filter started
    from a non-zero state or with the wrong method (a 'bilinear' filter differs by ~1e-3), a
    mis-assembled state-space cascade (comfort.state_space)."""
    gear, result, y, dt, _ = record
    names = list(METRICS)
    sym = ca.MX.sym("y", *y.shape)
    expressions = metric_expressions(gear.system, sym, dt, names)
    assert set(expressions) == set(METRICS)
    f = ca.Function("metrics", [sym], [ca.vertcat(*(expressions[n] for n in names))])
    got = np.array(f(y)).ravel()
    expected = metric_values(result.columns, dt, names)
    for name, value in zip(names, got):
        assert expected[name] > 0, name  # a zero metric would make the comparison vacuous
        assert value == pytest.approx(expected[name], rel=1e-10, abs=0), name


def test_metrics_reject_unknown_names(record):
    gear, result, y, dt, _ = record
    with pytest.raises(KeyError):
        metric_expressions(gear.system, ca.MX.sym("y", *y.shape), dt, ["a_w_yaw"])
    with pytest.raises(KeyError):
        metric_values(result.columns, dt, ["a_w_yaw"])


@pytest.mark.parametrize("name", list(CONSTRAINTS))
def test_aggregate_bounds_the_exact_maximum_within_its_tolerance(record, name):
    """The NLP's aggregate of constraint `name` (log-sum-exp over the symbolic samples, parameters
    symbolic as in the NLP) evaluated on the record satisfies max ≤ aggregate ≤ max +
    AGGREGATE_TOLERANCE, with max = constraint_value (NumPy, the exact maximum). Catches: ρ too small
    (e.g. 1/tol instead of log(n)/tol: the error can reach log(n)·tol), a shift that is not the
    maximum (overflow or a wrong value), a CasADi row that is not the NumPy row (sign, a missing
    gear or side)."""
    gear, result, y, dt, stroke = record
    system = gear.system
    valve = np.asarray(gear.parameters)[system.parameter_indices([f"valve_stroke_limit_{g}" for g in GEARS])]
    exact = constraint_value(system, result.columns, dt, gear.parameters, stroke, name, valve)
    ys, ps = ca.MX.sym("y", *y.shape), ca.MX.sym("p", system.n_parameters)
    rows = constraint_samples(system, ys, dt, ps, stroke, name, valve)
    smooth = float(ca.Function("agg", [ys, ps], [aggregate(rows, AGGREGATE_TOLERANCE[name])])(y, gear.parameters))
    # smooth ≥ CasADi's own maximum exactly (shift + log(Σ) / ρ, Σ ≥ 1: the shifted maximum gives e⁰);
    # that maximum is of rows CasADi computes, not NumPy's: the two differ by `slack` (round-off).
    slack = rows_roundoff(system, y, dt, constraint_samples(system, y, dt, np.asarray(gear.parameters), stroke, name,
                                                            valve), name)
    assert exact - slack <= smooth <= exact + AGGREGATE_TOLERANCE[name] + slack
    # The symbolic rows are the NumPy rows (the same maximum, not just a bound that happens to hold).
    symbolic_max = float(ca.Function("mx", [ys, ps], [ca.mmax(ca.horzcat(*[ca.reshape(r, 1, -1) for r in rows]))])(
        y, gear.parameters))
    assert symbolic_max == pytest.approx(exact, rel=0, abs=slack)


def rows_roundoff(system, y, dt, rows, name):
    """A bound on |NumPy row − CasADi row| for constraint_samples' rows of `name` (NumPy `rows`).
    end_offset: each row is a dot product of a strut over the n samples with the end window's mean
    or drift weights (NumPy's BLAS order, CasADi's mtimes in its own): each within γ_n Σ|s_k w_k| of
    the exact sum, so the two within 2·n·eps of Σ|s_k w_k|, not of the row (the drift weights change
    sign: the sum cancels; on the record Σ|s w| is 3× the largest row, the difference 0.65 eps of it).
    The others are elementwise: the same ≤ 16 correctly rounded operations on each side
    (static_loads' 8, N_i/ks_i, stroke − N_i/ks_i, a division, a sign), within 2·16·eps of the
    largest |row|. The log-sum-exp's own log(Σ)/ρ ≤ tolerance adds a few eps of the tolerance,
    far below either."""
    eps = np.finfo(float).eps
    if name == "end_offset":
        mean, drift = end_window_weights(y.shape[1], dt)
        struts = np.abs(y[[system.output_names.index(f"strut_{g}") for g in GEARS]])
        return 2 * y.shape[1] * eps * float(np.max(struts @ np.abs(np.column_stack([mean, drift]))))
    return 2 * 16 * eps * max(float(np.max(np.abs(r))) for r in rows)


def test_constraint_samples_are_what_the_record_shows(record):
    """Every row of constraint_samples (NumPy) against rows computed here from the columns: each
    valve command over its limit (both signs), the tyre force over the static tyre load (taken from
    the record's first sample: the run starts at static equilibrium), the strut travel over the
    travel to top-out (N_i/ks_i) and to bottom-out (stroke − N_i/ks_i), the end window's mean and
    drift (models.stability's window, by a least-squares line here). Row by row, so a sign or limit
    slip on a side that does not set today's maximum is caught too."""
    gear, result, y, dt, stroke = record
    system, p = gear.system, np.asarray(gear.parameters)
    values = system.parameter_values(p)
    valve = np.array([values[f"valve_stroke_limit_{g}"] for g in GEARS])
    c = result.columns
    strut_load, _ = static_loads(values)
    ext = np.array([strut_load[i] / values[f"ks{i + 1}"] for i in range(3)])
    tyre_static = np.array([c[f"tyre_force_{g}"][0] for g in GEARS])
    t = result.t
    window = t >= t[-1] - max(MIN_END_S, END_FRACTION * t[-1]) - 1e-12
    expected = {"stroke": [], "tyre_contact": [], "valve": [], "end_offset": []}
    for i, g in enumerate(GEARS):
        s = c[f"strut_{g}"]
        expected["stroke"] += [s / ext[i], -s / (stroke[i] - ext[i])]
        expected["tyre_contact"].append(-c[f"tyre_force_{g}"] / tyre_static[i])
        expected["valve"] += [c[f"valve_cmd_{g}"] / valve[i], -c[f"valve_cmd_{g}"] / valve[i]]
        slope, _ = np.polyfit(t[window], s[window], 1)
        mean, drift = np.mean(s[window]), slope * (t[window][-1] - t[window][0])
        expected["end_offset"] += [mean, -mean, drift, -drift]
    for name, rows in expected.items():
        got = constraint_samples(system, y, dt, p, stroke, name, valve)
        assert len(got) == len(rows), name
        for k, (a, b) in enumerate(zip(got, rows)):
            scale = np.max(np.abs(b))
            np.testing.assert_allclose(np.atleast_1d(a), np.atleast_1d(b), rtol=0,
                                       atol=(1e-6 if name == "tyre_contact" else 1e-12) * scale, err_msg=f"{name}[{k}]")
        assert constraint_value(system, c, dt, p, stroke, name, valve) == pytest.approx(
            max(np.max(r) for r in rows), rel=1e-6 if name == "tyre_contact" else 1e-12)
    assert constraint_value(system, c, dt, p, stroke, "valve", valve) > 1  # the record is on its limit


def test_aggregate_error_bound_is_reached_and_not_exceeded():
    """The bound's two ends on synthetic rows: n equal entries give exactly max + tolerance (the
    worst case, log(n)/ρ with ρ = log(n)/tol), one dominant entry gives the maximum. Catches any
    other ρ (a larger one would pass the record test above; here the equal case pins it) and a
    shift that is not the maximum (entries of 1e4 overflow exp(ρ v) without it)."""
    tol = 5e-3
    for n in (2, 7, 1000):
        v = np.full(n, 1e4)
        got = float(aggregate([ca.DM(v).T], tol))
        # 1e4 + log(n)/ρ rounded: within ulp(1e4)/2 (+ a few eps of tol); 4 ulps.
        assert got == pytest.approx(1e4 + tol, rel=0, abs=4 * np.spacing(1e4))
    v = np.array([0.0] * 99 + [1.0])
    assert float(aggregate([ca.DM(v).T], tol)) == pytest.approx(1.0, abs=1e-12)
    # Rows and scalars mixed, as constraint_samples gives them for end_offset.
    got = float(aggregate([ca.DM([[0.1, 0.3]]), ca.DM(0.2)], tol))
    assert 0.3 <= got <= 0.3 + tol


# --- the PID's smooth valve limit -----------------------------------------------------------------

def _valve_targets(system, commands, limits):
    """The valve target of `system` (a no-lag PID loop: its `valve` output is the target itself) for
    each command c, per gear: kp = kd = 0 and valve sign +1, so the command is the integral state."""
    from activegear.models.controllers.pid import PID_PARAMETER_NAMES
    base = np.zeros(len(PID_PARAMETER_NAMES))
    named = {"derivative_filter": 0.002, "valve_lag": 0.0, "valve_sign": 1.0, "tracking_time": 0.05,
             "M": 1.0, "Iyy": 1.0, "Ixx": 1.0, **{f"m{i}": 1.0 for i in (1, 2, 3)},
             **{f"ks{i}": 1.0 for i in (1, 2, 3)}, **{f"kt{i}": 1.0 for i in (1, 2, 3)},
             "a": 1.0, "b": 1.0, "d": 1.0, "e": 1.0,
             **{f"valve_stroke_limit_{g}": limits[i] for i, g in enumerate(GEARS)},
             **{f"servo_gain_{g}": 1.0 for g in GEARS}}
    p = system.parameter_vector(base, named)
    n = system.n_states
    x = np.zeros((n, commands.size))
    x[12:15, :] = commands  # the integral terms I (states 12–14: after the plant's 12)
    f = system.outputs.map(commands.size)
    y = np.array(f(x, np.zeros((6, commands.size)), np.zeros((6, commands.size)), p))
    rows = [system.output_names.index(f"valve_{g}") for g in GEARS]
    cmd_rows = [system.output_names.index(f"valve_cmd_{g}") for g in GEARS]
    np.testing.assert_allclose(y[cmd_rows], np.broadcast_to(commands, (3, commands.size)), rtol=0, atol=1e-15)
    return y[rows]


def test_smooth_saturation_stays_within_its_stated_bound_of_the_clip():
    """On a grid of commands from −3L to 3L (per gear, three different limits L): the smooth twin's
    valve target is within SMOOTH_SATURATION/2 · L of the hard clip everywhere, the hard loop is the
    clip itself, the smooth one is the closed form (√((c+L)²+ε²) − √((c−L)²+ε²))/2, ε = 0.02 L, and
    the bound is nearly reached at |c| = L (gap ε/2 − ε²/(8L) + …). Catches: a smooth twin that is
    the clip (gap 0), ε not scaled by L (limits differ per gear), ε larger than stated (bound
    exceeded), a limit read from the wrong gear, a target that is not odd."""
    limits = np.array([0.7, 1.0, 2.5])
    hard = pid_system("consistent", False)
    smooth = smooth_twin(hard)
    assert smooth is not None and smooth is not hard
    commands = np.linspace(-3.0, 3.0, 6001) * 2.5
    got_hard = _valve_targets(hard, commands, limits)
    got_smooth = _valve_targets(smooth, commands, limits)
    for i, L in enumerate(limits):
        clip = np.clip(commands, -L, L)
        np.testing.assert_allclose(got_hard[i], clip, rtol=0, atol=1e-15)
        eps = SMOOTH_SATURATION * L
        closed = (np.sqrt((commands + L) ** 2 + eps ** 2) - np.sqrt((commands - L) ** 2 + eps ** 2)) / 2
        np.testing.assert_allclose(got_smooth[i], closed, rtol=0, atol=1e-14 * L)
        gap = np.abs(got_smooth[i] - clip)
        assert np.max(gap) <= SMOOTH_SATURATION / 2 * L
        at_limit = np.abs(_valve_targets(smooth, np.array([L, -L]), limits)[i] - np.array([L, -L]))
        assert np.all(at_limit >= 0.95 * SMOOTH_SATURATION / 2 * L)  # the bound is tight: not a looser twin
        np.testing.assert_allclose(got_smooth[i], -got_smooth[i][::-1], rtol=0, atol=1e-14)  # odd
        assert np.all(np.diff(got_smooth[i]) > 0)  # strictly increasing: no flat (kinked) part


def test_smooth_twin_is_the_same_loop_by_name():
    """The twin takes the same parameter vector (names, order), inputs, states and outputs; there is
    no twin of a twin, and non-PID systems have none."""
    from activegear.models.simulation import passive_system
    for lag in (True, False):
        hard = pid_system("consistent", lag)
        smooth = smooth_twin(hard)
        assert smooth.parameter_names == hard.parameter_names
        assert smooth.output_names == hard.output_names and smooth.input_names == hard.input_names
        assert smooth.n_states == hard.n_states and smooth.name != hard.name
        assert smooth_twin(smooth) is None
    assert smooth_twin(passive_system()) is None
