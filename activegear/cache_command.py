"""`activegear cache info|clear` (docs/study_format.md): the persistent cache of compiled code
(activegear.models.compiled). `info` prints one line: the folder, its number of entries and their
total size; `clear` deletes the entries and prints one line. Both exit 0, also for a folder that
does not exist yet; a path that is not a folder, or a folder that cannot be read or emptied, is exit
1 with one line on stderr (glob alone would see no entries there and say 0)."""
from __future__ import annotations

import os

from activegear.models.compiled import CACHE_ENV, cache_dir, cache_entries, clear_cache


def _size(nbytes: int) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if nbytes < 1000 or unit == "GB":
            return f"{nbytes:.0f} {unit}" if unit == "B" else f"{nbytes:.1f} {unit}"
        nbytes /= 1000
    return ""


def _usable(folder: str, write: bool) -> None:
    """Raise OSError (with its filename) unless `folder` is missing or a folder we can read (and,
    for `write`, change)."""
    if not os.path.lexists(folder):
        return
    if not os.path.isdir(folder):
        raise OSError(20, "not a folder", folder)
    os.listdir(folder)  # raises PermissionError on an unreadable folder
    if write and not os.access(folder, os.W_OK | os.X_OK):
        raise OSError(13, "cannot change the folder (no write permission)", folder)


def info_line() -> str:
    folder = cache_dir()
    _usable(folder, write=False)
    entries = cache_entries(folder)
    total = sum(os.path.getsize(p) for p in entries if os.path.exists(p))
    origin = f" (from {CACHE_ENV})" if os.environ.get(CACHE_ENV) else ""
    return f"cache: {folder}{origin}: {len(entries)} entr{'y' if len(entries) == 1 else 'ies'}, {_size(total)}"


def clear_line() -> str:
    folder = cache_dir()
    _usable(folder, write=True)
    removed = clear_cache(folder)
    return f"cache: {folder}: removed {removed} entr{'y' if removed == 1 else 'ies'}"


def run(action: str, out, err) -> int:
    """Run `cache <action>`; `out`/`err` print one line (the CLI's own writers). Returns the exit code."""
    try:
        line = info_line() if action == "info" else clear_line()
    except OSError as exc:
        err(f"error: cache {action}: {exc.strerror or exc}: {getattr(exc, 'filename', None) or cache_dir()}")
        return 1
    return 0 if out(line) else 1
