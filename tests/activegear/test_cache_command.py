"""`activegear cache info|clear` (docs/study_format.md): one line each, exit 0, on the folder
ACTIVEGEAR_CACHE_DIR names; clear deletes the entries and nothing else."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest


@pytest.fixture
def folder(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("ACTIVEGEAR_CACHE_DIR", str(folder))
    return folder


def test_info_on_a_folder_that_does_not_exist_yet(cli, folder):
    code, out, err = cli("cache", "info")
    assert code == 0 and err == ""
    assert out == f"cache: {folder} (from ACTIVEGEAR_CACHE_DIR): 0 entries, 0 B\n"
    assert not folder.exists()


def test_info_counts_entries_and_clear_removes_them(cli, folder):
    folder.mkdir()
    for name, size in (("a-1-0123456789abcdef.so", 1500), ("b-2-0123456789abcdef.so", 500)):
        (folder / name).write_bytes(b"\0" * size)
    (folder / ".compiling-x1").mkdir()  # an interrupted compile's leftover
    (folder / ".compiling-x1" / "a-1.c").write_text("int x;")
    (folder / "README").write_text("not ours")
    code, out, _ = cli("cache", "info")
    assert code == 0 and out == f"cache: {folder} (from ACTIVEGEAR_CACHE_DIR): 2 entries, 2.0 kB\n"
    code, out, err = cli("cache", "clear")
    assert code == 0 and err == "" and out == f"cache: {folder}: removed 2 entries\n"
    assert os.listdir(folder) == ["README"]
    code, out, _ = cli("cache", "info")
    assert code == 0 and ": 0 entries, 0 B" in out


def test_an_unknown_action_is_invalid_input(capsys, folder):
    from activegear.cli import main

    with pytest.raises(SystemExit) as exit_:
        main(["cache", "purge"])
    out, err = capsys.readouterr()
    assert exit_.value.code == 2 and out == "" and err.startswith("error: argument action: invalid choice")


def test_a_run_without_a_c_compiler_says_so_once_and_still_runs(tmp_path, folder):
    """No compiler on PATH (and CC unset): the fixed path runs interpreted, one progress line says so,
    and nothing is written into the cache."""
    study = tmp_path / "study.yaml"
    study.write_text("kind: simulate\nrunway: {type: bumps, bumps: [{position: 1, length: 5, height: 0.02}]}\n"
                     "simulation: {duration: 0.021, integrator: fixed, jit: true}\n")
    env = {k: v for k, v in os.environ.items() if k != "CC"}
    env["PATH"] = str(tmp_path / "no-compilers-here")
    done = subprocess.run([sys.executable, "-m", "activegear.cli", "run", str(study), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr
    notes = [line for line in done.stderr.splitlines() if "no C compiler found" in line]
    assert len(notes) == 1 and "interpreted" in notes[0]
    assert not folder.exists() or os.listdir(folder) == []
