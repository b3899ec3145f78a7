"""The error budget as a picture: one bar per scene, the as-configured bias split by the ladder's three kinds.

The ladder's contributions (rung - previous rung, ``bench.analysis.ladder``) add up to
physical total - GL total, and its means are those of the as-configured bias
(the pixels that see a surface, all channels), so with P the physical mean

    share_k = -100 sum_{rungs of kind k} contribution / P    (percent of the physical mean)

and share_gl + share_convention + share_physics = 100 (GL - P) / P, the
as-configured total bias.  The bar's segments are |share_k| long, in the
kind's colour, each labelled with its signed share; the calibrated bias (what
no choice of GL's light colours removes) stands beside it.  The report's
index draws one per scene, the lab the same bar live.
"""

from __future__ import annotations

import math

from markupsafe import Markup

from bench.report import svg
from bench.report.format import fmt
from bench.results.model import Ladder

KINDS = {"gl": "GL settings", "convention": "the mapping's conventions", "physics": "physics"}
SHORT = {"gl": "GL settings", "convention": "conventions", "physics": "physics"}  # the legend's names
KIND_COLOURS = {"gl": "#1f5fa8", "convention": "#e6a117", "physics": "#2a9d6f"}


def budget_shares(ladder: Ladder) -> dict[str, float] | None:
    """Per kind of ``KINDS``, its share of the as-configured bias in percent of the physical mean (module
    docstring); None when the ladder has no physical mean to divide by or a contribution is not a number."""
    physical = ladder.steps[-1].value if ladder.steps else 0.0
    if not physical or not math.isfinite(physical):
        return None
    shares = dict.fromkeys(KINDS, 0.0)
    for step in ladder.steps[1:]:
        if not math.isfinite(step.contribution):
            return None
        shares[step.kind] -= 100.0 * step.contribution / physical
    return shares


def signed_percent(value: float | None) -> str:
    """``+1.23 %``, ``−4.5 %`` (a minus sign, four significant digits), or "n/a"."""
    if value is None or not math.isfinite(value):
        return fmt(None)
    return ("+" if value >= 0 else "−") + fmt(abs(value)) + " %"


def budget_bar(ladder: Ladder | None, calibrated_bias: float | None, width: int = 360) -> Markup:
    """The bar of the module docstring, ``width`` CSS pixels wide (the calibrated bias on its right)."""
    shares = budget_shares(ladder) if ladder is not None else None
    height, bar_h, right = 62, 14, 88
    if shares is None:
        body = svg.text(4, 18, "no error ladder: no budget", "start")
        return svg.root(width, height, "Error budget: n/a", body)
    total = sum(abs(s) for s in shares.values())
    x, parts = 0.0, []
    for kind, share in shares.items():
        length = (width - right) * abs(share) / total if total > 0 else 0.0
        label = f"{KINDS[kind]}: {signed_percent(share)}"
        parts.append(f'<g class="budget-{kind}" data-share="{share:.6g}">{svg.el("title", label)}')
        parts.append(svg.el("rect", x=x, y=4.0, width=max(length, 0.0), height=float(bar_h), fill=KIND_COLOURS[kind]))
        parts.append("</g>")
        x += length
    labels = [(KIND_COLOURS[k], "fill", f"{SHORT[k]} {signed_percent(s)}") for k, s in shares.items()]
    parts.append(svg.legend(labels, 0, 36, width))
    parts.append(svg.text(width - right + 8, 10, "calibrated", "start"))
    parts.append(svg.text(width - right + 8, 22, signed_percent(calibrated_bias), "start", cls="budget-calibrated"))
    bias = sum(shares.values())
    title = (f"Error budget of the as-configured bias {signed_percent(bias)}: "
             + ", ".join(f"{KINDS[k]} {signed_percent(s)}" for k, s in shares.items())
             + f"; calibrated bias {signed_percent(calibrated_bias)}")  # fmt: skip
    return svg.root(width, height, title, "".join(parts))
