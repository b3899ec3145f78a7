"""The benchmark's baseline: the GL lighting equation in NumPy float32, and how results are compared with the kernel.

``numpy_light_vertices`` is a deliberate, independent copy of the fixed-function
equation of ``bench.gl.light_vertices``, written the way a careful NumPy user
would (planar arrays, one vectorised pass per light), so that the kernel's
speed-up is measured against a fair baseline.  It must not call the kernel's
code; tests/test_perf.py holds it equal to the kernel for every light model
switch.  ``compare`` checks NumPy's and Mesa's results against the kernel's
within ``CHECK_TOL``, away from the edges where float32 rounding may switch a
term on or off.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from bench.base.terms import GL_TERMS
from bench.scene import Light, LightModel, Material
from bench.tools.perf.workloads import Workload

CHECK_TOL = {"rtol": 1e-4, "atol": 1e-5}  # NumPy and Mesa against the kernel, away from cutoff edges
EDGE_TOL = 1e-5  # vertices this close to a spot cutoff or to n . l = 0 are left out of the checks


def _f32(c: Sequence[float]) -> np.ndarray:
    return np.asarray(c[:3], dtype=np.float64).astype(np.float32)[:, None]


def _product(a: Sequence[float], b: Sequence[float]) -> np.ndarray:
    return (np.asarray(a[:3], np.float64) * np.asarray(b[:3], np.float64)).astype(np.float32)[:, None]


def _pow_gl(x: np.ndarray, e: float) -> np.ndarray:
    """x^e in place for x >= 0, with GL's 0^0 = 1."""
    if e == 0:
        x[...] = 1.0
        return x
    return np.power(x, np.float32(e), out=x)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def numpy_light_vertices(
    positions: np.ndarray, normals: np.ndarray, lights: Sequence[Light], material: Material, model: LightModel
) -> dict[str, np.ndarray]:
    """The fixed-function equation of ``bench.gl`` in NumPy float32, for front faces without visibility.

    Planar (3, N) arrays and one vectorised pass per light (about 2.5x faster
    than (N, 3) arrays with einsum dots); returns the same (N, 3) terms as
    ``light_vertices``.
    """
    f32 = np.float32
    p = np.ascontiguousarray(np.asarray(positions, dtype=f32).T)
    n = np.ascontiguousarray(np.asarray(normals, dtype=f32).T)
    n *= 1.0 / np.sqrt(_dot(n, n))
    count = p.shape[1]
    to_eye = -p * (1.0 / np.sqrt(_dot(p, p))) if model.local_viewer else np.array([[0], [0], [1]], f32)
    ambient = np.zeros((3, count), f32) + _product(material.ambient, model.ambient)
    diffuse = np.zeros((3, count), f32)
    specular = np.zeros((3, count), f32)
    for light in lights:
        x, y, z, w = light.position
        scale = None
        if w != 0.0:
            to_light = np.array([[x / w], [y / w], [z / w]], f32) - p
            dist = np.sqrt(_dot(to_light, to_light))
            wi = to_light / dist
            k0, k1, k2 = (f32(k) for k in light.falloff.coefficients)  # the workloads' lights have GL's laws
            scale = 1.0 / (k0 + dist * (k1 + k2 * dist))
        else:
            wi = (np.array([[x], [y], [z]]) / math.sqrt(x * x + y * y + z * z)).astype(f32)
        if light.is_spot:
            s = np.asarray(light.spot_direction, np.float64)
            s = (s / np.linalg.norm(s)).astype(f32)[:, None]
            cos_spot = np.maximum(-_dot(wi, s), f32(0))
            inside = cos_spot >= np.cos(f32(math.radians(light.cone.cutoff)))
            spot = np.where(inside, _pow_gl(cos_spot.copy(), light.cone.exponent), f32(0))
            scale = spot if scale is None else scale * spot
        n_dot_l = _dot(n, wi)
        if model.specular == "blinn":
            h = wi + to_eye
            cos_spec = _dot(n, h) / np.sqrt(_dot(h, h))
        else:
            cos_spec = _dot(2.0 * n_dot_l * n - wi, to_eye)
        spec = np.where(n_dot_l > 0, _pow_gl(np.maximum(cos_spec, f32(0)), material.shininess), f32(0))
        lambert = np.maximum(n_dot_l, f32(0))
        ambient_light = _product(material.ambient, light.ambient)
        if scale is not None:
            spec *= scale
            lambert *= scale
            ambient_light = ambient_light * scale
        ambient += ambient_light
        diffuse += _product(material.diffuse, light.diffuse) * lambert
        specular += _product(material.specular, light.specular) * spec
    emission = np.broadcast_to(_f32(material.emission), (3, count))
    primary = emission + ambient + diffuse
    if model.clamp and model.separate_specular:
        total = np.clip(np.clip(primary, 0, 1) + np.clip(specular, 0, 1), 0, 1)
    elif model.clamp:
        total = np.clip(primary + specular, 0, 1)
    else:
        total = primary + specular
    return {t: np.ascontiguousarray(v.T) for t, v in zip(GL_TERMS, (emission, ambient, diffuse, specular, total))}


def unambiguous(w: Workload) -> np.ndarray:
    """Vertices at least ``EDGE_TOL`` away (in cosine, float64) from every spot cutoff and from n . l = 0.

    At those edges float32 rounding may switch a light's term on or off, so
    implementations may legitimately differ there.
    """
    p = w.positions.astype(np.float64)
    n = w.normals.astype(np.float64)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    ok = np.ones(len(p), dtype=bool)
    for light in w.lights:
        x, y, z, wh = light.position
        to_light = np.array([x, y, z]) / wh - p if wh != 0.0 else np.broadcast_to(np.array([x, y, z]), p.shape)
        wi = to_light / np.linalg.norm(to_light, axis=1, keepdims=True)
        ok &= np.abs(np.einsum("ij,ij->i", n, wi)) > EDGE_TOL
        if light.is_spot:
            s = np.asarray(light.spot_direction, np.float64)
            cos_spot = -wi @ (s / np.linalg.norm(s))
            ok &= np.abs(cos_spot - math.cos(math.radians(light.cone.cutoff))) > EDGE_TOL
    return ok


def compare(got: dict[str, np.ndarray] | np.ndarray, want: dict[str, np.ndarray], w: Workload) -> dict[str, Any]:
    """Check ``got`` (all terms, or Mesa's total alone) against the kernel's ``want`` within ``CHECK_TOL``."""
    got = got if isinstance(got, dict) else {"total": got}
    keep = unambiguous(w)
    worst, passed = 0.0, True
    for term, value in got.items():
        a, b = np.asarray(value, np.float64)[keep], np.asarray(want[term], np.float64)[keep]
        err = np.abs(a - b)
        passed &= bool(np.all(err <= CHECK_TOL["atol"] + CHECK_TOL["rtol"] * np.abs(b)))
        worst = max(worst, float(err.max(initial=0.0)))
    return {
        "passed": passed,
        "max_abs_diff": worst,
        "terms": list(got),
        "vertices": int(keep.sum()),
        "excluded_edge_vertices": int((~keep).sum()),
        **CHECK_TOL,
    }
