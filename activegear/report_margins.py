"""The report's loop margins: per active gear of a compare study, the loop broken at that gear's
actuator force (models.linearise, the other gears closed), its gain and phase margins with their
crossover frequencies from python-control's `stability_margins`, and a Bode figure per gear.

The margins are computed in models.margins; this module renders them.

What it is for: a control engineer's first look at how robust each gear's loop is, beside the
stability verdict (which says whether the loop is stable; the margins say by how much). What it
must not do: simulate, or compute any physics (the matrices are models.linearise's); it reads the
resolved study, the cases' metrics (the verdict's valve amplitude) and rebuilds each case's gear
(building a law is cheap: its System is cached). Without python-control the section says so.

How. L(jω) is evaluated exactly from the state space on MARGIN_OMEGA and passed to
stability_margins as an interpolating frequency response (python-control's `poly` method converts
the 21-state loop to a transfer function, whose near-cancelled zero poles of the integral terms gave
a spurious gain crossover at 2e-12 rad/s on the main job's PID). A quadratic servo (the PID's
F = G·l|l|, zero slope at l = 0) is taken through its describing function at the valve amplitude
the record reached, per gear: the same loop the verdict judges.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from activegear.models.margins import case_margins, record_amplitude
from activegear.models.parameters import GEARS

def case_gear(case: dict):
    """The GearModel of a resolved compare case (rebuilt by its law; None if it does not build)."""
    from .gear import build_gear
    from .schema import Checker
    from .study import build_parameters

    checker = Checker("report")
    parameters = build_parameters(case["aircraft"], checker)
    return None if parameters is None else build_gear(case["gear"], parameters, checker)


def _num(value, fmt="{:.3g}") -> str:
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return "–"
    return "∞" if np.isinf(value) else fmt.format(value)


def _plain_frequency(value, _position=None) -> str:
    """Tick labels as plain text (0.01, 1, 1e+03): mathtext powers of ten cost most of a log axis's draw."""
    return f"{value:g}"


def bode_figure(path: Path, case: str, margins: dict) -> str | None:
    """Magnitude (dB) and phase of L at every gear of one case (a curve per gear), the crossovers marked.
    One figure per case: the three gears in one costs a third of three figures' drawing."""
    from matplotlib.ticker import FuncFormatter, LogLocator

    from .report import _save, subplots

    fig, (ax_mag, ax_phase) = subplots(2, 1, figsize=(7, 5), sharex=True)
    for i, (gear, m) in enumerate(margins.items()):
        omega, response = m["omega"], m["response"]
        colour = f"C{i}"
        ax_mag.semilogx(omega, 20 * np.log10(np.maximum(np.abs(response), 1e-300)), color=colour, label=gear)
        ax_phase.semilogx(omega, np.degrees(np.unwrap(np.angle(response))), color=colour, label=gear)
        for w, ax in ((m["gain_crossover_rad_s"], ax_mag), (m["phase_crossover_rad_s"], ax_phase)):
            if np.isfinite(w):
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


def margins_section(out: Path, study: dict, scenario, case_metrics: dict, level: str = "###") -> list[str]:
    """The report lines (and Bode figures) of every active continuous case of a compare study on one
    scenario. `study`: the resolved study; `case_metrics`: case name -> its metrics.json content."""
    from .gear import is_active
    from .report import drawing_enabled, image, table

    cases = {c["name"]: c for c in study.get("cases", [])}
    active = [n for n, m in case_metrics.items() if n in cases and is_active(m.get("gear"))]
    if not active:
        return []
    parts = [f"{level} Loop margins at each gear's actuator", ""]
    try:
        import control  # noqa: F401
    except ImportError:
        return parts + ["python-control is not installed (`pip install 'activegear[control]'`): no margins.", ""]
    parts += ["Each active gear's loop broken at its actuator force, the other gears closed (`activegear.linearise`, "
              "loop `open`), linearised at the static equilibrium inside the valve and force limits; L = minus the "
              "force the gear's law returns per newton put in, so its margins are the negative-feedback ones. A "
              "quadratic servo (F = G·l|l|, zero slope at l = 0) is taken through its describing function at the valve "
              "amplitude this record reached (the verdict's). Margins by python-control's `stability_margins` on L(jω) "
              "over 0.01–1e5 rad/s: ∞ where the phase never crosses −180° (gain margin) or |L| never crosses 1 "
              "(phase margin). The verdict above says whether the loop is stable; these say by how much.", ""]
    rows, figures = [], []
    for name in active:
        gear = case_gear(cases[name])
        if gear is None or gear.sampled is not None:
            rows.append([name, "all", "a sampled (discrete) law: not linearised here", "–", "–", "–", "–", "–"])
            continue
        stability = case_metrics[name].get("stability")
        amplitude = record_amplitude(stability)
        margins = case_margins(gear, stability)
        for g, m in margins.items():
            servo = ("describing function at A = " + f"{amplitude[GEARS.index(g)]:.3g}" if amplitude is not None
                     else ("small signal (servo slope 0: L = 0)" if m["notes"] else "linear"))
            unstable = m["open_loop_unstable_poles"]
            rows.append([name, g, servo, _num(m["gain_margin_db"], "{:.1f}"), _num(m["phase_crossover_rad_s"]),
                         _num(m["phase_margin_deg"], "{:.1f}"), _num(m["gain_crossover_rad_s"]),
                         _num(m["stability_margin"]) + ("" if not unstable else f" (L: {unstable} unstable poles)")])
        rel = bode_figure(out / "figures" / f"{scenario.name}_{name}_bode.png", name, margins) if drawing_enabled() else None
        if rel is not None:
            figures.append((f"{scenario.name}: {name}, Bode plot of the loop at each gear", rel))
    parts += [table(["case", "gear", "servo", "gain margin (dB)", "phase crossover (rad/s)", "phase margin (deg)",
                     "gain crossover (rad/s)", "min |1 + L|"], rows), ""]
    for title, rel in figures:
        parts += image(title, rel)
    return parts
