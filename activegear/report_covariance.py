"""`runway.analysis: covariance` of the simulate kind: the checks of the study, the metrics (the
stationary RMS of models.covariance instead of a simulated record), report.md and the
transmissibility figure. Physics and metrics.json's `covariance` entry stay in models.covariance
(covariance_summary); this module only calls it, adds what the app knows (static state, modes,
runway, gear) and draws. Nothing is simulated.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from activegear.models import covariance as C
from activegear.models.errors import RunFailure
from activegear.models.plant import modal_analysis
from activegear.models.simulation import passive_system

from .gear import is_active
from .report import _save, image, subplots, table
from .results import StudyResult

TRANSMISSIBILITY_OUTPUTS = ("bounce_acc", "pitch_acc", "strut_nose", "strut_left")
FREQUENCIES_HZ = np.logspace(-1, np.log10(50.0), 300)  # the transmissibility grid (Hz)
REPORTED = ("bounce", "pitch", "roll", "bounce_acc", "pitch_acc", "roll_acc", "strut_nose", "strut_left",
            "strut_right", "strut_rate_nose", "strut_rate_left", "strut_rate_right", "tyre_compression_nose",
            "tyre_compression_left", "tyre_force_nose", "tyre_force_left", "force_nose", "force_left")


def requested(data: dict) -> bool:
    """Whether the study asks for the covariance analysis (a random runway with analysis: covariance)."""
    runway = data.get("runway") or {}
    return runway.get("type") == "random" and runway.get("analysis") == "covariance"


def check(data: dict, gear, checker) -> None:
    """Exit-2 errors of a covariance study: the gear must be a continuous linear loop, and keys that
    act on a simulated record (seeds, windows, require_contact) have no effect."""
    from .study import exact_refusal  # the exact path's own test of a linear loop
    reason = exact_refusal(gear, "gear")
    if reason is not None:
        checker.error("runway.analysis", f"covariance needs a linear continuous loop; {reason}; use "
                                         f"runway.analysis: simulation")
    if data["variability"]["seeds"]:
        checker.error("variability.seeds", "has no effect with runway.analysis: covariance (the stationary RMS is "
                                           "the mean over all seeds); set it to 0 or use runway.analysis: simulation")
    if data["windows"]:
        checker.error("windows", "have no effect with runway.analysis: covariance (there is no record); remove them "
                                 "or use runway.analysis: simulation")
    if data["simulation"]["require_contact"]:
        checker.error("simulation.require_contact", "has no effect with runway.analysis: covariance (no record to "
                                                    "check for lift-off); use runway.analysis: simulation")


# metrics.json's `covariance` entry: composed with the numbers, in models.covariance.
covariance_metrics = C.covariance_summary


def run(study, progress, writer) -> StudyResult:
    """The covariance analysis of a simulate study (no simulation): metrics and the figure data."""
    gear, runway = study.built["gear"], study.runway
    metrics = {"study": study.name, "kind": study.data["kind"], "analysis": "covariance"}
    try:
        metrics["covariance"] = covariance_metrics(gear.system, gear.parameters, runway)
    except C.UnstableLoop as exc:  # an unstable loop is not a result: a run failure (exit 1), one line
        raise RunFailure(f"runway.analysis: covariance: the {gear.description.get('type')} gear: {exc}") from None
    progress.stage(f"stationary covariance ({runway.mapping}) of the {gear.description.get('type')} gear")
    curves = {gear.description.get("type", "gear"): C.transmissibility(
        gear.system, gear.parameters, FREQUENCIES_HZ, runway.track.speed, runway.mapping, TRANSMISSIBILITY_OUTPUTS)}
    if is_active(gear.description):
        curves["passive"] = C.transmissibility(passive_system(), study.parameters.vector(), FREQUENCIES_HZ,
                                               runway.track.speed, runway.mapping, TRANSMISSIBILITY_OUTPUTS)
    metrics["covariance"]["transmissibility"] = {"frequency_hz": FREQUENCIES_HZ,
                                                 "mapping": runway.mapping, "curves": curves}
    static = study.parameters.static_state()
    metrics["static"] = {k: dict(zip(("nose", "left", "right"), v)) for k, v in static.items()}
    metrics["modes"] = modal_analysis(study.parameters)
    metrics["runway"] = runway.describe()
    metrics["gear"] = gear.description
    return StudyResult(study.data, "simulate", 0, metrics, {}, writer, context={})


def transmissibility_figure(path: Path, metrics: dict) -> str | None:
    """|H| from runway elevation to bounce and pitch acceleration and strut travel, per gear curve."""
    data = metrics["covariance"]["transmissibility"]
    f = np.asarray(data["frequency_hz"])
    fig, axes = subplots(3, 1, figsize=(8, 8), sharex=True)
    panels = (("bounce_acc", ("bounce_acc",), "bounce acc. (m/s² per m)"),
              ("pitch_acc", ("pitch_acc",), "pitch acc. (rad/s² per m)"),
              ("strut", ("strut_nose", "strut_left"), "strut travel (m per m)"))
    for ax, (_, outputs, label) in zip(axes, panels):
        for name, curve in data["curves"].items():
            for output, style in zip(outputs, ("-", "--")):
                ax.loglog(f, np.asarray(curve[output]), style, label=f"{name} {output}")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    axes[-1].set_xlabel("frequency (Hz)")
    axes[0].set_title(f"transmissibility from runway elevation (mapping {data['mapping']})")
    return _save(fig, path, layout="tight")


def write_report(out: Path, result: StudyResult) -> None:
    """report.md and figures/transmissibility.png of a covariance study."""
    study, metrics = result.study, result.metrics
    cov = metrics["covariance"]
    parts = [f"# {study['name']}", "", study.get("description") or "", "",
             f"Kind `{study['kind']}` with `runway.analysis: covariance`: stationary RMS by one Lyapunov equation of "
             f"the loop augmented with the shaping filter (docs/covariance.md), no simulation. Gear "
             f"`{study['gear']['type']}`; random runway σ = {cov['sigma_m']:g} m, α = {cov['alpha_rad_m']:g} rad/m at "
             f"{cov['speed_m_s']:g} m/s, mapping `{cov['mapping']}`"
             + (f" (wheelbase delay by a Padé cascade of order {cov['pade_order']})" if cov["pade_order"] else "")
             + ".", ""]
    knots = cov["interpolated"]
    rows = []
    for name in REPORTED:
        if name not in cov["rms"]:
            continue
        value = cov["rms"][name]
        k_value = (knots["rms"] or {}).get(name) if knots.get("rms") else None
        rows.append([name, "∞ (white-noise feedthrough)" if value is None else value,
                     "–" if k_value is None else k_value])
    parts += ["## Stationary RMS", "",
              "Deviations from the static state. *Shaping filter*: the paper's continuous runway (eqs 25–26); "
              f"*interpolated knots*: the profile as the simulation reads it, knots {knots['spacing_m']:g} m apart, "
              "linearly interpolated (what a long simulation's RMS estimates)."
              + (f" Not available: {knots['reason']}" if knots.get("reason") else ""), "",
              table(["output", "shaping filter", "interpolated knots"], rows), ""]
    axes = [[axis, cov["a_w"][axis], cov["k_a_w"][axis]] for axis in cov["a_w"]]
    parts += ["## ISO 2631-1 weighted accelerations (shaping filter)", "",
              table(["axis", "a_w", "k·a_w (m/s²)"], axes), "", f"a_v = {cov['a_v']:.4g} m/s².", ""]
    rel = transmissibility_figure(out / "figures" / "transmissibility.png", metrics)
    parts += image("Transmissibility", rel, "## Figures")
    (out / "report.md").write_text("\n".join(parts))
