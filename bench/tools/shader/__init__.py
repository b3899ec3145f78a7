"""``run-bench shader FRAG [SCENES...]``: a user's GLSL 1.20 fragment shader under Mesa against GL's equation.

Each scene is rendered by Mesa through the testbench's vertex shader and FRAG
(``bench.opengl.mesa_render``), compared with the kernel's per-fragment image of the
same scene on interior pixels (``bench.tools.shader.check``), and reported under
``--out`` (default ``reports/shader``; ``bench.tools.shader.page``).  The contract the
shader is written against is in the README ("Checking your own shader").

Exit status: 0 every scene matches within the tolerance; 1 a scene differs
(the report shows where); 2 the shader does not compile or link (one line, the
compiler's first message), a file is missing, a scene or option is bad, or
``--out`` is in use; 130 and 143 interrupted by SIGINT and SIGTERM.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bench.run import command

DEFAULT_OUT = Path("reports") / "shader"
PROG = "run-bench shader"
EXIT_OK, EXIT_DIFFERS, EXIT_BAD_INPUT = command.EXIT_OK, command.EXIT_FAILED, command.EXIT_BAD_INPUT
PHYSICAL_SPP = 16  # enough for a bias to a per cent or so in a fraction of a second per scene
MAX_SOURCE_BYTES = 1 << 20  # a fragment shader is text; anything larger is a wrong file


def build_parser() -> argparse.ArgumentParser:
    p = command.tool_parser(PROG, __doc__)
    p.add_argument("fragment", type=Path, metavar="FRAG", nargs="?",
                   help="the fragment shader (GLSL 1.20 source), to the contract; not with --program")  # fmt: skip
    p.add_argument("scenes", nargs="*", help="scene files, or names of scenes in ./scenes (default: all of them)")
    p.add_argument("--program", type=Path, metavar="PROGRAM.toml",
                   help="your own vertex and fragment shader and their bindings file (the README's 'Your own "
                   "program'); FRAG is then not given")  # fmt: skip
    command.add_output(p, DEFAULT_OUT, f"report folder (default: {DEFAULT_OUT})")
    command.add_precision(p)
    p.add_argument("--resolution", type=command.resolution, metavar="WxH", help="override every scene's resolution")
    p.add_argument("--specular", choices=("blinn", "phong"), help="override the scenes' specular choice")
    p.add_argument(
        "--spp",
        type=command.spp_or_none,
        default=PHYSICAL_SPP,
        help=f"path-trace each scene at SPP samples per pixel, 2 to 65536, to set beside it; 0: do not (default: "
        f"{PHYSICAL_SPP})",
    )
    # --physical is kept for the scripts that use it; a separate action, so that its errors name the option typed.
    p.add_argument("--physical", type=command.spp_or_none, dest="spp", metavar="SPP", help="the same as --spp")
    return p


def read_source(path: Path) -> str:
    """The shader's text; FileNotFoundError / BadInput naming the file."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such fragment shader file")
    data = path.read_bytes()
    if len(data) > MAX_SOURCE_BYTES:
        raise command.BadInput(
            f"{path}: {len(data)} bytes; a fragment shader is at most {MAX_SOURCE_BYTES} bytes of text"
        )
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise command.BadInput(f"{path}: not UTF-8 text ({err.reason} at byte {err.start})") from None


def main(argv: list[str] | None = None) -> int:
    """Check the shader on the scenes; the exit status of the module docstring."""
    args = build_parser().parse_args(argv)
    # RuntimeError: no OSMesa, or OpenGL failed (bench.opengl.mesa); ValueError: a render that cannot be compared.
    return command.run(PROG, lambda: _checked(args), bad=(RuntimeError, ValueError))


def _checked(args: argparse.Namespace) -> int:
    from bench.opengl.contract import ShaderError
    from bench.opengl.mesa_render import check_program
    from bench.scene import load_scene, with_overrides
    from bench.tools.shader.check import check_light_counts

    if args.program is not None:
        return _checked_program(args)
    if args.fragment is None:
        raise command.BadInput("FRAG: give a fragment shader, or your own program with --program PROGRAM.toml")
    try:
        source = read_source(args.fragment)
        paths = command.resolve_scenes(args.scenes)
        scenes = [with_overrides(load_scene(p), resolution=args.resolution, specular=args.specular) for p in paths]
        check_light_counts(paths, scenes)
        check_program(source)  # before anything renders: a shader that does not compile is one line, at once
        return _run(args, paths, scenes, source, str(args.fragment), source)
    except ShaderError as err:  # the compiler's message, with the file it is about
        raise command.BadInput(f"{args.fragment}: {err}") from None


def _checked_program(args: argparse.Namespace) -> int:
    """``--program``: every positional argument names a scene; the bindings resolved on each before rendering."""
    from bench.opengl.program import load_program
    from bench.opengl.program_render import check_program
    from bench.scene import load_scene, with_overrides
    from bench.tools.shader.check import check_light_counts, program_listing

    program = load_program(args.program)
    names = [str(args.fragment), *args.scenes] if args.fragment is not None else args.scenes
    paths = command.resolve_scenes(names)
    scenes = [with_overrides(load_scene(p), resolution=args.resolution, specular=args.specular) for p in paths]
    check_light_counts(paths, scenes)
    for warning in check_program(program, scenes):  # bindings the program does not use: compilers remove them
        print(f"{PROG}: warning: {warning}", file=sys.stderr)
    return _run(args, paths, scenes, program, str(args.program), program_listing(program))


def _run(args: argparse.Namespace, paths: list[Path], scenes: list, shader, shader_path: str, listing: str) -> int:
    """Check each scene through ``shader`` (a fragment shader's source or a ``Program``) and write the report."""
    import time

    from bench.io import outdir
    from bench.run.console import pixel_check_line
    from bench.tools.shader.check import check_scene
    from bench.tools.shader.page import write_report

    say = command.sayer(args.quiet)
    stems = [p.stem for p in paths]
    for path, stem in zip(paths, stems):
        if outdir.reserved_name(stem):
            raise outdir.OutputError(f"{path}: the scene name {stem!r} is taken by the report's own files")
    if len({s.lower() for s in stems}) != len(stems):
        raise outdir.OutputError("two scenes share a name: each writes a folder of that name under --out")
    names = [*stems, "results.json", "index.html"]

    with command.locked(args.out, args.wait, command.teller(args.quiet), names):  # checked before rendering
        checks = []
        for path, scene in zip(paths, scenes):
            start = time.perf_counter()
            check = check_scene(scene, path.stem, shader, physical_spp=args.spp, precision=args.precision)
            checks.append(check)
            n = check.numbers()
            seconds = time.perf_counter() - start
            say(pixel_check_line(path.stem, n, n["interior_pixels"], seconds, "the camera sees no interior pixel"))
            if (hint := check.verdict.hint() if check.verdict is not None else None) is not None:
                say(f"{path.stem:20s} {hint}")
        with outdir.staging(args.out) as stage:
            written = write_report(stage.path, checks, shader_path, listing)
            stage.commit(written)
    passed = all(c.passed for c in checks)
    say(f"{shader_path}: {'matches GL on every scene' if passed else 'differs from GL'}; "
        f"report: {(args.out / 'index.html').resolve()}")  # fmt: skip
    return EXIT_OK if passed else EXIT_DIFFERS


if __name__ == "__main__":
    sys.exit(main())
