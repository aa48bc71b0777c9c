"""`activegear run` on the shipped studies: the output folder docs/study_format.md fixes (files, columns,
sampling, metrics keys, resolved study.yaml, report links), --set, the default and reused --out."""
from __future__ import annotations

import csv
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from activegear import __version__
from activegear.cli import main
from activegear.formats import TIMESERIES_COLUMNS

REPO = Path(__file__).resolve().parents[2]
BUMP_STUDY = REPO / "studies" / "paper_bump_passive.yaml"
RANDOM_STUDY = REPO / "studies" / "paper_random_passive.yaml"
# shared/ sits beside the repository (at /work/main, and beside the clone in CI)
CONTRACT_CHECK = Path(__file__).resolve().parents[3] / "shared/tools/contract_check.py"

CONTRACT_COLUMNS = [
    "t", "ug_nose", "ug_left", "ug_right", "bounce", "pitch", "roll", "bounce_acc", "pitch_acc", "roll_acc",
    "wheel_nose", "wheel_left", "wheel_right", "strut_nose", "strut_left", "strut_right",
    "force_nose", "force_left", "force_right",
]
GEARS = {"nose", "left", "right"}


def run(*args) -> int:
    return main(["run", *map(str, args), "--quiet"])


def contract_check(folder: Path) -> None:
    if not CONTRACT_CHECK.is_file():
        pytest.skip(f"contract checker not found at {CONTRACT_CHECK} (shared/ must sit beside the repository)")
    proc = subprocess.run([sys.executable, str(CONTRACT_CHECK), str(folder)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def read_study(folder: Path) -> dict:
    return yaml.safe_load((folder / "study.yaml").read_text())  # plain YAML, as any reader would


def read_metrics(folder: Path) -> dict:
    return json.loads((folder / "metrics.json").read_text())


@pytest.fixture(scope="module")
def bump_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("bump") / "out"
    assert run(BUMP_STUDY, "--out", out) == 0
    return out


@pytest.mark.slow
def test_bump_output_passes_contract_check(bump_run):
    contract_check(bump_run)


@pytest.mark.slow
def test_bump_timeseries_columns_and_sampling(bump_run):
    with open(bump_run / "timeseries.csv", newline="") as f:
        header = next(csv.reader(f))
    assert header[:len(CONTRACT_COLUMNS)] == CONTRACT_COLUMNS
    assert list(TIMESERIES_COLUMNS) == CONTRACT_COLUMNS
    data = np.loadtxt(bump_run / "timeseries.csv", delimiter=",", skiprows=1)
    assert data.shape == (10001, len(header))
    assert np.all(np.isfinite(data))
    np.testing.assert_allclose(data[:, 0], np.arange(10001) * 0.001, rtol=0, atol=1e-9)
    assert data[0, 0] == 0.0 and data[-1, 0] == pytest.approx(10.0, abs=1e-12)
    forces = data[:, header.index("force_nose"):header.index("force_right") + 1]
    assert np.all(forces == 0.0)  # passive gear: no active force


@pytest.mark.slow
def test_bump_metrics_has_contract_keys(bump_run):
    m = read_metrics(bump_run)
    assert m["study"] == "paper_bump_passive" and m["kind"] == "simulate"
    assert set(m["windows"]) == {"nose", "right", "left"}
    for name, span in {"nose": [0.0, 2.6], "right": [2.6, 5.0], "left": [5.0, 10.0]}.items():
        w = m["windows"][name]
        assert w["t"] == span
        for key in ("bounce_acc_p2p", "bounce_p2p", "pitch_acc_p2p", "roll_acc_p2p", "settling_time"):
            assert key in w
        assert set(w["strut_p2p"]) == GEARS
        assert w["bounce_acc_p2p"] > 0 and w["bounce_p2p"] > 0
    for key in ("bounce_acc", "bounce", "pitch_acc", "roll_acc"):
        assert isinstance(m["rms"][key], float)
    assert set(m["rms"]["strut"]) == GEARS
    for key in ("tyre_force_min", "strut_abs_max", "force_abs_max"):
        assert set(m["peaks"][key]) == GEARS
    for key in ("strut_load", "strut_compression", "tyre_deflection"):
        assert set(m["static"][key]) == GEARS
    assert m["modes"] and all({"frequency_hz", "damping_ratio"} <= set(mode) for mode in m["modes"])
    assert m["solver"]["integrator"] == "cvodes" and m["solver"]["wall_s"] >= 0


@pytest.mark.slow
def test_bump_study_yaml_is_resolved(bump_run):
    s = read_study(bump_run)
    assert s["activegear_version"] == __version__
    assert s["name"] == "paper_bump_passive" and s["kind"] == "simulate"
    assert s["aircraft"] == {"preset": "fokker_paper", "overrides": {}}
    assert s["simulation"]["integrator"] == "cvodes"
    assert {"duration", "output_dt", "integrator", "max_step", "jit"} <= set(s["simulation"])
    assert s["settling"] == {"signal": "bounce_acc", "band": 0.02}
    assert {"seeds", "integrator"} <= set(s["variability"])
    assert s["gear"] == {"type": "passive"}
    assert [b["gear"] for b in s["runway"]["bumps"]] == ["nose", "right", "left"]  # the paper's bumps, filled in
    assert s["windows"] == {"nose": [0.0, 2.6], "right": [2.6, 5.0], "left": [5.0, 10.0]}


@pytest.mark.slow
def test_resolved_study_validates_again(bump_run, capsys):
    """The resolved study.yaml is itself a valid study (it can be rerun as it stands)."""
    assert main(["validate", str(bump_run / "study.yaml")]) == 0
    assert capsys.readouterr().out == f"ok: {bump_run / 'study.yaml'} (simulate)\n"


@pytest.mark.slow
def test_bump_report_links_existing_figures(bump_run):
    report = (bump_run / "report.md").read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert links, "report.md shows no figures"
    for link in links:
        assert not Path(link).is_absolute() and link.endswith(".png"), link
        assert (bump_run / link).is_file(), link
    assert {Path(link).name for link in links} == {p.name for p in (bump_run / "figures").glob("*.png")}


@pytest.mark.slow
def test_set_integrator_fixed_is_applied_and_recorded(tmp_path):
    out = tmp_path / "out"
    assert run(BUMP_STUDY, "--out", out, "--set", "simulation.integrator=fixed") == 0
    assert read_study(out)["simulation"]["integrator"] == "fixed"
    assert read_metrics(out)["solver"]["integrator"] == "fixed"
    contract_check(out)


@pytest.mark.slow
def test_set_exponent_float_override_is_applied(tmp_path):
    out = tmp_path / "out"
    assert run(BUMP_STUDY, "--out", out, "--set", "aircraft.overrides.ks2=4.5e5") == 0
    assert read_study(out)["aircraft"]["overrides"] == {"ks2": 450000.0}


@pytest.mark.slow
def test_default_out_is_runs_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    shutil.copy(BUMP_STUDY, tmp_path / "renamed.yaml")  # the study's `name` wins over the file's stem
    assert run("renamed.yaml") == 0
    assert (tmp_path / "runs" / "paper_bump_passive" / "metrics.json").is_file()
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["paper_bump_passive"]


@pytest.mark.slow
def test_default_name_is_file_stem(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    text = BUMP_STUDY.read_text().replace("name: paper_bump_passive\n", "")
    assert "name:" not in text
    (tmp_path / "my_bumps.yaml").write_text(text)
    assert run("my_bumps.yaml") == 0
    out = tmp_path / "runs" / "my_bumps"
    assert read_study(out)["name"] == "my_bumps"
    assert read_metrics(out)["study"] == "my_bumps"


@pytest.mark.slow
def test_existing_out_folder_that_is_not_a_run_is_refused_then_replaced_with_force(tmp_path, capsys):
    """A folder holding the user's own files is not an earlier run: refused (exit 2, untouched);
    with --force it is replaced whole, so no stale file survives beside the new results."""
    out = tmp_path / "out"
    (out / "figures").mkdir(parents=True)
    (out / "figures" / "old.png").write_text("stale")
    (out / "notes.txt").write_text("mine")
    (out / "timeseries.csv").write_text("stale\n")
    assert run(BUMP_STUDY, "--out", out) == 2
    assert "is not empty and is not an earlier run" in capsys.readouterr().err
    assert (out / "notes.txt").read_text() == "mine" and (out / "timeseries.csv").read_text() == "stale\n"
    assert run(BUMP_STUDY, "--out", out, "--force") == 0
    assert not (out / "notes.txt").exists() and not (out / "figures" / "old.png").exists()
    assert (out / "timeseries.csv").read_text().startswith("t,ug_nose,")
    assert read_metrics(out)["study"] == "paper_bump_passive"
    contract_check(out)
    assert run(BUMP_STUDY, "--out", out) == 0  # an earlier run's folder is replaced without --force


@pytest.mark.slow
def test_random_study_with_two_seeds(tmp_path):
    out = tmp_path / "out"
    assert run(RANDOM_STUDY, "--out", out, "--set", "variability.seeds=2") == 0
    contract_check(out)
    m = read_metrics(out)
    assert "windows" not in m  # a random runway has no windows unless the study names some
    assert m["variability"]["seeds"] == [1, 2]
    assert len(m["variability"]["per_seed"]) == 2
    assert read_study(out)["variability"]["seeds"] == 2


@pytest.mark.slow
def test_random_study_full(tmp_path):
    out = tmp_path / "out"
    assert run(RANDOM_STUDY, "--out", out) == 0
    contract_check(out)
    m = read_metrics(out)
    assert m["variability"]["seeds"] == list(range(1, 21))
    assert len(m["variability"]["per_seed"]) == 20
    assert m["reproduction"]["table"].startswith("Table 6")
