"""The example notebook runs, in a Jupyter kernel of the project's Python, and its page shows what it shows.

``examples/notebooks/tour.ipynb`` is stored without outputs; the test executes it with nbclient in a kernel
whose kernelspec it writes into its own temporary folder (``JUPYTER_PATH``), running this interpreter (the
project's ``.venv`` in ``make test``, on a fresh clone after its set-up), with the working folder a temporary
one holding the project's ``scenes/`` (so the notebook's ``reports/tour`` lands there).  The cells' outputs are
checked: the progress bar in the run's cell, the card as its value, the term's images, the sweep, the index.
``docs/notebook.md`` is the page ``tools/notebook-page.py`` writes from such a run: its code is the notebook's.
"""

from __future__ import annotations

import json
import re
import shutil
import sys
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

ROOT = Path(__file__).parent.parent
NOTEBOOK = ROOT / "examples" / "notebooks" / "tour.ipynb"
PAGE = ROOT / "docs" / "notebook.md"
KERNEL = "bench-tour"


def write_kernelspec(folder: Path) -> Path:
    """A kernelspec named ``KERNEL`` under ``folder/kernels`` whose kernel is this interpreter's ipykernel."""
    spec = folder / "kernels" / KERNEL
    spec.mkdir(parents=True)
    argv = [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
    (spec / "kernel.json").write_text(json.dumps({"argv": argv, "display_name": "bench", "language": "python"}))
    return folder


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tour")
    work = tmp / "work"
    work.mkdir()
    shutil.copytree(ROOT / "scenes", work / "scenes")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("JUPYTER_PATH", str(write_kernelspec(tmp / "jupyter")))
        mp.setenv("JUPYTER_PLATFORM_DIRS", "1")
        mp.delenv("COLUMNS", raising=False)
        nb = nbformat.read(NOTEBOOK, as_version=4)
        NotebookClient(nb, kernel_name=KERNEL, timeout=300, resources={"metadata": {"path": str(work)}}).execute()
    return nb, work


def outputs(cell) -> list[dict]:
    return [dict(o) for o in cell.get("outputs", [])]


def text_of(output: dict) -> str:
    if output.get("output_type") == "stream":
        return output["text"]
    return output.get("data", {}).get("text/plain", "")


def test_the_notebook_is_stored_without_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(not c.outputs and c.execution_count is None for c in code)


def test_the_tour_runs_and_shows_the_card_the_images_a_sweep_and_the_index(executed):
    nb, work = executed
    code = [c for c in nb.cells if c.cell_type == "code"]
    errors = [o for c in code for o in outputs(c) if o["output_type"] == "error"]
    assert errors == []
    by_source = {c.source.split("\n", 1)[0]: c for c in code}
    run_cell = by_source['run = bench.run("point-sphere", spp=16, seed=0, resolution=(64, 64))']
    shown = outputs(run_cell)
    # the progress bar, drawn in the cell (not silenced), and at its end the scene done
    bars = [o for o in shown if o["output_type"] == "display_data"]
    assert bars and "1/1" in text_of(bars[-1]), shown
    (card,) = [o for o in shown if o["output_type"] == "execute_result"]
    html = card["data"]["text/html"]
    assert html.startswith('<div class="bench-card" data-stem="point-sphere">')
    assert html.count("data:image/png;base64,") >= 4 and "<svg" in html and " ± " in html
    assert "http" not in html.replace('xmlns="http://www.w3.org/2000/svg"', "")  # nothing fetched
    assert text_of(card).startswith("<bench.Run point-sphere: 64x64, 16 spp, seed 0: calibrated bias ")

    figures = "".join(text_of(o) for o in outputs(by_source["entry = run.to_dict()"]))
    assert re.search(r"^bias_percent +-?[0-9.]+ ± [0-9.]", figures, re.M), figures
    images = outputs(by_source["import numpy as np"])
    assert "'gl': (64, 64, 3), 'physical': (64, 64, 3), 'stderr': (64, 64, 3), 'signed': (64, 64, 3)" in (
        text_of(images[0])
    )
    assert any("image/png" in o.get("data", {}) for o in images)
    sweep = "".join(text_of(o) for o in outputs(by_source["import dataclasses"]))
    assert len(re.findall(r"^kc [0-9.]+, kq [0-9.]+: bias", sweep, re.M)) == 3, sweep
    index = outputs(by_source['report = run.write("reports/tour")'])
    assert "reports/tour/index.html" in text_of(index[0])
    assert 'class="bench-card bench-index"' in index[-1]["data"]["text/html"]
    assert (work / "reports" / "tour" / "point-sphere" / "render.exr").is_file()


def test_the_page_shows_the_notebooks_cells():
    """docs/notebook.md's code blocks are the notebook's code cells, in order (tools/notebook-page.py writes it)."""
    page = PAGE.read_text(encoding="utf-8")
    blocks = re.findall(r"^```python\n(.*?)^```$", page, re.M | re.S)
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert [b.rstrip("\n") for b in blocks] == [c.source for c in nb.cells if c.cell_type == "code"]
    assert '<div class="bench-card" data-stem="point-sphere">' in page  # the card, from a run
