#version 330 core
// A spot light with a soft edge, as many tutorials write it: full intensity inside the inner cone (cutOff),
// fading linearly in cos(theta) to nothing at the outer cone (outerCutOff). GL 2.1's spot is cos^e inside
// one cutoff and nothing outside (a hard edge): the two differ between the cones.
struct Light {
    vec3 position;
    vec3 direction;
    float cutOff;
    float outerCutOff;
    vec3 diffuse;
};

in vec3 FragPos;
in vec3 Normal;
out vec4 FragColor;

uniform vec3 sceneAmbient;
uniform vec3 materialAmbient;
uniform vec3 materialDiffuse;
uniform Light light;

void main()
{
    vec3 norm = normalize(Normal);
    vec3 lightDir = normalize(light.position - FragPos);
    float theta = dot(lightDir, normalize(-light.direction));
    float intensity = clamp((theta - light.outerCutOff) / (light.cutOff - light.outerCutOff), 0.0, 1.0);
    float diff = max(dot(norm, lightDir), 0.0);
    vec3 colour = sceneAmbient * materialAmbient + intensity * diff * light.diffuse * materialDiffuse;
    FragColor = vec4(clamp(colour, 0.0, 1.0), 1.0);
}
