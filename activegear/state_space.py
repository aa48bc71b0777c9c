"""`activegear.linearise`: a loaded study's plant or loop as a state space, for python-control.

What it is for: the control engineer's entry point (issue 23, item 1). It resolves a study from
activegear.load (one case of a compare by name) to its built gear, asks models.linearise for the
matrices at the study's operating point (the static equilibrium on the profile under the wheels at
t = 0) and returns a `control.StateSpace` with the states', inputs' and outputs' names, or, without
python-control, a `StateSpaceRecord` of named NumPy arrays. What it must not do: no physics (the
Jacobians are models.linearise's), no file I/O, no simulation. Bad input is one StudyError line
naming the argument and what is allowed (docs/state_space.md).
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from activegear.models.linearise import LOOPS, LinearisationError, LinearModel, loop_model, plant_model
from activegear.models.parameters import GEARS
from .schema import StudyError

INSTALL_HINT = "pip install 'activegear[control]'"


@dataclass(frozen=True)
class StateSpaceRecord(LinearModel):
    """ẋ = A x + B u, y = C x + D u (deviations from `operating_point`), every state, input and output
    named, with its unit (models.linearise.LinearModel's fields and frequency_response): what
    `linearise` returns without python-control (or with as_record=True)."""

    @classmethod
    def of(cls, model: LinearModel) -> "StateSpaceRecord":
        return cls(**{f.name: getattr(model, f.name) for f in fields(LinearModel)})

    def to_statespace(self):
        """The control.StateSpace of this record (names kept). Raises ImportError saying how to install
        python-control when it is not importable."""
        try:
            import control
        except ImportError as exc:
            raise ImportError(f"to_statespace needs python-control, which is not installed ({INSTALL_HINT})") from exc
        return control.ss(self.A, self.B, self.C, self.D, states=list(self.state_names), inputs=list(self.input_names),
                          outputs=list(self.output_names),
                          name=f"activegear_{self.loop}" + (f"_{self.gear}" if self.gear else ""))


def _fail(key: str, message: str):
    raise StudyError([f"linearise: {key}: {message}"])


def resolve_case(study, case: str | None):
    """(case name, AircraftParameters, GearModel, ground elevations at t = 0 (m)) of a study: its one
    gear, or the compare case named `case` (a case or an optimal_control controller)."""
    from .study import Study

    if not isinstance(study, Study):
        hint = " (pass it through activegear.load first)" if isinstance(study, (str, dict)) else ""
        _fail("study", f"expected a study from activegear.load, got {type(study).__name__}{hint}")
    built = study.built
    if "cases" in built:
        entries = [(n, p, g) for n, p, g in built["cases"]]
        entries += [(n, study.parameters, g) for n, g in built.get("bound_controllers", [])]
        names = [n for n, _, _ in entries]
        if case is None:
            if len(entries) != 1:
                _fail("case", f"the study compares {len(entries)} cases: name one (allowed: {', '.join(names)})")
            case = names[0]
        if case not in names:
            _fail("case", f"unknown case {case!r} (allowed: {', '.join(names)})")
        _, parameters, gear = entries[names.index(case)]
        runway = built["scenarios"][0].runway
    elif built.get("gear") is not None:
        if case is not None:
            _fail("case", f"a {study.data['kind']} study has one gear, no cases (allowed: None)")
        case, parameters, gear, runway = study.name, study.parameters, built["gear"], study.runway
    else:
        _fail("study", f"a {study.data['kind']} study has no single gear to linearise (allowed: a compare study with "
                       "case=..., or a kind with one gear section: simulate, zn_tune, optimize_pid, ...)")
    ground0 = np.asarray(runway.elevation(np.zeros(1)), float)[0]
    return case, parameters, gear, ground0


def linear_model(study, loop: str = "plant", gear: str | None = None, case: str | None = None,
                 valve_amplitude=None) -> LinearModel:
    """The models.linearise LinearModel of the study's case (all inputs and outputs); see `linearise`."""
    if loop not in LOOPS:
        _fail("loop", f"unknown loop {loop!r} (allowed: {', '.join(LOOPS)})")
    name, parameters, built, ground0 = resolve_case(study, case)
    coupling = (built.description or {}).get("coupling", "consistent")
    if loop != "open" and gear is not None:
        _fail("gear", f"only with loop='open' (got gear={gear!r} with loop={loop!r}; allowed: None)")
    if loop == "open" and gear not in GEARS:
        _fail("gear", f"unknown gear {gear!r} (allowed: {', '.join(GEARS)})")
    try:
        if loop == "plant":
            if valve_amplitude is not None:
                _fail("valve_amplitude", "the passive plant has no servo (allowed: None with loop='plant')")
            return plant_model(parameters.vector(), ground0, coupling)
        if built.sampled is not None:
            _fail("loop", f"case {name!r} is a sampled law ({built.description['type']}, a discrete loop): only its "
                          "plant is linearised here (allowed: plant)")
        if loop == "open" and not built.law.active:
            _fail("loop", f"case {name!r} has no actuator ({built.description.get('type', 'passive')}): loop 'open' "
                          "needs an active law (allowed: plant, closed)")
        return loop_model(built.system, built.parameters, ground0, coupling, loop, gear, valve_amplitude)
    except LinearisationError as exc:
        raise StudyError([f"linearise: {exc}"]) from None


def linearise(study_or_case, inputs=None, outputs=None, loop: str = "plant", gear: str | None = None,
              case: str | None = None, valve_amplitude=None, as_record: bool = False):
    """The study's plant or loop linearised at its operating point, as a control.StateSpace (named
    states, inputs, outputs) when python-control is importable, else (or with as_record=True) a
    StateSpaceRecord of named NumPy arrays with units.

    study_or_case: a study from activegear.load (a compare: `case` names one of its cases).
    loop: `plant` (the passive aircraft; inputs force_<gear> N, ug_<gear> m, ug_rate_<gear> m/s),
    `closed` (the case's law closed; inputs its System's and their rates) or `open` (the loop broken
    at gear `gear`'s actuator force: input force_in_<gear> N, output loop_return_<gear> N = minus the
    force the law returns, so L = loop_return/force_in in the negative-feedback convention; the
    other gears closed). inputs, outputs: names to keep, in order (None: all).
    valve_amplitude: for a quadratic servo (the PID's F = G·l|l|, zero slope at l = 0, so the
    small-signal loop passes no force) its describing function at that valve amplitude (valve units,
    one or per gear). Saturations are linearised in their linear region (inside the limits), where the
    equilibrium is. Every signal is a deviation from the operating point (docs/state_space.md)."""
    model = linear_model(study_or_case, loop, gear, case, valve_amplitude)
    try:
        model = model.select(inputs, outputs)
    except LinearisationError as exc:
        raise StudyError([f"linearise: {exc}"]) from None
    record = StateSpaceRecord.of(model)
    if as_record:
        return record
    try:
        import control  # noqa: F401
    except ImportError:
        return record
    return record.to_statespace()
