"""models.analysis against closed forms and hand-computed cases: the exposure-line verdict at a
band exactly on a line and just above it, suspension travel and the σ-equivalence of a model linear
in σ, the sustained-oscillation rule on decaying and growing sinusoids, the settling rule, the
sweep's score (the paper's mean of per-window changes, not the change of the mean), where a curve
turns and which point is its best, and Tables 4 and 6 beside made-up model numbers.

The ISO 2631:1978 line levels and shapes are typed here from the standard (M.J. Griffin, Handbook of
Human Vibration, 1990), not read from models.comfort."""
import subprocess
import sys

import numpy as np
import pytest

from activegear.models import analysis as A
from activegear.models.metrics import settling_time
from activegear.models.reference import TABLE4, TABLE6

# Fatigue-decreased-proficiency line, vertical: flat level (m/s² RMS) from 4 to 8 Hz by exposure.
FLAT = {1: 1.18, 4: 0.53, 8: 0.315, 24: 0.14}


def line(f, hours):
    return FLAT[hours] * (np.sqrt(4.0 / f) if f < 4.0 else (f / 8.0 if f > 8.0 else 1.0))


# --- percent change -------------------------------------------------------------------------------

def test_percent_change():
    assert A.percent_change(3.0, 2.0) == 50.0
    assert A.percent_change(1.0, 4.0) == -75.0
    assert A.percent_change(1.0, 0.0) is None  # undefined against a zero reference
    assert A.percent_change(None, 1.0) is None and A.percent_change(1.0, None) is None


# --- exposure lines --------------------------------------------------------------------------------

CENTRES = np.array([0.5, 2.0, 5.0, 16.0, 100.0])  # 0.5 and 100 Hz lie outside the lines' 1–80 Hz


def _bands(at: dict):
    """Band RMS per centre: tiny everywhere but at the centres given ({centre Hz: RMS})."""
    bands = np.full(CENTRES.size, 1e-6)
    for centre, value in at.items():
        bands[list(CENTRES).index(centre)] = value
    return bands


def test_a_band_exactly_on_a_line_is_below_it_and_just_above_is_not():
    on = A.exposure_verdict(CENTRES, _bands({5.0: 0.315}))  # the 8-h line's flat level
    assert on["below_fatigue_line"] == {"1h": True, "4h": True, "8h": True, "24h": False}
    assert on["longest_exposure_met_h"] == 8
    above = A.exposure_verdict(CENTRES, _bands({5.0: 0.315 * (1 + 1e-12)}))
    assert above["below_fatigue_line"] == {"1h": True, "4h": True, "8h": False, "24h": False}
    assert above["longest_exposure_met_h"] == 4


@pytest.mark.parametrize("centre", [2.0, 16.0])
def test_the_lines_slopes_below_4_and_above_8_hz(centre):
    """L·(4/f)^½ below 4 Hz, L·f/8 above 8 Hz: a band just under the 1-h line there passes it, just
    over fails (a flat line would put the limit at L = 1.18 and decide both wrongly)."""
    limit = line(centre, 1)
    assert abs(limit / FLAT[1] - 1) > 0.4  # √2 at 2 Hz, 2 at 16 Hz
    assert A.exposure_verdict(CENTRES, _bands({centre: 0.999 * limit}))["below_fatigue_line"]["1h"] is True
    assert A.exposure_verdict(CENTRES, _bands({centre: 1.001 * limit}))["below_fatigue_line"]["1h"] is False


def test_bands_outside_the_lines_are_not_judged_and_no_line_met_is_none():
    assert A.exposure_verdict(CENTRES, _bands({0.5: 50.0, 100.0: 50.0}))["longest_exposure_met_h"] == 24
    none = A.exposure_verdict(CENTRES, _bands({5.0: 2.0}))
    assert none["below_fatigue_line"] == {"1h": False, "4h": False, "8h": False, "24h": False}
    assert none["longest_exposure_met_h"] is None


def test_third_octave_exposure_of_a_sinusoid():
    """A 5-Hz sinusoid of RMS 0.2 m/s² over whole periods: its band (centre 10^0.7 Hz) holds all of
    it, below the 8-h line (0.315) and above the 24-h line (0.14)."""
    dt = 1e-3
    t = np.arange(10000) * dt
    out = A.third_octave_exposure(np.sqrt(2) * 0.2 * np.sin(2 * np.pi * 5.0 * t), dt)
    band = int(np.argmin(np.abs(out["centre_hz"] - 10 ** 0.7)))
    assert out["bounce_acc_rms"][band] == pytest.approx(0.2, rel=1e-9)
    assert out["longest_exposure_met_h"] == 8
    assert list(out) == ["centre_hz", "nominal_hz", "bounce_acc_rms", "below_fatigue_line", "longest_exposure_met_h"]


# --- suspension travel and σ -----------------------------------------------------------------------

def test_strut_mean_is_the_mean_over_the_three_gears():
    assert A.strut_mean({"nose": 1.0, "left": 2.0, "right": 6.0}) == 3.0


def test_strut_travel_candidates_of_in_phase_and_opposed_motion():
    t = np.linspace(0.0, 1.0, 401)  # the peaks of sin 2πt fall on samples
    strut, wheel, bounce = 0.003 * np.sin(2 * np.pi * t), 0.010 * np.sin(2 * np.pi * t), 0.02 * np.sin(2 * np.pi * t)
    c = A.strut_travel_candidates(strut, wheel, bounce, paper=0.075, paper_bounce=0.0386)
    assert c["strut_deflection_p2p"] == pytest.approx(0.006, rel=1e-12)
    assert c["wheel_p2p"] == pytest.approx(0.020, rel=1e-12)
    assert c["attachment_p2p"] == pytest.approx(0.026, rel=1e-12)  # in phase: amplitudes add
    assert c["bounce_p2p"] == pytest.approx(0.04, rel=1e-12)
    assert c["paper_over_paper_bounce"] == pytest.approx(0.075 / 0.0386, rel=1e-12)
    assert c["paper_over_model_bounce"] == pytest.approx(0.075 / 0.04, rel=1e-12)
    opposed = A.strut_travel_candidates(strut, -wheel, bounce, 0.075, 0.0386)
    assert opposed["attachment_p2p"] == pytest.approx(0.014, rel=1e-12)  # opposed: they subtract


class Record:
    """A stand-in for a SimulationResult: columns and the half-open (or closed) window mask."""

    def __init__(self, t, columns):
        self.t, self.columns = t, columns

    def window(self, start, end, closed=False):
        return (self.t >= start) & ((self.t <= end) if closed else (self.t < end))

    def __getitem__(self, name):
        return self.columns[name]


def test_strut_travel_evidence_reads_the_gear_under_each_windows_bump():
    t = np.linspace(0.0, 3.0, 301)
    columns = {"bounce": t.copy()}  # a ramp: its peak-to-peak in a window is the window's span of samples
    for amplitude, g in ((1.0, "nose"), (2.0, "left"), (3.0, "right")):
        columns[f"strut_{g}"] = amplitude * np.sin(2 * np.pi * t)
        columns[f"wheel_{g}"] = np.zeros_like(t)
    windows = {"nose": (0.0, 1.0), "right": (1.0, 2.0), "left": (2.0, 3.0), "extra": (0.0, 3.0)}
    out = A.strut_travel_evidence(Record(t, columns), windows)
    assert list(out) == ["nose", "right", "left"]  # a window without a paper bump is skipped
    assert {w: e["gear"] for w, e in out.items()} == {"nose": "nose", "right": "right", "left": "left"}
    for w, amplitude in (("nose", 1.0), ("right", 3.0), ("left", 2.0)):
        assert out[w]["strut_deflection_p2p"] == pytest.approx(2 * amplitude, rel=1e-9)
        assert out[w]["paper"] == TABLE4["passive"]["strut_travel"][w]
    assert out["left"]["bounce_p2p"] == pytest.approx(1.0, rel=1e-12)  # the last window includes t = 3
    assert out["nose"]["bounce_p2p"] == pytest.approx(0.99, rel=1e-12)  # the others end before their end


def test_sigma_equivalence_of_a_model_linear_in_sigma():
    """A linear model's RMS is σ times that at σ = 1, so at σ_eq = σ·paper/model it gives the paper's
    RMS exactly: the closed form, and the model run at σ_eq."""
    shape = np.random.default_rng(0).standard_normal(5000)
    model_rms = lambda s: float(np.sqrt(np.mean((s * shape) ** 2)))  # noqa: E731
    sigma, paper = 0.032, 1.0126
    s_eq = A.sigma_equivalent(sigma, paper, model_rms(sigma))
    assert s_eq == pytest.approx(sigma * paper / model_rms(sigma), rel=1e-15)
    assert model_rms(s_eq) == pytest.approx(paper, rel=1e-12)
    reproduction = {"rows": {"bounce_acc": {"paper": 1.0}, "bounce": {"paper": 0.014}}}
    variability = {"mappings": {"same": {"summary": {"bounce_acc": {"mean": 2.0}, "bounce": {"mean": 0.007}}}}}
    assert A.sigma_equivalence(reproduction, variability, 0.032) == {
        "same": {"bounce_acc": pytest.approx(0.016, rel=1e-15), "bounce": pytest.approx(0.064, rel=1e-15)}}


def test_spread_summary():
    rows = [{"x": v, "y": -v} for v in (1.0, 2.0, 3.0, 4.0)]
    s = A.spread_summary(rows, ("x", "y"))
    assert s["x"]["mean"] == 2.5 and s["x"]["min"] == 1.0 and s["x"]["max"] == 4.0
    assert s["x"]["std"] == pytest.approx(np.sqrt(5.0 / 3.0), rel=1e-15)  # sample standard deviation
    assert s["x"]["cv_pct"] == pytest.approx(100 * np.sqrt(5.0 / 3.0) / 2.5, rel=1e-15)
    assert s["y"]["cv_pct"] is None  # no CV of a non-positive mean
    assert A.spread_summary(rows[:1], ("x",))["x"]["std"] == 0.0


# --- the sustained-oscillation rule and the settling rule ------------------------------------------

T = np.arange(0.0, 10.0 + 5e-4, 1e-3)


def test_a_decaying_oscillation_is_not_sustained():
    v = np.exp(-T) * np.sin(2 * np.pi * 2.0 * T)
    out = A.valve_oscillation(T, v)
    assert out["sustained"] is False
    # RMS over [9, 10] s of e^(−t)·sin: ≈ (½ ∫ e^(−2t) dt)^½ = ((e^(−18) − e^(−20))/4)^½ ≪ 0.1 × the peak
    assert out["valve_rms_last_second"] == pytest.approx(np.sqrt((np.exp(-18) - np.exp(-20)) / 4), rel=0.01)
    assert out["valve_rms_last_second"] < 1e-3 * out["valve_peak"]


def test_a_growing_oscillation_held_by_the_valve_limit_is_sustained():
    v = np.minimum(1.0, 1e-3 * np.exp(T)) * np.sin(2 * np.pi * 2.0 * T)
    out = A.valve_oscillation(T, v)
    assert out["sustained"] is True
    assert out["valve_peak"] == pytest.approx(1.0, abs=1e-6)
    assert out["valve_rms_last_second"] == pytest.approx(1 / np.sqrt(2), rel=1e-3)  # a full-amplitude sinusoid


@pytest.mark.parametrize("level, sustained", [(0.11, True), (0.09, False)])
def test_the_rule_is_a_tenth_of_the_peak_over_the_last_second(level, sustained):
    v = np.zeros_like(T)
    v[100] = 1.0  # the record's peak, early
    v[T >= T[-1] - 1.0] = level  # exactly the last second
    v[(T >= T[-1] - 2.0) & (T < T[-1] - 1.0)] = 0.5  # before it: not judged
    out = A.valve_oscillation(T, v)
    assert out["valve_rms_last_second"] == pytest.approx(level, rel=1e-12)
    assert out["sustained"] is sustained
    assert A.valve_oscillation(T, np.zeros_like(T))["sustained"] is False


def test_settling_time_of_an_exponential_decay():
    """y = e^(−t/τ) from t = 0: the last time |y − y(T)| exceeds 2 % of its peak-to-peak solves
    e^(−t/τ) = y(T) + 0.02·(1 − y(T)); the settling time is the next sample."""
    tau = 0.5
    y = np.exp(-T / tau)
    expected = -tau * np.log(y[-1] + 0.02 * (1.0 - y[-1]))
    assert settling_time(T, y, 0.0, band=0.02) == pytest.approx(expected, abs=1.5e-3)


# --- the servo-gain sweep's score ------------------------------------------------------------------

def test_mean_window_change_is_the_mean_of_the_changes():
    values, reference = {"a": 0.5, "b": 1.0, "c": 3.0}, {"a": 1.0, "b": 2.0, "c": 4.0}
    assert A.mean_window_change(values, reference) == pytest.approx(-125.0 / 3, rel=1e-15)  # −50, −50, −25
    assert A.mean_window_change(values, reference) != pytest.approx(100 * (4.5 - 7.0) / 7.0)  # not of the mean
    assert A.mean_window_change(values, reference, windows=["c"]) == pytest.approx(-25.0)
    assert A.mean_window_change(values, {**reference, "b": 0.0}) is None


def _point(factor, acc, accepted=True, rms=None):
    return {"factor": factor, "accepted": accepted, "reasons": [] if accepted else ["unstable at equilibrium"],
            "windows": {w: {"bounce_acc_p2p": a, "bounce_p2p": 0.1 * a ** 2} for w, a in zip("xyz", acc)},
            "rms": rms or {}, "force_abs_max": {"nose": 1.0}, "lift_off": False}


def test_sweep_score_windowed_and_on_the_record():
    base, p = _point(0, (1.0, 2.0, 4.0)), _point(1, (0.5, 1.0, 3.0))
    assert A.point_score(p, base) == pytest.approx(-125.0 / 3)
    # the bounce (0.1·a²) changes by −75, −75, −43.75 %
    assert A.displacement_score(p, base) == pytest.approx((-75 - 75 - 43.75) / 3)
    record = {"rms": {"bounce_acc": 1.5, "bounce": 0.03}}
    base_record = {"rms": {"bounce_acc": 2.0, "bounce": 0.02}}
    assert A.point_score(record, base_record) == pytest.approx(-25.0)
    assert A.displacement_score(record, base_record) == pytest.approx(50.0)
    assert A.point_score({**p, "diverged": True}, base) is None


def _scored(points):
    for p in points:
        p["score"] = A.point_score(p, points[0])
        p["displacement_score"] = A.displacement_score(p, points[0])
    return points


def test_curve_turns_where_the_score_stops_improving_and_the_best_is_accepted():
    points = _scored([_point(0, (1, 2, 4)), _point(1, (0.9, 1.8, 3.6)), _point(2, (0.8, 1.6, 3.2)),
                      _point(4, (0.85, 1.7, 3.4))])
    assert A.curve_end(points) == {"reason": "turned", "factor": 4}
    assert A.curve_end(points[:3]) is None  # still improving
    flat = _scored([_point(0, (1, 2, 4)), _point(1, (0.9, 1.8, 3.6)), _point(2, (0.9, 1.8, 3.6))])
    assert A.curve_end(flat) == {"reason": "turned", "factor": 2}  # no better is not an improvement
    best = A.best_point(points)
    assert best["factor"] == 2 and best["score"] == pytest.approx(-20.0) and best["change_pct"] == best["score"]
    assert best["displacement_change_pct"] == pytest.approx(-36.0)  # 0.8² = 0.64
    rejected = _scored([_point(0, (1, 2, 4)), _point(1, (0.9, 1.8, 3.6)), _point(2, (0.1, 0.2, 0.4), accepted=False)])
    assert A.curve_end(rejected) == {"reason": "rejected", "factor": 2, "detail": "unstable at equilibrium"}
    assert A.best_point(rejected)["factor"] == 1  # the better rejected point is never the best
    assert A.best_point(_scored([_point(0, (1, 2, 4)), _point(1, (0.1, 0.2, 0.4), accepted=False)])) is None


def test_best_curve_and_claim_reached():
    curves = [{"coupling": "paper", "best": {"score": -10.0}}, {"coupling": "paper", "best": {"score": -30.0}},
              {"coupling": "paper", "best": None}, {"coupling": "consistent", "best": None}]
    found, best = A.best_curve(curves, "paper")
    assert len(found) == 3 and best is curves[1]
    assert A.best_curve(curves, "consistent") == ([curves[3]], None)
    assert A.claim_reached(-50.0, -49.7) and A.claim_reached(-49.7, -49.7)
    assert not A.claim_reached(-40.0, -49.7) and not A.claim_reached(None, -49.7)


# --- the paper comparison --------------------------------------------------------------------------

def _windows(scale):
    return {w: {q: scale(q, w) * TABLE4["passive"][q][w] for q in ("bounce_acc_p2p", "bounce_p2p")}
            for w in ("nose", "right", "left")}


def test_table4_comparison_rows_and_tolerance():
    rows = A.table4_comparison(_windows(lambda q, w: 1.02))
    assert list(rows) == [f"{q}.{w}" for q in ("bounce_acc_p2p", "bounce_p2p") for w in ("nose", "right", "left")]
    for r in rows.values():
        assert r["difference_pct"] == pytest.approx(2.0, rel=1e-9) and r["within_tolerance"]
    # the left bump's bounce acceleration, 4.72 m/s² printed: 3 % is 0.1416, above its rounding 0.005
    left = A.table4_comparison(_windows(lambda q, w: 1.04))["bounce_acc_p2p.left"]
    assert left["tolerance"] == pytest.approx(0.1416) and not left["within_tolerance"]
    # the nose's 0.9 m/s² is printed to one digit: its rounding band 0.05 exceeds 3 % (0.027)
    nose = {"nose": {"bounce_acc_p2p": 0.949, "bounce_p2p": 0.012}, **{w: _windows(lambda q, w: 1.0)[w]
                                                                       for w in ("right", "left")}}
    assert A.table4_comparison(nose)["bounce_acc_p2p.nose"]["within_tolerance"]
    nose["nose"]["bounce_acc_p2p"] = 0.951
    row = A.table4_comparison(nose)["bounce_acc_p2p.nose"]
    assert not row["within_tolerance"] and row["difference_pct"] == pytest.approx(100 * 0.051 / 0.9)


def test_table6_comparison_rows():
    rms = {"bounce_acc": 2 * TABLE6["passive"]["bounce_acc"], "bounce": 0.5 * TABLE6["passive"]["bounce"],
           "strut": {"nose": 0.001, "left": 0.002, "right": 0.003}}
    rows = A.table6_comparison(rms)
    assert rows["bounce_acc"]["difference_pct"] == pytest.approx(100.0)
    assert rows["bounce"]["difference_pct"] == pytest.approx(-50.0)
    assert rows["suspension_travel"]["model"] == pytest.approx(0.002)
    assert rows["suspension_travel"]["difference_pct"] == pytest.approx(100 * (0.002 - 0.0274) / 0.0274)
    assert A.table6_comparison(rms, "active")["bounce_acc"]["paper"] == TABLE6["active"]["bounce_acc"]


def test_reproduced_within_ten_percent():
    assert A.model_over_paper({"bounce_acc": {"model": 2.0, "paper": 1.0}, "bounce": {"model": 0.9, "paper": 1.0}}) \
        == [2.0, 0.9]
    assert A.reproduced([1.05, 0.95]) and not A.reproduced([1.05, 0.85]) and not A.reproduced([1.2, 1.0])


def test_side_by_side_rows_and_claims():
    base = {w: {"bounce_acc_p2p": a, "bounce_p2p": 0.01 * a, "settling_time": s}
            for w, a, s in zip(("nose", "right", "left"), (1.0, 2.0, 4.0), (1.0, 2.0, None))}
    active = {w: {"bounce_acc_p2p": a, "bounce_p2p": 0.01 * a, "settling_time": s}
              for w, a, s in zip(("nose", "right", "left"), (0.5, 1.0, 3.0), (0.5, 1.0, 1.0))}
    rows = A.table4_side_by_side({"passive": base, "pid": active})
    assert [(r["quantity"], r["window"]) for r in rows] == [(q, w) for q in ("bounce_acc_p2p", "bounce_p2p")
                                                            for w in ("nose", "right", "left")]
    assert rows[2]["model"] == {"passive": 4.0, "pid": 3.0} and rows[2]["paper_active"] == TABLE4["active"]["bounce_acc_p2p"]["left"]
    claims = A.bump_claims(active, base)
    assert claims["acceleration_p2p_change_pct"] == pytest.approx(-125.0 / 3)
    assert claims["displacement_p2p_change_pct"] == pytest.approx(-125.0 / 3)
    assert claims["settling_time_change_pct"] == pytest.approx(-50.0)  # the left window's is undefined: left out
    rms = {"passive": {"bounce_acc": 1.0, "bounce": 0.01, "strut": {"nose": 1.0, "left": 2.0, "right": 3.0}},
           "pid": {"bounce_acc": 0.6, "bounce": 0.02, "strut": {"nose": 0.0, "left": 0.0, "right": 3.0}}}
    rows6 = A.table6_side_by_side(rms)
    assert [r["quantity"] for r in rows6] == ["bounce_acc", "bounce", "suspension_travel"]
    assert rows6[2]["model"] == {"passive": 2.0, "pid": 1.0}
    assert A.random_claims(rms["pid"], rms["passive"]) == {"acceleration_rms_change_pct": pytest.approx(-40.0)}
    worst = A.largest_passive_difference(rows6, "passive")
    assert worst == pytest.approx(max(abs(100 * (1.0 - 1.0126) / 1.0126), abs(100 * (0.01 - 0.014) / 0.014),
                                      abs(100 * (2.0 - 0.0274) / 0.0274)))


def test_the_analysis_imports_no_app_module():
    """models.analysis is the physics layer's: importing it loads nothing of the app layer."""
    code = ("import sys, activegear.models.analysis; print(sorted(m for m in sys.modules if m.startswith('activegear.')"
            " and not m.startswith(('activegear.models', 'activegear.optimize', 'activegear._version'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_preview_effect_pairs_each_preview_case_with_its_twin_and_states_the_change():
    gears = {"mpc": {"type": "mpc", "horizon": 0.1, "preview": "none"},
             "mpc_full": {"type": "mpc", "horizon": 0.1, "preview": "full"},
             "other": {"type": "mpc", "horizon": 0.2, "preview": "wheelbase"},  # no twin: other horizon
             "passive": {"type": "passive"}}
    comforts = {n: {"total": {"a_v": a_v, "comfort_reaction": []}} for n, a_v in
                (("mpc", 0.50), ("mpc_full", 0.40), ("other", 0.45), ("passive", 0.60))}
    effect = A.preview_effect(gears, comforts, {"mpc": 0.25, "mpc_full": 0.16})
    assert effect == [{"with": "mpc_full", "without": "mpc", "preview": "full", "a_v": [0.50, 0.40],
                       "a_v_change_pct": pytest.approx(-20.0, rel=1e-12), "J": [0.25, 0.16],
                       "J_change_pct": pytest.approx(-36.0, rel=1e-12)}]
    assert "J" not in A.preview_effect(gears, comforts, None)[0]


def test_a_sweep_point_with_lift_off_is_rejected_with_the_gear_named_beside_the_verdict():
    from activegear.models.records import RecordMetrics

    per = {"nose": 0.0, "left": 0.0, "right": 0.0}
    rec = RecordMetrics.from_dict({
        "rms": {"bounce_acc": 1.0, "pitch_acc": 0.1, "roll_acc": 0.0, "bounce": 0.01, "pitch": 0.0, "roll": 0.0,
                "strut": per},
        "mean": {"bounce": 0.0, "pitch": 0.0, "roll": 0.0},
        "peaks": {"tyre_force_min": {"nose": 5e3, "left": -1.0, "right": 2e3}, "strut_abs_max": per,
                  "force_abs_max": {"nose": 1e3, "left": 2e3, "right": 3e3}, "bounce_acc_abs_max": 2.0},
        "lift_off": {"nose": False, "left": True, "right": False},
        "actuator_power_W": {g: {"rms": 0.0, "peak": 0.0, "mean": 0.0} for g in ("nose", "left", "right")}})
    verdict = {"stable": True, "accepted": True, "reasons": [], "reason_codes": [], "spectral_abscissa": -1.0,
               "linearised": {}}
    out = A.sweep_point_verdict(rec, verdict)
    assert list(out) == ["lift_off", "force_abs_max", "stability", "accepted", "reasons", "reason_codes"]
    assert out["lift_off"] is True and out["accepted"] is False and out["reason_codes"] == ["lift_off"]
    assert "(left)" in out["reasons"][0] and out["force_abs_max"] == {"nose": 1e3, "left": 2e3, "right": 3e3}
    assert out["stability"] == {"accepted": True, "stable": True, "reasons": [], "spectral_abscissa": -1.0}
    assert verdict["reasons"] == []  # the verdict itself is left as it was
