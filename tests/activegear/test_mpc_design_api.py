"""activegear.mpc and the gear key `objective` (issue 23, item 3): an MPC with a user objective
(the pitch acceleration added) runs from a study dictionary through activegear.load/run and from
Python; the built-in cost written as terms runs the built-in MPC's forces; the pitch term lowers the
pitch acceleration's RMS, both records accepted by the stability verdict; `step` in one's own loop
(the plant stepped by its own exact map between control instants) gives the forces the study's
simulator applies; bad terms and design keys are refused in one line naming the key."""
from __future__ import annotations

import numpy as np
import pytest

import activegear
from activegear.models.comfort import SEATED_FACTORS

BUMP = {"type": "bumps", "speed": 55.5, "bumps": [{"position": 2.0, "length": 11.1, "height": 0.04, "track": "full"}]}


def study(duration=0.5, integrator="auto", **gear):
    return {"name": "mpc_design_check", "kind": "simulate", "aircraft": {"preset": "fokker_paper"}, "runway": BUMP,
            "simulation": {"duration": duration, "output_dt": 0.001, "integrator": integrator},
            "gear": {"type": "mpc", "horizon": 0.1, **gear}}


FORCES = ("force_nose", "force_left", "force_right")
PITCH = [{"output": "pitch_acc", "weight": 2.0}]


def forces(result):
    return np.column_stack([result[c] for c in FORCES])


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def test_a_user_objective_runs_from_a_study_dict_and_from_python_alike():
    """The pitch term from YAML (a study dict through activegear.load/run) and from Python
    (activegear.mpc on the built-in study, objective given) is one computation: the same forces
    bit for bit, and the objective in the case's metrics."""
    from_yaml = activegear.run(activegear.load(study(objective=PITCH)))
    designed = activegear.mpc(activegear.load(study()), objective=PITCH)
    from_python = designed.run()
    assert from_yaml.metrics["gear"]["objective"] == PITCH
    assert np.array_equal(forces(from_yaml), forces(from_python))
    assert np.array_equal(forces(from_yaml), forces(designed.simulate()))
    assert "pitch_acc 2" in repr(designed)


def test_the_builtin_cost_written_as_terms_gives_the_builtin_forces():
    """weight_bounce/pitch/roll and weight_strut at 0 with the same terms as output terms (the a_w
    rows × the seated factors², each strut at the built-in Bryson strut weight): every force within
    1e-6 of F_max of the built-in MPC's (the cost matrices agree to round-off,
    tests/optimize/test_mpc_design.py; the closed loops may part by the simulator's and the QP's
    tolerances: HPIPM's 1e-10 stationarity is 1e-8 relative in the force; measured: 0, the same
    matrices bit for bit)."""
    builtin = activegear.run(activegear.load(study()))
    strut = builtin.metrics["gear"]["weights"]["strut"]
    terms = [{"output": "a_w_bounce", "weight": SEATED_FACTORS["z"] ** 2},
             {"output": "a_w_pitch", "weight": SEATED_FACTORS["pitch"] ** 2},
             {"output": "a_w_roll", "weight": SEATED_FACTORS["roll"] ** 2}]
    terms += [{"output": f"strut_{g}", "weight": strut} for g in ("nose", "left", "right")]
    as_terms = activegear.run(activegear.load(study(weight_bounce=0, weight_pitch=0, weight_roll=0, weight_strut=0,
                                                    objective=terms)))
    f_max = np.array([builtin.metrics["gear"]["force_limit"][g] for g in ("nose", "left", "right")])
    assert np.max(np.abs(forces(builtin) - forces(as_terms)) / f_max) <= 1e-6
    assert np.max(np.abs(forces(builtin))) > 0.5 * f_max.min()  # the forces compared are not small


def test_the_pitch_term_lowers_the_pitch_acceleration_rms():
    """A 40-mm, 0.2-s full-width bump, 2 s: the built-in MPC and the same MPC with 2.0·pitch_acc²
    added (equal other weights). Measured: pitch_acc RMS 0.694 → 0.645 rad/s² (−7.1 %), bounce
    1.560 → 1.536 m/s²; asserted: at least 3.5 % lower (half the measured margin), both records
    accepted by the stability verdict (an unstable loop is not a result)."""
    base = activegear.load(study(duration=2.0))
    builtin = activegear.run(base)
    pitched = activegear.mpc(base, objective=PITCH).run()
    for r in (builtin, pitched):
        assert r.metrics["stability"]["accepted"], r.metrics["stability"]["reasons"]
    assert rms(pitched["pitch_acc"]) <= (1 - 0.035) * rms(builtin["pitch_acc"])


def affine_plant(system, vector):
    """(A, B_w, B_ẇ, f0) of the forced plant's ODE ẋ = A x + B_w w + B_ẇ ẇ + f0, by CasADi's own
    Jacobians of its ODE Function (exact: the plant is affine; not models.exact's matrices)."""
    import casadi as ca

    x, w, wr = ca.MX.sym("x", 12), ca.MX.sym("w", 6), ca.MX.sym("wr", 6)
    f = system.ode(x, w, wr, vector)
    jac = ca.Function("plant_jacobians", [x, w, wr], [ca.jacobian(f, x), ca.jacobian(f, w), ca.jacobian(f, wr), f])
    a, bw, bwr, f0 = (np.asarray(m, float) for m in jac(np.zeros(12), np.zeros(6), np.zeros(6)))
    return a, bw, bwr, f0.ravel()


def test_step_in_ones_own_loop_gives_the_forces_the_studys_simulator_applies():
    """Own loop: `step` fed the plant state and the runway under the wheels each control interval,
    the plant stepped by its variation-of-constants map x(b) = e^{Ah} x(a) + ∫ e^{A(b−s)} (B_w w(s) +
    B_ẇ ẇ(s) + f0) ds with the force held and the study's runway (SciPy's expm, 8-point
    Gauss–Legendre on 1-ms pieces split at the runway's breakpoints: the integrand is smooth on each,
    error ≪ 1e-10 relative); the study's simulator (CVODES, reltol 1e-10) with the same design. The
    forces agree within 1e-6 of F_max (both integrations' 1e-10 through a loop of gain O(1); measured
    3.7e-8)."""
    from scipy.linalg import expm

    from activegear.scenario import initial_state

    loaded = activegear.load(study(duration=0.3, integrator="cvodes", objective=PITCH))
    ctl = activegear.mpc(loaded)
    reference = ctl.simulate()
    gear, runway = ctl.gear, loaded.runway
    a, bw, bwr, f0 = affine_plant(gear.system, gear.parameters)
    nodes, weights = np.polynomial.legendre.leggauss(8)
    maps = {}

    def piece(h):  # e^{Ah} and e^{A(h − s_i)} at the nodes, per piece length (rounded: one set for the 1-ms pieces)
        key = round(h, 13)
        if key not in maps:
            maps[key] = expm(a * key), [expm(a * (0.5 * key * (1.0 - n))) for n in nodes]
        return key, maps[key]
    x = initial_state(gear, runway)
    steps = int(round(0.3 / ctl.control_dt))
    kinks = np.asarray(runway.breakpoints(), float)
    ctl.reset()
    own = []
    for k in range(steps):
        t0, t1 = k * ctl.control_dt, (k + 1) * ctl.control_dt
        f = ctl.step(x, runway.elevation(np.array([t0]))[0], t=t0)
        own.append(f)
        edges = np.unique(np.concatenate([np.linspace(t0, t1, 11), kinks[(kinks > t0) & (kinks < t1)]]))
        for lo, hi in zip(edges[:-1], edges[1:]):
            h, (whole, at_nodes) = piece(hi - lo)
            s = lo + 0.5 * h * (nodes + 1.0)
            w = np.column_stack([runway.elevation(s), np.tile(f, (s.size, 1))])
            wr = np.column_stack([runway.elevation_rate(s), np.zeros((s.size, 3))])
            drive = sum(0.5 * h * wi * e @ (bw @ wj + bwr @ wrj + f0) for wi, e, wj, wrj in zip(weights, at_nodes, w, wr))
            x = whole @ x + drive
    at = np.searchsorted(reference.t, ctl.control_dt * np.arange(steps) - 1e-12)
    theirs = forces(reference)[at]
    assert np.max(np.abs(np.array(own) - theirs) / ctl.force_limit) <= 1e-6
    assert np.max(np.abs(theirs)) > 0.1 * ctl.force_limit.min()


@pytest.mark.parametrize("objective, key, message", [
    ([{"output": "pich_acc", "weight": 1.0}], "gear.objective[0].output", "unknown output 'pich_acc' (allowed: bounce,"),
    ([{"output": "pitch_acc", "weight": -1.0}], "gear.objective[0].weight", "must be >= 0"),
    ([{"output": "pitch_acc"}], "gear.objective[0]", "expected a mapping with the keys output and weight"),
    ("pitch_acc", "gear.objective", "expected a list of {output, weight}"),
    ([{"output": "pitch_acc", "weight": 1e7}], "gear.objective[0].weight", "must be <= 1e+06"),
])
def test_bad_terms_are_one_line_naming_the_key(objective, key, message):
    for call in (lambda: activegear.load(study(objective=objective)),
                 lambda: activegear.mpc(study(), objective=objective)):
        with pytest.raises(activegear.StudyError) as err:
            call()
        assert len(err.value.lines) == 1, err.value.lines
        assert f"{key}: {message}" in err.value.lines[0]


def test_terms_with_the_lifted_model_are_refused_by_name():
    with pytest.raises(activegear.StudyError) as err:
        activegear.load(study(model="lifted", objective=PITCH))
    assert len(err.value.lines) == 1 and "gear.objective: output terms need model: exact" in err.value.lines[0]


def test_bad_design_calls_are_one_line():
    loaded = activegear.load(study())
    with pytest.raises(activegear.StudyError, match=r"^mpc: horizn: not a key of the mpc gear \(allowed: "):
        activegear.mpc(loaded, horizn=0.2)
    with pytest.raises(activegear.StudyError, match=r"^mpc: case: a simulate study has one gear"):
        activegear.mpc(loaded, case="x")
    ctl = activegear.mpc(loaded, horizon=0.2, preview="none")
    assert ctl.horizon == 20 and ctl.description["horizon_s"] == pytest.approx(0.2)
    with pytest.raises(ValueError, match="mpc.step: preview must be None, the 3 runway heights"):
        ctl.step(np.zeros(12), [0.0, 0.0])


@pytest.mark.slow  # ~5 s: the slack steps build and run the sparse QP solver
def test_output_bounds_run_from_yaml_and_python_alike_and_are_recorded():
    """A soft bound on the pitch acceleration (|pitch_acc| ≤ 0.8 rad/s², below what the force can
    hold on this bump: its slack-active steps are listed, never hidden) from a study dict and from
    activegear.mpc: the same forces bit for bit, the bound in the gear's metrics."""
    bounds = [{"output": "pitch_acc", "min": -0.8, "max": 0.8}]
    from_yaml = activegear.run(activegear.load(study(output_bounds=bounds)))
    from_python = activegear.mpc(activegear.load(study()), output_bounds=bounds).run()
    assert from_yaml.metrics["gear"]["output_bounds"] == bounds
    assert np.array_equal(forces(from_yaml), forces(from_python))
    record = from_yaml.metrics["controller"]
    assert record["slack_active_steps"] > 0
    assert all("pitch_acc" in step["slack"] for step in record["slack_steps"])


@pytest.mark.parametrize("bounds, key, message", [
    ([{"output": "pich_acc", "max": 1.0}], "gear.output_bounds[0].output", "unknown output 'pich_acc' (allowed: bounce,"),
    ([{"output": "pitch_acc"}], "gear.output_bounds[0]", "needs a min or a max"),
    ([{"output": "pitch_acc", "min": 2.0, "max": 1.0}], "gear.output_bounds[0].min", "must be below max (1), got 2"),
    ([{"output": "pitch_acc", "top": 1.0}], "gear.output_bounds[0]", "expected a mapping with the keys output, min, max"),
    ([{"output": "pitch_acc", "max": "a"}], "gear.output_bounds[0].max", "expected a number"),
])
def test_bad_output_bounds_are_one_line_naming_the_key(bounds, key, message):
    with pytest.raises(activegear.StudyError) as err:
        activegear.load(study(output_bounds=bounds))
    assert len(err.value.lines) == 1, err.value.lines
    assert f"{key}: {message}" in err.value.lines[0]
