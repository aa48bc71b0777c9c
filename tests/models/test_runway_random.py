"""Random runways: statistics of the shaping filter and ISO 8608 profiles against their closed forms,
gear mappings, exact rates, reproducibility."""
import numpy as np
import pytest
from scipy import integrate, signal

from activegear.models.runway import GearTrack, RunwayError
from activegear.models.runway_random import (ISO8608_CLASSES, ISO8608_N0, SHAPING_ALPHA, SHAPING_CLASSES,
                                  Iso8608Runway, ShapingFilterRunway, ar1_sequence, shaping_psd)

PAPER_TRACK = GearTrack(speed=5.0, wheelbase=9.7)  # the paper's §8 case: V = 5 m/s, a + b = 9.7 m
SIGMA_E = SHAPING_CLASSES["E"]
LONG_KM = 200.0


@pytest.fixture(scope="module")
def long_record():
    """200 km of class E at Δξ = 0.05 m: knot values z_k (m) as the nose meets them."""
    duration = LONG_KM * 1000.0 / PAPER_TRACK.speed
    runway = ShapingFilterRunway(sigma=SIGMA_E, track=PAPER_TRACK, seed=2015, duration=duration)
    xi = np.arange(0.0, LONG_KM * 1000.0, runway.spacing)
    return runway, runway.profile(xi)


def test_discretisation_is_the_exact_ar1_recursion():
    rng = np.random.default_rng(3)
    decay, kicks = np.exp(-SHAPING_ALPHA * 0.05), rng.standard_normal(30_000)
    direct = [0.7]
    for kick in kicks:
        direct.append(decay * direct[-1] + kick)
    np.testing.assert_allclose(ar1_sequence(decay, kicks, 0.7), direct, rtol=0, atol=1e-12)


def test_shaping_variance_is_sigma_squared(long_record):
    runway, z = long_record
    # Var of the sample mean square of a Gaussian process with correlation e^{-α|Δξ|} over length L:
    # (2/L)∫σ⁴e^{-2α|s|}ds = 2σ⁴/(αL), i.e. αL independent samples.
    standard_error = np.sqrt(2.0 / (runway.alpha * LONG_KM * 1000.0))
    ratio = np.mean(z**2) / SIGMA_E**2
    assert abs(ratio - 1.0) < 4.0 * standard_error, (ratio, standard_error)


def test_shaping_lag_one_correlation_is_exp_minus_alpha_dxi(long_record):
    runway, z = long_record
    lag_one = np.mean(z[1:] * z[:-1]) / np.mean(z**2)
    expected = np.exp(-runway.alpha * runway.spacing)
    # AR(1) estimator: standard error √((1 − ρ²)/N) ≈ 5.6e-5, while 1 − ρ = 6.3e-3
    assert abs(lag_one - expected) < 4.0 * np.sqrt((1.0 - expected**2) / z.size)


def test_shaping_welch_psd_follows_phi(long_record):
    runway, z = long_record
    fs = PAPER_TRACK.speed / runway.spacing  # knot rate (Hz); the interpolant does not change knot values
    f, p_hz = signal.welch(z, fs=fs, nperseg=2**15)  # resolution 0.003 Hz, corner αV/2π = 0.10 Hz
    phi_measured = p_hz / (2.0 * np.pi)  # per Hz → per rad/s
    phi_expected = shaping_psd(2.0 * np.pi * f, SIGMA_E, runway.alpha, PAPER_TRACK.speed)
    edges = np.geomspace(0.02, 5.0, 13)  # 7 Welch bins and up; Nyquist is 50 Hz
    ratios = [phi_measured[(f >= lo) & (f < hi)].mean() / phi_expected[(f >= lo) & (f < hi)].mean()
              for lo, hi in zip(edges[:-1], edges[1:])]
    assert np.all(np.abs(np.array(ratios) - 1.0) < 0.15), ratios


def test_shaping_psd_integrates_to_sigma_squared():
    total, _ = integrate.quad(shaping_psd, 0.0, np.inf, args=(0.01, SHAPING_ALPHA, 5.0), epsabs=0, epsrel=1e-10)
    assert total == pytest.approx(1e-4, rel=1e-8)


def test_shaping_starts_stationary():
    # across seeds, the mains' first reading (the grid's first knot, ξ = −(a + b)) has variance σ²
    first = np.array([ShapingFilterRunway(sigma=SIGMA_E, track=PAPER_TRACK, seed=seed, duration=0.1)
                      .elevation(np.zeros(1))[0, 1] for seed in range(2000)])
    assert np.mean(first**2) / SIGMA_E**2 == pytest.approx(1.0, abs=4.0 * np.sqrt(2.0 / first.size))


def test_shaping_same_seed_same_profile_other_seed_differs():
    make = lambda seed: ShapingFilterRunway(sigma=SIGMA_E, track=PAPER_TRACK, seed=seed, duration=10.0)
    t = np.linspace(0.0, 10.0, 2001)
    assert np.array_equal(make(7).elevation(t), make(7).elevation(t))
    assert not np.allclose(make(7).elevation(t), make(8).elevation(t))


def test_shaping_longer_duration_extends_the_same_profile():
    make = lambda duration: ShapingFilterRunway(sigma=SIGMA_E, track=PAPER_TRACK, seed=7, duration=duration)
    t = np.linspace(0.0, 10.0, 1001)
    assert np.array_equal(make(10.0).elevation(t), make(30.0).elevation(t))


def test_shaping_delayed_mains_equal_shifted_nose_at_knots():
    # binary-exact grid: Δξ = 1/16 m, V = 4 m/s, a + b = 2.5 m = 40 Δξ, knot times k/64 s
    track = GearTrack(speed=4.0, wheelbase=2.5)
    runway = ShapingFilterRunway(sigma=SIGMA_E, track=track, seed=1, duration=5.0, spacing=0.0625)
    t = np.arange(0, 64 * 4) / 64.0
    nose = runway.elevation(t)[:, 0]
    mains = runway.elevation(t + track.main_delay)
    assert np.array_equal(mains[:, 1], nose) and np.array_equal(mains[:, 2], nose)


def test_shaping_delayed_mains_equal_shifted_nose_paper_track():
    runway = ShapingFilterRunway(sigma=SIGMA_E, track=PAPER_TRACK, seed=1, duration=10.0)
    t = np.linspace(0.0, 10.0 - PAPER_TRACK.main_delay, 3001)
    shifted = runway.elevation(t + PAPER_TRACK.main_delay)
    np.testing.assert_allclose(shifted[:, 1:], np.repeat(runway.elevation(t)[:, :1], 2, axis=1),
                               rtol=0, atol=1e-12)
    assert not np.allclose(runway.elevation(t)[:, 0], runway.elevation(t)[:, 1])


def test_shaping_same_gives_three_identical_columns():
    runway = ShapingFilterRunway(sigma=SIGMA_E, track=PAPER_TRACK, seed=1, duration=10.0, mapping="same")
    u = runway.elevation(np.linspace(0.0, 10.0, 1001))
    assert np.array_equal(u[:, 0], u[:, 1]) and np.array_equal(u[:, 0], u[:, 2])
    assert np.std(u[:, 0]) > 0.2 * SIGMA_E


def test_shaping_independent_tracks_differ_and_mains_are_delayed():
    runway = ShapingFilterRunway(sigma=SIGMA_E, track=PAPER_TRACK, seed=1, duration=400.0,
                                 mapping="independent")
    u = runway.elevation(np.linspace(0.0, 400.0, 20001))  # 2 km, ≈ 250 correlation lengths
    correlation = np.corrcoef(u.T)
    assert np.all(np.abs(correlation[np.triu_indices(3, 1)]) < 0.5), correlation
    xi = np.linspace(0.0, 400.0, 101)
    t = (xi + PAPER_TRACK.wheelbase) / PAPER_TRACK.speed
    np.testing.assert_allclose(runway.elevation(t)[:, 1], runway.profile(xi, "left"), rtol=0, atol=1e-12)
    np.testing.assert_allclose(runway.elevation(t)[:, 2], runway.profile(xi, "right"), rtol=0, atol=1e-12)


@pytest.mark.parametrize("mapping", ["same", "delayed", "independent"])
def test_shaping_rate_is_exact_piecewise_constant_slope(mapping):
    runway = ShapingFilterRunway(sigma=SIGMA_E, track=PAPER_TRACK, seed=4, duration=10.0, mapping=mapping)
    knots = runway.breakpoints()
    gap = np.diff(knots).min()
    mid = 0.5 * (knots[:-1] + knots[1:])  # every gear is inside one interval around each mid time
    step = 0.01 * gap
    rate = runway.elevation_rate(mid)
    central = (runway.elevation(mid + step) - runway.elevation(mid - step)) / (2 * step)
    np.testing.assert_allclose(rate, central, rtol=1e-6, atol=1e-9)
    np.testing.assert_array_equal(runway.elevation_rate(mid - step), runway.elevation_rate(mid + step))
    np.testing.assert_array_equal(runway.elevation_rate(knots[:-1]), rate)  # right-sided at knots


def test_shaping_breakpoints_are_the_knot_crossings():
    runway = ShapingFilterRunway(sigma=SIGMA_E, track=PAPER_TRACK, seed=4, duration=10.0)
    knots = runway.breakpoints()
    assert knots[0] == 0.0 and knots[-1] <= 10.0
    # a + b = 194 Δξ, so nose and main knots coincide: one knot every Δξ/V = 0.01 s
    np.testing.assert_allclose(np.diff(knots), runway.spacing / PAPER_TRACK.speed, rtol=1e-9)


def test_shaping_check_covers_and_validation():
    runway = ShapingFilterRunway(sigma=SIGMA_E, track=PAPER_TRACK, seed=4, duration=10.0)
    runway.check_covers(10.0)
    with pytest.raises(RunwayError) as error:
        runway.check_covers(10.5)
    assert error.value.field == "duration"
    with pytest.raises(RunwayError) as error:
        ShapingFilterRunway(sigma=SIGMA_E, track=PAPER_TRACK, seed=4, duration=10.0, mapping="twin")
    assert error.value.field == "mapping" and "independent" in error.value.problem
    with pytest.raises(RunwayError) as error:
        ShapingFilterRunway(sigma=SIGMA_E, track=PAPER_TRACK, seed=4, duration=10.0, spacing=0.0)
    assert error.value.field == "spacing"
    with pytest.raises(RunwayError) as error:
        ShapingFilterRunway(sigma=SIGMA_E, track=PAPER_TRACK, seed=-1, duration=10.0)
    assert error.value.field == "seed"


def test_shaping_describe():
    runway = ShapingFilterRunway(sigma=SIGMA_E, track=PAPER_TRACK, seed=4, duration=10.0)
    assert {"type": "random", "sigma_m": SIGMA_E, "alpha_rad_m": SHAPING_ALPHA, "seed": 4, "mapping": "delayed",
            "spacing_m": 0.05, "speed_m_s": 5.0}.items() <= runway.describe().items()


# ---------------------------------------------------------------- ISO 8608

def iso(class_name="C", seed=11, **kwargs):
    return Iso8608Runway(class_name=class_name, track=PAPER_TRACK, seed=seed, duration=10.0, **kwargs)


def test_iso_band_variance_is_the_integral_of_gd():
    runway = iso()
    n_min, n_max = runway.band
    gd_n0 = ISO8608_CLASSES["C"]
    integral = gd_n0 * ISO8608_N0**2 * (1.0 / n_min - 1.0 / n_max)
    # midpoint rule on n^-2 underestimates by ≈ (Δn²/24)∫f'' = (Δn²/24)·2(1/n_min³ − 1/n_max³)
    dn = (n_max - n_min) / runway.n_harmonics
    midpoint_error = gd_n0 * ISO8608_N0**2 * dn**2 / 12.0 * (n_min**-3 - n_max**-3)
    assert integral - 1.5 * midpoint_error < runway.band_variance() < integral
    assert runway.band_variance() == pytest.approx(integral - midpoint_error, abs=0.1 * midpoint_error)


def test_iso_sample_variance_matches_band_variance():
    runway = iso()
    periods = 10.0  # the record spans 10/Δn (≈ 7.1 km), over which the cross terms average out
    dn = (runway.band[1] - runway.band[0]) / runway.n_harmonics
    xi = np.arange(0.0, periods / dn, 0.1)  # 0.1 m samples, Nyquist 5 cycle/m > n_max
    z = runway.profile(xi)
    assert np.mean(z**2) / runway.band_variance() == pytest.approx(1.0, abs=0.005)
    n_min, n_max = runway.band
    integral = ISO8608_CLASSES["C"] * ISO8608_N0**2 * (1.0 / n_min - 1.0 / n_max)
    assert np.mean(z**2) / integral == pytest.approx(1.0, abs=0.01)  # midpoint-rule error is 0.14 %


def test_iso_class_scaling():
    variances = [iso(name).band_variance() for name in "ABCDEFGH"]
    np.testing.assert_allclose(np.array(variances[1:]) / variances[:-1], 4.0, rtol=1e-12)
    t = np.linspace(0.0, 10.0, 101)
    np.testing.assert_allclose(iso("D").elevation(t), 2.0 * iso("C").elevation(t), rtol=1e-12, atol=0)
    custom = Iso8608Runway(gd_n0=256e-6, track=PAPER_TRACK, seed=11, duration=10.0)
    np.testing.assert_allclose(custom.elevation(t), iso("C").elevation(t), rtol=1e-12, atol=0)


@pytest.mark.parametrize("mapping", ["same", "delayed", "independent"])
def test_iso_rate_is_the_exact_derivative(mapping):
    runway = iso(mapping=mapping)
    t = np.linspace(0.0, 10.0, 501)
    step = 1e-5
    central = (runway.elevation(t + step) - runway.elevation(t - step)) / (2 * step)
    rate = runway.elevation_rate(t)
    # truncation step²/6·|d³u/dt³| ~ 1e-8 m/s (|d³u/dt³| ~ 1e3 m/s³); the rate itself is ~0.1 m/s
    np.testing.assert_allclose(rate, central, rtol=0, atol=1e-6)
    assert np.abs(rate).max() > 0.01


def test_iso_mappings_and_reproducibility():
    t = np.linspace(0.0, 8.0, 801)
    assert np.array_equal(iso(seed=3).elevation(t), iso(seed=3).elevation(t))
    assert not np.allclose(iso(seed=3).elevation(t), iso(seed=4).elevation(t))
    same = iso(mapping="same").elevation(t)
    assert np.array_equal(same[:, 0], same[:, 1]) and np.array_equal(same[:, 0], same[:, 2])
    delayed = iso().elevation(t + PAPER_TRACK.main_delay)
    np.testing.assert_allclose(delayed[:, 1], iso().elevation(t)[:, 0], rtol=0, atol=1e-12)
    independent = iso(mapping="independent").elevation(t)
    assert not np.allclose(independent[:, 1], independent[:, 2])


def test_iso_validation():
    for kwargs, key in (({"class_name": "Z"}, "class"), ({}, "class"),
                        ({"class_name": "A", "gd_n0": 1e-6}, "class"),
                        ({"class_name": "A", "band": (2.0, 1.0)}, "band")):
        with pytest.raises(RunwayError) as error:
            Iso8608Runway(track=PAPER_TRACK, seed=1, duration=10.0, **kwargs)
        assert error.value.field == key
    with pytest.raises(RunwayError) as error:
        iso().check_covers(11.0)
    assert error.value.field == "duration"


def test_iso8608_uniform_grid_fast_sum_equals_the_direct_sum():
    """The angle-addition evaluation on uniform grids (used by the simulator) is the same sum."""
    from activegear.models.runway_random import _uniform_harmonic_sum

    runway = Iso8608Runway(track=GearTrack(20.0, 9.7), seed=3, duration=10.0, class_name="C")
    xi = 1.5 + 0.0123 * np.arange(5000)
    k = 2 * np.pi * runway.frequencies
    for derivative in (False, True):
        weights = -runway.amplitudes * k if derivative else runway.amplitudes
        wave = np.sin if derivative else np.cos
        direct = wave(np.multiply.outer(xi, k) + runway.phases[0]) @ weights
        fast = _uniform_harmonic_sum(xi, k, weights, runway.phases[0], derivative)
        assert np.max(np.abs(fast - direct)) <= 1e-12 * np.max(np.abs(direct)) * np.sqrt(k.size)
