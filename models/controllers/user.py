"""A user's own control law as a LawSpec (issue 23, item 2): what activegear.register_law turns a
user's law into, so that it is a gear type like the built-in ones (validated by its declared
options, built once into the closed loop, judged by the stability verdict). Two kinds:

- an **expression law**: a Python function `law(signals, parameters)` called once per coupling,
  with CasADi symbols, returning a CasADi expression of the 3 actuator forces (N, gears nose, left,
  right; + extends the strut). `signals` are the named signals of SIGNAL_NAMES (units in
  SIGNAL_UNITS), each a scalar SX; `parameters` the law's options, a per-gear one a 3-vector SX (GEARS
  order), a number a scalar SX. The forces enter the plant as the built-in laws' do; the loop is one
  `System` per coupling (built once, every number a parameter: the System's parameter names are the
  plant's, then `name` for a number option and `name_nose`, `name_left`, `name_right` for a per-gear
  one), linear when the forces are linear in the state and the runway (then it has an exact path).
- a **sampled law**: an object (or a class, instantiated per run with the options as keywords)
  with `step(t, measurement, preview) -> forces`, called every `control_interval` s by
  models.sampled_simulation through `UserSampledLaw`: `t` in s, `measurement` a dict of
  SIGNAL_NAMES -> float at t (the same signals, SI units), `preview` the RunwayPreview of
  models.controllers.sampled (`preview(times)` the runway under nose, left, right in m at times ≥ t,
  by the law's `preview` option; `preview.measured` the runway now). The forces are held over the
  interval. An object's optional `reset()` is called at the start of every run; its optional
  `linear_gain()` states that it is F = −K x (K 3 × 12 on STATE_SIGNALS), and the verdict then
  judges the exact discrete loop (registration checks the claim at two random states).

Signals: only those that do not depend on the force (no accelerations, no force) nor on the
runway's rate (no tyre force), so an expression law makes no algebraic loop and a sampled law's
measurement is exact at t.

No YAML, no file I/O, nothing of the app: the app layer (activegear.user_laws) checks what the
user gives and registers the LawSpec.
"""
from __future__ import annotations

import copy
from functools import lru_cache

import casadi as ca
import numpy as np

from ..errors import RunFailure
from ..plant import (COORDINATE_NAMES, COUPLINGS, N_COORDS, N_STATES, PLANT_OUTPUT_NAMES, PLANT_PARAMETER_NAMES,
                     kinematic_matrix, plant_function, plant_output_function)
from .law import GEARS, ClosedLoop, LawParameter, LawSpec, Tunable, make_system, per_gear_text, register_system
from .sampled import PREVIEWS, forced_plant_system

STATE_SIGNALS = COORDINATE_NAMES + tuple(f"{c}_rate" for c in COORDINATE_NAMES)
SIGNAL_NAMES = STATE_SIGNALS + tuple(f"{q}_{g}" for q in ("strut", "strut_rate", "tyre_compression",
                                                           "attachment_velocity", "ug") for g in GEARS)
"""The named signals a user's law reads (expression law: SX symbols; sampled law: floats)."""
_BASE_UNITS = {"bounce": "m", "pitch": "rad", "roll": "rad", "strut": "m", "tyre_compression": "m",
               "attachment_velocity": "m/s", "ug": "m"}


def _unit(name: str) -> str:
    if name.startswith("wheel_"):
        return "m/s" if name.endswith("_rate") else "m"
    if name.startswith("strut_rate"):
        return "m/s"
    if name.endswith("_rate"):
        return _BASE_UNITS[name[:-5]] + "/s"
    stem = name.rsplit("_", 1)[0] if name.rsplit("_", 1)[-1] in GEARS else name
    return _BASE_UNITS[stem]


SIGNAL_UNITS = {name: _unit(name) for name in SIGNAL_NAMES}
"""Unit of each signal: deviations from static equilibrium as the plant's coordinates (docs/model.md
§1: u + up, θ + nose down, φ + right side up; m, rad), strut deflection (+ extended) and its rate,
tyre compression (+ compressed), the fuselage's vertical velocity at each gear's attachment
(T [u̇, θ̇, φ̇], m/s, + up), the runway under each gear (m)."""
USER_FORMS = {"expression": ("number", "per_gear"), "sampled": ("number", "per_gear", "choice")}
"""The option forms each kind of user law takes (an expression law's options are symbols)."""
DEFAULT_CONTROL_INTERVAL = 0.01  # s
MAX_CONTROL_INTERVAL = 1.0  # s: as the LQR's and MPC's (optimize.laws)


class UserLawError(ValueError):
    """A user's law that cannot be registered; `str(exc)` is one line naming what is wrong."""


class LawFailure(RunFailure):
    """A user's sampled law that failed during a run (raised, or returned no 3 finite forces)."""


def _signals(x, w, p, coupling: str) -> ca.SX:
    """SIGNAL_NAMES as one column, from the plant's own outputs at force 0 and runway rate 0 (none of
    the signals depends on either: checked by signal_function)."""
    y = plant_output_function(coupling)(x, w, ca.SX.zeros(3), ca.SX.zeros(3), p)
    named = dict(zip(PLANT_OUTPUT_NAMES, ca.vertsplit(y)))
    attachment = kinematic_matrix(p) @ x[N_COORDS:N_COORDS + 3]
    rows = [x[i] for i in range(N_STATES)]
    rows += [named[f"{q}_{g}"] for q in ("strut", "strut_rate", "tyre_compression") for g in GEARS]
    rows += [attachment[i] for i in range(3)] + [w[i] for i in range(3)]
    return ca.vertcat(*rows)


@lru_cache(maxsize=None)
def signal_function(coupling: str = "consistent") -> ca.Function:
    """(x[12], u_g[3] m, p) -> SIGNAL_NAMES, built once per coupling."""
    x, w, p = ca.SX.sym("x", N_STATES), ca.SX.sym("ug", 3), ca.SX.sym("p", len(PLANT_PARAMETER_NAMES))
    return ca.Function(f"user_signals_{coupling}", [x, w, p], [_signals(x, w, p, coupling)], ["x", "ug", "p"],
                       ["signals"])


@lru_cache(maxsize=None)
def signal_matrices(coupling: str = "consistent") -> ca.Function:
    """p -> (S_x (27×12), S_w (27×3)): the signals are linear in the state and the runway (checked
    here), signals = S_x x + S_w u_g, so a sampled law's measurement is two small matrix products."""
    x, w, p = ca.SX.sym("x", N_STATES), ca.SX.sym("ug", 3), ca.SX.sym("p", len(PLANT_PARAMETER_NAMES))
    s = _signals(x, w, p, coupling)
    if not ca.is_linear(s, ca.vertcat(x, w)):
        raise AssertionError("the signals must be linear in the state and the runway")
    return ca.Function(f"user_signal_matrices_{coupling}", [p], [ca.densify(ca.jacobian(s, x)),
                                                               ca.densify(ca.jacobian(s, w))])


def system_parameter_names(parameters: tuple) -> tuple:
    """The System parameter entries of an expression law's options: `name`, or `name_<gear>`."""
    out = []
    for p in parameters:
        out += [f"{p.name}_{g}" for g in GEARS] if p.form == "per_gear" else [p.name]
    return tuple(out)


def _symbols(parameters: tuple, p_law) -> dict:
    out, i = {}, 0
    for q in parameters:
        n = 3 if q.form == "per_gear" else 1
        out[q.name] = p_law[i:i + n]
        i += n
    return out


def _forces(law, signals: dict, symbols: dict, name: str) -> ca.SX:
    try:
        value = law(signals, symbols)
    except Exception as exc:  # the user's function failed on symbols: one line, no traceback
        raise UserLawError(f"law {name!r}: calling it with CasADi symbols raised {type(exc).__name__}: "
                           f"{' '.join(str(exc).split())[:200]}") from None
    if isinstance(value, (list, tuple)):
        try:
            value = ca.vertcat(*value)
        except Exception:
            raise UserLawError(f"law {name!r}: must return 3 forces (N) as a CasADi expression, got a "
                               f"{type(value).__name__} of {len(value)} items that CasADi cannot stack") from None
    if isinstance(value, (int, float, np.ndarray)):
        value = ca.SX(np.asarray(value, dtype=float))
    if isinstance(value, ca.MX):
        raise UserLawError(f"law {name!r}: must return an SX expression (the signals are SX), got MX")
    if not isinstance(value, ca.SX):
        raise UserLawError(f"law {name!r}: must return 3 forces (N) as a CasADi expression, got "
                           f"{type(value).__name__}")
    if value.numel() != 3 or 1 not in value.shape:
        raise UserLawError(f"law {name!r}: must return 3 forces (N; nose, left, right), got shape "
                           f"{value.shape[0]}×{value.shape[1]}")
    return ca.reshape(value, 3, 1)


@lru_cache(maxsize=None)
def _plant_pieces(coupling: str):
    return plant_function(coupling), plant_output_function(coupling)


def expression_system(name: str, law, parameters: tuple, coupling: str = "consistent"):
    """(System, linear) of an expression law on `coupling`: states the plant's 12, inputs the runway
    (3, m), parameters PLANT_PARAMETER_NAMES + system_parameter_names(parameters), outputs the
    plant's. Raises UserLawError if the law does not give 3 forces of the signals and its options."""
    plant, plant_out = _plant_pieces(coupling)
    names = system_parameter_names(parameters)
    x, w, w_rate = ca.SX.sym("x", N_STATES), ca.SX.sym("w", 3), ca.SX.sym("w_rate", 3)
    p = ca.SX.sym("p", len(PLANT_PARAMETER_NAMES) + len(names))
    p_plant, p_law = p[:len(PLANT_PARAMETER_NAMES)], p[len(PLANT_PARAMETER_NAMES):]
    signals = dict(zip(SIGNAL_NAMES, ca.vertsplit(_signals(x, w, p_plant, coupling))))
    force = _forces(law, signals, _symbols(parameters, p_law), name)
    free = [str(s) for s in ca.symvar(force) if not ca.depends_on(ca.vertcat(x, w, p), s)]
    if free:
        raise UserLawError(f"law {name!r}: its forces use symbols that are neither signals nor its parameters: "
                           f"{', '.join(free[:5])} (declare a parameter, or read signals[name])")
    linear = bool(ca.is_linear(force, ca.vertcat(x, w))) if ca.depends_on(force, ca.vertcat(x, w)) else True
    xdot = plant(x, w, w_rate, force, p_plant)
    y = plant_out(x, w, w_rate, force, p_plant)
    sys_name = f"user_{name}_{coupling}"
    ode = ca.Function(f"{sys_name}_ode", [x, w, w_rate, p], [xdot])
    outputs = ca.Function(f"{sys_name}_outputs", [x, w, w_rate, p], [ca.densify(y)])
    system = make_system(sys_name, ode, outputs, N_STATES, 3, PLANT_PARAMETER_NAMES + names,
                         ("ug_nose", "ug_left", "ug_right"), PLANT_OUTPUT_NAMES)
    return register_system(name, system), linear


def _option_values(parameters: tuple, options: dict) -> dict:
    out = {}
    for q in parameters:
        value = options[q.name]
        if q.form == "per_gear":
            out[q.name] = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()
        elif q.form == "number":
            out[q.name] = float(value)
        else:
            out[q.name] = value
    return out


def _describe(name: str, kind: str, parameters: tuple, values: dict, coupling: str) -> dict:
    d = {"type": name, "user_law": kind, "coupling": coupling}
    for q in parameters:
        v = values[q.name]
        d[q.name] = dict(zip(GEARS, map(float, v))) if q.form == "per_gear" else v
    return d


def _summary(parameters: tuple):
    def summary(d: dict) -> dict:
        out = {}
        for q in parameters:
            v = d.get(q.name)
            unit = f" ({q.unit})" if q.unit else ""
            out[f"{q.name}{unit}"] = per_gear_text(v) if isinstance(v, dict) else f"{v:g}" if isinstance(
                v, float) else str(v)
        return out
    return summary


COUPLING_OPTION = LawParameter("coupling", "choice", doc="B_a of docs/model.md §2", default="consistent",
                               options=COUPLINGS)


def expression_law(name: str, law, parameters: tuple = (), tunables: tuple = (), doc: str = "") -> LawSpec:
    """The LawSpec of an expression law (module docstring). Builds the consistent-coupling System
    now (so a law that gives no 3 forces is refused here, once); the other coupling when first used.
    `tunables`: Tunable of its per-gear options ("name_{gear}")."""
    parameters = tuple(parameters)
    systems = {}

    def system(coupling):
        if coupling not in systems:
            systems[coupling] = expression_system(name, law, parameters, coupling)
        return systems[coupling]

    _, linear = system("consistent")

    def build(aircraft, options: dict) -> ClosedLoop:
        coupling = options.get("coupling", "consistent")
        loop, is_linear = system(coupling)
        values = _option_values(parameters, options)
        vector = np.concatenate([aircraft.vector()] + [np.atleast_1d(values[q.name]) for q in parameters])
        description = {**_describe(name, "expression", parameters, values, coupling), "linear": is_linear}
        return ClosedLoop(loop, vector, description, linear=is_linear)

    return LawSpec(name=name, doc=doc or f"{name}: a user's law (CasADi expression)",
                   parameters=parameters + (COUPLING_OPTION,), build=build, linear=linear,
                   summary=_summary(parameters), tunable=tuple(tunables))


class UserSampledLaw:
    """models.controllers.sampled.SampledLaw around a user's object with step(t, measurement,
    preview): the measurement is SIGNAL_NAMES at the measured state and runway (floats, SI units),
    the preview the simulator's RunwayPreview as it is; the forces must be 3 finite numbers (N).
    `make()` gives the user's object afresh for each run (start)."""

    n_outputs = 3

    def __init__(self, name: str, make, control_dt: float, preview: str, coupling: str, plant_vector):
        self.name, self._make = name, make
        self.control_dt, self.preview = float(control_dt), preview
        s_x, s_w = signal_matrices(coupling)(np.asarray(plant_vector, dtype=float)[:len(PLANT_PARAMETER_NAMES)])
        self._s_x, self._s_w = np.array(s_x), np.array(s_w)
        self.user = make()

    def start(self, t0, x0, parameters) -> None:
        self.user = self._make()
        if hasattr(self.user, "reset"):
            self.user.reset()

    def measurement(self, x, runway) -> dict:
        values = self._s_x @ np.asarray(x, float)[:N_STATES] + self._s_w @ np.asarray(runway, float)[:3]
        return dict(zip(SIGNAL_NAMES, values.tolist()))

    def __call__(self, t, x, preview) -> np.ndarray:
        measured = self.measurement(x, preview.measured)
        try:
            forces = self.user.step(float(t), measured, preview)
        except Exception as exc:
            raise LawFailure(f"gear law {self.name!r}: step raised {type(exc).__name__} at t = {t:.6g} s: "
                             f"{' '.join(str(exc).split())[:200]}") from None
        try:
            out = np.asarray(forces, dtype=float).ravel()
        except (TypeError, ValueError):
            out = None
        if out is None or out.size != 3:
            got = "a value that is not numbers" if out is None else f"{out.size} value(s)"
            raise LawFailure(f"gear law {self.name!r}: step returned {got} at t = {t:.6g} s; it must return 3 "
                             "forces (N: nose, left, right)")
        if not np.all(np.isfinite(out)):
            raise LawFailure(f"gear law {self.name!r}: step returned forces that are not finite at t = {t:.6g} s: "
                             f"{out.tolist()}")
        return out


class LinearUserSampledLaw(UserSampledLaw):
    """A user's sampled law that states its gain: the object's linear_gain() is K (3 × 12, N per
    state unit, rows nose, left, right; columns STATE_SIGNALS) of F = −K x, so the verdict forms the
    exact discrete loop (models.stability.sampled_loop_eigenvalues) instead of the open plant's."""

    def linear_gain(self) -> np.ndarray:
        return np.asarray(self.user.linear_gain(), dtype=float)


def _maker(law, values: dict):
    """A function giving the user's object for one run: a class instantiated with the options as
    keywords, or a deep copy of an object with the options set as its attributes."""
    if isinstance(law, type):
        return lambda: law(**values)

    def make():
        obj = copy.deepcopy(law)
        for k, v in values.items():
            setattr(obj, k, v)
        return obj
    return make


def sampled_options(control_interval: float, preview: str) -> tuple:
    """The options every sampled user law has besides its own: its interval, preview and coupling."""
    return (LawParameter("control_interval", "number", "s", "the law's interval (a whole number of output steps)",
                         default=float(control_interval), gt=0, le=MAX_CONTROL_INTERVAL),
            LawParameter("preview", "choice", doc="runway knowledge passed to step: none, wheelbase, full",
                         default=preview, options=PREVIEWS),
            COUPLING_OPTION)


def sampled_law(name: str, law, parameters: tuple = (), doc: str = "",
                control_interval: float = DEFAULT_CONTROL_INTERVAL, preview: str = "none") -> LawSpec:
    """The LawSpec of a sampled user law (module docstring): a sampled ClosedLoop on the forced
    plant; each build (each case) makes the user's object afresh (_maker)."""
    parameters = tuple(parameters)

    def build(aircraft, options: dict) -> ClosedLoop:
        coupling = options.get("coupling", "consistent")
        values = _option_values(parameters, options)
        kind = LinearUserSampledLaw if callable(getattr(law, "linear_gain", None)) else UserSampledLaw
        adapter = kind(name, _maker(law, values), options["control_interval"], options["preview"], coupling,
                       aircraft.vector())
        description = {**_describe(name, "sampled", parameters, values, coupling),
                       "control_interval": float(options["control_interval"]), "preview": options["preview"],
                       "linear": False}
        return ClosedLoop(forced_plant_system(coupling), aircraft.vector(), description, linear=False, sampled=adapter)

    return LawSpec(name=name, doc=doc or f"{name}: a user's sampled law (Python step)",
                   parameters=parameters + sampled_options(control_interval, preview), build=build, linear=False,
                   summary=_summary(parameters))


def tunable(parameter: LawParameter, lower: float, upper: float) -> Tunable:
    """The Tunable of a per-gear option of an expression law (System entries name_<gear>)."""
    return Tunable(f"{parameter.name}_{{gear}}", parameter.unit, float(lower), float(upper))


__all__ = ["SIGNAL_NAMES", "SIGNAL_UNITS", "USER_FORMS", "UserLawError", "LawFailure", "UserSampledLaw", "LinearUserSampledLaw",
           "expression_law", "expression_system", "sampled_law", "signal_function", "signal_matrices", "system_parameter_names",
           "tunable"]
