"""The console report of a run: one rich table per measurement, from the report dictionary (as in perf.json)."""

from __future__ import annotations

import math
from typing import Any

from rich.console import Console
from rich.table import Table

from bench.tools.perf.analysis import (
    BYTES_PER_PIXEL_GOAL,
    E2E_GOAL,
    FIXED_COST_GOAL_S,
    LAB_GOAL_MS,
    PROCESS_GOAL,
    TERMS_GOAL,
    find_record,
)

_IMPLS = (("drjit", "Dr.Jit kernel"), ("numpy", "NumPy float32"), ("mesa", "Mesa (whole call)"))


def _fmt(v: float | None, spec: str = ".1f", none: str = "-") -> str:
    return none if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)


def _table(title: str, columns: tuple[str, ...], justify: str = "right") -> Table:
    t = Table(title=title)
    for col in columns:
        t.add_column(col, justify=justify)
    return t


def print_report(report: dict[str, Any], console: Console) -> None:
    """The rich tables: throughput, ratios and peak, 4K image, JIT start-up, physical side, the renders against a
    plain ``mi.render``, targets."""
    console.print(_machine_line(report))
    share = report["cpu_contention"]["other_share"]
    if share > 0.05:
        console.print(
            f"[bold red]Warning:[/bold red] other processes used {100 * share:.0f} % of the machine's CPU time "
            "during this run; the timings are disturbed"
        )
    for impl, title in _IMPLS:
        if any(r["impl"] == impl for r in report["lighting"]):
            console.print(throughput_table(report["lighting"], impl, title))
    console.print(ratio_table(report))
    for line in _kernel_lines(report):
        console.print(line)
    console.print(image_table(report["image"]))
    if report.get("laws"):
        console.print(laws_table(report["laws"]))
    console.print(cold_start_table(report["cold_start"]))
    console.print(physical_table(report["physical"]))
    if report.get("terms"):
        console.print(terms_table(report["terms"]))
    if report.get("end_to_end"):
        console.print(end_to_end_table(report["end_to_end"]))
    if report.get("process") or report.get("peak_memory") or report.get("lab"):
        console.print(process_table(report))
    if report.get("fixed_costs"):
        console.print(fixed_cost_table(report["fixed_costs"]))
    console.print(targets_table(report))


def _machine_line(report: dict[str, Any]) -> str:
    """The machine, how its peak is counted, and how the timings were taken."""
    m, cfg = report["machine"], report["settings"]
    return (
        f"[bold]{m['cpu']}[/bold]: {m['cores']} cores, {m['isa']} ({m['float32_lanes']} float32 lanes), "
        f"{m['clock_mhz']:.0f} MHz, peak {m['peak_gflops']:.1f} GFLOP/s "
        f"({m['cores']} x {m['float32_lanes']} x 2 FMA x {m['fma_units_per_core']} units x clock); "
        f"variant {report['versions']['variant']}, medians of {cfg['runs']} runs after a first call, the sides "
        "of each ratio interleaved (A B A B ...), ratios the medians of per-pair ratios"
    )


def throughput_table(rec: list[dict], impl: str, title: str) -> Table:
    """One implementation's throughput (first call in brackets) per N and light count, and its peak memory."""
    rows = [r for r in rec if r["impl"] == impl]
    lights = sorted({r["lights"] for r in rows})
    t = _table(f"{title}: M vertex-lights / s (first call in s)", ("N", *(f"{n} L" for n in lights), "peak MiB"))
    for n in sorted({r["n"] for r in rows}):
        cells = []
        for n_lights in lights:
            r = find_record(rec, impl, n, n_lights)
            cells.append(f"{r['mvl_per_s']:.1f} ({r['first_s']:.3f})" if r else "-")
        peak = [r["peak_mib"] for r in rows if r["n"] == n and r["peak_mib"] is not None]
        t.add_row(f"{n:.0e}", *cells, _fmt(max(peak, default=None), ".0f"))
    return t


def ratio_table(report: dict[str, Any]) -> Table:
    """At the headline light count: every implementation's throughput, the kernel's ratios and its share of peak.

    The ratios are medians of per-pair ratios (interleaved runs), their min .. max in brackets.
    """
    cfg, rec = report["settings"], report["lighting"]
    lights = cfg["headline_lights"]
    columns = ("N", "Dr.Jit", "Dr.Jit exec", "NumPy", "Mesa", "Mesa in-GL",
               "Dr.Jit/NumPy", "Dr.Jit/Mesa", "Dr.Jit/Mesa in-GL", "GFLOP/s", "% peak")  # fmt: skip
    t = _table(f"Ratios (median of pairs, min-max) and peak at {lights} lights", columns)
    for r in (r for r in rec if r["impl"] == "drjit" and r["lights"] == lights):
        npy, mesa = find_record(rec, "numpy", r["n"], lights), find_record(rec, "mesa", r["n"], lights)
        pk = next((p for p in report["analysis"]["peak"] if (p["n"], p["lights"]) == (r["n"], lights)), None)
        ratio = next((x for x in report["analysis"]["ratios"] if (x["n"], x["lights"]) == (r["n"], lights)), {})
        t.add_row(
            f"{r['n']:.0e}",
            f"{r['mvl_per_s']:.1f}",
            f"{r['n'] * lights / r['exec_median_s'] / 1e6:.1f}",
            _fmt(npy and npy["mvl_per_s"]),
            _fmt(mesa and mesa["mvl_per_s"]),
            _fmt(mesa and mesa.get("in_gl_mvl_per_s")),
            *(_ratio(ratio, f"over_{name}") for name in ("numpy", "mesa", "mesa_in_gl")),
            _fmt(pk and pk["gflops"]),
            _fmt(pk and 100 * pk["fraction"]),
        )
    return t


def _ratio(row: dict[str, Any], key: str, spec: str = ".1f") -> str:
    """``row[key]`` with the min-max of its per-pair ratios (``row[key + '_spread']``), or '-'."""
    if key not in row:
        return "-"
    lo, hi = row[f"{key}_spread"]["min"], row[f"{key}_spread"]["max"]
    return f"{row[key]:{spec}} ({lo:{spec}}-{hi:{spec}})"


def _stats(stats: dict[str, Any], spec: str = ".2f", scale: float = 1.0) -> str:
    """A ``ratio_stats`` dictionary as 'median (min-max)'."""
    m, lo, hi = (scale * stats[k] for k in ("median", "min", "max"))
    return f"{m:{spec}} ({lo:{spec}}-{hi:{spec}})"


def _kernel_lines(report: dict[str, Any]) -> list[str]:
    """The kernel's flop count per light count, its growth with N, and the fitted per-call and per-vertex costs."""
    cfg, ana = report["settings"], report["analysis"]
    flops = ", ".join(f"{k} L: {v['per_vertex_light']:.1f}" for k, v in report["flops"].items())
    slopes = ", ".join(f"{k} L: {v:.3f}" for k, v in ana["slope_vs_n"].items())
    lines = [
        f"Flops per vertex-light in the compiled kernel (IR count, fma = 2): {flops}",
        f"Log-log slope of time vs N (N >= {cfg['slope_from']:.0e}): {slopes}",
    ]
    if lf := ana["linear_fit"]:
        lines.append(
            f"Fit t = c + a N + b N L (N >= {cfg['slope_from']:.0e}): c = {lf['ms_per_call']:.2f} ms per call, "
            f"a = {lf['ns_per_vertex']:.2f} ns/vertex, b = {lf['ns_per_vertex_light']:.3f} ns/vertex-light, "
            f"worst residual {100 * lf['max_rel_residual']:.1f} %"
        )
    return lines + _bound_lines(report.get("kernel_bound"))


def _bound_lines(b: dict[str, Any] | None) -> list[str]:
    """The measured bandwidth and FMA rate, the kernel's roofline, and the zero-copy path against NumPy."""
    if not b:
        return []
    lines = [
        f"Measured: memory bandwidth {b['bandwidth']['gb_per_s']:.1f} GB/s (triad), FMA rate "
        f"{b['fma']['gflops']:.1f} GFLOP/s (independent chains, fastest call)",
        f"Kernel, {b['n']:.0e} vertices x {b['lights']} lights: NumPy contract {b['numpy_contract']['mvl_per_s']:.0f}, "
        f"zero-copy (Dr.Jit arrays in and out) {b['zero_copy']['mvl_per_s']:.0f} M vertex-lights/s; zero-copy / "
        f"contract {_stats(b['zero_copy_over_contract'])}; NumPy / zero-copy {_stats(b['numpy_over_zero_copy'])}, "
        f"NumPy / contract {_stats(b['numpy_over_contract'])}",
    ]
    if roof := b.get("roofline"):
        lines.append(
            f"Roofline at {roof['lights']} lights: {roof['bytes_per_vertex_light']:.1f} B and "
            f"{roof['flops_per_vertex_light']:.1f} flops per vertex-light: memory {roof['memory_ns']:.2f} ns, "
            f"arithmetic {roof['arithmetic_ns']:.2f} ns, {roof['bound']}-bound at {roof['bound_mvl_per_s']:.0f} M "
            f"vertex-lights/s; reached: zero-copy {100 * roof['zero_copy_fraction_of_bound']:.0f} %, contract "
            f"{100 * roof['contract_fraction_of_bound']:.0f} %"
        )
        if mix := roof.get("instructions_per_vertex_light"):
            lines.append(
                f"Issue bound: {mix['flop']:.1f} flop and {mix['other']:.1f} other vector instructions per "
                f"vertex-light ({mix['fma']:.1f} of them FMAs), one FMA slot each: {roof['issue_ns']:.2f} ns; "
                f"the mix allows {100 * roof['flop_share_of_slots']:.0f} % of the arithmetic bound; reached: "
                f"zero-copy {100 * roof['zero_copy_fraction_of_issue_bound']:.0f} % of the issue bound"
            )
    return lines


def image_table(img: dict[str, Any]) -> Table:
    """The synthetic G-buffer, shaded whole and in chunks of rows."""
    title = f"Image: {img['width']}x{img['height']} synthetic G-buffer, {img['lights']} lights"
    t = _table(title, ("mode", "first s", "median s", "M vertex-lights/s", "time / whole's", "peak MiB"))
    for mode in ("whole", "chunked"):
        r = img[mode]
        label = mode if mode == "whole" else f"chunks of {r['chunk_rows']} rows"
        ratio = _stats(img["chunked_over_whole"]) if mode == "chunked" and "chunked_over_whole" in img else "-"
        t.add_row(label, f"{r['first_s']:.3f}", f"{r['median_s']:.3f}", f"{r['mvl_per_s']:.0f}", ratio,
                  _fmt(r["peak_mib"], ".0f"))  # fmt: skip
    return t


def laws_table(laws: dict[str, Any]) -> Table:
    """The kernel under each engine's laws: median time and the median per-round ratio to GL's laws."""
    t = _table(f"Kernel per light law ({laws['n']:.0e} vertices, {laws['lights']} lights)",
               ("laws", "median ms", "/ GL (median of rounds)", "min", "max"))  # fmt: skip
    for engine, row in laws["laws"].items():
        r = row["over_gl"]
        t.add_row(engine, _fmt(1e3 * row["median_s"], ".2f"), _fmt(r["median"], ".3f"), _fmt(r["min"], ".3f"),
                  _fmt(r["max"], ".3f"))  # fmt: skip
    return t


def cold_start_table(cs: dict[str, Any]) -> Table:
    """JIT start-up in new processes, with an empty and with a warm on-disk kernel cache."""
    title = f"JIT start-up: kernel, {cs['n']:.0e} vertices x {cs['lights']} lights, new processes"
    columns = ("kernel cache", "first call s", "second call s", "steady s", "LLVM compile ms", "codegen ms")
    t = _table(title, columns)
    for name in ("empty_cache", "disk_cache"):
        r = cs[name]
        t.add_row(
            name.replace("_", " "),
            f"{r['first_s']:.3f}",
            f"{r['second_s']:.4f}",
            f"{r['steady_s']:.4f}",
            _fmt(r["backend_ms"], ".1f"),
            _fmt(r["codegen_ms"], ".2f"),
        )
    return t


def physical_table(physical: list[dict]) -> Table:
    """Path-traced samples per second per scene, the testbench's plugins against Mitsuba's own."""
    columns = ("scene", "pixels x spp", "custom first s", "custom", "builtin first s", "builtin",
               "custom/builtin (min-max)", "peak MiB")  # fmt: skip
    depths = sorted({r["max_depth"] for r in physical})
    t = _table(f"Physical: full path-traced total (max_depth {', '.join(map(str, depths))}), M samples / s", columns)
    for r in physical:
        c, b = r["custom"], r["builtin"]
        peak = max((v for v in (c["peak_mib"], b["peak_mib"]) if v is not None), default=None)
        t.add_row(
            r["scene"],
            f"{r['pixels']} x {r['spp']}",
            f"{c['first_s']:.2f}",
            f"{c['msamples_per_s']:.2f}",
            f"{b['first_s']:.2f}",
            f"{b['msamples_per_s']:.2f}",
            _stats(r["custom_over_builtin_pairs"])
            if "custom_over_builtin_pairs" in r
            else f"{r['custom_over_builtin']:.2f}",
            _fmt(peak, ".0f"),
        )
    return t


def terms_table(terms: list[dict]) -> Table:
    """``render_terms`` against one plain ``mi.render`` of the same scene, per scene."""
    columns = ("scene", "pixels x spp", "render_terms s", "plain mi.render s", "ratio (min-max)", "IQR", "pairs")
    t = _table(f"Physical terms against one plain mi.render (time ratio, goal <= {TERMS_GOAL:g}x)", columns)
    for r in terms:
        q = r["ratio"]
        t.add_row(
            r["scene"],
            f"{r['width']}x{r['height']} x {r['spp']}",
            f"{r['render_terms']['median_s']:.3f}",
            f"{r['plain_render']['median_s']:.3f}",
            _stats(q),
            f"{q['q1']:.2f}-{q['q3']:.2f}",
            str(q["pairs"]),
        )
    return t


def end_to_end_table(e2e: dict[str, Any]) -> Table:
    """One scene end to end (``run_scene`` and its files) against the plain render; the comparison's share."""
    title = (f"End to end: {e2e['scene']}, {e2e['width']}x{e2e['height']}, {e2e['spp']} spp, "
             f"{e2e['ratio']['pairs']} interleaved pairs (median, min-max)")  # fmt: skip
    t = _table(title, ("what", "value", "goal"), justify="left")
    w = e2e["whole"]
    t.add_row("run_scene + files and report, s", f"{w['median_s']:.2f}", "")
    t.add_row("  of which writing files and report, s", f"{w['report_median_s']:.2f}", "")
    t.add_row("plain mi.render, s", f"{e2e['plain_render']['median_s']:.2f}", "")
    t.add_row("ratio (time)", _stats(e2e["ratio"]), f"<= {E2E_GOAL:g}x")
    t.add_row("compare_terms' share of run_scene, %", _stats(e2e["comparison_share"], ".1f", 100), "")
    t.add_row("comparison + calibration steps' share, %", _stats(e2e["comparison_stage_share"], ".1f", 100), "")
    stages = e2e["calls"][0]["stages_s"] if e2e["calls"] else {}
    if stages:
        top = sorted(stages.items(), key=lambda kv: -kv[1])[:6]
        t.add_row("run_scene steps (first pair), s", ", ".join(f"{k} {v:.1f}" for k, v in top), "")
    return t


def process_table(report: dict[str, Any]) -> Table:
    """The run-bench process against the plain render, and a run's peak resident memory per pixel."""
    t = _table("Whole processes (median, min-max)", ("what", "value", "goal"), justify="left")
    if proc := report.get("process"):
        where = f"{proc['scene']}, {proc['width']}x{proc['height']}, {proc['spp']} spp"
        t.add_row(f"run-bench process, s ({where})", f"{proc['process']['median_s']:.2f}", "")
        t.add_row("plain mi.render, s", f"{proc['plain_render']['median_s']:.2f}", "")
        t.add_row(f"ratio (time), {proc['ratio']['pairs']} interleaved pairs", _stats(proc["ratio"]),
                  f"<= {PROCESS_GOAL:g}x")  # fmt: skip
    if mem := report.get("peak_memory"):
        where = f"{mem['scene']}, {mem['width']}x{mem['height']}, {mem['spp']} spp"
        t.add_row(f"peak resident memory of run_scene's process, MiB ({where})", f"{mem['peak_rss_bytes'] / 2**20:.0f}",
                  "")  # fmt: skip
        t.add_row("  per pixel, B", f"{mem['bytes_per_pixel']:.0f}", f"<= {BYTES_PER_PIXEL_GOAL} B")
    if (lab := report.get("lab")) is not None:
        what = f"the lab, {lab['scene']}: a change until GL's image is on screen, ms (median, max of {lab['changes']})"
        shown = f"{lab['median_ms']:.1f} ({lab['max_ms']:.1f})" if lab["measured"] else f"not measured: {lab['reason']}"
        t.add_row(what, shown, f"<= {LAB_GOAL_MS:g} ms")
    return t


def fixed_cost_table(fixed: dict[str, Any]) -> Table:
    """A small run as a process against its libraries' import, and where its time goes (medians)."""
    where = f"{fixed['scene']}, {fixed['width']}x{fixed['height']}, {fixed['spp']} spp"
    rounds = fixed["above_libraries"]["pairs"]
    t = _table(f"A run's fixed cost: run-bench {where}, {rounds} interleaved rounds (median)", ("what", "s", "goal"),
               justify="left")  # fmt: skip
    t.add_row("run-bench, the whole process", f"{fixed['process']['median_s']:.3f}", "")
    t.add_row("a bare interpreter importing the libraries", f"{fixed['libraries']['median_s']:.3f}", "")
    t.add_row("the difference (min-max)", _stats(fixed["above_libraries"], ".3f"), f"<= {FIXED_COST_GOAL_S:g} s")
    for step, seconds in fixed["breakdown"].items():
        t.add_row(f"  {step}", f"{seconds:.3f}", "")
    return t


def targets_table(report: dict[str, Any]) -> Table:
    """The checks against the kernel, the targets, the run's length and the CPU other processes took."""
    t = _table("Checks and targets", ("what", "value", "goal", "met"), justify="left")
    for name, c in report["checks"].items():
        t.add_row(
            f"{name} equals the kernel ({c['vertices']} vertices, {c['excluded_edge_vertices']} at edges left out)",
            f"max |diff| {c['max_abs_diff']:.1e}",
            f"rtol {c['rtol']:g}, atol {c['atol']:g}",
            "yes" if c["passed"] else "NO",
        )
    for tg in report["targets"]:
        v = tg["value"]
        percent = "arithmetic peak" in tg["target"] or "share" in tg["target"]
        shown = "-" if v is None else f"{100 * v:.1f} %" if percent else f"{v:.3g}"
        t.add_row(tg["target"], shown, tg["goal"], {True: "yes", False: "NO", None: "-"}[tg["met"]])
    # the end-to-end runs, the run-bench processes and the peak-memory run render at full size: no share in this budget
    e2e_s = sum(
        report.get(k, {}).get("elapsed_s", 0.0) for k in ("end_to_end", "process", "peak_memory", "fixed_costs", "lab")
    )
    rest = report["elapsed_s"] - e2e_s
    if report.get("settings", {}).get("smoke_test"):
        t.add_row("whole run, end to end left out", f"{rest:.0f} s", "< 180 s (not judged at smoke-test sizes)", "-")
    else:
        t.add_row("whole run, end to end left out", f"{rest:.0f} s", "< 180 s", "yes" if rest < 180 else "NO")
    t.add_row("end to end measurement", f"{e2e_s:.0f} s", "", "-")
    cpu = report["cpu_contention"]
    t.add_row("CPU time used by other processes during the run", f"{100 * cpu['other_share']:.0f} %", "~0 %", "-")
    return t
