"""A float64 NumPy transcription of the GL 2.1 section 2.14.1 equation, for tests only.

Written independently of the Dr.Jit kernel, line for line from the
specification, so the kernel can be checked against the formula on random
inputs (and on reflect-Phong, which real OpenGL does not have).
"""

from __future__ import annotations

import numpy as np


def dot(a, b):
    return np.sum(a * b, axis=-1, keepdims=True)


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def power(x, e):
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(e == 0, 1.0, np.where(x > 0, x ** np.float64(e), 0.0))


def light_vertices_ref(positions, normals, lights, material, model, back_facing=None, back_material=None):
    V = np.asarray(positions, np.float64)
    n = unit(np.asarray(normals, np.float64))
    rgb = lambda c: np.asarray(c[:3], np.float64)  # noqa: E731
    mats = [material, back_material or material]
    side = np.zeros((len(V), 1), int)
    if model.two_side and back_facing is not None:
        side = np.asarray(back_facing, bool).reshape(-1, 1).astype(int)
        n = np.where(side == 1, -n, n)

    def m(key):
        a, b = (rgb(getattr(x, key)) for x in mats)
        return np.where(side == 1, b, a)

    s_rm = np.where(side == 1, mats[1].shininess, mats[0].shininess)
    e_cm, a_cm, d_cm, s_cm = m("emission"), m("ambient"), m("diffuse"), m("specular")
    VP_e = unit(-V) if model.local_viewer else np.array([0.0, 0.0, 1.0])

    ambient = a_cm * rgb(model.ambient)
    diffuse = np.zeros_like(V)
    specular = np.zeros_like(V)
    for L in lights:
        P = np.asarray(L.position, np.float64)
        if P[3] != 0:
            to_light = P[:3] / P[3] - V
            d = np.linalg.norm(to_light, axis=-1, keepdims=True)
            att = 1.0 / (L.constant_attenuation + L.linear_attenuation * d + L.quadratic_attenuation * d * d)
        else:
            to_light = np.broadcast_to(P[:3], V.shape)
            att = np.ones((len(V), 1))
        VP = unit(to_light)
        if L.spot_cutoff != 180:
            c = np.maximum(dot(-VP, unit(np.asarray(L.spot_direction, np.float64))), 0.0)
            cos_cut = np.cos(np.float32(np.radians(L.spot_cutoff)))
            spot = np.where(c >= cos_cut, power(c, L.spot_exponent), 0.0)
        else:
            spot = np.ones((len(V), 1))
        n_l = dot(n, VP)
        f = (n_l > 0).astype(np.float64)
        if model.specular == "blinn":
            cos_s = dot(n, unit(VP + VP_e))
        else:
            cos_s = dot(2 * n_l * n - VP, VP_e)
        ambient = ambient + att * spot * a_cm * rgb(L.ambient)
        diffuse = diffuse + att * spot * np.maximum(n_l, 0) * d_cm * rgb(L.diffuse)
        specular = specular + att * spot * f * power(np.maximum(cos_s, 0), s_rm) * s_cm * rgb(L.specular)
    emission = np.broadcast_to(e_cm, V.shape)
    primary = emission + ambient + diffuse
    if model.clamp and model.separate_specular:
        total = np.clip(np.clip(primary, 0, 1) + np.clip(specular, 0, 1), 0, 1)
    elif model.clamp:
        total = np.clip(primary + specular, 0, 1)
    else:
        total = primary + specular
    return {"emission": emission, "ambient": ambient, "diffuse": diffuse, "specular": specular, "total": total}
