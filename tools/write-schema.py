"""Regenerate docs/results.schema.json from the results model (bench.results.model)."""

import json
import sys
from pathlib import Path

from bench.results import json_schema

path = Path(__file__).resolve().parent.parent / "docs" / "results.schema.json"
path.write_text(json.dumps(json_schema(), indent=1, sort_keys=True) + "\n")
print(f"wrote {path}", file=sys.stderr)
