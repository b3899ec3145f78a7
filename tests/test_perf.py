"""run-bench perf: the quick run writes a complete report; the NumPy baseline equals the kernel; the sides of a
ratio are timed interleaved, and the ratios and their spread are computed pair by pair.

No timing assertions: the numbers depend on the machine and on what else runs on it (the pairing tests run
on a fake clock).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from bench.compare import TERM_PAIRS
from bench.gl import TERMS, light_vertices
from bench.tools.perf import (
    CHECK_TOL,
    compare,
    ir_flops,
    ir_instructions,
    main,
    numpy_light_vertices,
    unambiguous,
    workload,
)
from bench.tools.perf import timing as perf_timing
from bench.tools.perf.renders import stage_seconds
from bench.tools.perf.timing import pair_ratios, ratio_stats, time_pair, time_rounds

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
    mix = ir_instructions(ir + "\n    %f0 = load float, ptr %p")  # a scalar load, outside the body anyway
    assert (mix["flop"], mix["other"]) == (2, 3)  # fmul, fma; fcmp, select, add (fadd is in the suffix)
    assert mix["counts"] == {"fmul": 1, "llvm.fma": 1, "fcmp": 1, "select": 1, "add": 1}


def test_instruction_kinds_count_vector_code_only():
    ir = """body:
    %f1 = load float, ptr %p
    %f2 = insertelement <8 x float> undef, float %f1, i32 0
    %f3 = shufflevector <8 x float> %f2, <8 x float> undef, <8 x i32> zeroinitializer
    %f4 = fadd float %f1, %f1
    %f5 = call <8 x float> @llvm.maximum.v8f32(<8 x float> %f3, <8 x float> %f3)
    %f6 = call <8 x float> @llvm.x86.avx.rsqrt.ps.256(<8 x float> %f5)
    %f7 = call <8 x float> @llvm.x86.avx.blendv.ps.256(<8 x float> %f5, <8 x float> %f6, <8 x float> %f3)
suffix:
"""
    mix = ir_instructions(ir)
    # the scalar load and fadd are not vector work; the broadcast moves data, takes no arithmetic slot
    assert (mix["flop"], mix["other"]) == (1, 2)  # rsqrt; maximum, blendv
    assert ir_flops(ir) == 1


class FakeClock:
    """A clock that only the fake callables move: each call takes the seconds it was made with."""

    def __init__(self) -> None:
        self.now = 0.0
        self.calls: list[str] = []

    def perf_counter(self) -> float:
        return self.now

    def callable(self, name: str, seconds: list[float]):
        it = iter(seconds)

        def fn():
            self.calls.append(name)
            self.now += next(it)

        return fn


def test_time_pair_interleaves(monkeypatch):
    clock = FakeClock()
    monkeypatch.setattr(perf_timing, "time", clock)
    a = clock.callable("A", [9.0, 2.0, 4.0, 6.0])  # the first call (the warm-up) is the slow one
    b = clock.callable("B", [5.0, 1.0, 1.0, 2.0])
    pair = time_pair(a, b, 3)
    assert clock.calls == ["A", "B"] * 4
    assert (pair.a.first_s, pair.a.runs_s, pair.a.median_s) == (9.0, [2.0, 4.0, 6.0], 4.0)
    assert (pair.b.first_s, pair.b.runs_s, pair.b.median_s) == (5.0, [1.0, 1.0, 2.0], 1.0)
    assert pair.ratios == [2.0, 4.0, 3.0]  # round by round, not the ratio of the medians (4.0)
    assert pair.stats["median"] == 3.0 and (pair.stats["min"], pair.stats["max"]) == (2.0, 4.0)


def test_time_rounds_without_warmup_and_with_three_sides(monkeypatch):
    clock = FakeClock()
    monkeypatch.setattr(perf_timing, "time", clock)
    fns = [clock.callable(n, [1.0, 2.0]) for n in "ABC"]
    timings = time_rounds(fns, 2, warmup=False)
    assert clock.calls == ["A", "B", "C", "A", "B", "C"]
    assert [t.runs_s for t, _ in timings] == [[1.0, 2.0]] * 3 and timings[0][0].first_s == 1.0


def test_ratio_arithmetic():
    assert pair_ratios([2.0, 4.0, 6.0], [1.0, 2.0, 2.0]) == [2.0, 2.0, 3.0]
    with pytest.raises(ValueError):
        pair_ratios([1.0], [1.0, 2.0])
    s = ratio_stats([4.0, 1.0, 10.0, 3.0, 2.0])
    assert (s["median"], s["min"], s["max"], s["q1"], s["q3"], s["pairs"]) == (3.0, 1.0, 10.0, 2.0, 4.0, 5)
    assert s["per_pair"] == [4.0, 1.0, 10.0, 3.0, 2.0]  # in round order
    two = ratio_stats([1.0, 3.0])
    assert (two["median"], two["q1"], two["q3"]) == (2.0, 1.5, 2.5)
    one = ratio_stats([1.5])
    assert one["median"] == one["min"] == one["max"] == one["q1"] == one["q3"] == 1.5
    with pytest.raises(ValueError):
        ratio_stats([])


def teststage_seconds_from_progress_marks():
    marks = [("G-buffer", 1.0), ("comparison", 3.0), ("falloff", 7.0), ("comparison", 8.0)]
    assert stage_seconds(marks, 0.5, 10.0) == {"setup": 0.5, "G-buffer": 2.0, "comparison": 6.0, "falloff": 1.0}


def test_fixed_cost_steps_from_the_marks_of_a_process():
    from bench.tools.perf.fixed import step_seconds

    marks = [("start", 1.0), ("libraries", 1.5), ("testbench modules", 2.0), ("scene read and checked", 2.25),
             ("run_scene: G-buffer", 2.5), ("run_scene: comparison", 3.0), ("run_scene: end", 4.0),
             ("results", 4.5), ("files and report", 5.0), ("summary", 5.25)]  # fmt: skip
    steps = step_seconds(0.75, 6.0, marks)  # spawned at 0.75, seen ending at 6
    assert steps == {"interpreter start": 0.25, "libraries": 0.5, "testbench modules": 0.5,
                     "scene read and checked": 0.25, "run_scene: setup": 0.25, "run_scene: G-buffer": 0.5,
                     "run_scene: comparison": 1.0, "results": 0.5, "files and report": 0.5, "summary": 0.25,
                     "exit": 0.75}  # fmt: skip
    assert sum(steps.values()) == 6.0 - 0.75


def test_unknown_scene_is_refused_before_measuring(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    assert main(["--quick", "--out", str(tmp_path), "--e2e-scene", "no-such-scene"]) == 2
    assert "no-such-scene" in capsys.readouterr().err and not list(tmp_path.iterdir())


def test_quick_run_writes_the_report(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    assert main(["--quick", "--out", str(tmp_path), "--json"]) == 0
    report = json.loads((tmp_path / "perf.json").read_text())
    assert json.loads(capsys.readouterr().out) == report  # --json: the report alone on stdout
    for key in ("machine", "settings", "checks", "lighting", "flops", "analysis", "image", "cold_start", "physical",
                "terms", "end_to_end", "process", "peak_memory", "fixed_costs", "lab", "targets", "elapsed_s",
                "cpu_contention"):  # fmt: skip
        assert key in report, key
    assert report["machine"]["peak_gflops"] > 0 and report["machine"]["cores"] >= 1
    assert report["checks"]["numpy"]["passed"]
    assert {"drjit", "numpy"} <= {r["impl"] for r in report["lighting"]}
    assert all(r["mvl_per_s"] > 0 and r["runs"] >= 3 for r in report["lighting"])
    assert all(r["lights"] <= 8 for r in report["lighting"] if r["impl"] == "mesa")
    assert report["flops"]["8"]["per_vertex_light"] > 10
    assert all("over_numpy" in r for r in report["analysis"]["ratios"])
    for r in report["analysis"]["ratios"]:
        spread = r["over_numpy_spread"]
        assert spread["min"] <= spread["q1"] <= r["over_numpy"] <= spread["q3"] <= spread["max"]
    for r in (r for r in report["lighting"] if r["impl"] != "drjit"):
        assert len(r["kernel_over"]["per_pair"]) == r["runs"]  # one ratio per interleaved round
    assert report["image"]["chunked_over_whole"]["pairs"] == report["settings"]["runs"]
    assert report["image"]["whole"]["median_s"] > 0 and report["image"]["chunked"]["median_s"] > 0
    assert report["cold_start"]["empty_cache"]["first_s"] > 0
    phys = report["physical"][0]
    assert phys["custom"]["msamples_per_s"] > 0 and phys["builtin"]["msamples_per_s"] > 0
    assert phys["custom_over_builtin"] == phys["custom_over_builtin_pairs"]["median"]
    terms = report["terms"][0]
    assert terms["scene"] == "point-sphere" and terms["max_depth"] == 16
    assert terms["render_terms"]["median_s"] > 0 and terms["plain_render"]["median_s"] > 0
    assert terms["ratio"]["pairs"] == report["settings"]["terms_runs"] and terms["ratio"]["median"] > 0
    e2e = report["end_to_end"]
    assert e2e["ratio"]["pairs"] == len(e2e["calls"]) == report["settings"]["e2e_runs"]
    assert 0 < e2e["comparison_share"]["median"] < 1 and 0 < e2e["comparison_stage_share"]["median"] < 1
    # per term: its references and the two comparisons (as configured, calibrated); the total's FLIP of both
    assert all(c["compare_calls"] == 3 * len(TERM_PAIRS) + 1 and c["report_s"] > 0 for c in e2e["calls"])
    assert e2e["whole"]["run_scene_median_s"] < e2e["whole"]["median_s"]
    proc = report["process"]  # the run-bench command in a child process against the plain render
    assert proc["ratio"]["pairs"] == report["settings"]["process_runs"] and proc["process"]["median_s"] > 0
    assert proc["ratio"]["median"] == pytest.approx(proc["process"]["median_s"] / proc["plain_render"]["median_s"])
    mem = report["peak_memory"]  # run_scene in a child process: its whole resident memory at its peak, per pixel
    assert mem["peak_rss_bytes"] > mem["rss_before_bytes"] > 0 and mem["withheld"] is None
    assert mem["bytes_per_pixel"] == mem["peak_rss_bytes"] / (mem["width"] * mem["height"])
    assert mem["estimate_over_measured"] == mem["estimate_bytes"] / mem["peak_rss_bytes"] > 0
    fixed = report["fixed_costs"]  # run-bench as a process against the libraries' import, and its steps
    runs = report["settings"]["fixed_runs"]
    assert all(len(fixed[k]["runs_s"]) == runs for k in ("libraries", "process", "marked"))
    assert fixed["process"]["median_s"] > fixed["libraries"]["median_s"] > 0
    assert fixed["above_libraries"]["per_pair"] == [
        p - b for p, b in zip(fixed["process"]["runs_s"], fixed["libraries"]["runs_s"])
    ]
    steps = fixed["breakdown"]  # every step of a run, each timed, in the order a run takes them
    assert list(steps)[:4] == ["interpreter start", "libraries", "testbench modules", "scene read and checked"]
    assert list(steps)[-4:] == ["results", "files and report", "summary", "exit"]
    assert {"run_scene: setup", "run_scene: G-buffer", "run_scene: real OpenGL", "run_scene: equivalence check",
            "run_scene: comparison"} <= set(steps) and all(v >= 0 for v in steps.values())  # fmt: skip
    assert fixed["report"]["median_s"] == steps["files and report"] > 0
    assert fixed["mesa_check"]["median_s"] == steps["run_scene: real OpenGL"] > 0
    # each round's steps cover the marked process from its spawn to its end, nothing left out or counted twice
    for round_steps, whole in zip(fixed["breakdown_runs"], fixed["marked"]["runs_s"], strict=True):
        assert sum(round_steps.values()) == pytest.approx(whole, rel=1e-9)
    lab = report["lab"]  # the lab's page in headless Chromium (set-up installs it: measured here)
    assert lab["measured"], lab.get("reason")
    assert len(lab["gl_on_screen_ms"]) == report["settings"]["lab_changes"] and lab["median_ms"] > 0
    names = {t["target"].split(",")[0] for t in report["targets"]}
    assert {"render_terms / plain mi.render", "run_scene + files / plain mi.render",
            "run-bench process / plain mi.render", "peak resident memory per pixel",
            "comparison's share of run_scene", "a run's fixed cost: run-bench point-sphere (16x16",
            "the lab: a change until GL's image is on screen"} <= names  # fmt: skip
    assert all({"target", "value", "goal", "met"} <= set(t) for t in report["targets"])
    # at smoke-test sizes no goal is judged, either way
    assert all(t["met"] is None and t["goal"].endswith("(not judged at smoke-test sizes)") for t in report["targets"])
    svg = (tmp_path / "perf.svg").read_text()
    assert svg.startswith("<svg") and "<polyline" in svg
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary leftovers


def test_roofline_is_the_larger_of_memory_and_arithmetic_time():
    from bench.tools.perf.bound import BYTES_PER_VERTEX, roofline

    roof = roofline(flops_per_vl=40.0, lights=8, bandwidth_gb_s=20.0, fma_gflops=80.0)
    bytes_per_vl = (BYTES_PER_VERTEX["in"] + BYTES_PER_VERTEX["out"]) / 8  # 84 bytes per vertex over 8 lights
    assert roof["bytes_per_vertex_light"] == pytest.approx(10.5) == pytest.approx(bytes_per_vl)
    assert roof["memory_ns"] == pytest.approx(10.5 / 20.0)  # bytes / (GB/s) = ns
    assert roof["arithmetic_ns"] == pytest.approx(40.0 / 80.0)
    assert roof["bound"] == "memory" and roof["bound_mvl_per_s"] == pytest.approx(1e3 / 0.525)
    assert roofline(400.0, 8, 20.0, 80.0)["bound"] == "arithmetic"


def test_issue_bound_counts_every_vector_instruction_as_one_fma_slot():
    from bench.tools.perf.bound import roofline

    # per vertex at 8 lights: 400 flops in 240 flop instructions (160 FMAs: 320 + 80 singles) and 160 others
    roof = roofline(400.0 / 8, 8, 20.0, 80.0, {"flop": 240, "other": 160, "fma": 160})
    assert roof["instructions_per_vertex_light"] == {"flop": 30.0, "other": 20.0, "fma": 20.0}
    assert roof["issue_ns"] == pytest.approx(50.0 / 40.0)  # 50 slots at 80 GFLOP/s / 2 flops a slot
    assert roof["flop_share_of_slots"] == pytest.approx(50.0 / (2 * 50.0))  # 0.5: at best half the flop bound
    assert roof["issue_mvl_per_s"] == pytest.approx(roof["bound_mvl_per_s"] * roof["flop_share_of_slots"])


def test_zero_copy_path_computes_what_the_numpy_contract_does():
    """light_terms on Dr.Jit arrays, its terms left on the device, equals light_vertices bit for bit."""
    import drjit as dr

    from bench.gl import TERMS
    from bench.tools.perf.bound import zero_copy_calls
    from bench.tools.perf.workloads import workload

    contract, zero_copy = zero_copy_calls(workload(2_000, 8, seed=3).args)
    want, got = contract(), zero_copy()
    for term in TERMS:
        planar = np.stack([np.asarray(dr.detach(got[term][k])) for k in range(3)], axis=1)
        assert np.array_equal(planar, want[term]), term
