"""One verdict rule for every law (issue 20, item 5): a record that does not return to equilibrium
within the verdict's limits is rejected, with the reason code `no_return`, whatever built it —
continuous or sampled, linear or not. The same drifting synthetic record is judged as the record of
every gear type of the app's registry (activegear.gear.GEAR_LAWS), and the same record made to
return is accepted for every one, so the rejection is the return rule's and nothing else's.

The drift: struts that decay from 5 mm and then creep 1 mm/s over the last 2 s of 10 s; the limit is
RETURN_TOLERANCE × their peak-to-peak, which the creep's 2 mm exceeds by construction
(asserted below against the module's own constant, so a change of the tolerance shows here).
"""
import numpy as np
import pytest

from activegear.gear import GEAR, GEAR_LAWS, build_gear
from activegear.models.parameters import load_parameters
from activegear.models.stability import RETURN_TOLERANCE, assess
from activegear.schema import Checker
from tests.models.test_stability import synthetic

GEARS = ("nose", "left", "right")
RATE_ROW = [0, 0, 0, 0, 0, 0, 5e4, 0, 0, 0, 0, 0]
# The least options each law needs to be built; every law of the registry must appear here (the
# test below fails for a new law until it is added, so no law escapes the rule).
SECTIONS = {
    "passive": {"type": "passive"},
    "pid": {"type": "pid"},
    "skyhook": {"type": "skyhook", "c_sky": 1e4},
    "state_feedback": {"type": "state_feedback", "K": [RATE_ROW] * 3},
    "lqr": {"type": "lqr", "control_interval": 0.004},
    "mpc": {"type": "mpc", "control_interval": 0.004, "horizon": 0.04},
}


@pytest.fixture(scope="module")
def fokker():
    return load_parameters()


def records():
    t = np.linspace(0.0, 10.0, 10001)
    decaying = 5e-3 * np.exp(-2.0 * t) * np.cos(8.0 * t)
    creep = 1e-3 * np.clip(t - 8.0, 0.0, None)  # m: 1 mm/s over the last 2 s
    drifting = decaying + creep
    assert 2e-3 > RETURN_TOLERANCE * np.ptp(drifting)  # the creep is beyond the limit by construction
    return synthetic(t, [decaying] * 3), synthetic(t, [drifting] * 3)


def test_every_registered_law_is_covered():
    assert set(SECTIONS) == set(GEAR_LAWS)


@pytest.mark.parametrize("law", sorted(SECTIONS))
def test_a_drifting_record_is_rejected_and_a_returning_one_accepted_for_every_law(fokker, law):
    checker = Checker("inline")
    gear = build_gear(GEAR.check(checker, "gear", dict(SECTIONS[law])), fokker, checker)
    assert not checker.errors, checker.errors
    returning, drifting = records()
    good = assess(gear.system, gear.parameters, returning, fokker, gear.sampled)
    bad = assess(gear.system, gear.parameters, drifting, fokker, gear.sampled)
    assert good["accepted"] and "no_return" not in good["reason_codes"], good["reasons"]
    assert not bad["accepted"] and bad["reason_codes"] == ["no_return"]
    assert not any("equilibrium" in w for w in bad["warnings"])  # a reason, never only a warning
    texts = [r for r in bad["reasons"] if "strut_" in r]
    assert len(texts) == 3  # every drifting strut named
    # the words follow the law: only a continuous linear stable loop is told it is "still moving"
    still_moving = "linear and stable" in texts[0]
    assert still_moving == (gear.sampled is None and gear.linear)
