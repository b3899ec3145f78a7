"""``results.json``: every number a run computed, in one versioned document.

The schema is documented in ``docs/results.md``; ``SCHEMA`` names its
version and changes whenever a field changes meaning or disappears.
"""

from __future__ import annotations

import datetime
import json
import math
from pathlib import Path
from typing import Any

from bench.compare import CONVENTIONS
from bench.files import write_text

SCHEMA = "bench-results/1"


def software_versions() -> dict[str, str]:
    """Versions of everything that shapes the numbers."""
    from importlib.metadata import version

    import bench

    out = {"bench": bench.__version__}
    for dist in ("mitsuba", "drjit", "numpy", "colour-science", "flip-evaluator", "OpenEXR", "scipy"):
        try:
            out[dist] = version(dist)
        except Exception:  # not installed: say so rather than fail the run
            out[dist] = "not installed"
    out["variant"] = bench.variant()
    return out


def build_results(scene_results: list[dict], settings: dict) -> dict:
    """The whole document: schema, provenance, conventions and one entry per scene."""
    return {
        "schema": SCHEMA,
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "software": software_versions(),
        "settings": settings,
        "conventions": CONVENTIONS,
        "scenes": scene_results,
    }


def json_safe(obj: Any) -> Any:
    """Replace inf and nan (not JSON) by None, recursively; numpy scalars become Python numbers."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, (str, bytes)):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def dumps(results: dict) -> str:
    return json.dumps(json_safe(results), indent=1, allow_nan=False)


def write_json(path: str | Path, results: dict) -> Path:
    """Write ``results`` atomically (temporary file, then rename)."""
    return write_text(path, dumps(results))
