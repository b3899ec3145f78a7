"""``run-bench perf``: how fast the GL kernel and the renders are, against NumPy and Mesa.

One run on one machine measures

* the Dr.Jit fixed-function kernel ``bench.gl.light_vertices`` for N = 1e4 .. 1e7
  vertices and 1, 2, 4, 8, 32 lights, and the same kernel shading a synthetic
  4096 x 4096 G-buffer with 8 lights (whole frame, and in row chunks);
* ``numpy_light_vertices`` below, the same equation in NumPy float32 (planar
  arrays, one pass per light), checked equal to the kernel;
* Mesa's fixed-function pipeline (``bench.gl.mesa``, llvmpipe through PyOpenGL and
  feedback mode) on the same vertices, up to GL_MAX_LIGHTS = 8 lights: the whole
  call, and the time spent inside GL (draw plus feedback) alone;
* Mitsuba path tracing of the full total for every scene in ``scenes/``, with the
  testbench's plugins (modified Phong BSDF, ``glspot``) and with Mitsuba's own
  (``diffuse`` of reflectance Kd, ``spot``), in samples per second;
* the peak resident memory each adds during one call, and JIT start-up: the
  first call with an empty kernel cache, with a warm on-disk cache, and the
  steady state.

Throughput is in M vertex-lights per second (vertices x lights / median wall
time of the call, inputs float32 and C-ordered, outputs the five (N, 3) terms).
The workload is the ``eight-lights`` scene: its lights (directional, point and
spot, in eye space; beyond 8 the same eight again, moved), its sphere's
material (shininess 32) and light model (local viewer, clamped), on random
eye-space points with random unit normals.

Flops per vertex-light are counted in the compiled kernel itself: the
floating-point arithmetic instructions of the LLVM IR loop body (add, sub, mul,
div, sqrt, the rsqrt estimate: 1 each; fma: 2; compares, selects, min/max,
conversions, integer and memory operations: 0), divided by the light count, so
per-vertex work is spread over the lights.  The arithmetic peak is cores x
float32 lanes (AVX-512: 16, AVX2: 8, else 4) x 2 (an FMA is two flops) x 2 FMA
units per core (an assumption: Zen 2/3/4 and recent Intel cores have two) x the
clock in /proc/cpuinfo.

What was tried in ``light_vertices`` (profiled with Dr.Jit's kernel history, the
kernel IR and cProfile; kernel time for 1e6 vertices x 8 lights on the 2-core EPYC):

* specialising the kernel on each light's structure (directional or positional,
  spot or not, zero colour products left out), colour products formed on the
  host, the light distance from one rsqrt: 40 -> 26 ms;
* exp2/log2 of the powers without their special cases (same accuracy, a third
  fewer operations): 26 -> 23.5 ms; not kept, as a hand-written polynomial is
  not worth 10 % of this kernel's time;
* per-light constants with Python floats instead of NumPy: per-call overhead at
  32 lights 4.5 -> 3.2 ms;
* no gain, dropped: constant attenuation folded into the colours; writing the
  emission term first; 16-wide LLVM vectors (powers alone 13 % faster, the
  kernel 18 % slower from register spills);
* ``dr.freeze`` (Dr.Jit 1.5.0), which would save the ~1 ms of tracing per call:
  with the light values gathered from one array inside the frozen function, a
  replay at a new size crashed ("free(): invalid pointer"); with opaque scalars
  as inputs, replays returned wrong values in tests/test_gl_kernel.py.  Not used;
* not adopted: planar outputs (~11 % faster, but (N, 3) arrays would become
  transposed views).
What remains at 8 lights: ~16 ms of arithmetic and ~7 ms for storing 15
interleaved floats per vertex (scalar stores: AVX2 has no scatter), which do not
overlap; alone, reading 24 and writing 60 bytes per vertex costs ~10 ns.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import dataclasses
import functools
import gc
import json
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bench.scene import Light, LightModel, Material, Scene
from bench.terms import GL_TERMS

TERMS = GL_TERMS
WORKLOAD_SCENE = Path(__file__).resolve().parents[2] / "scenes" / "eight-lights.toml"
CHECK_TOL = {"rtol": 1e-4, "atol": 1e-5}  # NumPy and Mesa against the kernel, away from cutoff edges
EDGE_TOL = 1e-5  # vertices this close to a spot cutoff or to n . l = 0 are left out of the checks
FMA_UNITS = 2  # per core, assumed (see the module docstring)
MESA_MAX_LIGHTS = 8


@dataclasses.dataclass(frozen=True)
class Config:
    """What one run measures."""

    sizes: tuple[int, ...] = (10_000, 30_000, 100_000, 300_000, 1_000_000, 3_000_000, 10_000_000)
    light_counts: tuple[int, ...] = (1, 2, 4, 8, 32)
    numpy_sizes: tuple[int, ...] = (10_000, 100_000, 1_000_000)
    mesa_sizes: tuple[int, ...] = (10_000, 100_000, 1_000_000)
    max_work: dict[str, float] = dataclasses.field(default_factory=lambda: {"numpy": 1.6e7, "mesa": 1e7})
    runs: int = 5
    image: tuple[int, int] = (4096, 4096)
    image_chunk_rows: int = 512
    image_lights: int = 8
    headline_size: int = 1_000_000
    headline_lights: int = 8
    check_size: int = 100_000
    slope_from: int = 100_000
    scenes: tuple[str, ...] | None = None  # None: every scene in ./scenes
    scene_resolution: tuple[int, int] | None = None
    spp: int = 16
    physical_runs: int = 5
    cold_start: tuple[int, int] = (100_000, 8)

    @classmethod
    def quick(cls) -> Config:
        return cls(
            sizes=(1_000, 10_000),
            light_counts=(1, 8, 32),
            numpy_sizes=(1_000, 10_000),
            mesa_sizes=(1_000, 10_000),
            runs=3,
            image=(512, 512),
            image_chunk_rows=128,
            headline_size=10_000,
            check_size=10_000,
            slope_from=1_000,
            scenes=("point-sphere",),
            scene_resolution=(32, 32),
            spp=4,
            physical_runs=2,
            cold_start=(1_000, 8),
        )


# ---------------------------------------------------------------------------
# The machine


def machine_info() -> dict[str, Any]:
    """Cores, vector width, clock and the resulting float32 arithmetic peak (see the module docstring)."""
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
        t = os.times()
        ours = t.user + t.system + t.children_user + t.children_system
        try:
            fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
        except (OSError, ValueError):
            return ours, math.nan, time.monotonic()
        busy = sum(fields[i] for i in (0, 1, 2, 5, 6, 7) if i < len(fields)) / os.sysconf("SC_CLK_TCK")
        return ours, busy, time.monotonic()

    def result(self) -> dict[str, float]:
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


# ---------------------------------------------------------------------------
# Peak memory: /proc/self/status VmHWM after resetting it through /proc/self/clear_refs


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
    first, so memory Dr.Jit allocates shows up too (tracemalloc would miss it);
    the inputs count as already there.
    """
    _release_free_memory()
    if not _reset_peak():
        return None
    base = _status_kib("VmRSS")
    result = fn()
    peak = _status_kib("VmHWM")
    del result
    return max(peak - base, 0) / 1024


# ---------------------------------------------------------------------------
# Workloads


@dataclasses.dataclass(frozen=True)
class Workload:
    positions: np.ndarray  # (N, 3) float32, eye space
    normals: np.ndarray  # (N, 3) float32, unit
    lights: list[Light]  # eye space
    material: Material
    model: LightModel

    @property
    def args(self) -> tuple:
        return self.positions, self.normals, self.lights, self.material, self.model


def benchmark_lights(count: int) -> tuple[list[Light], Material, LightModel]:
    """``count`` eye-space lights of the eight-lights scene (cycled, each cycle moved), its material and model."""
    from bench.gl import eye_space_lights
    from bench.scene import load_scene
    from bench.scene.camera import eye_from_world

    scene = load_scene(WORKLOAD_SCENE)
    base = eye_space_lights(scene.lights, eye_from_world(scene.camera))
    lights = []
    for i in range(count):
        light, cycle = base[i % len(base)], i // len(base)
        if cycle:
            x, y, z, w = light.position
            light = dataclasses.replace(light, position=(x + 0.25 * cycle * (w or 1.0), y, z, w))
        lights.append(light)
    model = dataclasses.replace(scene.light_model, max_lights=max(count, scene.light_model.max_lights))
    return lights, scene.shapes[0].material, model


def workload(count: int, n_lights: int, seed: int = 0) -> Workload:
    """Random eye-space points in front of the camera with random unit normals, lit by ``benchmark_lights``."""
    rng = np.random.default_rng(seed)
    positions = rng.uniform(-2.0, 2.0, (count, 3)).astype(np.float32)
    positions[:, 2] -= 6.0
    normals = rng.standard_normal((count, 3), dtype=np.float32)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return Workload(positions, normals, *benchmark_lights(n_lights))


def synthetic_gbuffer(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """G-buffer-like eye-space positions and normals, (H*W, 3) float32: a sphere in front of a wall."""
    v, u = np.meshgrid(
        np.linspace(1, -1, height, dtype=np.float32), np.linspace(-1, 1, width, dtype=np.float32), indexing="ij"
    )
    r2 = u * u + v * v
    inside = r2 < 1.0
    bulge = np.sqrt(np.maximum(1.0 - r2, 0.0))
    positions = np.stack([2.0 * u, 2.0 * v, np.where(inside, 2.0 * bulge, 0.0) - 6.0], axis=-1).reshape(-1, 3)
    normals = np.stack([np.where(inside, u, 0.0), np.where(inside, v, 0.0), np.where(inside, bulge, 1.0)], axis=-1)
    return np.ascontiguousarray(positions, dtype=np.float32), np.ascontiguousarray(normals.reshape(-1, 3), np.float32)


# ---------------------------------------------------------------------------
# The NumPy baseline


def _f32(c: Sequence[float]) -> np.ndarray:
    return np.asarray(c[:3], dtype=np.float64).astype(np.float32)[:, None]


def _product(a: Sequence[float], b: Sequence[float]) -> np.ndarray:
    return (np.asarray(a[:3], np.float64) * np.asarray(b[:3], np.float64)).astype(np.float32)[:, None]


def _pow_gl(x: np.ndarray, e: float) -> np.ndarray:
    """x^e in place for x >= 0, with GL's 0^0 = 1."""
    if e == 0:
        x[...] = 1.0
        return x
    return np.power(x, np.float32(e), out=x)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def numpy_light_vertices(
    positions: np.ndarray, normals: np.ndarray, lights: Sequence[Light], material: Material, model: LightModel
) -> dict[str, np.ndarray]:
    """The fixed-function equation of ``bench.gl`` in NumPy float32, for front faces without visibility.

    Planar (3, N) arrays and one vectorised pass per light (about 2.5x faster
    than (N, 3) arrays with einsum dots); returns the same (N, 3) terms as
    ``light_vertices``.
    """
    f32 = np.float32
    p = np.ascontiguousarray(np.asarray(positions, dtype=f32).T)
    n = np.ascontiguousarray(np.asarray(normals, dtype=f32).T)
    n *= 1.0 / np.sqrt(_dot(n, n))
    count = p.shape[1]
    to_eye = -p * (1.0 / np.sqrt(_dot(p, p))) if model.local_viewer else np.array([[0], [0], [1]], f32)
    ambient = np.zeros((3, count), f32) + _product(material.ambient, model.ambient)
    diffuse = np.zeros((3, count), f32)
    specular = np.zeros((3, count), f32)
    for light in lights:
        x, y, z, w = light.position
        scale = None
        if w != 0.0:
            to_light = np.array([[x / w], [y / w], [z / w]], f32) - p
            dist = np.sqrt(_dot(to_light, to_light))
            wi = to_light / dist
            k0, k1, k2 = (
                f32(k) for k in (light.constant_attenuation, light.linear_attenuation, light.quadratic_attenuation)
            )
            scale = 1.0 / (k0 + dist * (k1 + k2 * dist))
        else:
            wi = (np.array([[x], [y], [z]]) / math.sqrt(x * x + y * y + z * z)).astype(f32)
        if light.is_spot:
            s = np.asarray(light.spot_direction, np.float64)
            s = (s / np.linalg.norm(s)).astype(f32)[:, None]
            cos_spot = np.maximum(-_dot(wi, s), f32(0))
            inside = cos_spot >= np.cos(f32(math.radians(light.spot_cutoff)))
            spot = np.where(inside, _pow_gl(cos_spot.copy(), light.spot_exponent), f32(0))
            scale = spot if scale is None else scale * spot
        n_dot_l = _dot(n, wi)
        if model.specular == "blinn":
            h = wi + to_eye
            cos_spec = _dot(n, h) / np.sqrt(_dot(h, h))
        else:
            cos_spec = _dot(2.0 * n_dot_l * n - wi, to_eye)
        spec = np.where(n_dot_l > 0, _pow_gl(np.maximum(cos_spec, f32(0)), material.shininess), f32(0))
        lambert = np.maximum(n_dot_l, f32(0))
        ambient_light = _product(material.ambient, light.ambient)
        if scale is not None:
            spec *= scale
            lambert *= scale
            ambient_light = ambient_light * scale
        ambient += ambient_light
        diffuse += _product(material.diffuse, light.diffuse) * lambert
        specular += _product(material.specular, light.specular) * spec
    emission = np.broadcast_to(_f32(material.emission), (3, count))
    primary = emission + ambient + diffuse
    if model.clamp and model.separate_specular:
        total = np.clip(np.clip(primary, 0, 1) + np.clip(specular, 0, 1), 0, 1)
    elif model.clamp:
        total = np.clip(primary + specular, 0, 1)
    else:
        total = primary + specular
    return {t: np.ascontiguousarray(v.T) for t, v in zip(TERMS, (emission, ambient, diffuse, specular, total))}


def unambiguous(w: Workload) -> np.ndarray:
    """Vertices at least ``EDGE_TOL`` away (in cosine, float64) from every spot cutoff and from n . l = 0.

    At those edges float32 rounding may switch a light's term on or off, so
    implementations may legitimately differ there.
    """
    p = w.positions.astype(np.float64)
    n = w.normals.astype(np.float64)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    ok = np.ones(len(p), dtype=bool)
    for light in w.lights:
        x, y, z, wh = light.position
        to_light = np.array([x, y, z]) / wh - p if wh != 0.0 else np.broadcast_to(np.array([x, y, z]), p.shape)
        wi = to_light / np.linalg.norm(to_light, axis=1, keepdims=True)
        ok &= np.abs(np.einsum("ij,ij->i", n, wi)) > EDGE_TOL
        if light.is_spot:
            s = np.asarray(light.spot_direction, np.float64)
            cos_spot = -wi @ (s / np.linalg.norm(s))
            ok &= np.abs(cos_spot - math.cos(math.radians(light.spot_cutoff))) > EDGE_TOL
    return ok


def compare(got: dict[str, np.ndarray] | np.ndarray, want: dict[str, np.ndarray], w: Workload) -> dict[str, Any]:
    """Check ``got`` (all terms, or Mesa's total alone) against the kernel's ``want`` within ``CHECK_TOL``."""
    got = got if isinstance(got, dict) else {"total": got}
    keep = unambiguous(w)
    worst, passed = 0.0, True
    for term, value in got.items():
        a, b = np.asarray(value, np.float64)[keep], np.asarray(want[term], np.float64)[keep]
        err = np.abs(a - b)
        passed &= bool(np.all(err <= CHECK_TOL["atol"] + CHECK_TOL["rtol"] * np.abs(b)))
        worst = max(worst, float(err.max(initial=0.0)))
    return {
        "passed": passed,
        "max_abs_diff": worst,
        "terms": list(got),
        "vertices": int(keep.sum()),
        "excluded_edge_vertices": int((~keep).sum()),
        **CHECK_TOL,
    }


# ---------------------------------------------------------------------------
# Timing


@dataclasses.dataclass
class Timing:
    """Wall times of a first call and of the repeated calls after it, in seconds."""

    first_s: float
    runs_s: list[float]
    exec_s: list[float] = dataclasses.field(default_factory=list)  # Dr.Jit kernel execution (kernel history)

    @property
    def median_s(self) -> float:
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
    """Floating-point operations per lane in the loop body of a Dr.Jit LLVM kernel (weights in ``_FLOP_WEIGHTS``)."""
    body = ir.split("\nbody:", 1)[-1].split("\nsuffix:", 1)[0]
    total = 0
    for line in body.splitlines():
        m = re.search(r"=\s+(?:(fadd|fsub|fmul|fdiv)\b|call [^@]*@(llvm\.fma|llvm\.sqrt|llvm\.x86\.avx\.rsqrt))", line)
        if m and "float" in line:
            total += _FLOP_WEIGHTS[m.group(1) or m.group(2)]
    return total


def _mesa_in_gl(fn: Callable[[], Any]) -> tuple[Callable[[], Any], list[float]]:
    """``fn`` wrapped to record, per call, the seconds Mesa spends inside GL (``bench.gl.mesa.gl_seconds``)."""
    from bench.gl.mesa import gl_seconds

    per_call: list[float] = []

    def call():
        before = gl_seconds()
        try:
            return fn()
        finally:
            per_call.append(gl_seconds() - before)

    return call, per_call


# ---------------------------------------------------------------------------
# Measurements


def measure_lighting(cfg: Config, progress: Callable[[str], None]) -> tuple[list[dict], dict[int, dict]]:
    """Throughput records of the kernel, NumPy and Mesa, and the kernel's flops per light count."""
    from bench.gl import light_vertices
    from bench.gl.mesa import mesa_available, mesa_light_vertices

    impls: dict[str, tuple[Callable, tuple[int, ...], int]] = {
        "drjit": (light_vertices, cfg.sizes, max(cfg.light_counts)),
        "numpy": (numpy_light_vertices, cfg.numpy_sizes, max(cfg.light_counts)),
    }
    if mesa_available():
        impls["mesa"] = (mesa_light_vertices, cfg.mesa_sizes, MESA_MAX_LIGHTS)
    records, flops = [], {}
    for size in sorted({s for _, sizes, _ in impls.values() for s in sizes}):
        for n_lights in cfg.light_counts:
            w = workload(size, n_lights, seed=size + n_lights)
            for impl, (fn, sizes, max_lights) in impls.items():
                if size not in sizes or n_lights > max_lights or size * n_lights > cfg.max_work.get(impl, math.inf):
                    continue
                progress(f"{impl}: {size:.0e} vertices x {n_lights} lights")
                call = functools.partial(fn, *w.args)
                in_gl: list[float] = []
                if impl == "mesa":
                    timed, in_gl = _mesa_in_gl(call)
                    timing, jit = time_calls(timed, cfg.runs)
                else:
                    timing, jit = time_calls(call, cfg.runs, history=impl == "drjit")
                rec = {
                    "impl": impl,
                    "n": size,
                    "lights": n_lights,
                    "first_s": timing.first_s,
                    "median_s": timing.median_s,
                    "min_s": min(timing.runs_s),
                    "runs": len(timing.runs_s),
                    "mvl_per_s": size * n_lights / timing.median_s / 1e6,
                    "peak_mib": peak_memory_mib(call),
                }
                if impl == "drjit":
                    rec["exec_median_s"] = statistics.median(timing.exec_s)
                    if jit:
                        k = max(jit, key=lambda r: r["size"])
                        rec["first_call"] = {
                            "cache_hit": bool(k.get("cache_hit")),
                            "cache_disk": bool(k.get("cache_disk")),
                            "codegen_ms": k.get("codegen_time"),
                            "backend_ms": k.get("backend_time"),
                        }
                        if n_lights not in flops:
                            per_lane = ir_flops(k["ir"].getvalue())
                            flops[n_lights] = {
                                "per_vertex": per_lane,
                                "per_vertex_light": per_lane / n_lights,
                                "ir_operations": k.get("operation_count"),
                            }
                if in_gl:
                    rec["in_gl_median_s"] = statistics.median(in_gl[1:])
                    rec["in_gl_mvl_per_s"] = size * n_lights / rec["in_gl_median_s"] / 1e6
                records.append(rec)
    return records, flops


def check_implementations(cfg: Config) -> dict[str, dict]:
    """NumPy (every term) and Mesa (the clamped total) against the kernel, on ``cfg.check_size`` vertices."""
    from bench.gl import light_vertices
    from bench.gl.mesa import mesa_available, mesa_light_vertices

    w = workload(cfg.check_size, cfg.headline_lights, seed=1)
    want = light_vertices(*w.args)
    out = {"numpy": compare(numpy_light_vertices(*w.args), want, w)}
    if mesa_available():
        out["mesa"] = compare(mesa_light_vertices(*w.args), want, w)
    return out


def measure_image(cfg: Config, progress: Callable[[str], None]) -> dict[str, Any]:
    """The kernel on a synthetic G-buffer of ``cfg.image`` pixels: whole frame, and in chunks of rows."""
    from bench.gl import light_vertices

    width, height = cfg.image
    lights, material, model = benchmark_lights(cfg.image_lights)
    positions, normals = synthetic_gbuffer(width, height)

    def whole() -> dict[str, np.ndarray]:
        return light_vertices(positions, normals, lights, material, model)

    images = {t: np.zeros((height * width, 3), np.float32) for t in TERMS}  # frame buffers, reused

    def chunked() -> dict[str, np.ndarray]:
        step = cfg.image_chunk_rows * width
        for start in range(0, height * width, step):
            part = light_vertices(
                positions[start : start + step], normals[start : start + step], lights, material, model
            )
            for t in TERMS:
                images[t][start : start + step] = part[t]
        return images

    out: dict[str, Any] = {
        "width": width,
        "height": height,
        "lights": cfg.image_lights,
        "input_mib": 2 * positions.nbytes / 2**20,
    }
    for name, fn in (("whole", whole), ("chunked", chunked)):
        progress(f"image {width}x{height}, {name}")
        timing, _ = time_calls(fn, cfg.runs)
        out[name] = {
            "first_s": timing.first_s,
            "median_s": timing.median_s,
            "min_s": min(timing.runs_s),
            "mvl_per_s": width * height * cfg.image_lights / timing.median_s / 1e6,
            "peak_mib": peak_memory_mib(fn),
        }
    out["chunked"]["chunk_rows"] = cfg.image_chunk_rows
    out["chunked"]["frame_buffers_mib"] = sum(v.nbytes for v in images.values()) / 2**20
    return out


def _cold_start_child(size: int, n_lights: int) -> dict[str, Any]:
    """Run in a fresh process: first call, second call and steady state of the kernel."""
    import drjit as dr

    from bench.gl import light_vertices

    w = workload(size, n_lights)
    timing, jit = time_calls(lambda: light_vertices(*w.args), 5, history=True)
    k = max(jit, key=lambda r: r["size"])
    return {
        "first_s": timing.first_s,
        "second_s": timing.runs_s[0],
        "steady_s": timing.median_s,
        "cache_hit": bool(k.get("cache_hit")),
        "cache_disk": bool(k.get("cache_disk")),
        "codegen_ms": k.get("codegen_time"),
        "backend_ms": k.get("backend_time"),
        "drjit": dr.__version__,
    }


def measure_cold_start(cfg: Config) -> dict[str, Any]:
    """The kernel's JIT start-up in new processes: an empty kernel cache, then the cache that run left on disk."""
    size, n_lights = cfg.cold_start
    out: dict[str, Any] = {"n": size, "lights": n_lights}
    with tempfile.TemporaryDirectory(prefix="drjit-cache-") as cache:
        env = dict(os.environ, DRJIT_CACHE_DIR=cache)
        for name in ("empty_cache", "disk_cache"):
            proc = subprocess.run(
                [sys.executable, "-m", "bench.perf", "--cold-start-child", str(size), str(n_lights)],
                env=env,
                capture_output=True,
                text=True,
                timeout=300,
            )
            if proc.returncode != 0:
                raise RuntimeError(f"cold-start measurement failed: {proc.stderr.strip().splitlines()[-1:]}")
            out[name] = json.loads(proc.stdout.strip().splitlines()[-1])
    return out


def builtin_scene(scene: Scene, meshes: Sequence, environment: Sequence[float] | None, emission: bool):
    """The full render's Mitsuba scene with Mitsuba's own plugins: ``diffuse`` (reflectance Kd) and ``spot``."""
    import mitsuba as mi

    from bench.physical import light_emitter
    from bench.scene.mitsuba import mitsuba_mesh

    d: dict = {"type": "scene"}
    for i, (shape, mesh) in enumerate(zip(scene.shapes, meshes)):
        bsdf = mi.load_dict(
            {"type": "diffuse", "reflectance": {"type": "rgb", "value": list(shape.material.diffuse[:3])}}
        )
        e = list(shape.material.emission[:3])
        emitter = (
            mi.load_dict({"type": "area", "radiance": {"type": "rgb", "value": e}}) if emission and max(e) > 0 else None
        )
        d[f"shape_{i:04d}"] = mitsuba_mesh(mesh, f"shape_{i:04d}", bsdf, emitter)
    for i, light in enumerate(scene.lights):
        em = light_emitter(light, light.diffuse, spot="mitsuba")
        if em is not None:
            d[f"light_{i:02d}"] = em
    if environment is not None and max(environment) > 0:
        d["environment"] = {"type": "constant", "radiance": {"type": "rgb", "value": list(environment)}}
    return mi.load_dict(d)


def measure_physical(cfg: Config, progress: Callable[[str], None]) -> list[dict]:
    """Samples per second of the full path-traced total (``render_terms``' total pass) per scene and plugin set."""
    from bench.physical import PhysicalOptions, build_scene, path_integrator, render_samples, sample_radiance
    from bench.scene import load_scene
    from bench.scene.mitsuba import scene_meshes

    paths = (
        sorted(Path("scenes").glob("*.toml"))
        if cfg.scenes is None
        else [Path("scenes") / f"{s}.toml" for s in cfg.scenes]
    )
    if not paths:
        raise FileNotFoundError("scenes/: no scene files; run from the project folder")
    options = PhysicalOptions()
    integrator = path_integrator(options.max_depth, True)
    out = []
    for path in paths:
        scene = load_scene(path)
        if cfg.scene_resolution:
            scene = dataclasses.replace(
                scene, camera=dataclasses.replace(scene.camera, resolution=cfg.scene_resolution)
            )
        meshes = scene_meshes(scene)
        ambient = scene.light_model.ambient[:3]
        has_area = any(max(s.material.emission[:3]) > 0 for s in scene.shapes)
        gl_lights = [(light, light.diffuse) for light in scene.lights]
        variants = {
            "custom": build_scene(
                scene, meshes, lights=gl_lights, environment=ambient, emission=has_area, options=options
            ),
            "builtin": builtin_scene(scene, meshes, ambient, has_area),
        }
        width, height = scene.camera.resolution
        rec: dict[str, Any] = {
            "scene": path.stem,
            "pixels": width * height,
            "spp": cfg.spp,
            "lights": len(scene.lights),
            "max_depth": options.max_depth,
        }
        for name, mi_scene in variants.items():
            progress(f"physical: {path.stem}, {name} plugins")

            def render(mi_scene=mi_scene, scene=scene):
                passes = {"total": lambda ray, seed, lanes: sample_radiance(mi_scene, integrator, ray, seed, lanes)}
                return render_samples(scene, passes, cfg.spp, 0)

            timing, _ = time_calls(render, cfg.physical_runs)
            rec[name] = {
                "first_s": timing.first_s,
                "median_s": timing.median_s,
                "msamples_per_s": width * height * cfg.spp / timing.median_s / 1e6,
                "peak_mib": peak_memory_mib(render),
            }
        rec["custom_over_builtin"] = rec["custom"]["msamples_per_s"] / rec["builtin"]["msamples_per_s"]
        out.append(rec)
    return out


# ---------------------------------------------------------------------------
# Analysis


def _find(records: list[dict], impl: str, n: int, lights: int) -> dict | None:
    return next((r for r in records if (r["impl"], r["n"], r["lights"]) == (impl, n, lights)), None)


def analyse(records: list[dict], flops: dict[int, dict], machine: dict, cfg: Config) -> dict[str, Any]:
    """Ratios, fraction of the arithmetic peak, and the fitted growth with N and lights."""
    ratios = []
    for r in records:
        if r["impl"] != "drjit":
            continue
        row = {"n": r["n"], "lights": r["lights"]}
        for other in ("numpy", "mesa"):
            o = _find(records, other, r["n"], r["lights"])
            if o:
                row[f"over_{other}"] = r["mvl_per_s"] / o["mvl_per_s"]
        if len(row) > 2:
            ratios.append(row)
    peak = []
    for r in records:
        if r["impl"] == "drjit" and r["lights"] in flops:
            gflops = r["mvl_per_s"] * flops[r["lights"]]["per_vertex_light"] / 1e3
            peak.append(
                {"n": r["n"], "lights": r["lights"], "gflops": gflops, "fraction": gflops / machine["peak_gflops"]}
            )
    kernel = [r for r in records if r["impl"] == "drjit" and r["n"] >= cfg.slope_from]
    slopes = {}
    for n_lights in cfg.light_counts:
        pts = sorted((r["n"], r["median_s"]) for r in kernel if r["lights"] == n_lights)
        if len(pts) >= 2:
            x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
            slopes[n_lights] = float(np.polyfit(x, y, 1)[0])
    linear = None
    if len(kernel) >= 4:
        # t = c + a N + b N L (c: per-call overhead), least squares relative to t
        a = np.array([[1.0, r["n"], r["n"] * r["lights"]] for r in kernel], np.float64)
        t = np.array([r["median_s"] for r in kernel])
        coef, *_ = np.linalg.lstsq(a / t[:, None], np.ones_like(t), rcond=None)
        residual = np.abs(a @ coef - t) / t
        linear = {
            "ms_per_call": coef[0] * 1e3,
            "ns_per_vertex": coef[1] * 1e9,
            "ns_per_vertex_light": coef[2] * 1e9,
            "max_rel_residual": float(residual.max()),
            "points": len(kernel),
        }
    return {"ratios": ratios, "peak": peak, "slope_vs_n": slopes, "linear_fit": linear}


def targets(report: dict[str, Any], cfg: Config) -> list[dict]:
    """The issue's targets, each with its measured value and whether it holds."""
    ana = report["analysis"]
    n, lights = cfg.headline_size, cfg.headline_lights
    out = []

    def add(name: str, value: float | None, goal: str, met: bool | None) -> None:
        out.append({"target": name, "value": value, "goal": goal, "met": met})

    ratio = next((r for r in ana["ratios"] if (r["n"], r["lights"]) == (n, lights)), {})
    for other, goal in (("numpy", 50.0), ("mesa", 5.0)):
        v = ratio.get(f"over_{other}")
        add(
            f"Dr.Jit / {other} ({n:.0e} vertices, {lights} lights)",
            v,
            f">= {goal:g}x",
            None if v is None else v >= goal,
        )
    big = [p for p in ana["peak"] if p["n"] >= min(cfg.headline_size, max(cfg.sizes)) and p["lights"] == lights]
    v = min((p["fraction"] for p in big), default=None)
    add(
        f"fraction of arithmetic peak ({lights} lights, N >= {n:.0e}, lowest)",
        v,
        ">= 25 %",
        None if v is None else v >= 0.25,
    )
    for n_lights, slope in ana["slope_vs_n"].items():
        add(
            f"log-log slope of time vs N ({n_lights} lights, N >= {cfg.slope_from:.0e})",
            slope,
            "0.9 .. 1.1",
            0.9 <= slope <= 1.1,
        )
    img = report["image"]
    add(
        f"{img['width']}x{img['height']} G-buffer, {img['lights']} lights (median)",
        img["whole"]["median_s"],
        "< 2 s",
        img["whole"]["median_s"] < 2.0,
    )
    return out


# ---------------------------------------------------------------------------
# Running, writing, printing


def run(cfg: Config, progress: Callable[[str], None] = lambda _msg: None) -> dict[str, Any]:
    """Every measurement of ``cfg``, as the report dictionary written to perf.json."""
    import drjit as dr
    import mitsuba as mi

    import bench

    started = time.perf_counter()
    cpu = CpuShare()
    machine = machine_info()
    progress("checking NumPy and Mesa against the kernel")
    checks = check_implementations(cfg)
    records, flops = measure_lighting(cfg, progress)
    report: dict[str, Any] = {
        "machine": machine,
        "versions": {
            "drjit": dr.__version__,
            "mitsuba": mi.__version__,
            "numpy": np.__version__,
            "variant": bench.variant(),
            "python": sys.version.split()[0],
        },
        "settings": dataclasses.asdict(cfg),
        "units": {"throughput": "M vertex-lights / s", "time": "s", "memory": "MiB (peak resident memory added)"},
        "checks": checks,
        "lighting": records,
        "flops": {str(k): v for k, v in flops.items()},
        "analysis": analyse(records, flops, machine, cfg),
    }
    report["image"] = measure_image(cfg, progress)
    progress("JIT start-up in new processes")
    report["cold_start"] = measure_cold_start(cfg)
    report["physical"] = measure_physical(cfg, progress)
    report["targets"] = targets(report, cfg)
    report["elapsed_s"] = time.perf_counter() - started
    report["cpu_contention"] = cpu.result()
    report["analysis"]["slope_vs_n"] = {str(k): v for k, v in report["analysis"]["slope_vs_n"].items()}
    return report


def write_json(report: dict[str, Any], path: Path) -> None:
    """Write ``report`` atomically (a temporary file, then os.replace)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".perf-", suffix=".json")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(report, f, indent=1, default=float)
        os.chmod(tmp, 0o644)  # mkstemp makes it private
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


_COLOURS = ("#1b6ca8", "#e07b00", "#2a9d3a", "#c0392b", "#7b4fa0", "#555555")


def _svg_panel(
    x0: float, title: str, xlabel: str, series: list[tuple[str, str, str, list[tuple[float, float]]]]
) -> str:
    """One log-log panel (260 x 200 plot area at x0): series of (label, colour, dash, points)."""
    pts = [p for *_, s in series for p in s]
    if not pts:
        return ""
    lx = [math.log10(p[0]) for p in pts]
    ly = [math.log10(p[1]) for p in pts]
    xlo, xhi = math.floor(min(lx)), math.ceil(max(lx))
    ylo, yhi = math.floor(min(ly)), math.ceil(max(ly))
    xhi, yhi = max(xhi, xlo + 1), max(yhi, ylo + 1)
    w, h, top = 260.0, 200.0, 40.0

    def sx(v: float) -> float:
        return x0 + (math.log10(v) - xlo) / (xhi - xlo) * w

    def sy(v: float) -> float:
        return top + h - (math.log10(v) - ylo) / (yhi - ylo) * h

    out = [
        f'<text x="{x0 + w / 2}" y="20" text-anchor="middle" font-weight="bold">{title}</text>',
        f'<rect x="{x0}" y="{top}" width="{w}" height="{h}" fill="none" stroke="#999"/>',
    ]
    for e in range(xlo, xhi + 1):
        x = sx(10.0**e)
        out.append(f'<line x1="{x:.1f}" y1="{top}" x2="{x:.1f}" y2="{top + h}" stroke="#eee"/>')
        out.append(f'<text x="{x:.1f}" y="{top + h + 14}" text-anchor="middle">1e{e}</text>')
    for e in range(ylo, yhi + 1):
        y = sy(10.0**e)
        out.append(f'<line x1="{x0}" y1="{y:.1f}" x2="{x0 + w}" y2="{y:.1f}" stroke="#eee"/>')
        out.append(f'<text x="{x0 - 4}" y="{y + 4:.1f}" text-anchor="end">{10.0**e:g}</text>')
    out.append(f'<text x="{x0 + w / 2}" y="{top + h + 30}" text-anchor="middle">{xlabel}</text>')
    for i, (label, colour, dash, s) in enumerate(series):
        coords = " ".join(f"{sx(a):.1f},{sy(b):.1f}" for a, b in sorted(s))
        out.append(
            f'<polyline points="{coords}" fill="none" stroke="{colour}" stroke-width="1.8" stroke-dasharray="{dash}"/>'
        )
        y = top + 12 + 14 * i
        out.append(
            f'<line x1="{x0 + w + 6}" y1="{y - 4}" x2="{x0 + w + 24}" y2="{y - 4}" stroke="{colour}" '
            f'stroke-width="1.8" stroke-dasharray="{dash}"/>'
        )
        out.append(f'<text x="{x0 + w + 28}" y="{y}" fill="{colour}">{label}</text>')
    return "\n".join(out)


def write_svg(report: dict[str, Any], path: Path) -> None:
    """Throughput vs N (per light count) and vs lights (at the headline N), log-log, as a hand-written SVG."""
    rec = report["lighting"]
    cfg = report["settings"]
    dash = {"drjit": "", "numpy": "6 3", "mesa": "2 2"}
    by_n = []
    for i, n_lights in enumerate(cfg["light_counts"]):
        for impl in ("drjit", "numpy", "mesa"):
            s = [(r["n"], r["mvl_per_s"]) for r in rec if r["impl"] == impl and r["lights"] == n_lights]
            if len(s) > 1 and (impl == "drjit" or n_lights == cfg["headline_lights"]):
                by_n.append((f"{impl}, {n_lights} light{'s' * (n_lights > 1)}", _COLOURS[i % 6], dash[impl], s))
    by_l = []
    for i, impl in enumerate(("drjit", "numpy", "mesa")):
        s = [(r["lights"], r["mvl_per_s"]) for r in rec if r["impl"] == impl and r["n"] == cfg["headline_size"]]
        if s:
            by_l.append((impl, _COLOURS[i], dash[impl], s))
    body = "\n".join(
        [
            _svg_panel(60, "Throughput vs vertices", "vertices N", by_n),
            _svg_panel(480, f"Throughput vs lights (N = {cfg['headline_size']:.0e})", "lights", by_l),
        ]
    )
    svg = (
        '<svg xmlns="http://www.w3.org/2000/svg" width="900" height="290" font-family="sans-serif" font-size="11">\n'
        '<text x="14" y="140" transform="rotate(-90 14 140)" text-anchor="middle">M vertex-lights / s</text>\n'
        f"{body}\n</svg>\n"
    )
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(svg)
    os.replace(tmp, path)


def _fmt(v: float | None, spec: str = ".1f", none: str = "-") -> str:
    return none if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)


def print_report(report: dict[str, Any], console) -> None:
    """The rich tables: throughput, ratios and peak, 4K image, JIT start-up, physical side, targets."""
    from rich.table import Table

    m, cfg, rec = report["machine"], report["settings"], report["lighting"]
    console.print(
        f"[bold]{m['cpu']}[/bold]: {m['cores']} cores, {m['isa']} ({m['float32_lanes']} float32 lanes), "
        f"{m['clock_mhz']:.0f} MHz, peak {m['peak_gflops']:.1f} GFLOP/s "
        f"({m['cores']} x {m['float32_lanes']} x 2 FMA x {m['fma_units_per_core']} units x clock); "
        f"variant {report['versions']['variant']}, medians of {cfg['runs']} runs after a first call"
    )
    share = report["cpu_contention"]["other_share"]
    if share > 0.05:
        console.print(
            f"[bold red]Warning:[/bold red] other processes used {100 * share:.0f} % of the machine's CPU time "
            "during this run; the timings are disturbed"
        )
    for impl, title in (("drjit", "Dr.Jit kernel"), ("numpy", "NumPy float32"), ("mesa", "Mesa (whole call)")):
        rows = [r for r in rec if r["impl"] == impl]
        if not rows:
            continue
        lights = sorted({r["lights"] for r in rows})
        t = Table(title=f"{title}: M vertex-lights / s (first call in s)")
        t.add_column("N", justify="right")
        for n_lights in lights:
            t.add_column(f"{n_lights} L", justify="right")
        t.add_column("peak MiB", justify="right")
        for n in sorted({r["n"] for r in rows}):
            cells = []
            for n_lights in lights:
                r = _find(rec, impl, n, n_lights)
                cells.append(f"{r['mvl_per_s']:.1f} ({r['first_s']:.3f})" if r else "-")
            peak = [r["peak_mib"] for r in rows if r["n"] == n and r["peak_mib"] is not None]
            t.add_row(f"{n:.0e}", *cells, _fmt(max(peak, default=None), ".0f"))
        console.print(t)

    t = Table(title=f"Ratios and peak at {cfg['headline_lights']} lights")
    for col in (
        "N",
        "Dr.Jit",
        "Dr.Jit exec",
        "NumPy",
        "Mesa",
        "Mesa in-GL",
        "Dr.Jit/NumPy",
        "Dr.Jit/Mesa",
        "Dr.Jit/Mesa in-GL",
        "GFLOP/s",
        "% peak",
    ):
        t.add_column(col, justify="right")
    lights = cfg["headline_lights"]
    for r in (r for r in rec if r["impl"] == "drjit" and r["lights"] == lights):
        npy, mesa = _find(rec, "numpy", r["n"], lights), _find(rec, "mesa", r["n"], lights)
        pk = next((p for p in report["analysis"]["peak"] if (p["n"], p["lights"]) == (r["n"], lights)), None)
        gl = mesa.get("in_gl_mvl_per_s") if mesa else None
        t.add_row(
            f"{r['n']:.0e}",
            f"{r['mvl_per_s']:.1f}",
            f"{r['n'] * lights / r['exec_median_s'] / 1e6:.1f}",
            _fmt(npy and npy["mvl_per_s"]),
            _fmt(mesa and mesa["mvl_per_s"]),
            _fmt(gl),
            _fmt(npy and r["mvl_per_s"] / npy["mvl_per_s"]),
            _fmt(mesa and r["mvl_per_s"] / mesa["mvl_per_s"]),
            _fmt(gl and r["mvl_per_s"] / gl),
            _fmt(pk and pk["gflops"]),
            _fmt(pk and 100 * pk["fraction"]),
        )
    console.print(t)
    fl = report["flops"]
    console.print(
        "Flops per vertex-light in the compiled kernel (IR count, fma = 2): "
        + ", ".join(f"{k} L: {v['per_vertex_light']:.1f}" for k, v in fl.items())
    )
    ana = report["analysis"]
    slopes = ", ".join(f"{k} L: {v:.3f}" for k, v in ana["slope_vs_n"].items())
    console.print(f"Log-log slope of time vs N (N >= {cfg['slope_from']:.0e}): {slopes}")
    if ana["linear_fit"]:
        lf = ana["linear_fit"]
        console.print(
            f"Fit t = c + a N + b N L (N >= {cfg['slope_from']:.0e}): c = {lf['ms_per_call']:.2f} ms per call, "
            f"a = {lf['ns_per_vertex']:.2f} ns/vertex, b = {lf['ns_per_vertex_light']:.3f} ns/vertex-light, "
            f"worst residual {100 * lf['max_rel_residual']:.1f} %"
        )

    img = report["image"]
    t = Table(title=f"Image: {img['width']}x{img['height']} synthetic G-buffer, {img['lights']} lights")
    for col in ("mode", "first s", "median s", "M vertex-lights/s", "peak MiB"):
        t.add_column(col, justify="right")
    for mode in ("whole", "chunked"):
        r = img[mode]
        label = mode if mode == "whole" else f"chunks of {r['chunk_rows']} rows"
        t.add_row(
            label, f"{r['first_s']:.3f}", f"{r['median_s']:.3f}", f"{r['mvl_per_s']:.0f}", _fmt(r["peak_mib"], ".0f")
        )
    console.print(t)

    cs = report["cold_start"]
    t = Table(title=f"JIT start-up: kernel, {cs['n']:.0e} vertices x {cs['lights']} lights, new processes")
    for col in ("kernel cache", "first call s", "second call s", "steady s", "LLVM compile ms", "codegen ms"):
        t.add_column(col, justify="right")
    for name in ("empty_cache", "disk_cache"):
        r = cs[name]
        t.add_row(
            name.replace("_", " "),
            f"{r['first_s']:.3f}",
            f"{r['second_s']:.4f}",
            f"{r['steady_s']:.4f}",
            _fmt(r["backend_ms"], ".1f"),
            _fmt(r["codegen_ms"], ".2f"),
        )
    console.print(t)

    t = Table(title="Physical: full path-traced total (max_depth 16), M samples / s")
    for col in (
        "scene",
        "pixels x spp",
        "custom first s",
        "custom",
        "builtin first s",
        "builtin",
        "custom/builtin",
        "peak MiB",
    ):
        t.add_column(col, justify="right")
    for r in report["physical"]:
        c, b = r["custom"], r["builtin"]
        peak = max((v for v in (c["peak_mib"], b["peak_mib"]) if v is not None), default=None)
        t.add_row(
            r["scene"],
            f"{r['pixels']} x {r['spp']}",
            f"{c['first_s']:.2f}",
            f"{c['msamples_per_s']:.2f}",
            f"{b['first_s']:.2f}",
            f"{b['msamples_per_s']:.2f}",
            f"{r['custom_over_builtin']:.2f}",
            _fmt(peak, ".0f"),
        )
    console.print(t)

    t = Table(title="Checks and targets")
    for col in ("what", "value", "goal", "met"):
        t.add_column(col)
    for name, c in report["checks"].items():
        t.add_row(
            f"{name} equals the kernel ({c['vertices']} vertices, {c['excluded_edge_vertices']} at edges left out)",
            f"max |diff| {c['max_abs_diff']:.1e}",
            f"rtol {c['rtol']:g}, atol {c['atol']:g}",
            "yes" if c["passed"] else "NO",
        )
    for tg in report["targets"]:
        v = tg["value"]
        shown = "-" if v is None else f"{100 * v:.1f} %" if "peak" in tg["target"] else f"{v:.3g}"
        t.add_row(tg["target"], shown, tg["goal"], {True: "yes", False: "NO", None: "-"}[tg["met"]])
    t.add_row("whole run", f"{report['elapsed_s']:.0f} s", "< 180 s", "yes" if report["elapsed_s"] < 180 else "NO")
    cpu = report["cpu_contention"]
    t.add_row("CPU time used by other processes during the run", f"{100 * cpu['other_share']:.0f} %", "~0 %", "-")
    console.print(t)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="run-bench perf",
        description="Benchmark the GL kernel against NumPy and Mesa, and the Mitsuba renders; "
        "write perf.json and perf.svg.",
    )
    p.add_argument("--quick", action="store_true", help="small sizes and few repeats (a smoke test, ~20 s)")
    p.add_argument("--out", type=Path, default=Path("reports"), help="output folder (default: reports)")
    p.add_argument("--json", action="store_true", help="print the JSON report to stdout (tables go to stderr)")
    p.add_argument("--cold-start-child", nargs=2, type=int, metavar=("N", "LIGHTS"), help=argparse.SUPPRESS)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the benchmarks; 0 on success, 1 if NumPy or Mesa disagrees with the kernel, 2 for bad input."""
    args = build_parser().parse_args(argv)
    if args.cold_start_child:
        print(json.dumps(_cold_start_child(*args.cold_start_child)))
        return 0
    from rich.console import Console

    try:
        import bench  # noqa: F401  (selects the Dr.Jit variant)
    except ImportError as err:
        print(f"run-bench perf: {err}", file=sys.stderr)
        return 2
    err_console = Console(stderr=True)
    console = err_console if args.json else Console(width=None if sys.stdout.isatty() else 150)
    cfg = Config.quick() if args.quick else Config()
    try:
        with err_console.status("benchmarking") as status:
            report = run(cfg, lambda msg: status.update(msg))
        write_json(report, args.out / "perf.json")
        write_svg(report, args.out / "perf.svg")
    except (FileNotFoundError, OSError) as err:
        print(f"run-bench perf: {err}", file=sys.stderr)
        return 2
    print_report(report, console)
    if args.json:
        print(json.dumps(report, indent=1, default=float))
    console.print(f"Wrote {args.out / 'perf.json'} and {args.out / 'perf.svg'}")
    return 0 if all(c["passed"] for c in report["checks"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
