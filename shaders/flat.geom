#version 330 core
// Flat shading: one normal per triangle, its geometric normal (v1 - v0) x (v2 - v0) in the
// mesh's own space, taken to the world as normals are (docs/conventions.md section 9): the
// world-space cross product, reversed under a mirror.
// Zero-area triangles cover no pixel and have no normal: they are dropped here.

layout(triangles) in;
layout(triangle_strip, max_vertices = 3) out;

in vec3 g_position[];
in vec3 g_color[];
in vec2 g_uv[];
in float g_handedness[];

out vec3 v_position;
out vec3 v_color;
out vec2 v_uv;
flat out vec3 v_normal;
#ifdef OUTPUT_CHANNELS
in float g_object_id[];
flat out float v_object_id;
#endif

void main() {
    vec3 n = cross(g_position[1] - g_position[0], g_position[2] - g_position[0]);
    if (dot(n, n) == 0.0) {
        return;
    }
    n *= g_handedness[0];
    for (int i = 0; i < 3; ++i) {
        v_position = g_position[i];
        v_color = g_color[i];
        v_uv = g_uv[i];
        v_normal = n;
#ifdef OUTPUT_CHANNELS
        v_object_id = g_object_id[0];
#endif
        gl_Position = gl_in[i].gl_Position;
        EmitVertex();
    }
    EndPrimitive();
}
