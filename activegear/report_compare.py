"""report.md and figures of a `compare` study: overlaid responses per scenario (the paper's Figs
13–17 and 21–23), side-by-side tables, Tables 4 and 6 rebuilt where the case is the paper's (else
what differs from it), and the servo-gain sweep. Reads the
results and metrics; never simulates.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from activegear.models import analysis as A
from activegear.models.parameters import GEARS
from activegear.models.plant import COUPLINGS
from activegear.models.records import GearPower, PeakMetrics, PerGear
from activegear.models.reference import PAPER_CLAIMS, SOURCE, TABLE4, TABLE6
from activegear.optimize.records import BoundComparison

from .gear import is_active, law_spec
from .report_bound import exact_section
from .report_bound import section as bound_section
from .parallel import ordered_map
from .report import (
    _fmt, _save, _shade_windows, comfort_section, drawing_enabled, image, plot_or_roundoff, reproduction_section,
    roundoff_columns, runway_input_plot, stability_section, static_and_modes, subplots, table, thinned, third_octave_figure,
    variability_section)

QUANTITY_LABELS = {"bounce_acc_p2p": "bounce acceleration p-p (m/s²)", "bounce_p2p": "bounce p-p (m)",
                   "pitch_acc_p2p": "pitch acceleration p-p (rad/s²)", "roll_acc_p2p": "roll acceleration p-p (rad/s²)",
                   "settling_time": "settling time (s)", "bounce_acc": "bounce acceleration RMS (m/s²)",
                   "bounce": "bounce RMS (m)", "pitch_acc": "pitch acceleration RMS (rad/s²)",
                   "roll_acc": "roll acceleration RMS (rad/s²)", "strut_mean": "strut deflection RMS, mean of gears (m)",
                   "suspension_travel": "suspension travel RMS (m)"}


def _pct(value):
    return "–" if value is None else f"{value:+.1f} %"


def overlay_figures(out: Path, scenario, results: dict, case_names: list[str]) -> dict:
    fig_dir = out / "figures"
    figures = {}
    prefix = scenario.name
    first = results[(scenario.name, case_names[0])]
    t = first.t

    fig, ax = subplots(figsize=(8, 3.0))
    note = runway_input_plot(ax, t, first)
    ax.set(xlabel="time (s)", ylabel="u_g (m)", title=f"{prefix}: runway input per gear{note}")
    figures[f"{prefix}: runway input"] = _save(fig, fig_dir / f"{prefix}_runway_input.png")

    fig, axes = subplots(4, 1, figsize=(8, 9), sharex=True)
    case_results = [results[(scenario.name, name)] for name in case_names]
    flat = roundoff_columns(case_results)
    for ax, column, label, unit in zip(axes, ("bounce_acc", "pitch_acc", "roll_acc", "bounce"),
                                       ("bounce acc. (m/s²)", "pitch acc. (rad/s²)", "roll acc. (rad/s²)", "bounce (m)"),
                                       ("m/s²", "rad/s²", "rad/s²", "m")):
        info = flat.get(column)
        if info and info["roundoff"]:
            plot_or_roundoff(ax, t, None, info, unit, color="0.3", lw=0.9)
        else:
            for name, r in zip(case_names, case_results):
                ax.plot(*thinned(t, r[column]), lw=0.9, label=name)
        ax.set_ylabel(label)
        _shade_windows(ax, scenario.windows)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(f"{prefix}: body response (cf. Figs 13–16, 21–23)")
    figures[f"{prefix}: body response"] = _save(fig, fig_dir / f"{prefix}_body_response.png")

    fig, axes = subplots(2, 3, figsize=(10, 5.5), sharex=True, sharey="row")
    for j, g in enumerate(GEARS):
        for name, r in zip(case_names, case_results):
            axes[0, j].plot(*thinned(t, 1e3 * r[f"strut_{g}"]), lw=0.8, label=name)
            axes[1, j].plot(*thinned(t, 1e-3 * r[f"force_{g}"]), lw=0.8, label=name)
        axes[0, j].set_title(g)
        axes[1, j].set_xlabel("time (s)")
    peaks = {g: max(float(np.max(np.abs(r[f"force_{g}"]))) for r in case_results) for g in GEARS}
    largest = max(peaks.values())
    for j, g in enumerate(GEARS):
        if 0 < peaks[g] < 0.02 * largest:
            axes[1, j].text(0.5, 0.85, f"peak {peaks[g]:.2g} N: {peaks[g] / largest:.1e} of the largest gear's,\n"
                            "too small to see on this shared scale", transform=axes[1, j].transAxes,
                            ha="center", va="top", fontsize=7, color="0.3")
    axes[0, 0].set_ylabel("strut deflection (mm)")
    axes[1, 0].set_ylabel("active force (kN)")
    axes[0, 0].legend(fontsize=7, loc="upper right")
    fig.suptitle(f"{prefix}: strut strokes and active forces, one scale per row (cf. Fig. 17)")
    figures[f"{prefix}: struts and forces"] = _save(fig, fig_dir / f"{prefix}_struts_forces.png")
    return figures


REJECTED_MARKER = "X"


def _axis_points(curve: dict, value) -> tuple:
    """(factors, values, accepted) of a curve's G > 0 points that have a value."""
    pts = [p for p in curve["points"] if p["factor"] > 0 and value(p) is not None]
    return [p["factor"] for p in pts], [value(p) for p in pts], [p["accepted"] for p in pts]


def sweep_figure(out: Path, sweep: dict, scenario, paper: bool = True) -> str:
    """Score (the paper's metric, %) and the underlying values against G on a log axis; G = 0 (the
    passive gear, every curve's base) is the horizontal line. Accepted points are dots, rejected
    points (unstable, drifting, over-stroke, lift-off) a large X; scores off the panel's scale sit
    on its edge as triangles."""
    curves = sweep["curves"]
    windowed = "windows" in next((p for p in curves[0]["points"] if "windows" in p), curves[0]["points"][0])
    panels = (list(next(p for p in curves[0]["points"] if "windows" in p)["windows"]) if windowed else ["record"])
    n = 1 + len(panels)
    cols = 2
    rows = (n + 1) // 2
    fig, axes = subplots(rows, cols, figsize=(11, 1.0 + 3.4 * rows), squeeze=False)
    flat = list(axes.ravel())
    for ax in flat[n:]:
        ax.set_visible(False)
    score_ax = flat[0]
    accepted_scores = [p["score"] for c in curves for p in c["points"] if p["factor"] > 0 and p["accepted"]
                       and p.get("score") is not None]
    low = min([-60.0] + [v - 10 for v in accepted_scores])
    high = max([30.0] + [v + 10 for v in accepted_scores])
    colours = {}
    for curve in curves:
        label = f"{curve['coupling']}, sign {curve['valve_sign']:+d}"
        factors, values, ok = _axis_points(curve, lambda p: p.get("score"))
        clipped = [min(max(v, low), high) for v in values]
        line, = score_ax.plot(factors, clipped, lw=1.2, label=label)
        colours[label] = line.get_color()
        _markers(score_ax, factors, clipped, ok, line.get_color(), off=[v != c for v, c in zip(values, clipped)])
    score_ax.axhline(0.0, color="0.3", lw=1, label="G = 0 (passive gear)")
    claim = PAPER_CLAIMS["bump_acceleration_p2p_change_pct" if windowed else "random_acceleration_rms_change_pct"]
    if paper:  # the paper's numbers only beside the paper's case
        score_ax.axhline(claim, color="k", ls="--", lw=1, label=f"paper's claim {claim:+.1f} %")
    score_ax.set_ylim(low - 2, high + 2)
    score_ax.set_xscale("log")
    score_ax.set(xlabel="G / G_default (log)", ylabel="score (%)",
                 title="score: mean of per-window % changes" if windowed else "score: % change of RMS")
    score_ax.legend(fontsize=7, loc="lower left")
    for ax, panel in zip(flat[1:n], panels):
        for curve in curves:
            label = f"{curve['coupling']}, sign {curve['valve_sign']:+d}"
            value = ((lambda p, w=panel: p["windows"][w]["bounce_acc_p2p"] if "windows" in p else None) if windowed
                     else (lambda p: p["rms"]["bounce_acc"] if "rms" in p else None))
            factors, values, ok = _axis_points(curve, value)
            ax.plot(factors, values, lw=1.2, color=colours[label])
            _markers(ax, factors, values, ok, colours[label])
        base = next(p for p in curves[0]["points"] if p["factor"] == 0)
        if not base.get("diverged"):
            ax.axhline(base["windows"][panel]["bounce_acc_p2p"] if windowed else base["rms"]["bounce_acc"],
                       color="0.3", lw=1, label="G = 0 (passive gear)")
        reference = (TABLE4["active"]["bounce_acc_p2p"].get(panel), TABLE4["passive"]["bounce_acc_p2p"].get(panel)) \
            if windowed else (TABLE6["active"]["bounce_acc"], TABLE6["passive"]["bounce_acc"])
        if paper and reference[0] is not None and (windowed or scenario.is_paper_random()):
            ax.axhline(reference[0], color="k", ls="--", lw=1, label="paper, active")
            ax.axhline(reference[1], color="k", ls=":", lw=1, label="paper, passive")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set(xlabel="G / G_default (log)", title=f"window {panel}" if windowed else "whole record",
               ylabel="bounce acc. p-p (m/s²)" if windowed else "bounce acc. RMS (m/s²)")
        ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(f"{scenario.name}: servo-gain sweep of case {sweep['case']}\n"
                 f"dots accepted, {REJECTED_MARKER} rejected (unstable, drifting, over-stroke or tyre lift-off), "
                 "triangles off scale", fontsize=10)
    return _save(fig, out / "figures" / f"{scenario.name}_servo_gain_sweep.png")


def _markers(ax, factors, values, accepted, colour, off=None):
    """The points of one curve, one plot call per kind (off scale, accepted, rejected): a Line2D per
    point would cost the figure its layout time."""
    off = off or [False] * len(factors)
    kinds = {"up": ("^", 7, "none"), "down": ("v", 7, "none"), "ok": ("o", 4, colour), "rejected": (REJECTED_MARKER, 8, colour)}
    groups = {k: ([], []) for k in kinds}
    for f, v, ok, o in zip(factors, values, accepted, off):
        key = ("up" if v > 0 else "down") if o else ("ok" if ok else "rejected")
        groups[key][0].append(f)
        groups[key][1].append(v)
    for key, (xs, ys) in groups.items():
        if xs:
            marker, size, face = kinds[key]
            ax.plot(xs, ys, marker, color=colour, ms=size, mfc=face, ls="none")


def comparison_tables(entry: dict) -> list[str]:
    comp = entry["comparison"]
    names = entry["cases"]
    parts = []
    if comp["windows"]:
        header = ["quantity", "window"] + [f"{n}" for n in names] + [f"{n} vs {comp['reference']}" for n in names
                                                                     if n != comp["reference"]]
        rows = []
        for window, quantities in comp["windows"].items():
            for q, per in quantities.items():
                rows.append([QUANTITY_LABELS[q], window] + [_fmt(per[n]["value"]) for n in names]
                            + [_pct(per[n]["change_pct"]) for n in names if n != comp["reference"]])
        parts += [table(header, rows), ""]
    header = ["RMS over the record"] + names + [f"{n} vs {comp['reference']}" for n in names if n != comp["reference"]]
    rows = [[QUANTITY_LABELS[q]] + [_fmt(per[n]["value"]) for n in names]
            + [_pct(per[n]["change_pct"]) for n in names if n != comp["reference"]] for q, per in comp["rms"].items()]
    parts += [table(header, rows), ""]
    return parts


CLAIM_LABELS = {
    "acceleration_p2p_change_pct": ("peak-to-peak bounce acceleration", "bump_acceleration_p2p_change_pct"),
    "displacement_p2p_change_pct": ("peak-to-peak bounce", "bump_displacement_p2p_change_pct"),
    "settling_time_change_pct": ("settling time", "settling_time_change_pct"),
    "acceleration_rms_change_pct": ("RMS bounce acceleration", "random_acceleration_rms_change_pct")}


def _verdict_text(stability: dict | None) -> str:
    if not stability:
        return "–"
    return "accepted" if stability.get("accepted") else "**rejected** (" + short_reasons(stability) + ")"


def reproduction_tables(rep: dict, stabilities: dict | None = None) -> list[str]:
    active = rep["active_cases"]
    base = rep["passive_case"]
    stabilities = stabilities or {}
    header = ["quantity"] + (["window"] if rep["kind"] == "table4" else []) + \
        ["paper passive", f"model {base}", "diff"] + ["paper active"] + [f"model {n}" for n in active] + \
        [f"diff {n}" for n in active]
    rows = []
    for r in rep["rows"]:
        diff = A.percent_change(r["model"][base], r["paper_passive"])
        row = [QUANTITY_LABELS.get(r["quantity"], r["quantity"])] + ([r["window"]] if "window" in r else [])
        row += [_fmt(r["paper_passive"]), _fmt(r["model"][base]), _pct(diff), _fmt(r["paper_active"])]
        row += [_fmt(r["model"][n]) for n in active]
        row += [_pct(A.percent_change(r["model"][n], r["paper_active"])) for n in active]
        rows.append(row)
    parts = [table(header, rows), ""]
    claim_rows = []
    for name, claims in rep["claims"].items():
        for key, value in claims.items():
            label, paper_key = CLAIM_LABELS[key]
            claim_rows.append([label, rep.get("metrics", {}).get(key, ""), name, _pct(rep["paper_claims"].get(paper_key)),
                               _pct(value), _verdict_text(stabilities.get(name))])
    parts += ["Active against passive, the paper's claims beside the model's, each on the paper's own metric:", "",
              table(["change", "metric", "case", "paper", "model", "stability verdict"], claim_rows), ""]
    return parts


def paper_case_lines(check: dict | None) -> list[str]:
    """The report's word on whether a scenario is the paper's case (kinds.compare.paper_case_of_cases):
    'Not the paper's case: <differences>' instead of the rebuilt table when it is not; the cases left
    out of the table when it is."""
    if not check:
        return []
    if not check["paper_case"]:
        return [f"**Not the paper's case** ({check['table']} is not rebuilt, and nothing here is compared with the "
                f"paper's numbers): " + "; ".join(check["differences"]) + ".", ""]
    excluded = check.get("excluded_cases") or {}
    if not excluded:
        return []
    return ["Left out of the paper's table (not on the paper's aircraft): "
            + "; ".join(f"`{n}`: {', '.join(d)}" for n, d in excluded.items()) + ".", ""]


def write_compare_report(out: Path, study: dict, scenarios, results: dict, top: dict, gears: dict, parameters,
                         bode: dict | None = None) -> None:
    """report.md and figures of a compare study. study: the resolved study; scenarios: its Scenarios;
    results: (scenario name, case name) -> result; gears: case name -> gear description as built;
    parameters: the study's aircraft; bode: (scenario name, case name) -> {gear: (ω, L(jω))}, the
    active cases' Bode data (the result's context; None: no Bode figures)."""
    parts = [f"# {study['name']}", "", study.get("description") or "", "",
             f"Kind `compare`: {len(gears)} cases on {len(scenarios)} scenario(s). Reference case "
             f"`{study['reference_case']}`. Source of the paper's numbers: {SOURCE}.", ""]
    parts += summary(study, scenarios, top)
    parts += ["## Cases", ""] + cases_table(gears)
    figures = draw_figures(out, scenarios, results, top)
    for scenario in scenarios:
        entry = top["scenarios"][scenario.name]
        names = entry["cases"]
        case_metrics = {n: top["cases"][_folder(scenario, n, len(scenarios))] for n in names}
        stabilities = {n: m.get("stability") for n, m in case_metrics.items() if is_active(m.get("gear"))}
        parts += [f"## Scenario `{scenario.name}`: {scenario.runway_data['type']} at {scenario.runway_data['speed']:g} m/s, "
                  f"{scenario.grid.duration:g} s", ""]
        parts += paper_case_lines(entry.get("paper_case"))
        if "reproduction" in entry:
            rep = entry["reproduction"]
            parts += [f"### The paper's {rep['table']} rebuilt", ""]
            parts += reproduction_tables(rep, stabilities)
        passive = next((m for m in case_metrics.values() if "reproduction" in m), None)
        if passive is not None:
            parts += demote(reproduction_section(passive) + variability_section(passive))
        parts += ["### Side by side", ""]
        parts += comparison_tables(entry)
        lifted = {n: [g for g, v in zip(GEARS, PerGear.of(m["lift_off"]).values()) if v] for n, m in case_metrics.items()}
        if any(lifted.values()):
            parts += ["**Tyre lift-off** (total tyre force ≤ 0, outside what the linear model represents): "
                      + "; ".join(f"{n}: {', '.join(g)}" for n, g in lifted.items() if g), ""]
        parts += stability_section(stabilities, level="###")
        from .report_margins import margins_section  # issue 23: loop margins and a Bode plot per active gear
        parts += margins_section(out, case_metrics, {n: b for (sc, n), b in (bode or {}).items() if sc == scenario.name},
                                 f"{scenario.name}_", title_prefix=f"{scenario.name}: ")
        comforts = {n: m["comfort"] for n, m in case_metrics.items()}
        parts += comfort_section(comforts, level="###")
        parts += image(f"{scenario.name}: 1/3-octave", figures[(scenario.name, "third_octave")])
        for title, rel in figures[(scenario.name, "overlays")].items():
            parts += image(title, rel)
        if "servo_gain_sweep" in entry:
            sweep = entry["servo_gain_sweep"]
            rel = figures[(scenario.name, "sweep")]
            listed = ", ".join(f"{p['factor']:g}" for p in sweep["curves"][0]["points"] if not p.get("extended"))
            parts += ["### Servo-gain sweep", "",
                      f"Case `{sweep['case']}` with its G scaled ({listed} ×, and further where a curve was still "
                      f"improving), for each valve sign and actuator coupling, `{sweep['integrator']}` path, "
                      f"{sweep['wall_s']:.1f} s. Score: {sweep['metric']}. First panel: the score"
                      + (", with the paper's claim dashed" if paper_lines(entry) else "")
                      + "; the others: the peak-to-peak (or RMS) bounce acceleration itself"
                      + (", with the paper's active value dashed and its passive value dotted" if paper_lines(entry)
                         else " (not the paper's case: no paper values drawn)")
                      + ". The horizontal line is G = 0.", ""]
            parts += image("servo-gain sweep", rel)
            parts += sweep_summary(sweep)
            rep = entry.get("reproduction")
            change = None
            if rep:
                claims = rep["claims"].get(sweep["case"], {})
                change = claims.get("acceleration_p2p_change_pct", claims.get("acceleration_rms_change_pct"))
            main_load = parameters.static_state()["strut_load"][1]
            parts += sweep_verdict(sweep, rep, change, main_load)
            parts += sweep_points_table(sweep)
        if entry.get("coupling_audit"):
            parts += coupling_audit_section(entry["coupling_audit"], parameters)
        parts += controllers_section(case_metrics, entry.get("preview_effect") or [])
        if entry.get("optimal_control"):
            parts += optimal_control_section(entry["optimal_control"])
            parts += image(f"{scenario.name}: share of the bound", figures.get((scenario.name, "bound")))
            extra = entry["optimal_control"].get("controllers") or {}
            if extra:
                types = {m["gear"]["type"] for m in extra.values()}
                title = "MPC" if "mpc" in types else "Further controllers"
                parts += [f"### {title}", "",
                          f"Run on this scenario only, beside the bound: {', '.join(f'`{n}`' for n in extra)} "
                          "(`optimal_control.controllers`), in the comfort table above (a_v, a_w per axis, J beside them).", ""]
                parts += controllers_section(extra, [], heading=False)
                parts += stability_section({n: m.get("stability") for n, m in extra.items()}, level="####")
    parts += static_and_modes(top["cases"][next(iter(top["cases"]))])
    (out / "report.md").write_text("\n".join(parts))


FIGURES = ("third_octave", "overlays", "sweep", "bound")


def draw_figures(out: Path, scenarios, results: dict, top: dict) -> dict:
    """Every figure of the report, drawn on every core (activegear.parallel: each figure is a
    task; matplotlib's layout and PNG rendering, not the plotting, is the cost): {(scenario name,
    figure): relative path, or {title: path} for the overlays}. Nothing when figures are off."""
    optional = {"sweep": "servo_gain_sweep", "bound": "optimal_control"}
    tasks = [(scenario.name, what) for scenario in scenarios for what in FIGURES
             if what not in optional or top["scenarios"][scenario.name].get(optional[what])]
    if not drawing_enabled():
        return {task: ({} if task[1] == "overlays" else None) for task in tasks}
    context = (out, {s.name: s for s in scenarios}, results, top, len(scenarios))
    return dict(zip(tasks, ordered_map(draw_figure, context, tasks)))


def draw_figure(context, task):
    """One figure of draw_figures (a module-level task, so that a worker process can run it)."""
    out, scenarios, results, top, n_scenarios = context
    name, what = task
    scenario, entry = scenarios[name], top["scenarios"][name]
    if what == "third_octave":
        comforts = {n: top["cases"][_folder(scenario, n, n_scenarios)]["comfort"] for n in entry["cases"]}
        return third_octave_figure(out / "figures" / f"{name}_third_octave.png", comforts,
                                   f"{name}: 1/3-octave bounce acceleration (cf. Figs 18, 24)")
    if what == "overlays":
        return overlay_figures(out, scenario, results, entry["cases"])
    if what == "bound":
        return bound_figure(out / "figures" / f"{name}_bound_share.png", entry["optimal_control"], name)
    return sweep_figure(out, entry["servo_gain_sweep"], scenario, paper=paper_lines(entry))


def paper_lines(entry: dict) -> bool:
    """Whether the sweep's figure and text set the paper's numbers beside it: only where the paper's
    table is rebuilt, i.e. the scenario is the paper's case (kinds.compare.paper_case_of_cases)."""
    return "reproduction" in entry


def cases_table(cases: dict) -> list[str]:
    """One row per case: its gear type and the columns its law's summary gives (models.controllers:
    LawSpec.summary), the union of every case's columns in order of appearance, '–' where a case's
    law has no such setting."""
    summaries = [(name, description["type"], law_spec(description).summary(description))
                 for name, description in cases.items()]
    columns = list(dict.fromkeys(label for _, _, summary in summaries for label in summary))
    if not columns:
        columns = ["settings"]
    rows = [[name, kind] + [summary.get(c, "–") for c in columns] for name, kind, summary in summaries]
    return [table(["case", "gear"] + columns, rows), ""]


def demote(lines: list[str]) -> list[str]:
    """Headings one level down, to nest a simulate-report section inside a scenario."""
    return ["#" + line if line.startswith("#") else line for line in lines]


def summary(study, scenarios, top: dict) -> list[str]:
    """The findings first: passive agreement, active claims against the model, the sweep's best
    accepted point (or that none is accepted)."""
    lines = []
    for scenario in scenarios:
        entry = top["scenarios"][scenario.name]
        rep = entry.get("reproduction")
        check = entry.get("paper_case")
        if check and not check["paper_case"]:
            lines.append(f"- `{scenario.name}`: not the paper's case ({check['table']} not rebuilt): "
                         + "; ".join(check["differences"]))
        if not rep:
            continue
        base = rep["passive_case"]
        worst = A.largest_passive_difference(rep["rows"], base)
        lines.append(f"- `{scenario.name}` ({rep['table']}): passive gear within {worst:.1f} % of the paper's passive "
                     "column (largest difference)." if worst < 10 else
                     f"- `{scenario.name}` ({rep['table']}): passive gear differs from the paper's passive column by up "
                     f"to {worst:.0f} % (see below).")
        short = rep.get("metric_short", "")
        for name, claims in rep["claims"].items():
            for key, value in claims.items():
                label, paper_key = CLAIM_LABELS[key]
                lines.append(f"  - `{name}`, {label}: model {_pct(value)}, paper {_pct(rep['paper_claims'][paper_key])} "
                             f"({short})")
        sweep = entry.get("servo_gain_sweep")
        if sweep:
            for coupling in COUPLINGS:
                curves, best = A.best_curve(sweep["curves"], coupling)
                if not curves:
                    continue
                if best is None:
                    lines.append(f"  - servo-gain sweep under `{coupling}` coupling: no point with G > 0 is accepted "
                                 "(every one unstable, drifting, over-stroke or lifting a tyre): no best")
                elif best["best"]["change_pct"] >= 0:
                    lines.append(f"  - servo-gain sweep under `{coupling}` coupling: no accepted point improves on the "
                                 f"passive gear (the smallest change is {_pct(best['best']['change_pct'])}, valve sign "
                                 f"{best['valve_sign']:+d}, G × {best['best']['factor']:g}; {sweep['metric_short']})")
                else:
                    lines.append(f"  - best accepted point of the servo-gain sweep under `{coupling}` coupling: "
                                 f"{_pct(best['best']['change_pct'])} (valve sign {best['valve_sign']:+d}, "
                                 f"G × {best['best']['factor']:g}; {sweep['metric_short']})")
        audit = (entry.get("coupling_audit") or {}).get("audited")
        if audit:
            lines.append(f"  - the `paper` coupling's actuators put a net external vertical force of up to "
                         f"{audit['net_force']['peak_N'] / 1e3:.1f} kN ({100 * audit['net_force']['peak_over_weight']:.0f} % "
                         f"of the weight) on the aircraft; the same forces with their reaction give "
                         f"{_pct(audit['replay_consistent']['score'])} instead of {_pct(audit['closed_loop_score'])} "
                         f"(G × {audit['factor']:g}, valve sign {audit['valve_sign']:+d})"
                         + ("" if (audit.get("replay_check") or {}).get("reproduces", True) else
                            "; but the replay does not reproduce the closed loop (see the coupling audit)"))
    return (["## Summary", ""] + lines + [""]) if lines else []


def _folder(scenario, name, n_scenarios):
    return name if n_scenarios == 1 else f"{scenario.name}-{name}"


SHORT_REASONS = {"diverged": "diverged", "unstable": "unstable", "no_return": "does not return to equilibrium",
                 "over_stroke": "over-stroke", "lift_off": "tyre lift-off"}
"""A few words per reason code (models.stability.REASON_CODES and the sweep's lift_off, diverged)."""


def short_reasons(verdict: dict) -> str:
    """The verdict's (or a sweep point's) reasons in a few words each, from its reason codes."""
    return ", ".join(SHORT_REASONS[c] for c in dict.fromkeys(verdict.get("reason_codes", [])))


def point_verdict(point: dict) -> str:
    if point["accepted"]:
        return "accepted"
    return "**rejected**: " + short_reasons(point)


def _force_peak(point: dict):
    values = [v for v in point["force_abs_max"].values() if v is not None]
    return max(values) if values else None


def sweep_summary(sweep: dict) -> list[str]:
    rows = []
    for curve in sweep["curves"]:
        best, end = curve["best"], curve.get("ends", {})
        ends = {"turned": f"score turns at × {end.get('factor', 0):g}",
                "rejected": f"rejected from × {end.get('factor', 0):g}",
                "max_factor": f"still improving at max_factor × {end.get('factor', 0):g}",
                }.get(end.get("reason"), f"still improving at × {end.get('factor', 0):g}")
        n_rejected = sum(1 for p in curve["points"] if p["factor"] > 0 and not p["accepted"])
        n_points = sum(1 for p in curve["points"] if p["factor"] > 0)
        if best is None:
            rows.append([curve["coupling"], f"{curve['valve_sign']:+d}", "none accepted", "–", "–", "–",
                         f"{n_rejected} of {n_points}", ends])
            continue
        rows.append([curve["coupling"], f"{curve['valve_sign']:+d}", f"{best['factor']:g}", _pct(best["score"]),
                     _pct(best.get("displacement_change_pct")), _fmt(max(best["force_abs_max"].values())),
                     f"{n_rejected} of {n_points}", ends])
    return [f"Best accepted point of each curve (score: {sweep['metric']}; G = 0 is the passive gear; rejected "
            "points — unstable, not returning to equilibrium, over-stroke, tyre lift-off or diverged — are never a "
            "best):", "",
            table(["coupling", "valve sign", "G factor", "score (bounce acc.)", "same metric, bounce",
                   "peak |force| (N)", "rejected points", "improvement ends"], rows), ""]


def sweep_points_table(sweep: dict) -> list[str]:
    """Every point of the sweep with its verdict; the full reasons of each curve's first rejected point."""
    rows, first = [], []
    for curve in sweep["curves"]:
        seen = False
        for p in curve["points"]:
            rows.append([curve["coupling"], f"{curve['valve_sign']:+d}", f"{p['factor']:g}" + (" (ext.)" if p.get("extended") else ""),
                         _pct(p.get("score")), _pct(p.get("displacement_score")), _fmt(_force_peak(p)),
                         "–" if p.get("lift_off") is None else ("**yes**" if p["lift_off"] else "no"), point_verdict(p)])
            if not p["accepted"] and not seen:
                seen = True
                first.append(f"- `{curve['coupling']}`, sign {curve['valve_sign']:+d}, G × {p['factor']:g}: "
                             + "; ".join(p["reasons"]))
    parts = ["#### Every point of the sweep, with its verdict", "",
             table(["coupling", "valve sign", "G factor", "score (bounce acc.)", "same metric, bounce", "peak |force| (N)",
                    "lift-off", "verdict"], rows), ""]
    if first:
        parts += ["The first rejected point of each curve, in full:", ""] + first + [""]
    return parts


def sweep_verdict(sweep: dict, rep: dict | None, default_change: float | None, static_load: float) -> list[str]:
    """Plain statement of what the sweep shows against the paper's claimed reduction, on its metric,
    from accepted points only."""
    if rep is None:
        return []
    claim_key = "bump_acceleration_p2p_change_pct" if rep["kind"] == "table4" else "random_acceleration_rms_change_pct"
    claim = rep["paper_claims"][claim_key]
    lines = [f"**Verdict ({rep['table']}; {sweep['metric']}).** With the paper's gains and the default actuator "
             f"the active gear changes the bounce acceleration by {_pct(default_change)} (paper: {_pct(claim)})."]
    for coupling in COUPLINGS:
        curves, best = A.best_curve(sweep["curves"], coupling)
        if not curves:
            continue
        if best is None:
            lines.append(f"Under `{coupling}` coupling no point with G > 0 is accepted: the sweep has no result to set "
                         f"against the paper's {_pct(claim)}.")
            continue
        b = best["best"]
        force = max(b["force_abs_max"].values())
        reached = A.claim_reached(b["change_pct"], claim)
        lines.append(f"Under `{coupling}` coupling the best accepted point is {_pct(b['change_pct'])}"
                     + (" — no improvement on the passive gear" if b["change_pct"] >= 0 else "") + " (valve sign "
                     f"{best['valve_sign']:+d}, G × {b['factor']:g}, peak force {force / 1e3:.1f} kN = "
                     f"{force / static_load:.2f} × the main gear's static load): the paper's {_pct(claim)} is "
                     + ("reached." if reached else "not reached by any accepted point of the sweep."))
        beyond = [p for c in curves for p in c["points"] if not p["accepted"] and p.get("score") is not None
                  and p["score"] < b["change_pct"]]
        if beyond:
            p = min(beyond, key=lambda p: p["score"])
            lines.append(f"(A rejected point goes to {_pct(p['score'])} at G × {p['factor']:g}: "
                         f"{short_reasons(p)} — not a result.)")
    return [" ".join(lines), ""]


def coupling_audit_section(audit: dict, parameters) -> list[str]:
    """What the paper's coupling is, in numbers from this run (kinds.compare.coupling_audit)."""
    parts = ["### What the paper's coupling does", "",
             "`coupling: paper` is eqs 1–12 as printed: gear i's actuator force enters the i-th body equation "
             "(−F_nose in bounce, −F_left and −F_right as moments in pitch and roll) and +F in each wheel's. With "
             "B_a = [−I; I] the translational rows (bounce and the three wheels) sum to F_left + F_right: the "
             "actuators push on the aircraft-and-gears system from outside. `consistent` (B_a = [Tᵀ; −I]) is an "
             "internal force between fuselage and wheel, whose translational rows sum to zero.", ""]
    signs = audit.get("signs", {})
    plus, minus = signs.get("+1"), signs.get("-1")
    if plus is not None:
        first = plus.get("first_rejected")
        if first is not None:
            unstable = plus["unstable_factors"]
            parts += [f"With the valve sign the equations print (+1 in this project's convention: Q = F, l from eqs "
                      f"19–21) the `paper` loop is rejected from G × {first['factor']:g} on ("
                      + short_reasons(first) + "). Rejected factors: "
                      + ", ".join(f"{f:g}" for f in plus["rejected_factors"]) + "."
                      + (" The verdict finds the loop unstable (or diverging) at G × " + ", ".join(f"{f:g}" for f in unstable)
                         + ": it grows until the valve limit, the strut travel or tyre lift-off bounds it." if unstable
                         else ""), "",
                      "In full, at the first rejected factor:", ""] + [f"- {r}" for r in first["reasons"]] + [""]
        else:
            parts += ["With the valve sign the equations print (+1) every `paper` point of the sweep is accepted.", ""]
    if minus is not None and minus.get("best"):
        parts += [f"The reduction needs the strut-extending sign of the paper's §4 text (−1 here): best accepted "
                  f"point {_pct(minus['best']['score'])} at G × {minus['best']['factor']:g}.", ""]
    audited = audit.get("audited")
    if not audited:
        parts += ["No `paper`-coupling point of the sweep is accepted: nothing to audit.", ""]
        return parts
    net, cons = audited["net_force"], audited["net_force_if_consistent"]
    parts += [f"Audited point: `paper` coupling, valve sign {audited['valve_sign']:+d}, G × {audited['factor']:g} "
              f"(closed loop {_pct(audited['closed_loop_score'])}; {audit['metric']}).", "",
              table(["quantity", "value"], [
                  ["peak actuator force, largest gear (N)", net["actuator_force_peak_N"]],
                  ["net external vertical force on aircraft and gears, peak (N)", net["peak_N"]],
                  ["the same, RMS over the record (N)", net["rms_N"]],
                  ["weight M·g + unsprung weights (N)", net["weight_N"]],
                  ["peak net force / weight", f"{100 * net['peak_over_weight']:.1f} %"],
                  ["net force of the same actuator forces under `consistent` coupling, peak (N)", cons["peak_N"]]]), "",
              "The same force histories replayed open loop, as prescribed inputs of the plant:", "",
              table(["record", "score (bounce acc.)", "same metric, bounce", "what it shows"], [
                  ["closed loop, `paper` coupling", _pct(audited["closed_loop_score"]),
                   _pct(audited.get("closed_loop_displacement_score")), "the sweep's point"],
                  ["replay, `paper` coupling (as the closed loop)", _pct(audited["replay_paper"]["score"]),
                   _pct(audited["replay_paper"]["displacement_score"]), replay_label(audited.get("replay_check"))],
                  ["replay, `consistent` coupling (the forces with their reaction)",
                   _pct(audited["replay_consistent"]["score"]), _pct(audited["replay_consistent"]["displacement_score"]),
                   "what these forces do as a physical actuator"]]), ""]
    check = audited.get("replay_check")
    if check and not check["reproduces"]:
        parts += ["**The replay under `paper` coupling does not reproduce the closed loop** (" + replay_gaps(check)
                  + "): the replayed forces are not the closed loop's, and the `consistent` replay's numbers "
                    "below are not a measure of the missing reaction.", ""]
    gap = audited.get("reduction_from_missing_reaction_pct_points")
    if gap is not None:
        parts += [f"Of the closed loop's {_pct(audited['closed_loop_score'])}, {abs(gap):.1f} percentage points "
                  f"{'come from' if gap > 0 else 'are lost through'} the missing reaction: with it the same forces give "
                  f"{_pct(audited['replay_consistent']['score'])}.", ""]
    return parts


def replay_gaps(check: dict) -> str:
    """Each score of a replay check (models.coupling_audit.replay_agreement): replay against closed
    loop, the difference and the tolerance, in percentage points."""
    names = {"score": "bounce acc.", "displacement_score": "bounce"}
    out = []
    for key, entry in check["scores"].items():
        if entry.get("difference") is None:
            out.append(f"{names.get(key, key)}: not comparable")
        else:
            out.append(f"{names.get(key, key)} {entry['replay']:+.4g} % against {entry['closed_loop']:+.4g} %, "
                       f"{abs(entry['difference']):.2g} points apart, tolerance {entry['tolerance']:.2g}")
    return "; ".join(out)


def replay_label(check: dict | None) -> str:
    """What the `paper` replay shows, from its numbers: it reproduces the closed loop only when every
    score is within the replay's tolerance of the closed loop's (models.coupling_audit.replay_agreement)."""
    if not check:
        return "not checked against the closed loop (a record written before the check)"
    if check["reproduces"]:
        return ("reproduces the closed loop, every score within its tolerance, the replay's own interpolation "
                "error (" + replay_gaps(check) + ")")
    return "**does not reproduce** the closed loop: " + replay_gaps(check)


def optimal_control_section(entry: dict) -> list[str]:
    """"What optimisation changes": every case and the optimal-control bound in a_v and the weighted
    RMS per axis (the headline: the bound's a_v reduction), J beside them as a mean square."""
    bound = BoundComparison.from_dict(entry)
    w, solver = bound.weights, bound.solver
    limits = " / ".join(f"{bound.force_limit[g] / 1e3:.1f}" for g in GEARS)
    return ["### What optimisation changes", "",
            f"The **optimal-control bound**: the force history per gear, held over {1e3 * bound.control_interval:g} ms, "
            "that minimises the comfort objective below over the whole record with full knowledge of the runway, "
            f"within the actuator's reach ({limits} kN nose / left / right), the struts' travel and tyre contact: one "
            f"convex QP on the linear plant ({solver.name}: "
            + ("converged" if solver.success else f"status {solver.status}")
            + f" in {solver.iterations} iterations), its forces re-simulated ({bound.resimulation} path). "
            f"Objective J = {w['bounce']:g}·(a_w,z)² + {w['pitch']:g}·(0.40·a_w,pitch)² + {w['roll']:g}·(0.63·a_w,roll)² "
            f"+ {w['force']:g}·Σ mean (F/F_max)² (m/s²)², a mean square, each case scored by the same code. No "
            "controller can go below the bound on this runway in J; the share column is the share of the bound's "
            f"a_v reduction below `{bound.reference_case}` that a case reaches.", "",
            *bound_section(bound.comfort_comparison),
            *[line.replace("## Objective J scored exactly", "#### Objective J scored exactly")
              for line in exact_section(bound.exact_objective)],
            "PID gains tuned for the same comfort measure (a_v, whose square is J without the force term at unit "
            "weights): `studies/optimize_gains_bump.yaml`; the passive strut redesigned: "
            "`studies/optimize_design.yaml`; the bound against more controllers: `studies/optimal_control_bump.yaml`.",
            ""]


def bound_figure(path: Path, entry: dict, scenario: str) -> str:
    """Each case's a_v against the optimal-control bound's (left) and the share of the bound's a_v
    reduction below the reference case it reaches (right)."""
    comparison = entry["comfort_comparison"]
    rows, shares = comparison["cases"], comparison["share_of_bound_a_v_reduction"]
    names = [n for n in rows if n != "bound"]
    fig, (left, right) = subplots(1, 2, figsize=(10, 0.5 * len(names) + 1.8))
    y = np.arange(len(names))
    left.barh(y, [rows[n]["a_v_m_s2"] for n in names], color="C0")
    left.axvline(rows["bound"]["a_v_m_s2"], color="k", ls="--", lw=1.2, label=f"bound {rows['bound']['a_v_m_s2']:.3g}")
    left.set(yticks=y, yticklabels=names, xlabel="a_v (m/s²)", title="point vibration total value (lower is better)")
    left.invert_yaxis()
    left.legend(fontsize=8, loc="lower right")
    values = [100 * shares[n] if shares.get(n) is not None else 0.0 for n in names]
    right.barh(y, values, color=["C2" if v >= 0 else "C3" for v in values])
    right.axvline(100, color="k", ls="--", lw=1.2)
    right.axvline(0, color="0.5", lw=0.8)
    right.set(yticks=y, yticklabels=[], xlabel=f"% of the bound's a_v reduction below `{comparison['reference_case']}`",
              title="share of the bound reached (a_v)")
    right.invert_yaxis()
    fig.suptitle(f"{scenario}: how much of the optimal-control bound each controller reaches")
    return _save(fig, path, layout="tight")  # bars named by case: names of any length


def _ms(record: dict, key: str) -> str:
    value = (record.get("solve_ms") or {}).get(key)
    return "–" if value is None or not np.isfinite(value) else f"{value:.3g}"


def _binding(record: dict) -> str:
    """An MPC's binding steps: their share and the solve times of those steps; '–' for other laws."""
    if "binding_share" not in record:
        return "–"
    times = record.get("binding_solve_ms") or {}
    share = f"{record.get('binding_steps', 0)} ({100 * record['binding_share']:.0f} %)"
    if not times.get("steps"):
        return share
    return share + " (" + " / ".join(f"{times[k]:.2g}" for k in ("median", "p95", "max")) + ")"


def controllers_section(case_metrics: dict, preview_effect: list, heading: bool = True) -> list[str]:
    """Every active case's effort, limits and, for a sampled law, its solve times against its
    control interval: the force peak, the actuator power, the stroke used, the least tyre force,
    the slack-active steps and failed solves of an MPC; then what the runway preview changes."""
    active = {n: m for n, m in case_metrics.items() if is_active(m.get("gear"))}
    if not active:
        return []
    rows = []
    for name, m in active.items():
        peaks = PeakMetrics.from_dict(m["peaks"])
        power = GearPower.from_dict(m["actuator_power_W"]) if m.get("actuator_power_W") else None
        stroke = (m.get("stability") or {}).get("stroke", {})
        used = max((v.get("used", 0.0) for v in stroke.values()), default=None)
        record = m.get("controller") or {}
        interval = record.get("control_interval")
        rows.append([name, m["gear"]["type"],
                     " / ".join(f"{f / 1e3:.3g}" for f in peaks.force_abs_max.values()),
                     " / ".join(f"{getattr(power, g).rms / 1e3:.3g}" for g in GEARS) if power else "–",
                     "–" if used is None else f"{100 * used:.0f} %",
                     f"{min(peaks.tyre_force_min.values()) / 1e3:.3g}",
                     "continuous" if interval is None else f"{1e3 * interval:g}",
                     _ms(record, "median"), _ms(record, "p95"), _ms(record, "max"),
                     "–" if interval is None else str(record.get("slack_active_steps", 0)),
                     _binding(record),
                     "–" if interval is None else str(record.get("failed_solves", 0))])
    parts = (["### Controllers: effort, limits and solve times", ""] if heading else []) + [
             "Per active case: the peak force and the RMS actuator power P = F·ṡ per gear (nose / left / right), the "
             "largest share of a strut's travel used, the least total tyre force (≤ 0: lift-off), and for a law "
             "sampled at a control interval the wall time of one call (an MPC: one QP solve) — median, 95th "
             "percentile and largest, on this machine — with the steps where a soft constraint's slack was active "
             "and, for an MPC, the steps where a stroke, tyre or rate row bound (their share, and the median / 95th "
             "percentile / largest solve of those steps), and the solves that failed: an iteration cap hit is a "
             "failed solve, never applied (the previous plan's next move, else the LQR move, clipped, is applied "
             "instead). A call slower than its interval could not run in real time here.", "",
             table(["case", "law", "peak force (kN)", "RMS power (kW)", "stroke used", "least tyre force (kN)",
                    "interval (ms)", "call wall median (ms)", "p95 (ms)", "max (ms)", "slack-active steps",
                    "binding steps (solve median / p95 / max, ms)", "failed solves"], rows), ""]
    for effect in preview_effect:
        j = effect.get("J_change_pct")
        parts += [f"**Runway preview**: `{effect['with']}` ({effect['preview']}) against `{effect['without']}` (none), "
                  f"otherwise the same law: a_v {effect['a_v'][1]:.4g} against {effect['a_v'][0]:.4g} m/s² "
                  f"({effect['a_v_change_pct']:+.1f} %)"
                  + ("" if j is None else f"; J, a mean square, {j:+.1f} %") + ".", ""]
    return parts
