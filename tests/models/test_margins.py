"""models.margins' records (metrics.json `loop_margins`): to_dict is JSON-able (non-finite as null,
as activegear.formats writes them) and from_dict gives back the record, every field has a unit, and
case_loop_margins is loop_margins of models.linearise's broken loop at every gear (the same
computation: equal exactly); a sampled law and a missing python-control give the short entry."""
import json
import math
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from activegear.models.linearise import loop_model
from activegear.models.margins import (NO_CONTROL_REASON, SAMPLED_REASON, CaseLoopMargins, FrequencyGrid,
                                       GearLoopMargins, GearsLoopMargins, LoopNotLinearised, case_loop_margins,
                                       loop_margins, loop_margins_from_dict)
from activegear.models.parameters import GEARS
from activegear.models.records import PerGear, units_of
from tests.models.test_linearise import pid_loop


def _gear(margin, crossover):
    return GearLoopMargins(margin, 20 * math.log10(margin) if math.isfinite(margin) else math.inf, crossover,
                           math.inf, math.nan, 0.98, 12.5, 0)


def _record():
    gears = GearsLoopMargins(_gear(math.inf, math.nan), _gear(2.5, 812.0), _gear(math.inf, math.nan))
    return CaseLoopMargins(True, "open", "L = loop_return/force_in", "describing function",
                           PerGear(0.01, 0.85, 0.63), FrequencyGrid(0.01, 1e5, 500), gears, ["a note"])


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return a == b


def test_to_dict_is_json_with_null_for_non_finite_and_round_trips():
    record = _record()
    data = record.to_dict()
    text = json.dumps(data, allow_nan=False)  # strict JSON: no Infinity, no NaN
    left = data["gears"]["left"]
    assert left["gain_margin"] == 2.5 and left["phase_margin_deg"] is None and left["gain_crossover_rad_s"] is None
    assert data["gears"]["nose"]["gain_margin"] is None and data["valve_amplitude"] == {"nose": 0.01, "left": 0.85,
                                                                                     "right": 0.63}
    back = loop_margins_from_dict(json.loads(text))
    assert isinstance(back, CaseLoopMargins)
    assert math.isinf(back.gears.nose.gain_margin) and back.gears.nose.gain_margin > 0  # null margin: ∞
    assert math.isnan(back.gears.nose.phase_crossover_rad_s)  # null frequency: none
    assert _same(back.to_dict(), data) and back.gears.left == record.gears.left
    short = LoopNotLinearised(False, SAMPLED_REASON)
    assert loop_margins_from_dict(json.loads(json.dumps(short.to_dict()))) == short


def test_every_field_carries_its_unit():
    units = units_of(CaseLoopMargins)
    assert units["gears.left.phase_margin_deg"] == "deg" and units["gears.right.gain_margin_db"] == "dB"
    assert units["gears.nose.gain_crossover_rad_s"] == "rad/s" and units["gears.nose.phase_crossover_rad_s"] == "rad/s"
    assert units["gears.left.gain_margin"] == "1" and units["gears.left.stability_margin"] == "1"
    assert units["valve_amplitude.left"] == "valve unit" and units["frequency_grid.max_rad_s"] == "rad/s"
    assert all(u is not None for u in units.values())
    assert GearLoopMargins.label("phase_margin_deg", "phase margin") == "phase margin (deg)"
    assert units_of(LoopNotLinearised) == {"linearised": "", "reason": ""}


@pytest.fixture(scope="module")
def pid_gear():
    pytest.importorskip("control")
    params, settings, built = pid_loop()
    return SimpleNamespace(system=built.system, parameters=built.parameters, description={"coupling": "consistent"},
                           sampled=None)


def test_case_record_is_loop_margins_of_each_broken_loop(pid_gear):
    amplitude = {"nose": 0.05, "left": 0.85, "right": 0.6}
    stability = {"describing_function": [{"at": "record peak", "amplitude": amplitude},
                                         {"at": "full valve", "amplitude": {g: 1.0 for g in GEARS}}]}
    record, bode = case_loop_margins(pid_gear, stability)
    assert record.linearised and record.valve_amplitude.to_dict() == amplitude
    for g in GEARS:
        model = loop_model(pid_gear.system, pid_gear.parameters, loop="open", gear=g,
                           valve_amplitude=[amplitude[k] for k in GEARS])
        m = loop_margins(model)
        assert getattr(record.gears, g).to_dict() == GearLoopMargins.of(m).to_dict()  # the same computation: equal
        np.testing.assert_array_equal(bode[g][0], m["omega"])
        np.testing.assert_array_equal(bode[g][1], m["response"])
    assert "describing function" in record.servo and any("describing function" in n for n in record.notes)
    # no describing function in the verdict: the small-signal loop, whose quadratic servo passes no force
    small, _ = case_loop_margins(pid_gear, None)
    assert small.valve_amplitude is None and "zero slope" in small.servo
    assert small.gears.left.gain_crossover_rad_s != small.gears.left.gain_crossover_rad_s  # nan: |L| = 0 < 1


def test_sampled_law_and_missing_python_control_give_the_short_entry(pid_gear, monkeypatch):
    record, bode = case_loop_margins(SimpleNamespace(sampled=object(), description={}), None)
    assert record == LoopNotLinearised(False, SAMPLED_REASON) and bode is None
    assert record.to_dict() == {"linearised": False, "reason": SAMPLED_REASON} and "discrete" in SAMPLED_REASON
    monkeypatch.setitem(sys.modules, "control", None)
    record, bode = case_loop_margins(pid_gear, None)
    assert record.reason == NO_CONTROL_REASON and "activegear[control]" in record.reason and bode is None


def test_every_path_of_a_loop_margins_entry_has_its_unit():
    """unit_of knows the loop_margins records (models.records): a frequency in rad/s (not the `_s` of
    a time), a margin in deg or dB, a ratio dimensionless, the short entry's reason not a quantity."""
    from activegear.models.records import DIMENSIONLESS, NOT_A_QUANTITY, unit_of

    assert unit_of("loop_margins.gears.left.gain_crossover_rad_s") == "rad/s"
    assert unit_of("loop_margins.gears.left.phase_margin_deg") == "deg"
    assert unit_of("loop_margins.gears.nose.gain_margin_db") == "dB"
    assert unit_of("loop_margins.gears.right.stability_margin") == DIMENSIONLESS
    assert unit_of("loop_margins.valve_amplitude.left") == "valve unit"
    assert unit_of("loop_margins.frequency_grid.max_rad_s") == "rad/s"
    assert unit_of("loop_margins.reason") == NOT_A_QUANTITY
