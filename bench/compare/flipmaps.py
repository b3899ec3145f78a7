"""FLIP maps of the compared pixels: the mask's bounding box grown by FLIP's reach, in bands of rows.

``bench.compare.flip`` computes HDR-FLIP of whole images; a comparison needs it
on its mask alone, and at 2048 x 2048 its Dr.Jit layers (about 1 kB a pixel)
would not fit at once.  FLIP is local (a value depends on the inputs within
``FLIP_RADIUS`` pixels), so the box and each band of it, grown by that radius,
give the whole image's values on the mask bit for bit.
"""

from __future__ import annotations

import numpy as np

from bench.compare.flip import hdr_flip_maps_of
from bench.compare.uncertainty import FLIP_RADIUS

FLIP_PARAMETERS = {"startExposure": -2.0, "stopExposure": 2.0, "numExposures": 5, "tonemapper": "ACES", "ppd": 67.0}


def _flip_normalised(tests: list[np.ndarray], references: list[np.ndarray], scale: float) -> list[list[np.ndarray]]:
    """HDR-FLIP error maps (H, W) of each (H, W, 3) test against each of ``references``, all divided by
    ``scale``, in one evaluation (``bench.compare.flip``: each image's layers are computed once)."""
    ts = [np.clip(t, 0, None) / scale for t in tests]
    rs = [np.clip(r, 0, None) / scale for r in references]
    p = FLIP_PARAMETERS  # hdr_flip_maps_of takes float32 copies and refuses shapes that differ or non-finite values
    return hdr_flip_maps_of(ts, rs, start_exposure=p["startExposure"], stop_exposure=p["stopExposure"],
                            num_exposures=p["numExposures"], ppd=p["ppd"])  # fmt: skip


def _crop(mask: np.ndarray) -> tuple[slice, slice]:
    """The bounding box of ``mask`` grown by ``FLIP_RADIUS``: FLIP inside it sees every pixel it depends on."""
    rows, cols = np.nonzero(mask.any(axis=1))[0], np.nonzero(mask.any(axis=0))[0]
    h, w = mask.shape
    return (slice(max(rows[0] - FLIP_RADIUS, 0), min(rows[-1] + FLIP_RADIUS + 1, h)),
            slice(max(cols[0] - FLIP_RADIUS, 0), min(cols[-1] + FLIP_RADIUS + 1, w)))  # fmt: skip


def flip_maps_of(
    tests: list[np.ndarray], references: list[np.ndarray], mask: np.ndarray | None, scale: float
) -> list[list[np.ndarray]]:
    """HDR-FLIP maps (H, W) of each (H, W, 3) test against each of ``references``, all divided by ``scale``,
    in one evaluation per band: each image's FLIP layers computed once.  With ``mask`` only the mask's
    bounding box grown by ``FLIP_RADIUS`` is evaluated (the values on the mask are those of the whole image's
    map, bit for bit; the maps are 0 outside the box)."""
    if not references or not tests:
        return [[] for _ in tests]
    h, w = tests[0].shape[:2]
    box = (slice(0, h), slice(0, w)) if mask is None or mask.all() else _crop(mask)
    out = [[np.zeros((h, w), dtype=np.float32) for _ in references] for _ in tests]
    if mask is None or mask.any():
        for band, core in _bands(box, len(tests) + len(references) - 1):
            maps = _flip_normalised([t[band] for t in tests], [r[band] for r in references], scale)
            for o, m in ((o, m) for outs, ms in zip(out, maps) for o, m in zip(outs, ms)):
                o[core] = m[core[0].start - band[0].start : core[0].stop - band[0].start]
    return out


FLIP_BAND_PIXELS = 1 << 18  # pixels of test and references a FLIP band holds: about 1 kB each in Dr.Jit's layers


def _bands(box: tuple[slice, slice], references: int) -> list[tuple[tuple[slice, slice], tuple[slice, slice]]]:
    """``box`` cut into bands of rows (band evaluated, core kept): each band is its core grown by ``FLIP_RADIUS``
    rows within the box, so that the core's FLIP values are the whole box's, bit for bit, as ``_crop``'s are the
    whole image's; a band holds about ``FLIP_BAND_PIXELS`` pixels of all images together (Dr.Jit's layers take
    about 1 kB a pixel)."""
    rows, cols = box
    width = cols.stop - cols.start
    step = max(FLIP_BAND_PIXELS // max(width * (references + 1), 1) - 2 * FLIP_RADIUS, FLIP_RADIUS)
    out = []
    for top in range(rows.start, rows.stop, step):
        core = slice(top, min(top + step, rows.stop))
        band = slice(max(core.start - FLIP_RADIUS, rows.start), min(core.stop + FLIP_RADIUS, rows.stop))
        out.append(((band, cols), (core, cols)))
    return out
