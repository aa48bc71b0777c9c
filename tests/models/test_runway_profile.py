"""Measured profile: the numpy PCHIP against scipy's PchipInterpolator, its shape properties, the gear
reading and the validation errors."""
import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from activegear.models.runway import GearTrack, RunwayError
from activegear.models.runway_profile import MeasuredProfileRunway, pchip_slopes

TRACK = GearTrack(speed=55.5, wheelbase=9.7)


def random_profile(seed, n, monotone=False):
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.uniform(0.05, 3.0, n))  # uneven spacing, m
    steps = rng.uniform(0.0, 0.02, n) if monotone else rng.normal(0.0, 0.02, n)
    if not monotone:
        steps[rng.integers(0, n, n // 5)] = 0.0  # flat stretches exercise the zero-slope rules
    return x, np.cumsum(steps)


def runway_for(x, z, **kwargs):
    return MeasuredProfileRunway(distance_m=x, elevation_m=z, track=TRACK, **kwargs)


@pytest.mark.parametrize("seed, n, monotone", [(0, 2, False), (1, 3, False), (2, 4, True), (3, 50, False),
                                               (4, 200, True), (5, 500, False), (6, 7, False)])
def test_pchip_matches_scipy_values_and_derivatives(seed, n, monotone):
    x, z = random_profile(seed, n, monotone)
    runway = runway_for(x, z)
    reference = PchipInterpolator(x, z)
    points = np.concatenate([x, np.random.default_rng(seed).uniform(x[0], x[-1], 2000)])
    np.testing.assert_allclose(pchip_slopes(x, z), reference.derivative()(x), rtol=0, atol=1e-12)
    np.testing.assert_allclose(runway.profile(points), reference(points), rtol=0, atol=1e-12)
    np.testing.assert_allclose(runway.profile_slope(points), reference.derivative()(points), rtol=0, atol=1e-12)


def test_pchip_end_rules_match_scipy():
    # end slopes that the three-point formula gives the wrong sign (→ 0) or too large (→ 3·secant)
    cases = [([0.0, 1.0, 2.0], [0.0, 1.0, 0.0]), ([0.0, 0.1, 2.0], [0.0, 1.0, -5.0]),
             ([0.0, 1.0, 1.5, 3.0], [1.0, 1.0, 2.0, 2.0]), ([0.0, 2.0, 2.1], [0.0, 0.2, -3.0])]
    for x, z in cases:
        x, z = np.array(x), np.array(z)
        np.testing.assert_allclose(pchip_slopes(x, z), PchipInterpolator(x, z).derivative()(x), rtol=0, atol=1e-12)


def test_monotone_data_stays_monotone_without_overshoot():
    x, z = random_profile(8, 300, monotone=True)
    runway = runway_for(x, z)
    fine = np.linspace(x[0], x[-1], 200_001)
    values = runway.profile(fine)
    assert np.all(np.diff(values) >= -1e-15)
    assert np.all(runway.profile_slope(fine) >= -1e-15)
    k = np.clip(np.searchsorted(x, fine, side="right") - 1, 0, x.size - 2)
    assert np.all((values >= z[k] - 1e-15) & (values <= z[k + 1] + 1e-15))  # within each interval's data


def test_c1_continuity_at_knots():
    x, z = random_profile(9, 100)
    runway = runway_for(x, z)
    inner = x[1:-1]
    gap = 1e-9
    for evaluate in (runway.profile, runway.profile_slope):
        np.testing.assert_allclose(evaluate(inner - gap), evaluate(inner + gap), rtol=0, atol=1e-7)
    np.testing.assert_allclose(runway.profile(x), z, rtol=0, atol=1e-15)
    curvature_jump = np.diff(runway.profile_slope(np.stack([inner - 1e-6, inner + 1e-6])), axis=0) / 2e-6
    assert np.abs(curvature_jump).max() > 1e-3  # C¹ but not C²: the knots are real breakpoints


def test_gears_read_at_their_own_distance():
    x, z = random_profile(10, 400)  # about 600 m
    delayed = runway_for(x, z)
    assert delayed.start_distance == pytest.approx(x[0] + TRACK.wheelbase)
    t = np.linspace(0.0, 5.0, 301)
    u = delayed.elevation(t)
    np.testing.assert_allclose(u[:, 0], delayed.profile(TRACK.speed * t + x[0] + TRACK.wheelbase), atol=1e-15)
    np.testing.assert_allclose(u[:, 1], delayed.profile(TRACK.speed * t + x[0]), atol=1e-15)
    assert np.array_equal(u[:, 1], u[:, 2])
    np.testing.assert_allclose(delayed.elevation(t + TRACK.main_delay)[:, 1], u[:, 0], rtol=0, atol=1e-12)
    same = runway_for(x, z, mapping="same", start_distance=x[0] + 20.0)
    u = same.elevation(t)
    assert np.array_equal(u[:, 0], u[:, 1]) and np.array_equal(u[:, 0], u[:, 2])
    np.testing.assert_allclose(u[:, 0], same.profile(TRACK.speed * t + x[0] + 20.0), atol=1e-15)


@pytest.mark.parametrize("mapping", ["same", "delayed"])
def test_rate_is_v_times_the_interpolant_slope(mapping):
    x, z = random_profile(11, 400)
    runway = runway_for(x, z, mapping=mapping)
    t = np.linspace(0.001, 5.0, 1001)
    step = 1e-7
    central = (runway.elevation(t + step) - runway.elevation(t - step)) / (2 * step)
    np.testing.assert_allclose(runway.elevation_rate(t), central, rtol=0, atol=1e-5)
    reference = PchipInterpolator(x, z).derivative()
    np.testing.assert_allclose(runway.elevation_rate(t)[:, 0],
                               TRACK.speed * reference(TRACK.speed * t + runway.start_distance), atol=1e-12)


def test_breakpoints_are_knot_crossings():
    x = np.arange(0.0, 101.0, 1.0)  # 1 m spacing; mains start at 0 m, nose at 9.7 m
    runway = runway_for(x, np.sin(x))
    times = runway.breakpoints()
    expected = np.union1d(x / TRACK.speed, (x - TRACK.wheelbase)[x >= TRACK.wheelbase] / TRACK.speed)
    np.testing.assert_allclose(times, expected, rtol=0, atol=1e-12)


def test_check_covers():
    x = np.linspace(0.0, 100.0, 51)
    runway = runway_for(x, 0.01 * np.sin(x))
    last = (100.0 - TRACK.wheelbase) / TRACK.speed  # the nose reaches the end of the profile
    runway.check_covers(last)
    with pytest.raises(RunwayError) as error:
        runway.check_covers(last + 0.01)
    assert error.value.field == "duration"
    assert "from 0 m to 100.555 m" in error.value.problem and "covers 0–100 m" in error.value.problem
    early = runway_for(x, 0.01 * np.sin(x), start_distance=5.0)  # mains would start at −4.7 m
    with pytest.raises(RunwayError) as error:
        early.check_covers(0.1)
    assert error.value.field == "duration" and "from -4.7 m" in error.value.problem
    runway_for(x, 0.01 * np.sin(x), mapping="same", start_distance=0.0).check_covers(100.0 / TRACK.speed)


def test_reading_off_the_profile_raises():
    x = np.linspace(0.0, 100.0, 51)
    with pytest.raises(RunwayError) as error:
        runway_for(x, np.zeros(51)).elevation(np.array([0.0, 10.0]))
    assert error.value.field == "duration"


@pytest.mark.parametrize("distance, elevation, words", [
    ([0.0], [0.0], "at least 2 points"),
    ([], [], "at least 2 points"),
    ([0.0, 1.0, 2.0], [0.0, 1.0], "has 3 values but elevation_m has 2"),
    ([0.0, 2.0, 1.0], [0.0, 0.0, 0.0], "strictly increasing, but row 2 (1.0 m) follows 2.0 m"),
    ([0.0, 1.0, 1.0], [0.0, 0.0, 0.0], "strictly increasing"),
    ([0.0, np.nan, 2.0], [0.0, 0.0, 0.0], "distance_m is not finite at row 1"),
    ([0.0, 1.0, 2.0], [0.0, np.inf, 0.0], "elevation_m is not finite at row 1"),
])
def test_constructor_rejects_bad_profiles(distance, elevation, words):
    with pytest.raises(RunwayError) as error:
        runway_for(np.array(distance), np.array(elevation))
    assert error.value.field == "file"
    assert words in error.value.problem


def test_constructor_rejects_unknown_mapping():
    with pytest.raises(RunwayError) as error:
        runway_for(np.arange(3.0), np.zeros(3), mapping="independent")
    assert error.value.field == "mapping" and "same, delayed" in error.value.problem


def test_profile_arrays_are_copied_and_frozen():
    x, z = np.arange(5.0), np.zeros(5)
    runway = runway_for(x, z)
    z[2] = 1.0
    assert runway.elevation_m[2] == 0.0
    with pytest.raises(ValueError):
        runway.elevation_m[0] = 1.0
    assert runway.describe() == {"type": "profile", "n_points": 5, "span_m": [0.0, 4.0], "mapping": "delayed",
                                 "start_distance_m": 9.7, "speed_m_s": 55.5, "wheelbase_m": 9.7}
