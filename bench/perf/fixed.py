"""A run's fixed costs at a small size: start-up, the equivalence check, the Mesa image check and the report.

What a run pays whatever its samples, each the median of ``cfg.fixed_runs`` calls:

* ``startup``: a new interpreter importing ``bench.pipeline`` (what ``run-bench``
  loads before its first scene), and, apart, the libraries alone (Dr.Jit,
  Mitsuba and its variant, NumPy): the share the testbench itself adds;
* ``equivalence``, ``mesa_check``: ``run_scene``'s 'equivalence check' and
  'real OpenGL' steps (their progress marks to the next) on
  ``cfg.fixed_scene`` at its ``cfg.fixed_resolution``;
* ``report``: ``pipeline.write_outputs`` of that run into a new folder (the
  EXR, PNG and JSON files and the HTML page).
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from bench.perf.config import Config
from bench.perf.renders import Progress, load_at, scene_files, stage_seconds

STARTUP = "import time; t = time.perf_counter(); import {modules}; print(time.perf_counter() - t)"
LIBRARIES = "drjit, mitsuba, numpy; mitsuba.set_variant('llvm_ad_rgb')"
STAGES = {"equivalence": "equivalence check", "mesa_check": "real OpenGL"}  # run_scene's progress steps


def _startup_s(modules: str) -> float:
    """Seconds from a new interpreter's start to ``modules`` imported (interpreter start-up included)."""
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", STARTUP.format(modules=modules)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"start-up measurement failed: {proc.stderr.strip().splitlines()[-1:]}")
    return time.perf_counter() - start


def measure_fixed_costs(cfg: Config, progress: Progress) -> dict[str, Any]:
    """The fixed costs of the module docstring, each the median of ``cfg.fixed_runs`` calls, with every call's."""
    import bench
    from bench import pipeline
    from bench.physical import PhysicalOptions
    from bench.results import build_results

    path = scene_files((cfg.fixed_scene,))[0]
    scene = load_at(path, cfg.fixed_resolution)
    width, height = scene.camera.resolution
    progress(f"fixed costs: start-up, and {path.stem} at {width}x{height}, {cfg.fixed_spp} spp")
    runs: dict[str, list[float]] = {"startup": [], "libraries": [], "equivalence": [], "mesa_check": [], "report": []}
    settings = {"spp": cfg.fixed_spp, "seed": 0, "resolution": (width, height), "shading": None, "specular": None,
                "spot": PhysicalOptions().spot, "variant": bench.variant(), "target_error": None,
                "time_budget": None}  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="perf-fixed-") as tmp:
        pipeline.run_scene(scene, path.stem, spp=cfg.fixed_spp, seed=0)  # compiles (or loads) its kernels
        for i in range(cfg.fixed_runs):
            runs["startup"].append(_startup_s("bench.pipeline"))
            runs["libraries"].append(_startup_s(LIBRARIES))
            marks: list[tuple[str, float]] = []
            mark = marks.append
            start = time.perf_counter()
            run = pipeline.run_scene(scene, path.stem, spp=cfg.fixed_spp, seed=0,
                                     progress=lambda what, mark=mark: mark((what, time.perf_counter())))  # fmt: skip
            rendered = time.perf_counter()
            stages = stage_seconds(marks, start, rendered)
            for key, step in STAGES.items():
                runs[key].append(stages.get(step, 0.0))
            pipeline.write_outputs([run], build_results([run.result], settings), Path(tmp) / str(i))
            runs["report"].append(time.perf_counter() - rendered)
    out: dict[str, Any] = {"scene": path.stem, "width": width, "height": height, "spp": cfg.fixed_spp}
    for key, values in runs.items():
        out[key] = {"median_s": statistics.median(values), "runs_s": values}
    out["testbench_startup_s"] = out["startup"]["median_s"] - out["libraries"]["median_s"]
    return out
