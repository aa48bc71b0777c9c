"""Both cores (issue 10, item 3): independent runs in worker processes give the same numbers as a
serial run, bit for bit; a worker's failure reaches the caller; bad job counts are bad input."""
import os

import numpy as np
import pytest

import activegear
from activegear import parallel
from activegear.cli import main

RANDOM = {"kind": "simulate", "simulation": {"duration": 1.0, "integrator": "fixed"},
          "runway": {"type": "random", "seed": 3}, "variability": {"seeds": 4, "mappings": ["same"]}}


def _square(context, item):
    return context * item * item, os.getpid()


def _fail(context, item):
    if item == 2:
        raise ValueError(f"item {item} failed")
    return item


def _killed(context, item):
    if item == 3:
        import signal

        os.kill(os.getpid(), signal.SIGKILL)  # as the OOM killer or `kill -9` would
    return item


@pytest.fixture(autouse=True)
def default_jobs():
    yield
    parallel.set_jobs(None)


def test_ordered_map_keeps_the_order_and_uses_workers():
    parallel.set_jobs(2)
    ticks = []
    out = parallel.ordered_map(_square, 3, range(6), ticks.append)
    assert [v for v, _ in out] == [3 * i * i for i in range(6)] and sorted(ticks) == list(range(6))
    assert os.getpid() not in {pid for _, pid in out}  # they ran in worker processes
    parallel.set_jobs(1)
    assert {pid for _, pid in parallel.ordered_map(_square, 3, range(3))} == {os.getpid()}


def test_a_failing_task_raises_in_the_caller():
    parallel.set_jobs(2)
    with pytest.raises(ValueError, match="item 2 failed"):
        parallel.ordered_map(_fail, None, range(5))


def test_a_killed_worker_is_a_named_run_failure_not_an_internal_error():
    """Issue 21 item 7: a SIGKILLed pool worker surfaced as BrokenProcessPool ("internal error")."""
    from activegear.models.errors import RunFailure

    parallel.set_jobs(2)
    with pytest.raises(parallel.WorkerLost, match="a worker process ended abruptly") as caught:
        parallel.ordered_map(_killed, None, range(6))
    assert isinstance(caught.value, RunFailure) and "\n" not in str(caught.value)


@pytest.mark.slow  # the seeds twice, serial and on the pool (≈ 8 s)
def test_seed_reruns_in_parallel_are_bit_identical_to_serial():
    study = activegear.load(RANDOM)
    serial = activegear.run(study, jobs=1).metrics["variability"]
    both = activegear.run(study, jobs=2).metrics["variability"]
    for mapping in serial["mappings"]:
        a, b = serial["mappings"][mapping]["per_seed"], both["mappings"][mapping]["per_seed"]
        assert [r["seed"] for r in a] == [r["seed"] for r in b] == [3, 4, 5, 6]
        assert a == b  # every RMS value equal as a float, not just close
    assert serial["summary"] == both["summary"]


def test_default_is_the_cores_or_the_environment(monkeypatch):
    monkeypatch.delenv("ACTIVEGEAR_JOBS", raising=False)
    assert parallel.jobs() == parallel.available_cores() >= 1
    monkeypatch.setenv("ACTIVEGEAR_JOBS", "3")
    assert parallel.jobs() == 3
    parallel.set_jobs(1)
    assert parallel.jobs() == 1


@pytest.mark.parametrize("args, env, message", [
    (["--jobs", "0"], None, "error: --jobs: expected a whole number of jobs ≥ 1, got 0"),
    (["--jobs", "many"], None, "error: --jobs: expected a whole number of jobs ≥ 1, got 'many'"),
    ([], "two", "error: ACTIVEGEAR_JOBS: expected a whole number of jobs ≥ 1, got 'two'"),
], ids=["zero", "not_a_number", "environment"])
def test_bad_job_counts_exit_2_and_write_nothing(tmp_path, capsys, monkeypatch, args, env, message):
    if env is None:
        monkeypatch.delenv("ACTIVEGEAR_JOBS", raising=False)
    else:
        monkeypatch.setenv("ACTIVEGEAR_JOBS", env)
    (tmp_path / "s.yaml").write_text("kind: simulate\n")
    assert main(["run", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "out"), "--quiet", *args]) == 2
    assert capsys.readouterr().err.splitlines() == [message]
    assert not (tmp_path / "out").exists()
