"""The measurements: the kernel, NumPy and Mesa on the same vertices, the G-buffer image, JIT start-up, Mitsuba.

Each returns the records that perf.json keeps; every throughput is work over the
median wall time of repeated calls, measured in this run.
"""

from __future__ import annotations

import functools
import math
import os
import statistics
import tempfile
from collections.abc import Callable
from typing import Any

import numpy as np

from bench.base.terms import GL_TERMS
from bench.tools.perf.baseline import compare, numpy_light_vertices
from bench.tools.perf.config import Config
from bench.tools.perf.memory import peak_memory_mib
from bench.tools.perf.renders import load_at, scene_files
from bench.tools.perf.timing import (
    ir_flops,
    ir_instructions,
    mesa_in_gl,
    pair_ratios,
    ratio_stats,
    run_child,
    time_calls,
    time_pair,
    time_rounds,
)
from bench.tools.perf.workloads import benchmark_lights, synthetic_gbuffer, workload

MESA_MAX_LIGHTS = 8  # GL_MAX_LIGHTS

Progress = Callable[[str], None]


def _largest_kernel(jit: list[dict]) -> dict:
    """The kernel-history record of a call's largest kernel: the one whose compile time and flops are reported."""
    return max(jit, key=lambda r: r["size"])


def _compile_record(k: dict) -> dict[str, Any]:
    """Whether kernel record ``k`` came from the kernel cache (in memory or on disk), and what compiling it cost."""
    return {
        "cache_hit": bool(k.get("cache_hit")),
        "cache_disk": bool(k.get("cache_disk")),
        "codegen_ms": k.get("codegen_time"),
        "backend_ms": k.get("backend_time"),
    }


def _kernel_flops(k: dict, n_lights: int) -> dict[str, Any]:
    """Flops per vertex in kernel record ``k``'s IR, and per vertex-light (per-vertex work spread over the lights)."""
    ir = k["ir"].getvalue()
    per_lane, mix = ir_flops(ir), ir_instructions(ir)
    return {"per_vertex": per_lane, "per_vertex_light": per_lane / n_lights, "ir_operations": k.get("operation_count"),
            "instructions": {"flop": mix["flop"], "other": mix["other"],
                             "fma": mix["counts"].get("llvm.fma", 0)}}  # fmt: skip


def measure_lighting(cfg: Config, progress: Progress) -> tuple[list[dict], dict[int, dict]]:
    """Throughput records of the kernel, NumPy and Mesa, and the kernel's flops per light count.

    On each workload the implementations measured there are timed interleaved
    (kernel, NumPy, Mesa, kernel, ...: ``time_rounds``), and NumPy's and
    Mesa's records keep the kernel's speed-up over them round by round
    (``kernel_over``: ``ratio_stats`` of their time over the kernel's).
    """
    from bench.gl import light_vertices
    from bench.opengl.mesa import mesa_available, mesa_light_vertices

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
            here = [
                impl
                for impl, (_, sizes, max_lights) in impls.items()
                if size in sizes and n_lights <= max_lights and size * n_lights <= cfg.max_work.get(impl, math.inf)
            ]
            if not here:
                continue
            progress(f"{' / '.join(here)}: {size:.0e} vertices x {n_lights} lights")
            calls = {impl: functools.partial(impls[impl][0], *w.args) for impl in here}
            in_gl: list[float] = []
            timed = dict(calls)
            if "mesa" in timed:
                timed["mesa"], in_gl = mesa_in_gl(calls["mesa"])
            timings = dict(zip(here, time_rounds(list(timed.values()), cfg.runs, [i == "drjit" for i in here])))
            kernel = timings["drjit"][0] if "drjit" in timings else None
            for impl in here:
                timing, jit = timings[impl]
                rec = {
                    "impl": impl,
                    "n": size,
                    "lights": n_lights,
                    "first_s": timing.first_s,
                    "median_s": timing.median_s,
                    "min_s": min(timing.runs_s),
                    "runs": len(timing.runs_s),
                    "mvl_per_s": size * n_lights / timing.median_s / 1e6,
                    "peak_mib": peak_memory_mib(calls[impl]),
                }
                if impl == "drjit":
                    rec["exec_median_s"] = statistics.median(timing.exec_s)
                    if jit:
                        k = _largest_kernel(jit)
                        rec["first_call"] = _compile_record(k)
                        if n_lights not in flops:
                            flops[n_lights] = _kernel_flops(k, n_lights)
                elif kernel is not None:
                    rec["kernel_over"] = ratio_stats(pair_ratios(timing.runs_s, kernel.runs_s))
                if impl == "mesa" and in_gl:
                    rec["in_gl_median_s"] = statistics.median(in_gl[1:])
                    rec["in_gl_mvl_per_s"] = size * n_lights / rec["in_gl_median_s"] / 1e6
                    if kernel is not None:
                        rec["kernel_over_in_gl"] = ratio_stats(pair_ratios(in_gl[1:], kernel.runs_s))
                records.append(rec)
    return records, flops


def check_implementations(cfg: Config) -> dict[str, dict]:
    """NumPy (every term) and Mesa (the clamped total) against the kernel, on ``cfg.check_size`` vertices.

    A throughput ratio means something only if both sides compute the same thing.
    """
    from bench.gl import light_vertices
    from bench.opengl.mesa import mesa_available, mesa_light_vertices

    w = workload(cfg.check_size, cfg.headline_lights, seed=1)
    want = light_vertices(*w.args)
    out = {"numpy": compare(numpy_light_vertices(*w.args), want, w)}
    if mesa_available():
        out["mesa"] = compare(mesa_light_vertices(*w.args), want, w)
    return out


def measure_image(cfg: Config, progress: Progress) -> dict[str, Any]:
    """The kernel on a synthetic G-buffer of ``cfg.image`` pixels: whole frame, and in chunks of rows."""
    from bench.gl import light_vertices

    width, height = cfg.image
    lights, material, model = benchmark_lights(cfg.image_lights)
    positions, normals = synthetic_gbuffer(width, height)

    def whole() -> dict[str, np.ndarray]:
        return light_vertices(positions, normals, lights, material, model)

    images = {t: np.zeros((height * width, 3), np.float32) for t in GL_TERMS}  # frame buffers, reused

    def chunked() -> dict[str, np.ndarray]:
        step = cfg.image_chunk_rows * width
        for start in range(0, height * width, step):
            part = light_vertices(
                positions[start : start + step], normals[start : start + step], lights, material, model
            )
            for t in GL_TERMS:
                images[t][start : start + step] = part[t]
        return images

    out: dict[str, Any] = {
        "width": width,
        "height": height,
        "lights": cfg.image_lights,
        "input_mib": 2 * positions.nbytes / 2**20,
    }
    progress(f"image {width}x{height}, whole and in chunks")
    pair = time_pair(chunked, whole, cfg.runs)
    for name, fn, timing in (("whole", whole, pair.b), ("chunked", chunked, pair.a)):
        out[name] = {
            "first_s": timing.first_s,
            "median_s": timing.median_s,
            "min_s": min(timing.runs_s),
            "mvl_per_s": width * height * cfg.image_lights / timing.median_s / 1e6,
            "peak_mib": peak_memory_mib(fn),
        }
    out["chunked"]["chunk_rows"] = cfg.image_chunk_rows
    out["chunked_over_whole"] = pair.stats  # time in chunks over the whole frame's, per pair
    out["chunked"]["frame_buffers_mib"] = sum(v.nbytes for v in images.values()) / 2**20
    return out


def cold_start_child(size: int, n_lights: int) -> dict[str, Any]:
    """In a fresh process (``python -m bench.tools.perf --cold-start-child N LIGHTS``): first, second, steady call."""
    import drjit as dr

    from bench.gl import light_vertices

    w = workload(size, n_lights)
    timing, jit = time_calls(lambda: light_vertices(*w.args), 5, history=True)
    return {
        "first_s": timing.first_s,
        "second_s": timing.runs_s[0],
        "steady_s": timing.median_s,
        **_compile_record(_largest_kernel(jit)),
        "drjit": dr.__version__,
    }


def measure_cold_start(cfg: Config) -> dict[str, Any]:
    """The kernel's JIT start-up in new processes: an empty kernel cache, then the cache that run left on disk."""
    size, n_lights = cfg.cold_start
    out: dict[str, Any] = {"n": size, "lights": n_lights}
    with tempfile.TemporaryDirectory(prefix="drjit-cache-") as cache:
        env = dict(os.environ, DRJIT_CACHE_DIR=cache)
        for name in ("empty_cache", "disk_cache"):
            args = ["-m", "bench.tools.perf", "--cold-start-child", str(size), str(n_lights)]
            out[name] = run_child(args, "cold-start measurement", env=env, timeout=300).last_json()
    return out


def measure_physical(cfg: Config, progress: Progress) -> list[dict]:
    """Samples per second of the full path-traced total (``render_terms``' total pass) per scene and plugin set.

    'custom' is the testbench's own plugins (modified Phong BSDF, ``glspot``);
    'builtin' is Mitsuba's (``diffuse`` of reflectance Kd, ``spot``): their
    ratio is what the testbench's plugins cost.
    """
    import mitsuba as mi

    from bench.physical import PhysicalOptions, build_scene, path_integrator, render_samples, sample_radiance
    from bench.scene import Scene
    from bench.scene.mitsuba import scene_meshes

    plugins = {"custom": PhysicalOptions(), "builtin": PhysicalOptions(spot="mitsuba", bsdf="diffuse")}
    max_depth = plugins["custom"].max_depth
    integrator = path_integrator(max_depth, True)
    out = []
    for path in scene_files(cfg.scenes):
        scene = load_at(path, cfg.scene_resolution)
        meshes = scene_meshes(scene)
        ambient = scene.light_model.ambient[:3]
        has_area = any(max(s.material.emission[:3]) > 0 for s in scene.shapes)
        gl_lights = [(light, light.diffuse) for light in scene.lights]
        variants = {
            name: build_scene(scene, meshes, lights=gl_lights, environment=ambient, emission=has_area, options=options)
            for name, options in plugins.items()
        }
        width, height = scene.camera.resolution
        rec: dict[str, Any] = {
            "scene": path.stem,
            "pixels": width * height,
            "spp": cfg.spp,
            "lights": len(scene.lights),
            "max_depth": max_depth,
        }
        progress(f"physical: {path.stem}, custom and builtin plugins")

        def render(mi_scene: mi.Scene, scene: Scene = scene) -> Callable[[], Any]:
            passes = {"total": lambda ray, seed, lanes: sample_radiance(mi_scene, integrator, ray, seed, lanes)}
            return lambda: render_samples(scene, passes, cfg.spp, 0)

        calls = {name: render(mi_scene) for name, mi_scene in variants.items()}
        pair = time_pair(calls["builtin"], calls["custom"], cfg.physical_runs)
        for name, timing in (("custom", pair.b), ("builtin", pair.a)):
            rec[name] = {
                "first_s": timing.first_s,
                "median_s": timing.median_s,
                "msamples_per_s": width * height * cfg.spp / timing.median_s / 1e6,
                "peak_mib": peak_memory_mib(calls[name]),
            }
        # custom's throughput over builtin's: builtin's time over custom's, pair by pair
        rec["custom_over_builtin_pairs"] = pair.stats
        rec["custom_over_builtin"] = pair.stats["median"]
        out.append(rec)
    return out
