"""Whole processes: ``run-bench`` itself against a plain ``mi.render``, and a run's peak resident memory.

* ``measure_process``: the ``run-bench`` command (interpreter start-up,
  imports, the scene, its files and report) for one scene, as a child
  process, against one plain ``mi.render`` of the same scene in this
  process (``bench.tools.perf.renders.plain_render``), interleaved, each ratio the
  median of the per-pair ratios;
* ``measure_peak_memory``: the peak resident memory (VmHWM of
  /proc/self/status: the interpreter, the libraries and every array, Dr.Jit's
  included) of a child process that runs ``run_scene`` on one scene, per
  pixel: what ``bench.run.resources.BYTES_PER_PIXEL`` is set from.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from bench.tools.perf.config import Config
from bench.tools.perf.fixed import RUN_BENCH  # what the run-bench script runs
from bench.tools.perf.renders import Progress, load_at, plain_render, scene_files
from bench.tools.perf.timing import pair_ratios, ratio_stats, run_child, time_rounds


def _status_bytes(key: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1]) * 1024
    raise KeyError(key)


def peak_memory_child(name: str, width: int, height: int, spp: int) -> dict[str, Any]:
    """Run in a fresh process (``python -m bench.tools.perf --peak-memory-child NAME W H SPP``): ``run_scene`` of
    ./scenes/NAME.toml at W x H and ``spp``, and the process's resident memory before it and at its peak."""
    from bench.run.resources import estimate_bytes, map_large_blocks
    from bench.run.scene import run_scene
    from bench.scene.mitsuba import scene_meshes

    map_large_blocks(width * height)  # as run-bench does before each scene
    scene = load_at(scene_files((name,))[0], (width, height))
    before = _status_bytes("VmRSS")
    meshes = scene_meshes(scene)
    estimate = estimate_bytes(scene.camera.resolution, spp, sum(len(m.faces) for m in meshes))
    run = run_scene(scene, name, spp=spp, seed=0)
    return {"rss_before_bytes": before, "peak_rss_bytes": _status_bytes("VmHWM"), "withheld": run.result.withheld,
            "estimate_bytes": estimate}  # fmt: skip


def measure_peak_memory(cfg: Config, progress: Progress) -> dict[str, Any]:
    """``peak_memory_child`` for ``cfg.memory_scene`` at ``cfg.memory_resolution`` and ``cfg.memory_spp``."""
    width, height = cfg.memory_resolution
    progress(f"peak memory: {cfg.memory_scene}, {width}x{height}, {cfg.memory_spp} spp, in a new process")
    args = ["--peak-memory-child", cfg.memory_scene, str(width), str(height), str(cfg.memory_spp)]
    child = run_child(["-m", "bench.tools.perf", *args], "peak-memory measurement").last_json()
    pixels = width * height
    return {"scene": cfg.memory_scene, "width": width, "height": height, "spp": cfg.memory_spp, **child,
            "bytes_per_pixel": child["peak_rss_bytes"] / pixels,
            "added_bytes_per_pixel": (child["peak_rss_bytes"] - child["rss_before_bytes"]) / pixels,
            "estimate_over_measured": child["estimate_bytes"] / child["peak_rss_bytes"]}  # fmt: skip


def measure_process(cfg: Config, progress: Progress) -> dict[str, Any]:
    """The ``run-bench`` process for ``cfg.e2e_scene`` at ``cfg.e2e_resolution`` and ``cfg.e2e_spp`` against a
    warm plain ``mi.render`` of it, as a user times the two: the render called once first (its tracing and
    compilation paid, as a Mitsuba user's second ``mi.render`` has them), then ``cfg.process_runs`` interleaved
    pairs and the median of their ratios (the kernels are in Dr.Jit's disk cache from the end-to-end measurement,
    as they are for a second run of the same scene)."""
    from bench.scene.mitsuba import scene_meshes

    path = scene_files((cfg.e2e_scene,))[0]
    width, height = cfg.e2e_resolution
    spp, seed = cfg.e2e_spp, 0
    scene = load_at(path, cfg.e2e_resolution)
    progress(f"run-bench as a process: {path.stem}, {width}x{height}, {spp} spp, {cfg.process_runs} pairs")
    with tempfile.TemporaryDirectory(prefix="perf-process-") as tmp:
        runs = iter(range(1 << 30))

        def process() -> None:
            out = Path(tmp) / str(next(runs))  # a new folder each call: nothing to replace
            run_child(["-c", RUN_BENCH, str(path), "--resolution", f"{width}x{height}", "--spp", str(spp),
                       "--seed", str(seed), "--out", str(out), "--quiet"], "run-bench as a process")  # fmt: skip

        plain = plain_render(scene, scene_meshes(scene), spp, seed)
        plain()  # a Mitsuba user's second render: traced and compiled once, as every run-bench process is not
        (t_process, _), (t_plain, _) = time_rounds([process, plain], cfg.process_runs, warmup=False)
    return {
        "scene": path.stem,
        "width": width,
        "height": height,
        "spp": spp,
        "process": {"median_s": t_process.median_s, "runs_s": t_process.runs_s},
        "plain_render": {"median_s": t_plain.median_s, "runs_s": t_plain.runs_s},
        "ratio": ratio_stats(pair_ratios(t_process.runs_s, t_plain.runs_s)),  # run-bench process / plain render
    }
