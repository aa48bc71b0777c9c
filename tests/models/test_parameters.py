"""Parameter presets, overrides and validation; static state (docs/model.md §2.4)."""
import numpy as np
import pytest

from activegear.models.parameters import LIMIT_NAMES, PRESETS, SYMBOL_NAMES, ParameterError, load_parameters


def test_preset_has_every_symbol_with_unit_and_source():
    preset = PRESETS["fokker_paper"]
    assert set(preset["values"]) == set(SYMBOL_NAMES) | set(LIMIT_NAMES)
    assert "Table 1" in preset["source"] and "Currey" in preset["source"]  # the stroke's source


def test_tyre_damping_follows_the_papers_rule():
    p = load_parameters()
    assert p["ct2"] == pytest.approx(2 * 0.1 * (p["kt2"] * p["m2"]) ** 0.5, rel=1e-3)


def test_overrides_by_symbol_and_vector_order():
    p = load_parameters("fokker_paper", {"ks2": 4.5e5, "cs2": 0})
    assert p["ks2"] == 4.5e5 and p["cs2"] == 0.0
    assert list(p.vector()) == [p[n] for n in SYMBOL_NAMES]
    assert load_parameters()["ks2"] == 4.08e5  # the preset itself is untouched


@pytest.mark.parametrize("overrides, key, words", [
    ({"M": -1.0}, "aircraft.overrides.M", "> 0"),
    ({"M": 0}, "aircraft.overrides.M", "> 0"),
    ({"Ixx": 0.0}, "aircraft.overrides.Ixx", "> 0"),
    ({"ks1": -5.0}, "aircraft.overrides.ks1", "> 0"),
    ({"cs1": -1.0}, "aircraft.overrides.cs1", ">= 0"),
    ({"a": 0.0}, "aircraft.overrides.a", "> 0"),
    ({"kz": 1.0}, "aircraft.overrides.kz", "unknown parameter"),
    ({"m1": "heavy"}, "aircraft.overrides.m1", "expected a number"),
    ({"m1": True}, "aircraft.overrides.m1", "expected a number"),
])
def test_invalid_overrides_name_the_key(overrides, key, words):
    with pytest.raises(ParameterError) as info:
        load_parameters("fokker_paper", overrides)
    (line,) = info.value.lines
    assert line.startswith(key + ":") and words in line


def test_every_problem_is_reported():
    with pytest.raises(ParameterError) as info:
        load_parameters("fokker_paper", {"M": -1, "kz": 2, "cs2": -3})
    assert len(info.value.lines) == 3


def test_unknown_preset():
    with pytest.raises(ParameterError) as info:
        load_parameters("boeing")
    assert "allowed: fokker_paper" in info.value.lines[0]


def test_static_state_balances_the_weight():
    p = load_parameters("fokker_paper", {"d": 3.0, "e": 4.5, "a": 8.0})
    s = p.static_state()
    weight = p["M"] * 9.81
    assert s["strut_load"].sum() == pytest.approx(weight, rel=1e-12)
    # moments about the CG vanish: pitch (nose ahead by a, mains behind by b) and roll (left d, right e)
    loads = s["strut_load"]
    assert loads[0] * p["a"] == pytest.approx((loads[1] + loads[2]) * p["b"], rel=1e-12)
    assert loads[1] * p["d"] == pytest.approx(loads[2] * p["e"], rel=1e-12)
    unsprung = np.array([p["m1"], p["m2"], p["m3"]])
    tyre_stiffness = np.array([p["kt1"], p["kt2"], p["kt3"]])
    assert s["tyre_deflection"] == pytest.approx((loads + 9.81 * unsprung) / tyre_stiffness, rel=1e-12)
