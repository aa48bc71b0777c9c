"""`zn_tune`: the Ziegler–Nichols ultimate-gain procedure run on the model, per gear (models.tuning),
the classic P, PI and PID rules beside the paper's Tables 2–3, a check of each finite Ku by
simulation, and a resimulation of the study's runway with the tuned gains.
"""
from __future__ import annotations

from pathlib import Path

from activegear.models.analysis import valve_oscillation
from activegear.models.controllers import GAIN_PRESETS, PidGains
from activegear.models.parameters import GEARS
from activegear.models.tuning import ZN_RULES, describing_gain, gear_loop, ultimate_gain, zn_gains

from .. import report
from ..results import CaseResult, StudyResult
from ..gear import GAIN_NAMES, GEAR, GearModel, build_gear
from ..scenario import build_stage, case_metrics, case_settings, run_case
from ..schema import Choice, Flag, ListOf, Number, Section
from ..study import Study
from .kind import Kind

TUNED_GEARS = ("nose", "main", "left", "right")
FIELDS = {
    "gear": GEAR,
    "zn_tune": Section(fields={
        "gears": ListOf(["nose", "main"], item=Choice(options=TUNED_GEARS), min_length=1,
                        doc="main = the left main gear, standing for both on a symmetric aircraft"),
        "amplitude": Number(1.0, gt=0, doc="valve amplitude of the describing function, valve units"),
        "k_max": Number(1e6, gt=0, doc="largest gain searched"),
        "rule": Choice("PID", options=tuple(ZN_RULES), doc="rule whose gains the resimulation uses"),
        "check_by_simulation": Flag(True, doc="simulate the P loop at 0.8 Ku and 1.25 Ku"),
    }),
}


def prepare(data: dict, parameters, checker) -> dict:
    if data["gear"]["type"] != "pid":
        checker.error("gear.type", f"zn_tune needs an active gear (type: pid) to tune; got {data['gear']['type']!r}")
        return {}
    gear = build_gear(data["gear"], parameters, checker)
    return {"gear": gear} if gear is not None else {}


def p_only(gear: GearModel, tuned_gear: str, kp: float) -> GearModel:
    """The study's gear with P-only control kp on one gear and no servo on the others."""
    named = {f"{k}_{g}": 0.0 for k in GAIN_NAMES for g in GEARS}
    named[f"kp_{tuned_gear}"] = kp
    named.update({f"servo_gain_{g}": 0.0 for g in GEARS if g != tuned_gear})
    return GearModel(gear.system, gear.system.parameter_vector(gear.parameters, named), gear.description)


def gear_ultimate_gain(parameters, gear: GearModel, tuned_gear: str, amplitude: float = 1.0,
                       k_max: float = 1e6):
    """Ku and Pu of one gear's P loop with the gear model's actuator (others passive)."""
    d = gear.description
    loop = gear_loop(parameters, tuned_gear, d["servo_gain"][tuned_gear], amplitude, d["valve_lag_s"],
                     d["valve_sign"], d["coupling"])
    return ultimate_gain(loop, k_max=k_max)


def simulation_check(study: Study, gear: GearModel, tuned_gear: str, ku: float, progress=None) -> dict:
    """P-only at 0.8 Ku and 1.25 Ku on the study's runway (fixed path): the valve's RMS over the last
    second against its peak — small below Ku, sustained (at the valve limit) above it
    (models.analysis.valve_oscillation)."""
    scenario = study.scenario()
    if progress is not None:
        build_stage(scenario, gear, progress, "fixed")
    out = {}
    for factor in (0.8, 1.25):
        result = run_case(scenario, p_only(gear, tuned_gear, factor * ku), integrator="fixed")
        out[f"{factor:g}Ku"] = {"kp": factor * ku, **valve_oscillation(result.t, result[f"valve_{tuned_gear}"])}
    return out


def run(study: Study, progress) -> StudyResult:
    gear = study.built["gear"]
    d = gear.description
    settings = study.data["zn_tune"]
    gears = list(dict.fromkeys(settings["gears"]))
    per_gear = {}
    for name in gears:
        g = "left" if name == "main" else name
        result = gear_ultimate_gain(study.parameters, gear, g, settings["amplitude"], settings["k_max"])
        entry = {"gear": g, "finite": result.finite, "ku": result.ku, "pu_s": result.pu, "omega_rad_s": result.omega,
                 "reason": result.reason, "describing_gain_n_per_unit": describing_gain(d["servo_gain"][g], settings["amplitude"]),
                 "rules": zn_gains(result)}
        if result.finite and settings["check_by_simulation"]:
            entry["simulation_check"] = simulation_check(study, gear, g, result.ku, progress)
        paper = GAIN_PRESETS["zn_paper"]["nose" if g == "nose" else "main"]
        entry["paper_pid"] = dict(zip(GAIN_NAMES, paper))
        per_gear[name] = entry
        progress.stage(f"{name}: " + (f"Ku = {result.ku:.4g}, Pu = {result.pu:.4g} s" if result.finite
                                      else f"no finite ultimate gain ({result.reason})"))

    # Resimulate with the rule's gains where a gear has them, the paper's gains where it has not.
    table, source = {}, {}
    paper_gains = PidGains.preset("zn_paper").as_table()
    for g in GEARS:
        key = g if g in per_gear else ("main" if g != "nose" and "main" in per_gear else None)
        rules = per_gear[key]["rules"] if key else {}
        table[g] = rules.get(settings["rule"], paper_gains[g])
        source[g] = "zn_model" if settings["rule"] in rules else "zn_paper"
    tuned = PidGains.from_table(table)
    vector = gear.system.parameter_vector(gear.parameters, {f"{k}_{g}": getattr(tuned, k)[i]
                                                            for i, g in enumerate(GEARS) for k in GAIN_NAMES})
    model = GearModel(gear.system, vector, {**d, "gains": tuned.as_table(), "gain_source": source})
    scenario = study.scenario()
    build_stage(scenario, model, progress)
    result = run_case(scenario, model)
    metrics = case_metrics(scenario, result, study.parameters, study.name, "zn_tune", model)
    metrics["zn_tune"] = {"method": "linearised loop: describing function of F = G l|l| at the valve amplitude, "
                                    "eigenvalue crossing of the P-only loop (models/tuning.py)",
                          "amplitude": settings["amplitude"], "rule": settings["rule"], "gears": per_gear,
                          "resimulated_gains": tuned.as_table(), "gain_source": source}
    case = CaseResult.of(result, metrics, case_settings(study.data, model), folder="")
    return StudyResult(study.data, "zn_tune", 0, metrics, {"main": case}, write)


def write(out: Path, result: StudyResult) -> None:
    report.write_zn_report(out, result.study, result.case, result.metrics)


KIND = Kind("zn_tune", FIELDS, prepare, run, "Ziegler–Nichols ultimate-gain tuning on the model")
