#version 120
struct Light { vec3 position; float constant; };
uniform Light light;
void main() { gl_FragColor = vec4(light.position * light.constant, 1.0); }
