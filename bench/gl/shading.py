"""The kernel applied to a scene's G-buffer: GL's images of a scene, per fragment or per vertex.

``shade_image`` lights the G-buffer's hit points (per fragment, as the
lecture's shader) or the mesh vertices with the colours interpolated across
each triangle (per vertex, GL's fixed-function Gouraud shading).  Lights move
to eye space as glLight moves them with the modelview matrix.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import drjit as dr
import mitsuba as mi
import numpy as np

from bench.gl.gbuffer import GBuffer, light_visibility, render_gbuffer
from bench.gl.kernel import TERMS, light_terms, vector3
from bench.scene.camera import eye_from_world, transform_points, transform_vectors
from bench.scene.geometry import TriangleMesh
from bench.scene.mitsuba import geometry_scene, scene_meshes
from bench.scene.model import Light, Scene


def eye_space_lights(scene_lights: Sequence[Light], view: np.ndarray) -> list[Light]:
    """Move world-space lights to eye space, as glLight does with the modelview."""
    out = []
    for light in scene_lights:
        position = view @ np.asarray(light.position, dtype=np.float64)
        spot = view[:3, :3] @ np.asarray(light.spot_direction, dtype=np.float64)
        out.append(dataclasses.replace(light, position=tuple(position), spot_direction=tuple(spot)))
    return out


def shade_image(
    scene: Scene,
    gbuffer: GBuffer | None = None,
    *,
    meshes: list[TriangleMesh] | None = None,
    shading: str | None = None,
    shadows: bool = False,
) -> dict[str, np.ndarray]:
    """Per-term (H, W, 3) float32 images of ``scene`` as the GL pipeline lights it.

    shading: 'fragment' (the kernel runs at each pixel's hit point with the
    interpolated normal) or 'vertex' (the kernel runs at the mesh vertices and
    the colours are interpolated across each triangle: Gouraud, perspective
    correct).  Default: the scene's light model.  shadows: trace a shadow ray
    per light and shaded point (GL has none; the comparison uses this to
    isolate shadowing).  Pixels that see no surface are 0.
    """
    meshes = scene_meshes(scene) if meshes is None else meshes
    gb = render_gbuffer(scene, meshes) if gbuffer is None else gbuffer
    height, width = gb.shape_index.shape
    images = {term: np.zeros((height * width, 3), dtype=np.float32) for term in TERMS}
    shaded = shade_pixels(scene, gb, meshes=meshes, shading=shading, shadows=shadows)
    rows = [{term: dr.ravel(colour) for term, colour in lit.items()} for _, lit in shaded]
    dr.eval(rows)  # every shape's terms in one go
    for (pix, _), lit in zip(shaded, rows):
        for term in TERMS:
            images[term][pix] = lit[term].numpy().reshape(-1, 3)
    return {term: img.reshape(height, width, 3) for term, img in images.items()}


def shade_pixels(
    scene: Scene,
    gbuffer: GBuffer,
    *,
    meshes: list[TriangleMesh],
    shading: str | None = None,
    shadows: bool = False,
    values: Mapping[str, object] | None = None,
) -> list[tuple[np.ndarray, dict[str, mi.Color3f]]]:
    """Per shape that the camera sees: its pixels (flat indices) and their per-term colours as Dr.Jit arrays.

    What ``shade_image`` draws, unevaluated, so that it can be differentiated:
    ``values`` replaces scene numbers by Dr.Jit values by their scene keys
    (``lights[i].<field>``, ``shapes[s].material.<field>``,
    ``shapes[s].back_material.<field>``, ``light_model.ambient``; see
    ``bench.gl.kernel.light_terms``).  A shape without a back material uses
    its material's values on both sides.
    """
    model = scene.light_model
    shading = shading or model.shading
    if shading not in ("fragment", "vertex"):
        raise ValueError(f"shading: must be 'fragment' or 'vertex', got {shading!r}")
    view = eye_from_world(scene.camera)
    lights = eye_space_lights(scene.lights, view)
    mi_scene = geometry_scene(meshes)[0] if shadows and scene.lights else None
    values = dict(values or {})

    shape_index = gbuffer.shape_index.reshape(-1)
    front = gbuffer.front_facing.reshape(-1)
    out = []
    for s, (shape, mesh) in enumerate(zip(scene.shapes, meshes)):
        pix = np.nonzero(shape_index == s)[0]
        if pix.size == 0:
            continue
        kwargs = {
            "material": shape.material,
            "model": model,
            "back_material": shape.back_material,
            "values": _shape_values(values, s, shape.back_material is None),
        }
        if shading == "fragment":
            p_world = gbuffer.position.reshape(-1, 3)[pix]
            n_world = gbuffer.normal.reshape(-1, 3)[pix]
            vis = light_visibility(mi_scene, p_world, n_world, scene.lights) if mi_scene else None
            lit = light_terms(
                vector3(transform_points(view, p_world)),
                vector3(transform_vectors(view, n_world)),
                lights,
                back_facing=mi.Bool(~front[pix]),
                visibility=_per_light(vis),
                **kwargs,
            )
        else:
            lit = _gouraud(mesh, gbuffer, pix, front[pix], view, lights, mi_scene, scene, kwargs)
        out.append((pix, lit))
    return out


def _per_light(visibility: np.ndarray | None) -> list[mi.Float] | None:
    if visibility is None:
        return None
    return [mi.Float(np.ascontiguousarray(visibility[:, i], dtype=np.float32)) for i in range(visibility.shape[1])]


def _shape_values(values: dict[str, object], s: int, one_material: bool) -> dict[str, object]:
    """Shape ``s``'s share of ``values`` under the kernel's keys (``shapes[s].material.<field>`` as ``material.*``)."""
    out = {}
    for key, value in values.items():
        if key.startswith(("lights[", "light_model.")):
            out[key] = value
        for side in ("material", "back_material"):
            prefix = f"shapes[{s}].{side}."
            if key.startswith(prefix):
                out[side + "." + key[len(prefix) :]] = value
                if side == "material" and one_material:
                    out.setdefault("back_material." + key[len(prefix) :], value)
    return out


def _gouraud(mesh, gbuffer, pix, front, view, lights, mi_scene, scene, kwargs) -> dict[str, mi.Color3f]:
    """GL's per-vertex lighting of ``mesh``, interpolated to the pixels ``pix`` (perspective-correct barycentrics).

    With two-sided lighting GL lights each vertex for both sides and picks per
    primitive by its facing; with separate specular it interpolates the
    clamped primary and secondary colours apart and sums them per fragment.
    """
    model = scene.light_model
    vis = light_visibility(mi_scene, mesh.positions, mesh.normals, scene.lights) if mi_scene else None
    p_eye = vector3(transform_points(view, mesh.positions))
    n_eye = vector3(transform_vectors(view, mesh.normals))
    tri = mesh.faces[gbuffer.prim_index.reshape(-1)[pix]]
    corners = [mi.UInt32(np.ascontiguousarray(tri[:, k], dtype=np.uint32)) for k in range(3)]
    w = gbuffer.barycentric.reshape(-1, 3)[pix]
    weights = [mi.Float(np.ascontiguousarray(w[:, k], dtype=np.float32)) for k in range(3)]

    def interpolate(colour: mi.Color3f) -> mi.Color3f:
        return sum((weights[k] * dr.gather(mi.Color3f, colour, corners[k]) for k in range(3)), mi.Color3f(0.0))

    def side(is_back: bool) -> dict[str, mi.Color3f]:
        facing = dr.full(mi.Bool, is_back, dr.width(p_eye)) if model.two_side else None
        lit = light_terms(p_eye, n_eye, lights, back_facing=facing, visibility=_per_light(vis), **kwargs)
        out = {term: interpolate(colour) for term, colour in lit.items()}
        if model.clamp and model.separate_specular:
            primary = dr.clip(lit["emission"] + lit["ambient"] + lit["diffuse"], 0.0, 1.0)
            out["total"] = dr.clip(interpolate(primary) + interpolate(dr.clip(lit["specular"], 0.0, 1.0)), 0.0, 1.0)
        return out

    lit = side(False)
    if model.two_side and not front.all():
        back = side(True)
        facing_back = mi.Bool(~front)
        lit = {term: dr.select(facing_back, back[term], lit[term]) for term in TERMS}
    return lit


def light_images(
    scene: Scene,
    gbuffer: GBuffer,
    *,
    meshes: list[TriangleMesh] | None = None,
    terms: Sequence[str] = ("ambient", "diffuse", "specular"),
) -> list[np.ndarray]:
    """Each light's own (H, W, 3) contribution to GL's unclamped colour: a_cli ambient + diffuse + specular.

    ``terms`` picks which of the three are summed.

    GL's colour is linear in each light's colours before clamping, so the
    unclamped total is the scene's emission and global ambient plus the sum
    of these images; scaling a light's colours by g scales its image by g.
    """
    meshes = scene_meshes(scene) if meshes is None else meshes
    model = dataclasses.replace(scene.light_model, clamp=False, ambient=(0.0, 0.0, 0.0, 1.0))
    height, width = gbuffer.shape_index.shape
    shaded = [
        shade_pixels(dataclasses.replace(scene, lights=(light,), light_model=model), gbuffer, meshes=meshes)
        for light in scene.lights
    ]
    rows = [[sum((dr.ravel(lit[t]) for t in terms[1:]), dr.ravel(lit[terms[0]])) for _, lit in s] for s in shaded]
    dr.eval(rows)  # every light's image in one go
    out = []
    for per_shape, values in zip(shaded, rows):
        image = np.zeros((height * width, 3), dtype=np.float32)
        for (pix, _), value in zip(per_shape, values):
            image[pix] = value.numpy().reshape(-1, 3)
        out.append(image.reshape(height, width, 3))
    return out
