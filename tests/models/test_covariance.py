"""models.covariance: the stationary covariance of a linear loop on the shaping-filter runway.

Oracles: SciPy's solve_continuous_lyapunov on the same augmented system; a closed form (a first-order
lag on the Ornstein–Uhlenbeck profile); the frequency-domain quadrature with the exact delay
(`spectral_rms`); long exact-path simulations over many seeds (their mean within its standard error);
CasADi AD against central finite differences.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from activegear.models import covariance as cv
from activegear.models.comfort import weight_signal
from activegear.models.exact import affine_terms
from activegear.models.parameters import load_parameters
from activegear.models.runway import GearTrack
from activegear.models.runway_random import SHAPING_ALPHA, ShapingFilterRunway
from activegear.models.simulation import System, TimeGrid, passive_system, simulate

SIGMA_E = 0.032
PARAMS = load_parameters()
P = PARAMS.vector()
FINITE = ("bounce", "pitch", "bounce_acc", "pitch_acc", "wheel_nose", "wheel_left", "strut_nose", "strut_left",
          "strut_rate_nose", "strut_rate_left", "tyre_compression_nose", "tyre_compression_left")


def lag_system() -> System:
    """ẋ = b (u_nose − x); outputs x, ẋ and the runway rate (a white-noise feedthrough)."""
    x, w, wd, p = ca.SX.sym("x", 1), ca.SX.sym("w", 3), ca.SX.sym("wd", 3), ca.SX.sym("p", 3)
    xdot = p[0] * (w[0] - x)
    ode = ca.Function("lag_ode", [x, w, wd, p], [xdot])
    out = ca.Function("lag_out", [x, w, wd, p], [ca.vertcat(x, xdot, wd[0])])
    return System("test_lag", ode, out, 1, 3, 3, ("ug_nose", "ug_left", "ug_right"), ("x", "xdot", "rate"),
                  ("b", "a", "b_wheelbase"))


def test_closed_form_first_order_lag():
    """var x = σ² b/(b + αV) for a first-order lag on the OU profile (and var ẋ = b² (σ² − 2 cov(x, z) + var x))."""
    system = lag_system()
    b, v, alpha, sigma = 3.0, 10.0, 0.127, 0.02
    r = cv.stationary_rms(system, [b, 1.0, 1.0], v, sigma, alpha, "same")
    a = alpha * v
    var_x = sigma**2 * b / (a + b)
    cov_xz = sigma**2 * b / (a + b)  # E[x z] = b σ²/(a + b) for the OU input
    assert r["rms"]["x"] == pytest.approx(np.sqrt(var_x), rel=1e-12)
    assert r["rms"]["xdot"] == pytest.approx(b * np.sqrt(sigma**2 - 2 * cov_xz + var_x), rel=1e-12)
    assert r["rms"]["rate"] == np.inf and r["infinite"] == ["rate"]


@pytest.mark.parametrize("mapping", ["same", "independent", "delayed"])
def test_against_scipy_lyapunov(mapping):
    scipy_linalg = pytest.importorskip("scipy.linalg")
    system = passive_system()
    r = cv.stationary_rms(system, P, 5.0, SIGMA_E, SHAPING_ALPHA, mapping, pade_order=8)
    aug = cv.augmented(system, P, 5.0, SIGMA_E, SHAPING_ALPHA, mapping, pade_order=8)
    cov = scipy_linalg.solve_continuous_lyapunov(aug["A"], -aug["B"] @ aug["B"].T)
    var = np.diag(aug["C"] @ cov @ aug["C"].T)
    # rel=1e-8: the difference is SciPy's own forward error (its Newton correction L⁻¹(Res) accounts
    # for all of it, measured ≤ 2.8e-11 of the RMS on these three mappings), 350× below.
    for i, name in enumerate(system.output_names):
        if name.startswith("tyre_force"):
            assert r["rms"][name] == np.inf  # ct·u̇_g: a white-noise feedthrough
        elif np.sqrt(abs(var[i])) < 1e-6:  # zero by symmetry (roll under one track) or no actuator (force)
            assert r["rms"][name] < 1e-6, name
        else:
            assert r["rms"][name] == pytest.approx(np.sqrt(var[i]), rel=1e-8), name
    # the weighted accelerations: the loop with the analogue Wk appended, solved by SciPy
    a_f, b_f, c_f, _ = cv.weighting_state_space("Wk")
    n = aug["A"].shape[0]
    row = system.output_names.index("bounce_acc")
    big = np.block([[aug["A"], np.zeros((n, a_f.shape[0]))], [b_f @ aug["C"][row:row + 1], a_f]])
    noise = np.vstack([aug["B"], np.zeros((a_f.shape[0], aug["B"].shape[1]))])
    cov_w = scipy_linalg.solve_continuous_lyapunov(big, -noise @ noise.T)
    c = np.hstack([np.zeros(n), c_f[0]])
    assert r["a_w"]["z"] == pytest.approx(np.sqrt(c @ cov_w @ c), rel=1e-8)


def test_weighting_state_space_matches_iso_formula():
    f = np.logspace(-1, np.log10(80.0), 60)
    for name in ("Wk", "We", "Wd"):
        assert cv.weighting_magnitude_check(name, f) < 1e-12


@pytest.mark.slow
def test_batch_equals_single_cases():
    system = passive_system()
    rng = np.random.default_rng(3)
    vectors = np.tile(P, (5, 1))
    for name in ("ks2", "cs2", "ks1"):
        vectors[:, system.parameter_index(name)] *= rng.uniform(0.5, 1.5, 5)
    batch = cv.stationary_rms_batch(system, vectors, 8.0, SIGMA_E, SHAPING_ALPHA, "independent")
    for k in range(5):
        one = cv.stationary_rms(system, vectors[k], 8.0, SIGMA_E, SHAPING_ALPHA, "independent")
        for name in FINITE:
            assert batch["rms"][name][k] == pytest.approx(one["rms"][name], rel=1e-12)
        assert batch["a_v"][k] == pytest.approx(one["a_v"], rel=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("mapping", ["same", "delayed"])
def test_casadi_function_matches_numpy_and_its_gradient_matches_finite_differences(mapping):
    system = passive_system()
    f = cv.covariance_function(system, mapping, 8)
    var, var_w = (np.array(v).ravel() for v in f(P, 10.0, SIGMA_E, SHAPING_ALPHA))
    r = cv.stationary_rms(system, P, 10.0, SIGMA_E, SHAPING_ALPHA, mapping, pade_order=8)
    for i, name in enumerate(system.output_names):
        if name in FINITE:
            assert np.sqrt(var[i]) == pytest.approx(r["rms"][name], rel=1e-7), name
        if name.startswith("tyre_force"):
            assert var[i] == np.inf
    assert np.sqrt(var_w[0]) == pytest.approx(r["a_w"]["z"], rel=1e-7)
    # ∂ RMS(bounce_acc) / ∂ cs2 and ∂ a_w,z / ∂ ks2 by AD against central differences
    p = ca.MX.sym("p", system.n_parameters)
    v_out, w_out = f(p, 10.0, SIGMA_E, SHAPING_ALPHA)
    row = system.output_names.index("bounce_acc")
    metric = ca.vertcat(ca.sqrt(v_out[row]), ca.sqrt(w_out[0]))
    grad = ca.Function("grad", [p], [ca.jacobian(metric, p)])
    g = np.array(grad(P))
    for col, name in ((0, "cs2"), (1, "ks2"), (0, "kt1"), (1, "a")):
        i = system.parameter_index(name)
        h = 1e-5 * P[i]
        plus, minus = P.copy(), P.copy()
        plus[i] += h
        minus[i] -= h
        fp = cv.stationary_rms(system, plus, 10.0, SIGMA_E, SHAPING_ALPHA, mapping, pade_order=8)
        fm = cv.stationary_rms(system, minus, 10.0, SIGMA_E, SHAPING_ALPHA, mapping, pade_order=8)
        key = (lambda d: d["rms"]["bounce_acc"]) if col == 0 else (lambda d: d["a_w"]["z"])
        fd = (key(fp) - key(fm)) / (2 * h)
        assert g[col, i] == pytest.approx(fd, rel=1e-5, abs=1e-9 * abs(key(r)) / P[i]), name


@pytest.mark.slow
def test_pade_error_decreases_with_order():
    """Against the exact delay (frequency-domain quadrature) at 20 m/s (τ = 0.485 s)."""
    system = passive_system()
    ref = cv.spectral_rms(system, P, 20.0, SIGMA_E, SHAPING_ALPHA, "delayed", points_per_rad=3.0)
    same = cv.spectral_rms(system, P, 20.0, SIGMA_E, SHAPING_ALPHA, "same", points_per_rad=3.0)
    exact_same = cv.stationary_rms(system, P, 20.0, SIGMA_E, SHAPING_ALPHA, "same")
    names = ("bounce", "pitch", "bounce_acc", "pitch_acc", "strut_nose", "strut_left")
    quadrature = max(abs(same[n] / exact_same["rms"][n] - 1) for n in names)
    assert quadrature < 1e-4  # the quadrature itself, where the Lyapunov answer is exact
    errors = []
    for order in (4, 8, 24, 32):
        r = cv.stationary_rms(system, P, 20.0, SIGMA_E, SHAPING_ALPHA, "delayed", pade_order=order)
        errors.append(max(abs(r["rms"][n] / ref[n] - 1) for n in names))
    assert all(b < a for a, b in zip(errors, errors[1:])), errors
    assert errors[-1] < 2e-3


def test_pade_realisation_is_all_pass_and_close_to_the_delay():
    for order in (1, 4, 9, 16):
        a, b, c, d = cv.pade_delay(order)
        for wt in (0.1, 1.0, 3.0):
            h = (c @ np.linalg.solve(1j * wt * np.eye(a.shape[0]) - a, b) + d)[0, 0]
            assert abs(h) == pytest.approx(1.0, abs=1e-9)
        if order >= 4:
            h = (c @ np.linalg.solve(0.5j * np.eye(a.shape[0]) - a, b) + d)[0, 0]
            assert abs(h - np.exp(-0.5j)) < 1e-3
    with pytest.raises(ValueError, match="pade_order"):
        cv.pade_delay(0)


def test_interpolated_model_tends_to_the_filter_as_the_spacing_shrinks():
    """The knots' interpolant cuts the spectrum above V/Δξ: its RMS approaches the filter's as Δξ → 0."""
    system = passive_system()
    cont = cv.stationary_rms(system, P, 5.0, SIGMA_E, SHAPING_ALPHA, "same")["rms"]
    gaps = []
    for spacing in (0.05, 0.01, 0.002):
        r = cv.interpolated_rms(system, P, 5.0, SIGMA_E, SHAPING_ALPHA, spacing, "same")["rms"]
        gaps.append(max(abs(r[n] / cont[n] - 1) for n in ("bounce_acc", "strut_rate_nose", "pitch_acc")))
        assert np.isfinite(r["tyre_force_left"])
    assert gaps[0] > gaps[1] > gaps[2] and gaps[2] < 0.01, gaps


def test_transmissibility_static_limit_and_delay():
    system = passive_system()
    f = np.array([1e-4, 1.0, 5.0])
    same = cv.transmissibility(system, P, f, 5.0, "same")
    assert same["strut_nose"][0] < 1e-6 and same["bounce_acc"][0] < 1e-6  # the aircraft rides a slow wave
    delayed = cv.transmissibility(system, P, f, 5.0, "delayed")
    assert delayed["bounce_acc"][1] != pytest.approx(same["bounce_acc"][1], rel=1e-3)
    independent = cv.transmissibility(system, P, f, 5.0, "independent")
    assert np.all(np.isfinite(independent["pitch_acc"]))


def test_refuses_a_nonlinear_loop_and_bad_arguments():
    system = passive_system()
    x, w, wd, p = ca.SX.sym("x", 1), ca.SX.sym("w", 3), ca.SX.sym("wd", 3), ca.SX.sym("p", 1)
    cubic = ca.Function("cubic_ode", [x, w, wd, p], [-x**3 + w[0]])
    nonlinear = System("test_cubic", cubic, ca.Function("o", [x, w, wd, p], [x]), 1, 3, 1,
                       ("ug_nose", "ug_left", "ug_right"), ("x",), ("k",))
    with pytest.raises(ValueError, match="not linear"):
        cv.stationary_rms(nonlinear, [1.0], 5.0, SIGMA_E, SHAPING_ALPHA, "same")
    with pytest.raises(ValueError, match="mapping"):
        cv.stationary_rms(system, P, 5.0, SIGMA_E, SHAPING_ALPHA, "sideways")
    with pytest.raises(ValueError, match="speed"):
        cv.stationary_rms(system, P, 0.0, SIGMA_E, SHAPING_ALPHA, "same")


def _simulated_mean_squares(mapping, seeds, duration, skip, spacing=0.05, speed=5.0):
    system = passive_system()
    track = GearTrack(speed=speed, wheelbase=PARAMS["a"] + PARAMS["b"])
    grid = TimeGrid(duration, 0.001)
    out = {name: [] for name in FINITE + ("tyre_force_left", "a_w_z")}
    for seed in range(1, seeds + 1):
        runway = ShapingFilterRunway(sigma=SIGMA_E, alpha=SHAPING_ALPHA, track=track, seed=seed, mapping=mapping,
                                     spacing=spacing, duration=duration)
        result = simulate(system, runway.elevation, P, grid, "exact")
        keep = result.t >= skip
        for name in FINITE + ("tyre_force_left",):
            y = result[name][keep]
            if name.startswith("tyre_force"):  # about the static load (the output's constant term)
                y = y - affine_terms(system, P)["y0"][system.output_names.index(name)]
            out[name].append(np.mean(y**2))
        weighted = weight_signal("Wk", result["bounce_acc"], 0.001)[keep]
        out["a_w_z"].append(np.mean(weighted**2))
    return {k: np.array(v) for k, v in out.items()}


@pytest.mark.slow
@pytest.mark.parametrize("mapping", ["same", "independent"])
def test_covariance_equals_the_mean_of_long_simulations(mapping):
    """20 seeds × 200 s (the first 10 s dropped), passive, class E at 5 m/s, Δξ = 0.05 m. The mean
    square over seeds is within 4 standard errors of the interpolated profile's stationary value
    for every output (tyre forces included); the shaping filter's (the continuous model's) value
    agrees the same way where the knots' band limit is below 0.3 % (displacements), and the
    weighted bounce a_w within 4 standard errors plus that band-limit gap."""
    system = passive_system()
    sims = _simulated_mean_squares(mapping, seeds=20, duration=200.0, skip=10.0)
    knots = cv.interpolated_rms(system, P, 5.0, SIGMA_E, SHAPING_ALPHA, 0.05, mapping)["rms"]
    cont = cv.stationary_rms(system, P, 5.0, SIGMA_E, SHAPING_ALPHA, mapping)
    for name, values in sims.items():
        mean, se = values.mean(), values.std(ddof=1) / np.sqrt(values.size)
        if name == "a_w_z":
            band = abs(knots["bounce_acc"] ** 2 / cont["rms"]["bounce_acc"] ** 2 - 1) * mean
            assert abs(mean - cont["a_w"]["z"] ** 2) < 4 * se + band, (mean, cont["a_w"]["z"] ** 2, se)
            continue
        assert abs(mean - knots[name] ** 2) < 4 * se, (name, mean, knots[name] ** 2, se)
        if name in cont["rms"] and np.isfinite(cont["rms"][name]) and abs(knots[name] / cont["rms"][name] - 1) < 3e-3:
            assert abs(mean - cont["rms"][name] ** 2) < 4 * se + 2 * abs(knots[name] ** 2 - cont["rms"][name] ** 2)
