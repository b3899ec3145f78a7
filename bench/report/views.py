"""View models: everything a page shows, already formatted, handed to the templates."""

from __future__ import annotations

import base64
import functools
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np

from bench.laws import DEFAULT_LAW, DISTANCE_LAWS
from bench.report.budget import budget_bar
from bench.report.charts import falloff_charts, ladder_chart
from bench.report.format import NA, compact, fmt, fmt_pm, number, script_json, shown
from bench.report.images import (
    as_rgb,
    error_maps,
    flip_error_map,
    framebuffer_bytes,
    in_parallel,
    pack_floats,
    png_data_uri,
    shrink,
)
from bench.results.document import Results, SceneResult
from bench.results.model import EquivalenceResult, FalloffAnalysis, Measured, SceneParameters, TermMetrics
from bench.scene.model import to_plain

# Terms in the order they are shown: the total first, then its parts, then physical-only ones.
SHOWN_TERMS = ("total", "calibrated", "emission", "ambient", "diffuse", "specular", "indirect")
TERM_LABELS = {
    "total": "Total",
    "calibrated": "Total, GL calibrated (light colours scaled) against the physical total",
    "emission": "Emission",
    "ambient": "Ambient",
    "diffuse": "Diffuse",
    "specular": "Specular",
    "indirect": "Indirect light (physical only)",
}
# Metric rows of the per-term table: key in results, label (with unit).
METRICS = (
    ("rmse", "RMSE"),
    ("relmse", "relMSE"),
    ("smape", "SMAPE"),
    ("bias_percent", "bias (%)"),
    ("psnr_db", "PSNR (dB)"),
    ("ciede2000_mean", "CIEDE2000 mean"),
    ("ciede2000_p95", "CIEDE2000 95th percentile"),
    ("flip_mean", "FLIP mean"),
)
PANEL_PX = 256  # CSS width of an image panel
THUMB_PX = 160  # largest side of an index thumbnail, in image pixels


def _badge(passed: bool | None, yes: str = "pass", no: str = "fail") -> dict[str, str]:
    if passed is True:
        return {"text": yes, "cls": "ok"}
    if passed is False:
        return {"text": no, "cls": "bad"}
    return {"text": NA, "cls": "na"}


def _verdict(term: TermMetrics | None) -> dict[str, str]:
    if term is None:
        return {"text": NA, "cls": "na"}
    if term.significance.verdict in ("within noise", "equal"):
        return {"text": term.significance.verdict, "cls": "ok"}
    return {"text": "significant", "cls": "warn"}


def _kv_rows(d: Mapping[str, Any]) -> list[tuple[str, str]]:
    return [(str(k), compact(v)) for k, v in d.items()]


def _pm(m: Measured | None) -> str:
    return NA if m is None else fmt_pm(m.value, m.stderr)


def headline(scene: SceneResult) -> dict[str, Any]:
    """The numbers on a scene's card and page head: the total's calibrated and as-configured bias, CIEDE2000, FLIP."""
    total = (scene.metrics or {}).get("total")
    calibrated = scene.calibration.metrics.get("total") if scene.calibration else None
    return {
        "calibrated_bias": _pm(calibrated and calibrated.bias_percent),
        "summary": scene.summary,
        "ciede2000": _pm(total and total.ciede2000_mean),
        "flip": _pm(total and total.flip_mean),
        "bias": _pm(total and total.bias_percent),
        "verdict": _verdict(total),
        "equivalence": _badge(scene.equivalence.passed),
    }


def _term_order(keys: Iterable[str]) -> list[str]:
    keys = list(dict.fromkeys(keys))
    return [t for t in SHOWN_TERMS if t in keys] + sorted(k for k in keys if k not in SHOWN_TERMS)


def _image_terms(imgs: Mapping[str, Any]) -> list[str]:
    return _term_order(k.split(".")[1] for k in imgs if k.count(".") >= 1 and k.split(".")[0] in ("gl", "phys"))


def metrics_table(metrics: dict[str, TermMetrics] | None) -> dict[str, Any]:
    """The per-term metric table: one column per term, one row per metric, value ± standard error."""
    if not metrics:
        return {"terms": [], "rows": []}
    terms = _term_order(metrics)
    cols = [metrics[t] for t in terms]
    rows: list[dict[str, Any]] = []
    for key, label in METRICS:
        rows.append({"label": label, "cells": [_pm(getattr(c, key)) for c in cols]})
    rows.append({"label": "rmse_noise_floor", "cells": [fmt_pm(c.rmse_noise_floor) for c in cols]})
    for key, label in (("mse_noise_corrected", "MSE, noise-corrected"),
                       ("relmse_noise_corrected", "relMSE, noise-corrected")):  # fmt: skip
        rows.append({"label": label, "cells": [_pm(getattr(c, key)) for c in cols]})
    for key, label in (("rmse", "RMSE per channel (R, G, B)"), ("bias_percent", "bias % per channel (R, G, B)")):
        rows.append({"label": label, "cells": [", ".join(fmt(v, 3) for v in getattr(c.per_channel, key))
                                               for c in cols]})  # fmt: skip
    rows.append({"label": "verdict", "badges": [_verdict(c) for c in cols]})
    pixel, mean = [], []
    for c in cols:
        pt, mt = c.significance.pixel_test, c.significance.mean_test
        pixel.append({"text": f"{100 * pt.fraction_passed:.2f} % of pixels pass (|z| ≤ {fmt(pt.threshold, 3)})",
                      "badge": _badge(pt.passed, "passed", "failed")})  # fmt: skip
        z = fmt(mt.z, 3)
        mean.append({"text": f"z = {z}" if z != NA else NA, "badge": _badge(mt.passed, "passed", "failed")})
    rows.append({"label": "per-pixel z-test", "tests": pixel})
    rows.append({"label": "image-mean z-test", "tests": mean})
    return {"terms": [TERM_LABELS.get(t, t) for t in terms], "rows": rows}


def equivalence_view(eq: EquivalenceResult) -> dict[str, Any]:
    checks = [
        {
            "term": c.term,
            "badge": _badge(c.passed),
            "max_rel_error": fmt(c.max_rel_error, 3),
            "compared": compact(c.compared),
            "excluded": compact(c.excluded),
            "detail": c.detail,
        }
        for c in eq.checks
    ]
    return {"badge": _badge(eq.passed), "checks": checks}


def falloff_views(falloff: list[FalloffAnalysis]) -> list[dict[str, Any]]:
    """Per positional light: its two charts and a table of the configured and fitted coefficients."""

    def coefficients(obj: Any, keys: Sequence[str] = ("kc", "kl", "kq")) -> str:
        return ", ".join(f"{k} = {fmt(getattr(obj, k), 4)}" for k in keys)

    def places(found: Sequence[Any], show: Any) -> str:
        return ", ".join(show(v) for v in found) or "nowhere in range"

    views = []
    for entry in falloff:
        attenuation, ratio = falloff_charts(entry)
        fit, scale = entry.fit_keep_kc, entry.fit_intensity
        lo, hi = entry.distance_range
        rms = [f"rms relative error {fmt(d.rms_rel_error, 3)}" if d is not None else "" for d in (fit, scale)]
        gl_law = entry.law == DEFAULT_LAW
        configured = coefficients(entry) if gl_law else DISTANCE_LAWS[entry.law].DESCRIPTION
        rows = [
            ("configured attenuation" if gl_law else "the light's law", configured),
            ("distance range", f"{fmt(lo, 4)} – {fmt(hi, 4)}"),
            ("curves cross at d =", places(entry.crossings, lambda c: fmt(c, 4))),
            ("within 10 % for d in", places(entry.within_10_percent, lambda w: f"[{fmt(w[0], 4)}, {fmt(w[1], 4)}]")),
            *([("best fit keeping kc", f"{coefficients(fit)}; {rms[0]}")] if fit is not None else []),
            ("best intensity scale alone", f"{coefficients(scale, ('scale',))}; {rms[1]}"),
        ]
        if entry.measured is not None:
            m = entry.measured
            what = "measured exponent p in L ~ C cos spot / d^p"
            rows.append((f"{what}, path traced", f"{fmt(m.physical_exponent, 6)} ± {fmt(m.physical_stderr, 2)}"))
            rows.append((f"{what}, GL", f"{fmt(m.gl_exponent, 6)} ± {fmt(m.gl_stderr, 2)}"))
            local = f"{fmt(m.gl_local_exponent[0], 4)} – {fmt(m.gl_local_exponent[1], 4)}"
            rows.append(("GL's own attenuation over the same pixels",
                         f"regression {fmt(m.gl_predicted_exponent, 6)}; d ln q / d ln d from {local}"))  # fmt: skip
            rows.append(("fitted", f"{m.pixels} pixels, {m.materials} material(s), one constant each"))
        elif entry.measured_note:
            rows.append(("measured exponent", f"not measured: {entry.measured_note}"))
        views.append({"title": f"Light {entry.light}", "attenuation": attenuation, "ratio": ratio, "rows": rows})
    return views


def calibration_view(scene: SceneResult) -> dict[str, Any] | None:
    """The calibrated figures: the fitted scales, what they mean as GL colours and physical intensities, metrics."""
    cal = scene.calibration
    if cal is None:
        return None

    def colour(c: Sequence[float | None]) -> str:
        return "(" + ", ".join(fmt(v, 4) for v in c) + ")"

    rows = [
        {
            "what": f"light {light.light}" + ("" if light.lights_anything else " (lights nothing visible)"),
            "scale": fmt_pm(light.scale, light.stderr),
            "gl": f"diffuse {colour(light.gl_diffuse)}, specular {colour(light.gl_specular)}",
            "physical": f"intensity {colour(light.physical_intensity)}",
        }
        for light in cal.lights
    ]
    a = cal.ambient
    rows.append({"what": "global ambient", "scale": fmt_pm(a.scale, a.stderr), "gl": f"ambient {colour(a.gl_ambient)}",
                 "physical": f"environment radiance {colour(a.environment_radiance)}"})  # fmt: skip
    return {"method": cal.method, "rows": rows, "metrics": metrics_table(cal.metrics)}


def opengl_view(scene: SceneResult, imgs: Mapping[str, Any]) -> dict[str, Any]:
    """Real OpenGL (Mesa) against the kernel: the numbers, both images and the map of Mesa - kernel."""
    check = scene.opengl
    rows = [("renderer", check.renderer)]
    if not check.compared:
        rows.append(("not compared", check.reason))
        return {"rows": rows, "figures": [], "badge": _badge(None)}
    rows += [
        ("interior pixels compared", compact(check.interior_pixels)),
        ("within tolerance", f"{100 * check.within_tolerance:.2f} %" if check.within_tolerance is not None else NA),
        ("max |Mesa - kernel|", fmt(check.max_abs_difference, 3)),
    ]
    figures = []
    mesa, kernel = as_rgb(imgs.get("opengl.mesa")), as_rgb(imgs.get("gl.total"))
    if mesa is not None and kernel is not None and mesa.shape == kernel.shape:
        for label, rgb in (("Mesa (real OpenGL)", mesa), ("the kernel", kernel)):
            figures.append({"label": label, "src": png_data_uri(framebuffer_bytes(shrink(rgb, 2 * THUMB_PX))),
                            "bar": None})  # fmt: skip
        signed, _ = error_maps(mesa.astype(np.float64) - kernel)  # the map's "GL" is Mesa, its "physical" the kernel
        figures.append({"label": "Mesa − kernel, signed", "src": signed.uri, "bar": signed.bar})
    return {"rows": rows, "figures": figures, "badge": _badge(check.passed, "match", "differ")}


def ladder_rows(ladder: Any) -> list[dict[str, Any]]:
    """The ladder's table: kind, contribution ± error, share of the physical mean, verdict, per rung."""
    rows, running = [], 0.0
    for i, step in enumerate(ladder.steps):
        running = step.value if i == 0 else running + step.contribution
        amount = step.value if i == 0 else step.contribution
        verdict = {"text": step.verdict, "cls": "warn" if step.verdict == "significant" else "ok"}
        rows.append({"name": step.name, "kind": step.kind, "step": fmt_pm(amount, step.stderr),
                     "percent": fmt(step.percent_of_physical, 3) if i else "", "running": fmt(running),
                     "verdict": verdict if i else {"text": "", "cls": "na"}})  # fmt: skip
    total = ladder.total_difference
    rows.append({"name": "total difference (measured)", "kind": "", "step": fmt_pm(total.value, total.stderr),
                 "percent": "", "running": "", "verdict": {"text": "", "cls": "na"}})  # fmt: skip
    return rows


def parameter_tables(params: SceneParameters) -> list[dict[str, Any]]:
    """The scene's parameters as tables: a field/value table per object, a column per item for lists."""
    tables = []
    for key in SceneParameters.model_fields:
        value = to_plain(getattr(params, key))
        if isinstance(value, Mapping):
            tables.append({"title": key, "columns": ["value"], "rows": [(k, [v]) for k, v in _kv_rows(value)]})
        elif value:
            fields = list(dict.fromkeys(str(k) for item in value for k in item))
            rows = [(f, [compact(item[f]) if f in item else "" for item in value]) for f in fields]
            tables.append({"title": key, "columns": [f"[{i}]" for i in range(len(value))], "rows": rows})
    return tables


def image_views(imgs: Mapping[str, Any]) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Per term: which panels to show and their error maps; and the float data for the page's script."""
    flip = as_rgb(imgs.get("flip.total"))  # (H, W) data comes back as three equal channels
    flip_arr = None if flip is None else flip[..., 0]
    views, data = [], {"terms": {}, "flip": pack_floats(flip_arr) if flip_arr is not None else None}
    pending: dict[tuple[str, str], np.ndarray] = {}  # packed at the end with the error maps, on every core
    signed_maps: dict[str, np.ndarray] = {}
    for term in _image_terms(imgs):
        gl, phys = as_rgb(imgs.get(f"gl.{term}")), as_rgb(imgs.get(f"phys.{term}"))
        stderr = as_rgb(imgs.get(f"phys.{term}.stderr"))
        same = gl is not None and phys is not None and gl.shape == phys.shape
        signed = as_rgb(imgs.get(f"signed.{term}"))
        if signed is None and same:
            signed = gl - phys
        if signed is not None:
            signed_maps[term] = signed
        ref = phys if phys is not None else gl
        has_flip = term == "total" and flip_arr is not None and ref is not None and flip_arr.shape == ref.shape[:2]
        if stderr is not None and (ref is None or stderr.shape != ref.shape):
            stderr = None
        data["terms"][term] = {"gl": None, "phys": None, "stderr": None, "flip": has_flip}
        pending.update({(term, k): a for k, a in (("gl", gl), ("phys", phys), ("stderr", stderr)) if a is not None})
        h, w = ref.shape[:2] if ref is not None else (1, 1)
        views.append(
            {
                "term": term,
                "label": TERM_LABELS.get(term, term),
                "width": w,
                "height": h,
                "css_height": round(PANEL_PX * h / w),
                "has_gl": gl is not None,
                "has_phys": phys is not None,
                "compare": same,
                "has_flip": has_flip,
                "maps": [flip_error_map(flip_arr)] if term == "total" and flip_arr is not None else [],
                "physical_only": gl is None and term == "indirect",
            }
        )
    calls = [functools.partial(error_maps, a) for a in signed_maps.values()]
    calls += [functools.partial(pack_floats, a) for a in pending.values()]
    done = in_parallel(calls)
    by_term = {view["term"]: view for view in views}
    for term, maps in zip(signed_maps, done[: len(signed_maps)], strict=True):
        by_term[term]["maps"][:0] = maps  # the signed and absolute maps first, then FLIP's
    for (term, kind), packed in zip(pending, done[len(signed_maps) :], strict=True):
        data["terms"][term][kind] = packed
    return views, data


def card(scene: SceneResult, folder: str, imgs: Mapping[str, Any]) -> dict[str, Any]:
    """One scene's card on the index page, with its error budget (``bench.report.budget``) when it has a ladder."""
    calibrated = scene.calibration.metrics.get("total") if scene.calibration else None
    thumbs = {}
    for side in ("gl", "phys"):
        rgb = as_rgb(imgs.get(f"{side}.total"))
        thumbs[side] = png_data_uri(framebuffer_bytes(shrink(rgb, THUMB_PX))) if rgb is not None else None
    return {
        "href": quote(folder) + "/index.html",
        "stem": scene.stem,
        "name": scene.name or scene.stem or folder,
        "description": scene.description,
        "thumb_gl": thumbs["gl"],
        "thumb_phys": thumbs["phys"],
        "budget": budget_bar(scene.ladder, calibrated.bias_percent.value if calibrated else None)
        if scene.ladder is not None
        else None,
        **headline(scene),
    }


def scene_page(scene: SceneResult, results: Results, imgs: Mapping[str, Any]) -> dict[str, Any]:
    """Everything on one scene's page."""
    views, data = image_views(imgs)
    ladder_svg = ladder_chart(scene.ladder)[0] if scene.ladder is not None else None
    width, height = scene.resolution
    facts = [
        ("scene file", shown(scene.file)),
        ("scene hash", shown(scene.scene_hash)),
        ("resolution", f"{width} × {height}"),
        ("samples per pixel", shown(scene.spp)),
        (
            "physical total, median relative error",
            f"{100 * scene.physical_total_relative_stderr:.2f} %"
            if scene.physical_total_relative_stderr is not None
            else NA,  # 0 is a value: an exact total (no environment, no indirect light)
        ),
        ("seed", shown(scene.seed)),
    ]
    return {
        "name": scene.name or scene.stem or "scene",
        "description": scene.description,
        "facts": facts,
        "headline": headline(scene),
        "terms": views,
        "data": script_json(data),
        "metrics": metrics_table(scene.metrics),
        "emitters": emitters_view(scene),
        "equivalence": equivalence_view(scene.equivalence),
        "falloff": falloff_views(scene.falloff),
        "ladder": {
            "svg": ladder_svg,
            "rows": ladder_rows(scene.ladder) if scene.ladder else [],
            "metric": scene.ladder.metric if scene.ladder else "",
        },
        "calibration": calibration_view(scene),
        "opengl": opengl_view(scene, imgs),
        "summary": scene.summary,
        "parameters": parameter_tables(scene.parameters),
        "mapping_notes": list(scene.mapping_notes),
        "panel_px": PANEL_PX,
        **software_view(results),
    }


def emitters_view(scene: SceneResult) -> dict[str, Any] | None:
    """The pixels that see an emitter, apart from the headline figures: their count and GL's total against physical."""
    if scene.emitter_pixels is None:
        return None
    return {"pixels": scene.emitter_pixels.pixels, "metrics": metrics_table({"total": scene.emitter_pixels.metrics})}


def software_view(results: Results) -> dict[str, Any]:
    settings = _kv_rows(results.settings.model_dump())
    reached = {scene.spp for scene in results.scenes}
    if reached != {results.settings.spp}:  # samples to a target: say what each scene reached, not the start alone
        each = ", ".join(f"{scene.stem} {scene.spp}" for scene in results.scenes)
        settings = [(k, f"{v} to start; reached: {each}" if k == "spp" else v) for k, v in settings]
    return {
        "software": _kv_rows(results.software),
        "settings": settings,
        "conventions": _kv_rows(results.conventions),
        "created": results.created,
        "schema": results.schema_,
    }


def perf_view(perf: Any, out_dir: Path) -> dict[str, Any]:
    """The performance section: ``out_dir/perf.svg`` if it exists (as an image) and the numeric entries."""
    svg = out_dir / "perf.svg"
    uri = None
    if svg.is_file():
        uri = "data:image/svg+xml;base64," + base64.b64encode(svg.read_bytes()).decode("ascii")
    targets = perf.get("targets") if isinstance(perf, Mapping) else None
    if isinstance(targets, list) and all(isinstance(t, Mapping) for t in targets):
        # The benchmark's own verdicts against its targets read better than every number it stored.
        rows = [
            (str(t.get("target", NA)), f"{fmt(t.get('value'), 4)} (goal {t.get('goal', NA)}: "
                                       f"{'met' if t.get('met') else 'not met'})")
            for t in targets
        ]  # fmt: skip
        rows += _flat_numbers(perf.get("machine", {}), "machine")
        return {"svg": uri, "rows": rows}
    return {"svg": uri, "rows": _flat_numbers(perf)}


def _flat_numbers(obj: Any, prefix: str = "", depth: int = 0, limit: int = 200) -> list[tuple[str, str]]:
    """(dotted key, value) for every number in nested dicts and lists, at most ``limit`` of them."""
    rows: list[tuple[str, str]] = []
    if depth > 4:
        return rows
    if isinstance(obj, Mapping):
        items = [(f"{prefix}.{k}" if prefix else str(k), v) for k, v in obj.items()]
    elif isinstance(obj, Sequence) and not isinstance(obj, str | bytes):
        items = [(f"{prefix}[{i}]", v) for i, v in enumerate(obj)]
    else:
        return rows
    for key, value in items:
        if len(rows) >= limit:
            break
        if number(value) is not None:
            rows.append((key, fmt(value, 6)))
        elif isinstance(value, Mapping | list | tuple):
            rows.extend(_flat_numbers(value, key, depth + 1, limit - len(rows)))
    return rows
