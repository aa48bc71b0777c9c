"""The sweep's store of finished cases cannot give silent wrong results (issue 21, item 2): every
stored case carries the key it was computed for and the sha256 of its file; a case file copied over
another's, emptied to {} or edited is recomputed, said so (progress line, `store_mismatches` in the
summary), and the rows equal those of an untouched rerun. Before, either gave exit 0 with wrong or
empty rows."""
from __future__ import annotations

import json
import shutil

import pytest

import activegear
from activegear import sweep_cases as S
from activegear.progress import Progress
from activegear.runner import run_study
from tests.activegear.test_sweep import sweep_study, write_study

VALUES = [3.0e5, 4.0e5, 5.0e5]


@pytest.fixture
def finished(tmp_path):
    from activegear.parallel import set_jobs

    set_jobs(1)
    study_file = write_study(tmp_path, sweep_study(values=VALUES))
    out = tmp_path / "out"
    assert run_study(activegear.load(study_file), out, Progress(quiet=True), figures=False) == 0
    yield study_file, out, (out / "sweep.csv").read_text()
    set_jobs(None)


def _case_folders(out):
    return sorted(p for p in (out / "cases").iterdir() if p.is_dir())


def _rerun(study_file, out, monkeypatch):
    counted, lines = [], []
    real = S.evaluate_cases

    def counting(load, base, base_dir, overrides):
        counted.extend(overrides)
        return real(load, base, base_dir, overrides)

    monkeypatch.setattr(S, "evaluate_cases", counting)
    progress = Progress(quiet=True)
    monkeypatch.setattr(progress, "stage", lambda text, *a, **k: lines.append(text))
    assert run_study(activegear.load(study_file), out, progress, figures=False) == 0
    return counted, lines, json.loads((out / "metrics.json").read_text())["sweep"]


@pytest.mark.parametrize("tamper", ["copied_over", "emptied", "edited", "whole_folder_copied", "digest_removed"])
def test_a_tampered_stored_case_is_recomputed_and_said_so(finished, monkeypatch, tamper):
    study_file, out, first = finished
    folders = [p for p in _case_folders(out) if (p / S.METRICS_FILE).exists()]
    a, b = folders[0], folders[1]
    if tamper == "copied_over":
        shutil.copy(a / S.METRICS_FILE, b / S.METRICS_FILE)
    elif tamper == "emptied":
        (b / S.METRICS_FILE).write_text("{}")
    elif tamper == "edited":
        text = (b / S.METRICS_FILE).read_text()
        (b / S.METRICS_FILE).write_text(text.replace('"rms"', '"rms" ', 1))  # same JSON content, other bytes
    elif tamper == "whole_folder_copied":
        shutil.rmtree(b)
        shutil.copytree(a, b)
    else:
        (b / S.DIGEST_FILE).unlink()
    counted, lines, summary = _rerun(study_file, out, monkeypatch)
    assert len(counted) == 1  # that case only, every other reused
    assert summary["store_mismatches"]["count"] >= 1 and b.name in summary["store_mismatches"]["first"][0]
    assert any("did not match their digest and are recomputed" in line for line in lines)
    assert (out / "sweep.csv").read_text() == first  # the same rows as the untouched run


def test_an_untouched_store_is_reused_whole(finished, monkeypatch):
    study_file, out, first = finished
    counted, lines, summary = _rerun(study_file, out, monkeypatch)
    assert counted == [] and summary["store_mismatches"]["count"] == 0
    assert (out / "sweep.csv").read_text() == first
