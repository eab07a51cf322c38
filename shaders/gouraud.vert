#version 330 core
// Gouraud shading: lighting per vertex, at the vertex's world position; the lit colour is
// interpolated across the triangle.
#include "lighting.glsl"

in vec3 in_position;
in vec3 in_normal;
in vec3 in_color;

uniform mat4 u_mvp;
uniform bool u_has_colors;
uniform vec3 u_base_color;

out vec3 v_lit;

void main() {
    vec3 color = u_has_colors ? in_color : u_base_color;
    v_lit = phong_lighting(in_position, in_normal, color);
    gl_Position = u_mvp * vec4(in_position, 1.0);
}
