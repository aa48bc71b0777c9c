"""The servo-gain sweep's verdicts, score and figure: a best is chosen among accepted points only,
on the paper's metric; rejected points are listed with their reasons and drawn with their own
marker; a sweep with no accepted point says so."""
from types import SimpleNamespace

import matplotlib
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from activegear import report_compare
from activegear.kinds.compare import best_point, curve_end, point_score
from activegear.models.reference import TABLE6

matplotlib.use("Agg")

WINDOWS = ("nose", "right", "left")


def _point(factor, acc, accepted=True, reasons=None, lift_off=False):
    """acc: bounce_acc_p2p per window."""
    return {"factor": factor, "windows": {w: {"bounce_acc_p2p": a, "bounce_p2p": 0.01 * a} for w, a in zip(WINDOWS, acc)},
            "rms": {"bounce_acc": sum(acc) / 3, "bounce": 0.01}, "lift_off": lift_off,
            "force_abs_max": {"nose": 1.0, "left": 1e4 * factor, "right": 1e4 * factor},
            "accepted": accepted, "reasons": reasons or [], "reason_codes": _codes(reasons or []),
            "stability": {"accepted": accepted}}


def _codes(reasons):
    """The reason codes the verdict gives with these sentences (models.stability.REASON_CODES)."""
    kinds = (("unstable", "unstable"), ("equilibrium", "no_return"), ("over-stroke", "over_stroke"),
             ("lift-off", "lift_off"), ("diverged", "diverged"))
    return [code for word, code in kinds if any(word in r for r in reasons)]


def _curve(coupling, sign, points):
    base = points[0]
    for p in points:
        p["score"] = point_score(p, base)
        p["displacement_score"] = point_score(p, base)
    return {"coupling": coupling, "valve_sign": sign, "points": points, "best": best_point(points),
            "ends": curve_end(points) or {"reason": "max_factor", "factor": points[-1]["factor"]}}


def test_score_is_the_mean_of_the_per_window_changes():
    base = _point(0, (1.0, 2.0, 4.0))
    p = _point(1, (0.5, 1.0, 3.0))
    assert point_score(p, base) == pytest.approx(-125 / 3)  # not the −35.7 % of the mean peak-to-peak
    record = {"factor": 1, "rms": {"bounce_acc": 1.5}}
    assert point_score(record, {"factor": 0, "rms": {"bounce_acc": 2.0}}) == pytest.approx(-25.0)


def test_best_is_among_accepted_points_only():
    points = [_point(0, (1, 2, 4)), _point(1, (0.9, 1.8, 3.6)),
              _point(2, (0.3, 0.6, 1.2), accepted=False, reasons=["does not return to equilibrium: strut_left ends …"]),
              _point(4, (0.95, 1.9, 3.8))]
    curve = _curve("consistent", -1, points)
    assert curve["best"]["factor"] == 1 and curve["best"]["score"] == pytest.approx(-10.0)
    assert curve["ends"] == {"reason": "rejected", "factor": 2, "detail": points[2]["reasons"][0]}
    none = [_point(0, (1, 2, 4)), _point(1, (0.5, 1, 2), accepted=False, reasons=["unstable at equilibrium: …"])]
    assert best_point(none) is None


def test_curve_end_turns():
    points = _curve("paper", -1, [_point(0, (1, 2, 4)), _point(1, (0.9, 1.8, 3.6)), _point(2, (0.95, 1.9, 3.8))])["points"]
    assert curve_end(points) == {"reason": "turned", "factor": 2}
    assert curve_end(points[:2]) is None  # still improving: the sweep extends it


def _sweep(curves, windowed=True):
    return {"case": "pid", "scenario": "bump", "integrator": "fixed", "curves": curves, "wall_s": 1.0,
            "metric": "mean over the windows of the per-window % change of peak-to-peak bounce acceleration (the "
                      "paper's definition), against G = 0 (the passive gear)" if windowed else "% change of RMS",
            "metric_short": "mean of the per-window % changes, the paper's definition"}


REP = {"kind": "table4", "table": "Table 4", "paper_claims": {"bump_acceleration_p2p_change_pct": -49.7}}


def test_report_lists_rejected_points_with_reasons_and_never_as_a_best():
    latch = "does not return to equilibrium: bounce ends +77 mm from it"
    consistent = _curve("consistent", -1, [_point(0, (1, 2, 4)), _point(2, (0.8, 1.6, 3.2), False, [latch])])
    paper = _curve("paper", -1, [_point(0, (1, 2, 4)), _point(16, (0.5, 1.0, 2.0)),
                                 _point(64, (0.4, 0.8, 1.6), False, ["tyre lift-off (left): …"], lift_off=True)])
    sweep = _sweep([consistent, paper])
    text = "\n".join(report_compare.sweep_summary(sweep) + report_compare.sweep_verdict(sweep, REP, 5.2, 8.6e4)
                     + report_compare.sweep_points_table(sweep))
    assert "| consistent | -1 | none accepted |" in text
    assert "no point with G > 0 is accepted" in text
    assert "best accepted point is -50.0 %" in text
    assert "**rejected**: does not return to equilibrium" in text and latch in text
    assert "**rejected**: tyre lift-off" in text
    assert "A rejected point goes to -60.0 % at G × 64" in text
    assert "verdict" in text.splitlines()[text.splitlines().index("#### Every point of the sweep, with its verdict") + 2]
    assert "-20.0 %" not in text.split("A rejected point")[0]  # the latch's −20 % is never presented as a best


def test_summary_says_when_nothing_is_accepted_or_nothing_improves():
    sweep = _sweep([_curve("consistent", -1, [_point(0, (1, 2, 4)), _point(1, (0.5, 1, 2), False, ["unstable at equilibrium: x"])]),
                    _curve("paper", 1, [_point(0, (1, 2, 4)), _point(1, (1.1, 2.2, 4.4))])])
    top = {"scenarios": {"bump": {"reproduction": {**REP, "passive_case": "passive", "rows": [], "claims": {}},
                                  "servo_gain_sweep": sweep}}}
    top["scenarios"]["bump"]["reproduction"]["rows"] = [{"model": {"passive": 1.0}, "paper_passive": 1.0}]
    lines = "\n".join(report_compare.summary(None, [SimpleNamespace(name="bump")], top))
    assert "under `consistent` coupling: no point with G > 0 is accepted" in lines
    assert "under `paper` coupling: no accepted point improves on the passive gear" in lines


@pytest.fixture
def captured(monkeypatch):
    figures = []

    def keep(fig, path, layout=True):
        FigureCanvasAgg(fig).draw()  # a bare Figure (activegear.report.subplots): laid out on the PNG canvas savefig uses
        figures.append(fig)
        return f"figures/{path.name}"

    monkeypatch.setattr(report_compare, "_save", keep)
    return figures


@pytest.mark.slow
def test_sweep_figure_log_axis_rejected_marker_and_caption_lines(captured, tmp_path):
    rejected = _point(4, (0.8, 1.6, 3.2), False, ["does not return to equilibrium: x"])
    sweep = _sweep([_curve("consistent", -1, [_point(0, (1, 2, 4)), _point(0.25, (0.99, 1.98, 3.96)), rejected])])
    report_compare.sweep_figure(tmp_path, sweep, SimpleNamespace(name="bump", is_paper_random=lambda: False))
    fig = captured[-1]
    axes = [ax for ax in fig.axes if ax.get_visible()]
    for ax in axes:
        assert ax.get_xscale() == "log"  # no axis spent on negative G
        assert ax.get_xlim()[0] > 0
    markers = [line.get_marker() for ax in axes for line in ax.get_lines()]
    assert report_compare.REJECTED_MARKER in markers and "o" in markers
    labels = [line.get_label() for line in axes[0].get_lines()]
    assert "G = 0 (passive gear)" in labels


def test_random_sweep_figure_has_its_reference_lines_and_an_unclipped_title(captured, tmp_path):
    def rec(factor, value, accepted=True, lift=False):
        return {"factor": factor, "rms": {"bounce_acc": value, "bounce": 0.03}, "lift_off": lift, "accepted": accepted,
                "reasons": [] if accepted else ["tyre lift-off (nose): …"], "force_abs_max": {"nose": 1.0, "left": 1.0, "right": 1.0}}
    curve = _curve("paper", -1, [rec(0, 2.5), rec(1, 1.8), rec(32, 0.9, False, True)])
    sweep = _sweep([curve], windowed=False)
    report_compare.sweep_figure(tmp_path, sweep, SimpleNamespace(name="random", is_paper_random=lambda: True))
    fig = captured[-1]
    record = fig.axes[1]
    levels = {round(line.get_ydata()[0], 6) for line in record.get_lines() if len(set(line.get_ydata())) == 1}
    assert round(TABLE6["active"]["bounce_acc"], 6) in levels and round(TABLE6["passive"]["bounce_acc"], 6) in levels
    renderer = fig.canvas.get_renderer()
    box, figure_box = fig._suptitle.get_window_extent(renderer), fig.bbox
    assert figure_box.x0 <= box.x0 and box.x1 <= figure_box.x1 and box.y1 <= figure_box.y1
    lifted = [ln for ln in record.get_lines() if ln.get_marker() == report_compare.REJECTED_MARKER]
    accepted = [ln for ln in record.get_lines() if ln.get_marker() == "o"]
    assert len(lifted) == 1 and len(accepted) == 1  # only the point that lifts off carries the mark
