"""Whole scenes rendered by real OpenGL (Mesa through OSMesa): fixed-function Gouraud, or a GLSL 1.20 program.

``render_scene`` draws a scene's meshes (``bench.scene.mitsuba.scene_meshes``, the
triangles and normals both other renderers use) through the scene camera into a
float32 RGBA framebuffer (``OSMesaMakeCurrent(..., GL_FLOAT, ...)``, read colour
clamping off).  Without a program, GL's fixed-function pipeline lights per vertex
and interpolates (``glShadeModel(GL_SMOOTH)``), its colours clamped as the scene's
``light_model.clamp`` says (GL_CLAMP_VERTEX_COLOR and GL_CLAMP_FRAGMENT_COLOR),
so that unclamped scenes keep values above 1; with a program, the image is what
its fragment shader wrote, never clamped, and the program
is the testbench's vertex shader (``bench.gl.glsl.VERTEX_SHADER``) and the given
fragment shader.  Either way lights are set with glLight after the camera's
modelview, so GL moves them to eye space as ``bench.gl.shading.eye_space_lights``
does, and materials and light model are GL 2.1 state (glMaterial, glLightModel).

Camera.  The projection is gluPerspective(fov, width / height, near, far) with the
viewport (0, 0, width, height): the centre of the pixel in column i and row j from
the top lies at window (i + 1/2, height - j - 1/2), i.e. on the ray that
``bench.scene.mitsuba.pixel_rays`` casts through pixel (i, j) (Mitsuba's
``perspective`` sensor with ``fov_axis = 'y'``; ``tests/test_mesa_images.py``
checks it).  near and far bracket the scene's vertices (``depth_range``).

A second, unlit pass draws each triangle in the flat colour (shape + 1, triangle,
0): GL's own answer to which triangle covers each pixel centre, compared with the
G-buffer's in ``interior_pixels``.  The program's ``ftransform()`` is invariant with
the fixed-function transform, so both passes cover the same pixels.

This module has its own OSMesa context (float framebuffer), apart from the
feedback oracle's in ``bench.opengl.mesa``; each call makes it current.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from bench.gl.gbuffer import GBuffer
from bench.gl.glsl import VERTEX_SHADER
from bench.opengl.contract import (
    ShaderError,
    check_uniforms,
    set_uniforms,
)
from bench.opengl.mesa import gl_api, set_fixed_function, set_light_model, set_lights, set_materials
from bench.opengl.pixel_check import same_shape_neighbourhood
from bench.scene.camera import eye_from_world, transform_points
from bench.scene.geometry import TriangleMesh
from bench.scene.mitsuba import scene_meshes
from bench.scene.model import Camera, Scene

__all__ = [
    "MesaImage",
    "begin_frame",
    "check_program",
    "clear",
    "compile_shader",
    "depth_range",
    "interior_pixels",
    "link_program",
    "perspective_matrix",
    "pixel_centre_directions",
    "render_scene",
]


@dataclass(frozen=True)
class MesaImage:
    """What Mesa rendered, top row first: the colour and, per pixel, the shape and triangle that cover it."""

    rgba: np.ndarray  # (H, W, 4) float32, as the framebuffer holds it (0 where nothing is drawn)
    shape_index: np.ndarray  # (H, W) int32, -1 where nothing is drawn
    prim_index: np.ndarray  # (H, W) int32, the triangle of mesh shape_index (0 where nothing is drawn)

    @property
    def rgb(self) -> np.ndarray:
        return self.rgba[..., :3]

    @property
    def covered(self) -> np.ndarray:
        return self.shape_index >= 0


_context: SimpleNamespace | None = None


def _make_current(width: int, height: int) -> SimpleNamespace:
    """The render context, current, on a float32 RGBA buffer of ``width`` x ``height`` (made once per size)."""
    global _context
    g = gl_api()
    if _context is None:
        ctx = g.osmesa.OSMesaCreateContextExt(g.osmesa.OSMESA_RGBA, 24, 0, 0, None)
        if not ctx:
            raise RuntimeError("OSMesaCreateContextExt failed for the render context")
        _context = SimpleNamespace(ctx=ctx, buffer=np.zeros((0, 0, 4), np.float32))
    if _context.buffer.shape[:2] != (height, width):
        _context.buffer = np.zeros((height, width, 4), np.float32)  # must outlive its use: Mesa renders into it
    data = _context.buffer.ctypes.data_as(ctypes.c_void_p)
    if not g.osmesa.OSMesaMakeCurrent(_context.ctx, data, g.GL.GL_FLOAT, width, height):
        raise RuntimeError(f"OSMesaMakeCurrent with a {width}x{height} GL_FLOAT buffer failed")
    if not g.has_clamp:
        raise RuntimeError("a float framebuffer without clamping needs glClampColor (GL 3.0), which is missing")
    return g


def perspective_matrix(camera: Camera, near: float, far: float) -> np.ndarray:
    """gluPerspective(camera.fov, width / height, near, far) as a 4x4 float64 matrix."""
    width, height = camera.resolution
    f = 1.0 / math.tan(math.radians(camera.fov) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f * height / width, f
    m[2, 2], m[2, 3] = (far + near) / (near - far), 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def pixel_centre_directions(camera: Camera) -> np.ndarray:
    """(H, W, 3) unit eye-space directions through GL's pixel centres, top row first (the inverse projection)."""
    width, height = camera.resolution
    t = math.tan(math.radians(camera.fov) / 2.0)
    x = (2.0 * (np.arange(width) + 0.5) / width - 1.0) * t * width / height
    y = (1.0 - 2.0 * (np.arange(height) + 0.5) / height) * t  # row j from the top is window row height - 1 - j
    d = np.stack(np.broadcast_arrays(x[None, :], y[:, None], -np.ones((height, width))), axis=-1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def depth_range(scene: Scene, meshes: list[TriangleMesh]) -> tuple[float, float]:
    """near, far for the projection: a margin around the vertices' eye-space depths.

    A triangle is clipped where it crosses the near plane; near never goes
    below Mitsuba's ``near_clip`` (1e-3, ``bench.scene.camera.sensor_dict``), so
    GL and the rays see the same geometry, and far is where the last vertex
    lies, with room: 24-bit depth only resolves what lies between.
    """
    view = eye_from_world(scene.camera)
    depths = [-transform_points(view, m.positions)[:, 2] for m in meshes if len(m.positions)]
    if not depths:
        return 1e-3, 1.0
    z = np.concatenate(depths)
    far = max(float(z.max()) * 1.01, 2e-3)
    near = min(max(float(z.min()) * 0.99, 1e-3, far * 1e-6), far / 2.0)
    return near, far


def compile_shader(g: SimpleNamespace, kind: int, source: str, stage: str) -> int:
    """A compiled shader of ``kind`` (GL_VERTEX_SHADER, GL_FRAGMENT_SHADER); ShaderError naming ``stage``."""
    GL = g.GL
    shader = GL.glCreateShader(kind)
    GL.glShaderSource(shader, [source])
    GL.glCompileShader(shader)
    if not GL.glGetShaderiv(shader, GL.GL_COMPILE_STATUS):
        log = GL.glGetShaderInfoLog(shader)
        GL.glDeleteShader(shader)
        raise ShaderError(stage, log.decode(errors="replace") if isinstance(log, bytes) else str(log))
    return shader


def link_program(g: SimpleNamespace, vertex_source: str, fragment_source: str, output: str | None = None) -> int:
    """The two sources compiled and linked (``output``, when given, is the fragment output at location 0);
    ShaderError if either does not compile or the program does not link."""
    GL = g.GL
    vertex = compile_shader(g, GL.GL_VERTEX_SHADER, vertex_source, "vertex shader")
    try:
        fragment = compile_shader(g, GL.GL_FRAGMENT_SHADER, fragment_source, "fragment shader")
    except ShaderError:
        GL.glDeleteShader(vertex)
        raise
    program = GL.glCreateProgram()
    for shader in (vertex, fragment):
        GL.glAttachShader(program, shader)
        GL.glDeleteShader(shader)  # freed with the program
    if output is not None:
        GL.glBindFragDataLocation(program, 0, output)
    GL.glLinkProgram(program)
    if not GL.glGetProgramiv(program, GL.GL_LINK_STATUS):
        log = GL.glGetProgramInfoLog(program)
        GL.glDeleteProgram(program)
        raise ShaderError("link", log.decode(errors="replace") if isinstance(log, bytes) else str(log))
    return program


def _program(g: SimpleNamespace, fragment_source: str, vertex_source: str = VERTEX_SHADER) -> int:
    """``vertex_source`` (the testbench's vertex shader) linked with ``fragment_source``, its uniforms checked
    against the contract."""
    program = link_program(g, vertex_source, fragment_source)
    try:
        check_uniforms(g, program)
    except ShaderError:
        g.GL.glDeleteProgram(program)
        raise
    return program


def check_program(fragment_source: str) -> None:
    """Compile and link ``fragment_source`` with the testbench's vertex shader, or raise ``ShaderError``."""
    g = _make_current(1, 1)
    g.GL.glDeleteProgram(_program(g, fragment_source))


def _load_camera(g: SimpleNamespace, scene: Scene, meshes: list[TriangleMesh]) -> None:
    GL, R = g.GL, g.R
    width, height = scene.camera.resolution
    R.glViewport(0, 0, width, height)
    R.glMatrixMode(GL.GL_PROJECTION)
    # GL matrices are column-major: a C-ordered transpose is the column-major original
    R.glLoadMatrixd(np.ascontiguousarray(perspective_matrix(scene.camera, *depth_range(scene, meshes)).T))
    R.glMatrixMode(GL.GL_MODELVIEW)
    R.glLoadMatrixd(np.ascontiguousarray(eye_from_world(scene.camera).T))


def _draw(g: SimpleNamespace, positions: np.ndarray, normals: np.ndarray | None, faces: np.ndarray | None,
          colours: np.ndarray | None = None) -> None:  # fmt: skip
    """Draw float32 triangles: indexed by ``faces`` (shared vertices), or as a flat list when ``faces`` is None."""
    GL, R11 = g.GL, g.R11
    arrays = [(GL.GL_VERTEX_ARRAY, positions)]
    R11.glVertexPointer(3, GL.GL_FLOAT, 0, ctypes.c_void_p(positions.ctypes.data))
    if normals is not None:
        arrays.append((GL.GL_NORMAL_ARRAY, normals))
        R11.glNormalPointer(GL.GL_FLOAT, 0, ctypes.c_void_p(normals.ctypes.data))
    if colours is not None:
        arrays.append((GL.GL_COLOR_ARRAY, colours))
        R11.glColorPointer(3, GL.GL_FLOAT, 0, ctypes.c_void_p(colours.ctypes.data))
    for kind, _ in arrays:
        R11.glEnableClientState(kind)
    try:
        if faces is None:
            R11.glDrawArrays(GL.GL_TRIANGLES, 0, len(positions))
        else:
            R11.glDrawElements(GL.GL_TRIANGLES, faces.size, GL.GL_UNSIGNED_INT, ctypes.c_void_p(faces.ctypes.data))
        g.R.glFinish()  # the arrays are only borrowed: GL must be done with them before they go
    finally:
        for kind, _ in arrays:
            R11.glDisableClientState(kind)


def begin_frame(g: SimpleNamespace) -> None:
    """No dithering or blending, depth-tested (GL_LESS), the colour and depth buffers cleared: what every render
    of this module and of ``bench.opengl.program_render`` starts from."""
    GL = g.GL
    GL.glDisable(GL.GL_DITHER)
    GL.glDisable(GL.GL_BLEND)
    GL.glEnable(GL.GL_DEPTH_TEST)
    GL.glDepthFunc(GL.GL_LESS)
    clear(g)


def clear(g: SimpleNamespace) -> None:
    GL, R = g.GL, g.R
    R.glClearColor(0.0, 0.0, 0.0, 0.0)
    R.glClearDepth(1.0)
    R.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)


def render_scene(scene: Scene, fragment_source: str | None = None, *, meshes: list[TriangleMesh] | None = None,
                 vertex_source: str = VERTEX_SHADER) -> MesaImage:  # fmt: skip
    """Render ``scene`` with Mesa: fixed-function Gouraud, or the testbench's vertex shader and ``fragment_source``.

    Fixed function lights per vertex with GL's Blinn-Phong, so ``scene``'s
    ``light_model.specular`` must be 'blinn' then (ValueError otherwise); its
    ``shading`` is ignored either way.  A program gets ``light_count`` and the
    switches it declares (``bench.gl.glsl.SWITCHES``) from the scene; ``vertex_source`` replaces the
    testbench's vertex shader (``bench.gl.glsl.law_shaders`` lights per vertex in one).
    Raises ``ShaderError`` when ``fragment_source`` does not compile or link,
    ValueError for more lights than Mesa's GL_MAX_LIGHTS, RuntimeError when
    OpenGL fails.
    """
    model = scene.light_model
    if fragment_source is None and model.specular != "blinn":
        raise ValueError(f"GL's fixed-function specular is Blinn-Phong; light_model.specular={model.specular!r} is not")
    meshes = scene_meshes(scene) if meshes is None else meshes
    width, height = scene.camera.resolution
    g = _make_current(width, height)
    GL, R, R30 = g.GL, g.R, g.R30
    if len(scene.lights) > g.info["GL_MAX_LIGHTS"]:
        raise ValueError(f"{len(scene.lights)} lights, but Mesa supports GL_MAX_LIGHTS = {g.info['GL_MAX_LIGHTS']}")
    program = _program(g, fragment_source, vertex_source) if fragment_source is not None else 0
    try:
        _load_camera(g, scene, meshes)
        set_fixed_function(g)
        set_lights(g, scene.lights)  # world space, moved to eye space by the modelview just loaded
        set_light_model(g, model)
        # A program's image is what it writes.  Fixed function clamps its fragments, when the scene clamps, as GL
        # does on a fixed-point framebuffer (GL_FIXED_ONLY): with separate specular the per-fragment colour sum.
        fragment_clamp = GL.GL_TRUE if fragment_source is None and model.clamp else GL.GL_FALSE
        R30.glClampColor(R30.GL_CLAMP_FRAGMENT_COLOR, fragment_clamp)
        R30.glClampColor(R30.GL_CLAMP_READ_COLOR, GL.GL_FALSE)
        begin_frame(g)
        GL.glUseProgram(program)
        if program:
            set_uniforms(g, program, scene)
        for shape, mesh in zip(scene.shapes, meshes):
            set_materials(g, shape.material, shape.back_material)
            _draw(
                g,
                np.ascontiguousarray(mesh.positions, dtype=np.float32),
                np.ascontiguousarray(mesh.normals, dtype=np.float32),
                np.ascontiguousarray(mesh.faces, dtype=np.uint32),
            )
        colour = _context.buffer[::-1].copy()  # OSMesa's rows go bottom-up
        GL.glUseProgram(0)
        shape_index, prim_index = _identify(g, meshes)
        error = R.glGetError()
        if error:
            raise RuntimeError(f"OpenGL error 0x{error:04x} while rendering {scene.name!r}")
    finally:
        if program:
            GL.glUseProgram(0)
            GL.glDeleteProgram(program)
    return MesaImage(colour, shape_index, prim_index)


def _identify(g: SimpleNamespace, meshes: list[TriangleMesh]) -> tuple[np.ndarray, np.ndarray]:
    """The unlit identification pass: each triangle in the flat colour (shape + 1, triangle, 0)."""
    GL, R, R30 = g.GL, g.R, g.R30
    R.glDisable(GL.GL_LIGHTING)
    R30.glClampColor(R30.GL_CLAMP_VERTEX_COLOR, GL.GL_FALSE)  # ids exceed 1
    R30.glClampColor(R30.GL_CLAMP_FRAGMENT_COLOR, GL.GL_FALSE)
    R.glShadeModel(GL.GL_FLAT)  # the provoking vertex's colour, exactly: no interpolation rounding
    clear(g)
    for s, mesh in enumerate(meshes):
        if not len(mesh.faces):
            continue
        corners = np.ascontiguousarray(mesh.positions[mesh.faces].reshape(-1, 3), dtype=np.float32)
        ids = np.zeros((len(mesh.faces), 3, 3), np.float32)
        ids[:, :, 0] = s + 1
        ids[:, :, 1] = np.arange(len(mesh.faces), dtype=np.float32)[:, None]  # exact: < 2^24 triangles
        _draw(g, corners, None, None, colours=ids.reshape(-1, 3))
    ident = _context.buffer[::-1]
    shape_index = np.rint(ident[..., 0]).astype(np.int32) - 1
    prim_index = np.where(shape_index >= 0, np.rint(ident[..., 1]), 0).astype(np.int32)
    R.glShadeModel(GL.GL_SMOOTH)
    R.glEnable(GL.GL_LIGHTING)
    return shape_index, prim_index


def interior_pixels(image: MesaImage, gbuffer: GBuffer) -> np.ndarray:
    """(H, W) bool: pixels where GL and the rays see the same triangle and so do all eight neighbours (per side).

    The coverage eroded by one pixel: GL's rasteriser snaps vertices to its
    sub-pixel grid and has its own edge rules, the rays test the exact pixel
    centre, so a pixel beside a silhouette or where two shapes meet may be
    drawn from different surfaces; its neighbours' agreement keeps it clear
    of any edge by a pixel.  Requiring the same triangle too leaves out the
    few centres that lie on an inner edge within the snapping distance.
    """
    same = (image.shape_index == gbuffer.shape_index) & (image.prim_index == gbuffer.prim_index) & image.covered
    return same_shape_neighbourhood(np.where(same, image.shape_index, -1))
