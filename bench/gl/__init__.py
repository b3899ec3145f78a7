"""The GL side: OpenGL 2.1 fixed-function lighting as a Dr.Jit kernel, its images, and Mesa as its oracle.

``kernel`` the lighting equation (``light_vertices``), ``gbuffer`` what each
pixel centre sees, ``shading`` a scene's per-term images (``shade_image``),
``mesa`` real OpenGL (OSMesa) for the conformance tests.
"""

from bench.gl.gbuffer import GBuffer, emitter_pixels, light_visibility, render_gbuffer, rounding_variants
from bench.gl.kernel import TERMS, light_terms, light_vertices
from bench.gl.shading import eye_space_lights, light_images, shade_image, shade_pixels

__all__ = [
    "TERMS",
    "GBuffer",
    "emitter_pixels",
    "eye_space_lights",
    "light_images",
    "light_terms",
    "light_vertices",
    "light_visibility",
    "render_gbuffer",
    "rounding_variants",
    "shade_image",
    "shade_pixels",
]
