"""The report of ``run-bench shader``: per scene PNGs, and one self-contained HTML page with the numbers.

Images: ``shader.png`` (what the shader wrote) and ``kernel.png`` (GL's equation
per fragment), both as a GL framebuffer shows them (clamped to [0, 1], no sRGB
curve); ``difference.png``, the Rec. 709 luminance of shader − kernel on the
compared pixels on a diverging scale (red: the shader is brighter), symmetric
about 0 and scaled to the largest difference, other pixels grey; ``outside.png``,
where they differ: the pixels beyond the tolerance in magenta over the kernel's
image in grey, pixels not compared (edges, background) dark; with ``--physical``
also ``physical.png``.  The page (the template ``shader.html.j2`` of
``bench.report.kit``) inlines all of them.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bench.base.files import write_bytes, write_text
from bench.report import kit
from bench.report.format import fmt, share
from bench.report.images import framebuffer_bytes, png_bytes
from bench.tools.shader.check import ShaderCheck, tolerance_text


def _difference(check: ShaderCheck) -> np.ndarray:
    return check.shader.astype(np.float64) - check.kernel


def scene_images(check: ShaderCheck) -> dict[str, np.ndarray]:
    """The scene's PNG images by file name, as (H, W, 3) uint8 arrays."""
    images = {
        "shader.png": framebuffer_bytes(check.shader),
        "kernel.png": framebuffer_bytes(check.kernel),
        "difference.png": kit.signed_map(_difference(check), check.interior)[0],
        "outside.png": kit.beyond_map(check.kernel, check.interior, check.outside),
    }
    if check.physical is not None:
        images["physical.png"] = framebuffer_bytes(check.physical.mean)
    return images


def write_scene(folder: Path, check: ShaderCheck) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name, rgb in scene_images(check).items():
        write_bytes(folder / name, png_bytes(rgb))


def _rows(numbers: dict[str, Any]) -> list[tuple[str, str]]:
    """The scene's figures as (name, value) rows."""
    rows = [
        ("pixels compared (interior)", f"{numbers['interior_pixels']} of {numbers['visible_pixels']} visible"),
        ("max |shader − kernel|", fmt(numbers["max_abs_difference"], 3)),
        ("RMSE", fmt(numbers["rmse"], 3)),
        ("mean signed difference", fmt(numbers["mean_signed_difference"], 3)),
        ("within tolerance", f"{share(numbers['within_tolerance'])} ({numbers['pixels_outside']} outside)"),
        ("not a finite number", str(numbers["non_finite_pixels"])),
        ("specular", str(numbers["specular"])),
    ]
    physical = numbers.get("physical")
    if physical is not None:
        for who in ("shader", "kernel"):
            rows.append((f"{who} − path traced: bias, RMSE",
                         f"{fmt(physical[who]['bias_percent'], 3)} %, {fmt(physical[who]['rmse'], 3)}"))  # fmt: skip
        rows.append(
            ("path-traced mean", f"{fmt(physical['physical_mean'], 4)} ± {fmt(physical['physical_mean_stderr'], 2)}")
        )
    return rows


def _scene_view(check: ShaderCheck, numbers: dict[str, Any]) -> dict[str, Any]:
    """What a scene's section shows."""
    width = kit.display_width(check.kernel)
    images = scene_images(check)
    label = "ΔY = Y(shader − kernel); red: the shader is brighter"
    figures = [
        kit.figure(images["shader.png"], "shader (Mesa)", width),
        kit.figure(images["kernel.png"], "kernel (GL's equation per fragment)", width),
        kit.signed_figure(_difference(check), check.interior, label, width),
        kit.figure(images["outside.png"], kit.BEYOND, width),
    ]
    physical = numbers.get("physical")
    if physical is not None:
        figures.append(kit.figure(images["physical.png"], f"path traced, {physical['spp']} spp", width))
    return {
        "stem": check.stem,
        "scene": check.scene.name,
        "passed": numbers["passed"],
        "rows": _rows(numbers),
        "figures": figures,
        "worst": kit.worst_table(numbers["worst_pixels"], "shader"),
    }


def page_html(checks: Sequence[ShaderCheck], numbers: Sequence[dict], shader_path: str, source: str) -> str:
    """The whole report as one self-contained HTML page."""
    summary = [
        (c.stem, n["interior_pixels"], fmt(n["max_abs_difference"], 3), fmt(n["rmse"], 3),
         share(n['within_tolerance']), n["passed"])
        for c, n in zip(checks, numbers)
    ]  # fmt: skip
    return kit.render(
        "shader.html.j2",
        shader_path=shader_path,
        passed=all(n["passed"] for n in numbers),
        mesa=mesa_version(),
        tolerance=tolerance_text(checks),
        summary=summary,
        scenes=[_scene_view(c, n) for c, n in zip(checks, numbers)],
        source=source,
    )


def mesa_version() -> str:
    from bench.opengl.mesa import mesa_info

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
        "tolerance": tolerance_text(checks),
        "passed": all(n["passed"] for n in numbers),
        "scenes": {c.stem: n for c, n in zip(checks, numbers)},
    }
    write_text(folder / "results.json", json.dumps(results, indent=1) + "\n")
    write_text(folder / "index.html", page_html(checks, numbers, shader_path, source))
    return [*(c.stem for c in checks), "results.json", "index.html"]
