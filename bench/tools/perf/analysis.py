"""What the lighting records mean: ratios, fraction of the arithmetic peak, growth with N, and the targets."""

from __future__ import annotations

from typing import Any

import numpy as np

from bench.tools.perf.config import Config
from bench.tools.perf.laws import LAWS_GOAL

TERMS_GOAL = 1.5  # render_terms' time over one plain mi.render of the same scene, at most
E2E_GOAL = 2.5  # run_scene and its files over the plain render, at most
PROCESS_GOAL = 2.5  # the run-bench process over the plain render, at most
COMPARISON_SHARE_GOAL = 0.15  # the comparison's share of run_scene, at most
BYTES_PER_PIXEL_GOAL = 2048  # a run's peak resident memory per pixel at 1024^2, at most (2048^2 in 8 GiB)
FIXED_COST_GOAL_S = 0.5  # a 16^2, 2 spp run-bench process above a bare import of its libraries, at most
LAB_GOAL_MS = 100.0  # the lab: a change until GL's image is on screen, median, at most


def find_record(records: list[dict], impl: str, n: int, lights: int) -> dict | None:
    """The lighting record of ``impl`` at ``n`` vertices and ``lights`` lights, or None if it was not measured."""
    return next((r for r in records if (r["impl"], r["n"], r["lights"]) == (impl, n, lights)), None)


def analyse(records: list[dict], flops: dict[int, dict], machine: dict, cfg: Config) -> dict[str, Any]:
    """Ratios, fraction of the arithmetic peak, and the fitted growth with N and lights."""
    kernel = [r for r in records if r["impl"] == "drjit" and r["n"] >= cfg.slope_from]
    return {
        "ratios": _ratios(records),
        "peak": _peak(records, flops, machine),
        "slope_vs_n": _slopes(kernel, cfg.light_counts),
        "linear_fit": _linear_fit(kernel),
    }


def _ratios(records: list[dict]) -> list[dict]:
    """The kernel's speed-up over NumPy and Mesa wherever both were measured on the same workload.

    Each is the median of the per-pair ratios of the interleaved runs
    (``kernel_over`` in NumPy's and Mesa's records), with its spread.
    """
    ratios = []
    for r in records:
        if r["impl"] != "drjit":
            continue
        row: dict[str, Any] = {"n": r["n"], "lights": r["lights"]}
        for other, key, name in (("numpy", "kernel_over", "numpy"), ("mesa", "kernel_over", "mesa"),
                                 ("mesa", "kernel_over_in_gl", "mesa_in_gl")):  # fmt: skip
            o = find_record(records, other, r["n"], r["lights"])
            if o and key in o:
                row[f"over_{name}"] = o[key]["median"]
                row[f"over_{name}_spread"] = spread(o[key])
        if len(row) > 2:
            ratios.append(row)
    return ratios


def spread(stats: dict[str, Any]) -> dict[str, float]:
    """The spread of ``ratio_stats``' per-pair ratios: min, quartiles, max."""
    return {k: stats[k] for k in ("min", "q1", "q3", "max")}


def _peak(records: list[dict], flops: dict[int, dict], machine: dict) -> list[dict]:
    """The kernel's GFLOP/s (its IR flop count x throughput) and their fraction of the machine's peak."""
    peak = []
    for r in records:
        if r["impl"] == "drjit" and r["lights"] in flops:
            gflops = r["mvl_per_s"] * flops[r["lights"]]["per_vertex_light"] / 1e3
            peak.append(
                {"n": r["n"], "lights": r["lights"], "gflops": gflops, "fraction": gflops / machine["peak_gflops"]}
            )
    return peak


def _slopes(kernel: list[dict], light_counts: tuple[int, ...]) -> dict[int, float]:
    """Log-log slope of the kernel's time against N per light count: 1 where the cost is linear in N."""
    slopes = {}
    for n_lights in light_counts:
        pts = sorted((r["n"], r["median_s"]) for r in kernel if r["lights"] == n_lights)
        if len(pts) >= 2:
            x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
            slopes[n_lights] = float(np.polyfit(x, y, 1)[0])
    return slopes


def _linear_fit(kernel: list[dict]) -> dict[str, Any] | None:
    """t = c + a N + b N L (c: per-call overhead), least squares relative to t; None with fewer than 4 points."""
    if len(kernel) < 4:
        return None
    a = np.array([[1.0, r["n"], r["n"] * r["lights"]] for r in kernel], np.float64)
    t = np.array([r["median_s"] for r in kernel])
    coef, *_ = np.linalg.lstsq(a / t[:, None], np.ones_like(t), rcond=None)
    residual = np.abs(a @ coef - t) / t
    return {
        "ms_per_call": coef[0] * 1e3,
        "ns_per_vertex": coef[1] * 1e9,
        "ns_per_vertex_light": coef[2] * 1e9,
        "max_rel_residual": float(residual.max()),
        "points": len(kernel),
    }


def targets(report: dict[str, Any], cfg: Config) -> list[dict]:
    """The performance targets, each with its measured value and whether it holds."""
    ana = report["analysis"]
    n, lights = cfg.headline_size, cfg.headline_lights
    out = []

    def add(name: str, value: float | None, goal: str, met: bool | None) -> None:
        if cfg.smoke_test:  # a goal is about the full sizes: at --quick's it says nothing either way
            goal, met = f"{goal} (not judged at smoke-test sizes)", None
        out.append({"target": name, "value": value, "goal": goal, "met": met})

    ratio = next((r for r in ana["ratios"] if (r["n"], r["lights"]) == (n, lights)), {})
    for other, goal in (("numpy", 50.0), ("mesa", 5.0)):
        v = ratio.get(f"over_{other}")
        add(
            f"Dr.Jit / {other} ({n:.0e} vertices, {lights} lights)",
            v,
            f">= {goal:g}x",
            None if v is None else v >= goal,
        )
    if b := report.get("kernel_bound"):
        v = b["numpy_over_zero_copy"]["median"]
        add(f"Dr.Jit zero-copy / numpy ({b['n']:.0e} vertices, {b['lights']} lights)", v, ">= 50x", v >= 50.0)
        if roof := b.get("roofline"):
            v = roof["zero_copy_fraction_of_bound"]
            add(f"zero-copy kernel / its roofline bound ({roof['bound']}-bound)", v, ">= 70 %", v >= 0.7)
            if "flop_share_of_slots" in roof:  # the measured reason where it falls short: the instruction mix
                v = roof["flop_share_of_slots"]
                add("largest fraction of the arithmetic bound the kernel's instructions allow (flops / 2 per slot)",
                    v, ">= 70 % possible", v >= 0.7)  # fmt: skip
                v = roof["zero_copy_fraction_of_issue_bound"]
                add("zero-copy kernel / its issue bound (each vector instruction one FMA slot)", v, ">= 70 %",
                    v >= 0.7)  # fmt: skip
            v = roof["largest_over_numpy"]
            add("largest Dr.Jit / numpy the bound allows", v, ">= 50x possible", v >= 50.0)
    big = [p for p in ana["peak"] if p["n"] >= min(cfg.headline_size, max(cfg.sizes)) and p["lights"] == lights]
    v = min((p["fraction"] for p in big), default=None)
    add(
        f"fraction of arithmetic peak ({lights} lights, N >= {n:.0e}, lowest)",
        v,
        ">= 25 %",
        None if v is None else v >= 0.25,
    )
    for n_lights, slope in ana["slope_vs_n"].items():
        add(
            f"log-log slope of time vs N ({n_lights} lights, N >= {cfg.slope_from:.0e})",
            slope,
            "0.9 .. 1.1",
            0.9 <= slope <= 1.1,
        )
    if laws := report.get("laws"):
        for engine, row in laws["laws"].items():
            if engine == "gl":
                continue
            v = row["over_gl"]["median"]
            add(f"kernel with {engine}'s laws / with GL's ({laws['n']:.0e} vertices, {laws['lights']} lights)", v,
                f"<= {LAWS_GOAL:g}x", v <= LAWS_GOAL)  # fmt: skip
    for r in report.get("terms", []):
        v = r["ratio"]["median"]
        add(
            f"render_terms / plain mi.render, {r['scene']} ({r['width']}x{r['height']}, {r['spp']} spp)",
            v,
            f"<= {TERMS_GOAL:g}x",
            v <= TERMS_GOAL,
        )
    if e2e := report.get("end_to_end"):
        v = e2e["ratio"]["median"]
        add(
            f"run_scene + files / plain mi.render, {e2e['scene']} ({e2e['width']}x{e2e['height']}, {e2e['spp']} spp)",
            v,
            f"<= {E2E_GOAL:g}x",
            v <= E2E_GOAL,
        )
    if e2e:
        v = e2e["comparison_share"]["median"]
        add(f"comparison's share of run_scene, {e2e['scene']}", v, f"<= {100 * COMPARISON_SHARE_GOAL:g} %",
            v <= COMPARISON_SHARE_GOAL)  # fmt: skip
    if proc := report.get("process"):
        v = proc["ratio"]["median"]
        add(f"run-bench process / plain mi.render, {proc['scene']} ({proc['width']}x{proc['height']}, "
            f"{proc['spp']} spp)", v, f"<= {PROCESS_GOAL:g}x", v <= PROCESS_GOAL)  # fmt: skip
    if mem := report.get("peak_memory"):
        v = mem["bytes_per_pixel"]
        add(f"peak resident memory per pixel, {mem['scene']} ({mem['width']}x{mem['height']}, {mem['spp']} spp)",
            v, f"<= {BYTES_PER_PIXEL_GOAL} B", v <= BYTES_PER_PIXEL_GOAL)  # fmt: skip
        v = mem["estimate_over_measured"]  # the check before a run (bench.run.resources) against what the run took
        add("memory estimate / measured peak", v, "1 .. 1.5", 1.0 <= v <= 1.5)
    if fixed := report.get("fixed_costs"):
        v = fixed["above_libraries"]["median"]
        add(f"a run's fixed cost: run-bench {fixed['scene']} ({fixed['width']}x{fixed['height']}, {fixed['spp']} "
            "spp) above a bare import of its libraries, s", v, f"<= {FIXED_COST_GOAL_S:g} s",
            v <= FIXED_COST_GOAL_S)  # fmt: skip
    if (lab := report.get("lab")) is not None:
        v = lab.get("median_ms")
        add(f"the lab: a change until GL's image is on screen, {lab['scene']} (median of {lab['changes']}), ms"
            + ("" if lab["measured"] else f" (not measured: {lab['reason']})"), v, f"<= {LAB_GOAL_MS:g} ms",
            None if v is None else v <= LAB_GOAL_MS)  # fmt: skip
    img = report["image"]
    add(
        f"{img['width']}x{img['height']} G-buffer, {img['lights']} lights (median)",
        img["whole"]["median_s"],
        "< 2 s",
        img["whole"]["median_s"] < 2.0,
    )
    return out
