"""Compiling ahead on the other core: a forked process that builds, and so compiles into the
persistent cache of compiled code (models.compiled), the RK4 blocks a run will need later, while
the run goes on with what it needs now. When the run reaches one of them it loads it from the cache,
or waits for the compile already under way (models.compiled waits for a live peer compiling the
same entry rather than compiling it twice). Nothing here changes a number: the code compiled is
keyed by its source, whichever process compiles it.

What it must not do: print or report progress (the forked process drops the run's compile listeners;
the run itself announces when it waits for a block compiled here), write anything but cache entries,
or outlive the run (`stop` ends it; a run that ends first, or is interrupted, takes it down).
Where processes cannot be forked (macOS's and Windows' default start method), or with one job,
nothing is compiled ahead.
"""
from __future__ import annotations

import multiprocessing
import os
import signal
from contextlib import contextmanager
from typing import Callable, Iterable


def _build_all(builders: list) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops this process
    from activegear.models import compiled

    compiled.listeners.clear()  # the parent's Progress (a notebook's widgets) is not this process's
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    for build in builders:
        try:
            build()
        except Exception:  # noqa: BLE001 - a failed build here is rebuilt (and reported) by the run itself
            pass


@contextmanager
def compiling_ahead(builders: Iterable[Callable[[], object]], enabled: bool = True):
    """Run each of `builders` (callables that build what a later stage needs) in one forked process
    while the block runs; the process is stopped when the block ends, however it ends."""
    builders = list(builders)
    process = None
    if enabled and builders and "fork" in multiprocessing.get_all_start_methods():
        process = multiprocessing.get_context("fork").Process(target=_build_all, args=(builders,), daemon=True)
        process.start()
    try:
        yield process
    finally:
        if process is not None:
            if process.is_alive():
                process.terminate()
            process.join(timeout=5)
