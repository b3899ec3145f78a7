"""The error ladder: from GL to physical light one change at a time.

Each rung is an image of the whole scene (emission + ambient + direct light
[+ indirect]); the measured quantity is its mean over the pixels that see a
surface (all channels), so the rungs' contributions (each rung's mean minus
the previous one's) add up exactly to physical total - GL total.

 1. GL as configured: the kernel, clamped and shaded as the scene says;
    a. unclamped colours (physical radiance has no ceiling);
    b. per-fragment shading (the path tracer shades every pixel);
    c. local viewer (the camera is a real point);
 2. physical 1/d^2 falloff: attenuation (0, 0, 1) on every positional light;
 3. physical spot profile: Mitsuba renders GL's equation (``glexact``) with the
    physical side's spot (``glspot`` reproduces GL's profile, so this rung is
    0 unless ``PhysicalOptions.spot = 'mitsuba'``), unshadowed;
 4. cos(theta_i) and the normalised specular lobe: the physical BSDF, and one
    colour per light (pi Ld), unshadowed;
 5. shadows;
 6. environment occlusion instead of flat ambient: GL's ambient term replaced
    by the path-traced environment light (occluded, physical albedo);
 7. indirect light: the full path-traced image.

Rungs 1 to 5 are deterministic (standard error 0); 6 and 7 carry the Monte
Carlo error of the ambient and total renders.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from bench.gl import shade_image
from bench.physical import (
    Estimate,
    PhysicalOptions,
    equivalent_gl_scene,
    render_direct_lights,
)
from bench.scene import Scene

STEPS = (
    "GL as configured",
    "unclamped colours",
    "per-fragment shading",
    "local viewer",
    "physical 1/d^2 falloff",
    "physical spot profile",
    "cos theta_i and the normalised specular lobe",
    "shadows",
    "environment occlusion instead of flat ambient",
    "indirect light (full path-traced image)",
)


def error_ladder(
    scene: Scene,
    gbuffer,
    meshes,
    physical: dict[str, Estimate],
    options: PhysicalOptions | None = None,
) -> dict:
    """The ladder's rungs for ``scene``: names, image means, contributions and standard errors."""
    options = options or PhysicalOptions()
    hit = gbuffer.hit
    model = scene.light_model

    def gl(**changes) -> dict[str, np.ndarray]:
        s = dataclasses.replace(scene, light_model=dataclasses.replace(model, **changes))
        return shade_image(s, gbuffer, meshes=meshes)

    def parts(images: dict[str, np.ndarray]) -> np.ndarray:
        return images["emission"] + images["ambient"] + images["diffuse"] + images["specular"]

    configured = shade_image(scene, gbuffer, meshes=meshes)["total"]
    unclamped = parts(gl(clamp=False))
    fragment = parts(gl(clamp=False, shading="fragment"))
    local = parts(gl(clamp=False, shading="fragment", local_viewer=True))
    eq = equivalent_gl_scene(scene)
    physical_falloff = shade_image(eq, gbuffer, meshes=meshes)
    flat = physical_falloff["emission"] + physical_falloff["ambient"]  # GL's emission and flat ambient
    falloff = flat + physical_falloff["diffuse"] + physical_falloff["specular"]

    def direct(part: str, colour: str, bsdf: str, shadows: bool) -> np.ndarray:
        opts = dataclasses.replace(options, bsdf=bsdf)
        return render_direct_lights(eq, meshes, part, colour, opts, shadows=shadows).mean

    spot = flat + direct("diffuse", "diffuse", "glexact", False) + direct("specular", "specular", "glexact", False)
    lobe = flat + direct("full", "diffuse", "modphong", False)
    shadows = flat + direct("full", "diffuse", "modphong", True)
    environment = shadows - physical_falloff["ambient"] + physical["ambient"].mean
    total = physical["total"].mean

    rungs = [configured, unclamped, fragment, local, falloff, spot, lobe, shadows, environment, total]
    n = max(int(hit.sum()) * 3, 1)

    def mean(img: np.ndarray) -> float:
        return float(img[hit].sum() / n)

    def mean_se(est: Estimate) -> float:
        # Channels of a pixel share their light paths: average their errors (fully correlated), pixels independent.
        per_pixel = est.stderr[hit].mean(axis=-1)
        return float(np.sqrt(np.sum(per_pixel**2)) / max(per_pixel.size, 1))

    se_env, se_total = mean_se(physical["ambient"]), mean_se(physical["total"])
    errors = [0.0] * 8 + [se_env, float(np.hypot(se_env, se_total))]
    steps = []
    for i, (name, img) in enumerate(zip(STEPS, rungs)):
        value = mean(img)
        steps.append(
            {
                "name": name,
                "value": value,
                "contribution": 0.0 if i == 0 else value - mean(rungs[i - 1]),
                "stderr": errors[i],
                "rmse_to_physical": float(np.sqrt(np.mean((img[hit] - total[hit]) ** 2))) if hit.any() else None,
            }
        )
    return {
        "metric": "mean radiance over the pixels that see a surface (all channels); contributions: rung - previous",
        "steps": steps,
        "total_difference": {"value": mean(total) - mean(configured), "stderr": se_total},
    }
