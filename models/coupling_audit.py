"""What the paper's actuator coupling does that a physical actuator cannot (docs/model.md §2, §5).

An actuator between fuselage and gear i is an internal force: it pushes the fuselage one way and the
gear's unsprung mass the other, so the aircraft-and-gears system feels no net external force from
it. With B_a = [Tᵀ; −I] (`consistent`) the translational rows of B_a·F — bounce (row 0) and the
three wheel masses (rows 3–5) — sum to ΣF − ΣF = 0. Eqs 1–12 as printed (`paper`, B_a = [−I; I])
put gear i's force in the i-th body equation instead: the bounce row gets −F_nose and the pitch and
roll rows get −F_left and −F_right as *moments*, while the wheels get +F each, so the translational
rows sum to F_left + F_right, an external vertical force on the aircraft from nowhere.

This module measures that force on a record and replays a record's force histories open loop, as an
exogenous input of the plant, under either coupling: replayed with their reaction (`consistent`),
the same forces show how much of a paper-coupling reduction the missing reaction supplies; replayed
under `paper`, they should reproduce the closed loop: `replay_agreement` says whether they do, within
the replay's own error estimated from the numbers (a check on the replay). No file I/O.
"""
from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from .parameters import GRAVITY, AircraftParameters
from .plant import (N_STATES, PLANT_OUTPUT_NAMES, PLANT_PARAMETER_NAMES, numeric_matrices, plant_function,
                    plant_output_function)
from .simulation import System, TimeGrid, simulate

TRANSLATIONAL_ROWS = (0, 3, 4, 5)  # bounce, wheel nose, wheel left, wheel right


def net_external_force(forces: np.ndarray, params: AircraftParameters, coupling: str) -> np.ndarray:
    """Net vertical force (N) the actuator forces `forces` (N × 3, nose, left, right) put on the
    aircraft-and-gears system: the sum of the translational rows of B_a·F at each sample."""
    b_active = numeric_matrices(params, coupling)["B_a"]
    forces = np.atleast_2d(np.asarray(forces, dtype=float))
    return forces @ b_active[list(TRANSLATIONAL_ROWS)].sum(axis=0)


def system_weight(params: AircraftParameters) -> float:
    """Weight (N) of the aircraft and its three unsprung gear masses, (M + m1 + m2 + m3)·g."""
    v = params.values
    return (v["M"] + v["m1"] + v["m2"] + v["m3"]) * GRAVITY


def net_force_summary(forces: np.ndarray, params: AircraftParameters, coupling: str) -> dict:
    """Peak and RMS of the net external force, and the peak as a fraction of the system weight."""
    net = net_external_force(forces, params, coupling)
    weight = system_weight(params)
    peak = float(np.max(np.abs(net))) if net.size else 0.0
    return {"coupling": coupling, "peak_N": peak, "rms_N": float(np.sqrt(np.mean(net ** 2))) if net.size else 0.0,
            "mean_N": float(np.mean(net)) if net.size else 0.0, "weight_N": weight, "peak_over_weight": peak / weight,
            "actuator_force_peak_N": float(np.max(np.abs(forces))) if np.size(forces) else 0.0}


@lru_cache(maxsize=None)
def forced_system(coupling: str = "consistent") -> System:
    """The plant with the active forces as exogenous inputs: w = runway elevation under nose, left,
    right (m), then the actuator force of each gear (N). Built from `plant_function` exactly as
    `models.simulation.passive_system` is, with F_a taken from w instead of zero."""
    plant, out = plant_function(coupling), plant_output_function(coupling)
    x = ca.SX.sym("x", N_STATES)
    w, w_rate = ca.SX.sym("w", 6), ca.SX.sym("w_rate", 6)
    p = ca.SX.sym("p", plant.size1_in(4))
    ode = ca.Function(f"forced_{coupling}_ode", [x, w, w_rate, p], [plant(x, w[:3], w_rate[:3], w[3:], p)])
    y = ca.Function(f"forced_{coupling}_outputs", [x, w, w_rate, p], [out(x, w[:3], w_rate[:3], w[3:], p)])
    return System(f"forced_{coupling}", ode, y, N_STATES, 6, p.numel(),
                  ("ug_nose", "ug_left", "ug_right", "replayed_force_nose", "replayed_force_left",
                   "replayed_force_right"), PLANT_OUTPUT_NAMES, PLANT_PARAMETER_NAMES)


def force_signal(elevation, t_samples: np.ndarray, forces: np.ndarray):
    """w(t) = [runway elevation(t), the force histories linearly interpolated between their samples]."""
    t_samples = np.asarray(t_samples, float)
    forces = np.asarray(forces, float)

    def signal(t):
        t = np.atleast_1d(np.asarray(t, float))
        replay = np.column_stack([np.interp(t, t_samples, forces[:, i]) for i in range(3)])
        return np.hstack([np.asarray(elevation(t), float).reshape(t.size, 3), replay])

    return signal


def replay(runway, forces: np.ndarray, t_samples: np.ndarray, params: AircraftParameters, grid: TimeGrid,
           coupling: str, integrator: str = "fixed", max_step: float | None = None, jit: bool = True,
           x0: np.ndarray | None = None):
    """Simulate the plant under `coupling` on `runway` with the actuator forces prescribed open loop
    (`forces`: N × 3 at `t_samples`). The forces kink at every sample: on the exact path (`auto`, as
    the compare kind passes it; the forced plant is linear) each output interval's straight piece is
    integrated exactly, where CVODES would restart at every output interval. The default, `fixed`
    (RK4), is kept for the tests that replay on it. `x0`: the plant's initial state (12),
    that of the record being replayed (default: static equilibrium on flat ground)."""
    kwargs = {} if max_step is None else {"max_step": max_step}
    breakpoints = runway.breakpoints() if integrator == "cvodes" else None
    return simulate(forced_system(coupling), force_signal(runway.elevation, t_samples, forces), params.vector(),
                    grid, integrator, x0=None if x0 is None else np.asarray(x0, float)[:N_STATES], jit=jit,
                    breakpoints=breakpoints, **kwargs)


REPLAY_FLOOR_PCT_POINTS = 1e-6
"""The smallest tolerance of replay_agreement (percentage points): where the forces are (nearly)
zero the interpolation estimate vanishes, and two records' RMS still differ by round-off (1e-9
relative, 1e-7 percentage points); 1e-6 leaves a margin above that, far below any score shown
(0.1 percentage point)."""


def halved_samples(n_samples: int) -> np.ndarray:
    """Indices of every other sample of a record of n_samples, its last sample always kept (the
    interpolated history must reach the end of the record, not be held over its last interval)."""
    if n_samples < 2:
        return np.arange(n_samples)
    return np.unique(np.r_[np.arange(0, n_samples, 2), n_samples - 1])


def replay_agreement(closed_loop: dict, replay_full: dict, replay_halved: dict) -> dict:
    """Whether a replay reproduces the closed loop it replays, score by score (each a dict of
    percentage scores, e.g. {"score": ..., "displacement_score": ...}).

    The replay differs from the closed loop only by the forces between samples: linearly
    interpolated, an O(h²) error. Replayed from every other sample (2h) the error is four times
    as large, so |s(2h) − s(h)| is three times the replay's own error |s(h) − s_true|, asymptotically.
    The tolerance of each score is |s(2h) − s(h)| itself (three times the estimated error), at
    least REPLAY_FLOOR_PCT_POINTS. The replay reproduces the closed loop when every score's
    difference is within its tolerance. A score that is None (no metric) on either side is not
    compared and makes `reproduces` False."""
    scores, reproduces = {}, True
    for name, closed in closed_loop.items():
        full, halved = replay_full.get(name), replay_halved.get(name)
        if closed is None or full is None or halved is None:
            scores[name] = {"closed_loop": closed, "replay": full, "difference": None, "tolerance": None,
                            "within": False}
            reproduces = False
            continue
        estimate = abs(halved - full) / 3.0
        tolerance = max(abs(halved - full), REPLAY_FLOOR_PCT_POINTS)
        difference = full - closed
        within = bool(abs(difference) <= tolerance)
        reproduces = reproduces and within
        scores[name] = {"closed_loop": float(closed), "replay": float(full), "difference": float(difference),
                        "error_estimate": float(estimate), "tolerance": float(tolerance), "within": within}
    return {"reproduces": reproduces, "unit": "percentage points", "scores": scores,
            "rule": "each score within |s(2h) − s(h)| (three times the interpolation error estimate) of the "
                    "closed loop's"}


def curve_verdicts(curve: dict) -> dict:
    """One `paper`-coupling curve of the servo-gain sweep in the audit's words: its valve sign and
    best point, the factors accepted and rejected (G = 0 left out), the first rejected one with its
    reasons, and the rejected factors whose loop is unstable or diverged."""
    rejected = [p for p in curve["points"] if p["factor"] > 0 and not p["accepted"]]
    accepted = [p for p in curve["points"] if p["factor"] > 0 and p["accepted"]]
    return {"valve_sign": curve["valve_sign"], "best": curve["best"],
            "accepted_factors": [p["factor"] for p in accepted], "rejected_factors": [p["factor"] for p in rejected],
            "first_rejected": (None if not rejected else {"factor": rejected[0]["factor"], "reasons": rejected[0]["reasons"]}),
            "unstable_factors": [p["factor"] for p in rejected if {"unstable", "diverged"} & set(p["reason_codes"])]}


def missing_reaction(closed_loop_score, consistent_score):
    """How much of the closed loop's score (% points) the missing actuator reaction gives: the
    consistent-coupling replay's score minus the closed loop's (None if either is missing)."""
    return None if closed_loop_score is None or consistent_score is None else consistent_score - closed_loop_score
