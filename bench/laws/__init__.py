"""The light laws, one class per law, and their registry (in the manner of colour-science's methods).

``DISTANCE_LAWS`` and ``CONE_LAWS`` map a law's name, as a scene file's
``falloff = { law = ... }`` and ``cone = { law = ... }`` give it, to its class
(``bench.laws.base`` says what every law supplies).  GL's laws are the first
entries and the default: a light without ``falloff`` or ``cone`` tables has
GL's attenuation (``constant/linear/quadratic_attenuation``) and GL's spot
(``spot_cutoff``, ``spot_exponent``), read from the light's own fields.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from bench.laws.arrays import Value, gl_power
from bench.laws.base import ConeLaw, DistanceLaw, LawError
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

DISTANCE_LAWS: dict[str, type[DistanceLaw]] = {"gl": GLAttenuation}
CONE_LAWS: dict[str, type[ConeLaw]] = {"gl": GLSpot}
# The scene-file fields of the default (GL) laws, which sit at the light's own level.
LIGHT_LEVEL_KEYS = (*SPOT_KEYS, *ATTENUATION_KEYS)


DEFAULT_LAW = "gl"  # a light without a law of its own has GL's, from its own fields


def read_falloff(light: Mapping[str, Any]) -> DistanceLaw:
    """A light's distance law from its scene-file fields (GL's: ``constant/linear/quadratic_attenuation``)."""
    return DISTANCE_LAWS[DEFAULT_LAW].from_fields(light)


def read_cone(light: Mapping[str, Any]) -> ConeLaw:
    """A light's cone law from its scene-file fields (GL's: ``spot_cutoff``, ``spot_exponent``)."""
    return CONE_LAWS[DEFAULT_LAW].from_fields(light)


__all__ = [
    "ATTENUATION_KEYS",
    "CONE_LAWS",
    "DEFAULT_LAW",
    "DISTANCE_LAWS",
    "INVERSE_SQUARE",
    "LIGHT_LEVEL_KEYS",
    "SPOT_KEYS",
    "ConeLaw",
    "DistanceLaw",
    "GLAttenuation",
    "GLSpot",
    "LawError",
    "Value",
    "attenuation_denominator",
    "gl_attenuation",
    "gl_power",
    "read_cone",
    "read_falloff",
    "spot_cosine",
    "spot_cutoff_cosine",
    "spot_factor",
]
