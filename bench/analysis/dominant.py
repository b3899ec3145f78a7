"""What dominates: one paragraph per scene, generated from its numbers, that says how far GL is and why.

It reads the as-configured total bias, the ladder's rungs and the
calibrated total bias, and names the largest rungs with their signs.  Signs
are GL - physical throughout: a rung's contribution to the ladder runs from
GL towards physical, so a cause makes GL brighter by -contribution.
"""

from __future__ import annotations

from collections.abc import Sequence

from bench.laws import GLAttenuation
from bench.results.model import Ladder, LadderStep
from bench.scene import Scene

CAUSES = {
    "unclamped colours": "GL's clamping to [0, 1]",
    "per-fragment shading": "per-vertex (Gouraud) shading",
    "local viewer": "GL's infinite viewer",
    "one colour per light": "GL's separate specular colour (the physical light has one colour)",
    "no per-light ambient": "GL's per-light ambient",
    "energy rescale": "the physical side's energy rescale kd + ks <= 1",
    "ambient reflectance": "GL's ambient colour a_cm against the albedo kd + ks that reflects the environment",
    "light units": "the light units (intensity pi Ld matches GL at one unit)",
    "physical 1/d^2 falloff": "the shape of GL's attenuation against 1/d^2",
    "physical spot profile": "the spot profile",
    "cos theta_i and the normalised specular lobe": "the specular lobe (cos theta_i, normalisation) against GL's",
    "shadows": "shadows, which GL does not have",
    "area light against its point stand-in": "the area light's extent (near field, penumbrae) against GL's point "
    "stand-in",
    "environment occlusion": "the occlusion of the environment, which GL's flat ambient ignores",
    "indirect light": "interreflected light, which GL does not have",
}


CALIBRATED_AWAY = ("light units", "ambient reflectance")  # the brightness of each light and of the ambient


def _percent(x: float) -> str:
    return f"{x:+.3g} %" if abs(x) < 100 else f"{x:+.0f} %"


def _brightness(bias: float) -> str:
    ratio = 1.0 + bias / 100.0
    if ratio >= 1.5:
        return f"GL is {ratio:.3g}x as bright as the path tracer (total bias {_percent(bias)})"
    if 0 < ratio <= 1 / 1.5:
        return f"GL is {1 / ratio:.3g}x darker than the path tracer (total bias {_percent(bias)})"
    side = "brighter" if bias > 0 else "darker"
    return f"GL is {abs(bias):.3g} % {side} than the path tracer"


def _attenuation(scene: Scene) -> str:
    """What the lights' distance laws do against 1/d^2, one phrase per kind of law."""
    kinds: dict[object, str] = {}
    for light in scene.lights:
        law = light.falloff
        if light.is_directional:
            continue
        if isinstance(law, GLAttenuation):
            kc, kl, kq = law.coefficients
            what = "GL's light does not fall off" if kl == 0 and kq == 0 else "kc + kl d + kq d^2 is not d^2"
            kinds[law.coefficients] = f"attenuation ({kc:g}, {kl:g}, {kq:g}): {what}"
        elif not law.is_physical:
            kinds[law.NAME] = f"{law.DESCRIPTION}: a window and a clamp on 1/d^2"
    if len(kinds) > 2:
        gl_only = all(isinstance(kind, tuple) for kind in kinds)
        return f"{len(kinds)} different " + ("attenuations of GL's lights" if gl_only else "distance laws")
    return "; ".join(kinds.values())


def _cause(step: LadderStep, scene: Scene) -> str:
    share = step.percent_of_physical
    text = CAUSES.get(step.name, step.name)
    if step.name == "light units" and _attenuation(scene):
        text += f", {_attenuation(scene)}"
    return f"{text} ({_percent(-share)} of the physical mean)" if share is not None else text


def _largest(steps: Sequence[LadderStep], count: int) -> list[LadderStep]:
    ranked = sorted((s for s in steps if s.verdict == "significant" and s.percent_of_physical is not None),
                    key=lambda s: -abs(s.contribution))  # fmt: skip
    return ranked[:count]


def what_dominates(
    scene: Scene, bias_percent: float | None, calibrated_bias_percent: float | None, ladder: Ladder,
    scales: Sequence[float] = (), ambient_scale: float | None = None, calibrated_rmse: float | None = None,
) -> str:  # fmt: skip
    """The paragraph for one scene (see the module docstring)."""
    if bias_percent is None:
        return "The path-traced image is black: no relative figure exists."
    steps = ladder.steps[1:]
    largest = _largest(steps, 2)
    text = _brightness(bias_percent)
    if largest:
        text += ", mostly from " + " and ".join(_cause(s, scene) for s in largest)
    text += "."
    if calibrated_bias_percent is not None:
        factors = []
        if scales:
            lo, hi = min(scales), max(scales)
            factor = f"{lo:.3g}" if hi - lo <= 1e-3 * max(abs(hi), 1e-30) else f"{lo:.3g} to {hi:.3g}"
            factors.append(f"GL's light colours x {factor}")
        if ambient_scale is not None:
            factors.append(f"its global ambient x {ambient_scale:.3g}")
        how = f" ({', '.join(factors)})" if factors else ""
        text += f" Calibrated{how}, the total bias is {_percent(calibrated_bias_percent)}"
        physical_mean = ladder.steps[-1].value
        if calibrated_rmse is not None and physical_mean:
            # the bias can vanish by construction (a uniform ambient column is free): say how large the rest is
            text += f" and the RMS error {100 * calibrated_rmse / physical_mean:.3g} % of the physical mean"
        rest = _largest([s for s in steps if s.name not in CALIBRATED_AWAY], 1)
        text += f"; the largest remaining cause is {_cause(rest[0], scene)}." if rest else "."
    return text
