"""The lab's physical side: a process of its own that path-traces the current scene in batches and measures it.

The server sends a ``Job`` for every change; ``serve`` renders it in batches
(``render_terms`` with seeds seed, seed + 1, ..., pooled exactly as
``bench.physical.adaptive.pool`` pools them) until the total's median relative
standard error reaches the default run's target (2 %) or the default run's
most samples (1024 spp), and drops it as soon as a newer job is waiting:
the next change cancels it between two batches.  Batches start at
``FIRST_SPP`` (the first image soon after a change: 2 spp) and double, up to
``BATCH_SAMPLES`` samples (so a change waits at most one short batch); the
schedule depends on the resolution alone, so the same scene and seed give
the same numbers.

After every batch it sends the image (``Update``: the pooled total, its
standard error, the signed error map GL - physical), and at 2, 4, 8, ...
spp and the last batch the figures: the as-configured and the calibrated
total bias with their standard errors (``bench.compare``,
``bench.analysis.calibrated``), the error ladder's largest rungs and its budget bar
(``bench.analysis.ladder``, ``bench.report.budget``).  In its own process the path
tracer never holds up GL's image, which the server renders at once.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from bench.analysis.calibrated import calibrate
from bench.analysis.ladder import error_ladder
from bench.base.limits import SEED_BOUND
from bench.compare.comparison import compare_term, reference
from bench.gl import render_gbuffer, shade_image
from bench.physical import PhysicalOptions, render_terms
from bench.physical.adaptive import median_relative_stderr, pool
from bench.report.budget import budget_bar
from bench.report.images import pack_floats, png_data_uri
from bench.report.kit import signed_map
from bench.scene import Scene
from bench.scene.mitsuba import scene_meshes

FIRST_SPP = 2  # the fewest that give a standard error: the first image soonest
BATCH_SAMPLES = 1 << 20  # samples per batch at most: 16 spp at 256^2, about 0.2 s on two cores
LARGEST_RUNGS = 5  # the rungs the page's waterfall shows


@dataclass(frozen=True)
class Job:
    """What to render: a change's ``generation`` (the server's count of changes) and its scene."""

    generation: int
    scene: Scene
    seed: int
    target_error: float
    max_spp: int
    options: PhysicalOptions = PhysicalOptions()


def batch_sizes(pixels: int, max_spp: int) -> Iterator[int]:
    """The samples per pixel of each batch: ``FIRST_SPP``, then the samples so far (doubling), at most
    ``BATCH_SAMPLES`` / pixels (and ``FIRST_SPP``), until ``max_spp`` in all."""
    cap = max(FIRST_SPP, BATCH_SAMPLES // max(pixels, 1))
    done, size = 0, FIRST_SPP
    while done < max_spp:
        size = min(size, cap, max_spp - done)
        if size < 2:  # render_terms needs two samples for a standard error
            return
        yield size
        done += size
        size = done


def serve(requests: Connection, results: Connection, variant: str) -> None:
    """Render the jobs ``requests`` brings, newest first, sending their updates to ``results``; None stops."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the server stops this process (Ctrl-C reaches both)
    import bench

    bench.use_variant(variant)
    job = requests.recv()
    while job is not None:
        for update in accumulate(job):
            results.send(update)
            if requests.poll():
                break
        else:
            job = requests.recv()  # finished: wait for the next change
            continue
        job = _latest(requests)


def _latest(requests: Connection) -> Job | None:
    """The newest job waiting (None if a stop is among them)."""
    job = requests.recv()
    while job is not None and requests.poll():
        job = requests.recv()
    return job


def accumulate(job: Job) -> Iterator[dict[str, Any]]:
    """The updates of ``job``: after each batch its image, and at 2, 4, 8, ... spp and the last its figures."""
    scene = job.scene
    meshes = scene_meshes(scene)
    gb = render_gbuffer(scene, meshes)
    gl = shade_image(scene, gb, meshes=meshes)
    width, height = scene.camera.resolution
    physical, done, figures_at, ladder_at = None, 0, FIRST_SPP, FIRST_SPP
    for batch, more in enumerate(batch_sizes(width * height, job.max_spp)):
        extra = render_terms(scene, more, (job.seed + batch) % SEED_BOUND, options=job.options, meshes=meshes)
        physical = extra if physical is None else {k: pool(physical[k], done, extra[k], more) for k in physical}
        done += more
        error = median_relative_stderr(physical["total"], gb.hit)
        finished = done >= job.max_spp or error is None or error <= job.target_error
        total = physical["total"]
        signed, top = signed_map(gl["total"] - total.mean, gb.hit)
        yield {"event": "physical", "generation": job.generation, "spp": done, "relative_error": error,
               "finished": finished, "phys": pack_floats(total.mean), "stderr": pack_floats(total.stderr),
               "signed": png_data_uri(signed), "signed_top": top}  # fmt: skip
        if gb.hit.any() and (done >= figures_at or finished):  # 2, 4, 8, ... spp
            figures_at = 2 * done
            figures = bias_figures(scene, gb, meshes, gl, physical, job.seed)
            yield {"event": "figures", "generation": job.generation, "spp": done, **figures}
            if done >= ladder_at or finished:  # 2, 8, 32, ... spp: the ladder costs twice the biases
                ladder_at = 4 * done
                calibrated = figures["calibrated_bias"]["value"]
                ladder = ladder_figures(scene, gb, meshes, physical, job.options, calibrated)
                yield {"event": "ladder", "generation": job.generation, "spp": done, **ladder}
        if finished:
            return


def bias_figures(scene: Scene, gb, meshes, gl: dict[str, np.ndarray], physical: dict, seed: int) -> dict:
    """The as-configured and the calibrated total bias of ``physical`` so far, in percent, with standard errors."""
    hit, total = gb.hit, physical["total"]
    prepared = reference(total, hit, seed)
    as_configured = compare_term(gl["total"], total, hit, seed, flip=False, prepared=prepared).result
    calibrated_gl = calibrate(scene, gb, meshes, physical).gl["total"]
    calibrated = compare_term(calibrated_gl, total, hit, seed, flip=False, prepared=prepared).result
    return {"bias": as_configured.bias_percent.model_dump(), "calibrated_bias": calibrated.bias_percent.model_dump()}


def ladder_figures(
    scene: Scene, gb, meshes, physical: dict, options: PhysicalOptions, calibrated: float | None
) -> dict:
    """The error ladder's largest rungs (in percent of the physical mean) and its budget bar with the
    ``calibrated`` bias beside it, as the report's index draws it."""
    ladder = error_ladder(scene, gb, meshes, physical, options)
    physical_mean = ladder.steps[-1].value
    largest = sorted(range(1, len(ladder.steps)), key=lambda i: -abs(ladder.steps[i].contribution))[:LARGEST_RUNGS]
    rungs = []
    for step in (ladder.steps[i] for i in sorted(largest)):
        stderr = 100.0 * step.stderr / physical_mean if physical_mean else None
        rungs.append({"name": step.name, "kind": step.kind, "percent": step.percent_of_physical,
                      "stderr_percent": stderr, "verdict": step.verdict})  # fmt: skip
    return {"rungs": rungs, "budget": str(budget_bar(ladder, calibrated))}
