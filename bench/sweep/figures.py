"""A point's headline figures, taken from its ``SceneResult`` as results.json writes them, and the atlas's figures.

``headline_figures`` keeps each number as results.json has it (``{"value", "stderr"}`` for a measured one,
null where none exists), so a reader can cross-check sweep.json against the point's own results.json.
``figure`` reads one named figure back for a chart: the names are ``FIGURES`` plus ``bias_percent.<term>``
(each GL term's bias, as configured) and ``falloff_crossover[<light>]``.
"""

from __future__ import annotations

import math
import re
from typing import Any

from bench.results import SceneResult

# name: (label, signed: a diverging colour scale around 0)
FIGURES = {
    "calibrated_total_bias_percent": ("total bias, GL calibrated (%)", True),
    "calibrated_total_rmse": ("total RMSE, GL calibrated", False),
    "total_bias_percent": ("total bias, as configured (%)", True),
    "total_rmse": ("total RMSE, as configured", False),
    "largest_rung": ("largest significant ladder rung: its contribution (physical − GL)", True),
    "falloff_crossover": ("distance where GL's attenuation crosses 1/d² (light 0)", False),
}
TERMS = ("emission", "ambient", "diffuse", "specular", "total")
_PATTERNS = (
    re.compile(r"bias_percent\.(emission|ambient|diffuse|specular|total)"),
    re.compile(r"falloff_crossover\[([0-9]{1,2})\]"),
)


def check_figure(name: Any) -> str | None:
    """Why ``name`` is not a figure the atlas can draw, or None."""
    if isinstance(name, str) and (name in FIGURES or any(p.fullmatch(name) for p in _PATTERNS)):
        return None
    known = ", ".join([*FIGURES, "bias_percent.<term>", "falloff_crossover[<light>]"])
    from bench.messages import shown

    return f"unknown figure {shown(name)} (known: {known}; a term is one of {', '.join(TERMS)})"


def plain(x: Any) -> Any:
    """JSON data with NaN and infinities as null, as results.json writes them (integers stay integers)."""
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [plain(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _measured(block: dict[str, Any] | None, name: str) -> dict[str, Any] | None:
    return None if block is None or name not in block else block[name]


def headline_figures(result: SceneResult) -> dict[str, Any]:
    """The point's figures for sweep.json: biases and errors with their uncertainties, the largest significant rung,
    per positional light the falloff's crossings and within-10 % ranges (as results.json holds them)."""
    data = plain(result.model_dump(mode="json"))
    metrics = data["metrics"] or {}
    calibrated = (data["calibration"] or {}).get("metrics") or {}
    rung = None
    if data["ladder"]:
        steps = [
            s for s in data["ladder"]["steps"][1:] if s["contribution"] is not None and s["verdict"] == "significant"
        ]
        if steps:
            top = max(steps, key=lambda s: abs(s["contribution"]))
            rung = {
                k: top[k] for k in ("name", "kind", "value", "contribution", "stderr", "verdict", "percent_of_physical")
            }
    return {
        "equivalence_passed": data["equivalence"]["passed"],
        "withheld": data["withheld"],
        "spp": data["spp"],
        "physical_total_relative_stderr": data["physical_total_relative_stderr"],
        "calibrated_total_bias_percent": _measured(calibrated.get("total"), "bias_percent"),
        "calibrated_total_rmse": _measured(calibrated.get("total"), "rmse"),
        "total_bias_percent": _measured(metrics.get("total"), "bias_percent"),
        "total_rmse": _measured(metrics.get("total"), "rmse"),
        "bias_percent": {t: m["bias_percent"] for t, m in metrics.items()},
        "largest_rung": rung,
        "falloff": [
            {k: f[k] for k in ("light", "kc", "kl", "kq", "distance_range", "crossings", "within_10_percent")}
            for f in data["falloff"]
        ],
        "summary": data["summary"],
    }


def _finite(x: Any) -> float | None:
    return float(x) if isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) else None


def figure(figures: dict[str, Any] | None, name: str) -> tuple[float | None, float | None, str]:
    """(value, standard error, note) of figure ``name`` of one point; value None where the point has none."""
    if not figures:
        return None, None, ""
    m = _PATTERNS[1].fullmatch(name)
    if name == "falloff_crossover" or m:
        light = int(m.group(1)) if m else 0
        entry = next((f for f in figures.get("falloff") or [] if f["light"] == light), None)
        if entry is None:
            return None, None, "no falloff"
        crossings = entry["crossings"]
        return (
            (_finite(crossings[0]), 0.0, "" if len(crossings) < 2 else f"{len(crossings)} crossings")
            if crossings
            else (None, None, "no crossing")
        )
    if name == "largest_rung":
        rung = figures.get("largest_rung")
        if not rung:
            return None, None, "" if figures.get("withheld") else "none significant"
        return _finite(rung["contribution"]), _finite(rung["stderr"]), rung["name"]
    m = _PATTERNS[0].fullmatch(name)
    block = (figures.get("bias_percent") or {}).get(m.group(1)) if m else figures.get(name)
    if not block:
        return None, None, ""
    return _finite(block.get("value")), _finite(block.get("stderr")), ""


def figure_label(name: str) -> tuple[str, bool]:
    """(label, signed) of a figure name."""
    if name in FIGURES:
        return FIGURES[name]
    m = _PATTERNS[0].fullmatch(name)
    if m:
        return f"{m.group(1)} bias, as configured (%)", True
    m = _PATTERNS[1].fullmatch(name)
    return f"distance where GL's attenuation crosses 1/d² (light {m.group(1) if m else 0})", False


def default_figures(points: list[dict[str, Any]]) -> list[str]:
    """The atlas's figures when the grid names none: the calibrated and as-configured total, each term's bias
    where some point has one, the largest rung, and the crossover where some point has a positional light."""
    names = ["calibrated_total_bias_percent", "calibrated_total_rmse", "total_bias_percent"]
    figs = [p.get("figures") for p in points]
    for term in TERMS[:-1]:
        if any(figure(f, f"bias_percent.{term}")[0] is not None for f in figs):
            names.append(f"bias_percent.{term}")
    names.append("largest_rung")
    if any(f and f.get("falloff") for f in figs):
        names.append("falloff_crossover")
    return names
