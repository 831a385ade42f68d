"""Notebooks: each jupytext-paired .py runs top to bottom at the small size
(JAXSPH_NOTEBOOK_SIZE=small); its .ipynb holds the same cells and no outputs."""
import os
import subprocess
import sys
from pathlib import Path

import jupytext
import nbformat
import pytest

NB = sorted((Path(__file__).parent.parent / "notebooks").glob("0*.py"))


def test_every_notebook_has_both_halves_of_its_pair():
    """Each .py source has its .ipynb and each .ipynb its .py (a notebook added
    or removed on one side only fails here), and the README lists each."""
    here = Path(__file__).parent.parent / "notebooks"
    assert NB, "no notebooks found"
    assert {p.stem for p in here.glob("*.ipynb")} == {p.stem for p in NB}
    readme = (here.parent / "README.md").read_text()
    for p in NB:
        assert p.stem.split("_", 1)[1].replace("_", " ") in readme.lower().replace("-", " "), p.stem


@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow) if "accuracy_cost" in p.stem or "calibration" in p.stem else p
                                  for p in NB], ids=[p.stem for p in NB])
def test_notebook_runs_top_to_bottom_small(path, tmp_path):
    root = str(Path(__file__).parent.parent)
    env = dict(os.environ, JAXSPH_NOTEBOOK_SIZE="small", MPLBACKEND="Agg",
               PYTHONPATH=os.pathsep.join([root, os.environ.get("PYTHONPATH", "")]))
    out = subprocess.run([sys.executable, str(path)], capture_output=True, text=True, env=env, cwd=tmp_path,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]  # its wall time: pytest --durations (measured, not asserted)


@pytest.mark.parametrize("path", NB, ids=[p.stem for p in NB])
def test_ipynb_is_paired_and_has_no_outputs(path):
    nb = nbformat.read(path.with_suffix(".ipynb"), as_version=4)
    py = jupytext.read(path)
    src = lambda n: [c.source for c in n.cells]  # noqa: E731
    assert src(nb) == src(py)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code")
    assert "ipynb,py:percent" in str(py.metadata.get("jupytext", {}).get("formats", ""))
