"""Study-file schema: typed keys with documented defaults, strict validation that reports every
problem as '<file>: <dotted.key>: <what is wrong>', and `--set KEY=VALUE` overrides.

Specs are small objects (Number, Integer, Choice, Text, Flag, Section, ListOf, Pair, Free): each
checks one value and knows its default, so the allowed values live in one place. The kinds'
top-level schemas are assembled in `activegear.kinds`; this module knows nothing about physics.
"""
from __future__ import annotations

import copy
import math
import re
import reprlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import yaml

REQUIRED = object()

VALUE_LIMIT = 80
"""Longest value, as its repr, that a message embeds; longer ones are cut and end in '…'."""
LINE_LIMIT = 1000
"""Longest error line, whatever it holds (a last guard: values are cut to VALUE_LIMIT before)."""

_REPR = reprlib.Repr()  # bounded: never walks more than a few items of a huge or aliased value
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict, _REPR.maxset = 3, 8, 8, 8, 8
_REPR.maxstring, _REPR.maxother, _REPR.maxlong = VALUE_LIMIT, VALUE_LIMIT, VALUE_LIMIT


def cut(text: str, limit: int = VALUE_LIMIT) -> str:
    """`text`, cut to `limit` characters ending in '…' when longer."""
    return text if len(text) <= limit else text[:limit - 1] + "…"


def short_repr(value, limit: int = VALUE_LIMIT) -> str:
    """repr(value) for a message: at most `limit` characters, built without walking all of a large
    (or YAML-aliased) value."""
    try:
        text = _REPR.repr(value)
    except Exception:  # a value whose repr fails is still named by its type
        text = f"<{type(value).__name__}>"
    return cut(text, limit)


class StudyError(Exception):
    """Invalid input; `lines` are complete messages '<file>: <key>: <problem>' (each at most
    LINE_LIMIT characters)."""

    def __init__(self, lines: list[str]):
        lines = [cut(str(line), LINE_LIMIT) for line in lines]
        super().__init__("\n".join(lines))
        self.lines = lines


class Checker:
    """Collects errors for one study; `origin(key)` says which file (or --set) a key came from."""

    def __init__(self, source: str, set_keys: tuple = (), base_dir=None):
        self.source = source
        self.set_keys = set_keys
        # where files the study names are looked for: the study file's folder unless given
        self.base_dir = Path(source).parent if base_dir is None else Path(base_dir)
        self.errors: list[str] = []
        self.failed_keys: list[str] = []

    def origin(self, key: str) -> str:
        for set_key in self.set_keys:
            if key == set_key or key.startswith(set_key + ".") or set_key.startswith(key + "."):
                return "--set"
        return self.source

    def error(self, key: str, message: str) -> None:
        self.failed_keys.append(key)
        line = f"{self.origin(key)}: {key}: {message}" if key else f"{self.source}: {message}"
        self.errors.append(cut(line, LINE_LIMIT))

    def failed(self, section: str) -> bool:
        """Whether an error has been recorded at `section` or at a key under it."""
        return any(k == section or k.startswith((section + ".", section + "[")) for k in self.failed_keys)

    def raise_if_any(self) -> None:
        if self.errors:
            raise StudyError(self.errors)


def _digits(value: int) -> int:
    """Decimal digits of an integer, without converting it to a string (bounded by Python)."""
    return max(1, math.floor(abs(value).bit_length() * math.log10(2)) + 1)


def _describe_type(value) -> str:
    for kind, text in ((bool, "a boolean"), (dict, "a mapping"), (list, "a list"), (str, "a string")):
        if isinstance(value, kind):
            return text
    return type(value).__name__


@dataclass
class Spec:
    default: Any = REQUIRED
    doc: str = ""

    def check(self, checker: Checker, key: str, value):  # returns the normalised value
        return value


@dataclass
class Number(Spec):
    gt: float | None = None
    ge: float | None = None
    le: float | None = None
    unit: str = ""

    def check(self, checker, key, value):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            checker.error(key, f"expected a number{self._range()}, got {_describe_type(value)} {short_repr(value)}")
            return None
        try:
            value = float(value)
        except OverflowError:  # an integer beyond any float
            checker.error(key, f"must be finite, got an integer of {_digits(value)} digits")
            return None
        if not math.isfinite(value):
            checker.error(key, f"must be finite, got {short_repr(value)}")
        elif (self.gt is not None and value <= self.gt) or (self.ge is not None and value < self.ge) \
                or (self.le is not None and value > self.le):
            checker.error(key, f"must be{self._range()}, got {short_repr(value)}")
        return value

    def _range(self):
        parts = []
        if self.gt is not None:
            parts.append(f"> {self.gt:g}")
        if self.ge is not None:
            parts.append(f">= {self.ge:g}")
        if self.le is not None:
            parts.append(f"<= {self.le:g}")
        unit = f" {self.unit}" if self.unit else ""
        return (" " + " and ".join(parts) + unit) if parts else unit and f" ({unit.strip()})"


@dataclass
class Integer(Spec):
    ge: int | None = None
    le: int | None = None  # a size bound: more than this is refused at validation, before anything is built

    def check(self, checker, key, value):
        if isinstance(value, bool) or not isinstance(value, int):
            checker.error(key, f"expected an integer, got {_describe_type(value)} {short_repr(value)}")
            return None
        if self.ge is not None and value < self.ge:
            checker.error(key, f"must be >= {self.ge}, got {short_repr(value)}")
        elif self.le is not None and value > self.le:
            checker.error(key, f"must be <= {self.le}, got {short_repr(value)}")
        return value


@dataclass
class Choice(Spec):
    options: tuple = ()

    def check(self, checker, key, value):
        if value not in self.options or isinstance(value, bool):
            checker.error(key, f"unknown value {short_repr(value)} (allowed: {', '.join(map(str, self.options))})")
            return None
        return value


@dataclass
class Text(Spec):
    def check(self, checker, key, value):
        if not isinstance(value, str):
            checker.error(key, f"expected a string, got {_describe_type(value)} {short_repr(value)}")
            return None
        return value


@dataclass
class Flag(Spec):
    def check(self, checker, key, value):
        if not isinstance(value, bool):
            checker.error(key, f"expected true or false, got {short_repr(value)}")
            return None
        return value


@dataclass
class Free(Spec):
    """Any mapping, checked later by the code that owns it (e.g. parameter overrides)."""

    def check(self, checker, key, value):
        if not isinstance(value, dict):
            checker.error(key, f"expected a mapping, got {_describe_type(value)} {short_repr(value)}")
            return None
        return dict(value)


@dataclass
class Pair(Spec):
    """[start, end] of numbers with start < end."""

    def check(self, checker, key, value):
        if (not isinstance(value, (list, tuple)) or len(value) != 2
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)):
            checker.error(key, f"expected [start, end] in s, got {short_repr(value)}")
            return None
        try:
            start, end = float(value[0]), float(value[1])
        except OverflowError:
            checker.error(key, "expected [start, end] in s, got an integer beyond any float")
            return None
        if not (math.isfinite(start) and math.isfinite(end)):
            checker.error(key, f"must be finite, got {short_repr(value)}")
            return None
        if not start < end:
            checker.error(key, f"start must be < end, got [{start:g}, {end:g}]")
        return [start, end]


@dataclass
class Section(Spec):
    """A mapping with known keys. `variants`: a key whose value picks extra keys (e.g. runway.type)."""

    fields: dict = field(default_factory=dict)
    variant_key: str | None = None
    variants: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.default is REQUIRED:
            self.default = {}

    def check(self, checker, key, value):
        if value is None:
            value = {}
        if not isinstance(value, dict):
            checker.error(key, f"expected a mapping, got {_describe_type(value)} {short_repr(value)}")
            return None
        fields = dict(self.fields)
        if self.variant_key:
            chosen = value.get(self.variant_key, fields[self.variant_key].default)
            if isinstance(chosen, str):  # anything else is not a variant (and unhashable for a list)
                fields.update(self.variants.get(chosen, {}))
        out = {}
        for name, item in value.items():
            if name not in fields:
                checker.error(_join(key, cut(str(name))), f"unknown key (allowed: {', '.join(fields)})")
        for name, spec in fields.items():
            sub = _join(key, name)
            if name in value and isinstance(value[name], Overlay):
                entry = _resolve_overlay(checker, sub, spec, value[name])
                if entry is not _FAILED:
                    out[name] = spec.check(checker, sub, entry)
                else:
                    out[name] = None
            elif name in value and value[name] is None and spec.default is None:
                out[name] = None  # an optional key written out as null
            elif name in value:
                out[name] = spec.check(checker, sub, value[name] if isinstance(spec, Section) else _plain(value[name]))
            elif spec.default is REQUIRED:
                checker.error(sub, "missing (required)")
            else:
                default = copy.deepcopy(spec.default)
                out[name] = spec.check(checker, sub, default) if isinstance(spec, Section) else default
        return out


@dataclass
class ListOf(Spec):
    item: Spec = None
    min_length: int = 0

    def check(self, checker, key, value):
        if not isinstance(value, list):
            checker.error(key, f"expected a list, got {_describe_type(value)} {short_repr(value)}")
            return None
        if len(value) < self.min_length:
            checker.error(key, f"needs at least {self.min_length} item(s)")
        return [self.item.check(checker, f"{key}[{i}]", v) for i, v in enumerate(value)]


@dataclass
class MapOf(Spec):
    """A mapping from free names to items of one spec (e.g. windows: {name: [start, end]})."""

    item: Spec = None

    def check(self, checker, key, value):
        if value is None:
            return {}
        if not isinstance(value, dict):
            checker.error(key, f"expected a mapping, got {_describe_type(value)} {short_repr(value)}")
            return None
        return {str(k): self.item.check(checker, _join(key, str(k)), v) for k, v in value.items()}


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


# ----------------------------------------------------------------------------------------------
# Dotted overrides into values that are not mappings yet

_MISSING = object()
_FAILED = object()


class Overlay(dict):
    """The entries a dotted `--set` wrote under a key whose value was not a mapping: missing
    (`base` is _MISSING) or a scalar such as a preset name (`base` is that value). Section.check
    resolves it with the key's spec: a spec with `expand(value, keys)` turns the base (or, when
    missing, its default) into the mapping it stands for, and the overlay's entries are set into it
    (`gear.gains.nose.kp=1` on the preset `zn_paper` keeps every other gain of the preset)."""

    def __init__(self, base=_MISSING, set_keys=()):
        super().__init__()
        self.base = base
        self.set_keys = tuple(set_keys)


def _resolve_overlay(checker, key: str, spec, overlay: Overlay):
    """The value `spec` checks for a key holding an Overlay (or _FAILED after an error)."""
    expand = getattr(spec, "expand", None)
    base = spec.default if overlay.base is _MISSING else overlay.base
    if expand is not None and base is not REQUIRED and base is not None:
        expanded = expand(base, tuple(overlay))
        if isinstance(expanded, dict):
            merged = _merge(expanded, overlay)
            return merged if isinstance(spec, Section) else _plain(merged)
    if overlay.base is _MISSING:  # a new mapping: a Section resolves its own entries
        return dict(overlay) if isinstance(spec, Section) else _plain(overlay)
    checker.error(key, f"is {short_repr(overlay.base)}, not a mapping: cannot set "
                       f"{', '.join(overlay.set_keys)}")
    return _FAILED


def _merge(base: dict, overlay: dict) -> dict:
    """A copy of `base` with the entries of `overlay` set into it, recursively."""
    out = copy.deepcopy(base)
    for name, value in overlay.items():
        under = out.get(name)
        out[name] = _merge(under, value) if isinstance(value, Overlay) and isinstance(under, dict) else value
    return out


def _plain(value):
    """`value` with every Overlay in its mappings turned into a plain dict (lists are not entered:
    --set reaches only through mappings)."""
    if not isinstance(value, dict):
        return value
    if isinstance(value, Overlay):
        return {k: _plain(v) for k, v in value.items()}
    for k, v in value.items():
        if isinstance(v, dict):
            value[k] = _plain(v)
    return value


# ----------------------------------------------------------------------------------------------
# Reading files and applying --set

MAX_STUDY_BYTES = 1 << 20
"""Largest study file read (1 MiB); a bigger one is refused unread."""
MAX_YAML_NODES = 1_000_000
"""Most values a study may hold with every YAML alias expanded (an 'alias bomb' of nested anchors
holds billions in a few hundred bytes); more is refused before anything is built from it."""


class StudyLoader(yaml.SafeLoader):
    """yaml.safe_load's YAML 1.1, except that 1e5 and 4.5e5 are floats (as in YAML 1.2 and JSON):
    YAML 1.1 wants a dot and a signed exponent (4.5e+5) and reads 4.5e5 as a string. A key given
    twice in one mapping is an error (YAML says keys are unique; PyYAML keeps the last silently),
    and a document whose aliases expand beyond MAX_YAML_NODES values, or refer to themselves, is
    refused."""

    def get_single_data(self):
        node = self.get_single_node()
        if node is None:
            return None
        _check_expanded_size(node)
        return self.construct_document(node)

    def construct_yaml_int(self, node):
        try:
            return super().construct_yaml_int(node)
        except ValueError as exc:  # more digits than Python converts (sys.get_int_max_str_digits), or !!int 'x'
            problem = (f"an integer of {len(node.value)} characters is too long" if "limit" in str(exc)
                       else f"not an integer: {short_repr(node.value)}")
            raise yaml.constructor.ConstructorError(None, None, problem, node.start_mark) from None

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            first = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge" or not isinstance(key_node, yaml.ScalarNode):
                    continue
                key = self.construct_object(key_node)
                try:
                    seen = first.setdefault(key, key_node)
                except TypeError:  # unhashable: the base constructor says so
                    continue
                if seen is not key_node:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {short_repr(key)} (first at line {seen.start_mark.line + 1})",
                        key_node.start_mark)
        return super().construct_mapping(node, deep=deep)


StudyLoader.add_constructor("tag:yaml.org,2002:int", StudyLoader.construct_yaml_int)
StudyLoader.add_implicit_resolver(  # copies SafeLoader's resolvers first; SafeLoader is unchanged
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def _check_expanded_size(root) -> None:
    """Count the values under `root` as if every alias were copied out (each node once, memoised,
    so this is linear in the document); raise a YAMLError past MAX_YAML_NODES or on a cycle."""
    sizes: dict[int, int] = {}
    active: set[int] = set()
    stack = [(root, False)]
    while stack:
        node, done = stack.pop()
        ident = id(node)
        if done:
            active.discard(ident)
            children = _children(node)
            sizes[ident] = 1 + sum(sizes[id(c)] for c in children)
            if sizes[ident] > MAX_YAML_NODES:
                raise yaml.YAMLError(f"more than {MAX_YAML_NODES:,} values once its aliases are expanded")
            continue
        if ident in sizes:
            continue
        if ident in active:
            raise yaml.YAMLError("an alias refers to a value that contains it (a recursive structure)")
        active.add(ident)
        stack.append((node, True))
        for child in _children(node):
            if id(child) in active:
                raise yaml.YAMLError("an alias refers to a value that contains it (a recursive structure)")
            if id(child) not in sizes:
                stack.append((child, False))


def _children(node) -> list:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def load_yaml(text: str):
    """Parse YAML text as study files and --set values are read (StudyLoader). Raises
    yaml.YAMLError on invalid, duplicate-keyed, recursive or over-large input, also for nesting
    too deep for the parser."""
    try:
        return yaml.load(text, Loader=StudyLoader)
    except RecursionError:
        raise yaml.YAMLError("nested too deeply") from None
    except (ValueError, OverflowError) as exc:  # a scalar PyYAML cannot build (a date such as 2024-13-45)
        raise yaml.YAMLError(f"cannot read a value: {cut(str(exc), 120)}") from None


def read_yaml(path, checker: Checker):
    """Parse a study file (at most MAX_STUDY_BYTES); YAML errors become one line with the position."""
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_STUDY_BYTES + 1)
    except OSError as exc:
        checker.error("", f"cannot read study file ({exc.strerror or exc})")
        checker.raise_if_any()
    if len(raw) > MAX_STUDY_BYTES:
        checker.error("", f"the study file is larger than {MAX_STUDY_BYTES // 1024} KiB; a study is a short "
                          "text file (data such as runway profiles goes in the files it names)")
        checker.raise_if_any()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        checker.error("", f"cannot read study file (not UTF-8 text: {exc.reason} at byte {exc.start})")
        checker.raise_if_any()
    try:
        data = load_yaml(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = getattr(exc, "problem", None) or (str(exc).splitlines() or ["unreadable"])[0]
        checker.error("", f"{where}invalid YAML ({cut(problem, 200)})")
        checker.raise_if_any()
    if data is None:
        data = {}
    if not isinstance(data, dict):
        checker.error("", f"the study must be a mapping of keys, got {_describe_type(data)}")
        checker.raise_if_any()
    return data


def parse_set(assignments: list[str]) -> list[tuple[str, Any]]:
    """'a.b=VALUE' pairs; VALUE as a YAML scalar or flow collection."""
    out, errors = [], []
    for text in assignments:
        key, sep, raw = text.partition("=")
        key = key.strip()
        if not key or any(not part for part in key.split(".")):
            errors.append(f"--set: {short_repr(text)}: expected KEY=VALUE with a dotted KEY (e.g. runway.seed=7)")
            continue
        if not sep:
            errors.append(f"--set: {cut(key)}: expected KEY=VALUE, got no '=' (e.g. runway.seed=7)")
            continue
        try:
            value = load_yaml(raw) if raw.strip() else None
        except yaml.YAMLError:
            errors.append(f"--set: {cut(key)}: cannot read {short_repr(raw)} as a YAML value")
            continue
        out.append((key, value))
    if errors:
        raise StudyError(errors)
    return out


def apply_set(data: dict, assignments: list[tuple[str, Any]]) -> dict:
    """Write each override into a copy of `data`, changing only the entry it names.

    Intermediate mappings that are missing are created; under a key whose value is a string (a
    preset name such as `gains: zn_paper`) the entries go into an Overlay, which validation expands
    with the key's spec (`expand`) so that the preset's other entries are kept. A number, a list
    or a top-level string (kind, name) cannot hold entries: that is an error here."""
    data = copy.deepcopy(data)
    errors = []
    for key, value in assignments:
        node = data
        parts = key.split(".")
        for depth, part in enumerate(parts[:-1]):
            nxt = node.get(part) if isinstance(node, dict) else None
            if nxt is None:
                nxt = node[part] = Overlay(set_keys=(key,))
            elif isinstance(nxt, str) and depth > 0:
                nxt = node[part] = Overlay(nxt, set_keys=(key,))
            if not isinstance(nxt, dict):
                errors.append(f"--set: {'.'.join(parts[:depth + 1])}: is not a mapping, cannot set {key}")
                break
            if isinstance(nxt, Overlay) and key not in nxt.set_keys:
                nxt.set_keys += (key,)
            node = nxt
        else:
            node[parts[-1]] = value
    if errors:
        raise StudyError(errors)
    return data


Validator = Callable[[dict, Checker], None]
