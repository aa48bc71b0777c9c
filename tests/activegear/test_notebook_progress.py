"""Progress in Jupyter (activegear.progress, notebook mode): `activegear.run(study)` in a notebook shows
a tqdm widget by default (tqdm.notebook: the status bar naming the stage under way), and nothing with
`progress=False`. A real kernel executes a small notebook (nbclient, what `jupyter nbconvert --to
notebook --execute` runs) that runs a tiny passive study; its outputs are read back."""
from __future__ import annotations

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

WIDGET = "application/vnd.jupyter.widget-view+json"

SETUP = """\
import activegear
study = activegear.load({"name": "notebook_progress", "kind": "simulate", "gear": {"type": "passive"},
                         "runway": {"type": "bumps", "bumps": [{"position": 5, "length": 2, "height": 0.01}]},
                         "simulation": {"duration": 0.3}})
"""
SHOWN = "shown = activegear.run(study)"
SILENT = "silent = activegear.run(study, progress=False)"
SAME = """\
import numpy as np
assert np.array_equal(shown["bounce_acc"], silent["bounce_acc"])
print("same numbers")
"""


def _outputs(cell) -> tuple[list, str]:
    """(the MIME types of the cell's displays, its stream text)."""
    kinds, text = [], ""
    for output in cell["outputs"]:
        if output["output_type"] in ("display_data", "update_display_data", "execute_result"):
            kinds += list(output["data"])
        elif output["output_type"] == "stream":
            text += output["text"]
    return kinds, text


@pytest.mark.slow
def test_a_notebook_shows_a_tqdm_widget_and_is_silent_with_false(tmp_path):
    notebook = nbformat.v4.new_notebook()
    notebook.cells = [nbformat.v4.new_code_cell(source) for source in (SETUP, SHOWN, SILENT, SAME)]
    nbclient.NotebookClient(notebook, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    shown_kinds, shown_text = _outputs(notebook.cells[1])
    assert WIDGET in shown_kinds, notebook.cells[1]["outputs"]  # a tqdm.notebook widget
    silent_kinds, silent_text = _outputs(notebook.cells[2])
    assert silent_kinds == [] and silent_text == ""
    assert "simulated 0.3 s with exact" in shown_text  # the end lines as on the command line
    assert _outputs(notebook.cells[3])[1] == "same numbers\n"
