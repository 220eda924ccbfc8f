"""examples/quickstart.ipynb runs top to bottom in a fresh kernel (nbclient), so the
interactive use the README shows cannot rot; it is committed with its outputs stripped."""

from __future__ import annotations

import json

import pytest

from conftest import ROOT

pytestmark = [pytest.mark.lammps, pytest.mark.viz]

NOTEBOOK = ROOT / "examples" / "quickstart.ipynb"


def test_notebook_is_committed_without_outputs():
    nb = json.loads(NOTEBOOK.read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert code and all(not c.get("outputs") and c.get("execution_count") is None for c in code)


def test_quickstart_notebook_executes(tmp_path):
    nbformat = pytest.importorskip("nbformat", reason="pip install -e '.[viz]' (or make test-viz)")
    nbclient = pytest.importorskip("nbclient", reason="pip install -e '.[viz]' (or make test-viz)")
    pytest.importorskip("ipykernel", reason="pip install -e '.[viz]' (or make test-viz)")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    # the figures were drawn and the dataset shown
    assert sum(1 for o in outputs if "image/png" in o.get("data", {})) >= 2
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "KE =" in text
