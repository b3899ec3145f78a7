"""The physical side: Mitsuba 3 path-traced equivalents of a scene's GL lights and materials.

``mapping`` the GL-to-Mitsuba mapping (its docstring derives every pi),
``emitters`` the GL spot light, ``bsdfs`` the normalised modified Phong and
GL's equation as a BSDF, ``integrators`` unshadowed direct light, ``render``
the per-term renders with their standard errors (``render_terms``).
The plugins are registered for the variant active at import and, by
``build_scene`` (``register_plugins``), for whichever is active when a scene
is built.
"""

from bench.base.terms import Estimate
from bench.physical.conventions import CONVENTIONS, SCENE_CONVENTIONS, mapping_notes, with_light_scales
from bench.physical.mapping import (
    PhysicalOptions,
    build_scene,
    equivalent_gl_scene,
    inverse_square,
    light_emitter,
    material_bsdf,
    physical_albedos,
    register_plugins,
)
from bench.physical.render import (
    LADDER_ESTIMATES,
    MAX_LANES,
    TERMS,
    light_lobe_images,
    path_integrator,
    release_cached_memory,
    render_direct_lights,
    render_light_images,
    render_pass,
    render_samples,
    render_terms,
    sample_radiance,
)

register_plugins()  # for code that loads a plugin by name before building any scene

__all__ = [
    "CONVENTIONS",
    "LADDER_ESTIMATES",
    "MAX_LANES",
    "SCENE_CONVENTIONS",
    "TERMS",
    "Estimate",
    "PhysicalOptions",
    "build_scene",
    "equivalent_gl_scene",
    "inverse_square",
    "light_emitter",
    "light_lobe_images",
    "mapping_notes",
    "material_bsdf",
    "path_integrator",
    "physical_albedos",
    "register_plugins",
    "release_cached_memory",
    "render_direct_lights",
    "render_light_images",
    "render_pass",
    "render_samples",
    "render_terms",
    "sample_radiance",
    "with_light_scales",
]
