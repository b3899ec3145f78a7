"""What ``run-bench`` shows on the terminal: progress while scenes render, and the summary tables.

Output goes to standard error (standard output is kept for ``--json``); in a
log or CI, where rich cannot see a terminal, the width is fixed so that the
summary table is not cut.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from bench.analysis.equivalence import EquivalenceResult
from bench.report.format import fmt_pm, sci, share
from bench.results.document import SceneResult
from bench.results.model import Measured


def console(quiet: bool = False) -> Console:
    """A console on standard error, 132 columns wide where it is not a terminal."""
    return Console(stderr=True, quiet=quiet, width=None if sys.stderr.isatty() else 132)


@contextmanager
def scene_progress(out: Console, total: int) -> Iterator[Callable[[str, str], None]]:
    """A progress bar over ``total`` scenes; yields ``step(stem, what)`` ("done" advances the bar)."""
    columns = (TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
               TimeElapsedColumn())  # fmt: skip
    with Progress(*columns, console=out, transient=True) as progress:
        task = progress.add_task("scenes", total=total)

        def step(stem: str, what: str) -> None:
            if what == "done":
                progress.advance(task)
            else:
                progress.update(task, description=f"{stem}: {what}")

        yield step


def equivalence_table(checked: list[tuple[str, EquivalenceResult]]) -> Table:
    """The self-check's verdict per scene."""
    table = Table(title="Equivalence self-check: Mitsuba (exact-GL BSDF) vs the GL kernel")
    for col in ("scene", "result", "details"):
        table.add_column(col)
    for stem, result in checked:
        table.add_row(stem, "ok" if result.passed else "FAILED", result.summary())
    return table


def _pm(m: Measured) -> str:
    """value ± error, the error to one or two significant digits and the value to its place (``fmt_pm``)."""
    return fmt_pm(m.value, m.stderr)


def summary_table(results: list[SceneResult], seconds: float) -> Table:
    """The total term per scene: calibrated and as-configured bias, RMSE, CIEDE2000, FLIP (± errors), verdict, the
    spp reached and the physical total's median relative standard error, time."""
    table = Table(title=f"GL vs path traced, total term ({seconds:.1f} s)")
    columns = ("scene", "equiv.", "bias % calibrated", "as configured", "RMSE", "ΔE00", "FLIP", "verdict", "spp",
               "rel. err", "s")  # fmt: skip
    for col in columns:
        table.add_column(col, no_wrap=col in ("scene", "verdict"))
    for res in results:
        m = (res.metrics or {}).get("total")
        c = res.calibration.metrics.get("total") if res.calibration else None
        cells = [_pm(c.bias_percent) if c else "n/a"]
        cells += [_pm(m.bias_percent), _pm(m.rmse), _pm(m.ciede2000_mean), _pm(m.flip_mean)] if m else ["n/a"] * 4
        error = res.physical_total_relative_stderr
        table.add_row(
            res.stem,
            "ok" if res.equivalence.passed else "FAILED",
            *cells,
            m.significance.verdict if m else "withheld",
            str(res.spp),
            "n/a" if error is None else f"{100 * error:.2g} %",
            f"{res.seconds:.1f}",
        )
    return table


def pixel_check_line(stem: str, numbers: dict, pixels: int, seconds: float, none_compared: str) -> str:
    """One image's pixel check as a line: verdict, pixels compared, max |difference|, RMSE, share within."""
    return (
        f"{stem:20s} {'matches' if numbers['passed'] else 'DIFFERS'}  {pixels:6d} px  "
        f"max |Δ| {sci(numbers['max_abs_difference'])}  RMSE {sci(numbers['rmse'])}  "
        f"within {share(numbers['within_tolerance'], 8)}  ({seconds:.1f} s)"
        + (f"  (nothing compared: {none_compared})" if not pixels else "")
    )
