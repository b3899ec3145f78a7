"""A user's own program (``bench.opengl.program``) rendering a scene under Mesa, its uniforms filled from its bindings.

The program runs in the context its GLSL version asks for (``Program.profile``):
Mesa's 4.5 core profile (``OSMesaCreateContextAttribs``) or its compatibility
profile, where GL 2.1's built-in state is set as well (the camera's matrices,
glLight, glLightModel and, per shape, glMaterial), so that gl_LightSource and
the like hold the scene.  Either way into a float32 RGBA framebuffer, never
clamped, through the camera of ``bench.opengl.mesa_render`` (the same projection,
viewport and depth range).  The meshes are in world space, so the model matrix
is the identity.

Vertex data go through buffers and a vertex array object: world-space
positions and normals to the inputs ``[attributes]`` names (in the
compatibility profile also to gl_Vertex and gl_Normal).  Before each shape is
drawn its ``material.*`` uniforms and textures are set.  Every active uniform
must be bound, be one of the contract's (``light_count`` and the switches,
``bench.opengl.contract.contract_values``) or be GL's built-in state; a binding
the program does not use is a warning (compilers remove unused uniforms).

The identification pass, as in ``bench.opengl.mesa_render``, draws each triangle's
(shape + 1, gl_PrimitiveID) through the same matrices with a program of its
own, for ``interior_pixels``.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np

from bench.opengl import bindings
from bench.opengl.contract import ShaderError, active_uniforms, contract_types, contract_values
from bench.opengl.mesa import gl_api, set_fixed_function, set_light_model, set_lights, set_materials
from bench.opengl.mesa_render import MesaImage, begin_frame, clear, depth_range, link_program, perspective_matrix
from bench.opengl.program import Program, ProgramError
from bench.scene.camera import eye_from_world
from bench.scene.geometry import TriangleMesh
from bench.scene.mitsuba import scene_meshes
from bench.scene.model import Scene

__all__ = ["Plan", "check_program", "render_program"]

_ID_VERTEX = """#version 330 core
layout(location = 0) in vec3 position;
uniform mat4 world_to_clip;
void main() { gl_Position = world_to_clip * vec4(position, 1.0); }
"""
_ID_FRAGMENT = """#version 330 core
uniform float shape_id;
out vec4 ids;
void main() { ids = vec4(shape_id, float(gl_PrimitiveID), 0.0, 1.0); }
"""

_contexts: dict[str, SimpleNamespace] = {}


def _make_current(profile: str, width: int, height: int) -> SimpleNamespace:
    """The ``profile`` context, current, on a float32 RGBA buffer of ``width`` x ``height``; ``g`` of ``gl_api``
    with ``buffer``."""
    g = gl_api()
    osmesa = g.osmesa
    c = _contexts.get(profile)
    if c is None:
        if profile == "core":
            attribs = [osmesa.OSMESA_FORMAT, osmesa.OSMESA_RGBA, osmesa.OSMESA_DEPTH_BITS, 24, osmesa.OSMESA_PROFILE,
                       osmesa.OSMESA_CORE_PROFILE, osmesa.OSMESA_CONTEXT_MAJOR_VERSION, 4,
                       osmesa.OSMESA_CONTEXT_MINOR_VERSION, 5, 0]  # fmt: skip
            ctx = osmesa.OSMesaCreateContextAttribs((ctypes.c_int * len(attribs))(*attribs), None)
        else:
            ctx = osmesa.OSMesaCreateContextExt(osmesa.OSMESA_RGBA, 24, 0, 0, None)
        if not ctx:
            raise RuntimeError(f"Mesa could not create a {profile}-profile context (OSMesa)")
        c = _contexts[profile] = SimpleNamespace(ctx=ctx, buffer=np.zeros((0, 0, 4), np.float32))
    if c.buffer.shape[:2] != (height, width):
        c.buffer = np.zeros((height, width, 4), np.float32)  # must outlive its use: Mesa renders into it
    if not osmesa.OSMesaMakeCurrent(c.ctx, c.buffer.ctypes.data_as(ctypes.c_void_p), g.GL.GL_FLOAT, width, height):
        raise RuntimeError(f"OSMesaMakeCurrent with a {width}x{height} GL_FLOAT buffer failed")
    return SimpleNamespace(**vars(g), buffer=c.buffer, profile=profile)


@dataclass
class Plan:
    """How each active uniform is set: bound (``uniforms``, ``textures``), the contract's, or built in."""

    program: Program
    uniforms: dict[str, int] = field(default_factory=dict)  # bound uniform -> GL type
    textures: dict[str, int] = field(default_factory=dict)  # sampler uniform -> texture unit
    contract: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)  # bindings the program does not use

    def resolved(self, scene: Scene, frame: bindings.Frame) -> dict[str, Any]:
        """Every bound uniform's value as set (per shape, a list, for ``material.*``), for the results."""
        out: dict[str, Any] = {}
        for name, kind in self.uniforms.items():
            source = self.program.uniforms[name]
            shapes = scene.shapes if bindings.per_shape(source) else [None]
            values = [self.value(name, kind, source, scene, frame, s).tolist() for s in shapes]
            out[name] = values if bindings.per_shape(source) else values[0]
        for name in self.textures:
            out[name] = [self.value(name, bindings.VEC4, self.program.textures[name], scene, frame, s).tolist()
                         for s in scene.shapes]  # fmt: skip
        return out

    def value(self, name: str, kind: int, source: Any, scene: Scene, frame: bindings.Frame, shape) -> np.ndarray:
        where = self.program.where(f"uniforms.{name}" if name in self.program.uniforms else f"textures.{name}")
        try:
            numbers = bindings.value(source, scene, frame, shape)
        except ValueError as err:
            raise ProgramError(f"{where}: {err}") from None
        return bindings.fill(numbers, kind, where)


def _plan(g: SimpleNamespace, handle: int, program: Program) -> Plan:
    """The plan for ``handle``'s active uniforms; ProgramError naming an active uniform nothing sets."""
    plan, contract = Plan(program), contract_types(g)
    active = active_uniforms(g, handle)
    for name, kind in active:
        if name.startswith("gl_"):
            continue
        if name in program.textures:
            if kind != bindings.SAMPLER_2D:
                what = bindings.TYPES.get(kind, "uniform of another type")
                raise ProgramError(f"{program.where(f'textures.{name}')}: a texture binds a sampler2D uniform, "
                                   f"and {name} is a {what}")  # fmt: skip
            plan.textures[name] = len(plan.textures)
        elif name in program.uniforms:
            plan.uniforms[name] = kind
        elif name in contract and kind == contract[name][0]:
            plan.contract.append(name)
        else:
            what = bindings.TYPES.get(kind, "uniform")
            texture = " (or in [textures] to a scene colour)" if kind == bindings.SAMPLER_2D else ""
            raise ProgramError(f"{program.where('uniforms')}: {name} ({what}) is used by the program but not bound: "
                               f"bind it in [uniforms] to a matrix, a scene key or a number{texture}")  # fmt: skip
    names = {n for n, _ in active}
    for table, bound in (("uniforms", program.uniforms), ("textures", program.textures)):
        plan.warnings += [f"{program.where(f'{table}.{n}')}: the program has no active uniform {n} (compilers "
                          "remove unused uniforms): not set" for n in bound if n not in names]  # fmt: skip
    return plan


def _linked(g: SimpleNamespace, program: Program) -> int:
    try:
        return link_program(g, program.vertex, program.fragment, program.output)
    except ShaderError as err:
        stage = {"vertex shader": program.vertex_path, "fragment shader": program.fragment_path}.get(err.stage)
        raise ProgramError(f"{program.where(str(stage) if stage else 'link')}: {err}") from None


def _frame(scene: Scene, meshes: list[TriangleMesh]) -> bindings.Frame:
    return bindings.Frame(eye_from_world(scene.camera), perspective_matrix(scene.camera, *depth_range(scene, meshes)))


def check_program(program: Program, scenes: list[Scene]) -> list[str]:
    """Compile, link and plan ``program``, and resolve every binding on every scene and shape, before anything
    renders; ProgramError at the first mistake; the warnings (bindings the program does not use)."""
    g = _make_current(program.profile, 1, 1)
    handle = _linked(g, program)
    try:
        plan = _plan(g, handle, program)
    finally:
        g.GL.glDeleteProgram(handle)
    for scene in scenes:
        plan.resolved(scene, _frame(scene, scene_meshes(scene)))
    return plan.warnings


def _set(g: SimpleNamespace, handle: int, name: str, kind: int, values: np.ndarray) -> None:
    GL, location = g.GL, g.GL.glGetUniformLocation(handle, name)
    if kind == bindings.FLOAT:
        GL.glUniform1f(location, float(values[0]))
    elif kind in (bindings.INT, bindings.BOOL):
        GL.glUniform1i(location, int(values[0]))
    elif kind == bindings.VEC3:
        GL.glUniform3fv(location, 1, values)
    elif kind == bindings.VEC4:
        GL.glUniform4fv(location, 1, values)
    else:  # GL_TRUE: the matrix is given row by row
        (GL.glUniformMatrix3fv if kind == bindings.MAT3 else GL.glUniformMatrix4fv)(location, 1, GL.GL_TRUE, values)


def _set_shape_state(g: SimpleNamespace, handle: int, plan: Plan, scene: Scene, frame, shape, textures) -> None:
    """The uniforms and textures that depend on the shape (all of them for the first shape)."""
    GL = g.GL
    for name, kind in plan.uniforms.items():
        source = plan.program.uniforms[name]
        if shape is None or bindings.per_shape(source):
            _set(g, handle, name, kind, plan.value(name, kind, source, scene, frame, shape or scene.shapes[0]))
    for name, unit in plan.textures.items():
        rgba = plan.value(name, bindings.VEC4, plan.program.textures[name], scene, frame, shape or scene.shapes[0])
        GL.glActiveTexture(GL.GL_TEXTURE0 + unit)
        GL.glBindTexture(GL.GL_TEXTURE_2D, textures[unit])
        GL.glTexImage2D(GL.GL_TEXTURE_2D, 0, GL.GL_RGBA32F, 1, 1, 0, GL.GL_RGBA, GL.GL_FLOAT, rgba)
        if shape is None:
            for p in (GL.GL_TEXTURE_MIN_FILTER, GL.GL_TEXTURE_MAG_FILTER):
                GL.glTexParameteri(GL.GL_TEXTURE_2D, p, GL.GL_NEAREST)
            GL.glUniform1i(GL.glGetUniformLocation(handle, name), unit)


def _draw(g: SimpleNamespace, mesh: TriangleMesh, inputs: dict[str, int]) -> None:
    """Draw one mesh from buffers: positions and normals to the input locations ``inputs`` names (-1: none)."""
    GL = g.GL
    vao = GL.glGenVertexArrays(1)
    GL.glBindVertexArray(vao)
    buffers = GL.glGenBuffers(3)
    try:
        for i, (what, data) in enumerate((("position", mesh.positions), ("normal", mesh.normals))):
            data = np.ascontiguousarray(data, dtype=np.float32)
            GL.glBindBuffer(GL.GL_ARRAY_BUFFER, buffers[i])
            GL.glBufferData(GL.GL_ARRAY_BUFFER, data.nbytes, data, GL.GL_STATIC_DRAW)
            if inputs.get(what, -1) >= 0:
                GL.glEnableVertexAttribArray(inputs[what])
                GL.glVertexAttribPointer(inputs[what], 3, GL.GL_FLOAT, GL.GL_FALSE, 0, None)
            if g.profile == "compatibility":  # gl_Vertex and gl_Normal as well
                GL.glEnableClientState(GL.GL_VERTEX_ARRAY if what == "position" else GL.GL_NORMAL_ARRAY)
                if what == "position":
                    GL.glVertexPointer(3, GL.GL_FLOAT, 0, None)
                else:
                    GL.glNormalPointer(GL.GL_FLOAT, 0, None)
        faces = np.ascontiguousarray(mesh.faces, dtype=np.uint32)
        GL.glBindBuffer(GL.GL_ELEMENT_ARRAY_BUFFER, buffers[2])
        GL.glBufferData(GL.GL_ELEMENT_ARRAY_BUFFER, faces.nbytes, faces, GL.GL_STATIC_DRAW)
        GL.glDrawElements(GL.GL_TRIANGLES, faces.size, GL.GL_UNSIGNED_INT, None)
        GL.glFinish()
    finally:
        if g.profile == "compatibility":
            GL.glDisableClientState(GL.GL_VERTEX_ARRAY)
            GL.glDisableClientState(GL.GL_NORMAL_ARRAY)
        GL.glBindVertexArray(0)
        GL.glDeleteBuffers(3, buffers)
        GL.glDeleteVertexArrays(1, [vao])


def _fixed_function_state(g: SimpleNamespace, scene: Scene, frame: bindings.Frame) -> None:
    """GL 2.1's built-in state for a compatibility-profile program: matrices, lights, light model."""
    GL, R = g.GL, g.R
    R.glMatrixMode(GL.GL_PROJECTION)
    R.glLoadMatrixd(np.ascontiguousarray(frame.projection.T))  # column-major
    R.glMatrixMode(GL.GL_MODELVIEW)
    R.glLoadMatrixd(np.ascontiguousarray(frame.view.T))
    set_fixed_function(g)
    set_lights(g, scene.lights)  # world space, moved to eye space by the modelview just loaded
    set_light_model(g, scene.light_model)


def render_program(
    scene: Scene, program: Program, *, meshes: list[TriangleMesh] | None = None
) -> tuple[MesaImage, dict[str, Any]]:
    """(what ``program`` rendered of ``scene``, its uniforms as set): see the module docstring.  ProgramError for
    a mistake in the program or its bindings, RuntimeError when OpenGL fails."""
    meshes = scene_meshes(scene) if meshes is None else meshes
    width, height = scene.camera.resolution
    g = _make_current(program.profile, width, height)
    GL, frame = g.GL, _frame(scene, meshes)
    handle = _linked(g, program)
    textures = []
    try:
        plan = _plan(g, handle, program)
        GL.glViewport(0, 0, width, height)
        GL.glClampColor(GL.GL_CLAMP_READ_COLOR, GL.GL_FALSE)
        if g.profile == "compatibility":
            _fixed_function_state(g, scene, frame)
            GL.glClampColor(GL.GL_CLAMP_FRAGMENT_COLOR, GL.GL_FALSE)  # what the program writes, never clamped
        begin_frame(g)
        GL.glUseProgram(handle)
        for name, value in contract_values(scene).items():
            if name in plan.contract:
                GL.glUniform1i(GL.glGetUniformLocation(handle, name), value)
        textures = [int(GL.glGenTextures(1)) for _ in plan.textures]  # one per sampler, unit by unit
        _set_shape_state(g, handle, plan, scene, frame, None, textures)
        inputs = {what: GL.glGetAttribLocation(handle, name) for what, name in program.attributes.items()}
        for shape, mesh in zip(scene.shapes, meshes):
            _set_shape_state(g, handle, plan, scene, frame, shape, textures)
            if g.profile == "compatibility":
                set_materials(g, shape.material, shape.back_material)
            _draw(g, mesh, inputs)
        colour = g.buffer[::-1].copy()  # OSMesa's rows go bottom-up
        shape_index, prim_index = _identify(g, meshes, frame)
        error = GL.glGetError()
        if error:
            raise RuntimeError(f"OpenGL error 0x{error:04x} while rendering {scene.name!r} with {program.path}")
        resolved = plan.resolved(scene, frame)
    finally:
        GL.glUseProgram(0)
        GL.glDeleteProgram(handle)
        for texture in textures:
            GL.glDeleteTextures(1, [texture])
    return MesaImage(colour, shape_index, prim_index), resolved


def _identify(g: SimpleNamespace, meshes: list[TriangleMesh], frame: bindings.Frame) -> tuple[np.ndarray, np.ndarray]:
    """The identification pass: each triangle in (shape + 1, gl_PrimitiveID), unlit, through the same matrices."""
    GL = g.GL
    handle = link_program(g, _ID_VERTEX, _ID_FRAGMENT)
    try:
        GL.glUseProgram(handle)
        world_to_clip = (frame.projection @ frame.view).astype(np.float32)
        GL.glUniformMatrix4fv(GL.glGetUniformLocation(handle, "world_to_clip"), 1, GL.GL_TRUE, world_to_clip)
        if g.profile == "compatibility":
            GL.glClampColor(GL.GL_CLAMP_FRAGMENT_COLOR, GL.GL_FALSE)  # ids exceed 1
        clear(g)
        for s, mesh in enumerate(meshes):
            if len(mesh.faces):
                GL.glUniform1f(GL.glGetUniformLocation(handle, "shape_id"), float(s + 1))
                _draw(g, mesh, {"position": 0})
        ident = g.buffer[::-1]
        shape_index = np.rint(ident[..., 0]).astype(np.int32) - 1
        prim_index = np.where(shape_index >= 0, np.rint(ident[..., 1]), 0).astype(np.int32)
    finally:
        GL.glUseProgram(0)
        GL.glDeleteProgram(handle)
    return shape_index, prim_index
