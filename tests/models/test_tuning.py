"""Ziegler–Nichols ultimate gain: a loop with a known answer, the rules, and the aircraft's loops."""
import numpy as np
import pytest
from scipy import optimize

from activegear.models.parameters import load_parameters
from activegear.models.tuning import describing_gain, gear_loop, ultimate_gain, zn_gains
from tests.oracle import oracle_matrices


def third_order_lag_loop(k):
    """Unity-feedback P loop on 1/(s + 1)³: Ku = 8, ωu = √3 exactly."""
    a = np.array([[-1.0, 1.0, 0.0], [0.0, -1.0, 1.0], [0.0, 0.0, -1.0]])
    return a - k * np.outer([0.0, 0.0, 1.0], [1.0, 0.0, 0.0])


def test_ultimate_gain_of_a_known_loop():
    result = ultimate_gain(third_order_lag_loop)
    assert result.finite
    assert result.ku == pytest.approx(8.0, rel=1e-6)  # the issue asks 2 %; bisection gives ~1e-10
    assert result.pu == pytest.approx(2 * np.pi / np.sqrt(3), rel=1e-6)


def test_ultimate_gain_of_three_distinct_lags():
    """1/((s + 1)(s + 2)(s + 3)): Ku = 60, ωu = √11 (Routh)."""
    def loop(k):
        a = np.array([[-1.0, 1.0, 0.0], [0.0, -2.0, 1.0], [0.0, 0.0, -3.0]])
        return a - k * np.outer([0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    result = ultimate_gain(loop)
    assert result.ku == pytest.approx(60.0, rel=1e-6) and result.omega == pytest.approx(np.sqrt(11), rel=1e-6)


def test_no_ultimate_gain_for_a_first_order_loop():
    result = ultimate_gain(lambda k: np.array([[-1.0 - k]]), k_max=1e4)
    assert not result.finite and "no gain" in result.reason


def test_unstable_at_zero_gain_is_reported():
    assert not ultimate_gain(lambda k: np.array([[0.5 - k]])).finite


def test_classic_rules():
    from activegear.models.tuning import UltimateGain
    rules = zn_gains(UltimateGain(True, ku=10.0, pu=2.0, omega=np.pi))
    assert rules["P"] == {"kp": 5.0, "ki": 0.0, "kd": 0.0}
    assert rules["PI"]["kp"] == pytest.approx(4.5) and rules["PI"]["ki"] == pytest.approx(4.5 / (2.0 / 1.2))
    assert rules["PID"] == pytest.approx({"kp": 6.0, "ki": 6.0, "kd": 1.5})


def test_describing_function_of_the_quadratic_servo():
    """Fundamental of sin θ|sin θ|: (1/π)∫ sin²θ|sin θ| dθ = 8/(3π)."""
    # The trapezoid rule over one period is the mean of the periodic integrand on a uniform grid; the
    # integrand's kinks at 0 and π (|sin θ|³ is C²) leave an O(h⁴) error: ≈ 1e-19 at h = 2π/200 000.
    theta = np.arange(200000) * (2 * np.pi / 200000)
    b1 = 2.0 * np.mean(np.sin(theta) * np.abs(np.sin(theta)) * np.sin(theta))
    assert describing_gain(1.0, 1.0) == pytest.approx(b1, rel=1e-8)
    assert describing_gain(3.0, 0.5) == pytest.approx(1.5 * b1, rel=1e-8)


@pytest.mark.parametrize("valve_lag", [0.0, 0.004])
def test_aircraft_loops_have_no_ultimate_gain_with_the_damping_sign(valve_lag):
    p = load_parameters()
    loop = gear_loop(p, "left", 2e4, 1.0, valve_lag, valve_sign=1)
    assert not ultimate_gain(loop).finite


def test_aircraft_loop_with_the_papers_sign_has_one_that_scales_with_the_servo():
    """Ku·N(A) is a property of the plant and lag only: doubling G or A halves Ku."""
    p = load_parameters()
    one = ultimate_gain(gear_loop(p, "left", 2e4, 1.0, 0.004, valve_sign=-1))
    two = ultimate_gain(gear_loop(p, "left", 4e4, 1.0, 0.004, valve_sign=-1))
    half_amplitude = ultimate_gain(gear_loop(p, "left", 2e4, 0.5, 0.004, valve_sign=-1))
    assert one.finite
    assert two.ku == pytest.approx(one.ku / 2, rel=1e-6) and two.pu == pytest.approx(one.pu, rel=1e-6)
    assert half_amplitude.ku == pytest.approx(2 * one.ku, rel=1e-6)
    assert half_amplitude.pu == pytest.approx(one.pu, rel=1e-6)


# ---------------------------------------------------------------- an independent oracle: Nyquist

def nyquist_ultimate(values: dict, gear: str, servo_gain: float, amplitude: float, valve_lag: float,
                     valve_sign: int, coupling: str = "consistent"):
    """(Ku, ωu) of the same P loop by the Nyquist criterion, from tests/oracle.py's matrices and
    nothing of models.tuning or models.plant: with H(s) = s·c·(M s² + C s + K)⁻¹ B_a,i the strut
    rate per newton of gear i, c = [T_i, −e_i], and the describing gain N = 8GA/(3π), the loop is
    1 + k L0(s) = 0, L0(s) = σ N H(s) / (1 + τ_v s). Ku is the smallest −1/L0(jω) over the
    frequencies where L0(jω) crosses the negative real axis (Im L0 = 0 by brentq on a log grid;
    L0(0) = 0, so no real pole crosses at ω = 0). None where it never crosses there."""
    mass, damping, stiffness, _, b_active = oracle_matrices(values, coupling)
    a, b, d, e = values["a"], values["b"], values["d"], values["e"]
    attachment = np.array([[1.0, -a, -(d - e)], [1.0, b, -d], [1.0, b, e]])
    i = ("nose", "left", "right").index(gear)
    c = np.concatenate([attachment[i], -np.eye(3)[i]])
    describing = 8.0 * servo_gain * amplitude / (3.0 * np.pi)

    def open_loop(w):
        s = 1j * w
        return valve_sign * describing * s * (c @ np.linalg.solve(mass * s * s + damping * s + stiffness,
                                                                   b_active[:, i])) / (1.0 + valve_lag * s)

    w = np.logspace(-1, 5, 3001)
    imag = np.array([open_loop(x).imag for x in w])
    best = None
    for j in np.nonzero(np.sign(imag[:-1]) * np.sign(imag[1:]) < 0)[0]:
        crossing = optimize.brentq(lambda x: open_loop(x).imag, w[j], w[j + 1], xtol=1e-13, rtol=1e-14)
        real = open_loop(crossing).real
        if real < 0 and (best is None or -1.0 / real < best[0]):
            best = (-1.0 / real, crossing)
    return best


# Measured agreement of the eigenvalue bisection with the Nyquist crossing: ≤ 5e-10 in Ku and Pu.
# With G = 2e4 N and A = 1, Ku (Pu) is: nose 8.651 (0.0476 s) without lag, 8.865 (0.341 s) with the
# 4-ms lag; left 37.02 (0.807 s), 36.96 (0.918 s). The lag moves Pu by 14–600 %.
NYQUIST_CASES = [(gear, lag, sign, coupling) for gear in ("nose", "left") for lag in (0.0, 0.004)
                 for sign, coupling in ((-1, "consistent"), (1, "paper"), (-1, "paper"))]


@pytest.mark.parametrize("gear, valve_lag, valve_sign, coupling", NYQUIST_CASES)
def test_ultimate_gain_and_period_equal_the_nyquist_crossing(gear, valve_lag, valve_sign, coupling):
    p = load_parameters()
    expected = nyquist_ultimate(p.values, gear, 2e4, 1.0, valve_lag, valve_sign, coupling)
    result = ultimate_gain(gear_loop(p, gear, 2e4, 1.0, valve_lag, valve_sign, coupling))
    if expected is None:  # the left main under the paper's coupling and sign −1: no crossing
        assert not result.finite, result
        return
    ku, omega = expected
    assert result.finite, result.reason
    assert result.ku == pytest.approx(ku, rel=1e-7)
    assert result.omega == pytest.approx(omega, rel=1e-7)
    assert result.pu == pytest.approx(2 * np.pi / omega, rel=1e-7)


@pytest.mark.parametrize("valve_lag", [0.0, 0.004])
def test_damping_sign_has_no_nyquist_crossing_either(valve_lag):
    """The independent check of test_aircraft_loops_have_no_ultimate_gain_with_the_damping_sign."""
    p = load_parameters()
    for gear in ("nose", "left"):
        assert nyquist_ultimate(p.values, gear, 2e4, 1.0, valve_lag, 1) is None
