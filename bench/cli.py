"""``run-bench``: the testbench's command line. It parses, calls ``bench.run.scene`` and maps errors to exit codes.

Exit status: 0 success; 1 a check failed (a render differs significantly from
its reference, or the equivalence self-check failed); 2 bad input (a
malformed scene, a bad option, a missing or corrupt file), reported as one
line naming the file and key (a scene without a reference under
``--compare-references`` too, unless ``--allow-unreferenced`` and another has
one); 130 and 143 interrupted by SIGINT and SIGTERM.  The summary and the
report's path go to standard output (standard error with ``--json``), the
progress to standard error (``bench.run.console``).

Under ``--out`` run-bench replaces only what it wrote there before (its
folders carry a ``.run-bench`` marker, its top-level files are listed in
``run-bench.json``); anything else in the way of an output is refused with
exit 2 before rendering starts.  One run at a time holds the folder (a lock
on ``--out/.run-bench.lock``): another exits 2 at once, or waits with
``--wait``.  An interrupt removes the run's temporary files and leaves
``--out`` as it was, or, once the outputs are moving into place, with all of
them in (``bench.io.outdir``).  ``run-bench perf`` runs the benchmarks
(``bench.tools.perf``).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import textwrap
import time
from pathlib import Path

from bench.base.messages import one_line
from bench.run import command

REFERENCE_DIR = Path("reference")
REFERENCE_SPP = 512
DEFAULT_SPP, DEFAULT_TARGET_ERROR, DEFAULT_MAX_SPP = (
    command.DEFAULT_SPP,
    command.DEFAULT_TARGET_ERROR,
    command.DEFAULT_MAX_SPP,
)
EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = command.EXIT_OK, command.EXIT_FAILED, command.EXIT_BAD_INPUT
PROG = "run-bench"
# Each subcommand: its module (whose main takes the arguments after the name), its usage and what it does.
SUBCOMMANDS = {
    "perf": ("bench.tools.perf", "", "benchmarks of the kernel and renders"),
    "shader": ("bench.tools.shader", "FRAG | --program P", "check a GLSL fragment shader or your own program"),
    "compare-image": ("bench.tools.compare_image", "IMAGE --scene S", "check another renderer's image"),
    "sweep": ("bench.tools.sweep", "GRID", "a parameter sweep and its atlas"),
    "fit": ("bench.tools.fit", "SCENE", "fit GL's settings to physical light"),
    "import": ("bench.tools.importer", "MODEL", "an OBJ + MTL or glTF model as a scene file"),
    "export": ("bench.tools.export", "SCENE --out F.glb", "a scene as glTF, its lights ported to glTF's law"),
    "lab": ("bench.tools.lab", "[SCENE]", "change lights and materials in the browser, live"),
    "laws": ("bench.tools.laws", "[--range R]", "the light laws side by side: laws.json and their page"),
}


def _description() -> str:
    about = ("Compare OpenGL's fixed-function lighting (a Dr.Jit kernel) with Mitsuba 3 path-traced light, term by "
             "term. With no arguments: every scene in ./scenes, report in reports/index.html.")  # fmt: skip
    usage = {name: f"{PROG} {name} {args}".rstrip() for name, (_, args, _) in SUBCOMMANDS.items()}
    width = max(map(len, usage.values()))
    lines = [f"  {usage[name]:{width}}  {what}" for name, (_, _, what) in SUBCOMMANDS.items()]
    return "\n".join([textwrap.fill(about, 79, break_on_hyphens=False), "", "subcommands (each has --help):", *lines])


def build_parser() -> argparse.ArgumentParser:
    p = command.OneLineParser(
        prog=PROG, description=_description(), formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument(
        "scenes",
        nargs="*",
        help="scene files, OBJ models (imported in memory, 'run-bench import') or "
        "names of scenes in ./scenes (default: all of them)",
    )
    command.add_output(p, Path("reports"), "output folder (default: reports)")
    p.add_argument("--resolution", type=command.resolution, metavar="WxH", help="override every scene's resolution")
    p.add_argument(
        "--spp",
        type=command.spp,
        default=None,
        help=f"path-traced samples per pixel, 2 to 65536 (default: {DEFAULT_SPP}, then more until the physical "
        f"total's median relative standard error is {DEFAULT_TARGET_ERROR:g}, at most {DEFAULT_MAX_SPP} spp)",
    )
    p.add_argument(
        "--seed", type=command.seed, default=0, help="random seed of the path tracer, 0 <= seed < 2^31 (default 0)"
    )
    p.add_argument(
        "--target-error",
        type=command.target_error,
        metavar="E",
        help="add samples (from --spp, as many as the error so far predicts) until the physical total's median relative"
        " standard error is <= E,"
        f" in (0, 1) (default {DEFAULT_TARGET_ERROR:g} when --spp is not given); the results give the spp reached",
    )
    p.add_argument(
        "--time-budget",
        type=command.seconds,
        metavar="SECONDS",
        help="with or without --target-error: stop adding samples before a scene's physical side overruns SECONDS",
    )
    command.add_variant(p)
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
        help="compare the renders with reference/ (z-tests for path-traced layers); exit 1 on a significant change, "
        "exit 2 if a scene has no reference",
    )
    p.add_argument(
        "--allow-unreferenced",
        action="store_true",
        help="with --compare-references: run the scenes that have no reference too, uncompared (at least one must "
        "have one)",
    )
    p.add_argument("--json", action="store_true", help="print results.json to stdout (the summary then goes to stderr)")
    return p


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] and argv[0] in SUBCOMMANDS:
        return importlib.import_module(SUBCOMMANDS[argv[0]][0]).main(argv[1:])
    args = build_parser().parse_args(argv)
    return command.run(PROG, lambda: _load_and_run(args), variant=args.variant)


def _load_and_run(args: argparse.Namespace) -> int:
    from bench.scene import with_overrides
    from bench.scene.imported import load_scene_or_model

    paths = command.resolve_scenes(args.scenes)
    scenes = [
        with_overrides(load_scene_or_model(p), resolution=args.resolution, shading=args.shading, specular=args.specular)
        for p in paths
    ]
    precheck(args, paths, scenes)  # what can be refused is refused before anything renders
    if args.check_equivalence:
        return _check_equivalence(args, paths, scenes)
    return _run(args, paths, scenes)


def precheck(args: argparse.Namespace, paths: list[Path], scenes: list) -> None:
    """Refuse before rendering what would fail later: a scene's file name, its references, its meshes, its memory.

    A scene's file name names its output folder, its report page and its
    reference, so it must be a plain folder name (``bench.report.format.slug``
    leaves it as it is).  With --compare-references every reference is
    checked (``check_reference``), and an override that changes what is
    rendered is refused: references are rendered at each scene's own
    resolution and settings.  Every scene is tessellated once (mesh files
    read, world-space ranges checked) and its memory estimated
    (``bench.run.resources``).
    """
    from bench.base.messages import shown, shown_path
    from bench.io import references
    from bench.report.format import slug
    from bench.run import resources
    from bench.scene import SceneError, scene_hash
    from bench.scene.imported import load_scene_or_model as load_scene
    from bench.scene.mitsuba import scene_meshes

    for path in paths:
        if slug(path.stem, set()) != path.stem:
            raise SceneError(
                f"{shown_path(path)}: the file name {shown(path.stem)} names the scene's output folder, report page "
                f"and reference: use letters, digits, '.', '_' and '-' only, not at either end "
                f"(e.g. {slug(path.stem, set())}.toml)"
            )
    if args.allow_unreferenced and not args.compare_references:
        raise references.ReferencesError("--allow-unreferenced: only with --compare-references")
    adaptive = "--target-error" if args.target_error is not None else "--time-budget" if args.time_budget else None
    if adaptive and (args.update_references or args.compare_references):
        raise references.ReferencesError(
            f"{adaptive}: references are rendered and compared at a fixed spp; drop {adaptive} (or use --spp)"
        )
    if args.update_references and args.resolution is not None:
        raise references.ReferencesError(
            f"--resolution: references are rendered at each scene's own resolution; drop --resolution to update "
            f"{REFERENCE_DIR}/"
        )
    if args.compare_references:
        for path, scene in zip(paths, scenes):
            own = load_scene(path)
            for option, differs in (("--resolution", own.camera.resolution != scene.camera.resolution),
                                    ("--shading", own.light_model.shading != scene.light_model.shading),
                                    ("--specular", own.light_model.specular != scene.light_model.specular),
                                    ("--spot", args.spot != "gl")):  # fmt: skip
                if differs:
                    raise references.ReferencesError(
                        f"{option}: the references in {REFERENCE_DIR}/ are rendered with each scene's own resolution "
                        f"and light model and GL's spot profile; drop {option} to compare with them"
                    )
            if path.stem in referenced_stems():  # the others are refused below, or run uncompared if allowed
                references.check_reference(REFERENCE_DIR, path.stem, scene_hash(scene), scene.camera.resolution)
        check_referenced(paths, args.allow_unreferenced)
    spp, _, _ = sampling(args)
    for path, scene in zip(paths, scenes):
        triangles = sum(len(mesh.faces) for mesh in scene_meshes(scene))
        resources.check_memory(shown_path(path), scene.camera.resolution, spp, triangles)


def check_referenced(paths: list[Path], allowed: bool) -> None:
    """A reference comparison that cannot pass by omission: every scene asked for has a reference, or (``allowed``,
    --allow-unreferenced) at least one does; else ReferencesError naming the first scene without one and how to
    make its reference."""
    from bench.base.messages import shown, shown_path
    from bench.io import references

    missing = [p for p in paths if p.stem not in referenced_stems()]
    if not missing or (allowed and len(missing) < len(paths)):
        return
    path, more = missing[0], len(missing) - 1
    others = f" (and {more} more scene(s) without one)" if more else ""
    instead = "" if allowed else "; or compare the others with --allow-unreferenced"
    raise references.ReferencesError(
        f"{shown_path(path)}: --compare-references: the scene {shown(path.stem)} has no reference in "
        f"{REFERENCE_DIR}/manifest.json{others}; make it with: run-bench {shown_path(path)} --update-references"
        + (instead if len(missing) < len(paths) else "")
    )


def referenced_stems() -> set[str]:
    """The scenes ``reference/manifest.json`` has references for (ReferencesError when the manifest is unusable)."""
    from bench.io import references

    return set(references.read_manifest(REFERENCE_DIR)["references"])


def sampling(args: argparse.Namespace) -> tuple[int, float | None, int]:
    """(spp, target error, most spp) of a run: fixed for references and wherever --spp, --target-error or
    --time-budget is given; otherwise ``DEFAULT_SPP`` up to ``DEFAULT_TARGET_ERROR`` or ``DEFAULT_MAX_SPP``."""
    from bench.base.limits import MAX_SPP

    if args.update_references:
        return args.spp or REFERENCE_SPP, None, MAX_SPP
    return command.samples(args.spp, args.target_error, args.time_budget, fixed=args.compare_references)


def _check_equivalence(args: argparse.Namespace, paths: list[Path], scenes: list) -> int:
    from bench.analysis.equivalence import check_equivalence
    from bench.run import console

    out = console.console(args.quiet)
    checked = []
    with out.status("checking") as status:
        for path, scene in zip(paths, scenes):
            status.update(f"checking {path.stem}")
            checked.append((path.stem, check_equivalence(scene, seed=args.seed)))
    console.output(args.quiet).print(console.equivalence_table(checked))
    for path, (_, result) in zip(paths, checked):
        if not result.checks:  # nothing seen, nothing to check
            _warn_no_surface(out, path)
    return EXIT_OK if all(result.passed for _, result in checked) else EXIT_FAILED


def _warn_no_surface(out, path: Path) -> None:
    """The one warning line of a scene whose camera sees no surface (the run goes on; not with --quiet)."""
    from bench.run.scene import NO_SURFACE

    out.print(f"run-bench: warning: {one_line(path)}: camera: {NO_SURFACE}", markup=False, highlight=False,
              soft_wrap=True)  # fmt: skip


def _run(args: argparse.Namespace, paths: list[Path], scenes: list) -> int:
    """The run; with ``--update-references`` under the lock on ``reference/`` as well, from before rendering to the
    last reference written, so that two updates never run at once (another exits 2 naming it, or waits)."""
    if not args.update_references:
        return _run_scenes(args, paths, scenes)
    from bench.run import console

    with command.locked(REFERENCE_DIR, args.wait, console.console(args.quiet).print):
        return _run_scenes(args, paths, scenes)


def _run_scenes(args: argparse.Namespace, paths: list[Path], scenes: list) -> int:
    import bench
    from bench.physical import PhysicalOptions
    from bench.results.document import build_results, dumps
    from bench.run import console, outputs, resources
    from bench.run import scene as pipeline

    out = console.console(args.quiet)
    spp, target_error, max_spp = sampling(args)
    options = PhysicalOptions(spot=args.spot)

    with command.locked(args.out, args.wait, out.print):  # from before rendering to the last rename
        outputs.check_outputs([p.stem for p in paths], args.out, files=paths)  # now, not after a long render
        start = time.perf_counter()
        runs = []
        with console.scene_progress(out, len(scenes)) as step:
            for path, scene in zip(paths, scenes):
                width, height = scene.camera.resolution
                resources.map_large_blocks(width * height)  # how freed arrays leave the process, for its size
                runs.append(pipeline.run_scene(scene, path.stem, spp=spp, seed=args.seed, options=options,
                                               progress=lambda what, stem=path.stem: step(stem, what),
                                               allowance=args.compare_references, target_error=target_error,
                                               time_budget=args.time_budget, max_spp=max_spp))  # fmt: skip
                step(path.stem, "done")
        settings = {"spp": spp, "seed": args.seed, "resolution": args.resolution, "shading": args.shading,
                    "specular": args.specular, "spot": args.spot, "variant": bench.variant(),
                    "target_error": target_error, "time_budget": args.time_budget}  # fmt: skip
        results = build_results([r.result for r in runs], settings)
        index = outputs.write_outputs(runs, results, args.out)

    status = EXIT_OK
    shown = console.output(args.quiet, stderr=args.json)  # the results: stdout, unless --json's document has it
    if args.update_references:
        manifest = outputs.update_references(runs, results, REFERENCE_DIR)
        console.say(shown, f"Updated {len(runs)} reference(s): {manifest}")
    if args.compare_references:
        referenced = [r for r in runs if r.stem in referenced_stems()]
        if unreferenced := [r.stem for r in runs if r.stem not in referenced_stems()]:  # --allow-unreferenced
            console.say(shown, f"Not referenced (no entry in {REFERENCE_DIR}/manifest.json), so not compared: "
                        f"{', '.join(unreferenced)}")  # fmt: skip
        failures = outputs.compare_references(referenced, spp, REFERENCE_DIR)
        for line in failures:
            console.say(shown, f"differs from reference {line}")
        differing = len({line.split(":", 1)[0] for line in failures})
        compared = f"Compared {len(referenced)} of {len(runs)} scene(s) with their references"
        if failures:
            status = EXIT_FAILED
            console.say(shown, f"{compared}: {differing} differ significantly.")
        else:
            console.say(shown, f"{compared}: all {len(referenced)} match.")
    if not all(r.result.equivalence.passed for r in runs):
        status = EXIT_FAILED
    for path, r in zip(paths, runs):
        if r.result.withheld == pipeline.NO_SURFACE:  # not an error: the run completes, with nothing to compare
            _warn_no_surface(out, path)

    shown.print(console.summary([r.result for r in runs], time.perf_counter() - start, shown.width))
    if args.json:
        print(dumps(results))
    console.say(shown, f"Report: {index.resolve()}")
    return status


def process_main() -> int:
    """``main()`` as the whole life of a ``run-bench`` process (the console script, ``python -m bench.cli``).

    Before the interpreter exits, every object left is frozen (``gc.freeze``):
    its last collections then walk none of a run's ~10^5 objects, which cost
    0.3 s at every exit (``run-bench perf``'s fixed costs), and the memory is
    the operating system's to take back.  Exit handlers and the streams'
    flushes still run; ``main`` itself, called in a longer-lived process,
    leaves the collector alone.
    """
    import gc

    status = main()
    gc.freeze()
    return status


if __name__ == "__main__":
    sys.exit(process_main())
