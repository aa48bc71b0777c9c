"""Compiling ahead (activegear.compile_ahead) and the wait for a peer's compile
(models.compiled._peer_entry): a block another live process is compiling is waited for, not
compiled twice; a dead peer or none is not waited for; the ahead process runs its builders and
never outlives the block."""
from __future__ import annotations

import multiprocessing
import os
import time

import pytest

from activegear.compile_ahead import compiling_ahead
from activegear.models import compiled as C

STEM = "block-0123456789abcdef"


def _sleeper(seconds):
    time.sleep(seconds)


def _peer_folder(folder, pid):
    work = os.path.join(folder, f"{C.TEMP_PREFIX}{pid}-abc")
    os.makedirs(work)
    with open(os.path.join(work, f"{STEM}.c"), "w") as f:
        f.write("/* being compiled */")
    return work


def _entry(folder):
    # written under a name the entry glob does not match, then renamed, as models.compiled does: a
    # half-written `<stem>-x.so` would be read as a damaged entry and removed by the waiting side
    path = os.path.join(folder, f".writing-{STEM}")
    with open(path, "wb") as f:
        f.write(b"library")
    final = os.path.join(folder, f"{STEM}-{C._digest(path)}{C.SUFFIX}")
    os.replace(path, final)
    return final


def test_no_peer_is_not_waited_for(tmp_path):
    start = time.monotonic()
    assert C._peer_entry(str(tmp_path), STEM) is None
    assert time.monotonic() - start < 1.0


def test_a_dead_peer_is_not_waited_for(tmp_path):
    dead = multiprocessing.get_context("fork").Process(target=_sleeper, args=(0,))
    dead.start()
    dead.join()
    _peer_folder(str(tmp_path), dead.pid)
    assert not C._compiling_peers(str(tmp_path), STEM)
    assert C._peer_entry(str(tmp_path), STEM, timeout=5) is None


def test_a_live_peer_is_waited_for_until_its_entry_appears(tmp_path):
    peer = multiprocessing.get_context("fork").Process(target=_sleeper, args=(30,))
    peer.start()
    try:
        _peer_folder(str(tmp_path), peer.pid)
        assert C._compiling_peers(str(tmp_path), STEM)
        assert not C._compiling_peers(str(tmp_path), "another-stem")  # only the same entry is waited for
        writer = multiprocessing.get_context("fork").Process(target=lambda: (time.sleep(0.3), _entry(str(tmp_path))))
        writer.start()
        start = time.monotonic()
        found = C._peer_entry(str(tmp_path), STEM, timeout=20)
        writer.join()
        assert found is not None and os.path.basename(found).startswith(STEM)
        assert time.monotonic() - start < 10  # returned when the entry came, not at the timeout
    finally:
        peer.terminate()
        peer.join()


def _mark(path):
    with open(path, "a") as f:
        f.write(f"{os.getpid()}\n")


def test_the_ahead_process_runs_its_builders_elsewhere_and_is_stopped(tmp_path):
    marks = tmp_path / "marks"
    with compiling_ahead([lambda: _mark(marks), lambda: _mark(marks)]) as process:
        assert process is not None
        process.join(timeout=20)
    lines = marks.read_text().split()
    assert len(lines) == 2 and all(int(pid) != os.getpid() for pid in lines)


def test_a_failing_builder_does_not_stop_the_others_and_a_long_one_is_stopped(tmp_path):
    marks = tmp_path / "marks"

    def fail():
        raise RuntimeError("a build that fails is the run's to report")

    with compiling_ahead([fail, lambda: _mark(marks), lambda: time.sleep(60)]) as process:
        for _ in range(200):
            if marks.exists():
                break
            time.sleep(0.05)
    assert marks.exists()
    assert not process.is_alive()  # the 60-s builder did not outlive the block


@pytest.mark.parametrize("builders, enabled", [([], True), ([lambda: None], False)])
def test_nothing_is_started_without_builders_or_when_disabled(builders, enabled):
    with compiling_ahead(builders, enabled) as process:
        assert process is None


def test_the_main_job_compiles_ahead_its_sweep_bound_and_controllers():
    """kinds.compare.blocks_ahead: one builder per sweep coupling, the bound's re-simulation and each
    controller beside the bound (nothing is built here: only the list is looked at)."""
    from pathlib import Path

    import activegear
    from activegear.kinds.compare import blocks_ahead

    study = activegear.load(Path(__file__).resolve().parents[2] / "studies" / "paper_reproduction.yaml")
    sweep, bound = study.data["servo_gain_sweep"], study.data["optimal_control"]
    expected = len(sweep["couplings"]) + 1 + len(bound["controllers"])
    assert len(blocks_ahead(study)) == expected
    off = activegear.load(Path(__file__).resolve().parents[2] / "studies" / "paper_reproduction.yaml",
                          overrides={"servo_gain_sweep.enabled": False, "optimal_control.enabled": False,
                                     "optimal_control.controllers": []})
    assert blocks_ahead(off) == []


def test_the_main_jobs_builders_build_what_the_run_needs(monkeypatch):
    """kinds.compare.blocks_ahead's builders each call their builder with the gear and scenario they
    were made for. (They once closed over loop variables reassigned later, so the sweep's builders
    called sweep_system with the last bound controller, which has no servo-gain sweep, failed, and —
    failures being silent there — compiled nothing ahead: the cold main job compiled its second PID
    block after the first.)"""
    import activegear
    from activegear.kinds import compare as K

    study = activegear.load("studies/paper_reproduction.yaml")
    calls = []
    monkeypatch.setattr(K, "sweep_system", lambda scenario, gear, coupling, sweep, progress:
                        calls.append(("sweep", scenario.name, gear, coupling)))
    monkeypatch.setattr(K, "build_stage", lambda scenario, gear, progress: calls.append(("stage", scenario.name, gear)))
    import activegear.models.sampled_simulation as SS

    monkeypatch.setattr(SS, "prepare_sampled", lambda *args: calls.append(("forced",)))
    for build in K.blocks_ahead(study):
        build()
    sweep = study.data["servo_gain_sweep"]
    sweep_gear = next(g for name, _, g in study.built["cases"] if name == sweep["case"])
    sweeps = [c for c in calls if c[0] == "sweep"]
    assert [c[3] for c in sweeps] == list(reversed(sweep["couplings"]))
    assert all(c[2] is sweep_gear and c[2].law.servo_gain_sweep is not None for c in sweeps)
    assert all(c[1] == next(sc.name for sc in study.built["scenarios"] if K.sweeps_on(study, sc)) for c in sweeps)
    stages = [c for c in calls if c[0] == "stage"]
    assert [c[2] for c in stages] == [g for _, g in study.built["bound_controllers"]]
    assert ("forced",) in calls
