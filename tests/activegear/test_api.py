"""The Python API (issue 9, item 1): `activegear.load` / `activegear.run` in memory, results as
plain data (pickle, ==, a process pool), and `result.save` writing the same files with the same
numbers as `activegear run` for every shipped study."""
from __future__ import annotations

import concurrent.futures
import csv
import json
import multiprocessing
import pickle
import re
from pathlib import Path

import numpy as np
import pytest

import activegear
from activegear.results import CaseResult, StudyResult
from activegear import sweep_cases as S
from activegear.runner import RUN_MARKER

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted(p.stem for p in (ROOT / "studies").glob("*.yaml"))
TINY = {"kind": "simulate", "simulation": {"duration": 0.5},
        "runway": {"type": "bumps", "bumps": [{"position": 5, "length": 2, "height": 0.01}]}}
# wall-clock records, the only numbers two runs may differ in: a key named so or ending so
# (law_wall_s, setup_wall_s, solve_ms, cases_per_s, …)
TIMING_KEYS = ("wall_s", "build_s", "solve_ms", "call_ms", "per_s")
# records of the process's history, not of the result: whether the bound's QP found its solver
# already built (optimize.bound.conic_solver) depends on what ran before it in the process
HISTORY_KEYS = ("solver_reused",)


def is_timing(key: str) -> bool:
    return key in TIMING_KEYS + HISTORY_KEYS or key.endswith(tuple(f"_{k}" for k in TIMING_KEYS))
RTOL = 1e-12


def same_numbers(a, b, where="", rtol=RTOL) -> list[str]:
    """Where plain data a and b differ beyond rtol (timing keys skipped): empty when they agree."""
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return [f"{where}: keys {sorted(set(a) ^ set(b))}"]
        return [d for k in a if not is_timing(k) for d in same_numbers(a[k], b[k], f"{where}.{k}", rtol)]
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b):
            return [f"{where}: lengths {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in same_numbers(x, y, f"{where}[{i}]", rtol)]
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        ok = np.shape(a) == np.shape(b) and np.allclose(a, b, rtol=rtol, atol=0, equal_nan=True)
        return [] if ok else [f"{where}: arrays differ"]
    if isinstance(a, float) and isinstance(b, (int, float)) and not isinstance(b, bool):
        return [] if (a == b or abs(a - b) <= rtol * max(abs(a), abs(b))) else [f"{where}: {a!r} != {b!r}"]
    return [] if a == b else [f"{where}: {a!r} != {b!r}"]


def read_csv(path: Path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def _float(cell: str):
    try:
        return float(cell)
    except ValueError:
        return None


def same_cells(header: list, a: list, b: list, rtol: float = RTOL) -> bool:
    """Two CSV bodies agree: numbers to rtol (a timing column skipped), any other cell (a sweep's
    status or reason) as text."""
    if len(a) != len(b):
        return False
    for row_a, row_b in zip(a, b):
        if len(row_a) != len(row_b):
            return False
        for name, x, y in zip(header, row_a, row_b):
            fx, fy = _float(x), _float(y)
            if is_timing(name):
                continue
            if fx is not None and fy is not None:
                if not (fx == fy or (np.isfinite(fx) and abs(fx - fy) <= rtol * abs(fy))):
                    return False
            elif x != y:
                return False
    return True


NUMBER = re.compile(r"[-+−]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")
# report.md lines that quote a wall-clock time (the run's, a sweep's, an NLP start's)
TIMING_LINE = re.compile(r"wall|integrator `|path, \d|\(total|s\)\.$")


def compare_folders(api: Path, cli: Path) -> list[str]:
    """Differences between two output folders: the same files (the run marker, with its time, aside), JSON
    and CSV numbers to RTOL, study.yaml identical, report.md identical but for wall-clock times."""
    names = {str(p.relative_to(api)) for p in api.rglob("*") if p.is_file()} - {RUN_MARKER}
    cli_names = {str(p.relative_to(cli)) for p in cli.rglob("*") if p.is_file()} - {RUN_MARKER}
    problems = [f"files only in one folder: {sorted(names ^ cli_names)}"] if names != cli_names else []
    for name in sorted(names & cli_names):
        a, b = api / name, cli / name
        if Path(name).name == S.DIGEST_FILE:
            # a sweep case's checksum of its own metrics.json, whose wall times differ between two runs:
            # each is checked against its own folder's file, the files themselves compared above/below
            for folder in (api, cli):
                if S.read_case(folder / Path(name).parent.parent, Path(name).parent.name) is None:
                    problems.append(f"{folder / name}: does not match its case file")
            continue
        if name.endswith(".json"):
            problems += same_numbers(json.loads(a.read_text()), json.loads(b.read_text()), name)
        elif name.endswith(".csv"):
            (ha, da), (hb, db) = read_csv(a), read_csv(b)
            if ha != hb or not same_cells(ha, da, db):
                problems.append(f"{name}: numbers differ")
        elif name.endswith((".yaml", ".md")):
            la, lb = a.read_text().splitlines(), b.read_text().splitlines()
            if len(la) != len(lb):
                problems.append(f"{name}: {len(la)} lines != {len(lb)}")
                continue
            header = ""
            for x, y in zip(la, lb):
                if x.startswith("|") and not header:
                    header = x  # a table's header: its rows quote wall times when it has a wall column
                elif not x.startswith("|"):
                    header = ""
                timing = TIMING_LINE.search(x) or (x.startswith("|") and "wall" in header)
                if x != y and not (name.endswith(".md") and timing and NUMBER.sub("#", x) == NUMBER.sub("#", y)):
                    problems.append(f"{name}: {x!r} != {y!r}")
    return problems


@pytest.mark.slow
@pytest.mark.parametrize("stem", SHIPPED)
def test_api_and_cli_write_the_same_files(stem, shipped_run, tmp_path):
    code, cli_out = shipped_run(stem)
    result = activegear.run(activegear.load(ROOT / "studies" / f"{stem}.yaml"))
    assert result.exit_code == code
    result.save(tmp_path / "api")
    assert compare_folders(tmp_path / "api", cli_out) == []


@pytest.mark.slow  # ≈ 5 s on 2 cores: the fast tier stays under 5 min
def test_comparison_notices_a_changed_number(tmp_path):
    """The folder comparison above is not vacuous: one number in the last digit it keeps fails it."""
    result = activegear.run(activegear.load(TINY))
    result.save(tmp_path / "a")
    result.metrics["rms"]["bounce_acc"] *= 1 + 1e-9
    result.save(tmp_path / "b")
    problems = compare_folders(tmp_path / "a", tmp_path / "b")
    assert len(problems) == 1 and problems[0].startswith("metrics.json.rms.bounce_acc: "), problems


@pytest.fixture(scope="module")
def tiny():
    return activegear.run(activegear.load(TINY))


def test_run_is_in_memory_and_columns_are_named(tiny, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert isinstance(tiny, StudyResult) and tiny.kind == "simulate" and tiny.exit_code == 0
    assert list(tmp_path.iterdir()) == []  # nothing written by load or run
    case = tiny.case
    assert isinstance(case, CaseResult) and case.names[0] == "t"
    assert tiny["bounce_acc"] is case["bounce_acc"] and case["t"] is case.t
    assert case["bounce_acc"].shape == case.t.shape == (501,)
    assert np.sqrt(np.mean(case["bounce_acc"] ** 2)) == pytest.approx(tiny.metrics["rms"]["bounce_acc"], rel=1e-12)
    assert case.settings["gear"]["type"] == "passive" and case.settings["simulation"]["duration"] == 0.5
    assert case.solver["integrator"] == "exact"  # the default `auto` on a passive (linear) gear
    with pytest.raises(KeyError, match="no column 'nope'"):
        case["nope"]


def test_result_survives_pickle_unchanged(tiny):
    back = pickle.loads(pickle.dumps(tiny))
    assert back == tiny and back is not tiny
    assert back.case == tiny.case
    back.case.columns["bounce_acc"] = back.case.columns["bounce_acc"] + 1e-15
    assert back != tiny  # equality looks at the numbers


def test_compare_result_has_one_case_per_folder(tmp_path):
    study = activegear.load({**TINY, "kind": "compare",
                             "cases": [{"name": "passive", "gear": {"type": "passive"}},
                                       {"name": "sky", "gear": {"type": "skyhook", "c_sky": 2.0e4}}]})
    result = activegear.run(study)
    assert set(result.cases) == {"passive", "sky"}
    assert result.cases["sky"].folder == "cases/sky" and result.cases["sky"].settings["case"] == "sky"
    with pytest.raises(KeyError, match="pick one of result.cases"):
        result["bounce_acc"]
    assert pickle.loads(pickle.dumps(result)) == result
    result.save(tmp_path / "out")
    assert (tmp_path / "out" / "cases" / "sky" / "timeseries.csv").is_file()


def _run_in_worker(source):
    return activegear.run(activegear.load(source))


@pytest.mark.slow  # ≈ 5 s on 2 cores: the fast tier stays under 5 min
def test_a_process_pool_returns_the_same_numbers(tiny):
    with concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        remote = pool.submit(_run_in_worker, TINY).result()
    assert remote.case.columns.keys() == tiny.case.columns.keys()
    assert all(np.array_equal(remote[c], tiny[c]) for c in tiny.case.columns)
    assert same_numbers(remote.metrics, tiny.metrics, rtol=0) == []


def test_load_takes_overrides_and_a_dictionary(tmp_path):
    study = activegear.load(ROOT / "studies" / "paper_bump_passive.yaml",
                            overrides={"simulation.duration": 2.0, "windows": {"nose": [0.0, 2.0]}, "runway.bumps": [
                                {"gear": "nose", "height": 0.01, "start": 0.5, "duration": 0.1}]})
    assert study.data["simulation"]["duration"] == 2.0 and len(study.data["runway"]["bumps"]) == 1
    assert activegear.load(TINY).name == "study"
    with pytest.raises(activegear.StudyError) as error:
        activegear.load({**TINY, "simulation": {"duration": -1}})
    assert len(error.value.lines) == 1 and error.value.lines[0].startswith("<dict>: simulation.duration: ")
    with pytest.raises(activegear.StudyError, match="overrides: expected a mapping"):
        activegear.load(TINY, overrides=["simulation.duration=1"])


def test_to_dataframe_needs_pandas_or_says_so(tiny):
    try:
        import pandas  # noqa: F401
    except ModuleNotFoundError:
        with pytest.raises(ModuleNotFoundError, match="pip install pandas"):
            tiny.case.to_dataframe()
    else:
        frame = tiny.case.to_dataframe()
        assert list(frame.columns) == list(tiny.case.columns) and frame.index.name == "t"


def _run_study(study):
    return activegear.run(study)


@pytest.mark.slow
def test_a_loaded_study_travels_to_a_worker_too():
    """A Study (resolved data, built gear models with their CasADi Functions) pickles, so a worker
    can be sent the study itself rather than its source."""
    study = activegear.load({**TINY, "gear": {"type": "skyhook", "c_sky": 2.0e4}})
    here = activegear.run(study)
    with concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        there = pool.submit(_run_study, study).result()
    assert all(np.array_equal(there[c], here[c]) for c in here.case.columns)
    assert same_numbers(there.metrics, here.metrics, rtol=0) == []
