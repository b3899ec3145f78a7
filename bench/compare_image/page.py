"""The report of ``run-bench compare-image``: PNG maps and one self-contained HTML page, and the page's pieces.

Images (in ``--out/<scene>/``): ``image.png`` (the given image's linear values)
and ``kernel.png`` (the kernel's), both as a GL framebuffer shows them
(clamped to [0, 1], no sRGB curve, like ``run-bench shader``'s); with
path tracing ``physical.png``; ``difference.png``, the Rec. 709 luminance of
image − kernel on the compared pixels on a diverging scale (red: the image is
brighter), symmetric about 0 and scaled to the largest difference, other pixels
grey; ``outside.png``, the pixels beyond the tolerance in magenta over the
kernel's image in grey, pixels not compared dark.  The page inlines them all.
``figure``, ``signed_map``, ``beyond_map`` and ``document`` are shared with the
pytest plugin's failure page (``bench.pytest_plugin``).
"""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

import numpy as np

from bench.compare_image.check import TOLERANCE, ImageCheck
from bench.compare_image.pixels import SUBPIXEL
from bench.files import write_bytes, write_text
from bench.report.format import fmt, fmt_pm
from bench.report.images import DIVERGING, REC709, apply_lut, colour_bar, framebuffer_bytes, png_bytes, png_data_uri
from bench.shader.page import NOT_COMPARED, OUTSIDE, STYLE


def signed_map(difference: np.ndarray, compared: np.ndarray) -> tuple[np.ndarray, float]:
    """The signed luminance of an (H, W, 3) difference on the ``compared`` pixels as (H, W, 3) uint8 (diverging,
    symmetric, others grey), and the magnitude at the ends of its scale."""
    dy = np.nan_to_num(np.asarray(difference, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0) @ REC709
    top = float(np.abs(dy[compared]).max()) if compared.any() else 0.0
    top = top if top > 0 else 1e-6  # an exact match still gets a scale
    rgb = apply_lut(dy, -top, top, DIVERGING)
    rgb[~compared] = 128
    return rgb, top


def beyond_map(base: np.ndarray, compared: np.ndarray, outside: np.ndarray) -> np.ndarray:
    """``outside`` pixels in magenta, the other compared ones as ``base``'s luminance in grey, the rest dark."""
    grey = np.clip(np.nan_to_num(np.asarray(base, dtype=np.float64), nan=0.0) @ REC709, 0.0, 1.0)
    rgb = np.repeat(np.round(64 + 128 * grey)[..., None], 3, axis=-1).astype(np.uint8)
    rgb[~compared] = NOT_COMPARED
    rgb[outside] = OUTSIDE
    return rgb


def figure(rgb: np.ndarray, caption: str, width: int, extra: str = "") -> str:
    """An inline PNG of an (H, W, 3) uint8 image with its caption."""
    return (
        f'<figure style="width:{width}px"><img src="{png_data_uri(rgb)}" width="{width}" '
        f'alt="{html.escape(caption)}">{extra}<figcaption>{html.escape(caption)}</figcaption></figure>'
    )


def signed_figure(difference: np.ndarray, compared: np.ndarray, label: str, width: int) -> str:
    """``signed_map`` as a figure with its colour bar."""
    rgb, top = signed_map(difference, compared)
    bar = colour_bar(DIVERGING, -top, top, label)
    ticks = "".join(f"<span>{html.escape(t)}</span>" for t in bar.ticks)
    return figure(
        rgb,
        bar.label,
        width,
        f'<div class="bar"><img src="{bar.strip}" width="{width}" height="10" alt="">{ticks}</div>',
    )


def table(rows: list[tuple[str, str]]) -> str:
    return (
        "<table>"
        + "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in rows)
        + ("</table>")
    )


def document(title: str, body: str) -> str:
    """A whole self-contained HTML page (no scripts, images inline)."""
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>\n'
        f"<style>{STYLE}</style></head><body>\n{body}\n</body></html>\n"
    )


def display_width(image: np.ndarray) -> int:
    return max(160, min(320, image.shape[1] * 2))


def scene_images(check: ImageCheck) -> dict[str, np.ndarray]:
    """The PNG images by file name, as (H, W, 3) uint8 arrays."""
    images = {
        "image.png": framebuffer_bytes(check.image.rgb),
        "kernel.png": framebuffer_bytes(check.kernel),
        "difference.png": signed_map(check.difference, check.compared)[0],
        "outside.png": beyond_map(check.kernel, check.compared, check.outside),
    }
    if check.physical is not None:
        images["physical.png"] = framebuffer_bytes(check.physical.mean)
    return images


def _share(x: float | None) -> str:
    """A share as a percentage; None (nothing compared) as "n/a"."""
    return fmt(None) if x is None else f"{100.0 * x:.2f} %"


def _rgb(values: list[float | None]) -> str:
    return "(" + ", ".join(fmt(v, 6) for v in values) + ")"


def _metric(c: dict[str, Any], name: str) -> str:
    m = c["metrics"].get(name) or {}
    return fmt_pm(m.get("value"), m.get("stderr"))


def _physical_section(numbers: dict[str, Any]) -> str:
    physical = numbers["physical"]
    if "image" not in physical:
        return f"<h2>Path traced ({physical['spp']} spp)</h2><p>{html.escape(physical.get('note', ''))}</p>"
    rows = ""
    for who in ("image", "kernel"):
        c = physical[who]
        sig = c["significance"]
        rows += (
            f"<tr><td>{who}</td><td>{_metric(c, 'rmse')}</td><td>{_metric(c, 'bias_percent')}</td>"
            f"<td>{_metric(c, 'relmse')}</td><td>{_metric(c, 'psnr_db')}</td><td>{_metric(c, 'ciede2000_mean')}"
            f"</td><td>{_metric(c, 'flip_mean')}</td><td>{html.escape(sig['verdict'])} "
            f"({100 * sig['pixel_test']['fraction_passed']:.2f} % of pixels pass, image-mean z "
            f"{fmt(sig['mean_test']['z'], 3)})</td></tr>"
        )
    return f"""<h2>Against the path-traced total ({physical["spp"]} spp, seed {physical["seed"]})</h2>
<p>The metrics of a normal run (<code>bench.compare.metrics.compare_term</code>: uncertainties from the path tracer's
standard error, z-tests at family-wise alpha 0.01) on the compared pixels; path-traced mean
{fmt(physical["physical_mean"], 4)} ± {fmt(physical["physical_mean_stderr"], 2)}. For information: the verdict is
against the kernel.</p>
<table><tr><th></th><th>RMSE</th><th>bias %</th><th>relMSE</th><th>PSNR dB</th><th>CIEDE2000</th><th>FLIP</th>
<th>against the path tracer's noise</th></tr>{rows}</table>"""


def page_html(check: ImageCheck, numbers: dict[str, Any]) -> str:
    """The whole report as one self-contained HTML page."""
    width = display_width(check.kernel)
    images = scene_images(check)
    verdict = "matches" if numbers["passed"] else "differs"
    name = html.escape(str(check.image.path))
    rows = [
        ("input", check.image.describe()),
        ("scene", f"{check.stem}: {check.scene.name} ({numbers['shading']} shading, {numbers['specular']} specular)"),
        ("pixels compared", f"{numbers['compared_pixels']} of {numbers['visible_pixels']} visible"),
        ("max |image − kernel|", fmt(numbers["max_abs_difference"], 3)),
        ("RMSE", fmt(numbers["rmse"], 3)),
        ("mean signed difference", fmt(numbers["mean_signed_difference"], 3)),
        ("within tolerance", f"{_share(numbers['within_tolerance'])} ({numbers['pixels_outside']} outside)"),
        ("not a finite number", str(numbers["non_finite_pixels"])),
    ]
    figures = [
        figure(images["image.png"], f"{check.image.path.name} ({check.image.format})", width),
        figure(images["kernel.png"], "kernel (GL's equation, the scene's light model)", width),
        signed_figure(check.difference, check.compared, "ΔY = Y(image − kernel); red: the image is brighter", width),
        figure(images["outside.png"], "beyond the tolerance (magenta)", width),
    ]
    if check.physical is not None:
        figures.append(figure(images["physical.png"], f"path traced, {check.physical_spp} spp", width))
    worst = "".join(
        f"<tr><td>({p['x']}, {p['y']})</td><td>{_rgb(p['image'])}</td><td>{_rgb(p['kernel'])}</td>"
        f"<td>{_rgb(p['low'])} to {_rgb(p['high'])}</td><td>{fmt(p['times_tolerance'], 3)}</td></tr>"
        for p in numbers["worst_pixels"]
    )
    body = f"""<h1>{name} against GL's equation: <span class="{verdict}">{verdict}</span></h1>
<p>Compared are the pixels where the rays through the pixel and its eight neighbours hit the same shape and no edge
across which the image may jump (a silhouette, a crease, a mesh's boundary) passes within {SUBPIXEL:g} pixel of
its centre. Tolerance, {html.escape(TOLERANCE)}.</p>
{table(rows)}
<div class="figures">{"".join(figures)}</div>
<h3>Furthest beyond the tolerance (pixel x, y from the top left; × tolerance: the kernel's distance from the middle
of the interval allowed, in half widths: beyond 1 is outside)</h3>
<table><tr><th>pixel</th><th>image RGB</th><th>kernel RGB</th><th>kernel allowed in</th><th>× tolerance</th></tr>
{worst}</table>
{_physical_section(numbers) if "physical" in numbers else ""}"""
    return document(f"run-bench compare-image: {check.image.path.name}", body)


def _plain(x: Any) -> Any:
    """JSON data with every float that is not a finite number as None (integers stay integers)."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


def write_report(folder: Path, check: ImageCheck) -> list[str]:
    """Write ``<scene>/*.png``, ``results.json`` and ``index.html`` into ``folder``; returns the names written."""
    numbers = check.numbers()
    (folder / check.stem).mkdir(parents=True, exist_ok=True)
    for name, rgb in scene_images(check).items():
        write_bytes(folder / check.stem / name, png_bytes(rgb))
    results = {
        "format": "run-bench-compare-image/1",
        "tolerance": TOLERANCE,
        "passed": numbers["passed"],
        "scene_stem": check.stem,
        **numbers,
    }
    write_text(folder / "results.json", json.dumps(_plain(results), indent=1, allow_nan=False) + "\n")
    write_text(folder / "index.html", page_html(check, numbers))
    return [check.stem, "results.json", "index.html"]
