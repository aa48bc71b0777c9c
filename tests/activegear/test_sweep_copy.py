"""activegear.sweep_cases.copy_case: a stored case's files linked (or copied byte for byte) (what `write`
uses instead of serialising the metrics again), and refused — so the caller writes the case —
when the source is missing, damaged or names a file that is not a case's."""
from __future__ import annotations

import json

from activegear import sweep_cases as S

OUTCOME = {"status": S.STATUS_OK, "reason": "", "metrics": {"rms": {"bounce_acc": 0.123456789}, "list": [1.0, 2.5]}}


def test_a_copy_is_the_written_case_byte_for_byte_and_reads_back(tmp_path):
    S.write_case(tmp_path / "journal", "k1", OUTCOME)
    assert S.copy_case(tmp_path / "journal" / "k1", tmp_path / "cases", "k1")
    S.write_case(tmp_path / "written", "k1", OUTCOME)
    for name in (S.METRICS_FILE, S.DIGEST_FILE):
        assert (tmp_path / "cases" / "k1" / name).read_bytes() == (tmp_path / "written" / "k1" / name).read_bytes()
    assert S.read_case(tmp_path / "cases", "k1") == S.read_case(tmp_path / "written", "k1")


def test_a_failed_case_is_copied_too(tmp_path):
    failed = {"status": S.STATUS_FAILED, "reason": "diverged at t = 1 s", "metrics": None}
    S.write_case(tmp_path / "journal", "k2", failed)
    assert S.copy_case(tmp_path / "journal" / "k2", tmp_path / "cases", "k2")
    assert S.read_case(tmp_path / "cases", "k2")["reason"] == "diverged at t = 1 s"


def test_no_source_a_missing_one_or_a_foreign_file_name_is_refused(tmp_path):
    assert not S.copy_case(None, tmp_path / "cases", "k")
    assert not S.copy_case(tmp_path / "nowhere", tmp_path / "cases", "k")
    S.write_case(tmp_path / "journal", "k3", OUTCOME)
    digest = tmp_path / "journal" / "k3" / S.DIGEST_FILE
    data = json.loads(digest.read_text())
    digest.write_text(json.dumps({**data, "file": "../../../etc/passwd"}))
    assert not S.copy_case(tmp_path / "journal" / "k3", tmp_path / "cases", "k3")
    digest.write_text("{not json")
    assert not S.copy_case(tmp_path / "journal" / "k3", tmp_path / "cases", "k3")
    assert not (tmp_path / "cases" / "k3").exists()


def test_a_case_is_linked_where_it_can_be_and_survives_its_source(tmp_path):
    import shutil

    S.write_case(tmp_path / "journal", "k4", OUTCOME)
    expected = S.read_case(tmp_path / "journal", "k4")
    assert S.copy_case(tmp_path / "journal" / "k4", tmp_path / "cases", "k4")
    source, target = tmp_path / "journal" / "k4" / S.METRICS_FILE, tmp_path / "cases" / "k4" / S.METRICS_FILE
    assert source.stat().st_ino == target.stat().st_ino  # a hard link: no bytes copied
    shutil.rmtree(tmp_path / "journal")  # the journal is removed once the run is committed
    assert S.read_case(tmp_path / "cases", "k4") == expected


def test_without_hard_links_the_files_are_copied(tmp_path, monkeypatch):
    def no_links(*args, **kwargs):
        raise OSError("hard links not supported")

    S.write_case(tmp_path / "journal", "k5", OUTCOME)
    monkeypatch.setattr(S.os, "link", no_links)
    assert S.copy_case(tmp_path / "journal" / "k5", tmp_path / "cases", "k5")
    source, target = tmp_path / "journal" / "k5" / S.METRICS_FILE, tmp_path / "cases" / "k5" / S.METRICS_FILE
    assert source.stat().st_ino != target.stat().st_ino and source.read_bytes() == target.read_bytes()
    assert S.read_case(tmp_path / "cases", "k5") == S.read_case(tmp_path / "journal", "k5")
