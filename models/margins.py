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

Records. `GearLoopMargins` (one gear's loop) and `CaseLoopMargins` (every gear of a case, the servo,
the frequency grid, notes) are models.records Records, a unit per field; `LoopNotLinearised` is the
short entry of a case whose loop is not linearised (a sampled law: a discrete loop); they are
defined in models.records beside every other metric record (so unit_of knows their paths) and
re-exported here. `to_dict()` is
JSON-able: a non-finite number is null, as activegear.formats writes every non-finite float; a null
margin (gain_margin, gain_margin_db, phase_margin_deg) means ∞ (its crossover never occurs on the
grid), a null crossover frequency means none; `from_dict` restores inf and nan. metrics.json
`loop_margins` holds one of them (docs/study_format.md §7.4); the Bode data (ω, L(jω)) are not in it.
"""
import warnings

import numpy as np

from .linearise import LinearisationError, loop_model
from .parameters import GEARS
from .records import (CONVENTION, INFINITE_WHEN_NULL, LOOP, NO_CONTROL_REASON, SAMPLED_REASON,  # noqa: F401
                      CaseLoopMargins, FrequencyGrid, GearLoopMargins, GearsLoopMargins, LoopNotLinearised,
                      PerGear, loop_margins_from_dict)

# 200 log-spaced frequencies over 1e-2 to 1e5 rad/s (below the slowest body mode, above the valve's
# and the derivative filter's poles at 250 and 500 rad/s and the wheel-hop modes). Measured on the main
# job's PID at the bump's valve amplitude (left gear, A = 0.85): the phase margin 95.336745 deg and its
# crossover 4.7083342 rad/s at 200 points agree with 2000 points to 8e-9 and 2e-8 relative; min |1 + L|
# is the grid's least value (0.9811 against 0.9809 at 2000: 3e-4). A loop's margins cost 0.03 s at 200
# points against 0.1 s at 500 (python-control's interpolating FRD), and every active simulate and compare
# case computes them for three gears: 500 points cost 40 % of a 10-s PID run.
MARGIN_OMEGA = np.logspace(-2, 5, 200)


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


# The records of metrics.json `loop_margins` are models.records' (CaseLoopMargins, GearLoopMargins,
# LoopNotLinearised): every metric record in one place, so unit_of knows their paths.


def case_loop_margins(gear, stability: dict | None, ground0=(0.0, 0.0, 0.0), omega=MARGIN_OMEGA):
    """(record, bode) of one active case: a CaseLoopMargins (every gear's loop_margins, the servo at
    the record's valve amplitude as the verdict took it) and bode = {gear: (ω rad/s, L(jω))}; or a
    LoopNotLinearised and None (a sampled law, python-control missing, a loop that cannot be broken).
    `gear`: the case's GearModel (system, parameters, description, sampled); `ground0` (m): the
    profile under the wheels at t = 0, as activegear.linearise takes it."""
    if gear.sampled is not None:
        return LoopNotLinearised(False, SAMPLED_REASON), None
    try:
        import control  # noqa: F401
    except ImportError:
        return LoopNotLinearised(False, NO_CONTROL_REASON), None
    amplitude = record_amplitude(stability)
    coupling = gear.description.get("coupling", "consistent")
    gears, bode, notes = {}, {}, []
    for g in GEARS:
        try:
            model = loop_model(gear.system, gear.parameters, ground0, coupling=coupling, loop="open", gear=g,
                               valve_amplitude=amplitude)
        except LinearisationError as exc:
            return LoopNotLinearised(False, str(exc)), None
        m = loop_margins(model, omega)
        gears[g] = GearLoopMargins.of(m)
        bode[g] = (m["omega"], m["response"])
        notes += [n for n in m["notes"] if n not in notes]
    if amplitude is not None:
        servo = "quadratic servo through its describing function at the record's valve peak amplitude"
    elif notes:
        servo = "quadratic servo at equilibrium: zero slope, no force (small-signal loop gain zero)"
    else:
        servo = "linear law (no quadratic servo)"
    grid = FrequencyGrid(float(omega[0]), float(omega[-1]), int(len(omega)))
    record = CaseLoopMargins(True, LOOP, CONVENTION, servo, None if amplitude is None else PerGear.of(list(map(float, amplitude))),
                             grid, GearsLoopMargins(*(gears[g] for g in GEARS)), notes)
    return record, bode
