"""Helpers for what a run writes: command-line overrides, scene hashes, PNGs, folder swaps."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
from pathlib import Path

import numpy as np

from bench.scene import Scene, to_plain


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

    text = json.dumps(to_plain(scene), sort_keys=True)
    for shape in scene.shapes:
        if shape.type == "mesh" and scene.path is not None:
            mesh = Path(shape.filename)
            mesh = mesh if mesh.is_absolute() else scene.path.parent / mesh
            text += hashlib.sha256(mesh.read_bytes()).hexdigest()
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def write_png(path: Path, image: np.ndarray) -> None:
    """8-bit PNG of framebuffer values in [0, 1] (no sRGB curve: GL writes colours as they are)."""
    import mitsuba as mi

    data = np.round(np.clip(image, 0.0, 1.0) * 255.0).astype(np.uint8)
    mi.Bitmap(data, mi.Bitmap.PixelFormat.RGB).write(str(path))


def replace_dir(src: Path, dst: Path) -> None:
    """Move folder ``src`` to ``dst``, replacing what was there."""
    old = None
    if dst.exists():
        old = dst.with_name(f".{dst.name}.old.{os.getpid()}")
        os.replace(dst, old)
    os.replace(src, dst)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
