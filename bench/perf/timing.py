"""Instruments for one call: its wall times, Dr.Jit's kernel records, the kernel's flops, Mesa's time inside GL."""

from __future__ import annotations

import dataclasses
import re
import statistics
import time
from collections.abc import Callable
from typing import Any


@dataclasses.dataclass
class Timing:
    """Wall times of a first call and of the repeated calls after it, in seconds."""

    first_s: float
    runs_s: list[float]
    exec_s: list[float] = dataclasses.field(default_factory=list)  # Dr.Jit kernel execution (kernel history)

    @property
    def median_s(self) -> float:
        """The median of the repeated calls: the first call (JIT compilation) is reported apart."""
        return statistics.median(self.runs_s)


def time_calls(fn: Callable[[], Any], runs: int, history: bool = False) -> tuple[Timing, list[dict]]:
    """Time a first call, then ``runs`` more; with ``history`` also Dr.Jit's kernel records of each call."""
    import drjit as dr

    records: list[dict] = []
    walls, execs = [], []
    if history:
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        dr.kernel_history()
    try:
        out = None
        for i in range(runs + 1):
            start = time.perf_counter()
            out = fn()
            walls.append(time.perf_counter() - start)
            if history:
                jit = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
                execs.append(sum(k["execution_time"] for k in jit) / 1e3)  # ms -> s
                if i == 0:
                    records = jit
        del out
    finally:
        if history:
            dr.set_flag(dr.JitFlag.KernelHistory, False)
    return Timing(walls[0], walls[1:], execs[1:]), records


_FLOP_WEIGHTS = {"fadd": 1, "fsub": 1, "fmul": 1, "fdiv": 1, "llvm.fma": 2, "llvm.sqrt": 1, "llvm.x86.avx.rsqrt": 1}


def ir_flops(ir: str) -> int:
    """Floating-point operations per lane in the loop body of a Dr.Jit LLVM kernel (weights in ``_FLOP_WEIGHTS``).

    Counted in the compiled kernel rather than by hand, so that the fraction of
    the arithmetic peak follows whatever the kernel really computes.
    """
    body = ir.split("\nbody:", 1)[-1].split("\nsuffix:", 1)[0]
    total = 0
    for line in body.splitlines():
        m = re.search(r"=\s+(?:(fadd|fsub|fmul|fdiv)\b|call [^@]*@(llvm\.fma|llvm\.sqrt|llvm\.x86\.avx\.rsqrt))", line)
        if m and "float" in line:
            total += _FLOP_WEIGHTS[m.group(1) or m.group(2)]
    return total


def mesa_in_gl(fn: Callable[[], Any]) -> tuple[Callable[[], Any], list[float]]:
    """``fn`` wrapped to record, per call, the seconds Mesa spends inside GL (``bench.gl.mesa.gl_seconds``).

    Mesa's whole call includes PyOpenGL's Python overhead; the time inside GL
    alone is what its pipeline itself costs.
    """
    from bench.gl.mesa import gl_seconds

    per_call: list[float] = []

    def call():
        before = gl_seconds()
        try:
            return fn()
        finally:
            per_call.append(gl_seconds() - before)

    return call, per_call
