"""ISO 2631-1 comfort (docs/model.md §7): weightings against the published tables and an independent
polynomial evaluation, the digital filters against the analogue ones, the metrics on signals with
known answers, 1/3-octave bands by Parseval, the old ISO 2631 exposure lines, comfort labels."""
import json
import math
import time

import numpy as np
import pytest
from scipy import signal

from activegear.models import comfort
from activegear.models.comfort import (SEATED_FACTORS, WEIGHTINGS, comfort_metrics, comfort_reaction, crest_factor,
                            exposure_limit, frequency_response, mtvv, running_rms, sos, third_octave_centres,
                            third_octave_rms, vdv, weight_signal, weighted_rms)

# ISO 2631-1:1997 Table 3, weighting factor × 1000 at the nominal 1/3-octave centre (docs/model.md §7).
TABLE_3 = [
    ("Wk", 0.5, 418), ("Wk", 1.0, 482), ("Wk", 2.0, 531), ("Wk", 5.0, 1039), ("Wk", 6.3, 1054),
    ("Wk", 10.0, 988), ("Wk", 80.0, 132),
    ("Wd", 1.0, 1011), ("Wd", 4.0, 512),
    ("We", 1.0, 880), ("We", 10.0, 100),
]
DT = 1e-3
BAND = np.geomspace(0.5, 80.0, 400)


@pytest.mark.parametrize("name, f, table", TABLE_3)
def test_magnitude_at_nominal_centres_matches_iso_2631_table_3(name, f, table):
    tolerance = max(0.003 * table, 0.5)  # 0.3 % or the table's rounding, whichever is larger
    assert abs(1000 * abs(frequency_response(name, f)) - table) <= tolerance


def test_magnitude_at_exact_centres_matches_iso_8041():
    """ISO 8041 tabulates at the exact centres 10^(n/10) Hz to four digits. Wd at 10 Hz is 0.2017
    by the definition; the 212 of some Table 3 transcriptions is a misprint and is not tested."""
    assert abs(frequency_response("Wk", 10 ** 0.0)) == pytest.approx(0.4825, abs=5e-5)
    assert abs(frequency_response("Wk", 10 ** 1.0)) == pytest.approx(0.9884, abs=5e-5)
    assert abs(frequency_response("Wd", 10.0)) == pytest.approx(0.2017, abs=5e-5)


def _section_polynomials(name):
    """Numerator and denominator polynomials in s of each section, built here from the table alone
    (not from comfort.analogue_sections), in the 'multiply out' form."""
    p = WEIGHTINGS[name]
    w = {k: 2 * np.pi * p[k] for k in ("f1", "f2", "f3", "f4", "f5", "f6")}
    sections = [
        ([1, 0, 0], [1, math.sqrt(2) * w["f1"], w["f1"] ** 2]),                 # s²/(s² + √2 ω1 s + ω1²)
        ([w["f2"] ** 2], [1, math.sqrt(2) * w["f2"], w["f2"] ** 2]),            # ω2²/(…)
        ([w["f4"] ** 2 / w["f3"], w["f4"] ** 2],                                # (1 + s/ω3)·ω4² / (s² + ω4 s/Q4 + ω4²)
         [1, w["f4"] / p["Q4"], w["f4"] ** 2]),
    ]
    if np.isfinite(p["f5"]):
        sections.append(([1, w["f5"] / p["Q5"], w["f5"] ** 2], [1, w["f6"] / p["Q6"], w["f6"] ** 2]))
    return sections


@pytest.mark.parametrize("name", list(WEIGHTINGS))
def test_frequency_response_equals_an_independent_polynomial_evaluation(name):
    num, den = np.array([1.0]), np.array([1.0])
    for b, a in _section_polynomials(name):
        num, den = np.polymul(num, b), np.polymul(den, a)
    f = np.geomspace(0.1, 400.0, 300)
    _, expected = signal.freqs(num, den, worN=2 * np.pi * f)
    np.testing.assert_allclose(frequency_response(name, f), expected, rtol=1e-10, atol=0)


@pytest.mark.parametrize("name", list(WEIGHTINGS))
def test_digital_filter_matches_analogue_within_one_percent_up_to_80_hz(name):
    """1 % is the requirement; the design reaches 0.005 % in magnitude and 3.5° in phase at 1 kHz."""
    _, digital = signal.sosfreqz(sos(name, DT), worN=BAND, fs=1 / DT)
    analogue = frequency_response(name, BAND)
    magnitude_error = np.abs(np.abs(digital) / np.abs(analogue) - 1)
    assert magnitude_error.max() < 0.01
    assert magnitude_error.max() < 1e-4
    assert np.degrees(np.abs(np.angle(digital / analogue))).max() < 4.0


@pytest.mark.parametrize("dt, worst", [(1.25e-4, 1e-5), (5e-4, 1e-4), (2e-3, 1e-3), (4e-3, 5e-3)])
def test_digital_filter_accuracy_over_sampling_intervals(dt, worst):
    for name in WEIGHTINGS:
        _, digital = signal.sosfreqz(sos(name, dt), worN=BAND, fs=1 / dt)
        assert np.max(np.abs(np.abs(digital) / np.abs(frequency_response(name, BAND)) - 1)) < worst


@pytest.mark.parametrize("name", list(WEIGHTINGS))
def test_plain_bilinear_reads_3_4_percent_low_at_80_hz_and_section_prewarp_does_not_cure_it(name):
    """docs/model.md §7: the bilinear transform without pre-warping is 3.4 % low at 80 Hz at 1 kHz.
    Pre-warping each section at its own corner (method 'prewarped') still misses 1 % (≈ 1.4 %)."""
    f = np.array([80.0])
    response = np.ones(1, dtype=complex)
    for b, a in _section_polynomials(name):
        bz, az = signal.bilinear(b, a, fs=1 / DT)
        response *= signal.freqz(bz, az, worN=f, fs=1 / DT)[1]
    plain_error = abs(response[0]) / abs(frequency_response(name, 80.0)) - 1
    assert plain_error == pytest.approx(-0.034, abs=0.001)
    _, prewarped = signal.sosfreqz(sos(name, DT, method="prewarped"), worN=f, fs=1 / DT)
    prewarped_error = abs(prewarped[0]) / abs(frequency_response(name, 80.0)) - 1
    assert prewarped_error < -0.01


def test_weight_signal_is_the_sos_cascade_and_fast():
    x = np.random.default_rng(1).standard_normal(10001)
    for name in WEIGHTINGS:
        np.testing.assert_allclose(weight_signal(name, x, DT), signal.sosfilt(sos(name, DT), x),
                                   rtol=0, atol=1e-12 * np.max(np.abs(x)))
    best = min(_timed(lambda: weight_signal("Wk", x, DT)) for _ in range(3))
    assert best < 0.1


def _timed(call):
    start = time.perf_counter()
    call()
    return time.perf_counter() - start


@pytest.mark.parametrize("name, f", [("Wk", 4.0), ("Wk", 10.0), ("Wd", 4.0), ("We", 1.0)])
def test_sinusoid_metrics(name, f):
    """A sin(2πft) filtered from rest over 30 s; the first 10 s (start-up transient: slowest pole,
    H_h, decays as e^{−1.78 t}, < 1e-7 after 10 s) are discarded; the remaining T = 20 s hold whole
    periods. Then a_w = |W|A/√2, crest factor √2, MTVV = a_w, VDV = |W|A(3T/8)^¼."""
    amplitude = 2.0
    t = np.arange(30001) * DT
    a_w = weight_signal(name, amplitude * np.sin(2 * np.pi * f * t), DT)[10000:30000]
    duration = a_w.size * DT
    gain = abs(frequency_response(name, f))
    # rel=1e-3: the digital filter's gain is within 1e-4 of |W| (test above); the sampled peak of a
    # 10-Hz sine at 1 kHz is within 1 − cos(π f Δt) = 4.9e-4 of its amplitude.
    assert weighted_rms(a_w) == pytest.approx(gain * amplitude / math.sqrt(2), rel=1e-3)
    assert crest_factor(a_w) == pytest.approx(math.sqrt(2), rel=1e-3)
    assert mtvv(a_w, DT) == pytest.approx(weighted_rms(a_w), rel=1e-6)
    assert vdv(a_w, DT) == pytest.approx(gain * amplitude * (3 * duration / 8) ** 0.25, rel=1e-3)


def test_running_rms_of_a_constant_rms_signal_is_constant():
    """Integer-Hz multi-sine: every 1-s window holds whole periods, so after the first τ the running
    RMS is exactly the RMS; before it (signal zero before the record) it is smaller."""
    t = np.arange(8000) * DT
    x = np.sin(2 * np.pi * 3 * t) + 0.5 * np.cos(2 * np.pi * 7 * t + 0.3) + 0.2 * np.sin(2 * np.pi * 20 * t)
    r = running_rms(x, DT, tau=1.0)
    assert r.shape == x.shape
    np.testing.assert_allclose(r[999:], weighted_rms(x), rtol=1e-9)
    assert np.all(r[:999] <= weighted_rms(x) * (1 + 1e-9))
    assert np.all(np.diff(running_rms(np.ones(3000), DT)[:1000]) > 0)  # ramp over the first τ
    np.testing.assert_allclose(running_rms(np.ones(3000), DT)[999:], 1.0, rtol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_mtvv_is_at_least_the_rms_on_whole_windows(seed):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(10000) * (1 + 5 * (rng.random(10000) > 0.995))  # noise with spikes
    assert mtvv(x, DT) >= weighted_rms(x)
    a_w = weight_signal("Wk", x, DT)
    assert mtvv(a_w, DT) >= weighted_rms(a_w)


def test_mtvv_below_rms_is_possible_when_the_record_is_not_whole_windows():
    """Why the running-RMS docstring states its condition: N = m + 1 samples with energy only at
    both ends — no 1-s window holds both."""
    x = np.zeros(1001)
    x[0] = x[-1] = 1.0
    assert mtvv(x, DT) < weighted_rms(x)


def test_vdv_scales_linearly_and_integrates_the_fourth_power():
    x = np.random.default_rng(2).standard_normal(5000)
    assert vdv(2 * x, DT) == pytest.approx(2 * vdv(x, DT), rel=1e-12)
    assert vdv(np.full(4000, 3.0), DT) == pytest.approx(3.0 * 4.0 ** 0.25, rel=1e-12)


def test_third_octave_centres_exact_and_nominal():
    exact, nominal = third_octave_centres()
    assert nominal == [0.5, 0.63, 0.8, 1.0, 1.25, 1.6, 2.0, 2.5, 3.15, 4.0, 5.0, 6.3, 8.0, 10.0, 12.5, 16.0,
                       20.0, 25.0, 31.5, 40.0, 50.0, 63.0, 80.0]
    np.testing.assert_allclose(exact, 10 ** (np.arange(-3, 20) / 10), rtol=1e-14)
    np.testing.assert_allclose(exact, nominal, rtol=0.03)  # nominal labels are the rounded centres


def test_third_octave_rms_of_a_sinusoid_sits_in_its_band():
    centres, nominal = third_octave_centres()
    t = np.arange(10000) * DT  # 10 s: bins every 0.1 Hz
    on_bin = third_octave_rms(3.0 * np.sin(2 * np.pi * 5.0 * t), DT, centres)
    band = nominal.index(5.0)
    assert on_bin[band] == pytest.approx(3.0 / math.sqrt(2), rel=1e-10)
    assert np.max(np.delete(on_bin, band)) < 1e-10
    between_bins = third_octave_rms(3.0 * np.sin(2 * np.pi * 6.33 * t), DT, centres)  # 63.3 periods
    band = nominal.index(6.3)
    assert between_bins[band] ** 2 > 0.95 * np.sum(between_bins ** 2)
    assert np.sum(between_bins ** 2) == pytest.approx(np.var(3.0 * np.sin(2 * np.pi * 6.33 * t)), rel=0.01)


def test_third_octave_band_powers_sum_to_the_variance():
    rng = np.random.default_rng(3)
    n = 10000
    white = rng.standard_normal(n) + 0.7  # nonzero mean: DC is not a band
    centres, _ = third_octave_centres(0.1, 500.0)  # bands cover every bin 0.1 … 500 Hz
    assert np.sum(third_octave_rms(white, DT, centres) ** 2) == pytest.approx(np.var(white), rel=1e-12)
    # band-limited to 0.5–80 Hz, analysed with the 0.5–80 Hz bands
    spectrum = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n, DT)
    spectrum[(f < 0.5) | (f > 78.0)] = 0.0
    limited = np.fft.irfft(spectrum, n)
    centres, _ = third_octave_centres()
    assert np.sum(third_octave_rms(limited, DT, centres) ** 2) == pytest.approx(np.var(limited), rel=1e-12)


def test_exposure_lines_of_iso_2631_1978():
    f = np.array([1.0, 2.0, 4.0, 5.0, 6.3, 8.0, 16.0, 80.0])
    np.testing.assert_allclose(exposure_limit(f, 8),
                               [0.63, 0.315 * math.sqrt(2), 0.315, 0.315, 0.315, 0.315, 0.63, 3.15], rtol=1e-12)
    for hours, level in ((1, 1.18), (4, 0.53), (24, 0.14)):
        assert exposure_limit(5.0, hours) == pytest.approx(level)
    assert exposure_limit(5.0, 8, boundary="comfort") == pytest.approx(0.1)
    assert exposure_limit(5.0, 8, boundary="exposure") == pytest.approx(0.63)
    assert np.all(np.isnan(exposure_limit([0.5, 100.0], 8)))
    with pytest.raises(ValueError):
        exposure_limit(5.0, 3)
    with pytest.raises(ValueError):
        exposure_limit(5.0, 8, boundary="health")


@pytest.mark.parametrize("value, labels", [
    (0.0, ["not uncomfortable"]),
    (0.2, ["not uncomfortable"]),
    (0.315, ["a little uncomfortable"]),
    (0.55, ["a little uncomfortable", "fairly uncomfortable"]),
    (0.63, ["fairly uncomfortable"]),
    (0.7, ["fairly uncomfortable"]),
    (0.9, ["fairly uncomfortable", "uncomfortable"]),
    (1.1, ["uncomfortable"]),
    (1.3, ["uncomfortable", "very uncomfortable"]),
    (1.7, ["very uncomfortable"]),
    (2.2, ["very uncomfortable", "extremely uncomfortable"]),
    (3.0, ["extremely uncomfortable"]),
])
def test_comfort_reaction_labels(value, labels):
    assert comfort_reaction(value) == labels


def test_comfort_reaction_rejects_negative_and_nan():
    for bad in (-0.1, float("nan")):
        with pytest.raises(ValueError):
            comfort_reaction(bad)


def test_comfort_metrics_of_sinusoids():
    """Bounce at 5 Hz, pitch at 1 Hz, roll at 2 Hz over 60 s, filtered from rest. The whole record
    is evaluated, start-up transient included: it costs < 1 % of a_w and VDV, but it sets the peak
    (crest factor 1.46 for Wk at 5 Hz, 1.50 and 1.82 for We at 1 and 2 Hz) and the largest 1-s
    running RMS (MTVV/a_w up to 1.08), so those are checked against the metric functions applied to
    the weighted signal; their analytic values are tested in test_sinusoid_metrics."""
    t = np.arange(60001) * DT
    bounce, pitch, roll = (amp * np.sin(2 * np.pi * f * t) for amp, f in ((1.5, 5.0), (0.8, 1.0), (0.5, 2.0)))
    out = comfort_metrics(t, bounce, pitch, roll)
    json.dumps(out, allow_nan=False)
    expected = {"z": ("Wk", 1.5, 5.0), "pitch": ("We", 0.8, 1.0), "roll": ("We", 0.5, 2.0)}
    for axis, (name, amp, f) in expected.items():
        entry = out["axes"][axis]
        assert entry["weighting"] == name
        assert entry["a_w"] == pytest.approx(abs(frequency_response(name, f)) * amp / math.sqrt(2), rel=0.01)
        assert entry["k_a_w"] == pytest.approx(SEATED_FACTORS[axis] * entry["a_w"], rel=1e-12)
        a_w = weight_signal(name, {"z": bounce, "pitch": pitch, "roll": roll}[axis], DT)
        assert entry["a_w"] == weighted_rms(a_w) and entry["mtvv"] == mtvv(a_w, DT) and entry["vdv"] == vdv(a_w, DT)
        assert entry["crest_factor"] == pytest.approx(crest_factor(a_w), rel=1e-12)
        assert 0.999 * math.sqrt(2) <= entry["crest_factor"] < 2.0  # √2 plus the start-up overshoot
        assert entry["mtvv_ratio"] == pytest.approx(mtvv(a_w, DT) / weighted_rms(a_w), rel=1e-12)
        assert 0.999 <= entry["mtvv_ratio"] < 1.1  # 1 plus the start-up transient in the first seconds
        assert entry["vdv_ratio"] == pytest.approx((3 / 8) ** 0.25 * math.sqrt(2), rel=0.01)
        assert entry["basic_method_sufficient"] is True
    total = math.sqrt(sum(out["axes"][a]["k_a_w"] ** 2 for a in expected))
    assert out["total"]["a_v"] == pytest.approx(total, rel=1e-12)
    assert out["total"]["comfort_reaction"] == comfort_reaction(total)
    assert out["duration"] == pytest.approx(60.001)


def test_comfort_metrics_of_silence_and_bad_grids():
    t = np.arange(2001) * DT
    out = comfort_metrics(t, np.zeros_like(t), np.zeros_like(t), np.zeros_like(t))
    json.dumps(out, allow_nan=False)
    assert out["axes"]["z"]["crest_factor"] is None and out["total"]["comfort_reaction"] == ["not uncomfortable"]
    with pytest.raises(ValueError):
        comfort_metrics(t ** 1.01, t, t, t)


def test_unknown_names_and_slow_sampling_are_refused():
    with pytest.raises(ValueError, match="Wk"):
        frequency_response("Wx", 1.0)
    with pytest.raises(ValueError):
        sos("Wk", 1 / 200)
    with pytest.raises(ValueError):
        sos("Wk", DT, method="impulse")
    with pytest.raises(ValueError):
        weight_signal("Wk", np.zeros((2, 10)), DT)


def test_seated_factors_and_table_values():
    assert SEATED_FACTORS == {"z": 1.0, "roll": 0.63, "pitch": 0.40, "yaw": 0.20}
    assert WEIGHTINGS["Wk"]["f5"] == 2.37 and WEIGHTINGS["Wd"]["f5"] == math.inf
    assert comfort.sos("Wk", DT).shape == (5, 6) and comfort.sos("We", DT, method="prewarped").shape == (3, 6)


@pytest.mark.parametrize("name", ["Wk", "We", "Wd"])
@pytest.mark.parametrize("dt", [1e-3, 2e-3])
def test_state_space_filter_equals_the_sections(name, dt):
    """comfort.state_space (the weighting as filter states, for the NLP and the QP) gives
    weight_signal's numbers: a scrambled feed or a wrong cascade order fails by orders of magnitude."""
    x = np.random.default_rng(7).normal(size=2000)
    a, b, c, d = comfort.state_space(name, dt)
    s, y = np.zeros(a.shape[0]), np.empty_like(x)
    for k, xk in enumerate(x):
        y[k] = (c @ s)[0] + d[0, 0] * xk
        s = a @ s + b[:, 0] * xk
    reference = comfort.weight_signal(name, x, dt)
    assert np.max(np.abs(y - reference)) <= 1e-10 * np.max(np.abs(reference))
