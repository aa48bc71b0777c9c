"""A scenario — one runway, time grid, windows and settling rule — and what every kind does with
it: simulate a gear model on it, compute the metrics of one case, compare with the paper's tables
when the scenario is the paper's, and rerun random runways over seeds for their spread.
"""
from __future__ import annotations

import copy
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from activegear.models import analysis as A
from activegear.models import comfort as C
from activegear.models import metrics as M
from activegear.models.analysis import (sigma_equivalence, spread_summary as _summary, strut_travel_evidence,  # noqa: F401
                                        table4_comparison, table6_comparison)
from activegear.models.parameters import PRESETS, SYMBOL_BY_NAME, SYMBOL_NAMES
from activegear.models.plant import ground_equilibrium_state, modal_analysis
from activegear.models import stability as S
from activegear.models.stability import assess
from activegear.models.runway import PAPER_BUMPS
from activegear.models.runway_random import SHAPING_ALPHA, SHAPING_CLASSES
from activegear.models.sampled_simulation import prepare_sampled, simulate_sampled
from activegear.models.simulation import TimeGrid, compiler_available, prepare as build_functions, simulate, substeps

from .parallel import ordered_map
from .runways import build_runway
from .schema import Checker


@dataclass
class Scenario:
    """A runway with its simulation settings. `runway_data` is the resolved runway section."""

    name: str
    runway_data: dict
    runway: object
    grid: TimeGrid
    simulation: dict
    windows: dict
    settling: dict
    variability: dict
    parameters: object  # the aircraft the runway was built for (wheelbase of delayed tracks)
    base_dir: Path
    source: str

    def rebuild_runway(self, **overrides):
        """This runway with some keys of its section changed (e.g. another seed)."""
        checker = Checker(self.source)
        runway = build_runway({**self.runway_data, **overrides}, self.parameters, self.grid.duration,
                              self.base_dir, checker)
        checker.raise_if_any()
        return runway

    def event_starts(self) -> dict:
        """Per window, the earliest paper bump starting in it (the settling clock's zero)."""
        out = {}
        if self.runway_data["type"] == "paper_bumps":
            for name, (start, end) in self.windows.items():
                starts = [b["start"] for b in self.runway_data["bumps"] if start <= b["start"] < end]
                if starts:
                    out[name] = min(starts)
        return out

    def is_paper_bumps(self) -> bool:
        r = self.runway_data
        bumps = [(b["gear"], b["height"], b["start"], b["duration"]) for b in r["bumps"]] \
            if r["type"] == "paper_bumps" else None
        return (bumps == [(b.gear, b.height, b.start, b.duration) for b in PAPER_BUMPS]
                and set(self.windows) >= {"nose", "right", "left"})

    def is_paper_random(self) -> bool:
        """The paper's class-E random runway at 5 m/s over 10 s (by value: σ and α as Table 5's)."""
        return self.runway_data["type"] == "random" and self.paper_runway_differences() == []

    def paper_runway_differences(self) -> list[str] | None:
        """How this runway differs from the paper's case of its type, compared by value (the bumps
        of eqs 22–24 in the windows of Table 4; the class-E shaping filter of Table 5 at 5 m/s over
        10 s, any seed and gear mapping): [] for the paper's runway, None for a runway type the
        paper has no table for (neither paper_bumps nor random)."""
        r = self.runway_data
        if r["type"] == "paper_bumps":
            diffs = []
            bumps = [(b["gear"], b["height"], b["start"], b["duration"]) for b in r["bumps"]]
            if bumps != [(b.gear, b.height, b.start, b.duration) for b in PAPER_BUMPS]:
                diffs.append("runway.bumps: not the paper's three bumps (eqs 22–24)")
            for name, span in M.PAPER_WINDOWS.items():
                mine = self.windows.get(name)
                if not mine:
                    diffs.append(f"windows.{name}: none (the paper's: {_span(span)})")
                elif any(abs(a - b) > 1e-12 for a, b in zip(mine, span)):
                    diffs.append(f"windows.{name}: {_span(mine)} (the paper's: {_span(span)})")
            return diffs
        if r["type"] == "random":
            d = self.runway.describe()
            diffs = []
            for label, value, paper, unit in (("runway σ", d["sigma_m"], PAPER_RANDOM["sigma"], "m"),
                                              ("runway.alpha", d["alpha_rad_m"], PAPER_RANDOM["alpha"], "rad/m"),
                                              ("runway.speed", r["speed"], PAPER_RANDOM["speed"], "m/s"),
                                              ("simulation.duration", self.grid.duration, PAPER_RANDOM["duration"], "s")):
                if not _same_value(value, paper):
                    diffs.append(f"{label}: {value:g} {unit} (the paper's: {paper:g} {unit})")
            return diffs
        return None


# The paper's random case (Table 5: class E, σ = 32 mm, α = 0.127 rad/m; Table 6 at 5 m/s over 10 s).
PAPER_RANDOM = {"sigma": SHAPING_CLASSES["E"], "alpha": SHAPING_ALPHA, "speed": 5.0, "duration": 10.0}
PAPER_PRESET = "fokker_paper"


def _span(span) -> str:
    return f"[{span[0]:g}, {span[1]:g}] s"


def _same_value(a: float, b: float) -> bool:
    """Equal to a relative 1e-12: the same number written another way (6.25e5 and 625000.0)."""
    return abs(float(a) - float(b)) <= 1e-12 * max(abs(float(a)), abs(float(b)))


def paper_aircraft_differences(parameters) -> list[str]:
    """The Table 1 symbols whose value differs from the paper's Fokker (models.parameters preset
    fokker_paper), compared by value whatever the preset's name: 'cs2 = 5e+05 N·s/m (the paper's
    Table 1: 6.25e+05)'. The strokes are not Table 1's (they judge a result, not the motion)."""
    paper = PRESETS[PAPER_PRESET]["values"]
    return [f"aircraft {name} = {parameters.values[name]:g} {SYMBOL_BY_NAME[name].unit} (the paper's Table 1: "
            f"{paper[name]:g})" for name in SYMBOL_NAMES if not _same_value(parameters.values[name], paper[name])]


def paper_case(scenario: Scenario, parameters) -> dict | None:
    """Whether this scenario on this aircraft is the paper's case (runway and aircraft as the paper's,
    by value): {"table": "Table 4" | "Table 6", "paper_case": bool, "differences": [...]}; None for a
    runway the paper has no table for. The gear is the caller's part (the passive column needs a
    passive gear; any active law is set against the paper's active column)."""
    runway = scenario.paper_runway_differences()
    if runway is None:
        return None
    differences = runway + paper_aircraft_differences(parameters)
    return {"table": "Table 4" if scenario.runway_data["type"] == "paper_bumps" else "Table 6",
            "paper_case": not differences, "differences": differences}


def comfort_summary(result) -> dict:
    """ISO 2631-1 comfort of the record, and the 1/3-octave RMS of the (unweighted) bounce
    acceleration against the older ISO 2631 exposure lines, as the paper's Figs 18 and 24
    (models.analysis.third_octave_exposure)."""
    return comfort_summaries(M.stack_of(result))[0]


def comfort_summaries(stack) -> list[dict]:
    """`comfort_summary` of each record of a models.metrics.RecordStack, one pass per axis."""
    comforts = C.comfort_metrics_rows(stack.t, stack["bounce_acc"], stack["pitch_acc"], stack["roll_acc"])
    for comfort, octave in zip(comforts, A.third_octave_exposure_rows(stack["bounce_acc"], stack.t[1] - stack.t[0])):
        comfort["third_octave"] = octave
    return comforts


def initial_state(gear, runway) -> np.ndarray:
    """Static equilibrium on the profile under the wheels at t = 0, the controller at rest.
    A random or measured profile does not start at zero (class E, seeds 1–20: −126 to +67 mm);
    starting on flat ground there would be a step input at t = 0 (lift-off in the first 0.5 s)."""
    x0 = np.zeros(gear.system.n_states)
    x0[:12] = ground_equilibrium_state(gear.parameters, runway.elevation(np.zeros(1))[0], gear.system)
    return x0


def integrator_for(gear, integrator: str) -> str:
    """The path a run of `gear` takes: `auto` is `exact` for a linear continuous loop (GearModel.linear,
    no sampled law), else `fixed`; any other choice as given (validation refused `exact` elsewhere)."""
    if integrator == "auto":
        return "exact" if gear.linear and gear.sampled is None else "fixed"
    return integrator


def run_case(scenario: Scenario, gear, runway=None, integrator: str | None = None):
    """Simulate a GearModel on the scenario's runway (or another), from static equilibrium on the
    profile under the wheels at t = 0; returns the SimulationResult."""
    sim = scenario.simulation
    runway = runway or scenario.runway
    integrator = integrator_for(gear, integrator or sim["integrator"])
    if gear.sampled is not None:
        return simulate_sampled(gear.system, gear.sampled, gear.signal(runway), gear.parameters, scenario.grid,
                                integrator, x0=initial_state(gear, runway),
                                max_step=sim["max_step"], jit=sim["jit"], breakpoints=runway.breakpoints(),
                                main_delay=runway_delay(gear, runway))
    return simulate(gear.system, gear.signal(runway), gear.parameters, scenario.grid,
                    integrator, x0=initial_state(gear, runway), max_step=sim["max_step"],
                    jit=sim["jit"], breakpoints=runway.breakpoints())


def runway_delay(gear, runway) -> float | None:
    """(a + b)/V (s): how long after the nose the mains meet a point of the runway, for a sampled
    law's wheelbase preview; None where the runway has no track (the paper's bumps, given in time)."""
    track = getattr(runway, "track", None)
    return None if track is None else track.main_delay


def build_stage(scenario, gear, progress, integrator: str | None = None, runway=None) -> float:
    """Build (JIT-compile, on the fixed path) what simulating `gear` on the scenario needs, ahead
    of the run, and show it as a stage with its time; nothing is shown when it was built before.
    Returns the seconds spent. (The compile is otherwise silent inside the first simulate().)"""
    from activegear.models.compiled import counters, fresh_note

    sim = scenario.simulation
    integrator = integrator_for(gear, integrator or sim["integrator"])
    runway = runway or scenario.runway
    before = counters()
    if gear.sampled is not None:
        seconds = prepare_sampled(gear.system, scenario.grid, gear.sampled.control_dt, integrator, sim["max_step"],
                                  sim["jit"], runway.breakpoints())
    else:
        seconds = build_functions(gear.system, scenario.grid, integrator, sim["max_step"], sim["jit"],
                                  runway.breakpoints())
    if seconds > 0:
        if integrator == "fixed":
            n_sub = substeps(scenario.grid.output_dt, sim["max_step"])
            after = counters()
            # say what happened, from the cache's own counts: a compile that failed ran interpreted
            if not (sim["jit"] and compiler_available()):
                what = "built (not compiled: jit off or no C compiler)"
            elif after["failures"] > before["failures"]:
                what = "built (not compiled: compiling failed, running interpreted)"
            elif after["compiles"] > before["compiles"]:
                what = "compiled"
            elif after["hits"] > before["hits"]:
                what = "compiled (loaded from the cache)"
            else:
                what = "compiled (already loaded in this process)"
            progress.stage(f"{what} the fixed-path RK4 block ({gear.system.name}, {n_sub} steps of "
                           f"{1e3 * scenario.grid.output_dt / n_sub:.4g} ms per output interval) in {seconds:.1f} s")
        elif integrator == "exact":
            progress.stage(f"built the exact path's recursion ({gear.system.name}) in {seconds:.1f} s")
        else:
            progress.stage(f"built the CVODES integrators ({gear.system.name}) in {seconds:.1f} s")
    note = fresh_note()  # no C compiler, or compiling failed: once per process
    if note:
        progress.stage(note)
    return seconds


def case_metrics(scenario: Scenario, result, parameters, study_name: str, kind: str, gear=None) -> dict:
    """metrics.json content for one simulated case (docs/study_format.md keys plus extras)."""
    return case_metrics_batch(scenario, [result], [parameters], study_name, kind, [gear])[0]


def case_metrics_batch(scenario: Scenario, results: list, parameters: list, study_name: str, kind: str,
                       gears: list) -> list[dict]:
    """`case_metrics` of K cases run on this scenario's grid, windows and settling rule (each its own
    result, AircraftParameters and GearModel — one System for all, or None for all): every
    record-wide metric one NumPy pass for the K records (models.metrics.RecordStack), so a sweep's
    batch costs a fraction of K single cases and gives their numbers. The runway description is
    the scenario's (a caller batches cases on one runway)."""
    stack = M.RecordStack(results)
    windows = (M.window_metrics_stack(stack, scenario.windows, scenario.event_starts(), scenario.settling["signal"],
                                      scenario.settling["band"]) if scenario.windows else [None] * len(results))
    records = M.record_metrics_stack(stack)
    comforts = comfort_summaries(stack)
    verdicts = [None] * len(results)
    if gears[0] is not None:
        gear = gears[0]
        if any(g is None or g.system is not gear.system or g.sampled is not None for g in gears[1:]):
            raise ValueError("case_metrics_batch: the cases of a batch share one System and no sampled law")
        verdicts = S.assess_stack(gear.system, [g.parameters for g in gears], stack, parameters, gear.sampled)
    runway = scenario.runway.describe()
    out = []
    for k, (result, params, gear) in enumerate(zip(results, parameters, gears)):
        case = {"study": study_name, "kind": kind}
        if windows[k] is not None:
            case["windows"] = windows[k]
        case.update(records[k])
        case["comfort"] = comforts[k]
        static = params.static_state()
        case["static"] = {name: dict(zip(M.GEARS, v)) for name, v in static.items()}
        case["modes"] = modal_analysis(params)
        case["runway"] = runway if k == 0 else copy.deepcopy(runway)
        if gear is not None:
            case["gear"] = gear.description
            case["stability"] = verdicts[k]
            if gear.sampled is not None:
                case["controller"] = controller_record(gear, result)
        case["solver"] = dict(result.solver)
        out.append(case)
    return out


def controller_record(gear, result) -> dict:
    """metrics.json `controller` of a sampled law's run (docs/study_format.md): the law's own
    record() when it has one (the MPC's solve times, slack-active steps, failed solves), else its
    type and interval with the wall time of its calls as the simulator measured them."""
    law = gear.sampled
    own = law.record() if hasattr(law, "record") else {}
    return {"type": gear.description.get("type"), "control_interval": float(law.control_dt),
            "solve_ms": dict(result.solver.get("law_call_ms") or {}), "slack_active_steps": 0, "failed_solves": 0,
            **own}


def case_settings(scenario_or_data, gear=None, aircraft: dict | None = None) -> dict:
    """The resolved settings a case ran with: its gear as built, its aircraft section, its runway
    and simulation sections (from a Scenario, or from a study's resolved data)."""
    if isinstance(scenario_or_data, Scenario):
        runway, simulation = scenario_or_data.runway_data, scenario_or_data.simulation
    else:
        runway, simulation = scenario_or_data["runway"], scenario_or_data["simulation"]
        aircraft = aircraft if aircraft is not None else scenario_or_data.get("aircraft")
    out = {"runway": runway, "simulation": simulation}
    if aircraft is not None:
        out["aircraft"] = aircraft
    if gear is not None:
        out["gear"] = gear.description
    return out


SPREAD_KEYS = ("bounce_acc", "bounce", "pitch_acc", "roll_acc", "strut_mean")


def seed_spread(scenario: Scenario, gear, progress, parameters=None) -> dict:
    """RMS metrics over `variability.seeds` seeds (the scenario's seed first), same simulator, for
    its gear mapping and each of `variability.mappings`; each seed with its lift-off and stability
    verdict (models.stability; `parameters`: the case's aircraft, default the scenario's)."""
    parameters = parameters or scenario.parameters
    var = scenario.variability
    first = scenario.runway_data["seed"]
    seeds = list(range(first, first + var["seeds"]))
    own_mapping = scenario.runway_data["mapping"]
    mappings = [own_mapping] + [m for m in var["mappings"] if m != own_mapping]
    start = time.perf_counter()
    tasks = [(mapping, seed) for mapping in mappings for seed in seeds]
    bar = progress.counter(len(tasks), "seeds" if len(mappings) == 1 else f"seeds × {len(mappings)} mappings")
    rows = ordered_map(seed_row, (scenario, gear, parameters, var["integrator"]), tasks, bar)
    by_mapping = {}
    for mapping in mappings:
        mine = [row for (m, _), row in zip(tasks, rows) if m == mapping]
        by_mapping[mapping] = {"per_seed": mine, "summary": _summary(mine, SPREAD_KEYS),
                               "lift_off_seeds": sum(r["lift_off"] for r in mine),
                               "unstable_seeds": sum(not r["stable"] for r in mine)}
    own = by_mapping[own_mapping]
    return {"seeds": seeds, "integrator": integrator_for(gear, var["integrator"]), "mapping": own_mapping,
            "per_seed": own["per_seed"], "summary": own["summary"], "mappings": by_mapping,
            "wall_s": time.perf_counter() - start}


def seed_row(context, task) -> dict:
    """One seed of seed_spread (a task of activegear.parallel): its RMS values, lift-off and verdict."""
    scenario, gear, parameters, integrator = context
    mapping, seed = task
    runway = scenario.rebuild_runway(seed=seed, mapping=mapping)
    result = run_case(scenario, gear, runway, integrator)
    rec = M.record_metrics(result)
    verdict = assess(gear.system, gear.parameters, result, parameters, gear.sampled)
    return {"seed": seed, **{k: rec["rms"][k] for k in SPREAD_KEYS[:-1]},
            "strut_mean": float(np.mean(list(rec["rms"]["strut"].values()))),
            "lift_off": any(rec["lift_off"].values()), "stable": verdict["stable"], "reasons": verdict["reasons"]}


def paper_reproduction(scenario: Scenario, metrics: dict, result, column: str = "passive",
                       parameters=None) -> dict | None:
    """Table 4 or Table 6 (the given column) beside this case, when the scenario is the paper's and,
    given `parameters`, the aircraft is the paper's too (paper_case)."""
    if parameters is not None and not (paper_case(scenario, parameters) or {}).get("paper_case"):
        return None
    if scenario.is_paper_bumps():
        out = {"kind": "table4", "table": f"Table 4 ({column})", "column": column,
               "rows": table4_comparison(metrics["windows"], column)}
        if column == "passive":
            out["strut_travel"] = strut_travel_evidence(result, scenario.windows)
        return out
    if scenario.is_paper_random():
        return {"kind": "table6", "table": f"Table 6 ({column})", "column": column,
                "rows": table6_comparison(metrics["rms"], column),
                "sigma_m": scenario.runway.describe().get("sigma_m"),
                "mapping": scenario.runway_data["mapping"], "seed": scenario.runway_data["seed"]}
    return None


def contact_outcome(case_metrics_by_name: dict, require_contact: bool, progress) -> int:
    """Warn about tyre lift-off (the linear model cannot represent it); exit code 1 if the study
    requires contact and any case lost it, else 0. Everything is written before this is called."""
    lost = {name: [g for g, v in m["lift_off"].items() if v] for name, m in case_metrics_by_name.items()}
    lost = {name: gears for name, gears in lost.items() if gears}
    for name, gears in lost.items():
        where = f"{name}: " if name else ""
        progress.stage(f"warning: {where}tyre lift-off on {', '.join(gears)} (total tyre force <= 0): "
                       "the linear model does not represent it")
    if lost and require_contact:
        where = "; ".join(f"{name or 'the case'}: {', '.join(gears)}" for name, gears in lost.items())
        progress.always(f"error: tyre lift-off with simulation.require_contact set ({where})")
        return 1
    return 0
