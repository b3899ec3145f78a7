"""Hand calculations for ``tests/test_predictions.py``: GL 2.1's lighting and the physical direct light, in NumPy.

Written from the OpenGL 2.1 specification's lighting equation (section 2.14.1) and the mapping to physical
lights as the docstrings of ``bench.physical`` derive it, not from
``bench.gl``, ``bench.laws.gl`` or ``bench.physical``'s code: an independent re-derivation, so that a mistake
in the pipeline's lighting shows up as a disagreement instead of being shared.  The only things taken from
the pipeline are geometry: the G-buffer (what each pixel centre sees), the tessellated meshes (for per-vertex
shading) and, for shadows, ``bench.gl.gbuffer.light_visibility``.

Everything is float64 and in world space.  GL lights in eye space, but the modelview of ``gluLookAt`` is a
rigid motion, so every distance and dot product of the equation is the same in world space: the lights of a
scene file are already in world space (set after the camera transform), the local viewer sits at the camera's
eye, and the infinite viewer's VP_e = (0, 0, 1) in eye space is the camera's backward direction
(eye - target) / |eye - target| in world space.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from bench.scene.model import Light, LightModel, Material, Scene

TERMS = ("emission", "ambient", "diffuse", "specular", "total")


def unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(norm > 0, norm, 1.0)


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...k,...k->...", a, b)


def rgb(c) -> np.ndarray:
    return np.asarray(c[:3], dtype=np.float64)


# ---------------------------------------------------------------------------------------------------------------
# Geometry of one light


def to_light(light: Light, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """VP (unit, from the points towards the light) and the distance d (inf for a directional light)."""
    x, y, z, w = light.position
    if w == 0.0:
        return np.broadcast_to(unit(np.array([x, y, z])), p.shape), np.full(len(p), np.inf)
    v = np.array([x, y, z]) / w - p
    d = np.linalg.norm(v, axis=-1)
    return v / d[:, None], d


def cos_cutoff(light: Light) -> float:
    """cos(cutoff) as Mesa stores it: cosf of the angle in radians, in float32, clamped to >= 0."""
    c = np.cos(np.float32(light.spot_cutoff * np.pi / 180.0))
    return max(float(c), 0.0)


def spot(light: Light, vp: np.ndarray) -> np.ndarray:
    """GL's spot_i: (-VP . s)^e where -VP . s >= cos(cutoff), 0 below; 1 without a spot (cutoff 180)."""
    if light.spot_cutoff == 180.0:
        return np.ones(len(vp))
    c = -vp @ unit(np.asarray(light.spot_direction, dtype=np.float64))
    return np.where(c >= cos_cutoff(light), np.maximum(c, 0.0) ** light.spot_exponent, 0.0)


def gl_attenuation(light: Light, d: np.ndarray) -> np.ndarray:
    """att_i = 1 / (k0 + k1 d + k2 d^2) for a positional light, 1 for a directional one."""
    if light.position[3] == 0.0:
        return np.ones(len(d))
    return 1.0 / (light.constant_attenuation + light.linear_attenuation * d + light.quadratic_attenuation * d * d)


# ---------------------------------------------------------------------------------------------------------------
# GL 2.1's equation at points


def viewer_directions(scene: Scene, p: np.ndarray) -> np.ndarray:
    """VP_e in world space: towards the eye (local viewer) or the camera's backward direction (infinite viewer)."""
    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    if scene.light_model.local_viewer:
        return unit(eye - p)
    backward = unit(eye - np.asarray(scene.camera.target, dtype=np.float64))
    return np.broadcast_to(backward, p.shape)


def gl_points(scene: Scene, p: np.ndarray, n: np.ndarray, material: Material) -> dict[str, np.ndarray]:
    """c = e_cm + a_cm a_cs + sum_i att_i spot_i (a_cm a_cli + (n (.) VP_i) d_cm d_cli + f_i (n (.) h_i)^s s_cm s_cli).

    Per term (N, 3), for points p with unit normals n (already flipped for a back face) and one material.
    u (.) v = max(u . v, 0); h_i = normalize(VP_i + VP_e) (Blinn-Phong) or, for the lecture's
    ``specular = 'phong'``, the factor is (reflect(-VP_i, n) . VP_e)^s; f_i = 1 where n . VP_i > 0, else 0;
    0^0 = 1.  'total' is clamped to [0, 1] when the light model clamps (the specular sum on its own first with
    separate specular).
    """
    model: LightModel = scene.light_model
    count = len(p)
    zero = np.zeros((count, 3))
    emission = zero + rgb(material.emission)
    ambient = zero + rgb(material.ambient) * rgb(model.ambient)
    diffuse, specular = zero.copy(), zero.copy()
    v = viewer_directions(scene, p)
    s = float(material.shininess)
    for light in scene.lights:
        vp, d = to_light(light, p)
        k = gl_attenuation(light, d) * spot(light, vp)
        ambient = ambient + k[:, None] * (rgb(material.ambient) * rgb(light.ambient))
        n_vp = dot(n, vp)
        diffuse = diffuse + (k * np.maximum(n_vp, 0.0))[:, None] * (rgb(material.diffuse) * rgb(light.diffuse))
        if model.specular == "blinn":
            c = dot(n, unit(vp + v))
        else:
            c = dot(2.0 * n_vp[:, None] * n - vp, v)
        factor = np.where(n_vp > 0.0, np.maximum(c, 0.0) ** s, 0.0)
        specular = specular + (k * factor)[:, None] * (rgb(material.specular) * rgb(light.specular))
    primary = emission + ambient + diffuse
    if not model.clamp:
        total = primary + specular
    elif model.separate_specular:
        total = np.clip(np.clip(primary, 0.0, 1.0) + np.clip(specular, 0.0, 1.0), 0.0, 1.0)
    else:
        total = np.clip(primary + specular, 0.0, 1.0)
    return {"emission": emission, "ambient": ambient, "diffuse": diffuse, "specular": specular, "total": total}


def gl_image(scene: Scene, gb, meshes) -> dict[str, np.ndarray]:
    """GL's (H, W, 3) term images of ``scene`` at the G-buffer: per fragment, or per vertex and interpolated.

    Per fragment: the equation at each pixel's hit point with its interpolated normal.  Per vertex (Gouraud):
    the equation at the mesh vertices, the five colours (the clamped total included, as GL clamps per vertex)
    interpolated with the hit's barycentrics.  Two-sided lighting: where the pixel sees the back of its
    triangle (``gb.front_facing``), -n and the back material (GL picks the side per primitive).  Without
    two-sided lighting every face uses n and the front material.  0 where no surface is seen.
    """
    height, width = gb.shape_index.shape
    out = {t: np.zeros((height, width, 3)) for t in TERMS}
    two_side = scene.light_model.two_side
    for index, (shape, mesh) in enumerate(zip(scene.shapes, meshes)):
        sel = gb.shape_index == index
        if not sel.any():
            continue
        front = gb.front_facing[sel] if two_side else np.ones(int(sel.sum()), dtype=bool)
        back_material = shape.back_material or shape.material
        if scene.light_model.shading == "fragment":
            p, n = gb.position[sel], unit(gb.normal[sel])
            lit_front = gl_points(scene, p, n, shape.material)
            lit_back = gl_points(scene, p, -n, back_material) if two_side else lit_front
            values = {t: np.where(front[:, None], lit_front[t], lit_back[t]) for t in TERMS}
        else:
            n = unit(mesh.normals)
            at_front = gl_points(scene, mesh.positions, n, shape.material)
            at_back = gl_points(scene, mesh.positions, -n, back_material) if two_side else at_front
            tri = mesh.faces[gb.prim_index[sel]]
            w = gb.barycentric[sel][:, :, None]
            values = {
                t: np.where(front[:, None], (w * at_front[t][tri]).sum(axis=1), (w * at_back[t][tri]).sum(axis=1))
                for t in TERMS
            }
        for t in TERMS:
            out[t][sel] = values[t]
    return out


def light_image(scene: Scene, light: Light, gb, meshes) -> np.ndarray:
    """One light's own image: its ambient + diffuse + specular terms, unclamped (no global ambient, no emission)."""
    model = dataclasses.replace(scene.light_model, clamp=False, ambient=(0.0, 0.0, 0.0, 1.0))
    alone = gl_image(dataclasses.replace(scene, lights=(light,), light_model=model), gb, meshes)
    return alone["ambient"] + alone["diffuse"] + alone["specular"]


def global_ambient_image(scene: Scene, gb, meshes) -> np.ndarray:
    """a_cm a_cs alone (the scene without its lights)."""
    return gl_image(dataclasses.replace(scene, lights=()), gb, meshes)["ambient"]


def unclamped_sum(images: dict[str, np.ndarray]) -> np.ndarray:
    return images["emission"] + images["ambient"] + images["diffuse"] + images["specular"]


# ---------------------------------------------------------------------------------------------------------------
# Scene changes, written out again: the light model's switches and the mapping's conventions


def with_model(scene: Scene, **changes) -> Scene:
    return dataclasses.replace(scene, light_model=dataclasses.replace(scene.light_model, **changes))


def with_lights(scene: Scene, change) -> Scene:
    return dataclasses.replace(scene, lights=tuple(change(light) for light in scene.lights))


def with_materials(scene: Scene, change) -> Scene:
    shapes = tuple(
        dataclasses.replace(
            shape,
            material=change(shape.material),
            back_material=None if shape.back_material is None else change(shape.back_material),
        )
        for shape in scene.shapes
    )
    return dataclasses.replace(scene, shapes=shapes)


def albedos(material: Material) -> tuple[np.ndarray, np.ndarray]:
    """The physical kd, ks: Kd and Ks, both divided by Kd + Ks in the channels where that exceeds 1."""
    kd, ks = rgb(material.diffuse), rgb(material.specular)
    total = kd + ks
    over = np.where(total > 1.0, total, 1.0)
    return kd / over, ks / over


def _rgba(c: np.ndarray, alpha: float) -> tuple[float, float, float, float]:
    return (float(c[0]), float(c[1]), float(c[2]), float(alpha))


def one_colour_per_light(scene: Scene) -> Scene:
    return with_lights(scene, lambda light: dataclasses.replace(light, specular=light.diffuse))


def no_per_light_ambient(scene: Scene) -> Scene:
    return with_lights(scene, lambda light: dataclasses.replace(light, ambient=(0.0, 0.0, 0.0, 1.0)))


def energy_rescale(scene: Scene) -> Scene:
    def change(m: Material) -> Material:
        kd, ks = albedos(m)
        return dataclasses.replace(m, diffuse=_rgba(kd, m.diffuse[3]), specular=_rgba(ks, m.specular[3]))

    return with_materials(scene, change)


def ambient_reflectance(scene: Scene) -> Scene:
    def change(m: Material) -> Material:
        kd, ks = albedos(m)
        return dataclasses.replace(m, ambient=_rgba(kd + ks, m.ambient[3]))

    return with_materials(scene, change)


def scaled_lights(scene: Scene, scales) -> Scene:
    """Each light's ambient, diffuse and specular colours times its scale."""

    def times(c, g: float):
        return (c[0] * g, c[1] * g, c[2] * g, c[3])

    lights = tuple(
        dataclasses.replace(light, ambient=times(light.ambient, g), diffuse=times(light.diffuse, g),
                            specular=times(light.specular, g))
        for light, g in zip(scene.lights, (float(v) for v in scales))
    )  # fmt: skip
    return dataclasses.replace(scene, lights=lights)


def with_global_ambient_scale(scene: Scene, g: float) -> Scene:
    a = scene.light_model.ambient
    return with_model(scene, ambient=(a[0] * g, a[1] * g, a[2] * g, a[3]))


def inverse_square(scene: Scene) -> Scene:
    """Attenuation (0, 0, 1) on every positional light."""

    def change(light: Light) -> Light:
        if light.position[3] == 0.0:
            return light
        return dataclasses.replace(light, constant_attenuation=0.0, linear_attenuation=0.0, quadratic_attenuation=1.0)

    return with_lights(scene, change)


# ---------------------------------------------------------------------------------------------------------------
# The physical side in closed form: emitters seen directly, direct light from the (delta) GL lights


def phong_exponent(scene: Scene, material: Material) -> float:
    """The modified Phong lobe's exponent: s for the lecture's Phong, s / 4 for Blinn-Phong."""
    return material.shininess if scene.light_model.specular == "phong" else material.shininess / 4.0


def physical_emission(scene: Scene, gb) -> np.ndarray:
    """An area emitter of radiance e_cm (the front material's) seen from the front of its shading normal."""
    out = np.zeros(gb.position.shape)
    toward_viewer = dot(gb.normal, -gb.ray_direction) > 0
    for index, shape in enumerate(scene.shapes):
        sel = (gb.shape_index == index) & toward_viewer
        out[sel] = rgb(shape.material.emission)
    return out


def direct_contributions(scene: Scene, gb, colour: str = "diffuse", part: str = "full") -> np.ndarray:
    """Each light's unshadowed direct light through the physical BSDF at the hit pixels, (N, L, 3).

    Light i emits pi C_i (C = its ``colour``: 'diffuse' for the total, 'specular' for the specular pass):
    a point light of intensity pi C_i with 1/d^2 falloff times GL's spot profile cos^e inside the cutoff, a
    directional light of irradiance pi C_i (times its constant spot factor).  The BRDF is the energy-rescaled
    Lambert kd / pi plus the normalised modified Phong lobe ks (s' + 2) / (2 pi) max(0, r . w_o)^s', with r
    the mirror of the view direction about the shading normal (turned to the viewer's side: the BSDF is
    two-sided, and with two-sided lighting a back material shows on the back), w_o towards the light and
    zero where the light is below the surface (n . w_o <= 0).  So the pi of the intensity cancels the
    BRDF's: L = C cos(theta_o) spot / d^2 (kd + ks (s' + 2) / 2 max(0, r . w_o)^s').
    ``part`` 'diffuse' or 'specular' keeps one lobe.  Rows follow the hit pixels in C order.
    """
    hit = gb.hit
    p, wi = gb.position[hit], -gb.ray_direction[hit]
    ns = unit(gb.normal[hit])
    behind = dot(ns, wi) < 0
    n = np.where(behind[:, None], -ns, ns)
    shape_index = gb.shape_index[hit]
    kd, ks, exponent = np.zeros((len(p), 3)), np.zeros((len(p), 3)), np.zeros(len(p))
    for index, shape in enumerate(scene.shapes):
        for side in (False, True):
            material = shape.material
            if side and scene.light_model.two_side and shape.back_material is not None:
                material = shape.back_material
            sel = (shape_index == index) & (behind == side)
            kd[sel], ks[sel] = albedos(material)
            exponent[sel] = phong_exponent(scene, material)
    if part == "diffuse":
        ks = ks * 0.0
    elif part == "specular":
        kd = kd * 0.0
    r = 2.0 * dot(n, wi)[:, None] * n - wi
    out = np.zeros((len(p), len(scene.lights), 3))
    for i, light in enumerate(scene.lights):
        wo, d = to_light(light, p)
        falloff = np.ones(len(p)) if light.position[3] == 0.0 else 1.0 / (d * d)
        cos_o = dot(n, wo)
        cr = dot(r, wo)
        lobe = np.where(cr > 0, np.maximum(cr, 0.0) ** exponent, 0.0)
        brdf_pi = kd + ks * ((exponent + 2.0) / 2.0 * lobe)[:, None]
        weight = np.where(cos_o > 0, cos_o * falloff * spot(light, wo), 0.0)
        out[:, i] = weight[:, None] * brdf_pi * rgb(getattr(light, colour))
    return out


def physical_direct(scene: Scene, gb, visibility: np.ndarray, colour: str = "diffuse", part: str = "full"):
    """The direct light of ``direct_contributions``, shadowed by ``visibility`` (N, L), as an (H, W, 3) image."""
    out = np.zeros(gb.position.shape)
    out[gb.hit] = (visibility[:, :, None] * direct_contributions(scene, gb, colour, part)).sum(axis=1)
    return out


# ---------------------------------------------------------------------------------------------------------------
# Calibration algebra and image statistics


def image_mean(img: np.ndarray, hit: np.ndarray) -> float:
    """Mean over the pixels that see a surface and the three channels."""
    return float(img[hit].sum() / max(int(hit.sum()) * 3, 1))


def mean_stderr(stderr: np.ndarray, hit: np.ndarray) -> float:
    """Standard error of ``image_mean`` of a Monte Carlo image: pixels independent, a pixel's channels fully
    correlated (they share their light paths; ``bench.compare.stats``), so a pixel's error is its channels' mean."""
    per_pixel = stderr[hit].mean(axis=-1)
    return float(np.sqrt(np.sum(per_pixel**2)) / max(per_pixel.size, 1))


def nnls_scales(columns: list[np.ndarray], target: np.ndarray, hit: np.ndarray) -> np.ndarray:
    """argmin_{g >= 0} sum over hit pixels and channels (sum_i g_i C_i - T)^2; a column black there keeps g = 1."""
    from scipy.optimize import nnls

    a = np.stack([c[hit].reshape(-1) for c in columns], axis=1)
    used = np.any(a != 0, axis=0)
    g = np.ones(a.shape[1])
    if used.any():
        g[used] = nnls(a[:, used], target[hit].reshape(-1))[0]
    return g


def scale_tolerance(columns: list[np.ndarray], g: np.ndarray, target: np.ndarray, hit: np.ndarray, eps: float):
    """First-order bound on how far the NNLS scales move when every column entry moves by up to eps relative.

    For the free scales g_F > 0 (the constrained ones stay at 0): g_F = M A_F^T t, M = (A_F^T A_F)^-1, so
    dg_F = M (dA_F^T r - A_F^T dA_F g_F) with r = t - A g; with |dA| <= eps |A| entrywise,
    |dg_F| <= eps |M| (A_F^T |r| + A_F^T A_F g_F) (A >= 0).  Twice that, for the second order.
    """
    a = np.stack([c[hit].reshape(-1) for c in columns], axis=1)
    free = g > 0
    free &= np.any(a != 0, axis=0)
    bound = np.zeros(len(g))
    if free.any():
        af = a[:, free]
        r = target[hit].reshape(-1) - a[:, free] @ g[free]
        m = np.linalg.inv(af.T @ af)
        bound[free] = 2.0 * eps * (np.abs(m) @ (af.T @ np.abs(r) + af.T @ (af @ g[free])))
    return bound


def calibrated_figures(emission, columns, target_total, hit, clamp: bool, stderr=None, g=None) -> dict:
    """The calibrated figures of a per-fragment scene whose unclamped colour is emission + sum_i g_i C_i.

    ``columns``: each light's image and the global ambient's (last); ``target_total``: the physical total,
    ``stderr`` its per-pixel standard error (0 if not given).  The scales fit target_total - emission (NNLS);
    the calibrated GL total is that sum at the fitted scales, clamped to [0, 1] if the scene clamps (per
    fragment the clamp acts on the sum itself).  Returns the scales, the total's bias %
    (100 (mean G - mean T) / mean T), its RMSE, its noise-corrected MSE mean((G - T)^2 - s^2) relative to
    (mean T)^2 (the RMSE itself carries the target's noise floor, which differs between renders), the
    per-channel biases, the fit's residual RMS (of the unclamped sum against target_total - emission) and
    the largest unclamped calibrated colour.
    """
    target = target_total - emission
    s = np.zeros_like(target) if stderr is None else stderr
    g = nnls_scales(columns, target, hit) if g is None else np.asarray(g, dtype=np.float64)
    fit = sum((gi * c for gi, c in zip(g, columns)), np.zeros_like(target))
    total = emission + fit
    if clamp:
        total = np.clip(total, 0.0, 1.0)
    t, r = total[hit], target_total[hit]
    mean_r = float(r.mean())
    return {
        "scales": g,
        "bias_percent": 100.0 * (float(t.mean()) - mean_r) / mean_r,
        "rmse": float(np.sqrt(np.mean((t - r) ** 2))),
        "relative_mse_corrected": float(np.mean((t - r) ** 2 - s[hit] ** 2)) / mean_r**2,
        "channel_bias_percent": 100.0 * (t.mean(axis=0) - r.mean(axis=0)) / r.mean(axis=0),
        "residual_rms": float(np.sqrt(np.mean((fit[hit] - target[hit]) ** 2))),
        "max_total": float((emission + fit)[hit].max()),
    }


def calibrated_noise(emission, columns, target_total, stderr, hit, clamp: bool, seed: int, replicas: int = 32):
    """Standard errors of ``calibrated_figures`` from the target's Monte Carlo noise, refit included.

    A parametric bootstrap: the target redrawn as T + s z, z ~ N(0, 1) per pixel and shared by its three
    channels (fully correlated, as in ``mean_stderr``), the scales refitted and the figures recomputed.
    """
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(replicas):
        z = rng.standard_normal(stderr.shape[:2])[..., None]
        draws.append(calibrated_figures(emission, columns, target_total + stderr * z, hit, clamp, stderr))
    return {key: np.std([d[key] for d in draws], axis=0, ddof=1) for key in draws[0] if key != "max_total"}


def square_over_point(a: float, h: float, s: np.ndarray) -> np.ndarray:
    """Irradiance of a small square emitter over that of its point stand-in, on a plane below it, to (a/h)^2.

    A Lambertian square of side a and radiance L, parallel to the plane at height h and facing it; the receiver
    at horizontal distance s from the square's centre, R^2 = h^2 + s^2.  The square gives

        E = L int cos(theta) cos(theta') / r^2 dA = L h^2 int f(u) dA,   f(u) = (h^2 + |s - u|^2)^-2,

    u over the square (both cosines are h / r).  Taylor about u = 0, averaged over the square (<u> = 0,
    <u_x^2> = <u_y^2> = a^2 / 12, <u_x u_y> = 0):  <f> = f(0) + (a^2 / 24) lap f(0) + O(a^4), and in 2D, for
    g(q) = (h^2 + q^2)^-2,  lap g = g'' + g'/q = (16 q^2 - 8 h^2) (h^2 + q^2)^-4.  So

        E = L A h^2 / R^4 [1 + (a^2 / 3) (2 s^2 - h^2) / R^4 + O((a/R)^4)],

    and the point stand-in (intensity L A cos(theta), the far field) gives L A h^2 / R^4: the ratio is the
    bracket.  Below the centre it is 1 - (a/h)^2 / 3 (the square's edges are farther and more oblique); it
    crosses 1 at s = h / sqrt(2).  The next term below the centre is 3 <rho^4> / h^4 = (7 / 60) (a/h)^4
    (<rho^4> = a^4 (1/40 + 1/72)); elsewhere it is smaller (checked numerically to s = 2h).
    """
    s = np.asarray(s, dtype=np.float64)
    r2 = h * h + s * s
    return 1.0 + (a * a / 3.0) * (2.0 * s * s - h * h) / (r2 * r2)


NEAR_FIELD_REMAINDER = 7.0 / 60.0  # times (a/h)^4: the largest O(a^4) term of square_over_point (below the centre)
