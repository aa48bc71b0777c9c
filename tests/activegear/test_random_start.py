"""Random runways start with the aircraft in static equilibrium on the profile under its wheels
(issue 8, item 1): no step at t = 0, whatever the profile's value there."""
import numpy as np
import pytest

from activegear.scenario import run_case
from activegear.loader import load_study
from tests.oracle import _attachment_matrix

GEARS = ("nose", "left", "right")


def random_study(tmp_path, seed, mapping="independent"):
    path = tmp_path / "random.yaml"
    path.write_text("kind: simulate\nrunway: {type: random, class: E, speed: 5.0, seed: %d, mapping: %s}\n"
                    "simulation: {duration: 1.0, integrator: cvodes}\n" % (seed, mapping))
    return load_study(path)


@pytest.mark.parametrize("seed", [1, 10])
def test_start_on_the_profile(tmp_path, seed):
    study = random_study(tmp_path, seed)
    result = run_case(study.scenario(), study.built["gear"])
    ground0 = np.array([result[f"ug_{g}"][0] for g in GEARS])
    assert np.max(np.abs(ground0)) > 5e-3  # the profile does not start at zero: the case is real
    for g in GEARS:  # every tyre and strut at its static deflection, wheels on the ground
        assert abs(result[f"tyre_compression_{g}"][0]) < 1e-12
        assert abs(result[f"strut_{g}"][0]) < 1e-12
        assert result[f"wheel_{g}"][0] == pytest.approx(result[f"ug_{g}"][0], abs=1e-12)
    body = np.linalg.solve(_attachment_matrix(study.parameters.values), ground0)  # independent T
    assert [result["bounce"][0], result["pitch"][0], result["roll"][0]] == pytest.approx(list(body), abs=1e-12)
    # no step: the first 0.2 s stay in contact with a tyre load far from zero
    early = result.t <= 0.2
    static = study.parameters.static_state()["tyre_load"]
    for i, g in enumerate(GEARS):
        assert np.min(result[f"tyre_force_{g}"][early]) > 0.5 * static[i]
