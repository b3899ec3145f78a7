"""The physical side: Mitsuba 3 path-traced equivalents of a scene's GL lights and materials.

``mapping`` the GL-to-Mitsuba mapping (its docstring derives every pi),
``emitters`` the GL spot light, ``bsdfs`` the normalised modified Phong and
GL's equation as a BSDF, ``integrators`` unshadowed direct light, ``render``
the per-term renders with their standard errors (``render_terms``).
The plugins are registered for the variant active at import and, by
``build_scene`` (``register_plugins``), for whichever is active when a scene
is built.
"""

from bench.physical.mapping import (
    PhysicalOptions,
    build_scene,
    equivalent_gl_scene,
    light_emitter,
    mapping_notes,
    material_bsdf,
    physical_albedos,
    register_plugins,
)
from bench.physical.render import (
    MAX_LANES,
    TERMS,
    path_integrator,
    render_direct_lights,
    render_pass,
    render_samples,
    render_terms,
    sample_radiance,
)
from bench.terms import Estimate

register_plugins()  # for code that loads a plugin by name before building any scene

__all__ = [
    "MAX_LANES",
    "TERMS",
    "Estimate",
    "PhysicalOptions",
    "build_scene",
    "equivalent_gl_scene",
    "light_emitter",
    "mapping_notes",
    "material_bsdf",
    "path_integrator",
    "physical_albedos",
    "register_plugins",
    "render_direct_lights",
    "render_pass",
    "render_samples",
    "render_terms",
    "sample_radiance",
]
