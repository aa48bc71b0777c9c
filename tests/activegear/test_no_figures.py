"""`--no-figures` / save(figures=False): the same numbers and report text, no figure drawn or linked."""
import json

import activegear
from activegear.cli import main
from tests.markdown_tables import check_report

STUDY = {"kind": "compare", "simulation": {"duration": 1.0},
         "runway": {"type": "bumps", "bumps": [{"position": 5, "length": 2, "height": 0.01}]},
         "cases": [{"name": "passive", "gear": {"type": "passive"}},
                   {"name": "sky", "gear": {"type": "skyhook", "c_sky": 2.0e4}}]}


def test_save_without_figures_keeps_everything_else(tmp_path):
    result = activegear.run(activegear.load(STUDY))
    result.save(tmp_path / "with")
    result.save(tmp_path / "without", figures=False)
    drawn = sorted(p.name for p in (tmp_path / "with" / "figures").iterdir())
    assert drawn and not (tmp_path / "without" / "figures").exists()
    for name in ("metrics.json", "cases/sky/metrics.json", "cases/sky/timeseries.csv", "study.yaml"):
        assert (tmp_path / "with" / name).read_bytes() == (tmp_path / "without" / name).read_bytes(), name
    with_text = (tmp_path / "with" / "report.md").read_text()
    without = (tmp_path / "without" / "report.md").read_text()
    assert "![" in with_text and "![" not in without and "figures/" not in without
    kept = [line for line in with_text.splitlines() if line and not line.startswith("![")]
    assert [line for line in without.splitlines() if line] == kept  # the same text, line for line
    check_report(without)


def test_cli_no_figures(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    simulate = {k: v for k, v in STUDY.items() if k != "cases"} | {"kind": "simulate", "gear": {"type": "passive"}}
    path.write_text(json.dumps(simulate))
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet", "--no-figures"]) == 0
    assert not (tmp_path / "out" / "figures").exists()
    assert "![" not in (tmp_path / "out" / "report.md").read_text()
