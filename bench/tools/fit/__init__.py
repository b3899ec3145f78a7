"""``run-bench fit SCENE``: the GL settings that best imitate physical light, fitted through the kernel by AD.

The chosen GL parameters of a scene (``--params``; by default what makes
sense for its lights, ``bench.analysis.fitting.parameters``) are fitted to its path-traced
render of one term by least squares on the kernel's own derivatives
(``bench.analysis.fitting.objective``, ``bench.analysis.fitting.solve``).  Under ``--out`` (default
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
import json
import sys
from pathlib import Path

from bench.run import command

PROG = "run-bench fit"
EXIT_OK, EXIT_BAD_INPUT = command.EXIT_OK, command.EXIT_BAD_INPUT
OUTPUTS = ("fit.json", "fitted.toml", "gl-calls.c", "index.html")


def build_parser() -> argparse.ArgumentParser:
    p = command.tool_parser(PROG, __doc__)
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
    command.add_output(p, None, "output folder (default: reports/fit/<scene>)")
    p.add_argument("--resolution", type=command.resolution, metavar="WxH", help="override the scene's resolution")
    p.add_argument("--spp", type=command.spp, default=64, help="path-traced samples per pixel, 2 to 65536 (default 64)")
    p.add_argument("--seed", type=command.seed, default=0, help="random seed of the path tracer, 0 <= seed < 2^31 "
                   "(default 0)")  # fmt: skip
    p.add_argument("--spot", choices=("gl", "mitsuba"), default="gl", help="physical spot profile (default gl)")
    return p


def main(argv: list[str] | None = None) -> int:
    """Fit one scene; the exit status of the module docstring."""
    args = build_parser().parse_args(argv)
    # ValueError: nothing to fit, or a physical render too dark to fit to (bench.tools.fit.run, .objective).
    return command.run(PROG, lambda: _loaded(args), bad=(ValueError,))


def _loaded(args: argparse.Namespace) -> int:
    from bench.analysis.fitting.parameters import parse_parameters_and_skips
    from bench.scene import SceneError, load_scene, with_overrides

    (path,) = command.resolve_scenes([args.scene])
    scene = with_overrides(load_scene(path), resolution=args.resolution)
    parameters, skipped = None, []
    try:
        if args.params is not None:
            parameters, skipped = parse_parameters_and_skips(scene, args.params)
    except SceneError as err:  # --params names keys of this scene: say which scene
        raise SceneError(f"{path}: {err}") from None
    say = command.sayer(args.quiet)
    for line in skipped:
        say(f"{path.stem}: {line}")
    return _run(args, path, scene, parameters, args.out or Path("reports") / "fit" / path.stem)


def _run(args: argparse.Namespace, path: Path, scene, parameters, out: Path) -> int:
    from bench.analysis.fitting.parameters import default_parameters
    from bench.base.files import write_text
    from bench.io import outdir
    from bench.physical import PhysicalOptions
    from bench.scene.writer import scene_toml
    from bench.tools.fit.outputs import gl_calls
    from bench.tools.fit.page import above_calibrated, page_html
    from bench.tools.fit.run import fit_scene

    say = command.sayer(args.quiet)
    shown = parameters if parameters is not None else default_parameters(scene, args.spot)
    say(f"{path.stem}: fitting {len(shown)} parameter(s) to the path-traced {args.term}"
        + ("" if parameters is not None else " (the defaults for its lights)") + ":")  # fmt: skip
    for p in shown:
        say(f"  {p.name:40s} {p.reason}")
    tell = command.teller(args.quiet)  # progress on stderr, the results above and below on stdout
    with command.locked(out, args.wait, tell, OUTPUTS):  # the names are checked before rendering, not after
        result = fit_scene(scene, path.stem, term=args.term, parameters=parameters, spp=args.spp, seed=args.seed,
                           options=PhysicalOptions(spot=args.spot),
                           progress=lambda what: tell(f"{path.stem}: {what}"))  # fmt: skip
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
    if why := above_calibrated(doc):
        say(f"{path.stem}: {why}")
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
