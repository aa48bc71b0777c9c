"""Sizes and magnitudes that the input sets (issue 8, items 19 and 20): refused at validation with
exit 2 and one line naming the key and the limit, before anything is allocated or compiled."""
from __future__ import annotations

import tracemalloc

import pytest

from activegear import runways as R
from activegear import study as S
from activegear.schema import StudyError
from activegear.loader import load_study

PID = "gear: {type: pid}\n"
RANDOM = "runway: {type: random, class: E, speed: 5.0}\n"
ISO = "runway: {type: iso8608, class: C, speed: 5.0}\n"

# id -> (study text, --set arguments, the key the one error line names, a fragment of its message)
CASES = {
    "output_dt_1e-9": ("kind: simulate\n", ["simulation.output_dt=1e-9"],
                       "simulation.output_dt", "output samples"),
    "duration_1e308": ("kind: simulate\n", ["simulation.duration=1e308"], "simulation.duration", "the limit is"),
    "duration_1e5_at_1ms": ("kind: simulate\n", ["simulation.duration=1e5"], "simulation.duration",
                            "1e+08 output samples"),
    "duration_and_output_dt_1e308": ("kind: simulate\n" + RANDOM,
                                     ["simulation.duration=1e308", "simulation.output_dt=1e308"],
                                     "simulation.output_dt", "at least 250 Hz sampling"),
    "duration_1e308_at_4ms": ("kind: simulate\n" + RANDOM,
                              ["simulation.duration=1e308", "simulation.output_dt=0.004"],
                              "simulation.duration", "output samples"),
    "random_spacing_1e-9": ("kind: simulate\n" + RANDOM, ["runway.spacing=1e-9"], "runway.spacing",
                            "profile points"),
    "random_speed_1e308": ("kind: simulate\n" + RANDOM, ["runway.speed=1e308"], "runway.speed", "<= 150 m/s"),
    "bumps_speed_1e308": ("kind: simulate\nrunway: {type: bumps, bumps: [{position: 5, length: 2, height: 0.01}]}\n",
                          ["runway.speed=1e308"], "runway.speed", "<= 150 m/s"),
    "iso_harmonics_1e9": ("kind: simulate\n" + ISO, ["runway.n_harmonics=1000000000"], "runway.n_harmonics",
                          "1e+09 harmonics; the limit is 20000"),
    "iso_harmonics_times_samples": ("kind: simulate\n" + ISO, ["runway.n_harmonics=20000",
                                                               "simulation.duration=2000", "simulation.output_dt=0.001"],
                                    "runway.n_harmonics", "evaluations; the limit is 1e+11"),
    "fixed_max_step_1e-7": ("kind: simulate\n", ["simulation.integrator=fixed", "simulation.max_step=1e-7"],
                            "simulation.max_step", "1e+08 RK4 steps on the fixed path; the limit is 1e+07"),
    "seeds_use_the_fixed_path": ("kind: simulate\n" + RANDOM, ["variability.seeds=2", "variability.integrator=fixed",
                                                              "simulation.max_step=1e-7"],
                                 "simulation.max_step", "RK4 steps"),
    "auto_is_fixed_for_pid": ("kind: simulate\n" + PID, ["simulation.max_step=1e-7"], "simulation.max_step",
                              "RK4 steps"),
    "compare_holds_every_record": (
        "kind: compare\ncases: [{name: a, gear: {type: passive}}, {name: b, gear: {type: passive}},"
        " {name: c, gear: {type: passive}}]\n" + RANDOM, ["simulation.duration=1000"],
        "cases", "hold 3e+06 output samples at once"),
    "seeds_1e9": ("kind: simulate\n" + RANDOM, ["variability.seeds=1000000000"], "variability.seeds",
                  "output samples in all (cases, seed reruns and sweep points); the limit is 1e+08"),
    "sweep_points": ("kind: compare\ncases: [{name: a, gear: {type: pid}}]\nservo_gain_sweep: {enabled: true}\n",
                     ["servo_gain_sweep.factors=[" + ", ".join(["1"] * 3000) + "]"], "servo_gain_sweep.factors",
                     "the limit is 1e+08"),
    "window_without_samples": ("kind: simulate\nwindows: {w: [0.1001, 0.1002]}\n", [], "windows.w",
                               "holds 0 output sample(s)"),
    "window_with_one_sample": ("kind: simulate\nwindows: {w: [0.0995, 0.1005], rest: [0.2, 10]}\n", [], "windows.w",
                               "holds 1 output sample(s)"),
    "ks1_1e300": ("kind: simulate\naircraft: {overrides: {ks1: 1e300}}\n", [], "aircraft.overrides.ks1",
                  "stiffness must lie within [1000, 1e+10] N/m"),
    "M_1e300": ("kind: simulate\naircraft: {overrides: {M: 1e300}}\n", [], "aircraft.overrides.M",
                "mass must lie within"),
    "cs2_1e300": ("kind: simulate\naircraft: {overrides: {cs2: 1e300}}\n", [], "aircraft.overrides.cs2",
                  "damping must lie within"),
    "a_1e300": ("kind: simulate\naircraft: {overrides: {a: 1e300}}\n", [], "aircraft.overrides.a",
                "length must lie within"),
    "Iyy_integer_beyond_float": ("kind: simulate\naircraft: {overrides: {Iyy: 1" + "0" * 400 + "}}\n", [],
                                 "aircraft.overrides.Iyy", "must be finite"),
    "fixed_step_does_not_resolve_the_wheel_hop": (
        "kind: simulate\naircraft: {overrides: {m1: 1, kt1: 1e10}}\nsimulation: {integrator: fixed}\n", [],
        "simulation.max_step", "is unstable for the fastest mode of aircraft"),
    "fixed_step_does_not_resolve_the_derivative_filter": (
        "kind: simulate\ngear: {type: pid, derivative_filter: 1e-6}\nsimulation: {integrator: fixed}\n", [],
        "simulation.max_step", "gear.derivative_filter = 1e-06 s"),
    "iso_band_aliases": ("kind: simulate\n" + ISO, ["runway.band=[0.011, 400]"], "runway.band",
                         "above the 300 cycle/m the input samples resolve"),
    "bump_shorter_than_a_sample": ("kind: simulate\nrunway: {type: bumps, bumps: [{position: 5, length: 0.01, "
                                   "height: 0.01}]}\n", [], "runway.bumps[0].length", "less than one output interval"),
    "paper_bump_shorter_than_a_sample": ("kind: simulate\nrunway: {type: paper_bumps, bumps: [{gear: nose, "
                                         "height: 0.01, start: 0.1, duration: 0.0005}]}\n", [],
                                         "runway.bumps[0].duration", "less than one output interval"),
    "name_300_characters": ("kind: simulate\nname: " + "n" * 300 + "\n", [], "name", "at most 100 characters"),
    # any law's declared time constants bound the fixed path's step, not only the PID's
    "skyhook_valve_lag_beyond_the_rk4_step": ("kind: simulate\ngear: {type: skyhook, c_sky: 8.0e4, tau_v: 1.0e-6}\n"
                                              "simulation: {integrator: fixed}\n", [],
                                              "simulation.max_step", "gear.tau_v = 1e-06 s"),
    # the comfort filters of every case need >= 250 Hz: refused at validation, not an internal error at run time
    "output_dt_too_coarse_for_comfort": ("kind: simulate\nsimulation: {duration: 1.0, output_dt: 0.005}\n", [],
                                         "simulation.output_dt", "at least 250 Hz sampling"),
}


def one_error(tmp_path, text, sets) -> str:
    path = tmp_path / "study.yaml"
    path.write_text(text)
    with pytest.raises(StudyError) as info:
        load_study(path, sets)
    assert len(info.value.lines) == 1, info.value.lines
    return info.value.lines[0]


@pytest.mark.parametrize("case", CASES)
def test_refused_at_validation_naming_the_key(tmp_path, case):
    text, sets, key, fragment = CASES[case]
    line = one_error(tmp_path, text, sets)
    origin = "--set" if any(s.split("=")[0] == key or key.startswith(s.split("=")[0] + ".") for s in sets) \
        else str(tmp_path / "study.yaml")
    assert line.startswith(f"{origin}: {key}: "), line
    assert fragment in line, line


@pytest.mark.parametrize("case", ["output_dt_1e-9", "duration_1e308", "duration_1e5_at_1ms", "random_spacing_1e-9",
                                  "iso_harmonics_1e9", "fixed_max_step_1e-7", "compare_holds_every_record"])
def test_validate_exits_2_with_one_line(cli, tmp_path, case):
    text, sets, key, _ = CASES[case]
    path = tmp_path / "study.yaml"
    path.write_text(text)
    code, out, err = cli("validate", path, *[a for s in sets for a in ("--set", s)])
    assert code == 2 and out == ""
    (line,) = err.splitlines()
    assert line.startswith("error: ") and f": {key}: " in line and "limit" in line


@pytest.mark.parametrize("case", ["output_dt_1e-9", "duration_1e5_at_1ms", "random_spacing_1e-9",
                                  "iso_harmonics_1e9", "compare_holds_every_record"])
def test_nothing_large_is_allocated_before_the_check(tmp_path, case):
    """The guard runs before any array of the run's size exists: validation stays below 50 MB of
    allocations (NumPy reports its buffers to tracemalloc), where the record alone would be GBs."""
    text, sets, _, _ = CASES[case]
    tracemalloc.start()
    try:
        one_error(tmp_path, text, sets)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 50e6, peak


def test_limits_keep_one_record_within_two_gigabytes():
    assert S.MAX_SAMPLES * S.BYTES_PER_SAMPLE <= 2e9
    assert R.MAX_RUNWAY_POINTS * 8 * 6 <= 1e9  # a few arrays per profile point


@pytest.mark.parametrize("sets", [
    ["simulation.duration=2000"],  # 2e6 samples at 1 ms: within the limit
    ["simulation.integrator=fixed", "simulation.output_dt=0.004", "simulation.max_step=2e-6"],  # 2000 steps an interval: chunked, not unrolled
    ["simulation.integrator=fixed", "simulation.max_step=1e-6"],  # 1e7 steps: at the limit
])
def test_large_but_bounded_studies_validate(tmp_path, sets):
    path = tmp_path / "study.yaml"
    path.write_text("kind: simulate\n")
    assert load_study(path, sets).grid is not None


def test_a_stiff_aircraft_is_fine_for_cvodes(tmp_path):
    """The step check applies to the fixed path only: CVODES (implicit BDF) integrates stiff poles,
    and the exact path (`auto` on this passive gear) takes no step."""
    path = tmp_path / "study.yaml"
    path.write_text("kind: simulate\naircraft: {overrides: {m1: 1, kt1: 1e10}}\n")
    assert load_study(path).data["simulation"]["integrator"] == "auto"
    assert load_study(path, ["simulation.integrator=cvodes"]).data["simulation"]["integrator"] == "cvodes"


PROFILE_CASES = {
    "elevation_1e300": ("0,0\n10,1e300\n200,0\n", "line 3: elevation_m must lie within ±10 m, got 1e+300"),
    "elevation_11_m": ("0,0\n10,11\n200,0\n", "elevation_m must lie within ±10 m"),
    "distance_1e300": ("0,0\n1e300,0\n", "line 3: distance_m must lie within ±1e+06 m"),
    "distance_nan": ("0,0\nnan,0\n200,0\n", "distance_m must be finite"),
    "distance_step_1e-9": ("0,0\n1e-9,0.01\n200,0\n", "the smallest step is 1e-06 m"),
}


@pytest.mark.parametrize("case", PROFILE_CASES)
def test_profile_values_beyond_a_runway_are_refused(tmp_path, case):
    rows, fragment = PROFILE_CASES[case]
    (tmp_path / "profile.csv").write_text("distance_m,elevation_m\n" + rows)
    line = one_error(tmp_path, "kind: simulate\nrunway: {type: profile, file: profile.csv, speed: 5.0}\n"
                               "simulation: {duration: 1.0}\n", [])
    assert f": runway.file: " in line and fragment in line, line


def test_profile_file_too_large_is_refused_before_reading(tmp_path, monkeypatch):
    from activegear import formats

    monkeypatch.setattr(formats, "PROFILE_MAX_BYTES", 100)
    (tmp_path / "profile.csv").write_text("distance_m,elevation_m\n" + "".join(f"{i},0\n" for i in range(100)))
    line = one_error(tmp_path, "kind: simulate\nrunway: {type: profile, file: profile.csv}\n"
                               "simulation: {duration: 1.0}\n", [])
    assert "runway.file: " in line and "the limit is" in line
