"""Round-off is zero, printed as such, and gives no % change (models.roundoff, imported as activegear.roundoff)."""
import pytest

from activegear import roundoff
from activegear.kinds.compare import comparison
from activegear.report import spread_rows, windows_section


def test_the_rule():
    assert roundoff.is_roundoff(4.9e-11, 0.88)
    assert not roundoff.is_roundoff(0.34, 0.88)
    assert not roundoff.is_roundoff(1e-6, 0.88)  # small, but data
    assert roundoff.is_roundoff(0.0, 0.0) and not roundoff.is_roundoff(1e-30, 0.0)
    assert roundoff.clean(4.9e-11, 0.88) == 0.0 and roundoff.clean(0.5, 0.88) == 0.5
    assert roundoff.family("roll_acc_p2p") == roundoff.family("bounce_acc") == "acceleration"
    assert roundoff.family("strut_mean") == roundoff.family("bounce") == "displacement"


def test_change_between_roundoff_values_is_undefined():
    """A symmetric case's roll: 4.9e-11 against 4.0e-12 rad/s² is not a −91.7 % change."""
    assert roundoff.change_pct(4.023e-12, 4.861e-11, scale=0.88) is None
    assert roundoff.change_pct(0.5, 4.861e-11, scale=0.88) is None  # against a round-off reference
    assert roundoff.change_pct(4.0e-12, 0.5, scale=0.88) == pytest.approx(-100.0)
    assert roundoff.change_pct(0.45, 0.5, scale=0.88) == pytest.approx(-10.0)
    assert roundoff.change_pct(1.0, 0.0) is None


def _case(roll, bounce_acc=0.88):
    """A case's windows and RMS with every key of their records (models.records WindowMetrics, RmsMetrics)."""
    gears = {"nose": 1e-3, "left": 1e-3, "right": 1e-3}
    return {"windows": {"nose": {"t": [0.0, 2.6], "bounce_acc_p2p": bounce_acc, "bounce_p2p": 0.012,
                                 "pitch_acc_p2p": 0.34, "roll_acc_p2p": roll, "pitch_p2p": 1e-3, "roll_p2p": roll / 100,
                                 "strut_p2p": dict(gears), "wheel_p2p": dict(gears), "settling_time": 2.3,
                                 "settling": {"signal": "bounce_acc", "band": 0.02, "from_s": 0.0}}},
            "rms": {"bounce_acc": 0.5, "pitch_acc": 0.06, "roll_acc": roll / 10, "bounce": 0.01, "pitch": 1e-3,
                    "roll": roll / 100, "strut": dict(gears)}}


def test_comparison_prints_roundoff_roll_as_zero_without_a_change():
    comp = comparison({"passive": _case(4.861e-11), "pid": _case(4.023e-12, 0.8899)}, "passive")
    roll = comp["windows"]["nose"]["roll_acc_p2p"]
    assert roll["pid"] == {"value": 0.0, "change_pct": None}
    assert roll["passive"]["value"] == 0.0
    assert comp["rms"]["roll_acc"]["pid"]["change_pct"] is None
    assert comp["windows"]["nose"]["bounce_acc_p2p"]["pid"]["change_pct"] == pytest.approx(100 * (0.8899 / 0.88 - 1))
    # a real roll stays data
    real = comparison({"passive": _case(0.70), "pid": _case(0.6997)}, "passive")
    assert real["windows"]["nose"]["roll_acc_p2p"]["pid"]["change_pct"] == pytest.approx(100 * (0.6997 / 0.70 - 1))


def test_seed_spread_at_roundoff_has_no_coefficient_of_variation():
    """A seed spread of 9.5e-16 rad/s² (roll of a symmetric case) is not 'CV 35.7 %'."""
    summary = {"bounce_acc": {"mean": 2.729, "std": 0.4438, "min": 2.087, "max": 4.22, "cv_pct": 16.3},
               "roll_acc": {"mean": 9.454e-16, "std": 3.374e-16, "min": 4.0e-16, "max": 1.5e-15, "cv_pct": 35.7},
               "bounce": {"mean": 0.036, "std": 0.0097, "min": 0.02, "max": 0.053, "cv_pct": 26.7}}
    rows = {r[0]: r for r in spread_rows(summary)}
    assert rows["roll_acc"][1:5] == [0.0, 0.0, 0.0, 0.0]
    assert "35.7" not in rows["roll_acc"][5] and rows["roll_acc"][5].startswith("–")
    assert rows["bounce_acc"][5] == "16.3 %"


def test_windows_table_prints_roundoff_roll_as_zero():
    w = _case(4.861e-11)["windows"]["nose"]
    w.update({"strut_p2p": {"nose": 4e-3, "left": 1e-3, "right": 1e-3}})
    text = "\n".join(windows_section({"windows": {"nose": w}}))
    row = next(line for line in text.splitlines() if line.startswith("| nose"))
    assert "e-11" not in row and "| 0 |" in row
