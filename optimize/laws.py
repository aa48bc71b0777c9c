"""The optimisation layer's control laws as gear types: `mpc` (optimize.mpc.MpcLaw, the constrained
receding-horizon QP) and `lqr` (its anchor, the infinite-horizon discrete LQR of optimize.lqr, as a
sampled law). Each is a LawSpec (models.controllers.law) whose builder returns a sampled ClosedLoop
on the forced plant; `register()` adds them to the registry models.controllers.LAWS. The registry
lives in models/ and models/ must not import optimize/, so the app layer calls `register()` once
before it reads the registry (activegear.gear).

Both laws see the whole aircraft (one controller for the three gears), full-state feedback of the
12 plant states; the ISO 2631 filter states and the previous force are the law's own (estimated by
running its prediction model). Stability verdict: `loop_eigenvalues()` gives the continuous-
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
from activegear.models.controllers import LAWS
from activegear.models.controllers.law import ClosedLoop, LawOptionError, LawParameter, LawSpec, per_gear_text
from activegear.models.controllers.sampled import PREVIEWS, forced_plant_system
from activegear.models.parameters import GEARS
from activegear.models.plant import COUPLINGS

from .bound import N_RUNWAY
from .lqr import N_FORCE, MpcWeights, lifted_step, lqr
from .mpc import DEFAULT_SLACK_PENALTY, QP_SOLVERS, TERMINALS, MpcLaw, MpcLimits

DEFAULT_CONTROL_INTERVAL = 0.01  # s: 100 Hz, the real-time target
DEFAULT_HORIZON = 0.1  # s
DEFAULT_SAMPLE_DT = 0.002  # s: the prediction's sample step (the ISO filters are accurate at 1–2 ms)
WEIGHT_NAMES = ("bounce", "pitch", "roll", "strut", "force", "force_rate")
TINY = 1e-300  # |μ| floor: a discrete eigenvalue 0 (a state nothing reads) is ln(1e-300)/Δt, not −∞


def _whole_multiple(value: float, step: float) -> int | None:
    ratio = value / step
    n = int(round(ratio))
    return n if n >= 1 and abs(ratio - n) <= 1e-9 * max(1.0, ratio) else None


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
    """The LQR anchor as a sampled law: v = −K z̃ on the extended state z̃ = [x; filters; F⁻/F_max]
    (optimize.lqr.lqr), clipped to the force limit |F| ≤ F_max (the only limit it knows; a clipped
    step is counted), held over the control interval. The filter states are the law's prediction of
    them one interval earlier (the runway held at its measured value), as the MPC's."""

    n_outputs = N_FORCE
    preview = "none"

    def __init__(self, parameters, control_dt: float, weights: MpcWeights, force_limit, sample_dt: float,
                 coupling: str = "consistent"):
        m = _whole_multiple(control_dt, sample_dt)
        if m is None:
            raise ValueError(f"the control interval {control_dt:g} s is not a multiple of the sample step {sample_dt:g} s")
        self.control_dt, self.sample_dt, self.m = float(control_dt), float(sample_dt), m
        self.model = lifted_step(parameters, sample_dt, m, force_limit, coupling)
        self.anchor = lqr(self.model, weights)
        self.start(0.0, None, None)

    def start(self, t0, x0, parameters) -> None:
        self._z = np.zeros(self.model.n_z)
        self._v = np.zeros(N_FORCE)
        self.call_s, self.saturated = [], 0

    def __call__(self, t, x, preview) -> np.ndarray:
        tic = time.perf_counter()
        model = self.model
        z = np.concatenate([self._z, self._v])
        z[:12] = np.asarray(x, float)[:12]
        v = -self.anchor.K_scaled @ z
        if np.max(np.abs(v)) > 1.0:
            self.saturated += 1
            v = np.clip(v, -1.0, 1.0)
        r = np.zeros((self.m, 4 * N_RUNWAY))
        if preview is not None:
            r[:, :N_RUNWAY] = np.asarray(preview.measured, float)[:N_RUNWAY]
        self._z = model.A @ z[:model.n_z] + model.B @ v + model.Br @ r.ravel() + model.e
        self._v = v
        self.call_s.append(time.perf_counter() - tic)
        return model.force_limit * v

    def loop_eigenvalues(self) -> np.ndarray:
        """ln(μ)/Δt_c (1/s) of the unsaturated loop z̃⁺ = (A − B K) z̃ (module docstring)."""
        cost = self.anchor.cost
        return _eigenvalues(cost["A"], cost["B"], self.anchor.K_scaled, self.control_dt)

    def record(self) -> dict:
        ms = 1e3 * np.asarray(self.call_s) if self.call_s else np.full(1, np.nan)
        return {"type": "lqr", "control_interval": self.control_dt,
                "solve_ms": {"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)), "max": float(np.max(ms))},
                "slack_active_steps": 0, "failed_solves": 0, "saturated_steps": self.saturated,
                "spectral_radius": self.anchor.spectral_radius}


def receding_gain(law: MpcLaw) -> np.ndarray:
    """The unconstrained MPC's feedback v_0 = −K z̃: the LQR's K with the LQR terminal cost (the
    Riccati solution is its own fixed point); with no terminal cost the first-stage gain of the
    Riccati difference equation run `horizon` steps back from P_N = 0."""
    cost = law.anchor.cost
    if law.terminal == "lqr":
        return law.anchor.K_scaled
    a, b, q, r, s = cost["A"], cost["B"], cost["Q"], cost["R"], cost["N"]
    p = np.zeros_like(q)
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


def build_mpc(aircraft, options: dict) -> ClosedLoop:
    """The MPC of the options (LAW_MPC's parameters, every default filled in)."""
    control_dt = float(options["control_interval"])
    _sample_steps(options)
    horizon = _whole_multiple(options["horizon"], control_dt)
    if horizon is None:
        raise LawOptionError("horizon", f"must be a whole number ≥ 1 of control intervals ({control_dt:g} s), "
                                        f"got {options['horizon']:g} s")
    force_limit = _force_limit(aircraft, options)
    rate = options.get("force_rate_limit")
    limits = MpcLimits.of(aircraft, force_limit, np.inf if rate is None else rate, float(options["tyre_force_min"]))
    law = GearMpc(aircraft.vector(), control_dt, horizon, _weights(options), limits, sample_dt=float(options["sample_dt"]),
                  preview=options["preview"], solver=options["solver"], terminal=options["terminal"],
                  slack_penalty=float(options["slack_penalty"]), coupling=options["coupling"])
    description = {"type": "mpc", **_common_description(options, force_limit), "horizon_s": horizon * control_dt,
                   "horizon_steps": horizon, "preview": options["preview"], "solver": options["solver"],
                   "terminal": options["terminal"], "slack_penalty": float(options["slack_penalty"]),
                   "force_rate_limit": None if rate is None else dict(zip(GEARS, map(float, rate))),
                   "tyre_force_min": float(options["tyre_force_min"]), "linear": False}
    return ClosedLoop(forced_plant_system(options["coupling"]), aircraft.vector(), description, linear=False, sampled=law)


def build_lqr(aircraft, options: dict) -> ClosedLoop:
    """The LQR of the options (LAW_LQR's parameters, every default filled in)."""
    _sample_steps(options)
    force_limit = _force_limit(aircraft, options)
    law = LqrLaw(aircraft.vector(), float(options["control_interval"]), _weights(options), force_limit,
                 float(options["sample_dt"]), options["coupling"])
    description = {"type": "lqr", **_common_description(options, force_limit),
                   "spectral_radius": law.anchor.spectral_radius, "linear": False}
    return ClosedLoop(forced_plant_system(options["coupling"]), aircraft.vector(), description, linear=False, sampled=law)


def _weights_text(d: dict) -> str:
    w = d["weights"]
    return ", ".join(f"{name} {w[name]:g}" for name in WEIGHT_NAMES if w[name])


def summary_mpc(d: dict) -> dict:
    return {"horizon, interval": f"{d['horizon_s']:g} s, {1e3 * d['control_interval']:g} ms",
            "preview": d["preview"], "weights": _weights_text(d),
            "force limit nose / main (N)": per_gear_text(d["force_limit"])}


def summary_lqr(d: dict) -> dict:
    return {"interval": f"{1e3 * d['control_interval']:g} ms", "weights": _weights_text(d),
            "force limit nose / main (N)": per_gear_text(d["force_limit"])}


def _common_parameters() -> tuple:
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
        LawParameter("weight_strut", "number", "(m/s²)²/m²", "weight on each strut deflection²", default=0.0, ge=0),
        LawParameter("weight_force", "number", "(m/s²)²", "weight on (F/F_max)² per gear (> 0: the QP is then strictly convex)",
                     default=1e-6, gt=0),
        LawParameter("weight_force_rate", "number", "(m/s²)²", "weight on ((F_k − F_k−1)/F_max)² per gear",
                     default=0.0, ge=0),
        LawParameter("force_limit", "per_gear", "N", "F_max per gear, the valve limit as a force bound; default "
                     f"the default servo's reach, {DEFAULT_FORCE_FRACTION:g} × the static strut load", default=None, gt=0),
        LawParameter("coupling", "choice", doc="B_a of docs/model.md §2", default="consistent", options=COUPLINGS),
    )


LAW_MPC = LawSpec(
    name="mpc",
    doc="model-predictive control of the three gears' forces: a constrained QP over a receding horizon",
    parameters=_common_parameters() + (
        LawParameter("horizon", "number", "s", "prediction horizon (a whole number of control intervals)",
                     default=DEFAULT_HORIZON, gt=0),
        LawParameter("preview", "choice", doc="runway knowledge: none, wheelbase (the mains get what the nose "
                     "rolled over (a + b)/V earlier), full (the true runway: an upper bound)", default="none",
                     options=PREVIEWS),
        LawParameter("solver", "choice", doc="QP solver through CasADi conic", default="hpipm", options=QP_SOLVERS),
        LawParameter("terminal", "choice", doc="terminal cost: the LQR's Riccati P, or none", default="lqr",
                     options=TERMINALS),
        LawParameter("force_rate_limit", "per_gear", "N/s", "|Ḟ| limit per gear; default none", default=None, gt=0),
        LawParameter("tyre_force_min", "number", "N", "least total tyre force (soft); 0: contact", default=0.0, ge=0),
        LawParameter("slack_penalty", "number", "", "exact L1 penalty on the soft constraints' slacks",
                     default=DEFAULT_SLACK_PENALTY, gt=0),
    ),
    build=build_mpc,
    linear=False,
    summary=summary_mpc,
)

LAW_LQR = LawSpec(
    name="lqr",
    doc="the infinite-horizon discrete LQR on the ISO-weighted accelerations (the MPC's anchor), force clipped",
    parameters=_common_parameters(),
    build=build_lqr,
    linear=False,
    summary=summary_lqr,
)

OPTIMISATION_LAWS = (LAW_LQR, LAW_MPC)


def register() -> None:
    """Add the laws to models.controllers.LAWS (once; the app layer calls it before reading it)."""
    for law in OPTIMISATION_LAWS:
        LAWS.setdefault(law.name, law)


__all__ = ["LAW_MPC", "LAW_LQR", "OPTIMISATION_LAWS", "GearMpc", "LqrLaw", "receding_gain", "register"]
