#version 120
// The lecture's per-fragment lighting, line for line (the lecture's names; its lightSource and material
// structs read from GL's gl_LightSource[i] and gl_FrontMaterial, its scene_ambient from gl_LightModel).
// What it leaves out of GL's equation, it leaves out here: emission, per-light ambient, the "no highlight
// from behind" gate, spots on directional lights, two-sided lighting, the infinite viewer and clamping.
// Its spot test takes the angle between spotDirection and the direction TOWARDS the light (GL: FROM the
// light), so a spot pointing at a surface lights nothing there: see the README.

varying vec3 position_eye;  // the lecture's worldPosition: eye space here, where GL keeps its lights
varying vec3 normal_eye;
uniform int light_count;

void main() {
    vec3 normalDirection = normalize(normal_eye);
    vec3 viewDirection = normalize(-position_eye);  // the direction to the viewer, at the eye-space origin
    vec3 lightDirection;
    float attenuation;

    vec3 ambientLighting = vec3(gl_LightModel.ambient) * vec3(gl_FrontMaterial.ambient);
    vec3 totalLighting = ambientLighting;

    for (int index = 0; index < gl_MaxLights; index++) {
        if (index >= light_count) break;
        gl_LightSourceParameters light0 = gl_LightSource[index];

        if (light0.position.w == 0.0) { // directional light
            attenuation = 1.0; // no attenuation
            lightDirection = normalize(vec3(light0.position));
        }
        else { // point or spot light (or other kind of light)
            vec3 vertexToLightSource = vec3(light0.position - vec4(position_eye, 1.0));
            float distance = length(vertexToLightSource);
            lightDirection = normalize(vertexToLightSource);
            attenuation = 1.0 / (light0.constantAttenuation
                + light0.linearAttenuation * distance
                + light0.quadraticAttenuation * distance * distance);

            // light attenuation에 이어서..
            if (light0.spotCutoff <= 90.0) { // spotlight
                float clampedCosine
                    = max(0.0, dot(lightDirection, normalize(light0.spotDirection)));
                if (clampedCosine < cos(radians(light0.spotCutoff))) { // outside of spotlight cone
                    attenuation = 0.0;
                } else {
                    attenuation = attenuation * pow(clampedCosine, light0.spotExponent);
                }
            }
        }

        vec3 diffuseReflection
            = attenuation * vec3(light0.diffuse) * vec3(gl_FrontMaterial.diffuse)
            * max(0.0, dot(normalDirection, lightDirection));

        vec3 specularReflection
            = attenuation * vec3(light0.specular) * vec3(gl_FrontMaterial.specular)
            * pow(max(0.0, dot(reflect(-lightDirection, normalDirection), viewDirection)), gl_FrontMaterial.shininess);

        totalLighting = totalLighting + diffuseReflection + specularReflection;
    }
    gl_FragColor = vec4(totalLighting, 1.0);
}
