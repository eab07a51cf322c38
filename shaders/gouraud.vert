#version 330 core
// Gouraud shading: lighting per vertex, at the vertex's world position, with the base colour;
// the lit colour is interpolated across the triangle (and modulated by the texel per fragment).
#include "lighting.glsl"

in vec3 in_position;
in vec3 in_normal;
in vec3 in_color;
in vec2 in_uv;
in mat4 in_model;
in mat3 in_normal_matrix;

uniform mat4 u_view_projection;
uniform bool u_has_colors;
uniform vec3 u_base_color;

out vec3 v_lit;
out vec2 v_uv;
#ifdef NORMAL_MAPPED
in vec4 in_tangent;         // +u in mesh space, w the sign of +v (shaders/lighting.glsl)
#endif
#ifdef OUTPUT_CHANNELS
in float in_object_id;
out vec3 v_position;
out vec3 v_normal;          // the normal each vertex was lit with
flat out float v_object_id;
#endif

void main() {
    vec4 world = in_model * vec4(in_position, 1.0);
#if defined(HAS_COLORS)  // the frame's features, compiled in (shaders/lighting.glsl)
    vec3 color = in_color;
#elif defined(NO_COLORS)
    vec3 color = u_base_color;
#else
    vec3 color = u_has_colors ? in_color : u_base_color;
#endif
    surface_maps_at(in_uv);  // ks and n at the vertex, where the material has such maps (section 14)
#ifdef NORMAL_MAPPED  // the normal bent by the material's normal map at the vertex's uv
    float handedness = determinant(in_normal_matrix) < 0.0 ? -1.0 : 1.0;
    vec4 tangent = vec4(mat3(in_model) * in_tangent.xyz, in_tangent.w * handedness);
    v_lit = phong_lighting(world.xyz, mapped_normal_at(normalize(in_normal_matrix * in_normal), tangent, in_uv), color);
#else
    v_lit = phong_lighting(world.xyz, normalize(in_normal_matrix * in_normal), color);
#endif
    v_uv = in_uv;
#ifdef OUTPUT_CHANNELS
    v_position = world.xyz;
    v_normal = lit_normal;
    v_object_id = in_object_id;
#endif
    gl_Position = u_view_projection * world;
}
