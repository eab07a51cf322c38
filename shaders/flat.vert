#version 330 core
// Flat shading: positions, colours and uv go on to the geometry stage, which adds the face
// normal (or, NO_GEOMETRY_STAGE, to the fragment stage, which finds it).

in vec3 in_position;
in vec3 in_color;
in vec2 in_uv;
in mat4 in_model;
in mat3 in_normal_matrix;

uniform mat4 u_view_projection;
uniform bool u_has_colors;
uniform vec3 u_base_color;

#ifdef NO_GEOMETRY_STAGE  // straight to the fragment stage, which finds the face normal itself
#define g_position v_position
#define g_color v_color
#define g_uv v_uv
#define g_handedness v_handedness
#define g_object_id v_object_id
#define PER_FACE flat
#else
#define PER_FACE
#endif
out vec3 g_position;
out vec3 g_color;
out vec2 g_uv;
PER_FACE out float g_handedness;  // -1 under a mirror: the world winding is reversed
#ifdef OUTPUT_CHANNELS
in float in_object_id;
PER_FACE out float g_object_id;
#endif

void main() {
    vec4 world = in_model * vec4(in_position, 1.0);
    g_position = world.xyz;
#if defined(HAS_COLORS)  // the frame's features, compiled in (shaders/lighting.glsl)
    g_color = in_color;
#elif defined(NO_COLORS)
    g_color = u_base_color;
#else
    g_color = u_has_colors ? in_color : u_base_color;
#endif
    g_uv = in_uv;
    g_handedness = determinant(in_normal_matrix) < 0.0 ? -1.0 : 1.0;
#ifdef OUTPUT_CHANNELS
    g_object_id = in_object_id;
#endif
    gl_Position = u_view_projection * world;
}
