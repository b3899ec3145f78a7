"""What ``run-bench`` shows: progress while scenes render (standard error), and the summary (standard output).

Progress goes to standard error, the results (the summary table, where the
report is) to standard output (standard error with ``--json``, whose document
has standard output to itself), so that ``run-bench ... > file`` keeps the
summary.  The summary takes the width it is given (``COLUMNS``, else the
terminal's; 132 columns in a log or CI where there is neither) and keeps every
figure on one line with its uncertainty: the whole table where it fits, fewer
columns where not, one block per scene where not even those fit (``summary``).
In a notebook the progress bar is the same bar, drawn in the cell's output.
"""

from __future__ import annotations

import io
import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from rich import box
from rich.console import Console, Group, RenderableType
from rich.measure import Measurement
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table
from rich.text import Text

from bench.analysis.equivalence import EquivalenceResult
from bench.report.format import fmt_pm, sci, share
from bench.results.document import SceneResult
from bench.results.model import Measured

LOG_WIDTH = 132  # columns where neither COLUMNS nor a terminal gives a width


def _width(stream) -> int | None:
    """None (rich's own choice: ``COLUMNS``, else the terminal's) where either gives a width, else LOG_WIDTH."""
    columns = os.environ.get("COLUMNS", "")
    try:
        tty = stream.isatty()
    except (AttributeError, ValueError):  # a closed or unusual stream
        tty = False
    return None if tty or (columns.isdigit() and int(columns) > 0) else LOG_WIDTH


def console(quiet: bool = False) -> Console:
    """The progress console, on standard error: ``COLUMNS`` or the terminal's width, 132 columns in a log."""
    return Console(stderr=True, quiet=quiet, width=_width(sys.stderr))


def output(quiet: bool = False, stderr: bool = False) -> Console:
    """The results console, on standard output (``stderr``: on standard error, as with ``--json``), with the
    width ``console`` takes."""
    return Console(stderr=stderr, quiet=quiet, width=_width(sys.stderr if stderr else sys.stdout))


def say(out: Console, text: str) -> None:
    """``text`` as one line, as it is: no markup, no highlighting, not wrapped (a path stays whole)."""
    out.print(text, markup=False, highlight=False, soft_wrap=True)


BAR_COLUMNS = (TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
           TimeElapsedColumn())  # fmt: skip


@contextmanager
def scene_progress(out: Console, total: int) -> Iterator[Callable[[str, str], None]]:
    """A progress bar over ``total`` scenes; yields ``step(stem, what)`` ("done" advances the bar)."""
    if out.is_jupyter and not out.quiet:
        with _cell_progress(total) as step:
            yield step
        return
    if not out.is_terminal:  # a log: the bar is transient, so nothing (rich would leave an empty line)
        yield lambda stem, what: None
        return
    with Progress(*BAR_COLUMNS, console=out, transient=True) as progress:
        task = progress.add_task("scenes", total=total)

        def step(stem: str, what: str) -> None:
            if what == "done":
                progress.update(task, advance=1, description=f"{stem}: done")
            else:
                progress.update(task, description=f"{stem}: {what}")

        yield step


@contextmanager
def _cell_progress(total: int) -> Iterator[Callable[[str, str], None]]:
    """The terminal's bar in a notebook cell: drawn by rich as text (and HTML), shown with IPython's display and
    updated in place at every step, so it needs no widgets; the last state stays in the cell."""
    from IPython.display import display

    progress = Progress(*BAR_COLUMNS, console=Console(file=io.StringIO(), width=100), auto_refresh=False)
    task = progress.add_task("scenes", total=total)

    def drawn() -> dict[str, str]:
        canvas = Console(file=io.StringIO(), width=100, record=True, force_terminal=True, force_jupyter=False,
                         color_system="truecolor")  # fmt: skip
        canvas.print(progress.get_renderable())
        text = canvas.export_text(clear=False).rstrip()
        html = canvas.export_html(inline_styles=True, code_format='<pre style="margin:0">{code}</pre>')
        return {"text/plain": text, "text/html": html}

    handle = display(drawn(), raw=True, display_id=True)

    def step(stem: str, what: str) -> None:
        if what == "done":
            progress.update(task, advance=1, description=f"{stem}: done")
        else:
            progress.update(task, description=f"{stem}: {what}")
        handle.update(drawn(), raw=True)

    yield step


def equivalence_table(checked: list[tuple[str, EquivalenceResult]]) -> Table:
    """The self-check's verdict per scene."""
    table = Table(title="Equivalence self-check: Mitsuba (exact-GL BSDF) vs the GL kernel")
    for col in ("scene", "result", "details"):
        table.add_column(col)
    for stem, result in checked:
        table.add_row(stem, "ok" if result.passed else "FAILED", result.summary())
    return table


def _pm(m: Measured | None) -> str:
    """value ± error, the error to one or two significant digits and the value to its place (``fmt_pm``)."""
    return "n/a" if m is None else fmt_pm(m.value, m.stderr)


# The summary's columns: header (its lines), and the narrowest layout that keeps it (0 all, 1 medium, 2 full).
SUMMARY_COLUMNS = (("scene", 0), ("equiv.", 2), ("bias %\ncalibrated", 0), ("bias %\nas configured", 0), ("RMSE", 2),
                   ("ΔE00", 0), ("FLIP", 0), ("verdict", 0), ("spp", 1), ("rel.\nerr", 1), ("s", 1))  # fmt: skip
LAYOUTS = (2, 1, 0)  # the tables tried, widest first (then one block per scene)


def summary_rows(res: SceneResult) -> list[str]:
    """A scene's cells of the summary, in ``SUMMARY_COLUMNS``' order (the verdict says a failed self-check, so
    that the layouts without the "equiv." column still show it)."""
    m = (res.metrics or {}).get("total")
    c = res.calibration.metrics.get("total") if res.calibration else None
    error = res.physical_total_relative_stderr
    verdict = m.significance.verdict if m else "withheld" if res.equivalence.passed else "withheld: equivalence FAILED"
    return [
        res.stem,
        "ok" if res.equivalence.passed else "FAILED",
        _pm(c.bias_percent if c else None),
        *([_pm(m.bias_percent), _pm(m.rmse), _pm(m.ciede2000_mean), _pm(m.flip_mean)] if m else ["n/a"] * 4),
        verdict,
        str(res.spp),
        "n/a" if error is None else f"{100 * error:.2g} %",
        f"{res.seconds:.1f}",
    ]


def _title(seconds: float) -> str:
    return f"GL vs path traced, total term ({seconds:.1f} s)"


def summary_table(results: list[SceneResult], seconds: float, layout: int = 2) -> Table:
    """The total term per scene: calibrated and as-configured bias, RMSE, CIEDE2000, FLIP (± errors), verdict, the
    spp reached and the physical total's median relative standard error, time; ``layout`` 1 leaves out the
    self-check's column and the RMSE, 0 the spp, the error and the time too.  No cell wraps: a figure stays on
    one line with its error."""
    keep = [i for i, (_, level) in enumerate(SUMMARY_COLUMNS) if level <= layout]
    table = Table(title=_title(seconds), box=box.SIMPLE_HEAD, show_edge=False, pad_edge=False, collapse_padding=True)
    for i in keep:
        table.add_column(SUMMARY_COLUMNS[i][0], no_wrap=True)
    for res in results:
        cells = summary_rows(res)
        table.add_row(*(cells[i] for i in keep))
    return table


BLOCK_LABELS = ("bias % calibrated", "bias % configured", "RMSE", "ΔE00", "FLIP", "verdict", "spp", "rel. err", "s")


def summary_blocks(results: list[SceneResult], seconds: float) -> Group:
    """The summary as one block per scene, a figure a line (no line wrapped or cut): for logs too narrow for any
    ``summary_table``."""
    pad = max(map(len, BLOCK_LABELS))
    lines = [Text(_title(seconds), style="italic")]
    for res in results:
        cells = summary_rows(res)
        rows = [f"{cells[0]}: {cells[7]}", f"  {'equivalence':{pad}}  {cells[1]}"]
        rows += [f"  {label:{pad}}  {cell}" for label, cell in zip(BLOCK_LABELS, cells[2:]) if label != "verdict"]
        lines += [Text(row, no_wrap=True, overflow="ignore", style="" if i else "bold") for i, row in enumerate(rows)]
    return Group(*lines)


def summary(results: list[SceneResult], seconds: float, width: int) -> RenderableType:
    """The summary for ``width`` columns: the widest table that fits, else one block per scene."""
    measure = Console(file=io.StringIO(), width=100_000)  # unclamped: rich clamps a measurement to the width
    for layout in LAYOUTS:
        table = summary_table(results, seconds, layout)
        if Measurement.get(measure, measure.options, table).maximum <= width:
            return table
    return summary_blocks(results, seconds)


def pixel_check_line(stem: str, numbers: dict, pixels: int, seconds: float, none_compared: str) -> str:
    """One image's pixel check as a line: verdict, pixels compared, max |difference|, RMSE, share within."""
    return (
        f"{stem:20s} {'matches' if numbers['passed'] else 'DIFFERS'}  {pixels:6d} px  "
        f"max |Δ| {sci(numbers['max_abs_difference'])}  RMSE {sci(numbers['rmse'])}  "
        f"within {share(numbers['within_tolerance'], 8)}  ({seconds:.1f} s)"
        + (f"  (nothing compared: {none_compared})" if not pixels else "")
    )
