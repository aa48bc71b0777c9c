"""Every shipped study runs, exits 0 and writes an output folder that passes the contract checker (the output folder of docs/study_format.md §7)."""
import subprocess
import sys
from pathlib import Path

import pytest

from tests.markdown_tables import check_report

ROOT = Path(__file__).resolve().parents[1]
CHECKER = ROOT.parent / "shared" / "tools" / "contract_check.py"
STUDIES = sorted((ROOT / "studies").glob("*.yaml"))


@pytest.mark.slow
@pytest.mark.parametrize("study", STUDIES, ids=[s.stem for s in STUDIES])
def test_shipped_study_runs_and_meets_the_contract(study, shipped_run):
    code, out = shipped_run(study.stem)
    assert code == 0
    report = (out / "report.md").read_text()
    check_report(report)  # every table of the report parses as the Markdown table it means to be
    for line in report.splitlines():
        if line.startswith("!["):
            assert (out / line.split("](")[1].rstrip(")")).is_file(), line
    if not CHECKER.is_file():
        pytest.skip(f"contract checker not found at {CHECKER}")
    check = subprocess.run([sys.executable, str(CHECKER), str(out)], capture_output=True, text=True)
    assert check.returncode == 0, check.stdout
