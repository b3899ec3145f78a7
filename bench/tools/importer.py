"""``run-bench import MODEL``: a model file (OBJ + MTL, glTF, GLB) as a scene file (``bench.scene.imported``).

Writes ``--out`` (default: ``MODEL.toml`` beside the model), a scene that
refers to the model by relative path, with one shape per part (an OBJ's
usemtl group, a glTF's material), its material mapped to GL's, the model's
own lights and camera (glTF's; else an automatic camera) and, with
``--gl-lights stand-in`` (the default), a GL stand-in for each emitter.  The file is checked by loading it
back before it is written; an existing file is replaced only with
``--force``.

Exit status: 0 written; 2 bad input (the model, naming file and line or key;
an option; an existing ``--out``), nothing written; 130 and 143 interrupted.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from bench.run import command

PROG = "run-bench import"


def build_parser() -> argparse.ArgumentParser:
    p = command.OneLineParser(
        prog=PROG,
        description="Import an OBJ + MTL or glTF model as a scene file: one shape per usemtl group (OBJ) or material "
        "(glTF) with its material mapped to GL's, the glTF's lights and camera, a GL stand-in for each emitter, an "
        "automatic camera where the model has none (front view along -z, fov 40, 256 x 256).",
    )
    p.add_argument("model", type=Path, help="the OBJ (its mtllib files beside it), .gltf (its buffers beside it), .glb")
    p.add_argument("--out", type=command.out, metavar="SCENE.toml", help="the scene file (default: MODEL.toml)")
    p.add_argument("--gl-lights", choices=("stand-in", "none"), default="stand-in",
                   help="a GL spot standing in for each emitter (default), or no GL lights")  # fmt: skip
    p.add_argument("--force", action="store_true", help="replace --out if it exists")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return command.run(PROG, lambda: _import(args))


def _import(args: argparse.Namespace) -> int:
    from bench.base.files import write_text
    from bench.base.messages import shown_path
    from bench.scene import SceneError
    from bench.scene.imported import import_model, scene_text

    model: Path = args.model
    out: Path = args.out or model.with_suffix(".toml")
    if out.suffix.lower() != ".toml":
        raise SceneError(f"--out: {shown_path(out)}: a scene file ends in .toml")
    if out.exists() and not args.force:
        raise SceneError(f"--out: {shown_path(out)} exists; remove it, choose another --out or add --force")
    if not out.parent.is_dir():
        raise SceneError(f"--out: {shown_path(out.parent)} is not a folder")
    if out.exists() and not out.is_file():
        raise SceneError(f"--out: {shown_path(out)} is not a file")
    scene = import_model(model, args.gl_lights, scene_path=out)
    write_text(out, scene_text(scene, model.name))  # the writer checks that it loads back as this scene
    if not args.quiet:
        emitters = sum(1 for light in scene.lights if light.stands_in_for)
        own = len(scene.lights) - emitters
        lights = f"{own} light(s) of the model, " if own else ""
        print(f"{out}: {len(scene.shapes)} shape(s), {lights}{emitters} GL stand-in(s); run it with: run-bench {out}")
    return command.EXIT_OK
