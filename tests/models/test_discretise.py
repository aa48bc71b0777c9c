"""models/discretise.py (SciPy's matrix functions, balanced) against closed forms, eigen forms and
the equations' own residuals: never against SciPy, which it calls."""
import numpy as np
import pytest

from activegear.models.discretise import balance, balanced_expm, expm, lyapunov, sylvester, zero_order_hold


@pytest.mark.parametrize("scale", [1e-3, 1.0, 50.0, 3e3])
def test_expm_of_a_symmetric_matrix_is_its_eigen_form(scale):
    """e^M = V diag(e^λ) Vᵀ for symmetric M (NumPy's eigh: an oracle independent of SciPy's expm).
    e^M's relative condition number is ≥ ‖M‖; the eigen form's own error is ~n·‖M‖·eps of the largest
    entry: rtol 1e-11 is over 10× both at ‖M‖ = 3e3 (measured below 1e-12)."""
    rng = np.random.default_rng(7)
    m = rng.normal(size=(12, 12)) * scale / 12
    m = 0.5 * (m + m.T)
    m -= np.linalg.eigvalsh(m).max() * np.eye(12)  # largest eigenvalue 0: e^M stays finite at any scale
    lam, v = np.linalg.eigh(m)
    ref = (v * np.exp(lam)) @ v.T
    assert np.allclose(expm(m), ref, rtol=1e-11, atol=1e-11 * np.abs(ref).max())


def test_expm_of_a_rotation_generator_is_the_rotation():
    w = 7.3
    e = expm(np.array([[0.0, w], [-w, 0.0]]))
    # the exponential's error grows as ‖M‖·eps (1.6e-15 here) times its squarings; measured 2.9e-14
    assert np.allclose(e, [[np.cos(w), np.sin(w)], [-np.sin(w), np.cos(w)]], rtol=0, atol=1e-13)


def test_balanced_expm_equals_the_exponential_of_a_badly_scaled_matrix():
    """A loop's units (1e4 N beside mm): M = D A D⁻¹ with D spanning 1e-6 … 1e6. e^M = D e^A D⁻¹
    exactly, so the balanced exponential must give D e^A D⁻¹ to the relative accuracy of e^A."""
    rng = np.random.default_rng(3)
    a = rng.normal(size=(8, 8))
    d = 10.0 ** np.linspace(-6, 6, 8)
    m = a * d[:, None] / d[None, :]
    ref = expm(a) * d[:, None] / d[None, :]
    got = balanced_expm(m)
    assert np.allclose(got / ref, 1.0, rtol=0, atol=1e-10)
    scale = balance(m)
    assert np.all(np.log2(scale) == np.round(np.log2(scale)))  # powers of 2: the similarity is exact


def test_lyapunov_and_sylvester_solve_their_equations():
    """Residuals against the equations themselves, relative to the terms' size (Bartels–Stewart is
    backward stable: ~n·eps·‖A‖‖P‖; 1e-10 is a margin of > 100 over that at n = 10)."""
    rng = np.random.default_rng(5)
    a = rng.normal(size=(10, 10)) - 6.0 * np.eye(10)
    b = rng.normal(size=(6, 6)) - 5.0 * np.eye(6)
    q = rng.normal(size=(10, 10))
    q = q @ q.T
    p = lyapunov(a, q)
    size = np.abs(a).max() * np.abs(p).max()
    assert np.abs(a @ p + p @ a.T + q).max() < 1e-10 * size
    assert np.allclose(p, p.T, rtol=0, atol=0)
    c = rng.normal(size=(10, 6))
    x = sylvester(a, b, c)
    assert np.abs(a @ x + x @ b.T + c).max() < 1e-10 * np.abs(a).max() * np.abs(x).max()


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
