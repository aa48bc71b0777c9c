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


@pytest.mark.slow  # runs interpreted, without the cache (≈ 6 s)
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


@pytest.mark.parametrize("action", ["info", "clear"])
def test_a_file_where_the_folder_goes_is_exit_1(cli, folder, action):
    """Issue 21 item 8: glob sees no entries in a file, and `cache` said 0 entries, exit 0."""
    folder.write_text("a file")
    code, out, err = cli("cache", action)
    assert code == 1 and out == ""
    assert err.startswith(f"error: cache {action}: not a folder: {folder}") and err.count("\n") == 1
    assert folder.read_text() == "a file"


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any folder")
@pytest.mark.parametrize("action", ["info", "clear"])
def test_an_unreadable_folder_is_exit_1(cli, folder, action):
    folder.mkdir()
    (folder / "a-1-0123456789abcdef.so").write_bytes(b"\0")
    folder.chmod(0o000)
    try:
        code, out, err = cli("cache", action)
    finally:
        folder.chmod(0o755)
    assert code == 1 and out == "" and err.startswith(f"error: cache {action}: ") and err.count("\n") == 1
    assert os.listdir(folder) == ["a-1-0123456789abcdef.so"]


def test_a_killed_compiles_folder_is_removed_by_the_next_compile(folder):
    """A compile killed outright leaves its private folder; the next compile into the cache removes
    it (its process is gone), and never one of a live process."""
    import casadi as ca

    from activegear.models import compiled as C

    if C.find_compiler() is None:
        pytest.skip("no C compiler")
    folder.mkdir()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead_pid = int(dead.stdout)  # a process that has ended
    (folder / f"{C.TEMP_PREFIX}{dead_pid}-abcd1234").mkdir()
    live = folder / f"{C.TEMP_PREFIX}{os.getppid()}-efgh5678"  # our parent is alive
    live.mkdir()
    x = ca.SX.sym("x")
    C.compiled(ca.Function(f"stale_probe_{os.getpid()}", [x], [2 * x]))
    left = sorted(p.name for p in folder.iterdir() if p.name.startswith(C.TEMP_PREFIX))
    assert left == [live.name]


@pytest.mark.slow  # runs interpreted, without the cache (≈ 6 s)
def test_progress_never_says_loaded_from_the_cache_when_compiling_failed(tmp_path):
    """Issue 21 item 8: a cache folder that cannot be used (here a file) made the stage say "compiled
    (loaded from the cache)" and then "compiling … failed". The stage now says what happened."""
    from activegear.models.compiled import find_compiler

    if find_compiler() is None:
        pytest.skip("no C compiler")
    blocked = tmp_path / "cache-is-a-file"
    blocked.write_text("x")
    study = tmp_path / "study.yaml"
    study.write_text("kind: simulate\nrunway: {type: bumps, bumps: [{position: 1, length: 5, height: 0.02}]}\n"
                     "simulation: {duration: 0.021, integrator: fixed, jit: true}\n")
    env = {**os.environ, "ACTIVEGEAR_CACHE_DIR": str(blocked)}
    done = subprocess.run([sys.executable, "-m", "activegear.cli", "run", str(study), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, env=env, timeout=600)
    text = done.stdout + done.stderr
    assert done.returncode == 0, text
    assert "loaded from the cache" not in text and "built (not compiled: compiling failed" in text, text
    assert blocked.read_text() == "x"
