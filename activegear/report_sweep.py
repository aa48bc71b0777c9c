"""sweep.csv, report.md and figures of a `sweep` study, from its result in memory (never
re-simulated): a line plot per axis, a contour map over two numeric grid axes with the strut-stroke
limit drawn (and, with `refine:`, the extension's cases and the refined optimum marked), a scatter
matrix for a sampled design, and the Pareto front of comfort against stroke used and against tyre
unloading with the base point marked; where the best admissible case lies on the grid, and what the
refinement found and what holds it. No physics here.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from .report import _save, image, subplots, table
from .sweep_cases import STATUS_OK, label

COMFORT = "comfort.total.a_v"
STROKE, TYRE = "stroke_used_max", "tyre_unloading_max"
NAMES = {COMFORT: "ISO 2631 a_v (m/s²)", "rms.bounce_acc": "RMS bounce acceleration (m/s²)",
         "rms.pitch_acc": "RMS pitch acceleration (rad/s²)", STROKE: "largest share of a strut's stroke used",
         TYRE: "largest tyre unloading (share of static load)",
         "peaks.bounce_acc_abs_max": "peak bounce acceleration (m/s²)"}
MAX_LINES = 8  # groups drawn in one line plot


def columns(rows: list[dict]) -> list[str]:
    """Every column of the rows, in order of first appearance."""
    return list(dict.fromkeys(k for r in rows for k in r))


def write_sweep_csv(path: Path, rows: list[dict], axis_keys: list | None = None) -> None:
    """One line per case: case, key, the axis values, status, reason, the metrics, the derived columns.
    Numbers in full precision (repr), an empty cell where a failed case has no value. With
    `axis_keys` (the swept study keys), the columns' units beside it in sweep.units.json
    (formats.write_units's layout, models.records.sweep_column_units)."""
    names = columns(rows)
    if axis_keys is not None:
        from activegear.models.records import sweep_column_units

        from .formats import units_path, write_json

        write_json(units_path(path), {"file": path.name, "columns": sweep_column_units(names, list(axis_keys))})
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(names)
        for r in rows:
            writer.writerow(["" if r.get(n) is None else (repr(float(r[n])) if isinstance(r[n], float)
                                                          else label(r[n])) for n in names])


def _numeric(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def comfort_column(rows: list[dict], metrics: list[str]) -> str:
    """The comfort metric of the figures: ISO 2631 a_v when chosen, else the first scalar metric."""
    names = columns(rows)
    if COMFORT in names:
        return COMFORT
    scalar = [n for n in names if any(n == m or n.startswith(m + ".") for m in metrics)
              and any(_numeric(r.get(n)) for r in rows)]
    return scalar[0] if scalar else STROKE


def pareto(points: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated points (both coordinates minimised), sorted by the first."""
    order = np.lexsort((points[:, 1], points[:, 0]))
    front, best = [], math.inf
    for i in order:
        if points[i, 1] < best:
            front.append(i)
            best = points[i, 1]
    return np.asarray(front, dtype=int)


def _values(rows, name):
    return np.array([float(r[name]) if _numeric(r.get(name)) else np.nan for r in rows])


def _numeric_axes(axes: list, rows: list) -> list[dict]:
    return [a for a in axes if a.get("labels") is None and all(_numeric(r[a["key"]]) for r in rows)]


def _shown(rows, axis) -> list:
    """An axis's values as shown: its labels where it has them."""
    return [label(r[axis["key"]]) for r in rows]  # a labelled axis's rows hold its labels


def line_figures(out: Path, rows: list, axes: list, metric: str) -> dict:
    """Per numeric grid axis: the comfort metric, stroke used and tyre unloading against it, one line
    per combination of the other axes' values (at most MAX_LINES)."""
    ok = [r for r in rows if r["status"] == STATUS_OK]
    figures = {}
    for axis in _numeric_axes(axes, ok):
        others = [a for a in axes if a is not axis]
        groups = {}
        for r, *names in zip(ok, *[_shown(ok, a) for a in others]) if others else ((r,) for r in ok):
            name = ", ".join(f"{a['key'].split('.')[-1]} = {n}" for a, n in zip(others, names))
            groups.setdefault(name, []).append(r)
        quantities = [metric, STROKE, TYRE]
        fig, axs = subplots(1, len(quantities), figsize=(4.2 * len(quantities), 3.6))
        for ax, quantity in zip(axs, quantities):
            for name, members in list(groups.items())[:MAX_LINES]:
                members = sorted(members, key=lambda r: r[axis["key"]])
                ax.plot(_values(members, axis["key"]), _values(members, quantity), "o-", ms=3, label=name or None)
            if quantity == STROKE:
                ax.axhline(1.0, color="k", lw=0.8, ls="--", label="stroke limit")
            if quantity == TYRE and np.nanmax(_values(ok, TYRE), initial=0.0) > 1.0:
                ax.axhline(1.0, color="r", lw=0.8, ls="--")
                ax.set_title("above the red line a tyre lifts off (outside the linear model)", fontsize=8)
            ax.set_xlabel(axis["key"])
            ax.set_ylabel(NAMES.get(quantity, quantity))
            ax.grid(alpha=0.3)
        handles, labels = axs[0].get_legend_handles_labels()
        if len(labels) > 1 or (labels and labels[0]):
            axs[0].legend(fontsize=7)
        if len(groups) > MAX_LINES:
            fig.suptitle(f"first {MAX_LINES} of {len(groups)} combinations of the other axes", fontsize=9)
        rel = _save(fig, out / "figures" / f"line_{axis['key'].replace('.', '_')}.png", layout="tight")
        figures[f"{metric} against {axis['key']}"] = rel
    return figures


def contour_figure(out: Path, rows: list, axes: list, metric: str, marks: dict | None = None) -> dict:
    """Over the first two numeric axes of a grid whose other axes have one value: the comfort metric
    as a filled contour map and the strut-stroke limit (largest share of a stroke used = 1) as a
    black contour, with the share's own contours dashed. `rows` may hold a refinement's extension
    (a rectangular grid still); `marks`: {"extension": rows, "grid_best", "best", "refined": a row
    or None, and "<name>_label"} drawn over it (extension cases as open circles, rejected ones as grey
    crosses, the grid's best as a diamond, the best after the extension as a square, the refined
    optimum as a star). An axis spanning more than a decade
    is drawn in log."""
    numeric = _numeric_axes(axes, rows)
    if len(numeric) < 2 or len(axes) != 2:
        return {}
    ax_x, ax_y = numeric[:2]
    xs = sorted({r[ax_x["key"]] for r in rows})
    ys = sorted({r[ax_y["key"]] for r in rows})
    if len(xs) < 2 or len(ys) < 2:
        return {}
    z = np.full((len(ys), len(xs)), np.nan)
    s = np.full_like(z, np.nan)
    for r in rows:
        if r["status"] == STATUS_OK:
            i, j = ys.index(r[ax_y["key"]]), xs.index(r[ax_x["key"]])
            z[i, j] = float(r[metric]) if _numeric(r.get(metric)) else np.nan
            s[i, j] = float(r[STROKE]) if _numeric(r.get(STROKE)) else np.nan
    fig, ax = subplots(figsize=(6.4, 4.8))
    filled = ax.contourf(xs, ys, np.ma.masked_invalid(z), levels=14, cmap="viridis")
    fig.colorbar(filled, ax=ax, label=NAMES.get(metric, metric))
    finite = s[np.isfinite(s)]
    if finite.size:
        levels = [v for v in np.linspace(finite.min(), finite.max(), 6)[1:-1] if abs(v - 1.0) > 1e-9]
        if levels:
            lines = ax.contour(xs, ys, np.ma.masked_invalid(s), levels=levels, colors="w", linestyles="--",
                               linewidths=0.7)
            ax.clabel(lines, fmt="%.2g", fontsize=7)
        if finite.min() < 1.0 < finite.max():
            ax.contour(xs, ys, np.ma.masked_invalid(s), levels=[1.0], colors="k", linewidths=2.0)
            title = "black: stroke limit (a strut uses its whole stroke); dashed: share of stroke used"
        else:
            title = (f"stroke used {finite.min():.2g}–{finite.max():.2g} of the limit (dashed): "
                     "the limit is not reached")
        ax.set_title(title, fontsize=8)
    failed = [r for r in rows if r["status"] != STATUS_OK]
    if failed:
        ax.scatter([r[ax_x["key"]] for r in failed], [r[ax_y["key"]] for r in failed], marker="x", color="r",
                   label="failed")
    rejected = [r for r in rows if r["status"] == STATUS_OK and not r.get("accepted", True)]
    if rejected:
        ax.scatter([r[ax_x["key"]] for r in rejected], [r[ax_y["key"]] for r in rejected], marker="x", color="0.7",
                   s=18, label="rejected by the verdict")
    marks = marks or {}
    if marks.get("extension"):
        ext = marks["extension"]
        ax.scatter([r[ax_x["key"]] for r in ext], [r[ax_y["key"]] for r in ext], facecolors="none",
                   edgecolors="w", s=22, label="extension cases")
    for name, style in (("grid_best", dict(marker="D", color="w", ms=7, markeredgecolor="k")),
                        ("best", dict(marker="s", color="orange", ms=8)),
                        ("refined", dict(marker="*", color="r", ms=15, markeredgecolor="k"))):
        r = marks.get(name)
        if r is not None:
            ax.plot([r[ax_x["key"]]], [r[ax_y["key"]]], ls="none", label=marks.get(f"{name}_label", name), **style)
    for axis, setter in ((xs, ax.set_xscale), (ys, ax.set_yscale)):
        if min(axis) > 0 and max(axis) / min(axis) > 10:
            setter("log")
    if failed or rejected or marks:
        ax.legend(fontsize=7, loc="upper right", framealpha=0.6)
    ax.set_xlabel(ax_x["key"])
    ax.set_ylabel(ax_y["key"])
    rel = _save(fig, out / "figures" / "contour.png", layout="tight")
    return {f"{metric} over {ax_x['key']} × {ax_y['key']}": rel}


def scatter_matrix(out: Path, rows: list, axes: list, metric: str) -> dict:
    """A sampled design: every pair of swept parameters and the comfort metric, scattered
    (histograms on the diagonal), the points coloured by the comfort metric."""
    ok = [r for r in rows if r["status"] == STATUS_OK]
    names = [a["key"] for a in axes] + [metric]
    n = len(names)
    colour = _values(ok, metric)
    fig, axs = subplots(n, n, figsize=(2.3 * n + 1, 2.3 * n), squeeze=False)
    for i, yi in enumerate(names):
        for j, xj in enumerate(names):
            ax = axs[i][j]
            if i == j:
                ax.hist(_values(ok, xj)[np.isfinite(_values(ok, xj))], bins=12, color="0.6")
            else:
                ax.scatter(_values(ok, xj), _values(ok, yi), c=colour, s=8, cmap="viridis")
            if i == n - 1:
                ax.set_xlabel(xj.split(".")[-1] if xj != metric else NAMES.get(xj, xj), fontsize=8)
            if j == 0:
                ax.set_ylabel(yi.split(".")[-1] if yi != metric else NAMES.get(yi, yi), fontsize=8)
            ax.tick_params(labelsize=6)
    rel = _save(fig, out / "figures" / "scatter_matrix.png", layout="tight")
    return {"scatter matrix of the sampled design": rel}


def pareto_figure(out: Path, rows: list, base_row: dict, metric: str) -> tuple[dict, list]:
    """Comfort against stroke used and against tyre unloading: every finished case, the Pareto front
    (both minimised) and the base study's point (the passive Fokker gear, when the base is)."""
    ok = [r for r in rows if r["status"] == STATUS_OK]
    fig, axs = subplots(1, 2, figsize=(10, 4))
    fronts = []
    for ax, other in zip(axs, (STROKE, TYRE)):
        pts = np.column_stack([_values(ok, other), _values(ok, metric)])
        good = np.all(np.isfinite(pts), axis=1)
        members = [r for r, g in zip(ok, good) if g]
        pts = pts[good]
        ax.scatter(pts[:, 0], pts[:, 1], s=10, color="0.6", label="cases")
        if len(pts):
            front = pareto(pts)
            ax.plot(pts[front, 0], pts[front, 1], "o-", color="C3", ms=4, label="Pareto front")
            fronts.append((other, [members[i] for i in front]))
        if _numeric(base_row.get(other)) and _numeric(base_row.get(metric)):
            ax.plot([base_row[other]], [base_row[metric]], "*", color="k", ms=14, label="base study")
        if other == STROKE and len(pts) and np.max(pts[:, 0]) > 0.5:
            ax.axvline(1.0, color="k", lw=0.8, ls="--", label="stroke limit")
        ax.set_xlabel(NAMES[other])
        ax.set_ylabel(NAMES.get(metric, metric))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    rel = _save(fig, out / "figures" / "pareto.png", layout="tight")
    return {f"Pareto front: {metric} against stroke used and tyre unloading": rel}, fronts


def _fmt_params(r: dict, axes: list) -> list[str]:
    out = []
    for axis in axes:
        value = r[axis["key"]]
        out.append(value if isinstance(value, str) else (f"{value:.4g}" if _numeric(value) else label(value)))
    return out


def write_sweep_report(out: Path, result) -> None:
    """report.md and figures/ of a sweep."""
    study, metrics, ctx = result.study, result.metrics, result.context
    rows, base_row, axes = ctx["rows"], ctx["base_row"], ctx["axes"]
    summary = metrics["sweep"]
    metric = ctx.get("metric") or comfort_column(rows + [base_row], summary["metrics"])
    refine = summary.get("refine")
    extension = [r for r in ctx.get("extra_rows", []) if r.get("stage", "").startswith("extension")]
    refined = [r for r in ctx.get("extra_rows", []) if r.get("stage") == "refined"]
    figures = {}
    if ctx["design"] == "grid":
        figures.update(line_figures(out, rows + extension, axes, metric))
        marks = {}
        if refine:
            best = (refine["extension"].get("best") or {}).get("case")
            marks = {"extension": extension, "refined": refined[0] if refined else None,
                     "refined_label": "refined optimum (local NLP)",
                     "best": next((r for r in rows + extension if r["case"] == best), None),
                     "best_label": "best after the extension",
                     "grid_best": next((r for r in rows if summary.get("best") and r["case"] == summary["best"]["case"]),
                                       None), "grid_best_label": "best of the grid"}
        elif summary.get("best"):
            marks = {"best": next((r for r in rows if r["case"] == summary["best"]["case"]), None),
                     "best_label": "best admissible case"}
        figures.update(contour_figure(out, rows + extension, axes, metric, marks))
    else:
        figures.update(scatter_matrix(out, rows, axes, metric))
    pareto_figures, fronts = pareto_figure(out, rows + extension + refined, base_row, metric)
    figures.update(pareto_figures)

    def axis_text(axis):
        for form in ("values", "linspace", "logspace", "bounds"):
            if axis.get(form) is not None:
                shown = axis["labels"] if axis.get("labels") else axis[form]
                return form, ", ".join(label(v) if not isinstance(v, str) else v for v in shown)
        return "", ""

    execution = summary["execution"]
    rate = summary["computed"] / summary["wall_s"] if summary["computed"] and summary["wall_s"] > 0 else None
    parts = [f"# {study['name']}", "", study.get("description") or "", "",
             f"Kind `sweep` over the base study `{study['base'].get('name') or 'base'}` "
             f"({study['base'].get('description') or 'no description'}); "
             f"design `{summary['design']}`, {summary['cases']} case(s): {summary['ok']} finished, "
             f"{summary['failed']} failed; {summary['computed']} simulated in this run "
             f"(wall time {summary['wall_s']:.2f} s" + (f", {rate:.3g} cases/s" if rate else "") + f", executor "
             f"`{execution['executor']}`), {summary['reused']} reused from the output folder.", "",
             "Every case is the base study with the overrides of its row, run as `simulate` runs it; its "
             "metrics.json is in `cases/<key>/` and its row in `sweep.csv`. The top-level metrics.json holds "
             "the base study's own metrics (the reference point, `base_case`) and the `sweep` summary.", "",
             "## Axes", "",
             table(["key", "form", "values"], [[a["key"], *axis_text(a)] for a in axes]), ""]
    if summary["tie"]:
        parts += ["Tied keys (each takes its axis key's value): " + "; ".join(
            f"{g[0]} → {', '.join(g[1:])}" for g in summary["tie"]) + ".", ""]
    ok = sorted([r for r in rows if r["status"] == STATUS_OK and r.get("accepted", True) and _numeric(r.get(metric))],
                key=lambda r: r[metric])
    if ok:
        header = ["case", *[a["key"] for a in axes], NAMES.get(metric, metric), "stroke used (max)",
                  "tyre unloading (max)"]
        body = [[str(r["case"]), *_fmt_params(r, axes), r[metric], r[STROKE], r[TYRE]] for r in ok[:5]]
        body.append(["base", *["–"] * len(axes), base_row.get(metric), base_row.get(STROKE), base_row.get(TYRE)])
        rejected = summary.get("rejected") or 0
        parts += [f"## Best admissible cases by {metric}", "",
                  "Admissible: the case's stability verdict accepts it (stable, back to equilibrium, within the "
                  "stroke) and every tyre keeps contact" + (f"; {rejected} finished case(s) are not, and are never "
                  "a best (sweep.csv's `accepted` and `verdict` columns)." if rejected else "; every finished case "
                  "is."), "", table(header, body), ""]
    if summary.get("best") is not None:
        parts += ["## Where the best admissible case lies", "", edge_text(summary["best"], base_row), ""]
    if refine:
        parts += refine_lines(refine, base_row)
    for other, front in fronts:
        body = [[str(r["case"]), *_fmt_params(r, axes), r[other], r[metric]] for r in front[:12]]
        parts += [f"## Pareto front: {metric} against {other}", "",
                  f"Cases no other case beats on both ({len(front)}; the first 12 by {other}).", "",
                  table(["case", *[a["key"] for a in axes], other, metric], body), ""]
    if summary["failed"]:
        parts += ["## Failed cases", "", table(["case", "reason"], [[str(f["case"]), f["reason"]]
                                                                   for f in summary["failures"]]), ""]
    if figures:
        parts += ["## Figures", ""]
        for title, rel in figures.items():
            parts += image(title, rel)
    (out / "report.md").write_text("\n".join(parts) + "\n", encoding="utf-8")


def _short(key: str) -> str:
    return key.split(".")[-1]


def _values_text(parameters: dict) -> str:
    return ", ".join(f"{_short(k)} = {v:.4g}" for k, v in parameters.items())


def edge_text(best: dict, base_row: dict, extended: bool = False) -> str:
    """The sentence of sweep_refine.edge_record: on which axis end the best admissible case lies, or
    that the grid brackets it."""
    where = f"case {best['case']} ({_values_text(best['parameters'])}, {best['metric']} {best['value']:.4g}"
    base = base_row.get(best["metric"])
    if _numeric(base) and base:
        where += f", {100 * (best['value'] - base) / base:+.1f} % against the base case"
    where += ")"
    ends = {k: e for k, e in best["on_edge"].items() if e}
    grid = "the extended grid" if extended else "the grid"
    lead = "After the extension, the best admissible case" if extended else "The best admissible case"
    beside = "; ".join(f"its {side} neighbour in {_short(k)} ({_short(k)} = {n['value']:.4g}, case {n['case']}) is "
                       f"rejected ({n['verdict']})" for k, sides in (best.get("rejected_neighbours") or {}).items()
                       for side, n in sides.items())
    if not ends:
        return (f"{lead}, {where}, lies inside {grid} on every axis: {grid} brackets it"
                + (f"; but {beside}: the optimum may sit on the edge of the admissible region." if beside else "."))
    sides = "; ".join(f"the {e} end of {k} ({_short(k)} = {best['parameters'][k]:.4g}, {grid}'s "
                      f"{'lowest' if e == 'low' else 'highest'})" for k, e in ends.items())
    return (f"{lead}, {where}, lies on {sides}: {grid} does not bracket the optimum" +
            (f" ({beside})" if beside else "") +
            (" (why each axis stopped is above; the local NLP below is not held to the grid)." if extended else
             ", and a design beyond that end may be better still (`refine:` extends the axis and refines; "
             "docs/sweep.md §1.4)."))


STOPS = {"interior": "the best is inside the axis", "inadmissible": "the case one step beyond the best is inadmissible",
         "invalid": "the value one step beyond is refused by the base study's validation",
         "max_steps": "max_steps reached with the best still on the end", "no admissible case": "no admissible case"}


def _stop_text(key: str, stop: dict) -> str:
    text = f"{key}: {STOPS.get(stop['reason'], stop['reason'])}"
    if stop["reason"] in ("inadmissible", "invalid"):
        text += f" ({_short(key)} = {stop['at']:.4g}: {stop['detail']})"
    return text


def holding_rows(items: list) -> list:
    return [[h["kind"], h["name"], h["side"], h["value"], h["limit"], h["multiplier"],
             h.get("unit") or "–", h["classification"]] for h in items]


def refine_lines(refine: dict, base_row: dict) -> list[str]:
    """The report's refinement section: the extension's steps and why each axis stopped, the local
    NLP's optimum, what holds it (with multipliers), and how far it moved from the grid's best."""
    ext, metric = refine["extension"], refine["metric"]
    parts = ["## Refinement (`refine:`)", "",
             f"Extension: while the best admissible case lies on an axis end, one log step beyond it (÷ or × "
             f"{ext['factor']:g}) over every value of the other axes, at most {ext['max_steps']} steps; "
             f"{refine['extension_cases']} case(s) in {len(ext['steps'])} step(s).", ""]
    if ext["steps"]:
        parts += [table(["step", "added", "cases run", "refused by validation"],
                        [[str(st["step"]), _values_text(st["added"]), str(st["cases"]), str(st["invalid"])]
                         for st in ext["steps"]]), ""]
    parts += ["Where each axis stopped:", ""] + [f"- {_stop_text(k, v)}" for k, v in ext["stopped"].items()] + [""]
    if ext.get("best"):
        parts += [edge_text(ext["best"], base_row, extended=True), ""]
    local = refine.get("local")
    if local is None:
        return parts + ["No local NLP (`refine.local: false`).", ""]
    if not local.get("optimum"):
        return parts + [f"Local NLP: {local.get('status')}: {local.get('reason') or '; '.join(local.get('reasons', []))}",
                        ""]
    bounds = "; ".join(f"{_short(k)} in [{b[0]:.4g}, {b[1]:.4g}] ({local['box'][k]})" for k, b in local["bounds"].items())
    parts += [f"Local NLP (the `optimize_design` kind: IPOPT on the fixed-step path with exact gradients, objective "
              f"`{local['objective']}`, constraints: stroke share ≤ 1 and tyre contact on every sample; the optimum "
              f"re-simulated with CVODES and judged by the verdict) from case {local['start_case']} "
              f"({_values_text(local['start'])}), within {bounds}: {local['status']} in {local['iterations']} "
              f"iterations (wall time {local['wall_s']:.1f} s). Optimum {_values_text(local['optimum'])}: {metric} "
              f"{local['nlp_objective']:.5g} on the NLP's path, {local['resimulated_objective']:.5g} re-simulated.", ""]
    refined = refine.get("refined") or {}
    if refined.get("case") is not None:
        parts += [f"As a sweep case (case {refined['case']}, the base study's own path): {metric} "
                  f"{refined['value']:.5g}, " + ("admissible." if refined["accepted"] else
                                                 f"NOT admissible: {refined['verdict']}."), ""]
    items = local.get("holding") or []
    if items:
        parts += ["What holds it (optimize.holding: μ is the rate at which the objective falls per unit of the limit "
                  "relaxed, ∂J/∂limit):", "",
                  table(["kind", "name", "side", "value", "limit", "μ", "unit", "classification"], holding_rows(items)),
                  ""]
        if local.get("bound_limited"):
            parts += ["**The refined optimum is bound-limited**: a box bound the study did not name as a physical "
                      "limit holds it, so it is not a finding about the design; widen the axis.", ""]
    else:
        parts += ["Nothing holds it: no bound or constraint is active; it is interior, the objective's gradient zero "
                  "to IPOPT's tolerance.", ""]
    moved = refine.get("moved") or {}
    body = []
    for name, m in (("grid best", moved.get("from_grid_best")), ("extended grid's best", moved.get("from_extended_best"))):
        if m:
            body.append([name, *[f"{a['from']:.4g} → {a['to']:.4g} (×{a['ratio']:.3g})" for a in m["axes"].values()],
                         f"{m['from']:.4g} → {m['to']:.4g} ({m['change_pct']:+.1f} %)",
                         f"{m['from_vs_base_pct']:+.1f} % → {m['to_vs_base_pct']:+.1f} %"])
    if body:
        first = next(m for m in (moved.get("from_grid_best"), moved.get("from_extended_best")) if m)
        parts += ["How far it moved:", "",
                  table(["from", *[_short(k) for k in first["axes"]], metric, "against the base case"], body), ""]
    return parts
