"""GLSL 1.20 sources: the testbench's vertex shader and its per-fragment GL 2.1 lighting (section 2.14.1).

``VERTEX_SHADER`` is the one every program is linked with, the fixed half of the
contract of ``run-bench shader`` (README, "Checking your own shader"): it passes
``position_eye`` and ``normal_eye`` (eye space, the normal interpolated and not
renormalised) and positions the vertex with ``ftransform()``, which GLSL 1.20
guarantees to be invariant with the fixed-function transform, so a program pass
covers exactly the pixels of the fixed-function identification pass.

``FRAGMENT_SHADER`` evaluates GL's equation per fragment from GL 2.1 state
(``gl_LightSource``, ``gl_FrontMaterial``/``gl_BackMaterial``, the light and light
model products), for ``light_count`` lights.  GLSL 1.20 exposes neither
GL_LIGHT_MODEL_LOCAL_VIEWER, TWO_SIDE and COLOR_CONTROL nor colour clamping, so
those, and the testbench's choice of specular, arrive as the optional uniforms
of ``SWITCHES``.
"""

from __future__ import annotations

from collections.abc import Sequence
from string import Template

from bench.laws import GLAttenuation, GLSpot
from bench.scene.model import Light

__all__ = [
    "FRAGMENT_SHADER",
    "SWITCHES",
    "VERTEX_COLOUR_FRAGMENT_SHADER",
    "VERTEX_SHADER",
    "has_own_laws",
    "law_shaders",
]

# Optional bool uniforms a fragment shader may declare; the testbench sets each one it declares from the scene.
SWITCHES = ("local_viewer", "two_side", "separate_specular", "clamp_color", "phong_specular")

VERTEX_SHADER = """\
#version 120
varying vec3 position_eye;
varying vec3 normal_eye;
void main() {
    position_eye = vec3(gl_ModelViewMatrix * gl_Vertex);
    normal_eye = gl_NormalMatrix * gl_Normal;
    gl_Position = ftransform();
}
"""

_TEMPLATE = """\
#version 120
// GL 2.1 section 2.14.1, $where.  u (.) v = max(u . v, 0).
$varyings
uniform int light_count;
uniform bool local_viewer;       // GL_LIGHT_MODEL_LOCAL_VIEWER
uniform bool two_side;           // GL_LIGHT_MODEL_TWO_SIDE
uniform bool separate_specular;  // GL_LIGHT_MODEL_COLOR_CONTROL = GL_SEPARATE_SPECULAR_COLOR
uniform bool clamp_color;        // GL_CLAMP_VERTEX_COLOR
uniform bool phong_specular;     // the lecture's reflect(-VP, n) . VP_e instead of the half vector

// x^e with GL's 0^0 = 1: GLSL leaves pow(x, e) undefined for x = 0, e <= 0 (llvmpipe gives 1, others need not).
float spec_power(float x, float e) {
    if (e == 0.0) return 1.0;
    return x > 0.0 ? pow(x, e) : 0.0;
}

$law_functions
vec4 lit(vec3 position_eye, vec3 normal_eye, bool back) {
    vec3 n = normalize(normal_eye);
    if (back) n = -n;
    vec3 to_eye = local_viewer ? normalize(-position_eye) : vec3(0.0, 0.0, 1.0);
    float shininess = back ? gl_BackMaterial.shininess : gl_FrontMaterial.shininess;
    vec3 primary = back ? gl_BackLightModelProduct.sceneColor.rgb : gl_FrontLightModelProduct.sceneColor.rgb;
    vec3 specular = vec3(0.0);
    for (int i = 0; i < gl_MaxLights; ++i) {
        if (i >= light_count) break;
        vec4 p = gl_LightSource[i].position;
        vec3 to_light;
        float scale = 1.0;  // attenuation times spot factor
        if (p.w != 0.0) {
            vec3 d = p.xyz / p.w - position_eye;
            float dist = length(d);
            to_light = d / dist;
            scale = $attenuation;
        } else {
            to_light = normalize(p.xyz);  // attenuation is ignored for directional lights
        }
        if (gl_LightSource[i].spotCutoff != 180.0) {
            float c = dot(-to_light, normalize(gl_LightSource[i].spotDirection));
            // GL stores the cutoff cosine clamped to >= 0 (it matters at exactly 90 degrees)
            scale *= $spot;
        }
        vec3 ambient = back ? gl_BackLightProduct[i].ambient.rgb : gl_FrontLightProduct[i].ambient.rgb;
        vec3 diffuse = back ? gl_BackLightProduct[i].diffuse.rgb : gl_FrontLightProduct[i].diffuse.rgb;
        vec3 spec = back ? gl_BackLightProduct[i].specular.rgb : gl_FrontLightProduct[i].specular.rgb;
        float n_dot_l = dot(n, to_light);
        float cos_spec = phong_specular ? dot(reflect(-to_light, n), to_eye) : dot(n, normalize(to_light + to_eye));
        float f = n_dot_l > 0.0 ? spec_power(max(cos_spec, 0.0), shininess) : 0.0;  // no highlight from behind
        primary += scale * (ambient + max(n_dot_l, 0.0) * diffuse);
        specular += scale * f * spec;
    }
    vec3 colour;
    if (!clamp_color) colour = primary + specular;
    else if (separate_specular) colour = clamp(clamp(primary, 0.0, 1.0) + clamp(specular, 0.0, 1.0), 0.0, 1.0);
    else colour = clamp(primary + specular, 0.0, 1.0);
    return vec4(colour, back ? gl_BackMaterial.diffuse.a : gl_FrontMaterial.diffuse.a);
}
$main"""


_GL_ATTENUATION = """1.0 / (gl_LightSource[i].constantAttenuation + gl_LightSource[i].linearAttenuation * dist
                           + gl_LightSource[i].quadraticAttenuation * dist * dist)"""
_GL_SPOT = """c >= max(gl_LightSource[i].spotCosCutoff, 0.0) ? spec_power(max(c, 0.0),
                     gl_LightSource[i].spotExponent) : 0.0"""
_FRAGMENT_MAIN = """
void main() {
    gl_FragColor = lit(position_eye, normal_eye, two_side && !gl_FrontFacing);
}
"""
_VERTEX_MAIN = """
void main() {
    vec3 position = vec3(gl_ModelViewMatrix * gl_Vertex);
    vec3 normal = gl_NormalMatrix * gl_Normal;
    front_colour = lit(position, normal, false);
    back_colour = two_side ? lit(position, normal, true) : front_colour;
    gl_Position = ftransform();
}
"""
# The engines' laws, as the shader evaluates them (bench.laws.windowed and bench.laws.cones name these).
_LAW_HELPERS = """
float window_w1(float d, float r) { float x2 = (d / r) * (d / r); return clamp(1.0 - x2 * x2, 0.0, 1.0); }
float window_w2(float d, float r) { float w = window_w1(d, r); return w * w; }
float squared_linear(float c, float cos_outer, float scale) {
    float t = clamp((c - cos_outer) * scale, 0.0, 1.0);
    return t * t;
}
"""

FRAGMENT_SHADER = Template(_TEMPLATE).substitute(
    where="per fragment", varyings="varying vec3 position_eye;\nvarying vec3 normal_eye;", law_functions="",
    attenuation=_GL_ATTENUATION, spot=_GL_SPOT, main=_FRAGMENT_MAIN)  # fmt: skip

# Per vertex, the colours GL's fixed function would interpolate: front and back, picked per fragment by facing.
VERTEX_COLOUR_FRAGMENT_SHADER = """\
#version 120
varying vec4 front_colour;
varying vec4 back_colour;
uniform bool two_side;
void main() {
    gl_FragColor = two_side && !gl_FrontFacing ? back_colour : front_colour;
}
"""


def has_own_laws(lights: Sequence[Light]) -> bool:
    """Whether a light has a law other than GL's, which fixed-function GL cannot hold."""
    return any(not isinstance(light.falloff, GLAttenuation) or not isinstance(light.cone, GLSpot) for light in lights)


def law_shaders(lights: Sequence[Light], shading: str) -> tuple[str, str]:
    """(vertex, fragment) GLSL 1.20 sources of GL's equation with each light's own laws, per ``shading``.

    The laws are ``falloff_law(i, dist)`` and ``cone_law(i, c)``, a branch per
    light with its numbers as literals (``glsl()`` of each law); a light of
    GL's laws reads GL's state as ``FRAGMENT_SHADER`` does.  The fixed-function
    state of a light of another law (``bench.opengl.mesa.set_lights``) only
    lets the spot branch run: the laws come from here.
    """
    falloff, cone = [], []
    for i, light in enumerate(lights):
        if not isinstance(light.falloff, GLAttenuation):
            falloff.append(f"    if (i == {i}) return {light.falloff.glsl('dist')};")
        if not isinstance(light.cone, GLSpot):
            cone.append(f"    if (i == {i}) return {light.cone.glsl('c')};")
    functions = (
        _LAW_HELPERS
        + "float falloff_law(int i, float dist) {\n" + "\n".join(falloff) + f"\n    return {_GL_ATTENUATION};\n}}\n"
        + "float cone_law(int i, float c) {\n" + "\n".join(cone) + f"\n    return {_GL_SPOT};\n}}\n"
    )  # fmt: skip
    per_vertex = shading == "vertex"
    source = Template(_TEMPLATE).substitute(
        where="per vertex" if per_vertex else "per fragment",
        varyings="varying vec4 front_colour;\nvarying vec4 back_colour;" if per_vertex
        else "varying vec3 position_eye;\nvarying vec3 normal_eye;",
        law_functions=functions, attenuation="falloff_law(i, dist)", spot="cone_law(i, c)",
        main=_VERTEX_MAIN if per_vertex else _FRAGMENT_MAIN)  # fmt: skip
    return (source, VERTEX_COLOUR_FRAGMENT_SHADER) if per_vertex else (VERTEX_SHADER, source)
