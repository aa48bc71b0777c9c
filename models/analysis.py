"""What a run's numbers say: the verdicts and comparisons every study kind reports beside its
metrics, as functions of arrays and dictionaries of numbers.

  * the exposure-line verdict: below which ISO 2631:1978 fatigue-decreased-proficiency lines every
    1/3-octave band of the bounce acceleration stays (the paper's Figs 18 and 24);
  * suspension travel: the candidates for Table 4's "shock strut travel" column, and Table 6's
    "suspension travel" (the mean over the gears of the strut deflection RMS);
  * the σ-equivalence of the passive random case (the passive model is linear in the runway, so
    every RMS scales with σ);
  * the sustained-oscillation rule of the Ziegler–Nichols check (is a P-only loop's oscillation
    sustained at the end of the record);
  * the servo-gain sweep's score (the paper's metric against G = 0), its best accepted point and
    where a curve's improvement ends;
  * a grid's edges: whether a grid's best point lies on an end of an axis (then the grid does not
    bracket the optimum), and the best accepted point of a set;
  * the paper comparison: Tables 4 and 6 beside the model, and the paper's claims of the active
    gear (models.reference) beside the model's on the paper's own metric.

Every function takes numbers (metrics as models.metrics computes them, or the paper's tables) and
returns numbers, flags and dictionaries of them. It must not do file I/O, plot, simulate, know a
study's keys or objects (Study, Scenario, YAML), or choose or read display text: a result carries
flags (`kind`, `accepted`, `sustained`, …) and the app layer words them.
"""
from __future__ import annotations

import numpy as np

from . import comfort as C
from . import roundoff
from .metrics import peak_to_peak, rms
from .parameters import GEARS
from .records import ComfortTotal, RmsMetrics, WindowMetrics
from .reference import BUMPED_GEAR, PAPER_CLAIMS, TABLE4, TABLE4_ROUNDING, TABLE4_WINDOWS, TABLE6


def percent_change(value, reference) -> float | None:
    """100 (value − reference)/reference; None if either is missing or the reference is zero (the
    change is undefined). Round-off is not judged here (activegear.roundoff does, against a scale)."""
    if value is None or reference is None:
        return None
    value, reference = float(value), float(reference)
    if reference == 0.0:
        return None
    return 100.0 * (value - reference) / reference


# --- exposure lines ------------------------------------------------------------------------------

def exposure_verdict(centres, band_rms, hours=C.EXPOSURE_HOURS) -> dict:
    """Per exposure time (`"<h>h"`), whether every 1/3-octave band RMS (m/s²) whose centre lies where
    the lines are defined (comfort.EXPOSURE_BAND) is at or below the fatigue-decreased-proficiency
    line there (a band exactly on the line is below it); and the longest exposure so met (None if
    none)."""
    centres, band_rms = np.asarray(centres, dtype=float), np.asarray(band_rms, dtype=float)
    inside = (centres >= C.EXPOSURE_BAND[0]) & (centres <= C.EXPOSURE_BAND[1])
    below = {f"{h}h": bool(np.all(band_rms[inside] <= C.exposure_limit(centres[inside], h))) for h in hours}
    return {"below_fatigue_line": below,
            "longest_exposure_met_h": max([h for h in hours if below[f"{h}h"]], default=None)}


def third_octave_exposure(bounce_acc, dt: float) -> dict:
    """The 1/3-octave RMS (0.5–80 Hz) of the (unweighted) bounce acceleration sampled at dt, with
    its exposure-line verdict."""
    return third_octave_exposure_rows(np.asarray(bounce_acc, dtype=float)[None, :], dt)[0]


def third_octave_exposure_rows(bounce_acc: np.ndarray, dt: float) -> list[dict]:
    """`third_octave_exposure` of each row of bounce_acc (K × N), one FFT pass for all."""
    centres, nominal = C.third_octave_centres(0.5, 80.0)
    bands = C.third_octave_rms_rows(bounce_acc, dt, centres)
    return [{"centre_hz": centres, "nominal_hz": nominal, "bounce_acc_rms": row, **exposure_verdict(centres, row)}
            for row in bands]


# --- suspension travel and σ ---------------------------------------------------------------------

def strut_mean(strut: dict) -> float:
    """Table 6's 'suspension travel' of the model: the mean over the gears of a per-gear quantity
    (the strut deflection RMS), in gear order."""
    return float(np.mean([strut[g] for g in GEARS]))


def strut_travel_candidates(strut, wheel, bounce, paper: float, paper_bounce: float) -> dict:
    """Candidates for the paper's 'shock strut travel' of one window from the window's strut
    deflection, wheel and bounce samples of the gear carrying its bump: peak-to-peak of the strut
    deflection, of the wheel and of the attachment (strut + wheel), the bounce peak-to-peak, and the
    paper's travel over the paper's and the model's bounce peak-to-peak."""
    strut, wheel = np.asarray(strut), np.asarray(wheel)
    bounce_p2p = peak_to_peak(np.asarray(bounce))
    return {"paper": paper, "strut_deflection_p2p": peak_to_peak(strut), "wheel_p2p": peak_to_peak(wheel),
            "attachment_p2p": peak_to_peak(strut + wheel), "bounce_p2p": bounce_p2p,
            "paper_over_paper_bounce": paper / paper_bounce, "paper_over_model_bounce": paper / bounce_p2p}


def strut_travel_evidence(result, windows: dict) -> dict:
    """strut_travel_candidates per paper window of `windows` (name -> (start, end)) of a result
    (a models.simulation.SimulationResult), for the gear that carries the window's bump, next to the
    paper's Table 4 value (docs/model.md §9)."""
    out = {}
    for name, (start, end) in windows.items():
        if name not in BUMPED_GEAR:
            continue
        gear = BUMPED_GEAR[name]
        mask = result.window(start, end, closed=(name == "left"))
        out[name] = {"gear": gear, **strut_travel_candidates(
            result[f"strut_{gear}"][mask], result[f"wheel_{gear}"][mask], result["bounce"][mask],
            TABLE4["passive"]["strut_travel"][name], TABLE4["passive"]["bounce_p2p"][name])}
    return out


def sigma_equivalent(sigma: float, paper: float, model: float) -> float:
    """The σ at which a model linear in the runway, whose RMS is `model` at σ, gives the paper's RMS."""
    return sigma * paper / model


def sigma_equivalence(reproduction: dict, variability: dict, sigma: float) -> dict:
    """Per gear mapping of `variability` and per quantity (bounce_acc, bounce), the σ at which the
    model's seed-mean RMS would equal the paper's row of `reproduction` (evidence, not a calibration)."""
    return {mapping: {q: sigma_equivalent(sigma, reproduction["rows"][q]["paper"], entry["summary"][q]["mean"])
                      for q in ("bounce_acc", "bounce")}
            for mapping, entry in variability["mappings"].items()}


def spread_summary(rows: list[dict], keys) -> dict:
    """Mean, sample standard deviation (0 for one row), min, max and coefficient of variation (%,
    None unless the mean is positive) of each key over the rows (e.g. one per seed)."""
    summary = {}
    for key in keys:
        values = np.array([r[key] for r in rows])
        std = float(values.std(ddof=1)) if values.size > 1 else 0.0
        mean = float(values.mean())
        summary[key] = {"mean": mean, "std": std, "min": float(values.min()), "max": float(values.max()),
                        "cv_pct": 100 * std / mean if mean > 0 else None}
    return summary


# --- the sustained-oscillation rule --------------------------------------------------------------

SUSTAINED_TAIL_S = 1.0  # s: the end of the record judged
SUSTAINED_FRACTION = 0.1  # of the record's peak: an RMS above it over the tail is a sustained oscillation


def valve_oscillation(t, valve, tail: float = SUSTAINED_TAIL_S, fraction: float = SUSTAINED_FRACTION) -> dict:
    """Whether a P-only loop's valve oscillation is sustained: its RMS over the last `tail` seconds
    above `fraction` of its peak |valve| over the record (small below Ku, where it decays; sustained
    above it, where it grows to the valve limit). A valve that never moves is not sustained."""
    t, valve = np.asarray(t, dtype=float), np.asarray(valve, dtype=float)
    peak = float(np.max(np.abs(valve)))
    tail_rms = rms(valve[t >= t[-1] - tail])
    return {"valve_peak": peak, "valve_rms_last_second": tail_rms,
            "sustained": bool(tail_rms > fraction * peak) if peak > 0 else False}


# --- the servo-gain sweep's score ----------------------------------------------------------------

def mean_window_change(values: dict, reference: dict, windows=None) -> float | None:
    """The paper's metric: the mean over windows of 100 (value_w − reference_w)/reference_w (not the
    change of the mean). None if any window's change is undefined."""
    windows = list(windows or reference)
    changes = [percent_change(values[w], reference[w]) for w in windows]
    if not changes or any(c is None for c in changes):
        return None
    return float(np.mean(changes))


def sweep_score(point: dict, base: dict, quantity: str) -> float | None:
    """% change of `quantity` (bounce_acc or bounce) of a sweep point against the G = 0 point `base`:
    with windows the paper's metric (mean_window_change of its peak-to-peak), else the % change of its
    RMS over the record. None for a point without metrics (it diverged)."""
    if point.get("diverged") or base.get("diverged"):
        return None
    if "windows" in point:
        key = f"{quantity}_p2p"
        return mean_window_change({w: v[key] for w, v in point["windows"].items()},
                                  {w: v[key] for w, v in base["windows"].items()})
    return percent_change(point["rms"][quantity], base["rms"][quantity])


def point_score(point: dict, base: dict) -> float | None:
    """The sweep's score of a point: sweep_score of the bounce acceleration (the paper's −49.7 %)."""
    return sweep_score(point, base, "bounce_acc")


def displacement_score(point: dict, base: dict) -> float | None:
    """As point_score, for the bounce (the paper's −21 %)."""
    return sweep_score(point, base, "bounce")


def best_point(points: list[dict]) -> dict | None:
    """The accepted point (G > 0) with the lowest score, or None if no such point is accepted.
    Rejected points — unstable, drifting, over-stroke, tyre lift-off, diverged — are never a best."""
    candidates = [p for p in points if p["factor"] > 0 and p["accepted"] and p.get("score") is not None]
    if not candidates:
        return None
    best = min(candidates, key=lambda p: p["score"])
    return {"factor": best["factor"], "score": best["score"], "change_pct": best["score"],
            "displacement_change_pct": best.get("displacement_score"),
            "force_abs_max": best["force_abs_max"], "lift_off": best["lift_off"], "accepted": True}


def curve_end(points: list[dict]) -> dict | None:
    """Where a curve's run of improvement ends, walking up in G from G = 0: at the first point that
    is rejected ('rejected') or whose score is no better than the previous point's ('turned').
    None if neither happens within the points (the curve was still improving at its last point)."""
    previous = points[0]
    for p in points[1:]:
        if not p["accepted"]:
            return {"reason": "rejected", "factor": p["factor"], "detail": "; ".join(p["reasons"])}
        if p["score"] is None or previous["score"] is None or p["score"] >= previous["score"]:
            return {"reason": "turned", "factor": p["factor"]}
        previous = p
    return None


def best_curve(curves: list[dict], coupling: str) -> tuple[list[dict], dict | None]:
    """The sweep's curves under `coupling`, and among them the one whose best accepted point has the
    lowest score (None if no curve has one)."""
    curves = [c for c in curves if c["coupling"] == coupling]
    accepted = [c for c in curves if c["best"] is not None]
    return curves, (min(accepted, key=lambda c: c["best"]["score"]) if accepted else None)


def claim_reached(change: float | None, claim: float) -> bool:
    """Whether a model's % change is at least the reduction the paper claims (as large or larger)."""
    return change is not None and change <= claim


# --- a grid's edges -------------------------------------------------------------------------------

def grid_edge(values, value) -> str | None:
    """Where `value` lies among an axis's grid `values`: "low" at the smallest, "high" at the
    largest, None inside (or when the axis has a single value: it was not varied). Exact comparison:
    the value is one of the grid's own values."""
    values = sorted(set(float(v) for v in values))
    if len(values) < 2:
        return None
    return "low" if float(value) == values[0] else "high" if float(value) == values[-1] else None


def best_accepted(scores, accepted) -> int | None:
    """The index of the lowest score among accepted points (a score None or non-finite is never a
    best, nor is a rejected point), or None if there is none."""
    candidates = [i for i, (s, a) in enumerate(zip(scores, accepted))
                  if a and s is not None and np.isfinite(float(s))]
    return min(candidates, key=lambda i: float(scores[i])) if candidates else None


# --- the paper comparison ------------------------------------------------------------------------

def table4_comparison(windows: dict, column: str = "passive") -> dict:
    """Paper vs model vs % difference for Table 4's bounce rows (`<quantity>.<window>`) from per-window
    metrics; `within_tolerance`: the model is within 3 % of the paper or within its rounding."""
    rows = {}
    for quantity in ("bounce_acc_p2p", "bounce_p2p"):
        for name in TABLE4_WINDOWS:
            paper = TABLE4[column][quantity][name]
            model = windows[name][quantity]
            allowed = max(0.03 * paper, TABLE4_ROUNDING[quantity][name])
            rows[f"{quantity}.{name}"] = {"paper": paper, "model": model,
                                          "difference_pct": percent_change(model, paper),
                                          "within_tolerance": abs(model - paper) <= allowed + 1e-15,
                                          "tolerance": allowed}
    return rows


def table6_comparison(rms_metrics: dict, column: str = "passive") -> dict:
    """Paper vs model vs % difference for Table 6's rows from the record's RMS metrics."""
    model = {"bounce_acc": rms_metrics["bounce_acc"], "bounce": rms_metrics["bounce"],
             "suspension_travel": strut_mean(rms_metrics["strut"])}
    return {k: {"paper": TABLE6[column][k], "model": v, "difference_pct": percent_change(v, TABLE6[column][k])}
            for k, v in model.items()}


REPRODUCED_WITHIN = 0.1  # a model RMS within 10 % of the paper's reproduces it


def model_over_paper(rows: dict, quantities=("bounce_acc", "bounce")) -> list[float]:
    """model / paper of each quantity's row of a table6_comparison."""
    return [rows[q]["model"] / rows[q]["paper"] for q in quantities]


def reproduced(ratios, within: float = REPRODUCED_WITHIN) -> bool:
    """Whether every model/paper ratio is within `within` of 1."""
    return not max(abs(r - 1) for r in ratios) > within


def table4_side_by_side(windows_by_case: dict) -> list[dict]:
    """Table 4's bounce rows, paper passive and active beside each case's per-window metrics
    (case name -> windows), in the table's order."""
    return [{"quantity": quantity, "window": window, "paper_passive": TABLE4["passive"][quantity][window],
             "paper_active": TABLE4["active"][quantity][window],
             "model": {n: w[window][quantity] for n, w in windows_by_case.items()}}
            for quantity in ("bounce_acc_p2p", "bounce_p2p") for window in TABLE4_WINDOWS]


def table6_side_by_side(rms_by_case: dict) -> list[dict]:
    """Table 6's rows, paper passive and active beside each case's record RMS (case name -> rms)."""
    rows = []
    for quantity in ("bounce_acc", "bounce", "suspension_travel"):
        model = {n: (strut_mean(r["strut"]) if quantity == "suspension_travel" else r[quantity])
                 for n, r in rms_by_case.items()}
        rows.append({"quantity": quantity, "paper_passive": TABLE6["passive"][quantity],
                     "paper_active": TABLE6["active"][quantity], "model": model})
    return rows


def bump_claims(windows: dict, base_windows: dict) -> dict:
    """The model's counterparts of the paper's bump-case claims, active case `windows` against the
    passive `base_windows` (per-window metrics), on the paper's metric: the mean over Table 4's
    windows of the per-window % change of the peak-to-peak bounce acceleration and bounce, and of the
    settling time (over the windows where its change is defined; None if in none)."""
    def per_window(w, quantity):
        return {name: w[name][quantity] for name in TABLE4_WINDOWS}

    settle = [percent_change(windows[w]["settling_time"], base_windows[w]["settling_time"]) for w in TABLE4_WINDOWS]
    settle = [s for s in settle if s is not None]
    return {"acceleration_p2p_change_pct": mean_window_change(per_window(windows, "bounce_acc_p2p"),
                                                              per_window(base_windows, "bounce_acc_p2p")),
            "displacement_p2p_change_pct": mean_window_change(per_window(windows, "bounce_p2p"),
                                                              per_window(base_windows, "bounce_p2p")),
            "settling_time_change_pct": float(np.mean(settle)) if settle else None}


def random_claims(rms_metrics: dict, base_rms: dict) -> dict:
    """The model's counterpart of the paper's random-case claim: the % change of the record's RMS
    bounce acceleration, active against passive."""
    return {"acceleration_rms_change_pct": percent_change(rms_metrics["bounce_acc"], base_rms["bounce_acc"])}


def largest_passive_difference(rows: list[dict], case: str) -> float:
    """The largest |% difference| of a case's model values from the paper's passive column over the
    rows of table4_side_by_side or table6_side_by_side."""
    return max(abs(percent_change(r["model"][case], r["paper_passive"])) for r in rows)


# ------------------------------------------------------------------------------------------------
# A compare study's cases side by side (metrics.json `scenarios.<s>.comparison`, `preview_effect`)

WINDOW_QUANTITIES = ("bounce_acc_p2p", "bounce_p2p", "pitch_acc_p2p", "roll_acc_p2p", "settling_time")
RMS_QUANTITIES = ("bounce_acc", "bounce", "pitch_acc", "roll_acc")


def case_comparison(per_case: dict, reference: str) -> dict:
    """Per window and for the record's RMS: each case's value and its change against the reference
    (per_case: case -> its metrics, with `windows` {window: WindowMetrics' dict} where it has
    windows and `rms` RmsMetrics' dict). A value at round-off against its family's scale (the
    largest acceleration, or displacement, of the same table over every case) is zero, and a change
    between round-off values is None (models.roundoff)."""
    windows = {name: {w: WindowMetrics.from_dict(v) for w, v in m.get("windows", {}).items()}
               for name, m in per_case.items()}
    rms_of = {name: RmsMetrics.from_dict(m["rms"]) for name, m in per_case.items()}
    out = {"reference": reference, "windows": {}, "rms": {}, "roundoff_relative": roundoff.RELATIVE}
    window_scale = {}
    for quantity in WINDOW_QUANTITIES:
        fam = roundoff.family(quantity)
        members = [q for q in WINDOW_QUANTITIES if fam and roundoff.family(q) == fam] or [quantity]
        window_scale[quantity] = roundoff.scale_of(
            getattr(w, q) for case in windows.values() for w in case.values() for q in members)
    for window in windows[reference]:
        out["windows"][window] = {}
        for quantity in WINDOW_QUANTITIES:
            scale = window_scale[quantity] if roundoff.family(quantity) else None
            r = getattr(windows[reference][window], quantity)
            out["windows"][window][quantity] = {
                name: {"value": roundoff.clean(v, scale) if scale else v, "change_pct": roundoff.change_pct(v, r, scale)}
                for name, v in ((name, getattr(case[window], quantity)) for name, case in windows.items())}
    rms_values = {q: {name: getattr(r, q) for name, r in rms_of.items()} for q in RMS_QUANTITIES}
    rms_values["strut_mean"] = {name: strut_mean(r.strut.to_dict()) for name, r in rms_of.items()}
    for quantity, values in rms_values.items():
        fam = roundoff.family(quantity)
        scale = roundoff.scale_of(v for q, vals in rms_values.items() if roundoff.family(q) == fam for v in vals.values())
        out["rms"][quantity] = {name: {"value": roundoff.clean(v, scale),
                                       "change_pct": roundoff.change_pct(v, values[reference], scale)}
                                for name, v in values.items()}
    return out


def preview_effect(gears: dict, comforts: dict, objective: dict | None) -> list[dict]:
    """For each case with a runway preview (an MPC, `preview` wheelbase or full) whose settings are
    another case's but for `preview: none`: the a_v (m/s², comforts: case -> ComfortSummary's dict)
    and, with the bound, J ((m/s²)², objective: case -> J) of both and the change (%)."""
    out = []
    for name, gear in gears.items():
        if gear.get("preview", "none") == "none":
            continue
        twin = next((other for other, g in gears.items() if g.get("preview") == "none"
                     and {**g, "preview": gear["preview"]} == gear), None)
        if twin is None:
            continue
        a_v = (ComfortTotal.from_dict(comforts[twin]["total"]).a_v, ComfortTotal.from_dict(comforts[name]["total"]).a_v)
        entry = {"with": name, "without": twin, "preview": gear["preview"], "a_v": list(a_v),
                 "a_v_change_pct": 100.0 * (a_v[1] - a_v[0]) / a_v[0]}
        if objective:
            entry["J"] = [objective[twin], objective[name]]
            entry["J_change_pct"] = 100.0 * (objective[name] - objective[twin]) / objective[twin]
        out.append(entry)
    return out


# ------------------------------------------------------------------------------------------------
# The paper's Tables 4 and 6 beside a compare study's cases (metrics.json `scenarios.<s>.reproduction`)

# The paper's claims (models.reference.PAPER_CLAIMS) are set against the model's on the paper's own
# definition of its bump-case claims: the mean over the three windows of each window's % change
# (mean_window_change); the change of the mean peak-to-peak is a different average and is not used.
BUMP_METRIC = "mean over the windows of the per-window % change of peak-to-peak {quantity} (the paper's definition)"
RANDOM_METRIC = "% change of the RMS {quantity} over the record"
BUMP_SHORT = "mean of the per-window % changes, the paper's definition"
RANDOM_SHORT = "% change of the record's RMS"


def sweep_metric(windowed: bool) -> str:
    """What a servo-gain sweep point's score is, in words."""
    return ((BUMP_METRIC if windowed else RANDOM_METRIC).format(quantity="bounce acceleration")
            + ", against G = 0 (the passive gear)")


def paper_side_by_side(kind: str, per_case: dict, base: str, active: list) -> dict:
    """The paper's Table 4 (`kind` "table4": per window) or Table 6 ("table6": RMS over the record)
    beside the passive case `base` and the `active` cases (per_case: case -> its metrics, `windows`
    or `rms`), with each active case's claims on the paper's own metric (bump_claims, random_claims)
    and the paper's claims beside them (models.reference.PAPER_CLAIMS)."""
    if kind == "table4":
        rows = table4_side_by_side({n: per_case[n]["windows"] for n in [base] + active})
        claims = {name: bump_claims(per_case[name]["windows"], per_case[base]["windows"]) for name in active}
        metrics = {"acceleration_p2p_change_pct": BUMP_METRIC.format(quantity="bounce acceleration"),
                   "displacement_p2p_change_pct": BUMP_METRIC.format(quantity="bounce"),
                   "settling_time_change_pct": "mean over the windows of the per-window % change of the settling time"}
        return {"kind": "table4", "table": "Table 4", "passive_case": base, "active_cases": active, "rows": rows,
                "claims": claims, "metrics": metrics, "metric_short": BUMP_SHORT,
                "paper_claims": {k: v for k, v in PAPER_CLAIMS.items() if k.startswith(("bump", "settling"))}}
    rows = table6_side_by_side({n: per_case[n]["rms"] for n in [base] + active})
    claims = {n: random_claims(per_case[n]["rms"], per_case[base]["rms"]) for n in active}
    return {"kind": "table6", "table": "Table 6", "passive_case": base, "active_cases": active, "rows": rows,
            "claims": claims, "metrics": {"acceleration_rms_change_pct": RANDOM_METRIC.format(quantity="bounce acceleration")},
            "metric_short": RANDOM_SHORT,
            "paper_claims": {"random_acceleration_rms_change_pct": PAPER_CLAIMS["random_acceleration_rms_change_pct"]}}


# ------------------------------------------------------------------------------------------------
# A servo-gain sweep point's verdict (metrics.json `servo_gain_sweep.curves[].points[]`)

STABILITY_KEYS = ("accepted", "stable", "reasons", "warnings", "spectral_abscissa", "end_offset", "drift_rate",
                  "valve_at_limit_fraction", "stroke_used")


def sweep_point_verdict(record, verdict: dict) -> dict:
    """What a sweep point carries beside its scored quantities: lift-off (any gear), the largest
    |force| per gear (N), the verdict's keys (STABILITY_KEYS), and accepted / reasons / reason codes
    — the verdict's, and tyre lift-off, which the linear model does not represent. `record`: the
    point's models.records.RecordMetrics; `verdict`: models.stability.assess's dict."""
    lifted = [g for g, v in zip(GEARS, record.lift_off.values()) if v]
    reasons, codes = list(verdict["reasons"]), list(verdict["reason_codes"])
    if lifted:
        reasons.append(f"tyre lift-off ({', '.join(lifted)}): total tyre force ≤ 0, outside what the linear model "
                       "represents")
        codes.append("lift_off")
    return {"lift_off": bool(lifted), "force_abs_max": record.peaks.force_abs_max.to_dict(),
            "stability": {k: verdict.get(k) for k in STABILITY_KEYS if k in verdict},
            "accepted": not reasons, "reasons": reasons, "reason_codes": codes}
