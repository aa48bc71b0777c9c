"""Exact discretisation (models/discretise.py) against SciPy's expm and closed forms."""
import numpy as np
import pytest
from scipy.linalg import expm as scipy_expm

from activegear.models.discretise import expm, zero_order_hold


@pytest.mark.parametrize("scale", [1e-3, 1.0, 50.0, 3e3])
def test_expm_matches_scipy(scale):
    rng = np.random.default_rng(7)
    m = rng.normal(size=(12, 12)) * scale / 12
    # e^M's relative condition number is ≥ ‖M‖ (3e3 at the largest scale): two accurate algorithms
    # differ by up to ~‖M‖·eps ≈ 7e-13 there (measured 2.6e-13 elementwise); rtol 1e-11 is 15× that.
    assert np.allclose(expm(m), scipy_expm(m), rtol=1e-11, atol=1e-13 * np.abs(scipy_expm(m)).max())


def test_zero_order_hold_of_a_mass_is_the_closed_form():
    """ẍ = u/m: Φ = [[1, Δt], [0, 1]], Γ = [Δt²/2m, Δt/m]."""
    dt, mass = 0.01, 2.0
    phi, gamma = zero_order_hold(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1 / mass]]), dt)
    assert np.allclose(phi, [[1, dt], [0, 1]], rtol=0, atol=1e-15)
    assert np.allclose(gamma.ravel(), [dt ** 2 / (2 * mass), dt / mass], rtol=1e-13, atol=0)


def test_zero_order_hold_of_a_first_order_lag():
    """ẋ = −x/τ + u/τ: Φ = e^{−Δt/τ}, Γ = 1 − e^{−Δt/τ}."""
    tau, dt = 0.004, 0.001
    phi, gamma = zero_order_hold(np.array([[-1 / tau]]), np.array([[1 / tau]]), dt)
    assert phi[0, 0] == pytest.approx(np.exp(-dt / tau), rel=1e-14)
    assert gamma[0, 0] == pytest.approx(1 - np.exp(-dt / tau), rel=1e-13)


def test_bad_matrix_is_refused():
    with pytest.raises(ValueError, match="square"):
        expm(np.ones((2, 3)))
    with pytest.raises(ValueError, match="finite"):
        expm(np.array([[np.nan]]))
