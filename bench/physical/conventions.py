"""The mapping's conventions: where the physical scene differs from the GL one by choice, not by physics.

A GL scene has no units and more colours than light has, so the mapping
(``bench.physical.mapping``) makes choices.  Each is listed here once, as a
change of the GL scene that makes GL's equation agree with the choice, so
that the error ladder (``bench.analysis.ladder``) can take them one at a time, apart
from the physical effects, and ``mapping_notes`` can name them per scene:

1. ``one colour per light``: the physical total lights both lobes with
   pi Ld; GL's specular colour Ls becomes Ld (a light with Ls = 0 lights
   GL's highlight not at all, the physical lobe fully).
2. ``no per-light ambient``: a_cm a_cli has no physical counterpart.
3. ``energy rescale``: where Kd + Ks > 1 in a channel, both are scaled so
   the material conserves energy (GL's Ks is a peak value, used as the lobe's
   albedo).
4. ``ambient reflectance``: the environment A reflects off the physical
   surface with its albedo kd + ks, not GL's ambient colour a_cm.
5. ``light units`` (not a change of the scene alone, see ``bench.analysis.ladder``):
   a point light of intensity pi Ld equals GL's light where the attenuation
   kc + kl d + kq d^2 equals d^2, i.e. at one scene unit for (0, 0, 1); the
   best-fitting multiple of 1/d^2 is a convention, its shape is physics.

The other notes (``mapping_notes``) name the remaining differences in how
the scene is built: Mitsuba's spot ramp, emission as an area light, a back
material as a ``twosided`` BSDF, a spot on a directional light.
"""

from __future__ import annotations

import dataclasses

from bench.laws import GLSpot
from bench.physical.mapping import PhysicalOptions, physical_albedos
from bench.scene.imported import import_notes
from bench.scene.model import Light, Material, Scene

CONVENTIONS = ("one colour per light", "no per-light ambient", "energy rescale", "ambient reflectance", "light units")


def _rgba(rgb: list[float], alpha: float) -> tuple[float, float, float, float]:
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]), float(alpha))


def one_colour_per_light(scene: Scene) -> Scene:
    """Each light's specular colour set to its diffuse colour (convention 1)."""
    lights = tuple(dataclasses.replace(light, specular=light.diffuse) for light in scene.lights)
    return dataclasses.replace(scene, lights=lights)


def no_per_light_ambient(scene: Scene) -> Scene:
    """Each light's ambient colour set to black (convention 2)."""
    lights = tuple(dataclasses.replace(light, ambient=(0.0, 0.0, 0.0, 1.0)) for light in scene.lights)
    return dataclasses.replace(scene, lights=lights)


def _materials(scene: Scene, change) -> Scene:
    shapes = tuple(
        dataclasses.replace(
            shape,
            material=change(shape.material),
            back_material=None if shape.back_material is None else change(shape.back_material),
        )
        for shape in scene.shapes
    )
    return dataclasses.replace(scene, shapes=shapes)


def _rescaled(material: Material) -> Material:
    kd, ks, _ = physical_albedos(material)
    return dataclasses.replace(
        material, diffuse=_rgba(kd, material.diffuse[3]), specular=_rgba(ks, material.specular[3])
    )


def energy_rescale(scene: Scene) -> Scene:
    """Kd and Ks scaled per channel so that Kd + Ks <= 1, as the physical side does (convention 3)."""
    return _materials(scene, _rescaled)


def _albedo_ambient(material: Material) -> Material:
    kd, ks, _ = physical_albedos(material)
    return dataclasses.replace(material, ambient=_rgba([d + s for d, s in zip(kd, ks)], material.ambient[3]))


def ambient_reflectance(scene: Scene) -> Scene:
    """GL's ambient colour a_cm set to the physical albedo kd + ks (convention 4)."""
    return _materials(scene, _albedo_ambient)


SCENE_CONVENTIONS = {
    "one colour per light": one_colour_per_light,
    "no per-light ambient": no_per_light_ambient,
    "energy rescale": energy_rescale,
    "ambient reflectance": ambient_reflectance,
}


def _unit_note(i: int, light: Light) -> str | None:
    if light.is_directional:
        return None
    if light.falloff.is_physical:
        return None
    if light.falloff.in_physical_units:  # an engine's law: no unit scale, the window and clamp are physics
        return f"lights[{i}]: falloff: {light.falloff.units_note()}"
    return f"lights[{i}]: light units: {light.falloff.units_note()}"


def _colour(c) -> str:
    return "(" + ", ".join(f"{float(v):g}" for v in c[:3]) + ")"


def _all_materials(scene: Scene) -> list[Material]:
    return [m for shape in scene.shapes for m in (shape.material, shape.back_material) if m is not None]


def mapping_notes(scene: Scene, options: PhysicalOptions | None = None) -> list[str]:
    """Every place where this scene's physical side differs from its GL side by convention, one line each."""
    options = options or PhysicalOptions()
    notes = []
    for i, light in enumerate(scene.lights):
        if light.stands_in_for:
            notes.append(
                f"lights[{i}]: GL's stand-in for the area light of shape {light.stands_in_for!r}: the physical "
                "side leaves it out (the emitter is the light there), so the light is counted once"
            )
            continue
        ld, ls = tuple(light.diffuse[:3]), tuple(light.specular[:3])
        if ls != ld and any(max(m.specular[:3]) > 0 for m in _all_materials(scene)):
            lit = (
                "lights GL's highlight not at all but the physical lobe fully"
                if max(ls) == 0
                else ("a physical light has one colour")
            )
            notes.append(
                f"lights[{i}]: one colour per light: specular colour {_colour(ls)} differs from diffuse "
                f"{_colour(ld)}; {lit} (the specular pass uses pi Ls, the total pi Ld)"
            )
        if max(light.ambient[:3]) > 0:
            notes.append(
                f"lights[{i}]: no per-light ambient: ambient {_colour(light.ambient)} has no physical counterpart "
                "(it stays in GL's ambient term)"
            )
        unit = _unit_note(i, light)
        if unit:
            notes.append(unit)
        if light.is_spot and light.is_directional:
            notes.append(f"lights[{i}]: a spot on a directional light scales its irradiance by one constant factor")
        if light.is_spot and not isinstance(light.cone, GLSpot):
            notes.append(f"lights[{i}]: cone: the physical spot carries the light's own profile "
                         f"({light.cone.DESCRIPTION}), so the comparison has no cone error")  # fmt: skip
        elif light.is_spot and options.spot == "mitsuba":
            notes.append(f"lights[{i}]: spot profile: Mitsuba's linear ramp instead of GL's cos^exponent")
    ambient = scene.light_model.ambient[:3]
    for i, shape in enumerate(scene.shapes):
        for side, material in (("", shape.material), (" back", shape.back_material)):
            if material is None or (side and not scene.light_model.two_side):
                continue
            kd, ks, scaled = physical_albedos(material)
            if scaled:
                notes.append(
                    f"shapes[{i}]{side}: energy rescale: diffuse + specular > 1; scaled to conserve energy on the "
                    f"physical side: kd {_colour(kd)}, ks {_colour(ks)}"
                )
            albedo = [d + s for d, s in zip(kd, ks)]
            if max(ambient) > 0 and any(abs(a - b) > 1e-12 for a, b in zip(material.ambient[:3], albedo)):
                notes.append(
                    f"shapes[{i}]{side}: ambient reflectance: GL reflects the global ambient with "
                    f"{_colour(material.ambient)}, the physical surface with its albedo kd + ks {_colour(albedo)}"
                )
        if max(shape.material.emission[:3]) > 0:
            notes.append(f"shapes[{i}]: emission becomes an area light, which also lights the other shapes")
        if shape.back_material is not None and scene.light_model.two_side:
            notes.append(f"shapes[{i}]: the back material becomes the back of a twosided BSDF")
    return notes + import_notes(scene)


def with_light_scales(scene: Scene, scales) -> Scene:
    """``scene`` with each light's ambient, diffuse and specular colours times its scale (alpha kept)."""

    def times(c, g: float):
        return (c[0] * g, c[1] * g, c[2] * g, c[3])

    lights = tuple(
        dataclasses.replace(light, ambient=times(light.ambient, g), diffuse=times(light.diffuse, g),
                            specular=times(light.specular, g))
        for light, g in zip(scene.lights, (float(v) for v in scales), strict=True)
    )  # fmt: skip
    return dataclasses.replace(scene, lights=lights)
