"""The study format as JSON Schema (activegear/study_schema.py, `activegear schema`, docs/study_format.md
§3.1). The oracle for what a study may hold is the loader (activegear.load, the reference every run
goes through), and jsonschema's own validators judge the schema: a valid draft 2020-12 schema; every
shipped study passes it; studies the loader refuses for a rule JSON Schema can express are refused
by it too, at the same key; the rules the docs list as the loader's only are indeed passed by the
schema (so the docs stay true); the law registry is read when the schema is made."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest

import activegear
from activegear.study_schema import EDITOR_KEYWORDS, json_schema, unknown_specs
from activegear.schema import StudyError, load_yaml

ROOT = Path(__file__).resolve().parents[2]
STUDIES = sorted((ROOT / "studies").glob("*.yaml"))


@pytest.fixture(scope="module")
def schema():
    return json_schema()


@pytest.fixture(scope="module")
def validator(schema):
    return jsonschema.Draft202012Validator(schema)


def _path(key: str) -> list:
    """A dotted study key as a JSON path: 'cases[0].gear.type' -> ['cases', 0, 'gear', 'type']."""
    out = []
    for part in key.split("."):
        name, _, rest = part.partition("[")
        out.append(name)
        out += [int(i) for i in rest.rstrip("]").split("][")] if rest else []
    return out


def _blames(error, path: list) -> bool:
    """Whether a schema error is at `path`, or at its parent naming its last part (an unknown or
    missing key is reported at the mapping that holds it)."""
    where = list(error.absolute_path)
    return where == path or (where == path[:-1] and repr(path[-1]) in error.message)


def _loader_lines(study: dict) -> list[str]:
    with pytest.raises(StudyError) as caught:
        activegear.load(study)
    return caught.value.lines


# ---------------------------------------------------------------------------------------------
# The command


def test_activegear_schema_prints_a_valid_draft_2020_12_schema(cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = cli("schema")
    assert code == 0 and err == ""
    printed = json.loads(out)
    jsonschema.Draft202012Validator.check_schema(printed)
    assert printed == json.loads(json.dumps(json_schema()))  # the command prints the function's schema
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_activegear_schema_writes_nothing_but_stdout(tmp_path):
    """In a fresh process, in an empty folder, with HOME and the caches pointed at empty folders:
    exit 0, the JSON on stdout, nothing on stderr, no file written anywhere we can see."""
    home, cache, work = tmp_path / "home", tmp_path / "cache", tmp_path / "work"
    for folder in (home, cache, work):
        folder.mkdir()
    env = {**os.environ, "HOME": str(home), "XDG_CACHE_HOME": str(cache / "xdg"), "ACTIVEGEAR_CACHE_DIR": str(cache / "ag"),
           "MPLCONFIGDIR": str(cache / "mpl")}
    done = subprocess.run([sys.executable, "-c", "import sys; from activegear.cli import main; sys.exit(main())",
                           "schema"], cwd=work, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    printed = json.loads(done.stdout)
    jsonschema.Draft202012Validator.check_schema(printed)
    assert printed["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert printed == json.loads(json.dumps(json_schema()))  # the command prints the function's schema
    assert [p for folder in (home, cache, work) for p in folder.rglob("*")] == []


def test_activegear_schema_help(cli):
    with pytest.raises(SystemExit) as done:
        cli("schema", "--help")
    assert done.value.code == 0


def test_activegear_schema_help_text(capsys):
    from activegear.cli import main

    with pytest.raises(SystemExit):
        main(["schema", "--help"])
    out = capsys.readouterr().out
    assert "JSON Schema (draft 2020-12)" in out and "yaml-language-server" in out


def test_activegear_schema_takes_no_argument(cli):
    with pytest.raises(SystemExit) as done:
        cli("schema", "studies/paper_bump_passive.yaml")
    assert done.value.code == 2


def test_the_public_name_is_the_function_before_and_after_its_module_is_imported():
    """`activegear.json_schema` is the function whether or not its module (activegear.study_schema,
    named apart so that importing it never replaces the package's attribute) was imported."""
    first = activegear.json_schema
    import activegear.study_schema as module

    assert first is module.json_schema is activegear.json_schema
    assert activegear.json_schema() == json_schema()


# ---------------------------------------------------------------------------------------------
# The schema against the loader


@pytest.mark.parametrize("path", STUDIES, ids=[p.stem for p in STUDIES])
def test_every_shipped_study_validates(validator, path):
    errors = [f"{e.json_path}: {e.message}" for e in validator.iter_errors(load_yaml(path.read_text()))]
    assert errors == []


# (study, the key the loader blames): each refused by the loader for a rule the schema expresses
REFUSED = [
    ({"kind": "simulate", "simulaton": {}}, "simulaton"),
    ({"kind": "simulate", "simulation": {"durration": 1.0}}, "simulation.durration"),
    ({"kind": "simulate", "simulation": {"duration": "ten"}}, "simulation.duration"),
    ({"kind": "simulate", "simulation": {"duration": -1.0}}, "simulation.duration"),
    ({"kind": "simulate", "simulation": {"jit": 1}}, "simulation.jit"),
    ({"kind": "simulate", "runway": {"type": "random", "speed": 500.0}}, "runway.speed"),
    ({"kind": "simulate", "runway": {"type": "random", "seed": -1}}, "runway.seed"),
    ({"kind": "simulate", "runway": {"type": "random", "seed": "one"}}, "runway.seed"),
    ({"kind": "simulate", "runway": {"type": "bumpy"}}, "runway.type"),
    ({"kind": "simulate", "runway": {"spacing": 0.1}}, "runway.spacing"),  # a key of another runway type
    ({"kind": "simulate", "gear": {"type": "hydraulic"}}, "gear.type"),
    ({"kind": "simulate", "gear": {"type": "skyhook", "c_sky": 1.0e4, "c_skyy": 1.0}}, "gear.c_skyy"),
    ({"kind": "simulate", "gear": {"type": "skyhook"}}, "gear.c_sky"),  # required
    ({"kind": "simulate", "gear": {"type": "skyhook", "c_sky": -1.0}}, "gear.c_sky"),
    ({"kind": "simulate", "gear": {"type": "passive", "tau_v": 0.01}}, "gear.tau_v"),
    ({"kind": "simulate", "gear": {"type": "state_feedback", "gains": "zn_paper"}}, "gear.gains"),
    ({"kind": "simulate", "gear": {"type": "state_feedback", "K": [[1.0, 2.0]]}}, "gear.K"),
    ({"kind": "simulate", "gear": {"type": "pid", "gains": "zn_best"}}, "gear.gains"),
    ({"kind": "simulate", "gear": {"type": "pid", "gains": {"nose": {"kp": 1.0}}}}, "gear.gains"),
    ({"kind": "simulate", "gear": {"type": "pid", "actuator": {"valve_sign": 2}}}, "gear.actuator.valve_sign"),
    ({"kind": "compare", "cases": [{"name": "a", "gear": {"type": "pid", "actuator": {"tau_vv": 0.01}}}]},
     "cases[0].gear.actuator.tau_vv"),
    ({"kind": "compare", "cases": []}, "cases"),
    ({"kind": "simulate", "aircraft": {"overrides": {"kz": 1.0}}}, "aircraft.overrides.kz"),
    ({"kind": "simulate", "aircraft": {"overrides": {"ks1": -1.0}}}, "aircraft.overrides.ks1"),
    ({"kind": "simulate", "aircraft": {"preset": "boeing"}}, "aircraft.preset"),
    ({"kind": "simulate", "windows": {"a": [1.0]}}, "windows.a"),
    ({"kind": "simulate", "name": "a b"}, "name"),
    ({"kind": "orbit"}, "kind"),
    ({"name": "x"}, "kind"),
]


@pytest.mark.parametrize("study,key", REFUSED, ids=[k for _, k in REFUSED])
def test_a_study_the_loader_refuses_is_refused_by_the_schema_at_the_same_key(validator, study, key):
    lines = _loader_lines(study)
    assert any(f": {key}: " in line for line in lines), lines  # the loader's own verdict, the oracle
    errors = list(validator.iter_errors(study))
    assert any(_blames(e, _path(key)) for e in errors), [(e.json_path, e.message) for e in errors]


# (study, key): refused by the loader, passed by the schema: the rules docs/study_format.md §3.1
# lists as the loader's only. If the schema learns one, the docs must say so (this test fails).
LOADER_ONLY = [
    ({"kind": "simulate", "simulation": {"duration": 1.0, "output_dt": 0.003}}, "simulation.output_dt"),  # divides
    ({"kind": "simulate", "runway": {"type": "random", "seed": 1.0}}, "runway.seed"),  # 1.0 is an integer in JSON
    ({"kind": "simulate", "runway": {"type": "paper_bumps", "speed": 40.0}}, "runway.speed"),  # would do nothing
    ({"kind": "simulate", "runway": {"type": "random", "class": "D", "sigma": 0.01}}, "runway.sigma"),
    ({"kind": "simulate", "runway": {"type": "random"}, "settling": {"band": 0.05}}, "settling.band"),  # needs windows
    ({"kind": "simulate", "windows": {"a": [2.0, 1.0]}}, "windows.a"),  # start < end
    ({"kind": "simulate", "simulation": {"integrator": "exact"}, "gear": {"type": "pid"}}, "simulation.integrator"),
]


@pytest.mark.parametrize("study,key", LOADER_ONLY, ids=[k for _, k in LOADER_ONLY])
def test_the_rules_only_the_loader_checks(validator, study, key):
    assert any(f": {key}: " in line for line in _loader_lines(study))
    assert [e.message for e in validator.iter_errors(study)] == []


def test_a_resolved_study_validates(validator, tmp_path):
    """What the loader resolves (every default filled in, as `run` writes study.yaml) is a study too."""
    for name, overrides in (("paper_bump_passive", None), ("paper_random_passive", {"simulation.duration": 2.0})):
        data = activegear.load(ROOT / "studies" / f"{name}.yaml", overrides=overrides).data
        plain = json.loads(json.dumps(data))
        assert [f"{e.json_path}: {e.message}" for e in validator.iter_errors(plain)] == []


# ---------------------------------------------------------------------------------------------
# Its own consistency


def _subschemas(node, at="#"):
    if isinstance(node, dict):
        yield at, node
        for k, v in node.items():
            yield from _subschemas(v, f"{at}/{k}")
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _subschemas(v, f"{at}/{i}")


def test_every_default_passes_its_own_schema(schema):
    checked = 0
    for at, node in _subschemas(schema):
        if "default" in node and "properties" not in at.rsplit("/", 1)[-1]:
            sub = {"$defs": schema["$defs"], **{k: v for k, v in node.items() if k != "default"}}
            errors = [e.message for e in jsonschema.Draft202012Validator(sub).iter_errors(node["default"])]
            assert errors == [], at
            checked += 1
    assert checked > 100


@pytest.mark.parametrize("keys", [("nose", "main"), ("nose", "left", "right"), ("nose",), ("nose", "left"),
                                  ("main",), ("nose", "main", "left"), ("nose", "main", "left", "right")])
def test_a_per_gear_table_is_what_the_gear_section_takes(schema, keys):
    """The schema's per-gear tables against the loader's own check of one (PerGearNumber, c_sky's form)."""
    from activegear.gear import PerGearNumber
    from activegear.schema import Checker

    value = {k: 1.0e4 for k in keys}
    checker = Checker("<test>")
    PerGearNumber(ge=0.0).check(checker, "gear.c_sky", value)
    gear = schema["$defs"]["gear"]
    c_sky = next(b["then"]["properties"]["c_sky"] for b in gear["allOf"] if b["if"]["properties"]["type"]["const"] == "skyhook")
    schema_ok = jsonschema.Draft202012Validator({"$defs": schema["$defs"], **c_sky}).is_valid(value)
    assert schema_ok == (checker.errors == []) == (set(keys) in ({"nose", "main"}, {"nose", "left", "right"}))


def test_every_spec_class_is_translated():
    assert unknown_specs() == []


def test_only_keywords_that_mean_the_same_in_draft_7(schema):
    """Editors' validator (yaml-language-server) implements draft 7: the schema keeps to keywords
    both drafts read alike, and a draft-7 validator agrees with the 2020-12 one on the studies."""
    used = set()

    def walk(node):
        if not isinstance(node, dict):
            return
        used.update(node)
        for keyword, value in node.items():
            if keyword in ("properties", "$defs"):
                for child in value.values():
                    walk(child)
            elif keyword in ("anyOf", "oneOf", "allOf"):
                for child in value:
                    walk(child)
            elif keyword in ("items", "additionalProperties", "propertyNames", "if", "then"):
                walk(value)

    walk(schema)
    assert used <= EDITOR_KEYWORDS, sorted(used - EDITOR_KEYWORDS)
    draft7 = jsonschema.Draft7Validator({k: v for k, v in schema.items() if k != "$schema"})
    for path in STUDIES:
        assert [e.message for e in draft7.iter_errors(load_yaml(path.read_text()))] == [], path.name
    for study, key in REFUSED:
        assert list(draft7.iter_errors(study)), key


def test_descriptions_carry_units_and_docs(schema):
    from activegear.gear import GEAR_LAWS
    from activegear.models.parameters import SYMBOLS

    gear = schema["$defs"]["gear"]
    branches = {b["if"]["properties"]["type"]["const"]: b["then"]["properties"] for b in gear["allOf"]}
    for law in GEAR_LAWS.values():
        assert law.doc in gear["properties"]["type"]["description"]
        for p in law.parameters:
            text = branches[law.name][p.name].get("description", "")
            assert p.unit in text and p.doc in text, (law.name, p.name, text)
    simulate = schema["$defs"]["kind.simulate"]["properties"]
    assert "unit: s" in simulate["simulation"]["properties"]["duration"]["description"]
    assert "largest RK4 step" in simulate["simulation"]["properties"]["max_step"]["description"]
    overrides = simulate["aircraft"]["properties"]["overrides"]["properties"]
    for symbol in SYMBOLS:
        assert symbol.unit in overrides[symbol.name]["description"]
        assert symbol.description in overrides[symbol.name]["description"]
    runway = {b["if"]["properties"]["type"]["const"]: b["then"]["properties"] for b in schema["$defs"]["runway"]["allOf"]}
    assert "ground speed" in runway["random"]["speed"]["description"] and "m/s" in runway["random"]["speed"]["description"]
    for at, node in _subschemas(schema):  # an editor shows the matching branch's description: the whole one
        for branch in node.get("anyOf", []) + node.get("oneOf", []):
            if isinstance(branch, dict) and "description" in branch and "description" in node:
                assert branch["description"] == node["description"], at
    actuator = schema["$defs"]["actuator"]["properties"]
    assert actuator["tau_v"]["description"] == "unit: s" and actuator["tau_v"]["default"] > 0


# ---------------------------------------------------------------------------------------------
# The registry as it is at the call


def test_a_law_registered_later_appears(monkeypatch):
    """json_schema() reads activegear.gear.GEAR_LAWS when called: a law added to it afterwards is a
    gear.type with its options; removed again, it is gone."""
    from activegear import gear
    from activegear.models.controllers.law import LawParameter, LawSpec

    law = LawSpec(name="extra_damper", doc="an extra strut damper (test)", linear=True, build=None,
                  parameters=(LawParameter("c_extra", "number", unit="N·s/m", doc="extra damping", default=1.0e3, ge=0.0),))
    before = json_schema()
    assert "extra_damper" not in before["$defs"]["gear"]["properties"]["type"]["enum"]
    monkeypatch.setitem(gear.GEAR_LAWS, "extra_damper", law)
    after = json_schema()
    assert "extra_damper" in after["$defs"]["gear"]["properties"]["type"]["enum"]
    validator = jsonschema.Draft202012Validator(after)
    assert list(validator.iter_errors({"kind": "simulate", "gear": {"type": "extra_damper", "c_extra": 2.0e3}})) == []
    for wrong in ({"type": "extra_damper", "c_extra": -1.0}, {"type": "extra_damper", "c_extr": 1.0},
                  {"type": "skyhook", "c_sky": 1.0, "c_extra": 1.0}):
        assert list(validator.iter_errors({"kind": "simulate", "gear": wrong})), wrong
    monkeypatch.undo()
    assert json_schema() == before


def test_a_law_registered_with_register_law_appears():
    """Through the public registration (activegear.user_laws, issue 23 item 2; skipped where it is not
    merged): the schema made after register_law has the law and its option, with the loader's verdicts
    on the same studies; after unregister_law it is gone."""
    pytest.importorskip("activegear.user_laws")

    class Zero:
        def step(self, t, measurement, preview):
            return [0.0, 0.0, 0.0]

    name = "schema_probe"
    activegear.register_law(name, Zero(), doc="a law of this test",
                            parameters={"gain": {"default": 1.0, "unit": "N·s/m", "doc": "a gain of this test", "ge": 0.0}})
    try:
        schema = json_schema()
        gear = schema["$defs"]["gear"]
        assert name in gear["properties"]["type"]["enum"] and "a law of this test" in gear["properties"]["type"]["description"]
        branch = next(b["then"]["properties"] for b in gear["allOf"] if b["if"]["properties"]["type"]["const"] == name)
        assert "N·s/m" in branch["gain"]["description"] and "a gain of this test" in branch["gain"]["description"]
        validator = jsonschema.Draft202012Validator(schema)
        assert list(validator.iter_errors({"kind": "simulate", "gear": {"type": name, "gain": 2.0}})) == []
        for gear_section, key in (({"type": name, "gain": -1.0}, "gear.gain"), ({"type": name, "gainn": 1.0}, "gear.gainn")):
            study = {"kind": "simulate", "gear": gear_section}
            assert any(f": {key}: " in line for line in _loader_lines(study))
            assert any(_blames(e, _path(key)) for e in validator.iter_errors(study)), key
    finally:
        activegear.unregister_law(name)
    assert name not in json_schema()["$defs"]["gear"]["properties"]["type"]["enum"]


BOUNDS = [([{"output": "strut_nose", "max": 0.1}], True), ([{"output": "strut_nose", "min": None, "max": 0.1}], True),
          ([{"output": "bounce", "min": -0.1, "max": 0.1}], True), ([], True), ([{"output": "strut_nose"}], False),
          ([{"output": "strut_nose", "min": None}], False), ([{"output": "nope", "max": 1.0}], False),
          ([{"output": "strut_nose", "max": 1.0, "extra": 1}], False), ([{"max": 1.0}], False),
          ([{"output": "strut_nose", "max": "high"}], False), ({"output": "strut_nose"}, False)]
TERMS = [([{"output": "bounce", "weight": 1.0}], True), ([], True), ([{"output": "bounce"}], False),
         ([{"output": "bounce", "weight": -1.0}], False), ([{"output": "nope", "weight": 1.0}], False),
         ([{"output": "bounce", "weight": 1.0, "extra": 0}], False), ("bounce", False)]


@pytest.mark.parametrize("form,value,accepted", [("BoundsSpec", v, ok) for v, ok in BOUNDS] +
                         [("TermsSpec", v, ok) for v, ok in TERMS])
def test_the_mpc_list_forms_as_the_loader_checks_them(form, value, accepted):
    """The MPC design's list forms (issue 23, where they are merged): the schema of each against the
    spec's own check (min < max is the loader's only: not among these values)."""
    from activegear import gear
    from activegear.study_schema import _Builder
    from activegear.schema import Checker

    if not hasattr(gear, form):
        pytest.skip(f"activegear.gear.{form} is not in this tree")
    spec = getattr(gear, form)(outputs=("bounce", "strut_nose"), **({"ge": 0.0} if form == "TermsSpec" else {}))
    checker = Checker("<test>")
    spec.check(checker, "gear.terms", value)
    assert (checker.errors == []) == accepted, checker.errors  # the loader's verdict, the oracle
    assert jsonschema.Draft202012Validator(_Builder().spec(spec, "gear.terms")).is_valid(value) == accepted


def test_a_spec_may_bring_its_own_schema():
    from activegear.study_schema import _Builder
    from activegear.schema import Spec

    class Own(Spec):
        def to_json_schema(self):
            return {"type": "string", "pattern": "^x"}

    assert _Builder().spec(Own("xy", "own doc"), "k") == {"type": "string", "pattern": "^x", "description": "own doc",
                                                          "default": "xy"}
    assert _Builder().unknown == set()
