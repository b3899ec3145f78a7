"""The machine a run measures: its arithmetic peak, and how much of its CPU other processes took meanwhile.

The peak (see docs/perf.md) is what the kernel's GFLOP/s are a fraction of;
the contention is recorded because other processes disturb every timing.
"""

from __future__ import annotations

import math
import os
import re
import time
from pathlib import Path
from typing import Any

FMA_UNITS = 2  # per core, assumed: Zen 2/3/4 and recent Intel cores have two


def machine_info() -> dict[str, Any]:
    """Cores, vector width, clock and the float32 peak: cores x lanes x 2 (FMA) x ``FMA_UNITS`` x clock."""
    cpuinfo = Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").exists() else ""
    flags = set(re.search(r"^flags\s*:(.*)$", cpuinfo, re.M).group(1).split()) if "flags" in cpuinfo else set()
    model = re.search(r"^model name\s*:\s*(.*)$", cpuinfo, re.M)
    mhz = [float(v) for v in re.findall(r"^cpu MHz\s*:\s*([\d.]+)", cpuinfo, re.M)]
    isa, lanes = ("AVX-512", 16) if "avx512f" in flags else ("AVX2", 8) if "avx2" in flags else ("SSE", 4)
    fma = "fma" in flags or "avx512f" in flags
    cores = os.cpu_count() or 1
    clock = max(mhz) if mhz else float("nan")
    peak = cores * lanes * (2 if fma else 1) * FMA_UNITS * clock / 1e3
    return {
        "cpu": model.group(1).strip() if model else "unknown",
        "cores": cores,
        "isa": isa,
        "float32_lanes": lanes,
        "fma": fma,
        "fma_units_per_core": FMA_UNITS,
        "clock_mhz": clock,
        "clock_source": "/proc/cpuinfo 'cpu MHz' (the nominal clock a VM reports; boost not counted)",
        "peak_gflops": peak,
        "memory_gib": os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30,
    }


class CpuShare:
    """CPU seconds that other processes used while this one ran (they disturb the timings)."""

    def __init__(self) -> None:
        self.start = self.cpu_times()

    @staticmethod
    def cpu_times() -> tuple[float, float, float]:
        """This process's CPU seconds (children included), the whole machine's busy seconds, and the wall clock."""
        t = os.times()
        ours = t.user + t.system + t.children_user + t.children_system
        try:
            fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
        except (OSError, ValueError):
            return ours, math.nan, time.monotonic()
        busy = sum(fields[i] for i in (0, 1, 2, 5, 6, 7) if i < len(fields)) / os.sysconf("SC_CLK_TCK")
        return ours, busy, time.monotonic()

    def result(self) -> dict[str, float]:
        """What other processes used since this sampler was made, in seconds and as a share of all cores."""
        ours0, busy0, t0 = self.start
        ours1, busy1, t1 = self.cpu_times()
        others = max((busy1 - busy0) - (ours1 - ours0), 0.0)
        cores = os.cpu_count() or 1
        return {
            "own_cpu_s": ours1 - ours0,
            "other_cpu_s": others,
            "wall_s": t1 - t0,
            "other_share": others / max((t1 - t0) * cores, 1e-9),
            "load_average": list(os.getloadavg()),
        }
