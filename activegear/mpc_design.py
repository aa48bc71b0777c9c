"""`activegear.mpc`: an MPC one designs from Python (issue 23, item 3) — the gear type `mpc` of a
study (optimize.laws.LAW_MPC, optimize.mpc.MpcLaw) with any of its keys changed, as an object one
steps in one's own loop (`DesignedMpc.step(x, preview) -> forces`) or runs in the study's loop
(`simulate()`: the designed case on the study's runway; `run()`: the whole study with it).

    study = activegear.load("studies/mpc_bump.yaml", overrides={"simulation.duration": 1.0})
    ctl = activegear.mpc(study, case="mpc_none", horizon=0.2,
                         objective=[{"output": "pitch_acc", "weight": 0.5}])
    forces = ctl.step(x, [0.0, 0.0, 0.0])   # N per gear (nose, left, right), + extends the strut
    result = ctl.run()                      # the study, that case designed so (a StudyResult)

The design keys are the study's `gear` keys of `type: mpc` (docs/study_format.md, docs/mpc.md):
horizon, preview, solver, terminal, model, weight_*, objective, force_limit, force_rate_limit,
tyre_force_min, slack_penalty, control_interval, sample_dt, coupling. They are validated as the
study file's keys are (the same one-line errors, naming the key): the designed gear is the study's
own data with that gear section changed, loaded again through activegear.load — so what `step`
computes is what a study with those keys would run.

What not: no physics, no law of its own (the law is optimize.mpc's), no file I/O beyond what
loading the study reads.
"""
from __future__ import annotations

import copy

import numpy as np

from .schema import StudyError

RUNWAY_INPUTS = 3  # the runway under nose, left, right (m)


def _law_keys() -> tuple:
    from .gear import GEAR_LAWS

    return tuple(p.name for p in GEAR_LAWS["mpc"].parameters)


def _gear_section(data: dict, case: str | None) -> tuple:
    """(path to the gear section in the study's data, the section, the case's name or None)."""
    kind = data.get("kind")
    if kind == "simulate":
        if case is not None:
            raise StudyError([f"mpc: case: a simulate study has one gear (no cases), got case={case!r}"])
        return ("gear",), data["gear"], None
    if kind == "compare":
        names = [c["name"] for c in data["cases"]]
        if case is None:
            mpcs = [c["name"] for c in data["cases"] if c["gear"].get("type") == "mpc"]
            if len(mpcs) != 1:
                raise StudyError([f"mpc: case: name the case to design (the study's cases: {', '.join(names)})"])
            case = mpcs[0]
        if case not in names:
            raise StudyError([f"mpc: case: unknown case {case!r} (allowed: {', '.join(names)})"])
        i = names.index(case)
        return ("cases", i, "gear"), data["cases"][i]["gear"], case
    raise StudyError([f"mpc: study_or_case: a simulate or compare study, got kind {kind!r}"])


def mpc(study_or_case, case: str | None = None, **design) -> "DesignedMpc":
    """The MPC of a study's gear (`simulate`) or of one of its cases (`compare`; `case` its name,
    default the only case of type mpc) with the `design` keys changed (module docstring). A case of
    another gear type becomes an MPC of the design (defaults elsewhere). `study_or_case`: a study
    from activegear.load, or what activegear.load takes (a YAML path or a dictionary). Raises
    StudyError (one line per problem, naming the key) on an unknown design key or a bad value."""
    from . import load
    from .study import Study

    study = study_or_case if isinstance(study_or_case, Study) else load(study_or_case)
    allowed = _law_keys()
    unknown = [k for k in design if k not in allowed]
    if unknown:
        raise StudyError([f"mpc: {k}: not a key of the mpc gear (allowed: {', '.join(allowed)})" for k in unknown])
    data = copy.deepcopy(study.data)
    path, section, name = _gear_section(data, case)
    gear = dict(section) if section.get("type") == "mpc" else {}
    gear.update({k: _plain(v) for k, v in design.items()}, type="mpc")
    target = data
    for p in path[:-1]:
        target = target[p]
    target[path[-1]] = gear
    designed = load(data, base_dir=study.path.parent)
    built = designed.built["gear"] if name is None else next(g for n, _, g in designed.built["cases"] if n == name)
    return DesignedMpc(designed, name, built)


def _plain(value):
    """NumPy values as the study's own (lists and floats), so that the loader checks them alike."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


class DesignedMpc:
    """A designed MPC (`mpc`): `study` the study with its gear designed, `case` the case's name (None
    for a simulate study), `gear` its GearModel, `law` the optimize.mpc.MpcLaw, `description` the
    gear's settings as metrics.json holds them. control_dt (s), horizon (control intervals),
    force_limit (N, per gear), preview (what it may know of the runway)."""

    def __init__(self, study, case, gear):
        self.study, self.case, self.gear = study, case, gear
        self.law = gear.sampled
        self.description = gear.description
        self.control_dt, self.horizon = self.law.control_dt, self.law.horizon
        self.force_limit = np.asarray(self.law.model.force_limit, float).copy()
        self.preview = self.law.preview
        self._k = 0
        self.reset()

    def reset(self) -> None:
        """Forget the past (the law's filter estimates, previous force, warm start, records)."""
        self.law.start(0.0, np.zeros(12), self.gear.parameters)
        self._k = 0

    def step(self, x, preview=None, t: float | None = None) -> np.ndarray:
        """The forces (N, nose/left/right, + extends the strut) to hold over the next control
        interval, from the 12 plant states x (the tool's state order, metres and radians about the
        static equilibrium on level ground at elevation 0) and the runway: `preview` None (level
        ground at 0), the heights under nose, left, right now (3, m: held over the horizon), or a
        models.controllers.sampled.RunwayPreview (`preview_of`). t (s): the time of the call
        (default the k-th call's k·control_dt). Call once per control interval, in order: the
        law estimates its filter states from the last call (`reset` to start again)."""
        from .models.controllers.sampled import RunwayPreview

        x = np.asarray(x, float).ravel()
        if x.size < 12 or not np.all(np.isfinite(x[:12])):
            raise ValueError(f"mpc.step: x must hold the 12 finite plant states, got {x.size} values")
        t = self._k * self.control_dt if t is None else float(t)
        if preview is not None and not isinstance(preview, RunwayPreview):
            heights = np.asarray(preview, float).ravel()
            if heights.size != RUNWAY_INPUTS or not np.all(np.isfinite(heights)):
                raise ValueError("mpc.step: preview must be None, the 3 runway heights (m) under nose, left, right, "
                                 f"or a RunwayPreview; got {heights.size} values")
            preview = RunwayPreview("none", t, heights)
        self._k += 1
        return np.asarray(self.law(t, x[:12], preview), float).copy()

    def preview_of(self, t: float, signal, main_delay: float | None = None, end: float = np.inf):
        """The RunwayPreview this law may have at t (its `preview` kind) of a runway `signal(times) ->
        (len(times), 3)` heights (m) under nose, left, right; main_delay (s): (a + b)/V for the
        wheelbase preview (default the study runway's)."""
        from .models.controllers.sampled import RunwayPreview
        from .scenario import runway_delay

        if main_delay is None and self.preview == "wheelbase":
            main_delay = runway_delay(self.gear, self.study.runway)
        measured = np.asarray(signal(np.array([float(t)])), float).reshape(-1)[:RUNWAY_INPUTS]
        return RunwayPreview(self.preview, float(t), measured, signal, main_delay, end)

    def record(self) -> dict:
        """The law's record of its steps so far (solve times, shortcut/active-set/QP counts, slacks)."""
        return self.law.record()

    def simulate(self):
        """The designed gear run in the study's loop on its runway (activegear.scenario.run_case: the
        study's simulator, integrator and initial state): a models.simulation.SimulationResult."""
        from .scenario import run_case

        return run_case(self.study.scenario(), self.gear)

    def run(self, progress=None, jobs: int | None = None):
        """The whole study with this design (activegear.run): a StudyResult."""
        from . import run

        return run(self.study, progress=progress, jobs=jobs)

    def __repr__(self) -> str:
        d = self.description
        objective = ", ".join(f"{t['output']} {t['weight']:g}" for t in d.get("objective", ()))
        return (f"DesignedMpc({self.study.name}{'/' + self.case if self.case else ''}: horizon {d['horizon_s']:g} s, "
                f"interval {d['control_interval']:g} s, preview {d['preview']}, terminal {d['terminal']}, solver "
                f"{d['solver']}" + (f", objective {objective}" if objective else "") + ")")


__all__ = ["DesignedMpc", "mpc"]
