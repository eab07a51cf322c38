#version 330 core
// Gouraud shading: the colour lit at the vertices, interpolated, times the texel
// (OpenGL's classic modulate, docs/conventions.md section 10).
#include "lighting.glsl"

in vec3 v_lit;
in vec2 v_uv;
#ifdef OUTPUT_CHANNELS
in vec3 v_position;
in vec3 v_normal;
flat in float v_object_id;
#endif

layout(location = 0) out vec4 f_color;

void main() {
    f_color = vec4(v_lit * surface_texel(v_uv), 1.0);
    f_color = surface_output(f_color.rgb, v_uv);  // the emission added (section 14)
#ifdef OUTPUT_CHANNELS
    write_channels(v_position, v_normal, v_object_id);
#endif
}
