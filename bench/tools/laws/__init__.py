"""``run-bench laws [--range R]``: the light laws side by side, each distance law against 1/d^2, each cone's profile.

Every distance law of the registry (``bench.laws.DISTANCE_LAWS``) is made for one range R
(``--range``, scene units; a scene unit is a metre here) and compared with physical 1/d^2 in float64:
q(d) = A(d) d^2 at 0.25, 0.5, 0.75 and 0.9 R, and the stretch of distances beyond the law's near clamp
where q stays within 1 % and within 10 % of 1 (``bench.tools.laws.atlas`` defines them exactly).  Laws
with a decay take 2, GL's polynomial is (kc, kl, kq) = (0, 0, 1).  Every cone law
(``bench.laws.CONE_LAWS``) is drawn for inner 20 and outer 35 degrees (GL: cutoff 35, exponent 8).
Under ``--out`` (default ``reports/laws``): ``laws.json`` (the numbers) and ``index.html`` (the two
charts and the tables, one self-contained page, ``bench.tools.laws.page``); both land together or not
at all.  ``docs/laws.md`` gives each law's formula and source.

The default range is 10 scene units (metres): a room-sized light, far enough out that the engines'
near clamps (1 cm for Filament and Unreal, 0.1 m for three.js's 0.01 on d^2) lie far below the
first sampled distance (0.25 R), so the table shows the windows, not the clamps; the windows
themselves scale with R (q depends on d / R alone), the clamps and the laws without an inverse square
(three.js legacy, Babylon standard) do not.

Exit status: 0 done; 2 bad input (a --range that is not a finite number in [1e-06, 1e+06], --out in use
or not a folder); 130 and 143 interrupted (nothing is left half-written).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from bench.laws.windowed import RANGE_BOUNDS
from bench.run import command

PROG = "run-bench laws"
EXIT_OK, EXIT_BAD_INPUT = command.EXIT_OK, command.EXIT_BAD_INPUT
OUTPUTS = ("laws.json", "index.html")
DEFAULT_RANGE = 10.0
DEFAULT_OUT = Path("reports") / "laws"
RANGE_LIMITS = RANGE_BOUNDS  # scene units: the ranges the kernel takes (bench.laws.windowed)


def range_value(text: str) -> float:
    """The option type of ``--range``: a finite number in ``RANGE_LIMITS``."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and RANGE_LIMITS[0] <= value <= RANGE_LIMITS[1]):
        raise argparse.ArgumentTypeError(
            f"expected a range in [{RANGE_LIMITS[0]:g}, {RANGE_LIMITS[1]:g}] scene units (a positive, finite "
            f"number), got {command.quoted(text)}"
        )
    return value


def build_parser() -> argparse.ArgumentParser:
    p = command.tool_parser(PROG, __doc__)
    p.add_argument(
        "--range",
        type=range_value,
        default=DEFAULT_RANGE,
        metavar="R",
        help=f"the lights' range in scene units (metres), in [{RANGE_LIMITS[0]:g}, {RANGE_LIMITS[1]:g}] (default "
        f"{DEFAULT_RANGE:g}: a room-sized light, its clamps well inside 0.25 R; see above)",
    )
    command.add_output(p, None, f"output folder (default: {DEFAULT_OUT})")
    return p


def main(argv: list[str] | None = None) -> int:
    """Write the atlas; the exit status of the module docstring."""
    args = build_parser().parse_args(argv)
    return command.run(PROG, lambda: _run(args))


def _run(args: argparse.Namespace) -> int:
    from bench.base.files import write_text
    from bench.base.jsonsafe import jsonsafe
    from bench.io import outdir
    from bench.tools.laws.atlas import atlas_document
    from bench.tools.laws.page import page_html

    say = command.sayer(args.quiet)
    out = args.out or DEFAULT_OUT
    with command.locked(out, args.wait, command.teller(args.quiet), OUTPUTS):
        doc = atlas_document(args.range)
        text = json.dumps(jsonsafe(doc), indent=1, allow_nan=False) + "\n"
        html = page_html(doc)
        with outdir.staging(out) as stage:
            write_text(stage.path / "laws.json", text)
            write_text(stage.path / "index.html", html)
            stage.commit(list(OUTPUTS))
    say(f"{len(doc['laws'])} distance laws and {len(doc['cones']['laws'])} cone laws at range {args.range:g}: "
        f"{(out / 'laws.json').resolve()}, page: {(out / 'index.html').resolve()}")  # fmt: skip
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
