"""The verdicts activegear.scenario derives from a run, against hand computations: the comfort
verdict (below which ISO 2631:1978 fatigue-decreased-proficiency line the bounce acceleration stays)
on sinusoids whose 1/3-octave RMS is known in closed form, and the σ-equivalence of the passive
random case on numbers whose answer is known."""
import numpy as np
import pytest

from activegear.scenario import comfort_summary, sigma_equivalence

# ISO 2631:1978 vertical fatigue-decreased-proficiency boundary, flat 4–8 Hz level (m/s² RMS) by
# exposure (M.J. Griffin, Handbook of Human Vibration, 1990), and its shape: ·(4/f)^½ below 4 Hz,
# ·f/8 above 8 Hz. Typed here from the standard, not read from models.comfort.
FLAT_LEVEL = {1: 1.18, 4: 0.53, 8: 0.315, 24: 0.14}


def fatigue_line(f, hours):
    return FLAT_LEVEL[hours] * (np.sqrt(4.0 / f) if f < 4.0 else (f / 8.0 if f > 8.0 else 1.0))


class Record:
    """A stand-in for a SimulationResult: 10 s at 1 kHz, a bounce sinusoid, no pitch or roll."""

    def __init__(self, frequency, rms, duration=10.0, dt=1e-3):
        self.t = np.arange(int(round(duration / dt)) + 1)[:-1] * dt  # whole periods: no leakage
        self.columns = {"bounce_acc": np.sqrt(2.0) * rms * np.sin(2 * np.pi * frequency * self.t),
                        "pitch_acc": np.zeros_like(self.t), "roll_acc": np.zeros_like(self.t)}

    def __getitem__(self, name):
        return self.columns[name]


# (frequency Hz, RMS m/s²): 5 Hz lies in the band centred on 10^0.7 = 5.01 Hz (flat part of the
# lines); 16 Hz in the 10^1.2 = 15.85 Hz band, where a line is L·15.85/8; 2 Hz in the 10^0.3 = 2.0 Hz
# band, L·(4/1.995)^½. On a 10-s record each is an exact FFT bin, so the band RMS is the sinusoid's.
CASES = [(5.0, 0.2), (5.0, 0.1), (5.0, 2.0), (16.0, 0.5), (16.0, 0.25), (2.0, 0.6), (2.0, 0.3)]


@pytest.mark.parametrize("frequency, rms", CASES)
def test_below_the_fatigue_line_verdict(frequency, rms):
    centre = 10 ** (round(10 * np.log10(frequency)) / 10)
    expected = {f"{h}h": rms <= fatigue_line(centre, h) for h in FLAT_LEVEL}
    third = comfort_summary(Record(frequency, rms))["third_octave"]
    band = int(np.argmin(np.abs(third["centre_hz"] - centre)))
    assert third["bounce_acc_rms"][band] == pytest.approx(rms, rel=1e-9)
    assert third["below_fatigue_line"] == expected
    met = [h for h in FLAT_LEVEL if expected[f"{h}h"]]
    assert third["longest_exposure_met_h"] == (max(met) if met else None)


def test_below_the_fatigue_line_hand_cases():
    """The same verdict written out for three records (no formula shared with the test above)."""
    below = {f: comfort_summary(Record(*f))["third_octave"] for f in ((5.0, 0.2), (5.0, 0.1), (5.0, 2.0))}
    assert below[(5.0, 0.2)]["below_fatigue_line"] == {"1h": True, "4h": True, "8h": True, "24h": False}
    assert below[(5.0, 0.2)]["longest_exposure_met_h"] == 8
    assert below[(5.0, 0.1)]["longest_exposure_met_h"] == 24
    assert below[(5.0, 2.0)]["below_fatigue_line"] == {"1h": False, "4h": False, "8h": False, "24h": False}
    assert below[(5.0, 2.0)]["longest_exposure_met_h"] is None


def test_sigma_equivalence_scales_sigma_by_paper_over_model():
    """The passive model is linear in σ: a model RMS twice the paper's means the paper's RMS is
    reached at half the σ (and at twice the σ when the model gives half)."""
    reproduction = {"rows": {"bounce_acc": {"paper": 1.0, "model": 2.2}, "bounce": {"paper": 0.014, "model": 0.05}}}
    variability = {"mappings": {
        "same": {"summary": {"bounce_acc": {"mean": 2.0}, "bounce": {"mean": 0.042}}},
        "delayed": {"summary": {"bounce_acc": {"mean": 0.5}, "bounce": {"mean": 0.007}}}}}
    out = sigma_equivalence(reproduction, variability, 0.032)
    assert set(out) == {"same", "delayed"}
    assert out["same"]["bounce_acc"] == pytest.approx(0.016, rel=1e-12)
    assert out["same"]["bounce"] == pytest.approx(0.032 / 3, rel=1e-12)
    assert out["delayed"]["bounce_acc"] == pytest.approx(0.064, rel=1e-12)
    assert out["delayed"]["bounce"] == pytest.approx(0.064, rel=1e-12)
