"""Integrators the physical side needs beyond Mitsuba's own.

``gldirect`` returns the direct light of one sampled emitter through the
surface's BSDF, with or without the shadow test (``shadows``).  GL has no
shadows, so the error ladder needs a physical render with everything but
visibility; Mitsuba's ``path`` and ``direct`` always test it.  With a single
delta light in the scene the result is exact at one sample per pixel.
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi


class GLDirect(mi.SamplingIntegrator):
    """Direct illumination from the scene's emitters, optionally unshadowed."""

    def __init__(self, props: mi.Properties):
        super().__init__(props)
        self.shadows = bool(props.get("shadows", True))

    def sample(self, scene, sampler, ray, medium=None, active=True):
        si = scene.ray_intersect(mi.Ray3f(ray), active)
        valid = active & si.is_valid()
        bsdf = si.bsdf(ray)
        ds, em_weight = scene.sample_emitter_direction(si, sampler.next_2d(valid), self.shadows, valid)
        value = bsdf.eval(mi.BSDFContext(), si, si.to_local(ds.d), valid & (ds.pdf != 0)) * em_weight
        return mi.Spectrum(dr.select(valid, value, 0.0)), valid, []

    def aov_names(self):
        return []

    def to_string(self):
        return f"GLDirect[shadows={self.shadows}]"


_registered = False


def register() -> None:
    """Register ``gldirect`` with Mitsuba (idempotent)."""
    global _registered
    if not _registered:
        mi.register_integrator("gldirect", lambda props: GLDirect(props))
        _registered = True
