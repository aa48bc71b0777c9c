"""Progress reporting on stderr (docs/study_format.md): a live line on a terminal, one line per finished
stage otherwise, nothing with --quiet; the run's total time as its last line. A stream that can
no longer be written (closed pipe, full disk) is dropped: progress never ends a run."""
from __future__ import annotations

import sys
import time
from contextlib import contextmanager

from tqdm import tqdm


class Progress:
    def __init__(self, quiet: bool = False, stream=None):
        self.quiet = quiet
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self._paths: list[tuple[str, str]] = []
        self._broken = False

    def elapsed(self) -> float:
        """Seconds since this Progress was made (the start of the command)."""
        return time.perf_counter() - self.start

    def show_path_as(self, actual, shown) -> None:
        """Name `shown` wherever a message names `actual` (the run's temporary folder is shown as
        the output folder it becomes)."""
        self._paths.append((str(actual), str(shown)))

    def _text(self, message: str) -> str:
        for actual, shown in self._paths:
            message = message.replace(actual, shown)
        return message

    def _write(self, line: str) -> None:
        if self._broken:
            return
        try:
            print(line, file=self.stream, flush=True)
        except (OSError, ValueError):  # closed or full stream: stop writing to it, keep running
            self._broken = True

    def stage(self, message: str) -> None:
        """One finished stage."""
        if not self.quiet:
            self._write(f"[{self.elapsed():7.2f} s] {self._text(message)}")

    def always(self, message: str) -> None:
        """A line that must reach the user even with --quiet (why a run did not succeed)."""
        self._write(self._text(message))

    def finish(self, message: str = "done") -> None:
        """The last stage: `done in 12.3 s`, the wall time of the whole command."""
        self.stage(f"{message} in {self.elapsed():.1f} s")

    @contextmanager
    def timed(self, label: str):
        """A stage around a block: `<label> in 2.41 s` when it ends (e.g. a JIT compilation)."""
        start = time.perf_counter()
        yield
        self.stage(f"{label} in {time.perf_counter() - start:.2f} s")

    def iterate(self, items, label: str):
        """Iterate with a progress bar on a terminal (tqdm), else one closing line."""
        items = list(items)
        if self.quiet:
            yield from items
            return
        if not self._broken and getattr(self.stream, "isatty", lambda: False)():
            yield from tqdm(items, desc=label, file=_Guarded(self), leave=False)
        else:
            yield from items
        self.stage(f"{label}: {len(items)} done")


    def counter(self, total: int, label: str):
        """A callback to call once per finished item of `total` (in any order, e.g. as worker
        processes finish): a progress bar on a terminal (tqdm), and one closing line when all are done."""
        bar = None
        if not self.quiet and not self._broken and getattr(self.stream, "isatty", lambda: False)() and total:
            bar = tqdm(total=total, desc=label, file=_Guarded(self), leave=False)
        done = [0]

        def tick(_index=None) -> None:
            done[0] += 1
            if bar is not None:
                bar.update(1)
            if done[0] == total:
                if bar is not None:
                    bar.close()
                if not self.quiet:
                    self.stage(f"{label}: {total} done")

        if total == 0 and not self.quiet:
            self.stage(f"{label}: 0 done")
        return tick


class _Guarded:
    """The progress stream for tqdm, dropping writes once the stream has failed."""

    def __init__(self, progress: Progress):
        self._progress = progress

    def write(self, text):
        if not self._progress._broken:
            try:
                self._progress.stream.write(text)
            except (OSError, ValueError):
                self._progress._broken = True

    def flush(self):
        if not self._progress._broken:
            try:
                self._progress.stream.flush()
            except (OSError, ValueError):
                self._progress._broken = True

    def isatty(self):
        return True

    @property
    def encoding(self):
        return getattr(self._progress.stream, "encoding", None)

    def fileno(self):
        return self._progress.stream.fileno()
