#version 330 core
// Phong shading: the interpolated normal is renormalised and lit at the fragment's own
// world position; the colour is texel(uv) * the interpolated base colour.
#include "lighting.glsl"

in vec3 v_position;
in vec3 v_normal;
in vec3 v_color;
in vec2 v_uv;
#ifdef NORMAL_MAPPED
in vec4 v_tangent;
#endif
#ifdef OUTPUT_CHANNELS
flat in float v_object_id;
#endif

layout(location = 0) out vec4 f_color;

void main() {
    fragment_surface(v_position, v_uv);
#ifdef NORMAL_MAPPED  // the normal bent by the material's normal map (section 14), normalised by phong_lighting
    f_color = vec4(phong_lighting(v_position, mapped_direction(v_normal, v_tangent, v_uv), v_color), 1.0);
#else
    f_color = vec4(phong_lighting(v_position, v_normal, v_color), 1.0);
#endif
    f_color = surface_output(f_color.rgb, v_uv);  // the emission added (section 14)
#ifdef OUTPUT_CHANNELS
    write_channels(v_position, lit_normal, v_object_id);
#endif
}
