"""The figures' line thinning (activegear.report.thinned) and fixed layout (fixed_layout): what is
thinned keeps every extreme a pixel column could show, and the fixed margins keep every panel and
its labels inside the figure without overlap."""
import numpy as np
import pytest

from activegear.report import LINE_BUCKETS, fixed_layout, subplots, thinned


def test_a_short_line_is_left_alone():
    t = np.linspace(0, 1, 4 * LINE_BUCKETS - 1)
    tt, yy = thinned(t, np.sin(t))
    assert tt is not None and len(tt) == len(t)


@pytest.mark.parametrize("n", [10_001, 10_000, 123_457])
def test_thinning_keeps_the_extremes_of_every_bucket_in_time_order(n):
    rng = np.random.default_rng(n)
    t = np.linspace(0.0, 10.0, n)
    y = np.cumsum(rng.normal(size=n)) + 50 * (np.arange(n) == n // 3)  # a one-sample spike
    tt, yy = thinned(t, y)
    assert len(tt) <= 2 * LINE_BUCKETS + n % LINE_BUCKETS + n // LINE_BUCKETS + 2
    assert np.all(np.diff(tt) > 0)  # time order, no duplicates
    assert tt[0] == t[0] and tt[-1] == t[-1]
    assert yy.max() == y.max() and yy.min() == y.min()  # the spike and the trough are drawn
    size = n // LINE_BUCKETS
    for b in (0, LINE_BUCKETS // 2, LINE_BUCKETS - 1):  # each bucket's own extremes survive
        chunk = y[b * size:(b + 1) * size]
        assert chunk.max() in yy and chunk.min() in yy
    assert set(yy) <= set(y)  # only real samples, no interpolation


def _boxes(fig):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)  # the canvas savefig renders PNGs with
    canvas.draw()
    renderer = canvas.get_renderer()
    return [ax.get_tightbbox(renderer) for ax in fig.axes], fig.bbox, renderer


@pytest.mark.parametrize("rows, cols, size, sharex", [(4, 1, (8, 9), True), (2, 3, (10, 5.5), True),
                                                      (2, 2, (11, 7.8), False), (1, 1, (8, 3.0), False)])
def test_fixed_margins_keep_panels_and_labels_inside_and_apart(rows, cols, size, sharex):
    fig, axes = subplots(rows, cols, figsize=size, sharex=sharex, squeeze=False)
    for i, ax in enumerate(axes.ravel()):
        ax.plot([1e-1, 1e2], [1e-5, 1e3])
        ax.set_yscale("log")
        ax.set(title=f"panel {i}", ylabel="bounce acc. RMS (m/s²)")
        if not sharex or i >= (rows - 1) * cols:
            ax.set_xlabel("time (s)")
    fig.suptitle("a title\nof two lines")
    fixed_layout(fig)
    boxes, frame, renderer = _boxes(fig)
    for box in boxes:
        assert box.x0 >= frame.x0 - 1 and box.y0 >= frame.y0 - 1 and box.x1 <= frame.x1 + 1 and box.y1 <= frame.y1 + 1
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            overlap_w = min(a.x1, b.x1) - max(a.x0, b.x0)
            overlap_h = min(a.y1, b.y1) - max(a.y0, b.y0)
            assert overlap_w <= 1 or overlap_h <= 1  # no two panels' labels on top of each other
    title = fig._suptitle.get_window_extent(renderer)
    assert all(title.y0 >= box.y1 - 1 for box in boxes)  # the suptitle clears every panel
