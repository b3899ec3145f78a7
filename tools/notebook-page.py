"""Write the manual's notebook page (docs/notebook.md) from a run of the example notebook.

    .venv/bin/python tools/notebook-page.py
    make docs-notebook

The notebook, examples/notebooks/tour.ipynb, is stored without outputs.  This executes it with nbclient in a
kernel of this interpreter (a kernelspec written into a temporary folder, as tests/test_notebook.py does), in
a temporary working folder that holds the project's scenes/, and writes each cell as the page shows it:
Markdown cells as they are, code cells as Python blocks, then their outputs (text as text blocks, HTML such
as the run's card as it is, one HTML block without blank lines, PNG images inline).  The figures on the page
are that run's.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import shutil
import sys
import tempfile
from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOK = ROOT / "examples" / "notebooks" / "tour.ipynb"
PAGE = ROOT / "docs" / "notebook.md"
KERNEL = "bench-tour"


def execute(work: Path, jupyter: Path) -> nbformat.NotebookNode:
    """The notebook executed in ``work`` with a kernel of this interpreter (its kernelspec under ``jupyter``)."""
    spec = jupyter / "kernels" / KERNEL
    spec.mkdir(parents=True)
    argv = [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
    (spec / "kernel.json").write_text(json.dumps({"argv": argv, "display_name": "bench", "language": "python"}))
    os.environ["JUPYTER_PATH"] = str(jupyter)
    nb = nbformat.read(NOTEBOOK, as_version=4)
    NotebookClient(nb, kernel_name=KERNEL, timeout=600, resources={"metadata": {"path": str(work)}}).execute()
    return nb


def _text(text: str) -> list[str]:
    return ["```text", text.rstrip("\n"), "```", ""]


def _html(html: str) -> list[str]:
    return ["\n".join(line for line in html.splitlines() if line.strip()), ""]


def output_lines(output: dict) -> list[str]:
    """One cell output as the page's lines."""
    if output["output_type"] == "stream":
        return _text(output["text"])
    if output["output_type"] == "error":
        return _text("\n".join(output["traceback"]))
    data = output.get("data", {})
    if "text/html" in data:
        return _html(data["text/html"])
    if "image/png" in data:
        return [f'<img alt="a cell\'s image" src="data:image/png;base64,{data["image/png"].strip()}">', ""]
    return _text(data.get("text/plain", ""))


def page(nb: nbformat.NotebookNode) -> str:
    """The page: a heading, where it comes from, then every cell and its outputs."""
    when = datetime.date.today().isoformat()
    lines = [
        "# From Python: the example notebook",
        "",
        "`examples/notebooks/tour.ipynb`, executed: each cell with what it showed, from a run "
        f"(`tools/notebook-page.py`, {when}, {platform.machine()}, Python {platform.python_version()}). "
        "`tests/test_notebook.py` executes the notebook in `make test` and checks these outputs; "
        "[run-bench and its outputs](run-bench.md#from-python) gives the API in brief.",
        "",
    ]
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            # one level down: the page's own heading is its only title
            lines += ["\n".join("#" + line if line.startswith("#") else line for line in cell.source.splitlines()), ""]
            continue
        lines += ["```python", cell.source, "```", ""]
        shown = [o for o in cell.outputs if o["output_type"] != "display_data" or "text/html" in o.get("data", {})
                 or "image/png" in o.get("data", {})]  # fmt: skip
        for output in shown:
            lines += output_lines(output)
    return "\n".join(lines).rstrip("\n") + "\n"


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp) / "work"
        work.mkdir()
        shutil.copytree(ROOT / "scenes", work / "scenes")
        nb = execute(work, Path(tmp) / "jupyter")
    PAGE.write_text(page(nb), encoding="utf-8")
    print(f"wrote {PAGE.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
