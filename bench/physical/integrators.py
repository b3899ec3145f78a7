"""Integrators the physical side needs beyond Mitsuba's own.

``gldirect`` returns the direct light of one sampled emitter through the
surface's BSDF, with or without the shadow test (``shadows``).  GL has no
shadows, so the error ladder needs a physical render with everything but
visibility; Mitsuba's ``path`` and ``direct`` always test it.  With a single
delta light in the scene the result is exact at one sample per pixel.

``gldirect_class()`` makes it for the active variant;
``bench.physical.mapping.register_plugins`` registers it.
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi


def gldirect_class() -> type:
    """The ``gldirect`` integrator class for the active variant (a Mitsuba class derives from one variant's base)."""

    class GLDirect(mi.SamplingIntegrator):
        """Direct illumination from the scene's emitters, optionally unshadowed."""

        def __init__(self, props: mi.Properties) -> None:
            super().__init__(props)
            self.shadows = bool(props.get("shadows", True))

        def sample(
            self,
            scene: mi.Scene,
            sampler: mi.Sampler,
            ray: mi.RayDifferential3f,
            medium: mi.Medium | None = None,
            active: mi.Bool | bool = True,
        ) -> tuple[mi.Spectrum, mi.Bool, list[mi.Float]]:
            si = scene.ray_intersect(mi.Ray3f(ray), active)
            valid = active & si.is_valid()
            bsdf = si.bsdf(ray)
            ds, em_weight = scene.sample_emitter_direction(si, sampler.next_2d(valid), self.shadows, valid)
            value = bsdf.eval(mi.BSDFContext(), si, si.to_local(ds.d), valid & (ds.pdf != 0)) * em_weight
            return mi.Spectrum(dr.select(valid, value, 0.0)), valid, []

        def aov_names(self) -> list[str]:
            return []

        def to_string(self) -> str:
            return f"GLDirect[shadows={self.shadows}]"

    return GLDirect
