#version 330 core
// Flat shading: the face normal, lit at the fragment's own world position and texel.
#include "lighting.glsl"

in vec3 v_position;
in vec3 v_color;
in vec2 v_uv;
#ifdef NO_GEOMETRY_STAGE
flat in float v_handedness;  // -1 under a mirror
#else
flat in vec3 v_normal;  // from the geometry stage (shaders/flat.geom)
#endif
#ifdef OUTPUT_CHANNELS
flat in float v_object_id;
#endif

layout(location = 0) out vec4 f_color;

void main() {
    fragment_surface(v_position, v_uv);
#ifdef NO_GEOMETRY_STAGE
    // The face normal from the derivatives of the position across the picture: it points away
    // from the eye (x right, y down the picture), so the triangle's own winding normal
    // (v1 - v0) x (v2 - v0) is it where the triangle winds clockwise on the picture (GL's
    // front face: the clip space is flipped) and its opposite elsewhere; reversed under a
    // mirror, as flat.geom reverses it.
    vec3 across = cross(dFdx(v_position), dFdy(v_position));
    vec3 v_normal = (gl_FrontFacing ? across : -across) * v_handedness;
#endif
    f_color = vec4(phong_lighting(v_position, v_normal, v_color), 1.0);
    f_color = surface_output(f_color.rgb, v_uv);  // the emission added (section 14)
#ifdef OUTPUT_CHANNELS
    write_channels(v_position, lit_normal, v_object_id);
#endif
}
