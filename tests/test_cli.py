"""run-bench: files it writes, exit codes, one-line errors and nothing half-written."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import bench
from bench.cli import main
from bench.gl import TERMS, shade_image
from bench.io.exr import ExrError, read_exr, write_exr
from bench.physical import TERMS as PHYSICAL_TERMS
from bench.scene import load_scene, with_overrides

ROOT = Path(__file__).parent.parent


@pytest.fixture
def in_root(monkeypatch):
    monkeypatch.chdir(ROOT)


def test_run_writes_exr_layers_results_and_report(in_root, tmp_path):
    out = tmp_path / "out"
    args = ["point-sphere", "--out", str(out), "--resolution", "40x30", "--spp", "4", "--quiet"]
    assert main(args) == 0
    folder = out / "point-sphere"
    expected = [f"gl.{t}" for t in TERMS] + [f"phys.{t}" for t in PHYSICAL_TERMS]
    expected += [f"phys.{t}.stderr" for t in PHYSICAL_TERMS]
    layers, header = read_exr(folder / "render.exr", expect_layers=expected)
    assert (folder / "gl.png").stat().st_size > 100 and (folder / "physical.png").stat().st_size > 100
    assert layers["gl.total"].shape == (30, 40, 3)
    want = shade_image(with_overrides(load_scene(ROOT / "scenes/point-sphere.toml"), resolution=(40, 30)))
    for term in TERMS:
        np.testing.assert_array_equal(layers[f"gl.{term}"], want[term])  # GL renders are bit-reproducible
    assert header["variant"] == bench.variant() and header["spp"] == 4 and len(header["scene_hash"]) == 16
    results = json.loads((out / "results.json").read_text())
    assert results["schema"] == "bench-results/3"
    entry = results["scenes"][0]
    assert entry["stem"] == "point-sphere" and entry["equivalence"]["passed"]
    assert entry["metrics"]["total"]["significance"]["verdict"] in ("significant", "within noise", "equal")
    assert (out / "index.html").is_file() and (folder / "index.html").is_file()
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary leftovers


def test_same_seed_same_numbers(in_root, tmp_path, capsys):
    args = ["spot-square", "--resolution", "24x24", "--spp", "4", "--quiet", "--json"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    first = json.loads(capsys.readouterr().out)
    assert main([*args, "--out", str(tmp_path / "b")]) == 0
    second = json.loads(capsys.readouterr().out)
    assert first["scenes"][0]["metrics"] == second["scenes"][0]["metrics"]
    a, _ = read_exr(tmp_path / "a" / "spot-square" / "render.exr")
    b, _ = read_exr(tmp_path / "b" / "spot-square" / "render.exr")
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])


def test_without_spp_samples_are_added_until_the_default_target(in_root, tmp_path, capsys):
    # No --spp: from 64 spp until the total's median relative standard error is 2 % (at most 1024 spp), recorded
    # in the settings and the scene's entry; --spp N is exactly N.
    from bench.cli import DEFAULT_MAX_SPP, DEFAULT_SPP, DEFAULT_TARGET_ERROR

    assert (DEFAULT_SPP, DEFAULT_TARGET_ERROR, DEFAULT_MAX_SPP) == (64, 0.02, 1024)
    args = ["point-sphere", "--resolution", "24x20", "--quiet", "--json"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    results = json.loads(capsys.readouterr().out)
    entry = results["scenes"][0]
    assert results["settings"]["spp"] == 64 and results["settings"]["target_error"] == 0.02
    assert entry["spp"] % 64 == 0 and 128 <= entry["spp"] <= 1024  # 64 spp give point-sphere about 4 %
    assert entry["physical_total_relative_stderr"] <= 0.02 or entry["spp"] == 1024
    assert main([*args, "--spp", "8", "--out", str(tmp_path / "b")]) == 0
    results = json.loads(capsys.readouterr().out)
    assert results["scenes"][0]["spp"] == 8 and results["settings"]["target_error"] is None


def test_check_equivalence_option(in_root, capsys):
    assert main(["point-sphere", "directional-cube", "--check-equivalence", "--resolution", "32x32"]) == 0
    assert "ok" in capsys.readouterr().out  # the verdicts are the results: standard output


def test_bad_scene_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[[shapes]]\ntype = "sphere"\nmaterial = { shininess = 500 }\n')
    out = tmp_path / "out"
    assert main([str(bad), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(bad) in err and "shininess" in err
    assert not out.exists()


def test_missing_scene_and_bad_option(tmp_path, capsys):
    assert main([str(tmp_path / "nope.toml"), "--quiet"]) == 2
    assert "nope" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["--resolution", "huge"])
    assert info.value.code == 2


def test_console_script_help():
    proc = subprocess.run([sys.executable, "-m", "bench.cli", "--help"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0
    for option in (
        "--out",
        "--resolution",
        "--spp",
        "--seed",
        "--variant",
        "--shading",
        "--specular",
        "--check-equivalence",
        "--update-references",
        "--compare-references",
        "--json",
        "--quiet",
    ):
        assert option in proc.stdout, option


def test_exr_round_trip_and_errors(tmp_path):
    rng = np.random.default_rng(0)
    layers = {"gl.total": rng.random((5, 7, 3), dtype=np.float32), "gl.diffuse": rng.random((5, 7, 3), np.float32)}
    path = write_exr(tmp_path / "x.exr", layers, {"spp": 16, "seed": 3, "scene_hash": "abc"})
    back, header = read_exr(path)
    for name, image in layers.items():
        np.testing.assert_array_equal(back[name], image)
    assert (header["spp"], header["seed"], header["scene_hash"]) == (16, 3, "abc")
    with pytest.raises(ExrError, match="missing layer"):
        read_exr(path, expect_layers=["gl.specular"])
    corrupt = tmp_path / "corrupt.exr"
    corrupt.write_bytes(path.read_bytes()[:200])
    with pytest.raises(ExrError, match=r"corrupt\.exr"):
        read_exr(corrupt)
    with pytest.raises(ExrError, match="no such EXR"):
        read_exr(tmp_path / "missing.exr")
    with pytest.raises(ExrError, match="differs"):
        write_exr(tmp_path / "y.exr", {"a": np.zeros((2, 2, 3)), "b": np.zeros((3, 2, 3))})
    assert not (tmp_path / "y.exr").exists()


def test_unavailable_variant_is_bad_input(in_root, capsys):
    import drjit as dr

    if dr.has_backend(dr.JitBackend.CUDA):
        return  # a GPU machine: cuda_ad_rgb is available, nothing to refuse
    assert main(["point-sphere", "--variant", "cuda_ad_rgb", "--quiet"]) == 2
    assert "cuda_ad_rgb" in capsys.readouterr().err


def test_two_reference_updates_never_run_at_once(tmp_path):
    """--update-references holds reference/ as a run holds --out: a second update exits 2 naming the holder, and
    with --wait it waits and then writes.  (Run in a copy of the project's layout: the real references stay.)"""
    import os
    import shutil

    from bench.io.outdir import lock_outputs

    (tmp_path / "scenes").mkdir()
    shutil.copy(ROOT / "scenes" / "point-sphere.toml", tmp_path / "scenes")
    argv = [sys.executable, "-m", "bench.cli", "point-sphere", "--update-references", "--spp", "2", "--out", "out"]
    with lock_outputs(tmp_path / "reference"):  # this process is the other update
        refused = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=300)
        waiting = subprocess.Popen([*argv, "--wait"], cwd=tmp_path, stderr=subprocess.PIPE, text=True)
        assert "Waiting for the run-bench" in waiting.stderr.readline()  # the console's lines are on stderr
        assert not (tmp_path / "reference" / "point-sphere.exr").exists()
    assert refused.returncode == 2
    assert refused.stderr.strip() == (f"run-bench: reference: in use by another run-bench (pid {os.getpid()}); "
                                      "wait for it to finish, or use --wait")  # fmt: skip
    waiting.stderr.read()
    assert waiting.wait(timeout=300) == 0
    assert (tmp_path / "reference" / "point-sphere.exr").is_file() and (tmp_path / "out" / "index.html").is_file()
    assert sorted(p.name for p in (tmp_path / "reference").iterdir()) == ["manifest.json", "point-sphere.exr"]


@pytest.mark.parametrize("argv", [["point-sphere", "--resolution", "16x12", "--spp", "2", "--json"],
                                  ["compare-image", "reference/point-sphere.exr", "--layer", "gl.total",
                                   "--scene", "point-sphere", "--spp", "0"]])  # fmt: skip
def test_a_reader_that_stops_reading_is_not_an_error(tmp_path, argv):
    """``run-bench ... | head -1`` with the reader gone before the first line: no message, 128 + SIGPIPE."""
    import signal

    proc = subprocess.Popen([sys.executable, "-m", "bench.cli", *argv, "--out", str(tmp_path / "out")], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    proc.stdout.close()  # every write to standard output now fails with EPIPE
    err = proc.stderr.read()
    assert proc.wait(timeout=300) == 128 + signal.SIGPIPE, err
    assert "Broken pipe" not in err and "Traceback" not in err and "Exception ignored" not in err, err


def many_lights(count: int) -> str:
    """A sphere lit by ``count`` positional lights on a ring in front of it, dim enough to sum to about one."""
    import math

    lights = "".join(
        f"[[lights]]\nposition = [{2.5 * math.cos(2 * math.pi * i / count):.4f}, "
        f"{2.5 * math.sin(2 * math.pi * i / count):.4f}, 3.0, 1.0]\n"
        f"diffuse = [{1.5 / count:.5f}, {1.5 / count:.5f}, {1.5 / count:.5f}]\n"
        for i in range(count)
    )
    return f"""name = "{count} lights"
[camera]
eye = [0.0, 0.0, 5.0]
target = [0.0, 0.0, 0.0]
fov = 40.0
resolution = [24, 24]
[light_model]
max_lights = {count}
{lights}
[[shapes]]
type = "sphere"
radius = 1.0
material = {{ diffuse = [0.8, 0.2, 0.2], specular = [0.5, 0.5, 0.5], shininess = 16.0 }}
"""


@pytest.mark.parametrize("count", [9, 64])
def test_more_lights_than_mesa_has_run_with_the_mesa_check_not_compared(tmp_path, capsys, count):
    """The kernel and the path tracer take up to 64 lights; Mesa's GL has 8, so its image check is skipped, with
    the reason in results.json and the report, and the run completes."""
    scene = tmp_path / f"lights-{count}.toml"
    scene.write_text(many_lights(count))
    out = tmp_path / "out"
    assert main([str(scene), "--spp", "4", "--out", str(out), "--quiet"]) == 0, capsys.readouterr().err
    (result,) = json.loads((out / "results.json").read_text())["scenes"]
    assert result["opengl"]["compared"] is False
    assert result["opengl"]["reason"] == f"{count} lights, Mesa's GL has 8"
    assert result["equivalence"]["passed"] and result["metrics"]["total"]["bias_percent"]["value"] is not None
    page = (out / f"lights-{count}" / "index.html").read_text()
    assert f"{count} lights, Mesa&#39;s GL has 8" in page or f"{count} lights, Mesa's GL has 8" in page


def test_compare_references_names_a_users_scene_without_a_reference(tmp_path):
    import shutil

    from bench.io.references import read_manifest

    (tmp_path / "scenes").mkdir()
    shutil.copy(ROOT / "scenes" / "point-sphere.toml", tmp_path / "scenes")
    shutil.copy(ROOT / "scenes" / "point-sphere.toml", tmp_path / "scenes" / "my-own.toml")
    (tmp_path / "reference").mkdir()
    shutil.copy(ROOT / "reference" / "point-sphere.exr", tmp_path / "reference")
    entry = read_manifest(ROOT / "reference")["references"]["point-sphere"]
    manifest = {"schema": "bench-references/1", "references": {"point-sphere": entry}}
    (tmp_path / "reference" / "manifest.json").write_text(json.dumps(manifest))
    command = [sys.executable, "-m", "bench.cli", "--compare-references", "--spp", "4", "--out", "out"]
    refused = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert refused.returncode == 2, refused.stderr[-3000:]  # a check that would pass by omission
    assert refused.stderr.count("\n") == 1 and "scenes/my-own.toml" in refused.stderr, refused.stderr
    assert "run-bench scenes/my-own.toml --update-references" in refused.stderr
    assert not (tmp_path / "out").exists()
    proc = subprocess.run([*command, "--allow-unreferenced"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Not referenced (no entry in reference/manifest.json), so not compared: my-own" in proc.stdout
    assert "Compared 1 of 2 scene(s) with their references: all 1 match." in proc.stdout
