"""The testbench's renders against one plain ``mi.render`` of the same scene: its physical terms, and a whole scene.

Both sides of each ratio are timed interleaved (``time_rounds``), so a busy
machine slows both alike; every ratio is the median of per-pair ratios, with
their spread (``ratio_stats``).

* ``measure_terms``: ``render_terms`` (exact delta-light passes and one traced
  path per sample) against a plain render of the same full scene (the GL
  lights emitting pi Ld, the constant environment, the area emitters), the
  ``path`` integrator at the same ``max_depth`` and spp, a box-filtered film;
* ``measure_end_to_end``: ``bench.run.scene.run_scene`` (G-buffer, GL, physical,
  comparison, falloff, ladder) and writing its files and report page, against
  the plain render at the same resolution and spp; and from the same calls,
  the share of ``run_scene``'s wall time spent comparing (``reference_terms`` and ``compare_terms``,
  for the comparison and the calibrated comparison).
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import statistics
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from bench.scene import Scene
from bench.tools.perf.config import Config
from bench.tools.perf.timing import pair_ratios, ratio_stats, time_rounds

Progress = Callable[[str], None]
COMPARISON_STAGES = ("comparison", "calibration")  # run_scene's progress steps of its comparison stage


def scene_files(names: tuple[str, ...] | None) -> list[Path]:
    """The scene files of ``names`` in ./scenes (None: every one); FileNotFoundError if there are none."""
    paths = sorted(Path("scenes").glob("*.toml")) if names is None else [Path("scenes") / f"{s}.toml" for s in names]
    if not paths:
        raise FileNotFoundError("scenes/: no scene files; run from the project folder")
    return paths


def load_at(path: Path, resolution: tuple[int, int] | None) -> Scene:
    """The scene of ``path``, at ``resolution`` if one is given (else its own)."""
    from bench.scene import load_scene

    scene = load_scene(path)
    if resolution:
        scene = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, resolution=tuple(resolution)))
    return scene


def plain_render(scene: Scene, meshes: list, spp: int, seed: int) -> Callable[[], Any]:
    """One ``mi.render`` of ``scene``'s full physical side: what a Mitsuba user would run to see its total.

    Evaluated and synchronised inside the call: on LLVM ``mi.render`` only
    traces, and would otherwise return in almost no time.
    """
    import drjit as dr
    import mitsuba as mi

    from bench.physical import PhysicalOptions, build_scene
    from bench.scene.camera import sensor_dict

    has_area = any(max(s.material.emission[:3]) > 0 for s in scene.shapes)
    mi_scene = build_scene(
        scene,
        meshes,
        lights=[(light, light.diffuse) for light in scene.lights],
        environment=scene.light_model.ambient[:3],
        emission=has_area,
    )
    sensor_spec = sensor_dict(scene.camera, {"type": "independent", "sample_count": spp})
    sensor_spec["film"]["rfilter"] = {"type": "box"}  # sensor_dict's already: each sample counts in its pixel only
    sensor = mi.load_dict(sensor_spec)
    integrator = mi.load_dict({"type": "path", "max_depth": PhysicalOptions().max_depth})

    def render() -> Any:
        image = mi.render(mi_scene, sensor=sensor, integrator=integrator, spp=spp, seed=seed)
        dr.eval(image)
        dr.sync_thread()
        return image

    return render


def _timing_record(timing: Any, samples: int) -> dict[str, Any]:
    return {
        "first_s": timing.first_s,
        "median_s": timing.median_s,
        "runs_s": timing.runs_s,
        "msamples_per_s": samples / timing.median_s / 1e6,
    }


def measure_terms(cfg: Config, progress: Progress) -> list[dict]:
    """Per scene of ``cfg.terms_scenes``: ``render_terms`` against one plain ``mi.render``, interleaved."""
    from bench.physical import PhysicalOptions, render_terms
    from bench.scene.mitsuba import scene_meshes

    out = []
    for path in scene_files(cfg.terms_scenes):
        scene = load_at(path, cfg.terms_resolution)
        meshes = scene_meshes(scene)
        spp, seed = cfg.terms_spp, 0
        width, height = scene.camera.resolution
        progress(f"render_terms and mi.render: {path.stem}, {width}x{height}, {spp} spp")

        def terms(scene: Scene = scene, meshes: list = meshes, spp: int = spp, seed: int = seed) -> Any:
            return render_terms(scene, spp, seed, meshes=meshes)

        (t_terms, _), (t_plain, _) = time_rounds([terms, plain_render(scene, meshes, spp, seed)], cfg.terms_runs)
        samples = width * height * spp
        out.append(
            {
                "scene": path.stem,
                "width": width,
                "height": height,
                "spp": spp,
                "lights": len(scene.lights),
                "max_depth": PhysicalOptions().max_depth,
                "render_terms": _timing_record(t_terms, samples),
                "plain_render": _timing_record(t_plain, samples),
                "ratio": ratio_stats(pair_ratios(t_terms.runs_s, t_plain.runs_s)),  # render_terms' time / plain's
            }
        )
    return out


# bench.run.scene's functions of the comparison stage (flip_metrics: the total's FLIP, for both comparisons at once)
COMPARISON_CALLS = ("reference_terms", "compare_terms", "flip_metrics")


@contextlib.contextmanager
def _time_compare_terms(seconds: list[float]) -> Iterator[None]:
    """``bench.run.scene``'s ``COMPARISON_CALLS`` wrapped to add each call's wall time to ``seconds``."""
    from bench.run import scene as pipeline

    originals = {name: getattr(pipeline, name) for name in COMPARISON_CALLS}

    def timed(original: Callable[..., Any]) -> Callable[..., Any]:
        def call(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                seconds.append(time.perf_counter() - start)

        return call

    for name, original in originals.items():
        setattr(pipeline, name, timed(original))
    try:
        yield
    finally:
        for name, original in originals.items():
            setattr(pipeline, name, original)


def stage_seconds(marks: list[tuple[str, float]], start: float, end: float) -> dict[str, float]:
    """Seconds from each progress step of ``run_scene`` to the next (the first from ``start``, the last to ``end``)."""
    times = [("setup", start), *marks, ("end", end)]
    out: dict[str, float] = {}
    for (name, t0), (_, t1) in itertools.pairwise(times):
        out[name] = out.get(name, 0.0) + t1 - t0
    return out


def timed_run(scene: Scene, stem: str, spp: int, out: Path) -> dict[str, Any]:
    """``run_scene`` of ``scene`` (seed 0) and ``write_outputs`` of it into the new folder ``out``, as run-bench
    runs one scene: the seconds of each, those of each of ``run_scene``'s progress steps, and what it withheld."""
    import bench
    from bench.physical import PhysicalOptions
    from bench.results.document import build_results
    from bench.run import outputs
    from bench.run import scene as pipeline

    settings = {"spp": spp, "seed": 0, "resolution": scene.camera.resolution, "shading": None, "specular": None,
                "spot": PhysicalOptions().spot, "variant": bench.variant(), "target_error": None,
                "time_budget": None}  # fmt: skip
    marks: list[tuple[str, float]] = []
    start = time.perf_counter()
    run = pipeline.run_scene(
        scene, stem, spp=spp, seed=0, progress=lambda what: marks.append((what, time.perf_counter()))
    )
    rendered = time.perf_counter()
    outputs.write_outputs([run], build_results([run.result], settings), out)
    return {"run_scene_s": rendered - start, "report_s": time.perf_counter() - rendered,
            "stages_s": stage_seconds(marks, start, rendered), "withheld": run.result.withheld}  # fmt: skip


def measure_end_to_end(cfg: Config, progress: Progress) -> dict[str, Any]:
    """``run_scene`` plus its files and report, against one plain ``mi.render``, interleaved; the comparison share.

    A first pass at ``cfg.e2e_warmup_resolution`` compiles (or loads from the
    kernel cache) the kernels both sides use, for a fraction of a full call.
    """
    from bench.scene.mitsuba import scene_meshes

    path = scene_files((cfg.e2e_scene,))[0]
    spp, seed = cfg.e2e_spp, 0
    calls: list[dict[str, Any]] = []

    def whole(scene: Scene, folder: Path) -> Callable[[], None]:
        def call() -> None:
            compare_s: list[float] = []
            with _time_compare_terms(compare_s):
                timed = timed_run(scene, path.stem, spp, folder / str(len(calls)))  # a new folder each call
            calls.append({"run_scene_s": timed["run_scene_s"], "report_s": timed["report_s"],
                          "compare_s": sum(compare_s), "compare_calls": len(compare_s),
                          "withheld": timed["withheld"], "stages_s": timed["stages_s"]})  # fmt: skip

        return call

    warmup = None
    with tempfile.TemporaryDirectory(prefix="perf-e2e-") as tmp:
        if cfg.e2e_warmup_resolution:
            warm = load_at(path, cfg.e2e_warmup_resolution)
            w, h = warm.camera.resolution
            progress(f"end to end: {path.stem}, warm-up at {w}x{h}")
            (t_warm, _), (t_warm_plain, _) = time_rounds(
                [whole(warm, Path(tmp) / "warm"), plain_render(warm, scene_meshes(warm), spp, seed)], 1, warmup=False
            )
            warmup = {"width": w, "height": h, "whole_s": t_warm.first_s, "plain_render_s": t_warm_plain.first_s}
            calls.clear()
        scene = load_at(path, cfg.e2e_resolution)
        width, height = scene.camera.resolution
        progress(f"end to end: {path.stem}, {width}x{height}, {spp} spp, {cfg.e2e_runs} pairs")
        meshes = scene_meshes(scene)
        # every pair timed: after the warm-up, a further first call of each would cost a minute for little
        (t_whole, _), (t_plain, _) = time_rounds(
            [whole(scene, Path(tmp) / "run"), plain_render(scene, meshes, spp, seed)], cfg.e2e_runs, warmup=False
        )
    if any(c["compare_calls"] == 0 and c["withheld"] is None for c in calls):
        raise RuntimeError("end to end: compare_terms was never called; bench.run.scene no longer calls it by name")
    return {
        "scene": path.stem,
        "width": width,
        "height": height,
        "spp": spp,
        "lights": len(scene.lights),
        "warmup": warmup,
        "whole": {
            "median_s": t_whole.median_s,
            "runs_s": t_whole.runs_s,
            "run_scene_median_s": statistics.median(c["run_scene_s"] for c in calls),
            "report_median_s": statistics.median(c["report_s"] for c in calls),
        },
        "plain_render": {
            "median_s": t_plain.median_s,
            "runs_s": t_plain.runs_s,
            "msamples_per_s": width * height * spp / t_plain.median_s / 1e6,
        },
        "ratio": ratio_stats(pair_ratios(t_whole.runs_s, t_plain.runs_s)),  # (run_scene + files) / plain render
        # reference_terms' and compare_terms' seconds (the comparison and the calibrated one) over run_scene's
        "comparison_share": ratio_stats([c["compare_s"] / c["run_scene_s"] for c in calls]),
        # the 'comparison' and 'calibration' steps (compare_terms and calibrate's fit) over run_scene's
        "comparison_stage_share": ratio_stats(
            [sum(c["stages_s"].get(k, 0.0) for k in COMPARISON_STAGES) / c["run_scene_s"] for c in calls]
        ),
        "calls": calls,
    }
