"""``run-bench perf``: how fast the GL kernel and the renders are, against NumPy and Mesa, on this machine.

One run measures, each as a ratio within the same run: the Dr.Jit kernel
``bench.gl.light_vertices`` against its NumPy float32 copy (``baseline``) and
Mesa's fixed-function pipeline on the same vertices; the kernel on a synthetic
G-buffer; its JIT start-up; Mitsuba path tracing with the testbench's plugins
against Mitsuba's own; the physical terms (``render_terms``) and a whole scene
(``run_scene`` and its files) against one plain ``mi.render`` of the same scene,
and the share of that scene's time spent comparing; the ``run-bench`` process
against a warm plain render; the peak memory each call adds, and a whole run's
peak resident memory per pixel in a new process; a run's fixed cost (a
16 x 16 run-bench process against a bare import of its libraries, step by
step) and the lab's latency in headless Chromium.  The two sides of every ratio are timed interleaved (A B A B ...),
and each ratio is the median of the per-pair ratios, with their spread.  Throughput is in
M vertex-lights / s (vertices x lights / median wall time), path tracing in
M samples / s, times in s, memory in MiB.  docs/perf.md says how flops and the
arithmetic peak are counted, and what was tried in the kernel.

The modules, in the order a run uses them: ``config`` (what is measured),
``machine`` and ``memory`` (the machine, peak memory), ``workloads`` (what is
lit), ``baseline`` (NumPy, and the comparison with the kernel), ``timing``
(timers, interleaved pairs and their ratios, flop count), ``renders`` (the
renders against a plain ``mi.render``), ``process`` (whole processes: run-bench,
peak memory), ``fixed`` (a run's fixed cost), ``browser`` and ``lab`` (the lab's
page in headless Chromium), ``measure`` (the other measurements), ``analysis`` (ratios,
peak, targets), ``output`` (perf.json, perf.svg) and ``tables`` (the console).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from bench.run import command
from bench.tools.perf.analysis import analyse, targets
from bench.tools.perf.baseline import CHECK_TOL, compare, numpy_light_vertices, unambiguous
from bench.tools.perf.bound import measure_bound
from bench.tools.perf.config import Config
from bench.tools.perf.fixed import measure_fixed_costs
from bench.tools.perf.lab import measure_lab
from bench.tools.perf.laws import measure_laws
from bench.tools.perf.machine import CpuShare, machine_info
from bench.tools.perf.measure import (
    check_implementations,
    cold_start_child,
    measure_cold_start,
    measure_image,
    measure_lighting,
    measure_physical,
)
from bench.tools.perf.output import FILES as OUTPUT_FILES
from bench.tools.perf.output import report_json, write_outputs
from bench.tools.perf.process import measure_peak_memory, measure_process, peak_memory_child
from bench.tools.perf.renders import measure_end_to_end, measure_terms
from bench.tools.perf.timing import ir_flops, ir_instructions
from bench.tools.perf.workloads import workload

PROG = "run-bench perf"
positive = command.bounded(1)  # counts of samples, pairs and the like

__all__ = [
    "CHECK_TOL",
    "Config",
    "build_parser",
    "compare",
    "ir_flops",
    "ir_instructions",
    "main",
    "numpy_light_vertices",
    "run",
    "unambiguous",
    "workload",
]


def run(cfg: Config, progress: Callable[[str], None] = lambda _msg: None) -> dict[str, Any]:
    """Every measurement of ``cfg``, as the report dictionary written to perf.json."""
    import drjit as dr
    import mitsuba as mi

    import bench

    started = time.perf_counter()
    cpu = CpuShare()
    machine = machine_info()
    progress("checking NumPy and Mesa against the kernel")
    checks = check_implementations(cfg)
    records, flops = measure_lighting(cfg, progress)
    report: dict[str, Any] = {
        "machine": machine,
        "versions": {
            "drjit": dr.__version__,
            "mitsuba": mi.__version__,
            "numpy": np.__version__,
            "variant": bench.variant(),
            "python": sys.version.split()[0],
        },
        "settings": dataclasses.asdict(cfg),
        "units": {"throughput": "M vertex-lights / s", "time": "s", "memory": "MiB (peak resident memory added)"},
        "checks": checks,
        "lighting": records,
        "flops": {str(k): v for k, v in flops.items()},
        "analysis": analyse(records, flops, machine, cfg),
    }
    report["kernel_bound"] = measure_bound(cfg, flops, progress)
    report["image"] = measure_image(cfg, progress)
    report["laws"] = measure_laws(cfg, progress)
    progress("JIT start-up in new processes")
    report["cold_start"] = measure_cold_start(cfg)
    report["physical"] = measure_physical(cfg, progress)
    # The renders below start from an empty allocation cache, as a run-bench process does: the benchmarks above
    # leave gigabytes of freed blocks of other sizes behind (eight-lights' terms read 1.36x instead of 1.20x).
    dr.flush_malloc_cache()
    report["terms"] = measure_terms(cfg, progress)
    dr.flush_malloc_cache()
    e2e_started = time.perf_counter()
    report["end_to_end"] = measure_end_to_end(cfg, progress)
    report["end_to_end"]["elapsed_s"] = time.perf_counter() - e2e_started
    for key, measure in (("process", measure_process), ("peak_memory", measure_peak_memory),
                         ("fixed_costs", measure_fixed_costs), ("lab", measure_lab)):  # fmt: skip
        measure_started = time.perf_counter()
        report[key] = measure(cfg, progress)
        report[key]["elapsed_s"] = time.perf_counter() - measure_started
    report["targets"] = targets(report, cfg)
    report["elapsed_s"] = time.perf_counter() - started
    report["cpu_contention"] = cpu.result()
    report["analysis"]["slope_vs_n"] = {str(k): v for k, v in report["analysis"]["slope_vs_n"].items()}
    return report


def _names(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated scene names, got {command.quoted(text)}")
    return names


def config_from(args: argparse.Namespace) -> Config:
    """``Config()`` (or ``Config.quick()`` with ``--quick``) with the options given on the command line."""
    cfg = Config.quick() if args.quick else Config()
    given = {"terms_scenes": args.terms_scenes, "terms_spp": args.terms_spp, "e2e_scene": args.e2e_scene,
             "e2e_resolution": args.e2e_resolution, "e2e_spp": args.e2e_spp, "e2e_runs": args.e2e_pairs}  # fmt: skip
    return dataclasses.replace(cfg, **{k: v for k, v in given.items() if v is not None})


def missing_scenes(cfg: Config) -> list[Path]:
    """The scene files ``cfg`` names that ./scenes lacks: checked before a run, not minutes into it."""
    names = (*(cfg.scenes or ()), *cfg.terms_scenes, cfg.e2e_scene)
    return [p for p in (Path("scenes") / f"{n}.toml" for n in names) if not p.is_file()]


def build_parser() -> argparse.ArgumentParser:
    """The options of ``run-bench perf`` (``--cold-start-child`` is the hidden entry of the start-up measurement)."""
    d = Config()
    p = command.OneLineParser(
        prog=PROG,
        description="Benchmark the GL kernel against NumPy and Mesa, and the Mitsuba renders; "
        "write perf.json and perf.svg.",
    )
    p.add_argument("--quick", action="store_true", help="small sizes and few repeats (a smoke test, a few seconds)")
    command.add_output(p, Path("reports"), "output folder (default: reports)", quiet=False)
    p.add_argument("--json", action="store_true", help="print the JSON report to stdout (tables go to stderr)")
    p.add_argument("--terms-scenes", type=_names, metavar="A,B", help="scenes whose render_terms is timed against "
                   f"a plain mi.render (default: {','.join(d.terms_scenes)})")  # fmt: skip
    p.add_argument(
        "--terms-spp", type=command.spp, metavar="N", help=f"their samples per pixel (default: {d.terms_spp})"
    )
    p.add_argument("--e2e-scene", metavar="NAME", help=f"the scene run end to end (default: {d.e2e_scene})")
    p.add_argument(
        "--e2e-resolution",
        type=command.resolution,
        metavar="WxH",
        help="its resolution (default: {}x{})".format(*d.e2e_resolution),
    )
    p.add_argument("--e2e-spp", type=command.spp, metavar="N", help=f"its samples per pixel (default: {d.e2e_spp})")
    p.add_argument("--e2e-pairs", type=positive, metavar="N",
                   help=f"interleaved pairs of it and the plain render (default: {d.e2e_runs})")  # fmt: skip
    p.add_argument("--cold-start-child", nargs=2, type=int, metavar=("N", "LIGHTS"), help=argparse.SUPPRESS)
    p.add_argument("--peak-memory-child", nargs=4, metavar=("SCENE", "W", "H", "SPP"), help=argparse.SUPPRESS)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the benchmarks; 0 on success, 1 if NumPy or Mesa disagrees with the kernel, 2 for bad input (or --out
    in use by another run-bench), 130 / 143 interrupted by SIGINT / SIGTERM."""
    args = build_parser().parse_args(argv)
    if args.cold_start_child:
        print(json.dumps(cold_start_child(*args.cold_start_child)))  # one line: the parent reads the last
        return 0
    if args.peak_memory_child:
        name, *sizes = args.peak_memory_child
        print(json.dumps(peak_memory_child(name, *map(int, sizes))))  # one line: the parent reads the last
        return 0
    return command.run(PROG, lambda: _measured(args))


def _measured(args: argparse.Namespace) -> int:
    from rich.console import Console

    from bench.tools.perf.tables import print_report

    err_console = Console(stderr=True)
    given = sys.stdout.isatty() or os.environ.get("COLUMNS", "").isdigit()  # COLUMNS or the terminal's, else 150
    console = err_console if args.json else Console(width=None if given else 150)
    cfg = config_from(args)
    if missing := missing_scenes(cfg):
        raise FileNotFoundError(f"no such scene file: {', '.join(map(str, missing))}")
    # As run-bench: the folder is held from before measuring to the last rename, and checked first.
    with command.locked(args.out, args.wait, err_console.print, OUTPUT_FILES):
        with err_console.status("benchmarking") as status:
            report = run(cfg, lambda msg: status.update(msg))
        write_outputs(args.out, report)
    print_report(report, console)
    if args.json:
        print(report_json(report))
    console.print(f"Wrote {args.out / 'perf.json'} and {args.out / 'perf.svg'}")
    return 0 if all(c["passed"] for c in report["checks"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
