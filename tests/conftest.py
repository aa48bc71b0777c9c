"""Shared fixtures: the Fokker preset and the 10-s, 1-ms grid of the paper's cases."""
import atexit
import os
import shutil
import signal
import tempfile

import pytest

# The suite never writes into the user's cache of compiled code (models/compiled.py): a folder of
# its own for the session, set at import so every subprocess a test starts inherits it.
if "ACTIVEGEAR_CACHE_DIR" not in os.environ:
    os.environ["ACTIVEGEAR_CACHE_DIR"] = tempfile.mkdtemp(prefix="activegear-test-cache-")
    atexit.register(shutil.rmtree, os.environ["ACTIVEGEAR_CACHE_DIR"], True)

# The interrupt tests deliver SIGINT as a terminal's Ctrl-C does. A suite started in the background
# by a shell without job control (as CI may be) inherits SIGINT *ignored*; the kernel then discards
# the signal, and every child process inherits the same. Python's own handler here restores what an
# interactive session has, and exec() resets a handled signal to its default in every child.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

from activegear.models.parameters import load_parameters
from activegear.models.simulation import TimeGrid


@pytest.fixture(scope="session")
def fokker():
    return load_parameters()


@pytest.fixture(scope="session")
def grid():
    return TimeGrid(10.0, 0.001)


@pytest.fixture(scope="session")
def shipped_run(tmp_path_factory):
    """shipped_run(stem) -> (exit code, output folder) of `activegear run studies/<stem>.yaml`, run
    once per session: the shipped-studies test and the README-numbers test read the same run."""
    from pathlib import Path

    from activegear.cli import main

    studies = Path(__file__).resolve().parents[1] / "studies"
    done = {}

    def run(stem):
        if stem not in done:
            out = tmp_path_factory.mktemp(f"shipped_{stem}") / "out"
            done[stem] = (main(["run", str(studies / f"{stem}.yaml"), "--out", str(out), "--quiet"]), out)
        return done[stem]

    return run
