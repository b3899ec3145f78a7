"""The light laws, one class per law, and their registry (in the manner of colour-science's methods).

``DISTANCE_LAWS`` and ``CONE_LAWS`` map a law's name, as a scene file's
``falloff = { law = ... }`` and ``cone = { law = ... }`` give it, to its class
(``bench.laws.base`` says what every law supplies).  GL's laws are the first
entries and the default: a light without ``falloff`` or ``cone`` tables has
GL's attenuation (``constant/linear/quadratic_attenuation``) and GL's spot
(``spot_cutoff``, ``spot_exponent``), read from the light's own fields.
The engines' laws follow (``bench.laws.windowed``, ``bench.laws.cones``);
``ENGINES`` names the engines that have both a distance law and a cone law
of their own, the pairs ``run-bench compare-image --law auto`` tries.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from bench.base.messages import shown
from bench.laws.arrays import Value, gl_power
from bench.laws.base import ConeLaw, DistanceLaw, LawError
from bench.laws.cones import ANGLE_CONES, AngleCone
from bench.laws.gl import (
    ATTENUATION_KEYS,
    INVERSE_SQUARE,
    SPOT_KEYS,
    GLAttenuation,
    GLSpot,
    attenuation_denominator,
    gl_attenuation,
    spot_cosine,
    spot_cutoff_cosine,
    spot_factor,
)
from bench.laws.windowed import WINDOWED_LAWS, InverseSquare, WindowedLaw

DISTANCE_LAWS: dict[str, type[DistanceLaw]] = {"gl": GLAttenuation, **{law.NAME: law for law in WINDOWED_LAWS}}
CONE_LAWS: dict[str, type[ConeLaw]] = {"gl": GLSpot, **{law.NAME: law for law in ANGLE_CONES}}
ENGINES = tuple(name for name in DISTANCE_LAWS if name in CONE_LAWS)
# The scene-file fields of the default (GL) laws, which sit at the light's own level.
LIGHT_LEVEL_KEYS = (*SPOT_KEYS, *ATTENUATION_KEYS)


DEFAULT_LAW = "gl"  # a light without a law of its own has GL's, from its own fields


def read_falloff(light: Mapping[str, Any], metres_per_unit: float = 1.0) -> DistanceLaw:
    """A light's distance law from its scene-file fields: its ``falloff`` table's law, GL's by default (from
    ``constant/linear/quadratic_attenuation``); ``metres_per_unit``: the scene's, for the laws in metres."""
    name = _law_name(light, "falloff", DISTANCE_LAWS, ATTENUATION_KEYS)
    if name == DEFAULT_LAW:
        return GLAttenuation.from_fields(light)
    return DISTANCE_LAWS[name].from_table(light["falloff"], metres_per_unit)


def read_cone(light: Mapping[str, Any]) -> ConeLaw:
    """A light's cone law from its scene-file fields: its ``cone`` table's law, GL's by default (from
    ``spot_cutoff``, ``spot_exponent``)."""
    name = _law_name(light, "cone", CONE_LAWS, SPOT_KEYS)
    if name == DEFAULT_LAW:
        return GLSpot.from_fields(light)
    return CONE_LAWS[name].from_table(light["cone"])


def _law_name(light: Mapping[str, Any], key: str, registry: Mapping[str, type], gl_keys: tuple[str, ...]) -> str:
    """The law a light's ``key`` table names (``LawError`` naming the key), GL's where there is no table."""
    table = light.get(key)
    if table is None:
        return DEFAULT_LAW
    if not isinstance(table, Mapping):
        raise LawError(f'{key}: expected a table such as {{ law = "gltf" }}, got {shown(table)}')
    name = table.get("law")
    if name not in registry:
        raise LawError(f"{key}.law: unknown law {shown(name)} (allowed: {', '.join(registry)})")
    if name == DEFAULT_LAW:
        if set(table) != {"law"}:
            extra = sorted(set(table) - {"law"})[0]
            raise LawError(f"{key}.{extra}: GL's law takes its numbers at the light's level ({', '.join(gl_keys)})")
        return name
    beside = [k for k in gl_keys if k in light]
    if beside:
        raise LawError(f"{beside[0]}: GL's key beside the law {name!r} of {key}; give one or the other")
    return name


__all__ = [
    "ATTENUATION_KEYS",
    "CONE_LAWS",
    "DEFAULT_LAW",
    "DISTANCE_LAWS",
    "ENGINES",
    "INVERSE_SQUARE",
    "LIGHT_LEVEL_KEYS",
    "SPOT_KEYS",
    "AngleCone",
    "ConeLaw",
    "DistanceLaw",
    "GLAttenuation",
    "GLSpot",
    "InverseSquare",
    "LawError",
    "Value",
    "WindowedLaw",
    "attenuation_denominator",
    "gl_attenuation",
    "gl_power",
    "read_cone",
    "read_falloff",
    "spot_cosine",
    "spot_cutoff_cosine",
    "spot_factor",
]
