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

import html
import math

import numpy as np

from bench.fit.run import SceneFit
from bench.report.format import fmt
from bench.report.images import DIVERGING, REC709, apply_lut, colour_bar, framebuffer_bytes, png_data_uri

STYLE = """body{font-family:sans-serif;margin:2em;max-width:1400px;color:#222}
table{border-collapse:collapse;margin:.5em 0}th,td{border:1px solid #ccc;padding:.2em .6em;text-align:left}
.figures{display:flex;flex-wrap:wrap;gap:1em}figure{margin:0}img{image-rendering:pixelated}
.bar{display:flex;justify-content:space-between;flex-wrap:wrap;font-size:.8em}.bar img{flex-basis:100%}
figcaption{font-size:.9em}svg text{font-size:11px}pre{background:#f4f4f4;padding:1em;overflow:auto}"""


def loss_curve(history: list[float], floor: float, width: int = 520, height: int = 260) -> str:
    """The loss per accepted iterate on a log axis, as inline SVG, with the noise floor dashed."""
    values = [v for v in history if v > 0 and math.isfinite(v)]
    if not values:
        return "<p>No loss curve: the loss is 0 throughout.</p>"
    lo = math.log10(min([*values, floor] if floor > 0 else values))
    hi = math.log10(max(values))
    lo = math.floor(lo)
    hi = max(math.ceil(hi), lo + 1)
    left, right, top, bottom = 60, width - 10, 10, height - 35
    n = max(len(history) - 1, 1)

    def x(i: float) -> float:
        return left + (right - left) * i / n

    def y(v: float) -> float:
        return bottom - (bottom - top) * (math.log10(v) - lo) / (hi - lo)

    points = " ".join(f"{x(i):.1f},{y(v):.1f}" for i, v in enumerate(history) if v > 0 and math.isfinite(v))
    grid = "".join(
        f'<line x1="{left}" x2="{right}" y1="{y(10.0**e):.1f}" y2="{y(10.0**e):.1f}" stroke="#ddd"/>'
        f'<text x="{left - 4}" y="{y(10.0**e) + 4:.1f}" text-anchor="end">1e{e}</text>'
        for e in range(lo, hi + 1)
    )
    floor_line = (
        f'<line x1="{left}" x2="{right}" y1="{y(floor):.1f}" y2="{y(floor):.1f}" stroke="#c60" stroke-dasharray="5,4"/>'
        f'<text x="{right}" y="{y(floor) - 4:.1f}" text-anchor="end" fill="#c60">noise floor</text>'
        if floor > 0
        else ""
    )
    return (
        f'<svg width="{width}" height="{height}" role="img" xmlns="http://www.w3.org/2000/svg">'
        f"<title>loss per iteration</title>{grid}{floor_line}"
        f'<polyline points="{points}" fill="none" stroke="#236" stroke-width="2"/>'
        f'<text x="{(left + right) / 2}" y="{height - 8}" text-anchor="middle">iteration (0: the start)</text>'
        f'<text x="{left}" y="{height - 8}">0</text><text x="{right}" y="{height - 8}" text-anchor="end">{n}</text>'
        "</svg>"
    )


def _figure(uri: str, caption: str, width: int, extra: str = "") -> str:
    return (f'<figure style="width:{width}px"><img src="{uri}" width="{width}" alt="{html.escape(caption)}">'
            f"{extra}<figcaption>{html.escape(caption)}</figcaption></figure>")  # fmt: skip


def _value(v) -> str:
    if isinstance(v, list):
        return "(" + ", ".join(fmt(c, 5) for c in v) + ")"
    return fmt(v, 6)


def page_html(result: SceneFit, gl_calls: str) -> str:
    """The page as one HTML document."""
    doc = result.document()
    images, hit = result.images, result.hit
    h, w = hit.shape
    size = max(160, min(320, 2 * w))
    signed = {k: (images[f"gl.{k}"].astype(np.float64) - images["physical"]) @ REC709
              for k in ("configured", "calibrated", "fitted")}  # fmt: skip
    mags = np.abs(signed["configured"][hit])
    top = float(np.percentile(mags, 99)) if mags.size and mags.max() > 0 else 1e-6
    maps = {}
    for k, dy in signed.items():
        rgb = apply_lut(dy, -top, top, DIVERGING)
        rgb[~hit] = 128
        maps[k] = png_data_uri(rgb)
    bar = colour_bar(DIVERGING, -top, top, "ΔY = Y(GL − physical); red: GL brighter", clipped=True)
    bar_html = (f'<div class="bar"><img src="{bar.strip}" width="{size}" height="10" alt="">'
                + "".join(f"<span>{html.escape(t)}</span>" for t in bar.ticks) + "</div>")  # fmt: skip
    loss = doc["loss"]
    renders = [
        _figure(png_data_uri(framebuffer_bytes(images["physical"])), f"path traced ({result.spp} spp)", size),
        *(_figure(png_data_uri(framebuffer_bytes(images[f"gl.{k}"])), f"GL {k}", size)
          for k in ("configured", "calibrated", "fitted")),
    ]  # fmt: skip
    errors = [_figure(maps[k], f"GL {k} − physical", size, bar_html) for k in ("configured", "calibrated", "fitted")]
    rows = "".join(
        f"<tr><td><code>{html.escape(name)}</code></td><td>{html.escape(p['kind'])}</td>"
        f"<td>{_value(p['initial'])}</td><td>{_value(p['fitted'])}</td><td>{html.escape(p['reason'])}"
        + ("" if p.get("moves_image", True) else " (GL's image does not depend on it here: left as it was)")
        + "</td></tr>"
        for name, p in doc["parameters"].items()
    )
    bias = doc["bias_percent"]
    losses = "".join(
        f"<tr><th>{label}</th><td>{fmt(value, 4)}</td><td>{fmt(bias.get(key), 3)} %</td><td>{share}</td></tr>"
        for label, key, value, share in (
            ("as configured", "configured", loss["initial"], "1"),
            ("calibrated (one scale per light and ambient)", "calibrated", loss["calibrated"], ""),
            ("fitted", "fitted", loss["final"],
             f"{fmt(loss['share_of_configured'], 3)} of configured, {fmt(loss['share_of_calibrated'], 3)} of "
             "calibrated"),
        )
    )  # fmt: skip
    converged = "converged" if doc["converged"] else "did not converge"
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>run-bench fit: {html.escape(result.stem)}</title>
<style>{STYLE}</style></head><body>
<h1>{html.escape(result.stem)}: the GL settings that best imitate the path-traced {html.escape(result.term)}</h1>
<p>{html.escape(result.scene.name)}. Fitted through the GL kernel in AD mode: {len(doc["parameters"])} parameter(s),
{doc["parameters_chosen"]}; {doc["iterations"]} iterations ({doc["evaluations"]} evaluations), {converged}
({html.escape(doc["message"])}), {fmt(doc["seconds"], 3)} s, {fmt(doc["seconds_per_iteration"], 3)} s per iteration,
{w}x{h} pixels, {result.spp} spp, seed {result.seed}.</p>
<p>Loss: {html.escape(loss["definition"])}. Noise floor (what GL equal to the path tracer's expectation would score):
{fmt(loss["noise_floor"], 3)}.</p>
<table><tr><th>GL</th><th>loss</th><th>bias (mean GL − physical)</th><th>share</th></tr>{losses}</table>
<h2>Loss per iteration</h2>
{loss_curve(loss["history"], loss["noise_floor"])}
<h2>Images ({html.escape(result.term)})</h2>
<div class="figures">{"".join(renders)}</div>
<h2>Error maps, one scale</h2>
<div class="figures">{"".join(errors)}</div>
<h2>Parameters</h2>
<table><tr><th>key</th><th>fitted as</th><th>initial</th><th>fitted</th><th>why</th></tr>{rows}</table>
<p>The fitted scene is <a href="fitted.toml">fitted.toml</a> (<code>run-bench fitted.toml</code> compares it with
physical light); the GL 2.1 calls that set the values are <a href="gl-calls.c">gl-calls.c</a>:</p>
<pre>{html.escape(gl_calls)}</pre>
</body></html>
"""
