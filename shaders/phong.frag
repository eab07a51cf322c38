#version 330 core
// Phong shading: the interpolated normal is renormalised and lit at the fragment's own
// world position.
#include "lighting.glsl"

in vec3 v_position;
in vec3 v_normal;
in vec3 v_color;

out vec4 f_color;

void main() {
    f_color = vec4(phong_lighting(v_position, v_normal, v_color), 1.0);
}
