"""A run's fixed costs at a small size: start-up, the equivalence check, the Mesa image check and the report.

What a run pays whatever its samples, each the median of ``cfg.fixed_runs`` calls:

* ``startup``: a new interpreter importing ``bench.run.scene`` (what ``run-bench``
  loads before its first scene), and, apart, the libraries alone (Dr.Jit,
  Mitsuba and its variant, NumPy): the share the testbench itself adds;
* ``equivalence``, ``mesa_check``: ``run_scene``'s 'equivalence check' and
  'real OpenGL' steps (their progress marks to the next) on
  ``cfg.fixed_scene`` at its ``cfg.fixed_resolution``;
* ``report``: ``bench.run.outputs.write_outputs`` of that run into a new folder (the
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

from bench.tools.perf.config import Config
from bench.tools.perf.renders import Progress, load_at, scene_files, timed_run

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
    from bench.run import scene as pipeline

    path = scene_files((cfg.fixed_scene,))[0]
    scene = load_at(path, cfg.fixed_resolution)
    width, height = scene.camera.resolution
    progress(f"fixed costs: start-up, and {path.stem} at {width}x{height}, {cfg.fixed_spp} spp")
    runs: dict[str, list[float]] = {"startup": [], "libraries": [], "equivalence": [], "mesa_check": [], "report": []}
    with tempfile.TemporaryDirectory(prefix="perf-fixed-") as tmp:
        pipeline.run_scene(scene, path.stem, spp=cfg.fixed_spp, seed=0)  # compiles (or loads) its kernels
        for i in range(cfg.fixed_runs):
            runs["startup"].append(_startup_s("bench.run.scene"))
            runs["libraries"].append(_startup_s(LIBRARIES))
            timed = timed_run(scene, path.stem, cfg.fixed_spp, Path(tmp) / str(i))
            for key, step in STAGES.items():
                runs[key].append(timed["stages_s"].get(step, 0.0))
            runs["report"].append(timed["report_s"])
    out: dict[str, Any] = {"scene": path.stem, "width": width, "height": height, "spp": cfg.fixed_spp}
    for key, values in runs.items():
        out[key] = {"median_s": statistics.median(values), "runs_s": values}
    out["testbench_startup_s"] = out["startup"]["median_s"] - out["libraries"]["median_s"]
    return out
