"""``run-bench sweep GRID.toml``: many variants of one scene, each a full run, and an atlas of their figures.

The grid (``bench.tools.sweep.grid``) names a base scene and axes over its fields; every point is a whole
``run-bench`` run of that variant (``bench.tools.sweep.run``: here, in a process pool, or as Ray tasks),
written under ``--out`` (default ``reports/sweep/<grid stem>``) as ``point-<key>/`` with its scene page,
``sweep.json`` with every point's figures, and ``index.html``, the atlas (``bench.tools.sweep.atlas``).
Finished points are cached (``bench.tools.sweep.store``); ``docs/sweep.md`` describes it all.

Exit status: 0 every point ran or came from the cache, and passed its equivalence self-check; 1 a
point failed or failed the self-check (the others still run; sweep.json says which); 2 bad input, one
line naming the file and key (the grid, its base scene, an option), or --out in use; 130 and 143
interrupted by SIGINT and SIGTERM (the finished points are kept, and a rerun skips them).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bench.run import command

if TYPE_CHECKING:
    from bench.tools.sweep.grid import Grid, Point
    from bench.tools.sweep.run import Task

PROG = "run-bench sweep"
EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = command.EXIT_OK, command.EXIT_FAILED, command.EXIT_BAD_INPUT
DEFAULT_SPP = 64
MAX_WORKERS = 1024
SWEEP_JSON_EVERY = 2.0  # seconds between rewrites of sweep.json while points finish
INTERRUPTED = "the finished points are kept, a rerun skips them"


def build_parser() -> argparse.ArgumentParser:
    p = command.tool_parser(PROG, __doc__)
    p.add_argument("grid", type=Path, metavar="GRID", help="the grid file (TOML: a base scene and axes)")
    command.add_output(p, None, "output folder (default: reports/sweep/<GRID's stem>)")
    p.add_argument(
        "--workers",
        type=command.bounded(1, MAX_WORKERS),
        metavar="N",
        help="points run at once: 1 runs them in this process; default: the CPU count",
    )
    p.add_argument(
        "--ray",
        metavar="ADDRESS",
        help="run each point as a Ray task: 'auto' starts a local Ray instance of --workers CPUs, "
        "an address (host:port, ray://host:10001) joins that cluster",
    )
    p.add_argument(
        "--spp", type=command.spp, help=f"samples per pixel of every point (default: the grid's, or {DEFAULT_SPP})"
    )
    p.add_argument(
        "--seed", type=command.seed, help="the path tracer's seed for every point (default: the grid's, or 0)"
    )
    p.add_argument("--resolution", type=command.resolution, metavar="WxH", help="override every point's resolution")
    p.add_argument("--spot", choices=("gl", "mitsuba"), default="gl", help="physical spot profile (default: gl)")
    command.add_variant(p)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the sweep; the exit status of the module docstring."""
    args = build_parser().parse_args(argv)
    return command.run(PROG, lambda: _loaded(args), variant=args.variant, interrupted=INTERRUPTED)


def _loaded(args: argparse.Namespace) -> int:
    from bench.tools.sweep.grid import expand, load_grid

    grid = load_grid(args.grid)
    return _sweep(args, grid, expand(grid, args.resolution or grid.run.get("resolution")))


@dataclass(frozen=True)
class Plan:
    """How a sweep runs: where, with what settings, how many at once, and each point's cache key."""

    out: Path
    spp: int
    seed: int
    workers: int
    settings: dict[str, Any]  # what changes a point's numbers, with the software (the cache key's parts)
    software: dict[str, str]
    keys: list[str]


def plan(args: argparse.Namespace, grid: Grid, points: list[Point]) -> Plan:
    """The sweep's plan; GridError or ResourceError, before anything is locked or rendered, if it cannot run."""
    import bench
    from bench.base.messages import shown_path
    from bench.io import outdir
    from bench.results.document import software_versions
    from bench.run import resources
    from bench.tools.sweep import store
    from bench.tools.sweep.grid import GridError

    spp = args.spp if args.spp is not None else grid.run.get("spp", DEFAULT_SPP)
    seed = args.seed if args.seed is not None else grid.run.get("seed", 0)
    workers = args.workers or os.cpu_count() or 1
    if outdir.reserved_name(grid.stem):
        raise GridError(f"{shown_path(grid.path)}: scene: the name {grid.stem!r} is taken by run-bench's own files")
    settings = {"spp": spp, "seed": seed, "spot": args.spot, "variant": bench.variant()}
    software = software_versions()
    keys = [store.point_key(p.scene_hash, settings, software) for p in points]
    largest = max((p.scene.camera.resolution for p in points), key=lambda r: r[0] * r[1])
    free = resources.available_bytes()
    at_once = 1 if args.ray and args.ray != "auto" else min(workers, len(set(keys)))
    resources.check_memory(shown_path(grid.path), largest, spp, 0, None if free is None else free // at_once)
    out = args.out or Path("reports") / "sweep" / grid.path.stem
    return Plan(out, spp, seed, workers, settings, software, keys)


def _sweep(args: argparse.Namespace, grid: Grid, points: list[Point]) -> int:
    """Run the points not in the cache under the lock on --out, write each as it finishes, then the atlas."""
    from bench.tools.sweep import store
    from bench.tools.sweep.atlas import render_atlas

    how = plan(args, grid, points)
    say, tell = command.sayer(args.quiet), command.teller(args.quiet)  # the results on stdout, progress on stderr
    with command.locked(how.out, args.wait, tell, store.output_names(dict.fromkeys(how.keys))):
        entries = [_entry(p, k, grid.stem, store.cached(how.out, k, grid.stem)) for p, k in zip(points, how.keys)]
        header = _header(args, grid, how)
        todo = _tasks(grid, points, how, entries)
        tell(
            f"{grid.path}: {len(points)} points, {len(points) - sum(e['status'] == 'pending' for e in entries)} "
            f"cached, {len(todo)} to run ({header['execution']['mode']}, {how.workers} workers) into {how.out}"
        )
        _run_points(args, how, header, entries, todo, tell)
        text = store.sweep_document(header, entries)
        store.store_sweep(how.out, text, render_atlas(json.loads(text), grid.figures))
    return _summary(entries, header["execution"], how.out, say)


def _header(args: argparse.Namespace, grid: Grid, how: Plan) -> dict[str, Any]:
    """sweep.json's fields before its points: the grid, the settings, the software and how the points run."""
    from bench.tools.sweep.grid import describe

    return {
        "grid": str(grid.path),
        "name": grid.name,
        "description": grid.description,
        "base_scene": str(grid.base),
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "settings": {**how.settings, "resolution": list(args.resolution or grid.run.get("resolution") or []) or None},
        "software": how.software,
        "combine": grid.combine,
        "axes": describe(grid),
        "execution": {
            "mode": "ray" if args.ray else "serial" if how.workers == 1 else "pool",
            "workers": how.workers,
            "ray_address": args.ray,
            "points_run": 0,
            "seconds": 0.0,
            "points_per_second": None,
        },
    }


def _tasks(grid: Grid, points: list[Point], how: Plan, entries: list[dict[str, Any]]) -> dict[str, Task]:
    """A task per cache key still pending (points that are the same scene run once)."""
    from bench.tools.sweep.run import Task

    todo = {}
    for p, k, e in zip(points, how.keys, entries):
        if e["status"] == "pending" and k not in todo:
            todo[k] = Task(p.index, k, grid.stem, p.data, str(grid.base), how.spp, how.seed,
                           how.settings["spot"], how.settings["variant"])  # fmt: skip
    return todo


def _run_points(
    args: argparse.Namespace,
    how: Plan,
    header: dict[str, Any],
    entries: list[dict[str, Any]],
    todo: dict[str, Task],
    tell: Callable[[str], None],
) -> None:
    """Run ``todo``, recording each point as it finishes (``_record``); the header's execution gets the timing.
    ``tell`` says each point's end (progress).  Interrupted before any point finished, nothing is written: --out
    stays as it was (a Ray address that does not answer keeps ``ray.init`` trying until Ctrl-C)."""
    from bench.base.files import Interrupted
    from bench.tools.sweep import store
    from bench.tools.sweep.run import execute

    started, finished, written = time.perf_counter(), [], [0.0]

    def on_done(result: dict[str, Any]) -> None:
        mine = [e for e, k in zip(entries, how.keys) if k == result["key"]]
        now = time.perf_counter()  # sweep.json grows with the points: rewritten every SWEEP_JSON_EVERY s
        due = now - written[0] >= SWEEP_JSON_EVERY
        _record(how.out, result, mine, lambda: store.sweep_document(header, entries) if due else None,
                {"settings": how.settings, "software": how.software})  # fmt: skip
        written[0] = now if due else written[0]
        finished.append(result["key"])
        what = f"FAILED: {result['error']}" if "error" in result else f"done ({result['seconds']:.1f} s)"
        tell(f"[{len(finished)}/{len(todo)}] {', '.join(mine[0]['labels'])}: {what}")

    try:
        mode = execute(list(todo.values()), on_done, workers=how.workers, ray_address=args.ray)
    except Interrupted:  # the finished points are in their folders: say so in sweep.json too (none: nothing to say)
        if finished:
            store.store_sweep(how.out, store.sweep_document(header, entries), None)
        raise
    seconds = time.perf_counter() - started
    header["execution"].update(
        mode=mode,
        points_run=len(todo),
        seconds=seconds,
        points_per_second=len(todo) / seconds if todo and seconds > 0 else None,
    )


def _summary(entries: list[dict[str, Any]], execution: dict[str, Any], out: Path, say: Callable[[str], None]) -> int:
    """Say how the sweep went; its exit status."""
    failed = [e for e in entries if e["status"] != "done"]
    unequal = [e for e in entries if e["status"] == "done" and not e["figures"]["equivalence_passed"]]
    rate = execution["points_per_second"]
    cached = sum(e["cached"] for e in entries)
    say(
        f"{len(entries)} points: {len(entries) - len(failed)} done ({cached} cached), {len(failed)} failed; "
        f"{execution['points_run']} run in {execution['seconds']:.1f} s"
        + (f" ({rate:.2f} points/s)" if rate else "")
        + f"; atlas: {(out / 'index.html').resolve()}"
    )
    for e in failed:
        say(f"FAILED: {', '.join(e['labels'])}: {e['error'] or e['status']}")
    for e in unequal:
        say(f"warning: {', '.join(e['labels'])}: the equivalence self-check failed; its comparison is withheld")
    return EXIT_FAILED if failed or unequal else EXIT_OK


def _record(out: Path, result: dict[str, Any], mine: list[dict[str, Any]], sweep_text: Callable[[], str | None],
            provenance: dict[str, Any]) -> None:  # fmt: skip
    """A finished point's result into its entries of sweep.json (``mine``) and onto disk: its folder (with its
    cache entry) when it succeeded, and ``sweep_text()`` (None: not now) as sweep.json.  If the writing is
    interrupted the entries are as before, so sweep.json never claims a point whose folder is missing."""
    from bench.tools.sweep import store

    before = [dict(e) for e in mine]
    try:
        for e in mine:
            if "error" in result:
                e.update(status="failed", error=result["error"])
            else:
                e.update(status="done", figures=result["figures"], seconds=result["seconds"])
        text = sweep_text()
        if "error" in result:
            if text is not None:
                store.store_sweep(out, text, None)
            return
        cache = {"key": result["key"], "scene_hash": result["scene_hash"], **provenance, "labels": mine[0]["labels"],
                 "values": mine[0]["values"], "figures": result["figures"], "seconds": result["seconds"]}  # fmt: skip
        store.store_point(out, result, cache, text)
    except BaseException:
        for e, old in zip(mine, before):
            e.clear()
            e.update(old)
        raise


def _entry(point: Point, key: str, stem: str, cached: dict[str, Any] | None) -> dict[str, Any]:
    """A point's record in sweep.json; from the cache when it holds the point."""
    from bench.tools.sweep.store import folder

    return {
        "index": point.index,
        "coords": list(point.coords),
        "labels": list(point.labels),
        "values": point.values,
        "scene_hash": point.scene_hash,
        "key": key,
        "folder": folder(key),
        "page": f"{folder(key)}/{stem}/index.html",
        "status": "done" if cached else "pending",
        "cached": cached is not None,
        "error": None,
        "figures": cached["figures"] if cached else None,
        "seconds": cached.get("seconds") if cached else None,
    }
