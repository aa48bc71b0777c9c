"""models.linearise against independent references: the passive plant's state space against the NumPy
matrices of tests/oracle.py; the PID loop broken at one gear's actuator against an open loop assembled
here from the oracle's plant matrices and the PID/servo equations of docs/model.md §4–5 (the
describing-function servo N(A) = 8GA/(3π)); the closed loop's eigenvalues against the stability
verdict's own (models.stability); closing the broken loop gives back the closed loop; left/right
symmetry; one-line errors for what cannot be linearised.

Tolerances. Every compared entry is a sum of at most a few products of the model's numbers, computed
in double precision on both sides: its rounding error is below K·ε·(the sum of the magnitudes of its
terms), K ≈ 8 for the few operations here. `entry_bound` gives that bound (with K = 32, ×4 margin)
from the magnitudes alone. Frequency responses: first-order perturbation of C(jωI − A)⁻¹B by the
measured differences of the matrices plus both solves' backward error (n·ε·‖jωI − A‖), ×10.
Eigenvalues: each eigenvalue's condition number κ_i (left and right eigenvectors) times the measured
‖ΔA‖ plus both eigensolvers' backward error, ×10.
"""
import numpy as np
import pytest
from scipy import linalg
from scipy.optimize import linear_sum_assignment

from activegear.models.actuator import ActuatorSettings, default_servo_gain
from activegear.models.controllers import DEFAULT_DERIVATIVE_FILTER, DEFAULT_TRACKING_TIME, PidGains, describing_function_twin
from activegear.models.controllers import pid as P
from activegear.models.controllers import skyhook as S
from activegear.models.linearise import (PLANT_STATE_NAMES, LinearisationError, loop_model, plant_model, unit_of)
from activegear.models.parameters import load_parameters
from activegear.models.plant import PLANT_OUTPUT_NAMES
from activegear.models.stability import linearised_eigenvalues
from tests.oracle import first_order_matrices

GEARS = ("nose", "left", "right")
EPS = np.finfo(float).eps
ASYMMETRIC = {"M": 21000.0, "Iyy": 95e3, "Ixx": 70e3, "m1": 125.0, "m2": 250.0, "m3": 272.0,
              "ks1": 7.1e5, "ks2": 3.9e5, "ks3": 4.35e5, "cs1": 1.3e5, "cs2": 6.0e5, "cs3": 6.6e5,
              "kt1": 1.5e6, "kt2": 1.62e6, "kt3": 1.57e6, "ct1": 3900.0, "ct2": 4100.0, "ct3": 4300.0,
              "a": 7.9, "b": 1.9, "d": 3.6, "e": 4.1}


def entry_bound(values: dict) -> np.ndarray:
    """Per state row, a bound on |an entry of A or B| times the terms it sums: every entry of the
    plant's rate rows is a sum of ≤ 6 products of a stiffness or damping (or 1) and ≤ 2 lengths,
    over a mass: ≤ 6·L²·max(k, c, 1)/m_i, L = max(1, |a|, |b|, |d|, |e|, |d − e|)."""
    lengths = max(1.0, *(abs(values[k]) for k in "abde"), abs(values["d"] - values["e"]))
    biggest = max(1.0, *(values[f"{s}{i}"] for s in ("ks", "cs", "kt", "ct") for i in (1, 2, 3)))
    masses = np.array([values[k] for k in ("M", "Iyy", "Ixx", "m1", "m2", "m3")])
    rows = np.concatenate([np.ones(6), 6 * lengths ** 2 * biggest / masses])
    return 32 * EPS * rows


@pytest.mark.parametrize("coupling", ("consistent", "paper"))
@pytest.mark.parametrize("overrides", (None, ASYMMETRIC), ids=("fokker", "asymmetric"))
def test_plant_state_space_is_the_oracles(coupling, overrides):
    params = load_parameters(overrides=overrides)
    model = plant_model(params.vector(), (0.01, -0.02, 0.005), coupling)
    fo = first_order_matrices(params.values, coupling)
    bound = entry_bound(params.values)[:, None]
    assert model.state_names == PLANT_STATE_NAMES and model.output_names == PLANT_OUTPUT_NAMES
    assert model.input_names[:3] == ("force_nose", "force_left", "force_right")
    for ours, theirs, what in ((model.A, fo["A"], "A"), (model.B[:, :3], fo["B"], "B force"),
                               (model.B[:, 3:6], fo["B_g"], "B ug"), (model.B[:, 6:], fo["B_r"], "B ug_rate")):
        assert np.all(np.abs(ours - theirs) <= bound), what
    # outputs: accelerations are the rate rows' own; strut s = T x_b − x_w; tyre δ = u_g − x_w
    out = {n: i for i, n in enumerate(model.output_names)}
    for k, name in enumerate(("bounce_acc", "pitch_acc", "roll_acc")):
        assert np.all(np.abs(model.C[out[name]] - fo["A"][6 + k]) <= bound[6 + k])
        assert np.all(np.abs(model.D[out[name]] - np.hstack([fo["B"], fo["B_g"], fo["B_r"]])[6 + k]) <= bound[6 + k])
    v = params.values
    T = np.array([[1, -v["a"], -(v["d"] - v["e"])], [1, v["b"], -v["d"]], [1, v["b"], v["e"]]])
    for i, g in enumerate(GEARS):
        strut = np.zeros(12)
        strut[:3], strut[3 + i] = T[i], -1.0
        np.testing.assert_array_equal(model.C[out[f"strut_{g}"]], strut)
        np.testing.assert_array_equal(model.D[out[f"tyre_compression_{g}"], 3 + i], 1.0)
        assert model.D[out[f"force_{g}"], i] == 1.0
    # the operating point: static equilibrium on the given ground (nothing moves, nothing deflected)
    assert model.operating_point["residual"] <= 1e-9
    assert unit_of("tyre_force_nose") == "N" and model.input_units[6] == "m/s" and model.state_units[7] == "rad/s"


# ------------------------------------------------------------------------------------------------ the PID loop

def pid_loop(coupling="consistent", valve_sign=1, gains="zn_paper", valve_lag=0.004):
    params = load_parameters()
    settings = ActuatorSettings(servo_gain=tuple(default_servo_gain(params.static_state()["strut_load"])),
                                valve_lag=valve_lag, valve_sign=valve_sign, coupling=coupling)
    built = P.build(params, {"gains": PidGains.preset(gains), "actuator": settings,
                             "derivative_filter": DEFAULT_DERIVATIVE_FILTER, "tracking_time": DEFAULT_TRACKING_TIME})
    return params, settings, built


def independent_open_loop(params, settings, gains: PidGains, amplitude, gear: str):
    """The PID loop (valve lag on) with F = N(A)·l, broken at gear `gear`'s force, written from
    docs/model.md §4–5 on the oracle's plant: state [q, q̇, I, v, l]; e = −(T q̇_b − q̇_w) (no reference);
    u = kp e + I + kd (e − v)/τ_d; İ = ki e (inside the valve limit σ·sat(σu) = u: no back-calculation);
    τ_d v̇ = e − v; τ_v l̇ = σu − l; F_i = N_i l_i (i ≠ g), F_g = force_in; output −N_g l_g."""
    fo = first_order_matrices(params.values, settings.coupling)
    v = params.values
    T = np.array([[1, -v["a"], -(v["d"] - v["e"])], [1, v["b"], -v["d"]], [1, v["b"], v["e"]]])
    kp, ki, kd = (np.array(x) for x in (gains.kp, gains.ki, gains.kd))
    tau_d, tau_v, sigma = DEFAULT_DERIVATIVE_FILTER, settings.valve_lag, settings.valve_sign
    n_gain = 8 * np.array(settings.servo_gain) * np.asarray(amplitude) / (3 * np.pi)
    n = 21
    e = np.zeros((3, n))
    e[:, 6:9], e[:, 9:12] = -T, np.eye(3)
    sel = {k: np.eye(3, n, 12 + 3 * j) for j, k in enumerate(("I", "v", "l"))}
    u = (kp + kd / tau_d)[:, None] * e + sel["I"] - (kd / tau_d)[:, None] * sel["v"]
    j = GEARS.index(gear)
    closed = np.diag(np.where(np.arange(3) == j, 0.0, n_gain))
    a = np.zeros((n, n))
    a[:12, :12] = fo["A"]
    a[:12, 18:21] = fo["B"] @ closed
    a[12:15] = ki[:, None] * e
    a[15:18] = (e - sel["v"]) / tau_d
    a[18:21] = (sigma * u - sel["l"]) / tau_v
    b = np.zeros((n, 1))
    b[:12, 0] = fo["B"][:, j]
    c = -n_gain[j] * sel["l"][j:j + 1]
    return a, b, c, np.zeros((1, 1))


def rounding_bounds(params, a, b, c):
    """Entrywise rounding bounds of the open loop's A, B, C (independent_open_loop's realisation): the
    plant rows as entry_bound, the law's rows (a few products of gains and 1/τ) 64ε of their row's
    largest entry; B one division and C one product: 64ε of the entry."""
    law_rows = 64 * EPS * np.maximum(1.0, np.abs(a[12:]).max(axis=1))
    bound_a = np.concatenate([entry_bound(params.values), law_rows])[:, None] * np.ones_like(a)
    return bound_a, 64 * EPS * np.abs(b), 64 * EPS * np.abs(c)


def response(a, b, c, d, omega):
    return np.array([(c @ np.linalg.solve(1j * w * np.eye(a.shape[0]) - a, b) + d)[0, 0] for w in omega])


def response_bound(a, b, c, da, db, dc, omega):
    """10 × the first-order bound of |Δ(C(jωI − A)⁻¹B)| for entrywise perturbation bounds ΔA, ΔB, ΔC,
    componentwise (|CR|·ΔA·|RB| + ΔC·|RB| + |CR|·ΔB, R = (jωI − A)⁻¹), plus each solve's normwise
    backward error 2n·ε·‖jωI − A‖ times ‖CR‖·‖RB‖."""
    out = []
    for w in omega:
        m = 1j * w * np.eye(a.shape[0]) - a
        r = np.linalg.inv(m)
        cr, rb = np.abs(c @ r), np.abs(r @ b)
        solve = 2 * a.shape[0] * EPS * np.linalg.norm(m, 2) * np.linalg.norm(cr, 2) * np.linalg.norm(rb, 2)
        out.append(10 * float((cr @ da @ rb + dc @ rb + cr @ db).max() + solve))
    return np.array(out)


OMEGA = np.array([0.05, 0.5, 2.0, 5.0, 20.0, 100.0, 1e3, 1e4])  # rad/s: body modes to beyond the valve's pole


@pytest.mark.parametrize("coupling", ("consistent", "paper"))
@pytest.mark.parametrize("gear", GEARS)
def test_broken_pid_loop_is_the_independent_open_loop(coupling, gear):
    params, settings, built = pid_loop(coupling)
    amplitude = np.array([0.05, 0.85, 0.6])
    model = loop_model(built.system, built.parameters, coupling=coupling, loop="open", gear=gear,
                       valve_amplitude=amplitude).select([f"force_in_{gear}"], [f"loop_return_{gear}"])
    a, b, c, d = independent_open_loop(params, settings, PidGains.preset("zn_paper"), amplitude, gear)
    # the same realisation (state order plant, I, v, l): entries within their rounding bound
    bound_a, bound_b, bound_c = rounding_bounds(params, a, b, c)
    assert np.all(np.abs(model.A - a) <= bound_a)
    assert np.all(np.abs(model.B - b) <= bound_b) and np.all(np.abs(model.C - c) <= bound_c)
    assert np.all(model.D == 0)
    ours, theirs = model.frequency_response(OMEGA)[:, 0, 0], response(a, b, c, d, OMEGA)
    # the response's tolerance from the rounding bounds (not from the measured differences)
    tolerance = response_bound(a, b, c, bound_a, bound_b, bound_c, OMEGA)
    assert np.all(np.abs(ours - theirs) <= tolerance), (np.abs(ours - theirs), tolerance)
    assert np.max(np.abs(theirs)) > 1e-4  # the loop is not trivially zero (nose at A = 0.05: |L| ≈ 7e-4)


def matched(ours, theirs):
    cost = np.abs(np.asarray(ours)[:, None] - np.asarray(theirs)[None, :])
    rows, cols = linear_sum_assignment(cost)
    return np.asarray(ours)[rows], np.asarray(theirs)[cols]


def assert_same_spectrum(a_ours, a_theirs, reported=None):
    """Eigenvalues of A_ours equal those of A_theirs (or the list `reported` computed from it) within
    κ_i (‖ΔA‖ + 2nε‖A‖) × 10; the exact zero eigenvalues (integral terms, defective: κ unbounded) by
    their count and size instead."""
    n = a_theirs.shape[0]
    lam, left, right = linalg.eig(a_theirs, left=True, right=True)
    if reported is not None:  # the same spectrum as reported (each matched to its computed twin)
        assert len(reported) == n
        computed, reported = matched(lam, reported)
        order = [list(lam).index(r) for r in computed]
        lam, left, right = reported, left[:, order], right[:, order]
    kappa = np.linalg.norm(left, axis=0) * np.linalg.norm(right, axis=0) / np.abs(np.sum(left.conj() * right, axis=0))
    scale = np.linalg.norm(a_theirs, 2)
    delta = np.linalg.norm(a_ours - a_theirs, 2) + 2 * n * EPS * scale
    mine, ref = matched(np.linalg.eigvals(a_ours), lam)
    kappa = kappa[[list(lam).index(r) for r in ref]]
    zero = np.abs(ref) <= 1e-9 * scale
    assert np.all(np.abs(mine - ref)[~zero] <= 10 * kappa[~zero] * delta)
    assert np.all(np.abs(mine[zero]) <= 1e-9 * scale)


@pytest.mark.parametrize("amplitude", (None, 0.3, 1.0))
def test_closed_loop_eigenvalues_are_the_verdicts(amplitude):
    params, settings, built = pid_loop()
    model = loop_model(built.system, built.parameters, loop="closed", valve_amplitude=amplitude)
    if amplitude is None:
        reference = (built.system, built.parameters)
        assert model.notes and "zero slope" in model.notes[0]
    else:
        reference = describing_function_twin(built.system, built.parameters, np.full(3, amplitude))
    from activegear.models.stability import linearisation
    a_verdict = np.array(linearisation(reference[0])(np.zeros(reference[0].n_states), np.zeros(6), reference[1])[0])
    assert_same_spectrum(model.A, a_verdict)
    ours, theirs = matched(model.eigenvalues(), linearised_eigenvalues(*reference))
    assert np.max(np.abs(ours - theirs)) <= 1e-6 * np.max(np.abs(theirs))  # the verdict's own list, to its print


@pytest.mark.parametrize("law", ("pid", "skyhook"))
def test_closing_the_broken_loop_gives_the_closed_loop(law):
    """u = −y on force_in/loop_return restores the loop: A_open − B C = A_closed, at every gear."""
    if law == "pid":
        _, _, built = pid_loop()
        kwargs = {"valve_amplitude": 0.7}
    else:
        params = load_parameters()
        system = S.skyhook_system("consistent", True, False)
        vector = S.skyhook_parameter_vector(params, S.design_damping(params), None, 0.004)
        built, kwargs = type("B", (), {"system": system, "parameters": vector}), {}
    closed = loop_model(built.system, built.parameters, loop="closed", **kwargs)
    for g in GEARS:
        broken = loop_model(built.system, built.parameters, loop="open", gear=g, **kwargs)
        siso = broken.select([f"force_in_{g}"], [f"loop_return_{g}"])
        restored = siso.A - siso.B @ siso.C / (1.0 + siso.D[0, 0])
        scale = np.abs(closed.A).max()
        np.testing.assert_allclose(restored, closed.A, rtol=0, atol=64 * EPS * scale)
        # the other outputs of the broken loop: the closed loop's with gear g's force put in
        assert broken.output_names[1:] == closed.output_names


def test_left_and_right_loops_are_mirror_images():
    """The Fokker preset's mains are identical and placed symmetrically (d = e): the loop broken at
    the left gear has the frequency response of the one broken at the right."""
    params, _, built = pid_loop()
    assert params.values["d"] == params.values["e"]
    responses = {g: loop_model(built.system, built.parameters, loop="open", gear=g, valve_amplitude=0.5)
                 .select([f"force_in_{g}"], [f"loop_return_{g}"]).frequency_response(OMEGA)[:, 0, 0] for g in ("left", "right")}
    assert np.all(np.abs(responses["left"] - responses["right"]) <= 1e-9 * np.abs(responses["left"]))


def test_small_signal_pid_loop_has_zero_gain():
    """F = G·l|l| has zero slope at l = 0: linearised at equilibrium the PID's loop passes no force."""
    _, _, built = pid_loop()
    model = loop_model(built.system, built.parameters, loop="open", gear="left")
    siso = model.select(["force_in_left"], ["loop_return_left"])
    assert np.all(siso.C == 0) and siso.D[0, 0] == 0
    assert "zero slope" in model.notes[0]
    assert "valve_left" in model.state_names and "pid_integral_nose" in model.state_names


@pytest.mark.parametrize("kwargs, key, allowed", [
    ({"loop": "opened"}, "loop", "closed, open"),
    ({"loop": "open", "gear": "tail"}, "gear", "nose, left, right"),
    ({"loop": "closed", "valve_amplitude": -1.0}, "valve_amplitude", "positive"),
])
def test_bad_arguments_are_one_line_naming_what_is_allowed(kwargs, key, allowed):
    _, _, built = pid_loop()
    with pytest.raises(LinearisationError) as info:
        loop_model(built.system, built.parameters, **kwargs)
    text = str(info.value)
    assert "\n" not in text and text.startswith(key) and allowed in text


def test_bad_signal_names_are_one_line_listing_the_allowed():
    model = plant_model(load_parameters().vector())
    for kwargs, what in (({"inputs": ["force_tail"]}, "inputs"), ({"outputs": ["bounce", "lift"]}, "outputs")):
        with pytest.raises(LinearisationError) as info:
            model.select(**kwargs)
        text = str(info.value)
        assert "\n" not in text and text.startswith(what) and "allowed: " in text and "force_nose" in text or "bounce_acc" in text


def test_valve_amplitude_refused_without_a_quadratic_servo():
    params = load_parameters()
    system = S.skyhook_system("consistent", True, False)
    vector = S.skyhook_parameter_vector(params, S.design_damping(params), None, 0.004)
    with pytest.raises(LinearisationError, match="valve_amplitude"):
        loop_model(system, vector, loop="closed", valve_amplitude=0.5)


def test_a_system_without_force_outputs_cannot_be_broken():
    import casadi as ca

    from activegear.models.simulation import System, passive_system

    passive = passive_system("consistent")
    x, w, wr = ca.SX.sym("x", 12), ca.SX.sym("w", 3), ca.SX.sym("wr", 3)
    p = ca.SX.sym("p", passive.n_parameters)
    bare = System("bare", passive.ode, ca.Function("bare_outputs", [x, w, wr, p], [x[:3]]), 12, 3, passive.n_parameters,
                  passive.input_names, ("bounce", "pitch", "roll"), passive.parameter_names)
    with pytest.raises(LinearisationError, match=r"^loop: System 'bare' has no outputs force_nose, .*\(allowed: closed\)$"):
        loop_model(bare, load_parameters().vector(), loop="open", gear="nose")
    assert loop_model(bare, load_parameters().vector(), loop="closed").C.shape == (3, 12)
