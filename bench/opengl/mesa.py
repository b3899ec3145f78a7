"""Mesa's fixed-function pipeline as an independent oracle for the GL 2.1 lighting equation.

``mesa_light_vertices`` lights vertices with real OpenGL (Mesa through PyOpenGL and
OSMesa, ``PYOPENGL_PLATFORM=osmesa``) and reads the per-vertex lit colours back
exactly, with feedback mode (GL 2.1 spec section 5.3): nothing is rasterised, so
the values are Mesa's float32 vertex-stage results, not 8-bit pixels.  Lighting
follows GL 2.1 section 2.14.1 (per vertex, eye space, Blinn-Phong half vector).

The ``set_*`` helpers load GL 2.1 lighting state; ``bench.opengl.mesa_render`` uses them
to render whole scenes (its own float framebuffer context).

Importing this module only sets ``PYOPENGL_PLATFORM=osmesa`` when unset; OpenGL is
imported and the one private OSMesa context created on first use, and every failure
there (no libOSMesa, OpenGL already bound to another platform) is a ``RuntimeError``
(``mesa_available()`` tells beforehand).  Each call makes that context current and
does not restore a context the caller had current.

Accuracy (measured against a float64 evaluation of section 2.14.1 on the same
float32-rounded inputs, 1 to 8 directional/point/spot lights): max abs error 6e-6
for shininess <= 10 and 2.6e-5 for shininess 128 (unclamped colours up to ~2);
rtol 2e-5 with atol 1e-5 held everywhere.

Known Mesa 22.3.6 (llvmpipe) bug, measured: with shininess 0 the specular factor
(n . h)^0 must be 1 wherever n . VP > 0.  Mesa gets 1 for lights without
attenuation or spot (directional, or positional with attenuation (1, 0, 0)), but
for a positional light with any other attenuation, or any spot light (directional
ones included), it uses (n . VP)^(n . VP) instead.  With n = (0, 0, 1), n . VP = 0.3
and white specular, a spot light (cutoff 90) gives 0.6968 = 0.3^0.3 instead of 1 and
a positional light with attenuation (2, 0, 0) 0.3484 instead of 0.5; the factor's
error peaks at 1 - e^(-1/e) = 0.308 at n . VP = 1/e.  Compare with shininess > 0
there (shininess 1e-3 is already right).
"""

from __future__ import annotations

import ctypes
import os
import sys
import time
from collections.abc import Sequence
from types import SimpleNamespace
from typing import Any

import numpy as np

from bench.laws import GLAttenuation, GLSpot
from bench.scene.model import Light, LightModel, Material

__all__ = [
    "gl_api",
    "gl_seconds",
    "mesa_available",
    "mesa_info",
    "mesa_light_vertices",
    "set_fixed_function",
    "set_light_model",
    "set_lights",
    "set_materials",
]

if "OpenGL.platform" not in sys.modules:
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

BATCH = 16384  # vertices per feedback round trip
_WINDOW = 1024  # viewport size in pixels (feedback needs no real framebuffer of this size)
_POINT_RECORD = 8  # GL_POINT_TOKEN, x, y, z, r, g, b, a
_TRIANGLE_RECORD = 2 + 3 * 7  # GL_POLYGON_TOKEN, 3, then 3 x (x, y, z, r, g, b, a)

_gl: SimpleNamespace | None = None


def _load() -> SimpleNamespace:
    """Import PyOpenGL on the OSMesa platform and create the oracle's OSMesa context (once)."""
    global _gl
    if _gl is not None:
        return _gl
    if "OpenGL.platform" not in sys.modules:
        requested = os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
        if requested != "osmesa":
            raise RuntimeError(f"bench.mesa needs PYOPENGL_PLATFORM=osmesa, but it is set to {requested!r}")
    try:
        import OpenGL.platform
    except Exception as exc:  # a missing libOSMesa surfaces as all sorts of errors
        raise RuntimeError(f"cannot load PyOpenGL on the OSMesa platform: {exc}") from exc
    platform = type(OpenGL.platform.PLATFORM)
    if platform.__module__ != "OpenGL.platform.osmesa":
        raise RuntimeError(
            f"OpenGL was already imported with the {platform.__name__} platform; bench.mesa needs OSMesa: "
            "set PYOPENGL_PLATFORM=osmesa before anything imports OpenGL"
        )
    try:
        from OpenGL import GL, osmesa
        from OpenGL.raw.GL.VERSION import GL_1_0, GL_1_1, GL_3_0
    except Exception as exc:
        raise RuntimeError(f"cannot load PyOpenGL on the OSMesa platform: {exc}") from exc
    ctx = osmesa.OSMesaCreateContextExt(osmesa.OSMESA_RGBA, 24, 0, 0, None)
    if not ctx:
        raise RuntimeError("OSMesaCreateContextExt failed")
    pixels = np.zeros((4, 4, 4), np.uint8)  # a tiny colour buffer: feedback never rasterises
    _make_current(osmesa, GL, ctx, pixels)

    def string(name: int) -> str:
        value = GL_1_0.glGetString(name)
        return ctypes.string_at(value).decode() if isinstance(value, int) else (value or b"").decode()

    max_lights = ctypes.c_int(0)
    GL_1_0.glGetIntegerv(GL.GL_MAX_LIGHTS, ctypes.byref(max_lights))
    info = {
        "GL_VENDOR": string(GL.GL_VENDOR),
        "GL_RENDERER": string(GL.GL_RENDERER),
        "GL_VERSION": string(GL.GL_VERSION),
        "GL_MAX_LIGHTS": max_lights.value,
    }
    major = ctypes.c_int(0)
    GL_1_0.glGetIntegerv(GL.GL_MAJOR_VERSION, ctypes.byref(major))
    extensions = set(string(GL.GL_EXTENSIONS).split()) if major.value < 3 else set()
    has_clamp = bool(GL_3_0.glClampColor) and (major.value >= 3 or "GL_ARB_color_buffer_float" in extensions)
    # fmt: off
    _gl = SimpleNamespace(GL=GL, R=GL_1_0, R11=GL_1_1, R30=GL_3_0, ctx=ctx, osmesa=osmesa, info=info,
                          has_clamp=has_clamp,
                          pixels=pixels,  # must outlive the context: Mesa renders into it
                          feedback=np.zeros(BATCH * _TRIANGLE_RECORD, np.float32))  # persistent: GL keeps its address
    # fmt: on
    return _gl


def gl_api() -> SimpleNamespace:
    """PyOpenGL on OSMesa, loaded once: ``GL``, the raw entry points ``R`` (1.0), ``R11``, ``R30``, ``osmesa``,
    ``info`` (``mesa_info``) and ``has_clamp``.  For ``bench.opengl.mesa_render``, which makes its own context."""
    return _load()


def _make_current(osmesa: Any, GL: Any, ctx: Any, pixels: np.ndarray) -> None:
    if not osmesa.OSMesaMakeCurrent(ctx, pixels.ctypes.data_as(ctypes.c_void_p), GL.GL_UNSIGNED_BYTE, 4, 4):
        raise RuntimeError("OSMesaMakeCurrent failed")


def _current() -> SimpleNamespace:
    """The oracle's context, made current (other code in the process may have made its own OSMesa context current)."""
    g = _load()
    _make_current(g.osmesa, g.GL, g.ctx, g.pixels)
    return g


def mesa_available() -> bool:
    """True when the Mesa oracle can run here (PyOpenGL on OSMesa, context created)."""
    try:
        _load()
    except RuntimeError:
        return False
    return True


def mesa_info() -> dict[str, Any]:
    """GL_VENDOR, GL_RENDERER, GL_VERSION (glGetString, GL 2.1 section 6.1.11) and GL_MAX_LIGHTS of the context."""
    return dict(_load().info)


def _vec4(values: Sequence[float]) -> Any:
    return (ctypes.c_float * 4)(*(float(v) for v in values))


def _set_state(
    g: SimpleNamespace,
    lights: Sequence[Light],
    material: Material,
    back_material: Material | None,
    model: LightModel,
    box: np.ndarray,
) -> None:
    """Load matrices, lights (GL 2.1 section 2.14.2), materials and light model from scratch."""
    GL, R = g.GL, g.R
    R.glViewport(0, 0, _WINDOW, _WINDOW)
    R.glMatrixMode(GL.GL_PROJECTION)
    R.glLoadIdentity()
    (x0, y0, z0), (x1, y1, z1) = box
    R.glOrtho(x0, x1, y0, y1, -z1, -z0)  # near/far are distances along -z
    R.glMatrixMode(GL.GL_MODELVIEW)
    R.glLoadIdentity()  # positions and spot directions below are eye space as given
    set_fixed_function(g)
    set_lights(g, lights)
    set_materials(g, material, back_material)
    set_light_model(g, model)


def set_fixed_function(g: SimpleNamespace) -> None:
    """Lighting on, normals renormalised, no colour material, no culling, smooth shading, filled CCW polygons."""
    GL, R = g.GL, g.R
    R.glEnable(GL.GL_LIGHTING)
    R.glEnable(GL.GL_NORMALIZE)
    R.glDisable(GL.GL_RESCALE_NORMAL)
    R.glDisable(GL.GL_COLOR_MATERIAL)
    R.glDisable(GL.GL_CULL_FACE)
    R.glShadeModel(GL.GL_SMOOTH)  # flat shading would copy the provoking vertex's colour
    R.glFrontFace(GL.GL_CCW)
    R.glPolygonMode(GL.GL_FRONT_AND_BACK, GL.GL_FILL)


def set_lights(g: SimpleNamespace, lights: Sequence[Light]) -> None:
    """glLight for each light, the others disabled; GL moves position and spot direction by the current modelview."""
    GL, R = g.GL, g.R
    for i in range(g.info["GL_MAX_LIGHTS"]):
        gl_light = GL.GL_LIGHT0 + i
        if i >= len(lights):
            R.glDisable(gl_light)
            continue
        light = lights[i]
        R.glEnable(gl_light)
        R.glLightfv(gl_light, GL.GL_AMBIENT, _vec4(light.ambient))
        R.glLightfv(gl_light, GL.GL_DIFFUSE, _vec4(light.diffuse))
        R.glLightfv(gl_light, GL.GL_SPECULAR, _vec4(light.specular))
        R.glLightfv(gl_light, GL.GL_POSITION, _vec4(light.position))
        R.glLightfv(gl_light, GL.GL_SPOT_DIRECTION, _vec4((*light.spot_direction, 0.0)))
        spot, falloff = fixed_function_laws(light, placeholders=True)
        R.glLightf(gl_light, GL.GL_SPOT_EXPONENT, float(spot.exponent))
        R.glLightf(gl_light, GL.GL_SPOT_CUTOFF, float(spot.cutoff))
        for name, k in zip(("GL_CONSTANT_ATTENUATION", "GL_LINEAR_ATTENUATION", "GL_QUADRATIC_ATTENUATION"),
                           falloff.coefficients):  # fmt: skip
            R.glLightf(gl_light, getattr(GL, name), float(k))


def fixed_function_laws(light: Light, placeholders: bool = False) -> tuple[GLSpot, GLAttenuation]:
    """The light's cone and distance law, which fixed-function GL holds only as GL's own (``bench.laws.gl``).

    With ``placeholders``, a law of another kind is given GL state that only opens the program's branches
    (a 90-degree cutoff for a cone, no attenuation): ``bench.gl.glsl.law_shaders`` evaluates the law itself.
    """
    if placeholders:
        cone = light.cone if isinstance(light.cone, GLSpot) else GLSpot(90.0 if light.is_spot else 180.0)
        falloff = light.falloff if isinstance(light.falloff, GLAttenuation) else GLAttenuation()
        return cone, falloff
    if not isinstance(light.cone, GLSpot) or not isinstance(light.falloff, GLAttenuation):
        raise ValueError(
            f"fixed-function GL has GL's laws only, not cone {light.cone.NAME!r} / falloff {light.falloff.NAME!r}: "
            "render the light through the testbench's shaders (bench.gl.glsl)"
        )
    return light.cone, light.falloff


def set_materials(g: SimpleNamespace, material: Material, back_material: Material | None = None) -> None:
    """glMaterial for the front (and back, or both with ``material`` when ``back_material`` is None)."""
    GL, R = g.GL, g.R
    if back_material is None:
        faces = [(GL.GL_FRONT_AND_BACK, material)]
    else:
        faces = [(GL.GL_FRONT, material), (GL.GL_BACK, back_material)]
    for face, mat in faces:
        R.glMaterialfv(face, GL.GL_AMBIENT, _vec4(mat.ambient))
        R.glMaterialfv(face, GL.GL_DIFFUSE, _vec4(mat.diffuse))
        R.glMaterialfv(face, GL.GL_SPECULAR, _vec4(mat.specular))
        R.glMaterialfv(face, GL.GL_EMISSION, _vec4(mat.emission))
        R.glMaterialf(face, GL.GL_SHININESS, float(mat.shininess))


def set_light_model(g: SimpleNamespace, model: LightModel) -> None:
    """glLightModel (ambient, local viewer, two-sided, colour control) and GL_CLAMP_VERTEX_COLOR from ``model``."""
    GL, R = g.GL, g.R
    R.glLightModelfv(GL.GL_LIGHT_MODEL_AMBIENT, _vec4(model.ambient))
    R.glLightModeli(GL.GL_LIGHT_MODEL_LOCAL_VIEWER, int(bool(model.local_viewer)))
    R.glLightModeli(GL.GL_LIGHT_MODEL_TWO_SIDE, int(bool(model.two_side)))
    control = GL.GL_SEPARATE_SPECULAR_COLOR if model.separate_specular else GL.GL_SINGLE_COLOR
    R.glLightModeli(GL.GL_LIGHT_MODEL_COLOR_CONTROL, control)
    if g.has_clamp:
        R30 = g.R30
        R30.glClampColor(R30.GL_CLAMP_VERTEX_COLOR, GL.GL_TRUE if model.clamp else GL.GL_FALSE)
    elif not model.clamp:
        raise RuntimeError("unclamped colours need glClampColor (GL 3.0 / ARB_color_buffer_float), which is missing")


_gl_seconds = 0.0  # wall time spent inside GL (draw + feedback), for the benchmarks


def gl_seconds() -> float:
    """Seconds spent inside GL's draw and feedback calls so far (a running total)."""
    return _gl_seconds


def _feedback(g: SimpleNamespace, mode: int, verts: np.ndarray, norms: np.ndarray, floats: int) -> np.ndarray:
    """Draw the float32 arrays in feedback mode; return the filled part of the feedback buffer."""
    GL, R, R11 = g.GL, g.R, g.R11
    if len(g.feedback) < floats:  # only when BATCH was raised after the context was made
        g.feedback = np.zeros(floats, np.float32)
    buf = g.feedback
    R.glFeedbackBuffer(floats, GL.GL_3D_COLOR, buf)
    R11.glVertexPointer(3, GL.GL_FLOAT, 0, ctypes.c_void_p(verts.ctypes.data))
    R11.glNormalPointer(GL.GL_FLOAT, 0, ctypes.c_void_p(norms.ctypes.data))
    start = time.perf_counter()
    R.glRenderMode(GL.GL_FEEDBACK)
    try:
        R11.glDrawArrays(mode, 0, len(verts))
    finally:
        written = R.glRenderMode(GL.GL_RENDER)
        global _gl_seconds
        _gl_seconds += time.perf_counter() - start
    if written < 0:
        raise RuntimeError(f"feedback buffer overflow ({floats} floats for {len(verts)} vertices)")
    return buf[:written]


def mesa_light_vertices(
    positions: np.ndarray,
    normals: np.ndarray,
    lights: Sequence[Light],
    material: Material,
    model: LightModel,
    *,
    back_facing: np.ndarray | None = None,
    back_material: Material | None = None,
) -> np.ndarray:
    """Light vertices with Mesa's fixed-function pipeline (GL 2.1 section 2.14.1) and return the lit colours.

    ``positions`` and ``normals`` are (N, 3) eye-space arrays (modelview is the
    identity, so light positions and spot directions are eye space too); they are
    rounded to float32, as GL does, and normals are renormalised (GL_NORMALIZE; a
    zero normal lights as n = 0: emission and ambient only).
    ``model.specular`` must be 'blinn' (GL has no reflect-Phong); ``model.shading``
    is ignored.  ``back_material`` defaults to ``material``.

    Returns the (N, 3) float64 RGB primary colours read back with feedback mode
    (GL_3D_COLOR, section 5.3), clamped to [0, 1] unless ``model.clamp`` is false.
    With ``model.separate_specular`` this is the primary colour only (emission +
    ambient + diffuse): the specular sum goes to the secondary colour, which
    feedback does not return.

    Vertices are drawn as GL_POINTS, which are always front-facing.  With
    ``back_facing`` (an (N,) bool array) each vertex instead becomes the first
    vertex of a small triangle wound counter-clockwise (front) or clockwise (back)
    in window space, so two-sided lighting (section 2.14.1, back material and -n)
    can be exercised.
    """
    if model.specular != "blinn":
        raise ValueError(f"GL's fixed-function specular is Blinn-Phong; model.specular={model.specular!r} is not")
    pos32 = np.ascontiguousarray(positions, dtype=np.float32)  # what GL sees: float32 vertex arrays
    nrm32 = np.ascontiguousarray(normals, dtype=np.float32)
    if pos32.ndim != 2 or pos32.shape[1] != 3 or nrm32.shape != pos32.shape:
        raise ValueError(f"positions and normals must both be (N, 3), got {pos32.shape} and {nrm32.shape}")
    n = len(pos32)
    facing = None
    if back_facing is not None:
        facing = np.asarray(back_facing)
        if facing.shape != (n,) or facing.dtype != np.bool_:
            raise ValueError(f"back_facing must be an (N,) bool array, got {facing.dtype} {facing.shape}")
    g = _current()
    if len(lights) > g.info["GL_MAX_LIGHTS"]:
        raise ValueError(f"{len(lights)} lights, but Mesa supports GL_MAX_LIGHTS = {g.info['GL_MAX_LIGHTS']}")
    out = np.empty((n, 3), np.float64)
    if n == 0:
        return out

    # per column: numpy's min(axis=0) over an (N, 3) array is ~20x slower than three strided reductions
    lo = np.array([pos32[:, i].min() for i in range(3)], np.float64)
    hi = np.array([pos32[:, i].max() for i in range(3)], np.float64)
    # min/max propagate NaN and inf; a float64 sum catches them in the normals without overflowing
    if not (np.isfinite(lo).all() and np.isfinite(hi).all() and np.isfinite(nrm32.sum(dtype=np.float64))):
        raise ValueError("positions and normals must be finite (in float32)")
    scale = max(float(np.abs(lo).max()), float(np.abs(hi).max()), float((hi - lo).max()), 1e-6)
    delta = 1e-3 * scale  # leg of the helper triangles, in eye units
    pad = 0.05 * scale + 2.0 * delta  # the ortho box holds every vertex and helper with room to spare
    box = np.array([lo - pad, hi + pad])

    GL = g.GL
    _set_state(g, lights, material, back_material, model, box)
    g.R11.glEnableClientState(GL.GL_VERTEX_ARRAY)
    g.R11.glEnableClientState(GL.GL_NORMAL_ARRAY)
    try:
        for start in range(0, n, BATCH):
            stop = min(start + BATCH, n)
            if facing is None:
                out[start:stop] = _points(g, pos32[start:stop], nrm32[start:stop])
            else:
                out[start:stop] = _triangles(g, pos32[start:stop], nrm32[start:stop], facing[start:stop], delta)
    finally:
        g.R11.glDisableClientState(GL.GL_VERTEX_ARRAY)
        g.R11.glDisableClientState(GL.GL_NORMAL_ARRAY)
    return out


def _points(g: SimpleNamespace, verts: np.ndarray, norms: np.ndarray) -> np.ndarray:
    """Feedback one GL_POINTS batch; parse and check the (token, x, y, z, r, g, b, a) records."""
    m = len(verts)
    data = _feedback(g, g.GL.GL_POINTS, verts, norms, m * _POINT_RECORD)
    if len(data) != m * _POINT_RECORD:
        raise RuntimeError(f"feedback returned {len(data) / _POINT_RECORD:g} point records for {m} vertices")
    records = data.reshape(m, _POINT_RECORD)
    if not (records[:, 0] == float(g.GL.GL_POINT_TOKEN)).all():
        raise RuntimeError("feedback returned records other than GL_POINT_TOKEN")
    return records[:, 4:7]


def _triangles(g: SimpleNamespace, verts: np.ndarray, norms: np.ndarray, back: np.ndarray, delta: float) -> np.ndarray:
    """Feedback one batch as GL_TRIANGLES (vertex, then two helpers); return the first vertex's colours.

    Front: (v, v + dx, v + dy) is counter-clockwise in window space; back swaps the helpers.
    """
    m = len(verts)
    to_back = np.float32(delta) * back.astype(np.float32)  # delta where back-facing, else 0
    to_front = np.float32(delta) - to_back
    tri = np.repeat(verts[:, None, :], 3, axis=1)  # (m, 3 corners, xyz)
    tri[:, 1, 0] += to_front
    tri[:, 1, 1] += to_back
    tri[:, 2, 0] += to_back
    tri[:, 2, 1] += to_front
    tri_n = np.repeat(norms, 3, axis=0)
    data = _feedback(g, g.GL.GL_TRIANGLES, tri.reshape(-1, 3), tri_n, m * _TRIANGLE_RECORD)
    if len(data) != m * _TRIANGLE_RECORD:
        raise RuntimeError(f"feedback returned {len(data) / _TRIANGLE_RECORD:g} triangle records for {m} triangles")
    records = data.reshape(m, _TRIANGLE_RECORD)
    if not ((records[:, 0] == float(g.GL.GL_POLYGON_TOKEN)).all() and (records[:, 1] == 3.0).all()):
        raise RuntimeError("feedback returned records other than (GL_POLYGON_TOKEN, 3) triangles")
    corners = records[:, 2:].reshape(m, 3, 7)
    x0, x1, x2 = corners[:, 0, 0], corners[:, 1, 0], corners[:, 2, 0]
    y0, y1, y2 = corners[:, 0, 1], corners[:, 1, 1], corners[:, 2, 1]
    area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)  # > 0: counter-clockwise in window space
    if not (np.where(back, -area, area) > 0.0).all():
        raise RuntimeError("feedback triangles are degenerate or do not have the requested winding")
    s0 = x0 + y0  # the lit vertex is the corner with the smallest x + y; its helpers lie +x and +y of it
    if not ((s0 < x1 + y1) & (s0 < x2 + y2)).all():
        raise RuntimeError("feedback reordered the triangle corners; cannot tell the lit vertex from its helpers")
    return corners[:, 0, 3:6]
