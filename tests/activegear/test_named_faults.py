"""Faults named, not "internal error" (issue 21 item 7): the Python API's wrong arguments are
StudyError with one line; a profile path that is a folder says so; a file where the run's journal
folder goes is refused before anything runs (exit 2, nothing written). A killed pool worker is in
test_parallel.py."""
import pytest

import activegear
from activegear.schema import StudyError
from tests.activegear.test_api import TINY


@pytest.mark.parametrize("source", [[1, 2], None, 3.5, b"kind: simulate"])
def test_load_of_a_wrong_type_is_a_study_error(source):
    with pytest.raises(StudyError, match="load: source: expected a study file's path") as caught:
        activegear.load(source)
    assert len(caught.value.lines) == 1


@pytest.mark.parametrize("study", [TINY, "studies/paper_bump_passive.yaml", None])
def test_run_of_something_not_loaded_is_a_study_error(study):
    with pytest.raises(StudyError, match="run: study: expected a study from activegear.load") as caught:
        activegear.run(study)
    assert len(caught.value.lines) == 1
    if study is not None:
        assert "pass it through activegear.load first" in str(caught.value)


def test_a_profile_path_that_is_a_folder_says_so(tmp_path, cli):
    (tmp_path / "prof.csv").mkdir()
    study = tmp_path / "s.yaml"
    study.write_text("kind: simulate\nrunway: {type: profile, file: prof.csv, speed: 10}\nsimulation: {duration: 0.5}\n")
    code, out, err = cli("validate", study)
    assert code == 2 and err.count("\n") == 1
    assert "runway.file" in err and "is a folder, not a profile file" in err and "not found" not in err


def test_a_file_where_the_journal_goes_is_refused_before_the_run(tmp_path, cli):
    study = tmp_path / "s.yaml"
    study.write_text("kind: simulate\nrunway: {type: bumps, bumps: [{position: 5, length: 2, height: 0.01}]}\n"
                     "simulation: {duration: 0.2}\n")
    (tmp_path / ".out.activegear-journal").write_text("in the way")
    code, out, err = cli("run", study, "--out", tmp_path / "out", "--quiet")
    assert code == 2 and err.count("\n") == 1 and "is in the way" in err and "internal error" not in err
    assert not (tmp_path / "out").exists()
    assert (tmp_path / ".out.activegear-journal").read_text() == "in the way"


def test_a_sweep_metric_missing_from_the_base_case_leaves_no_journal(tmp_path, cli):
    """Issue 21 item 9: this exit-2 case wrote the base case into the journal beside --out first."""
    study = tmp_path / "s.yaml"
    study.write_text("kind: sweep\nbase: {kind: simulate, runway: {type: bumps, bumps: [{position: 5, length: 2, "
                     "height: 0.01}]}, simulation: {duration: 0.5}}\nsweep:\n  axes: [{key: aircraft.overrides.ks2, "
                     "values: [3.0e5, 4.0e5]}]\n  metrics: [rms.no_such_metric]\n")
    code, out, err = cli("run", study, "--out", tmp_path / "out", "--quiet")
    assert code == 2 and "sweep.metrics[0]" in err and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml"]  # no out, no journal, no lock


LONG_CVODES = ("kind: simulate\ngear: {type: pid}\nrunway: {type: random, class: E, speed: 5.0}\n"
               "simulation: {duration: 60.0, integrator: cvodes}\n")


@pytest.mark.slow
def test_ctrl_c_inside_cvodes_is_one_line_and_exit_130(tmp_path):
    """Issue 21 item 5: Ctrl-C inside a CVODES integration printed CasADi's "rhs failed:
    KeyboardInterrupt" and SUNDIALS' "right-hand side routine failed" above `interrupted`."""
    import signal
    import subprocess
    import sys
    import time

    study = tmp_path / "long.yaml"
    study.write_text(LONG_CVODES)
    run = subprocess.Popen([sys.executable, "-m", "activegear.cli", "run", str(study), "--out", str(tmp_path / "out")],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(6.0)  # well inside the 60-s record's integration (≈ 20 s of CVODES here)
    run.send_signal(signal.SIGINT)
    _, err = run.communicate(timeout=120)
    assert run.returncode == 130, err
    lines = err.strip().splitlines()
    assert lines[-1] == "interrupted" and not any("rhs failed" in x or "right-hand side" in x for x in lines), err


@pytest.mark.slow
def test_ctrl_c_inside_cvodes_is_a_keyboard_interrupt_from_python(tmp_path):
    """From Python the same interrupt was a SolverError (CV_RHSFUNC_FAIL): it is a KeyboardInterrupt."""
    import os
    import signal
    import threading

    study = activegear.load({**__import__("yaml").safe_load(LONG_CVODES)})
    timer = threading.Timer(4.0, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            activegear.run(study)
    finally:
        timer.cancel()
