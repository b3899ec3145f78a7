#version 120
// A TYPICAL MISTAKE: gl21-blinn.frag with the distance attenuation left out (att stays 1 for positional lights).
// It matches GL only where attenuation is (1, 0, 0), GL's default, or the lights are directional.
//
//   c = e_cm + a_cm a_cs + sum_i att_i spot_i (a_cm a_cli + (n . VP_i) d_cm d_cli + f_i (n . h_i)^s s_cm s_cli)
//
// u . v is max(u . v, 0); VP_i points from the fragment to light i; h_i = normalize(VP_i + VP_e) is the
// Blinn-Phong half vector; f_i = 1 where n . VP_i > 0 (no highlight from behind), else 0.

// From the testbench's vertex shader: eye space, the normal interpolated but not renormalised.
varying vec3 position_eye;
varying vec3 normal_eye;
uniform int light_count;

// GL state that GLSL 1.20 has no built-in for; the testbench sets each one a shader declares.
uniform bool local_viewer;       // GL_LIGHT_MODEL_LOCAL_VIEWER
uniform bool two_side;           // GL_LIGHT_MODEL_TWO_SIDE
uniform bool separate_specular;  // GL_LIGHT_MODEL_COLOR_CONTROL = GL_SEPARATE_SPECULAR_COLOR
uniform bool clamp_color;        // GL_CLAMP_VERTEX_COLOR
uniform bool phong_specular;     // the scene asks for the lecture's reflect-Phong instead of the half vector

// GL defines 0^0 = 1 (shininess 0, spot exponent 0); GLSL's pow(0, 0) is undefined.
float power(float x, float e) {
    if (e == 0.0) return 1.0;
    return x > 0.0 ? pow(x, e) : 0.0;
}

void main() {
    // Two-sided lighting: a back face uses the back material and the reversed normal.
    bool back = two_side && !gl_FrontFacing;
    vec3 n = normalize(normal_eye);
    if (back) n = -n;
    vec4 ambient_m = back ? gl_BackMaterial.ambient : gl_FrontMaterial.ambient;
    vec4 diffuse_m = back ? gl_BackMaterial.diffuse : gl_FrontMaterial.diffuse;
    vec4 specular_m = back ? gl_BackMaterial.specular : gl_FrontMaterial.specular;
    vec4 emission_m = back ? gl_BackMaterial.emission : gl_FrontMaterial.emission;
    float shininess = back ? gl_BackMaterial.shininess : gl_FrontMaterial.shininess;

    // VP_e: (0, 0, 1) for GL's default infinite viewer, the direction to the eye for a local one.
    vec3 to_eye = local_viewer ? normalize(-position_eye) : vec3(0.0, 0.0, 1.0);

    vec3 primary = emission_m.rgb + ambient_m.rgb * gl_LightModel.ambient.rgb;
    vec3 specular = vec3(0.0);
    for (int i = 0; i < gl_MaxLights; ++i) {
        if (i >= light_count) break;
        gl_LightSourceParameters light = gl_LightSource[i];

        // Lights are in eye space (glLight under the camera's modelview).  w = 0: directional, no attenuation.
        vec3 to_light;
        float att = 1.0;
        if (light.position.w != 0.0) {
            vec3 d = light.position.xyz / light.position.w - position_eye;
            float dist = length(d);
            to_light = d / dist;
            // the mistake: no att = 1.0 / (kc + kl * dist + kq * dist * dist) here
        } else {
            to_light = normalize(light.position.xyz);
        }

        // Spot (any light whose cutoff is not 180): the angle between the spot axis and the direction FROM the
        // light, -VP.  GL keeps the cutoff cosine >= 0, which matters only at exactly 90 degrees.
        float spot = 1.0;
        if (light.spotCutoff != 180.0) {
            float c = dot(-to_light, normalize(light.spotDirection));
            spot = c >= max(light.spotCosCutoff, 0.0) ? power(max(c, 0.0), light.spotExponent) : 0.0;
        }

        float n_dot_l = dot(n, to_light);
        float cos_spec = phong_specular ? dot(reflect(-to_light, n), to_eye) : dot(n, normalize(to_light + to_eye));
        float f = n_dot_l > 0.0 ? power(max(cos_spec, 0.0), shininess) : 0.0;

        primary += att * spot * (ambient_m.rgb * light.ambient.rgb + max(n_dot_l, 0.0) * diffuse_m.rgb * light.diffuse.rgb);
        specular += att * spot * f * specular_m.rgb * light.specular.rgb;
    }

    // GL clamps the lit colour to [0, 1]; with separate specular, the two sums each, then their sum.
    vec3 colour = primary + specular;
    if (clamp_color && separate_specular) colour = clamp(clamp(primary, 0.0, 1.0) + clamp(specular, 0.0, 1.0), 0.0, 1.0);
    else if (clamp_color) colour = clamp(colour, 0.0, 1.0);
    gl_FragColor = vec4(colour, diffuse_m.a);
}
