"""Deterministic bumps: the paper's (shifted, peak-H reading) and physical bumps along the runway."""
import numpy as np
import pytest

from activegear.models.runway import (GearTrack, PaperBumps, PhysicalBumps, PlacedBump, one_minus_cosine,
                           one_minus_cosine_rate)


def test_paper_bumps_peak_at_their_height_and_start_smoothly():
    runway = PaperBumps()
    t = np.linspace(0, 10, 100001)
    z = runway.elevation(t)
    assert z.max(axis=0) == pytest.approx([0.040, 0.100, 0.060], abs=1e-9)  # nose, left, right
    assert t[np.argmax(z[:, 0])] == pytest.approx(0.6, abs=1e-4)  # t0 + Tb/2
    assert runway.elevation(np.array([0.2, 1.0, 2.6, 3.4]))[:, [0, 0, 2, 2]].diagonal() == pytest.approx(0)
    assert np.all(z[t < 0.2] == 0) and np.all(z[(t > 1.0) & (t < 2.6)][:, 0] == 0)


def test_bump_rate_is_the_derivative():
    t = np.linspace(-0.1, 1.0, 2001)
    step = 1e-6
    numeric = (one_minus_cosine(t + step, 0.1, 0.1, 0.8) - one_minus_cosine(t - step, 0.1, 0.1, 0.8)) / (2 * step)
    assert one_minus_cosine_rate(t, 0.1, 0.1, 0.8) == pytest.approx(numeric, abs=1e-6)


def test_physical_bump_reaches_the_mains_a_plus_b_later():
    track = GearTrack(speed=10.0, wheelbase=9.7)
    runway = PhysicalBumps((PlacedBump(position=20.0, length=2.0, height=0.05, track="full"),), track)
    t = np.linspace(0, 5, 50001)
    z = runway.elevation(t)
    peak_times = t[np.argmax(z, axis=0)]
    assert peak_times[0] == pytest.approx(2.1, abs=1e-4)  # (x0 + L/2)/V
    assert peak_times[1:] == pytest.approx(2.1 + 0.97, abs=1e-4)  # + (a + b)/V
    assert np.allclose(z[:, 1], z[:, 2])


@pytest.mark.parametrize("track_name, touched", [("centre", [0]), ("left", [1]), ("right", [2]),
                                                  ("full", [0, 1, 2])])
def test_bump_tracks(track_name, touched):
    runway = PhysicalBumps((PlacedBump(10.0, 1.0, 0.03, track_name),), GearTrack(5.0, 9.7))
    z = runway.elevation(np.linspace(0, 5, 5001))
    assert [g for g in range(3) if z[:, g].max() > 0] == touched


def test_breakpoints_are_the_bump_ends():
    assert list(PaperBumps().breakpoints()) == pytest.approx([0.2, 1.0, 2.6, 3.4, 5.0, 5.8])
