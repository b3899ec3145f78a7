"""Instruments: wall times of calls timed alone or interleaved (and their ratios), new interpreters run and
timed, Dr.Jit's kernel records, the kernel's flops, Mesa's time inside GL."""

from __future__ import annotations

import dataclasses
import json
import re
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

CHILD_TIMEOUT_S = 1200


@dataclasses.dataclass(frozen=True)
class Child:
    """A finished new interpreter: its standard output, and when it was spawned and seen ending, in seconds on the
    system's monotonic clock (``monotonic``), which every process on the machine shares."""

    stdout: str
    spawned: float
    ended: float

    @property
    def seconds(self) -> float:
        return self.ended - self.spawned

    def last_json(self) -> Any:
        """The JSON document on the last line of its output (the children print theirs last)."""
        return json.loads(self.stdout.strip().splitlines()[-1])


def monotonic() -> float:
    """CLOCK_MONOTONIC in seconds: one clock for this process and its children."""
    return time.clock_gettime(time.CLOCK_MONOTONIC)


def run_child(args: Sequence[str], what: str, env: Mapping[str, str] | None = None,
              timeout: float = CHILD_TIMEOUT_S) -> Child:  # fmt: skip
    """``python ARGS`` in a new interpreter, output captured; RuntimeError naming ``what``, the exit status and the
    last line of its standard error if it fails."""
    spawned = monotonic()
    proc = subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env, timeout=timeout)
    ended = monotonic()
    if proc.returncode != 0:
        raise RuntimeError(f"{what} failed (exit status {proc.returncode}): {proc.stderr.strip().splitlines()[-1:]}")
    return Child(proc.stdout, spawned, ended)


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


def time_rounds(
    fns: Sequence[Callable[[], Any]], runs: int, history: Sequence[bool] = (), warmup: bool = True
) -> list[tuple[Timing, list[dict]]]:
    """Time ``fns`` interleaved: a first call of each (``warmup``), then ``runs`` rounds of one call each, in order.

    Round-robin (A B A B ..., or A B C A B C ...) so that whatever else the
    machine does slows every side alike, and the calls of a round can be
    divided pairwise (``pair_ratios``).  ``history[i]`` also keeps Dr.Jit's
    kernel records of ``fns[i]`` (its first call's, and each call's kernel
    execution time).  Without ``warmup`` the first round is timed like the
    others and ``first_s`` is that round's.
    """
    import drjit as dr

    keep = [i < len(history) and bool(history[i]) for i in range(len(fns))]
    walls: list[list[float]] = [[] for _ in fns]
    execs: list[list[float]] = [[] for _ in fns]
    records: list[list[dict]] = [[] for _ in fns]
    if any(keep):
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        dr.kernel_history()  # drop what came before
    try:
        for r in range(runs + int(warmup)):
            for i, fn in enumerate(fns):
                start = time.perf_counter()
                out = fn()
                walls[i].append(time.perf_counter() - start)
                del out
                if any(keep):
                    jit = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]  # drained every call
                    if keep[i]:
                        execs[i].append(sum(k["execution_time"] for k in jit) / 1e3)  # ms -> s
                        if r == 0:
                            records[i] = jit
    finally:
        if any(keep):
            dr.set_flag(dr.JitFlag.KernelHistory, False)
    skip = int(warmup)
    return [(Timing(w[0], w[skip:], e[skip:]), rec) for w, e, rec in zip(walls, execs, records)]


def time_calls(fn: Callable[[], Any], runs: int, history: bool = False) -> tuple[Timing, list[dict]]:
    """Time a first call, then ``runs`` more; with ``history`` also Dr.Jit's kernel records of each call."""
    return time_rounds([fn], runs, [history])[0]


@dataclasses.dataclass
class PairTiming:
    """Two callables timed interleaved (``time_pair``): each one's timing and the per-pair time ratios a / b."""

    a: Timing
    b: Timing

    @property
    def ratios(self) -> list[float]:
        """Wall time of a over that of b, round by round."""
        return pair_ratios(self.a.runs_s, self.b.runs_s)

    @property
    def stats(self) -> dict[str, Any]:
        """``ratio_stats`` of the per-pair ratios."""
        return ratio_stats(self.ratios)


def time_pair(a: Callable[[], Any], b: Callable[[], Any], runs: int, warmup: bool = True) -> PairTiming:
    """``a`` and ``b`` timed A B A B ... (``time_rounds``): both medians, and per-pair ratios a / b."""
    (ta, _), (tb, _) = time_rounds([a, b], runs, warmup=warmup)
    return PairTiming(ta, tb)


def pair_ratios(num_s: Sequence[float], den_s: Sequence[float]) -> list[float]:
    """``num_s[i] / den_s[i]``: times of the same round divided, so that a slow round slows both."""
    if len(num_s) != len(den_s):
        raise ValueError(f"pair_ratios: {len(num_s)} against {len(den_s)} times")
    return [n / d for n, d in zip(num_s, den_s)]


def ratio_stats(ratios: Sequence[float]) -> dict[str, Any]:
    """The median of per-pair ratios and their spread: min, max and quartiles (``statistics.quantiles``, inclusive)."""
    if not ratios:
        raise ValueError("ratio_stats: no ratios")
    values = sorted(float(r) for r in ratios)
    q1, _, q3 = statistics.quantiles(values, n=4, method="inclusive") if len(values) > 1 else values * 3
    return {
        "median": statistics.median(values),
        "min": values[0],
        "max": values[-1],
        "q1": q1,
        "q3": q3,
        "pairs": len(values),
        "per_pair": [float(r) for r in ratios],  # in round order
    }


_FLOP_WEIGHTS = {"fadd": 1, "fsub": 1, "fmul": 1, "fdiv": 1, "llvm.fma": 2, "llvm.sqrt": 1, "llvm.x86.avx.rsqrt": 1}
# Vector instructions that move no data but take an execution slot as an arithmetic one does (compares, selects,
# min / max, mask logic, rounding, conversions, integer arithmetic); loads, broadcasts and bitcasts are apart.
_SLOT_OPERATIONS = (
    "fcmp", "select", "fneg", "and", "or", "xor", "icmp", "add", "sub", "shl", "ashr", "lshr", "sext", "zext",
    "sitofp", "fptosi", "uitofp", "fptoui", "llvm.maximum", "llvm.minimum", "llvm.maxnum", "llvm.minnum",
    "llvm.floor", "llvm.ceil", "llvm.trunc", "llvm.x86.avx.blendv",
)  # fmt: skip
_INSTRUCTION = re.compile(r"=\s+(?:call [^@]*@([\w.]+?)(?:\.v\d+\w+|\.ps\.\d+)?\(|([a-z]+)\b)")


def _body(ir: str) -> list[str]:
    """The loop body of a Dr.Jit LLVM kernel's IR, line by line (the prefix and suffix run once per block)."""
    return ir.split("\nbody:", 1)[-1].split("\nsuffix:", 1)[0].splitlines()


def ir_flops(ir: str) -> int:
    """Floating-point operations per lane in the loop body of a Dr.Jit LLVM kernel (weights in ``_FLOP_WEIGHTS``).

    Counted in the compiled kernel rather than by hand, so that the fraction of
    the arithmetic peak follows whatever the kernel really computes.
    """
    return sum(_FLOP_WEIGHTS[op] * n for op, n in ir_instructions(ir)["counts"].items() if op in _FLOP_WEIGHTS)


def ir_instructions(ir: str) -> dict[str, Any]:
    """The vector instructions per lane in a Dr.Jit LLVM kernel's loop body, by kind.

    ``flop``: those that compute flops (``_FLOP_WEIGHTS``; an FMA is one
    instruction of two flops); ``other``: the rest that take an execution
    slot (``_SLOT_OPERATIONS``); ``counts``: every operation's count (float
    ones only for the flop kinds).  A flop rate measured with FMAs alone,
    2 flops an instruction, bounds a kernel of this mix at
    flops / (2 (flop + other)) of it: what the kernel's instructions, not
    its flops, allow.
    """
    counts: dict[str, int] = {}
    for line in _body(ir):
        m = _INSTRUCTION.search(line)
        if not m or not re.search(r"<\d+ x ", line):  # scalar code: the uniforms' loads and addresses
            continue
        op = m.group(1) or m.group(2)
        if op in _FLOP_WEIGHTS and "float" not in line:
            continue
        counts[op] = counts.get(op, 0) + 1
    flop = sum(n for op, n in counts.items() if op in _FLOP_WEIGHTS)
    other = sum(n for op, n in counts.items() if op in _SLOT_OPERATIONS)
    return {"flop": flop, "other": other, "counts": counts}


def mesa_in_gl(fn: Callable[[], Any]) -> tuple[Callable[[], Any], list[float]]:
    """``fn`` wrapped to record, per call, the seconds Mesa spends inside GL (``bench.opengl.mesa.gl_seconds``).

    Mesa's whole call includes PyOpenGL's Python overhead; the time inside GL
    alone is what its pipeline itself costs.
    """
    from bench.opengl.mesa import gl_seconds

    per_call: list[float] = []

    def call():
        before = gl_seconds()
        try:
            return fn()
        finally:
            per_call.append(gl_seconds() - before)

    return call, per_call
