"""One's own controller in the loop (activegear.register_law / unregister_law, activegear.user_laws):
the notebook example (docs/examples/own_controller.py, a sampled sky-hook with a dead band) runs in
`compare` beside built-in laws with its verdict; an expression law restating the built-in sky-hook
gives its numbers (exact and fixed paths); a passive extra damper is the passive gear with more strut
damping; a registered law's keys are validated as a built-in's; bad registrations are one line each;
unregistering restores the registry; sweeps reach forked workers; optimize_gains takes an expression
law's tunables and refuses a sampled law in one line; an unstable user law is rejected by the verdict."""
import pickle
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import activegear
from activegear import gear as G
from activegear.schema import StudyError
from activegear.user_laws import registered_laws

ROOT = Path(__file__).resolve().parents[2]
GEARS = ("nose", "left", "right")
EPS = np.finfo(float).eps
RUNWAY = {"type": "paper_bumps", "bumps": [{"gear": "right", "height": 0.06, "start": 0.1, "duration": 0.4}]}
C = {"per_gear": True, "default": 8e4, "unit": "N·s/m", "ge": 0, "le": 4e5}


@pytest.fixture(autouse=True)
def clean_registry():
    """Every law a test registers is removed after it, whatever happens (other tests read the registry)."""
    before = (dict(G.GEAR_LAWS), G.GEAR_TYPES, G.GEAR.fields["type"].options, dict(G.GEAR.variants))
    yield
    for name in registered_laws():
        activegear.unregister_law(name)
    assert (dict(G.GEAR_LAWS), G.GEAR_TYPES, G.GEAR.fields["type"].options, dict(G.GEAR.variants)) == before


def skyhook_law(s, p):
    return -p["c"] * ca.vertcat(*(s[f"attachment_velocity_{g}"] for g in GEARS))


def simulate_study(gear: dict, integrator: str = "auto", duration: float = 2.0, **extra) -> dict:
    return {"name": "user_law", "kind": "simulate", "gear": gear, "runway": RUNWAY,
            "simulation": {"duration": duration, "integrator": integrator}, **extra}


def one_line(exc) -> str:
    lines = exc.value.lines if isinstance(exc.value, StudyError) else str(exc.value).splitlines()
    assert len(lines) == 1, lines
    return lines[0]


@pytest.mark.slow
def test_the_example_runs_in_compare_beside_builtin_laws_with_its_verdict(capsys):
    """docs/examples/own_controller.py as a notebook would run it, its duration cut to 3 s."""
    source = (ROOT / "docs/examples/own_controller.py").read_text()
    assert "DURATION = 6.0" in source and len(source.splitlines()) <= 45
    scope = {"__name__": "__main__"}
    exec(compile(source.replace("DURATION = 6.0", "DURATION = 3.0"), "own_controller.py", "exec"), scope)
    result = scope["result"]
    assert list(result.cases) == ["passive", "skyhook", "deadband"]
    deadband = result.cases["deadband"].metrics
    assert deadband["gear"]["type"] == "deadband_skyhook" and deadband["gear"]["user_law"] == "sampled"
    verdict = deadband["stability"]
    assert verdict["accepted"] is True and verdict["reasons"] == []
    assert verdict["linearised"]["sampled_map"] is False  # no exact map of a Python law: the record is judged
    assert verdict["return_to_equilibrium"]["failing"] == [] and set(verdict["stroke_used"]) == set(GEARS)
    assert deadband["controller"]["control_interval"] == 0.005
    rms = {name: case.metrics["rms"]["bounce_acc"] for name, case in result.cases.items()}
    assert rms["deadband"] < rms["passive"] and rms["skyhook"] < rms["passive"]
    printed = capsys.readouterr().out
    assert "deadband" in printed and "accepted: True" in printed
    assert pickle.loads(pickle.dumps(result)) == result  # plain data, the user's law not in it


@pytest.mark.parametrize("integrator", ["exact", pytest.param("fixed", marks=pytest.mark.slow)])
def test_an_expression_skyhook_gives_the_builtin_skyhooks_numbers(integrator):
    """The same loop built from the user's expression and by skyhook_system (τ = 0, no limit): the
    right-hand sides agree to round-off (tests/models/test_user_law.py), so the records agree to
    that round-off propagated: 16 ulps per step (exact: per output step; fixed: per RK4 step, 8 a
    millisecond) over the record, relative to each column's peak."""
    activegear.register_law("my_sky", skyhook_law, parameters={"c": C}, tunables=["c"])
    c = {"nose": 7.6e4, "main": 8.4e4}
    user = activegear.run(activegear.load(simulate_study({"type": "my_sky", "c": c}, integrator)))
    builtin = activegear.run(activegear.load(simulate_study({"type": "skyhook", "c_sky": c, "tau_v": 0}, integrator)))
    assert user.metrics["solver"]["integrator"] == integrator
    steps = 2000 * (8 if integrator == "fixed" else 1)
    for column in builtin.case.names:
        if column in user.case.names and np.max(np.abs(builtin[column])) > 0:
            peak = np.max(np.abs(builtin[column]))
            assert np.max(np.abs(user[column] - builtin[column])) <= steps * 16 * EPS * peak, column
    assert user.metrics["stability"]["accepted"] and user.metrics["gear"]["linear"] is True
    assert abs(user.metrics["stability"]["spectral_abscissa"] - builtin.metrics["stability"]["spectral_abscissa"]) \
        <= 1e-9 * abs(builtin.metrics["stability"]["spectral_abscissa"])


def test_a_passive_extra_damper_is_the_passive_gear_with_more_strut_damping():
    """F = −c ṡ with c = 2e4 N·s/m against the passive gear with cs1..3 raised by 2e4 (an aircraft
    override: another System), on the exact path (the same bound as above)."""
    activegear.register_law("extra_damper", lambda s, p: -p["c"] * ca.vertcat(*(s[f"strut_rate_{g}"] for g in GEARS)),
                            parameters={"c": C})
    user = activegear.run(activegear.load(simulate_study({"type": "extra_damper", "c": 2e4})))
    aircraft = activegear.load(simulate_study({"type": "passive"})).parameters
    overrides = {f"cs{i}": aircraft[f"cs{i}"] + 2e4 for i in (1, 2, 3)}
    passive = activegear.run(activegear.load(simulate_study({"type": "passive"}, aircraft={"overrides": overrides})))
    for column in ("bounce", "bounce_acc", "pitch_acc", "roll_acc", "strut_right", "tyre_force_right"):
        peak = np.max(np.abs(passive[column]))
        assert np.max(np.abs(user[column] - passive[column])) <= 2000 * 16 * EPS * peak, column


def test_a_registered_laws_keys_are_validated_as_a_builtins():
    activegear.register_law("my_sky", skyhook_law, parameters={"c": C})
    with pytest.raises(StudyError) as exc:
        activegear.load(simulate_study({"type": "my_sky", "c": 5e5, "cc": 1}))
    text = "\n".join(exc.value.lines)
    assert "gear.cc: unknown key (allowed: type, c, coupling)" in text
    assert "gear.c: must be >= 0 and <= 400000 N·s/m, got 500000" in text
    with pytest.raises(StudyError, match="gear.c.main: expected a number"):
        activegear.load(simulate_study({"type": "my_sky", "c": {"nose": 1e4, "main": "big"}}))
    study = activegear.load(simulate_study({"type": "my_sky"}))  # the default
    assert study.data["gear"]["c"] == 8e4


def test_a_required_parameter_must_be_given():
    activegear.register_law("needs_c", skyhook_law, parameters={"c": {"per_gear": True, "unit": "N·s/m", "ge": 0}})
    with pytest.raises(StudyError, match="gear.c: missing \\(required\\)"):
        activegear.load(simulate_study({"type": "needs_c"}))


class Silent:
    def step(self, t, measurement, preview):
        return np.zeros(3)


@pytest.mark.parametrize("call, message", [
    (lambda: activegear.register_law("skyhook", skyhook_law),
     "register_law: name: 'skyhook' is a built-in gear type (built-in: passive, pid, skyhook"),
    (lambda: activegear.register_law("two", lambda s, p: ca.vertcat(s["strut_nose"], s["strut_left"])),
     "register_law: law: must return 3 forces (N; nose, left, right), got shape 2×1"),
    (lambda: activegear.register_law("three", 3.0), "register_law: law: expected a function (signals, parameters)"),
    (lambda: activegear.register_law("notcall", type("N", (), {"step": 1})()), "register_law: law: its `step` is not callable"),
    (lambda: activegear.register_law("bad name", skyhook_law), "register_law: name: expected a name of letters"),
    (lambda: activegear.register_law("typo", skyhook_law, parameters={"c": {"defualt": 1.0}}),
     "register_law: parameters.c.defualt: unknown key (did you mean 'default'? allowed: default, unit"),
    (lambda: activegear.register_law("range", skyhook_law, parameters={"c": {"default": -1.0, "ge": 0}}),
     "register_law: parameters.c.default: -1 is outside the parameter's range (>= 0)"),
    (lambda: activegear.register_law("taken", skyhook_law, parameters={"coupling": 1.0}),
     "register_law: parameters.coupling: 'coupling' is taken"),
    (lambda: activegear.register_law("plant", skyhook_law, parameters={"ks1": 1.0}),
     "register_law: parameters.ks1: 'ks1' is an aircraft parameter's name (Table 1: M, "),
    (lambda: activegear.register_law("tune", skyhook_law, parameters={"c": C}, tunables=["k"]),
     "register_law: tunables.k: not a parameter of the law (parameters: c)"),
    (lambda: activegear.register_law("tune2", skyhook_law, parameters={"c": C}, tunables=["cc"]),
     "register_law: tunables.cc: not a parameter of the law (did you mean 'c'?"),
    (lambda: activegear.register_law("nlp", Silent, parameters={"c": C}, tunables=["c"]),
     "register_law: tunables: a sampled (Python) law cannot be in an NLP: optimize_gains needs the law as a CasADi"),
    (lambda: activegear.register_law("short", type("S", (), {"step": lambda self, t, m, p: [1.0]})),
     "register_law: law: step returned 1 value(s) at t = 0 s; it must return 3 forces (N: nose, left, right) "
     "(called once at rest to check it)"),
    (lambda: activegear.register_law("slow", Silent, control_interval=5.0),
     "register_law: control_interval: must be > 0 and <= 1 s, got 5"),
    (lambda: activegear.register_law("peek", Silent, preview="ahead"),
     "register_law: preview: unknown value 'ahead' (allowed: none, wheelbase, full)"),
    (lambda: activegear.unregister_law("pid"), "unregister_law: name: 'pid' is a built-in gear type"),
    (lambda: activegear.unregister_law("nothing"), "unregister_law: name: 'nothing' is not a registered law"),
])
def test_a_bad_registration_is_one_line(call, message):
    with pytest.raises(StudyError) as exc:
        call()
    assert one_line(exc).startswith(message)
    assert set(registered_laws()) == set()


def test_unregister_restores_the_registry():
    """After register then unregister, the registry, the types and the gear section's keys are as
    before (the fixture checks every one), and a study naming the law says the type is unknown."""
    before = G.GEAR_TYPES
    activegear.register_law("my_sky", skyhook_law, parameters={"c": C})
    assert G.GEAR_TYPES == before + ("my_sky",) and "my_sky" in G.GEAR.variants
    activegear.register_law("my_sky", skyhook_law, parameters={"c": {**C, "default": 1e4}})  # replaces
    assert G.GEAR_TYPES.count("my_sky") == 1 and G.GEAR_LAWS["my_sky"].defaults()["c"] == 1e4
    activegear.unregister_law("my_sky")
    assert G.GEAR_TYPES == before and registered_laws() == ()
    with pytest.raises(StudyError, match="gear.type: unknown value 'my_sky' \\(allowed: passive, pid"):
        activegear.load(simulate_study({"type": "my_sky"}))


def test_a_worker_without_the_law_says_why(monkeypatch):
    """In a process another started (a Dask or spawned worker) an unknown type names register_law."""
    monkeypatch.setattr(G, "_in_worker", lambda: True)
    with pytest.raises(StudyError) as exc:
        activegear.load(simulate_study({"type": "my_sky"}))
    assert "exists only in the process that registered it" in one_line(exc)


@pytest.mark.slow
def test_a_dask_sweep_says_in_one_line_why_it_cannot_run_the_law():
    """A LocalCluster's workers are spawned: they have no run-time law, and the sweep stops with the
    worker's one line (StudyError), not the law's keys as unknown as well."""
    pytest.importorskip("distributed")
    activegear.register_law("my_sky", skyhook_law, parameters={"c": C})
    study = activegear.load({"name": "sweep_user", "kind": "sweep", "base": simulate_study({"type": "my_sky"}, duration=1.0),
                             "sweep": {"axes": [{"key": "gear.c", "values": [2e4, 4e4]}], "metrics": ["rms.bounce_acc"],
                                       "executor": "dask", "workers": 1}})
    with pytest.raises(StudyError) as exc:
        activegear.run(study)
    assert "gear.type: unknown value 'my_sky' in this worker process" in one_line(exc)


def test_a_sweep_reaches_the_forked_workers():
    """Two worker processes (forked: they have the law), two cases, both finished."""
    activegear.register_law("my_sky", skyhook_law, parameters={"c": C})
    study = activegear.load({"name": "sweep_user", "kind": "sweep", "base": simulate_study({"type": "my_sky"}, duration=1.0),
                             "sweep": {"axes": [{"key": "gear.c", "values": [2e4, 8e4]}], "metrics": ["rms.bounce_acc"]}})
    result = activegear.run(study, jobs=2)
    sweep = result.metrics["sweep"]
    assert sweep["ok"] == 2 and sweep["failed"] == 0 and sweep["execution"] == {"executor": "local", "jobs": 2}


def test_an_unstable_user_law_is_rejected_by_the_verdict():
    """An anti-sky-hook, F = +c·v at 1.6e5 N·s/m: the body modes' damping turns negative (measured
    spectral abscissa +4.1 1/s), the record survives its 1 s, and the verdict rejects it."""
    activegear.register_law("anti_sky", lambda s, p: -skyhook_law(s, p), parameters={"c": C})
    result = activegear.run(activegear.load(simulate_study({"type": "anti_sky", "c": 1.6e5}, duration=1.0)))
    verdict = result.metrics["stability"]
    assert not verdict["accepted"] and "unstable" in verdict["reason_codes"] and verdict["spectral_abscissa"] > 0


class StatedSkyhook:
    """A sampled sky-hook that states its gain: F = −K x with K the `skyhook` preset's (c T on the
    body rates), so the verdict can form its exact discrete loop."""

    def __init__(self, scale=1.0):
        from activegear.models.controllers.state_feedback import skyhook_gain
        from activegear.models.parameters import load_parameters

        self.gain, self.scale = skyhook_gain(load_parameters()), scale

    def step(self, t, measurement, preview):
        from activegear.models.controllers.state_feedback import STATE_NAMES

        return -self.scale * self.gain @ np.array([measurement[n] for n in STATE_NAMES])

    def linear_gain(self):
        return self.gain


def test_a_sampled_law_that_states_its_gain_is_judged_on_its_exact_loop():
    """The verdict's eigenvalues are those of the sampled state feedback with the same K (the
    continuous-equivalent ln μ / Δt_c of the zero-order-hold loop), not the open plant's."""
    from activegear.models.controllers.sampled import SampledStateFeedback, forced_plant_system
    from activegear.models.stability import sampled_loop_eigenvalues

    activegear.register_law("stated", StatedSkyhook, control_interval=0.005)
    study = activegear.load(simulate_study({"type": "stated"}))
    verdict = activegear.run(study).metrics["stability"]
    reference = sampled_loop_eigenvalues(forced_plant_system(), study.parameters.vector(),
                                         SampledStateFeedback(StatedSkyhook().gain, 0.005))
    assert verdict["linearised"]["sampled_map"] is True and verdict["accepted"]
    assert verdict["spectral_abscissa"] == pytest.approx(float(np.max(reference.real)), rel=1e-12)


def test_a_wrong_stated_gain_is_refused_in_one_line():
    with pytest.raises(StudyError) as exc:
        activegear.register_law("overstated", StatedSkyhook, parameters={"scale": 2.0})
    assert one_line(exc).startswith("register_law: law: linear_gain() says F = −K x, but step gave")


def test_a_failing_sampled_law_is_a_run_failure_in_one_line():
    class Late:
        def step(self, t, measurement, preview):
            if t > 0.5:
                raise RuntimeError("valve jammed")
            return np.zeros(3)

    activegear.register_law("late", Late)
    with pytest.raises(activegear.RunFailure, match="gear law 'late': step raised RuntimeError at t = 0.51 s: valve jammed"):
        activegear.run(activegear.load(simulate_study({"type": "late"}, duration=1.0)))


def test_optimize_gains_refuses_a_sampled_law_in_one_line():
    activegear.register_law("held", Silent)
    with pytest.raises(StudyError) as exc:
        activegear.load({"name": "o", "kind": "optimize_gains", "gear": {"type": "held"}, "runway": RUNWAY,
                         "simulation": {"duration": 1.5}})
    assert "gear type 'held' has no tunable parameters" in one_line(exc)


@pytest.mark.slow
def test_optimize_gains_tunes_an_expression_laws_tunables():
    """The extra damper's c per gear group by IPOPT through the fixed path (AD of the user's
    expression): the decisions are c_nose and c_main, and the optimum's re-simulated objective is
    no worse than the study's start; the optimum is at the lower bound, the passive gear."""
    activegear.register_law("extra_damper", lambda s, p: -p["c"] * ca.vertcat(*(s[f"strut_rate_{g}"] for g in GEARS)),
                            parameters={"c": {**C, "default": 1e4}}, tunables={"c": [0.0, 2e5]})
    study = activegear.load({"name": "o", "kind": "optimize_gains", "gear": {"type": "extra_damper"}, "runway": RUNWAY,
                             "simulation": {"duration": 3.0},
                             "optimize": {"objective": {"a_w_z": 1.0}, "starts": ["study"], "max_iter": 30}})
    result = activegear.run(study)
    document = result.documents["optimization.json"]
    start = document["solver"]["starts"][0]
    assert set(start["start_values"]) == {"c_nose", "c_main"}
    assert start["resimulated_objective"] <= start["history"]["objective"][0]
    # measured: IPOPT converges (Solve_Succeeded) to c = 0 on both groups, a_w_z 0.906 -> 0.894 m/s²:
    # the Fokker's struts are damped already, and more damping passes more of the bump to the body
    assert start["accepted"] and max(start["values"].values()) <= 1e-2 * 2e5
