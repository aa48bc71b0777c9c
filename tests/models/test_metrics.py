"""Figures of merit on synthetic results with known answers."""
import numpy as np
import pytest

from activegear.models.metrics import peak_to_peak, rms, settling_time, window_metrics
from activegear.models.simulation import SimulationResult


def test_rms_and_peak_to_peak_of_a_sinusoid():
    t = np.linspace(0, 10, 100001)
    y = 3 * np.sin(2 * np.pi * t)
    assert rms(y) == pytest.approx(3 / np.sqrt(2), rel=1e-4)
    assert peak_to_peak(y) == pytest.approx(6, rel=1e-6)


def test_settling_time_of_a_decaying_oscillation():
    """y = e^{−t/τ} cos(ωt) from t = 0, settles within 2 % of its peak-to-peak when its envelope
    drops below that band: last crossing near τ·ln(1/(0.02·p2p))."""
    t = np.linspace(0, 20, 200001)
    tau = 1.0
    y = np.exp(-t / tau) * np.cos(2 * np.pi * 2 * t)
    p2p = y.max() - y.min()
    settle = settling_time(t, y, 0.0, band=0.02)
    envelope_time = tau * np.log(1 / (0.02 * p2p))
    assert envelope_time - 0.25 <= settle <= envelope_time + 1e-3  # last excursion within one half period
    assert np.all(np.abs(y[t >= settle]) <= 0.02 * p2p + 1e-12)


def test_settling_none_when_flat_and_end_when_never_settled():
    t = np.linspace(0, 1, 101)
    assert settling_time(t, np.zeros_like(t), 0.0) is None
    assert settling_time(t, np.sin(20 * t) * (1 + t), 0.0) == pytest.approx(1.0, abs=0.02)


def test_window_metrics_last_window_is_closed():
    t = np.linspace(0, 2, 201)
    columns = {c: np.zeros_like(t) for c in ("bounce_acc", "bounce", "pitch_acc", "roll_acc", "pitch", "roll")}
    for g in ("nose", "left", "right"):
        columns[f"strut_{g}"] = np.zeros_like(t)
        columns[f"wheel_{g}"] = np.zeros_like(t)
    columns["bounce"][-1] = 1.0  # only the final sample moves
    result = SimulationResult(t, columns)
    w = window_metrics(result, {"a": (0.0, 1.0), "b": (1.0, 2.0)})
    assert w["a"]["bounce_p2p"] == 0.0 and w["b"]["bounce_p2p"] == 1.0
