"""A validated study (`Study`) and the common sections of every study file: their schema and the
checks across them (names, simulation grid, windows, variability, the fixed path's step and cost)
that `activegear.loader` runs on every file. Nothing is read or written here.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from activegear.models.comfort import MIN_SAMPLE_RATE
from activegear.models.metrics import PAPER_WINDOWS
from activegear.models.parameters import ParameterError, load_parameters, PRESETS
from activegear.models.plant import modal_analysis
from activegear.models.simulation import INTEGRATORS, DEFAULT_MAX_STEP, MAX_TOTAL_STEPS, TimeGrid, substeps

from .gear import check_control_interval, check_preview, time_constants
from .runways import MAX_HARMONIC_EVALUATIONS, RANDOM_MAPPINGS, RUNWAY
from .scenario import Scenario
from .schema import (Checker, Choice, Flag, Free, Integer, ListOf, MapOf, Number, Pair, Section, StudyError,
                     Text, apply_set, parse_set, read_yaml)

SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
MAX_NAME_LENGTH = 100  # a name is a folder name (runs/<name>); file systems allow 255 bytes

# Size limits, checked at validation before anything is allocated, so that no study can exhaust
# the memory of the machine it runs on (measured on 24 GiB with 2 cores; each limit keeps one run
# within a few GB and a few minutes):
# - output samples of one record: every sample costs at most BYTES_PER_SAMPLE while the record is
#   built (the widest system, the PID loop: 39 columns, 21 states, 24 cubic coefficients and 6
#   input rates, 8 bytes each), so 2.5e6 samples (2500 s at the default 1 ms) are 1.8 GB of record;
#   metrics, CSV and figures then hold a few copies of single columns.
BYTES_PER_SAMPLE = 8 * 90
MAX_SAMPLES = 2_500_000
# - records held at once (compare keeps every case of every scenario for its report): the same
#   budget, MAX_SAMPLES samples in all.
# - bumps: each bump is evaluated at every input sample of every gear it meets.
MAX_BUMP_EVALUATIONS = 1e9
# - fixed path: MAX_TOTAL_STEPS RK4 steps in one run (models.simulation), and a step that resolves
#   the fastest pole: classic RK4 is stable for |hλ| up to 2.785 on the negative real axis and
#   2.83 on the imaginary one; RK4_STABLE keeps a margin below both.
RK4_STABLE = 2.5
# - simulated samples of one run in all (the main runs, every seed rerun and every servo-gain sweep
#   point): 1e8 samples is ≈ 10 min on the fixed path (a 10-s record at 1 ms is 1e4 samples in
#   ≈ 30–60 ms with its inputs and metrics), e.g. 1000 seeds × 3 mappings of a 30-s record.
MAX_SIMULATED_SAMPLES = 1e8
# A window needs two samples for a peak-to-peak and a settling time.
MIN_WINDOW_SAMPLES = 2

SETTLING_DEFAULTS = {"signal": "bounce_acc", "band": 0.02}
VARIABILITY_INTEGRATOR = "auto"

COMMON_FIELDS = {
    "name": Text(None),
    "kind": Text(),
    "description": Text(""),
    "aircraft": Section(fields={"preset": Choice("fokker_paper", options=tuple(PRESETS)), "overrides": Free({})}),
    "runway": RUNWAY,
    "simulation": Section(fields={
        "duration": Number(10.0, gt=0, unit="s"),
        "output_dt": Number(0.001, gt=0, unit="s"),
        "integrator": Choice("auto", options=INTEGRATORS, doc="auto: exact for a linear loop, else fixed"),
        "max_step": Number(DEFAULT_MAX_STEP, gt=0, le=0.001, unit="s", doc="fixed path: largest RK4 step"),
        "jit": Flag(True, doc="fixed path: JIT-compile the RK4 block when a C compiler is present"),
        "require_contact": Flag(False, doc="exit 1 (after writing everything) if any tyre lifts off"),
    }),
    "windows": MapOf({}, item=Pair()),
    # settling and variability.integrator act only with windows and seeds: their defaults are filled
    # in then (SETTLING_DEFAULTS, VARIABILITY_INTEGRATOR), and giving them otherwise is an error.
    "settling": Section(fields={
        "signal": Choice(None, options=("bounce_acc", "bounce", "pitch_acc", "roll_acc"),
                         doc="default bounce_acc; needs windows"),
        "band": Number(None, gt=0, le=1, doc="fraction of the window's peak-to-peak; default 0.02; needs windows"),
    }),
    "variability": Section(fields={
        "seeds": Integer(0, ge=0, doc="random runways: extra seeds to rerun for the spread of the RMS"),
        "integrator": Choice(None, options=INTEGRATORS, doc="default auto; needs seeds"),
        "mappings": ListOf([], item=Choice(options=RANDOM_MAPPINGS),
                           doc="also rerun the seeds with these gear mappings, for comparison"),
    }),
    "activegear_version": Text(None, doc="written by `run` into the resolved study.yaml, so that it can be "
                                         "run again; replaced by the running version"),
}


@dataclass
class Study:
    """A validated study: `data` is the resolved dictionary (every default filled in)."""

    path: Path
    data: dict
    kind: object
    parameters: object
    runway: object
    grid: TimeGrid
    built: dict = field(default_factory=dict)  # what the kind built while checking (e.g. gear models)
    changes: object = None  # activegear.changes.StudyChanges: what this run changes (the loader's)

    @property
    def name(self) -> str:
        return self.data["name"]

    def scenario(self) -> Scenario:
        """The study's own runway and simulation settings as a Scenario."""
        d = self.data
        return Scenario(name="main", runway_data=d["runway"], runway=self.runway, grid=self.grid,
                        simulation=d["simulation"], windows=d["windows"], settling=d["settling"],
                        variability=d["variability"], parameters=self.parameters, base_dir=self.path.parent,
                        source=str(self.path))


def check_name(name: str, checker: Checker, key: str = "name") -> None:
    """A study name is the default output folder runs/<name>: a plain, short folder name."""
    if len(name) > MAX_NAME_LENGTH:
        checker.error(key, f"must be at most {MAX_NAME_LENGTH} characters (it names the output folder "
                           f"runs/<name>), got {len(name)}")
    elif not SAFE_NAME.fullmatch(name):
        checker.error(key, f"must be a plain folder name (letters, digits, '_', '-', '.'; "
                           f"the default output is runs/<name>), got {name!r}")


def _error_once(checker: Checker, key: str, message: str) -> None:
    """An error that two passes can find (the loader and a kind's own scenario checks): once."""
    if key not in checker.failed_keys:
        checker.error(key, message)


def check_after_prepare(data: dict, built: dict, grid, runway, parameters, own_runways: bool,
                        checker: Checker) -> None:
    """Cross-section checks that need the kind's scenarios and cases: settling needs windows,
    variability.integrator needs seeds, the cost of each runway's input, the fixed path's steps and
    their stability on every aircraft, and the memory of the records a compare study holds."""
    scenarios = []  # (key prefix, runway section, grid, simulation, variability)
    if grid is not None and not own_runways:
        scenarios.append(("", data["runway"], grid, data["simulation"], data["variability"]))
    names = [entry.get("name") for entry in data.get("scenarios") or []] if own_runways else []
    for scenario in built.get("scenarios", []) if own_runways else []:
        prefix = f"scenarios[{names.index(scenario.name)}]." if scenario.name in names else ""
        scenarios.append((prefix, scenario.runway_data, scenario.grid, scenario.simulation, scenario.variability))

    has_windows = bool(data["windows"]) or any(s.windows for s in built.get("scenarios", []))
    given = [k for k, v in data["settling"].items() if v is not None]
    if has_windows:
        data["settling"].update({k: v for k, v in SETTLING_DEFAULTS.items() if data["settling"][k] is None})
    elif given:
        checker.error(f"settling.{given[0]}", "has no effect: the study has no windows (the settling time is "
                                              "measured per window; add windows: {name: [start, end]})")
    if own_runways and data["variability"]["integrator"] is not None \
            and not any(v["seeds"] for _, _, _, _, v in scenarios):
        checker.error("variability.integrator", "has no effect: no scenario has variability.seeds > 0")

    aircraft = [("aircraft", parameters)] + [(f"cases[{i}].aircraft", case[1]) for i, case in
                                             enumerate(built.get("cases", []))]
    gears = [("gear", data["gear"])] if "gear" in data else \
        [(f"cases[{i}].gear", case["gear"]) for i, case in enumerate(data.get("cases", []))]
    models = [("gear", built["gear"])] if built.get("gear") is not None else \
        [(f"cases[{i}].gear", case[2]) for i, case in enumerate(built.get("cases", [])) if case[2] is not None]
    linear = all(exact_refusal(model, key) is None for key, model in models)
    for prefix, _, _, simulation, variability in scenarios:
        check_exact(models, simulation["integrator"], checker, f"{prefix}simulation.integrator")
        if variability["seeds"]:
            check_exact(models, variability["integrator"], checker, f"{prefix}variability.integrator")
    sweep = data.get("servo_gain_sweep") or {}
    if sweep.get("enabled"):
        swept = [(f"cases[{i}].gear", case[2]) for i, case in enumerate(built.get("cases", []))
                 if case[0] == sweep.get("case") and case[2] is not None]
        check_exact(swept, sweep.get("integrator"), checker, "servo_gain_sweep.integrator")
    held = 0
    for prefix, section, scenario_grid, simulation, variability in scenarios:
        if section is None or scenario_grid is None or checker.failed(f"{prefix}runway"):
            continue
        check_input_cost(section, scenario_grid, checker, f"{prefix}runway")
        for key, gear_section in gears:  # a sampled law's interval against this grid
            if not checker.failed(key):
                check_control_interval(gear_section, scenario_grid, checker, key)
                check_preview(gear_section, section, checker, key, prefix)
        if uses_fixed_path(data, simulation, variability, linear):
            check_fixed_path(simulation, scenario_grid, aircraft, gears, checker, f"{prefix}simulation")
        held += (scenario_grid.n_intervals + 1) * max(1, len(built.get("cases", [])))
    simulated, biggest = 0.0, ("", 0.0)
    n_cases = max(1, len(built.get("cases", [])))
    sweep = data.get("servo_gain_sweep") or {}
    sweep_points = (len(sweep.get("factors") or []) * len(sweep.get("valve_signs") or []) *
                    len(sweep.get("couplings") or [])) if sweep.get("enabled") else 0
    for prefix, section, scenario_grid, simulation, variability in scenarios:
        if scenario_grid is None:
            continue
        samples = scenario_grid.n_intervals + 1.0
        mappings = 1 + len([m for m in variability["mappings"] or [] if m != (section or {}).get("mapping")])
        parts = {f"{prefix}variability.seeds": n_cases * variability["seeds"] * mappings * samples,
                 "servo_gain_sweep.factors": sweep_points * samples}
        simulated += n_cases * samples + sum(parts.values())
        key, work = max(parts.items(), key=lambda item: item[1])
        if work > biggest[1]:
            biggest = (key, work)
    if simulated > MAX_SIMULATED_SAMPLES:
        key = biggest[0] if biggest[1] > 0 else "simulation.duration"
        checker.error(key, f"the run would simulate {simulated:.3g} output samples in all (cases, seed reruns and "
                           f"sweep points); the limit is {MAX_SIMULATED_SAMPLES:.3g}")
    if "cases" in built and held > MAX_SAMPLES:
        where = "cases" if len(built["cases"]) > 1 else "scenarios"
        checker.error(where, f"{len(built['cases'])} case(s) on {len(scenarios)} scenario(s) hold {held:.3g} output "
                               f"samples at once ({held * BYTES_PER_SAMPLE / 1e9:.3g} GB); the limit is "
                               f"{MAX_SAMPLES:.3g} samples ({MAX_SAMPLES * BYTES_PER_SAMPLE / 1e9:.2g} GB)")


def exact_refusal(model, key: str = "gear") -> str | None:
    """Why the exact path cannot run this GearModel (a sentence naming its key), or None: it needs
    a continuous linear loop (GearModel.linear, no sampled law)."""
    if model.sampled is not None:
        if model.law.defaults().get("control_interval") is None:  # sampled only because an interval was given
            return f"{key}.control_interval makes the {model.description.get('type')} law sampled"
        return f"{key}.type {model.law.name} is a sampled law (it acts at a control interval)"
    if not model.linear:
        law = model.law
        return (f"{key}.type {law.name} is not linear"
                + (" with these options (they add a saturation, e.g. a force limit)" if law.linear else ""))
    return None


def check_exact(models: list, integrator: str | None, checker: Checker, key: str) -> None:
    """`exact` needs a linear loop on every gear model it runs (models: [(key, GearModel)])."""
    if integrator != "exact":
        return
    for where, model in models:
        reason = exact_refusal(model, where)
        if reason is not None:
            _error_once(checker, key, f"exact needs a linear loop; {reason}; use auto, fixed or cvodes")
            return


def uses_fixed_path(data: dict, simulation: dict, variability: dict, linear: bool = False) -> bool:
    """Whether a run of this study uses the fixed RK4 path on this scenario: as its integrator (or
    `auto` when a gear is not linear: `linear` says whether all are), for its seeds, or for what its
    kind runs on it (compare's sweep, zn_tune's check, optimize_pid's NLP)."""
    fixed = ("fixed",) if linear else ("fixed", "auto")
    if simulation["integrator"] in fixed:
        return True
    if variability["seeds"] and (variability["integrator"] or VARIABILITY_INTEGRATOR) in fixed:
        return True
    kind = data["kind"]
    if kind == "optimize_pid":
        return True
    if kind == "zn_tune" and data.get("zn_tune", {}).get("check_by_simulation"):
        return True
    sweep = data.get("servo_gain_sweep") or {}
    return kind == "compare" and bool(sweep.get("enabled")) and sweep.get("integrator") in ("fixed", "auto")


def check_fixed_path(simulation: dict, grid: TimeGrid, aircraft: list, gears: list, checker: Checker,
                     key: str = "simulation") -> None:
    """The fixed path's size (MAX_TOTAL_STEPS RK4 steps) and stability: its step h must keep
    h·|λ| ≤ RK4_STABLE for the fastest pole of every aircraft (the passive modes) and of the
    controller's own filters (1/τ_d, 1/τ_v). Beyond it RK4 diverges; CVODES (implicit) does not."""
    max_step = simulation["max_step"]
    steps = grid.n_intervals * math.ceil(min(grid.output_dt / max_step, 1e300) - 1e-9)  # as substeps(), in floats
    if steps > MAX_TOTAL_STEPS:
        checker.error(f"{key}.max_step", f"{max_step:g} s over {grid.duration:g} s gives {steps:.3g} RK4 steps on "
                                         f"the fixed path; the limit is {MAX_TOTAL_STEPS:.3g}")
        return
    n_sub = substeps(grid.output_dt, max_step)

    h = grid.output_dt / n_sub
    fastest, source = 0.0, ""
    for where, params in aircraft:
        if params is None:
            continue
        try:
            with np.errstate(all="ignore"):
                rates = [math.hypot(*mode["eigenvalue"]) for mode in modal_analysis(params)]
        except np.linalg.LinAlgError:
            rates = [math.inf]
        rate = max(rates) if all(math.isfinite(r) for r in rates) else math.inf
        if not math.isfinite(rate):
            checker.error(f"{where}.overrides", "the aircraft's modal analysis is not finite (check the overrides)")
            return
        if rate > fastest:
            fastest, source = rate, f"the fastest mode of {where}"
    for where, gear in gears:  # every time constant the gear's law declares (filters, valve lags)
        for name, tau in time_constants(gear, where):
            if 1.0 / tau > fastest:
                fastest, source = 1.0 / tau, f"{name} = {tau:g} s"
    if h * fastest > RK4_STABLE:
        checker.error(f"{key}.max_step", f"the fixed path's RK4 step {h:.3g} s is unstable for {source} "
                                         f"(|λ| = {fastest:.3g} 1/s needs a step <= {RK4_STABLE / fastest:.3g} s); "
                                         f"lower max_step or use integrator cvodes (or exact, for a linear loop)")


def check_input_cost(section: dict, grid: TimeGrid, checker: Checker, key: str = "runway") -> None:
    """The work of evaluating the runway at every input sample (3 per output interval and gear):
    ISO 8608 harmonics × samples, bumps × samples."""
    samples = 3 * grid.n_intervals + 1
    dt = grid.output_dt
    if section["type"] == "iso8608":
        reads = {"same": 1, "delayed": 2, "independent": 3}[section["mapping"]]
        work = float(reads) * samples * section["n_harmonics"]
        if work > MAX_HARMONIC_EVALUATIONS:
            checker.error(f"{key}.n_harmonics", f"{section['n_harmonics']} harmonics at {samples:.3g} input samples "
                                                f"({reads} track read(s)) is {work:.3g} evaluations; the limit is "
                                                f"{MAX_HARMONIC_EVALUATIONS:.3g} (fewer harmonics, or a coarser "
                                                f"simulation.output_dt or shorter duration)")
        # The inputs are sampled three times an output interval, V·Δt/3 apart: shorter waves alias.
        nyquist = 3.0 / (2.0 * section["speed"] * dt)
        if section["band"][1] > nyquist:
            checker.error(f"{key}.band", f"reaches {section['band'][1]:g} cycle/m, above the {nyquist:.3g} cycle/m "
                                         f"the input samples resolve at {section['speed']:g} m/s and output_dt "
                                         f"{dt:g} s (they would alias); lower the band or output_dt")
    elif section["type"] in ("bumps", "paper_bumps"):
        work = 3.0 * samples * len(section["bumps"])
        if work > MAX_BUMP_EVALUATIONS:
            checker.error(f"{key}.bumps", f"{len(section['bumps'])} bumps at {samples:.3g} input samples is "
                                          f"{work:.3g} evaluations; the limit is {MAX_BUMP_EVALUATIONS:.3g}")
            return
        for i, bump in enumerate(section["bumps"]):  # a bump between two samples would be missed
            lasts = bump["duration"] if section["type"] == "paper_bumps" else bump["length"] / section["speed"]
            if lasts < dt:
                name = "duration" if section["type"] == "paper_bumps" else "length"
                checker.error(f"{key}.bumps[{i}].{name}", f"the bump lasts {lasts:.3g} s, less than one output "
                                                          f"interval ({dt:g} s): the inputs (four samples an "
                                                          f"interval) would miss it; lower simulation.output_dt")


def build_parameters(section: dict, checker: Checker, key: str = "aircraft"):
    try:
        return load_parameters(section["preset"], section["overrides"], key=key)
    except ParameterError as exc:
        for line in exc.lines:
            dotted, message = line.split(": ", 1)
            checker.error(dotted, message)
        return None


def check_simulation(section: dict, checker: Checker, key: str = "simulation"):
    """The output grid, refused beyond MAX_SAMPLES samples before anything is allocated."""
    duration, output_dt = section["duration"], section["output_dt"]
    if output_dt > duration:
        checker.error(f"{key}.output_dt", f"must be <= {key}.duration ({duration:g} s), got {output_dt:g}")
        return None
    n = duration / output_dt
    if not n + 1 <= MAX_SAMPLES:
        blame = "output_dt" if output_dt < COMMON_FIELDS["simulation"].fields["output_dt"].default else "duration"
        checker.error(f"{key}.{blame}", f"{section[blame]:g} s gives {n + 1:.3g} output samples ({duration:g} s at "
                                        f"{output_dt:g} s, ≈ {(n + 1) * BYTES_PER_SAMPLE / 1e9:.3g} GB of record); "
                                        f"the limit is {MAX_SAMPLES:.3g} samples "
                                        f"({MAX_SAMPLES * BYTES_PER_SAMPLE / 1e9:.2g} GB)")
        return None
    if abs(n - round(n)) > 1e-9 * max(1.0, n):
        checker.error(f"{key}.output_dt", f"must divide {key}.duration ({duration:g} s) into whole "
                                              f"samples, got {output_dt:g}")
        return None
    if output_dt > 1.0 / MIN_SAMPLE_RATE + 1e-15:
        checker.error(f"{key}.output_dt", f"must be <= {1.0 / MIN_SAMPLE_RATE:g} s: every case's ISO 2631 comfort "
                                          f"filters need at least {MIN_SAMPLE_RATE:g} Hz sampling, got {output_dt:g}")
        return None
    return TimeGrid(duration, output_dt)


def check_windows(data: dict, grid: TimeGrid, checker: Checker, key: str = "windows") -> None:
    """Default the paper's windows on the paper bumps; every window inside the record and holding
    at least MIN_WINDOW_SAMPLES output samples (as SimulationResult.window selects them: t in
    [start, end), the last window by end time closed)."""
    if not data["windows"] and data["runway"]["type"] == "paper_bumps" and grid.duration >= 10.0 - 1e-12:
        data["windows"] = {name: list(span) for name, span in PAPER_WINDOWS.items()}
    spans = [span for span in data["windows"].values() if span]
    last_end = max((end for _, end in spans), default=None)
    dt, tol = grid.output_dt, 1e-9
    for name, span in data["windows"].items():
        if not span:
            continue
        if span[0] < 0 or span[1] > grid.duration + 1e-9:
            checker.error(f"{key}.{name}", f"must lie within [0, {grid.duration:g}] s, got {span}")
            continue
        first = max(0, math.ceil((span[0] - tol) / dt))
        last = math.floor((span[1] + tol) / dt) if span[1] == last_end else math.ceil((span[1] - tol) / dt) - 1
        count = min(last, grid.n_intervals) - first + 1
        if count < MIN_WINDOW_SAMPLES:
            checker.error(f"{key}.{name}", f"holds {max(count, 0)} output sample(s) at simulation.output_dt "
                                           f"{dt:g} s; a window needs at least {MIN_WINDOW_SAMPLES} (widen it or "
                                           f"refine output_dt)")


def check_variability(var: dict, runway: dict, checker: Checker, key: str = "variability") -> None:
    """Seeds only on random runways; mappings and the integrator act only with seeds. A scenario's
    section (key scenarios[i].variability) may inherit the top-level integrator: not an error there.
    Fills in the integrator's default (VARIABILITY_INTEGRATOR) when there are seeds."""
    if (var["seeds"] or var["mappings"]) and runway["type"] not in ("random", "iso8608"):
        _error_once(checker, f"{key}.seeds" if var["seeds"] else f"{key}.mappings",
                    f"only random and iso8608 runways have seeds and gear mappings (runway.type is {runway['type']!r})")
    if var["mappings"] and not var["seeds"]:
        _error_once(checker, f"{key}.mappings", "needs variability.seeds > 0")
    if var["integrator"] is not None and not var["seeds"] and not key.startswith("scenarios["):
        _error_once(checker, f"{key}.integrator", "has no effect without variability.seeds > 0 (it is the "
                                                  "integrator of the seed reruns)")
    if var["seeds"] and var["integrator"] is None:
        var["integrator"] = VARIABILITY_INTEGRATOR


__all__ = ["Study", "StudyError", "COMMON_FIELDS", "RUNWAY"]
