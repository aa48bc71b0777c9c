"""Progress reporting (docs/study_format.md, "Progress"): what a run is doing, shown while it does it.

A long stage announces itself when it starts (`begin`: "compiling the fixed-path RK4 block …",
"building the NLP …", "IPOPT start 2 of 3 …", "writing report.md and the figures …", with an estimate
where one exists) and its end as one line (`stage`: "… in 10.5 s"); `update` is the live state of a
stage (IPOPT's iteration and objective). Where it goes:

    command line   stderr: one line per start and per end; on a terminal `update` is a live line and
                   counted stages (`iterate`, `counter`) a tqdm bar; elsewhere `update` is a line at
                   most every UPDATE_EVERY_S s. `--quiet`: nothing but `always`.
    notebook       (`Progress(notebook=True)`, what `Progress.auto()` picks in Jupyter) tqdm.notebook
                   widgets: a status bar whose text is the current stage, a bar per counted stage;
                   the end lines on stderr as on the command line.

`listening()` connects a Progress, for the length of a run, to the two places below the app layer
that report (they never print): models.compiled.listeners (a compile on a cache miss, announced when
the compiler starts) and optimize.nlp.iteration_listeners (each IPOPT iteration). Events from another
process (a forked worker or compiler) are ignored.

What it must not do: change a number (it only reads what it is told), stop a run (a stream that can no
longer be written — closed pipe, full disk — is dropped, a failing widget falls back to text), or keep
hold of the listeners after `listening()` ends.
"""
from __future__ import annotations

import os
import sys
import threading
import time
from contextlib import contextmanager

from tqdm import tqdm

# A live update (IPOPT's iteration) off a terminal: one line at most this often (s).
UPDATE_EVERY_S = 10.0
# Counted stages whose items are IPOPT starts (the label the multistarts iterate under).
ITEM_NAMES = {"starts": "IPOPT start"}


def in_notebook() -> bool:
    """Whether this process is a Jupyter kernel (IPython's kernel app is running), as tqdm.autonotebook
    tells; False when IPython is not even imported."""
    if "IPython" not in sys.modules:
        return False
    try:
        shell = sys.modules["IPython"].get_ipython()
    except Exception:  # noqa: BLE001 - an odd IPython: not a notebook
        return False
    return shell is not None and "IPKernelApp" in getattr(shell, "config", {})


def describe_block(name: str) -> str:
    """What a compiled Function is, from its name (models.simulation's and models.exact's names)."""
    if name.startswith("rk4_"):
        return f"the fixed-path RK4 block {name}"
    if name.startswith("exact_"):
        return f"the exact path's block {name}"
    return name


class Progress:
    def __init__(self, quiet: bool = False, stream=None, notebook: bool = False, always: bool = True):
        self.quiet = quiet
        self.shows_always = always  # False: not even `always` (activegear.run(..., progress=False))
        self.stream = stream or sys.stderr
        self.notebook = bool(notebook) and not quiet
        self.start = time.perf_counter()
        self._paths: list[tuple[str, str]] = []
        self._broken = False
        self._live = False  # a live line (terminal) is on screen, to be cleared before the next line
        self._last_update = float("-inf")
        self._status = None  # the notebook's status bar
        self._bar = None  # the bar of the counted stage under way (iterate), which shows `update`
        self._item: str | None = None  # "IPOPT start 2 of 3 (zn_paper)" while iterate is on an item
        self._compiled = [0, 0.0]  # bytes and seconds compiled in this run: the rate of an estimate
        self._lock = threading.RLock()  # a deferred start line is written from a timer's thread
        self._pending = None  # the timer of a deferred start line (begin(..., after=s))

    @classmethod
    def auto(cls) -> "Progress":
        """What `activegear.run(study)` shows by default: widgets in a Jupyter notebook, lines and
        bars on stderr when it is a terminal, otherwise (a script's log, a test) only the lines of
        `always`, as the command's --quiet."""
        if in_notebook():
            return cls(notebook=True)
        if _isatty(sys.stderr):
            return cls()
        return cls(quiet=True)  # as the command's --quiet: only why a run did not succeed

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

    def _terminal(self) -> bool:
        return not self._broken and _isatty(self.stream)

    def _write(self, line: str) -> None:
        with self._lock:
            self._cancel_pending()
            if self._broken:
                return
            try:
                if self._live:
                    self.stream.write("\r\x1b[K")
                    self._live = False
                print(line, file=self.stream, flush=True)
            except (OSError, ValueError):  # closed or full stream: stop writing to it, keep running
                self._broken = True

    def _cancel_pending(self) -> None:
        if self._pending is not None:
            self._pending.cancel()
            self._pending = None

    def stage(self, message: str) -> None:
        """One finished stage."""
        if not self.quiet:
            self._write(f"[{self.elapsed():7.2f} s] {self._text(message)}")

    def begin(self, message: str, estimate: str | None = None, after: float | None = None) -> None:
        """A long stage starts: `[  t s] <message> (<estimate>) …` (the notebook's status bar shows it).
        `after` (s): a stage that is often short — the line is written only if nothing else has been
        written `after` s later (the time it is shown with is then the stage's start)."""
        if self.quiet:
            return
        text = self._text(message) + (f" ({estimate})" if estimate else "")
        if self.notebook:
            self._show_status(text)
            return
        line = f"[{self.elapsed():7.2f} s] {text} …"
        if after is None:
            self._write(line)
            return
        with self._lock:
            self._cancel_pending()
            timer = threading.Timer(after, self._write_pending, args=(line,))
            timer.daemon = True
            self._pending = timer
            timer.start()

    def _write_pending(self, line: str) -> None:
        with self._lock:
            if self._pending is not None and self._pending is threading.current_thread():
                self._pending = None
                self._write(line)

    def update(self, message: str) -> None:
        """The live state of the stage under way (e.g. IPOPT's iteration): the counted stage's bar,
        the notebook's status bar, a live line on a terminal, else a line every UPDATE_EVERY_S s."""
        if self.quiet or self._broken:
            return
        text = self._text(message)
        if self._bar is not None:
            try:
                self._bar.set_postfix_str(text, refresh=True)
                return
            except Exception:  # noqa: BLE001 - a bar that cannot show it: fall through to a line
                self._bar = None
        if self.notebook:
            self._show_status(text)
        elif self._terminal():
            with self._lock:
                self._cancel_pending()
                try:
                    self.stream.write(f"\r\x1b[K[{self.elapsed():7.2f} s] {text}")
                    self.stream.flush()
                    self._live = True
                except (OSError, ValueError):
                    self._broken = True
        elif time.perf_counter() - self._last_update >= UPDATE_EVERY_S:
            self._last_update = time.perf_counter()
            self._write(f"[{self.elapsed():7.2f} s] {text}")

    def always(self, message: str) -> None:
        """A line that must reach the user even with --quiet (why a run did not succeed); not with
        `always=False` (`activegear.run(study, progress=False)`: the result's exit_code says it)."""
        if self.shows_always:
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
        """Iterate with a progress bar (tqdm on a terminal, a widget in a notebook), each item
        announced as it starts ("IPOPT start 2 of 3 (zn_paper)", with the time the last one took),
        then one closing line."""
        items = list(items)
        if self.quiet:
            yield from items
            return
        name, n = ITEM_NAMES.get(label, label), len(items)
        bar = self._new_bar(n, label)
        self._bar = bar
        last = None
        try:
            for i, item in enumerate(items, 1):
                tag = item[0] if isinstance(item, tuple) and item and isinstance(item[0], str) else None
                self._item = f"{name} {i} of {n}" + (f" ({tag})" if tag else "")
                if bar is None:
                    self.begin(self._item, None if last is None else f"the last took {_seconds(last)}")
                else:
                    self._bar_text(bar, self._item)
                began = time.perf_counter()
                yield item
                last = time.perf_counter() - began
                if bar is not None:
                    bar.update(1)
        finally:
            self._bar, self._item = None, None
            if bar is not None:
                bar.close()
        self.stage(f"{label}: {n} done")

    def counter(self, total: int, label: str):
        """A callback to call once per finished item of `total` (in any order, e.g. as worker
        processes finish): announced when it starts, a progress bar on a terminal or in a notebook,
        and one closing line when all are done."""
        bar = None
        if not self.quiet and total:
            bar = self._new_bar(total, label)
            if bar is None:
                self.begin(f"{label}: {total} to do")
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

    # ------------------------------------------------------------------------------------------
    # bars

    def _new_bar(self, total: int, label: str):
        """A tqdm bar over `total` items: a widget in a notebook, text on a terminal; None elsewhere."""
        if self.notebook:
            bar = _notebook_bar(total=total, desc=label, leave=False)
            if bar is not None:
                return bar
        if self._terminal():
            return tqdm(total=total, desc=label, file=_Guarded(self), leave=False)
        return None

    def _show_status(self, text: str) -> None:
        if self._status is None:
            self._status = _notebook_bar(total=None, desc=text, bar_format="{desc} [{elapsed}]", leave=True)
            if self._status is None:  # no widgets: text lines, as on the command line
                self.notebook = False
                self._write(f"[{self.elapsed():7.2f} s] {text}")
            return
        self._bar_text(self._status, text)

    def _bar_text(self, bar, text: str) -> None:
        try:
            bar.set_description_str(text, refresh=True)
        except Exception:  # noqa: BLE001 - a widget that failed: nothing more to show on it
            pass

    def close(self) -> None:
        """End the live line, drop a deferred start line and close the notebook's status bar (left
        showing the last stage)."""
        with self._lock:
            self._cancel_pending()
        if self._live and not self._broken:
            try:
                self.stream.write("\n")
                self.stream.flush()
            except (OSError, ValueError):
                self._broken = True
            self._live = False
        if self._status is not None:
            try:
                self._status.close()
            except Exception:  # noqa: BLE001
                pass
            self._status = None

    # ------------------------------------------------------------------------------------------
    # the reports of models.compiled and optimize.nlp

    @contextmanager
    def listening(self, title: str | None = None):
        """For the block: compiles announced when they start (models.compiled.listeners) and IPOPT's
        iterations shown live (optimize.nlp.iteration_listeners); `title` begins the notebook's
        status bar. The listeners are removed and the status bar closed when the block ends."""
        if self.quiet:
            yield self
            return
        from activegear.models import compiled
        from activegear.optimize import nlp

        pid = os.getpid()

        def on_compile(event: str, info: dict) -> None:
            if os.getpid() == pid:
                self._on_compile(event, info)

        def on_iteration(info: dict) -> None:
            if os.getpid() == pid:
                self._on_iteration(info)

        if title and self.notebook:
            self._show_status(title)
        compiled.listeners.append(on_compile)
        nlp.iteration_listeners.append(on_iteration)
        try:
            yield self
        finally:
            _remove(compiled.listeners, on_compile)
            _remove(nlp.iteration_listeners, on_iteration)
            self.close()

    def _on_compile(self, event: str, info: dict) -> None:
        name = describe_block(str(info.get("name", "")))
        size = int(info.get("source_bytes") or 0)
        if event == "compile":
            estimate = f"C source {size / 1e6:.2g} MB; not in the cache of compiled code: first run on this machine, " \
                       "or the code changed"
            done_bytes, done_s = self._compiled
            if done_bytes > 0 and done_s > 0:
                estimate += f"; about {size * done_s / done_bytes:.0f} s at this run's rate so far"
            self.begin(f"compiling {name}", estimate)
        elif event == "compiled":
            self._compiled[0] += size
            self._compiled[1] += float(info.get("seconds") or 0.0)
        elif event == "wait":
            self.begin(f"waiting for {name}, being compiled ahead by another process")

    def _on_iteration(self, info: dict) -> None:
        state = f"iteration {info['iteration']}, objective {info['objective']:.6g}"
        # a start's bar already names the start: only the state beside it
        self.update(state if self._bar is not None else f"{self._item or 'IPOPT'}: {state}")


def _seconds(value: float) -> str:
    return f"{value:.1f} s" if value < 10 else f"{value:.0f} s"


def _remove(listeners: list, listener) -> None:
    try:
        listeners.remove(listener)
    except ValueError:
        pass


def _isatty(stream) -> bool:
    try:
        return bool(getattr(stream, "isatty", lambda: False)())
    except (OSError, ValueError):
        return False


def _notebook_bar(**options):
    """A tqdm.notebook widget bar, or None when widgets cannot be shown (no ipywidgets)."""
    try:
        from tqdm.notebook import tqdm as notebook_tqdm

        return notebook_tqdm(**options)
    except Exception:  # noqa: BLE001 - ImportError of ipywidgets, or a front end without widgets
        return None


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


def as_progress(progress) -> Progress:
    """The Progress a run reports to: None -> Progress.auto() (a notebook's widgets, a terminal's
    lines, else only why a run did not succeed), False -> silent, True -> shown (on stderr, or widgets in a notebook), a
    Progress as it is; anything else is a StudyError naming what is allowed."""
    if progress is None:
        return Progress.auto()
    if isinstance(progress, Progress):
        return progress
    if progress is False:  # silent: not even why a run did not succeed (its exit_code and documents say it)
        return Progress(quiet=True, always=False)
    if progress is True:
        return Progress(notebook=in_notebook())
    from .schema import StudyError

    raise StudyError([f"run: progress: expected True, False, None (shown in a terminal or a notebook) or an "
                      f"activegear.progress.Progress, got {type(progress).__name__}"])
