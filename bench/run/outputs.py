"""A run's files: each scene's EXR and PNG, ``results.json`` and the report, and its stored references.

``write_outputs`` writes a run's files into ``--out`` (``bench.io.outdir``'s
rules), ``update_references`` and ``compare_references`` its references.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from pathlib import Path

from bench.io import outdir, references
from bench.io.exr import exr_layers, write_exr, write_png
from bench.io.outdir import OutputError
from bench.report import write_report
from bench.report.format import slug
from bench.results.document import Results, version_attributes, write_json
from bench.run.scene import SceneRun


def exr_attributes(run: SceneRun, results: Results) -> dict[str, str | int]:
    """The provenance in a scene's EXR header: scene hash, spp, seed, variant and software versions."""
    s = results.settings
    versions = version_attributes(results.software)
    return {"scene_hash": run.result.scene_hash, "spp": run.result.spp, "seed": s.seed, "variant": s.variant,
            **versions}  # fmt: skip


REPORT_FILES = ("results.json", "index.html")  # moved into place after the folders, the index last: it links to them


def output_names(stems: Sequence[str]) -> list[str]:
    """What a run of scenes ``stems`` writes at the top of ``--out``: each scene's folder (and its report page's
    folder where the stem is not a plain folder name, ``bench.report.format.slug``), results.json, index.html."""
    taken = {"index.html"}  # as write_report starts
    folders: list[str] = []
    for stem in stems:
        for name in (stem, slug(stem, taken)):
            if name not in folders:
                folders.append(name)
    return [*folders, *REPORT_FILES]


def check_outputs(stems: Sequence[str], out: Path, files: Sequence[Path] | None = None) -> None:
    """Refuse (``OutputError``), before anything renders, a run whose outputs run-bench could not write.

    A scene may not take a name run-bench uses for its own files, two scenes
    may not share a folder (compared case-insensitively, as macOS does), and
    nothing in ``out`` in the way of an output may be something run-bench did
    not write (``bench.io.outdir.check_replaceable``).  ``files`` are the
    scene files, for the messages.
    """
    where = list(files) if files is not None else [out / stem for stem in stems]
    seen: dict[str, int] = {}
    for i, stem in enumerate(stems):
        if outdir.reserved_name(stem):
            raise OutputError(f"{where[i]}: the scene name {stem!r} is taken by run-bench's own files under --out; "
                              "rename the scene file")  # fmt: skip
        j = seen.setdefault(stem.lower(), i)
        if j != i:
            raise OutputError(f"{where[i]}: same name as {where[j]}: both would write {out / stem}; rename one")
    outdir.check_replaceable(out, output_names(stems))
    perf = out / "perf.json"
    if perf.is_file():
        try:
            json.loads(perf.read_text(encoding="utf-8"))
        except (ValueError, RecursionError) as err:
            raise OutputError(f"{perf}: not valid JSON ({err}); run 'run-bench perf' again or remove it") from None


def write_outputs(runs: list[SceneRun], results: Results, out: Path) -> Path:
    """Every file of a run under ``out``, through a staging folder, each moved into place in one step; returns
    the report's index.

    Per scene ``<stem>/render.exr``, ``gl.png`` and ``physical.png`` (and its
    report page), then ``results.json`` and ``index.html``; the report shows
    the benchmarks when ``out`` holds a ``perf.json`` (and ``perf.svg``).
    Nothing run-bench did not write is replaced: ``check_outputs`` refuses
    first.  It holds the lock on ``out`` (``bench.io.outdir.lock_outputs``)
    unless its caller does already.
    """
    stems = [r.stem for r in runs]
    with outdir.lock_outputs(out):
        check_outputs(stems, out)
        with outdir.staging(out) as stage:
            tmp = stage.path
            for r in runs:
                folder = tmp / r.stem
                folder.mkdir()
                write_exr(folder / "render.exr", exr_layers(r.gl, r.physical), exr_attributes(r, results))
                write_png(folder / "gl.png", r.gl["total"])
                write_png(folder / "physical.png", r.physical["total"].mean)
            write_json(tmp / "results.json", results)
            perf_path = out / "perf.json"
            perf = json.loads(perf_path.read_text(encoding="utf-8")) if perf_path.is_file() else None
            if perf is not None and (out / "perf.svg").is_file():
                shutil.copy(out / "perf.svg", tmp / "perf.svg")  # the report inlines it; the file stays perf's
            index = write_report(results, {r.stem: r.images for r in runs}, tmp, perf=perf,
                                 earlier=earlier_scenes(out, stems))  # fmt: skip
            folders = sorted(p.name for p in tmp.iterdir() if p.is_dir())
            stage.commit([*folders, *REPORT_FILES])
    return out / index.name


def earlier_scenes(out: Path, stems: Sequence[str]) -> list[tuple[str, str]]:
    """(folder, date) of each scene folder in ``out`` that an earlier run-bench wrote and this run does not
    rewrite: the index lists them as from an earlier run, so that it covers what its folder holds."""
    import datetime

    taken = set(output_names(stems))
    earlier = []
    for folder in outdir.own_folders(out):
        page, exr = folder / "index.html", folder / "render.exr"
        if folder.name not in taken and page.is_file() and exr.is_file():
            when = datetime.datetime.fromtimestamp(exr.stat().st_mtime, datetime.UTC)
            earlier.append((folder.name, when.strftime("%Y-%m-%d %H:%M UTC")))
    return earlier


def update_references(runs: list[SceneRun], results: Results, ref_dir: Path) -> Path:
    """Overwrite the runs' references in ``ref_dir`` and its manifest (only when asked for); returns the manifest."""
    entries = [(r.stem, exr_layers(r.gl, r.physical), exr_attributes(r, results)) for r in runs]
    return references.update_references(entries, ref_dir)


def compare_references(runs: list[SceneRun], spp: int, ref_dir: Path) -> list[str]:
    """Compare each run with its stored reference; one line per layer that differs significantly."""
    failures = []
    for r in runs:
        check = references.compare_with_reference(
            r.stem, exr_layers(r.gl, r.physical), ref_dir, r.result.scene_hash, spp, allowance=r.allowance
        )
        failures += check.failures()
    return failures
