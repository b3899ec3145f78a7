"""``run-bench perf``: how fast the GL kernel and the renders are, against NumPy and Mesa, on this machine.

One run measures, each as a ratio within the same run: the Dr.Jit kernel
``bench.gl.light_vertices`` against its NumPy float32 copy (``baseline``) and
Mesa's fixed-function pipeline on the same vertices; the kernel on a synthetic
G-buffer; its JIT start-up; Mitsuba path tracing with the testbench's plugins
against Mitsuba's own; and the peak memory each call adds.  Throughput is in
M vertex-lights / s (vertices x lights / median wall time), path tracing in
M samples / s, times in s, memory in MiB.  docs/perf.md says how flops and the
arithmetic peak are counted, and what was tried in the kernel.

The modules, in the order a run uses them: ``config`` (what is measured),
``machine`` and ``memory`` (the machine, peak memory), ``workloads`` (what is
lit), ``baseline`` (NumPy, and the comparison with the kernel), ``timing``
(timers, flop count), ``measure`` (the measurements), ``analysis`` (ratios,
peak, targets), ``output`` (perf.json, perf.svg) and ``tables`` (the console).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from bench.perf.analysis import analyse, targets
from bench.perf.baseline import CHECK_TOL, compare, numpy_light_vertices, unambiguous
from bench.perf.config import Config
from bench.perf.machine import CpuShare, machine_info
from bench.perf.measure import (
    check_implementations,
    cold_start_child,
    measure_cold_start,
    measure_image,
    measure_lighting,
    measure_physical,
)
from bench.perf.output import FILES as OUTPUT_FILES
from bench.perf.output import report_json, write_outputs
from bench.perf.timing import ir_flops
from bench.perf.workloads import workload

__all__ = [
    "CHECK_TOL",
    "Config",
    "build_parser",
    "compare",
    "ir_flops",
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
    report["image"] = measure_image(cfg, progress)
    progress("JIT start-up in new processes")
    report["cold_start"] = measure_cold_start(cfg)
    report["physical"] = measure_physical(cfg, progress)
    report["targets"] = targets(report, cfg)
    report["elapsed_s"] = time.perf_counter() - started
    report["cpu_contention"] = cpu.result()
    report["analysis"]["slope_vs_n"] = {str(k): v for k, v in report["analysis"]["slope_vs_n"].items()}
    return report


def build_parser() -> argparse.ArgumentParser:
    """The options of ``run-bench perf`` (``--cold-start-child`` is the hidden entry of the start-up measurement)."""
    p = argparse.ArgumentParser(
        prog="run-bench perf",
        description="Benchmark the GL kernel against NumPy and Mesa, and the Mitsuba renders; "
        "write perf.json and perf.svg.",
    )
    p.add_argument("--quick", action="store_true", help="small sizes and few repeats (a smoke test, a few seconds)")
    p.add_argument("--out", type=Path, default=Path("reports"), help="output folder (default: reports)")
    p.add_argument("--json", action="store_true", help="print the JSON report to stdout (tables go to stderr)")
    p.add_argument("--wait", action="store_true", help="if another run-bench is writing to --out, wait for it")
    p.add_argument("--cold-start-child", nargs=2, type=int, metavar=("N", "LIGHTS"), help=argparse.SUPPRESS)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the benchmarks; 0 on success, 1 if NumPy or Mesa disagrees with the kernel, 2 for bad input (or --out
    in use by another run-bench), 130 / 143 interrupted by SIGINT / SIGTERM."""
    args = build_parser().parse_args(argv)
    if args.cold_start_child:
        print(json.dumps(cold_start_child(*args.cold_start_child)))  # one line: the parent reads the last
        return 0
    from rich.console import Console

    from bench.perf.tables import print_report

    try:
        import bench  # noqa: F401  (selects the Dr.Jit variant)
    except ImportError as err:
        print(f"run-bench perf: {err}", file=sys.stderr)
        return 2
    err_console = Console(stderr=True)
    console = err_console if args.json else Console(width=None if sys.stdout.isatty() else 150)
    cfg = Config.quick() if args.quick else Config()
    from bench.files import Interrupted, interrupts_raise
    from bench.io.outdir import check_replaceable, lock_outputs

    def waiting(pid: int | None) -> None:
        err_console.print(f"Waiting for the run-bench{f' (pid {pid})' if pid else ''} writing to {args.out} to finish")

    try:
        # As run-bench: the folder is held from before measuring to the last rename, and checked first.
        with interrupts_raise(), lock_outputs(args.out, wait=args.wait, on_wait=waiting):
            check_replaceable(args.out, OUTPUT_FILES)
            with err_console.status("benchmarking") as status:
                report = run(cfg, lambda msg: status.update(msg))
            write_outputs(args.out, report)
    except OSError as err:  # FileNotFoundError, bench.io.outdir.OutputError
        print(f"run-bench perf: {err}", file=sys.stderr)
        return 2
    except Interrupted as err:
        print(f"run-bench perf: {err}; temporary files removed", file=sys.stderr)
        return err.exit_code
    print_report(report, console)
    if args.json:
        print(report_json(report))
    console.print(f"Wrote {args.out / 'perf.json'} and {args.out / 'perf.svg'}")
    return 0 if all(c["passed"] for c in report["checks"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
