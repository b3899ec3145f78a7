"""A second implementation of GL 2.1's equation: GLSL ES 3.00, per fragment, in headless Chromium's WebGL 2.

``render`` draws a scene's meshes (``bench.scene.mitsuba.scene_meshes``, world
space) with the scene's camera (``eye_from_world``; gluPerspective with the
near and far of ``bench.opengl.mesa_render.depth_range``) into an RGBA32F
framebuffer (``EXT_color_buffer_float``) and reads it back as floats.  The
fragment shader evaluates GL 2.1 section 2.14.1 in eye space at highp, as the
testbench's GLSL 1.20 does (``bench.gl.glsl.FRAGMENT_SHADER``), with the lights
moved to eye space and GL's colour products formed in float64 here and set as
uniforms.  Chromium has no GPU here: ``--enable-unsafe-swiftshader`` runs WebGL
on SwiftShader, its CPU implementation, with its own arithmetic (fast exp2,
log2, inversesqrt), its own rasteriser and interpolation: an implementation
that is not Mesa's and not the kernel's.

What this covers: one side (no two-sided lighting), Blinn or reflect-Phong,
infinite or local viewer, attenuation, spots, clamped or unclamped colour; the
tests use it on the default point-sphere scene.
"""

from __future__ import annotations

import math
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

import browser
import numpy as np

from bench.gl.shading import eye_space_lights
from bench.opengl.mesa_render import depth_range, perspective_matrix
from bench.scene import Scene
from bench.scene.camera import eye_from_world
from bench.scene.mitsuba import scene_meshes

MAX_LIGHTS = 8

VERTEX_SHADER = """#version 300 es
in vec3 position_world;
in vec3 normal_world;
uniform mat4 eye_from_world;
uniform mat4 projection;
out vec3 position_eye;
out vec3 normal_eye;
void main() {
    vec4 p = eye_from_world * vec4(position_world, 1.0);
    position_eye = p.xyz;
    normal_eye = mat3(eye_from_world) * normal_world;  // a rigid camera: its rotation is the normal matrix
    gl_Position = projection * p;
}
"""

# GL 2.1 section 2.14.1 per fragment; u (.) v = max(u . v, 0).  The uniforms hold GL's state in eye space.
FRAGMENT_SHADER = """#version 300 es
precision highp float;
in vec3 position_eye;
in vec3 normal_eye;
out vec4 colour_out;
const int MAX_LIGHTS = 8;
uniform int light_count;
uniform vec4 light_position[MAX_LIGHTS];      // eye space, homogeneous
uniform vec3 light_spot_direction[MAX_LIGHTS];
uniform float light_spot_exponent[MAX_LIGHTS];
uniform float light_spot_cos_cutoff[MAX_LIGHTS];  // -2: not a spot (cutoff 180)
uniform vec3 light_attenuation[MAX_LIGHTS];   // k0, k1, k2
uniform vec3 ambient_product[MAX_LIGHTS];     // a_cm a_cli
uniform vec3 diffuse_product[MAX_LIGHTS];     // d_cm d_cli
uniform vec3 specular_product[MAX_LIGHTS];    // s_cm s_cli
uniform vec3 scene_colour;                    // e_cm + a_cm a_cs
uniform float shininess;
uniform float alpha;
uniform bool local_viewer;
uniform bool phong_specular;
uniform bool clamp_colour;
uniform bool separate_specular;

float power_or_one(float x, float e) {  // GL's 0^0 = 1
    if (e == 0.0) return 1.0;
    return x > 0.0 ? pow(x, e) : 0.0;
}

void main() {
    vec3 n = normalize(normal_eye);
    vec3 to_eye = local_viewer ? normalize(-position_eye) : vec3(0.0, 0.0, 1.0);
    vec3 primary = scene_colour;
    vec3 secondary = vec3(0.0);
    for (int i = 0; i < MAX_LIGHTS; ++i) {
        if (i >= light_count) break;
        vec4 p = light_position[i];
        vec3 to_light;
        float scale = 1.0;
        if (p.w != 0.0) {
            vec3 d = p.xyz / p.w - position_eye;
            float dist = length(d);
            to_light = d / dist;
            vec3 k = light_attenuation[i];
            scale = 1.0 / (k.x + k.y * dist + k.z * dist * dist);
        } else {
            to_light = normalize(p.xyz);
        }
        if (light_spot_cos_cutoff[i] > -1.5) {
            float c = dot(-to_light, normalize(light_spot_direction[i]));
            scale *= c >= light_spot_cos_cutoff[i] ? power_or_one(max(c, 0.0), light_spot_exponent[i]) : 0.0;
        }
        float n_dot_l = dot(n, to_light);
        float cos_spec = phong_specular ? dot(reflect(-to_light, n), to_eye) : dot(n, normalize(to_light + to_eye));
        float f = n_dot_l > 0.0 ? power_or_one(max(cos_spec, 0.0), shininess) : 0.0;
        primary += scale * (ambient_product[i] + max(n_dot_l, 0.0) * diffuse_product[i]);
        secondary += scale * f * specular_product[i];
    }
    vec3 c;
    if (!clamp_colour) c = primary + secondary;
    else if (separate_specular) c = clamp(clamp(primary, 0.0, 1.0) + clamp(secondary, 0.0, 1.0), 0.0, 1.0);
    else c = clamp(primary + secondary, 0.0, 1.0);
    colour_out = vec4(c, alpha);
}
"""

PAGE = """<!doctype html><html><body><canvas id="c"></canvas><script>
window.render = function (a) {
  const canvas = document.getElementById('c');
  canvas.width = a.width; canvas.height = a.height;
  const gl = canvas.getContext('webgl2', {antialias: false});
  if (!gl) return {error: 'no WebGL 2'};
  if (!gl.getExtension('EXT_color_buffer_float')) return {error: 'no EXT_color_buffer_float'};
  function shader(type, source) {
    const s = gl.createShader(type);
    gl.shaderSource(s, source); gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    return s;
  }
  const program = gl.createProgram();
  gl.attachShader(program, shader(gl.VERTEX_SHADER, a.vertex));
  gl.attachShader(program, shader(gl.FRAGMENT_SHADER, a.fragment));
  gl.linkProgram(program);
  if (!gl.getProgramParameter(program, gl.LINK_STATUS)) return {error: gl.getProgramInfoLog(program)};
  gl.useProgram(program);
  const fb = gl.createFramebuffer(), rb = gl.createRenderbuffer(), depth = gl.createRenderbuffer();
  gl.bindRenderbuffer(gl.RENDERBUFFER, rb);
  gl.renderbufferStorage(gl.RENDERBUFFER, gl.RGBA32F, a.width, a.height);
  gl.bindRenderbuffer(gl.RENDERBUFFER, depth);
  gl.renderbufferStorage(gl.RENDERBUFFER, gl.DEPTH_COMPONENT24, a.width, a.height);
  gl.bindFramebuffer(gl.FRAMEBUFFER, fb);
  gl.framebufferRenderbuffer(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.RENDERBUFFER, rb);
  gl.framebufferRenderbuffer(gl.FRAMEBUFFER, gl.DEPTH_ATTACHMENT, gl.RENDERBUFFER, depth);
  if (gl.checkFramebufferStatus(gl.FRAMEBUFFER) !== gl.FRAMEBUFFER_COMPLETE) return {error: 'incomplete framebuffer'};
  gl.viewport(0, 0, a.width, a.height);
  gl.clearColor(0, 0, 0, 0); gl.clearDepth(1);
  gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  gl.enable(gl.DEPTH_TEST); gl.depthFunc(gl.LESS);
  for (const [name, value] of Object.entries(a.uniforms)) {
    const at = gl.getUniformLocation(program, name);
    if (at === null) continue;  // removed by the compiler
    const info = a.types[name];
    if (info === 'mat4') gl.uniformMatrix4fv(at, false, value);
    else if (info === 'int' || info === 'bool') gl.uniform1i(at, value);
    else if (info === 'float') gl.uniform1fv(at, value);
    else if (info === 'vec3') gl.uniform3fv(at, value);
    else if (info === 'vec4') gl.uniform4fv(at, value);
  }
  function attribute(name, data) {
    const at = gl.getAttribLocation(program, name), buffer = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, buffer);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(data), gl.STATIC_DRAW);
    gl.enableVertexAttribArray(at);
    gl.vertexAttribPointer(at, 3, gl.FLOAT, false, 0, 0);
  }
  for (const mesh of a.meshes) {
    for (const [name, value] of Object.entries(mesh.uniforms)) {
      const at = gl.getUniformLocation(program, name);
      if (at !== null) { if (a.types[name] === 'float') gl.uniform1fv(at, value); else gl.uniform3fv(at, value); }
    }
    attribute('position_world', mesh.positions);
    attribute('normal_world', mesh.normals);
    const index = gl.createBuffer();
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, index);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, new Uint32Array(mesh.faces), gl.STATIC_DRAW);
    gl.drawElements(gl.TRIANGLES, mesh.faces.length, gl.UNSIGNED_INT, 0);
  }
  const pixels = new Float32Array(a.width * a.height * 4);
  gl.readPixels(0, 0, a.width, a.height, gl.RGBA, gl.FLOAT, pixels);
  const error = gl.getError();
  if (error !== gl.NO_ERROR) return {error: 'GL error ' + error};
  return {pixels: Array.from(pixels), renderer: gl.getParameter(gl.RENDERER)};
};
</script></body></html>
"""

TYPES = {
    "eye_from_world": "mat4", "projection": "mat4", "light_count": "int", "light_position": "vec4",
    "light_spot_direction": "vec3", "light_spot_exponent": "float", "light_spot_cos_cutoff": "float",
    "light_attenuation": "vec3", "ambient_product": "vec3", "diffuse_product": "vec3", "specular_product": "vec3",
    "scene_colour": "vec3", "shininess": "float", "alpha": "float", "local_viewer": "bool",
    "phong_specular": "bool", "clamp_colour": "bool", "separate_specular": "bool",
}  # fmt: skip


def _column_major(m: np.ndarray) -> list[float]:
    return [float(x) for x in np.asarray(m, dtype=np.float64).T.reshape(-1)]


def _scene_uniforms(scene: Scene) -> dict[str, object]:
    view = eye_from_world(scene.camera)
    lights = eye_space_lights(scene.lights, view)
    if len(lights) > MAX_LIGHTS:
        raise ValueError(f"the WebGL shader takes at most {MAX_LIGHTS} lights")
    lm = scene.light_model
    uniforms: dict[str, object] = {
        "eye_from_world": _column_major(view),
        "light_count": len(lights),
        "light_position": [float(c) for light in lights for c in light.position],
        "light_spot_direction": [float(c) for light in lights for c in light.spot_direction],
        "light_spot_exponent": [float(light.spot_exponent) for light in lights],
        "light_spot_cos_cutoff": [
            -2.0 if light.spot_cutoff == 180.0 else max(math.cos(math.radians(light.spot_cutoff)), 0.0)
            for light in lights
        ],
        "light_attenuation": [
            float(k)
            for light in lights
            for k in (light.constant_attenuation, light.linear_attenuation, light.quadratic_attenuation)
        ],
        "local_viewer": int(lm.local_viewer),
        "phong_specular": int(lm.specular == "phong"),
        "clamp_colour": int(lm.clamp),
        "separate_specular": int(lm.separate_specular),
    }
    return uniforms


def _material_uniforms(scene: Scene, material) -> dict[str, list[float]]:
    """GL's colour products for one material, in float64 (GL forms them on the host too)."""

    def product(a, b) -> list[float]:
        return [float(a[c]) * float(b[c]) for c in range(3)]

    ambient = scene.light_model.ambient
    return {
        "ambient_product": [x for light in scene.lights for x in product(material.ambient, light.ambient)],
        "diffuse_product": [x for light in scene.lights for x in product(material.diffuse, light.diffuse)],
        "specular_product": [x for light in scene.lights for x in product(material.specular, light.specular)],
        "scene_colour": [float(material.emission[c]) + a for c, a in enumerate(product(material.ambient, ambient))],
        "shininess": [float(material.shininess)],
        "alpha": [float(material.diffuse[3])],
    }


def arguments(scene: Scene, fragment: str = FRAGMENT_SHADER) -> dict[str, object]:
    """The page's ``render`` arguments for ``scene`` drawn through ``fragment``."""
    if scene.light_model.two_side:
        raise ValueError("the WebGL shader is one-sided")
    meshes = scene_meshes(scene)
    width, height = scene.camera.resolution
    uniforms = _scene_uniforms(scene)
    uniforms["projection"] = _column_major(perspective_matrix(scene.camera, *depth_range(scene, meshes)))
    return {
        "width": width,
        "height": height,
        "vertex": VERTEX_SHADER,
        "fragment": fragment,
        "types": TYPES,
        "uniforms": uniforms,
        "meshes": [
            {
                "positions": [float(x) for x in mesh.positions.reshape(-1)],
                "normals": [float(x) for x in mesh.normals.reshape(-1)],
                "faces": [int(i) for i in mesh.faces.reshape(-1)],
                "uniforms": _material_uniforms(scene, shape.material),
            }
            for shape, mesh in zip(scene.shapes, meshes)
        ],
    }


@contextmanager
def chromium():
    """Headless Chromium with WebGL 2 on SwiftShader (``tests/browser.py``), the render page open."""
    profile = tempfile.mkdtemp(prefix="webgl-chromium-")
    try:
        driver = browser.start(profile, ("--enable-unsafe-swiftshader", "--use-angle=swiftshader"))
        try:
            page = Path(profile) / "render.html"
            page.write_text(PAGE)
            driver.get(page.as_uri())
            yield driver
        finally:
            driver.quit()
    finally:
        shutil.rmtree(profile, ignore_errors=True)


def render(driver, scene: Scene, fragment: str = FRAGMENT_SHADER) -> tuple[np.ndarray, str]:
    """(H, W, 3) float32, top row first, and the WebGL renderer's name; RuntimeError when WebGL refuses."""
    out = driver.execute_script("return window.render(arguments[0]);", arguments(scene, fragment))
    if "error" in out:
        raise RuntimeError(f"WebGL: {out['error']}")
    width, height = scene.camera.resolution
    rgba = np.asarray(out["pixels"], dtype=np.float32).reshape(height, width, 4)[::-1]
    return np.ascontiguousarray(rgba[..., :3]), out["renderer"]
