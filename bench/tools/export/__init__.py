"""``run-bench export SCENE --out FILE.gltf|FILE.glb``: a scene as a glTF 2.0 asset, its lights in glTF's law.

Writes one file (``bench.scene.gltf_export``): each shape's world-space triangles with their normals as a mesh on a
node of its own, its material by the inverse of the import mapping, the camera, and the lights as
``KHR_lights_punctual``.  A light with glTF's laws (``falloff = { law = "gltf" }`` and ``cone = { law = "gltf" }``
or no cone) is written exactly: colour = diffuse / its largest component, intensity = pi x that component.  A
light of another law (GL's polynomial, GL's cos^e spot, an engine's) is ported (``bench.tools.export.port``): its
glTF intensity, range and inner cone angle are fitted by least squares to its own GL image over the scene's lit
pixels, the outer angle kept.  Each light's residual, RMS(glTF - own) / mean(own) over the lit pixels in %, is
printed and written in the file (the light's ``extras``, and the asset's under ``run-bench``).

``.gltf`` is JSON with its buffer embedded (a base64 data: URI), ``.glb`` the binary container.  An existing
--out is replaced only where run-bench export wrote it (its ``asset.generator``), or with ``--force``; never a
symbolic link or a folder.  The file is written whole or not at all (a temporary file beside it, renamed).

Exit status: 0 written; 2 bad input (the scene, an --out that does not end in .gltf or .glb, whose folder does
not exist or that run-bench did not write, a scene glTF cannot hold: a negative colour, a spot of cutoff 0),
nothing written; 130 and 143 interrupted, nothing written.
"""

from __future__ import annotations

import argparse
import os
import stat
import sys
from pathlib import Path

from bench.run import command

PROG = "run-bench export"


def build_parser() -> argparse.ArgumentParser:
    p = command.tool_parser(PROG, __doc__)
    p.add_argument("scene", help="a scene file, a model file (imported in memory, as run-bench takes it) or the "
                   "name of a scene in ./scenes")  # fmt: skip
    p.add_argument("--out", type=command.out, required=True, metavar="FILE.gltf|FILE.glb",
                   help="the glTF file: .gltf (JSON, its buffer embedded) or .glb (binary)")  # fmt: skip
    p.add_argument("--force", action="store_true",
                   help="replace --out even where run-bench export did not write it")  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return p


def main(argv: list[str] | None = None) -> int:
    """Export one scene; the exit status of the module docstring."""
    args = build_parser().parse_args(argv)
    return command.run(PROG, lambda: _export(args))


def check_out(out: Path, force: bool) -> str:
    """The suffix of a usable --out (``.gltf`` or ``.glb``); ``ExportError`` naming it otherwise (module
    docstring: an existing file run-bench export did not write is replaced only with ``force``)."""
    from bench.base.messages import shown_path
    from bench.scene.gltf_export import GENERATOR, SUFFIXES, ExportError, generator_of

    suffix = out.suffix.lower()
    if suffix not in SUFFIXES:
        raise ExportError(f"--out: {shown_path(out)}: a glTF file ends in .gltf (JSON, its buffer embedded) or .glb "
                          "(binary)")  # fmt: skip
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise ExportError(f"--out: {shown_path(parent)}: no such folder")
    try:
        st = os.lstat(out)
    except FileNotFoundError:
        return suffix
    if stat.S_ISLNK(st.st_mode):
        raise ExportError(f"--out: {shown_path(out)}: is a symbolic link; run-bench never replaces links")
    if not stat.S_ISREG(st.st_mode):
        raise ExportError(f"--out: {shown_path(out)}: exists and is not a file")
    if not force and generator_of(out.read_bytes()) != GENERATOR:
        raise ExportError(f"--out: {shown_path(out)}: exists and was not written by {PROG}; remove it, choose "
                          "another --out or add --force")  # fmt: skip
    return suffix


def _export(args: argparse.Namespace) -> int:
    from bench.base.files import write_bytes
    from bench.base.messages import shown_path
    from bench.gl import render_gbuffer
    from bench.scene.gltf_export import ExportError, check_scene, encode, gltf_asset
    from bench.scene.imported import load_scene_or_model
    from bench.scene.mitsuba import scene_meshes
    from bench.tools.export.port import port_lights

    say, tell = command.sayer(args.quiet), command.teller(args.quiet)  # results on stdout, progress on stderr
    check_out(args.out, args.force)  # before anything is fitted
    (path,) = command.resolve_scenes([args.scene])
    scene = load_scene_or_model(path)
    meshes = scene_meshes(scene)
    try:
        check_scene(scene, meshes)  # what glTF cannot hold is refused before the port
        gbuffer = render_gbuffer(scene, meshes) if scene.lights and scene.shapes else None
        ported = port_lights(scene, meshes, gbuffer, progress=lambda what: tell(f"{path.stem}: {what}"))
        records = [p.record() for p in ported]
        asset = gltf_asset(scene, meshes, lights=[p.light for p in ported], light_extras=records,
                           extras={"source": path.name, "port": records})  # fmt: skip
    except ExportError as err:  # the scene's key: name the scene's file
        raise ExportError(f"{shown_path(path)}: {err}") from None
    suffix = check_out(args.out, args.force)  # again: the port took a while
    data = encode(asset, suffix)
    write_bytes(args.out, data)
    for line in light_table(ported, asset.document):
        say(f"{path.stem}: {line}")
    for note in asset.notes:
        say(f"{path.stem}: not in glTF: {note}")
    say(f"{path.stem}: {args.out}: {len(scene.shapes)} mesh(es), {len(scene.lights)} light(s), "
        f"{len(data)} bytes")  # fmt: skip
    return command.EXIT_OK


def light_table(ported, document: dict) -> list[str]:
    """One line per exported light: how it went out, its glTF numbers (as the file has them: intensity in cd, or
    lux for a directional light, range in metres, cone angles in degrees) and its residual in %."""
    import math

    from bench.scene.gltf_export import LIGHTS

    definitions = document.get("extensions", {}).get(LIGHTS, {}).get("lights", [])
    lines = []
    for p, light in zip(ported, definitions):
        numbers = [f"intensity {light['intensity']:.4g}", "colour " + " ".join(f"{c:.3g}" for c in light["color"])]
        if light["type"] != "directional":
            numbers.append(f"range {light['range']:.4g}" if "range" in light else "range none")
        if light["type"] == "spot":
            cone = light["spot"]
            numbers.append(f"cone {math.degrees(cone['innerConeAngle']):.3g}/"
                           f"{math.degrees(cone['outerConeAngle']):.3g} deg")  # fmt: skip
        residual = "no pixel lit" if p.residual_percent is None else f"residual {p.residual_percent:.3g} %"
        fit = ""
        if p.fit is not None:
            fit = f" ({'converged' if p.fit['converged'] else 'NOT converged'}, {p.fit['iterations']} iterations)"
        lines.append(f"lights[{p.index}] {light['type']}, {p.source.falloff.NAME}/{p.source.cone.NAME} {p.how}: "
                     f"{', '.join(numbers)}; {residual}{fit}")  # fmt: skip
    return lines


if __name__ == "__main__":
    sys.exit(main())
