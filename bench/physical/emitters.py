"""Emitters the physical side needs beyond Mitsuba's own: the GL spot light.

``glspot`` is a point light whose radiant intensity follows OpenGL's spot
profile exactly (GL 2.1 section 2.14.1):

    I(w) = I0 * cos(a)^exponent   if cos(a) >= cos(cutoff),   0 otherwise,

with a the angle between the emission direction w and the spot axis and
cos(cutoff) in float32, as GL stores it (``bench.laws.gl``).  Its power is
Phi = 2 pi I0 (1 - cos(cutoff)^(exponent + 1)) / (exponent + 1).
With ``cone_law`` (a name of ``bench.laws.CONE_LAWS`` other than "gl") and
that law's ``inner_angle``, ``outer_angle`` and ``exponent``, the profile is
that engine's cone instead: the physical spot carries the cone a real-time
light has, so that a comparison sees its distance law alone.
Mitsuba's built-in ``spot`` instead ramps linearly in angle from
``beam_width`` to ``cutoff_angle``; the two agree only for exponent 0 with
beam_width = cutoff.

``glspot_class()`` makes it for the active variant;
``bench.physical.mapping.register_plugins`` registers it.
"""

from __future__ import annotations

import math

import drjit as dr
import mitsuba as mi

from bench.laws import CONE_LAWS, spot_cutoff_cosine, spot_factor


def spot_power(intensity: float, cutoff_deg: float, exponent: float) -> float:
    """Closed-form power [W] of a GL spot of peak intensity ``intensity`` [W/sr] (the cutoff cosine as glspot's)."""
    c = spot_cutoff_cosine(cutoff_deg)
    return 2.0 * math.pi * intensity * (1.0 - c ** (exponent + 1.0)) / (exponent + 1.0)


def glspot_class() -> type:
    """The ``glspot`` emitter class for the active variant (a Mitsuba class derives from one variant's base)."""

    class GLSpot(mi.Emitter):
        """Point light with GL's cos^exponent spot profile and hard cutoff.

        Properties: ``intensity`` (RGB peak radiant intensity, W/sr), ``to_world``
        (position and axis: the light shines along local +z, as Mitsuba's spot),
        ``cutoff_angle`` (degrees, (0, 90]), ``exponent`` (>= 0).
        """

        def __init__(self, props: mi.Properties) -> None:
            super().__init__(props)
            self.m_flags = mi.EmitterFlags.DeltaPosition
            intensity = props.get("intensity", [1.0, 1.0, 1.0])
            self.intensity = mi.Color3f(float(intensity[0]), float(intensity[1]), float(intensity[2]))
            to_world = props.get("to_world", mi.ScalarTransform4d())
            # Apply the double-precision transform to double-precision points
            # (a float vector would skip the translation).
            p = to_world @ mi.ScalarPoint3d(0.0, 0.0, 0.0)
            axis = dr.normalize(to_world @ mi.ScalarVector3d(0.0, 0.0, 1.0))
            self.position = mi.Point3f(float(p[0]), float(p[1]), float(p[2]))
            self.axis = mi.Vector3f(float(axis[0]), float(axis[1]), float(axis[2]))
            self.cone = None
            law = props.get("cone_law", "gl")
            if law != "gl":  # an engine's cone law (bench.laws.cones), from its parameters
                if law not in CONE_LAWS:
                    raise ValueError(f"glspot: cone_law must be one of {', '.join(CONE_LAWS)}, got {law!r}")
                keys = ("inner_angle", "outer_angle", "exponent")
                self.cone = CONE_LAWS[law].from_table({"law": law, **{k: props.get(k) for k in keys if k in props}})
                return
            self.cutoff_deg = float(props.get("cutoff_angle", 45.0))
            self.exponent = float(props.get("exponent", 0.0))
            if not 0.0 < self.cutoff_deg <= 90.0:
                raise ValueError(f"glspot: cutoff_angle must be in (0, 90] degrees, got {self.cutoff_deg}")
            if self.exponent < 0.0:
                raise ValueError(f"glspot: exponent must be >= 0, got {self.exponent}")
            self.cos_cutoff = spot_cutoff_cosine(self.cutoff_deg)  # once, at construction

        def falloff(self, direction: mi.Vector3f) -> mi.Float:
            """Spot factor for a unit emission direction (world space)."""
            if self.cone is not None:
                return self.cone.factor(dr.dot(direction, self.axis))
            return spot_factor(dr.dot(direction, self.axis), self.cos_cutoff, self.exponent)

        def sample_direction(
            self, it: mi.Interaction3f, sample: mi.Point2f, active: mi.Bool | bool = True
        ) -> tuple[mi.DirectionSample3f, mi.Spectrum]:
            to_light = self.position - it.p
            dist2 = dr.squared_norm(to_light)
            dist = dr.sqrt(dist2)
            d = to_light / dist
            ds = dr.zeros(mi.DirectionSample3f)
            ds.p = self.position
            ds.n = mi.Normal3f(0.0)
            ds.uv = mi.Point2f(0.0)
            ds.time = it.time
            ds.pdf = mi.Float(1.0)
            ds.delta = mi.Bool(True)
            ds.emitter = mi.EmitterPtr(self)
            ds.d = d
            ds.dist = dist
            weight = self.intensity * (self.falloff(-d) / dist2)
            return ds, mi.Spectrum(dr.select(active, weight, 0.0))

        def pdf_direction(
            self, it: mi.Interaction3f, ds: mi.DirectionSample3f, active: mi.Bool | bool = True
        ) -> mi.Float:
            return mi.Float(0.0)

        def eval_direction(
            self, it: mi.Interaction3f, ds: mi.DirectionSample3f, active: mi.Bool | bool = True
        ) -> mi.Spectrum:
            return mi.Spectrum(dr.select(active, self.intensity * (self.falloff(-ds.d) / dr.square(ds.dist)), 0.0))

        def sample_position(
            self, time: mi.Float, sample: mi.Point2f, active: mi.Bool | bool = True
        ) -> tuple[mi.PositionSample3f, mi.Float]:
            ps = dr.zeros(mi.PositionSample3f)
            ps.p = self.position
            ps.time = time
            ps.pdf = mi.Float(1.0)
            ps.delta = mi.Bool(True)
            return ps, mi.Float(1.0)

        def pdf_position(self, ps: mi.PositionSample3f, active: mi.Bool | bool = True) -> mi.Float:
            return mi.Float(0.0)

        def eval(self, si: mi.SurfaceInteraction3f, active: mi.Bool | bool = True) -> mi.Spectrum:
            return mi.Spectrum(0.0)  # a delta light is never hit by a ray

        def sample_ray(
            self,
            time: mi.Float,
            sample1: mi.Float,
            sample2: mi.Point2f,
            sample3: mi.Point2f,
            active: mi.Bool | bool = True,
        ) -> tuple[mi.Ray3f, mi.Spectrum]:
            raise NotImplementedError("glspot: light tracing (sample_ray) is not supported; use the 'path' integrator")

        def bbox(self) -> mi.ScalarBoundingBox3f:
            return mi.ScalarBoundingBox3f(mi.ScalarPoint3f(dr.slice(self.position)))

        def traverse(self, callback: mi.TraversalCallback) -> None:
            callback.put("intensity", self.intensity, mi.ParamFlags.NonDifferentiable)

        def parameters_changed(self, keys: list[str]) -> None:
            pass

        def to_string(self) -> str:
            return f"GLSpot[cutoff={self.cutoff_deg}, exponent={self.exponent}]"

    return GLSpot
