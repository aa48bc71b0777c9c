"""Ctrl-C and SIGTERM for the command line: both end a run like Ctrl-C (exit 130), so that its
temporary folder is removed, also when they arrive while a C compiler or solver runs.

A Python handler alone misses a Ctrl-C during a JIT compilation: CasADi runs the compiler with
system(), which ignores SIGINT in the calling process while the compiler runs (the compiler dies
of it, and CasADi reports "Compilation failed"). So while `catch_signals()` is active, SIGINT and
SIGTERM are blocked in the main thread (and so in every thread and child process started after
it), and a watcher thread takes them with sigtimedwait: it stops our child processes (the
compiler) and hands the signal to the main thread, whose handler raises Interrupted.
`held()` defers that exception over a block that must not be cut in two (putting a finished run
in place, removing a failed one's temporary folder).
"""
from __future__ import annotations

import _thread
import os
import signal
import threading
import time
from contextlib import contextmanager
from pathlib import Path

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM (its name is the message); unwinds like Ctrl-C."""


class _State:
    hold = 0
    deferred: str | None = None
    received: list | None = None


_state = _State()


def _handler(signum, frame):
    name = signal.Signals(signum).name
    if _state.received is not None and (not _state.received or _state.received[-1] != name):
        _state.received.append(name)  # (a signal the watcher took is already there)
    if _state.hold:
        _state.deferred = name
        return
    raise Interrupted(name)


@contextmanager
def catch_signals():
    """SIGINT and SIGTERM raise Interrupted in the main thread; yields the list of the signals
    received (by name). A signal that was ignored (SIG_IGN, e.g. a background job's SIGINT)
    stays ignored. Outside the main thread this does nothing."""
    received: list[str] = []
    if threading.current_thread() is not threading.main_thread():
        yield received
        return
    previous = {}
    for sig in SIGNALS:
        if signal.getsignal(sig) is not signal.SIG_IGN:
            previous[sig] = signal.signal(sig, _handler)
    caught = set(previous)
    old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, caught) if caught else None
    outer, _state.received = _state.received, received
    stop = threading.Event()
    watcher = threading.Thread(target=_watch, args=(stop, caught), name="activegear-signals", daemon=True)
    if caught:
        watcher.start()
    try:
        yield received
    finally:
        _state.hold += 1  # from here on a signal is recorded, not raised
        try:
            stop.set()
            if caught:
                watcher.join()
                while True:  # signals after the watcher stopped
                    info = signal.sigtimedwait(caught, 0)
                    if info is None:
                        break
                    received.append(signal.Signals(info.si_signo).name)
                signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        finally:
            _state.hold -= 1
            _state.deferred = None
            _state.received = outer


def _watch(stop: threading.Event, signals: set) -> None:
    while not stop.is_set():
        try:
            info = signal.sigtimedwait(signals, 0.05)
        except InterruptedError:
            continue
        if info is not None:
            if _state.received is not None:  # at once: main may see a library's error before the handler runs
                _state.received.append(signal.Signals(info.si_signo).name)
            _thread.interrupt_main(info.si_signo)
            try:
                _stop_children()
            except Exception:  # never let the watcher die: later signals must still get through
                pass


def _stop_children() -> None:
    """SIGKILL our descendants (a compiler CasADi started; they inherited the blocked signals, so
    nothing else stops them). The run is being abandoned: what they make is not wanted. The leaves
    go first (cc1 before gcc before sh), so that each parent reaps its child and ends by itself;
    whatever is left after a moment is killed too."""
    tree = _descendants(os.getpid())
    parents = set(tree.values())
    _kill(pid for pid in tree if pid not in parents)
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline and _descendants(os.getpid()):
        time.sleep(0.02)
    _kill(_descendants(os.getpid()))


def _kill(pids) -> None:
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


def _descendants(pid: int) -> dict[int, int]:
    """{descendant pid: its parent's pid} of `pid`, from /proc (Linux)."""
    out, todo = {}, [pid]
    while todo:
        parent = todo.pop()
        try:
            tasks = os.listdir(f"/proc/{parent}/task")
        except OSError:  # gone already (or no /proc)
            continue
        for task in tasks:
            try:
                children = [int(c) for c in Path(f"/proc/{parent}/task/{task}/children").read_text().split()]
            except (OSError, ValueError):
                continue
            for child in children:
                if child not in out:
                    out[child] = parent
                    todo.append(child)
    return out


@contextmanager
def held():
    """Run the block whole: an interrupt that arrives during it is raised when it ends."""
    _state.hold += 1  # first: from here on the handler defers (an interrupt before it changed nothing)
    main, mask = threading.current_thread() is threading.main_thread(), None
    try:
        if main:
            try:  # also without catch_signals (the default handler, or SIG_DFL for SIGTERM)
                mask = signal.pthread_sigmask(signal.SIG_BLOCK, set(SIGNALS))
            except (OSError, ValueError):
                mask = None
        yield
    finally:
        _state.hold -= 1
        if mask is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        if main and not _state.hold and _state.deferred is not None:
            name, _state.deferred = _state.deferred, None
            raise Interrupted(name)
