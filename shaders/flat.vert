#version 330 core
// Flat shading: positions and colours go on to the geometry stage, which adds the face normal.

in vec3 in_position;
in vec3 in_color;

uniform mat4 u_mvp;
uniform bool u_has_colors;
uniform vec3 u_base_color;

out vec3 g_position;
out vec3 g_color;

void main() {
    g_position = in_position;
    g_color = u_has_colors ? in_color : u_base_color;
    gl_Position = u_mvp * vec4(in_position, 1.0);
}
