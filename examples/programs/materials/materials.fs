#version 330 core
// One positional light with attenuation and reflect-Phong specular, lit in world space; the diffuse colour
// comes from a texture. Written to GL 2.1's equation (section 2.14.1) for a local viewer: per-light ambient,
// the n.l > 0 gate on the highlight, and the sum clamped to [0, 1].
struct Material {
    sampler2D diffuse;
    vec3 ambient;
    vec3 specular;
    vec3 emission;
    float shininess;
};

struct Light {
    vec3 position;
    vec3 ambient;
    vec3 diffuse;
    vec3 specular;
    float constant;
    float linear;
    float quadratic;
};

in vec3 FragPos;
in vec3 Normal;
out vec4 FragColor;

uniform vec3 viewPos;
uniform vec3 sceneAmbient;
uniform Material material;
uniform Light light;

void main()
{
    vec3 kd = texture(material.diffuse, vec2(0.5)).rgb;
    vec3 norm = normalize(Normal);
    vec3 toLight = light.position - FragPos;
    float distance = length(toLight);
    vec3 lightDir = toLight / distance;
    vec3 viewDir = normalize(viewPos - FragPos);
    float attenuation = 1.0 / (light.constant + light.linear * distance + light.quadratic * distance * distance);

    float diff = max(dot(norm, lightDir), 0.0);
    vec3 reflectDir = reflect(-lightDir, norm);
    float spec = diff > 0.0 ? pow(max(dot(viewDir, reflectDir), 0.0), material.shininess) : 0.0;

    vec3 colour = material.emission + sceneAmbient * material.ambient
        + attenuation * (light.ambient * material.ambient + diff * light.diffuse * kd
                         + spec * light.specular * material.specular);
    FragColor = vec4(clamp(colour, 0.0, 1.0), 1.0);
}
