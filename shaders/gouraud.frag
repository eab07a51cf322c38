#version 330 core
// Gouraud shading: the colour lit at the vertices, interpolated.

in vec3 v_lit;

out vec4 f_color;

void main() {
    f_color = vec4(v_lit, 1.0);
}
