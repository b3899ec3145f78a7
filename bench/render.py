"""Rendering a scene's GL side to files: per-term EXR layers and a PNG of the total."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from bench.exr import write_exr
from bench.gl import TERMS, shade_image
from bench.scene import Scene


def with_overrides(
    scene: Scene,
    *,
    resolution: tuple[int, int] | None = None,
    shading: str | None = None,
    specular: str | None = None,
) -> Scene:
    """The scene with command-line overrides applied (validated like the file's values)."""
    camera, model = scene.camera, scene.light_model
    if resolution is not None:
        camera = dataclasses.replace(camera, resolution=tuple(resolution))
    if shading is not None:
        model = dataclasses.replace(model, shading=shading)
    if specular is not None:
        model = dataclasses.replace(model, specular=specular)
    return dataclasses.replace(scene, camera=camera, light_model=model)


def scene_hash(scene: Scene) -> str:
    """A digest of everything that determines the renders (not the file's comments)."""

    def plain(obj):
        if dataclasses.is_dataclass(obj):
            return {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.name != "path"}
        if isinstance(obj, (tuple, list)):
            return [plain(v) for v in obj]
        return obj

    text = json.dumps(plain(scene), sort_keys=True)
    for shape in scene.shapes:
        if shape.type == "mesh" and scene.path is not None:
            mesh = Path(shape.filename)
            mesh = mesh if mesh.is_absolute() else scene.path.parent / mesh
            text += hashlib.sha256(mesh.read_bytes()).hexdigest()
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def software_versions() -> dict[str, str]:
    import drjit
    import mitsuba

    import bench

    return {
        "bench": bench.__version__,
        "mitsuba": mitsuba.__version__,
        "drjit": drjit.__version__,
        "numpy": np.__version__,
        "variant": bench.variant(),
    }


def write_png(path: Path, image: np.ndarray) -> None:
    """8-bit PNG of framebuffer values in [0, 1] (no sRGB curve: GL writes colours as they are)."""
    import mitsuba as mi

    data = np.round(np.clip(image, 0.0, 1.0) * 255.0).astype(np.uint8)
    mi.Bitmap(data, mi.Bitmap.PixelFormat.RGB).write(str(path))


def render_gl(scene: Scene, out_dir: Path, *, shadows: bool = False) -> dict[str, np.ndarray]:
    """Shade ``scene`` on the GL side and write ``gl.exr`` and ``gl.png`` into ``out_dir``.

    The files are written into a temporary folder beside ``out_dir`` that
    replaces it at the end, so a failure leaves no half-written output.
    """
    images = shade_image(scene, shadows=shadows)
    versions = software_versions()
    attributes = {
        "scene_name": scene.name,
        "scene_hash": scene_hash(scene),
        "shading": scene.light_model.shading,
        "specular": scene.light_model.specular,
        "shadows": int(shadows),
        **{f"version_{k}": v for k, v in versions.items()},
    }
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        write_exr(tmp / "gl.exr", {f"gl.{t}": images[t] for t in TERMS}, attributes)
        write_png(tmp / "gl.png", images["total"])
        replace_dir(tmp, out_dir)
    finally:
        if tmp.exists():
            _rmtree(tmp)
    return images


def replace_dir(src: Path, dst: Path) -> None:
    """Move folder ``src`` to ``dst``, replacing what was there."""
    old = None
    if dst.exists():
        old = dst.with_name(f".{dst.name}.old.{os.getpid()}")
        os.replace(dst, old)
    os.replace(src, dst)
    if old is not None:
        _rmtree(old)


def _rmtree(path: Path) -> None:
    import shutil

    shutil.rmtree(path, ignore_errors=True)
