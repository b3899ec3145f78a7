#version 120
// Per-pixel lighting in world space, in the style of the lecture's tutorial: its own attribute, varying and
// matrix names, the light and the materials as constants in the fragment shader.
attribute vec4 v_coord;
attribute vec3 v_normal;
varying vec4 position;                 // world space
varying vec3 varyingNormalDirection;   // world space
uniform mat4 m, v, p;
uniform mat3 m_3x3_inv_transp;

void main()
{
    position = m * v_coord;
    varyingNormalDirection = normalize(m_3x3_inv_transp * v_normal);
    gl_Position = p * v * m * v_coord;
}
