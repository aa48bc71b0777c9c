"""Dask faults end a sweep, never hang it (issue 21, item 4): a malformed sweep.address is refused at
validation (exit 2); a scheduler that cannot be reached is exit 1 within the connect timeout; with an
external scheduler whose only worker is killed mid-run, the sweep ends (exit 1) once no worker has
been alive for sweep.worker_timeout, keeps its finished cases, and a rerun with a worker resumes to
the rows of an uninterrupted run."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

pytest.importorskip("distributed")

from activegear import sweep_cases as S  # noqa: E402

BIN = Path(sys.executable).parent


@pytest.mark.parametrize("address, ok", [("tcp://127.0.0.1:8786", True), ("127.0.0.1:8786", True),
                                         ("tls://sched.example.org:8786", True), ("tcp://[::1]:8786", True),
                                         ("http://127.0.0.1:8786", False), ("127.0.0.1", False),
                                         ("tcp://127.0.0.1:99999", False), ("tcp://a b:1", False), ("", False)])
def test_the_address_form_is_checked(address, ok):
    assert S.dask_address_ok(address) is ok


def _study(tmp_path, n=6, **sweep):
    data = {"name": "dk", "kind": "sweep",
            "base": {"kind": "simulate", "runway": {"type": "bumps", "bumps": [{"position": 5, "length": 2,
                                                                                "height": 0.01}]},
                     "simulation": {"duration": 2.0, "integrator": "cvodes"}},
            "sweep": {"axes": [{"key": "aircraft.overrides.ks2", "linspace": [3.0e5, 5.0e5, n]}],
                      "metrics": ["rms.bounce_acc"], "chunk": 1, **sweep}}
    path = tmp_path / "dk.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_a_malformed_address_is_exit_2_at_validation(tmp_path, cli):
    code, out, err = cli("validate", _study(tmp_path, executor="dask", address="http://nowhere"))
    assert code == 2 and "sweep.address" in err and "is not a scheduler address" in err and err.count("\n") == 1


@pytest.mark.slow
def test_an_unreachable_scheduler_is_exit_1_within_the_connect_timeout(tmp_path, cli):
    began = time.perf_counter()
    code, out, err = cli("run", _study(tmp_path, executor="dask", address="tcp://127.0.0.1:9"), "--out",
                         tmp_path / "out", "--quiet")
    assert code == 1 and "cannot reach the Dask scheduler" in err and "internal error" not in err
    assert time.perf_counter() - began < 10 * S.CONNECT_TIMEOUT_S  # it ended: no wait without end


def _scheduler(tmp_path):
    file = tmp_path / "scheduler.json"
    proc = subprocess.Popen([str(BIN / "dask"), "scheduler", "--port", "0", "--no-dashboard", "--scheduler-file",
                             str(file)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(300):
        if file.exists() and file.stat().st_size:
            return proc, json.loads(file.read_text())["address"]
        time.sleep(0.1)
    proc.kill()
    pytest.skip("the Dask scheduler did not start")


def _worker(address):
    return subprocess.Popen([str(BIN / "dask"), "worker", address, "--no-nanny", "--nthreads", "1", "--no-dashboard"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


@pytest.mark.slow
def test_killing_the_only_worker_ends_the_sweep_and_a_rerun_resumes(tmp_path):
    scheduler, address = _scheduler(tmp_path)
    worker = _worker(address)
    try:
        study = _study(tmp_path, executor="dask", address=address, worker_timeout=5.0)
        out = tmp_path / "out"
        run = subprocess.Popen([sys.executable, "-m", "activegear.cli", "run", str(study), "--out", str(out), "--quiet"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        journal = tmp_path / ".out.activegear-journal"
        deadline = time.time() + 300
        while time.time() < deadline and len(list(journal.glob("*/digest.json"))) < 3:  # base + 2 cases
            time.sleep(0.05)
        worker.send_signal(signal.SIGKILL)
        killed = time.perf_counter()
        _, err = run.communicate(timeout=120)
        assert run.returncode == 1, err
        assert "no Dask worker alive" in err and "rerun to resume" in err and "Traceback" not in err
        assert time.perf_counter() - killed < 5.0 + 60  # ended after the stated timeout, not never
        kept = len(list(journal.glob("*/digest.json")))
        assert kept >= 3 and not out.exists()
        worker = _worker(address)
        done = subprocess.run([sys.executable, "-m", "activegear.cli", "run", str(study), "--out", str(out), "--quiet"],
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        summary = json.loads((out / "metrics.json").read_text())["sweep"]
        assert summary["reused"] >= 2 and summary["reused"] + summary["computed"] == 6
        local = tmp_path / "local"
        data = yaml.safe_load(study.read_text())
        for key in ("executor", "address", "worker_timeout"):
            data["sweep"].pop(key)
        (tmp_path / "local.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
        ref = subprocess.run([sys.executable, "-m", "activegear.cli", "run", str(tmp_path / "local.yaml"), "--out",
                              str(local), "--quiet"], capture_output=True, text=True, timeout=300)
        assert ref.returncode == 0, ref.stderr
        assert (out / "sweep.csv").read_text() == (local / "sweep.csv").read_text()
    finally:
        for proc in (worker, scheduler):
            if proc.poll() is None:
                proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=30)


@pytest.mark.slow
def test_ctrl_c_on_a_local_cluster_sweep_is_one_line_and_exit_130(tmp_path):
    """Issue 21 item 5: Ctrl-C during a LocalCluster sweep printed 12–24 KeyError tracebacks from
    multiprocessing's resource tracker under `interrupted`."""
    # 60 cases, interrupted once 2 are done: the sweep is still running when the signal arrives on
    # however fast a machine (with 8 the last cases could finish first: exit 0, not an interrupt)
    study = _study(tmp_path, n=60, executor="dask", workers=2)
    run = subprocess.Popen([sys.executable, "-m", "activegear.cli", "run", str(study), "--out", str(tmp_path / "out")],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    journal = tmp_path / ".out.activegear-journal"
    deadline = time.time() + 300
    while time.time() < deadline and len(list(journal.glob("*/digest.json"))) < 2:  # the cluster is working
        time.sleep(0.05)
    run.send_signal(signal.SIGINT)
    _, err = run.communicate(timeout=120)
    assert run.returncode == 130
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "interrupted", err


def test_the_filter_drops_only_distributeds_failed_cancel_record():
    import logging

    flt = S._SyncCancelFilter()
    record = logging.LogRecord("tornado.application", logging.ERROR, __file__, 1, "Exception in callback %r",
                               ("functools.partial(<function sync.<locals>.cancel at 0x7f>)",), None)
    other = logging.LogRecord("tornado.application", logging.ERROR, __file__, 1, "Exception in callback %r",
                              ("functools.partial(<function something_else at 0x7f>)",), None)
    assert flt.filter(record) is False and flt.filter(other) is True
