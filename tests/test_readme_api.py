"""The README's Python example runs as written (in a scratch folder, the study path made absolute)."""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_readme_python_example_runs(tmp_path, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    assert len(blocks) == 2  # the API, then the workbench (test below)
    code = blocks[0].replace('"studies/', f'"{ROOT}/studies/')
    monkeypatch.chdir(tmp_path)
    namespace = {}
    exec(compile(code, "README.md", "exec"), namespace)
    result = namespace["result"]
    assert result.exit_code == 0 and result.case.settings["gear"]["type"] == "skyhook"
    assert (tmp_path / "runs" / "skyhook_bumps" / "report.md").is_file()
    assert result["bounce_acc"].shape == result.case.t.shape


@pytest.mark.slow
def test_readme_workbench_example_runs(tmp_path, monkeypatch):
    """The workbench example runs as written and says what its comments say: the passive plant has the
    6 DOF's 12 states; the broken loop is SISO force_in_left -> loop_return_left with a phase margin in
    (0, 180] degrees; the tidy table has a unit for its rows; the xarray carries units."""
    pytest.importorskip("control")
    pytest.importorskip("xarray")
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    code = blocks[1].replace('"studies/', f'"{ROOT}/studies/')
    monkeypatch.chdir(tmp_path)
    namespace = {}
    exec(compile(code, "README.md", "exec"), namespace)
    plant, loop, pm, table, series = (namespace[k] for k in ("plant", "loop", "pm", "table", "series"))
    assert plant.nstates == 12
    assert loop.input_labels == ["force_in_left"] and loop.output_labels == ["loop_return_left"]
    assert 0 < pm <= 180
    assert {"case", "metric", "value", "unit"} <= set(table.columns) and table["unit"].notna().any()
    assert series["bounce_acc"].attrs.get("units") == "m/s²"
    assert list(tmp_path.iterdir()) == []  # the example writes nothing
