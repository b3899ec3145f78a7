"""A sweep's folder: one folder per finished point (its run's report and ``point.json``), ``sweep.json``, the atlas.

Layout under ``--out``::

    index.html                  the atlas (``bench.tools.sweep.atlas``)
    sweep.json                  every point: its values, scene hash, status and headline figures
    point-<key>/point.json      the point's cache entry: its key, settings and figures
    point-<key>/index.html, results.json, <stem>/...   what ``run-bench`` writes for that one scene

The cache: a point's key is a digest of its scene hash, the settings that change its numbers (spp, seed,
spot profile, variant) and the software versions, so a point whose ``point-<key>/point.json`` is intact
is not run again, and a change of settings runs it anew (a new key).  Each point's folder lands in one
rename as it finishes (sweep.json with it every few seconds, and as an interrupt stops the sweep), so
an interrupted sweep keeps every finished point.
Everything goes through ``bench.io.outdir``: markers, the manifest, staging folders, no foreign file
replaced.  Point folders of earlier sweeps that the grid no longer has (other settings, a changed grid) stay:
they are cache entries, and nothing the user did not ask to replace is deleted; sweep.json and the atlas
list the grid's points only.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from bench.base.files import write_text
from bench.base.jsonsafe import jsonsafe
from bench.io import outdir

POINT_FILE = "point.json"
POINT_FORMAT, SWEEP_FORMAT = "bench-sweep-point/1", "bench-sweep/1"
_FOLDER = re.compile(r"point-[0-9a-f]{16}")


def point_key(scene_hash: str, settings: Mapping[str, Any], software: Mapping[str, str]) -> str:
    """The cache key of a point: its scene, the settings that change its numbers, the software that computes them."""
    text = json.dumps(
        {"scene_hash": scene_hash, "settings": dict(settings), "software": dict(software)}, sort_keys=True
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def folder(key: str) -> str:
    """The name of a point's folder under --out."""
    return f"point-{key}"


def cached(out: Path, key: str, stem: str) -> dict[str, Any] | None:
    """The cache entry of point ``key`` in ``out`` when it is intact (its key matches, its page is there), else None."""
    where = Path(out) / folder(key)
    try:
        entry = json.loads((where / POINT_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):  # a point's file spoilt: computed again
        return None
    if not isinstance(entry, dict) or entry.get("format") != POINT_FORMAT or entry.get("key") != key:
        return None
    if not isinstance(entry.get("figures"), dict) or not (where / stem / "index.html").is_file():
        return None
    return entry


def output_names(keys: Iterable[str]) -> list[str]:
    """What a sweep writes at the top of --out: the point folders, sweep.json and the atlas."""
    return [*(folder(k) for k in keys), "sweep.json", "index.html"]


def store_point(out: Path, result: Mapping[str, Any], entry: Mapping[str, Any], sweep_text: str | None) -> None:
    """Write a finished point's folder (its run's files and ``entry`` as point.json) and, when given, sweep.json,
    one rename each.

    The caller holds the lock on ``out`` (``bench.io.outdir.lock_outputs``).
    """
    name = folder(result["key"])
    with outdir.staging(out) as stage:
        target = stage.path / name
        for rel, data in result["files"].items():
            path = target / rel
            if Path(rel).is_absolute() or ".." in Path(rel).parts:  # a worker's paths stay inside its folder
                raise outdir.OutputError(f"{name}: the worker returned a file outside its folder: {rel!r}")
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
        write_text(target / POINT_FILE, json.dumps({"format": POINT_FORMAT, **entry}, indent=1) + "\n")
        if sweep_text is not None:
            write_text(stage.path / "sweep.json", sweep_text)
        stage.commit([name, "sweep.json"] if sweep_text is not None else [name])


def store_sweep(out: Path, sweep_text: str, atlas_html: str | None) -> None:
    """Write sweep.json and (when given) the atlas's index.html into ``out``, each in one rename."""
    with outdir.staging(out) as stage:
        write_text(stage.path / "sweep.json", sweep_text)
        names = ["sweep.json"]
        if atlas_html is not None:
            write_text(stage.path / "index.html", atlas_html)
            names.append("index.html")
        stage.commit(names)


def sweep_document(header: Mapping[str, Any], points: list[dict[str, Any]]) -> str:
    """sweep.json's text: format, the header (grid, settings, execution) and the points."""
    return json.dumps(jsonsafe({"format": SWEEP_FORMAT, **header, "points": points}), indent=1, allow_nan=False) + "\n"
