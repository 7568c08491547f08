"""docs/tutorial.ipynb runs from top to bottom in a real Jupyter kernel, so it never goes stale."""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOK = Path(__file__).resolve().parent.parent / "docs" / "tutorial.ipynb"


def test_tutorial_is_stored_without_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    code = [cell for cell in nb.cells if cell.cell_type == "code"]
    assert code
    assert all(not cell.outputs and cell.execution_count is None for cell in code)


@pytest.mark.slow
def test_tutorial_runs(tmp_path):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    # the kernel works in tmp_path: the sweep's runs/ and tutorial.toml go there, not into the repository
    client = NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}})
    client.execute()  # raises CellExecutionError, with the cell and its traceback, if a cell fails
    outputs = [out for cell in nb.cells if cell.cell_type == "code" for out in cell.outputs]
    assert not [out for out in outputs if out.output_type == "error"]
    assert sum("image/png" in out.get("data", {}) for out in outputs) == 2  # the profiles and the snapshot
    assert len(list((tmp_path / "runs" / "tutorial").glob("*/dump.*"))) == 3
    text = "".join(out.get("text", "") for out in outputs)
    assert "refused: gamma = -1.0" in text and text.count(": finished") + text.count(": reused") == 3
