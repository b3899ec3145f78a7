"""What every ``run-bench`` command shares: its option types, its one-line errors, and the run of its ``main``.

Options: ``OneLineParser`` is argparse whose errors are one line, ``PROG:
--spp: expected ... (see PROG --help)``, exit status 2, never argparse's usage
block.  The option types below check the ranges of ``bench.base.limits`` as a value
is parsed, each option type with one message, so that a bad ``--spp`` reads
the same in every command apart from the command's name.

Running: ``run(PROG, work)`` selects the Dr.Jit variant, lets SIGINT and
SIGTERM raise ``bench.base.files.Interrupted`` inside ``work`` (so every clean-up
runs; exit 128 + the signal) and turns bad input, a ``BadInput`` or an
``OSError`` (a file the user named is missing or unreadable), into one line on
standard error and exit status 2.  A closed standard output (``| head``) ends
the command quietly (``reader_gone``).  Within ``work``, ``locked`` holds ``--out``
(``bench.io.outdir.lock_outputs``; with ``--wait`` it says whose run it waits
for).  Every command alike prints its results (the summary, where its outputs
are) on standard output, ``sayer``, and its progress on standard error,
``teller``, so that ``run-bench ... > file`` keeps the summary; neither prints
anything with ``--quiet``.  A variant that importing ``bench`` could not
select (a bad ``$BENCH_VARIANT``) is bad input like a bad ``--variant``.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import signal
import sys
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import NoReturn

from bench.base.backend import VARIANTS
from bench.base.files import Interrupted, interrupts_raise
from bench.base.limits import MAX_PIXELS, MAX_RESOLUTION, MAX_SPP, MIN_SPP, PRECISIONS, SEED_BOUND
from bench.base.messages import BadInput, one_line, truncate
from bench.scene.loader import resolve_scenes

__all__ = [
    "BadInput",
    "OneLineParser",
    "bad_input",
    "locked",
    "reader_gone",
    "resolve_scenes",
    "run",
    "samples",
    "sayer",
    "teller",
]

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
# A run's physical side with none of --spp, --target-error, --time-budget: from DEFAULT_SPP, adding samples, until the
# total's median relative standard error is DEFAULT_TARGET_ERROR (a report clean enough to project), at most
# DEFAULT_MAX_SPP (``run-bench``'s default run, and the lab's accumulation).
DEFAULT_SPP, DEFAULT_TARGET_ERROR, DEFAULT_MAX_SPP = 64, 0.02, 1024
INTERRUPTED = "temporary files removed"  # what an interrupted command has left as it was
SPP = f"an integer in [{MIN_SPP}, {MAX_SPP}] (standard errors need at least {MIN_SPP} samples per pixel)"
SEED = "an integer with 0 <= seed < 2^31 (seeds are 32-bit for the samplers and signed in EXR headers)"
RESOLUTION = (f"WIDTHxHEIGHT such as 256x256, width and height in [1, {MAX_RESOLUTION}] and at most {MAX_PIXELS} "
              f"pixels (e.g. 4096x4096)")  # fmt: skip


def samples(spp: int | None, target_error: float | None = None, time_budget: float | None = None,
            fixed: bool = False) -> tuple[int, float | None, int]:  # fmt: skip
    """(spp, target error, most spp) of a run with these options: from ``spp`` (default ``DEFAULT_SPP``) to
    ``target_error`` or within ``time_budget``, up to ``MAX_SPP``, wherever any of them is given or the spp is
    ``fixed`` (reference comparisons); otherwise ``DEFAULT_SPP`` up to ``DEFAULT_TARGET_ERROR`` or
    ``DEFAULT_MAX_SPP`` (``run-bench``'s and ``bench.run``'s default run)."""
    if spp or target_error is not None or time_budget or fixed:
        return spp or DEFAULT_SPP, target_error, MAX_SPP
    return DEFAULT_SPP, DEFAULT_TARGET_ERROR, DEFAULT_MAX_SPP


class OneLineParser(argparse.ArgumentParser):
    """argparse whose errors are one line, ``run-bench: --spp: expected ...``, with exit status 2."""

    def error(self, message: str) -> NoReturn:
        message = re.sub(r"^argument (?:[^ :]+/)?([^ :]+): ", r"\1: ", message)  # "argument -o/--out: " -> "--out: "
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: {one_line(message)} (see {self.prog} --help)\n")


def tool_parser(prog: str, doc: str) -> OneLineParser:
    """The parser of the tool ``prog``, whose ``--help`` is its module docstring ``doc`` without the RST markup."""
    text = re.sub(r"``([^`]*)``", r"\1", doc.strip())
    return OneLineParser(prog=prog, description=text, formatter_class=argparse.RawDescriptionHelpFormatter)


def quoted(text: str) -> str:
    """An option's value as a message quotes it: repr (printable), cut to 40 characters."""
    return truncate(repr(text[:41]), 43) if len(text) > 40 else repr(text)


def _refused(expected: str, text: str) -> argparse.ArgumentTypeError:
    return argparse.ArgumentTypeError(f"expected {expected}, got {quoted(text)}")


def _integer(text: str, ok: Callable[[int], bool], expected: str) -> int:
    # Bounded length: Python's int() reads at most 4300 digits.
    if re.fullmatch(r"[+-]?[0-9]{1,4000}", text.strip()) and ok(int(text)):
        return int(text)
    raise _refused(expected, text)


def _real(text: str, ok: Callable[[float], bool], expected: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan  # refused by every range below
    if ok(value):
        return value
    raise _refused(expected, text)


def integer(text: str) -> int:
    """Any decimal integer."""
    return _integer(text, lambda _: True, "an integer")


def bounded(low: int, high: int | None = None) -> Callable[[str], int]:
    """The option type of an integer in [low, high] (no upper bound when ``high`` is None)."""
    expected = f"an integer >= {low}" if high is None else f"an integer in [{low}, {high}]"

    def parse(text: str) -> int:
        return _integer(text, lambda n: low <= n and (high is None or n <= high), expected)

    return parse


def spp(text: str) -> int:
    """Path-traced samples per pixel, in [MIN_SPP, MAX_SPP]."""
    return _integer(text, lambda n: MIN_SPP <= n <= MAX_SPP, SPP)


def spp_or_none(text: str) -> int:
    """Samples per pixel as ``spp``, or 0: no path tracing (for the commands that can do without it)."""
    return _integer(text, lambda n: n == 0 or MIN_SPP <= n <= MAX_SPP, SPP)


def seed(text: str) -> int:
    """The path tracer's seed, 0 <= seed < 2^31."""
    return _integer(text, lambda n: 0 <= n < SEED_BOUND, SEED)


def resolution(text: str) -> tuple[int, int]:
    """WIDTHxHEIGHT, e.g. 256x256, within ``bench.base.limits``' MAX_RESOLUTION and MAX_PIXELS."""
    m = re.fullmatch(r"([0-9]{1,9})[xX]([0-9]{1,9})", text)
    w, h = (int(m.group(1)), int(m.group(2))) if m else (0, 0)
    if not (1 <= w <= MAX_RESOLUTION and 1 <= h <= MAX_RESOLUTION and w * h <= MAX_PIXELS):
        raise _refused(RESOLUTION, text)
    return w, h


def target_error(text: str) -> float:
    """A relative standard error to reach, in (0, 1)."""
    return _real(text, lambda e: 0 < e < 1, "a relative error in (0, 1) such as 0.02")


def seconds(text: str) -> float:
    """A time budget in seconds, at most a day."""
    return _real(text, lambda s: 0 < s <= 86400, "seconds in (0, 86400]")


def out(text: str) -> Path:
    """An output folder; not the empty name, which would silently be the working folder."""
    if not text:
        raise _refused("a folder name", text)
    return Path(text)


def add_precision(p: argparse.ArgumentParser) -> None:
    """``--precision float32|highp|mediump``: the arithmetic the image is held to (``bench.opengl.pixel_check``)."""
    p.add_argument(
        "--precision",
        choices=PRECISIONS,
        default="float32",
        help="the arithmetic the renderer is held to: float32 (default: the same equation in float32, the "
        "tolerance above); highp (32-bit floats with fast pow, exp2, log2 and inversesqrt and a rasteriser with 4 "
        "sub-pixel bits, as GPUs and WebGL: 1/32 pixel of the kernel's gradient, (29.5 e + 3) 2^-23 relative for "
        "the scene's largest exponent e, and no bias in the mean signed difference); mediump (the same in units "
        "of 2^-10)",
    )


def add_output(p: argparse.ArgumentParser, default: Path | None, what: str, *, quiet: bool = True) -> None:
    """``--out`` (``what`` is its help), ``--wait`` and, with ``quiet``, ``--quiet``: every command has them."""
    p.add_argument("--out", type=out, default=default, help=what)
    p.add_argument(
        "--wait",
        action="store_true",
        help="if another run-bench is writing to --out, wait for it to finish (default: exit 2 at once)",
    )
    if quiet:
        p.add_argument("--quiet", action="store_true", help="print nothing but errors")


def add_variant(p: argparse.ArgumentParser) -> None:
    """``--variant``, the Dr.Jit / Mitsuba variant ``run`` selects."""
    p.add_argument(
        "--variant", choices=VARIANTS, help="Dr.Jit/Mitsuba variant (default: $BENCH_VARIANT or llvm_ad_rgb)"
    )


def bad_input(prog: str, message: object) -> int:
    """Print ``message`` as the one line of bad input, ``prog: ...``, on stderr; the exit status to return (2)."""
    print(f"{prog}: {one_line(message)}", file=sys.stderr)
    return EXIT_BAD_INPUT


def run(
    prog: str,
    work: Callable[[], int],
    *,
    variant: str | None = None,
    bad: tuple[type[Exception], ...] = (),
    interrupted: str = INTERRUPTED,
) -> int:
    """``work()``'s exit status, run as every command runs (module docstring).

    ``variant`` (None: the one importing ``bench`` selected) is selected
    first; ``bad`` names further exceptions that mean bad input where code
    outside the commands raises them for it; ``interrupted`` says, after the
    signal's name, what an interrupt leaves behind.
    """
    try:
        import bench  # importing the package selected $BENCH_VARIANT (default llvm_ad_rgb), or kept why not
        from bench.base.backend import check_variant

        if variant:
            bench.use_variant(variant)  # before anything renders (plugins register per variant)
        else:
            check_variant()  # a bad $BENCH_VARIANT: one line, as a bad --variant
    except ImportError as err:  # BackendError: no usable LLVM, or no GPU for cuda_ad_rgb
        return bad_input(prog, err)
    try:
        with interrupts_raise():  # SIGINT and SIGTERM unwind through every clean-up
            status = work()
            sys.stdout.flush()  # a reader gone shows here rather than in the interpreter's flush at exit
            return status
    except BrokenPipeError:
        return reader_gone()
    except Interrupted as err:
        print(f"{prog}: {err}; {interrupted}", file=sys.stderr)
        return err.exit_code
    except (BadInput, OSError, *bad) as err:
        return bad_input(prog, err)


def reader_gone() -> int:
    """The exit status when standard output's reader stopped reading (``run-bench ... | head -1``): not an error,
    so nothing is printed; 128 + SIGPIPE, as a command-line tool that SIGPIPE ends.  Standard output is pointed at
    /dev/null first, so that the interpreter's last flush has nowhere to fail."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)
    return 128 + signal.SIGPIPE


def sayer(quiet: bool) -> Callable[[str], None]:
    """``say(text)``: a line of the command's results on standard output at once; nothing with ``quiet``."""

    def say(text: str) -> None:
        if not quiet:
            print(text, flush=True)

    return say


def teller(quiet: bool) -> Callable[[str], None]:
    """``tell(text)``: a line of progress (what a long run is doing now) on standard error; nothing with ``quiet``."""

    def tell(text: str) -> None:
        if not quiet:
            print(text, file=sys.stderr, flush=True)

    return tell


@contextmanager
def locked(out: Path, wait: bool, say: Callable[[str], None], outputs: Iterable[str] | None = None) -> Iterator[None]:
    """Hold output folder ``out`` for the block (another run-bench exits 2 at once, or waits with ``wait``, which
    ``say`` announces); ``outputs``, the names the command will write there, are checked first, before any work."""
    from bench.io import outdir

    def waiting(pid: int | None) -> None:
        say(f"Waiting for the run-bench{f' (pid {pid})' if pid else ''} writing to {out} to finish")

    with outdir.lock_outputs(out, wait=wait, on_wait=waiting):
        if outputs is not None:
            outdir.check_replaceable(out, list(outputs))
        yield
