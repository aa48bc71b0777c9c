"""What a study changes (issue 20, item 6): every aircraft value that differs from its preset, every
override applied on top of the study file (`--set`, or the Python API's `overrides`), and, for a study
named like a shipped one (studies/<name>.yaml) but another file — or a shipped study edited in its checkout —
every value that differs from the shipped study (as committed, for an edited one). A typed record built by the loader (`StudyChanges`), written into metrics.json as
`study_changes` and at the top of report.md. Reads the shipped study; writes nothing.
"""
from __future__ import annotations

import os
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from activegear.models.parameters import PRESETS, SYMBOL_BY_NAME

SHIPPED_STUDIES = Path(__file__).resolve().parent.parent / "studies"
"""The shipped studies (a checkout or an editable install); absent elsewhere, then nothing is compared."""
SKIPPED_KEYS = ("activegear_version",)  # written by `run` into study.yaml: not a setting


@dataclass(frozen=True)
class Change:
    """One value of this run that differs from a reference. `key`: its dotted study key;
    `reference`: the value it is compared with (None: not given there); `value`: this run's;
    `against`: what the reference is ("preset `fokker_paper`", "the study file", "shipped
    `studies/x.yaml`"); `via`: what made the change ("study file", "--set", "overrides");
    `unit`: the value's unit where the key has one."""

    key: str
    reference: Any
    value: Any
    against: str
    via: str
    unit: str = ""

    def to_json(self) -> dict:
        return {"key": self.key, "reference": self.reference, "value": self.value, "against": self.against,
                "via": self.via, "unit": self.unit}


@dataclass(frozen=True)
class StudyChanges:
    """Every Change of a run, and what was compared (`compared_with`: the preset, the study file
    when overrides were applied, the shipped study when one matched)."""

    changes: tuple = ()
    compared_with: tuple = ()
    overrides: tuple = field(default=())  # (key, value, via) as applied, in order

    def __bool__(self) -> bool:
        return bool(self.changes)

    def to_json(self) -> dict:
        return {"changes": [c.to_json() for c in self.changes], "compared_with": list(self.compared_with),
                "overrides": [{"key": k, "value": v, "via": via} for k, v, via in self.overrides]}


_MISSING = object()


def lookup(data, key: str, default=_MISSING):
    """The value at a dotted key of nested mappings, or `default` (_MISSING unless given)."""
    node = data
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return default
        node = node[part]
    return node


def flatten(data, prefix: str = "") -> dict:
    """Nested mappings and lists of mappings as {dotted key: leaf value}; a list of scalars is one leaf;
    list items are keyed by index (cases[1].gear.type)."""
    out = {}
    if isinstance(data, dict):
        for k, v in data.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else str(k)))
    elif isinstance(data, (list, tuple)) and data and all(isinstance(v, dict) for v in data):
        for i, v in enumerate(data):
            out.update(flatten(v, f"{prefix}[{i}]"))
    else:
        out[prefix] = list(data) if isinstance(data, tuple) else data
    return out


def _plain(value):
    """A JSON-able copy (an Overlay or tuple as a dict or list)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _unit(key: str) -> str:
    name = key.rsplit(".", 1)[-1]
    return SYMBOL_BY_NAME[name].unit if ".overrides." in f".{key}" and name in SYMBOL_BY_NAME else ""


def preset_changes(data: dict, set_keys: dict) -> list[Change]:
    """Every aircraft override whose value differs from its preset's (the study's aircraft, and each
    compare case's where it differs from the study's own)."""
    out = []
    sections = [("aircraft", data.get("aircraft"), None)]
    sections += [(f"cases[{i}].aircraft", case.get("aircraft"), data.get("aircraft"))
                 for i, case in enumerate(data.get("cases") or []) if isinstance(case, dict)]
    for prefix, section, parent in sections:
        if not isinstance(section, dict) or section.get("preset") not in PRESETS:
            continue
        preset = PRESETS[section["preset"]]["values"]
        for name, value in (section.get("overrides") or {}).items():
            if name not in preset or value == preset[name]:
                continue
            if parent is not None and section.get("preset") == parent.get("preset") \
                    and (parent.get("overrides") or {}).get(name, preset[name]) == value:
                continue  # the study's own override, inherited: listed once, under aircraft
            key = f"{prefix}.overrides.{name}"
            out.append(Change(key, preset[name], _plain(value), f"preset `{section['preset']}`",
                              set_keys.get(key, "study file"), SYMBOL_BY_NAME[name].unit))
    return out


def override_changes(file_raw: dict, data: dict, assignments: list) -> list[Change]:
    """Every override applied on top of the study file, against the file's value (or, for an
    aircraft override the file does not give, the preset's: the row preset_changes writes)."""
    out = []
    for key, value, via in assignments:
        written = lookup(file_raw, key)
        now = lookup(data, key)
        now = _plain(value if now is _MISSING else now)
        if written is _MISSING:
            if ".overrides." in f".{key}" and key.startswith(("aircraft.", "cases")):
                continue  # compared with the preset by preset_changes
            out.append(Change(key, None, now, "the study file (not given there: its default)", via, _unit(key)))
        elif _plain(written) != now:  # an override that changes nothing is listed in `overrides` only
            out.append(Change(key, _plain(written), now, "the study file", via, _unit(key)))
    return out


def shipped_match(path: Path | None, name: str, shipped: Path | None = None) -> Path | None:
    """The shipped study of the same name, when the study is another file (None otherwise)."""
    shipped = SHIPPED_STUDIES if shipped is None else shipped
    if path is None or not shipped.is_dir():
        return None
    candidate = shipped / f"{name}.yaml"
    if not candidate.is_file():
        return None
    try:
        if path.is_file() and os.path.samefile(path, candidate):
            return None
    except OSError:
        return None
    return candidate


def is_shipped_file(path: Path | None, shipped: Path | None = None) -> bool:
    """Whether `path` is one of the shipped studies itself (a file in the shipped folder)."""
    shipped = SHIPPED_STUDIES if shipped is None else shipped
    try:
        return path is not None and path.is_file() and shipped.is_dir() and os.path.samefile(path.parent, shipped)
    except OSError:
        return False


def committed_text(path: Path) -> str | None:
    """The text of a shipped study as committed (git HEAD of the checkout it is in), when it differs
    from the file as it is now; None when it is the same, untracked, or there is no git checkout."""
    try:
        shown = subprocess.run(["git", "-C", str(path.parent), "show", f"HEAD:./{path.name}"],
                               capture_output=True, timeout=10, check=False)
        now = path.read_bytes()
    except (OSError, subprocess.SubprocessError):
        return None
    if shown.returncode != 0 or shown.stdout == now:
        return None
    try:
        return shown.stdout.decode("utf-8")
    except UnicodeDecodeError:
        return None


def shipped_changes(data: dict, shipped_data: dict, shipped_label: str, set_keys: dict) -> list[Change]:
    """Every resolved value of this study that differs from the shipped study's."""
    mine, theirs = flatten(_plain(data)), flatten(_plain(shipped_data))
    out = []
    for key in list(theirs) + [k for k in mine if k not in theirs]:
        if key.split(".", 1)[0] in SKIPPED_KEYS:
            continue
        a, b = mine.get(key, _MISSING), theirs.get(key, _MISSING)
        if a == b:
            continue
        out.append(Change(key, None if b is _MISSING else b, None if a is _MISSING else a,
                          f"shipped `{shipped_label}`", set_keys.get(key, "study file"), _unit(key)))
    return out


def collect(data: dict, file_raw: dict, assignments: list, shipped: tuple | None = None) -> StudyChanges:
    """The StudyChanges of a loaded study. `data`: the resolved study; `file_raw`: the study file as
    written (before overrides); `assignments`: (dotted key, value, via) applied on top, in order;
    `shipped`: (label, resolved data) of the shipped study of the same name, if any."""
    set_keys = {key: via for key, _, via in assignments}
    changes = preset_changes(data, set_keys) + override_changes(file_raw, data, assignments)
    compared = [f"preset `{data['aircraft']['preset']}`"]
    if assignments:
        compared.append("the study file")
    if shipped is not None:
        label, shipped_data = shipped
        compared.append(f"shipped `{label}`")
        changes += shipped_changes(data, shipped_data, label, set_keys)
    unique, seen = [], set()
    for change in changes:
        mark = (change.key, repr(change.reference), repr(change.value))
        if mark not in seen:
            seen.add(mark)
            unique.append(change)
    return StudyChanges(tuple(unique), tuple(compared),
                        tuple((key, _plain(value), via) for key, value, via in assignments))
