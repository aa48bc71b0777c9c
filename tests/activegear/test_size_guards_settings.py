"""Sizes bounded at validation by arithmetic on the settings (issue 21, item 3): each absurd value
is one line naming its key and the bound, exit 2, before anything of its size is built (a sweep's
linspace of n = 1e9 used to be materialised before the max_cases guard; random starts and Dask
workers had no bound; an optimisation speed of 1e9 m/s was blamed on runway.speed at run time)."""
from __future__ import annotations

import tracemalloc
from pathlib import Path

import pytest
import yaml

from activegear.loader import load_study
from activegear.schema import StudyError
from tests.activegear.test_size_guards import one_error

SWEEP = """kind: sweep
base: {kind: simulate, runway: {type: bumps, bumps: [{position: 5, length: 2, height: 0.01}]}, simulation: {duration: 0.5}}
sweep:
  axes: [{key: aircraft.overrides.ks2, linspace: [3.0e5, 5.0e5, 3]}]
"""
GAINS = """kind: optimize_gains
gear: {type: skyhook, c_sky: 1.0e4}
runway: {type: paper_bumps, speed: 55.5}
simulation: {duration: 10.0}
optimize: {objective: {a_w_z: 1.0}}
"""
PID = """kind: optimize_pid
gear: {type: pid, gains: zn_paper, actuator: {valve_sign: -1}}
runway: {type: paper_bumps, bumps: [{gear: right, height: 0.03, start: 0.2, duration: 0.8}]}
simulation: {duration: 3.0}
windows: {right: [0.0, 3.0]}
"""

DESIGN = """kind: optimize_design
gear: {type: passive}
runway: {type: paper_bumps, speed: 55.5}
simulation: {duration: 10.0}
optimize: {objective: {a_v: 1.0}, bounds: {ks_main: [2.5e5, 1.6e6]}}
"""
SOBOL = """kind: sensitivity
runway: {type: bumps, bumps: [{position: 5, length: 2, height: 0.01}]}
simulation: {duration: 1.0}
sensitivity: {method: sobol, parameters: [cs2], metrics: [a_w_z], samples: 8}
"""
FEEDBACK = """kind: simulate
gear: {type: state_feedback, K: [[0, 0, 0, 0, 0, 0, 1.0e300, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0, 5.0e4, 0, 0, 0, 0, 0],
                                 [0, 0, 0, 0, 0, 0, 5.0e4, 0, 0, 0, 0, 0]]}
runway: {type: bumps, bumps: [{position: 5, length: 2, height: 0.01}]}
simulation: {duration: 1.0}
"""

# id -> (study text, --set arguments, the key the one line names, a fragment of its message)
CASES = {
    "sweep_linspace_1e9": (SWEEP, ["sweep.axes=[{key: aircraft.overrides.ks2, linspace: [3.0e5, 5.0e5, 1000000000]}]"],
                           "sweep.max_cases", "1000000000 cases, more than max_cases"),
    "sweep_logspace_1e9": (SWEEP, ["sweep.axes=[{key: aircraft.overrides.ks2, logspace: [3.0e5, 5.0e5, 1000000000]}]"],
                           "sweep.max_cases", "1000000000 cases"),
    "sweep_workers_1e5": (SWEEP, ["sweep.executor=dask", "sweep.workers=100000"], "sweep.workers", "must be <= 256"),
    "refine_steps_1e9": (SWEEP, ["refine.extend.max_steps=1000000000"], "refine.extend.max_steps", "must be <= 20"),
    "random_starts_1e9": (GAINS, ["optimize.random_starts=1000000000"], "optimize.random_starts", "must be <= 64"),
    "max_iter_1e9": (GAINS, ["optimize.max_iter=1000000000"], "optimize.max_iter", "must be <= 10000"),
    "speeds_1e9": (GAINS, ["optimize.speeds=[1e9]"], "optimize.speeds[0]", "<= 150 m/s"),
    "pid_max_iter_1e9": (PID, ["optimize.max_iter=1000000000"], "optimize.max_iter", "must be <= 10000"),
    # item 6: the ranges of aircraft.overrides apply to bounds and to the laws' own magnitudes
    "design_bound_1e300": (DESIGN, ["optimize.bounds={ks_main: [2.5e5, 1.0e300]}"], "optimize.bounds.ks_main",
                           "upper bound: stiffness must lie within [1000, 1e+10] N/m"),
    "sensitivity_bound_1e300": (SOBOL, ["sensitivity.bounds={cs2: [1.0e5, 1.0e300]}"], "sensitivity.bounds.cs2",
                                "upper bound: damping must lie within [0, 1e+09]"),
    "c_sky_1e300": (GAINS, ["gear.c_sky=1e300"], "gear.c_sky", "<= 1e+09 N·s/m"),
    "K_1e300": (FEEDBACK, [], "gear.K[0][6]", "<= 1e+10 N per state unit"),
}


@pytest.mark.parametrize("case", CASES)
def test_refused_at_validation_naming_the_key_and_the_bound(tmp_path, case):
    text, sets, key, fragment = CASES[case]
    if "dask" in " ".join(sets):
        pytest.importorskip("distributed")
    tracemalloc.start()
    try:
        line = one_error(tmp_path, text, sets)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert f": {key}: " in line and fragment in line, line
    assert peak < 50e6, peak  # nothing of the absurd size was built (1e9 floats would be 8 GB)


def test_the_bounds_leave_the_shipped_values_alone(tmp_path):
    for text in (SWEEP, GAINS, PID, DESIGN, SOBOL):
        path = tmp_path / "ok.yaml"
        path.write_text(text)
        load_study(path, [])


# issue 21's "must show": any shipped study with any one size key set absurd is refused at validation
# (exit 2, one line naming the key), with nothing of that size built. A key a study's kind does not
# have is skipped (its error is "unknown key"); a size key it has must never pass.
SIZE_KEYS = {"simulation.duration": "1e9", "simulation.output_dt": "1e-9", "variability.seeds": "1000000000",
             "optimize.random_starts": "1000000000", "optimize.max_iter": "1000000000",
             "sensitivity.samples": "1099511627776", "sweep.workers": "100000",
             "optimal_control.control_interval": "1e-9", "bound.control_interval": "1e-9"}
SHIPPED = sorted((Path(__file__).resolve().parents[2] / "studies").glob("*.yaml"))


# The MPC studies build their laws once per size key (1–2 s a load): 7–18 s each, so slow.
@pytest.mark.parametrize("study", [pytest.param(p, marks=pytest.mark.slow) if p.stem.startswith("mpc_") else p
                                   for p in SHIPPED], ids=[p.stem for p in SHIPPED])
def test_every_size_key_of_every_shipped_study_is_bounded(study):
    data = yaml.safe_load(study.read_text())
    tried = 0
    for key, value in SIZE_KEYS.items():
        if key == "sensitivity.samples" and (data.get("sensitivity") or {}).get("method", "local") == "local":
            continue  # the local method takes no samples
        if key == "optimal_control.control_interval" and not (data.get("optimal_control") or {}).get("enabled"):
            continue
        tracemalloc.start()
        try:
            with pytest.raises(StudyError) as info:
                load_study(study, [f"{key}={value}"])
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        text = " | ".join(info.value.lines)
        if "unknown key" in text or "belongs in the base study" in text:  # not this kind's key
            continue
        tried += 1
        assert any(f"{key}: " in line for line in info.value.lines), (key, text)  # names the key (or a scenario's)
        assert peak < 50e6, (key, peak)
    assert tried >= 1
