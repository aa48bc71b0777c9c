"""Loop margins of a gear's loop broken at its actuator force (models.linearise, loop 'open'): the
gain and phase margins with their crossover frequencies from python-control's `stability_margins`,
the least |1 + L| and L's own unstable poles. python-control is the extra `control`: it is imported
only when a margin is asked for.

How. L(jω) is evaluated exactly from the state space on MARGIN_OMEGA and passed to
stability_margins as an interpolating frequency response (python-control's `poly` method converts
the 21-state loop to a transfer function, whose near-cancelled zero poles of the integral terms gave
a spurious gain crossover at 2e-12 rad/s on the main job's PID). A quadratic servo (the PID's
F = G·l|l|, zero slope at l = 0) is taken through its describing function at the valve amplitude
the record reached, per gear: the same loop the verdict judges. What it must not do: simulate, draw,
do file I/O.
"""
from __future__ import annotations

import warnings

import numpy as np

from .linearise import LinearisationError, loop_model
from .parameters import GEARS

# 500 log-spaced frequencies over 1e-2 to 1e5 rad/s (below the slowest body mode, above the valve's
# and the derivative filter's poles at 250 and 500 rad/s and the wheel-hop modes). Measured on the main
# job's PID at full valve (left gear): the phase margin 93.549744 deg and its crossover 5.5504019 rad/s
# at 500 points agree with 2000 points to 2e-9 and 5e-8 relative (1000 points: 1e-8 and 1e-9); each
# loop's margins cost ≈ 0.1 s at 500 points, 0.2 s at 1000.
MARGIN_OMEGA = np.logspace(-2, 5, 500)


def loop_margins(model, omega=MARGIN_OMEGA) -> dict:
    """Margins of a broken loop (a models.linearise LinearModel with loop 'open'): python-control's
    stability_margins of L = loop_return/force_in on `omega` (rad/s). gain_margin is a ratio (inf: the
    phase never crosses −180° on the grid), phase_margin_deg in degrees (inf: |L| never crosses 1),
    crossovers in rad/s (nan where there is none); stability_margin is min |1 + L(jω)|. Also the
    number of L's own poles in the right half plane (the margins alone certify nothing if > 0)."""
    import control

    gear = model.gear
    siso = model.select([f"force_in_{gear}"], [f"loop_return_{gear}"])
    response = siso.frequency_response(omega)[:, 0, 0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the interpolating FRD's note that frequencies lie between its points
        gm, pm, sm, wpc, wgc, wms = control.stability_margins(control.FRD(response, omega, smooth=True))
    eigenvalues = siso.eigenvalues()
    scale = max(1.0, float(np.max(np.abs(eigenvalues))))
    return {"gain_margin": float(gm), "gain_margin_db": float(20 * np.log10(gm)) if np.isfinite(gm) else float("inf"),
            "phase_margin_deg": float(pm), "phase_crossover_rad_s": float(wpc), "gain_crossover_rad_s": float(wgc),
            "stability_margin": float(sm), "stability_margin_rad_s": float(wms),
            "open_loop_unstable_poles": int(np.sum(eigenvalues.real > 1e-9 * scale)),
            "omega": omega, "response": response, "notes": siso.notes}


def record_amplitude(stability: dict | None):
    """The valve amplitude (valve units, per gear) the record reached, as the verdict's describing
    function took it; None without one (a law with no quadratic servo, or a valve that never moved)."""
    for entry in (stability or {}).get("describing_function", []):
        if entry.get("at") == "record peak":
            return np.array([entry["amplitude"][g] for g in GEARS], float)
    return None


def case_margins(gear, stability: dict | None) -> dict:
    """{gear name: loop_margins} of one active continuous case, the servo at the record's amplitude."""
    amplitude = record_amplitude(stability)
    coupling = gear.description.get("coupling", "consistent")
    out = {}
    for g in GEARS:
        try:
            model = loop_model(gear.system, gear.parameters, coupling=coupling, loop="open", gear=g,
                               valve_amplitude=amplitude)
        except LinearisationError:  # a valve_amplitude for a loop without a quadratic servo
            model = loop_model(gear.system, gear.parameters, coupling=coupling, loop="open", gear=g)
        out[g] = loop_margins(model)
    return out
