"""Faults in real processes (issue 8, items 11, 17, 20): two runs into one folder, SIGTERM and Ctrl-C
during a run, a closed or full stdout. A stand-in kind run that waits for a signal file makes the
timing deterministic; the slow tests do the same with real simulations."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml

from activegear.runner import RUN_MARKER

REPO = Path(__file__).resolve().parents[2]
TINY = ("kind: simulate\nsimulation: {duration: 0.5}\n"
        "runway: {type: bumps, bumps: [{position: 5, length: 2, height: 0.01}]}\n")

# `python -c WAITING TAG GO OUT STUDY [args]`: the simulate kind's result, as it is saved, writes
# study.yaml and TAG.txt, says it started (GO.started-TAG), then waits for the file GO before it ends.
WAITING = textwrap.dedent("""
    import dataclasses, pathlib, sys, time
    from activegear.cli import main
    from activegear.kinds import KINDS
    tag, go, out, study = sys.argv[1], pathlib.Path(sys.argv[2]), sys.argv[3], sys.argv[4]
    class Waiting:
        exit_code = 0
        def write_files(self, folder, figures=True):
            (folder / "study.yaml").write_text("kind: simulate")
            (folder / f"{tag}.txt").write_text(tag)
            pathlib.Path(f"{go}.started-{tag}").write_text(str(folder))
            while not go.exists():
                time.sleep(0.02)
    def run(study_, progress):
        return Waiting()
    KINDS["simulate"] = dataclasses.replace(KINDS["simulate"], run=run)
    sys.exit(main(["run", study, "--out", out, "--quiet", *sys.argv[5:]]))
""")


def env() -> dict:
    return {k: v for k, v in os.environ.items() if k != "ACTIVEGEAR_DEBUG"}


def start_waiting(tmp_path, tag, out, study, *args, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", WAITING, tag, str(tmp_path / "go"), str(out), str(study), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=env(),
                            **kwargs)


def wait_started(tmp_path, tag, proc, timeout=120.0) -> None:
    flag = tmp_path / f"go.started-{tag}"
    deadline = time.monotonic() + timeout
    while not flag.exists():
        if proc.poll() is not None:
            pytest.fail(f"run {tag} ended early: {proc.communicate()}")
        assert time.monotonic() < deadline, f"run {tag} did not start"
        time.sleep(0.05)


def files(folder: Path) -> set:
    return {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()}


@pytest.fixture
def study(tmp_path) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    return path


@pytest.mark.slow
def test_two_concurrent_runs_never_mix(tmp_path, study):
    """A run into a folder another run is writing is refused (exit 2) at once; the first one's
    files are the folder's, the second one's nowhere."""
    out = tmp_path / "out"
    first = start_waiting(tmp_path, "first", out, study)
    wait_started(tmp_path, "first", first)
    second = start_waiting(tmp_path, "second", out, study)
    _, err = second.communicate(timeout=120)
    assert second.returncode == 2
    assert err == f"error: {out}: another activegear run is writing this folder; wait for it to end " \
                  "(or give another --out)\n"
    (tmp_path / "go").write_text("")
    assert first.wait(timeout=120) == 0
    assert files(out) == {"study.yaml", RUN_MARKER, "first.txt"}
    assert {p.name for p in tmp_path.iterdir()} == {"tiny.yaml", "out", "go", "go.started-first"}


def earlier_run(out: Path) -> None:
    """A finished run's folder, as `run` leaves it."""
    (out / "figures").mkdir(parents=True)
    for name in ("study.yaml", "earlier.txt", "figures/a.png"):
        (out / name).write_text(name)
    (out / RUN_MARKER).write_text(json.dumps({"activegear_version": "0", "study": "tiny", "kind": "simulate",
                                              "exit_code": 0}))


@pytest.mark.parametrize("sig", [signal.SIGTERM, pytest.param(signal.SIGINT, marks=pytest.mark.slow)],
                         ids=["sigterm", "sigint"])
@pytest.mark.slow
def test_signal_during_a_run_is_130_and_leaves_the_earlier_run(tmp_path, study, sig):
    out = tmp_path / "out"
    earlier_run(out)
    proc = start_waiting(tmp_path, "killed", out, study)
    wait_started(tmp_path, "killed", proc)
    temporary = Path((tmp_path / "go.started-killed").read_text())
    assert temporary.is_dir() and temporary.parent == out.parent
    proc.send_signal(sig)
    stdout, err = proc.communicate(timeout=120)
    assert proc.returncode == 130
    assert err == ("interrupted (SIGTERM)\n" if sig == signal.SIGTERM else "interrupted\n")
    assert "Traceback" not in err and stdout == ""
    assert files(out) == {"study.yaml", RUN_MARKER, "earlier.txt", "figures/a.png"}
    assert not temporary.exists()
    assert {p.name for p in tmp_path.iterdir()} == {"tiny.yaml", "out", "go.started-killed"}


def _validate(args, tmp_path, **kwargs):
    return subprocess.run([sys.executable, "-m", "activegear.cli", "validate", *map(str, args)], text=True,
                          cwd=tmp_path, env=env(), timeout=120, **kwargs)


@pytest.mark.slow
def test_closed_stdout_is_no_traceback(tmp_path, study):
    read, write = os.pipe()
    os.close(read)  # the reader has gone (as with `| head -0`): writing gets EPIPE
    try:
        proc = _validate([study, study], tmp_path, stdout=write, stderr=subprocess.PIPE)
    finally:
        os.close(write)
    assert proc.returncode == 1
    assert proc.stderr == ""  # nothing to say to a reader that went away, and no traceback


def test_full_stdout_is_one_line_exit_1(tmp_path, study):
    with open("/dev/full", "w") as full:
        proc = _validate([study], tmp_path, stdout=full, stderr=subprocess.PIPE)
    assert proc.returncode == 1
    assert proc.stderr == "error: cannot write to standard output (No space left on device)\n"


@pytest.mark.slow
def test_full_stderr_does_not_stop_a_run(tmp_path, study):
    """Progress to a full stderr is dropped; the run still ends and is in place."""
    out = tmp_path / "out"
    (tmp_path / "go").write_text("")
    script = WAITING.replace('"--quiet", ', "")
    with open("/dev/full", "w") as full:
        proc = subprocess.run([sys.executable, "-c", script, "t", str(tmp_path / "go"), str(out), str(study)],
                              stdout=subprocess.PIPE, stderr=full, text=True, cwd=tmp_path, env=env(), timeout=120)
    assert proc.returncode == 0
    assert files(out) == {"study.yaml", RUN_MARKER, "t.txt"}


# --- the same with real simulations ------------------------------------------------------------

@pytest.mark.slow
def test_two_real_concurrent_runs_never_mix(tmp_path, study):
    out = tmp_path / "out"
    procs = [subprocess.Popen([sys.executable, "-m", "activegear.cli", "run", str(study), "--out", str(out), "--quiet",
                               "--set", f"simulation.duration={d}"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, cwd=tmp_path, env=env()) for d in (0.5, 0.25)]
    results = [(p.wait(timeout=300), p.communicate()[1]) for p in procs]
    codes = sorted(code for code, _ in results)
    assert codes in ([0, 0], [0, 2]), results
    for code, err in results:
        assert code == 0 or "another activegear run is writing this folder" in err
    assert json.loads((out / RUN_MARKER).read_text())["exit_code"] == 0
    duration = yaml.safe_load((out / "study.yaml").read_text())["simulation"]["duration"]
    assert duration in (0.5, 0.25)
    n_rows = len((out / "timeseries.csv").read_text().splitlines()) - 1
    assert n_rows == round(duration / 0.001) + 1  # the timeseries of the run whose study.yaml is there
    assert {p.name for p in tmp_path.iterdir()} == {"tiny.yaml", "out"}


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["sigterm", "sigint"])
def test_signal_during_a_real_run(tmp_path, sig):
    """A real, long run (20 seeds of a random runway) stopped mid-way: exit 130, no folder. SIGINT
    goes to the whole process group, as Ctrl-C does (a compiler or solver child gets it too)."""
    study = tmp_path / "long.yaml"
    study.write_text("kind: simulate\nrunway: {type: random}\nsimulation: {duration: 10}\n"
                     "variability: {seeds: 40, integrator: cvodes}\n")
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "activegear.cli", "run", str(study), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=env(),
                            start_new_session=True)
    line = proc.stderr.readline()  # the first stage: the study is valid and the run has started
    assert "study long (simulate)" in line, line
    time.sleep(1.0)
    assert proc.poll() is None, "the run ended before it could be interrupted"
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "internal error" not in err
    assert err.splitlines()[-1] == ("interrupted (SIGTERM)" if sig == signal.SIGTERM else "interrupted")
    assert not out.exists()
    assert {p.name for p in tmp_path.iterdir()} == {"long.yaml"}


def _compiler_running(pid: int) -> bool:
    from activegear.interrupts import _descendants

    names = []
    for child in _descendants(pid):
        try:
            names.append(Path(f"/proc/{child}/comm").read_text().strip())
        except OSError:
            pass
    return any(name in ("cc1", "gcc", "cc", "clang") for name in names)


@pytest.mark.slow
@pytest.mark.parametrize("how", ["group_sigint", "sigint", "sigterm"])
def test_interrupt_during_the_jit_compilation(tmp_path, tmp_path_factory, how):
    """An interrupt while the compiler runs: still exit 130 at once, no folder, no compiler left
    running. The run gets an empty cache of compiled code of its own, so that it compiles."""
    from activegear.models.simulation import compiler_available

    if not compiler_available():
        pytest.skip("no C compiler")
    study = tmp_path / "jit.yaml"
    study.write_text("kind: simulate\nsimulation: {duration: 0.5, integrator: fixed, jit: true}\ngear: {type: pid}\n"
                     "runway: {type: bumps, bumps: [{position: 5, length: 2, height: 0.01}]}\n")
    out = tmp_path / "out"
    cache = tmp_path_factory.mktemp("empty_cache")
    proc = subprocess.Popen([sys.executable, "-m", "activegear.cli", "run", str(study), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                            env={**env(), "ACTIVEGEAR_CACHE_DIR": str(cache)}, start_new_session=True)
    deadline = time.monotonic() + 120
    while not _compiler_running(proc.pid):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"the run did not compile into an empty cache: {proc.communicate()}")
        time.sleep(0.02)
    {"group_sigint": lambda: os.killpg(proc.pid, signal.SIGINT), "sigint": lambda: proc.send_signal(signal.SIGINT),
     "sigterm": lambda: proc.send_signal(signal.SIGTERM)}[how]()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "internal error" not in err and "Traceback" not in err
    assert err.splitlines()[-1] == ("interrupted (SIGTERM)" if how == "sigterm" else "interrupted")
    assert not out.exists() and {p.name for p in tmp_path.iterdir()} == {"jit.yaml"}
