"""report.md and its figures, from a results object and its metrics (never re-simulates).

Figures follow the paper's Figs 11–17 and 20: runway input per gear; bounce, pitch and roll
accelerations; bounce displacement; strut strokes; the random profile.
"""
from __future__ import annotations

import json
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path

import numpy as np

from activegear.models import analysis as A
from activegear.models.comfort import EXPOSURE_HOURS, exposure_limit
from activegear.models.controllers import GAIN_PRESETS
from activegear.models.parameters import GEARS
from activegear.models.records import (ComfortAxes, ComfortAxis, ComfortTotal, PeakMetrics, RecordMetrics, RmsMetrics,
                                      StaticState, WindowMetrics)
from activegear.models.reference import SOURCE
from activegear.models.tuning import ZN_RULES

from . import roundoff
from .report_holding import point_word, section as holding_section
from .gear import GAIN_NAMES, is_active

GEAR_COLOURS = {"nose": "tab:blue", "left": "tab:orange", "right": "tab:green"}


def _shade_windows(ax, windows):
    """Shade the windows and name each inside the axes, just under the top edge (above it, the
    names would collide with the panel's title)."""
    for i, (name, (start, end)) in enumerate((windows or {}).items()):
        ax.axvspan(start, end, color="0.93" if i % 2 else "0.97", zorder=0)
        ax.text((start + end) / 2, 0.97, name, transform=ax.get_xaxis_transform(), ha="center", va="top",
                fontsize=7, color="0.4", zorder=1)


ACCELERATION_COLUMNS = ("bounce_acc", "pitch_acc", "roll_acc")


def roundoff_columns(results, columns=ACCELERATION_COLUMNS) -> dict:
    """Per column of one family, whether it is round-off in every result (activegear.roundoff:
    ≤ 1e-9 × the family's peak over the same results) and its largest magnitude."""
    results = list(results)
    peaks = {c: max(float(np.max(np.abs(r[c]))) for r in results) for c in columns}
    scale = roundoff.scale_of(peaks.values())
    return {c: {"roundoff": roundoff.is_roundoff(peaks[c], scale), "peak": peaks[c], "scale": scale}
            for c in columns}


# Lines are thinned to the figure's pixels before plotting: a 10-s record at 1 ms is 10 001 points
# on a panel 900 pixels wide, and matplotlib's cost (path simplification, the legend's placement,
# rendering) grows with the points. Each bucket keeps its minimum and its maximum in their order, so
# every peak a pixel column could show is drawn.
LINE_BUCKETS = 1500


def thinned(t, y, buckets: int = LINE_BUCKETS) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) reduced to each of `buckets` consecutive runs' minimum and maximum of y, in time order,
    with the first and last samples kept; unchanged when it holds fewer than 4·buckets points."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    n = len(y)
    if n < 4 * buckets:
        return t, y
    size = n // buckets
    body = y[:size * buckets].reshape(buckets, size)
    lo, hi = np.argmin(body, axis=1), np.argmax(body, axis=1)
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    offsets = np.arange(buckets) * size
    index = np.concatenate([[0], np.column_stack([first + offsets, second + offsets]).ravel(),
                            np.arange(size * buckets, n), [n - 1]])
    index = np.unique(index)  # sorted, without the duplicates at the ends
    return t[index], y[index]


def plot_or_roundoff(ax, t, y, info: dict, unit: str, **style) -> None:
    """Plot y, or — if the column is round-off — a zero line and a note saying so (1e-11 spikes of a
    symmetric case's roll are the arithmetic's noise, not a signal)."""
    if info["roundoff"]:
        ax.plot(t, np.zeros_like(t), **style)
        ax.text(0.5, 0.72, f"zero to round-off (|peak| {info['peak']:.1g} {unit} ≤ 1e-9 × the record's largest "
                "acceleration): not plotted", transform=ax.transAxes, ha="center", va="center", fontsize=8,
                color="0.3")
        ax.set_ylim(-1, 1)
    else:
        ax.plot(*thinned(t, y), **style)


# Whether figures are drawn: `activegear run --no-figures` (StudyResult.save(figures=False)) writes
# report.md without them. Drawing is what costs (the layout pass and savefig render the figure;
# building it is cheap), so _save is the one place that decides, and the report skips the links.
_DRAWING: ContextVar[bool] = ContextVar("activegear_drawing", default=True)


@contextmanager
def drawing(enabled: bool):
    """Figures drawn (True) or skipped (False) by the reports written inside this block."""
    token = _DRAWING.set(bool(enabled))
    try:
        yield
    finally:
        _DRAWING.reset(token)


def drawing_enabled() -> bool:
    """Whether the reports being written draw their figures (see `drawing`)."""
    return _DRAWING.get()


def subplots(nrows: int = 1, ncols: int = 1, *, figsize=None, layout=None, **grid) -> tuple:
    """(figure, axes) as pyplot's subplots, on a bare matplotlib Figure: no pyplot, so no backend is
    chosen or changed (a user's `matplotlib.use(...)` stays as it is) and no figure is held
    globally (nothing to close); the Figure renders itself on savefig."""
    import matplotlib
    from matplotlib.figure import Figure  # here: `validate` and --no-figures never pay its import (0.5-1 s)

    fig = Figure(figsize=figsize, layout=layout)
    # Titles at a fixed height above their axes (rcParams axes.titley set while the axes are made):
    # an automatic title position measures every tick label's box at each draw to clear them
    # (0.7 s of a 1.3-s log-log figure); with no tick labels above an axes it lands at the same place.
    with matplotlib.rc_context({"axes.titley": 1.0}):
        return fig, fig.subplots(nrows, ncols, **grid)


# Margins in inches, the same on every figure, instead of a layout engine: tight and constrained
# layout measure every tick label and title (on the main job they were half of the figures' time,
# 4.4 s and 3.9 s of 17 s profiled). The room given is what the labels here need at their font sizes.
MARGIN_IN = {"left": 0.85, "right": 0.25, "bottom": 0.6, "top": 0.45, "suptitle_line": 0.22,
             "row_gap": 0.75, "col_gap": 0.8}


def fixed_layout(fig) -> None:
    """Place the figure's subplot grid with the fixed margins of MARGIN_IN (no text measured)."""
    axes = [ax for ax in fig.axes if ax.get_subplotspec() is not None]
    if not axes:
        return
    grid = axes[0].get_subplotspec().get_gridspec()
    rows, cols = grid.get_geometry()
    width, height = fig.get_size_inches()
    title = fig._suptitle.get_text() if fig._suptitle is not None else ""
    top = MARGIN_IN["top"] + (MARGIN_IN["suptitle_line"] * (title.count("\n") + 1) + 0.1 if title else 0.0)
    usable_w = width - MARGIN_IN["left"] - MARGIN_IN["right"]
    usable_h = height - MARGIN_IN["bottom"] - top
    shared_x = rows > 1 and not any(ax.get_xlabel() for ax in axes[:-cols])  # only the bottom row is labelled
    row_gap = MARGIN_IN["row_gap"] * (0.55 if shared_x else 1.0)
    ax_h = max(0.3, (usable_h - (rows - 1) * row_gap) / rows)
    ax_w = max(0.3, (usable_w - (cols - 1) * MARGIN_IN["col_gap"]) / cols)
    fig.subplots_adjust(left=MARGIN_IN["left"] / width, right=1 - MARGIN_IN["right"] / width,
                        bottom=MARGIN_IN["bottom"] / height, top=1 - top / height,
                        hspace=row_gap / ax_h, wspace=MARGIN_IN["col_gap"] / ax_w)


def _save(fig, path: Path, layout: str | None = "fixed") -> str | None:
    """Lay out, write and close a figure; its path relative to the output folder (None when figures
    are off: nothing drawn, nothing written)."""
    if not _DRAWING.get():
        return None
    path.parent.mkdir(parents=True, exist_ok=True)
    if layout == "fixed":
        fixed_layout(fig)
    elif layout == "tight":  # figures whose tick labels are names of any length (bars, scatter matrices)
        fig.tight_layout()
    fig.savefig(path, dpi=110)
    return f"figures/{path.name}"


def image(title: str, rel: str | None, heading: str | None = None) -> list[str]:
    """The report lines of a figure (with a heading if given); none when it was not drawn."""
    if rel is None:
        return []
    return ([heading, ""] if heading else []) + [f"![{title}]({rel})", ""]


def simulate_figures(out: Path, result, windows: dict, runway=None) -> dict:
    """Draw the standard figures; returns {title: relative path}."""
    fig_dir = out / "figures"
    t = result.t
    figures = {}

    fig, ax = subplots(figsize=(8, 3.2))
    title = runway_input_plot(ax, t, result)
    ax.set(xlabel="time (s)", ylabel="runway elevation u_g (m)", title=f"Runway input per gear (cf. Figs 11-12){title}")
    _shade_windows(ax, windows)
    figures["Runway input per gear"] = _save(fig, fig_dir / "runway_input.png")

    fig, axes = subplots(3, 1, figsize=(8, 7), sharex=True)
    flat = roundoff_columns([result])
    for ax, column, label, fig_no, unit in zip(axes, ACCELERATION_COLUMNS,
                                               ("bounce acc. (m/s²)", "pitch acc. (rad/s²)", "roll acc. (rad/s²)"),
                                               (13, 14, 15), ("m/s²", "rad/s²", "rad/s²")):
        plot_or_roundoff(ax, t, result[column], flat[column], unit, color="k", lw=0.9)
        ax.set_ylabel(label)
        ax.set_title(f"cf. Fig. {fig_no}", fontsize=8, loc="right")
        _shade_windows(ax, windows)
    axes[-1].set_xlabel("time (s)")
    figures["Bounce, pitch and roll accelerations"] = _save(fig, fig_dir / "accelerations.png")

    fig, ax = subplots(figsize=(8, 3.2))
    ax.plot(*thinned(t, result["bounce"]), color="k")
    ax.set(xlabel="time (s)", ylabel="bounce u (m)", title="Bounce displacement of the CG (cf. Fig. 16)")
    _shade_windows(ax, windows)
    figures["Bounce displacement"] = _save(fig, fig_dir / "bounce.png")

    fig, ax = subplots(figsize=(8, 3.2))
    for g in GEARS:
        ax.plot(*thinned(t, 1e3 * result[f"strut_{g}"]), label=g, color=GEAR_COLOURS[g])
    ax.set(xlabel="time (s)", ylabel="strut deflection s (mm, extension +)",
           title="Strut strokes (cf. Fig. 17; deflection from static)")
    ax.legend(loc="upper right")
    _shade_windows(ax, windows)
    figures["Strut strokes"] = _save(fig, fig_dir / "strut_strokes.png")

    if runway is not None and hasattr(runway, "profile"):
        fig, ax = subplots(figsize=(8, 3.2))
        xi = np.linspace(0.0, runway.track.speed * t[-1], 4000)
        ax.plot(xi, runway.profile(xi), color="k", lw=0.8)
        ax.set(xlabel="distance along the runway (m)", ylabel="elevation (m)",
               title="Runway profile under the nose gear (cf. Fig. 20)")
        figures["Runway profile"] = _save(fig, fig_dir / "runway_profile.png")
    return figures


def runway_input_plot(ax, t, result) -> str:
    """The runway input of each gear; when all three see the same profile, one trace and a note in
    the legend (three overlaid traces with a three-entry legend look like a plotting error).
    Returns a suffix for the title."""
    inputs = [np.asarray(result[f"ug_{g}"]) for g in GEARS]
    if all(np.array_equal(inputs[0], u) for u in inputs[1:]):
        ax.plot(*thinned(t, inputs[0]), color="k", lw=0.9, label="nose, left, right: all three gears see the same profile")
        ax.legend(loc="upper right", fontsize=8)
        return " — all three gears see the same profile"
    for g, u in zip(GEARS, inputs):
        ax.plot(*thinned(t, u), label=g, color=GEAR_COLOURS[g], lw=0.9)
    ax.legend(loc="upper right", fontsize=8)
    return ""


def third_octave_figure(path: Path, comforts: dict, title: str) -> str:
    """1/3-octave RMS of the bounce acceleration per case against the older ISO 2631 fatigue-decreased
    proficiency lines (1, 4, 8, 24 h), as the paper's Figs 18 and 24."""
    fig, ax = subplots(figsize=(7, 4.2))
    f = np.logspace(0, np.log10(80), 200)
    for hours, style in zip(EXPOSURE_HOURS, ("-", "--", "-.", ":")):
        ax.plot(f, exposure_limit(f, hours), color="0.45", ls=style, lw=1)
        ax.text(80, exposure_limit(80.0, hours), f" {hours} h", va="center", fontsize=7, color="0.35")
    for label, comfort in comforts.items():
        band = comfort["third_octave"]
        ax.plot(band["centre_hz"], band["bounce_acc_rms"], marker="o", ms=3, label=label)
    ax.set(xscale="log", yscale="log", xlabel="1/3-octave centre frequency (Hz)",
           ylabel="bounce acceleration RMS in band (m/s²)", title=title)
    ax.legend(fontsize=8, loc="lower left")
    return _save(fig, path)


def comfort_section(comforts: dict, level: str = "##") -> list[str]:
    """ISO 2631-1 figures per case (weighted RMS, MTVV, VDV, crest factor, point total). Weighted
    values at round-off against the largest of the table (a symmetric case's roll) print as 0."""
    typed = {label: (ComfortAxes.from_dict(c["axes"]), ComfortTotal.from_dict(c["total"]),
                     c["third_octave"]["longest_exposure_met_h"]) for label, c in comforts.items()}
    scale = roundoff.scale_of(v for axes, _, _ in typed.values() for v in (axes.z.a_w, axes.pitch.k_a_w, axes.roll.k_a_w))
    rows = []
    for label, (axes, total, longest) in typed.items():
        z = axes.z
        rows.append([label, roundoff.clean(z.a_w, scale), z.mtvv, z.vdv, z.crest_factor,
                     roundoff.clean(axes.pitch.k_a_w, scale), roundoff.clean(axes.roll.k_a_w, scale),
                     total.a_v, ", ".join(total.comfort_reaction), f"{longest} h" if longest else "none"])
    return [f"{level} Comfort (ISO 2631-1)", "",
            "Bounce through Wk, pitch and roll through We with the seated factors 0.40 and 0.63 m/rad; a_v is the "
            "point vibration total value. The last column: the longest exposure whose fatigue-decreased-"
            "proficiency line (older ISO 2631, vertical) every 1/3-octave band of the bounce acceleration stays "
            "below (the paper's Figs 18 and 24 criterion).", "",
            table(["case", ComfortAxis.label("a_w", "a_w z"), "MTVV z", ComfortAxis.label("vdv", "VDV z"), "crest z",
                   "pitch k·a_w", "roll k·a_w", ComfortTotal.label("a_v", "a_v"), "comfort reaction", "below the line of"],
                  rows), ""]


def _fmt(value, digits=4):
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "**no**"
    if isinstance(value, (int, float, np.floating)):
        value = float(value)
        if value == 0:
            return "0"
        return f"{value:.{digits}g}"
    return str(value)


def cell(text: str) -> str:
    """A table cell's text: a `|` would end the cell (GFM), so it is escaped; a newline would end
    the row, so it becomes a space."""
    return str(text).replace("\\|", "|").replace("|", "\\|").replace("\n", " ")


def table(header: list[str], rows: list[list]) -> str:
    """A GFM table; every row has the header's number of cells (a short row is padded)."""
    width = len(header)
    lines = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "---|" * width]
    for row in rows:
        cells = [cell(_fmt(c) if not isinstance(c, str) else c) for c in row]
        if len(cells) > width:
            raise ValueError(f"table row has {len(cells)} cells, header {width}: {row!r}")
        cells += [""] * (width - len(cells))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def static_and_modes(metrics: dict) -> list[str]:
    s, heading = StaticState.from_dict(metrics["static"]), StaticState.label
    parts = ["## Static state (docs/model.md §2.4)", "",
             table(["gear", heading("strut_load", "strut load N_i"), heading("strut_compression", "strut compression"),
                    heading("tyre_load", "tyre load"), heading("tyre_deflection", "tyre deflection")],
                   [[g, *(getattr(s, q).to_dict()[g] for q in ("strut_load", "strut_compression", "tyre_load",
                                                               "tyre_deflection"))]
                    for g in GEARS]), "",
             "## Modes of the passive aircraft", "",
             "Eigenvalues of A = [0 I; −M⁻¹K −M⁻¹C]. Frequency is |λ|/2π; a real pole has damping ratio 1. "
             "Mode shape: displacement part of the eigenvector, largest entry 1.", ""]
    rows = []
    for m in metrics["modes"]:
        shape = ", ".join(f"{k} {v:+.2f}" for k, v in m["shape"].items() if abs(v) >= 0.05)
        rows.append([m["kind"], m["frequency_hz"], m["damping_ratio"], shape])
    parts += [table(["kind", "frequency (Hz)", "damping ratio", "mode shape (entries ≥ 0.05)"], rows), ""]
    return parts


CHANGES_HEADING = "## What this study changes"


def _setting(value) -> str:
    """A study value in a table cell: numbers to 10 significant digits (a changed parameter must not
    round to its reference), None as 'not given', mappings and lists in flow style."""
    if value is None:
        return "not given"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:.10g}"
    if isinstance(value, (dict, list)):
        return cut_text(json.dumps(value, ensure_ascii=False), 120)
    return cut_text(str(value), 120)


def cut_text(text: str, length: int) -> str:
    return text if len(text) <= length else text[:length - 1] + "…"


def changes_section(record: dict | None) -> list[str]:
    """The top of every report (activegear.changes): each value of this run that differs from the
    aircraft preset, from the study file as written (its --set or API overrides) and from the
    shipped study of the same name, as a table; or that nothing differs, and from what."""
    if record is None:
        return []
    against = list(record.get("compared_with") or [])
    compared = ", ".join(against[:-1]) + (" and " if len(against) > 1 else "") + (against[-1] if against else "")
    parts = [CHANGES_HEADING, ""]
    changes = record.get("changes") or []
    if not changes:
        parts += [f"Nothing: every value is as in {compared}.", ""]
    else:
        rows = [[f"`{c['key']}`", _setting(c["reference"]), _setting(c["value"]), c.get("unit") or "",
                 c["against"], c["via"]] for c in changes]
        parts += [f"Every value of this run that differs from {compared}:", "",
                  table(["key", "reference value", "this run", "unit", "reference", "changed by"], rows), ""]
    applied = record.get("overrides") or []
    if applied:
        parts += ["Overrides applied on top of the study file: "
                  + ", ".join(f"`{o['key']}={_setting(o['value'])}` ({o['via']})" for o in applied) + ".", ""]
    return parts


def insert_changes(path: Path, record: dict | None) -> None:
    """Put changes_section at the top of a written report.md: after its title and the paragraphs
    before the first section (every kind's report opens with `# name`, its description and a
    summary line)."""
    if record is None or not path.is_file():
        return
    lines = path.read_text().split("\n")
    if CHANGES_HEADING in lines:
        return
    at = next((i for i, line in enumerate(lines) if line.startswith("## ")), len(lines))
    path.write_text("\n".join(lines[:at] + changes_section(record) + lines[at:]))


def reproduction_kind(rep: dict) -> str:
    """'table4' or 'table6': the block's `kind` field, or (blocks written before it existed) its
    structure — never its display title."""
    if rep.get("kind") in ("table4", "table6"):
        return rep["kind"]
    return "table6" if "sigma_m" in rep else "table4"


def reproduction_section(metrics: dict) -> list[str]:
    rep = metrics.get("reproduction")
    check = metrics.get("paper_case")
    if not rep and check and not check["paper_case"]:
        return ["## Not the paper's case", "",
                f"{check['table']} is not rebuilt and nothing here is compared with the paper's numbers: "
                + "; ".join(check["differences"]) + ".", ""]
    if not rep:
        return []
    column = rep.get("column", "passive")
    parts = [f"## Reproduction of the paper's {rep['table']}", "", f"Source: {SOURCE}.", ""]
    if reproduction_kind(rep) == "table4":
        rows = []
        for key, r in rep["rows"].items():
            quantity, window = key.split(".")
            label = {"bounce_acc_p2p": "bounce acceleration p-p (m/s²)", "bounce_p2p": "bounce p-p (m)"}[quantity]
            rows.append([label, window, r["paper"], r["model"], f"{r['difference_pct']:+.2f} %", r["within_tolerance"]])
        parts += [table(["quantity", "window", "paper", "model", "difference", "within 3 % or rounding"], rows), ""]
        if "strut_travel" in rep:
            ev = rep["strut_travel"]
            parts += ["### 'Shock strut travel'", "",
                      "The paper's column cannot be the strut deflection s: the model's struts deflect only a few "
                      "millimetres (their dampers, cs/ks ≈ 1.5 s, nearly lock at these frequencies), against "
                      "23–125 mm printed. The table shows the candidates, for the gear carrying each window's bump.", "",
                      table(["window", "gear", "paper", "strut deflection p-p", "wheel p-p", "attachment p-p",
                             "model bounce p-p", "paper travel / paper bounce", "paper travel / model bounce"],
                            [[w, e["gear"], e["paper"], e["strut_deflection_p2p"], e["wheel_p2p"], e["attachment_p2p"],
                              e["bounce_p2p"], e["paper_over_paper_bounce"], e["paper_over_model_bounce"]]
                             for w, e in ev.items()]), "",
                      "The paper's travel is 1.92–1.94 × its own bounce column in every window (and Table 6's "
                      "0.0274 m is 1.96 × 0.014 m): it behaves like twice the bounce amplitude, not like any "
                      "strut quantity of this model. We report the strut deflection as the strut travel and do not "
                      "relabel any other signal as it.", ""]
    else:
        rows = [[k, r["paper"], r["model"], f"{r['difference_pct']:+.1f} %"] for k, r in rep["rows"].items()]
        parts += [f"Runway: class E shaping filter, σ = {rep['sigma_m']} m (Table 5's 32 mm read as a standard "
                  f"deviation), seed {rep['seed']}, gears see it as `{rep['mapping']}`. 'suspension travel' is "
                  "the mean over the three gears of the strut deflection RMS.", "",
                  table(["RMS quantity", f"paper ({column})", "model", "difference"], rows), ""]
        gear = metrics.get("gear") or {}
        if column != "passive" or is_active(gear):
            why = ("this gear's loop is linear too, but the σ equivalence is the passive gear's evidence"
                   if gear.get("linear") else
                   "an active gear with a saturating or quadratic servo is not, so no σ follows from its RMS")
            parts += ["No σ equivalence for this case: every RMS of the passive model scales with σ because the "
                      f"passive model is linear; {why}.", ""]
        elif rep.get("sigma_equivalent_m"):
            rows = [[m, v["bounce_acc"], v["bounce"]] for m, v in rep["sigma_equivalent_m"].items()]
            ratios = A.model_over_paper(rep["rows"], ("bounce_acc", "bounce"))
            own = rep["sigma_equivalent_m"][rep["mapping"]]
            lifted = [g for g, v in metrics["lift_off"].items() if v]
            verdict = (f"reproduced within {100 * A.REPRODUCED_WITHIN:g} %" if A.reproduced(ratios)
                       else "not reproduced")
            parts += [f"**The paper's random case is {verdict} at σ = {1e3 * rep['sigma_m']:g} mm.** The model's "
                      f"bounce-acceleration and bounce RMS are {ratios[0]:.2f} × and {ratios[1]:.2f} × the paper's"
                      + (f", and the {' and '.join(lifted)} tyre lifts off (total tyre force < 0), which the linear "
                         "model cannot represent" if lifted else "") + ". "
                      "The passive model is linear, so every RMS scales with σ: the σ at which the model's seed-mean "
                      "RMS would equal the paper's values is", "",
                      table(["mapping", "σ matching bounce acc RMS (m)", "σ matching bounce RMS (m)"], rows), "",
                      f"Under `{rep['mapping']}` the two quantities point to σ ≈ {1e3 * own['bounce_acc']:.1f} and "
                      f"{1e3 * own['bounce']:.1f} mm, against Table 5's 32 mm. The paper's Fig. 20 caption calls "
                      "0.032 a variance while its plotted profile stays within about ±0.015 m (σ ≈ 5–8 mm): the "
                      "paper's own input is ambiguous. We keep σ as printed and report this rather than choose a σ "
                      "to match. The paper's 'suspension travel' (0.0274 m) is 1.96 × its bounce RMS, the same "
                      "relation as Table 4's strut column; the model's strut RMS is a few millimetres.", ""]
    return parts


def _family_scales(summary: dict) -> dict:
    """Per family (activegear.roundoff), the largest seed-mean magnitude among the summary's keys."""
    scales = {}
    for key, entry in summary.items():
        fam = roundoff.family(key)
        scales[fam] = max(scales.get(fam, 0.0), abs(entry["mean"]), abs(entry["max"]), abs(entry["min"]))
    return scales


def spread_rows(summary: dict) -> list[list]:
    """Mean, std, min, max, CV per quantity, with round-off (against the largest value of the same
    family over the seeds) printed as 0 and its CV as '–'."""
    scales = _family_scales(summary)
    rows = []
    for key, e in summary.items():
        scale = scales[roundoff.family(key)]
        cv = roundoff.cv_pct(e["mean"], e["std"], scale)
        rows.append([key] + [roundoff.clean(e[k], scale) for k in ("mean", "std", "min", "max")]
                    + ["– (zero to round-off)" if roundoff.is_roundoff(e["mean"], scale) and e["mean"] != 0
                       else ("–" if cv is None else f"{cv:.1f} %")])
    return rows


def variability_section(metrics: dict) -> list[str]:
    var = metrics.get("variability")
    if not var:
        return []
    rows = spread_rows(var["summary"])
    parts = [f"## Spread over {len(var['seeds'])} seeds", "",
             f"Seeds {var['seeds'][0]}–{var['seeds'][-1]}, `{var['integrator']}` path, {var['wall_s']:.2f} s in all "
             f"(every mapping). A single seed proves little: compare the paper's numbers with this spread.", "",
             f"Gear mapping `{var['mapping']}`:", "",
             table(["RMS", "mean", "std", "min", "max", "coefficient of variation"], rows), ""]
    if len(var["mappings"]) > 1:
        rows = []
        for m, e in var["mappings"].items():
            sc = _family_scales(e["summary"])
            acc, disp = sc.get("acceleration", 0.0), sc.get("displacement", 0.0)
            summary = e["summary"]
            rows.append([m, roundoff.clean(summary["bounce_acc"]["mean"], acc), roundoff.clean(summary["bounce_acc"]["std"], acc),
                         roundoff.clean(summary["bounce"]["mean"], disp), roundoff.clean(summary["strut_mean"]["mean"], disp),
                         roundoff.clean(summary["pitch_acc"]["mean"], acc), roundoff.clean(summary["roll_acc"]["mean"], acc),
                         f"{e['lift_off_seeds']} of {len(var['seeds'])}"])
        parts += ["How the three gears see the runway changes the answer (seed means):", "",
                  table(["mapping", "bounce acc RMS", "std", "bounce RMS", "strut RMS (mean of gears)",
                         "pitch acc RMS", "roll acc RMS", "seeds with lift-off"], rows), "",
                  "`same`: one signal to all gears (a single random source); `delayed`: one track, the mains "
                  "(a + b)/V behind the nose; `independent`: centre, left and right tracks each its own profile.", ""]
    return parts


def windows_section(metrics: dict) -> list[str]:
    if not metrics.get("windows"):
        return []
    windows = {name: WindowMetrics.from_dict(w) for name, w in metrics["windows"].items()}
    rows = []
    acc = roundoff.scale_of(v for w in windows.values() for v in (w.bounce_acc_p2p, w.pitch_acc_p2p, w.roll_acc_p2p))
    disp = roundoff.scale_of([w.bounce_p2p for w in windows.values()]
                             + [v for w in windows.values() for v in w.strut_p2p.values()])
    for name, w in windows.items():
        rows.append([name, f"{w.t[0]:g}–{w.t[1]:g}", roundoff.clean(w.bounce_acc_p2p, acc),
                     roundoff.clean(w.bounce_p2p, disp), roundoff.clean(w.pitch_acc_p2p, acc),
                     roundoff.clean(w.roll_acc_p2p, acc)]
                    + [roundoff.clean(v, disp) for v in w.strut_p2p.values()] + [w.settling_time])
    w0, heading = next(iter(windows.values())), WindowMetrics.label
    return ["## Windows (peak-to-peak)", "",
            table(["window", heading("t", "t"), heading("bounce_acc_p2p", "bounce acc"), heading("bounce_p2p", "bounce"),
                   heading("pitch_acc_p2p", "pitch acc"), heading("roll_acc_p2p", "roll acc"),
                   *(heading("strut_p2p", f"strut {g}") for g in GEARS), heading("settling_time", "settling")], rows), "",
            f"Settling time: from the bump's start until |{w0.settling.signal} − final| stays within "
            f"{100 * w0.settling.band:g} % of the window's peak-to-peak (docs/model.md §9).", ""]


def record_section(metrics: dict) -> list[str]:
    record = RecordMetrics.from_dict(metrics)
    r, p = record.rms, record.peaks
    acc = roundoff.scale_of([r.bounce_acc, r.pitch_acc, r.roll_acc])
    unit = RmsMetrics.unit
    rows = [[g, strut, peak, tyre, "**LIFT-OFF**" if lifted else "none"]
            for g, strut, peak, tyre, lifted in zip(GEARS, r.strut.values(), p.strut_abs_max.values(),
                                                    p.tyre_force_min.values(), record.lift_off.values())]
    return ["## Whole record", "",
            f"RMS bounce acceleration {_fmt(r.bounce_acc)} {unit('bounce_acc')}, bounce {_fmt(r.bounce)} "
            f"{unit('bounce')}, pitch acceleration {_fmt(roundoff.clean(r.pitch_acc, acc))} {unit('pitch_acc')}, "
            f"roll acceleration {_fmt(roundoff.clean(r.roll_acc, acc))} {unit('roll_acc')} (values ≤ 1e-9 × the "
            "largest are round-off: 0).", "",
            table(["gear", RmsMetrics.label("strut", "strut RMS"), PeakMetrics.label("strut_abs_max", "strut max |s|"),
                   PeakMetrics.label("tyre_force_min", "min total tyre force"), "lift-off"], rows), ""]


def _valve_fraction(stab: dict) -> dict | None:
    return stab.get("valve_at_limit_fraction", stab.get("valve_limit_time_fraction"))


def _mm(value) -> str:
    return "–" if value is None else f"{1e3 * value:+.3g}"


def stability_section(stabilities: dict, level: str = "##") -> list[str]:
    """The stability verdict of each active case (metrics["stability"], models.stability.assess):
    accepted or rejected with the reasons, the linearised loop's spectral abscissa, the return to
    equilibrium (end offset and drift of bounce and struts), time at the valve limit, and strut
    travel against the strut's stroke."""
    stabilities = {k: v for k, v in stabilities.items() if v}
    if not stabilities:
        return []
    parts = [f"{level} Stability", "",
             "A result is accepted only if the closed loop linearised at equilibrium is stable (spectral abscissa "
             "< 0, the integral terms' exact zero eigenvalues set aside), the loop with the quadratic servo replaced "
             "by its describing function at the valve amplitude the record reached is stable too, the record "
             "returns to equilibrium (end offset and drift of bounce and every strut over the end of the record "
             "within tolerance) and no strut travels beyond its stroke.", ""]
    rows = []
    for label, st in stabilities.items():
        describing = [d for d in st.get("describing_function", []) if d.get("at") == "record peak"]
        valve = _valve_fraction(st) or {}
        stroke = st.get("stroke", {})
        used = max((v.get("used", 0.0) for v in stroke.values()), default=None) if stroke else \
            max(st.get("stroke_used", {}).values(), default=None)
        rows.append([label, "accepted" if st.get("accepted") else "**rejected**",
                     _fmt(st.get("spectral_abscissa")),
                     _fmt(describing[0]["spectral_abscissa"]) if describing else "–",
                     _mm(st.get("end_offset", {}).get("bounce")),
                     _mm(max(st.get("end_offset", {}).get("strut", {}).values(), key=abs, default=None)),
                     _mm(max(st.get("drift_rate", {}).get("strut", {}).values(), key=abs, default=None)),
                     "–" if not valve else f"{100 * max(valve.values()):.1f} %",
                     "–" if used is None else f"{100 * used:.1f} %"])
    parts += [table(["case", "verdict", "spectral abscissa at equilibrium (1/s)",
                     "spectral abscissa, describing function at the record's valve peak (1/s)",
                     "bounce end offset (mm)", "largest strut end offset (mm)", "largest strut drift (mm/s)",
                     "time at valve limit (largest gear)", "strut travel used (largest gear, of its stroke)"], rows), ""]
    for label, st in stabilities.items():
        if st.get("reasons"):
            parts += [f"`{label}` is rejected:", ""] + [f"- {r}" for r in st["reasons"]] + [""]
        for w in st.get("warnings", []):
            parts += [f"`{label}` warning: {w}", ""]
        stroke = st.get("stroke")
        if stroke:
            valve = _valve_fraction(st) or {}
            offsets = st.get("end_offset", {}).get("strut", {})
            drifts = st.get("drift_rate", {}).get("strut", {})
            rows = [[g, 1e3 * e["extension_max"], 1e3 * e["extension_travel"], 1e3 * e["compression_max"],
                     1e3 * e["compression_travel"], f"{100 * e['used']:.1f} %", _mm(offsets.get(g)), _mm(drifts.get(g)),
                     "–" if g not in valve else f"{100 * valve[g]:.1f} %"] for g, e in stroke.items()]
            parts += [f"`{label}` per gear (strut travel from static equilibrium against the travel the strut has):", "",
                      table(["gear", "max extension (mm)", "extension travel (mm)", "max compression (mm)",
                             "compression travel (mm)", "stroke used", "end offset (mm)", "drift (mm/s)",
                             "time at valve limit"], rows), ""]
    return parts


def write_simulate_report(out: Path, study: dict, runway, result, metrics: dict, margins: list = ()) -> None:
    """report.md and figures of a simulate study; `study`: the resolved study, `runway`: its runway object;
    `margins`: an active gear's loop-margins lines (activegear.report_margins.margins_section), after the verdict."""
    figures = simulate_figures(out, result, study.get("windows"), runway)
    solver = metrics["solver"]
    parts = [f"# {study['name']}", "", study.get("description") or "", "",
             f"Kind `{study['kind']}`; aircraft preset `{study['aircraft']['preset']}`"
             + (f" with overrides {study['aircraft']['overrides']}" if study["aircraft"]["overrides"] else "")
             + f"; gear `{study['gear']['type']}`; runway `{study['runway']['type']}` at "
               f"{study['runway']['speed']:g} m/s; {study['simulation']['duration']:g} s at {study['simulation']['output_dt']:g} s "
               f"output; integrator `{solver['integrator']}` ({solver['wall_s']:.3f} s).", ""]
    parts += reproduction_section(metrics)
    parts += variability_section(metrics)
    parts += windows_section(metrics)
    parts += record_section(metrics)
    if is_active(metrics.get("gear")):
        parts += stability_section({study["gear"]["type"]: metrics.get("stability")})
        parts += list(margins)  # issue 23: the loop margins metrics.json holds
    parts += comfort_section({study["gear"]["type"]: metrics["comfort"]})
    figures["1/3-octave bounce acceleration against the exposure lines"] = third_octave_figure(
        out / "figures" / "third_octave.png", {study["gear"]["type"]: metrics["comfort"]},
        "1/3-octave bounce acceleration (cf. Figs 18, 24)")
    parts += static_and_modes(metrics)
    parts += ["## Figures", ""] if any(figures.values()) else []
    for title, rel in figures.items():
        parts += image(title, rel, f"### {title}")
    (out / "report.md").write_text("\n".join(parts))


NO_KU_EXPLANATION = (
    "With valve sign +1 the P loop opposes the strut velocity: it is a damper. The strut-velocity response "
    "to a force at the same gear is positive real (collocated), so a damper alone cannot destabilise it, "
    "and a first-order valve lag adds less than 90° of phase: the loop's phase never reaches −180°, and no "
    "finite ultimate gain exists. The paper's Tables 2–3 cannot have come from this loop; with valve sign "
    "−1 (the sign of the paper's eqs 1–12) the loop feeds energy into the strut and has one.")


def write_zn_report(out: Path, study: dict, result, metrics: dict) -> None:
    zn = metrics["zn_tune"]
    d = metrics["gear"]
    figures = simulate_figures(out, result, study.get("windows"), None)
    parts = [f"# {study['name']}", "", study.get("description") or "", "",
             "Ziegler–Nichols ultimate-gain procedure on the model, one gear at a time (the others passive). "
             f"Method: {zn['method']}. Valve amplitude A = {zn['amplitude']:g} valve units; actuator: G nose "
             f"{d['servo_gain']['nose']:.4g} N, main {d['servo_gain']['left']:.4g} N, valve sign {d['valve_sign']:+d}, "
             f"coupling `{d['coupling']}`, valve lag {d['valve_lag_s']:g} s.", ""]
    rows = []
    for name, e in zn["gears"].items():
        if e["finite"]:
            rows.append([name, e["ku"], e["pu_s"], "–"])
        else:
            rows.append([name, "none", "–", e["reason"]])
    parts += ["## Ultimate gain", "", table(["gear", "Ku", "Pu (s)", "why none"], rows), ""]
    if any(not e["finite"] for e in zn["gears"].values()) and d["valve_sign"] == 1:
        parts += [NO_KU_EXPLANATION, ""]
    rows = []
    for name, e in zn["gears"].items():
        for rule in ZN_RULES:
            g = e["rules"].get(rule)
            p = e["paper_pid"] if rule == "PID" else None
            rows.append([name, rule, *(("–",) * 3 if g is None else (g["kp"], g["ki"], g["kd"])),
                         *((p["kp"], p["ki"], p["kd"]) if p else ("", "", ""))])
    parts += ["## Gains: classic rules on the model beside the paper", "",
              "P: kp = 0.5 Ku; PI: kp = 0.45 Ku, Ti = Pu/1.2; PID: kp = 0.6 Ku, Ti = Pu/2, Td = Pu/8; "
              "ki = kp/Ti, kd = kp·Td (the paper's law acts on the velocity error, so these are its kp, ki, kd).", "",
              table(["gear", "rule", "kp", "ki", "kd", "paper kp", "paper ki", "paper kd"], rows), ""]
    checks = [(name, e["simulation_check"]) for name, e in zn["gears"].items() if "simulation_check" in e]
    if checks:
        rows = [[name, k, v["kp"], v["valve_peak"], v["valve_rms_last_second"], "yes" if v["sustained"] else "no"]
                for name, c in checks for k, v in c.items()]
        parts += ["## Check by simulation", "",
                  "P-only on the study's runway below and above Ku (fixed path). The quadratic force law makes "
                  "the loop's gain grow with the valve amplitude, so above Ku an oscillation grows until the "
                  "valve limit holds it.", "",
                  table(["gear", "gain", "kp", "valve peak", "valve RMS, last second", "sustained"], rows), ""]
    parts += [f"## Resimulation with the {zn['rule']} gains", "",
              "Gain source per gear (zn_model where the model has a finite Ku, else the paper's): "
              + ", ".join(f"{g} {s}" for g, s in zn["gain_source"].items()) + ".", ""]
    parts += windows_section(metrics)
    parts += record_section(metrics)
    parts += stability_section({"resimulation": metrics.get("stability")})
    parts += ["## Figures", ""] if any(figures.values()) else []
    for title, rel in figures.items():
        parts += image(title, rel, f"### {title}")
    (out / "report.md").write_text("\n".join(parts))


def write_optimize_report(out: Path, study: dict, results: dict, metrics: dict, optimization: dict) -> None:
    """Objective of every candidate (all re-simulated with CVODES), gains, starts, overlay figure."""
    fig, ax = subplots(figsize=(8, 3.4))
    for name, result in results.items():
        ax.plot(result.t, result["bounce_acc"], lw=0.9, label=name)
    ax.set(xlabel="time (s)", ylabel="bounce acc. (m/s²)", title="Bounce acceleration per candidate (CVODES)")
    ax.legend(fontsize=8)
    _shade_windows(ax, study.get("windows"))
    overlay = _save(fig, out / "figures" / "candidates_bounce_acc.png")
    figures = simulate_figures(out, results.get("optimized", results["zn_paper"]), study.get("windows"), None)
    objective = optimization["objective"]
    passive = objective["passive"]
    verdicts = optimization.get("candidate_stability", {})
    holding = optimization.get("holding")
    point = point_word(holding)  # a bound-limited point is never called an optimum

    def verdict(name):
        v = verdicts.get(name)
        return "–" if v is None else ("stable" if v["stable"] else "**rejected**: " + "; ".join(v["reasons"]))

    rows = [[name, objective[name], "–" if objective[name] is None or not passive else
             f"{100 * (objective[name] - passive) / passive:+.1f} %", verdict(name)]
            for name in ("optimized", "zn_paper", "zn_model", "passive")]
    parts = [f"# {study['name']}", "", study.get("description") or "", "",
             "PID gains minimising the RMS bounce acceleration on the study's runway: IPOPT on the fixed-step "
             "path with exact gradients (AD through `mapaccum`), limited-memory Hessian; every candidate below "
             "re-simulated with CVODES on the same scenario.", "",
             "## Objective (RMS bounce acceleration, m/s²)", "",
             table(["gains", "RMS", "vs passive", "stability verdict"], rows), "",
             "A rejected candidate's RMS is not a result: its loop latches, drifts or over-strokes "
             "(docs/model.md, stability verdict).", "",
             f"NLP objective at the {point} (fixed path): {_fmt(optimization['nlp_objective'])} m/s²; "
             f"re-simulated with CVODES: {_fmt(optimization['resimulated_objective'])} m/s².", ""]
    gains = optimization["gains"]
    if gains:
        rows = [[gear, k, gains[gear][k], GAIN_PRESETS["zn_paper"][gear][i]]
                for gear in ("nose", "main") for i, k in enumerate(GAIN_NAMES)]
        parts += ["## Gains", "", table(["gear", "gain", "optimised", "paper (ZN)"], rows), ""]
    if holding is not None:
        parts += holding_section(holding, table, optimization.get("holding_tolerances"),
                                 (optimization.get("holding_tolerances") or {}).get("where", "the NLP's solution"))
    rows = [[s["start"], s["status"], s["iterations"], s["objective_rms"], s["wall_s"]]
            for s in optimization["solver"]["starts"]]
    parts += ["## Starts", "", table(["start", "IPOPT status", "iterations", "RMS (fixed path)", "wall (s)"], rows), ""]
    rows = [[name, c["value"], c["limit"], "yes" if c["value"] <= c["limit"] else "**no**", c["meaning"]]
            for name, c in optimization["constraints"].items()]
    parts += [f"## Checked on the CVODES re-simulation of the {point}", "",
              table(["check", "value", "limit", "satisfied", "meaning"], rows), ""]
    parts += record_section(metrics)
    parts += stability_section({"optimized": metrics.get("stability")})
    parts += image("candidates", overlay)
    for title, rel in figures.items():
        parts += image(title, rel, f"### {title}")
    (out / "report.md").write_text("\n".join(parts))
