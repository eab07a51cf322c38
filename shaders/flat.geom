#version 330 core
// only where NORMAL_MAPPED
// (glphong/gpu/programs.py: the other flat programs have no geometry stage; their fragment
// stage takes the face normal from the derivatives of the position, shaders/flat.frag.)
// Flat shading: one normal per triangle, its geometric normal (v1 - v0) x (v2 - v0) in the
// mesh's own space, taken to the world as normals are (docs/conventions.md section 9): the
// world-space cross product, reversed under a mirror.
// Zero-area triangles cover no pixel and have no normal: they are dropped here.

#ifdef NORMAL_MAPPED
#include "lighting.glsl"
#endif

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
#ifdef NORMAL_MAPPED  // the face's normal bent by the map at its centre (section 14)
    {
        vec3 e1 = g_position[1] - g_position[0], e2 = g_position[2] - g_position[0];
        vec2 d1 = g_uv[1] - g_uv[0], d2 = g_uv[2] - g_uv[0];
        float det = d1.x * d2.y - d2.x * d1.y;
        if (det != 0.0) {
            vec3 t = (e1 * d2.y - e2 * d1.y) / det;  // +u and +v along the face, in the world
            vec3 b = (e2 * d1.x - e1 * d2.x) / det;
            vec3 unit = normalize(n);
            float w = dot(cross(unit, t), b) < 0.0 ? -1.0 : 1.0;
            n = mapped_normal_at(unit, vec4(t, w), (g_uv[0] + g_uv[1] + g_uv[2]) / 3.0);
        }
    }
#endif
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
