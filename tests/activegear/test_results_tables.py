"""Results as tables with units (activegear/results.py, docs/results.md): StudyResult.to_dataframe,
StudyResult.table, CaseResult.to_dataframe/to_xarray, and the units sidecars of the CSV files.

Oracles: the values are those of metrics.json and sweep.csv read back from the saved folder; the RMS
is recomputed from the time series by NumPy; the metric records' to_dict() is what the kind wrote;
the units are CONTRACT.md's (tests/models/test_records.py) and the records'.
"""
from __future__ import annotations

import copy
import csv
import json
import sys

import numpy as np
import pytest

import activegear
from activegear.models import metrics as M
from activegear.models import records as R
from activegear.models import stability as S
from activegear.results import StudyResult, metric_leaves

BASE = {"name": "tables", "kind": "simulate", "gear": {"type": "passive"},
        "runway": {"type": "paper_bumps", "bumps": [{"gear": "nose", "height": 0.04, "start": 0.1, "duration": 0.4}]},
        "simulation": {"duration": 1.5, "output_dt": 0.002, "integrator": "exact"},
        "windows": {"first": [0.0, 0.75], "second": [0.75, 1.5]}}


@pytest.fixture(scope="module")
def simulate():
    return activegear.run(activegear.load(copy.deepcopy(BASE)))


@pytest.fixture(scope="module")
def sweep():
    study = {"name": "tables_sweep", "kind": "sweep", "base": copy.deepcopy(BASE),
             "sweep": {"axes": [{"key": "aircraft.overrides.ks1", "values": [3.0e5, 4.0e5]}],
                       "metrics": ["rms.bounce_acc", "rms.strut", "stability.stroke_used"]}}
    return activegear.run(activegear.load(study))


def test_the_records_to_dict_is_what_the_kind_writes(simulate, tmp_path):
    """models' records rebuilt from the case's own record give, by to_dict(), the metrics.json written."""
    case, metrics = simulate.case, simulate.metrics
    stack = M.RecordStack([case])
    windows = {n: tuple(w) for n, w in BASE["windows"].items()}
    starts = {n: w["settling"]["from_s"] for n, w in metrics["windows"].items()}
    assert {n: w.to_dict() for n, w in M.window_records_stack(stack, windows, starts)[0].items()} == metrics["windows"]
    record = M.record_records_stack(stack)[0].to_dict()
    assert {k: metrics[k] for k in record} == record
    assert list(metrics)[list(metrics).index("rms"):][:len(record)] == list(record)  # same place, same order
    study = activegear.load(copy.deepcopy(BASE))
    gear = study.built["gear"]
    verdict = S.assess_records(gear.system, [gear.parameters], stack, [study.parameters])[0]
    assert isinstance(verdict, R.Verdict) and verdict.to_dict() == metrics["stability"]
    simulate.save(tmp_path / "out", figures=False)
    written = json.loads((tmp_path / "out" / "metrics.json").read_text())
    # records read back from the metrics.json written give it again, key order included
    for cls, key in ((R.ComfortSummary, "comfort"), (R.StaticState, "static"), (R.Verdict, "stability")):
        assert json.dumps(cls.from_dict(written[key]).to_dict()) == json.dumps(written[key]), key
    assert R.RecordMetrics.from_dict(written).rms.bounce_acc == metrics["rms"]["bounce_acc"]
    assert written["stability"] == json.loads(json.dumps(verdict.to_dict()))
    assert written["windows"] == metrics["windows"]


def test_study_dataframe_is_every_number_with_its_unit(simulate):
    frame = simulate.to_dataframe()
    assert list(frame.columns) == ["case", "metric", "value", "unit"]
    leaves = dict(metric_leaves(simulate.metrics))
    assert set(frame["case"]) == {"main"} and dict(zip(frame["metric"], frame["value"])) == leaves
    # every number of the simple run has a known unit (None would be an unknown)
    assert frame["unit"].isna().sum() == 0, frame[frame["unit"].isna()]["metric"].tolist()
    row = frame.set_index("metric").loc["rms.bounce_acc"]
    assert row["unit"] == "m/s²"
    # the RMS recomputed from the time series (the same mean of squares: to the last bits of a sum)
    oracle = float(np.sqrt(np.mean(simulate["bounce_acc"] ** 2)))
    assert abs(row["value"] - oracle) <= 1e-12 * oracle
    assert frame.set_index("metric").loc["peaks.tyre_force_min.left", "unit"] == "N"


def test_case_frames_carry_units_and_the_sidecar_says_the_same(simulate, tmp_path):
    case = simulate.case
    frame = case.to_dataframe()
    assert frame.attrs["units"]["bounce_acc"] == "m/s²" and frame.attrs["units"]["t"] == "s"
    data = case.to_xarray()
    assert data["bounce_acc"].attrs["units"] == "m/s²" and data["t"].attrs["units"] == "s"
    assert data.sizes["t"] == len(case.t) and np.array_equal(data["strut_nose"].values, case["strut_nose"])
    out = simulate.save(tmp_path / "out", figures=False)
    with open(out / "timeseries.csv", newline="") as f:
        header = next(csv.reader(f))
    sidecar = json.loads((out / "timeseries.units.json").read_text())
    assert sidecar["file"] == "timeseries.csv" and list(sidecar["columns"]) == header  # the header stays bare
    assert sidecar["columns"] == {n: frame.attrs["units"][n] for n in header}
    assert all(data[n].attrs.get("units") == u for n, u in sidecar["columns"].items())


def test_the_sidecar_of_a_law_with_its_own_columns(tmp_path):
    """A sky-hook's and a PID's extra columns (docs/study_format.md §7.3) have their units; a column
    the tool does not know is written with null, never guessed."""
    from activegear.formats import write_timeseries
    from activegear.models.simulation import SimulationResult

    t = np.linspace(0.0, 0.01, 3)
    names = ["ug", "bounce", "pitch", "roll", "bounce_acc", "pitch_acc", "roll_acc", "wheel", "strut", "force",
             "attachment_velocity", "force_cmd", "valve", "pid_integral", "mystery"]
    columns = {}
    for n in names:
        if n in ("bounce", "pitch", "roll", "bounce_acc", "pitch_acc", "roll_acc", "mystery"):
            columns[n] = t * 0
        else:
            columns.update({f"{n}_{g}": t * 0 for g in ("nose", "left", "right")})
    write_timeseries(tmp_path / "timeseries.csv", SimulationResult(t, columns))
    units = json.loads((tmp_path / "timeseries.units.json").read_text())["columns"]
    assert units["attachment_velocity_left"] == "m/s" and units["force_cmd_nose"] == "N"
    assert units["valve_right"] == "valve unit" and units["pid_integral_nose"] == "valve unit"
    assert units["mystery"] is None


def test_sweep_table_is_sweep_csv_with_units(sweep, tmp_path):
    table = sweep.table
    out = sweep.save(tmp_path / "sw", figures=False)
    with open(out / "sweep.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(table.columns) == list(rows[0]) and len(table) == len(rows) == 2
    for (_, mine), theirs in zip(table.iterrows(), rows):
        assert float(theirs["rms.bounce_acc"]) == mine["rms.bounce_acc"]  # sweep.csv writes repr: exact
        case = json.loads((out / "cases" / theirs["key"] / "metrics.json").read_text())
        assert mine["rms.strut.left"] == case["rms"]["strut"]["left"]
        assert mine["aircraft.overrides.ks1"] == float(theirs["aircraft.overrides.ks1"])
    units = table.attrs["units"]
    assert units["aircraft.overrides.ks1"] == "N/m" and units["rms.bounce_acc"] == "m/s²"
    assert units["stability.stroke_used.nose"] == "1" and units["stroke_used_max"] == "1"
    assert json.loads((out / "sweep.units.json").read_text())["columns"] == units
    # the tidy table holds the two cases and the base, by key
    frame = sweep.to_dataframe()
    assert set(frame["case"]) == {*table["key"], sweep.context["base_key"]}
    assert frame["unit"].isna().sum() == 0


def test_sensitivity_table_units_per_row():
    metrics = {"sensitivity": {"method": "local", "metrics": ["a_w_z"], "rows": [
        {"metric": "a_w_z", "parameter": "ks_main", "value": 4e5, "metric_value": 0.3, "derivative": 1e-7,
         "elasticity": 0.13, "how": "AD"},
        {"metric": "a_w_z", "parameter": "speed", "value": 55.5, "metric_value": 0.3, "derivative": 1e-3,
         "elasticity": 0.19, "how": "AD"}]}}
    table = StudyResult({"name": "s"}, "sensitivity", 0, metrics, {}, print).table
    assert list(table["parameter_unit"]) == ["N/m", "m/s"] and list(table["metric_unit"]) == ["m/s²", "m/s²"]
    assert list(table["derivative_unit"]) == ["m/s²/(N/m)", "m/s²/(m/s)"]
    assert table.attrs["units"]["elasticity"] == "1"
    assert table.attrs["unit_columns"]["value"] == "parameter_unit"
    assert table.attrs["unit_columns"]["derivative"] == "derivative_unit"


def test_table_of_another_kind_is_one_line_naming_what_to_use(simulate):
    with pytest.raises(ValueError) as info:
        simulate.table
    assert "\n" not in str(info.value) and "sweep and sensitivity" in str(info.value)
    assert "to_dataframe" in str(info.value)


@pytest.mark.parametrize("module, call", [("pandas", lambda r: r.to_dataframe()),
                                          ("pandas", lambda r: r.case.to_dataframe()),
                                          ("pandas", lambda r: r.table),
                                          ("xarray", lambda r: r.case.to_xarray())])
def test_without_the_tables_extra_one_line_names_it(simulate, monkeypatch, module, call):
    monkeypatch.setitem(sys.modules, module, None)  # import pandas / xarray fails
    with pytest.raises(ModuleNotFoundError) as info:
        call(simulate)
    message = str(info.value)
    assert "\n" not in message and "pip install 'activegear[tables]'" in message and module in message


def test_sensitivity_sidecar_names_the_units_of_each_row(tmp_path):
    from activegear import report_sensitivity

    s = {"method": "local", "metrics": ["a_w_z", "strut_travel_rms"], "parameters": ["ks_main", "speed"], "rows": []}
    report_sensitivity.write_units(tmp_path / "sensitivity.csv", s)
    sidecar = json.loads((tmp_path / "sensitivity.units.json").read_text())
    assert sidecar["file"] == "sensitivity.csv"
    assert sidecar["metrics"] == {"a_w_z": "m/s²", "strut_travel_rms": "m"}
    assert sidecar["parameters"] == {"ks_main": "N/m", "speed": "m/s"}
    # every column of sensitivity.csv is either of one unit or has its unit's column named
    columns = report_sensitivity.CSV_COLUMNS["local"]
    assert set(sidecar["columns"]) | set(sidecar["unit_columns"]) == set(columns)
    assert sidecar["columns"]["elasticity"] == "1" and sidecar["unit_columns"]["value"] == "parameter_unit"
    sobol = {"method": "sobol", "metrics": ["a_w_z"], "parameters": ["M"], "rows": []}
    report_sensitivity.write_units(tmp_path / "sensitivity.csv", sobol)
    sidecar = json.loads((tmp_path / "sensitivity.units.json").read_text())
    assert {sidecar["columns"][c] for c in ("S1", "S1_conf", "ST", "ST_conf")} == {"1"}


def test_a_failed_sweep_case_is_a_row_without_metrics_and_no_case_of_the_tidy_table(monkeypatch):
    from activegear.kinds import simulate as simulate_kind
    from activegear.models.errors import DivergenceError

    real = simulate_kind._simulated

    def diverging(study, scenario, gear, progress):
        if study.parameters["ks1"] == 4.0e5:
            raise DivergenceError("the run diverged at t = 0.5 s: bounce became nan (non-finite)", 0.5)
        return real(study, scenario, gear, progress)

    monkeypatch.setattr(simulate_kind, "_simulated", diverging)
    study = {"name": "tables_failed", "kind": "sweep", "base": copy.deepcopy(BASE),
             "sweep": {"axes": [{"key": "aircraft.overrides.ks1", "values": [3.0e5, 4.0e5]}],
                       "metrics": ["rms.bounce_acc"]}}
    result = activegear.run(activegear.load(study))
    table = result.table
    assert list(table["status"]) == ["ok", "failed"] and "diverged" in table["reason"][1]
    assert table["rms.bounce_acc"].isna().tolist() == [False, True] and not table["accepted"][1]
    assert table.attrs["units"]["rms.bounce_acc"] == "m/s²"
    frame = result.to_dataframe()
    assert table["key"][1] not in set(frame["case"]) and table["key"][0] in set(frame["case"])


def test_units_inside_a_sensitivity_and_the_study_changes():
    """Paths whose unit is another entry's: a sensitivity's values by their parameter, its metric
    values by their metric, a study change by its key."""
    metrics = {"sensitivity": {"method": "local", "metrics": ["a_w_z"], "parameters": ["ks_main", "speed"],
                               "values": {"ks_main": 4e5, "speed": 55.5}, "metric_values": {"a_w_z": 0.3},
                               "elasticities": {"a_w_z": {"ks_main": 0.1, "speed": 0.2}},
                               "rows": [{"metric": "a_w_z", "parameter": "speed", "value": 55.5, "metric_value": 0.3,
                                         "derivative": 1e-3, "elasticity": 0.19, "how": "AD"}],
                               "spectral_abscissa": -0.6, "gradient_wall_s": 0.1},
               "study_changes": {"changes": [{"key": "aircraft.overrides.ks2", "reference": 4.08e5, "value": 4e5,
                                              "unit": "N/m"},
                                             {"key": "simulation.duration", "reference": 10.0, "value": 6.0, "unit": ""},
                                             {"key": "gear.gains.nose.kp", "reference": 0.1, "value": 0.2, "unit": ""}],
                                 "overrides": [{"key": "runway.speed", "value": 30.0}]}}
    frame = StudyResult({"name": "s"}, "sensitivity", 0, metrics, {}, print).to_dataframe()
    unit = dict(zip(frame["metric"], frame["unit"]))
    assert unit["sensitivity.values.ks_main"] == "N/m" and unit["sensitivity.values.speed"] == "m/s"
    assert unit["sensitivity.metric_values.a_w_z"] == "m/s²" and unit["sensitivity.elasticities.a_w_z.speed"] == "1"
    assert unit["sensitivity.rows.0.value"] == "m/s" and unit["sensitivity.rows.0.derivative"] == "m/s²/(m/s)"
    assert unit["sensitivity.spectral_abscissa"] == "1/s" and unit["sensitivity.gradient_wall_s"] == "s"
    assert unit["study_changes.changes.0.value"] == "N/m" and unit["study_changes.changes.1.reference"] == "s"
    assert unit["study_changes.overrides.0.value"] == "m/s"
    # a gain's unit depends on the law: not guessed (missing: None, which pandas may hold as NaN)
    assert frame.set_index("metric")["unit"].isna()["study_changes.changes.2.value"]
