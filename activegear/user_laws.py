"""One's own controller in the loop (issue 23, item 2): `register_law` makes a user's law a gear
type for this process, beside the built-in ones, and `unregister_law` removes it.

    activegear.register_law("my_damper", lambda s, p: -p["c"] * ca.vertcat(s["strut_rate_nose"], ...),
                            parameters={"c": {"per_gear": True, "default": 2e4, "unit": "N·s/m", "ge": 0}},
                            tunables=["c"])
    activegear.load({... "gear": {"type": "my_damper", "c": {"nose": 1e4, "main": 3e4}} ...})

A law is a function of (signals, parameters) returning a CasADi expression of the 3 forces (an
expression law, built once into the closed-loop System) or an object or class with
`step(t, measurement, preview) -> forces` (a sampled law, called every control_interval): see
activegear.models.controllers.user for both, the signals and their units; docs/own_controller.md.
What is given is checked here, once, and every problem is one line (StudyError, "register_law:
<key>: <problem>"). Its options become study keys validated as a built-in law's (ranges, unknown
keys listed); its cases carry the stability verdict; every kind takes it or refuses it at load in
one line (docs/own_controller.md's table: a sampled law has no differentiable path for sensitivity,
optimize_design, optimize_gains; zn_tune and optimize_pid tune a pid only).

A registered law lives in this process (and the local workers forked from it): not in a spawned or
remote worker (a Dask cluster), nor in a later `activegear run` command. No physics here (that is
models.controllers.user), no file I/O.
"""
from __future__ import annotations

import difflib
import math
import re

from .schema import StudyError, short_repr

RESERVED = ("type", "coupling", "control_interval", "preview")
"""Option names every user law has already or that the gear section takes (not a parameter's name)."""
SPEC_KEYS = ("default", "unit", "doc", "ge", "gt", "le", "per_gear", "options")
"""The keys of one parameter's declaration in register_law(parameters={name: {...}})."""
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
_REGISTERED: dict = {}  # name -> the LawSpec this module registered


def _fail(key: str, message: str):
    raise StudyError([f"register_law: {key}: {message}"])


def _suggest(word, allowed) -> str:
    close = difflib.get_close_matches(str(word), list(allowed), n=1)
    return f"did you mean {close[0]!r}? " if close else ""


def _number(key: str, value, what: str = "a number") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        _fail(key, f"expected {what}, got {short_repr(value)}")
    return float(value)


def _in_range(key: str, value: float, spec: dict) -> None:
    ge, gt, le = spec.get("ge"), spec.get("gt"), spec.get("le")
    if (ge is not None and value < ge) or (gt is not None and value <= gt) or (le is not None and value > le):
        bounds = " and ".join(f"{op} {b:g}" for op, b in ((">=", ge), (">", gt), ("<=", le)) if b is not None)
        _fail(key, f"{value:g} is outside the parameter's range ({bounds})")


def _parameter(name, spec, kind: str):
    """A LawParameter of one declaration: {default, unit, doc, ge, gt, le, per_gear, options}, or a
    bare number (its default, no range)."""
    from .models.controllers.law import REQUIRED, LawParameter
    from .models.controllers.user import USER_FORMS

    key = f"parameters.{name}"
    if not isinstance(name, str) or not _NAME.match(name):
        _fail("parameters", f"{short_repr(name)} is not a parameter name (letters, digits and _, a letter first)")
    if name in RESERVED:
        _fail(key, f"{name!r} is taken (every user law has: {', '.join(RESERVED)})")
    from .models.parameters import SYMBOL_NAMES

    clash = [n for n in (name, *(f"{name}_{g}" for g in ("nose", "left", "right"))) if n in SYMBOL_NAMES]
    if clash:
        _fail(key, f"{clash[0]!r} is an aircraft parameter's name (Table 1: {', '.join(SYMBOL_NAMES)}); choose another")
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        spec = {"default": spec}
    if isinstance(spec, LawParameter):
        if spec.form not in USER_FORMS[kind]:
            _fail(key, f"form {spec.form!r} is not one a {kind} law takes (allowed: {', '.join(USER_FORMS[kind])})")
        return spec
    if not isinstance(spec, dict):
        _fail(key, f"expected a mapping of {', '.join(SPEC_KEYS)} or a default number, got {short_repr(spec)}")
    for k in spec:
        if k not in SPEC_KEYS:
            _fail(f"{key}.{k}", f"unknown key ({_suggest(k, SPEC_KEYS)}allowed: {', '.join(SPEC_KEYS)})")
    bounds = {b: _number(f"{key}.{b}", spec[b]) for b in ("ge", "gt", "le") if spec.get(b) is not None}
    options = tuple(spec.get("options") or ())
    if options:
        if kind == "expression":
            _fail(f"{key}.options", "an expression law's options are CasADi symbols: a choice cannot be one "
                                    "(a sampled law takes choices)")
        form = "choice"
    else:
        form = "per_gear" if spec.get("per_gear") else "number"
    default = spec.get("default", REQUIRED)
    if default is None:
        _fail(f"{key}.default", "expected a number (leave `default` out to make the key required)")
    if default is not REQUIRED:
        if form == "choice":
            if default not in options:
                _fail(f"{key}.default", f"{short_repr(default)} is not one of its options ({', '.join(map(str, options))})")
        else:
            default = _number(f"{key}.default", default)
            _in_range(f"{key}.default", default, bounds)
    elif kind == "sampled" and form != "choice":
        pass  # a required option: the study must give it
    unit, doc = spec.get("unit", ""), spec.get("doc", "")
    if not isinstance(unit, str) or not isinstance(doc, str):
        _fail(key, "unit and doc must be strings")
    return LawParameter(name, form, unit, doc, default=default, options=options, **bounds)


def _parameters(parameters, kind: str) -> tuple:
    if parameters is None:
        return ()
    if not isinstance(parameters, dict):
        _fail("parameters", f"expected a mapping {{name: {{default, unit, ge, le, per_gear, ...}}}}, got "
                            f"{short_repr(parameters)}")
    return tuple(_parameter(name, spec, kind) for name, spec in parameters.items())


def _tunables(tunables, parameters: tuple, kind: str) -> tuple:
    from .models.controllers.user import tunable

    if not tunables:
        return ()
    if kind == "sampled":
        _fail("tunables", "a sampled (Python) law cannot be in an NLP: optimize_gains needs the law as a CasADi "
                          "expression (register a function of (signals, parameters)); a sweep tunes any law")
    if isinstance(tunables, str):
        tunables = [tunables]
    items = tunables.items() if isinstance(tunables, dict) else ((t, None) for t in tunables)
    by_name = {p.name: p for p in parameters}
    out = []
    for name, bounds in items:
        if name not in by_name:
            _fail(f"tunables.{name}", f"not a parameter of the law ({_suggest(name, by_name)}parameters: "
                                      f"{', '.join(by_name) or 'none'})")
        p = by_name[name]
        if p.form != "per_gear":
            _fail(f"tunables.{name}", "a tunable must be a per-gear parameter (per_gear: true): optimize_gains "
                                      "tunes it per gear group")
        if bounds is None:
            lower = p.ge if p.ge is not None else p.gt
            bounds = (lower, p.le)
        if not isinstance(bounds, (list, tuple)) or len(bounds) != 2 or any(b is None for b in bounds):
            _fail(f"tunables.{name}", f"expected [lower, upper] (the parameter has no finite range to take them "
                                      f"from), got {short_repr(bounds)}")
        lower, upper = (_number(f"tunables.{name}", b, "finite bounds") for b in bounds)
        if not lower < upper:
            _fail(f"tunables.{name}", f"lower must be < upper, got [{lower:g}, {upper:g}]")
        out.append(tunable(p, lower, upper))
    return tuple(out)


def _kind(law) -> str:
    if hasattr(law, "step"):
        if not callable(getattr(law, "step")):
            _fail("law", "its `step` is not callable (expected step(t, measurement, preview) -> 3 forces)")
        return "sampled"
    if callable(law):
        return "expression"
    _fail("law", f"expected a function (signals, parameters) -> a CasADi expression of 3 forces, or an object or "
                 f"class with step(t, measurement, preview) -> 3 forces; got {type(law).__name__} {short_repr(law)}")


def _probe(name: str, spec, parameters: tuple) -> None:
    """Call a sampled law's step once, on a fresh object, at rest (static equilibrium, flat runway,
    t = 0): it must return 3 finite forces. Skipped when an option has no default."""
    import numpy as np

    from .models.controllers.law import REQUIRED
    from .models.controllers.sampled import RunwayPreview
    from .models.controllers.user import LawFailure
    from .models.parameters import load_parameters

    if any(p.default is REQUIRED for p in spec.parameters):
        return
    try:
        closed = spec.build(load_parameters(), spec.defaults())
    except Exception as exc:
        _fail("law", f"making the law's object with the defaults raised {type(exc).__name__}: "
                     f"{' '.join(str(exc).split())[:200]}")
    law = closed.sampled
    try:
        law.start(0.0, np.zeros(12), closed.parameters)
        law(0.0, np.zeros(12), RunwayPreview("none", 0.0, np.zeros(3)))
    except LawFailure as exc:
        _fail("law", str(exc).replace(f"gear law {name!r}: ", "") + " (called once at rest to check it)")
    except Exception as exc:
        _fail("law", f"reset raised {type(exc).__name__}: {' '.join(str(exc).split())[:200]}")
    if hasattr(law, "linear_gain"):
        _check_gain(law, closed)


def _check_gain(law, closed) -> None:
    """A law that states linear_gain() = K must be F = −K x: K is 3 × 12 and finite, and step at two
    random states (flat runway) gives −K x to 1e-9 of the forces' size (round-off of a 12-term sum)."""
    import numpy as np

    from .models.controllers.sampled import RunwayPreview

    try:
        gain = law.linear_gain()
    except Exception as exc:
        _fail("law", f"linear_gain raised {type(exc).__name__}: {' '.join(str(exc).split())[:200]}")
    if gain.shape != (3, 12) or not np.all(np.isfinite(gain)):
        _fail("law", f"linear_gain() must be K of F = −K x, 3 × 12 finite numbers (N per state unit), got shape "
                     f"{'×'.join(map(str, gain.shape))}")
    rng = np.random.default_rng(0)
    for _ in range(2):
        x = rng.normal(scale=0.01, size=12)
        law.start(0.0, x, closed.parameters)
        forces = law(0.0, x, RunwayPreview("none", 0.0, np.zeros(3)))
        expected = -gain @ x
        if np.max(np.abs(forces - expected)) > 1e-9 * max(np.max(np.abs(expected)), np.max(np.abs(gain)) * 1e-2):
            _fail("law", f"linear_gain() says F = −K x, but step gave {np.round(forces, 6).tolist()} N where −K x is "
                         f"{np.round(expected, 6).tolist()} N (at a random state)")


def register_law(name: str, law, parameters: dict | None = None, tunables=None, doc: str = "",
                 control_interval: float | None = None, preview: str | None = None):
    """Make `law` the gear type `name` in this process (every kind's `gear.type`); returns its LawSpec.

    law: a function (signals, parameters) -> a CasADi SX expression of the 3 forces (N; nose, left,
    right; + extends the strut), or an object or a class with step(t, measurement, preview) -> 3
    forces (a class is called with the options as keywords for every run; an object is deep-copied
    for every run and gets them as attributes; its reset(), if any, is called before each run).
    parameters: {name: {default, unit, doc, ge, gt, le, per_gear, options}} or {name: default};
    a key without a default is required in the study. tunables: per-gear parameters optimize_gains
    may tune (an expression law only), as names (bounds from the range) or {name: [lower, upper]}.
    control_interval (s), preview (none, wheelbase, full): a sampled law's defaults (else the
    object's attributes of those names, else 0.01 s and none). Registering the same name again
    replaces the law; a built-in name is refused. Raises StudyError (one line) on what is wrong."""
    from .gear import BUILT_IN_TYPES, add_law
    from .models.controllers.sampled import PREVIEWS
    from .models.controllers.user import DEFAULT_CONTROL_INTERVAL, UserLawError, expression_law, sampled_law

    if not isinstance(name, str) or not _NAME.match(name):
        _fail("name", f"expected a name of letters, digits and _ (a letter first), got {short_repr(name)}")
    if name in BUILT_IN_TYPES:
        _fail("name", f"{name!r} is a built-in gear type (built-in: {', '.join(BUILT_IN_TYPES)}); choose another name")
    if not isinstance(doc, str):
        _fail("doc", f"expected a string, got {short_repr(doc)}")
    kind = _kind(law)
    declared = _parameters(parameters, kind)
    tuned = _tunables(tunables, declared, kind)
    if kind == "expression":
        if control_interval is not None or preview is not None:
            _fail("control_interval" if control_interval is not None else "preview",
                  "only a sampled law (an object with step) has one; an expression law acts continuously")
        try:
            spec = expression_law(name, law, declared, tuned, doc)
        except UserLawError as exc:
            _fail("law", str(exc).replace(f"law {name!r}: ", ""))
    else:
        interval = control_interval if control_interval is not None else getattr(law, "control_interval",
                                                                                 DEFAULT_CONTROL_INTERVAL)
        interval = _number("control_interval", interval, "a control interval in s")
        if not 0 < interval <= 1.0:
            _fail("control_interval", f"must be > 0 and <= 1 s, got {interval:g}")
        seen = preview if preview is not None else getattr(law, "preview", "none")
        if seen not in PREVIEWS:
            _fail("preview", f"unknown value {short_repr(seen)} (allowed: {', '.join(PREVIEWS)})")
        spec = sampled_law(name, law, declared, doc, interval, seen)
        _probe(name, spec, declared)
    add_law(spec)
    _REGISTERED[name] = spec
    return spec


def unregister_law(name: str) -> None:
    """Remove the gear type `name` that register_law made; the registry is then as before it.
    Raises StudyError (one line) for a built-in or an unknown name."""
    from .gear import BUILT_IN_TYPES, remove_law

    if name in BUILT_IN_TYPES:
        raise StudyError([f"unregister_law: name: {name!r} is a built-in gear type; only laws registered with "
                          "register_law can be removed"])
    if name not in _REGISTERED:
        raise StudyError([f"unregister_law: name: {short_repr(name)} is not a registered law ("
                          f"{_suggest(name, _REGISTERED)}registered: {', '.join(_REGISTERED) or 'none'})"])
    remove_law(name)
    del _REGISTERED[name]


def registered_laws() -> tuple:
    """The names register_law has registered in this process, in order."""
    return tuple(_REGISTERED)


__all__ = ["register_law", "unregister_law", "registered_laws", "RESERVED", "SPEC_KEYS"]
