"""The OpenGL fixed-function lighting equation as one fused Dr.Jit kernel.

``light_vertices`` evaluates, per vertex in eye space, the OpenGL 2.1
lighting equation (section 2.14.1, "Lighting"):

    c = e_cm + a_cm a_cs
        + sum_i att_i spot_i ( a_cm a_cli + (n . VP_i) d_cm d_cli + f_i (n . h_i)^s_rm s_cm s_cli )

where u . v means max(u . v, 0) and

* VP_i is the unit vector from the vertex V to the light: normalize(P_i/w_i - V)
  for w_i != 0, normalize(P_i.xyz) for a directional light (w_i = 0);
* att_i = 1 / (k0 + k1 d + k2 d^2) with d = |P_i/w_i - V| for positional lights,
  1 for directional ones (their attenuation is ignored);
* spot_i = (-VP_i . s_i)^e_i if the cutoff c_i != 180 and -VP_i . s_i >= cos c_i,
  0 if below, 1 for c_i = 180 (s_i normalised; applies to directional lights too);
* h_i = normalize(VP_i + VP_e), VP_e = (0, 0, 1) for an infinite viewer and
  normalize(-V) for a local one; f_i = 1 if n . VP_i > 0, else 0;
* 0^0 = 1 (shininess 0 gives a constant specular factor, spot exponent 0 a flat spot).

``LightModel.specular = 'phong'`` replaces (n . h_i)^s by the lecture's
(reflect(-VP_i, n) . VP_e)^s, keeping the same gate f_i.  Two-sided lighting
uses -n and the back material for back-facing vertices; with separate specular
the specular sum is a secondary colour, clamped on its own and added after.

The light loop is unrolled in Python into a single kernel, specialised on each
light's structure (directional or positional, spot or not, which colour products
are non-zero); light and material values enter as opaque Dr.Jit variables, so
the compiled kernel is reused for any values with the same structure and the
same light-model switches.  Colour products (a_cm a_cli, d_cm d_cli, s_cm s_cli,
a_cm a_cs) are formed once on the host, in float64.  Float32 inputs in C order
are mapped without copies.  The power, spot factor, cutoff cosine and
attenuation are ``bench.laws.gl``'s, shared with the physical side and the
analyses.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import drjit as dr
import mitsuba as mi
import numpy as np

from bench.base.terms import GL_TERMS
from bench.laws import gl_power
from bench.scene.model import Light, LightModel, Material

TERMS = GL_TERMS


def _rgb(c) -> tuple[float, float, float]:
    return (float(c[0]), float(c[1]), float(c[2]))


def _product(a, b) -> tuple[float, float, float]:
    """Componentwise RGB product in float64 (plain floats: cheaper than NumPy for three values)."""
    return (float(a[0]) * float(b[0]), float(a[1]) * float(b[1]), float(a[2]) * float(b[2]))


def _unit(v) -> list[float]:
    x, y, z = (float(c) for c in v[:3])
    r = math.sqrt(x * x + y * y + z * z)
    return [x / r, y / r, z / r]


def _opaque_color(c) -> mi.Color3f:
    return dr.opaque(mi.Color3f, [float(c[0]), float(c[1]), float(c[2])])


def _opaque(v: float) -> mi.Float:
    return dr.opaque(mi.Float, float(v))


def vector3(a: np.ndarray, what: str = "points") -> mi.Vector3f:
    """An (N, 3) array as a Dr.Jit ``Vector3f`` (ValueError naming ``what`` for another shape)."""
    a = np.asarray(a)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{what}: expected an (N, 3) array, got shape {a.shape}")
    # One flat array in (no copy for C-ordered float32), unravelled by gathers inside the kernel.
    return dr.unravel(mi.Vector3f, mi.Float(np.ascontiguousarray(a, dtype=np.float32).reshape(-1)))


def _sided(front, back, is_back: mi.Bool | None):
    """A colour (an RGB tuple) or scalar per side as opaque Dr.Jit values, chosen per vertex where two-sided."""
    make = _opaque if isinstance(front, float) else _opaque_color
    value = make(front)
    if is_back is not None and front != back:
        value = dr.select(is_back, make(back), value)
    return value


def _colour_value(value) -> mi.Color3f:
    """A value given for a colour: a Dr.Jit Color3f as it is, an RGB(A) sequence as an opaque constant."""
    return value if dr.is_array_v(value) else _opaque_color(value)


def _scalar_value(value) -> mi.Float:
    return value if dr.is_array_v(value) else _opaque(value)


def _same(a, b) -> bool:
    """Whether two per-side values are known on the host to be equal (the same Dr.Jit value, or equal numbers)."""
    return a is b or (not dr.is_array_v(a) and not dr.is_array_v(b) and a == b)


def _sided_product(front_a, front_b, back_a, back_b, is_back: mi.Bool | None):
    """The colour product a b per side, or None if it is zero on both sides and nothing in it is a Dr.Jit value.

    Plain numbers are multiplied on the host in float64; a product with a
    Dr.Jit factor (a parameter being differentiated) is formed in the kernel.
    """
    factors = (front_a, front_b, back_a, back_b)
    if not any(dr.is_array_v(f) for f in factors):
        front, back = _product(front_a, front_b), _product(back_a, back_b)
        return _sided(front, back, is_back) if any(front) or any(back) else None
    value = _colour_value(front_a) * _colour_value(front_b)
    if is_back is not None and not (_same(front_a, back_a) and _same(front_b, back_b)):
        value = dr.select(is_back, _colour_value(back_a) * _colour_value(back_b), value)
    return value


def _sided_scalar(front, back, is_back: mi.Bool | None):
    """A scalar per side (``_sided``), either of which may be a Dr.Jit value."""
    if not dr.is_array_v(front) and not dr.is_array_v(back):
        return _sided(float(front), float(back), is_back)
    value = _scalar_value(front)
    if is_back is not None and not _same(front, back):
        value = dr.select(is_back, _scalar_value(back), value)
    return value


class _Values:
    """The kernel's inputs by the scene's keys: a scene's own numbers, or Dr.Jit values given in their place.

    ``values`` maps keys relative to one call, ``lights[i].<field>``,
    ``material.<field>``, ``back_material.<field>`` and
    ``light_model.ambient``, to Dr.Jit arrays (``mi.Color3f`` for a colour,
    ``mi.Float`` for a number) that replace the scene's: with gradients
    enabled on them the kernel runs in AD mode (``bench.tools.fit``).  With a
    cutoff given, ``lights[i].spot_cutoff_edge`` (a width in cos) gives the
    edge its derivative (``GLSpot.edge_derivative``).
    """

    def __init__(self, values: Mapping[str, object] | None):
        self.values = dict(values or {})

    def get(self, key: str, own):
        return self.values.get(key, own)

    def given(self, prefix: str, parameters: Mapping[str, object]) -> dict[str, object]:
        """Of a law's ``parameters``, those given a value in their place (``prefix`` + key), by key."""
        return {name: self.values[prefix + name] for name in parameters if prefix + name in self.values}

    def colour(self, key: str, own):
        """A colour as RGB: the given Dr.Jit value or the scene's first three components."""
        value = self.values.get(key)
        return value if value is not None else _rgb(own)


class _LightParams:
    """One light's values as opaque Dr.Jit scalars, and the structure the kernel is specialised on.

    Colour products with the material are formed on the host; a product that is
    zero on both sides is left out of the kernel (``None``).
    """

    def __init__(
        self, light: Light, index: int, front: Material, back: Material, is_back: mi.Bool | None, values: _Values
    ):
        key = f"lights[{index}]."
        x, y, z, w = light.position
        self.positional = w != 0.0
        if self.positional:
            self.position = dr.opaque(mi.Vector3f, [x / w, y / w, z / w])
            self.falloff = light.falloff
            self.falloff_values = values.given(key, light.falloff.parameters())
        else:
            self.direction = dr.opaque(mi.Vector3f, _unit((x, y, z)))
        self.is_spot = light.is_spot
        if self.is_spot:
            self.spot_direction = dr.opaque(mi.Vector3f, _unit(light.spot_direction))
            self.cone = light.cone
            self.cone_values = values.given(key, light.cone.parameters())
            self.edge = values.get(key + "spot_cutoff_edge", None) if self.cone_values else None
        for term in ("ambient", "diffuse", "specular"):
            light_colour = values.colour(key + term, getattr(light, term))
            product = _sided_product(
                values.colour(f"material.{term}", getattr(front, term)),
                light_colour,
                values.colour(f"back_material.{term}", getattr(back, term)),
                light_colour,
                is_back,
            )
            setattr(self, term, product)


def light_vertices(
    positions: np.ndarray,
    normals: np.ndarray,
    lights: Sequence[Light],
    material: Material,
    model: LightModel,
    *,
    back_facing: np.ndarray | None = None,
    back_material: Material | None = None,
    visibility: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Light N vertices with the fixed-function equation (see the module docstring).

    positions, normals: (N, 3) arrays in eye space (normals are normalised here,
    as with GL_NORMALIZE).  lights: ``Light``s with eye-space position and spot
    direction.  back_facing: optional (N,) bools; with ``model.two_side`` those
    vertices use -n and ``back_material`` (default: ``material``).
    visibility: optional (N, len(lights)) factors in [0, 1] multiplying each
    light's diffuse and specular terms (shadow rays; GL itself has none).

    Returns float32 (N, 3) arrays under ``TERMS``: 'emission', 'ambient'
    (global plus per-light), 'diffuse', 'specular' (all unclamped) and 'total',
    the colour the pipeline outputs (clamped if ``model.clamp``); (0, 3)
    arrays for N = 0.
    """
    p_eye = vector3(positions, "positions")
    n = vector3(normals, "normals")
    count = dr.width(p_eye)
    if dr.width(n) != count:
        raise ValueError(f"normals: {dr.width(n)} rows but positions has {count}")
    if visibility is not None:
        visibility = np.asarray(visibility, dtype=np.float32)
        if visibility.shape != (count, len(lights)):
            raise ValueError(f"visibility: expected shape {(count, len(lights))}, got {visibility.shape}")
    if count == 0:  # no vertices, no kernel (Dr.Jit cannot launch over zero lanes)
        if len(lights) > model.max_lights:
            raise ValueError(f"lights: {len(lights)} lights but the light model allows {model.max_lights}")
        return {name: np.zeros((0, 3), dtype=np.float32) for name in TERMS}
    if back_facing is not None:
        back_facing = np.asarray(back_facing, dtype=bool).reshape(-1)
        if back_facing.shape[0] != count:
            raise ValueError(f"back_facing: expected {count} entries, got {back_facing.shape[0]}")
    lit = light_terms(
        p_eye,
        n,
        lights,
        material,
        model,
        back_facing=mi.Bool(back_facing) if back_facing is not None else None,
        back_material=back_material,
        visibility=[mi.Float(np.ascontiguousarray(visibility[:, i])) for i in range(len(lights))]
        if visibility is not None
        else None,
    )
    # Interleave each output to (N, 3) row order inside the kernel; one fused launch for all five.
    outputs = [dr.ravel(lit[name]) for name in TERMS]
    dr.eval(*outputs)
    return {name: value.numpy().reshape(count, 3) for name, value in zip(TERMS, outputs)}


def light_terms(
    p_eye: mi.Vector3f,
    normals: mi.Vector3f,
    lights: Sequence[Light],
    material: Material,
    model: LightModel,
    *,
    back_facing: mi.Bool | None = None,
    back_material: Material | None = None,
    visibility: Sequence[mi.Float] | None = None,
    values: Mapping[str, object] | None = None,
) -> dict[str, mi.Color3f]:
    """The lighting equation on Dr.Jit arrays: ``light_vertices`` without the host's arrays, for AD.

    p_eye, normals: eye-space points and (unnormalised) normals; back_facing,
    visibility (one array per light): as in ``light_vertices``.  ``values``
    replaces scene numbers by Dr.Jit values, by key (``lights[i].diffuse``,
    ``lights[i].quadratic_attenuation``, ``lights[i].spot_cutoff`` in degrees,
    ``material.shininess``, ``back_material.specular``,
    ``light_model.ambient``, ...): with gradients enabled on them the same
    kernel is differentiated (``bench.tools.fit``).  Returns a ``mi.Color3f`` per
    term of ``TERMS``, unevaluated.
    """
    if len(lights) > model.max_lights:
        raise ValueError(f"lights: {len(lights)} lights but the light model allows {model.max_lights}")
    given = _Values(values)
    n = dr.normalize(normals)
    count = dr.width(p_eye)
    is_back = None
    back = material
    if model.two_side and back_facing is not None:
        is_back = back_facing
        n = dr.select(is_back, -n, n)
        back = back_material or material

    global_ambient = _sided_product(
        given.colour("material.ambient", material.ambient),
        given.colour("light_model.ambient", model.ambient),
        given.colour("back_material.ambient", back.ambient),
        given.colour("light_model.ambient", model.ambient),
        is_back,
    )
    emission = _sided(_rgb(material.emission), _rgb(back.emission), is_back)

    if model.local_viewer:
        to_eye = dr.normalize(-p_eye)
    else:
        to_eye = mi.Vector3f(0.0, 0.0, 1.0)
    shininess = _sided_scalar(
        given.get("material.shininess", material.shininess),
        given.get("back_material.shininess", back.shininess),
        is_back,
    )

    zero = mi.Color3f(dr.zeros(mi.Float, count))
    ambient = zero if global_ambient is None else global_ambient + zero
    diffuse = specular = zero
    for i, light in enumerate(lights):
        params = _LightParams(light, i, material, back, is_back, given)
        scale = None  # attenuation times spot factor; None stands for 1
        if params.positional:
            to_light = params.position - p_eye
            dist2 = dr.squared_norm(to_light)
            inv_dist = dr.rsqrt(dist2)
            dist = dist2 * inv_dist
            wi = to_light * inv_dist
            scale = params.falloff.attenuation(dist, params.falloff_values)
        else:
            wi = params.direction
        if params.is_spot:
            cos_spot = -dr.dot(wi, params.spot_direction)
            spot = params.cone.factor(cos_spot, params.cone_values)
            if params.edge is not None:
                spot = spot + params.cone.edge_derivative(cos_spot, params.cone_values, params.edge)
            scale = spot if scale is None else scale * spot
        direct = scale
        if visibility is not None:
            direct = visibility[i] if scale is None else scale * visibility[i]
        if params.ambient is not None:
            ambient = ambient + params.ambient if scale is None else dr.fma(params.ambient, scale, ambient)
        n_dot_l = dr.dot(n, wi)
        if params.diffuse is not None:
            lambert = dr.maximum(n_dot_l, 0.0)
            diffuse = dr.fma(params.diffuse, lambert if direct is None else lambert * direct, diffuse)
        if params.specular is not None:
            if model.specular == "blinn":
                cos_spec = dr.dot(n, dr.normalize(wi + to_eye))
            else:
                cos_spec = dr.dot(2.0 * n_dot_l * n - wi, to_eye)
            spec = dr.select(n_dot_l > 0, gl_power(dr.maximum(cos_spec, 0.0), shininess), 0.0)
            specular = dr.fma(params.specular, spec if direct is None else spec * direct, specular)

    emission = emission + zero
    primary = emission + ambient + diffuse
    if model.clamp:
        if model.separate_specular:
            total = dr.clip(dr.clip(primary, 0.0, 1.0) + dr.clip(specular, 0.0, 1.0), 0.0, 1.0)
        else:
            total = dr.clip(primary + specular, 0.0, 1.0)
    else:
        total = primary + specular
    return dict(zip(TERMS, (emission, ambient, diffuse, specular, total)))
