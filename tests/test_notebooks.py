"""The notebooks execute (short runs)."""

import os
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"


def run_notebook(path: Path, env: dict) -> nbformat.NotebookNode:
    nb = nbformat.read(path, as_version=4)
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        NotebookClient(
            nb,
            timeout=600,
            kernel_name="python3",
            resources={"metadata": {"path": str(path.parent.parent)}},
        ).execute()
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return nb


def test_wall_fall_notebook_executes():
    nb = run_notebook(NOTEBOOKS / "wall_fall.ipynb", {"FALLCTL_NOTEBOOK_SHORT": "1"})
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not any(o.get("output_type") == "error" for o in outputs)
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) >= 7  # Fig. 3a, 3b, 4, 5 and the three run plots
    text = "".join(o.get("text", "") for o in outputs)
    assert "sum |K e|" in text


if __name__ == "__main__":
    pytest.main([__file__])
