"""The `sweep` kind (issue 13): a one-axis sweep equals separate simulate runs of its cases; the
process pool and the Dask executor give the same rows as one process; the Functions are built once,
not per case; an interrupted sweep rerun into the same --out computes only the missing cases, and a
changed base study reuses none; failed cases are rows with their reason; bad input is exit 2
naming the key, nothing written."""
from __future__ import annotations

import copy
import csv
import json

import numpy as np
import pytest
import yaml

import activegear
from activegear import sweep_cases as S
from activegear.cli import main
from activegear.kinds import simulate
from activegear.models.errors import DivergenceError
from activegear.parallel import set_jobs
from activegear.progress import Progress
from activegear.runner import run_study

BASE = {"name": "base", "kind": "simulate", "gear": {"type": "passive"}, "runway": {"type": "paper_bumps", "bumps": [
    {"gear": "nose", "height": 0.04, "start": 0.2, "duration": 0.8},
    {"gear": "right", "height": 0.06, "start": 1.2, "duration": 0.8}]},
        "simulation": {"duration": 3.0, "output_dt": 0.001, "integrator": "auto"}}
KS = [3.0e5, 4.08e5, 5.5e5]
METRICS = ["rms.bounce_acc", "rms.pitch_acc", "comfort.total.a_v", "stability.stroke_used", "peaks.tyre_force_min"]


def sweep_study(values=KS, base=BASE, metrics=METRICS, **sweep):
    return {"name": "sw", "kind": "sweep", "base": copy.deepcopy(base),
            "sweep": {"axes": [{"key": "aircraft.overrides.ks2", "values": list(values)}],
                      "tie": [["aircraft.overrides.ks2", "aircraft.overrides.ks3"]], "metrics": metrics, **sweep}}


@pytest.fixture
def one_job():
    set_jobs(1)
    yield
    set_jobs(None)


def leaves(metrics: dict, paths) -> dict:
    out = {}
    for path in paths:
        out.update(S.flatten(path, S.metric_value(metrics, path)))
    return out


def test_one_axis_sweep_equals_separate_simulate_runs(one_job):
    result = activegear.run(activegear.load(sweep_study()))
    assert result.exit_code == 0 and result.metrics["sweep"]["ok"] == len(KS)
    rows = result.context["rows"]
    for row, ks in zip(rows, KS):
        alone = activegear.run(activegear.load(BASE, overrides={"aircraft.overrides.ks2": ks,
                                                               "aircraft.overrides.ks3": ks}))
        expected = leaves(alone.metrics, METRICS)
        assert row["aircraft.overrides.ks2"] == ks
        for name, value in expected.items():
            assert row[name] == pytest.approx(value, rel=1e-12, abs=0), name
        assert result.context["outcomes"][row["key"]]["metrics"]["rms"] == alone.metrics["rms"]
    # the cases differ: the stiffness reached the simulation
    assert len({r["rms.bounce_acc"] for r in rows}) == len(KS)
    base = activegear.run(activegear.load(BASE))
    assert result.metrics["rms"] == base.metrics["rms"]  # the top level is the base study's own point


def test_process_pool_gives_the_same_rows_as_one_process():
    set_jobs(1)
    try:
        serial = activegear.run(activegear.load(sweep_study(chunk=1))).context["rows"]
        set_jobs(2)
        pooled = activegear.run(activegear.load(sweep_study(chunk=1))).context["rows"]
    finally:
        set_jobs(None)
    assert pooled == serial


def test_functions_are_built_once_not_per_case(one_job):
    from activegear.models import simulation

    activegear.run(activegear.load(sweep_study(values=[3.5e5, 4.5e5])))
    before = simulation._builds()
    result = activegear.run(activegear.load(sweep_study(values=[3.1e5, 3.6e5, 4.1e5, 4.6e5, 5.1e5])))
    assert result.metrics["sweep"]["computed"] == 5
    assert simulation._builds() == before


@pytest.mark.slow
def test_dask_executor_equals_local(one_job):
    pytest.importorskip("distributed")
    local = activegear.run(activegear.load(sweep_study(values=KS[:2]))).context["rows"]
    dask = activegear.run(activegear.load(sweep_study(values=KS[:2], executor="dask", workers=2, chunk=1)))
    assert dask.metrics["sweep"]["execution"]["executor"] == "dask"
    assert dask.metrics["sweep"]["execution"]["workers"] == 2
    # Bitwise: the same code per case. dask's workers run with OPENBLAS_NUM_THREADS=1 (distributed's
    # nanny pre-spawn-environ), this process with OpenBLAS's default: identical only while no BLAS
    # reduction in a row is long enough to be threaded (checked: 1 and 2 threads give the same rows).
    assert dask.context["rows"] == local


def write_study(tmp_path, data, name="sweep.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_interrupted_sweep_reruns_only_the_missing_cases(tmp_path, one_job, monkeypatch):
    values = [3.0e5, 3.5e5, 4.0e5, 4.5e5, 5.0e5]
    study_file = write_study(tmp_path, sweep_study(values=values))
    out = tmp_path / "out"
    real = S.evaluate_cases
    calls = []

    def interrupted(load, base, base_dir, overrides):
        calls.append(overrides)
        # the base point, then the first chunk (cases 0 and 1: one job, chunks of two) finish; the
        # second chunk is interrupted
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(load, base, base_dir, overrides)

    monkeypatch.setattr(S, "evaluate_cases", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_study(activegear.load(study_file), out, Progress(quiet=True), figures=False)
    assert not out.exists()  # nothing half-written at --out ...
    journal = tmp_path / ".out.activegear-journal"
    assert len(list(journal.glob("*/metrics.json"))) == 3  # ... but the finished cases are kept

    counted = []

    def counting(load, base, base_dir, overrides):
        counted.extend(overrides)
        return real(load, base, base_dir, overrides)

    monkeypatch.setattr(S, "evaluate_cases", counting)
    assert run_study(activegear.load(study_file), out, Progress(quiet=True), figures=False) == 0
    assert [o["aircraft.overrides.ks2"] for o in counted] == values[2:]
    assert not journal.exists()  # committed: the cases are in out/cases now
    summary = json.loads((out / "metrics.json").read_text())["sweep"]
    assert (summary["reused"], summary["computed"], summary["base_reused"]) == (2, 3, True)

    # a finished run into the same --out computes nothing again, and gives the same rows
    first = (out / "sweep.csv").read_text()
    counted.clear()
    assert run_study(activegear.load(study_file), out, Progress(quiet=True), figures=False) == 0
    assert counted == [] and (out / "sweep.csv").read_text() == first

    # a changed base study invalidates every case: nothing is reused, nothing mixed
    changed = sweep_study(values=values)
    changed["base"]["simulation"]["duration"] = 2.0
    write_study(tmp_path, changed)
    assert run_study(activegear.load(study_file), out, Progress(quiet=True), figures=False) == 0
    assert len(counted) == len(values) + 1
    rows = list(csv.DictReader(open(out / "sweep.csv")))
    assert len(rows) == len(values) and len(list((out / "cases").iterdir())) == len(values) + 1


def test_a_failed_case_is_a_row_with_its_reason(one_job, monkeypatch):
    real = simulate._simulated  # the simulation step of a run, batched or not

    def diverging(study, scenario, gear, progress):
        if study.parameters["ks2"] == KS[2]:
            raise DivergenceError("the run diverged at t = 0.5 s: bounce became nan (non-finite)", 0.5)
        return real(study, scenario, gear, progress)

    monkeypatch.setattr(simulate, "_simulated", diverging)
    result = activegear.run(activegear.load(sweep_study()))
    rows = result.context["rows"]
    assert [r["status"] for r in rows] == ["ok", "ok", "failed"]
    assert "diverged" in rows[2]["reason"] and rows[2]["rms.bounce_acc"] is None
    assert result.exit_code == 0 and result.metrics["sweep"]["failed"] == 1


@pytest.mark.slow  # draws the figures
def test_saved_sweep_folder(tmp_path, one_job):
    data = sweep_study(values=[3.5e5, 4.5e5])
    data["sweep"]["axes"].append({"key": "aircraft.overrides.cs2", "linspace": [4e5, 8e5, 2]})
    data["sweep"]["tie"].append(["aircraft.overrides.cs2", "aircraft.overrides.cs3"])
    result = activegear.run(activegear.load(data))
    out = result.save(tmp_path / "out")
    rows = list(csv.DictReader(open(out / "sweep.csv")))
    assert len(rows) == 4 and rows[0]["status"] == "ok"
    assert [float(r["aircraft.overrides.cs2"]) for r in rows] == [4e5, 8e5, 4e5, 8e5]
    assert float(rows[0]["comfort.total.a_v"]) == result.context["rows"][0]["comfort.total.a_v"]
    for name in ("contour.png", "pareto.png", "line_aircraft_overrides_ks2.png"):
        assert (out / "figures" / name).is_file(), name
    assert "Pareto front" in (out / "report.md").read_text()
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["kind"] == "sweep" and metrics["sweep"]["cases"] == 4
    assert len(list((out / "cases").glob("*/metrics.json"))) == 5  # the cases and the base point


def test_sampled_designs_are_seeded_and_sized():
    pytest.importorskip("SALib")
    data = sweep_study()
    data["sweep"]["design"] = "latin"
    data["sweep"]["n"] = 6
    data["sweep"]["axes"] = [{"key": "aircraft.overrides.ks2", "bounds": [3e5, 6e5]},
                             {"key": "aircraft.overrides.cs2", "bounds": [3e5, 9e5]}]
    cases = activegear.load(data).built["sweep"]["cases"]
    again = activegear.load(data).built["sweep"]["cases"]
    assert len(cases) == 6 and cases == again
    ks = sorted(c["parameters"]["aircraft.overrides.ks2"] for c in cases)
    assert all(3e5 <= v <= 6e5 for v in ks)
    # Latin hypercube: one sample in each of the n equal strata of every axis
    assert sorted(int((v - 3e5) / 5e4) for v in ks) == list(range(6))
    data["sweep"]["design"], data["sweep"]["n"] = "sobol", 4
    assert len(activegear.load(data).built["sweep"]["cases"]) == 4 * (2 + 2)


BAD = {
    "unknown_key": ({"axes": [{"key": "aircraft.overrides.kss2", "values": [1e5]}], "tie": []},
                    "sweep.axes[0]", "aircraft.overrides.kss2: unknown parameter"),
    "unknown_section_key": ({"axes": [{"key": "runway.sped", "values": [10.0]}], "tie": []},
                            "sweep.axes[0]", "runway.sped: unknown key"),
    "empty_values": ({"axes": [{"key": "aircraft.overrides.ks2", "values": []}]},
                     "sweep.axes[0].values", "aircraft.overrides.ks2: empty"),
    "empty_linspace": ({"axes": [{"key": "aircraft.overrides.ks2", "linspace": [3e5, 5e5, 0]}]},
                       "sweep.axes[0].linspace", "empty range"),
    "lower_above_upper": ({"axes": [{"key": "aircraft.overrides.ks2", "linspace": [5e5, 3e5, 3]}]},
                          "sweep.axes[0].linspace", "lower 500000 > upper 300000"),
    "bounds_lower_above_upper": ({"design": "latin", "n": 4,
                                  "axes": [{"key": "aircraft.overrides.ks2", "bounds": [5e5, 3e5]}]},
                                 "sweep.axes[0].bounds", "lower 500000 > upper 300000"),
    "negative_stiffness": ({"axes": [{"key": "aircraft.overrides.ks2", "values": [4e5, -1e5]}]},
                           "sweep.axes[0]", "aircraft.overrides.ks2: stiffness must be > 0 N/m, got -100000.0"),
    "tied_negative_stiffness": ({"axes": [{"key": "aircraft.overrides.ks2", "values": [-1e5]}]},
                                "sweep.axes[0]", "aircraft.overrides.ks3: stiffness must be > 0"),
    "too_many_cases": ({"axes": [{"key": "aircraft.overrides.ks2", "linspace": [3e5, 5e5, 30]}], "max_cases": 20},
                       "sweep.max_cases", "30 cases, more than max_cases 20; confirm with --set sweep.max_cases=30"),
    "unknown_metric": ({"metrics": ["rsm.bounce_acc"]}, "sweep.metrics[0]", "not a path into a case's metrics.json"),
    "no_values_form": ({"axes": [{"key": "aircraft.overrides.ks2"}]}, "sweep.axes[0]", "give exactly one of"),
}


@pytest.mark.parametrize("name", BAD)
def test_bad_sweep_input_is_exit_2_naming_the_key(name, tmp_path, capsys):
    change, key, fragment = BAD[name]
    data = sweep_study()
    data["sweep"].update(change)
    path = write_study(tmp_path, data)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert any(line.startswith(f"error: {path}: {key}: ") and fragment in line for line in lines), lines
    assert not out.exists()


def test_max_cases_is_confirmed_with_set(tmp_path, capsys):
    data = sweep_study()
    data["sweep"].update({"axes": [{"key": "aircraft.overrides.ks2", "linspace": [3e5, 5e5, 30]}], "max_cases": 20})
    path = write_study(tmp_path, data)
    assert main(["validate", str(path), "--set", "sweep.max_cases=30"]) == 0
    assert "ok:" in capsys.readouterr().out


def test_keys_of_the_sweep_file_that_belong_in_the_base(tmp_path, capsys):
    data = sweep_study()
    data["runway"] = {"type": "random"}
    path = write_study(tmp_path, data)
    assert main(["validate", str(path)]) == 2
    assert "runway: belongs in the base study" in capsys.readouterr().err


def test_case_keys_follow_the_resolved_study():
    a = activegear.load(sweep_study()).built["sweep"]
    b = activegear.load(sweep_study(values=[KS[1], KS[0]])).built["sweep"]
    assert a["cases"][0]["key"] == b["cases"][1]["key"] and a["base_key"] == b["base_key"]
    changed = copy.deepcopy(BASE)
    changed["simulation"]["output_dt"] = 0.002
    c = activegear.load(sweep_study(base=changed)).built["sweep"]
    assert not {x["key"] for x in a["cases"]} & {x["key"] for x in c["cases"]}
    assert np.unique([x["key"] for x in a["cases"]]).size == len(KS)


@pytest.mark.parametrize("gear", [{"type": "passive"},
                                  pytest.param({"type": "pid"}, marks=pytest.mark.slow)],  # compiles the PID block
                         ids=["exact", "fixed"])
def test_batched_map_equals_a_loop_of_simulate(gear):
    """activegear.models.batch_simulation: one mapped Function (2 threads) over the cases' parameter vectors gives
    the records that a loop of run_case (simulate) gives, case by case."""
    from activegear.scenario import initial_state, run_case
    from activegear.models.batch_simulation import simulate_batch

    study = activegear.load({**BASE, "gear": gear})
    scenario, model = study.scenario(), study.built["gear"]
    system = model.system
    vectors = np.array([system.parameter_vector(model.parameters, ks2=k, ks3=k, cs2=c)
                        for k, c in ((3e5, 5e5), (4.08e5, 6.25e5), (6e5, 8e5))])
    models = [type(model)(system, p, model.description, model.linear, model.sampled) for p in vectors]
    x0 = np.array([initial_state(m, scenario.runway) for m in models])
    records = simulate_batch(system, model.signal(scenario.runway), vectors, scenario.grid, "auto", x0, threads=2)
    for record, m in zip(records, models):
        alone = run_case(scenario, m)
        assert alone.solver["integrator"] == ("exact" if gear["type"] == "passive" else "fixed")
        for j, name in enumerate(system.output_names):
            scale = max(np.max(np.abs(alone[name])), 1e-300)
            assert np.max(np.abs(record[j] - alone[name])) <= 1e-12 * scale, name
    assert not np.allclose(records[0][system.output_names.index("bounce")],
                           records[2][system.output_names.index("bounce")])


def test_sampled_design_runs_and_draws_its_scatter_matrix(tmp_path, one_job):
    pytest.importorskip("SALib")
    data = sweep_study()
    data["sweep"].update({"design": "latin", "n": 3, "seed": 4, "tie": [],
                          "axes": [{"key": "aircraft.overrides.ks2", "bounds": [3e5, 6e5]},
                                   {"key": "aircraft.overrides.cs2", "bounds": [3e5, 9e5]}]})
    result = activegear.run(activegear.load(data))
    out = result.save(tmp_path / "out")
    assert (out / "figures" / "scatter_matrix.png").is_file() and (out / "figures" / "pareto.png").is_file()
    rows = list(csv.DictReader(open(out / "sweep.csv")))
    assert len(rows) == 3 and all(r["status"] == "ok" for r in rows)
    assert all(3e5 <= float(r["aircraft.overrides.ks2"]) <= 6e5 for r in rows)
