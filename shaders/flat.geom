#version 330 core
// Flat shading: one normal per triangle, its geometric normal (v1 - v0) x (v2 - v0).
// Zero-area triangles cover no pixel and have no normal: they are dropped here.

layout(triangles) in;
layout(triangle_strip, max_vertices = 3) out;

in vec3 g_position[];
in vec3 g_color[];

out vec3 v_position;
out vec3 v_color;
flat out vec3 v_normal;

void main() {
    vec3 n = cross(g_position[1] - g_position[0], g_position[2] - g_position[0]);
    if (dot(n, n) == 0.0) {
        return;
    }
    for (int i = 0; i < 3; ++i) {
        v_position = g_position[i];
        v_color = g_color[i];
        v_normal = n;
        gl_Position = gl_in[i].gl_Position;
        EmitVertex();
    }
    EndPrimitive();
}
