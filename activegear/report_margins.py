"""The report's loop margins: per active gear of a case, the loop broken at that gear's actuator
force (models.linearise, the other gears closed), its gain and phase margins with their crossover
frequencies and min |1 + L|, and one Bode figure per case (a curve per gear). Used by the compare
report (per scenario) and the simulate report.

What it is for: a control engineer's first look at how robust each gear's loop is, beside the
stability verdict (which says whether the loop is stable; the margins say by how much). What it
must not do: compute anything. The kinds compute the margins where the verdict is computed
(models.margins.case_loop_margins) into each case's metrics.json `loop_margins`, and hand the Bode
data (ω, L(jω)) over in the result's context; this module renders the one and draws the other, and
rebuilds no gear and linearises nothing. Without the Bode data (a result without its context) the
table is still written, without the figure.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from activegear.models.margins import loop_margins_from_dict
from activegear.models.parameters import GEARS


def _num(value, fmt="{:.3g}") -> str:
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return "–"
    return "∞" if np.isinf(value) else fmt.format(value)


def _plain_frequency(value, _position=None) -> str:
    """Tick labels as plain text (0.01, 1, 1e+03): mathtext powers of ten cost most of a log axis's draw."""
    return f"{value:g}"


def bode_figure(path: Path, case: str, record, bode: dict) -> str | None:
    """Magnitude (dB) and phase of L at every gear of one case (a curve per gear), the crossovers marked.
    `record`: the case's CaseLoopMargins; `bode`: {gear: (ω rad/s, L(jω))}. One figure per case: the
    three gears in one costs a third of three figures' drawing."""
    from matplotlib.ticker import FuncFormatter, LogLocator

    from .report import _save, subplots

    fig, (ax_mag, ax_phase) = subplots(2, 1, figsize=(7, 5), sharex=True)
    for i, (gear, (omega, response)) in enumerate(bode.items()):
        m = getattr(record.gears, gear).to_dict()
        colour = f"C{i}"
        ax_mag.semilogx(omega, 20 * np.log10(np.maximum(np.abs(response), 1e-300)), color=colour, label=gear)
        ax_phase.semilogx(omega, np.degrees(np.unwrap(np.angle(response))), color=colour, label=gear)
        for w, ax in ((m["gain_crossover_rad_s"], ax_mag), (m["phase_crossover_rad_s"], ax_phase)):
            if w is not None:
                ax.axvline(w, color=colour, lw=0.8, ls=":")
    ax_mag.axhline(0.0, color="grey", lw=0.8, ls="--")
    ax_phase.axhline(-180.0, color="grey", lw=0.8, ls="--")
    for ax in (ax_mag, ax_phase):
        ax.xaxis.set_major_locator(LogLocator(base=10.0, numticks=12))
        ax.xaxis.set_major_formatter(FuncFormatter(_plain_frequency))
        ax.minorticks_off()
    ax_mag.set_ylabel("|L| (dB)")
    ax_phase.set_ylabel("phase of L (deg)")
    ax_phase.set_xlabel("ω (rad/s)")
    ax_mag.legend(loc="lower left", fontsize=8)
    ax_mag.set_title(f"{case}: the loop broken at each gear's actuator force")
    return _save(fig, path)


EXPLANATION = (
    "Each active gear's loop broken at its actuator force, the other gears closed (`activegear.linearise`, loop "
    "`open`), linearised at the static equilibrium inside the valve and force limits; L = minus the force the "
    "gear's law returns per newton put in, so its margins are the negative-feedback ones. A quadratic servo "
    "(F = G·l|l|, zero slope at l = 0) is taken through its describing function at the valve amplitude this "
    "record reached (the verdict's). Margins by python-control's `stability_margins` on L(jω) over "
    "{low:g}–{high:g} rad/s ({points} frequencies), computed with the run (metrics.json `loop_margins`): ∞ where "
    "the phase never crosses −180° (gain margin) or |L| never crosses 1 (phase margin). The verdict above says "
    "whether the loop is stable; these say by how much.")


def _servo(record, gear: str) -> str:
    if record.valve_amplitude is not None:
        return f"describing function at A = {getattr(record.valve_amplitude, gear):.3g}"
    return "small signal (servo slope 0: L = 0)" if record.notes else "linear"


def margins_section(out: Path, case_metrics: dict, bode: dict | None = None, figure_prefix: str = "",
                    level: str = "###", title_prefix: str = "") -> list[str]:
    """The report lines (and Bode figures) of the cases whose metrics hold `loop_margins`.
    `case_metrics`: case name -> its metrics.json content; `bode`: case name -> {gear: (ω, L(jω))}
    (the result's context; None: no figures); figures are figures/<figure_prefix><case>_bode.png."""
    from .report import drawing_enabled, image, table

    entries = {n: loop_margins_from_dict(m["loop_margins"]) for n, m in case_metrics.items() if m.get("loop_margins")}
    if not entries:
        return []
    parts = [f"{level} Loop margins at each gear's actuator", ""]
    grid = next((r.frequency_grid for r in entries.values() if r.linearised), None)
    if grid is not None:
        parts += [EXPLANATION.format(low=grid.min_rad_s, high=grid.max_rad_s, points=grid.points), ""]
    rows, figures = [], []
    for name, record in entries.items():
        if not record.linearised:
            rows.append([name, "all", f"not linearised: {record.reason}", "–", "–", "–", "–", "–"])
            continue
        for g in GEARS:
            m = getattr(record.gears, g)
            unstable = m.open_loop_unstable_poles
            rows.append([name, g, _servo(record, g), _num(m.gain_margin_db, "{:.1f}"), _num(m.phase_crossover_rad_s),
                         _num(m.phase_margin_deg, "{:.1f}"), _num(m.gain_crossover_rad_s),
                         _num(m.stability_margin) + ("" if not unstable else f" (L: {unstable} unstable poles)")])
        curves = (bode or {}).get(name)
        if curves and drawing_enabled():
            rel = bode_figure(out / "figures" / f"{figure_prefix}{name}_bode.png", name, record, curves)
            if rel is not None:
                figures.append((f"{title_prefix}{name}, Bode plot of the loop at each gear", rel))
    parts += [table(["case", "gear", "servo", "gain margin (dB)", "phase crossover (rad/s)", "phase margin (deg)",
                     "gain crossover (rad/s)", "min |1 + L|"], rows), ""]
    for title, rel in figures:
        parts += image(title, rel)
    return parts
