"""``results.json``: its typed model (``bench.results.model``) and the document built on it (``.document``).

The model sits before the sides (the comparison, the proofs and the run
produce it); the document after them.  This package's names are the
document's (``bench.results.document.__all__``), imported on first use, so
that importing the model alone does not import the stages the document reads.
"""

from __future__ import annotations

import importlib
from typing import Any


def __getattr__(name: str) -> Any:
    if not name.startswith("_") and name not in ("model", "document"):
        document = importlib.import_module("bench.results.document")
        if name in document.__all__:
            return getattr(document, name)
    raise AttributeError(f"module 'bench.results' has no attribute {name!r}")
