"""``run-bench``: the testbench's command line. It parses, calls ``bench.pipeline`` and maps errors to exit codes.

Exit status: 0 success; 1 a check failed (a render differs significantly from
its reference, or the equivalence self-check failed); 2 bad input (a
malformed scene, a bad option, a missing or corrupt file), reported as one
line naming the file and key.  ``run-bench perf`` runs the benchmarks
(``bench.perf``).
"""

from __future__ import annotations

import argparse
import re
import sys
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
            bench.use_variant(args.variant)  # before anything renders (plugins register per variant)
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


def _check_equivalence(args: argparse.Namespace, paths: list[Path], scenes: list) -> int:
    from bench import console
    from bench.equivalence import check_equivalence

    out = console.console(args.quiet)
    checked = []
    with out.status("checking") as status:
        for path, scene in zip(paths, scenes):
            status.update(f"checking {path.stem}")
            checked.append((path.stem, check_equivalence(scene, seed=args.seed)))
    out.print(console.equivalence_table(checked))
    return EXIT_OK if all(result.passed for _, result in checked) else EXIT_FAILED


def _run(args: argparse.Namespace, paths: list[Path], scenes: list) -> int:
    import bench
    from bench import console, pipeline
    from bench.physical import PhysicalOptions
    from bench.results import build_results, dumps

    out = console.console(args.quiet)
    spp = args.spp or (REFERENCE_SPP if args.update_references else 64)
    options = PhysicalOptions(spot=args.spot)
    start = time.perf_counter()
    runs = []
    with console.scene_progress(out, len(scenes)) as step:
        for path, scene in zip(paths, scenes):
            runs.append(pipeline.run_scene(scene, path.stem, spp=spp, seed=args.seed, options=options,
                                           progress=lambda what, stem=path.stem: step(stem, what),
                                           allowance=args.compare_references))  # fmt: skip
            step(path.stem, "done")
    settings = {"spp": spp, "seed": args.seed, "resolution": args.resolution, "shading": args.shading,
                "specular": args.specular, "spot": args.spot, "variant": bench.variant()}  # fmt: skip
    results = build_results([r.result for r in runs], settings)
    index = pipeline.write_outputs(runs, results, args.out)

    status = EXIT_OK
    if args.update_references:
        manifest = pipeline.update_references(runs, results, REFERENCE_DIR)
        out.print(f"Updated {len(runs)} reference(s): {manifest}")
    if args.compare_references:
        failures = pipeline.compare_references(runs, spp, REFERENCE_DIR)
        for line in failures:
            out.print(f"[red]differs from reference[/red] {line}")
        if failures:
            status = EXIT_FAILED
        else:
            out.print(f"All {len(runs)} scene(s) match their references.")
    if not all(r.result.equivalence.passed for r in runs):
        status = EXIT_FAILED

    out.print(console.summary_table([r.result for r in runs], time.perf_counter() - start))
    if args.json:
        print(dumps(results))
    out.print(f"Report: {index.resolve()}")
    return status


if __name__ == "__main__":
    sys.exit(main())
