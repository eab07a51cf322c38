#version 330 core
// Flat shading: the face normal, lit at the fragment's own world position and texel.
#include "lighting.glsl"

in vec3 v_position;
in vec3 v_color;
in vec2 v_uv;
flat in vec3 v_normal;
#ifdef OUTPUT_CHANNELS
flat in float v_object_id;
#endif

layout(location = 0) out vec4 f_color;

void main() {
    fragment_surface(v_position, v_uv);
    f_color = vec4(phong_lighting(v_position, v_normal, v_color), 1.0);
    f_color = surface_output(f_color.rgb, v_uv);  // the emission added (section 14)
#ifdef OUTPUT_CHANNELS
    write_channels(v_position, lit_normal, v_object_id);
#endif
}
