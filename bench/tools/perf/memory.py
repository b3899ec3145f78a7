"""Peak memory of one call: /proc/self/status VmHWM after resetting it through /proc/self/clear_refs.

tracemalloc would miss what Dr.Jit allocates, so the resident set is read instead.
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
from collections.abc import Callable
from pathlib import Path
from typing import Any


def _status_kib(key: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1])
    raise KeyError(key)


def _reset_peak() -> bool:
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        return False
    return True


def _release_free_memory() -> None:
    """Empty Dr.Jit's allocation cache and hand free heap pages back to the system (glibc malloc_trim)."""
    import drjit as dr

    gc.collect()
    dr.sync_thread()
    dr.flush_malloc_cache()
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).malloc_trim(0)


def peak_memory_mib(fn: Callable[[], Any]) -> float | None:
    """Resident memory that one call of ``fn`` adds at its peak, in MiB (None where it cannot be read).

    Dr.Jit's allocation cache is emptied and free heap pages are released
    first, so memory Dr.Jit allocates shows up too; the inputs count as
    already there.
    """
    _release_free_memory()
    if not _reset_peak():
        return None
    base = _status_kib("VmRSS")
    result = fn()
    peak = _status_kib("VmHWM")
    del result
    return max(peak - base, 0) / 1024
