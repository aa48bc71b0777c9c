"""The README's Python example runs as written (in a scratch folder, the study path made absolute)."""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_readme_python_example_runs(tmp_path, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    assert len(blocks) == 1
    code = blocks[0].replace('"studies/', f'"{ROOT}/studies/')
    monkeypatch.chdir(tmp_path)
    namespace = {}
    exec(compile(code, "README.md", "exec"), namespace)
    result = namespace["result"]
    assert result.exit_code == 0 and result.case.settings["gear"]["type"] == "skyhook"
    assert (tmp_path / "runs" / "skyhook_bumps" / "report.md").is_file()
    assert result["bounce_acc"].shape == result.case.t.shape
