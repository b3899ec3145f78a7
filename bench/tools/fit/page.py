"""The report page of ``run-bench fit``: one self-contained HTML page (no network) per fitted scene.

It shows the loss curve (the loss at each accepted iterate, log scale, with
the noise floor), the path-traced term beside GL's as configured, calibrated
and fitted (as a GL framebuffer shows them: clamped to [0, 1]), their signed
error maps on one shared scale (the Rec. 709 luminance of GL - physical, red
where GL is brighter), the parameters before and after with the reason each
was fitted, and the remaining loss as a share of the as-configured and the
calibrated ones.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from markupsafe import Markup

from bench.report import kit, svg
from bench.report.format import fmt
from bench.report.images import REC709, framebuffer_bytes
from bench.tools.fit.run import SceneFit

FITS = ("configured", "calibrated", "fitted")


def loss_curve(history: list[float], floor: float, width: int = 520, height: int = 260) -> Markup | None:
    """The loss per accepted iterate on a log axis, as inline SVG, with the noise floor dashed; None if the loss
    is 0 throughout."""
    values = [v for v in history if v > 0 and math.isfinite(v)]
    if not values:
        return None
    lo = math.floor(math.log10(min([*values, floor] if floor > 0 else values)))
    hi = max(math.ceil(math.log10(max(values))), lo + 1)
    left, right, top, bottom = 60, width - 10, 10, height - 35
    n = max(len(history) - 1, 1)
    x = svg.Axis(0, n, left, right)
    y = svg.Axis(10.0**lo, 10.0**hi, bottom, top, log=True)
    parts = []
    for e in range(lo, hi + 1):
        parts.append(svg.el("line", x1=left, x2=right, y1=y(10.0**e), y2=y(10.0**e), stroke="#ddd"))
        parts.append(svg.text(left - 4, y(10.0**e) + 4, f"1e{e}", "end"))
    if floor > 0:
        parts.append(svg.el("line", x1=left, x2=right, y1=y(floor), y2=y(floor), stroke="#c60", stroke_dasharray="5,4"))
        parts.append(svg.el("text", "noise floor", x=right, y=y(floor) - 4, text_anchor="end", fill="#c60"))
    points = " ".join(f"{x(i):.1f},{y(v):.1f}" for i, v in enumerate(history) if v > 0 and math.isfinite(v))
    parts.append(svg.el("polyline", points=points, fill="none", stroke="#236", stroke_width=2))
    parts.append(svg.text((left + right) / 2, height - 8, "iteration (0: the start)"))
    parts.append(svg.text(left, height - 8, "0", "start"))
    parts.append(svg.text(right, height - 8, str(n), "end"))
    return svg.root(width, height, "loss per iteration", "".join(parts))


def _value(v: Any) -> str:
    if isinstance(v, list):
        return "(" + ", ".join(fmt(c, 5) for c in v) + ")"
    return fmt(v, 6)


def _figures(result: SceneFit, size: int) -> tuple[list[kit.Figure], list[kit.Figure]]:
    """The renders (path traced, GL as configured, calibrated, fitted) and GL's signed error maps on one scale:
    the 99th percentile of the configured one's magnitudes."""
    images, hit = result.images, result.hit
    differences = {k: images[f"gl.{k}"].astype(np.float64) - images["physical"] for k in FITS}
    mags = np.abs((differences["configured"] @ REC709)[hit])
    top = float(np.percentile(mags, 99)) if mags.size and mags.max() > 0 else 1e-6
    label = "ΔY = Y(GL − physical); red: GL brighter"
    renders = [
        kit.figure(framebuffer_bytes(images["physical"]), f"path traced ({result.spp} spp)", size),
        *(kit.figure(framebuffer_bytes(images[f"gl.{k}"]), f"GL {k}", size) for k in FITS),
    ]
    errors = [kit.signed_figure(differences[k], hit, label, size, f"GL {k} − physical", top) for k in FITS]
    return renders, errors


def _losses(doc: dict[str, Any]) -> list[tuple[str, str, str, str]]:
    """The loss table's rows: GL as configured, calibrated and fitted, their loss, bias and share."""
    loss, bias = doc["loss"], doc["bias_percent"]
    fitted_share = (
        f"{fmt(loss['share_of_configured'], 3)} of configured, {fmt(loss['share_of_calibrated'], 3)} of calibrated"
    )
    return [
        (label, fmt(value, 4), f"{fmt(bias.get(key), 3)} %", share)
        for label, key, value, share in (
            ("as configured", "configured", loss["initial"], "1"),
            ("calibrated (one scale per light and ambient)", "calibrated", loss["calibrated"], ""),
            ("fitted", "fitted", loss["final"], fitted_share),
        )
    ]


def above_calibrated(doc: dict[str, Any]) -> str | None:
    """Why the fitted loss is above the calibrated one, when it is: the calibration moves what the fit held."""
    loss = doc["loss"]
    if loss["final"] is None or loss["calibrated"] is None or loss["final"] <= loss["calibrated"]:
        return None
    return (f"The fitted loss ({fmt(loss['final'], 4)}) is above the calibrated one ({fmt(loss['calibrated'], 4)}): "
            "the calibration scales every light's colour and the global ambient, and the fit moved only its "
            f"{len(doc['parameters'])} parameter(s); fit the colours and light_model.ambient too "
            "(--params) to reach it.")  # fmt: skip


def _parameters(doc: dict[str, Any]) -> list[tuple[str, str, str, str, str]]:
    """Per fitted key: how it was fitted, its value before and after, and why."""
    still = " (GL's image does not depend on it here: left as it was)"
    return [
        (name, p["kind"], _value(p["initial"]), _value(p["fitted"]),
         p["reason"] + ("" if p.get("moves_image", True) else still))
        for name, p in doc["parameters"].items()
    ]  # fmt: skip


def page_html(result: SceneFit, gl_calls: str) -> str:
    """The page as one HTML document."""
    doc = result.document()
    h, w = result.hit.shape
    renders, errors = _figures(result, kit.display_width(result.hit))
    return kit.render(
        "fit.html.j2",
        result=result,
        doc=doc,
        size=f"{w}x{h}",
        seconds=(fmt(doc["seconds"], 3), fmt(doc["seconds_per_iteration"], 3)),
        noise_floor=fmt(doc["loss"]["noise_floor"], 3),
        losses=_losses(doc),
        above_calibrated=above_calibrated(doc),
        curve=loss_curve(doc["loss"]["history"], doc["loss"]["noise_floor"]),
        renders=renders,
        errors=errors,
        parameters=_parameters(doc),
        gl_calls=gl_calls,
    )
