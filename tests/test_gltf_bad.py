"""Hostile glTF files: refused with one line naming the file and the key, nothing written, nothing opened outside the
model's folder, nothing allocated beyond what the file's own bytes allow.

The corpus's models (tests/bad_inputs/models/, run directly by tests/test_bad_input.py) go through
``run-bench import`` here too; the other cases are built here.
"""

from __future__ import annotations

import base64
import json
import os
import subprocess
import sys
import tomllib
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from gltf_models import GltfBuilder, quad

from bench.base.limits import MAX_TRIANGLES
from bench.scene.formats import read_model
from bench.scene.formats.gltf_file import GltfError
from bench.scene.model import ModelError

CORPUS = Path(__file__).parent / "bad_inputs"
MODEL_CASES = [c for c in tomllib.loads((CORPUS / "cases.toml").read_text())["case"]
               if c["args"][0].startswith("{corpus}/models/")]  # fmt: skip


def run_bench(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "bench.cli", *args], cwd=cwd, capture_output=True, text=True)


def test_every_corpus_model_is_refused_by_import_too(tmp_path):
    """``run-bench import MODEL --out SCENE.toml``: exit 2, one line naming the file and the key, no scene file."""
    assert len(MODEL_CASES) >= 20
    for case in MODEL_CASES:
        model = case["args"][0].format(corpus=CORPUS)
        out = tmp_path / "scene.toml"
        result = run_bench("import", model, "--out", str(out), cwd=tmp_path)
        lines = result.stderr.splitlines()
        assert result.returncode == 2 and len(lines) == 1, (case["name"], result.stderr)
        assert lines[0].startswith("run-bench import: ") and model in lines[0], lines[0]
        for wanted in case["expect"][1:]:
            assert wanted in lines[0], (case["name"], lines[0])
        for unwanted in case.get("forbid", []):
            assert unwanted not in lines[0], lines[0]
        assert not out.exists() and result.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_library_caller_gets_an_exception_not_an_exit():
    with pytest.raises(GltfError, match=r"models/node-cycle\.gltf: nodes\[1\]: a cycle") as caught:
        read_model(CORPUS / "models" / "node-cycle.gltf")
    assert isinstance(caught.value, ModelError)


def test_a_count_of_a_billion_allocates_nothing_of_its_size():
    tracemalloc.start()
    try:
        with pytest.raises(GltfError, match="count 1000000000"):
            read_model(CORPUS / "models" / "accessor-count-1e9.gltf")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 4 << 20, peak  # the JSON and its 700-byte buffer, not 12 GB


def triangle(**prim) -> GltfBuilder:
    g = GltfBuilder()
    p, i = quad(1.0, 1.0)
    g.mesh([{"positions": p, "indices": i.astype(np.uint16), **prim}])
    g.scene([g.node(mesh=0)])
    return g


def refused(tmp_path: Path, doc: dict, match: str, name: str = "m.gltf", blob: bytes | None = None) -> None:
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    if blob is not None:
        (tmp_path / "m.bin").write_bytes(blob)
    with pytest.raises(GltfError, match=match):
        read_model(path)


def test_a_link_out_of_the_folder_is_refused_without_being_read(tmp_path):
    outside, inside = tmp_path / "secret", tmp_path / "model"
    outside.mkdir()
    inside.mkdir()
    (outside / "data.bin").write_bytes(b"TOP SECRET" * 10)
    g = triangle()
    path = g.write(inside, "m")
    os.symlink(outside / "data.bin", inside / "link.bin")
    doc = json.loads(path.read_text())
    doc["buffers"][0]["uri"] = "link.bin"
    path.write_text(json.dumps(doc))
    with pytest.raises(GltfError, match=r"buffers\[0\]\.uri: 'link\.bin' leads out of the model's folder") as caught:
        read_model(path)
    assert "SECRET" not in str(caught.value)
    for uri, match in (("%2e%2e/secret/data.bin", "leaves the model's folder"), ("file:///etc/passwd", "'file'"),
                       ("C:\\Windows\\x.bin", "the scheme 'C'"), ("\\\\server\\x.bin", "absolute path"),
                       ("m.bin?x=1", "query or fragment"), ("missing.bin", "no such file 'missing.bin'"),
                       ("data:application/octet-stream,abc", "only base64"),
                       ("data:application/octet-stream;base64,@@@", "not valid base64")):  # fmt: skip
        doc["buffers"][0]["uri"] = uri
        refused(inside, doc, match)


def test_bounds_strides_and_sparse_indices(tmp_path):
    g = triangle()
    doc = g.doc | {"buffers": [{"byteLength": len(g.blob), "uri": "m.bin"}]}
    bad = json.loads(json.dumps(doc))
    bad["bufferViews"][0]["byteStride"] = 8  # less than a VEC3 of floats
    refused(tmp_path, bad, r"bufferViews\[0\]\.byteStride: must be in \[12, 252\]", blob=bytes(g.blob))
    bad = json.loads(json.dumps(doc))
    bad["accessors"][0]["byteOffset"] = 4  # the last element would end 4 bytes past its view
    refused(tmp_path, bad, r"accessors\[0\]: count 4 x stride 12 from byteOffset 4 needs 52 bytes")
    bad = json.loads(json.dumps(doc))
    del bad["accessors"][0]["bufferView"]
    bad["accessors"][0]["count"] = 10**8  # zeros the file could never have held
    refused(tmp_path, bad, r"accessors\[0\]\.count: 100000000 elements without a bufferView")
    bad = json.loads(json.dumps(doc))
    bad["accessors"][0]["sparse"] = {"count": 2, "indices": {"bufferView": 1, "componentType": 5123},
                                     "values": {"bufferView": 0}}  # fmt: skip
    blob = bytearray(g.blob)
    blob[48:52] = np.array([1, 0], np.uint16).tobytes()  # bufferViews[1]'s first two u16, the sparse indices 1, 0
    refused(tmp_path, bad, r"accessors\[0\]\.sparse\.indices: must increase strictly", blob=bytes(blob))
    bad = json.loads(json.dumps(doc))
    bad["accessors"][1]["componentType"] = 5126  # float indices
    refused(tmp_path, bad, r"accessors\[1\]\.componentType: expected one of 5121, 5123, 5125", blob=bytes(g.blob))


def test_nodes_transforms_and_triangle_limits(tmp_path):
    g = triangle()
    doc = g.doc | {"buffers": [{"byteLength": len(g.blob), "uri": "m.bin"}]}
    (tmp_path / "m.bin").write_bytes(bytes(g.blob))
    for node, match in (({"mesh": 0, "matrix": [1] * 16, "scale": [1, 1, 1]}, "matrix beside translation"),
                        ({"mesh": 0, "matrix": [1] * 16}, r"nodes\[0\]\.matrix: not an affine transform"),
                        ({"mesh": 0, "rotation": [0, 0, 0, 0]}, r"nodes\[0\]\.rotation: expected a unit quaternion"),
                        ({"mesh": 0, "translation": [0, "x", 0]}, r"nodes\[0\]\.translation\[1\]: expected a number"),
                        ({"mesh": 0, "children": [0]}, r"nodes\[0\]: a cycle of children: nodes\[0\] -> nodes\[0\]"),
                        ({"mesh": 7}, r"nodes\[0\]\.mesh: expected an index into meshes \(0 to 0\)")):  # fmt: skip
        refused(tmp_path, doc | {"nodes": [node]}, match)
    refused(tmp_path, doc | {"nodes": [{"mesh": 0, "children": [1]}, {}], "scenes": [{"nodes": [0, 1]}]},
            r"scenes\[0\]\.nodes: nodes\[1\] is a child of nodes\[0\]")  # fmt: skip
    many = json.loads(json.dumps(doc))
    del many["accessors"][1]["bufferView"]
    many["accessors"][1]["count"] = 3 * (MAX_TRIANGLES + 1)  # counted before any buffer is read
    refused(tmp_path, many, f"draws {MAX_TRIANGLES + 1} triangles, more than the limit")
    refused(tmp_path, doc | {"meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "mode": 9}]}]},
            r"meshes\[0\]\.primitives\[0\]\.mode: expected 0 to 6, got 9")  # fmt: skip
    refused(tmp_path, doc | {"meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "mode": 0}]}]},
            "meshes: no triangles")  # fmt: skip


def test_versions_json_and_glb_chunks(tmp_path):
    g = triangle()
    doc = g.doc | {"buffers": [{"byteLength": len(g.blob), "uri": "data:;base64," + base64.b64encode(g.blob).decode()}]}
    refused(tmp_path, doc | {"asset": {"version": "1.0"}}, r"asset\.version: this reader reads glTF 2\.0, got '1\.0'")
    refused(tmp_path, doc | {"asset": {"version": "2.0", "minVersion": "2.1"}}, r"asset\.minVersion")
    refused(tmp_path, doc | {"extensionsRequired": ["EXT_future_thing"]}, "'EXT_future_thing' .an extension this")
    path = tmp_path / "nan.gltf"
    path.write_text(json.dumps(doc).replace('"count": 4', '"count": NaN', 1))
    with pytest.raises(GltfError, match="invalid JSON: NaN is not a JSON number"):
        read_model(path)
    path.write_text("[" * 100_000)
    with pytest.raises(GltfError, match="invalid JSON"):
        read_model(path)
    path.write_bytes(b"\xff\xfe{}")
    with pytest.raises(GltfError, match="invalid JSON: not UTF-8"):
        read_model(path)
    glb = g.write(tmp_path, "ok", "glb")
    data = glb.read_bytes()
    (tmp_path / "short.glb").write_bytes(data[:10])
    (tmp_path / "v1.glb").write_bytes(data[:4] + (1).to_bytes(4, "little") + data[8:])
    text_end = 20 + int.from_bytes(data[12:16], "little")
    no_bin = data[:text_end]
    (tmp_path / "no-bin.glb").write_bytes(no_bin[:8] + len(no_bin).to_bytes(4, "little") + no_bin[12:])
    for name, match in (("short.glb", "GLB header: 10 bytes"), ("v1.glb", "GLB header: version 1"),
                        ("no-bin.glb", r"buffers\[0\]: no uri, and only buffers\[0\] of a GLB")):  # fmt: skip
        with pytest.raises(GltfError, match=match):
            read_model(tmp_path / name)
    assert len(read_model(glb).parts) == 1  # the good one reads
