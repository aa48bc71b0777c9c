"""Loading a study: read the YAML (or take a dict), apply overrides, validate against the kind's
schema (every error at once), and build the physics objects it names (parameters, runway, time
grid) — so that `validate` checks everything `run` would use, including data files. Nothing is
written here.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import yaml

from ._version import __version__
from .changes import collect, committed_text, is_shipped_file, shipped_match
from .kinds import KINDS
from .runways import build_runway
from .schema import Checker, Section, StudyError, apply_set, load_yaml, parse_set, read_yaml
from .study import (COMMON_FIELDS, Study, build_parameters, check_after_prepare, check_name, check_simulation,
                    check_variability, check_windows)


DICT_SOURCE = "<dict>"  # how errors name a study given as a dictionary


def load_study(source, set_args: list[str] | None = None, overrides: dict | None = None,
               base_dir=None, compare_shipped: bool = True) -> Study:
    """Read (a YAML file's path, or a dictionary of the same content), override, validate and
    build (`_load_study`), with BLAS on one thread (activegear.parallel.one_blas_thread): building
    computes the laws (an LQR's Riccati solution, an MPC's condensed matrices) and cached discrete
    maps, and a threaded BLAS rounds by its threads, so the numbers would depend on the caller."""
    from .parallel import one_blas_thread

    with one_blas_thread():
        return _load_study(source, set_args, overrides, base_dir, compare_shipped)


def _load_study(source, set_args: list[str] | None = None, overrides: dict | None = None,
                base_dir=None, compare_shipped: bool = True) -> Study:
    """Read (a YAML file's path, or a dictionary of the same content), override, validate and
    build. `set_args`: 'dotted.key=VALUE' strings as on the command line (VALUE read as YAML);
    `overrides`: {dotted key: Python value}, applied after them. `base_dir`: where files the study
    names are looked for (default: the file's folder; the working directory for a dictionary).
    The study's `changes` (activegear.changes) list what differs from its preset, from the file as
    written (the overrides) and, when `compare_shipped` and the study is named like a shipped one
    but is another file, from the shipped study. Raises StudyError with every problem found."""
    assignments = parse_set(set_args or [])
    applied = [(k, v, "--set") for k, v in assignments]
    if overrides is not None and not isinstance(overrides, dict):
        raise StudyError([f"overrides: expected a mapping of dotted keys to values, got {type(overrides).__name__}"])
    for key in overrides or {}:
        if not isinstance(key, str) or not key or any(not part for part in key.split(".")):
            raise StudyError([f"overrides: {key!r}: expected a dotted key (e.g. 'runway.seed')"])
    assignments += list((overrides or {}).items())
    applied += [(k, v, "overrides") for k, v in (overrides or {}).items()]
    if isinstance(source, dict):
        folder = Path.cwd() if base_dir is None else Path(base_dir)
        path = folder / str(source.get("name") or "study")  # a path only for its folder and default name
        checker = Checker(DICT_SOURCE, tuple(k for k, _ in assignments), folder)
        file_raw = source
        raw = apply_set(source, assignments)
    else:
        path = Path(source)
        checker = Checker(str(path), tuple(k for k, _ in assignments), base_dir)
        file_raw = read_yaml(path, checker)
        raw = apply_set(file_raw, assignments)
        if base_dir is not None:
            path = Path(base_dir) / path.name
    own_file = None if isinstance(source, dict) else Path(source)

    # a kind that validates studies of its own (sweep: the base study with each case's overrides)
    # calls the loader through the checker, so that no kind imports this module (which imports them)
    checker.loader = load_study
    kind_name = raw.get("kind")
    if not isinstance(kind_name, str) or kind_name not in KINDS:
        checker.error("kind", f"{'missing (required)' if kind_name is None else f'unknown value {kind_name!r}'} "
                              f"(allowed: {', '.join(KINDS)})")
        checker.raise_if_any()
    kind = KINDS[kind_name]
    schema = Section(fields={**COMMON_FIELDS, **kind.fields})
    data = schema.check(checker, "", raw)
    schema_ok = not checker.errors
    data["name"] = data["name"] or path.stem
    check_name(str(data["name"]), checker)

    # The checks below run on every section that passed the schema, so that one pass reports all
    # the errors of a file; the kind's cross-field checks need the whole study resolved.
    own_runways = schema_ok and kind.own_runways(data)
    parameters = None if checker.failed("aircraft") else build_parameters(data["aircraft"], checker)
    grid = None if checker.failed("simulation") else check_simulation(data["simulation"], checker)
    runway = None
    if parameters is not None and grid is not None and not checker.failed("runway") and not own_runways:
        runway = build_runway(data["runway"], parameters, grid.duration, path.parent, checker)
        if not checker.failed("windows"):
            check_windows(data, grid, checker)
    if schema_ok and not own_runways:  # with its own scenarios a study checks each scenario's
        check_variability(data["variability"], data["runway"], checker)
    built = kind.prepare(data, parameters, checker) if schema_ok and parameters is not None else {}
    if (schema_ok and kind_name != "simulate" and isinstance(data.get("runway"), dict)
            and data["runway"].get("analysis") == "covariance"):
        checker.error("runway.analysis", f"`covariance` is the simulate kind's analysis (a {kind_name} study "
                                         "simulates its runway; allowed here: simulation)")
    if schema_ok:
        check_after_prepare(data, built, grid, runway, parameters, own_runways, checker)
    checker.raise_if_any()
    data.pop("activegear_version", None)  # re-added last, as the version that resolved the study
    data["activegear_version"] = __version__
    changes = study_changes(data, file_raw, applied, own_file, compare_shipped)
    return Study(path=path, data=data, kind=kind, parameters=parameters, runway=runway, grid=grid, built=built,
                 changes=changes)


def study_changes(data: dict, file_raw: dict, applied: list, own_file: Path | None, compare_shipped: bool):
    """The StudyChanges of a loaded study (activegear.changes.collect). The shipped study of the same
    name is loaded (validated as any study, without overrides) when this is another file; a shipped
    study edited in its git checkout is compared with its committed version."""
    shipped = None
    if compare_shipped:
        match = shipped_match(own_file if own_file is not None else Path(DICT_SOURCE), str(data["name"]))
        if match is not None:
            reference = _shipped_data(str(match), match.stat().st_mtime_ns)
            if reference is not None:
                shipped = (f"{match.parent.name}/{match.name}", reference)
        elif is_shipped_file(own_file):
            reference = _committed_data(own_file)
            if reference is not None:
                shipped = (f"{own_file.parent.name}/{own_file.name} as committed", reference)
    return collect(data, file_raw, applied, shipped)


def _committed_data(path: Path) -> dict | None:
    """The resolved data of a shipped study's committed version (changes.committed_text), loaded as a
    dictionary from its folder; None when it is unchanged or does not load."""
    text = committed_text(path)
    if text is None:
        return None
    try:
        raw = load_yaml(text)
        if not isinstance(raw, dict):
            return None
        raw.setdefault("name", path.stem)
        return load_study(raw, base_dir=path.parent, compare_shipped=False).data
    except (StudyError, yaml.YAMLError):
        return None


@lru_cache(maxsize=32)
def _shipped_data(path: str, mtime_ns: int) -> dict | None:
    """The resolved data of a shipped study, loaded once per file version (a sweep loads its base
    once per case); None if it does not load here (then it is no reference)."""
    try:
        return load_study(path, compare_shipped=False).data
    except StudyError:
        return None


