"""``run-bench``: the testbench's command line (thin: the work is in ``bench.pipeline``).

Exit status: 0 success; 1 a check failed (a render differs significantly from
its reference, or the equivalence self-check failed); 2 bad input (a
malformed scene, a bad option, a missing or corrupt file), reported as one
line naming the file and key.  ``run-bench perf`` runs the benchmarks
(``bench.perf``).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
import time
from pathlib import Path

DEFAULT_SCENES = Path("scenes")
REFERENCE_DIR = Path("reference")
REFERENCE_SPP = 512
EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def _resolution(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"(\d+)[xX](\d+)", text)
    if not m:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 256x256, got {text!r}")
    return int(m.group(1)), int(m.group(2))


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="run-bench",
        description=(
            "Compare OpenGL's fixed-function lighting (a Dr.Jit kernel) with Mitsuba 3 path-traced light, term by "
            "term. With no arguments: every scene in ./scenes, report in reports/index.html. "
            "'run-bench perf --help' describes the benchmarks."
        ),
    )
    p.add_argument("scenes", nargs="*", help="scene files, or names of scenes in ./scenes (default: all of them)")
    p.add_argument("--out", type=Path, default=Path("reports"), help="output folder (default: reports)")
    p.add_argument("--resolution", type=_resolution, metavar="WxH", help="override every scene's resolution")
    p.add_argument("--spp", type=_positive, default=None, help="path-traced samples per pixel (default 64)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the path tracer (default 0)")
    p.add_argument(
        "--variant",
        choices=("llvm_ad_rgb", "cuda_ad_rgb"),
        help="Dr.Jit/Mitsuba variant (default: $BENCH_VARIANT or llvm_ad_rgb)",
    )
    p.add_argument("--shading", choices=("vertex", "fragment"), help="override per-vertex / per-fragment GL lighting")
    p.add_argument("--specular", choices=("blinn", "phong"), help="override Blinn-Phong (GL) / reflect-Phong (lecture)")
    p.add_argument(
        "--spot",
        choices=("gl", "mitsuba"),
        default="gl",
        help="physical spot light: GL's exact cos^e profile (default) or Mitsuba's linear ramp",
    )
    p.add_argument(
        "--check-equivalence",
        action="store_true",
        help="only run the self-check that Mitsuba and the GL kernel see the same lights; exit 1 if it fails",
    )
    p.add_argument(
        "--update-references",
        action="store_true",
        help=f"re-render the scenes at {REFERENCE_SPP} spp (or --spp) and overwrite reference/ and its manifest",
    )
    p.add_argument(
        "--compare-references",
        action="store_true",
        help="compare the renders with reference/ (z-tests for path-traced layers); exit 1 on a significant change",
    )
    p.add_argument("--json", action="store_true", help="print results.json to stdout")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return p


def resolve_scenes(names: list[str]) -> list[Path]:
    """Scene paths from command-line names: files, or stems of files in ./scenes."""
    if not names:
        found = sorted(DEFAULT_SCENES.glob("*.toml"))
        if not found:
            raise FileNotFoundError(f"{DEFAULT_SCENES}/: no scene files (*.toml); run from the project folder")
        return found
    paths = []
    for name in names:
        path = Path(name)
        if not path.exists() and not path.suffix:
            path = DEFAULT_SCENES / f"{name}.toml"
        if not path.is_file():
            raise FileNotFoundError(f"{name}: no such scene file (nor {DEFAULT_SCENES / (name + '.toml')})")
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["perf"]:
        from bench.perf import main as perf_main

        return perf_main(argv[1:])
    args = build_parser().parse_args(argv)
    try:
        import bench  # importing the package selected $BENCH_VARIANT (default llvm_ad_rgb)

        if args.variant:
            bench.use_variant(args.variant)  # before any module that defines Mitsuba plugins is imported
    except ImportError as err:  # BackendError: no usable LLVM, or no GPU for cuda_ad_rgb
        print(f"run-bench: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    from bench.io.exr import ExrError
    from bench.scene import SceneError, load_scene, with_overrides

    try:
        paths = resolve_scenes(args.scenes)
        scenes = [
            with_overrides(load_scene(p), resolution=args.resolution, shading=args.shading, specular=args.specular)
            for p in paths
        ]
    except (SceneError, FileNotFoundError) as err:
        print(f"run-bench: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        if args.check_equivalence:
            return _check_equivalence(args, paths, scenes)
        return _run(args, paths, scenes)
    except (SceneError, ExrError, OSError) as err:
        print(f"run-bench: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT


def _console(args):
    from rich.console import Console

    # Not a terminal (a log, CI): rich would assume 80 columns and cut the summary table.
    return Console(stderr=True, quiet=args.quiet, width=None if sys.stderr.isatty() else 132)


def _check_equivalence(args, paths, scenes) -> int:
    from rich.table import Table

    from bench.equivalence import check_equivalence

    console = _console(args)
    table = Table(title="Equivalence self-check: Mitsuba (exact-GL BSDF) vs the GL kernel")
    for col in ("scene", "result", "details"):
        table.add_column(col)
    failed = 0
    with console.status("checking") as status:
        for path, scene in zip(paths, scenes):
            status.update(f"checking {path.stem}")
            result = check_equivalence(scene, seed=args.seed)
            failed += not result.passed
            table.add_row(path.stem, "ok" if result.passed else "FAILED", result.summary())
    console.print(table)
    return EXIT_FAILED if failed else EXIT_OK


def _run(args, paths, scenes) -> int:
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from bench.files import replace_dir
    from bench.io import references
    from bench.io.exr import exr_layers, write_exr, write_png
    from bench.physical import PhysicalOptions
    from bench.pipeline import run_scene
    from bench.results import build_results, dumps, write_json

    console = _console(args)
    spp = args.spp or (REFERENCE_SPP if args.update_references else 64)
    options = PhysicalOptions(spot=args.spot)
    runs = []
    start = time.perf_counter()
    columns = (TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
               TimeElapsedColumn())  # fmt: skip
    with Progress(*columns, console=console, transient=True) as progress:
        task = progress.add_task("scenes", total=len(scenes))
        for path, scene in zip(paths, scenes):

            def step(what: str, stem=path.stem) -> None:
                progress.update(task, description=f"{stem}: {what}")

            t0 = time.perf_counter()
            run = run_scene(
                scene,
                path.stem,
                spp=spp,
                seed=args.seed,
                options=options,
                progress=step,
                allowance=args.compare_references,
            )
            run.result["seconds"] = time.perf_counter() - t0
            runs.append(run)
            progress.advance(task)

    import bench

    settings = {"spp": spp, "seed": args.seed, "resolution": args.resolution, "shading": args.shading,
                "specular": args.specular, "spot": args.spot, "variant": bench.variant()}  # fmt: skip
    results = build_results([r.result for r in runs], settings)
    versions = {f"version_{k}": v for k, v in results["software"].items() if k != "variant"}
    attrs = {
        r.stem: {"scene_hash": r.result["scene_hash"], "spp": spp, "seed": args.seed, "variant": bench.variant(),
                 **versions}
        for r in runs
    }  # fmt: skip

    # Everything goes to a temporary folder first, then is renamed into place.
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".run-bench.", dir=out))
    try:
        for r in runs:
            folder = tmp / r.stem
            folder.mkdir()
            write_exr(folder / "render.exr", exr_layers(r.gl, r.physical), attrs[r.stem])
            write_png(folder / "gl.png", r.gl["total"])
            write_png(folder / "physical.png", r.physical["total"].mean)
        write_json(tmp / "results.json", results)
        index = _write_report(results, {r.stem: r.images for r in runs}, tmp, out)
        for entry in sorted(tmp.iterdir()):
            target = out / entry.name
            if entry.is_dir():
                replace_dir(entry, target)
            else:
                os.replace(entry, target)
    finally:
        import shutil

        shutil.rmtree(tmp, ignore_errors=True)

    status = EXIT_OK
    if args.update_references:
        manifest = references.update_references(
            [(r.stem, exr_layers(r.gl, r.physical), attrs[r.stem]) for r in runs], REFERENCE_DIR
        )
        console.print(f"Updated {len(runs)} reference(s): {manifest}")
    if args.compare_references:
        failures = []
        for r in runs:
            check = references.compare_with_reference(
                r.stem,
                exr_layers(r.gl, r.physical),
                REFERENCE_DIR,
                r.result["scene_hash"],
                spp,
                allowance=r.allowance,
            )
            failures += check.failures()
        for line in failures:
            console.print(f"[red]differs from reference[/red] {line}")
        if failures:
            status = EXIT_FAILED
        else:
            console.print(f"All {len(runs)} scene(s) match their references.")
    if any(not r.result["equivalence"]["passed"] for r in runs):
        status = EXIT_FAILED

    _summary(console, runs, time.perf_counter() - start)
    if args.json:
        print(dumps(results))
    if index is not None:
        console.print(f"Report: {(out / index.name).resolve()}")
    return status


def _write_report(results: dict, images: dict, tmp: Path, out: Path) -> Path | None:
    import json

    from bench.report import write_report

    perf_path = out / "perf.json"
    perf = json.loads(perf_path.read_text()) if perf_path.is_file() else None
    if perf is not None and (out / "perf.svg").is_file():
        import shutil

        shutil.copy(out / "perf.svg", tmp / "perf.svg")
    return write_report(results, images, tmp, perf=perf)


def _summary(console, runs, seconds: float) -> None:
    from rich.table import Table

    table = Table(title=f"GL vs path traced, total term ({seconds:.1f} s)")
    for col in ("scene", "equiv.", "bias %", "RMSE", "ΔE00", "FLIP", "verdict", "s"):
        table.add_column(col, no_wrap=col in ("scene", "verdict"))
    for r in runs:
        res = r.result
        m = (res["metrics"] or {}).get("total")

        def fmt(key, digits=3, m=m):
            if not m or m[key]["value"] is None:
                return "n/a"
            return f"{m[key]['value']:.{digits}f}±{m[key]['stderr']:.{digits}f}"

        table.add_row(
            r.stem,
            "ok" if res["equivalence"]["passed"] else "FAILED",
            fmt("bias_percent", 1),
            fmt("rmse"),
            fmt("ciede2000_mean", 2),
            fmt("flip_mean"),
            m["significance"]["verdict"] if m else "withheld",
            f"{res['seconds']:.1f}",
        )
    console.print(table)


if __name__ == "__main__":
    sys.exit(main())
