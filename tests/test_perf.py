"""run-bench perf: the quick run writes a complete report; the NumPy baseline equals the kernel.

No timing assertions: the numbers depend on the machine and on what else runs on it.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from bench.gl import TERMS, light_vertices
from bench.perf import CHECK_TOL, compare, ir_flops, main, numpy_light_vertices, unambiguous, workload

ROOT = Path(__file__).parent.parent


@pytest.mark.parametrize("n_lights", [0, 1, 8, 32])
def test_numpy_baseline_equals_the_kernel(n_lights):
    w = workload(5000, n_lights, seed=3)
    got, want = numpy_light_vertices(*w.args), light_vertices(*w.args)
    keep = unambiguous(w)
    assert keep.mean() > 0.99
    for term in TERMS:
        assert got[term].shape == want[term].shape and got[term].dtype == np.float32
        np.testing.assert_allclose(got[term][keep], want[term][keep], err_msg=term, **CHECK_TOL)
    assert compare(got, want, w)["passed"]


@pytest.mark.parametrize("specular", ["blinn", "phong"])
@pytest.mark.parametrize("local_viewer", [False, True])
@pytest.mark.parametrize(("clamp", "separate_specular"), [(False, False), (True, True)])
def test_numpy_baseline_light_model_switches(specular, local_viewer, clamp, separate_specular):
    w = workload(3000, 4, seed=5)
    model = dataclasses.replace(
        w.model, specular=specular, local_viewer=local_viewer, clamp=clamp, separate_specular=separate_specular
    )
    args = (w.positions, w.normals, w.lights, w.material, model)
    assert compare(numpy_light_vertices(*args), light_vertices(*args), w)["passed"]


def test_comparison_notices_a_difference():
    w = workload(2000, 2, seed=1)
    want = light_vertices(*w.args)
    wrong = {t: v * 1.01 + 0.01 for t, v in want.items()}
    assert not compare(wrong, want, w)["passed"]


def test_ir_flop_count():
    ir = """define void @k() {
body:
    %f1 = fmul <8 x float> %a, %b
    %f2 = call <8 x float> @llvm.fma.v8f32(<8 x float> %a, <8 x float> %b, <8 x float> %c)
    %f3 = fcmp olt <8 x float> %f1, %f2
    %f4 = select <8 x i1> %f3, <8 x float> %f1, <8 x float> %f2
    %r5 = add <8 x i32> %i, %j
    br label %suffix

suffix:
    %f9 = fadd <8 x float> %a, %b
}"""
    assert ir_flops(ir) == 3  # fmul 1 + fma 2; compare, select, integer add and code outside the body: 0


def test_quick_run_writes_the_report(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    assert main(["--quick", "--out", str(tmp_path), "--json"]) == 0
    report = json.loads((tmp_path / "perf.json").read_text())
    assert json.loads(capsys.readouterr().out) == report  # --json: the report alone on stdout
    for key in ("machine", "settings", "checks", "lighting", "flops", "analysis", "image", "cold_start", "physical",
                "targets", "elapsed_s", "cpu_contention"):  # fmt: skip
        assert key in report, key
    assert report["machine"]["peak_gflops"] > 0 and report["machine"]["cores"] >= 1
    assert report["checks"]["numpy"]["passed"]
    assert {"drjit", "numpy"} <= {r["impl"] for r in report["lighting"]}
    assert all(r["mvl_per_s"] > 0 and r["runs"] >= 3 for r in report["lighting"])
    assert all(r["lights"] <= 8 for r in report["lighting"] if r["impl"] == "mesa")
    assert report["flops"]["8"]["per_vertex_light"] > 10
    assert all("over_numpy" in r for r in report["analysis"]["ratios"])
    assert report["image"]["whole"]["median_s"] > 0 and report["image"]["chunked"]["median_s"] > 0
    assert report["cold_start"]["empty_cache"]["first_s"] > 0
    phys = report["physical"][0]
    assert phys["custom"]["msamples_per_s"] > 0 and phys["builtin"]["msamples_per_s"] > 0
    assert all({"target", "value", "goal", "met"} <= set(t) for t in report["targets"])
    svg = (tmp_path / "perf.svg").read_text()
    assert svg.startswith("<svg") and "<polyline" in svg
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary leftovers
