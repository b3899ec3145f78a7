"""Command-line pieces every ``run-bench`` command shares: one-line option errors and the option types.

A bad option is bad input like a bad file: one printable line naming the
option, exit status 2 (``OneLineParser``), never argparse's usage block.
"""

from __future__ import annotations

import argparse
import re
import sys
from typing import NoReturn

from bench.messages import one_line, truncate

EXIT_BAD_INPUT = 2
# --precision: the arithmetic an image is held to (bench.gl.pixel_check.tolerance gives each its bound)
PRECISIONS = ("float32", "highp", "mediump")


class OneLineParser(argparse.ArgumentParser):
    """argparse whose errors are one line, ``run-bench: --spp: expected ...``, with exit status 2."""

    def error(self, message: str) -> NoReturn:
        message = re.sub(r"^argument (?:[^ :]+/)?([^ :]+): ", r"\1: ", message)  # "argument -o/--out: " -> "--out: "
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: {one_line(message)} (see {self.prog} --help)\n")


def bad_input(prog: str, message: object) -> int:
    """Print ``message`` as the one line of bad input, ``prog: ...``, on stderr; the exit status to return (2)."""
    print(f"{prog}: {one_line(message)}", file=sys.stderr)
    return EXIT_BAD_INPUT


def shown(text: str) -> str:
    """An option's value as a message quotes it: repr (printable), cut to 40 characters."""
    return truncate(repr(text[:41]), 43) if len(text) > 40 else repr(text)


def resolution(text: str) -> tuple[int, int]:
    """WIDTHxHEIGHT, e.g. 256x256 (the range is checked where it is used)."""
    m = re.fullmatch(r"([0-9]{1,9})[xX]([0-9]{1,9})", text)
    if not m:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 256x256, got {shown(text)}")
    return int(m.group(1)), int(m.group(2))


def integer(text: str) -> int:
    """A decimal integer of bounded length (Python's int() reads at most 4300 digits)."""
    if not re.fullmatch(r"[+-]?[0-9]{1,4000}", text.strip()):
        raise argparse.ArgumentTypeError(f"expected an integer, got {shown(text)}")
    return int(text)


def number(text: str) -> float:
    """A finite or infinite decimal number (the range is checked where it is used)."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {shown(text)}") from None
