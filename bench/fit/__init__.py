"""``run-bench fit SCENE``: the GL settings that best imitate physical light, fitted through the kernel by AD.

The chosen GL parameters of a scene (``--params``; by default what makes
sense for its lights, ``bench.fit.parameters``) are fitted to its path-traced
render of one term by least squares on the kernel's own derivatives
(``bench.fit.objective``, ``bench.fit.solve``).  Under ``--out`` (default
``reports/fit/<scene>``): ``fit.json`` (the values before and after, the
losses, iterations, time), ``fitted.toml`` (the fitted scene, which
``run-bench`` loads), ``gl-calls.c`` (the GL 2.1 calls that set the values)
and ``index.html`` (the loss curve, the images and error maps before and
after, the share of the error left).

Exit status: 0 done (also when the fit stops before converging: fit.json
says so); 2 bad input (scene, option, parameter key, ``--out`` in use); 130
and 143 interrupted.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import sys
from pathlib import Path

from bench.options import OneLineParser, bad_input, integer, resolution

PROG = "run-bench fit"
DEFAULT_SCENES = Path("scenes")
EXIT_OK, EXIT_BAD_INPUT = 0, 2
OUTPUTS = ("fit.json", "fitted.toml", "gl-calls.c", "index.html")


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog=PROG,
        description=(
            "Fit a scene's GL parameters to its path-traced render through the GL kernel's automatic "
            "differentiation: which GL settings would have come closest, and how close."
        ),
    )
    p.add_argument("scene", help="a scene file, or the name of a scene in ./scenes")
    p.add_argument(
        "--params",
        metavar="KEYS",
        help="comma-separated scene keys to fit, e.g. 'lights[0].quadratic_attenuation,lights[*].diffuse,"
        "shapes[0].material.shininess,light_model.ambient'; a colour is one scale, KEY.rgb its three channels "
        "(default: what makes sense for the scene's lights; the output says what and why)",
    )
    p.add_argument("--term", choices=("total", "diffuse", "specular", "ambient"), default="total",
                   help="the term fitted (default: total, as GL outputs it)")  # fmt: skip
    p.add_argument("--out", type=Path, help="output folder (default: reports/fit/<scene>)")
    p.add_argument("--resolution", type=resolution, metavar="WxH", help="override the scene's resolution")
    p.add_argument("--spp", type=integer, default=64, help="path-traced samples per pixel (default 64)")
    p.add_argument("--seed", type=integer, default=0, help="random seed of the path tracer (default 0)")
    p.add_argument("--spot", choices=("gl", "mitsuba"), default="gl", help="physical spot profile (default gl)")
    p.add_argument("--wait", action="store_true", help="if another run-bench is writing to --out, wait for it")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return p


def main(argv: list[str] | None = None) -> int:
    """Fit one scene; the exit status of the module docstring."""
    args = build_parser().parse_args(argv)

    fail = functools.partial(bad_input, PROG)

    try:
        import bench  # noqa: F401  (selects the Dr.Jit variant)
    except ImportError as err:
        return fail(err)
    from bench.files import Interrupted, interrupts_raise
    from bench.fit.parameters import parse_parameters
    from bench.limits import check_seed, check_spp
    from bench.scene import SceneError, load_scene, with_overrides
    from bench.scene.loader import resolve_scenes

    try:
        check_spp(args.spp)
    except ValueError as err:
        return fail(f"--spp: {err}")
    try:
        check_seed(args.seed)
    except ValueError as err:
        return fail(f"--seed: {err}")
    try:
        (path,) = resolve_scenes([args.scene], DEFAULT_SCENES)
        scene = with_overrides(load_scene(path), resolution=args.resolution)
    except (SceneError, OSError) as err:
        return fail(err)
    try:
        parameters = parse_parameters(scene, args.params) if args.params is not None else None
    except SceneError as err:
        return fail(f"{path}: {err}")
    out = args.out or Path("reports") / "fit" / path.stem
    try:
        with interrupts_raise():
            return _run(args, path, scene, parameters, out)
    except Interrupted as err:
        print(f"{PROG}: {err}; temporary files removed", file=sys.stderr)
        return err.exit_code
    except (SceneError, OSError, ValueError) as err:
        return fail(err)


def _run(args: argparse.Namespace, path: Path, scene, parameters, out: Path) -> int:
    from bench.files import write_text
    from bench.fit.outputs import gl_calls, scene_toml
    from bench.fit.page import page_html
    from bench.fit.run import fit_scene
    from bench.io import outdir
    from bench.physical import PhysicalOptions

    def say(text: str) -> None:
        if not args.quiet:
            print(text, flush=True)

    def waiting(pid: int | None) -> None:
        say(f"Waiting for the run-bench{f' (pid {pid})' if pid else ''} writing to {out} to finish")

    from bench.fit.parameters import default_parameters

    shown = parameters if parameters is not None else default_parameters(scene, args.spot)
    say(f"{path.stem}: fitting {len(shown)} parameter(s) to the path-traced {args.term}"
        + ("" if parameters is not None else " (the defaults for its lights)") + ":")  # fmt: skip
    for p in shown:
        say(f"  {p.name:40s} {p.reason}")
    with outdir.lock_outputs(out, wait=args.wait, on_wait=waiting):
        outdir.check_replaceable(out, OUTPUTS)  # before rendering, not after
        result = fit_scene(scene, path.stem, term=args.term, parameters=parameters, spp=args.spp, seed=args.seed,
                           options=PhysicalOptions(spot=args.spot),
                           progress=lambda what: say(f"{path.stem}: {what}"))  # fmt: skip
        fitted = dataclasses.replace(result.fit.scene, name=f"{scene.name[:150]} (GL fitted to the path-traced "
                                     f"{args.term})")  # fmt: skip
        calls = gl_calls(fitted, result.fit, args.term)
        toml = scene_toml(fitted, out / "fitted.toml")
        with outdir.staging(out) as stage:
            write_text(stage.path / "fit.json", json.dumps(result.document(), indent=1) + "\n")
            write_text(stage.path / "fitted.toml", toml)
            write_text(stage.path / "gl-calls.c", calls)
            write_text(stage.path / "index.html", page_html(result, calls))
            stage.commit(list(OUTPUTS))
    doc = result.document()
    for name, entry in doc["parameters"].items():
        if not entry["moves_image"]:
            say(f"{path.stem}: {name}: GL's image does not depend on it here; it was left as it was")
    loss = doc["loss"]
    say(
        f"{path.stem}: loss {loss['initial']:.4g} as configured, {loss['calibrated']:.4g} calibrated, "
        f"{loss['final']:.4g} fitted ({doc['iterations']} iterations, {doc['seconds']:.1f} s, "
        f"{'converged' if doc['converged'] else 'NOT converged'}); report: {(out / 'index.html').resolve()}"
    )
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
