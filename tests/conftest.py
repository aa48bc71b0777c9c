"""Shared fixtures: the Fokker preset and the 10-s, 1-ms grid of the paper's cases."""
import pytest

from models.parameters import load_parameters
from models.simulation import TimeGrid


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
