"""The output folder never mixes two runs (issue 8, items 8, 10, 11, 17, 18, 20): a run writes into a
temporary folder beside --out and replaces --out only when it ends; a failed or interrupted run
leaves --out as it was; a folder that is not an earlier run's is refused (exit 2) unless --force;
odd --out paths are exit 2 with one line. In-process, with a stand-in for the simulate kind's run
(the folder handling does not depend on what the kind writes), and one real run."""
from __future__ import annotations

import dataclasses
import errno
import json
import os
import signal
import time
from pathlib import Path

import pytest

from activegear import output_folder
from activegear.cli import main
from activegear.kinds import KINDS
from activegear.runner import RUN_MARKER, OutputFolder, is_run_folder
from activegear.models.errors import DivergenceError, SolverError

TINY = ("kind: simulate\nsimulation: {duration: 0.5}\n"
        "runway: {type: bumps, bumps: [{position: 5, length: 2, height: 0.01}]}\n")


@pytest.fixture
def study(tmp_path) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    return path


@pytest.fixture
def kind_run(monkeypatch):
    """kind_run(fn): the simulate kind runs fn(study, progress) instead of simulating."""

    def use(fn):
        monkeypatch.setitem(KINDS, "simulate", dataclasses.replace(KINDS["simulate"], run=fn))

    return use


@dataclasses.dataclass
class _Written:
    """A stand-in result: its write_files (what the runner calls on its temporary folder) writes
    `names` (a '/' makes a subfolder) and calls `then(out)`."""

    names: tuple
    exit_code: int
    then: object

    def write_files(self, out, figures=True):
        (out / "study.yaml").write_text("kind: simulate\n")  # as StudyResult.write_files
        for name in self.names:
            (out / name).parent.mkdir(parents=True, exist_ok=True)
            (out / name).write_text(name)
        if self.then is not None:
            self.then(out)


def writes(*names, code=0, then=None):
    """A kind run whose result writes `names`, calls `then(out)`, and has exit code `code`."""

    def run(study, progress):
        return _Written(names, code, then)

    return run


def run_cli(capsys, *args):
    capsys.readouterr()
    code = main(["run", *map(str, args)])
    out, err = capsys.readouterr()
    return code, out, err


def files(folder: Path) -> set:
    return {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()}


def siblings(folder: Path) -> set:
    """Names beside `folder` other than itself and the study file (temporary folders, locks)."""
    return {p.name for p in folder.parent.iterdir()} - {folder.name, "tiny.yaml"}


def earlier_run(tmp_path, capsys, kind_run, study) -> Path:
    out = tmp_path / "out"
    kind_run(writes("timeseries.csv", "figures/old.png"))
    assert run_cli(capsys, study, "--out", out, "--quiet")[0] == 0
    return out


# --- replacing an earlier run ------------------------------------------------------------------

def test_rerun_replaces_the_folder_and_leaves_no_stale_file(tmp_path, capsys, kind_run, study):
    out = earlier_run(tmp_path, capsys, kind_run, study)
    (out / "stale.txt").write_text("from before")
    kind_run(writes("timeseries.csv", "figures/new.png"))
    assert run_cli(capsys, study, "--out", out, "--quiet")[0] == 0
    assert files(out) == {"study.yaml", RUN_MARKER, "timeseries.csv", "figures/new.png"}
    assert siblings(out) == set()  # no temporary folder, old folder or lock file left beside it


def test_finished_run_is_marked_last(tmp_path, capsys, kind_run, study):
    seen = {}
    kind_run(writes("metrics.json", then=lambda out: seen.update(marked=(out / RUN_MARKER).exists())))
    out = tmp_path / "out"
    assert run_cli(capsys, study, "--out", out, "--quiet")[0] == 0
    assert seen == {"marked": False}
    marker = json.loads((out / RUN_MARKER).read_text())
    assert marker["study"] == "tiny" and marker["kind"] == "simulate" and marker["exit_code"] == 0
    assert is_run_folder(out)


def test_run_writes_into_a_temporary_sibling(tmp_path, capsys, kind_run, study):
    where = {}
    kind_run(writes("metrics.json", then=lambda out: where.update(tmp=out)))
    out = tmp_path / "out"
    code, _, err = run_cli(capsys, study, "--out", out)
    assert code == 0
    assert where["tmp"].parent == out.parent and where["tmp"] != out  # same file system: rename is atomic
    assert not where["tmp"].exists()
    assert str(where["tmp"]) not in err and f"wrote {out}" in err  # progress names the final folder


def test_exit_1_run_is_still_put_in_place(tmp_path, capsys, kind_run, study):
    """docs/study_format.md: a run that ends with exit 1 (e.g. tyre lift-off) is written in full."""
    out = earlier_run(tmp_path, capsys, kind_run, study)
    kind_run(writes("metrics.json", code=1))
    assert run_cli(capsys, study, "--out", out, "--quiet")[0] == 1
    assert files(out) == {"study.yaml", RUN_MARKER, "metrics.json"}
    assert json.loads((out / RUN_MARKER).read_text())["exit_code"] == 1


def test_empty_existing_folder_is_used(tmp_path, capsys, kind_run, study):
    out = tmp_path / "out"
    out.mkdir()
    kind_run(writes("metrics.json"))
    assert run_cli(capsys, study, "--out", out, "--quiet")[0] == 0
    assert files(out) == {"study.yaml", RUN_MARKER, "metrics.json"}


def test_total_time_is_the_last_line(tmp_path, capsys, kind_run, study):
    kind_run(writes("metrics.json"))
    code, _, err = run_cli(capsys, study, "--out", tmp_path / "out")
    assert code == 0
    last = err.splitlines()[-1]
    assert last.split("] ", 1)[1].startswith("done in ") and last.endswith(" s")
    assert run_cli(capsys, study, "--out", tmp_path / "out", "--quiet")[2] == ""  # not with --quiet


# --- refusing a folder that is not a run -------------------------------------------------------

def test_non_empty_folder_that_is_not_a_run_is_refused(tmp_path, capsys, kind_run, study):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    kind_run(writes("metrics.json"))
    code, stdout, err = run_cli(capsys, study, "--out", out, "--quiet")
    assert code == 2 and stdout == ""
    assert err.splitlines() == [f"error: {out}: is not empty and is not an earlier run's folder "
                                f"(no {RUN_MARKER}); give another --out, or --force to replace it"]
    assert files(out) == {"notes.txt"} and siblings(out) == set()


def test_user_study_yaml_is_not_a_run(tmp_path, capsys, kind_run):
    """A folder with the user's own study.yaml (even one carrying activegear_version) is not a run."""
    folder = tmp_path / "work"
    folder.mkdir()
    study = folder / "study.yaml"
    text = "# my comments\n" + TINY + "activegear_version: 0.1.0\n"
    study.write_text(text)
    kind_run(writes("metrics.json"))
    out = tmp_path / "other"
    (out / "sub").mkdir(parents=True)
    (out / "study.yaml").write_text(text)
    assert run_cli(capsys, study, "--out", out, "--quiet")[0] == 2
    assert (out / "study.yaml").read_text() == text


def test_out_dot_in_the_users_folder_is_refused(tmp_path, capsys, kind_run, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "study.yaml").write_text("# mine\n" + TINY)
    kind_run(writes("metrics.json"))
    for args in (["--out", "."], ["--out", ".", "--force"], ["--out", str(tmp_path.parent), "--force"]):
        code, _, err = run_cli(capsys, "study.yaml", *args, "--quiet")
        assert code == 2 and len(err.splitlines()) == 1 and "working directory" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study.yaml"]
    assert (tmp_path / "study.yaml").read_text() == "# mine\n" + TINY


def test_force_replaces_a_folder_that_is_not_a_run(tmp_path, capsys, kind_run, study):
    out = tmp_path / "mine"
    (out / "figures").mkdir(parents=True)
    (out / "figures" / "old.png").write_text("x")
    kind_run(writes("metrics.json"))
    assert run_cli(capsys, study, "--out", out, "--quiet", "--force")[0] == 0
    assert files(out) == {"study.yaml", RUN_MARKER, "metrics.json"}


def test_force_never_replaces_the_folder_of_the_study_file(tmp_path, capsys, kind_run, study):
    kind_run(writes("metrics.json"))
    code, _, err = run_cli(capsys, study, "--out", tmp_path, "--quiet", "--force")
    assert code == 2 and "holds the study file" in err
    assert study.read_text() == TINY


def test_rerun_of_the_resolved_study_in_its_own_folder(tmp_path, capsys, kind_run, study):
    """`activegear run runs/x/study.yaml --out runs/x` reruns an earlier run in place."""
    out = earlier_run(tmp_path, capsys, kind_run, study)
    kind_run(writes("metrics.json"))
    assert run_cli(capsys, out / "study.yaml", "--out", out, "--quiet")[0] == 0
    assert files(out) == {"study.yaml", RUN_MARKER, "metrics.json"}


def test_help_documents_force():
    text = runner_help()
    assert "--force" in text and "earlier run" in text and "130" in text


def runner_help() -> str:
    from activegear.cli import build_parser

    sub = build_parser()._subparsers._group_actions[0].choices["run"]
    return sub.format_help()


# --- odd --out ---------------------------------------------------------------------------------

def _dangling(tmp_path):
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "nowhere")
    return link


def _file(tmp_path):
    (tmp_path / "a_file").write_text("x")
    return tmp_path / "a_file"


@pytest.mark.parametrize("make, fragment", [
    (lambda tmp: "", "--out: is empty"),
    (lambda tmp: "   ", "--out: is empty"),
    (_file, "exists and is not a folder"),
    (lambda tmp: _file(tmp) / "sub" / "out", "a_file is not a folder"),
    (lambda tmp: "/dev/null", "/dev/null: exists and is not a folder"),
    (_dangling, "is a dangling symbolic link"),
    (lambda tmp: "/proc/self/activegear-out", "cannot write in /proc/"),
    (lambda tmp: "/proc/nonexistent-activegear/out", "cannot create /proc/nonexistent-activegear"),
    (lambda tmp: "/", "is the root folder"),
    (lambda tmp: tmp / ("x" * 300), "longer than 255 bytes"),
    (lambda tmp: f"{tmp}/a\0b", "holds a NUL character"),
], ids=["empty", "blank", "file", "through_a_file", "dev_null", "dangling_link", "unwritable", "uncreatable",
        "root", "long_name", "nul"])
def test_odd_out_is_one_line_exit_2(tmp_path, capsys, kind_run, study, make, fragment):
    out = make(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    kind_run(writes("metrics.json"))
    code, stdout, err = run_cli(capsys, study, "--out", out, "--quiet")
    assert code == 2, err
    assert stdout == "" and len(err.splitlines()) == 1 and err.startswith("error: ") and fragment in err, err
    assert "internal error" not in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_unwritable_folder_is_exit_2(tmp_path, capsys, kind_run, study):
    parent = tmp_path / "ro"
    parent.mkdir()
    parent.chmod(0o555)
    try:
        kind_run(writes("metrics.json"))
        code, _, err = run_cli(capsys, study, "--out", parent / "out", "--quiet")
        assert code == 2 and "cannot write in" in err and len(err.splitlines()) == 1
    finally:
        parent.chmod(0o755)


def test_symlink_to_an_earlier_run_is_followed(tmp_path, capsys, kind_run, study):
    out = earlier_run(tmp_path, capsys, kind_run, study)
    link = tmp_path / "latest"
    link.symlink_to(out)
    kind_run(writes("new.txt"))
    assert run_cli(capsys, study, "--out", link, "--quiet")[0] == 0
    assert link.is_symlink() and files(out) == {"study.yaml", RUN_MARKER, "new.txt"}


# --- failures and interrupts leave the previous folder untouched -------------------------------

def _raise(exc):
    """A kind whose result raises `exc` half-way through writing its files."""

    def half_written(out):
        (out / "timeseries.csv").write_text("half")
        raise exc

    def run(study, progress):
        return _Written((), 0, half_written)

    return run


@pytest.mark.parametrize("earlier", [False, True], ids=["no_earlier_run", "earlier_run"])
def test_run_failure_is_exit_1_and_leaves_nothing(tmp_path, capsys, kind_run, study, earlier):
    out = earlier_run(tmp_path, capsys, kind_run, study) if earlier else tmp_path / "out"
    before = files(out) if earlier else None
    kind_run(_raise(DivergenceError("state not finite (bounce 3e+12 m)", time_s=1.25)))
    code, stdout, err = run_cli(capsys, study, "--out", out, "--quiet")
    assert code == 1 and stdout == ""
    assert err.splitlines() == [f"error: run failed: state not finite (bounce 3e+12 m) (at t = 1.25 s); "
                                + (f"{out} keeps the earlier run" if earlier else f"nothing written to {out}")]
    assert "internal error" not in err
    if earlier:
        assert files(out) == before and (out / "timeseries.csv").read_text() == "timeseries.csv"
    else:
        assert not out.exists()
    assert siblings(out) == set()


def test_solver_error_from_the_simulator_is_exit_1(tmp_path, capsys, study, monkeypatch):
    """The real simulate kind: a SolverError raised by the simulator is a run failure."""
    import activegear.kinds.simulate as simulate

    def fail(*args, **kwargs):
        raise SolverError("CVODES: the error test failed repeatedly at t = 0.2 s")

    monkeypatch.setattr(simulate, "run_case", fail)
    code, _, err = run_cli(capsys, study, "--out", tmp_path / "out", "--quiet")
    assert code == 1
    assert err.startswith("error: run failed: CVODES: the error test failed repeatedly at t = 0.2 s; nothing written")
    assert not (tmp_path / "out").exists() and siblings(tmp_path / "out") == set()


def test_disk_full_while_writing_is_exit_1_and_leaves_nothing(tmp_path, capsys, study, monkeypatch):
    """ENOSPC in the middle of timeseries.csv (the real simulate kind): no finished-looking folder."""
    import activegear.results as results

    def full(path, result):
        path.write_text("t,ug_nose\n0,0\n")  # a truncated file, then the disk is full
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(results, "write_timeseries", full)
    out = tmp_path / "out"
    code, _, err = run_cli(capsys, study, "--out", out, "--quiet")
    assert code == 1
    assert err.splitlines() == [f"error: cannot write the results ({out / 'timeseries.csv'}): "
                                f"No space left on device; nothing written to {out}"]
    assert not out.exists() and siblings(out) == set()


def test_disk_full_keeps_the_earlier_run(tmp_path, capsys, kind_run, study):
    out = earlier_run(tmp_path, capsys, kind_run, study)

    def full(out_):
        raise OSError(errno.ENOSPC, "No space left on device")

    kind_run(writes("metrics.json", then=full))
    code, _, err = run_cli(capsys, study, "--out", out, "--quiet")
    assert code == 1 and "No space left on device" in err and "keeps the earlier run" in err
    assert files(out) == {"study.yaml", RUN_MARKER, "timeseries.csv", "figures/old.png"}


def test_disk_full_when_putting_in_place_keeps_the_earlier_run(tmp_path, capsys, kind_run, study, monkeypatch):
    out = earlier_run(tmp_path, capsys, kind_run, study)
    real_rename = os.rename

    def rename(src, dst):
        if Path(dst) == out and ".activegear-tmp-" in str(src):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_rename(src, dst)

    monkeypatch.setattr(output_folder.os, "rename", rename)
    kind_run(writes("metrics.json"))
    code, _, err = run_cli(capsys, study, "--out", out, "--quiet")
    assert code == 1 and "cannot put the results in place" in err
    assert files(out) == {"study.yaml", RUN_MARKER, "timeseries.csv", "figures/old.png"}
    assert siblings(out) == set()


@pytest.mark.slow
@pytest.mark.parametrize("how", ["keyboard_interrupt", "sigint", "sigterm", "interrupt_turned_into_an_error"])
def test_interrupt_is_130_and_leaves_the_earlier_run(tmp_path, capsys, kind_run, study, how):
    out = earlier_run(tmp_path, capsys, kind_run, study)
    before = files(out)

    def wait_for_it():  # the signal reaches the main thread's handler through another thread
        for _ in range(1000):
            time.sleep(0.01)
        raise AssertionError("the signal did not interrupt the run")

    def interrupted(out_):
        if how == "keyboard_interrupt":  # as raised from inside CVODES or the JIT compilation
            raise KeyboardInterrupt
        if how == "interrupt_turned_into_an_error":  # a library catching it and raising its own error
            try:
                os.kill(os.getpid(), signal.SIGINT)
                wait_for_it()
            except KeyboardInterrupt:
                raise RuntimeError(".../casadi/core/function.cpp: compilation failed") from None
        os.kill(os.getpid(), signal.SIGINT if how == "sigint" else signal.SIGTERM)
        wait_for_it()

    kind_run(writes("timeseries.csv", "new.txt", then=interrupted))
    handlers = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    code, _, err = run_cli(capsys, study, "--out", out, "--quiet")
    assert code == 130
    assert err == ("interrupted (SIGTERM)\n" if how == "sigterm" else "interrupted\n")
    assert files(out) == before and siblings(out) == set()
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == handlers  # restored


def test_a_real_bug_is_still_an_internal_error(tmp_path, capsys, kind_run, study):
    kind_run(_raise(ZeroDivisionError("division by zero")))
    code, _, err = run_cli(capsys, study, "--out", tmp_path / "out", "--quiet")
    assert code == 1 and "internal error (ZeroDivisionError" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_leftovers_of_a_killed_run_are_removed(tmp_path, capsys, kind_run, study):
    out = earlier_run(tmp_path, capsys, kind_run, study)
    leftover = tmp_path / ".out.activegear-tmp-abcd1234"  # as a SIGKILLed run leaves it
    leftover.mkdir()
    (leftover / "timeseries.csv").write_text("half")
    unrelated = tmp_path / ".out.activegear-tmp-mine"  # not our pattern: kept
    unrelated.mkdir()
    kind_run(writes("metrics.json"))
    assert run_cli(capsys, study, "--out", out, "--quiet")[0] == 0
    assert not leftover.exists() and unrelated.exists()


# --- the lock ----------------------------------------------------------------------------------

def test_second_run_into_a_locked_folder_is_refused(tmp_path, capsys, kind_run, study):
    out = earlier_run(tmp_path, capsys, kind_run, study)
    before = files(out)
    from activegear.loader import load_study

    with OutputFolder(out.resolve(), load_study(study)):  # another run holds the folder
        kind_run(writes("metrics.json"))
        code, _, err = run_cli(capsys, study, "--out", out, "--quiet")
    assert code == 2
    assert err.splitlines() == [f"error: {out}: another activegear run is writing this folder; wait for it to end "
                                "(or give another --out)"]
    assert files(out) == before and siblings(out) == set()


@pytest.mark.slow
def test_real_rerun_leaves_no_stale_file(tmp_path, capsys, study):
    """The real simulate kind, twice into one folder: the second run's files only."""
    out = tmp_path / "out"
    assert run_cli(capsys, study, "--out", out, "--quiet")[0] == 0
    first = files(out)
    assert {"study.yaml", RUN_MARKER, "timeseries.csv", "metrics.json", "report.md"} <= first
    (out / "stale.txt").write_text("x")
    (out / "figures" / "old.png").write_text("x")
    assert run_cli(capsys, study, "--out", out, "--quiet", "--set", "simulation.duration=0.25")[0] == 0
    assert files(out) == first
    assert "duration: 0.25" in (out / "study.yaml").read_text()


def test_the_result_folder_gets_the_usual_permissions(tmp_path, capsys, kind_run, study):
    """The temporary folder is made private by mkdtemp; the result must not stay so (it gets what
    mkdir would give under the user's umask)."""
    import stat

    out = earlier_run(tmp_path, capsys, kind_run, study)
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~umask
