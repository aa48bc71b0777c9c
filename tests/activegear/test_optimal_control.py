"""The `optimal_control` kind: the bound beside passive, PID-ZN and sky-hook on a short bump case
(bound ≤ every controller, all by the same objective on CVODES records; optimization.json and the
outputs every kind writes), and the bad inputs it refuses with the key named."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import activegear
from activegear.kinds import KINDS
from activegear.kinds import optimal_control
from activegear.schema import StudyError

# The lead registers the kind in activegear/kinds/__init__.py; until then the tests add it.
KINDS.setdefault("optimal_control", optimal_control.KIND)
CONTRACT_CHECK = Path(__file__).resolve().parents[3] / "shared" / "tools" / "contract_check.py"


def study(**changes):
    data = {"name": "oc_small", "kind": "optimal_control",
            "runway": {"type": "paper_bumps", "bumps": [{"gear": "left", "height": 0.03, "start": 0.3, "duration": 0.2}]},
            "simulation": {"duration": 2.0, "output_dt": 0.001, "integrator": "cvodes"},
            "controllers": [{"name": "passive", "gear": {"type": "passive"}},
                            {"name": "zn_paper", "gear": {"type": "pid", "gains": "zn_paper"}},
                            {"name": "skyhook", "gear": {"type": "skyhook", "c_sky": {"nose": 7.6e4, "main": 8.4e4},
                                                         "F_max": {"nose": 1.08e4, "main": 2.16e4}}}]}
    data.update(changes)
    return data


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    result = activegear.run(activegear.load(study()))
    out = result.save(tmp_path_factory.mktemp("oc") / "out", figures=False)
    return result, out


def test_the_bound_is_below_every_controller(small_run):
    result, out = small_run
    assert result.exit_code == 0
    opt = json.loads((out / "optimization.json").read_text())
    bound = opt["objective"]["bound"]
    for name in ("passive", "zn_paper", "skyhook"):
        assert bound <= opt["objective"][name], name
    assert opt["bound_not_above"]["holds"]
    assert opt["agreement"]["qp_vs_resimulated_relative"] < 1e-6
    assert not opt["violations"]
    assert set(opt["controller_stability"]) == {"passive", "zn_paper", "skyhook"}
    for name in ("passive", "zn_paper", "skyhook"):
        assert (out / "cases" / name / "timeseries.csv").exists()
    report = (out / "report.md").read_text()
    assert "| bound |" in report
    if CONTRACT_CHECK.exists():
        check = subprocess.run([sys.executable, str(CONTRACT_CHECK), str(out)], capture_output=True, text=True)
        assert check.returncode == 0, check.stdout


def test_the_bound_is_reported_in_a_v_from_the_case_metrics(small_run):
    """optimization.json's comfort_comparison holds each record's own a_v and a_w (its metrics'
    comfort, the bound's too), and the report's headline is the bound's a_v change."""
    result, out = small_run
    opt = json.loads((out / "optimization.json").read_text())
    c = opt["comfort_comparison"]
    assert c == json.loads((out / "metrics.json").read_text())["optimization"]["comfort_comparison"]
    for name in ("passive", "zn_paper", "skyhook", "bound"):
        comfort = json.loads((out / ("" if name == "bound" else f"cases/{name}") / "metrics.json").read_text())["comfort"]
        row = c["cases"][name]
        assert row["a_v_m_s2"] == comfort["total"]["a_v"]
        assert row["a_w_z_m_s2"] == comfort["axes"]["z"]["a_w"]
        assert row["J_mean_square_m2_s4"] == opt["objective"][name]
    assert c["bound_a_v_change_pct"] < 0
    report = (out / "report.md").read_text()
    assert f"the bound is **{abs(c['bound_a_v_change_pct']):.1f} % below `passive`**" in report


@pytest.mark.parametrize("changes, key", [
    ({"bound": {"control_interval": 0.0025}}, "bound.control_interval"),
    ({"bound": {"control_interval": 0.003}}, "bound.control_interval"),  # does not divide 2 s
    ({"bound": {"weights": {"bounce": 0, "pitch": 0, "roll": 0, "strut": 0}}}, "bound.weights"),
    ({"bound": {"weights": {"force": 0}}}, "bound.weights.force"),
    ({"controllers": [{"name": "x", "gear": {"type": "fuzzy"}}]}, "controllers[0].gear.type"),
    ({"controllers": [{"name": "bound", "gear": {"type": "passive"}}]}, "controllers[0].name"),
    ({"simulation": {"duration": 2.0, "output_dt": 0.001, "integrator": "fixed"}}, "simulation.integrator"),
])
def test_bad_input_names_the_key(changes, key):
    data = study()
    for k, v in changes.items():
        data[k] = {**data[k], **v} if isinstance(v, dict) and isinstance(data.get(k), dict) else v
    with pytest.raises(StudyError) as err:
        activegear.load(data)
    assert f": {key}: " in str(err.value), str(err.value)
