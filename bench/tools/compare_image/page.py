"""The report of ``run-bench compare-image``: PNG maps and one self-contained HTML page.

Images (in ``--out/<scene>/``): ``image.png`` (the given image's linear values)
and ``kernel.png`` (the kernel's), both as a GL framebuffer shows them
(clamped to [0, 1], no sRGB curve, like ``run-bench shader``'s); with
path tracing ``physical.png``; ``difference.png``, the Rec. 709 luminance of
image − kernel on the compared pixels on a diverging scale (red: the image is
brighter), symmetric about 0 and scaled to the largest difference, other pixels
grey; ``outside.png``, the pixels beyond the tolerance in magenta over the
kernel's image in grey, pixels not compared dark.  The page (the template
``compare_image.html.j2`` of ``bench.report.kit``) inlines them all.  With
``--law`` its first rows say which engine's laws explain the image and give
each engine's share within (or why it was skipped); the images and figures are
those of the engine named (else the closest).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from bench.base.files import write_bytes, write_text
from bench.base.jsonsafe import jsonsafe
from bench.report import kit
from bench.report.format import fmt, fmt_pm, share
from bench.report.images import framebuffer_bytes, png_bytes
from bench.tools.compare_image.check import ImageCheck, LawSearch, tolerance_text
from bench.tools.compare_image.pixels import SUBPIXEL


def scene_images(check: ImageCheck) -> dict[str, np.ndarray]:
    """The PNG images by file name, as (H, W, 3) uint8 arrays."""
    images = {
        "image.png": framebuffer_bytes(check.image.rgb),
        "kernel.png": framebuffer_bytes(check.kernel),
        "difference.png": kit.signed_map(check.difference, check.compared)[0],
        "outside.png": kit.beyond_map(check.kernel, check.compared, check.outside),
    }
    if check.physical is not None:
        images["physical.png"] = framebuffer_bytes(check.physical.mean)
    return images


def _metric(c: dict[str, Any], name: str) -> str:
    m = c["metrics"].get(name) or {}
    return fmt_pm(m.get("value"), m.get("stderr"))


def _physical_view(physical: dict[str, Any]) -> dict[str, Any]:
    """The section against the path-traced total: per image (the given one, the kernel's) its metrics and verdict,
    or, where there are none, the note saying why."""
    rows = []
    for who in ("image", "kernel") if "image" in physical else ():
        c = physical[who]
        sig = c["significance"]
        verdict = (
            f"{sig['verdict']} ({100 * sig['pixel_test']['fraction_passed']:.2f} % of pixels pass, image-mean z "
            f"{fmt(sig['mean_test']['z'], 3)})"
        )
        metrics = (_metric(c, m) for m in ("rmse", "bias_percent", "relmse", "psnr_db", "ciede2000_mean", "flip_mean"))
        rows.append((who, *metrics, verdict))
    return {
        "spp": physical["spp"],
        "seed": physical.get("seed"),
        "mean": f"{fmt(physical.get('physical_mean'), 4)} ± {fmt(physical.get('physical_mean_stderr'), 2)}",
        "rows": rows,
        "note": physical.get("note", ""),
    }


def _law_rows(search: LawSearch | None) -> list[tuple[str, str]]:
    """``--law``: which engine explains the image, and each engine's share within (or why it was skipped)."""
    if search is None:
        return []
    best, closest = search.best, search.closest
    figures = "" if closest is None else f"; the figures below are {closest.engine}'s"
    auto = search.mode == "auto"
    verdict = f"{best.engine} explains the image" if best else "none explains the image" if auto else "differs"
    which = "every engine's in turn" if auto else f"{search.mode}'s"
    rows = [("light laws", f"{which}: {verdict}{figures}")]
    for e in search.engines:
        if e.check is None:
            rows.append((f"· {e.engine}", f"skipped: {e.skipped}"))
        else:
            state = "explains the image" if e is best else "passes" if e.passed else "differs"
            rows.append((f"· {e.engine}", f"{share(e.numbers['within_tolerance'])} within: {state}"))
    return rows


def _rows(check: ImageCheck, numbers: dict[str, Any], search: LawSearch | None = None) -> list[tuple[str, str]]:
    """The comparison's figures as (name, value) rows."""
    return [
        *_law_rows(search),
        ("input", check.image.describe()),
        ("scene", f"{check.stem}: {check.scene.name} ({numbers['shading']} shading, {numbers['specular']} specular)"),
        ("pixels compared", f"{numbers['compared_pixels']} of {numbers['visible_pixels']} visible"),
        ("max |image − kernel|", fmt(numbers["max_abs_difference"], 3)),
        ("RMSE", fmt(numbers["rmse"], 3)),
        ("mean signed difference", fmt(numbers["mean_signed_difference"], 3)),
        ("within tolerance", f"{share(numbers['within_tolerance'])} ({numbers['pixels_outside']} outside)"),
        ("not a finite number", str(numbers["non_finite_pixels"])),
        *_verdict_rows(check),
    ]


def _verdict_rows(check: ImageCheck) -> list[tuple[str, str]]:
    """The precision, the bias test (it decides at highp and mediump) and the precision to try, if any."""
    v = check.verdict
    if v is None:
        return []
    b = v.bias
    rows = [
        ("precision", v.precision),
        ("bias test", f"mean signed difference {fmt(b.mean, 3)} ± {fmt(b.stderr, 2)} (z = {fmt(b.z, 3)}), floor "
         f"{fmt(b.floor, 2)}: {'no bias' if b.passed else 'biased'}"
         + (" (information at float32)" if v.precision == "float32" else "")),
    ]  # fmt: skip
    hint = v.hint()
    return rows + ([("note", hint)] if hint else [])


def page_html(check: ImageCheck, numbers: dict[str, Any], search: LawSearch | None = None) -> str:
    """The whole report as one self-contained HTML page."""
    width = kit.display_width(check.kernel)
    images = scene_images(check)
    label = "ΔY = Y(image − kernel); red: the image is brighter"
    figures = [
        kit.figure(images["image.png"], f"{check.image.path.name} ({check.image.format})", width),
        kit.figure(images["kernel.png"], "kernel (GL's equation, the scene's light model)", width),
        kit.signed_figure(check.difference, check.compared, label, width),
        kit.figure(images["outside.png"], kit.BEYOND, width),
    ]
    if check.physical is not None:
        figures.append(kit.figure(images["physical.png"], f"path traced, {check.physical_spp} spp", width))
    return kit.render(
        "compare_image.html.j2",
        name=str(check.image.path),
        file_name=check.image.path.name,
        passed=numbers["passed"] if search is None else search.best is not None,
        subpixel=f"{SUBPIXEL:g}",
        tolerance=tolerance_text(check),
        rows=_rows(check, numbers, search),
        figures=figures,
        worst=kit.worst_table(numbers["worst_pixels"], "image", interval=True),
        physical=_physical_view(numbers["physical"]) if "physical" in numbers else None,
    )


def write_report(folder: Path, check: ImageCheck, search: LawSearch | None = None) -> list[str]:
    """Write ``<scene>/*.png``, ``results.json`` and ``index.html`` into ``folder``; returns the names written.
    With ``search`` (``--law``) the verdict is its own (an engine explains the image) and the JSON has its keys."""
    numbers = check.numbers()
    if search is not None:
        numbers = {**numbers, "passed": search.best is not None, **search.as_dict()}
    (folder / check.stem).mkdir(parents=True, exist_ok=True)
    for name, rgb in scene_images(check).items():
        write_bytes(folder / check.stem / name, png_bytes(rgb))
    results = {
        "format": "run-bench-compare-image/1",
        "tolerance": tolerance_text(check),
        "passed": numbers["passed"],
        "scene_stem": check.stem,
        **numbers,
    }
    write_text(folder / "results.json", json.dumps(jsonsafe(results), indent=1, allow_nan=False) + "\n")
    write_text(folder / "index.html", page_html(check, numbers, search))
    return [check.stem, "results.json", "index.html"]
