"""The optimisation layer's control laws as gear types: `mpc` (optimize.mpc.MpcLaw, the constrained
receding-horizon QP) and `lqr` (its anchor, the infinite-horizon discrete LQR of optimize.lqr, as a
sampled law). Each is a LawSpec (models.controllers.law) whose builder returns a sampled ClosedLoop
on the forced plant. They are listed in OPTIMISATION_LAWS; the app layer composes its registry of
gear types from models.controllers.LAWS and these (activegear.gear.GEAR_LAWS), so no module changes
another's registry (models/ must not import optimize/, and importing the app changes nothing in it).

Both laws see the whole aircraft (one controller for the three gears), full-state feedback of the
12 plant states; the ISO 2631 filter states and the previous force are the law's own (estimated by
running its prediction model). The LQR (optimize.lqr.exact_lqr) works in deviation coordinates
about the runway-following equilibrium with the exact cost, its weights by Bryson's rule
(BRYSON_FORCE_WEIGHT, bryson_strut_weight), and records its clip share per gear; the MPC (default
model "exact") shares its state, cost, weights and Riccati P as terminal cost, plus its constraints
and the preview (model "lifted": the former optimize.lqr.lifted_step). Stability verdict: `loop_eigenvalues()` gives the continuous-
equivalent eigenvalues ln(μ)/Δt_c of the law's own closed loop on its extended state, the unconstrained
law (for the MPC with the LQR terminal cost that is the LQR; with no terminal cost the receding-
horizon gain of the finite-horizon Riccati recursion). With a constraint active the MPC is not that
loop: the verdict's return to equilibrium and stroke check judge the record itself.

No simulation, no file I/O, no YAML.
"""
from __future__ import annotations

import time

import numpy as np

from activegear.models.actuator import DEFAULT_FORCE_FRACTION, default_force_reach
from activegear.models.comfort import COMFORT_REACTIONS
from activegear.models.controllers.law import ClosedLoop, LawOptionError, LawParameter, LawSpec, per_gear_text
from activegear.models.controllers.sampled import PREVIEWS, forced_plant_system
from activegear.models.parameters import GEARS
from activegear.models.plant import COUPLINGS

from .bound import N_RUNWAY
from .lqr import N_FORCE, N_PLANT, MpcWeights, exact_lqr
from .mpc import DEFAULT_SLACK_PENALTY, MODELS, QP_SOLVERS, TERMINALS, MpcLaw, MpcLimits
from .mpc_terms import BOUND_OUTPUT_NAMES, OUTPUT_TERM_NAMES, as_bounds, as_terms, bounds_description, terms_description

DEFAULT_CONTROL_INTERVAL = 0.01  # s: 100 Hz, the real-time target
DEFAULT_HORIZON = 0.1  # s
DEFAULT_SAMPLE_DT = 0.002  # s: the prediction's sample step (the ISO filters are accurate at 1–2 ms)
WEIGHT_NAMES = ("bounce", "pitch", "roll", "strut", "force", "force_rate")
# Bryson's rule for the LQR's weights (Bryson & Ho 1975, §5.2: each quantity at its largest
# acceptable value costs the same): the reference is a weighted acceleration of 0.315 m/s², the top of
# ISO 2631-1 Annex C's "not uncomfortable" (models.comfort.COMFORT_REACTIONS). The force at the
# actuator's reach, F = F_max, costs as much: w_F = 0.315² (m/s²)²; and a strut deflection of the
# least static compression N/ks (its top-out travel) costs as much: w_s = (0.315 / min N/ks)².
COMFORT_REFERENCE = COMFORT_REACTIONS[0][2]  # m/s²
BRYSON_FORCE_WEIGHT = COMFORT_REFERENCE ** 2  # (m/s²)² at full force
TINY = 1e-300  # |μ| floor: a discrete eigenvalue 0 (a state nothing reads) is ln(1e-300)/Δt, not −∞


def _whole_multiple(value: float, step: float) -> int | None:
    ratio = value / step
    n = int(round(ratio))
    return n if n >= 1 and abs(ratio - n) <= 1e-9 * max(1.0, ratio) else None


def bryson_strut_weight(aircraft) -> float:
    """w_s ((m/s²)²/m²) of Bryson's rule (COMFORT_REFERENCE): the least extension travel N/ks of the
    aircraft's struts (m) costs as much as a weighted acceleration of COMFORT_REFERENCE m/s²."""
    return float((COMFORT_REFERENCE / np.min(aircraft.strut_travel()["extension"])) ** 2)


def _weights(options: dict) -> MpcWeights:
    return MpcWeights(**{name: float(options[f"weight_{name}"]) for name in WEIGHT_NAMES})


def _force_limit(aircraft, options: dict) -> np.ndarray:
    """F_max per gear (N): the option, or the default servo's reach G·l_max², DEFAULT_FORCE_FRACTION of
    the static strut load (models.actuator.default_servo_gain)."""
    given = options.get("force_limit")
    if given is None:
        return default_force_reach(aircraft.static_state()["strut_load"])
    return np.asarray(given, float)


def _sample_steps(options: dict) -> int:
    m = _whole_multiple(options["control_interval"], options["sample_dt"])
    if m is None:
        raise LawOptionError("sample_dt", f"must divide the control interval {options['control_interval']:g} s "
                                          f"into a whole number of steps, got {options['sample_dt']:g} s")
    return m


def _eigenvalues(a: np.ndarray, b: np.ndarray, k: np.ndarray, control_dt: float) -> np.ndarray:
    mu = np.linalg.eigvals(a - b @ k).astype(complex)
    return (np.log(np.maximum(np.abs(mu), TINY)) + 1j * np.angle(mu)) / control_dt


def _common_description(options: dict, force_limit: np.ndarray) -> dict:
    return {"control_interval": float(options["control_interval"]), "sample_dt": float(options["sample_dt"]),
            "weights": {name: float(options[f"weight_{name}"]) for name in WEIGHT_NAMES},
            "force_limit": dict(zip(GEARS, map(float, force_limit))), "coupling": options["coupling"]}


class LqrLaw:
    """The LQR as a sampled law (optimize.lqr.exact_lqr): v = −K z̃ on the deviation state
    z̃ = [x − X r (the plant about its runway-following equilibrium, r the measured runway under the
    wheels); s (the analogue ISO filters of the true accelerations); v⁻ (with a force-rate weight)],
    clipped to |F| ≤ F_max (the only limit it knows), held over the control interval. The filter
    states are the law's exact prediction over the last interval from the measured state then, its
    force and the runway's ramp between the two measurements (no preview: what has been rolled over).
    Each clipped step is counted per gear (`record()`'s clip_share)."""

    n_outputs = N_FORCE
    preview = "none"

    def __init__(self, parameters, control_dt: float, weights: MpcWeights, force_limit, sample_dt: float | None = None,
                 coupling: str = "consistent"):
        self.control_dt = float(control_dt)
        self.sample_dt = None if sample_dt is None else float(sample_dt)  # unused: the cost is exact
        self.anchor = exact_lqr(parameters, control_dt, weights, force_limit, coupling)
        self.force_limit = self.anchor.model.force_limit
        self.start(0.0, None, None)

    def start(self, t0, x0, parameters) -> None:
        n = self.anchor.n_delta
        self._filters = np.zeros(n - N_PLANT)
        self._last = None  # (δ, v, r) of the last call
        self._v = np.zeros(N_FORCE)
        self.call_s, self.saturated, self.steps = [], 0, 0
        self.clipped = np.zeros(N_FORCE, int)

    def __call__(self, t, x, preview) -> np.ndarray:
        tic = time.perf_counter()
        a = self.anchor
        n = a.n_delta
        r = np.zeros(N_RUNWAY) if preview is None else np.asarray(preview.measured, float)[:N_RUNWAY]
        if self._last is not None:  # the filters: the exact map over the last interval, the runway's ramp
            z_prev, v_prev, r_prev = self._last
            predicted = a.A @ z_prev + a.B_v @ v_prev + a.B_rdot @ ((r - r_prev) / self.control_dt)
            self._filters = predicted[N_PLANT:n]
        z = np.concatenate([np.asarray(x, float)[:N_PLANT] - a.model.X @ r, self._filters])
        if a.A.shape[0] > n:
            z = np.concatenate([z, self._v])
        v = -a.K_scaled @ z
        over = np.abs(v) > 1.0
        self.steps += 1
        if over.any():
            self.saturated += 1
            self.clipped += over
            v = np.clip(v, -1.0, 1.0)
        self._last = (z, v, r)
        self._v = v
        self.call_s.append(time.perf_counter() - tic)
        return self.force_limit * v

    def loop_eigenvalues(self) -> np.ndarray:
        """ln(μ)/Δt_c (1/s) of the unsaturated loop z̃⁺ = (A − B K) z̃ (module docstring)."""
        a = self.anchor
        return _eigenvalues(a.A, a.B_v, a.K_scaled, self.control_dt)

    def clip_share(self) -> dict:
        """Per gear, the fraction of control steps whose demanded force was clipped to ±F_max."""
        return {g: float(c / self.steps) if self.steps else 0.0 for g, c in zip(GEARS, self.clipped)}

    def record(self) -> dict:
        ms = 1e3 * np.asarray(self.call_s) if self.call_s else np.full(1, np.nan)
        return {"type": "lqr", "control_interval": self.control_dt,
                "solve_ms": {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)), "max": float(np.max(ms))},
                "slack_active_steps": 0, "failed_solves": 0, "saturated_steps": self.saturated,
                "clip_share": self.clip_share(), "steps": self.steps,
                "spectral_radius": self.anchor.spectral_radius}


def receding_gain(law: MpcLaw) -> np.ndarray:
    """The unconstrained MPC's feedback v_0 = −K z̃: the anchor's K with the LQR terminal cost (the
    exact LQR's on the default model; the Riccati solution is its own fixed point); otherwise (no
    terminal cost, or the tail's) the first-stage gain of the Riccati difference equation run
    `horizon` steps back from the terminal weight."""
    cost = law.anchor.cost
    if law.terminal == "lqr":
        return law.anchor.K_scaled
    a, b, q, r, s = cost["A"], cost["B"], cost["Q"], cost["R"], cost["N"]
    p = 0.5 * np.asarray(law.qp.parts["terminal"]) if law.terminal == "tail" else np.zeros_like(q)
    for _ in range(law.horizon):
        k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a + s.T)
        p = q + a.T @ p @ a - (a.T @ p @ b + s) @ k
        p = 0.5 * (p + p.T)
    return k


class GearMpc(MpcLaw):
    """MpcLaw with the verdict's hook: `loop_eigenvalues()` of the unconstrained law."""

    def loop_eigenvalues(self) -> np.ndarray:
        cost = self.anchor.cost
        return _eigenvalues(cost["A"], cost["B"], receding_gain(self), self.control_dt)


def _exact_model_option(options: dict, key: str, parse, lifted_message: str):
    """An MPC design list (`objective`, `output_bounds`) parsed by `parse`; its ValueError and a
    non-empty list on the lifted model are the study key's LawOptionError."""
    try:
        value = parse(options.get(key) or ())
    except ValueError as exc:
        raise LawOptionError(key, str(exc).split(": ", 1)[-1]) from None
    if value and options.get("model", "exact") != "exact":
        raise LawOptionError(key, lifted_message)
    return value


def build_mpc(aircraft, options: dict) -> ClosedLoop:
    """The MPC of the options (LAW_MPC's parameters, every default filled in)."""
    control_dt = float(options["control_interval"])
    _sample_steps(options)
    horizon = _whole_multiple(options["horizon"], control_dt)
    if horizon is None:
        raise LawOptionError("horizon", f"must be a whole number ≥ 1 of control intervals ({control_dt:g} s), "
                                        f"got {options['horizon']:g} s")
    force_limit = _force_limit(aircraft, options)
    if options.get("weight_strut") is None:
        options = {**options, "weight_strut": bryson_strut_weight(aircraft)}
    rate = options.get("force_rate_limit")
    bounds = _exact_model_option(options, "output_bounds", as_bounds, "need model: exact (the lifted model has rows "
                                                                      "for the strut and tyre outputs only)")
    limits = MpcLimits.of(aircraft, force_limit, np.inf if rate is None else rate, float(options["tyre_force_min"]),
                          bounds)
    terms = _exact_model_option(options, "objective", as_terms, "output terms need model: exact (the lifted model's "
                                                                "sampled cost has no row for most outputs)")
    law = GearMpc(aircraft.vector(), control_dt, horizon, _weights(options), limits, sample_dt=float(options["sample_dt"]),
                  preview=options["preview"], solver=options["solver"], terminal=options["terminal"],
                  slack_penalty=float(options["slack_penalty"]), coupling=options["coupling"],
                  model=options.get("model", "exact"), terms=terms)
    description = {"type": "mpc", **_common_description(options, force_limit), "horizon_s": horizon * control_dt,
                   "horizon_steps": horizon, "preview": options["preview"], "solver": options["solver"],
                   "terminal": options["terminal"], "model": options.get("model", "exact"), "slack_penalty": float(options["slack_penalty"]),
                   "force_rate_limit": None if rate is None else dict(zip(GEARS, map(float, rate))),
                   "tyre_force_min": float(options["tyre_force_min"]), "linear": False}
    if terms:  # only when given: the shipped studies' descriptions (and files) stay as they were
        description["objective"] = terms_description(terms)
    if bounds:
        description["output_bounds"] = bounds_description(bounds)
    return ClosedLoop(forced_plant_system(options["coupling"]), aircraft.vector(), description, linear=False, sampled=law)


def build_lqr(aircraft, options: dict) -> ClosedLoop:
    """The LQR of the options (LAW_LQR's parameters, every default filled in)."""
    _sample_steps(options)
    force_limit = _force_limit(aircraft, options)
    if options.get("weight_strut") is None:
        options = {**options, "weight_strut": bryson_strut_weight(aircraft)}
    law = LqrLaw(aircraft.vector(), float(options["control_interval"]), _weights(options), force_limit,
                 float(options["sample_dt"]), options["coupling"])
    description = {"type": "lqr", **_common_description(options, force_limit),
                   "spectral_radius": law.anchor.spectral_radius, "coordinates": "deviation", "cost": "exact",
                   "linear": False}
    return ClosedLoop(forced_plant_system(options["coupling"]), aircraft.vector(), description, linear=False, sampled=law)


def _weights_text(d: dict) -> str:
    w = d["weights"]
    return ", ".join(f"{name} {w[name]:g}" for name in WEIGHT_NAMES if w[name])


def summary_mpc(d: dict) -> dict:
    weights = _weights_text(d)
    if d.get("objective"):
        weights = ", ".join([weights] * bool(weights) + [f"{t['output']} {t['weight']:g}" for t in d["objective"]])
    return {"horizon, interval": f"{d['horizon_s']:g} s, {1e3 * d['control_interval']:g} ms",
            "preview": d["preview"], "weights": weights,
            "force limit nose / main (N)": per_gear_text(d["force_limit"])}


def summary_lqr(d: dict) -> dict:
    return {"interval": f"{1e3 * d['control_interval']:g} ms", "weights": _weights_text(d),
            "force limit nose / main (N)": per_gear_text(d["force_limit"])}


def _common_parameters(force_weight: float = 1e-6, strut_weight=0.0, force_doc: str = "", strut_doc: str = "") -> tuple:
    return (
        LawParameter("control_interval", "number", "s", "the law's interval (a whole number of output steps)",
                     default=DEFAULT_CONTROL_INTERVAL, gt=0),
        LawParameter("sample_dt", "number", "s", "the prediction model's sample step (divides the control interval)",
                     default=DEFAULT_SAMPLE_DT, gt=0),
        LawParameter("weight_bounce", "number", "", "weight on the Wk-weighted bounce acceleration²", default=1.0, ge=0),
        LawParameter("weight_pitch", "number", "", "weight on the We-weighted pitch acceleration² (× 0.40²)",
                     default=1.0, ge=0),
        LawParameter("weight_roll", "number", "", "weight on the We-weighted roll acceleration² (× 0.63²)",
                     default=1.0, ge=0),
        LawParameter("weight_strut", "number", "(m/s²)²/m²", "weight on each strut deflection²" + strut_doc,
                     default=strut_weight, ge=0),
        LawParameter("weight_force", "number", "(m/s²)²",
                     "weight on (F/F_max)² per gear (> 0: the QP is then strictly convex)" + force_doc,
                     default=force_weight, gt=0),
        LawParameter("weight_force_rate", "number", "(m/s²)²", "weight on ((F_k − F_k−1)/F_max)² per gear",
                     default=0.0, ge=0),
        LawParameter("force_limit", "per_gear", "N", "F_max per gear, the valve limit as a force bound; default "
                     f"the default servo's reach, {DEFAULT_FORCE_FRACTION:g} × the static strut load", default=None, gt=0),
        LawParameter("coupling", "choice", doc="B_a of docs/model.md §2", default="consistent", options=COUPLINGS),
    )


# Sizes and magnitudes refused before a law is built (issue 21, items 3 and 6): by arithmetic on the
# options alone, so that validation never builds what it must refuse. A horizon of 200 control
# intervals is 2 s at the default 10 ms (the shipped studies use 10; the benchmark 50); its QP has
# ~30 variables per stage, and a horizon of 1000 took 216 s and 3.6 GB to build. A control interval
# of more than 1000 sample steps is a cost integral over 1000 lifted samples per stage. The weights
# are relative to a weighted acceleration of order 1 (m/s²)²: beyond 1e6 (or a force weight below
# 1e-9) the Riccati equation and the QP are conditioned past what double precision resolves.
MAX_HORIZON_STAGES = 200
MAX_CONTROL_INTERVAL = 1.0  # s: a ride controller that acts less often than once a second acts on nothing
MAX_SAMPLES_PER_INTERVAL = 1000
WEIGHT_MAX, FORCE_WEIGHT_MIN = 1e6, 1e-9


def size_problems(options: dict) -> list:
    """[(option, message)] of an LQR's or MPC's options that are too large to build or too extreme to
    solve (module constants above); [] when none. Needs only the options' numbers."""
    out = []
    interval, sample = options.get("control_interval"), options.get("sample_dt")
    if isinstance(interval, (int, float)) and interval > MAX_CONTROL_INTERVAL:
        return [("control_interval", f"must be <= {MAX_CONTROL_INTERVAL:g} s, got {interval:g} s (the body modes are "
                                     "0.1–10 Hz: a slower law acts on none of them)")]
    if isinstance(interval, (int, float)) and isinstance(sample, (int, float)) and sample > 0 \
            and interval / sample > MAX_SAMPLES_PER_INTERVAL * (1 + 1e-9):
        out.append(("sample_dt", f"{sample:g} s makes {interval / sample:.3g} samples per control interval of "
                                 f"{interval:g} s; at most {MAX_SAMPLES_PER_INTERVAL}"))
    horizon = options.get("horizon")
    if isinstance(horizon, (int, float)) and isinstance(interval, (int, float)) and interval > 0 \
            and horizon / interval > MAX_HORIZON_STAGES * (1 + 1e-9):
        out.append(("horizon", f"{horizon:g} s is {horizon / interval:.3g} control intervals of {interval:g} s; "
                               f"at most {MAX_HORIZON_STAGES} (a longer horizon: a longer control_interval)"))
    for name in WEIGHT_NAMES:
        value = options.get(f"weight_{name}")
        if isinstance(value, (int, float)) and value > WEIGHT_MAX:
            out.append((f"weight_{name}", f"must be <= {WEIGHT_MAX:g}, got {value:g} (relative to a weighted "
                                          "acceleration of order 1: the Riccati equation is conditioned past "
                                          "double precision beyond it)"))
    for i, term in enumerate(options.get("objective") or ()):
        value = term.get("weight") if isinstance(term, dict) else None
        if isinstance(value, (int, float)) and value > WEIGHT_MAX:
            out.append((f"objective[{i}].weight", f"must be <= {WEIGHT_MAX:g}, got {value:g} (the Riccati equation "
                                                  "is conditioned past double precision beyond it)"))
    force = options.get("weight_force")
    if isinstance(force, (int, float)) and 0 < force < FORCE_WEIGHT_MIN:
        out.append(("weight_force", f"must be >= {FORCE_WEIGHT_MIN:g}, got {force:g} (a force nearly free makes "
                                    "the QP's Hessian singular to double precision)"))
    return out


LAW_MPC = LawSpec(
    name="mpc",
    doc="model-predictive control of the three gears' forces: a constrained QP over a receding horizon",
    parameters=_common_parameters(
        BRYSON_FORCE_WEIGHT, None,
        f"; default Bryson's rule (the LQR's): F_max costs as a weighted acceleration of {COMFORT_REFERENCE:g} m/s², "
        f"{BRYSON_FORCE_WEIGHT:.4g}",
        f"; default Bryson's rule: the least static compression N/ks costs as {COMFORT_REFERENCE:g} m/s² "
        "(the return term: without it the MPC buys comfort with quasi-static drift)") + (
        LawParameter("horizon", "number", "s", "prediction horizon (a whole number of control intervals)",
                     default=DEFAULT_HORIZON, gt=0),
        LawParameter("preview", "choice", doc="runway knowledge: none, wheelbase (the mains get what the nose "
                     "rolled over (a + b)/V earlier), full (the true runway: an upper bound)", default="none",
                     options=PREVIEWS),
        LawParameter("solver", "choice", doc="QP solver through CasADi conic", default="hpipm", options=QP_SOLVERS),
        LawParameter("terminal", "choice", doc="terminal cost: the exact LQR's Riccati P, none, the free response's "
                     "tail (exact model), or the final sample (lifted model)", default="lqr", options=TERMINALS),
        LawParameter("model", "choice", doc="prediction model: exact (the exact LQR's: deviation coordinates, "
                     "analogue filters, Van Loan cost) or lifted (absolute, digital filters, sampled cost)",
                     default="exact", options=MODELS),
        LawParameter("force_rate_limit", "per_gear", "N/s", "|Ḟ| limit per gear; default none", default=None, gt=0),
        LawParameter("tyre_force_min", "number", "N", "least total tyre force (soft); 0: contact", default=0.0, ge=0),
        LawParameter("slack_penalty", "number", "", "exact L1 penalty on the soft constraints' slacks",
                     default=DEFAULT_SLACK_PENALTY, gt=0),
        LawParameter("objective", "terms", "(m/s²)² per unit²", "output terms added to the weights' cost: a list of "
                     "{output, weight}, weight·(output − its value at the runway-following equilibrium)², "
                     "integrated exactly (optimize.mpc_terms; exact model)", default=(), ge=0,
                     options=OUTPUT_TERM_NAMES),
        LawParameter("output_bounds", "bounds", "the output's", "soft bounds on plant outputs: a list of {output, "
                     "min, max} (either may be left out), held at the constraint samples with one slack per bound "
                     "and stage, the slack penalty per unit of the larger bound's magnitude (exact model)",
                     default=(), options=BOUND_OUTPUT_NAMES),
    ),
    build=build_mpc,
    linear=False,
    summary=summary_mpc,
    size_problems=size_problems,
)

LAW_LQR = LawSpec(
    name="lqr",
    doc="the infinite-horizon discrete LQR on the ISO-weighted accelerations in deviation coordinates, exact cost, "
        "force clipped",
    parameters=_common_parameters(
        BRYSON_FORCE_WEIGHT, None,
        f"; default Bryson's rule: F_max costs as a weighted acceleration of {COMFORT_REFERENCE:g} m/s², "
        f"{BRYSON_FORCE_WEIGHT:.4g}",
        f"; default Bryson's rule: the least static compression N/ks costs as {COMFORT_REFERENCE:g} m/s²"),
    build=build_lqr,
    linear=False,
    summary=summary_lqr,
    size_problems=size_problems,
)

OPTIMISATION_LAWS = (LAW_LQR, LAW_MPC)


__all__ = ["BRYSON_FORCE_WEIGHT", "COMFORT_REFERENCE", "LAW_MPC", "LAW_LQR", "bryson_strut_weight", "OPTIMISATION_LAWS", "GearMpc", "LqrLaw", "receding_gain"]
