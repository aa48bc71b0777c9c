"""The PID-gain NLP: exact gradients through the fixed path, and the optimize_pid kind end to end."""
import json
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from activegear.cli import main
from activegear.gear import build_gear
from activegear.schema import Checker
from activegear.loader import load_study
from activegear.models.simulation import input_cubics, simulate
from activegear.optimize.pid import GAIN_ORDER, build_problem, with_gains
from tests.oracle import oracle_closed_loop_rhs
from tests.stubs import ConstantRunway

ROOT = Path(__file__).resolve().parents[2]
STUDY = ROOT / "studies" / "optimize_pid_right_bump.yaml"
GEARS = ("nose", "left", "right")


@pytest.fixture(scope="module")
def problem():
    study = load_study(STUDY)
    gear = study.built["gear"]
    coeffs = input_cubics(study.grid, gear.signal(study.runway))
    start = np.array([0.1, 1.0, 0.0025, 0.6, 190.0, 1e-4])
    built = build_problem(gear.system, gear.parameters, coeffs, study.grid, start, np.array([20, 300, 1] * 2))
    return built, start, gear


@pytest.mark.slow
def test_gradient_is_exact(problem):
    """AD through mapaccum against central differences on the scaled variables, at the paper's gains
    (z = 1), where the valve stays off its limit (at the limit the objective has kinks)."""
    built, start, _ = problem
    z = ca.MX.sym("z", len(GAIN_ORDER))
    gradient = ca.Function("g", [z], [ca.gradient(built.objective(z), z)])
    z0 = np.ones(len(GAIN_ORDER))
    exact = np.array(gradient(z0)).ravel()
    step = 1e-6
    numeric = [(float(built.objective(z0 + step * e)) - float(built.objective(z0 - step * e))) / (2 * step)
               for e in np.eye(len(GAIN_ORDER))]
    # Central differences are good to ~1e-5 of the gradient's scale here (kinks of the valve limit
    # nearby, rounding in a 3000-sample sum): components far below it are compared absolutely.
    np.testing.assert_allclose(exact, numeric, rtol=1e-4, atol=1e-5 * np.max(np.abs(exact)))


# The NLP's six variables in their documented order (optimize/pid.py, README): nose kp, ki, kd, then
# main kp, ki, kd (both mains). Typed here, not read from GAIN_ORDER, and all distinct, so a swapped
# entry of the mapping changes the closed loop.
TRIAL_GAINS = np.array([0.7, 11.0, 0.013, 3.1, 170.0, 0.0042])
TRIAL_TABLE = {"nose": {"kp": 0.7, "ki": 11.0, "kd": 0.013}, "main": {"kp": 3.1, "ki": 170.0, "kd": 0.0042}}


def test_gains_land_where_the_controller_reads_them():
    """with_gains writes each gain where the closed loop reads it: the CasADi ODE with the written
    vector equals the independent NumPy closed loop (tests/oracle.py) given the gains per gear, at
    random states off the valve limit. Measured: ≤ 1e-15 of the largest rate."""
    study = load_study(STUDY)
    gear = study.built["gear"]
    vector = with_gains(gear.parameters, TRIAL_GAINS)
    gains = {k: (TRIAL_TABLE["nose"][k], TRIAL_TABLE["main"][k], TRIAL_TABLE["main"][k]) for k in ("kp", "ki", "kd")}
    d, section = gear.description, study.data["gear"]
    actuator = {"servo_gain": [d["servo_gain"][g] for g in GEARS],
                "stroke_limit": [d["valve_stroke_limit"][g] for g in GEARS], "valve_lag": d["valve_lag_s"],
                "valve_sign": d["valve_sign"], "coupling": d["coupling"],
                "derivative_filter": section["derivative_filter"], "tracking_time": section["tracking_time"]}
    rng = np.random.default_rng(2)
    n = gear.system.n_states
    scale = np.concatenate([[0.02, 0.005, 0.005], [0.01] * 3, [0.02, 0.005, 0.005], [0.02] * 3, [0.005] * 3,
                            [0.005] * 3, [0.05] * (n - 18)])
    for _ in range(20):
        x = rng.normal(size=n) * scale
        ground, ground_rate = rng.normal(size=3) * 0.01, rng.normal(size=3) * 0.1
        expected = oracle_closed_loop_rhs(0.0, x, study.parameters.values, ConstantRunway(ground, ground_rate),
                                          gains, actuator)
        got = np.array(gear.system.ode(x, np.concatenate([ground, np.zeros(3)]),
                                       np.concatenate([ground_rate, np.zeros(3)]), vector)).ravel()
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12 * np.max(np.abs(expected)))


@pytest.mark.slow
def test_objective_reads_the_gains_in_the_documented_order(problem):
    """The NLP objective at the trial gains equals the mean-square bounce acceleration of a CVODES run
    of the gear built the ordinary way (study gains table → PidGains → parameter vector), not through
    the NLP's mapping. The objective averages the samples at the ends of the output intervals (t = 0
    is not one of them). Measured: 2.4e-7 relative (fixed path against CVODES)."""
    built, _, gear = problem
    study = load_study(STUDY)
    section = {**study.data["gear"], "gains": TRIAL_TABLE}
    checker = Checker("test")
    reference_gear = build_gear(section, study.parameters, checker)
    checker.raise_if_any()
    result = simulate(reference_gear.system, reference_gear.signal(study.runway), reference_gear.parameters,
                      study.grid, "cvodes", breakpoints=study.runway.breakpoints())
    expected = float(np.mean(result["bounce_acc"][1:] ** 2))
    got = float(built.objective(TRIAL_GAINS / built.scale))
    assert got == pytest.approx(expected, rel=1e-5)
    # the trial point tells the gains apart: kp_main and kd_main exchanged move the objective by far
    # more than the tolerance above (measured +10.6 % on the 30-mm bump study)
    exchanged = TRIAL_GAINS[[0, 1, 2, 5, 4, 3]]
    assert abs(float(built.objective(exchanged / built.scale)) / got - 1) > 0.02


@pytest.mark.slow
def test_optimize_pid_study(tmp_path):
    out = tmp_path / "out"
    assert main(["run", str(STUDY), "--out", str(out), "--quiet"]) == 0
    o = json.loads((out / "optimization.json").read_text())
    objective = o["objective"]
    # only a stable optimum is a result; it beats every candidate that is itself stable (the paper's
    # and the model's ZN gains are unstable here under valve sign −1 and are not a yardstick)
    stable = {name for name, verdict in o["candidate_stability"].items() if verdict["stable"]}
    assert "optimized" in stable and "passive" in stable and o["stability"]["accepted"]
    assert all(objective["optimized"] < objective[name] for name in stable - {"optimized"})
    # the NLP (fixed path) and the CVODES re-simulation agree at the optimum
    assert o["resimulated_objective"] == pytest.approx(o["nlp_objective"], rel=1e-3)
    assert o["solver"]["starts"][0]["success"]
    for gear in ("nose", "main"):
        for gain, bound in zip(("kp", "ki", "kd"), (20, 300, 1)):  # the study's bounds, or tighter caps
            assert 0 <= o["gains"][gear][gain] <= min(bound, o["upper_bounds"][f"{gain}_{gear}"]) * (1 + 1e-6)
    assert all(c["value"] <= c["limit"] for c in o["constraints"].values())
    # What holds the point (issue 20, item 1): every gain within 1e-4 of its scale of a bound is a
    # record; a valve-sign −1 cap is a physical limit with its reason; the report says the same.
    assert o["holding"] is not None and o["solver"]["starts"][0]["holding"] is not None
    for r in o["holding"]:
        assert r["kind"] == "bound" and r["classification"] in ("limiting", "physical limit", "flat"), r
        if r["side"] == "upper" and r["limit"] < {"kp": 20, "ki": 300, "kd": 1}[r["name"].split("_")[0]]:
            assert r["classification"] == "physical limit" and "valve sign" in r["reason"], r
    assert o["bound_limited"] == any(r["classification"] == "limiting" for r in o["holding"])
    report = (out / "report.md").read_text()
    assert ("## What holds the bound-limited point" if o["bound_limited"] else "## What holds the optimum") in report


@pytest.mark.slow
def test_pid_iterations_reach_the_progress_listeners_and_change_nothing():
    """The PID NLP tells optimize.iterations' listeners of each IPOPT iteration (progress only): the
    listener sees iterations 0, 1, … with finite objectives, and a solve with a listener gives the
    same gains, bit for bit, as one without (the callback reads the iterate and always says go on)."""
    from activegear.optimize import iterations
    from activegear.optimize.pid import solve

    study = load_study(STUDY, overrides={"simulation.duration": 1.0, "windows.right": [0.0, 1.0]})
    gear = study.built["gear"]
    coeffs = input_cubics(study.grid, gear.signal(study.runway))
    start = np.array([0.1, 1.0, 0.0025, 0.6, 190.0, 1e-4])
    built = build_problem(gear.system, gear.parameters, coeffs, study.grid, start, np.array([20, 300, 1] * 2),
                          ipopt={"max_iter": 4})
    quiet = solve(built, start)
    seen = []
    iterations.iteration_listeners.append(seen.append)
    try:
        heard = solve(built, start)
    finally:
        iterations.iteration_listeners.remove(seen.append)
    assert [s["iteration"] for s in seen] == list(range(len(seen))) and len(seen) >= 2
    assert all(np.isfinite(s["objective"]) for s in seen)
    assert np.array_equal(np.asarray(quiet["gains"]), np.asarray(heard["gains"]))
