"""Exit codes: 1 the study ran but did not succeed (tyre lift-off where contact is required, a run
failure, results that cannot be written), 2 invalid input (here: --out), 130 interrupted."""
import errno

import pytest

from activegear.cli import main
from activegear.models.errors import DivergenceError, SolverError

# a 15-cm bump at 55.5 m/s throws the nose tyre off the ground
LIFT_OFF = ("kind: simulate\nsimulation: {duration: 1.0}\n"
            "runway: {type: bumps, bumps: [{position: 5, length: 1, height: 0.15}]}\n")
TINY = ("kind: simulate\nsimulation: {duration: 0.5}\n"
        "runway: {type: bumps, bumps: [{position: 5, length: 2, height: 0.01}]}\n")


@pytest.mark.slow
def test_lift_off_with_required_contact_exits_1_and_writes_everything(tmp_path, capsys):
    (tmp_path / "s.yaml").write_text(LIFT_OFF)
    out = tmp_path / "out"
    code = main(["run", str(tmp_path / "s.yaml"), "--out", str(out), "--quiet",
                 "--set", "simulation.require_contact=true"])
    assert code == 1
    assert "tyre lift-off" in capsys.readouterr().err  # said even with --quiet
    for name in ("study.yaml", "timeseries.csv", "metrics.json", "report.md"):
        assert (out / name).is_file()


@pytest.mark.slow
def test_lift_off_without_the_requirement_is_a_warning(tmp_path, capsys):
    (tmp_path / "s.yaml").write_text(LIFT_OFF)
    code = main(["run", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "out")])
    assert code == 0
    assert "warning: tyre lift-off on nose" in capsys.readouterr().err


def test_contact_kept_is_success(tmp_path):
    (tmp_path / "s.yaml").write_text(TINY)  # a 1-cm bump: every tyre stays on the ground
    assert main(["run", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "out"), "--quiet",
                 "--set", "simulation.require_contact=true"]) == 0


# --- what each way of failing exits with (issue 8, items 10, 11, 18, 20) ------------------------


def _raising(exc):
    def run_case(*args, **kwargs):
        raise exc

    return run_case


@pytest.mark.parametrize("raised, code, first_line", [
    (DivergenceError("non-finite state (strut_left)", time_s=0.31), 1,
     "error: run failed: non-finite state (strut_left) (at t = 0.31 s); nothing written to "),
    (DivergenceError("bounce exceeded 10 m at t = 0.2 s", time_s=0.2), 1,
     "error: run failed: bounce exceeded 10 m at t = 0.2 s; nothing written to "),
    (SolverError("CVODES: CV_CONV_FAILURE"), 1, "error: run failed: CVODES: CV_CONV_FAILURE; nothing written to "),
    (OSError(errno.ENOSPC, "No space left on device"), 1, "error: cannot write the results ("),
    (KeyboardInterrupt(), 130, "interrupted"),
    (ValueError("a bug"), 1, "error: internal error (ValueError: a bug); rerun with ACTIVEGEAR_DEBUG=1"),
], ids=["divergence", "divergence_with_time", "solver", "disk_full", "interrupt", "bug"])
def test_run_failures_exit_codes_even_quiet(tmp_path, capsys, monkeypatch, raised, code, first_line):
    import activegear.kinds.simulate as simulate

    monkeypatch.delenv("ACTIVEGEAR_DEBUG", raising=False)
    monkeypatch.setattr(simulate, "run_case", _raising(raised))
    (tmp_path / "s.yaml").write_text(TINY)
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "s.yaml"), "--out", str(out), "--quiet"]) == code
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and err.startswith(first_line), err
    assert not out.exists()  # nothing finished-looking
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml"]


@pytest.mark.parametrize("make", [lambda tmp: tmp / "s.yaml", lambda tmp: tmp / "s.yaml" / "out",
                                  lambda tmp: "", lambda tmp: "/dev/null"], ids=["file", "through_a_file", "empty", "dev_null"])
def test_odd_out_is_exit_2_not_internal_error(tmp_path, capsys, make):
    (tmp_path / "s.yaml").write_text(TINY)
    assert main(["run", str(tmp_path / "s.yaml"), "--out", str(make(tmp_path)), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and err.startswith("error: ") and "internal error" not in err
