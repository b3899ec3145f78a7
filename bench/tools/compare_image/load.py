"""The image ``run-bench compare-image`` is given: an OpenEXR file (linear floats) or a PNG with its transfer function.

EXR: the RGB channels ``R``, ``G``, ``B`` (alpha and other channels are
ignored), or those of one layer (``<layer>.R`` ...), chosen with ``layer``
when the file holds several.  A half-float channel's value stands for the
values that round to it: within 2^-11 of it, relative, plus 2^-25 (half a
step of the subnormals); float and integer channels are taken as exact.  PNG (8 or 16 bits, grey or RGB, with
or without alpha: alpha is ignored): the stored codes v in [0, 2^N - 1] are
decoded to linear values by the transfer function, which must be given: a PNG
does not say reliably whether it holds gamma-encoded values.  'srgb' is the
IEC 61966-2-1 curve, 'linear' takes v / (2^N - 1) as it is (what a GL
framebuffer without GL_FRAMEBUFFER_SRGB holds, and what run-bench's own
``gl.png`` files are).  A PNG's codes are exact only to half a step, so each
pixel carries the interval of linear values that round to its code
(``InputImage.low`` and ``high``).  Every problem is a ``ValueError`` (or
``FileNotFoundError``) naming the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.base.messages import listing, shown, shown_path

EXR_MAGIC = b"\x76\x2f\x31\x01"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
TRANSFERS = ("srgb", "linear")
CHANNELS = ("R", "G", "B")
HALF_REL, HALF_ABS = 2.0**-11, 2.0**-25  # half-float rounding: half a unit in the last place, relative and subnormal


@dataclass(frozen=True)
class InputImage:
    """The image as linear RGB, with the interval its stored values stand for."""

    path: Path
    format: str  # 'exr' or 'png'
    rgb: np.ndarray  # (H, W, 3) float64, linear
    low: np.ndarray  # (H, W, 3): the smallest linear value the stored one stands for (EXR: rgb itself)
    high: np.ndarray  # (H, W, 3): the largest
    layer: str | None = None  # EXR: the layer read ('' for the unnamed R, G, B channels)
    transfer: str = "linear"
    bits: int | None = None  # PNG: bits per channel
    half: bool = False  # EXR: a channel holds half floats

    @property
    def size(self) -> tuple[int, int]:
        """(width, height)."""
        return int(self.rgb.shape[1]), int(self.rgb.shape[0])

    def describe(self) -> str:
        if self.format == "exr":
            what = "channels R, G, B" if not self.layer else f"layer {self.layer}"
            return f"OpenEXR, {what}, {'half floats' if self.half else 'float'}, linear"
        return f"PNG, {self.bits} bits per channel, {self.transfer} transfer"


def srgb_to_linear(encoded: np.ndarray) -> np.ndarray:
    """The IEC 61966-2-1 sRGB decoding of values in [0, 1]."""
    e = np.asarray(encoded, dtype=np.float64)
    return np.where(e <= 0.04045, e / 12.92, ((e + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(linear: np.ndarray) -> np.ndarray:
    """The IEC 61966-2-1 sRGB encoding of values in [0, 1]."""
    c = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1.0 / 2.4) - 0.055)


def decode(encoded: np.ndarray, transfer: str) -> np.ndarray:
    """Linear values of encoded ones in [0, 1] under ``transfer`` ('srgb' or 'linear')."""
    if transfer == "srgb":
        return srgb_to_linear(encoded)
    if transfer == "linear":
        return np.asarray(encoded, dtype=np.float64)
    raise ValueError(f"transfer: expected one of {', '.join(TRANSFERS)}, got {shown(transfer)}")


def read_image(path: Path, transfer: str | None = None, layer: str | None = None) -> InputImage:
    """Read an EXR or PNG file (told apart by their first bytes) as the module docstring says."""
    path = Path(path)
    where = shown_path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{where}: no such image file")
    try:
        with path.open("rb") as f:
            magic = f.read(8)
    except OSError as err:
        raise ValueError(f"{where}: cannot read the image: {err.strerror or err}") from None
    if magic.startswith(EXR_MAGIC):
        if transfer not in (None, "linear"):
            raise ValueError(
                f"--transfer {transfer}: {where} is an OpenEXR file, whose values are linear; "
                "--transfer is for PNG files"
            )
        return _read_exr(path, layer)
    if magic == PNG_MAGIC:
        if layer is not None:
            raise ValueError(f"--layer: {where} is a PNG file, which has no layers; --layer is for EXR files")
        if transfer is None:
            raise ValueError(
                f"--transfer: {where} is a PNG file: say how its values are encoded, --transfer srgb "
                "(gamma-encoded, as most images are) or --transfer linear (the framebuffer's values as "
                "they are, e.g. glReadPixels without sRGB)"
            )
        return _read_png(path, transfer)
    raise ValueError(f"{where}: neither an OpenEXR nor a PNG file (compare-image reads .exr and .png images)")


def _read_exr(path: Path, layer: str | None) -> InputImage:
    import OpenEXR

    where = shown_path(path)
    try:
        with OpenEXR.File(str(path), separate_channels=True) as f:
            channels = {name: np.asarray(ch.pixels) for name, ch in f.channels().items()}
    except Exception as err:  # the bindings raise plain RuntimeError / ValueError
        raise ValueError(f"{where}: not a readable EXR file ({err})") from None
    layers = sorted({name.rpartition(".")[0] for name in channels if name.rpartition(".")[2] in CHANNELS})
    complete = [n for n in layers if all(f"{n + '.' if n else ''}{c}" in channels for c in CHANNELS)]
    if layer is None:
        if "" in complete:
            layer = ""
        elif len(complete) == 1:
            layer = complete[0]
        elif complete:
            raise ValueError(f"{where}: holds RGB layers {listing(complete, show=shown)}; choose one with --layer")
        else:
            raise ValueError(f"{where}: has no R, G and B channels (it has {listing(sorted(channels), show=shown)})")
    elif layer not in complete:
        has = listing(complete, show=shown) if complete else "none"
        raise ValueError(f"--layer: {where} has no RGB layer {shown(layer)} (its RGB layers: {has})")
    prefix = f"{layer}." if layer else ""
    stored = [channels[prefix + c] for c in CHANNELS]
    try:
        rgb = np.stack([c.astype(np.float64) for c in stored], axis=-1)
    except (TypeError, ValueError) as err:  # e.g. channels of different sampling
        raise ValueError(f"{where}: layer {shown(layer)} is not a plain RGB image ({err})") from None
    if rgb.ndim != 3 or rgb.shape[0] == 0 or rgb.shape[1] == 0:
        raise ValueError(f"{where}: layer {shown(layer)} is not an image of at least 1x1 pixels")
    half = np.stack([np.full(c.shape, c.dtype == np.float16) for c in stored], axis=-1)
    with np.errstate(invalid="ignore"):
        rounding = np.where(half, HALF_REL * np.abs(rgb) + HALF_ABS, 0.0)  # half floats: the value they round from
    return InputImage(path, "exr", rgb, rgb - rounding, rgb + rounding, layer=layer, half=bool(half.any()))


def _read_png(path: Path, transfer: str) -> InputImage:
    import mitsuba as mi

    import bench  # noqa: F401  (a Mitsuba variant, for Bitmap)

    where = shown_path(path)
    try:
        codes = np.array(mi.Bitmap(str(path)))
    except RuntimeError as err:
        raise ValueError(f"{where}: not a readable PNG file ({str(err).rpartition(': ')[2]})") from None
    if codes.dtype == np.uint8:
        bits = 8
    elif codes.dtype == np.uint16:
        bits = 16
    else:
        raise ValueError(f"{where}: PNG of {codes.dtype} values; compare-image reads 8- and 16-bit PNGs")
    if codes.ndim == 2:
        codes = codes[..., None]
    if codes.shape[-1] in (1, 2):  # grey, grey + alpha
        codes = np.repeat(codes[..., :1], 3, axis=-1)
    codes = codes[..., :3].astype(np.float64)
    top = float(2**bits - 1)
    step = 0.5 / top  # half a code: the rounding of the encoded value
    encoded = codes / top
    return InputImage(
        path,
        "png",
        decode(encoded, transfer),
        decode(np.maximum(encoded - step, 0.0), transfer),
        decode(np.minimum(encoded + step, 1.0), transfer),
        transfer=transfer,
        bits=bits,
    )
