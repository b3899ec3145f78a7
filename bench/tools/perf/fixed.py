"""A run's fixed cost: a small run as a process, against its libraries' import, and where the difference goes.

What every invocation pays whatever its samples (each point of a sweep, each
CI job), measured as a user times it, in ``cfg.fixed_runs`` interleaved
rounds of new processes:

* ``libraries``: a bare interpreter importing what no run can do without
  (``LIBRARIES``: Mitsuba with its variant, Dr.Jit, NumPy, OpenEXR);
* ``process``: the ``run-bench`` command (``bench.cli.process_main``, what the
  script runs) on ``cfg.fixed_scene`` at ``cfg.fixed_resolution`` and
  ``cfg.fixed_spp`` into a new folder, interpreter start and exit included;
* ``above_libraries``: their per-round differences (median, min, max): the
  fixed cost, ``FIXED_COST_GOAL_S`` at most;
* ``breakdown``: the same command in a third process (``BREAKDOWN``) that
  marks each step on the system's monotonic clock, which every process
  shares: the interpreter's start (from the parent's spawn), the libraries,
  the testbench's own modules, the scene read and checked (options, files,
  the output folder's lock), each of ``run_scene``'s progress steps, the
  results, the files and report, the summary, and the exit (from the last
  mark to the parent seeing the process end).  Medians over the rounds; a
  step's imports count in the step that first needs them.  ``marked`` is
  that process's whole time, round by round: its steps add up to it.

Beside them, as the earlier measurement named them: ``startup`` (interpreter,
libraries and testbench modules), ``equivalence``, ``mesa_check`` and
``report`` (the steps of the breakdown), and ``testbench_startup_s``.
"""

from __future__ import annotations

import itertools
import statistics
import tempfile
from pathlib import Path
from typing import Any

from bench.tools.perf.config import Config
from bench.tools.perf.renders import Progress, scene_files
from bench.tools.perf.timing import ratio_stats, run_child

LIBRARIES = "import mitsuba; mitsuba.set_variant('llvm_ad_rgb'); import drjit, numpy, OpenEXR"
RUN_BENCH = "import sys; from bench.cli import process_main; sys.exit(process_main())"  # the run-bench script
STAGES = {"equivalence": "equivalence check", "mesa_check": "real OpenGL", "report": "files and report"}

# The breakdown's process: run-bench's main with a mark at each step, the marks printed as the last line.
BREAKDOWN = """
import time
clock = lambda: time.clock_gettime(time.CLOCK_MONOTONIC)
marks = [("start", clock())]
import mitsuba; mitsuba.set_variant("llvm_ad_rgb"); import drjit, numpy, OpenEXR
marks.append(("libraries", clock()))
import json
import bench.cli
from bench.results import document
from bench.run import outputs, scene as pipeline
marks.append(("testbench modules", clock()))
def wrapped(function, after):
    def call(*args, **kwargs):
        result = function(*args, **kwargs)
        marks.append((after, clock()))
        return result
    return call
run_scene = pipeline.run_scene
def marked_run_scene(*args, progress=None, **kwargs):
    marks.append(("scene read and checked", clock()))
    def step(what):
        marks.append((f"run_scene: {what}", clock()))
        progress and progress(what)
    result = run_scene(*args, progress=step, **kwargs)
    marks.append(("run_scene: end", clock()))
    return result
pipeline.run_scene = marked_run_scene
document.build_results = wrapped(document.build_results, "results")
outputs.write_outputs = wrapped(outputs.write_outputs, "files and report")
status = bench.cli.process_main()  # as the script runs it, the arguments from sys.argv
marks.append(("summary", clock()))
print(json.dumps({"status": status, "marks": marks}))
"""


def step_seconds(spawned: float, ended: float, marks: list[tuple[str, float]]) -> dict[str, float]:
    """Seconds per step of the breakdown from its marks (each step ends at its mark), the first from the spawn
    ("interpreter start") and the last to the process's end ("exit"); ``run_scene``'s steps run from one
    progress mark to the next, so that each is named by the step it times."""
    out: dict[str, float] = {"interpreter start": marks[0][1] - spawned}
    for (name, t0), (next_name, t1) in itertools.pairwise(marks):
        if not next_name.startswith("run_scene: "):
            key = next_name  # a step marked at its end
        elif name.startswith("run_scene: "):
            key = name  # a progress step, marked at its start
        else:
            key = "run_scene: setup"  # from run_scene's call to its first progress step
        out[key] = out.get(key, 0.0) + t1 - t0
    out["exit"] = ended - marks[-1][1]
    return out


def measure_fixed_costs(cfg: Config, progress: Progress) -> dict[str, Any]:
    """The fixed cost of the module docstring: ``cfg.fixed_runs`` rounds of the three processes."""
    path = scene_files((cfg.fixed_scene,))[0]
    width, height = cfg.fixed_resolution
    where = f"{path.stem} at {width}x{height}, {cfg.fixed_spp} spp"
    progress(f"fixed cost: run-bench {where} against its libraries' import, {cfg.fixed_runs} rounds")
    runs: dict[str, list[float]] = {"libraries": [], "process": [], "marked": []}
    steps: list[dict[str, float]] = []
    with tempfile.TemporaryDirectory(prefix="perf-fixed-") as tmp:

        def args(i: int, kind: str) -> list[str]:
            return [str(path), "--resolution", f"{width}x{height}", "--spp", str(cfg.fixed_spp), "--seed", "0",
                    "--out", str(Path(tmp) / f"{kind}-{i}"), "--quiet"]  # fmt: skip

        run_child(["-c", RUN_BENCH, *args(-1, "warm")], "run-bench")  # its kernels compiled (or loaded) once
        for i in range(cfg.fixed_runs):
            runs["libraries"].append(run_child(["-c", LIBRARIES], "the libraries' import").seconds)
            runs["process"].append(run_child(["-c", RUN_BENCH, *args(i, "process")], "run-bench").seconds)
            marked = run_child(["-c", BREAKDOWN, *args(i, "breakdown")], "run-bench with marks")
            child = marked.last_json()
            if child["status"] != 0:
                raise RuntimeError(f"run-bench with marks failed (exit status {child['status']})")
            steps.append(step_seconds(marked.spawned, marked.ended, [(n, t) for n, t in child["marks"]]))
            runs["marked"].append(marked.seconds)
    names = list(dict.fromkeys(name for s in steps for name in s))
    breakdown = {name: statistics.median(s.get(name, 0.0) for s in steps) for name in names}
    result: dict[str, Any] = {"scene": path.stem, "width": width, "height": height, "spp": cfg.fixed_spp}
    for key, values in runs.items():
        result[key] = {"median_s": statistics.median(values), "runs_s": values}
    above = [p - b for p, b in zip(runs["process"], runs["libraries"])]
    result["above_libraries"] = ratio_stats(above)  # seconds, per round: the process less the bare import
    result["breakdown"] = breakdown
    result["breakdown_runs"] = steps
    start = ("interpreter start", "libraries", "testbench modules")
    result["startup"] = {"median_s": sum(breakdown.get(k, 0.0) for k in start)}
    for key, step in STAGES.items():
        found = breakdown.get(step, breakdown.get(f"run_scene: {step}", 0.0))
        result[key] = {"median_s": found}
    result["testbench_startup_s"] = breakdown.get("testbench modules", 0.0)
    return result
