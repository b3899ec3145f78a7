#version 120
// Two-sided reflect-Phong per pixel in world space: a back face is lit with its own material and the
// reversed normal, as GL's two-sided lighting does. The light, the global ambient and the materials are
// constants here; the scene file holds the same values, so that the kernel can judge the shader.
varying vec4 position;
varying vec3 varyingNormalDirection;
uniform mat4 v_inv;

struct lightSource {
    vec4 position;
    vec4 diffuse;
    vec4 specular;
    float constantAttenuation, linearAttenuation, quadraticAttenuation;
};
lightSource light0 = lightSource(vec4(0.0, 1.5, 2.0, 1.0), vec4(1.0, 1.0, 0.9, 1.0), vec4(1.0, 1.0, 1.0, 1.0),
                                 1.0, 0.0, 0.1);
vec4 scene_ambient = vec4(0.2, 0.2, 0.2, 1.0);

struct material {
    vec4 ambient;
    vec4 diffuse;
    vec4 specular;
    float shininess;
};
material frontMaterial = material(vec4(0.2, 0.2, 0.2, 1.0), vec4(1.0, 0.8, 0.8, 1.0), vec4(0.5, 0.5, 0.5, 1.0),
                                  5.0);
material backMaterial = material(vec4(0.2, 0.2, 0.2, 1.0), vec4(0.0, 0.0, 1.0, 1.0), vec4(1.0, 1.0, 1.0, 1.0),
                                 50.0);

void main()
{
    vec3 normalDirection = normalize(varyingNormalDirection);
    material mat = frontMaterial;
    if (!gl_FrontFacing) {
        normalDirection = -normalDirection;
        mat = backMaterial;
    }
    vec3 viewDirection = normalize(vec3(v_inv * vec4(0.0, 0.0, 0.0, 1.0) - position));
    vec3 vertexToLightSource = vec3(light0.position - position);
    float distance = length(vertexToLightSource);
    vec3 lightDirection = normalize(vertexToLightSource);
    float attenuation = 1.0 / (light0.constantAttenuation + light0.linearAttenuation * distance
                               + light0.quadraticAttenuation * distance * distance);

    vec3 ambientLighting = vec3(scene_ambient) * vec3(mat.ambient);
    float nDotL = dot(normalDirection, lightDirection);
    vec3 diffuseReflection = attenuation * vec3(light0.diffuse) * vec3(mat.diffuse) * max(0.0, nDotL);
    vec3 specularReflection = vec3(0.0);
    if (nDotL > 0.0) {  // the light on the side of the surface seen: a highlight
        specularReflection = attenuation * vec3(light0.specular) * vec3(mat.specular)
            * pow(max(0.0, dot(reflect(-lightDirection, normalDirection), viewDirection)), mat.shininess);
    }
    gl_FragColor = vec4(clamp(ambientLighting + diffuseReflection + specularReflection, 0.0, 1.0), 1.0);
}
