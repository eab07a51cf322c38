#version 330 core
// Phong shading: pass world position, normal and colour on; lighting runs per fragment.

in vec3 in_position;
in vec3 in_normal;
in vec3 in_color;
in vec2 in_uv;
in mat4 in_model;          // per instance: mesh space -> world relative to the eye
in mat3 in_normal_matrix;  // per instance: (M^-1)^T

uniform mat4 u_view_projection;
uniform bool u_has_colors;   // false: the mesh has no vertex colours, use u_base_color
uniform vec3 u_base_color;

out vec3 v_position;
out vec3 v_normal;
out vec3 v_color;
out vec2 v_uv;
#ifdef NORMAL_MAPPED
in vec4 in_tangent;        // +u in mesh space, w the sign of +v (shaders/lighting.glsl)
out vec4 v_tangent;        // in the world, w turned under a mirror
#endif
#ifdef OUTPUT_CHANNELS
in float in_object_id;     // per instance: the object's index in the scene
flat out float v_object_id;
#endif

void main() {
    vec4 world = in_model * vec4(in_position, 1.0);
    v_position = world.xyz;
    v_normal = normalize(in_normal_matrix * in_normal);
#if defined(HAS_COLORS)  // the frame's features, compiled in (shaders/lighting.glsl)
    v_color = in_color;
#elif defined(NO_COLORS)
    v_color = u_base_color;
#else
    v_color = u_has_colors ? in_color : u_base_color;
#endif
    v_uv = in_uv;
#ifdef NORMAL_MAPPED
    float handedness = determinant(in_normal_matrix) < 0.0 ? -1.0 : 1.0;
    v_tangent = vec4(mat3(in_model) * in_tangent.xyz, in_tangent.w * handedness);
#endif
#ifdef OUTPUT_CHANNELS
    v_object_id = in_object_id;
#endif
    gl_Position = u_view_projection * world;
}
