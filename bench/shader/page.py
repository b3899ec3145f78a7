"""The report of ``run-bench shader``: per scene PNGs, and one self-contained HTML page with the numbers.

Images: ``shader.png`` (what the shader wrote) and ``kernel.png`` (GL's equation
per fragment), both as a GL framebuffer shows them (clamped to [0, 1], no sRGB
curve); ``difference.png``, the Rec. 709 luminance of shader − kernel on the
compared pixels on a diverging scale (red: the shader is brighter), symmetric
about 0 and scaled to the largest difference, other pixels grey; ``outside.png``,
where they differ: the pixels beyond the tolerance in magenta over the kernel's
image in grey, pixels not compared (edges, background) dark; with ``--physical``
also ``physical.png``.  The page inlines all of them.
"""

from __future__ import annotations

import html
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from bench.files import write_bytes, write_text
from bench.report.format import fmt
from bench.report.images import DIVERGING, REC709, apply_lut, colour_bar, framebuffer_bytes, png_bytes, png_data_uri
from bench.shader.check import TOLERANCE, ShaderCheck

NOT_COMPARED = np.array([32, 36, 44], np.uint8)
OUTSIDE = np.array([255, 0, 200], np.uint8)


def signed_map(check: ShaderCheck) -> tuple[np.ndarray, float]:
    """The signed luminance difference as an (H, W, 3) uint8 image, and the magnitude at the ends of its scale."""
    dy = (np.nan_to_num(check.shader.astype(np.float64) - check.kernel, nan=0.0)) @ REC709
    inside = check.interior
    top = float(np.abs(dy[inside]).max()) if inside.any() else 0.0
    top = top if top > 0 else 1e-6  # an exact match still gets a scale
    rgb = apply_lut(dy, -top, top, DIVERGING)
    rgb[~inside] = 128
    return rgb, top


def outside_map(check: ShaderCheck) -> np.ndarray:
    """The pixels beyond the tolerance in magenta, the others compared as the kernel's luminance in grey."""
    grey = np.clip(check.kernel @ REC709, 0.0, 1.0)
    rgb = np.repeat(np.round(64 + 128 * grey)[..., None], 3, axis=-1).astype(np.uint8)
    rgb[~check.interior] = NOT_COMPARED
    rgb[check.outside] = OUTSIDE
    return rgb


def scene_images(check: ShaderCheck) -> dict[str, np.ndarray]:
    """The scene's PNG images by file name, as (H, W, 3) uint8 arrays."""
    images = {
        "shader.png": framebuffer_bytes(check.shader),
        "kernel.png": framebuffer_bytes(check.kernel),
        "difference.png": signed_map(check)[0],
        "outside.png": outside_map(check),
    }
    if check.physical is not None:
        images["physical.png"] = framebuffer_bytes(check.physical.mean)
    return images


def write_scene(folder: Path, check: ShaderCheck) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name, rgb in scene_images(check).items():
        write_bytes(folder / name, png_bytes(rgb))


def _share(x: float | None) -> str:
    """A share as a percentage; None (nothing compared) as "n/a"."""
    return fmt(None) if x is None else f"{100.0 * x:.2f} %"


def _rgb(values: Sequence[float | None]) -> str:
    return "(" + ", ".join(fmt(v, 6) for v in values) + ")"


def _figure(uri: str, caption: str, width: int, extra: str = "") -> str:
    return (f'<figure style="width:{width}px"><img src="{uri}" width="{width}" alt="{html.escape(caption)}">'
            f"{extra}<figcaption>{html.escape(caption)}</figcaption></figure>")  # fmt: skip


def _scene_section(check: ShaderCheck, numbers: dict) -> str:
    width = max(160, min(320, check.kernel.shape[1] * 2))
    images = scene_images(check)
    _, top = signed_map(check)
    bar = colour_bar(DIVERGING, -top, top, "ΔY = Y(shader − kernel); red: the shader is brighter")
    verdict = "matches" if numbers["passed"] else "differs"
    rows = [
        ("pixels compared (interior)", f"{numbers['interior_pixels']} of {numbers['visible_pixels']} visible"),
        ("max |shader − kernel|", fmt(numbers["max_abs_difference"], 3)),
        ("RMSE", fmt(numbers["rmse"], 3)),
        ("mean signed difference", fmt(numbers["mean_signed_difference"], 3)),
        ("within tolerance", f"{_share(numbers['within_tolerance'])} ({numbers['pixels_outside']} outside)"),
        ("not a finite number", str(numbers["non_finite_pixels"])),
        ("specular", numbers["specular"]),
    ]
    figures = [
        _figure(png_data_uri(images["shader.png"]), "shader (Mesa)", width),
        _figure(png_data_uri(images["kernel.png"]), "kernel (GL's equation per fragment)", width),
        _figure(png_data_uri(images["difference.png"]), bar.label, width,
                f'<div class="bar"><img src="{bar.strip}" width="{width}" height="10" alt="">'
                + "".join(f"<span>{html.escape(t)}</span>" for t in bar.ticks) + "</div>"),
        _figure(png_data_uri(images["outside.png"]), "beyond the tolerance (magenta)", width),
    ]  # fmt: skip
    physical = numbers.get("physical")
    if physical is not None:
        figures.append(_figure(png_data_uri(images["physical.png"]), f"path traced, {physical['spp']} spp", width))
        for who in ("shader", "kernel"):
            rows.append((f"{who} − path traced: bias, RMSE",
                         f"{fmt(physical[who]['bias_percent'], 3)} %, {fmt(physical[who]['rmse'], 3)}"))  # fmt: skip
        rows.append(
            ("path-traced mean", f"{fmt(physical['physical_mean'], 4)} ± {fmt(physical['physical_mean_stderr'], 2)}")
        )
    table = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(str(v))}</td></tr>" for k, v in rows)
    worst = "".join(
        f"<tr><td>({p['x']}, {p['y']})</td><td>{_rgb(p['shader'])}</td><td>{_rgb(p['kernel'])}</td>"
        f"<td>{fmt(p['times_tolerance'], 3)}</td></tr>"
        for p in numbers["worst_pixels"]
    )
    return f"""<section id="{html.escape(check.stem)}">
<h2>{html.escape(check.stem)}: {html.escape(check.scene.name)} <span class="{verdict}">{verdict}</span></h2>
<table>{table}</table>
<div class="figures">{"".join(figures)}</div>
<h3>Furthest from the kernel (pixel x, y from the top left)</h3>
<table><tr><th>pixel</th><th>shader RGB</th><th>kernel RGB</th><th>× tolerance</th></tr>{worst}</table>
</section>"""


STYLE = """body{font-family:sans-serif;margin:2em;max-width:1400px;color:#222}
table{border-collapse:collapse;margin:.5em 0}th,td{border:1px solid #ccc;padding:.2em .6em;text-align:left}
.figures{display:flex;flex-wrap:wrap;gap:1em}figure{margin:0}img{image-rendering:pixelated}
.bar{display:flex;justify-content:space-between;flex-wrap:wrap;font-size:.8em}.bar img{flex-basis:100%}
figcaption{font-size:.9em}
.matches{color:#080}.differs{color:#c00}pre{background:#f4f4f4;padding:1em;overflow:auto}"""


def page_html(checks: Sequence[ShaderCheck], numbers: Sequence[dict], shader_path: str, source: str) -> str:
    """The whole report as one self-contained HTML page."""
    passed = all(n["passed"] for n in numbers)
    summary = "".join(
        f'<tr><td><a href="#{html.escape(c.stem)}">{html.escape(c.stem)}</a></td><td>{n["interior_pixels"]}</td>'
        f"<td>{fmt(n['max_abs_difference'], 3)}</td><td>{fmt(n['rmse'], 3)}</td>"
        f"<td>{_share(n['within_tolerance'])}</td><td>{'matches' if n['passed'] else 'differs'}</td></tr>"
        for c, n in zip(checks, numbers)
    )
    sections = "\n".join(_scene_section(c, n) for c, n in zip(checks, numbers))
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>run-bench shader: {html.escape(shader_path)}</title>
<style>{STYLE}</style></head><body>
<h1>{html.escape(shader_path)} against GL's equation: {"matches" if passed else "differs"}</h1>
<p>The fragment shader ran under Mesa ({html.escape(mesa_version())}) with the testbench's vertex shader; the
kernel's image is GL 2.1's lighting equation per fragment with each scene's light model. Tolerance,
{html.escape(TOLERANCE)}. Interior pixels: GL and the camera rays see the same triangle there and at all eight
neighbours (edge rules differ).</p>
<table><tr><th>scene</th><th>pixels compared</th><th>max |Δ|</th><th>RMSE</th><th>within tolerance</th>
<th>verdict</th></tr>{summary}</table>
{sections}
<details><summary>The shader</summary><pre>{html.escape(source)}</pre></details>
</body></html>
"""


def mesa_version() -> str:
    from bench.gl.mesa import mesa_info

    info = mesa_info()
    return f"{info['GL_RENDERER']}, {info['GL_VERSION']}"


def write_report(folder: Path, checks: Sequence[ShaderCheck], shader_path: str, source: str) -> list[str]:
    """Write every scene folder, ``results.json`` and ``index.html`` into ``folder``; returns the names written."""
    numbers = [c.numbers() for c in checks]
    for check in checks:
        write_scene(folder / check.stem, check)
    results = {
        "format": "run-bench-shader/1",
        "shader": shader_path,
        "tolerance": TOLERANCE,
        "passed": all(n["passed"] for n in numbers),
        "scenes": {c.stem: n for c, n in zip(checks, numbers)},
    }
    write_text(folder / "results.json", json.dumps(results, indent=1) + "\n")
    write_text(folder / "index.html", page_html(checks, numbers, shader_path, source))
    return [*(c.stem for c in checks), "results.json", "index.html"]
