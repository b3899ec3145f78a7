"""An imported glTF's physical total against Mitsuba 3 rendering the same glTF data directly.

The model: a Lambertian floor and box (metallic 0, KHR_materials_specular's specularFactor 0, so no specular
lobe), two point lights (one with a range, which the physical side does not window: physical light is 1/d^2)
and a camera.  Mitsuba's side is built here from the numbers put into the glTF, not from the testbench's scene:
the world-space triangles by this file's own transforms, a ``point`` emitter of intensity I x colour for each
light (glTF's intensity as viewers use it), a ``diffuse`` BSDF of the base colour, a ``perspective`` sensor
from the camera node's yfov, aspect ratio and transform, and the ``path`` integrator.  The totals agree within
the two renders' noise (z-scores with the standard error of the means, as tests/test_physical.py compares Monte
Carlo images), over the whole image and over each quarter of it (a mirrored or misplaced view fails there).
"""

from __future__ import annotations

import math

import mitsuba as mi
import numpy as np
from gltf_models import GltfBuilder, cube, quad, rotation_x, rotation_y

from bench.compare.stats import image_mean_stderr
from bench.gl import render_gbuffer
from bench.opengl.pixel_check import same_shape_neighbourhood
from bench.physical import PhysicalOptions, render_terms
from bench.scene import with_overrides
from bench.scene.imported import import_model
from bench.scene.mitsuba import scene_meshes

FLOOR, BOX = (0.7, 0.7, 0.7), (0.8, 0.4, 0.2)
LIGHTS = [((-1.0, 2.0, 1.0), (1.0, 0.9, 0.8), 6.0, 8.0), ((1.5, 1.5, -0.5), (0.6, 0.7, 1.0), 4.0, None)]
EYE, PITCH, YFOV, ASPECT = (0.0, 2.2, 3.6), -30.0, 50.0, 4 / 3
BOX_AT, BOX_YAW = (0.2, 0.5, -0.2), 30.0


def build() -> GltfBuilder:
    g = GltfBuilder()
    floor_m = g.material("floor", base=FLOOR, roughness=1.0, specular=0.0)
    box_m = g.material("box", base=BOX, roughness=1.0, specular=0.0)
    p, i = quad(10.0, 10.0)
    g.mesh([{"positions": p, "indices": i.astype(np.uint16), "material": floor_m}])
    cp, cn, ci = cube(0.5)
    g.mesh([{"positions": cp, "normals": cn, "indices": ci.astype(np.uint16), "material": box_m}])
    nodes = [g.node(mesh=0), g.node(mesh=1, translation=list(BOX_AT), rotation=rotation_y(BOX_YAW))]
    for k, (position, colour, intensity, light_range) in enumerate(LIGHTS):
        extra = {} if light_range is None else {"range": light_range}
        nodes.append(g.node(light=g.light("point", colour, intensity, f"p{k}", **extra), translation=list(position)))
    nodes.append(g.node(camera=g.camera(math.radians(YFOV), ASPECT), translation=list(EYE),
                        rotation=rotation_x(PITCH)))  # fmt: skip
    g.scene(nodes)
    return g


def mitsuba_direct(tmp_path, resolution: tuple[int, int], spp: int, passes: int) -> np.ndarray:
    """The glTF's numbers rendered by Mitsuba's own plugins (module docstring): ``passes`` independent images of
    ``spp`` samples per pixel, (passes, H, W, 3)."""
    c, s = math.cos(math.radians(BOX_YAW)), math.sin(math.radians(BOX_YAW))
    p, i = quad(10.0, 10.0)
    cp, _, ci = cube(0.5)
    box = cp @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]).T + BOX_AT
    shapes = {}
    for name, (positions, indices, albedo) in {"floor": (p, i, FLOOR), "box": (box, ci, BOX)}.items():
        mesh = mi.Mesh(name, len(positions), len(indices) // 3, has_vertex_normals=False)
        params = mi.traverse(mesh)
        params["vertex_positions"] = np.ravel(np.asarray(positions, np.float32))
        params["faces"] = np.ravel(np.asarray(indices, np.uint32))
        params.update()
        mesh.write_ply(str(tmp_path / f"{name}.ply"))
        shapes[name] = {"type": "ply", "filename": str(tmp_path / f"{name}.ply"), "face_normals": True,
                        "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": albedo}}}  # fmt: skip
    for k, (position, colour, intensity, _) in enumerate(LIGHTS):
        shapes[f"light{k}"] = {"type": "point", "position": position,
                               "intensity": {"type": "rgb", "value": [intensity * v for v in colour]}}  # fmt: skip
    pitch = math.radians(PITCH)
    forward, up = [0.0, math.sin(pitch), -math.cos(pitch)], [0.0, math.cos(pitch), math.sin(pitch)]
    sensor = {"type": "perspective", "fov": YFOV, "fov_axis": "y",
              "to_world": mi.ScalarTransform4f().look_at(origin=EYE, target=np.add(EYE, forward).tolist(), up=up),
              "film": {"type": "hdrfilm", "width": resolution[0], "height": resolution[1], "rfilter": {"type": "box"},
                       "pixel_format": "rgb"},
              "sampler": {"type": "independent", "sample_count": spp}}  # fmt: skip
    scene = mi.load_dict({"type": "scene", "integrator": {"type": "path", "max_depth": PhysicalOptions().max_depth},
                          "sensor": sensor, **shapes})  # fmt: skip
    return np.stack([np.asarray(mi.render(scene, seed=17 + k, spp=spp), dtype=np.float64)[..., :3]
                     for k in range(passes)])  # fmt: skip


def comparable_pixels(scene, meshes, direct: np.ndarray) -> np.ndarray:
    """Where the two renders estimate the same number: Mitsuba's film averages each pixel's area, the testbench
    takes its centre, so only pixels whose 3 x 3 neighbourhood sees one face of one shape (the box's faces meet at
    edges where the light changes at once) and no shadow edge (the exact direct light within 25 % of the
    centre's at every neighbour)."""
    gb = render_gbuffer(scene, meshes)
    faces = np.column_stack([gb.shape_index.ravel(), np.round(gb.normal.reshape(-1, 3) * 100)])
    label = np.unique(faces, axis=0, return_inverse=True)[1].reshape(gb.hit.shape)
    same = same_shape_neighbourhood(np.where(gb.hit, label, -1))
    height, width = direct.shape
    padded = np.pad(direct, 1, mode="edge")
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            near = padded[1 + dy : 1 + dy + height, 1 + dx : 1 + dx + width]
            same &= np.abs(near - direct) <= 0.25 * np.maximum(direct, 1e-9)
    return same


def regions(mask: np.ndarray) -> dict[str, np.ndarray]:
    """The whole mask and each quarter of the image (a mirrored or misplaced view fails in a quarter)."""
    height, width = mask.shape
    out = {"all": mask}
    top, bottom, left, right = (
        slice(0, height // 2),
        slice(height // 2, None),
        slice(0, width // 2),
        slice(width // 2, None),
    )
    quarters = {"top left": (top, left), "top right": (top, right), "bottom left": (bottom, left),
                "bottom right": (bottom, right)}  # fmt: skip
    for name, (rows, cols) in quarters.items():
        quarter = np.zeros_like(mask)
        quarter[rows, cols] = mask[rows, cols]
        out[name] = quarter
    return out


def test_the_physical_total_is_mitsubas_own_render_of_the_gltf(tmp_path):
    """z = (testbench - Mitsuba) / sqrt(se_testbench^2 + se_Mitsuba^2) within 4 for the means over the comparable
    pixels and each quarter's, and the means within 1 %: the testbench's errors from its per-pixel sample variance,
    Mitsuba's from the spread of 8 independent passes' means."""
    path = build().write(tmp_path, "lit", "glb")
    scene = import_model(path)
    assert scene.camera.resolution == (341, 256)
    scene = with_overrides(scene, resolution=(64, 48))
    assert [light.falloff.range for light in scene.lights] == [8.0, None]
    assert [m.material.specular[:3] for m in scene.shapes] == [(0.0, 0.0, 0.0)] * 2
    meshes = scene_meshes(scene)
    terms = render_terms(scene, 1024, 5, meshes=meshes)
    ours = terms["total"]
    mask = comparable_pixels(scene, meshes, terms["diffuse"].mean.sum(axis=-1))
    assert mask.sum() > 0.3 * mask.size
    passes = mitsuba_direct(tmp_path, (64, 48), 128, 8)
    for name, region in regions(mask).items():
        a, b = ours.mean[region].mean(), passes.mean(axis=0)[region].mean()
        pass_means = passes[:, region].mean(axis=(1, 2))
        se = math.hypot(image_mean_stderr(ours.stderr[region]), pass_means.std(ddof=1) / math.sqrt(len(passes)))
        print(f"{name}: {int(region.sum())} pixels, testbench {a:.5f}, Mitsuba {b:.5f}, ratio {a / b:.4f}, "
              f"z {(a - b) / se:+.2f}")  # fmt: skip
        assert abs(a - b) < 4.0 * se, (name, a, b, (a - b) / se)
        assert abs(a / b - 1.0) < 0.01, (name, a / b)
