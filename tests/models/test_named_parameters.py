"""Named parameters (issue 9, item 2): every System names every entry of its parameter vector, and
each name is the entry the equations read. Checked on every System each registered law builds, by
name round trips, by the errors on unknown names, and physically: a vector set by name from
distinct values gives the right-hand side of the independent NumPy model (tests/oracle.py) or a
closed form, so two names exchanged anywhere fail."""
import numpy as np
import pytest

from activegear.models.actuator import ActuatorSettings
from activegear.models.controllers import PidGains, pid_system
from activegear.models.controllers.sampled import forced_plant_system
from activegear.models.controllers.skyhook import skyhook_system
from activegear.models.controllers.state_feedback import state_feedback_system
from activegear.models.coupling_audit import forced_system
from activegear.models.plant import COUPLINGS, PLANT_PARAMETER_NAMES, ground_equilibrium_state
from activegear.models.simulation import ParameterNameError, System, passive_system
from activegear.gear import GEAR_LAWS as LAWS  # the app's registry: the models' laws, mpc and lqr
from tests.oracle import _attachment_matrix, oracle_accelerations, oracle_closed_loop_rhs
from tests.stubs import ConstantRunway

GEARS = ("nose", "left", "right")
# The Table 1 symbols as docs/model.md lists them, typed here (not read from the code).
TABLE_1 = ("M", "Iyy", "Ixx", "m1", "m2", "m3", "ks1", "ks2", "ks3", "cs1", "cs2", "cs3",
           "kt1", "kt2", "kt3", "ct1", "ct2", "ct3", "a", "b", "d", "e")
# The model's state order (docs/model.md §2), typed here: the columns of a state-feedback K.
STATE_ORDER = ("bounce", "pitch", "roll", "wheel_nose", "wheel_left", "wheel_right")
STATE_ORDER = STATE_ORDER + tuple(f"{s}_rate" for s in STATE_ORDER)


def law_systems() -> dict:
    """{law name: every System its builder can return}; the forced plants of the coupling audit and
    of the sampled controllers too."""
    return {
        "passive": [passive_system(c) for c in COUPLINGS],
        "pid": [pid_system(c, lag, servo) for c in COUPLINGS for lag in (True, False) for servo in ("quadratic", "linear")],
        "skyhook": [skyhook_system(c, lag, limit) for c in COUPLINGS for lag in (True, False) for limit in (True, False)],
        "state_feedback": [state_feedback_system(c) for c in COUPLINGS],
        "coupling_audit": [forced_system(c) for c in COUPLINGS],
        "sampled": [forced_plant_system(c) for c in COUPLINGS],
        "lqr": [forced_plant_system(c) for c in COUPLINGS],  # optimize.laws: sampled laws on the forced plant
        "mpc": [forced_plant_system(c) for c in COUPLINGS],
    }


ALL_SYSTEMS = [s for systems in law_systems().values() for s in systems]


def distinct_plant_values(fokker, seed=0) -> dict:
    """The Fokker's values, each scaled by its own random factor: no two entries equal (the preset
    has ks2 = ks3 and d = e, which would hide an exchange)."""
    rng = np.random.default_rng(seed)
    return {n: fokker[n] * rng.uniform(0.6, 1.6) for n in TABLE_1}


def test_every_registered_law_is_covered():
    assert set(LAWS) <= set(law_systems())


@pytest.mark.parametrize("system", ALL_SYSTEMS, ids=lambda s: s.name)
def test_names_are_complete_and_unique(system):
    names = system.parameter_names
    assert len(names) == system.n_parameters == system.ode.numel_in(3) == system.outputs.numel_in(3)
    assert len(set(names)) == len(names)
    assert names[:len(TABLE_1)] == TABLE_1 == PLANT_PARAMETER_NAMES
    assert [system.parameter_index(n) for n in names] == list(range(len(names)))


BUILD_OPTIONS = {  # every registered law's options, resolved (as the app layer passes them)
    "passive": {},
    "pid": {"gains": PidGains.preset("zn_paper"), "actuator": ActuatorSettings(servo_gain=(1.1e5, 2.2e5, 3.3e5)),
            "derivative_filter": 0.002, "tracking_time": 0.05},
    "skyhook": {"c_sky": np.array([7.6e4, 8.4e4, 9.1e4]), "F_max": None, "tau_v": 0.004, "coupling": "consistent"},
    "state_feedback": {"K": "skyhook", "coupling": "consistent"},
    **{law: {p.name: p.default for p in LAWS[law].parameters} for law in ("lqr", "mpc")},
}


@pytest.mark.parametrize("law", sorted(LAWS))
def test_built_vectors_are_what_their_names_say(law, fokker):
    """Each law's own vector builder puts every number under the name it belongs to."""
    closed = LAWS[law].build(fokker, BUILD_OPTIONS[law])
    values = closed.system.parameter_values(closed.parameters)
    assert list(values) == list(closed.system.parameter_names)
    assert {n: values[n] for n in TABLE_1} == {n: fokker[n] for n in TABLE_1}
    if law == "pid":
        assert [values[f"{k}_{g}"] for k in ("kp", "ki", "kd") for g in GEARS] == [0.1, 0.6, 0.6, 1.0, 190.0, 190.0,
                                                                                   0.0025, 0.0001, 0.0001]
        assert [values[f"servo_gain_{g}"] for g in GEARS] == [1.1e5, 2.2e5, 3.3e5]
        assert (values["derivative_filter"], values["tracking_time"], values["valve_sign"]) == (0.002, 0.05, 1.0)
    if law == "skyhook":
        assert [values[f"c_sky_{g}"] for g in GEARS] == [7.6e4, 8.4e4, 9.1e4]
        assert values["force_lag"] == 0.004 and all(np.isinf(values[f"force_limit_{g}"]) for g in GEARS)
    if law == "state_feedback":
        gain = np.array(closed.description["K"])
        assert [[values[f"K_{g}_{s}"] for s in STATE_ORDER] for g in GEARS] == gain.tolist()


@pytest.mark.parametrize("system", [passive_system(), pid_system(), skyhook_system(), state_feedback_system()],
                         ids=lambda s: s.name)
def test_vector_round_trip(system):
    base = np.arange(system.n_parameters, dtype=float) + 0.5
    for name in system.parameter_names:
        vector = system.parameter_vector(base, **{name: -7.25})
        assert system.parameter_value(vector, name) == -7.25
        changed = np.flatnonzero(vector != base)
        assert changed.tolist() == [system.parameter_index(name)]
    both = system.parameter_vector(base, {system.parameter_names[0]: 1.0}, **{system.parameter_names[-1]: 2.0})
    assert (both[0], both[-1]) == (1.0, 2.0)
    np.testing.assert_array_equal(both[1:-1], base[1:-1])
    assert system.parameter_values(base) == dict(zip(system.parameter_names, base))
    assert system.parameter_vector(base) is not base  # a copy: the base is never written
    np.testing.assert_array_equal(base, np.arange(system.n_parameters) + 0.5)


def test_unknown_names_and_wrong_lengths_are_refused():
    system = pid_system()
    base = np.zeros(system.n_parameters)
    with pytest.raises(KeyError) as error:
        system.parameter_index("kp_nos")
    message = str(error.value)
    assert "pid_consistent_lag" in message and "'kp_nos'" in message and "did you mean kp_nose" in message
    assert isinstance(error.value, ValueError) and isinstance(error.value, ParameterNameError)
    with pytest.raises(ParameterNameError, match="no parameter 'gain_nose'"):
        system.parameter_vector(base, gain_nose=1.0)
    with pytest.raises(ParameterNameError, match="no parameter 'kp_main'"):
        system.parameter_value(base, "kp_main")
    with pytest.raises(ValueError, match="41 entries, got shape"):
        system.parameter_vector(base[:22], kp_nose=1.0)
    with pytest.raises(ValueError, match="'passive_consistent': a parameter vector has 22 entries, got shape \\(41,\\)"):
        passive_system().parameter_vector(base)


def test_a_system_refuses_names_that_do_not_fit():
    passive = passive_system()
    fields = (passive.ode, passive.outputs, passive.n_states, passive.n_inputs, passive.n_parameters,
              passive.input_names, passive.output_names)
    with pytest.raises(ValueError, match="21 parameter names for 22"):
        System("x", *fields, TABLE_1[:-1])
    with pytest.raises(ValueError, match="repeated: ks1"):
        System("x", *fields, TABLE_1[:-1] + ("ks1",))
    with pytest.raises(ValueError, match="its ode takes 22"):
        System("x", passive.ode, passive.outputs, 12, 3, 23, passive.input_names, passive.output_names)
    unnamed = System("unnamed", *fields)  # still allowed: a System built elsewhere, without names
    with pytest.raises(ParameterNameError, match="'unnamed' has no parameter names"):
        unnamed.parameter_index("M")
    # a System is what it says of itself (graph, sizes and names; models.simulation.System.structure_key)
    assert unnamed == System("unnamed", *fields) and unnamed != System("unnamed", *fields, TABLE_1)


def test_ks2_by_name_is_the_left_strut_spring(fokker):
    """Closed form: with only the left wheel raised by δ from equilibrium (at rest), the left strut is
    compressed by δ and its spring alone acts on the fuselage: bounce acc = ks2 δ / M, pitch acc =
    b ks2 δ / Iyy, roll acc = −d ks2 δ / Ixx. Set ks2 by name: the new value is the one read."""
    system = passive_system()
    vector = system.parameter_vector(fokker.vector(), ks2=5.5e5)
    delta = 0.01
    for wheel, ks, lateral in ((4, 5.5e5, -fokker["d"]), (5, fokker["ks3"], fokker["e"])):
        x = np.zeros(12)
        x[wheel] = delta
        y = dict(zip(system.output_names, np.array(system.outputs(x, np.zeros(3), np.zeros(3), vector)).ravel()))
        assert y[f"strut_{GEARS[wheel - 3]}"] == pytest.approx(-delta, rel=1e-14)
        assert y["bounce_acc"] == pytest.approx(ks * delta / fokker["M"], rel=1e-12)
        assert y["pitch_acc"] == pytest.approx(fokker["b"] * ks * delta / fokker["Iyy"], rel=1e-12)
        assert y["roll_acc"] == pytest.approx(lateral * ks * delta / fokker["Ixx"], rel=1e-12)


def test_kp_nose_by_name_acts_on_the_nose_loop_only(fokker):
    """valve_cmd = σ (kp e + I + kd (e − v)/τ_d): raising kp_nose by Δ moves the nose valve command
    by σ Δ e_nose, e = −ṡ (no reference), and leaves both mains' commands as they were."""
    system = pid_system()
    base = system.parameter_vector(np.zeros(system.n_parameters), dict(zip(TABLE_1, fokker.vector())),
                                   **{f"{k}_{g}": v for k, v in (("kp", 0.3), ("ki", 2.0), ("kd", 1e-3)) for g in GEARS},
                                   **{f"servo_gain_{g}": 1e5 for g in GEARS}, **{f"valve_stroke_limit_{g}": 10.0 for g in GEARS},
                                   derivative_filter=0.002, valve_lag=0.004, valve_sign=-1.0, tracking_time=0.05)
    x = np.random.default_rng(3).normal(size=system.n_states) * 0.01
    w = np.zeros(6)

    def outputs(vector):
        return dict(zip(system.output_names, np.array(system.outputs(x, w, w, vector)).ravel()))

    before, after = outputs(base), outputs(system.parameter_vector(base, kp_nose=0.8))
    assert after["valve_cmd_nose"] - before["valve_cmd_nose"] == pytest.approx(
        -1.0 * 0.5 * -before["strut_rate_nose"], rel=1e-9)
    assert (after["valve_cmd_left"], after["valve_cmd_right"]) == (before["valve_cmd_left"], before["valve_cmd_right"])


@pytest.mark.parametrize("system", [s for law in ("passive", "coupling_audit", "sampled") for s in law_systems()[law]],
                         ids=lambda s: s.name)
def test_plant_names_are_the_entries_the_plant_reads(system, fokker):
    """The passive and the forced plant with every Table 1 entry set by name from distinct values:
    ẋ equals the oracle's at random states, ground inputs (and replayed forces)."""
    coupling = system.name.rsplit("_", 1)[1]
    rng = np.random.default_rng(1)
    for seed in range(3):
        values = distinct_plant_values(fokker, seed)
        vector = system.parameter_vector(np.zeros(system.n_parameters), values)
        x = rng.normal(size=12) * 0.01
        ground, ground_rate = rng.normal(size=3) * 0.01, rng.normal(size=3) * 0.1
        force = rng.normal(size=3) * 1e4 if system.n_inputs == 6 else np.zeros(3)
        w, w_rate = np.concatenate([ground, force])[:system.n_inputs], np.concatenate([ground_rate, np.zeros(3)])[:system.n_inputs]
        got = np.array(system.ode(x, w, w_rate, vector)).ravel()
        expected = np.concatenate([x[6:], oracle_accelerations(values, x[:6], x[6:], ground, ground_rate, force, coupling)])
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12 * np.max(np.abs(expected)))


PID_STRUCTURES = [("consistent", True), ("consistent", False), ("paper", True)]


@pytest.mark.parametrize("coupling,lag", PID_STRUCTURES)
def test_pid_names_are_the_entries_the_loop_reads(coupling, lag, fokker):
    """Every entry of the PID loop set by name from distinct values (per gear, per gain): ẋ equals
    the oracle's closed loop given the same numbers by meaning, off and on the valve limits (on
    them, each gear's limit is what its command is clipped to)."""
    system = pid_system(coupling, lag)
    values = distinct_plant_values(fokker, 4)
    gains = {"kp": (0.7, 3.1, 2.3), "ki": (11.0, 170.0, 90.0), "kd": (0.013, 0.0042, 0.0071)}
    actuator = {"servo_gain": (1.1e5, 2.3e5, 1.7e5), "stroke_limit": (0.3, 0.5, 0.7), "valve_lag": 0.004 if lag else 0.0,
                "valve_sign": -1, "coupling": coupling, "derivative_filter": 0.0021, "tracking_time": 0.047}
    named = {**values, **{f"{k}_{g}": gains[k][i] for k in gains for i, g in enumerate(GEARS)},
             **{f"servo_gain_{g}": actuator["servo_gain"][i] for i, g in enumerate(GEARS)},
             **{f"valve_stroke_limit_{g}": actuator["stroke_limit"][i] for i, g in enumerate(GEARS)},
             "derivative_filter": 0.0021, "valve_lag": 0.004, "valve_sign": -1.0, "tracking_time": 0.047}
    vector = system.parameter_vector(np.full(system.n_parameters, np.nan), named)
    assert np.all(np.isfinite(vector))  # every entry was named
    rng = np.random.default_rng(5)
    n = system.n_states
    for size in (1e-3, 1.0):  # 1e-3: valves inside their limits; 1: every command beyond its limit
        x = rng.normal(size=n) * size * np.concatenate([[0.02, 0.005, 0.005, 0.01, 0.01, 0.01], [1.0] * 6, [0.05] * (n - 12)])
        ground, ground_rate, reference_rate = rng.normal(size=3) * 0.01, rng.normal(size=3) * 0.1, rng.normal(size=3) * 0.1
        expected = oracle_closed_loop_rhs(0.0, x, values, ConstantRunway(ground, ground_rate), gains, actuator,
                                          reference_rate=lambda t: np.tile(reference_rate, (np.size(t), 1)))
        got = np.array(system.ode(x, np.concatenate([ground, np.zeros(3)]), np.concatenate([ground_rate, reference_rate]),
                                  vector)).ravel()
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12 * np.max(np.abs(expected)))
        y = dict(zip(system.output_names, np.array(system.outputs(x, np.zeros(6), np.zeros(6), vector)).ravel()))
        if size == 1.0:
            assert all(abs(y[f"valve_cmd_{g}"]) > actuator["stroke_limit"][i] for i, g in enumerate(GEARS))


@pytest.mark.parametrize("coupling,lag,limit", [("consistent", True, True), ("paper", False, False)])
def test_skyhook_names_are_the_entries_the_loop_reads(coupling, lag, limit, fokker):
    """F_cmd = −c_sky v per gear (v = T [u̇ θ̇ φ̇]), clipped to that gear's force limit, lagged by
    force_lag; the plant part equals the oracle's under that force."""
    system = skyhook_system(coupling, lag, limit)
    values = distinct_plant_values(fokker, 6)
    c_sky, force_limit, tau = np.array([7.6e4, 8.4e4, 9.1e4]), np.array([300.0, 500.0, 700.0]), 0.0037
    vector = system.parameter_vector(np.full(system.n_parameters, np.nan), values, force_lag=tau,
                                     **{f"c_sky_{g}": c_sky[i] for i, g in enumerate(GEARS)},
                                     **{f"force_limit_{g}": force_limit[i] for i, g in enumerate(GEARS)})
    rng = np.random.default_rng(7)
    x = rng.normal(size=system.n_states) * np.concatenate([[0.01] * 6, [0.1] * 6, [1e3] * (system.n_states - 12)])
    velocity = _attachment_matrix(values) @ x[6:9]
    command = -c_sky * velocity
    target = np.clip(command, -force_limit, force_limit) if limit else command
    assert not limit or np.all(np.abs(command) > force_limit)  # every gear clipped: each limit is seen
    force = x[12:15] if lag else target
    y = dict(zip(system.output_names, np.array(system.outputs(x, np.zeros(3), np.zeros(3), vector)).ravel()))
    np.testing.assert_allclose([y[f"force_cmd_{g}"] for g in GEARS], command, rtol=1e-12)
    xdot = np.array(system.ode(x, np.zeros(3), np.zeros(3), vector)).ravel()
    expected = oracle_accelerations(values, x[:6], x[6:12], np.zeros(3), np.zeros(3), force, coupling)
    np.testing.assert_allclose(xdot[6:12], expected, rtol=1e-9, atol=1e-12 * np.max(np.abs(expected)))
    if lag:
        np.testing.assert_allclose(xdot[12:15], (target - force) / tau, rtol=1e-12)


@pytest.mark.parametrize("coupling", COUPLINGS)
def test_state_feedback_names_are_the_entries_the_loop_reads(coupling, fokker):
    """K_<gear>_<state> by name, all 36 distinct: the force is −K x with K's rows the gears and its
    columns the model's state order typed here."""
    system = state_feedback_system(coupling)
    values = distinct_plant_values(fokker, 8)
    gain = (np.arange(36).reshape(3, 12) + 1.0) * 1e3
    named = {**values, **{f"K_{g}_{s}": gain[i, j] for i, g in enumerate(GEARS) for j, s in enumerate(STATE_ORDER)}}
    vector = system.parameter_vector(np.full(system.n_parameters, np.nan), named)
    x = np.random.default_rng(9).normal(size=12) * 0.01
    y = dict(zip(system.output_names, np.array(system.outputs(x, np.zeros(3), np.zeros(3), vector)).ravel()))
    np.testing.assert_allclose([y[f"force_{g}"] for g in GEARS], -gain @ x, rtol=1e-12)
    xdot = np.array(system.ode(x, np.zeros(3), np.zeros(3), vector)).ravel()
    expected = oracle_accelerations(values, x[:6], x[6:], np.zeros(3), np.zeros(3), -gain @ x, coupling)
    np.testing.assert_allclose(xdot[6:], expected, rtol=1e-9, atol=1e-12 * np.max(np.abs(expected)))


def test_ground_equilibrium_reads_the_plant_by_name(fokker):
    """Given its System, ground_equilibrium_state takes the geometry from a closed loop's vector by
    name: the same state as from the plant's own vector."""
    system = skyhook_system()
    values = distinct_plant_values(fokker, 10)
    vector = system.parameter_vector(np.zeros(system.n_parameters), values)
    ground = np.array([0.01, -0.02, 0.03])
    expected = ground_equilibrium_state(np.array([values[n] for n in TABLE_1]), ground)
    np.testing.assert_array_equal(ground_equilibrium_state(vector, ground, system), expected)
    # T of the state: every attachment on its ground
    np.testing.assert_allclose(_attachment_matrix(values) @ expected[:3], ground, rtol=1e-12)
