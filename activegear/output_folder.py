"""The output folder of a run, `--out`, and of `StudyResult.save`: one set of rules for both, so
that results never mix two runs. A run's files are written into a temporary folder beside the
target, which replaces it whole only when the run ends; a run that raises or is interrupted leaves no
trace and the previous folder as it was.

The target:
- must be a folder or a path where one can be made (not a file, a device, a dangling link or a
  path through a file), not the working directory or a folder holding it;
- if it exists and is not empty it must be an earlier run's folder — one holding RUN_MARKER,
  written last into every finished run — unless `force`, which replaces any folder (still never
  one holding the study file being run, unless that is an earlier run);
- is locked while a run writes it (fcntl.flock on a lock file beside it): a second run into the
  same folder is refused at once (exit 2) rather than left waiting.

What it must not do: run a study or import the loader or the kinds (activegear.runner does; the
results module imports this one when it saves).
"""
from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import os
import random
import re
import shutil
import tempfile
import time
from pathlib import Path

from ._version import __version__
from .formats import write_json
from .interrupts import held
from .schema import StudyError, cut

_ALPHABET = "abcdefghijklmnopqrstuvwxyz0123456789_"  # as tempfile's names

RUN_MARKER = ".activegear-run"
"""Written last into every finished run's folder (JSON: version, study, kind, exit code, time)."""

# errno of an OSError that means "cannot put results here" (location refused: exit 2) as opposed
# to "could not finish writing them" (disk full and the like: exit 1)
_LOCATION_ERRNOS = {errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOENT, errno.ENOTDIR, errno.EEXIST,
                    errno.EISDIR, errno.ENAMETOOLONG, errno.ELOOP}
_WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO, errno.EROFS}


class OutputFolderError(StudyError):
    """`--out` cannot take this run (exit 2): one line '<out>: <why>'; nothing was written."""

    def __init__(self, out, message: str):
        super().__init__([f"{_show(out)}: {message}"])


class WriteFailure(Exception):
    """Writing the results failed (disk full, I/O error …): exit 1; the temporary folder is gone
    and `--out` is as it was. `str(exc)` is one line for the user."""


class _SavedStudy:
    """What OutputFolder needs of a study, for a result saved from Python: its name and kind (for
    the run marker); no study file to protect."""

    def __init__(self, result):
        self.name, self.path, self.data = result.name, None, {"kind": result.kind}


def save_result(result, out, figures: bool = True, force: bool = False, progress=None) -> Path:
    """StudyResult.save: the result's files into `out` by the rules of `activegear run --out` (the
    module docstring): checked (OutputFolderError), written into a temporary folder beside it under
    its lock, marked finished and swapped in whole. A write that fails raises WriteFailure and
    leaves `out` as it was. Returns the absolute folder. `progress`: as activegear.run's (None: shown
    in a terminal or a notebook; False: silent): the writing is announced when it starts (drawing the
    figures is the long part) and its end when it ends."""
    from .progress import as_progress  # when used: keeps this module light

    target = check_out(out)
    progress = as_progress(progress)
    with OutputFolder(target, _SavedStudy(result), force) as folder:
        progress.show_path_as(folder.tmp, target)
        progress.begin(f"writing {target}: report.md and the figures" if figures
                       else f"writing {target} (no figures)", after=None if figures else 1.0)
        try:
            result.write_files(folder.tmp, figures)
        except OSError as exc:
            progress.close()
            raise WriteFailure(folder.write_failure_message(exc)) from None
        folder.commit(result.exit_code)
        progress.stage(f"wrote {target}")
    progress.close()
    return target


def check_out(out) -> Path:
    """The absolute folder `out` names, or OutputFolderError; looks only, writes nothing."""
    if out is None or str(out).strip() == "":
        raise OutputFolderError("--out", "is empty; give a folder (e.g. --out runs/my_study)")
    given = str(out)
    if "\0" in given:
        raise OutputFolderError(cut(repr(given)), "holds a NUL character")
    path = Path(os.path.abspath(os.path.expanduser(given)))
    if os.path.islink(path):
        if not os.path.exists(path):
            raise OutputFolderError(given, f"is a dangling symbolic link (to {os.readlink(path)})")
        path = Path(os.path.realpath(path))
    if os.path.exists(path) and not os.path.isdir(path):
        raise OutputFolderError(given, "exists and is not a folder")
    if path.parent == path:
        raise OutputFolderError(given, "is the root folder; give a folder to write the results into")
    for part in path.parts:
        if len(os.fsencode(part)) > 255:
            raise OutputFolderError(given, f"a path component is longer than 255 bytes ({cut(part, 40)})")
    ancestor = path.parent
    while not os.path.exists(ancestor):
        if os.path.islink(ancestor):
            raise OutputFolderError(given, f"{ancestor} is a dangling symbolic link")
        ancestor = ancestor.parent
    if not os.path.isdir(ancestor):
        raise OutputFolderError(given, f"{ancestor} is not a folder")
    cwd = Path(os.path.realpath(os.getcwd()))
    real = Path(os.path.realpath(path))
    if cwd == real or real in cwd.parents:
        raise OutputFolderError(given, "is the working directory or holds it; give a folder of its own "
                                       "(e.g. --out runs/<name>)")
    return real


class OutputFolder:
    """The temporary folder of one run beside `target`, under the target's lock (a context
    manager). `commit(code)` marks the run finished and puts it in place; leaving the block
    without a commit (an exception, Ctrl-C, SIGTERM) removes it."""

    def __init__(self, target: Path, study, force: bool = False):
        self.target, self.study, self.force = Path(target), study, force
        self.parent = self.target.parent
        self.label = _label(self.target.name)
        self.tmp: Path | None = None
        self._lock_fd: int | None = None
        self._lock_path = self.parent / f".{self.label}.activegear-lock"
        # results a run keeps as it goes (a sweep's finished cases), beside the target and under its
        # lock: they survive an interrupted run, and are removed once a run is committed
        self.journal = self.parent / f".{self.label}.activegear-journal"
        self.had_run = False

    # -- entering: lock, check, make the temporary folder
    def __enter__(self):
        try:
            self.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputFolderError(self.target, f"cannot create {self.parent} ({exc.strerror or exc})") from None
        self._lock()
        _OPEN.add(self)
        try:
            self._check_target()
            self._remove_leftovers()
            try:
                self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.label}.activegear-tmp-", dir=self.parent))
                # mkdtemp makes the folder private (0700); the result folder gets what mkdir gives
                umask = os.umask(0)
                os.umask(umask)
                self.tmp.chmod(0o777 & ~umask)
            except OSError as exc:
                if exc.errno in _LOCATION_ERRNOS:
                    raise OutputFolderError(self.target, f"cannot write in {self.parent} ({exc.strerror})") from None
                raise WriteFailure(f"cannot write in {self.parent}: {exc.strerror or exc}") from None
        except BaseException:
            self.close()
            raise
        return self

    def _lock(self) -> None:
        for _ in range(10):  # the lock file is removed by its holder at the end: retry on a stale one
            try:
                fd = os.open(self._lock_path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise OutputFolderError(self.target, f"cannot write in {self.parent} ({exc.strerror or exc})") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                raise OutputFolderError(self.target, "another activegear run is writing this folder; wait for it "
                                                     "to end (or give another --out)") from None
            try:
                same = os.stat(self._lock_path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self._lock_fd = fd
                return
            os.close(fd)  # locked a file its holder had just removed
        raise OutputFolderError(self.target, "cannot take the folder's lock (it keeps changing)")

    def _unlock(self) -> None:
        if self._lock_fd is None:
            return
        try:
            os.unlink(self._lock_path)  # while still holding it (see _lock's inode check)
        except OSError:
            pass
        os.close(self._lock_fd)
        self._lock_fd = None

    def _check_target(self) -> None:
        target = self.target
        if os.path.lexists(self.journal) and (os.path.islink(self.journal) or not os.path.isdir(self.journal)):
            raise OutputFolderError(target, f"{self.journal} is in the way: it is where a run into this folder keeps "
                                            "its finished cases, and it is not a folder; move or remove it")
        if os.path.islink(target) or (os.path.exists(target) and not os.path.isdir(target)):
            raise OutputFolderError(target, "exists and is not a folder")
        if not target.exists():
            return
        try:
            entries = os.listdir(target)
        except OSError as exc:
            raise OutputFolderError(target, f"cannot read the folder ({exc.strerror or exc})") from None
        self.had_run = is_run_folder(target)
        if not entries or self.had_run:
            return
        given = getattr(self.study, "path", None) if self.study is not None else None
        study_file = Path(os.path.realpath(given)) if given else None
        if study_file is not None and target in study_file.parents:
            raise OutputFolderError(target, f"holds the study file {self.study.path} and is not an earlier run's "
                                            "folder; give another --out (not even --force replaces it)")
        if not self.force:
            raise OutputFolderError(target, f"is not empty and is not an earlier run's folder (no {RUN_MARKER}); "
                                            "give another --out, or --force to replace it")

    def _remove_leftovers(self) -> None:
        """Temporary folders of runs into this target that were killed (SIGKILL, power loss):
        under the lock nobody else can be writing them."""
        pattern = re.compile(rf"\.{re.escape(self.label)}\.activegear-(tmp|old)-[a-z0-9_]{{8}}")
        try:
            names = os.listdir(self.parent)
        except OSError:
            return
        for name in names:
            if pattern.fullmatch(name):
                shutil.rmtree(self.parent / name, ignore_errors=True)

    # -- leaving
    def commit(self, code: int) -> None:
        """Write the marker, then replace the target by the temporary folder (signals held off,
        so that an interrupt cannot leave the target half-replaced)."""
        with held():
            try:
                write_json(self.tmp / RUN_MARKER, {"activegear_version": __version__, "study": self.study.name,
                                                   "kind": self.study.data["kind"], "exit_code": int(code),
                                                   "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
            except OSError as exc:
                raise WriteFailure(self.write_failure_message(exc)) from None
            old = None
            try:
                if os.path.lexists(self.target):
                    old = self._unused_name("old")
                    os.rename(self.target, old)
                os.rename(self.tmp, self.target)
            except OSError as exc:
                if old is not None and os.path.lexists(old) and not os.path.lexists(self.target):
                    try:
                        os.rename(old, self.target)  # put the earlier run back
                        old = None
                    except OSError:
                        pass
                raise WriteFailure(f"cannot put the results in place at {self.target}: {exc.strerror or exc}") from None
            self.tmp = None
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
            shutil.rmtree(self.journal, ignore_errors=True)

    def _unused_name(self, what: str) -> Path:
        while True:  # under the lock: only this run makes names with this label
            path = self.parent / f".{self.label}.activegear-{what}-{''.join(random.choices(_ALPHABET, k=8))}"
            if not os.path.lexists(path):
                return path

    def __exit__(self, exc_type, exc, tb):
        with held():
            self.close()
        return False

    def close(self) -> None:
        """Remove the temporary folder (if not committed) and release the lock; idempotent."""
        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            self.tmp = None
        self._unlock()
        _OPEN.discard(self)

    def kept_note(self) -> str:
        """What a failed run leaves: nothing, or the earlier run untouched."""
        return f"{self.target} keeps the earlier run" if self.had_run else f"nothing written to {self.target}"

    def write_failure_message(self, exc: OSError) -> str:
        where = str(exc.filename).replace(str(self.tmp), str(self.target)) if exc.filename else str(self.target)
        return f"cannot write the results ({where}): {exc.strerror or exc}; {self.kept_note()}"


_OPEN: set = set()  # OutputFolders entered and not yet closed


def close_open_folders() -> None:
    """Close every OutputFolder still open: the fallback for an interrupt that cut an __exit__
    short before its cleanup began (an asynchronous exception can land on its first line)."""
    with held():
        for folder in list(_OPEN):
            folder.close()


def is_run_folder(folder: Path) -> bool:
    """Whether `folder` is a finished run's folder: it holds RUN_MARKER naming the version."""
    try:
        with open(Path(folder) / RUN_MARKER, encoding="utf-8") as f:
            marker = json.loads(f.read(4096))
    except (OSError, ValueError):
        return False
    return isinstance(marker, dict) and "activegear_version" in marker


def _label(name: str) -> str:
    """The target's name in its temporary and lock names; a long one is shortened with a hash, so
    that those names stay within the file system's limit."""
    if len(os.fsencode(name)) <= 100:
        return name
    return f"{name[:40]}-{hashlib.sha1(os.fsencode(name)).hexdigest()[:12]}"


def _inside(filename, folder: Path | None) -> bool:
    if not filename or folder is None:
        return False
    try:
        return Path(os.fsdecode(filename)).resolve().is_relative_to(folder.resolve())
    except (OSError, ValueError, TypeError):
        return False


def _show(out) -> str:
    return cut(str(out), 300)
