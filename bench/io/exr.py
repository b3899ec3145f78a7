"""Image files: multi-layer OpenEXR (one RGB layer per term, provenance in the header) and 8-bit PNG.

A layer ``gl.diffuse`` is stored as the channels ``gl.diffuse.R``, ``.G`` and
``.B`` of a single scanline part (the layer naming convention of OpenEXR's
multi-view/multi-layer files), so any EXR viewer lists the layers.  Files are
written to a temporary name and renamed, so a reader never sees half a file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenEXR

from bench.base.files import atomic_path
from bench.base.messages import BadInput
from bench.base.terms import GL_TERMS, PHYSICAL_TERMS, Estimate

CHANNELS = ("R", "G", "B")
_RESERVED = {
    "channels",
    "compression",
    "dataWindow",
    "displayWindow",
    "lineOrder",
    "pixelAspectRatio",
    "screenWindowCenter",
    "screenWindowWidth",
    "type",
    "name",
    "version",
    "chunkCount",
    "tiles",
}


class ExrError(BadInput, ValueError):
    """An EXR file is missing, corrupt, or does not hold the expected layers."""


def write_exr(
    path: str | Path,
    layers: dict[str, np.ndarray],
    attributes: dict[str, str | int | float] | None = None,
    *,
    half: bool = False,
    half_layers: set[str] | frozenset[str] = frozenset(),
) -> Path:
    """Write (H, W, 3) float images as RGB layers of one EXR file, atomically.

    attributes become string/int/float header attributes (scene hash, spp, seed,
    variant, software versions).  ``half`` stores every layer as 16-bit floats,
    ``half_layers`` only those named (smaller files; about 3 significant digits).
    """
    path = Path(path)
    if not layers:
        raise ExrError(f"{path}: no layers to write")
    shape = None
    channels = {}
    for name, image in layers.items():
        dtype = np.float16 if half or name in half_layers else np.float32
        image = np.asarray(image)
        if image.ndim != 3 or image.shape[2] != 3:
            raise ExrError(f"{path}: layer {name!r}: expected an (H, W, 3) image, got shape {image.shape}")
        if shape is None:
            shape = image.shape
        elif image.shape != shape:
            raise ExrError(f"{path}: layer {name!r}: shape {image.shape} differs from {shape}")
        for k, c in enumerate(CHANNELS):
            channels[f"{name}.{c}"] = np.ascontiguousarray(image[..., k], dtype=dtype)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    for key, value in (attributes or {}).items():
        if key in _RESERVED:
            raise ExrError(f"{path}: header attribute {key!r} is reserved by OpenEXR")
        header[key] = value if isinstance(value, (int, float)) and not isinstance(value, bool) else str(value)
    with atomic_path(path) as tmp, OpenEXR.File(header, channels) as f:
        f.write(str(tmp))
    return path


def read_exr(path: str | Path, expect_layers: list[str] | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """Read back ``write_exr``'s layers as float32 (H, W, 3) arrays, and the header attributes.

    Raises ``ExrError`` for a missing or corrupt file, or when ``expect_layers``
    names a layer the file lacks.
    """
    path = Path(path)
    if not path.is_file():
        raise ExrError(f"{path}: no such EXR file")
    try:
        with OpenEXR.File(str(path), separate_channels=True) as f:
            header = dict(f.header())
            raw = {name: np.array(ch.pixels) for name, ch in f.channels().items()}
    except Exception as err:  # the bindings raise plain RuntimeError / ValueError
        raise ExrError(f"{path}: not a readable EXR file ({err})") from None
    grouped: dict[str, dict[str, np.ndarray]] = {}
    for name, pixels in raw.items():
        layer, _, channel = name.rpartition(".")
        if channel not in CHANNELS or not layer:
            raise ExrError(f"{path}: channel {name!r} is not part of an RGB layer")
        grouped.setdefault(layer, {})[channel] = pixels
    layers = {}
    for layer, chans in grouped.items():
        missing = [c for c in CHANNELS if c not in chans]
        if missing:
            raise ExrError(f"{path}: layer {layer!r} lacks channel(s) {', '.join(missing)}")
        layers[layer] = np.stack([chans[c].astype(np.float32) for c in CHANNELS], axis=-1)
    if expect_layers is not None:
        missing = [name for name in expect_layers if name not in layers]
        if missing:
            raise ExrError(f"{path}: missing layer(s) {', '.join(missing)} (has {', '.join(sorted(layers))})")
    attributes = {k: v for k, v in header.items() if k not in _RESERVED}
    return layers, attributes


def write_png(path: str | Path, image: np.ndarray) -> Path:
    """8-bit PNG of framebuffer values in [0, 1] (no sRGB curve: GL writes colours as they are)."""
    import mitsuba as mi

    data = np.round(np.clip(image, 0.0, 1.0) * 255.0).astype(np.uint8)
    with atomic_path(path) as tmp:
        mi.Bitmap(data, mi.Bitmap.PixelFormat.RGB).write(str(tmp))
    return Path(path)


def exr_layers(gl: dict[str, np.ndarray], physical: dict[str, Estimate]) -> dict[str, np.ndarray]:
    """The layers of a scene's EXR: GL terms, physical terms and their standard errors."""
    layers = {f"gl.{t}": gl[t] for t in GL_TERMS}
    for t in PHYSICAL_TERMS:
        layers[f"phys.{t}"] = physical[t].mean.astype(np.float32)
        layers[f"phys.{t}.stderr"] = physical[t].stderr.astype(np.float32)
    return layers
