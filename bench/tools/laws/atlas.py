"""The atlas of the light laws: every distance law against 1/d^2 at one range R, every cone law's profile.

Distance laws.  Every law of ``bench.laws.DISTANCE_LAWS`` is made for the range R (``atlas_laws``): a
windowed law with ``range=R`` where it takes a range (``HAS_RANGE``) and ``decay=2`` where it has a decay
(three.js, three.js legacy, Godot: 2 is three.js's default since r147, Godot's is 1, i.e. 1/d), in a scene of
``metres_per_unit = 1`` (scene units are metres, so the engines' clamps sit where their code puts them);
GL's polynomial with (kc, kl, kq) = (0, 0, 1), the one setting at which it is a falloff at all and equal to
1/d^2 (GL's default, (1, 0, 0), does not fall off).  Everything is float64 (NumPy).  For a law A:

* q(d) = A(d) d^2, the law relative to physical 1/d^2 (1 where they agree);
* ``relative[x]`` = q(x R) for x = 0.25, 0.5, 0.75, 0.9: glTF's W1 / d^2 gives 1 - x^4 (0.9375 at
  r/2), the W2 laws (1 - x^4)^2 (0.87890625);
* ``within_P_percent_from`` and ``within_P_percent_up_to`` (P = 1, 10) bound the first stretch of
  distances beyond the law's near clamp on which |q - 1| <= P/100.  Let c be the near clamp (``near_clamp``,
  scene units; 0 where the law has none), F = inf{d in (c, R] : |q(d) - 1| <= p} the first distance beyond
  the clamp where q is within the band, and U = sup{d in [F, R] : |q(s) - 1| <= p for every s in [F, d]} the
  last distance before q first leaves the band again.  ``from`` is F and ``up_to`` is U, both in scene
  units; F = c (0 without a clamp) where q is within the band right beyond the clamp, U = R where q stays
  in the band all the way to the range (1/d^2 itself, Babylon's unwindowed physical law), both null
  where q is never within the band on (c, R].  They are found on a geometric grid
  of ``GRID_POINTS`` distances from ``GRID_START`` R to R, each crossing refined by bisection to the last
  float64 distance inside the band: glTF's U for 1 % is R 0.01^(1/4) (1 - x^4 = 0.99), a W2 law's
  R (1 - 0.99^(1/2))^(1/4).  A stretch narrower than the grid's step (0.07 % of d) can be missed;
  the near clamp region d <= c is excluded (there the law is the clamp's, not 1/d^2: Unreal's 1 cm^2 halves
  the light at c = 1 cm, so its stretch begins further out, where the 1 cm^2 is within the band).

Cone laws.  Every law of ``bench.laws.CONE_LAWS`` for inner 20 and outer 35 degrees (``atlas_cones``):
the angle cones with ``inner_angle=20, outer_angle=35`` where they have an inner angle, else
``outer_angle=35`` and their default exponent (Godot's spot attenuation 1, Babylon's standard exponent 1);
GL's spot with cutoff 35 and exponent 8.  ``factor[theta]`` is the cone's factor at theta degrees from
the axis.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from bench.laws import CONE_LAWS, DISTANCE_LAWS, ConeLaw, DistanceLaw, GLAttenuation, GLSpot

FRACTIONS = (0.25, 0.5, 0.75, 0.9)  # d / R where ``relative`` samples q
BANDS = {"1": 0.01, "10": 0.10}  # percent: tolerance on |q - 1|
GRID_POINTS = 20001
GRID_START = 1e-6  # the grid's first distance, as a fraction of R
DECAY = 2.0  # for the laws with a decay
GL_COEFFICIENTS = (0.0, 0.0, 1.0)  # (kc, kl, kq): GL's polynomial as 1/d^2
INNER, OUTER = 20.0, 35.0  # degrees, the cones' angles
GL_SPOT_EXPONENT = 8.0
ANGLES = (0.0, 10.0, 20.0, 27.5, 30.0, 34.0, 40.0)  # degrees where ``factor`` samples a cone
METRES_PER_UNIT = 1.0

DEFINITIONS = {
    "relative": "A(x R) (x R)^2 for each x: the law over physical 1/d^2 at d = x R",
    "within_P_percent_from": "the first distance (scene units) beyond the near clamp where |A(d) d^2 - 1| <= P/100",
    "within_P_percent_up_to": "the last distance (scene units) of the stretch that begins there, before |A(d) d^2 "
    "- 1| first exceeds P/100; R where it never does up to R; null (with from) where the law is never that close",
    "near_clamp": "the distance (scene units) below which the law's clamp holds it; null where it has none",
    "factor": "the cone's factor at theta degrees from the spot's axis",
}


def atlas_laws(r: float) -> dict[str, DistanceLaw]:
    """Every distance law of the registry, by name, made for range ``r`` as the module docstring says."""
    laws: dict[str, DistanceLaw] = {}
    for name, cls in DISTANCE_LAWS.items():
        if cls is GLAttenuation:
            laws[name] = GLAttenuation(*GL_COEFFICIENTS)
            continue
        kwargs: dict[str, Any] = {"metres_per_unit": METRES_PER_UNIT}
        if cls.HAS_RANGE:
            kwargs["range"] = r
        if cls.HAS_DECAY:
            kwargs["decay"] = DECAY
        laws[name] = cls(**kwargs)
    return laws


def atlas_cones() -> dict[str, ConeLaw]:
    """Every cone law of the registry, by name, for inner 20 and outer 35 degrees (GL: cutoff 35, exponent 8)."""
    cones: dict[str, ConeLaw] = {}
    for name, cls in CONE_LAWS.items():
        if cls is GLSpot:
            cones[name] = GLSpot(cutoff=OUTER, exponent=GL_SPOT_EXPONENT)
        elif cls.HAS_INNER:
            cones[name] = cls(inner_angle=INNER, outer_angle=OUTER)
        else:
            cones[name] = cls(outer_angle=OUTER)
    return cones


def relative(law: DistanceLaw, d: Any) -> np.ndarray:
    """q(d) = A(d) d^2 in float64: the law over 1/d^2 at the distances ``d`` (scene units)."""
    d = np.asarray(d, dtype=np.float64)
    return np.asarray(law.attenuation(d), dtype=np.float64) * d * d


def near_clamp(law: DistanceLaw) -> float | None:
    """The law's near clamp (scene units), None where it has none (GL's polynomial has none)."""
    return getattr(law, "near_clamp", None)


def cone_factor(cone: ConeLaw, degrees: Any) -> np.ndarray:
    """The cone's factor at ``degrees`` from its axis, in float64."""
    c = np.cos(np.radians(np.asarray(degrees, dtype=np.float64)))
    return np.asarray(cone.factor(c), dtype=np.float64) + 0.0 * c


def _boundary(inside: Callable[[float], bool], a: float, b: float) -> float:
    """The point next to the boundary between ``a`` and ``b`` (one inside, one not), on the inside: bisection
    until the two are neighbouring floats."""
    a_in = inside(a)
    for _ in range(2000):
        m = 0.5 * (a + b)
        if m in (a, b):
            break
        if inside(m) == a_in:
            a = m
        else:
            b = m
    return a if a_in else b


def band_stretch(law: DistanceLaw, r: float, tolerance: float) -> tuple[float | None, float | None]:
    """(F, U): the first stretch beyond the near clamp where |q - 1| <= ``tolerance`` (module docstring)."""
    clamp = near_clamp(law) or 0.0
    d = np.geomspace(r * GRID_START, r, GRID_POINTS)
    d = d[d > clamp]
    if not d.size:
        return None, None

    def inside(x: float) -> bool:
        return bool(abs(float(relative(law, np.array([x]))[0]) - 1.0) <= tolerance)

    within = np.abs(relative(law, d) - 1.0) <= tolerance
    if not within.any():
        return None, None
    i = int(np.argmax(within))
    if i > 0:
        start = _boundary(inside, float(d[i - 1]), float(d[i]))
    elif clamp > 0.0 and not inside(clamp):  # within from the grid's first distance, not at the clamp itself
        start = _boundary(inside, clamp, float(d[0]))
    else:  # within from the clamp's edge on (from 0 without a clamp)
        start = clamp
    left = ~within[i:]
    if not left.any():
        return start, r
    j = i + int(np.argmax(left))
    return start, _boundary(inside, float(d[j - 1]), float(d[j]))


def law_entry(law: DistanceLaw, r: float) -> dict[str, Any]:
    """One distance law's entry of laws.json."""
    entry: dict[str, Any] = {
        "source": law.SOURCE,
        "description": law.DESCRIPTION,
        "label": law.LABEL,
        "parameters": law.parameters(),
        "relative": {f"{x:g}": float(relative(law, np.array([x * r]))[0]) for x in FRACTIONS},
    }
    for percent, tolerance in BANDS.items():
        start, end = band_stretch(law, r, tolerance)
        entry[f"within_{percent}_percent_from"] = start
        entry[f"within_{percent}_percent_up_to"] = end
    entry["near_clamp"] = near_clamp(law)
    if isinstance(law, GLAttenuation):
        entry["note"] = ("GL's polynomial with (kc, kl, kq) = (0, 0, 1), where it is 1/d^2: its default (1, 0, 0) "
                         "does not fall off, and any other setting is a different curve")  # fmt: skip
    return entry


def cone_entry(cone: ConeLaw) -> dict[str, Any]:
    """One cone law's entry of laws.json."""
    return {
        "source": cone.SOURCE,
        "description": cone.DESCRIPTION,
        "parameters": cone.parameters(),
        "factor": {f"{a:g}": float(cone_factor(cone, np.array([a]))[0]) for a in ANGLES},
    }


def atlas_document(r: float) -> dict[str, Any]:
    """laws.json: the range, the definitions, every distance law's entry and every cone law's."""
    return {
        "range": r,
        "metres_per_unit": METRES_PER_UNIT,
        "decay": DECAY,
        "definitions": DEFINITIONS,
        "laws": {name: law_entry(law, r) for name, law in atlas_laws(r).items()},
        "cones": {
            "inner_angle": INNER,
            "outer_angle": OUTER,
            "laws": {name: cone_entry(cone) for name, cone in atlas_cones().items()},
        },
    }
