"""Will a run fit the machine?  An estimate of a scene's peak memory, checked before rendering starts.

``run_scene`` holds, per pixel, the G-buffer (float64, 136 bytes), GL's
terms, the physical terms with their standard errors (float64, 480 bytes),
the report's images (330 bytes) and, at its peak, one stage's working set:
one term's bootstrap replicas (384 bytes), a band of FLIP's layers, the
calibration's design matrix, the ladder's current rung: about
``BYTES_PER_PIXEL`` beside the wavefronts below.  Measured by ``run-bench
perf`` (peak resident memory of the whole process, eight-lights.toml at 16
spp, 4 M lanes at each size): 0.90 GB at 512 x 512, 1.99 GB at 1024 x 1024,
6.61 GB at 2048 x 2048, so 1.4 to 1.5 kB a pixel and 0.45 GB beside them (the
interpreter and libraries 130 MiB, the wavefront about 75 B a lane).  The
path tracer renders wavefronts of ``lanes`` samples (``render_samples``:
``max(pixels, min(pixels x spp, MAX_LANES))``), each lane holding a ray, a
sampler and the integrator's state in Dr.Jit's arrays; tessellation, the
Mitsuba meshes and their BVH cost about ``BYTES_PER_TRIANGLE`` (measured:
250 B for a 2-million-triangle sphere).  The estimate rounds each up: 1.1
to 1.4 times the measured peaks (``run-bench perf`` checks it each run).
"""

from __future__ import annotations

import ctypes
import os
from pathlib import Path

from bench.physical.render import MAX_LANES
from bench.scene import SceneError

BASE_BYTES = 256 << 20  # the interpreter, Dr.Jit, Mitsuba and their compiled kernels
BYTES_PER_PIXEL = 3 << 9  # 1.5 KiB: the estimate 2.4 GB at 1024 x 1024, 16 spp, against 2.0 GB measured
BYTES_PER_LANE = 128
BYTES_PER_TRIANGLE = 512


M_MMAP_THRESHOLD = -3  # glibc's mallopt parameter
LARGE_PIXELS = 1 << 20  # from 1024 x 1024 on, memory is what limits a run
MMAP_THRESHOLDS = (32 << 20, 4 << 20)  # below LARGE_PIXELS (glibc's own highest), and from it on


def map_large_blocks(pixels: int) -> bool:
    """Set glibc's mmap threshold for a scene of ``pixels``: the size above which a block gets its own mapping,
    handed back to the system when freed.

    glibc raises its threshold (128 KiB at first) to the largest block freed so far, up to 32 MiB, so a
    1024 x 1024 run's 12 and 24 MiB arrays come from the heap, whose freed blocks stay resident between
    stages: 0.25 kB a pixel more at the peak (measured, eight-lights.toml at 1024 x 1024, 16 spp: 2.15
    against 1.90 kB with 4 MiB).  Fresh mappings cost page faults, though: at 512 x 512 a 4 MiB threshold
    made the comparison a third slower, so below ``LARGE_PIXELS`` the threshold is glibc's highest, where
    its own would settle.  The arrays and their numbers are the same either way.  True where applied
    (glibc); elsewhere nothing changes.
    """
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # not glibc (macOS, musl without mallopt)
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLDS[pixels >= LARGE_PIXELS]) == 1


class ResourceError(SceneError):
    """A run would not fit the machine; the message names the scene file and says what to lower."""


def lanes(pixels: int, spp: int) -> int:
    """Samples per wavefront of ``render_samples``: k samples of every pixel at once, k >= 1."""
    k = max(1, min(spp, MAX_LANES // max(pixels, 1)))
    return pixels * k


def estimate_bytes(resolution: tuple[int, int], spp: int, triangles: int) -> int:
    """Peak memory of ``run_scene`` for a scene of ``triangles`` rendered at ``resolution`` with ``spp`` (bytes)."""
    pixels = resolution[0] * resolution[1]
    return BASE_BYTES + pixels * BYTES_PER_PIXEL + lanes(pixels, spp) * BYTES_PER_LANE + triangles * BYTES_PER_TRIANGLE


def available_bytes() -> int | None:
    """Memory a new allocation can have now: MemAvailable of /proc/meminfo, else physical memory (None if unknown)."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(
    where: str, resolution: tuple[int, int], spp: int, triangles: int, available: int | None = None
) -> int:
    """Raise ResourceError naming ``where`` (the scene file) if the run would not fit; returns the estimate."""
    need = estimate_bytes(resolution, spp, triangles)
    free = available_bytes() if available is None else available
    if free is not None and need > free:
        width, height = resolution
        scale = (max(free - BASE_BYTES - triangles * BYTES_PER_TRIANGLE, 0) / max(need - BASE_BYTES, 1)) ** 0.5
        hint = f"e.g. --resolution {max(int(width * scale), 1)}x{max(int(height * scale), 1)}"
        raise ResourceError(
            f"{where}: camera.resolution: rendering {width}x{height} ({triangles} triangles) needs about "
            f"{need / 2**30:.1f} GiB of memory, {free / 2**30:.1f} GiB are available; render smaller ({hint})"
        )
    return need
