"""What bounds the GL kernel on this machine: measured memory bandwidth and FMA throughput, and a roofline.

``light_vertices`` reads 24 bytes per vertex (position and normal, float32)
and writes 60 (five (N, 3) float32 terms); per vertex-light that is 84 / L
bytes at L lights, besides the IR's flops per vertex-light (``ir_flops``).
Whichever of bytes / bandwidth and flops / FMA rate is larger bounds its
time per vertex-light (a roofline).  Both rates are measured here, with
Dr.Jit on all cores as the kernel runs, so the bound is what code Dr.Jit
generates on this machine can reach (the nominal peak of ``machine_info``
counts FMA units and a clock a VM may not deliver):

* ``stream_bandwidth``: the triad c = a s + b on float32 arrays far larger
  than the caches, 12 bytes per element (two reads, one write);
* ``fma_throughput``: a kernel of independent FMA chains on an array that
  fits in the caches, 2 flops per FMA.

The arithmetic bound counts flops at that rate; the kernel's instructions are
not all FMAs (single-flop multiplies and adds, and compares, selects, min /
max and mask logic: GL's clamps, spot cutoffs and per-light branches), so the
issue bound counts its vector instructions, one FMA slot each, and says how
much of the arithmetic bound its mix allows at all.

``zero_copy_calls`` gives the kernel two ways to be called on the same
vertices: through ``light_vertices``' NumPy contract ((N, 3) arrays in, the
five interleaved (N, 3) terms out, copied to NumPy), and through
``light_terms`` on Dr.Jit arrays already on the device, its five planar
``Color3f`` terms left there (evaluated): what image shading can use.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

BYTES_PER_VERTEX = {"in": 24, "out": 60}  # float32 position + normal; five RGB float32 terms
STREAM_ELEMENTS = 1 << 25  # 128 MiB per float32 array: far beyond any cache
FMA_ELEMENTS = 1 << 18  # 1 MiB: within the caches
FMA_CHAINS, FMA_DEPTH = 8, 64  # independent chains (cover the FMA latency) x FMAs in each


def stream_bandwidth(runs: int = 5) -> dict[str, Any]:
    """GB/s of the triad c = a s + b over ``STREAM_ELEMENTS`` float32 (Dr.Jit, every core); median of ``runs``."""
    import drjit as dr
    import mitsuba as mi

    a = dr.arange(mi.Float, STREAM_ELEMENTS)  # real memory: a constant array would be a literal, never read
    b = a * 0.5
    s = dr.opaque(mi.Float, 3.0)
    dr.eval(a, b)
    times = []
    for _ in range(runs + 1):  # the first call compiles
        start = time.perf_counter()
        c = dr.fma(a, s, b)
        dr.eval(c)
        dr.sync_thread()
        times.append(time.perf_counter() - start)
        del c
    median = statistics.median(times[1:])
    return {"bytes": 12 * STREAM_ELEMENTS, "median_s": median, "gb_per_s": 12 * STREAM_ELEMENTS / median / 1e9}


def fma_throughput(runs: int = 7) -> dict[str, Any]:
    """GFLOP/s of ``FMA_CHAINS`` independent chains of ``FMA_DEPTH`` FMAs per element (Dr.Jit, every core).

    The fastest of ``runs`` calls (a peak is what the machine can do, not what
    it did while busy); each call includes its kernel launch and tracing.
    """
    import drjit as dr
    import mitsuba as mi

    x = dr.arange(mi.Float, FMA_ELEMENTS) * 1e-7
    dr.eval(x)
    m, c = dr.opaque(mi.Float, 0.999), dr.opaque(mi.Float, 1e-3)
    times = []
    for _ in range(runs + 1):
        start = time.perf_counter()
        chains = [x + k for k in range(FMA_CHAINS)]
        for _ in range(FMA_DEPTH):
            chains = [dr.fma(v, m, c) for v in chains]
        total = chains[0]
        for v in chains[1:]:
            total = total + v
        dr.eval(total)
        dr.sync_thread()
        times.append(time.perf_counter() - start)
    flops = 2 * FMA_CHAINS * FMA_DEPTH * FMA_ELEMENTS
    best = min(times[1:])
    return {"flops": flops, "min_s": best, "median_s": statistics.median(times[1:]), "gflops": flops / best / 1e9,
            "note": "the fastest call, launch and tracing included: a lower bound of the FMA rate"}  # fmt: skip


def roofline(
    flops_per_vl: float,
    lights: int,
    bandwidth_gb_s: float,
    fma_gflops: float,
    instructions: dict[str, int] | None = None,
) -> dict[str, Any]:
    """The kernel's bound per vertex-light at ``lights`` lights: memory time, arithmetic time, the larger rules.

    With ``instructions`` (the kernel's vector instructions per vertex by kind, ``ir_instructions``) also the
    issue bound: the FMA rate measured is 2 flops an instruction slot, so the kernel's ``flop`` + ``other``
    instructions, one slot each, take ``issue_ns``; ``flop_share_of_slots`` = flops / (2 slots) is the largest
    fraction of the arithmetic bound a kernel of this mix can reach.  (A core with more vector ports than FMA
    ones issues some of the others beside the FMAs, so a kernel can run a little above its issue bound.)
    """
    bytes_per_vl = (BYTES_PER_VERTEX["in"] + BYTES_PER_VERTEX["out"]) / lights
    memory_ns = bytes_per_vl / bandwidth_gb_s
    arithmetic_ns = flops_per_vl / fma_gflops
    bound_ns = max(memory_ns, arithmetic_ns)
    out = {
        "lights": lights,
        "bytes_per_vertex_light": bytes_per_vl,
        "flops_per_vertex_light": flops_per_vl,
        "memory_ns": memory_ns,
        "arithmetic_ns": arithmetic_ns,
        "bound": "memory" if memory_ns >= arithmetic_ns else "arithmetic",
        "bound_mvl_per_s": 1e3 / bound_ns,
    }
    if instructions:
        slots_per_vl = (instructions["flop"] + instructions["other"]) / lights
        out["instructions_per_vertex_light"] = {kind: n / lights for kind, n in instructions.items()}
        out["issue_ns"] = slots_per_vl / (fma_gflops / 2)
        out["issue_mvl_per_s"] = 1e3 / out["issue_ns"]
        out["flop_share_of_slots"] = flops_per_vl / (2 * slots_per_vl)
    return out


def zero_copy_calls(args: tuple) -> tuple[Callable[[], Any], Callable[[], Any]]:
    """The kernel on the workload ``args`` through the NumPy contract, and through Dr.Jit arrays in and out."""
    import drjit as dr

    from bench.gl import light_terms, light_vertices
    from bench.gl.kernel import vector3

    positions, normals, lights, material, model = args

    p, n = vector3(positions), vector3(normals)
    dr.eval(p, n)  # on the device before any call is timed

    def numpy_contract():
        return light_vertices(positions, normals, lights, material, model)

    def zero_copy():
        out = light_terms(p, n, lights, material, model)
        dr.eval(out)
        dr.sync_thread()
        return out

    return numpy_contract, zero_copy


def measure_bound(cfg, flops: dict[int, dict], progress: Callable[[str], None]) -> dict[str, Any]:
    """Bandwidth, FMA rate, the roofline at ``cfg.headline_lights``, and the zero-copy path against NumPy.

    The zero-copy pair is timed interleaved with the NumPy contract and the
    NumPy baseline on ``cfg.headline_size`` vertices (``time_rounds``), so the
    ratios come from the same rounds.
    """
    import functools

    from bench.tools.perf.baseline import numpy_light_vertices
    from bench.tools.perf.timing import pair_ratios, ratio_stats, time_rounds
    from bench.tools.perf.workloads import workload

    progress("memory bandwidth and FMA rate")
    bandwidth, fma = stream_bandwidth(), fma_throughput()
    lights, size = cfg.headline_lights, cfg.headline_size
    per_vl = flops.get(lights, {}).get("per_vertex_light")
    instructions = flops.get(lights, {}).get("instructions")
    progress(f"zero-copy kernel: {size:.0e} vertices x {lights} lights")
    w = workload(size, lights, seed=size + lights)
    contract, zero_copy = zero_copy_calls(w.args)
    sides = [contract, zero_copy, functools.partial(numpy_light_vertices, *w.args)]
    (t_contract, _), (t_zero, _), (t_numpy, _) = time_rounds(sides, cfg.runs)
    out: dict[str, Any] = {
        "bandwidth": bandwidth,
        "fma": fma,
        "n": size,
        "lights": lights,
        "numpy_contract": {"median_s": t_contract.median_s, "mvl_per_s": size * lights / t_contract.median_s / 1e6},
        "zero_copy": {"median_s": t_zero.median_s, "mvl_per_s": size * lights / t_zero.median_s / 1e6},
        "zero_copy_over_contract": ratio_stats(pair_ratios(t_contract.runs_s, t_zero.runs_s)),
        "numpy_over_zero_copy": ratio_stats(pair_ratios(t_numpy.runs_s, t_zero.runs_s)),
        "numpy_over_contract": ratio_stats(pair_ratios(t_numpy.runs_s, t_contract.runs_s)),
    }
    if per_vl is not None:
        roof = roofline(per_vl, lights, bandwidth["gb_per_s"], fma["gflops"], instructions)
        roof["zero_copy_fraction_of_bound"] = out["zero_copy"]["mvl_per_s"] / roof["bound_mvl_per_s"]
        roof["contract_fraction_of_bound"] = out["numpy_contract"]["mvl_per_s"] / roof["bound_mvl_per_s"]
        if "issue_mvl_per_s" in roof:
            roof["zero_copy_fraction_of_issue_bound"] = out["zero_copy"]["mvl_per_s"] / roof["issue_mvl_per_s"]
        numpy_mvl = size * lights / t_numpy.median_s / 1e6
        roof["numpy_mvl_per_s"] = numpy_mvl
        roof["largest_over_numpy"] = roof["bound_mvl_per_s"] / numpy_mvl  # the speed-up the bound allows
        out["roofline"] = roof
    return out
