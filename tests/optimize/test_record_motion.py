"""The motion beside J (issue 20 item 5): unweighted pitch-acceleration RMS and the largest strut RMS
of a record, against closed forms, and carried into the comparison with their change, so a
controller that buys J with slow motion shows it."""
import numpy as np
import pytest

from activegear.optimize import bound as B


def _columns(t, pitch_amplitude, strut_offset):
    return {"pitch_acc": pitch_amplitude * np.sin(2 * np.pi * 2.0 * t),
            "strut_nose": np.full_like(t, 0.5 * strut_offset), "strut_left": np.full_like(t, strut_offset),
            "strut_right": np.zeros_like(t)}


def test_record_motion_is_the_rms_of_a_sine_and_of_a_held_offset():
    t = np.linspace(0.0, 2.0, 20001)[:-1]  # whole periods: the sine's mean square is exactly ½ on this grid
    m = B.record_motion(_columns(t, 0.3, 0.02))
    assert m["pitch_acc_rms_rad_s2"] == pytest.approx(0.3 / np.sqrt(2), rel=1e-12)
    assert m["strut_rms_max_m"] == pytest.approx(0.02, rel=1e-12)  # the left strut, not the mean over gears


def test_the_comparison_carries_the_motion_and_its_change():
    comfort = {"total": {"a_v": 0.3}, "axes": {a: {"a_w": 0.1} for a in ("z", "pitch", "roll")}}
    t = np.linspace(0.0, 2.0, 2001)
    motions = {"passive": B.record_motion(_columns(t, 0.1, 0.001)), "drifter": B.record_motion(_columns(t, 0.1, 0.01))}
    c = B.comfort_comparison({"passive": comfort, "drifter": comfort}, {"passive": 0.09, "drifter": 0.05}, "passive",
                             motions)
    row = c["cases"]["drifter"]
    assert row["strut_rms_max_m_change_pct"] == pytest.approx(900.0, rel=1e-9)  # 10 mm against 1 mm
    assert row["pitch_acc_rms_rad_s2_change_pct"] == pytest.approx(0.0, abs=1e-9)
    assert c["units"]["strut_rms_max_m"] == "m"
