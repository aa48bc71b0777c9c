"""The bound's comparison in the units users compare (issue 20, item 4): optimize.bound.comfort_comparison
takes every case's a_v and a_w from its comfort record, and the reports' headline reduction is the
bound's a_v change, never J's (J, a mean square, stands beside it, labelled so). Built from
synthetic comfort records: changing the bound's a_v changes the sentence, changing J does not."""
from __future__ import annotations

import math

import pytest

from activegear import report_bound
from activegear.optimize import bound as B
from activegear.report_compare import optimal_control_section


def comfort(z, pitch, roll):
    factors = {"z": 1.0, "pitch": 0.40, "roll": 0.63}
    axes = {axis: {"a_w": a, "k_a_w": factors[axis] * a} for axis, a in (("z", z), ("pitch", pitch), ("roll", roll))}
    return {"axes": axes, "total": {"a_v": math.sqrt(sum(e["k_a_w"] ** 2 for e in axes.values()))}}


def comparison(bound_z=0.12, j_bound=0.0146):
    comforts = {"passive": comfort(0.30, 0.04, 0.075), "skyhook": comfort(0.25, 0.035, 0.068),
                "bound": comfort(bound_z, 0.045, 0.073)}
    objective = {"passive": 0.0941, "skyhook": 0.0662, "bound": j_bound}
    return comforts, B.comfort_comparison(comforts, objective, "passive")


def test_the_values_are_the_comfort_records_and_the_changes_are_theirs():
    comforts, c = comparison()
    assert c["reference_case"] == "passive" and c["units"]["a_v_m_s2"] == "m/s²"
    for name, row in c["cases"].items():
        assert row["a_v_m_s2"] == comforts[name]["total"]["a_v"]
        assert row["a_w_z_m_s2"] == comforts[name]["axes"]["z"]["a_w"]
        assert row["a_w_pitch_rad_s2"] == comforts[name]["axes"]["pitch"]["a_w"]
        assert row["a_w_roll_rad_s2"] == comforts[name]["axes"]["roll"]["a_w"]
    av = {n: comforts[n]["total"]["a_v"] for n in comforts}
    assert c["cases"]["passive"]["a_v_change_pct"] == 0.0
    assert c["bound_a_v_change_pct"] == pytest.approx(100 * (av["bound"] - av["passive"]) / av["passive"])
    assert c["cases"]["bound"]["J_mean_square_change_pct"] == pytest.approx(100 * (0.0146 - 0.0941) / 0.0941)
    assert c["share_of_bound_a_v_reduction"]["skyhook"] == pytest.approx(
        (av["passive"] - av["skyhook"]) / (av["passive"] - av["bound"]))
    assert "bound" not in c["share_of_bound_a_v_reduction"]


def test_the_headline_is_the_bound_a_v_reduction_and_moves_with_it():
    _, c = comparison()
    text = report_bound.headline(c)
    assert f"**{abs(c['bound_a_v_change_pct']):.1f} % below `passive`**" in text
    assert "a_v" in text and "J" not in text
    _, other = comparison(bound_z=0.20)
    assert report_bound.headline(other) != text
    assert f"**{abs(other['bound_a_v_change_pct']):.1f} % below `passive`**" in report_bound.headline(other)
    # J alone changes nothing in the headline
    _, j_only = comparison(j_bound=0.03)
    assert report_bound.headline(j_only) == text


def test_j_is_never_called_the_reduction():
    _, c = comparison()
    j_pct = f"{c['cases']['bound']['J_mean_square_change_pct']:+.1f} %"
    for lines in (report_bound.section(c), optimal_control_section(entry(c))):
        text = "\n".join(lines)
        assert report_bound.headline(c) in text
        header = next(line for line in lines if line.startswith("| case |"))
        assert "J (mean square, (m/s²)²)" in header and "J (mean square) vs passive" in header
        assert "| J |" not in header and "J vs" not in header
        for line in text.splitlines():
            if j_pct in line and not line.startswith("|"):
                assert "J (mean square)" in line, line
            assert "below passive in J" not in line
        assert f"J (mean square) {j_pct}" in text


def entry(c):
    """A compare study's bound entry (optimize.records.BoundComparison, every key) around comparison c."""
    return {"scenario": "main", "objective": {}, "unit": "(m/s²)²", "comfort_comparison": c,
            "weights": {"bounce": 1.0, "pitch": 1.0, "roll": 1.0, "strut": 0.0, "force": 1e-6},
            "control_interval": 0.005, "force_limit": {"nose": 1.08e4, "left": 2.16e4, "right": 2.16e4},
            "reference_case": "passive", "share_of_bound_reached": {}, "qp_objective": 0.0146,
            "solver": {"name": "hpipm", "status": "SUCCESS", "success": True, "iterations": 20, "wall_s": 0.1},
            "resimulation": "cvodes", "wall_s": 1.0, "bound_not_above": True, "constraints": {}, "controllers": {},
            "exact_objective": None}
