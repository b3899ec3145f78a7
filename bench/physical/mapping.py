"""The mapping: a scene's GL lights and materials as their Mitsuba 3 path-traced equivalents.

The mapping, written once here
------------------------------
Mitsuba's punctual emitters are radiometric: a ``point`` light of radiant
intensity I [W/sr] gives irradiance E = I cos(theta) / d^2 at distance d, a
``directional`` light irradiance E cos(theta).  A Lambertian BRDF of albedo
rho is rho / pi, so the reflected radiance is rho I cos(theta) / (pi d^2).

* GL's diffuse term is Kd Ld cos(theta) att.  With rho = Kd and I = pi Ld the
  two agree exactly when att = 1/d^2, i.e. attenuation (0, 0, 1): the pi in
  the intensity cancels the 1/pi of the BRDF.  Hence positional light ->
  intensity pi Ld with true 1/d^2 falloff, directional light -> irradiance
  pi Ld.  The ratio GL/physical for the same light is d^2 / (kc + kl d + kq d^2).
* A GL spot multiplies the intensity by cos(a)^exponent inside the cutoff:
  the ``glspot`` emitter (``bench.physical.emitters``) does exactly that.  Mitsuba's own
  ``spot`` (a linear ramp in angle) is available as ``spot='mitsuba'`` to show
  how its profile differs.
* Global ambient A lit an unoccluded Lambertian surface of albedo rho as
  rho A when A is the radiance of a ``constant`` environment:
  integral of (rho / pi) A cos over the hemisphere = rho A.  So GL's
  a_cm a_cs maps to an environment of radiance a_cs; the physical surface
  uses its physical albedo Kd (not a_cm), so the a_cm vs Kd difference, the
  occlusion of the environment and its specular reflection join the ambient
  error.  Per-light ambient (a_cm a_cli) has no physical counterpart: it
  stays in GL's ambient term and shows up as ambient error.
* Two-sided lighting with a back material -> Mitsuba's ``twosided`` BSDF with
  the back material's lobes on the back side (one-sided GL scenes keep one
  material: a physical surface is lit on whichever side the light reaches).
* Emission e_cm -> an ``area`` emitter of radiance e_cm on the shape (seen from
  its front side; it also lights other shapes, which the physical side counts
  as indirect light).
* Specular: GL's Ks Ls (n.h)^s has no cos(theta_i) and no normalisation.  The
  physical lobe is the energy-normalised modified Phong (``bench.physical.bsdfs``)
  with albedo ks = Ks and exponent s for the lecture's reflect-Phong, s / 4
  for Blinn-Phong (the half-angle lobe of the same width).  Where Kd + Ks > 1
  in a channel both are scaled down so the material conserves energy (flagged).

One light, one colour
---------------------
GL gives each light separate ambient, diffuse and specular colours; a
physical light emits one.  The convention here: the ``diffuse`` pass lights
with pi Ld, the ``specular`` pass with pi Ls (so each compares with its own GL
term), and the physical ``total`` uses pi Ld for everything.  Scenes whose
Ls differs from Ld are flagged (``mapping_notes``): no physical light
reproduces them, and their total differs from the sum of the passes by design.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import mitsuba as mi
import numpy as np

from bench.laws import GLSpot, spot_cosine
from bench.physical import bsdfs, emitters, integrators
from bench.scene.geometry import TriangleMesh
from bench.scene.mitsuba import mitsuba_mesh
from bench.scene.model import Light, LightModel, Material, Scene


@dataclass(frozen=True)
class PhysicalOptions:
    """How the physical side is built.

    spot: 'gl' (the exact cos^exponent profile, ``glspot``) or 'mitsuba'
    (Mitsuba's linear ramp, cutoff_angle = GL cutoff, beam_width = cutoff).
    bsdf: 'modphong' (the physical lobe), 'glexact' (GL's equation as a
    BRDF, for the equivalence proof) or 'diffuse' (Mitsuba's own Lambertian
    of reflectance Kd: the benchmarks' baseline of built-in plugins).
    max_depth: path length of the total.
    """

    spot: str = "gl"
    bsdf: str = "modphong"
    max_depth: int = 16

    def __post_init__(self) -> None:
        if self.spot not in ("gl", "mitsuba"):
            raise ValueError(f"spot: must be 'gl' or 'mitsuba', got {self.spot!r}")
        if self.bsdf not in ("modphong", "glexact", "diffuse"):
            raise ValueError(f"bsdf: must be 'modphong', 'glexact' or 'diffuse', got {self.bsdf!r}")
        if self.max_depth < 2:
            raise ValueError(f"max_depth: must be >= 2, got {self.max_depth}")


_registered_variants: set[str] = set()


def register_plugins() -> None:
    """Register the testbench's Mitsuba plugins (glspot, modphong, glexact, gldirect) for the active variant.

    A plugin class derives from one variant's base classes, so each variant
    gets its own, once; ``build_scene`` calls this, so the variant active when
    a scene is built has them, whenever ``bench.physical`` was imported.  With no variant selected (a bad
    ``$BENCH_VARIANT``) it raises why (``bench.base.backend.check_variant``).
    """
    from bench.base.backend import check_variant

    check_variant()
    variant = mi.variant()
    if variant in _registered_variants:
        return
    mi.register_emitter("glspot", emitters.glspot_class())
    modified_phong, gl_exact = bsdfs.bsdf_classes()
    mi.register_bsdf("modphong", modified_phong)
    mi.register_bsdf("glexact", gl_exact)
    mi.register_integrator("gldirect", integrators.gldirect_class())
    _registered_variants.add(variant)


def _rgb(c: Sequence[float], scale: float = 1.0) -> list[float]:
    return [float(c[0]) * scale, float(c[1]) * scale, float(c[2]) * scale]


def light_emitter(light: Light, colour: Sequence[float], spot: str = "gl") -> dict | None:
    """Mitsuba emitter for one GL light (world space), emitting pi * ``colour``; None if it emits nothing."""
    value = _rgb(colour, math.pi)
    if max(value) <= 0.0:
        return None
    x, y, z, w = light.position
    axis = np.asarray(light.spot_direction, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    if w == 0.0:
        towards = np.array([x, y, z]) / np.linalg.norm([x, y, z])
        if light.is_spot:
            # GL applies the spot to directional lights too: a constant factor, as VP is the same everywhere.
            cos_spot = float(spot_cosine(towards, light.spot_direction))
            factor = light.cone.factor(cos_spot)
            value = [v * factor for v in value]
            if factor == 0.0:
                return None
        return {"type": "directional", "direction": (-towards).tolist(), "irradiance": {"type": "rgb", "value": value}}
    origin = np.array([x, y, z]) / w
    if not light.is_spot:
        return {"type": "point", "position": origin.tolist(), "intensity": {"type": "rgb", "value": value}}
    cone = light.cone.physical_equivalent()  # GL's spot: the glspot emitter carries its cos^e (emitters.py)
    up = [0.0, 1.0, 0.0] if abs(axis[1]) < 0.9 else [1.0, 0.0, 0.0]
    to_world = mi.ScalarTransform4f().look_at(origin=origin.tolist(), target=(origin + axis).tolist(), up=up)
    if not isinstance(cone, GLSpot):  # an engine's cone: the emitter carries its profile, whatever ``spot`` says
        return {"type": "glspot", "to_world": to_world, "intensity": value, "cone_law": cone.NAME,
                **{key.removeprefix("cone."): float(v) for key, v in cone.parameters().items()}}  # fmt: skip
    if spot == "gl":
        return {
            "type": "glspot",
            "to_world": to_world,
            "intensity": value,
            "cutoff_angle": float(max(cone.cutoff, 1e-4)),
            "exponent": float(cone.exponent),
        }
    return {
        "type": "spot",
        "to_world": to_world,
        "intensity": {"type": "rgb", "value": value},
        "cutoff_angle": float(max(cone.cutoff, 1e-4)),
        "beam_width": float(max(cone.cutoff, 1e-4)),
    }


def physical_albedos(material: Material) -> tuple[list[float], list[float], bool]:
    """(kd, ks, scaled): Kd and Ks, scaled per channel so that kd + ks <= 1 (energy conservation)."""
    kd, ks = _rgb(material.diffuse), _rgb(material.specular)
    scaled = False
    for k in range(3):
        total = kd[k] + ks[k]
        if total > 1.0:
            kd[k], ks[k], scaled = kd[k] / total, ks[k] / total, True
    return kd, ks, scaled


def material_bsdf(material: Material, model: LightModel, kind: str = "modphong") -> dict:
    """Mitsuba BSDF for a GL material (a lobe alone: ``eval`` with a context of that lobe's flags)."""
    if kind == "diffuse":
        return {"type": "diffuse", "reflectance": {"type": "rgb", "value": _rgb(material.diffuse)}}
    if kind == "glexact":
        kd, ks = _rgb(material.diffuse), _rgb(material.specular)
        shininess = material.shininess
    else:
        kd, ks, _ = physical_albedos(material)
        shininess = (
            material.shininess if model.specular == "phong" else bsdfs.blinn_to_phong_exponent(material.shininess)
        )
    bsdf = {"type": kind, "diffuse": kd, "specular": ks, "shininess": float(shininess)}
    if kind == "glexact":
        bsdf["specular_model"] = model.specular
    return bsdf


def build_scene(
    scene: Scene,
    meshes: list[TriangleMesh],
    *,
    lights: Sequence[tuple[Light, Sequence[float]]] = (),
    environment: Sequence[float] | None = None,
    emission: bool = False,
    options: PhysicalOptions = PhysicalOptions(),
) -> mi.Scene:
    """A Mitsuba scene of ``scene``'s meshes with the given emitters."""
    register_plugins()
    scene_dict: dict = {"type": "scene"}
    for i, (shape, mesh) in enumerate(zip(scene.shapes, meshes)):
        bsdf = material_bsdf(shape.material, scene.light_model, options.bsdf)
        two_side = scene.light_model.two_side and options.bsdf != "diffuse"
        if two_side and (shape.back_material is not None or options.bsdf == "glexact"):
            # Mitsuba's twosided picks the side hit and shows it its front: GL's two-sided lighting (the back
            # material, the flipped normal).  modphong is two-sided itself, so it needs this only for a back material.
            back_material = shape.back_material or shape.material
            back = material_bsdf(back_material, scene.light_model, options.bsdf)
            bsdf = {"type": "twosided", "front": bsdf, "back": back}
        bsdf = mi.load_dict(bsdf)
        area = None
        radiance = _rgb(shape.material.emission)
        if emission and max(radiance) > 0:
            area = mi.load_dict({"type": "area", "radiance": {"type": "rgb", "value": radiance}})
        scene_dict[f"shape_{i:04d}"] = mitsuba_mesh(mesh, f"shape_{i:04d}", bsdf, area)
    for i, (light, colour) in enumerate(lights):
        emitter = light_emitter(light, colour, options.spot)
        if emitter is not None:
            scene_dict[f"light_{i:02d}"] = emitter
    if environment is not None and max(_rgb(environment)) > 0:
        scene_dict["environment"] = {"type": "constant", "radiance": {"type": "rgb", "value": _rgb(environment)}}
    return mi.load_dict(scene_dict)


def inverse_square(scene: Scene) -> Scene:
    """``scene`` with physical light's 1/d^2 on every positional light (each law's ``physical_equivalent``)."""
    lights = tuple(
        light if light.is_directional else dataclasses.replace(light, falloff=light.falloff.physical_equivalent())
        for light in scene.lights
    )
    return dataclasses.replace(scene, lights=lights)


def equivalent_gl_scene(scene: Scene, keep_attenuation: bool = False) -> Scene:
    """The GL scene that the physical mapping reproduces exactly.

    Attenuation (0, 0, 1) for positional lights, a local viewer (the camera is
    a real point), no clamping, one-sided lighting, per-fragment shading.
    """
    lights = scene.lights if keep_attenuation else inverse_square(scene).lights
    model = dataclasses.replace(scene.light_model, local_viewer=True, clamp=False, two_side=False, shading="fragment")
    return dataclasses.replace(scene, lights=lights, light_model=model)
