"""File formats: timeseries.csv and metrics.json as docs/study_format.md fixes them, the resolved study.yaml,
and reading a measured runway profile CSV. The only module that turns results into files.
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import yaml

# docs/study_format.md: required columns in this order; more may follow.
TIMESERIES_COLUMNS = (
    "t", "ug_nose", "ug_left", "ug_right", "bounce", "pitch", "roll", "bounce_acc", "pitch_acc", "roll_acc",
    "wheel_nose", "wheel_left", "wheel_right", "strut_nose", "strut_left", "strut_right",
    "force_nose", "force_left", "force_right",
)
EXTRA_COLUMNS = (
    "strut_rate_nose", "strut_rate_left", "strut_rate_right",
    "tyre_compression_nose", "tyre_compression_left", "tyre_compression_right",
    "tyre_force_nose", "tyre_force_left", "tyre_force_right",
)


class ProfileFileError(ValueError):
    """A runway profile file that is missing or malformed."""


UNITS_SUFFIX = ".units.json"
"""The units sidecar of a CSV: timeseries.csv's is timeseries.units.json beside it."""


def units_path(csv_path: Path) -> Path:
    """Where the units of a CSV file are written: `<stem>.units.json` in its folder."""
    csv_path = Path(csv_path)
    return csv_path.with_name(csv_path.stem + UNITS_SUFFIX)


def timeseries_names(result) -> list[str]:
    """timeseries.csv's columns, in order: the docs/study_format.md columns, then the extras the result has."""
    names = list(TIMESERIES_COLUMNS) + [c for c in EXTRA_COLUMNS if c in result.columns]
    return names + [c for c in result.columns if c not in names and c != "t"]


def write_timeseries(path: Path, result) -> None:
    """One row per output sample: the docs/study_format.md columns, then the extras the result has.
    The header holds the bare column names the contract fixes; their units go beside it, in
    timeseries.units.json (`write_units`)."""
    names = timeseries_names(result)
    data = np.column_stack([result.t] + [result.columns[c] for c in names[1:]])
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        f.write(",".join(names) + "\n")
        np.savetxt(f, data, delimiter=",", fmt="%.10g")
    write_units(path, names)


def write_units(csv_path: Path, names: list[str]) -> None:
    """The units sidecar of a CSV (docs/results.md): {"file": its name, "columns": {column: unit}}
    in the CSV's column order, a unit as models.records writes them ("m/s²", "1" dimensionless, ""
    not a quantity), null for a column whose unit is not known."""
    from activegear.models.records import column_unit

    write_json(units_path(csv_path), {"file": Path(csv_path).name,
                                      "columns": {name: column_unit(name) for name in names}})


def _jsonable(value):
    kind = type(value)  # the common cases first, by exact type (a metrics dict is mostly floats)
    if kind is float:
        return value if math.isfinite(value) else None
    if kind is dict:
        return {str(k): _jsonable(v) for k, v in value.items()}
    if kind is str or kind is bool or kind is int or value is None:
        return value
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def write_json(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_jsonable(data), indent=2) + "\n")


def write_study(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(_jsonable(data), sort_keys=False, default_flow_style=None))


PROFILE_MAX_BYTES = 64 * 1024 * 1024
"""Largest profile CSV read (64 MiB, ≈ 2 million rows: a 6-km runway at 3 mm; read as Python rows,
it takes ≈ 10 × its size in memory)."""
PROFILE_MAX_ELEVATION = 10.0
"""Largest |elevation_m| (m). A profile is the runway's unevenness about its datum (the aircraft
starts in equilibrium on it): 10 m is beyond any runway's; surveyed absolute heights must have the
datum subtracted first."""
PROFILE_MAX_DISTANCE = 1e6
"""Largest |distance_m| (m): 1000 km, beyond any runway (the longest is 5.5 km)."""
PROFILE_MIN_SPACING = 1e-6
"""Smallest step between successive distance_m (m): 1 µm, finer than any survey; closer points
only make the interpolant's slope (and the tyre forces) overflow."""


def read_profile_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Distance (m) and elevation (m) from a CSV with the header `distance_m, elevation_m`, within
    the bounds above (PROFILE_*)."""
    if path.is_dir():
        raise ProfileFileError(f"{path} is a folder, not a profile file (a CSV with distance_m, elevation_m)")
    if not path.is_file():
        raise ProfileFileError(f"profile file not found: {path}")
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise ProfileFileError(f"cannot read profile file {path} ({exc.strerror or exc})") from None
    if size > PROFILE_MAX_BYTES:
        raise ProfileFileError(f"{path}: {size / 2**20:.1f} MiB; the limit is {PROFILE_MAX_BYTES / 2**20:g} MiB")
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = [r for r in csv.reader(f) if r and any(c.strip() for c in r)]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ProfileFileError(f"cannot read profile file {path} ({exc})") from None
    if not rows:
        raise ProfileFileError(f"{path}: empty file (expected the header distance_m, elevation_m)")
    header = [c.strip() for c in rows[0]]
    if header[:2] != ["distance_m", "elevation_m"]:
        raise ProfileFileError(f"{path}: header must be 'distance_m, elevation_m', got {', '.join(header)[:80]!r}")
    values = []
    for line, row in enumerate(rows[1:], start=2):
        try:
            if len(row) < 2:
                raise ValueError
            values.append((float(row[0]), float(row[1])))
        except ValueError:
            raise ProfileFileError(f"{path}: line {line}: expected two numbers, got {','.join(row)[:80]!r}") from None
    if len(values) < 2:
        raise ProfileFileError(f"{path}: needs at least 2 data rows, got {len(values)}")
    data = np.array(values)
    for column, name, bound, unit in ((0, "distance_m", PROFILE_MAX_DISTANCE, "m"),
                                      (1, "elevation_m", PROFILE_MAX_ELEVATION, "m")):
        bad = np.flatnonzero(~(np.abs(data[:, column]) <= bound))
        if bad.size:
            value = data[bad[0], column]
            what = "must be finite" if not np.isfinite(value) else f"must lie within ±{bound:g} {unit}"
            raise ProfileFileError(f"{path}: line {bad[0] + 2}: {name} {what}, got {value:g}")
    steps = np.diff(data[:, 0])
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0])
        raise ProfileFileError(f"{path}: line {i + 3}: distance_m must be strictly increasing "
                               f"({data[i + 1, 0]:g} m follows {data[i, 0]:g} m)")
    if np.any(steps < PROFILE_MIN_SPACING):
        i = int(np.flatnonzero(steps < PROFILE_MIN_SPACING)[0])
        raise ProfileFileError(f"{path}: line {i + 3}: distance_m is {steps[i]:.3g} m after the previous row; "
                               f"the smallest step is {PROFILE_MIN_SPACING:g} m")
    return data[:, 0], data[:, 1]
