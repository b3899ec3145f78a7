"""What every light law is: a tagged value on a ``Light`` (``Light.falloff``, ``Light.cone``), one class per law.

A **distance law** scales a positional light's contribution by a function
of the distance d (scene units); a **cone law** scales a spot's by a function
of cos(theta), theta the angle between the spot's axis and the direction to
the point lit.  Each law supplies, in the manner of colour-science's methods:

* ``NAME``, ``SOURCE`` and ``DESCRIPTION``: the registry's key, the document
  or repository file (and version) its formula follows line for line, and
  one line saying what it is;
* ``parameters()``: its numbers by scene key, relative to the light
  (``quadratic_attenuation`` for GL's; ``falloff.range`` for a law of its
  own table): what the kernel may replace by Dr.Jit values to differentiate,
  what a sweep, the fit and the lab change;
* ``attenuation(d, p)`` or ``factor(cos_spot, p)``: the law on Python
  floats, NumPy or Dr.Jit arrays (``bench.laws.arrays``); ``p`` maps some of
  its parameters' keys to values given in their place (Dr.Jit values, for
  AD), the law's own numbers serving for the rest (on Dr.Jit arrays as
  opaque scalars: one compiled kernel for any value);
* ``physical_equivalent()``: the law physical light follows, that the
  mapping and the error ladder put in its place;
* ``fit_bounds()``: each parameter's range for ``run-bench fit``;
* ``fields()`` and ``from_fields()``: the law as scene-file data and back
  (the registry's readers ``bench.laws.read_falloff`` and ``read_cone`` call it).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from typing import Any, ClassVar

from bench.base.messages import BadInput, shown
from bench.laws.arrays import Value


class LawError(BadInput, ValueError):
    """A law's parameter is invalid; the message names the scene key (``quadratic_attenuation: ...``)."""


def finite_number(value: Any, key: str) -> float:
    """``value`` as a finite float, or ``LawError`` naming ``key``."""
    if not isinstance(value, numbers.Real) or isinstance(value, bool):
        raise LawError(f"{key}: expected a number, got {shown(value)}")
    try:
        v = float(value)
    except OverflowError:
        v = math.inf
    if not math.isfinite(v):
        raise LawError(f"{key}: expected a finite number, got {shown(value)}")
    return v


class Law:
    """What distance and cone laws alike supply (module docstring); subclasses are frozen dataclasses."""

    NAME: ClassVar[str]
    SOURCE: ClassVar[str]
    DESCRIPTION: ClassVar[str]
    LABEL: ClassVar[str] = ""  # a distance law's name in the error ladder's falloff rung ("glTF window")

    @classmethod
    def from_fields(cls, data: Mapping[str, Any]) -> Law:
        """The law of a light's scene-file fields (``fields()``'s inverse)."""
        raise NotImplementedError

    def fields(self) -> dict[str, Any]:
        raise NotImplementedError

    def parameters(self) -> dict[str, float]:
        raise NotImplementedError

    def fit_bounds(self) -> dict[str, tuple[float, float]]:
        raise NotImplementedError

    def physical_equivalent(self) -> Law:
        raise NotImplementedError


class DistanceLaw(Law):
    """A distance law (module docstring)."""

    def attenuation(self, d: Value, p: Mapping[str, Value] | None = None) -> Value:
        raise NotImplementedError

    @property
    def is_physical(self) -> bool:
        """Whether the law is already physical light's (the falloff rung of the ladder is then zero)."""
        return self == self.physical_equivalent()

    @property
    def in_physical_units(self) -> bool:
        """Whether the law's light is in physical units (Ld = I / pi) already; GL's is not: the ladder's light-units
        rung scales it (``bench.analysis.ladder``)."""
        return False

    def local_exponent(self, d: float) -> float:
        """-d ln A / d ln d at distance d: 2 where the law is 1/d^2 there."""
        raise NotImplementedError

    def units_note(self) -> str:
        """The mapping's note on the law against physical light's 1/d^2 (``bench.physical.conventions``)."""
        raise NotImplementedError

    def check_float32(self, key: str) -> None:
        """``LawError`` naming ``key`` (``lights[0]``) where float32 cannot evaluate the law; by default none."""


class ConeLaw(Law):
    """A cone law (module docstring)."""

    @property
    def is_spot(self) -> bool:
        """Whether the law limits the light at all (GL's cutoff 180 does not)."""
        raise NotImplementedError

    def factor(self, cos_spot: Value, p: Mapping[str, Value] | None = None) -> Value:
        raise NotImplementedError

    @property
    def power_exponent(self) -> float:
        """The largest power of cos the law raises to (GL's e; 0 for a law without one): what float32's error
        in the factor grows with (``bench.opengl.pixel_check.tolerance``)."""
        return 0.0
