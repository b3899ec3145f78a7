"""``run-bench``: the testbench's command line.

Exit status: 0 on success, 2 for bad input (a malformed scene, a bad option,
a missing or corrupt file), each reported as one line naming the file and key.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
from pathlib import Path

DEFAULT_SCENES = Path("scenes")
EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def _resolution(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"(\d+)[xX](\d+)", text)
    if not m:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 256x256, got {text!r}")
    return int(m.group(1)), int(m.group(2))


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="run-bench",
        description=(
            "Render scenes with the OpenGL fixed-function lighting model (a Dr.Jit kernel) and write "
            "per-term EXR layers and PNG images, one folder per scene."
        ),
    )
    p.add_argument(
        "scenes",
        nargs="*",
        help="scene files, or names of scenes in ./scenes (default: every scene in ./scenes)",
    )
    p.add_argument("--out", type=Path, default=Path("reports"), help="output folder (default: reports)")
    p.add_argument("--resolution", type=_resolution, metavar="WxH", help="override every scene's resolution")
    p.add_argument("--shading", choices=("vertex", "fragment"), help="override per-vertex / per-fragment lighting")
    p.add_argument("--specular", choices=("blinn", "phong"), help="override Blinn-Phong (GL) / reflect-Phong")
    p.add_argument("--shadows", action="store_true", help="trace shadow rays on the GL side (GL itself has none)")
    p.add_argument(
        "--variant",
        choices=("llvm_ad_rgb", "cuda_ad_rgb"),
        help="Dr.Jit/Mitsuba variant (default: $BENCH_VARIANT or llvm_ad_rgb)",
    )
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
    args = build_parser().parse_args(argv)
    if args.variant:
        os.environ["BENCH_VARIANT"] = args.variant
    try:
        import bench
        from bench.exr import ExrError
        from bench.render import render_gl, with_overrides
        from bench.scene import SceneError, load_scene
    except ImportError as err:
        print(f"run-bench: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    from rich.console import Console
    from rich.progress import Progress
    from rich.table import Table

    console = Console(stderr=True, quiet=args.quiet)
    try:
        paths = resolve_scenes(args.scenes)
        scenes = [
            with_overrides(load_scene(p), resolution=args.resolution, shading=args.shading, specular=args.specular)
            for p in paths
        ]
    except (SceneError, FileNotFoundError) as err:
        print(f"run-bench: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT

    rows = []
    try:
        with Progress(console=console, transient=True) as progress:
            task = progress.add_task("GL renders", total=len(scenes))
            for path, scene in zip(paths, scenes):
                progress.update(task, description=f"GL: {path.stem}")
                start = time.perf_counter()
                images = render_gl(scene, args.out / path.stem, shadows=args.shadows)
                rows.append((path.stem, scene, time.perf_counter() - start, images))
                progress.advance(task)
    except (SceneError, ExrError, OSError) as err:
        print(f"run-bench: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT

    table = Table(title=f"GL renders ({bench.variant()})")
    for col in ("scene", "resolution", "lights", "shading", "mean total", "seconds"):
        table.add_column(col)
    for stem, scene, seconds, images in rows:
        w, h = scene.camera.resolution
        table.add_row(
            stem,
            f"{w}x{h}",
            str(len(scene.lights)),
            scene.light_model.shading,
            f"{images['total'].mean():.4f}",
            f"{seconds:.2f}",
        )
    console.print(table)
    console.print(f"Wrote {len(rows)} scene folder(s) under {args.out}/")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
