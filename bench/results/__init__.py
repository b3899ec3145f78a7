"""``results.json``: its typed model (``bench.results.model``) and the document built on it (``.document``).

The model sits before the sides (the comparison, the proofs and the run
produce it); the document after them.  This package's names are the
document's, imported on first use, so that importing the model alone does
not import the stages the document reads.
"""

from __future__ import annotations

from typing import Any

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


def __getattr__(name: str) -> Any:
    if name in __all__:
        from bench.results import document

        return getattr(document, name)
    raise AttributeError(f"module 'bench.results' has no attribute {name!r}")
