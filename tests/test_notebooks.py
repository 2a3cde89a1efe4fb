"""The notebooks run from top to bottom, stored without outputs.

Each notebook is executed with nbclient in a kernel started from this
test's own interpreter (a kernelspec written to a temporary JUPYTER_PATH),
so it imports the modalctl under test, not whatever ``python`` is first on
PATH.
"""

import asyncio
import json
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
KERNEL = "modalctl-test-python"


@pytest.fixture(scope="module")
def kernel_path(tmp_path_factory):
    """A kernelspec whose argv is this interpreter."""
    root = tmp_path_factory.mktemp("jupyter")
    spec = root / "kernels" / KERNEL
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "modalctl tests", "language": "python"}))
    return root


def test_the_six_notebooks_exist():
    names = [p.name for p in NOTEBOOKS]
    assert names == ["01_paper_examples.ipynb", "02_imsc_vs_mimsc_frequency.ipynb",
                     "03_ucla_building.ipynb", "04_fewer_actuators_and_spillover.ipynb",
                     "05_output_feedback.ipynb", "06_studies.ipynb"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_stored_clean_and_explains_each_step(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(not c.outputs and c.execution_count is None for c in code), \
        f"{path.name} is stored with outputs"
    assert nb.cells[0].cell_type == "markdown" and nb.cells[0].source.startswith("# ")
    # a reader is told what happens: at least one markdown cell per three code cells
    markdown = [c for c in nb.cells if c.cell_type == "markdown"]
    assert len(markdown) >= len(code) / 3


@pytest.fixture(scope="module")
def executed(kernel_path):
    """Every notebook executed, concurrently (each kernel mostly waits on imports).

    Returns {name: executed notebook, or the exception its execution raised}.
    """
    mp = pytest.MonkeyPatch()
    mp.setenv("JUPYTER_PATH", str(kernel_path))
    mp.setenv("MPLBACKEND", "Agg")
    # notebook 06: the shared records (when present) and small counts, so
    # that its study, tuning and sweeps stay short
    from conftest import RECORDS_DIR
    if RECORDS_DIR.is_dir():
        mp.setenv("MODALCTL_STUDY_RECORDS", str(RECORDS_DIR))
    mp.setenv("MODALCTL_STUDY_MOTIONS", "3")
    mp.setenv("MODALCTL_STUDY_SAMPLES", "2")
    mp.setenv("MODALCTL_STUDY_WEIGHTS", "2")
    mp.setenv("MODALCTL_STUDY_FEW", "2")

    async def run(path):
        nb = nbformat.read(path, as_version=4)
        client = nbclient.NotebookClient(
            nb, kernel_name=KERNEL, timeout=120,
            resources={"metadata": {"path": str(path.parent)}})
        await client.async_execute()   # CellExecutionError on a failing cell
        return nb

    async def run_all():
        return await asyncio.gather(*(run(p) for p in NOTEBOOKS),
                                    return_exceptions=True)
    try:
        results = asyncio.run(run_all())
    finally:
        mp.undo()
    return {p.name: r for p, r in zip(NOTEBOOKS, results)}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, executed):
    nb = executed[path.name]
    if isinstance(nb, BaseException):
        pytest.fail(f"{path.name} failed: {nb}", pytrace=False)
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.output_type == "error"]
    assert not errors
    streams = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                      for o in c.outputs if o.output_type == "stream")
    assert "Traceback" not in streams
    assert all(c.execution_count is not None for c in nb.cells
               if c.cell_type == "code"), "not every cell ran"


def test_table_1_statistics_in_the_notebooks_use_seeds_0_to_99():
    """The report, the errata and the notebooks show one set of statistics."""
    import re
    for path in NOTEBOOKS:
        nb = nbformat.read(path, as_version=4)
        for cell in nb.cells:
            if cell.cell_type != "code":
                continue
            for call in re.findall(r"table1_statistics\(([^)]*)\)", cell.source):
                assert re.sub(r"\s", "", call) in ("", "n_seeds=100,seed=0",
                                                   "n_seeds=100"), (path.name, call)
    nb1 = nbformat.read(NOTEBOOKS[0], as_version=4)
    text = "\n".join(c.source for c in nb1.cells if c.cell_type == "markdown")
    assert "seeds 0-99" in text
    nb3 = nbformat.read(NOTEBOOKS[2], as_version=4)
    text = "\n".join(c.source for c in nb3.cells)
    assert "400 %" not in text and "overdamped" in text
    assert "of the weight" in text          # the UCLA force levels, in context
