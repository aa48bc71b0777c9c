"""Every report parses as Markdown with the tables it means to have (tests/markdown_tables.py), and
the random-runway report of an active gear is labelled as what it is."""
from pathlib import Path

import pytest

from activegear.cli import main
from activegear.report import table
from activegear.models.reference import TABLE6
from tests.markdown_tables import check_report, gfm_tables

STUDIES = Path(__file__).resolve().parents[2] / "studies"
FAST = ["--set", "simulation.integrator=fixed", "--set", "simulation.jit=false"]


def test_a_pipe_in_a_header_or_cell_keeps_the_table():
    text = table(["gear", "strut max |s| (m)", "peak |force| (N)"], [["nose", 0.004, "a | b"]])
    (parsed,) = gfm_tables(text)
    assert len(parsed["header"]) == 3 and parsed["rows"] == [["nose", "0.004", "a \\| b"]]
    assert check_report(text) == 1


def test_the_checker_catches_a_broken_table():
    broken = "| gear | strut max |s| (m) |\n|---|---|\n| nose | 0.004 |\n"
    with pytest.raises(AssertionError):
        check_report(broken)


def _run(tmp_path, study, *overrides):
    out = tmp_path / "out"
    assert main(["run", str(study), "--out", str(out), "--quiet", *FAST, *overrides]) in (0, 1)
    return out, (out / "report.md").read_text()


@pytest.mark.slow
def test_simulate_report_parses(tmp_path):
    out, report = _run(tmp_path, STUDIES / "paper_bump_passive.yaml")
    assert check_report(report) >= 6
    assert "strut max \\|s\\| (m)" in report


@pytest.fixture(scope="module")
def pid_on_random(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("pid_random"), STUDIES / "paper_random_passive.yaml", "--set", "gear.type=pid",
                "--set", "variability.seeds=2", "--set", "variability.mappings=[same]")


@pytest.mark.slow
def test_pid_report_on_the_random_runway_parses(pid_on_random):
    out, report = pid_on_random
    assert check_report(report) >= 6
    assert "## Stability" in report


@pytest.mark.slow
def test_active_table6_is_labelled_active_and_has_no_sigma_equivalence(pid_on_random):
    """Item 6: a PID gear's 'Table 6 (active)' section compares with the paper's active column, under
    that name, and does not scale σ as if the saturating loop were linear."""
    out, report = pid_on_random
    section = report.split("## Reproduction of the paper's Table 6 (active)")[1].split("\n## ")[0]
    (rows,) = [t for t in gfm_tables(section) if t["header"][0] == "RMS quantity"]
    assert rows["header"][1] == "paper (active)"
    assert {r[0]: float(r[1]) for r in rows["rows"]}["bounce_acc"] == pytest.approx(TABLE6["active"]["bounce_acc"], rel=1e-3)
    assert "paper (passive)" not in section
    assert "σ matching" not in report and "No σ equivalence for this case" in section
