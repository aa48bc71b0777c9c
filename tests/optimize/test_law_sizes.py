"""The LQR's and MPC's sizes and magnitudes refused at validation by arithmetic on their options
(issue 21, items 3 and 6): before, `gear.horizon=10` took 216 s and 3.6 GB to validate, larger ones
and `sample_dt=1e-9` ended in MemoryError, and extreme weights in an "internal error" from the
Riccati solver with NumPy warnings. Each is now one line naming the key, exit 2, with nothing of
the size built (the validation stays far below the allocation the build would need)."""
import tracemalloc
import warnings

import pytest

from activegear.loader import load_study
from activegear.schema import StudyError

STUDY = ("kind: simulate\ngear: {type: %s}\nrunway: {type: bumps, bumps: [{position: 5, length: 2, height: 0.01}]}\n"
         "simulation: {duration: 1.0}\n")


@pytest.mark.parametrize("law, setting, key, fragment", [
    ("mpc", "gear.horizon=10", "gear.horizon", "1e+03 control intervals of 0.01 s; at most 200"),
    ("mpc", "gear.horizon=1000", "gear.horizon", "at most 200"),
    ("mpc", "gear.control_interval=100", "gear.control_interval", "must be <= 1 s"),
    ("mpc", "gear.sample_dt=1e-9", "gear.sample_dt", "samples per control interval"),
    ("lqr", "gear.sample_dt=1e-9", "gear.sample_dt", "samples per control interval"),
    ("mpc", "gear.weight_bounce=1e300", "gear.weight_bounce", "must be <= 1e+06"),
    ("lqr", "gear.weight_strut=1e300", "gear.weight_strut", "must be <= 1e+06"),
    ("lqr", "gear.weight_force=1e-300", "gear.weight_force", "must be >= 1e-09"),
])
def test_refused_before_anything_is_built(tmp_path, law, setting, key, fragment):
    path = tmp_path / "s.yaml"
    path.write_text(STUDY % law)
    tracemalloc.start()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no NumPy warning reaches the user
            with pytest.raises(StudyError) as info:
                load_study(path, [setting])
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    (line,) = info.value.lines
    assert line.startswith(f"--set: {key}: ") and fragment in line, line
    assert peak < 50e6, peak


@pytest.mark.parametrize("law", ["mpc", "lqr"])
def test_the_defaults_and_the_shipped_settings_pass(tmp_path, law):
    path = tmp_path / "s.yaml"
    path.write_text(STUDY % law)
    load_study(path, ["gear.horizon=0.5"] if law == "mpc" else [])
