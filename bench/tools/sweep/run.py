"""Running a sweep's points: in this process, in a local process pool, or as Ray tasks; the results come back here.

A point travels as a ``Task``: plain data, the point's whole scene as TOML data rather than a path, so a
worker needs the project installed but no scene file (mesh files are the exception: they are read where
the point runs, at the path the base scene gives).  ``run_point`` is the whole run of one point, wherever
it runs: ``pipeline.run_scene`` (every term, comparison, calibrated figures, falloff, ladder), then
``outputs.write_outputs`` into a temporary folder, whose files it returns as bytes with the headline
figures; the driver writes them (``bench.tools.sweep.store``).  A point that raises returns its error instead:
it does not stop the others.

Determinism: a point's numbers depend on its scene, spp, seed, variant and spot profile only, so the
same point gives the same figures in any mode and with any number of workers.

Pool workers are started with 'spawn' (Dr.Jit's LLVM state does not survive ``fork``), ignore SIGINT
(the driver decides) and are terminated when the driver is interrupted; finished points are kept.
"""

from __future__ import annotations

import signal
import tempfile
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from bench.base.messages import one_line
from bench.scene import SceneError

SKIPPED_FILES = (".run-bench", "run-bench.json")  # the temporary --out's ownership records, not outputs


class SweepError(SceneError):
    """A sweep cannot run as asked (Ray missing or unreachable, a bad option); one line."""


@dataclass(frozen=True)
class Task:
    """What a worker needs to run one point: plain, picklable data."""

    index: int
    key: str  # the cache key (``bench.tools.sweep.store.point_key``)
    stem: str  # the base scene's stem: the folder of the point's scene page
    scene_data: dict[str, Any]  # the point's scene as TOML data
    base_path: str  # the base scene file: mesh file names are relative to it, results name it
    spp: int
    seed: int
    spot: str
    variant: str


def run_point(task: Task) -> dict[str, Any]:
    """Run one point and return ``{index, key, figures, files, seconds}``, or ``{index, key, error}`` if it fails."""
    started = time.perf_counter()
    try:
        return {**_run(task), "index": task.index, "key": task.key, "seconds": time.perf_counter() - started}
    except Exception as err:  # any failure of this point is reported with it, the sweep goes on
        return {"index": task.index, "key": task.key, "error": one_line(f"{type(err).__name__}: {err}")}


def _run(task: Task) -> dict[str, Any]:
    import bench

    if bench.variant() != task.variant:
        bench.use_variant(task.variant)
    from bench.physical import PhysicalOptions
    from bench.results.document import build_results
    from bench.run import outputs
    from bench.run import scene as pipeline
    from bench.scene import scene_from_dict
    from bench.tools.sweep.figures import headline_figures

    scene = scene_from_dict(task.scene_data, task.base_path)
    run = pipeline.run_scene(scene, task.stem, spp=task.spp, seed=task.seed, options=PhysicalOptions(spot=task.spot))
    settings = {
        "spp": task.spp,
        "seed": task.seed,
        "resolution": None,
        "shading": None,
        "specular": None,
        "spot": task.spot,
        "variant": bench.variant(),
        "target_error": None,
        "time_budget": None,
    }
    results = build_results([run.result], settings)
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        out = Path(tmp) / "out"
        outputs.write_outputs([run], results, out)
        files = {
            p.relative_to(out).as_posix(): p.read_bytes()
            for p in sorted(out.rglob("*"))
            if p.is_file() and p.name not in SKIPPED_FILES
        }
    return {"figures": headline_figures(run.result), "files": files, "scene_hash": run.result.scene_hash}


def _init_worker(variant: str) -> None:
    """A pool worker: SIGINT is the driver's to handle; the driver's variant (Dr.Jit keeps its own thread pool)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import bench

    bench.use_variant(variant)


def execute(
    tasks: list[Task], on_done: Callable[[dict[str, Any]], None], *, workers: int = 1, ray_address: str | None = None
) -> str:
    """Run ``tasks``, calling ``on_done(result)`` in this process as each finishes; returns the mode used.

    ``workers`` 1 runs them here, one after another ("serial"); more, in a pool of that many processes
    ("pool"); ``ray_address`` as Ray tasks ("ray": "auto" starts a local instance of ``workers`` CPUs).
    """
    if not tasks:
        return "ray" if ray_address else "serial" if workers <= 1 else "pool"
    if ray_address:
        _execute_ray(tasks, on_done, workers, ray_address)
        return "ray"
    if workers <= 1:
        for task in tasks:
            on_done(run_point(task))
        return "serial"
    _execute_pool(tasks, on_done, min(workers, len(tasks)))
    return "pool"


def _execute_pool(tasks: list[Task], on_done: Callable[[dict[str, Any]], None], workers: int) -> None:
    pool = ProcessPoolExecutor(
        workers, mp_context=get_context("spawn"), initializer=_init_worker, initargs=(tasks[0].variant,)
    )
    finished = False
    try:
        pending: dict[Future, Task] = {pool.submit(run_point, t): t for t in tasks}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                task = pending.pop(future)
                try:
                    result = future.result()
                except Exception as err:  # the worker process died (BrokenProcessPool) or the result did not pickle
                    result = {
                        "index": task.index,
                        "key": task.key,
                        "error": one_line(f"the worker failed: {type(err).__name__}: {err}"),
                    }
                on_done(result)
        finished = True
    finally:
        if finished:
            pool.shutdown(wait=True)
        else:  # interrupted: stop at once, the finished points are already kept
            processes = list(getattr(pool, "_processes", {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for process in processes:
                process.terminate()
            for process in processes:
                process.join(5)


@contextmanager
def ray_session(address: str, workers: int) -> Iterator[Any]:
    """The ``ray`` module, connected: to ``address``, or (``auto``) to a local instance started with ``workers``
    CPUs and no dashboard, shut down afterwards; a session already open in this process is used as it is."""
    try:
        import ray
    except ImportError:
        raise SweepError(
            "--ray: Ray is not installed; install the extra: pip install -e '.[ray]' (tools/setup.sh does)"
        ) from None
    if ray.is_initialized():
        yield ray
        return
    import logging

    quiet = {"include_dashboard": False, "log_to_driver": False, "logging_level": logging.ERROR}
    try:
        if address == "auto":
            ray.init(num_cpus=workers, object_store_memory=256 << 20, **quiet)
        else:
            ray.init(address=address, **quiet)
    except Exception as err:  # ConnectionError, a bad address, a cluster that will not start
        raise SweepError(f"--ray: {address}: cannot start or reach Ray{_token_hint(err)}: {type(err).__name__}: "
                         f"{err}") from None  # fmt: skip
    try:
        yield ray
    finally:
        ray.shutdown()


def _token_hint(err: Exception) -> str:
    """How to connect to a cluster that refused this driver's (missing or other) token, if that is what ``err`` says."""
    text = f"{type(err).__name__} {err}".lower()
    if "token" not in text and "authenticat" not in text:
        return ""
    return (" (the cluster authenticates with a token, Ray's default: run run-bench with RAY_AUTH_MODE=token and "
            "the head's token in RAY_AUTH_TOKEN_PATH or RAY_AUTH_TOKEN; docs/sweep.md)")  # fmt: skip


def _execute_ray(tasks: list[Task], on_done: Callable[[dict[str, Any]], None], workers: int, address: str) -> None:
    with ray_session(address, workers) as ray:
        remote = ray.remote(num_cpus=1, max_retries=0)(run_point)
        pending = {remote.remote(t): t for t in tasks}
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                task = pending.pop(ready[0])
                try:
                    result = ray.get(ready[0])
                except Exception as err:  # the task's worker died, or the node was lost
                    result = {
                        "index": task.index,
                        "key": task.key,
                        "error": one_line(f"the Ray task failed: {type(err).__name__}: {err}"),
                    }
                on_done(result)
        finally:
            for ref in pending:  # interrupted: the points not yet finished are dropped
                ray.cancel(ref, force=True)
