"""View models: everything a page shows, already formatted, handed to the templates."""

from __future__ import annotations

import base64
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any
from urllib.parse import quote

from bench.report.charts import falloff_charts, ladder_chart
from bench.report.format import NA, _compact, _fmt_entry, _get, _list, _num, _shown, fmt, script_json
from bench.report.images import (
    _as_rgb,
    _shrink,
    error_maps,
    flip_map,
    framebuffer_bytes,
    pack_floats,
    png_data_uri,
)

# Terms in the order they are shown: the total first, then its parts, then physical-only ones.
TERMS = ("total", "emission", "ambient", "diffuse", "specular", "indirect")
TERM_LABELS = {
    "total": "Total",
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


def _badge(passed: Any, yes: str = "pass", no: str = "fail") -> dict[str, str]:
    if passed is True:
        return {"text": yes, "cls": "ok"}
    if passed is False:
        return {"text": no, "cls": "bad"}
    return {"text": NA, "cls": "na"}


def _verdict(term_metrics: Any) -> dict[str, str]:
    verdict = _get(term_metrics, "significance", "verdict")
    if verdict == "within noise":
        return {"text": "within noise", "cls": "ok"}
    if verdict == "significant":
        return {"text": "significant", "cls": "warn"}
    return {"text": str(verdict) if verdict else NA, "cls": "na"}


def _kv_rows(d: Any) -> list[tuple[str, str]]:
    return [(str(k), _compact(v)) for k, v in d.items()] if isinstance(d, Mapping) else []


def headline(scene: Mapping[str, Any]) -> dict[str, Any]:
    """The numbers on a scene's card and page head: the total term's mean CIEDE2000, mean FLIP, bias."""
    total = _get(scene, "metrics", "total", default={})
    return {
        "ciede2000": _fmt_entry(_get(total, "ciede2000_mean")),
        "flip": _fmt_entry(_get(total, "flip_mean")),
        "bias": _fmt_entry(_get(total, "bias_percent")),
        "verdict": _verdict(total),
        "equivalence": _badge(_get(scene, "equivalence", "passed")),
    }


def _term_order(keys: Iterable[str]) -> list[str]:
    keys = list(dict.fromkeys(keys))
    return [t for t in TERMS if t in keys] + sorted(k for k in keys if k not in TERMS)


def _image_terms(imgs: Mapping[str, Any]) -> list[str]:
    return _term_order(k.split(".")[1] for k in imgs if k.count(".") >= 1 and k.split(".")[0] in ("gl", "phys"))


def metrics_table(metrics: Any) -> dict[str, Any]:
    """The per-term metric table: one column per term, one row per metric, value ± standard error."""
    if not isinstance(metrics, Mapping) or not metrics:
        return {"terms": [], "rows": []}
    terms = _term_order(metrics)
    cols = [metrics[t] if isinstance(metrics[t], Mapping) else {} for t in terms]
    known = {k for k, _ in METRICS} | {"per_channel", "significance"}
    extra = sorted({k for c in cols for k in c if k not in known})
    rows: list[dict[str, Any]] = []
    for key, label in [*METRICS, *((k, k) for k in extra)]:
        rows.append({"label": label, "cells": [_fmt_entry(c.get(key)) for c in cols]})
    for key, label in (("rmse", "RMSE per channel (R, G, B)"), ("bias_percent", "bias % per channel (R, G, B)")):
        cells = []
        for c in cols:
            chans = _get(c, "per_channel", key)
            cells.append(", ".join(fmt(v, 3) for v in chans) if isinstance(chans, Sequence) and chans else NA)
        rows.append({"label": label, "cells": cells})
    rows.append({"label": "verdict", "badges": [_verdict(c) for c in cols]})
    pixel, mean = [], []
    for c in cols:
        pt, mt = _get(c, "significance", "pixel_test", default={}), _get(c, "significance", "mean_test", default={})
        frac = _num(_get(pt, "fraction_passed"))
        pixel.append(
            {
                "text": (f"{100 * frac:.2f} % of pixels pass" if frac is not None else NA)
                + (f" (|z| ≤ {fmt(pt.get('threshold'), 3)})" if _num(_get(pt, "threshold")) is not None else ""),
                "badge": _badge(_get(pt, "passed"), "passed", "failed"),
            }
        )
        z = fmt(_get(mt, "z"), 3)
        mean.append({"text": f"z = {z}" if z != NA else NA, "badge": _badge(_get(mt, "passed"), "passed", "failed")})
    rows.append({"label": "per-pixel z-test", "tests": pixel})
    rows.append({"label": "image-mean z-test", "tests": mean})
    return {"terms": [TERM_LABELS.get(t, t) for t in terms], "rows": rows}


def equivalence_view(eq: Any) -> dict[str, Any] | None:
    if not isinstance(eq, Mapping):
        return None
    checks = []
    for c in _list(_get(eq, "checks")):
        if isinstance(c, Mapping):
            checks.append(
                {
                    "term": str(c.get("term", NA)),
                    "badge": _badge(c.get("passed")),
                    "max_rel_error": fmt(c.get("max_rel_error"), 3),
                    "compared": _shown(c.get("compared")),
                    "excluded": _shown(c.get("excluded")),
                    "detail": str(c.get("detail") or ""),
                }
            )
    return {"badge": _badge(eq.get("passed")), "checks": checks}


def falloff_views(falloff: Any) -> list[dict[str, Any]]:
    """Per positional light: its two charts and a table of the configured and fitted coefficients."""

    def coefficients(d: Any, keys: Sequence[str] = ("kc", "kl", "kq")) -> str:
        return ", ".join(f"{k} = {fmt(_get(d, k), 4)}" for k in keys)

    def interval(w: Any) -> str:
        return f"[{fmt(_get(w, 0), 4)}, {fmt(_get(w, 1), 4)}]"

    def places(entry: Mapping[str, Any], key: str, show: Any) -> str:
        found = entry.get(key)
        if not isinstance(found, list | tuple):
            return NA
        return ", ".join(show(v) for v in found) or "nowhere in range"

    views = []
    for i, entry in enumerate(e for e in _list(falloff) if isinstance(e, Mapping)):
        attenuation, ratio = falloff_charts(entry)
        fit, scale = _get(entry, "fit_keep_kc"), _get(entry, "fit_intensity")
        rng = _get(entry, "distance_range")
        rms = [f"rms relative error {fmt(_get(d, 'rms_rel_error'), 3)}" for d in (fit, scale)]
        rows = [
            ("configured attenuation", coefficients(entry)),
            ("distance range", f"{fmt(_get(rng, 0), 4)} – {fmt(_get(rng, 1), 4)}"),
            ("curves cross at d =", places(entry, "crossings", lambda c: fmt(c, 4))),
            ("within 10 % for d in", places(entry, "within_10_percent", interval)),
            ("best fit keeping kc", f"{coefficients(fit)}; {rms[0]}"),
            ("best intensity scale alone", f"{coefficients(scale, ('scale',))}; {rms[1]}"),
        ]
        measured = _get(entry, "measured")
        if isinstance(measured, Mapping):
            for side, label in (("physical", "path traced"), ("gl", "GL")):
                p, se = _get(measured, f"{side}_exponent"), _get(measured, f"{side}_stderr")
                rows.append((f"measured exponent p in L ~ cos / d^p, {label}", f"{fmt(p, 4)} ± {fmt(se, 2)}"))
        title = f"Light {_compact(_get(entry, 'light', default=i))}"
        views.append({"title": title, "attenuation": attenuation, "ratio": ratio, "rows": rows})
    return views


def parameter_tables(params: Any) -> list[dict[str, Any]]:
    """The scene's parameters as tables: a field/value table per object, a column per item for lists."""
    if not isinstance(params, Mapping):
        return []
    tables, loose = [], []
    for key, value in params.items():
        if isinstance(value, Mapping):
            tables.append({"title": str(key), "columns": ["value"], "rows": [(k, [v]) for k, v in _kv_rows(value)]})
        elif (
            isinstance(value, Sequence)
            and not isinstance(value, str)
            and value
            and all(isinstance(v, Mapping) for v in value)
        ):
            fields = list(dict.fromkeys(str(k) for item in value for k in item))
            rows = [(f, [_compact(item[f]) if f in item else "" for item in value]) for f in fields]
            tables.append({"title": str(key), "columns": [f"[{i}]" for i in range(len(value))], "rows": rows})
        else:
            loose.append((str(key), [_compact(value)]))
    if loose:
        tables.insert(0, {"title": "scene", "columns": ["value"], "rows": loose})
    return tables


def image_views(imgs: Mapping[str, Any]) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Per term: which panels to show and their error maps; and the float data for the page's script."""
    flip = _as_rgb(_get(imgs, "flip.total"))  # (H, W) data comes back as three equal channels
    flip_arr = None if flip is None else flip[..., 0]
    views, data = [], {"terms": {}, "flip": pack_floats(flip_arr) if flip_arr is not None else None}
    for term in _image_terms(imgs):
        gl, phys = _as_rgb(imgs.get(f"gl.{term}")), _as_rgb(imgs.get(f"phys.{term}"))
        stderr = _as_rgb(imgs.get(f"phys.{term}.stderr"))
        same = gl is not None and phys is not None and gl.shape == phys.shape
        signed = _as_rgb(imgs.get(f"signed.{term}"))
        if signed is None and same:
            signed = gl - phys
        maps = list(error_maps(signed)) if signed is not None else []
        if term == "total" and flip_arr is not None:
            maps.append(flip_map(flip_arr))
        ref = phys if phys is not None else gl
        has_flip = term == "total" and flip_arr is not None and ref is not None and flip_arr.shape == ref.shape[:2]
        if stderr is not None and (ref is None or stderr.shape != ref.shape):
            stderr = None
        data["terms"][term] = {
            "gl": pack_floats(gl) if gl is not None else None,
            "phys": pack_floats(phys) if phys is not None else None,
            "stderr": pack_floats(stderr) if stderr is not None else None,
            "flip": has_flip,
        }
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
                "maps": maps,
                "physical_only": gl is None and term == "indirect",
            }
        )
    return views, data


def card(scene: Mapping[str, Any], slug: str, imgs: Mapping[str, Any]) -> dict[str, Any]:
    """One scene's card on the index page."""
    thumbs = {}
    for side in ("gl", "phys"):
        rgb = _as_rgb(imgs.get(f"{side}.total"))
        thumbs[side] = png_data_uri(framebuffer_bytes(_shrink(rgb, THUMB_PX))) if rgb is not None else None
    return {
        "href": quote(slug) + "/index.html",
        "stem": str(scene.get("stem", slug)),
        "name": str(scene.get("name") or scene.get("stem") or slug),
        "description": str(scene.get("description") or ""),
        "thumb_gl": thumbs["gl"],
        "thumb_phys": thumbs["phys"],
        **headline(scene),
    }


def scene_page(scene: Mapping[str, Any], results: Mapping[str, Any], imgs: Mapping[str, Any]) -> dict[str, Any]:
    """Everything on one scene's page."""
    views, data = image_views(imgs)
    ladder = _get(scene, "ladder")
    ladder_svg, ladder_rows = ladder_chart(ladder) if isinstance(ladder, Mapping) else (None, [])
    res = _get(scene, "resolution")
    facts = [
        ("scene file", _shown(scene.get("file"))),
        ("scene hash", _shown(scene.get("scene_hash"))),
        ("resolution", f"{res[0]} × {res[1]}" if isinstance(res, Sequence) and len(res) == 2 else NA),
        ("samples per pixel", _shown(scene.get("spp"))),
        ("seed", _shown(scene.get("seed"))),
    ]
    notes = _list(_get(scene, "mapping_notes"))
    return {
        "name": str(scene.get("name") or scene.get("stem") or "scene"),
        "description": str(scene.get("description") or ""),
        "facts": facts,
        "headline": headline(scene),
        "terms": views,
        "data": script_json(data),
        "metrics": metrics_table(_get(scene, "metrics")),
        "equivalence": equivalence_view(_get(scene, "equivalence")),
        "falloff": falloff_views(_get(scene, "falloff")),
        "ladder": {"svg": ladder_svg, "rows": ladder_rows, "metric": str(_get(ladder, "metric", default=""))},
        "parameters": parameter_tables(_get(scene, "parameters")),
        "mapping_notes": [str(n) for n in notes],
        "panel_px": PANEL_PX,
        **software_view(results),
    }


def software_view(results: Mapping[str, Any]) -> dict[str, Any]:
    return {
        "software": _kv_rows(_get(results, "software")),
        "settings": _kv_rows(_get(results, "settings")),
        "conventions": _kv_rows(_get(results, "conventions")),
        "created": str(_get(results, "created", default=NA)),
        "schema": str(_get(results, "schema", default=NA)),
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
        if _num(value) is not None:
            rows.append((key, fmt(value, 6)))
        elif isinstance(value, Mapping | list | tuple):
            rows.extend(_flat_numbers(value, key, depth + 1, limit - len(rows)))
    return rows
