"""Unit tests of activegear.schema: the specs, error attribution, YAML reading and --set."""
from __future__ import annotations

import math

import pytest
import yaml

from activegear.schema import (REQUIRED, Checker, Choice, Flag, Free, Integer, ListOf, MapOf, Number, Pair, Section,
                               StudyError, Text, apply_set, load_yaml, parse_set, read_yaml)
from activegear.loader import load_study


def check(spec, value, key="x", set_keys=()):
    """(normalised value, error lines) of one spec on one value."""
    checker = Checker("s.yaml", set_keys)
    return spec.check(checker, key, value), checker.errors


# --- Number, Integer ---------------------------------------------------------------------------

@pytest.mark.parametrize("value, ok", [(0.0, False), (-1, False), (1e-12, True), (5, True)])
def test_number_gt(value, ok):
    result, errors = check(Number(gt=0, unit="s"), value, "simulation.duration")
    assert (errors == []) is ok
    if not ok:
        assert errors == [f"s.yaml: simulation.duration: must be > 0 s, got {float(value)!r}"]


@pytest.mark.parametrize("value, ok", [(-1e-9, False), (0, True), (1, True), (1.0000001, False)])
def test_number_ge_le(value, ok):
    _, errors = check(Number(ge=0, le=1), value)
    assert (errors == []) is ok
    if not ok:
        assert ">= 0 and <= 1" in errors[0]


def test_number_normalises_int_to_float():
    value, errors = check(Number(gt=0), 3)
    assert errors == [] and value == 3.0 and isinstance(value, float)


@pytest.mark.parametrize("value", ["ten", True, None, [1], {"a": 1}])
def test_number_rejects_non_numbers(value):
    result, errors = check(Number(gt=0, unit="s"), value, "simulation.duration")
    assert result is None
    assert len(errors) == 1 and errors[0].startswith("s.yaml: simulation.duration: expected a number > 0 s, got ")


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan])
def test_number_rejects_non_finite(value):
    _, errors = check(Number(), value)
    assert len(errors) == 1 and "must be finite" in errors[0]


def test_number_without_range_names_its_unit():
    _, errors = check(Number(unit="m"), "high")
    assert errors == ["s.yaml: x: expected a number (m), got a string 'high'"]


@pytest.mark.parametrize("value, error", [(3, None), (-1, "must be >= 0, got -1"), (1.5, "expected an integer"),
                                          (True, "expected an integer"), ("7", "expected an integer")])
def test_integer(value, error):
    result, errors = check(Integer(ge=0), value)
    if error is None:
        assert errors == [] and result == value
    else:
        assert len(errors) == 1 and error in errors[0]


# --- Choice, Text, Flag, Free, Pair, ListOf, MapOf ----------------------------------------------

def test_choice_accepts_an_option():
    assert check(Choice(options=("cvodes", "fixed")), "fixed") == ("fixed", [])


@pytest.mark.parametrize("value", ["euler", 1, True, None, ["fixed"], {"a": 1}])
def test_choice_message_lists_allowed_values(value):
    result, errors = check(Choice(options=("cvodes", "fixed")), value, "simulation.integrator")
    assert result is None
    assert errors == [f"s.yaml: simulation.integrator: unknown value {value!r} (allowed: cvodes, fixed)"]


def test_choice_rejects_bool_even_if_equal_to_an_option():
    _, errors = check(Choice(options=(1, -1)), True)  # True == 1 in Python
    assert errors and "allowed: 1, -1" in errors[0]


def test_text_flag_free():
    assert check(Text(), "x") == ("x", [])
    assert check(Text(), 5)[1] == ["s.yaml: x: expected a string, got int 5"]
    assert check(Flag(), False) == (False, [])
    assert "expected true or false" in check(Flag(), "yes")[1][0]
    assert check(Free(), {"M": 1}) == ({"M": 1}, [])
    assert "expected a mapping" in check(Free(), [1])[1][0]


@pytest.mark.parametrize("value, error", [([0, 2.6], None), ((1, 2), None), ([2, 1], "start must be < end"),
                                          ([1, 1], "start must be < end"), ([1], "expected [start, end]"),
                                          ([0, "a"], "expected [start, end]"), ([True, 2], "expected [start, end]"),
                                          ("0-2", "expected [start, end]")])
def test_pair(value, error):
    result, errors = check(Pair(), value)
    if error is None:
        assert errors == [] and result == [float(value[0]), float(value[1])]
    else:
        assert len(errors) == 1 and error in errors[0]


def test_list_of_checks_every_item_with_its_index():
    spec = ListOf(item=Number(gt=0), min_length=1)
    assert check(spec, [1, 2]) == ([1.0, 2.0], [])
    _, errors = check(spec, [1, -1, "a"], "runway.heights")
    assert [e.split(": ")[1] for e in errors] == ["runway.heights[1]", "runway.heights[2]"]
    assert "needs at least 1 item(s)" in check(spec, [])[1][0]
    assert "expected a list" in check(spec, 3)[1][0]


def test_map_of():
    spec = MapOf({}, item=Pair())
    assert check(spec, {"nose": [0, 1]}, "windows") == ({"nose": [0.0, 1.0]}, [])
    assert check(spec, None, "windows") == ({}, [])
    assert check(spec, {"a": [1, 0]}, "windows")[1][0].startswith("s.yaml: windows.a: ")
    assert "expected a mapping" in check(spec, [1], "windows")[1][0]


# --- Section -----------------------------------------------------------------------------------

SIM = Section(fields={
    "duration": Number(10.0, gt=0),
    "integrator": Choice("cvodes", options=("cvodes", "fixed")),
    "optional": Number(None, gt=0),
})
TOP = Section(fields={"kind": Text(), "simulation": SIM, "settling": Section(fields={"band": Number(0.02)})})


def test_section_fills_defaults_including_nested_sections():
    data, errors = check(TOP, {"kind": "simulate"}, "")
    assert errors == []
    assert data == {"kind": "simulate", "simulation": {"duration": 10.0, "integrator": "cvodes", "optional": None},
                    "settling": {"band": 0.02}}


def test_section_keeps_given_values_and_explicit_null_for_optional():
    data, errors = check(TOP, {"kind": "k", "simulation": {"duration": 2, "optional": None}, "settling": None}, "")
    assert errors == []
    assert data["simulation"] == {"duration": 2.0, "integrator": "cvodes", "optional": None}
    assert data["settling"] == {"band": 0.02}


def test_section_rejects_unknown_keys_at_every_depth_with_allowed_list():
    _, errors = check(TOP, {"kind": "k", "foo": 1, "simulation": {"dt": 0.1}}, "")
    assert errors == ["s.yaml: foo: unknown key (allowed: kind, simulation, settling)",
                      "s.yaml: simulation.dt: unknown key (allowed: duration, integrator, optional)"]


def test_section_reports_every_error_and_missing_required():
    _, errors = check(TOP, {"simulation": {"duration": "ten", "integrator": "rk45"}, "settling": 3}, "")
    assert errors == [
        "s.yaml: kind: missing (required)",
        "s.yaml: simulation.duration: expected a number > 0, got a string 'ten'",
        "s.yaml: simulation.integrator: unknown value 'rk45' (allowed: cvodes, fixed)",
        "s.yaml: settling: expected a mapping, got int 3",
    ]


def test_section_does_not_mutate_its_default():
    spec = Section(fields={"bumps": ListOf([{"h": 1.0}], item=Free())})
    data, _ = check(spec, {}, "runway")
    data["bumps"][0]["h"] = 99
    assert spec.fields["bumps"].default == [{"h": 1.0}]


VARIANT = Section(fields={"type": Choice("a", options=("a", "b"))}, variant_key="type",
                  variants={"a": {"speed": Number(1.0)}, "b": {"file": Text()}})


def test_section_variants_pick_their_keys():
    assert check(VARIANT, {}, "runway") == ({"type": "a", "speed": 1.0}, [])
    assert check(VARIANT, {"type": "b", "file": "p.csv"}, "runway") == ({"type": "b", "file": "p.csv"}, [])
    _, errors = check(VARIANT, {"type": "b", "speed": 2}, "runway")
    assert errors == ["s.yaml: runway.speed: unknown key (allowed: type, file)", "s.yaml: runway.file: missing (required)"]


@pytest.mark.parametrize("value", [["a"], {"x": 1}])
def test_section_variant_key_not_a_string_is_an_error_not_a_crash(value):
    _, errors = check(VARIANT, {"type": value}, "runway")
    assert errors == [f"s.yaml: runway.type: unknown value {value!r} (allowed: a, b)"]


def test_required_marker():
    assert Text().default is REQUIRED
    assert Section().default == {}


# --- Checker -----------------------------------------------------------------------------------

def test_checker_attributes_set_keys_to_set():
    checker = Checker("s.yaml", ("aircraft.overrides.kz", "runway"))
    checker.error("aircraft.overrides.kz", "unknown parameter")
    checker.error("aircraft.overrides.M", "must be > 0")
    checker.error("runway.type", "unknown value")  # under a key set as a whole
    checker.error("", "cannot read study file")
    assert checker.errors == ["--set: aircraft.overrides.kz: unknown parameter", "s.yaml: aircraft.overrides.M: must be > 0",
                              "--set: runway.type: unknown value", "s.yaml: cannot read study file"]
    with pytest.raises(StudyError) as exc:
        checker.raise_if_any()
    assert exc.value.lines == checker.errors


def test_checker_failed_by_section():
    checker = Checker("s.yaml")
    checker.raise_if_any()  # nothing recorded: no error
    checker.error("runway.bumps[0].gear", "bad")
    checker.error("simulation", "bad")
    assert checker.failed("runway") and checker.failed("runway.bumps") and checker.failed("simulation")
    assert not checker.failed("run") and not checker.failed("aircraft") and not checker.failed("simulation.dt")


# --- YAML and --set ----------------------------------------------------------------------------

@pytest.mark.parametrize("text, value", [
    ("7", 7), ("-3", -3), ("0.5", 0.5), ("1e5", 1e5), ("4.5e5", 4.5e5), ("4.5E5", 4.5e5), ("-2e-3", -2e-3),
    ("1.0e+5", 1e5), (".5e1", 5.0), ("1_000e1", 1e4), (".inf", math.inf), ("fixed", "fixed"), ("true", True),
    ("null", None), ("1e", "1e"), ("e5", "e5"), ("v1e5", "v1e5"), ("'1e5'", "1e5"), ("[1, 2e3]", [1, 2000.0]),
    ("{ks2: 4.5e5}", {"ks2": 4.5e5}),
])
def test_load_yaml_reads_exponent_floats(text, value):
    assert load_yaml(text) == value
    assert type(load_yaml(text)) is type(value)


def test_load_yaml_leaves_safe_loader_alone():
    assert yaml.safe_load("1e5") == "1e5"  # YAML 1.1, unchanged for other users of PyYAML


@pytest.mark.parametrize("arg, key, value", [
    ("runway.seed=7", "runway.seed", 7),
    ("aircraft.overrides.ks2=4.5e5", "aircraft.overrides.ks2", 450000.0),
    ("aircraft.overrides.M=1e5", "aircraft.overrides.M", 100000.0),
    ("simulation.integrator=fixed", "simulation.integrator", "fixed"),
    ("simulation.jit=false", "simulation.jit", False),
    ("windows.nose=[0, 2.6]", "windows.nose", [0, 2.6]),
    ("aircraft.overrides={ks2: 4.5e5, cs2: 5e5}", "aircraft.overrides", {"ks2": 4.5e5, "cs2": 5e5}),
    (" runway.type = profile", "runway.type", "profile"),
    ("description=a=b", "description", "a=b"),
    ("runway.sigma=", "runway.sigma", None),
])
def test_parse_set(arg, key, value):
    assert parse_set([arg]) == [(key, value)]


def test_parse_set_reports_every_malformed_assignment():
    with pytest.raises(StudyError) as exc:
        parse_set(["runway.seed", "=3", "a..b=1", "runway.seed=7", "x=[1"])
    assert len(exc.value.lines) == 4
    assert all(line.startswith("--set: ") for line in exc.value.lines)
    assert exc.value.lines[:3] == ["--set: runway.seed: expected KEY=VALUE, got no '=' (e.g. runway.seed=7)",
                                   "--set: '=3': expected KEY=VALUE with a dotted KEY (e.g. runway.seed=7)",
                                   "--set: 'a..b=1': expected KEY=VALUE with a dotted KEY (e.g. runway.seed=7)"]
    assert exc.value.lines[3] == "--set: x: cannot read '[1' as a YAML value"


def test_apply_set_creates_nested_mappings_on_a_copy():
    data = {"kind": "simulate", "aircraft": {"preset": "fokker_paper"}, "runway": None}
    out = apply_set(data, [("aircraft.overrides.ks2", 4.5e5), ("simulation.integrator", "fixed"),
                           ("runway.seed", 7), ("kind", "other")])
    assert out == {"kind": "other", "aircraft": {"preset": "fokker_paper", "overrides": {"ks2": 4.5e5}},
                   "runway": {"seed": 7}, "simulation": {"integrator": "fixed"}}
    assert data == {"kind": "simulate", "aircraft": {"preset": "fokker_paper"}, "runway": None}


def test_apply_set_later_assignment_wins():
    assert apply_set({}, [("a.b", 1), ("a.b", 2)]) == {"a": {"b": 2}}


def test_apply_set_through_a_scalar_is_an_error():
    with pytest.raises(StudyError) as exc:
        apply_set({"kind": "simulate"}, [("kind.name", 1)])
    assert exc.value.lines == ["--set: kind: is not a mapping, cannot set kind.name"]


def test_read_yaml(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("aircraft:\n  overrides: {ks2: 4.5e5}\n")
    assert read_yaml(path, Checker(str(path))) == {"aircraft": {"overrides": {"ks2": 4.5e5}}}
    path.write_text("")
    assert read_yaml(path, Checker(str(path))) == {}
    for text, fragment in [("a: [1\n", "invalid YAML"), ("- 1\n- 2\n", "must be a mapping of keys, got a list")]:
        path.write_text(text)
        with pytest.raises(StudyError) as exc:
            read_yaml(path, Checker(str(path)))
        assert len(exc.value.lines) == 1 and exc.value.lines[0].startswith(f"{path}: ") and fragment in exc.value.lines[0]


def test_study_file_exponent_float_reaches_the_parameters(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("kind: simulate\naircraft:\n  overrides: {ks2: 4.5e5, cs2: 5e5}\n")
    study = load_study(path, ["aircraft.overrides.ks3=4.5e5"])
    assert study.parameters["ks2"] == 4.5e5 and study.parameters["cs2"] == 5e5 and study.parameters["ks3"] == 4.5e5
    assert study.data["aircraft"]["overrides"] == {"ks2": 4.5e5, "cs2": 5e5, "ks3": 4.5e5}


# --- hostile input: duplicate keys, alias bombs, long values, size (issue 8, item 20) -----------

def test_duplicate_key_is_an_error_naming_the_key_and_both_lines():
    with pytest.raises(yaml.YAMLError) as exc:
        load_yaml("kind: simulate\nrunway:\n  seed: 1\n  type: random\n  seed: 2\n")
    assert exc.value.problem == "duplicate key 'seed' (first at line 3)"
    assert exc.value.problem_mark.line + 1 == 5


def test_duplicate_key_in_a_study_file_is_one_line(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("kind: simulate\nname: a\nname: b\n")
    with pytest.raises(StudyError) as exc:
        read_yaml(path, Checker(str(path)))
    assert exc.value.lines == [f"{path}: line 3, column 1: invalid YAML (duplicate key 'name' (first at line 2))"]


@pytest.mark.parametrize("text", ["a: 1\nb: {a: 1, b: 2}\n", "base: &b {x: 1}\nc:\n  <<: *b\n  x: 2\n",
                                  "a: [1, 1]\n"])
def test_no_duplicate_is_not_an_error(text):
    load_yaml(text)  # keys unique per mapping; a merge key's entries may be overridden


def _alias_bomb(levels=9, width=9) -> str:
    lines = ["l0: &l0 [" + ", ".join(["lol"] * width) + "]"]
    for i in range(1, levels):
        lines.append(f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * width) + "]")
    return "kind: simulate\n" + "\n".join(lines) + f"\ndescription: *l{levels - 1}\n"


def test_alias_bomb_is_refused_before_it_is_expanded(tmp_path):
    path = tmp_path / "bomb.yaml"
    path.write_text(_alias_bomb())  # 9^9 = 387 million strings once expanded, 400 bytes written
    assert len(path.read_text()) < 1000
    with pytest.raises(StudyError) as exc:
        read_yaml(path, Checker(str(path)))
    assert exc.value.lines == [f"{path}: invalid YAML (more than 1,000,000 values once its aliases are expanded)"]


def test_aliases_below_the_limit_are_fine_and_their_errors_short(tmp_path):
    path = tmp_path / "aliases.yaml"
    path.write_text(_alias_bomb(levels=5, width=9))  # 9^5 = 59049 values: allowed
    with pytest.raises(StudyError) as exc:
        load_study(path)
    line = next(line for line in exc.value.lines if line.startswith(f"{path}: description: "))
    assert line.startswith(f"{path}: description: expected a string, got a list [[[")
    assert len(line) <= len(str(path)) + 130 and line.endswith("…")


def test_recursive_alias_is_refused():
    with pytest.raises(yaml.YAMLError, match="recursive"):
        load_yaml("a: &x [1, *x]\n")
    with pytest.raises(yaml.YAMLError, match="recursive"):
        load_yaml("a: &x {b: *x}\n")


@pytest.mark.slow
def test_deep_nesting_is_a_yaml_error_not_a_crash():
    with pytest.raises(yaml.YAMLError, match="nested too deeply"):
        load_yaml("a: " + "[" * 5000 + "]" * 5000)


def test_study_file_larger_than_the_limit_is_refused_unread(tmp_path):
    from activegear.schema import MAX_STUDY_BYTES

    path = tmp_path / "big.yaml"
    path.write_text("kind: simulate\n" + "#" * MAX_STUDY_BYTES + "\n")
    with pytest.raises(StudyError) as exc:
        read_yaml(path, Checker(str(path)))
    assert len(exc.value.lines) == 1 and "larger than 1024 KiB" in exc.value.lines[0]
    path.write_text("kind: simulate\n" + "#" * (MAX_STUDY_BYTES - 100) + "\n")  # just below: read
    assert read_yaml(path, Checker(str(path))) == {"kind": "simulate"}


def test_an_endless_file_is_read_only_up_to_the_limit():
    with pytest.raises(StudyError) as exc:
        read_yaml("/dev/zero", Checker("/dev/zero"))
    assert "larger than" in exc.value.lines[0]


@pytest.mark.parametrize("spec, value", [
    (Number(gt=0), "x" * 10_000), (Integer(), "y" * 10_000), (Choice(options=("a",)), "z" * 10_000),
    (Text(), list(range(10_000))), (Flag(), "w" * 10_000), (Free(), "v" * 10_000), (Pair(), list(range(10_000))),
    (Section(fields={"a": Number()}), "u" * 10_000), (ListOf(item=Number()), "t" * 10_000),
    (MapOf(item=Number()), [1] * 10_000), (Number(gt=0), -1e300),
])
def test_messages_never_embed_a_long_value(spec, value):
    _, errors = check(spec, value)
    assert len(errors) == 1 and len(errors[0]) < 200, errors[0]


def test_unknown_key_with_a_long_name_is_cut():
    _, errors = check(Section(fields={"a": Number(1.0)}), {"k" * 5000: 1}, "runway")
    assert len(errors) == 1 and len(errors[0]) < 200 and "…" in errors[0]


def test_short_repr_and_line_limit():
    from activegear.schema import LINE_LIMIT, VALUE_LIMIT, short_repr

    assert short_repr("abc") == "'abc'"
    assert len(short_repr("x" * 1000)) <= VALUE_LIMIT and short_repr("x" * 1000).endswith("'")  # reprlib: '…'
    nested = [[[[[[1] * 1000] * 1000] * 1000]]]  # 1e9 items: never walked
    assert len(short_repr(nested)) <= VALUE_LIMIT
    assert len(short_repr({"k" * 500: "v" * 500})) <= VALUE_LIMIT
    checker = Checker("s.yaml")
    checker.error("x", "y" * 10_000)
    assert len(checker.errors[0]) == LINE_LIMIT and checker.errors[0].endswith("…")
    assert len(StudyError(["z" * 10_000]).lines[0]) == LINE_LIMIT


def test_set_messages_cut_long_values():
    with pytest.raises(StudyError) as exc:
        parse_set(["x" * 5000, "runway.speed=[" + "1," * 5000])
    assert all(len(line) < 200 for line in exc.value.lines), exc.value.lines


# --- --set into a mapping changes that entry only (issue 8, item 15) ----------------------------

PID = "kind: simulate\ngear: {type: pid}\n"


def _gains(tmp_path, text, sets):
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return load_study(path, sets).data["gear"]["gains"]


def test_set_one_gain_of_the_default_preset(tmp_path):
    gains = _gains(tmp_path, PID, ["gear.gains.nose.kp=1"])
    assert gains == {"nose": {"kp": 1, "ki": 1.0, "kd": 0.0025}, "main": {"kp": 0.6, "ki": 190.0, "kd": 0.0001}}


def test_set_one_gain_of_a_named_preset(tmp_path):
    gains = _gains(tmp_path, "kind: simulate\ngear: {type: pid, gains: zn_paper_pi}\n", ["gear.gains.main.kd=0.5"])
    assert gains == {"nose": {"kp": 0.1, "ki": 1.0, "kd": 0.0}, "main": {"kp": 0.6, "ki": 190.0, "kd": 0.5}}


def test_set_one_side_splits_the_main_gear(tmp_path):
    gains = _gains(tmp_path, PID, ["gear.gains.left.ki=5"])
    assert gains == {"nose": {"kp": 0.1, "ki": 1.0, "kd": 0.0025}, "left": {"kp": 0.6, "ki": 5, "kd": 0.0001},
                     "right": {"kp": 0.6, "ki": 190.0, "kd": 0.0001}}


def test_set_into_the_files_gain_mapping_keeps_its_other_entries(tmp_path):
    text = ("kind: simulate\ngear:\n  type: pid\n  gains:\n    nose: {kp: 0.2, ki: 2.0, kd: 0.003}\n"
            "    main: {kp: 0.7, ki: 150.0, kd: 0.0002}\n")
    gains = _gains(tmp_path, text, ["gear.gains.main.ki=5"])
    assert gains == {"nose": {"kp": 0.2, "ki": 2.0, "kd": 0.003}, "main": {"kp": 0.7, "ki": 5, "kd": 0.0002}}


def test_several_sets_into_one_preset(tmp_path):
    gains = _gains(tmp_path, PID, ["gear.gains.nose.kp=1", "gear.gains.main.kp=2", "gear.gains.nose.kd=0"])
    assert gains["nose"] == {"kp": 1, "ki": 1.0, "kd": 0} and gains["main"] == {"kp": 2, "ki": 190.0, "kd": 0.0001}


def test_set_gain_reaches_the_gear_model(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(PID)
    gear = load_study(path, ["gear.gains.nose.kp=1"]).built["gear"]
    assert gear.description["gains"]["nose"]["kp"] == 1.0 and gear.description["gains"]["left"]["ki"] == 190.0


def test_set_into_an_unknown_preset_or_a_scalar_is_an_error(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("kind: simulate\ngear: {type: pid, gains: zn_fast}\n")
    with pytest.raises(StudyError) as exc:
        load_study(path, ["gear.gains.nose.kp=1"])
    assert exc.value.lines == ["--set: gear.gains: is 'zn_fast', not a mapping: cannot set gear.gains.nose.kp"]
    path.write_text("kind: simulate\nsimulation: {integrator: fixed}\n")
    with pytest.raises(StudyError) as exc:
        load_study(path, ["simulation.integrator.x=1"])
    assert exc.value.lines == ["--set: simulation.integrator: is 'fixed', not a mapping: cannot set simulation.integrator.x"]


def test_overlay_expansion_is_general():
    """Any spec with expand(value, keys) gets the same treatment, not only the gains."""
    class Preset(Free):
        def expand(self, value, keys=()):
            return {"small": {"a": 1.0, "b": 2.0}}.get(value)

    spec = Section(fields={"part": Section(fields={"shape": Preset("small")})})
    data = apply_set({"part": {"shape": "small"}}, [("part.shape.b", 5.0)])
    assert check(spec, data, "") == ({"part": {"shape": {"a": 1.0, "b": 5.0}}}, [])
    assert check(spec, apply_set({}, [("part.shape.a", 0.0)]), "") == ({"part": {"shape": {"a": 0.0, "b": 2.0}}}, [])
    assert type(check(spec, data, "")[0]["part"]["shape"]) is dict  # no trace of the override's bookkeeping
