"""The typed results model: its committed JSON Schema is current, real runs validate against it, bad input fails."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from bench.base.terms import Estimate
from bench.compare import PIXEL_METRICS, compare_term
from bench.results import ResultsError, build_results, dumps, json_schema, read_json, write_json
from bench.results.model import TermMetrics
from bench.run.scene import run_scene
from bench.scene import load_scene, with_overrides

ROOT = Path(__file__).parent.parent
SCHEMA_FILE = ROOT / "docs" / "results.schema.json"
SETTINGS = {"spp": 4, "seed": 0, "resolution": [24, 24], "shading": None, "specular": None, "spot": "gl",
            "variant": "llvm_ad_rgb", "target_error": None, "time_budget": None}  # fmt: skip


@pytest.fixture(scope="module")
def results():
    runs = []
    for stem in ("point-sphere", "eight-lights"):  # one light and eight
        scene = with_overrides(load_scene(ROOT / "scenes" / f"{stem}.toml"), resolution=(24, 24))
        runs.append(run_scene(scene, stem, spp=4, seed=0).result)
    return build_results(runs, SETTINGS)


def test_the_committed_schema_is_the_models():
    committed = json.loads(SCHEMA_FILE.read_text())
    assert committed == json_schema(), "docs/results.schema.json is stale: run .venv/bin/python tools/write-schema.py"


def test_a_run_validates_against_the_committed_schema(results):
    document = json.loads(dumps(results))
    jsonschema.Draft202012Validator(json.loads(SCHEMA_FILE.read_text())).validate(document)
    for scene in document["scenes"]:  # every positional light's exponent, measured on its own images
        for f in scene["falloff"]:
            assert (f["measured"] is None) == (f["measured_note"] is not None)  # present, null: not missing
            if f["measured"] is not None:
                assert f["measured"]["physical_exponent"] == pytest.approx(2.0, abs=1e-3)
    assert document["scenes"][0]["falloff"][0]["measured"] is not None


def test_the_schema_refuses_what_the_model_refuses(results):
    document = json.loads(dumps(results))
    validator = jsonschema.Draft202012Validator(json.loads(SCHEMA_FILE.read_text()))
    del document["scenes"][0]["metrics"]["total"]["flip_mean"]
    assert not validator.is_valid(document)


def test_round_trip_and_a_missing_field_named(results, tmp_path):
    path = write_json(tmp_path / "results.json", results)
    assert read_json(path) == results
    document = json.loads(path.read_text())
    del document["scenes"][1]["ladder"]["total_difference"]
    path.write_text(json.dumps(document))
    with pytest.raises(ResultsError) as info:
        read_json(path)
    message = str(info.value)
    assert str(path) in message and "scenes[1].ladder.total_difference: Field required" in message
    assert "\n" not in message
    path.write_text("{not json")
    with pytest.raises(ResultsError, match="cannot read results"):
        read_json(path)


def test_a_hostile_results_file_is_one_results_error(tmp_path):
    path = tmp_path / "results.json"
    path.write_text("[" * 100_000 + "]" * 100_000)  # nested beyond the JSON decoder's recursion
    with pytest.raises(ResultsError, match="nested too deeply"):
        read_json(path)


def test_the_model_names_every_metric_the_comparison_computes():
    # Renaming or adding a metric in bench.compare must change the model too (the report reads the model).
    rng = np.random.default_rng(0)
    r = rng.uniform(0.1, 1.0, (8, 8, 3))
    out = compare_term(r * 1.1, Estimate(r, np.full_like(r, 0.01)), np.ones((8, 8), bool))
    assert isinstance(out.result, TermMetrics)  # the comparison returns the model itself
    assert set(out.metrics) | {"significance"} == set(TermMetrics.model_fields)
    assert set(PIXEL_METRICS) | {"flip_mean"} <= set(TermMetrics.model_fields)
    TermMetrics.model_validate({**out.metrics, "significance": out.significance})
