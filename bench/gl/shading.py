"""The kernel applied to a scene's G-buffer: GL's images of a scene, per fragment or per vertex.

``shade_image`` lights the G-buffer's hit points (per fragment, as the
lecture's shader) or the mesh vertices with the colours interpolated across
each triangle (per vertex, GL's fixed-function Gouraud shading).  Lights move
to eye space as glLight moves them with the modelview matrix.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from bench.gl.gbuffer import GBuffer, light_visibility, render_gbuffer
from bench.gl.kernel import TERMS, light_vertices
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
    model = scene.light_model
    shading = shading or model.shading
    if shading not in ("fragment", "vertex"):
        raise ValueError(f"shading: must be 'fragment' or 'vertex', got {shading!r}")
    meshes = scene_meshes(scene) if meshes is None else meshes
    gb = render_gbuffer(scene, meshes) if gbuffer is None else gbuffer
    view = eye_from_world(scene.camera)
    lights = eye_space_lights(scene.lights, view)
    mi_scene = geometry_scene(meshes)[0] if shadows and scene.lights else None

    height, width = gb.shape_index.shape
    images = {term: np.zeros((height * width, 3), dtype=np.float32) for term in TERMS}
    shape_index = gb.shape_index.reshape(-1)
    front = gb.front_facing.reshape(-1)
    for s, (shape, mesh) in enumerate(zip(scene.shapes, meshes)):
        pix = np.nonzero(shape_index == s)[0]
        if pix.size == 0:
            continue
        kwargs = {"material": shape.material, "model": model, "back_material": shape.back_material}
        if shading == "fragment":
            p_world = gb.position.reshape(-1, 3)[pix]
            n_world = gb.normal.reshape(-1, 3)[pix]
            vis = light_visibility(mi_scene, p_world, n_world, scene.lights) if mi_scene else None
            lit = light_vertices(
                transform_points(view, p_world),
                transform_vectors(view, n_world),
                lights,
                back_facing=~front[pix],
                visibility=vis,
                **kwargs,
            )
            for term in TERMS:
                images[term][pix] = lit[term]
        else:
            vis = light_visibility(mi_scene, mesh.positions, mesh.normals, scene.lights) if mi_scene else None
            p_eye = transform_points(view, mesh.positions)
            n_eye = transform_vectors(view, mesh.normals)
            sides = [(True, None)]
            if model.two_side:
                # GL lights each vertex for both sides and picks per primitive by its facing
                ones = np.ones(len(p_eye), dtype=bool)
                sides = [(True, ~ones), (False, ones)]
            tri = mesh.faces[gb.prim_index.reshape(-1)[pix]]
            w = gb.barycentric.reshape(-1, 3)[pix][:, :, None]
            for is_front, back in sides:
                sel = front[pix] == is_front if model.two_side else np.ones(pix.size, dtype=bool)
                if not sel.any():
                    continue
                lit = light_vertices(p_eye, n_eye, lights, back_facing=back, visibility=vis, **kwargs)
                for term in TERMS:
                    images[term][pix[sel]] = (w[sel] * lit[term][tri[sel]]).sum(axis=1)
                if model.clamp and model.separate_specular:
                    # GL interpolates the clamped primary and secondary colours apart and sums them per fragment
                    primary = np.clip(lit["emission"] + lit["ambient"] + lit["diffuse"], 0.0, 1.0)
                    secondary = np.clip(lit["specular"], 0.0, 1.0)
                    both = (w[sel] * primary[tri[sel]]).sum(axis=1) + (w[sel] * secondary[tri[sel]]).sum(axis=1)
                    images["total"][pix[sel]] = np.clip(both, 0.0, 1.0)
    return {term: img.reshape(height, width, 3) for term, img in images.items()}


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
    out = []
    for light in scene.lights:
        alone = dataclasses.replace(scene, lights=(light,), light_model=model)
        img = shade_image(alone, gbuffer, meshes=meshes)
        out.append(sum((img[t] for t in terms), np.zeros_like(img["total"])))
    return out
