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

__all__ = ["FRAGMENT_SHADER", "SWITCHES", "VERTEX_SHADER"]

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

FRAGMENT_SHADER = """\
#version 120
// GL 2.1 section 2.14.1, per fragment.  u (.) v = max(u . v, 0).
varying vec3 position_eye;
varying vec3 normal_eye;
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

void main() {
    bool back = two_side && !gl_FrontFacing;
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
            scale = 1.0 / (gl_LightSource[i].constantAttenuation + gl_LightSource[i].linearAttenuation * dist
                           + gl_LightSource[i].quadraticAttenuation * dist * dist);
        } else {
            to_light = normalize(p.xyz);  // attenuation is ignored for directional lights
        }
        if (gl_LightSource[i].spotCutoff != 180.0) {
            float c = dot(-to_light, normalize(gl_LightSource[i].spotDirection));
            // GL stores the cutoff cosine clamped to >= 0 (it matters at exactly 90 degrees)
            scale *= c >= max(gl_LightSource[i].spotCosCutoff, 0.0) ? spec_power(max(c, 0.0),
                     gl_LightSource[i].spotExponent) : 0.0;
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
    gl_FragColor = vec4(colour, back ? gl_BackMaterial.diffuse.a : gl_FrontMaterial.diffuse.a);
}
"""
