#version 330 core
// Phong shading: pass world position, normal and colour on; lighting runs per fragment.

in vec3 in_position;
in vec3 in_normal;
in vec3 in_color;

uniform mat4 u_mvp;
uniform bool u_has_colors;   // false: the mesh has no vertex colours, use u_base_color
uniform vec3 u_base_color;

out vec3 v_position;
out vec3 v_normal;
out vec3 v_color;

void main() {
    v_position = in_position;
    v_normal = in_normal;
    v_color = u_has_colors ? in_color : u_base_color;
    gl_Position = u_mvp * vec4(in_position, 1.0);
}
