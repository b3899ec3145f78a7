"""Writing files so that no reader ever sees half of one, and no interrupt leaves a temporary one behind.

``atomic_path`` yields the temporary path to write (by any library) and renames
it into place when the block succeeds, or removes it when it fails;
``write_text`` and ``write_bytes`` are the common cases.  Files are made
world-readable (0644): results are for sharing, and ``mkstemp`` would leave
them private.

Interrupts: inside ``interrupts_raise()`` SIGINT and SIGTERM raise
``Interrupted`` in the main thread, so every ``finally`` that removes a
temporary file runs (without a handler SIGTERM kills the process on the
spot).  ``Interrupted`` is a ``BaseException``, like ``KeyboardInterrupt``, so
no ``except Exception`` swallows it.  Once one is raised, later signals are
ignored: the clean-up it triggers is not cut short.  ``uninterrupted()`` holds
a signal back until its block is done, for steps that must not stop half-way
(creating a temporary file and noting its name; swapping outputs into place).
"""

from __future__ import annotations

import os
import signal
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from bench.base.messages import shown_path

INTERRUPT_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived; the process should clean up and exit with ``exit_code`` (128 + signal)."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = signum

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


class _InterruptState:
    installed = 0  # nesting depth of interrupts_raise
    critical = 0  # nesting depth of uninterrupted (main thread only)
    pending: int | None = None  # a signal held back by uninterrupted
    raised = False  # an Interrupted is unwinding: ignore further signals


_state = _InterruptState()


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _raise(signum: int) -> None:
    _state.raised = True
    raise Interrupted(signum)


def _handler(signum: int, _frame: object) -> None:
    if _state.raised:
        return
    if _state.critical:
        _state.pending = _state.pending or signum
        return
    _raise(signum)


@contextmanager
def interrupts_raise() -> Iterator[None]:
    """Within the block SIGINT and SIGTERM raise ``Interrupted``; the previous handlers come back after it.

    Python runs signal handlers in the main thread only, so elsewhere this does nothing.
    """
    if not _in_main_thread():
        yield
        return
    previous = {s: signal.signal(s, _handler) for s in INTERRUPT_SIGNALS} if not _state.installed else {}
    _state.installed += 1
    try:
        yield
    finally:
        _state.installed -= 1
        if not _state.installed:
            for s, h in previous.items():
                signal.signal(s, h)
            _state.raised, _state.pending = False, None


@contextmanager
def uninterrupted() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back until the block is done; a held signal raises ``Interrupted`` as it ends."""
    if not _in_main_thread():  # signals interrupt the main thread only
        yield
        return
    _state.critical += 1
    try:
        yield
    finally:
        _state.critical -= 1
        if not _state.critical and _state.pending is not None and not _state.raised:
            signum, _state.pending = _state.pending, None
            _raise(signum)


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` (same suffix) that becomes ``path`` when the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = None
    try:
        with uninterrupted():  # an interrupt between creating the file and naming it would leave it behind
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}", dir=path.parent)
            os.close(fd)
        yield Path(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8, newlines as given) atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8", newline="\n")
    return Path(path)


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def read_limited(path: Path, limit: int, what: str, error: type[Exception]) -> bytes:
    """The bytes of ``path``, a ``what`` file ("OBJ", "glTF"), or ``error`` in one line naming it: missing,
    unreadable, or larger than ``limit`` bytes (checked before it is read)."""
    shown = shown_path(path)
    try:
        if path.stat().st_size > limit:
            raise error(f"{shown}: the {what} file is larger than the limit {limit >> 20} MiB")
        return path.read_bytes()
    except FileNotFoundError:
        raise error(f"{shown}: no such {what} file") from None
    except (OSError, ValueError) as err:  # ValueError: a NUL character in the name
        raise error(f"{shown}: cannot read the {what} file: {getattr(err, 'strerror', None) or err}") from None
