"""``results.json``: every number a run computed, in one versioned, typed document.

``bench.results.model`` defines it (pydantic); this module builds, writes and reads it.  The
fields are documented in ``docs/results.md`` and, generated from the model,
``docs/results.schema.json``; ``SCHEMA`` names the version and changes
whenever a field changes meaning or disappears.
"""

from __future__ import annotations

import datetime
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from bench.base.files import write_text
from bench.base.jsonsafe import jsonsafe
from bench.base.messages import BadInput
from bench.compare import CONVENTIONS
from bench.results.model import SCHEMA, Results, SceneResult, Settings

__all__ = [
    "SCHEMA",
    "Results",
    "ResultsError",
    "SceneResult",
    "Settings",
    "build_results",
    "dumps",
    "json_schema",
    "parse_results",
    "read_json",
    "software_versions",
    "version_attributes",
    "write_json",
]


class ResultsError(BadInput, ValueError):
    """A results document (or a part of one) does not match the model; the message names the field."""


def version_attributes(software: dict[str, str] | None = None) -> dict[str, str]:
    """``software`` (default ``software_versions()``) as EXR header fields, ``version_<name>``; the variant has
    a field of its own."""
    software = software_versions() if software is None else software
    return {f"version_{k}": v for k, v in software.items() if k != "variant"}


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


def _one_line(err: ValidationError, what: str) -> ResultsError:
    """The first problem pydantic found, as one line: ``what: scenes[0].metrics.total.rmse: Field required``."""
    first = err.errors()[0]
    where = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in first["loc"]).lstrip(".")
    more = f" (and {err.error_count() - 1} more)" if err.error_count() > 1 else ""
    return ResultsError(f"{what}: {where or 'document'}: {first['msg']}{more}")


def parse_results(data: Mapping[str, Any] | Results, what: str = "results") -> Results:
    """A ``Results`` from plain data (parsed JSON); raises ``ResultsError`` naming the first bad field."""
    if isinstance(data, Results):
        return data
    try:
        return Results.model_validate(data)
    except ValidationError as err:
        raise _one_line(err, what) from None


def build_results(scene_results: list[SceneResult], settings: Mapping[str, Any]) -> Results:
    """The whole document: schema, provenance, conventions and one entry per scene."""
    return parse_results(
        {
            "schema": SCHEMA,
            "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "software": software_versions(),
            "settings": dict(settings),
            "conventions": CONVENTIONS,
            "scenes": scene_results,
        }
    )


def dumps(results: Results) -> str:
    """JSON text: NaN and infinities as null, indented, ASCII."""
    return json.dumps(jsonsafe(results.model_dump(mode="json", by_alias=True)), indent=1, allow_nan=False)


def write_json(path: str | Path, results: Results) -> Path:
    """Write ``results`` atomically (temporary file, then rename)."""
    return write_text(path, dumps(results))


def read_json(path: str | Path) -> Results:
    """Read and check a ``results.json``; raises ``ResultsError`` naming the file and the first bad field."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ResultsError(f"{path}: cannot read results: {err}") from None
    except RecursionError:
        raise ResultsError(f"{path}: cannot read results: arrays or objects nested too deeply") from None
    return parse_results(data, str(path))


def json_schema() -> dict[str, Any]:
    """The JSON Schema of ``results.json``, generated from the model (``docs/results.schema.json`` holds a copy)."""
    schema = Results.model_json_schema(by_alias=True, mode="serialization")
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": SCHEMA, **schema}
