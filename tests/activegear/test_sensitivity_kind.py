"""The `sensitivity` kind end to end: local elasticities against finite differences of the exact
path (an independent integrator: models.exact), a Sobol run and its files, an active gear whose
unstable samples are rejected by name, and bad input (exit 2, one line naming the key)."""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from activegear.models.runway import GearTrack, PhysicalBumps, PlacedBump
from activegear.models.simulation import TimeGrid, passive_system, simulate
from activegear.optimize.objectives import metric_values

from tests.activegear.test_cli_errors import assert_invalid
from tests.markdown_tables import check_report

# One full-width bump placed in space, 10 m at 55.5 m/s: the nose meets it at 0.09 s, the mains
# (a + b = 9.7 m) 0.17 s later; a 3-s record at 1 ms (the verdict rejects a record that has not
# returned to equilibrium, for every law: 1 s is too short for the passive gear's slowest mode).
LOCAL = """\
name: sens_local
kind: sensitivity
runway:
  type: bumps
  speed: 55.5
  bumps: [{position: 5.0, length: 10.0, height: 0.05}]
simulation: {duration: 3.0, output_dt: 0.001, jit: false}
sensitivity:
  method: local
  parameters: [ks_nose, cs_main, a, speed]
  metrics: [a_w_z, strut_travel_rms]
"""
SOBOL = """\
name: sens_sobol
kind: sensitivity
runway:
  type: paper_bumps
  bumps: [{gear: nose, height: 0.04, start: 0.1, duration: 0.3}]
simulation: {duration: 3.0, output_dt: 0.001, jit: false}
sensitivity:
  method: sobol
  parameters: [ks_nose, cs_nose]
  metrics: [a_w_z]
  samples: 8
"""
# Valve sign −1 turns ki into a negative spring: past ks/N (≈ 22 at full valve) the loop's
# describing-function twin is unstable (optimize.pid, NEGATIVE_SPRING_MARGIN).
UNSTABLE = """\
name: sens_unstable
kind: sensitivity
gear: {type: pid, gains: zn_paper, actuator: {valve_sign: -1}}
runway:
  type: paper_bumps
  bumps: [{gear: nose, height: 0.04, start: 0.1, duration: 0.2}]
simulation: {duration: 0.5, output_dt: 0.001, jit: false}
sensitivity:
  method: morris
  parameters: [ki_main, kp_main]
  metrics: [a_w_z]
  bounds: {ki_main: [0, 100], kp_main: [0, 2]}
  samples: 4
"""


def run(cli, tmp_path, text, name="study"):
    study = tmp_path / f"{name}.yaml"
    study.write_text(text)
    out = tmp_path / f"{name}_out"
    code, stdout, stderr = cli("run", study, "--out", out, "--quiet")
    return code, out, stderr


def exact_metrics(fokker, values: dict, speed=55.5, names=("a_w_z", "strut_travel_rms")) -> np.ndarray:
    """The LOCAL study's metrics from the exact path (models.exact) with Table 1 values changed."""
    params = fokker.values | values
    runway = PhysicalBumps((PlacedBump(5.0, 10.0, 0.05),), GearTrack(speed, params["a"] + params["b"]))
    system = passive_system()
    vector = system.parameter_vector(fokker.vector(), values)
    grid = TimeGrid(3.0, 0.001)  # the LOCAL study's record
    result = simulate(system, runway.elevation, vector, grid, "exact", x0=np.zeros(12),
                      breakpoints=runway.breakpoints())
    m = metric_values(result.columns, grid.output_dt, list(names))
    return np.array([m[n] for n in names])


@pytest.mark.slow
def test_local_elasticities_agree_with_differences_of_the_exact_path(cli, tmp_path, fokker):
    """The kind's elasticities (AD through the RK4 path) against central differences (h = 1e-4
    relative; 1e-7 for speed and a, whose input's differences converge as O(h), see
    tests/optimize/test_sensitivity.py) of the exact discrete map, another integrator: they agree to
    1e-5 relative (measured ≤ 1.3e-6, speed; ≤ 1e-7 the others: the two paths' metrics differ by ~1e-9
    relative, smoothly in p)."""
    code, out, stderr = run(cli, tmp_path, LOCAL)
    assert code == 0, stderr
    for name in ("report.md", "metrics.json", "sensitivity.csv", "timeseries.csv", "figures/tornado.png"):
        assert (out / name).is_file(), name
    s = json.loads((out / "metrics.json").read_text())["sensitivity"]
    assert s["parameters"] == ["ks_nose", "cs_main", "a", "speed"] and s["stable"] and s["rejected"] == 0
    assert s["how"]["a"] == "AD (plant and input)" and s["how"]["speed"] == "AD through the input"
    m0 = exact_metrics(fokker, {})
    members = {"ks_nose": ("ks1",), "cs_main": ("cs2", "cs3"), "a": ("a",)}
    for name, symbols in members.items():
        value = fokker.values[symbols[0]]
        h = (1e-7 if name == "a" else 1e-4) * value
        plus = exact_metrics(fokker, {n: value + h for n in symbols})
        minus = exact_metrics(fokker, {n: value - h for n in symbols})
        fd = (plus - minus) / (2 * h) * value / m0
        ad = np.array([s["elasticities"][m][name] for m in ("a_w_z", "strut_travel_rms")])
        assert np.all(np.abs(fd / ad - 1) < 1e-5), (name, fd, ad)
    h = 1e-7 * 55.5
    fd = (exact_metrics(fokker, {}, 55.5 + h) - exact_metrics(fokker, {}, 55.5 - h)) / (2 * h) * 55.5 / m0
    ad = np.array([s["elasticities"][m]["speed"] for m in ("a_w_z", "strut_travel_rms")])
    assert np.all(np.abs(fd / ad - 1) < 1e-5), (fd, ad)
    with open(out / "sensitivity.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4 * 2
    assert float(rows[0]["elasticity"]) == s["elasticities"][rows[0]["metric"]][rows[0]["parameter"]]
    report = (out / "report.md").read_text()
    assert "## Elasticities" in report and "figures/tornado.png" in report
    check_report(report)


@pytest.mark.slow
def test_sobol_end_to_end(cli, tmp_path):
    code, out, stderr = run(cli, tmp_path, SOBOL)
    assert code == 0, stderr
    s = json.loads((out / "metrics.json").read_text())["sensitivity"]
    assert s["cases"] == 8 * (2 + 2) and s["rejected"] == 0
    nose = s["indices"]["a_w_z"]["ks_nose"]
    assert set(nose) == {"S1", "S1_conf", "ST", "ST_conf"}
    assert s["bounds"]["ks_nose"] == pytest.approx([6.73e5 * 0.8, 6.73e5 * 1.2])
    with open(out / "sensitivity.csv") as f:
        assert next(csv.reader(f)) == ["metric", "parameter", "lower", "upper", "S1", "S1_conf", "ST", "ST_conf"]
    assert (out / "figures" / "sobol_a_w_z.png").is_file()


@pytest.mark.slow
def test_unstable_samples_of_an_active_gear_are_rejected_by_name(cli, tmp_path):
    """ki_main over [0, 100] with valve sign −1: the samples past the negative-spring limit are
    named with their values and spectral abscissa; no indices; exit 1 (everything written)."""
    code, out, stderr = run(cli, tmp_path, UNSTABLE)
    assert code == 1
    assert "rejected as unstable" in stderr
    s = json.loads((out / "metrics.json").read_text())["sensitivity"]
    assert 0 < s["rejected"] < s["cases"] and s["indices"] == {}
    for case in s["rejected_cases"]:
        assert case["reason"] == "unstable loop" and case["spectral_abscissa"] >= 0
        assert case["values"]["ki_main"] > 20
    assert "No indices" in (out / "report.md").read_text()


BASE = """\
kind: sensitivity
runway:
  type: paper_bumps
  bumps: [{gear: nose, height: 0.04, start: 0.1, duration: 0.3}]
simulation: {duration: 1.0, output_dt: 0.001}
"""
# id -> (sensitivity section, key the one error line names, fragment of its message)
BAD = {
    "unknown_parameter": ("{parameters: [ks_nose, kz9]}", "sensitivity.parameters[1]", "unknown parameter 'kz9'"),
    "unknown_metric": ("{metrics: [a_w_z, comfort]}", "sensitivity.metrics[1]", "unknown metric 'comfort'"),
    "bounds_reversed": ("{method: sobol, parameters: [ks_nose], samples: 8, bounds: {ks_nose: [8.0e5, 5.0e5]}}",
                        "sensitivity.bounds.ks_nose", "lower bound 800000 must be below the upper bound 500000"),
    "negative_samples": ("{method: sobol, parameters: [ks_nose], samples: -4}", "sensitivity.samples", "must be >= 1"),
    "too_many_cases": ("{method: sobol, parameters: [ks_nose, cs_nose], samples: 1024, max_cases: 1000}",
                       "sensitivity.samples", "4096 cases with method sobol, more than sensitivity.max_cases (1000)"),
    "not_power_of_two": ("{method: sobol, parameters: [ks_nose], samples: 12}", "sensitivity.samples",
                         "power of 2"),
    "speed_on_timed_bumps": ("{parameters: [ks_nose, speed]}", "sensitivity.parameters[1]",
                             "speed changes nothing on runway.type paper_bumps"),
    "negative_lower_bound": ("{method: morris, parameters: [M], bounds: {M: [-1, 30000]}}", "sensitivity.bounds.M",
                             "lower bound must be > 0"),
    "bounds_of_unchosen": ("{method: morris, parameters: [M], bounds: {ks1: [1, 2]}}", "sensitivity.bounds.ks1",
                           "not one of sensitivity.parameters"),
    "unknown_method": ("{method: fast}", "sensitivity.method", "unknown value 'fast' (allowed: local, sobol, morris)"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_bad_input_is_one_line_naming_the_key(cli, tmp_path, name):
    section, key, fragment = BAD[name]
    study = tmp_path / "study.yaml"
    study.write_text(BASE + f"sensitivity: {section}\n")
    out = tmp_path / "out"
    code, stdout, stderr = cli("run", study, "--out", out, "--quiet")
    assert_invalid(code, stdout, stderr, out, [(str(study), f"{key}: ", fragment)])


SKYHOOK = """\
name: sens_sky
kind: sensitivity
gear: {type: skyhook, c_sky: {nose: 7.6e4, main: 8.4e4}}
runway:
  type: paper_bumps
  bumps: [{gear: nose, height: 0.04, start: 0.1, duration: 0.3}, {gear: left, height: 0.04, start: 0.3, duration: 0.3}]
simulation: {duration: 3.0, output_dt: 0.001, jit: false}
sensitivity:
  parameters: [c_sky_nose, c_sky_main, force_lag, ks_main]
  metrics: [a_w_z, force_rms]
"""


@pytest.mark.slow
def test_gains_of_an_active_law_against_differences_of_the_exact_path(cli, tmp_path):
    """The sky-hook's gains (c_sky_main tied over the mains) and its valve lag: AD elasticities
    against central differences (h = 1e-4 relative) of the exact map of the same closed loop."""
    from activegear.loader import load_study
    from activegear.scenario import initial_state

    code, out, stderr = run(cli, tmp_path, SKYHOOK)
    assert code == 0, stderr
    s = json.loads((out / "metrics.json").read_text())["sensitivity"]
    assert s["stable"] and s["how"]["c_sky_main"] == "AD"
    study = load_study(tmp_path / "study.yaml")
    gear, grid = study.built["gear"], study.grid

    def metrics(values):
        vector = gear.system.parameter_vector(gear.parameters, values)
        result = simulate(gear.system, gear.signal(study.runway), vector, grid, "exact",
                          x0=initial_state(gear, study.runway), breakpoints=study.runway.breakpoints())
        m = metric_values(result.columns, grid.output_dt, ["a_w_z", "force_rms"])
        return np.array([m["a_w_z"], m["force_rms"]])

    m0 = metrics({})
    for name, symbols in {"c_sky_nose": ("c_sky_nose",), "c_sky_main": ("c_sky_left", "c_sky_right"),
                          "force_lag": ("force_lag",), "ks_main": ("ks2", "ks3")}.items():
        value = gear.system.parameter_value(gear.parameters, symbols[0])
        h = 1e-4 * value
        fd = (metrics({n: value + h for n in symbols}) - metrics({n: value - h for n in symbols})) / (2 * h) \
            * value / m0
        ad = np.array([s["elasticities"][m][name] for m in ("a_w_z", "force_rms")])
        assert np.all(np.abs(fd / ad - 1) < 1e-5), (name, fd, ad)


OTHER_BAD = {
    # the sensitivities run on the fixed RK4 path even when the study's integrator is exact
    "unstable_rk4_step": (BASE.replace("output_dt: 0.001}", "output_dt: 0.001, max_step: 0.001}")
                          + "sensitivity: {parameters: [M]}\naircraft: {overrides: {kt1: 1.0e9}}\n",
                          "simulation.max_step", "unstable for the fastest mode"),
    "sampled_law": ("kind: sensitivity\ngear: {type: state_feedback, K: skyhook, control_interval: 0.01}\n",
                    "gear.control_interval", "no differentiable fixed path"),
    "seeds": ("kind: sensitivity\nrunway: {type: random}\nvariability: {seeds: 3}\n", "variability.seeds",
              "has no effect in a sensitivity study"),
}


@pytest.mark.parametrize("name", list(OTHER_BAD))
def test_bad_scenario_is_one_line_naming_the_key(cli, tmp_path, name):
    text, key, fragment = OTHER_BAD[name]
    study = tmp_path / "study.yaml"
    study.write_text(text)
    out = tmp_path / "out"
    code, stdout, stderr = cli("run", study, "--out", out, "--quiet")
    assert_invalid(code, stdout, stderr, out, [(str(study), f"{key}: ", fragment)])


PID_SHORT = """\
name: sens_pid_short
kind: sensitivity
gear: {type: pid, gains: zn_paper}
runway:
  type: paper_bumps
  bumps: [{gear: nose, height: 0.04, start: 0.1, duration: 0.2}]
simulation: {duration: 0.5, output_dt: 0.001, jit: false}
sensitivity:
  parameters: [kp_nose, ki_main]
  metrics: [a_w_z]
"""


@pytest.mark.slow
def test_local_result_carries_the_verdict_of_its_record(cli, tmp_path):
    """A PID (quadratic servo) on a 0.5-s record has not returned to equilibrium by its end: the
    loop is stable at equilibrium, but the record's verdict rejects it, and so the run exits 1 with
    the reason, everything written."""
    code, out, stderr = run(cli, tmp_path, PID_SHORT)
    assert code == 1
    assert "rejected by its stability verdict" in stderr
    s = json.loads((out / "metrics.json").read_text())["sensitivity"]
    assert s["stable"] and not s["verdict"]["stable"] and s["verdict"]["reasons"]
    assert "**rejected**" in (out / "report.md").read_text()
