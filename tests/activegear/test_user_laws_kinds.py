"""A registered law in every kind (issue 23): an expression law (a CasADi sky-hook, F = −c T[u̇, θ̇, φ̇])
and a sampled law (the same sky-hook as a Python step every 5 ms) in simulate, compare with the
optimal-control bound, optimal_control, sensitivity (local by AD, a small Sobol design with the
law's own c among the factors), optimize_design (the strut design with the law as the gear), a sweep
over the law's c, zn_tune and optimize_pid. Each either runs and its result carries the stability
verdict, or is refused at load in one line naming the key and what is allowed
(docs/own_controller.md, "Kinds", has the table).

Size: a 1-s record at 1 ms of a 3-cm, 0.1-s bump under the right main at 0.02 s. At c = 2e5 N·s/m
both laws have returned to equilibrium by 1 s (accepted); at 8e4 they have not (rejected,
`no_return`): the verdict, not the test, says which."""
import casadi as ca
import numpy as np
import pytest

import activegear
from activegear import gear as G
from activegear.schema import StudyError
from activegear.user_laws import registered_laws

GEARS = ("nose", "left", "right")
C = {"per_gear": True, "default": 2e5, "unit": "N·s/m", "ge": 0, "le": 4e5}
RUNWAY = {"type": "paper_bumps", "bumps": [{"gear": "right", "height": 0.03, "start": 0.02, "duration": 0.1}]}
SIM = {"duration": 1.0, "output_dt": 0.001}
LAWS = ("expression", "sampled")


def skyhook(s, p):
    return -p["c"] * ca.vertcat(*(s[f"attachment_velocity_{g}"] for g in GEARS))


class HeldSkyhook:
    """The sky-hook as a sampled law: F = −c v at the attachments, held over the control interval."""

    def __init__(self, c):
        self.c = np.asarray(c, dtype=float)

    def step(self, t, measurement, preview):
        return -self.c * np.array([measurement[f"attachment_velocity_{g}"] for g in GEARS])


@pytest.fixture(autouse=True)
def laws():
    """Both laws registered for each test and removed after it (other tests read the registry)."""
    before = dict(G.GEAR_LAWS)
    activegear.register_law("expression", skyhook, parameters={"c": C}, tunables=["c"])
    activegear.register_law("sampled", HeldSkyhook, parameters={"c": C}, control_interval=0.005)
    yield
    for name in registered_laws():
        activegear.unregister_law(name)
    assert dict(G.GEAR_LAWS) == before


def simulate_study(gear: dict, **extra) -> dict:
    return {"name": "user_kinds", "kind": "simulate", "gear": gear, "runway": RUNWAY, "simulation": dict(SIM), **extra}


def one_line(exc) -> str:
    lines = exc.value.lines
    assert len(lines) == 1, lines
    return lines[0]


def assert_verdict(metrics: dict) -> dict:
    """The case carries the stability verdict, and it is consistent: accepted exactly when no reason."""
    verdict = metrics["stability"]
    assert verdict["accepted"] is (verdict["reasons"] == []), verdict["reasons"]
    assert set(verdict["stroke_used"]) == set(GEARS)
    return verdict


@pytest.mark.parametrize("law", LAWS)
def test_simulate(law):
    result = activegear.run(activegear.load(simulate_study({"type": law})), progress=False)
    assert result.metrics["gear"]["user_law"] == law
    assert assert_verdict(result.metrics)["accepted"]
    low = activegear.run(activegear.load(simulate_study({"type": law, "c": 8e4})), progress=False)
    assert "no_return" in assert_verdict(low.metrics)["reason_codes"]


def test_covariance_of_a_linear_user_law_and_of_an_unstable_one():
    """runway.analysis: covariance (simulate, a random runway) takes a linear expression law; an
    unstable one (the anti-sky-hook, F = +c v: Re λ = +4.1 1/s) is a run failure in one line,
    not a number (was a bare ValueError, "internal error" at the command line)."""
    activegear.register_law("anti", lambda s, p: -skyhook(s, p), parameters={"c": C})
    runway = {"type": "random", "speed": 30.0, "seed": 1, "analysis": "covariance"}
    result = activegear.run(activegear.load(simulate_study({"type": "expression"}, runway=runway)), progress=False)
    assert result.metrics["gear"]["type"] == "expression"
    # the built-in sky-hook without lag is the same loop (its Jacobians agree to round-off,
    # tests/models/test_user_law.py): the stationary RMS agree to that round-off times the Lyapunov
    # equation's conditioning, bound 1e-10 relative (measured: 0)
    builtin = activegear.run(activegear.load(simulate_study({"type": "skyhook", "c_sky": 2e5, "tau_v": 0},
                                                            runway=runway)), progress=False)
    user, reference = result.metrics["covariance"]["rms"], builtin.metrics["covariance"]["rms"]
    finite = [n for n in reference if n in user and reference[n] is not None]
    assert {"bounce", "pitch", "bounce_acc", "strut_left"} <= set(finite)
    assert [n for n in reference if n in user and user[n] is None] == [n for n in reference if n in user and n not in finite]
    for name in finite:
        assert abs(user[name] - reference[name]) <= 1e-10 * abs(reference[name]), name
    with pytest.raises(activegear.RunFailure) as exc:
        activegear.run(activegear.load(simulate_study({"type": "anti", "c": 1.6e5}, runway=runway)), progress=False)
    assert str(exc.value).startswith("runway.analysis: covariance: the anti gear: the loop has a mode with Re λ = 4.1")
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("analysis, key, text", [
    ({"simulation": {**SIM, "integrator": "exact"}}, "simulation.integrator",
     "exact needs a linear loop; gear.type sampled is a sampled law (it acts at a control interval); use auto, fixed or cvodes"),
    ({"runway": {"type": "random", "speed": 30.0, "analysis": "covariance"}}, "runway.analysis",
     "covariance needs a linear continuous loop; gear.type sampled is a sampled law (it acts at a control interval)")])
def test_the_exact_path_and_the_covariance_refuse_a_sampled_law_in_one_line(analysis, key, text):
    with pytest.raises(StudyError) as exc:
        activegear.load(simulate_study({"type": "sampled"}, **analysis))
    assert f"{key}: {text}" in one_line(exc)


@pytest.mark.parametrize("law", LAWS)
def test_compare_with_the_bound(law):
    """A user law as a case and the other as a controller beside the bound (optimal_control.controllers):
    each is scored by the bound's own objective code, none is below the bound, both carry the verdict."""
    from activegear.optimize import bound as B

    other = "sampled" if law == "expression" else "expression"
    study = {"name": "user_bound", "kind": "compare", "runway": RUNWAY, "simulation": dict(SIM),
             "cases": [{"name": "passive", "gear": {"type": "passive"}}, {"name": "user", "gear": {"type": law}}],
             "optimal_control": {"enabled": True, "controllers": [{"name": "beside", "gear": {"type": other}}]}}
    result = activegear.run(activegear.load(study), progress=False)
    assert assert_verdict(result.cases["user"].metrics)["accepted"]
    entry = result.metrics["scenarios"]["main"]["optimal_control"]
    objective = entry["objective"]
    assert entry["bound_not_above"] and min(objective["user"], objective["beside"]) > objective["bound"]
    assert assert_verdict(entry["controllers"]["beside"])["accepted"]
    assert entry["controllers"]["beside"]["gear"]["user_law"] == other
    limits = [entry["force_limit"][g] for g in GEARS]
    rescored = B.objective_terms(result.cases["user"].columns, 0.001, B.Weights(**entry["weights"]), limits)["total"]
    assert rescored == pytest.approx(objective["user"], rel=1e-12)  # the same record, the same code


@pytest.mark.parametrize("law", LAWS)
def test_optimal_control_beside_a_user_law(law):
    study = {"name": "user_oc", "kind": "optimal_control", "runway": RUNWAY,
             "simulation": {**SIM, "integrator": "cvodes"},
             "controllers": [{"name": "passive", "gear": {"type": "passive"}}, {"name": "user", "gear": {"type": law}}]}
    result = activegear.run(activegear.load(study), progress=False)
    assert result.exit_code == 0
    assert assert_verdict(result.cases["user"].metrics)["accepted"]
    assert result.cases["user"].metrics["gear"]["type"] == law


@pytest.mark.slow  # 4.5 s, 6 s: the fixed path and its adjoint built uncompiled
def test_sensitivity_of_an_expression_law_against_differences_of_the_exact_path():
    """The AD elasticity of a_w_z to the law's own c_main (c_left and c_right tied) and to cs_main,
    against central differences (h = 1e-4 relative: truncation ~1e-8, round-off ~1e-12 of the
    elasticity) of the exact map of the same closed loop. The AD runs on the fixed RK4 path
    (0.125 ms), the differences on the exact map: the 1e-5 bound is the paths' difference, as for
    the built-in sky-hook's gains (tests/activegear/test_sensitivity_kind.py)."""
    from activegear.models.simulation import simulate
    from activegear.optimize.objectives import metric_values
    from activegear.scenario import initial_state

    study = activegear.load({**simulate_study({"type": "expression"}), "kind": "sensitivity",
                             "simulation": {**SIM, "jit": False},  # no compiling: a test's cache starts empty
                             "sensitivity": {"method": "local", "parameters": ["c_main", "cs_main"],
                                             "metrics": ["a_w_z"]}})
    result = activegear.run(study, progress=False)
    s = result.metrics["sensitivity"]
    assert s["stable"] and s["how"]["c_main"] == "AD"
    assert_verdict(result.metrics)
    gear, grid = study.built["gear"], study.grid

    def a_w_z(values):
        vector = gear.system.parameter_vector(gear.parameters, values)
        run = simulate(gear.system, gear.signal(study.runway), vector, grid, "exact",
                       x0=initial_state(gear, study.runway), breakpoints=study.runway.breakpoints())
        return metric_values(run.columns, grid.output_dt, ["a_w_z"])["a_w_z"]

    m0 = a_w_z({})
    for name, symbols in {"c_main": ("c_left", "c_right"), "cs_main": ("cs2", "cs3")}.items():
        value = gear.system.parameter_value(gear.parameters, symbols[0])
        h = 1e-4 * value
        fd = (a_w_z({n: value + h for n in symbols}) - a_w_z({n: value - h for n in symbols})) / (2 * h) * value / m0
        ad = s["elasticities"]["a_w_z"][name]
        assert abs(fd / ad - 1) < 1e-5, (name, fd, ad)


@pytest.mark.slow  # 4.5 s, 6 s: the fixed path and its adjoint built uncompiled
def test_a_sobol_design_over_the_laws_own_parameter():
    """N = 4, 2 factors (the law's c_main and ks_main, ±20 %): 16 cases, each judged."""
    study = activegear.load({**simulate_study({"type": "expression"}), "kind": "sensitivity",
                             "simulation": {**SIM, "jit": False},
                             "sensitivity": {"method": "sobol", "parameters": ["c_main", "ks_main"],
                                             "metrics": ["a_w_z"], "samples": 4, "relative": 0.2, "seed": 1}})
    result = activegear.run(study, progress=False)
    s = result.metrics["sensitivity"]
    assert s["cases"] == 16 and s["bounds"]["c_main"] == pytest.approx([1.6e5, 2.4e5], rel=1e-12)
    assert s["rejected"] == 0 and s["largest_spectral_abscissa"] < 0
    assert_verdict(result.metrics)


@pytest.mark.parametrize("method", ["local", "sobol"])
def test_sensitivity_refuses_a_sampled_law_in_one_line(method):
    data = {**simulate_study({"type": "sampled"}), "kind": "sensitivity",
            "sensitivity": {"method": method, "parameters": ["c_main"], "metrics": ["a_w_z"], "samples": 4}}
    with pytest.raises(StudyError) as exc:
        activegear.load(data)
    line = one_line(exc)
    assert "gear.type: sampled is a sampled law" in line and "no differentiable fixed path for the sensitivity" in line
    assert line.endswith("(allowed: passive, pid, skyhook, state_feedback, expression)")


@pytest.mark.slow  # builds and compiles the strut NLP over the user's loop: ≈ 60 s on 2 cores
def test_optimize_design_with_an_expression_law_as_the_gear():
    """The main struts' cs under the user's sky-hook: the NLP runs the user's loop (its start
    objective is not the passive gear's), and its optimum is re-simulated and judged."""
    def design(gear):
        return activegear.load({**simulate_study(gear), "kind": "optimize_design",
                                "optimize": {"objective": {"a_w_z": 1.0}, "bounds": {"cs_main": [1e5, 2e6]},
                                             "max_iter": 3}})

    result = activegear.run(design({"type": "expression"}), progress=False)
    document = result.documents["optimization.json"]
    start = document["solver"]["starts"][0]
    assert set(start["values"]) == {"cs_main"}
    verdict = assert_verdict(result.cases["final"].metrics)
    assert start["accepted"] is (verdict["accepted"] and start["status"] == "Solve_Succeeded"
                                 and not any(r.startswith("constraint") for r in start["reasons"]))
    assert result.cases["final"].metrics["gear"]["type"] == "expression"


@pytest.mark.parametrize("gear, key", [({"type": "sampled"}, "gear.type"),
                                       ({"type": "lqr"}, "gear.type"),
                                       ({"type": "state_feedback", "K": "skyhook", "control_interval": 0.005},
                                        "gear.control_interval")])
def test_optimize_design_refuses_a_sampled_gear_in_one_line(gear, key):
    """Was a CasADi traceback at run time (the NLP's fixed path has no held-force inputs)."""
    with pytest.raises(StudyError) as exc:
        activegear.load({**simulate_study(gear), "kind": "optimize_design",
                         "optimize": {"objective": {"a_w_z": 1.0}, "bounds": {"cs_main": [1e5, 2e6]}}})
    line = one_line(exc)
    assert f"{key}: " in line and "no differentiable fixed path for the design NLP" in line


@pytest.mark.parametrize("law", LAWS)
def test_a_sweep_over_the_laws_parameter(law):
    """Two values of the law's c on two forked workers: each point is the simulate study of that c,
    bit for bit (the same computation in another process), and carries its verdict: 8e4 has not
    returned by 1 s, 2e5 has."""
    study = activegear.load({"name": "user_sweep", "kind": "sweep", "base": simulate_study({"type": law}),
                             "sweep": {"axes": [{"key": "gear.c", "values": [8e4, 2e5]}],
                                       "metrics": ["rms.bounce_acc"]}})
    result = activegear.run(study, jobs=2, progress=False)
    assert result.metrics["sweep"]["ok"] == 2 and result.metrics["sweep"]["rejected"] == 1
    rows = {row["gear.c"]: row for row in result.context["rows"]}
    assert [rows[8e4]["accepted"], rows[2e5]["accepted"]] == [False, True]
    alone = activegear.run(activegear.load(simulate_study({"type": law, "c": 8e4})), progress=False)
    assert rows[8e4]["rms.bounce_acc"] == alone.metrics["rms"]["bounce_acc"]


@pytest.mark.parametrize("kind", ["zn_tune", "optimize_pid"])
@pytest.mark.parametrize("law", LAWS)
def test_the_pid_kinds_refuse_a_user_law_in_one_line(kind, law):
    with pytest.raises(StudyError) as exc:
        activegear.load({**simulate_study({"type": law}), "kind": kind})
    line = one_line(exc)
    assert "gear.type: " in line and "(type: pid)" in line and repr(law) in line


def test_optimize_gains_refuses_a_sampled_law_in_one_line():
    """(The expression law's tunables are optimised in tests/activegear/test_user_laws.py.)"""
    with pytest.raises(StudyError) as exc:
        activegear.load({**simulate_study({"type": "sampled"}), "kind": "optimize_gains"})
    assert one_line(exc).endswith("gear.type: gear type 'sampled' has no tunable parameters "
                                  "(laws with some: pid, skyhook, state_feedback, expression)")
