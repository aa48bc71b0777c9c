"""StudyResult.save (Python) keeps the CLI's folder rules (issue 21, item 1): one implementation
(activegear.runner.save_result) for both. Each case failed before: save overwrote a user's
study.yaml, wrote into the working folder for '', and left an earlier run's stale files beside
the new ones."""
import os

import pytest

import activegear
from activegear.runner import RUN_MARKER, OutputFolderError
from tests.activegear.test_api import TINY


@pytest.fixture(scope="module")
def tiny():
    return activegear.run(activegear.load(TINY))


def test_a_users_folder_is_refused_and_left_as_it_was(tiny, tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "study.yaml").write_text("my own study\n")
    with pytest.raises(OutputFolderError, match="is not empty and is not an earlier run's folder"):
        tiny.save(mine)
    assert sorted(os.listdir(mine)) == ["study.yaml"] and (mine / "study.yaml").read_text() == "my own study\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]  # no temporary folder, no lock left


def test_force_replaces_a_users_folder_whole(tiny, tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("x")
    out = tiny.save(mine, force=True)
    assert out == mine.resolve() and not (mine / "notes.txt").exists() and (mine / RUN_MARKER).is_file()


@pytest.mark.parametrize("where", ["", "   ", ".", "FILE", "CWD_PARENT"])
def test_empty_working_folder_and_file_targets_are_refused(tiny, tmp_path, monkeypatch, where):
    work = tmp_path / "work"
    work.mkdir()
    (work / "a_file").write_text("keep")
    monkeypatch.chdir(work)
    target = {"FILE": work / "a_file", "CWD_PARENT": tmp_path}.get(where, where)
    with pytest.raises(OutputFolderError):
        tiny.save(target, force=True)
    assert sorted(os.listdir(work)) == ["a_file"] and (work / "a_file").read_text() == "keep"


def test_saving_over_an_earlier_run_leaves_none_of_its_files(tiny, tmp_path):
    out = tmp_path / "run"
    tiny.save(out)
    (out / "stale.csv").write_text("from the earlier run")
    (out / "cases").mkdir()
    tiny.save(out)  # an earlier run's folder (marker inside): replaced without force
    assert not (out / "stale.csv").exists() and not (out / "cases").exists()
    assert (out / RUN_MARKER).is_file() and (out / "metrics.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_the_cli_and_save_write_through_the_same_folder_rules(tiny, tmp_path):
    """The runner writes its temporary folder with write_files and save goes through save_result:
    the same OutputFolder, so the marker and the refusal are the same (the CLI's own cases are in
    test_output_folder.py)."""
    from activegear import runner

    assert "write_files" in runner.run_study.__code__.co_names
    assert "OutputFolder" in runner.save_result.__code__.co_names
