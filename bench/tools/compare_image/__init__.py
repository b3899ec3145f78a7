"""``run-bench compare-image IMAGE --scene S``: an image from any renderer against the GL kernel and the path tracer.

The image (EXR, or PNG with ``--transfer srgb|linear``: ``bench.tools.compare_image.load``)
must be rendered with the scene's camera at its resolution.  It is compared
with the kernel's image of the scene (GL's equation with the scene's light
model, ``--shading`` / ``--specular`` override it) on the pixels every
rasteriser draws alike (``bench.tools.compare_image.pixels``) within the tolerance
of ``bench.tools.compare_image.check``, per compared pixel and channel, k the kernel's value:
EXR |image - k| <= 1e-5 + 2e-5 |k| + 1/128 (|dk/dx| + |dk/dy|) (half floats: plus 2^-11 |image| + 2^-25);
PNG: k clamped to [0, 1] within the linear values that round to the stored code (half a code, 0.5/255
for 8 bits, carried through the transfer function), widened by the same float tolerance.  Compared are
the pixels whose eight neighbours see the same shape and no silhouette, crease or mesh boundary within
1/128 pixel.  The image is set beside the path-traced total at
``--spp`` samples per pixel (``compare_term``'s metrics, for information).
``--precision highp|mediump`` holds the image to another implementation's
arithmetic instead of float32's (``bench.opengl.pixel_check.tolerance``) and adds
a bias test (``bench.compare.precision``); a failing image whose difference
looks like arithmetic gets the hint to use the wider precision.
``--law auto`` compares the image with the kernel's image of the scene under
each engine's pair of light laws in turn (``bench.laws.ENGINES``: every
positional light gets the engine's distance law with its own range, and its
decay where it sets one, every spot the engine's cone with its own angles;
``bench.tools.compare_image.check.engine_scene``), prints each engine's share of
compared pixels within the tolerance (at ``--precision``), or why its laws
cannot take the lights' parameters (a range, a decay, an inner angle or GL's
own laws it has no place for: skipped), and names the engine that explains
the image: of those whose check passes, the one whose worst pixel lies
furthest inside its tolerance; else none.  ``--law ENGINE`` checks that
engine's laws alone.  The report's figures are the named engine's (else the
closest one's), ``results.json`` adds ``law``, ``best_law`` (the engine or
null), ``reported_law`` and ``laws`` (per engine its share within, or
``skipped``: the reason).
The report goes under ``--out`` (default ``reports/compare-image``;
``bench.tools.compare_image.page``).

Exit status: 0 the image matches the kernel within the tolerance (with
``--law``: some engine's laws explain it); 1 it does not (the report shows
where); 2 bad input (a missing or unreadable file, a PNG without
``--transfer``, an image whose size is not the scene's, a bad scene or option,
an unknown ``--law`` or one whose laws cannot take the lights', ``--out`` in
use), one line naming the file and the key or option, nothing written; 130 and
143 interrupted by SIGINT and SIGTERM.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bench.laws import ENGINES
from bench.run import command

DEFAULT_OUT = Path("reports") / "compare-image"
PROG = "run-bench compare-image"
EXIT_OK, EXIT_DIFFERS, EXIT_BAD_INPUT = command.EXIT_OK, command.EXIT_FAILED, command.EXIT_BAD_INPUT
DEFAULT_SPP = 64
LAW_CHOICES = ("auto", *ENGINES)


def build_parser() -> argparse.ArgumentParser:
    p = command.tool_parser(PROG, __doc__)
    p.add_argument("image", type=Path, metavar="IMAGE", help="the image: OpenEXR (linear) or PNG (give --transfer)")
    p.add_argument("--scene", required=True, metavar="S", help="the scene file, or the name of a scene in ./scenes")
    p.add_argument(
        "--transfer",
        choices=("srgb", "linear"),
        help="how a PNG's values are encoded (required for PNG): srgb (IEC 61966-2-1) or linear (the "
        "framebuffer's values, e.g. run-bench's own gl.png)",
    )
    p.add_argument("--layer", metavar="NAME", help="the EXR layer to read when the file holds several (e.g. gl.total)")
    p.add_argument("--shading", choices=("vertex", "fragment"), help="override the scene's shading")
    p.add_argument("--specular", choices=("blinn", "phong"), help="override the scene's specular choice")
    p.add_argument(
        "--spp",
        type=command.spp_or_none,
        default=DEFAULT_SPP,
        help=f"path-traced samples per pixel, 2 to 65536; 0: no path tracing (default {DEFAULT_SPP})",
    )
    p.add_argument("--seed", type=command.seed, default=0, help="the path tracer's seed, 0 <= seed < 2^31 (default 0)")
    p.add_argument(
        "--law",
        choices=LAW_CHOICES,
        metavar="auto|ENGINE",
        help="compare with the scene under an engine's light laws instead of its own: auto tries every engine's "
        "distance law and cone in turn and names the one that explains the image; ENGINE, one of "
        f"{', '.join(ENGINES)}: that engine's alone",
    )
    command.add_precision(p)
    command.add_output(p, DEFAULT_OUT, f"report folder (default: {DEFAULT_OUT})")
    return p


def main(argv: list[str] | None = None) -> int:
    """Compare the image; the exit status of the module docstring."""
    args = build_parser().parse_args(argv)
    # ValueError: an image that cannot be read or is not the scene's size (bench.tools.compare_image.load and .check);
    # RuntimeError: a render that failed.
    return command.run(PROG, lambda: _loaded(args), bad=(ValueError, RuntimeError))


def _loaded(args: argparse.Namespace) -> int:
    from bench.scene import load_scene, with_overrides
    from bench.tools.compare_image.check import check_size
    from bench.tools.compare_image.load import read_image

    path = command.resolve_scenes([args.scene])[0]
    scene = with_overrides(load_scene(path), shading=args.shading, specular=args.specular)
    image = read_image(args.image, args.transfer, args.layer)
    check_size(image, scene, path.stem)
    return _run(args, path, scene, image)


def _run(args: argparse.Namespace, path: Path, scene, image) -> int:
    import time

    from bench.io import outdir
    from bench.run.console import pixel_check_line
    from bench.tools.compare_image.check import check_image, law_variants
    from bench.tools.compare_image.page import write_report

    say = command.sayer(args.quiet)
    stem = path.stem
    if outdir.reserved_name(stem):
        raise outdir.OutputError(f"{path}: the scene name {stem!r} is taken by the report's own files")
    names = [stem, "results.json", "index.html"]
    variants = law_variants(scene, args.law) if args.law else None
    if variants is not None and all(variant is None for _, variant, _ in variants):  # before --out is touched
        engine, _, why = variants[0]
        if len(variants) > 1:
            why = f"no engine's laws can take the scene's lights ({engine}: {why})"
        raise ValueError(f"--law {args.law}: {why}")

    with command.locked(args.out, args.wait, command.teller(args.quiet), names):  # checked before rendering
        start = time.perf_counter()
        search = None
        if variants is None:
            check = check_image(scene, stem, image, spp=args.spp, seed=args.seed, precision=args.precision)
        else:
            search, check = _search(args, stem, image, variants, say)
        with outdir.staging(args.out) as stage:
            written = write_report(stage.path, check, search)
            stage.commit(written)
    n = check.numbers()
    seconds = time.perf_counter() - start
    say(pixel_check_line(stem, n, n["compared_pixels"], seconds, "no pixel is clear of edges"))
    hint = check.verdict.hint() if check.verdict is not None else None
    if hint:
        say(f"{stem:20s} {hint}")
    passed = n["passed"] if search is None else search.best is not None
    laws = ""
    if search is not None:
        named = search.best or (search.closest if args.law != "auto" else None)
        laws = f" under {named.engine}'s laws" if named else " under any engine's laws"
    say(
        f"{args.image}: {'matches' if passed else 'differs from'} the kernel on scene {stem}{laws}"
        f"{'' if args.precision == 'float32' else f' at {args.precision}'}; "
        f"report: {(args.out / 'index.html').resolve()}"
    )
    return EXIT_OK if passed else EXIT_DIFFERS


def _search(args: argparse.Namespace, stem: str, image, variants, say):
    """``--law``: every variant checked and its share within printed; (the search, the check reported: the best
    engine's, else the closest one's, with the path tracer where ``--spp`` asks)."""
    from bench.report.format import share
    from bench.tools.compare_image.check import check_image, search_laws

    search = search_laws(variants, stem, image, args.law, args.precision)
    best, closest = search.best, search.closest
    for e in search.engines:
        if e.check is None:
            say(f"  {e.engine:18s} skipped: {e.skipped}")
        else:
            verdict = "explains the image" if e is best else "passes" if e.passed else "differs"
            say(f"  {e.engine:18s} within {share(e.numbers['within_tolerance'], 8)}  {verdict}")
    if best is not None:
        say(f"{stem:20s} {best.engine} explains the image")
    elif args.law != "auto":
        say(f"{stem:20s} {args.law}'s laws do not explain the image")
    else:
        near = f" (closest: {closest.engine}, {share(closest.within)} within)" if closest else ""
        say(f"{stem:20s} none explains the image{near}")
    check = closest.check  # not None: _run refused a search where every engine is skipped
    if args.spp:
        check = check_image(check.scene, stem, image, spp=args.spp, seed=args.seed, precision=args.precision)
    return search, check


if __name__ == "__main__":
    sys.exit(main())
