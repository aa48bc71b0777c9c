"""The CLI and activegear.run hold BLAS to one thread for the call only (parallel.one_blas_thread):
a caller in its own process keeps its threads afterwards."""
from threadpoolctl import threadpool_info, threadpool_limits

from activegear import cli


def _threads() -> list:
    return sorted(p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas")


def test_cli_restores_the_callers_blas_threads(tmp_path):
    with threadpool_limits(2, user_api="blas"):
        code = cli.main(["validate", "studies/paper_bump_passive.yaml"])
        assert code == 0
        study = tmp_path / "s.yaml"
        study.write_text("kind: simulate\nrunway: {type: paper_bumps, bumps: [{gear: nose, height: 0.01, start: 0.2, duration: 0.1}]}\ngear: {type: passive}\nsimulation: {duration: 1.0}\n")
        assert cli.main(["run", str(study), "--out", str(tmp_path / "out"), "--no-figures", "--quiet"]) == 0
        # every BLAS pool loaded by then (the run may load SciPy's own) has the caller's 2 threads
        assert set(_threads()) == {2}


def test_run_restores_the_callers_blas_threads():
    import activegear

    study = activegear.load({"kind": "simulate", "gear": {"type": "passive"}, "simulation": {"duration": 1.0},
                             "runway": {"type": "paper_bumps",
                                        "bumps": [{"gear": "nose", "height": 0.01, "start": 0.2, "duration": 0.1}]}})
    with threadpool_limits(2, user_api="blas"):
        assert activegear.run(study).exit_code == 0
        assert set(_threads()) == {2}


def test_a_limit_already_held_is_not_set_again(monkeypatch):
    """Inside one limit, loading a study (which holds one too) does not look the libraries up again
    (threadpoolctl's scan cost ≈ 2.7 ms a case in a sweep worker)."""
    from activegear import parallel
    from activegear.loader import load_study

    calls = []
    real = parallel._limit
    monkeypatch.setattr(parallel, "_limit", lambda: calls.append(1) or real())
    with parallel.one_blas_thread():
        for _ in range(3):
            load_study({"kind": "simulate", "simulation": {"duration": 1.0},
                        "runway": {"type": "paper_bumps",
                                   "bumps": [{"gear": "nose", "height": 0.01, "start": 0.2, "duration": 0.1}]}})
        assert set(_threads()) == {1}
    assert len(calls) == 1
