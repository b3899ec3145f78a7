"""A point's headline figures, taken from its ``SceneResult`` as results.json writes them, and the atlas's figures.

``headline_figures`` keeps each number as results.json has it (``{"value", "stderr"}`` for a measured one,
null where none exists), so a reader can cross-check sweep.json against the point's own results.json.
``figure`` reads one named figure back for a chart: the names are ``FIGURES`` plus ``bias_percent.<term>``
(each GL term's bias, as configured) and ``falloff_crossover[<light>]``.
"""

from __future__ import annotations

import re
from typing import Any

from bench.base.jsonsafe import finite, jsonsafe
from bench.results.model import Ladder, SceneResult, TermMetrics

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
    from bench.base.messages import shown

    return f"unknown figure {shown(name)} (known: {known}; a term is one of {', '.join(TERMS)})"


RUNG = ("name", "kind", "value", "contribution", "stderr", "verdict", "percent_of_physical")
FALLOFF = ("light", "kc", "kl", "kq", "distance_range", "crossings", "within_10_percent")


def _total(metrics: dict[str, TermMetrics] | None, name: str) -> dict[str, Any] | None:
    total = (metrics or {}).get("total")
    return None if total is None else getattr(total, name).model_dump()


def _largest_rung(ladder: Ladder | None) -> dict[str, Any] | None:
    """The significant rung (after GL as configured) with the largest |contribution|, or None."""
    steps = [s for s in ladder.steps[1:] if finite(s.contribution) is not None and s.verdict == "significant"] \
        if ladder else []  # fmt: skip
    if not steps:
        return None
    top = max(steps, key=lambda s: abs(s.contribution))
    return {k: getattr(top, k) for k in RUNG}


def headline_figures(result: SceneResult) -> dict[str, Any]:
    """The point's figures for sweep.json: biases and errors with their uncertainties, the largest significant rung,
    per positional light the falloff's crossings and within-10 % ranges (as results.json holds them)."""
    calibrated = result.calibration.metrics if result.calibration else None
    figures = {
        "equivalence_passed": result.equivalence.passed,
        "withheld": result.withheld,
        "spp": result.spp,
        "physical_total_relative_stderr": result.physical_total_relative_stderr,
        "calibrated_total_bias_percent": _total(calibrated, "bias_percent"),
        "calibrated_total_rmse": _total(calibrated, "rmse"),
        "total_bias_percent": _total(result.metrics, "bias_percent"),
        "total_rmse": _total(result.metrics, "rmse"),
        "bias_percent": {t: m.bias_percent.model_dump() for t, m in (result.metrics or {}).items()},
        "largest_rung": _largest_rung(result.ladder),
        "falloff": [{k: getattr(f, k) for k in FALLOFF} for f in result.falloff],
        "summary": result.summary,
    }
    return jsonsafe(figures)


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
            (finite(crossings[0]), 0.0, "" if len(crossings) < 2 else f"{len(crossings)} crossings")
            if crossings
            else (None, None, "no crossing")
        )
    if name == "largest_rung":
        rung = figures.get("largest_rung")
        if not rung:
            return None, None, "" if figures.get("withheld") else "none significant"
        return finite(rung["contribution"]), finite(rung["stderr"]), rung["name"]
    m = _PATTERNS[0].fullmatch(name)
    block = (figures.get("bias_percent") or {}).get(m.group(1)) if m else figures.get(name)
    if not block:
        return None, None, ""
    return finite(block.get("value")), finite(block.get("stderr")), ""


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
