"""The stability verdict of one simulated result: is it a result at all?

An active loop can latch (a strut runs away until the valve limit holds it), drift, or use more
stroke than the strut has, and still give a small acceleration number. Every result carries:

- the closed loop linearised at static equilibrium (the System's own Jacobian): its spectral
  abscissa, with the exact zero eigenvalue of every integral term set aside (I + ki·s is conserved,
  see `models.controllers.integral_mode_count`);
- for a quadratic servo (F = G l|l|, zero slope at l = 0, so the small-signal loop is the passive
  one), the same loop with the servo replaced by its describing function at the valve amplitude the
  record reached, and at full valve (the latter a warning only: the record never went there);
- whether the record returns to equilibrium: mean offset and drift rate (least-squares slope) of
  every strut deflection and of the bounce relative to the ground under the wheels, over the last
  END_FRACTION of the record, against RETURN_TOLERANCE × that signal's peak-to-peak (the drift only
  where the ground is still over that window: see return_to_equilibrium);
- strut travel against the travel the strut has (`AircraftParameters.strut_travel`);
- the fraction of the record with the valve command at its limit.

`stable` is true only if the linearised loops are stable, the record returns to equilibrium and no
strut exceeds its travel; `reasons` says why not, in words, and `reason_codes` (REASON_CODES) what
kind (the verdict is built as a models.records.Verdict, each field with its unit; `assess` gives
its `to_dict()`). The rule is the same for every law: a record that has not returned is rejected even when its
loop is linear and stable (then the reason says the record ended while it was still moving). Pure
NumPy/CasADi on a result: no I/O.
"""
from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from .controllers import describing_function_twin, integral_mode_count, valve_stroke_limit
from .discretise import zero_order_hold
from .parameters import GEARS
from .plant import numeric_matrices
from .records import BounceAndStrutRates, BounceAndStruts, GearStroke, PerGear, StrokeUse, Verdict

END_FRACTION = 0.2  # last fifth of the record judges the return to equilibrium
MIN_END_S = 0.2  # s, at least this long
# A record has returned to equilibrium when, over its end window, both |mean offset| and
# |drift rate × window length| are within this fraction of the signal's own peak-to-peak over the
# record (for the struts: of the largest strut peak-to-peak, so a quiet gear is not judged on its
# own round-off). A latched strut sits at ≈ its whole excursion (fraction ≈ 1); a stable record on a
# random runway keeps its end-window mean within ≈ 1/20 of its peak-to-peak.
RETURN_TOLERANCE = 0.2
# The kinds of reason a verdict gives (its `reason_codes`, one per kind present): code that acts on a
# verdict branches on these; `reasons` are the sentences for people. The app layer adds two of its
# own for sweep points: "lift_off" and "diverged".
REASON_CODES = ("unstable", "no_return", "over_stroke")
ROUND_OFF = 1e-12  # m: offsets below this are zero whatever the scale


@lru_cache(maxsize=None)
def linearisation(system) -> ca.Function:
    """(x, w, p) -> (∂ẋ/∂x, ∂ẋ/∂w) of `system` (ẇ = 0): its state and input Jacobians."""
    x = ca.SX.sym("x", system.n_states)
    w = ca.SX.sym("w", system.n_inputs)
    p = ca.SX.sym("p", system.n_parameters)
    xdot = system.ode(x, w, ca.SX.zeros(system.n_inputs), p)
    return ca.Function(f"{system.name}_linearisation", [x, w, p], [ca.jacobian(xdot, x), ca.jacobian(xdot, w)])


def _at_rest(system, vector) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) at static equilibrium on flat ground (x = 0, w = 0)."""
    a, b = linearisation(system)(np.zeros(system.n_states), np.zeros(system.n_inputs), np.asarray(vector, float))
    return np.array(a), np.array(b)


def linearised_eigenvalues(system, vector: np.ndarray) -> np.ndarray:
    """Eigenvalues (1/s) of ∂ẋ/∂x at static equilibrium on flat ground (x = 0, w = 0)."""
    return np.linalg.eigvals(_at_rest(system, vector)[0])


def sampled_loop_eigenvalues(system, vector: np.ndarray, law) -> np.ndarray | None:
    """For a sampled linear law F_k = −K x(t_k) held over Δt_c (a law with `linear_gain()`), the
    continuous-equivalent eigenvalues ln(μ)/Δt_c (1/s) of its exact discrete loop
    x_{k+1} = (Φ − Γ K) x_k, Φ, Γ the zero-order hold of the System linearised at equilibrium with
    the law's outputs as its last inputs. A law with states of its own that knows its loop (an LQR
    or MPC on an extended state: `loop_eigenvalues()`) gives them itself. None for a law with
    neither (no exact map)."""
    if hasattr(law, "loop_eigenvalues"):
        return np.asarray(law.loop_eigenvalues())
    if not hasattr(law, "linear_gain"):
        return None
    a, b = _at_rest(system, vector)
    b = b[:, system.n_inputs - law.n_outputs:]
    phi, gamma = zero_order_hold(a, b, law.control_dt)
    gain = np.zeros((law.n_outputs, system.n_states))
    k = np.asarray(law.linear_gain(), float)
    gain[:, :k.shape[1]] = k
    mu = np.linalg.eigvals(phi - gamma @ gain)
    return np.log(mu.astype(complex)) / law.control_dt


def spectral_abscissa(eigenvalues: np.ndarray, neutral: int = 0) -> tuple[float, int]:
    """Largest real part, after setting aside up to `neutral` eigenvalues at zero (to round-off of the
    spectral radius). Returns (abscissa, how many were set aside)."""
    eigenvalues = np.asarray(eigenvalues)
    scale = max(1.0, float(np.max(np.abs(eigenvalues)))) if eigenvalues.size else 1.0
    order = np.argsort(np.abs(eigenvalues))
    drop = [i for i in order[:neutral] if abs(eigenvalues[i]) <= 1e-9 * scale]
    kept = np.delete(eigenvalues, drop)
    return (float(np.max(kept.real)) if kept.size else float("-inf")), len(drop)


def _end_window(t: np.ndarray) -> np.ndarray:
    span = max(MIN_END_S, END_FRACTION * (t[-1] - t[0]))
    mask = t >= t[-1] - span - 1e-12
    return mask if np.count_nonzero(mask) >= 3 else np.arange(t.size) >= t.size - 3


def _offsets_and_drifts(t: np.ndarray, y: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and least-squares slope over the mask of each row of y (K × len(t)): the slope of the
    straight-line fit in closed form about the window's mean time, Σ τ·y / Σ τ² (τ = t − mean t)."""
    tt, yy = t[mask], y[:, mask]
    if tt.size < 2:
        return yy.mean(axis=-1), np.zeros(y.shape[0])
    tau = tt - tt.mean()
    # sums by NumPy's reductions, not a BLAS product: a threaded dgemv sums in an order that depends
    # on the threads it has, and a verdict's numbers must not depend on who calls it
    return yy.mean(axis=-1), np.sum(yy * tau, axis=-1) / np.sum(tau * tau)


def return_to_equilibrium(result, parameters) -> dict:
    """End offset (m) and drift rate (m/s) of each strut and of the bounce relative to the rigid-body
    equilibrium on the ground under the wheels, and whether each is within tolerance.

    The drift is judged only where the ground under the wheels is still over the end window (it moves
    by less than the struts' limit): on a runway that is still rough at the end of the record the
    response to it has a least-squares slope over a short window as large as any drift (a random
    record's slope over 0.8 s is of the order of its own RMS), so there a slope says nothing and only
    the mean offset is judged (`drift_judged` false, said in the record)."""
    from .metrics import stack_of

    return return_to_equilibrium_stack(stack_of(result), [parameters])[0]


def return_to_equilibrium_stack(stack, parameters: list) -> list[dict]:
    """`return_to_equilibrium` of each record of a models.metrics.RecordStack, with its own
    AircraftParameters (`parameters`, in the stack's order): one pass per signal for all records."""
    from .metrics import peak_to_peak_rows

    t = stack.t
    mask = _end_window(t)
    window = float(t[mask][-1] - t[mask][0])
    transforms = np.stack([numeric_matrices(p)["T"] for p in parameters])  # (K, 3, 3)
    ground = np.stack([stack[f"ug_{g}"] for g in GEARS], axis=1)  # (K, 3, N)
    # the rigid-body bounce on the ground, (T⁻¹ u_g)₀: the first row of T⁻¹ (Tᵀ r = e₀) times u_g,
    # three products a sample instead of a 3 × 3 solve with N right-hand sides
    unit = np.broadcast_to(np.eye(3)[:, :1], (len(stack), 3, 1))
    first_rows = np.linalg.solve(np.transpose(transforms, (0, 2, 1)), unit)[:, :, 0]
    bounce_rel = stack["bounce"] - sum(first_rows[:, j, None] * ground[:, j] for j in range(3))
    struts = {g: stack[f"strut_{g}"] for g in GEARS}
    strut_scale = np.max(np.stack([peak_to_peak_rows(v) for v in struts.values()]), axis=0)
    ground_motion = np.max(peak_to_peak_rows(ground[:, :, mask]), axis=1)
    drift_judged = ground_motion <= RETURN_TOLERANCE * strut_scale + ROUND_OFF
    signals = {"bounce": (bounce_rel, peak_to_peak_rows(bounce_rel)),
               **{f"strut_{g}": (v, strut_scale) for g, v in struts.items()}}
    fits = {name: (_offsets_and_drifts(t, y, mask), RETURN_TOLERANCE * scale + ROUND_OFF)
            for name, (y, scale) in signals.items()}
    out = []
    for k in range(len(stack)):
        entries, failing = {}, []
        for name, ((offsets, drifts), limits) in fits.items():
            offset, drift, limit = float(offsets[k]), float(drifts[k]), float(limits[k])
            ok = abs(offset) <= limit and (not drift_judged[k] or abs(drift) * window <= limit)
            entries[name] = {"offset": offset, "drift_rate": drift, "limit": limit, "returned": bool(ok)}
            if not ok:
                failing.append(name)
        out.append({"window_s": [float(t[mask][0]), float(t[-1])], "signals": entries, "returned": not failing,
                    "failing": failing, "drift_judged": bool(drift_judged[k]), "ground_motion_m": float(ground_motion[k])})
    return out


def stroke_check(result, parameters) -> dict:
    """Per gear: the largest extension and compression from static (m) against the travel the strut
    has, and the fraction of it used (> 1: the strut would top or bottom out). `result`: a
    SimulationResult or any mapping of the strut_<gear> columns."""
    one = {f"strut_{g}": np.asarray(result[f"strut_{g}"], dtype=float)[None, :] for g in GEARS}
    return stroke_check_stack(one, [parameters])[0]


def stroke_check_stack(stack, parameters: list) -> list[dict]:
    """`stroke_check` of each record of a RecordStack (or a mapping of strut_<gear> → K × N) with its
    own AircraftParameters."""
    extremes = {g: (np.max(stack[f"strut_{g}"], axis=-1), np.min(stack[f"strut_{g}"], axis=-1)) for g in GEARS}
    out = []
    for k, p in enumerate(parameters):
        travel = p.strut_travel()
        entry = {}
        for i, g in enumerate(GEARS):
            extension, compression = float(max(0.0, extremes[g][0][k])), float(max(0.0, -extremes[g][1][k]))
            # A strut softer than its static load over its stroke (N/ks ≥ stroke: a strut design can
            # ask for it) has no compression travel at all: it sits bottomed out, used = ∞.
            used = (max(extension / travel["extension"][i], compression / travel["compression"][i])
                    if travel["compression"][i] > 0 else float("inf"))
            entry[g] = {"extension_max": extension, "compression_max": compression,
                        "extension_travel": float(travel["extension"][i]),
                        "compression_travel": float(travel["compression"][i]),
                        "stroke": float(travel["stroke"][i]), "used": float(used), "within": bool(used <= 1.0)}
        out.append(entry)
    return out


def valve_at_limit_fraction(system, vector, result) -> dict | None:
    """Fraction of the output samples with |valve command| at or beyond the valve stroke limit."""
    limit = valve_stroke_limit(system, vector)
    if limit is None or f"valve_cmd_{GEARS[0]}" not in result.columns:
        return None
    return {g: float(np.mean(np.abs(result[f"valve_cmd_{g}"]) >= limit[i] * (1 - 1e-12)))
            for i, g in enumerate(GEARS)}


def _eig_summary(system, vector, sampled=None) -> dict:
    eigenvalues = sampled_loop_eigenvalues(system, vector, sampled) if sampled is not None else None
    if eigenvalues is None:
        eigenvalues = linearised_eigenvalues(system, vector)
    abscissa, neutral = spectral_abscissa(eigenvalues, integral_mode_count(system))
    out = {"spectral_abscissa": abscissa, "neutral_integral_modes": neutral,
           "eigenvalues": [[float(e.real), float(e.imag)] for e in sorted(eigenvalues, key=lambda e: -e.real)]}
    if sampled is not None:
        out["control_interval"] = float(sampled.control_dt)
        # False: the open plant's, no exact map of the law
        out["sampled_map"] = hasattr(sampled, "linear_gain") or hasattr(sampled, "loop_eigenvalues")
    return out


def assess(system, vector, result, parameters, sampled=None) -> dict:
    """The verdict of one result (module docstring). `system`, `vector`: the simulated System and its
    parameter vector; `result`: its SimulationResult; `parameters`: the AircraftParameters;
    `sampled`: the sampled law that drove it, if any (a linear one is judged on its exact discrete
    loop, see sampled_loop_eigenvalues)."""
    from .metrics import stack_of

    return assess_stack(system, [vector], stack_of(result), [parameters], sampled)[0]


def assess_stack(system, vectors: list, stack, parameters: list, sampled=None) -> list[dict]:
    """`assess` of each record of a models.metrics.RecordStack, simulated with the same System and
    law at its own parameter vector and AircraftParameters (lists in the stack's order): the
    record-wide reductions in one pass for all, the eigenvalues case by case."""
    return [v.to_dict() for v in assess_records(system, vectors, stack, parameters, sampled)]


def assess_records(system, vectors: list, stack, parameters: list, sampled=None) -> list[Verdict]:
    """`assess_stack` as typed records (models.records.Verdict, each field with its unit); `to_dict()`
    of each is what assess_stack returns and metrics.json `stability` holds."""
    returns = return_to_equilibrium_stack(stack, parameters)
    strokes = stroke_check_stack(stack, parameters)
    return [_verdict(system, vector, result, ret, stroke, sampled)
            for vector, result, ret, stroke in zip(vectors, stack.results, returns, strokes)]


def _verdict(system, vector, result, ret: dict, stroke: dict, sampled) -> Verdict:
    reasons, warnings, codes = [], [], []
    small = _eig_summary(system, vector, sampled)
    if small["spectral_abscissa"] >= 0:
        reasons.append(f"unstable at equilibrium: linearised spectral abscissa {small['spectral_abscissa']:+.3g} 1/s")
        codes.append("unstable")
    describing = []
    limit = valve_stroke_limit(system, vector)
    if limit is not None:
        peak = np.array([float(np.max(np.abs(result[f"valve_{g}"]))) if f"valve_{g}" in result.columns else 0.0
                         for g in GEARS])
        for label, amplitude in (("record peak", peak), ("full valve", limit)):
            if not np.any(amplitude > 0) or not np.all(np.isfinite(amplitude)):
                continue
            twin = describing_function_twin(system, vector, amplitude)
            if twin is None:
                continue
            entry = {"at": label, "amplitude": dict(zip(GEARS, map(float, amplitude))), **_eig_summary(*twin)}
            describing.append(entry)
            if entry["spectral_abscissa"] >= 0:
                text = (f"the loop linearised at the {label} valve amplitude is unstable (describing function of "
                        f"l|l|; spectral abscissa {entry['spectral_abscissa']:+.3g} 1/s): a disturbance that large "
                        "or larger runs away")
                (reasons if label == "record peak" else warnings).append(text)
                if label == "record peak":
                    codes.append("unstable")
    # One rule for every law, continuous or sampled, linear or not: a record that has not returned to
    # equilibrium within the limits is rejected. A stable linear loop would return given time, but
    # the record it was judged on has not: its numbers are those of a transient still under way
    # (a loop that buys comfort with quasi-static drift looks best exactly then), so they are not a
    # result. The sentence says which case it is, so the user knows to lengthen the record.
    # (a sampled law — LQR, MPC — clips its force: its loop is not linear, whatever its anchor gain)
    linear_and_stable = (sampled is None and describing_function_twin(system, vector, 1.0) is None
                         and small["spectral_abscissa"] < 0)
    if ret["failing"]:
        codes.append("no_return")
    for name in ret["failing"]:
        s = ret["signals"][name]
        what = ("has not returned to equilibrium by the end of the record (the loop is linear and stable at "
                "equilibrium: it is still moving at the end; lengthen simulation.duration or add a return "
                "term to the law's cost)" if linear_and_stable else "does not return to equilibrium")
        drifting = (f", drifting {1e3 * s['drift_rate']:+.3g} mm/s" if ret["drift_judged"] else
                    " (its mean over the end window: the ground still moves there, so the drift is not judged)")
        reasons.append(f"{what}: {name} ends {1e3 * s['offset']:+.3g} mm from it{drifting} (limit "
                       f"{1e3 * s['limit']:.3g} mm over the last {ret['window_s'][1] - ret['window_s'][0]:.3g} s)")
    for g, s in stroke.items():
        if not s["within"]:
            codes.append("over_stroke")
            reasons.append(f"over-stroke: the {g} strut uses {100 * s['used']:.0f} % of its travel "
                           f"(extension {1e3 * s['extension_max']:.1f} of {1e3 * s['extension_travel']:.1f} mm, "
                           f"compression {1e3 * s['compression_max']:.1f} of {1e3 * s['compression_travel']:.1f} mm)")
    stable = not reasons
    valve = valve_at_limit_fraction(system, vector, result)
    return Verdict(
        stable=stable,
        accepted=stable,  # the same verdict, under the name rankings read
        reasons=reasons,
        reason_codes=list(dict.fromkeys(codes)),  # what to branch on: REASON_CODES, never the sentences
        warnings=warnings,
        spectral_abscissa=small["spectral_abscissa"],
        linearised=small,
        describing_function=describing,
        end_offset=BounceAndStruts(ret["signals"]["bounce"]["offset"],
                                   PerGear(*(ret["signals"][f"strut_{g}"]["offset"] for g in GEARS))),
        drift_rate=BounceAndStrutRates(ret["signals"]["bounce"]["drift_rate"],
                                       PerGear(*(ret["signals"][f"strut_{g}"]["drift_rate"] for g in GEARS))),
        return_to_equilibrium=ret,
        valve_at_limit_fraction=None if valve is None else PerGear.of(valve),
        stroke_used=PerGear(*(stroke[g]["used"] for g in GEARS)),
        stroke=GearStroke(*(StrokeUse(**stroke[g]) for g in GEARS)),
    )
