// The Phong reflection model, per colour channel (docs/conventions.md sections 1, 9, 10; the
// seed report's formula with its defects fixed). Its NumPy twin is glphong/lighting.py; the
// tests hold the two together.
//
//   I = clamp(c * (ka*Ia + sum_i Ii * (kd*max(N.Li, 0) + ks*S_i)), 0, 1)
//   S_i = (N.Li > 0) ? max(Ri.V, 0)^n : 0,   Ri = 2 (N.Li) N - Li
//
// Coordinates: every position and direction here is in world axes with the origin at the eye
// (camera-relative, so that float32 keeps its precision at any distance from the world's
// origin): u_eye is (0, 0, 0) for the built-in renderer's frames.
//
// What a shading mode (a NAME.vert + NAME.frag of your own) may use:
//   vertex attributes  in_position (vec3, the mesh's own space, relative to its box centre),
//                      in_normal (vec3, unit, mesh space), in_tangent (vec4, unit +u in
//                      mesh space and the sign of +v, where NORMAL_MAPPED), in_color (vec3, vertex colours when
//                      u_has_colors), in_uv (vec2, texture coordinates, 0 where the mesh has none);
//   per instance       in_model (mat4: mesh space -> world relative to the eye) and
//                      in_normal_matrix (mat3: its (M^-1)^T, for normals). A vertex stage that
//                      declares in_model is drawn instanced (one draw for every placement of a
//                      mesh with one material); one that does not is drawn once per object with
//                      u_mvp, that object's mesh-space -> clip matrix;
//   uniforms           u_view_projection (mat4: world relative to the eye -> clip, flipped in
//                      y so that GL's first row is the picture's top: gl_FragCoord.y and
//                      dFdy run down the picture; u_mvp likewise),
//                      u_mvp, u_eye, u_view_dir (unit, target -> eye), u_orthographic,
//                      u_has_colors, u_base_color, the material (u_ka, u_kd, u_ks,
//                      u_shininess, u_two_sided), the texture (u_has_texture, u_texture,
//                      u_uv_transform), the emission (u_emissive, u_emissive_texture,
//                      u_emissive_uv_transform), the specular and shininess maps
//                      (u_specular_texture, u_shininess_texture, each with its
//                      _uv_transform), the lights (below), u_ambient;
//   functions          phong_lighting(point, normal, color): the formula at a point;
//                      surface_texel(uv): texel(uv), or 1 where the material has no texture;
//                      surface_output(lit, uv), in a fragment stage: the colour to write,
//                      the emission added and the material's alpha mode applied;
//                      fragment_surface(point, uv), called in a fragment stage before
//                      phong_lighting: the texel, the specular and shininess maps and the
//                      triangle's plane for this fragment (section 10: c = texel(uv) * base;
//                      section 14; section 9: two-sided facing);
//                      surface_maps_at(uv), called in a vertex stage before phong_lighting:
//                      the specular and shininess maps at the vertex (section 14);
//                      write_channels(point, normal, object_id) after it, where OUTPUT_CHANNELS
//                      is defined (a frame asked for depth, normals or ids; its value is
//                      how many words the frame reads, 1, 2 or 4): lit_normal is the
//                      normal phong_lighting used, in_object_id (per instance) the id.
//
// Two-sided materials (u_two_sided): the normal is flipped towards the eye where the eye is
// behind the triangle's plane, the plane's side being the one the normal points to. In a
// fragment stage the plane is the triangle's own (from the derivatives of the position, set by
// fragment_surface), so a visible front face near a silhouette is never flipped. Per vertex
// (Gouraud, where no fragment decides) the plane is taken perpendicular to the vertex normal:
// the normal is flipped where it faces away from the eye.
//
// Lights: u_light_pos[i] is a vec4: (position, 1) for a point or spot light, (direction
// towards the light, 0) for a directional one; u_light_attenuation[i] is (c, l, q), the
// intensity at distance d being Ii / (c + l d + q d^2) ((1, 0, 0) for directional lights).
// Spot lights (section 13) follow the point lights, NUM_SPOT_LIGHTS of them: spot k (light
// NUM_POINT_LIGHTS + k) has u_spot_axis[k] = (unit direction the light travels, cos outer)
// and u_spot_scale[k] = 1 / (cos inner - cos outer).
//
// NUM_LIGHTS is defined by the loader for each program (and FRAGMENT_STAGE in fragment stages),
// so the loop has a constant bound; NUM_POINT_LIGHTS and NUM_SPOT_LIGHTS too where the
// renderer packs the point lights first, the spot lights next and the directional ones after
// them, so each kind runs only its own arithmetic. A program compiled for no particular frame
// (no NUM_POINT_LIGHTS) knows point and directional lights only.
// The material's values (the Phong exponent too) are uniforms: programs are variants by
// feature, never by value.

#ifndef NUM_LIGHTS
#define NUM_LIGHTS 1
#endif
#define LIGHT_SLOTS (NUM_LIGHTS > 0 ? NUM_LIGHTS : 1)

uniform vec3 u_eye;                            // camera position (0 in camera-relative frames)
uniform vec3 u_view_dir;                       // unit vector from the target towards the eye
uniform bool u_orthographic;                   // V = u_view_dir everywhere (a viewer at infinity)
uniform vec4 u_light_pos[LIGHT_SLOTS];         // (position, 1) or (direction to the light, 0)
uniform vec3 u_light_intensity[LIGHT_SLOTS];   // RGB
uniform vec3 u_light_attenuation[LIGHT_SLOTS]; // (c, l, q)
uniform vec3 u_ambient;                        // Ia, RGB
#ifdef NUM_SPOT_LIGHTS
#if NUM_SPOT_LIGHTS > 0
#define HAS_SPOT_LIGHTS
#endif
#endif
#ifdef LIGHT_RANGE
uniform float u_light_range[LIGHT_SLOTS];      // 1 / range of a point or spot light, 0: none
#endif
#ifdef HAS_SPOT_LIGHTS
uniform vec4 u_spot_axis[NUM_SPOT_LIGHTS];     // (unit direction the light travels, cos outer)
uniform float u_spot_scale[NUM_SPOT_LIGHTS];   // 1 / (cos inner - cos outer)
#define FIRST_DIRECTIONAL (NUM_POINT_LIGHTS + NUM_SPOT_LIGHTS)
#elif defined(NUM_POINT_LIGHTS)
#define FIRST_DIRECTIONAL NUM_POINT_LIGHTS
#endif
uniform float u_ka;
uniform float u_kd;
uniform float u_ks;
uniform float u_shininess;
uniform bool u_two_sided;
uniform bool u_has_texture;
uniform sampler2D u_texture;                   // trilinear over its mip levels (or bilinear), the wrap modes
uniform mat3x2 u_uv_transform;                 // uv -> the texture's uv (its uv_transform; halved
                                               // on an axis stored mirrored)
uniform vec3 u_emissive;                       // the material's emission, RGB (section 14)
uniform sampler2D u_emissive_texture;          // times this where EMISSIVE_TEXTURED
uniform mat3x2 u_emissive_uv_transform;        // as u_uv_transform, for the emissive texture
uniform float u_opacity;                       // the material's alpha, times the texture's
uniform float u_alpha_cutoff;                  // ALPHA_MASK: fragments below it are discarded
uniform sampler2D u_normal_texture;            // NORMAL_MAPPED: the tangent-space normal map
uniform float u_normal_scale;                  // its x and y scale
uniform mat3x2 u_normal_uv_transform;          // as u_uv_transform, for the normal map
uniform sampler2D u_specular_texture;          // SPECULAR_MAPPED: ks times the mean of its RGB
uniform mat3x2 u_specular_uv_transform;        // as u_uv_transform, for the specular map
uniform sampler2D u_shininess_texture;         // SHININESS_MAPPED: n times the mean of its RGB
uniform mat3x2 u_shininess_uv_transform;       // as u_uv_transform, for the shininess map

// What the renderer knows when it compiles a program for a frame is compiled in, so that the
// common case costs no branch: TEXTURED or UNTEXTURED (the material has a texture and the mesh
// uv, or not), HAS_COLORS or NO_COLORS (the mesh has vertex colours, or not; read in the vertex
// stages), ONE_SIDED / TWO_SIDED (the material), PERSPECTIVE (the camera), NO_ATTENUATION (no
// point light attenuates), LIGHT_RANGE (a point or spot light has a range: u_light_range),
// NUM_POINT_LIGHTS. Without them (a program compiled for no
// particular frame) the uniforms u_has_texture, u_has_colors, u_two_sided and u_orthographic,
// the attenuations and each light's w decide at run time. The emission (NO_EMISSION, EMISSIVE,
// EMISSIVE_TEXTURED) and the alpha mode (ALPHA_OPAQUE, ALPHA_MASK, ALPHA_BLEND) are compiled in
// per group too, and NORMAL_MAPPED (the material has a normal map and the mesh uv: the
// vertex stages read in_tangent), SPECULAR_MAPPED and SHININESS_MAPPED (a specular or a
// shininess map and the mesh uv: ks and n vary over the surface, set by surface_maps).
#if defined(TWO_SIDED)
#define TWO_SIDED_FACING true
#elif defined(ONE_SIDED)
#define TWO_SIDED_FACING false
#else
#define TWO_SIDED_FACING u_two_sided
#endif

// Per-fragment surface state: set by fragment_surface, read by phong_lighting.
vec3 surface_color_factor = vec3(1.0);
// Specular and shininess maps (section 14): the factors of ks and n at the point lit, set by
// surface_maps (1: the map not sampled, the material's own values). Without the defines the
// material's uniforms are used as they are, so an unmapped program does no more work.
#ifdef SPECULAR_MAPPED
float surface_ks_factor = 1.0;
#define MATERIAL_KS (u_ks * surface_ks_factor)
#else
#define MATERIAL_KS u_ks
#endif
#ifdef SHININESS_MAPPED
float surface_shininess_factor = 1.0;
#define MATERIAL_SHININESS (u_shininess * surface_shininess_factor)
#else
#define MATERIAL_SHININESS u_shininess
#endif
vec3 surface_plane = vec3(0.0);  // 0: decide two-sided facing with the normal itself
// The unit normal phong_lighting lit with last (renormalised, turned towards the eye for a
// two-sided material): what the normal channel shows.
vec3 lit_normal = vec3(0.0, 0.0, 1.0);

vec3 surface_texel(vec2 uv) {
#if defined(TEXTURED)
    return texture(u_texture, u_uv_transform * vec3(uv, 1.0)).rgb;
#elif defined(UNTEXTURED)
    return vec3(1.0);
#else
    return u_has_texture ? texture(u_texture, u_uv_transform * vec3(uv, 1.0)).rgb : vec3(1.0);
#endif
}

// Emission (docs/conventions.md section 14): EMISSIVE_TEXTURED (u_emissive times the emissive
// texture), EMISSIVE (u_emissive) or NO_EMISSION, compiled in per group; without them, u_emissive.
vec3 surface_emission(vec2 uv) {
#if defined(EMISSIVE_TEXTURED)
    return u_emissive * texture(u_emissive_texture, u_emissive_uv_transform * vec3(uv, 1.0)).rgb;
#elif defined(NO_EMISSION)
    return vec3(0.0);
#else
    return u_emissive;
#endif
}

// The surface's alpha (section 14): u_opacity times the texture's alpha (1 without one).
float surface_alpha(vec2 uv) {
#if defined(TEXTURED)
    return u_opacity * texture(u_texture, u_uv_transform * vec3(uv, 1.0)).a;
#elif defined(UNTEXTURED)
    return u_opacity;
#else
    return u_has_texture ? u_opacity * texture(u_texture, u_uv_transform * vec3(uv, 1.0)).a : u_opacity;
#endif
}

// Normal maps (section 14): the tangent-space normal n_t = 2 texel - 1, x and y times
// u_normal_scale, in the frame of the unit normal and the tangent (xyz along +u, made
// perpendicular to the normal; w the sign of +v against cross(N, T)):
// N' = normalize(T n_t.x + B n_t.y + N n_t.z), B = w cross(N, T).
// bent_direction is N' before the last normalisation (phong_lighting normalises what it is
// given); normal_in_frame is N'.
vec3 bent_direction(vec3 texel, vec3 normal, vec4 tangent) {
    vec3 n_t = texel * 2.0 - 1.0;
    vec3 n = normalize(normal);
    vec3 t = tangent.xyz - n * dot(n, tangent.xyz);
    float len2 = dot(t, t);
    if (len2 == 0.0) return n;
    // t and cross(n, t) are perpendicular and both |t| long: one 1 / |t| makes T and B unit.
    float sy = tangent.w < 0.0 ? -u_normal_scale : u_normal_scale;  // w interpolated across a seam: its sign
    return (t * (n_t.x * u_normal_scale) + cross(n, t) * (n_t.y * sy)) * inversesqrt(len2) + n * n_t.z;
}

vec3 normal_in_frame(vec3 texel, vec3 normal, vec4 tangent) {
    return normalize(bent_direction(texel, normal, tangent));
}

// The mapped normal at a vertex or a face (Gouraud, flat): the map's level 0 at uv.
vec3 mapped_normal_at(vec3 normal, vec4 tangent, vec2 uv) {
    return normal_in_frame(textureLod(u_normal_texture, u_normal_uv_transform * vec3(uv, 1.0), 0.0).rgb, normal, tangent);
}

// A specular or shininess map's value: the mean of the texel's R, G and B.
float map_mean(vec3 texel) {
    return (texel.r + texel.g + texel.b) * (1.0 / 3.0);
}

// The specular and shininess maps at a vertex (Gouraud, before phong_lighting): their level 0 at
// its uv, as mapped_normal_at reads the normal map.
void surface_maps_at(vec2 uv) {
#ifdef SPECULAR_MAPPED
    surface_ks_factor = map_mean(textureLod(u_specular_texture, u_specular_uv_transform * vec3(uv, 1.0), 0.0).rgb);
#endif
#ifdef SHININESS_MAPPED
    surface_shininess_factor = map_mean(textureLod(u_shininess_texture, u_shininess_uv_transform * vec3(uv, 1.0), 0.0).rgb);
#endif
}

#ifdef FRAGMENT_STAGE  // defined by the loader in fragment stages only (dFdx is theirs)
// The mapped normal at a fragment (Phong): the map filtered like every texture; mapped_direction
// is the same before its last normalisation, for phong_lighting.
vec3 mapped_direction(vec3 normal, vec4 tangent, vec2 uv) {
    return bent_direction(texture(u_normal_texture, u_normal_uv_transform * vec3(uv, 1.0)).rgb, normal, tangent);
}

vec3 mapped_normal(vec3 normal, vec4 tangent, vec2 uv) {
    return normalize(mapped_direction(normal, tangent, uv));
}

// The specular and shininess maps at a fragment (Phong, flat): filtered like every texture.
void surface_maps(vec2 uv) {
#ifdef SPECULAR_MAPPED
    surface_ks_factor = map_mean(texture(u_specular_texture, u_specular_uv_transform * vec3(uv, 1.0)).rgb);
#endif
#ifdef SHININESS_MAPPED
    surface_shininess_factor = map_mean(texture(u_shininess_texture, u_shininess_uv_transform * vec3(uv, 1.0)).rgb);
#endif
}

void fragment_surface(vec3 point, vec2 uv) {
    surface_color_factor = surface_texel(uv);
    surface_maps(uv);
    if (TWO_SIDED_FACING) {  // a uniform condition: derivatives stay defined
        surface_plane = cross(dFdx(point), dFdy(point));
    }
}

// The colour a fragment writes: the lit colour plus the emission, clamped (section 14:
// I = clamp(c * I_lit + E, 0, 1)), with the alpha of the material's mode: ALPHA_MASK discards
// the fragment (colour, depth and channels alike) where the alpha is below the cutoff and
// writes 1, ALPHA_BLEND writes the alpha (the blend pass composites it), ALPHA_OPAQUE (and a
// program compiled for no mode) writes 1.
vec4 surface_output(vec3 lit, vec2 uv) {
    float alpha = 1.0;
#if defined(ALPHA_MASK)
    if (surface_alpha(uv) < u_alpha_cutoff) discard;
#elif defined(ALPHA_BLEND)
    alpha = surface_alpha(uv);
#endif
    return vec4(min(lit + surface_emission(uv), vec3(1.0)), alpha);
}

#ifdef OUTPUT_CHANNELS
// Channels beyond colour (docs/conventions.md section 11), defined only in programs drawing
// into a frame that has them, packed into one RGBA32UI attachment (integer stores are the
// cheapest per byte on llvmpipe) so that the clear value 0 decodes to "nothing drawn":
// word 0: the float32 bits of 1 / depth (depth along the viewing axis, world units; 0 -> inf),
// word 1: the object's index in the scene plus one (0 -> -1),
// words 2, 3: the normal lit with, x, y and z as 16-bit signed fractions (n * 32767, within
// 2e-5; 0 -> 0), x in the low half of word 2, y in its high half, z in the low half of word 3.
layout(location = 1) out uvec4 f_channels;

void write_channels(vec3 point, vec3 normal, float object_id) {
#if OUTPUT_CHANNELS >= 4
    uvec3 q = uvec3(ivec3(round(normalize(normal) * 32767.0))) & 0xFFFFu;
#else
    uvec3 q = uvec3(0u);  // words 2 and 3 not read: no normal packed
#endif
    f_channels = uvec4(floatBitsToUint(1.0 / -dot(point, u_view_dir)), uint(object_id) + 1u,
                       q.x | (q.y << 16), q.z);
}
#endif
#endif

vec3 view_vector(vec3 point) {
#ifdef PERSPECTIVE
    return normalize(u_eye - point);
#else
    return u_orthographic ? u_view_dir : normalize(u_eye - point);
#endif
}

// max(R.V, 0)^n, with 0^0 = 1 as in the formula (GLSL leaves pow(0, 0) undefined).
float phong_power(float x) {
    return MATERIAL_SHININESS == 0.0 ? 1.0 : pow(x, MATERIAL_SHININESS);
}

// kd max(N.L, 0) + ks S for the unit vector l towards a light (section 1).
float reflected(vec3 n, vec3 v, vec3 l) {
    float n_dot_l = dot(n, l);
    float specular = 0.0;
    if (n_dot_l > 0.0) {
        vec3 r = 2.0 * n_dot_l * n - l;
        specular = MATERIAL_KS * phong_power(max(dot(r, v), 0.0));
    }
    return u_kd * max(n_dot_l, 0.0) + specular;
}

#ifdef LIGHT_RANGE
// glTF's window of a light with a range (section 13): clamp(1 - (d / range)^4, 0, 1).
float range_window(int i, float d) {
    float x = d * u_light_range[i];
    x *= x;
    return clamp(1.0 - x * x, 0.0, 1.0);
}
#endif

#ifdef SHADOW_MAP_SIZE
// Shadows (docs/conventions.md section 13, glphong/shadows.py) of the first NUM_SHADOWED_SUNS
// directional lights (maps 0, 1, ...), the first NUM_SHADOWED_SPOTS spot lights (the maps
// after them) and the first NUM_SHADOWED_POINTS point lights (six maps each, after those, the
// faces of a cube in the order +x, -x, +y, -y, +z, -z): map k is the SHADOW_MAP_SIZE square at
// column k % SHADOW_ATLAS_COLUMNS, row k / SHADOW_ATLAS_COLUMNS of the depth atlas; u_shadow_matrix[k]
// takes eye-relative world points to its clip space; texel(p), a map texel's size in world
// units at p, is u_shadow_texel[k].w, times the distance along u_shadow_texel[k].xyz from
// u_shadow_origin[k].xyz for a spot's perspective map (u_shadow_origin[k].w = 1).
#define NUM_SHADOW_MAPS (NUM_SHADOWED_SUNS + NUM_SHADOWED_SPOTS + 6 * NUM_SHADOWED_POINTS)
// The atlas: SHADOW_ATLAS_COLUMNS maps a row (fewer where there are fewer), as many rows as
// they take; one over its size in texels.
const vec2 SHADOW_ATLAS_TEXEL = 1.0 / vec2(
    float(SHADOW_MAP_SIZE * (NUM_SHADOW_MAPS < SHADOW_ATLAS_COLUMNS ? NUM_SHADOW_MAPS : SHADOW_ATLAS_COLUMNS)),
    float(SHADOW_MAP_SIZE * ((NUM_SHADOW_MAPS + SHADOW_ATLAS_COLUMNS - 1) / SHADOW_ATLAS_COLUMNS)));
uniform sampler2DShadow u_shadow_atlas;
uniform mat4 u_shadow_matrix[NUM_SHADOW_MAPS];
uniform vec4 u_shadow_origin[NUM_SHADOW_MAPS];
uniform vec4 u_shadow_texel[NUM_SHADOW_MAPS];
uniform vec2 u_shadow_depth[NUM_SHADOW_MAPS];  // a perspective map's NDC depth: x + y / distance along its axis

// The point moved by the bias: texel(p) (NORMAL_OFFSET n + DEPTH_BIAS L), n turned towards l.
vec3 shadow_moved(vec3 point, vec3 n, vec3 l, float texel) {
    vec3 side = dot(n, l) < 0.0 ? -n : n;
    return point + texel * (SHADOW_NORMAL_OFFSET * side + SHADOW_DEPTH_BIAS * l);
}

// 1 where `depth` (a point's window depth seen from a map's light) is at most the depth stored
// at texel `cell` of the map whose first texel is `corner`, else 0; beyond the far plane: 0
// (what a comparison with any stored depth says). The sampler compares (u_shadow_atlas
// compares with LEQUAL) at the texel's centre: on llvmpipe a third of the cost of a texelFetch
// and a comparison.
float shadow_compare(vec2 corner, vec2 cell, float depth) {
    if (depth > 1.0) {
        return 0.0;
    }
    vec2 at = (cell + corner + 0.5) * SHADOW_ATLAS_TEXEL;
#ifdef FRAGMENT_STAGE
    return texture(u_shadow_atlas, vec3(at, depth));  // one level, nearest: no lod to speak of
#else
    return textureLod(u_shadow_atlas, vec3(at, depth), 0.0);
#endif
}

// Map k's first texel in the atlas (a constant where k is).
vec2 map_corner(int k) {
    return vec2(ivec2(k % SHADOW_ATLAS_COLUMNS, k / SHADOW_ATLAS_COLUMNS) * SHADOW_MAP_SIZE);
}

// 0 where the (moved) point lies behind map k's depth, else 1; off the map: lit.
float shadow_test(int k, vec3 moved) {
    vec4 q = u_shadow_matrix[k] * vec4(moved, 1.0);
    if (q.w <= 0.0) {
        return 1.0;
    }
    vec3 ndc = q.xyz / q.w;
    vec2 cell = floor((ndc.xy + 1.0) * (0.5 * float(SHADOW_MAP_SIZE)));
    if (any(lessThan(cell, vec2(0.0))) || any(greaterThanEqual(cell, vec2(float(SHADOW_MAP_SIZE))))) {
        return 1.0;
    }
    return shadow_compare(map_corner(k), cell, (ndc.z + 1.0) * 0.5);
}

// 1 where the point is lit by the light of map k (a sun's or a spot's), 0 where a caster's
// depth in the map lies nearer the light (l: the unit vector towards the light; n: the normal
// lit with).
float shadow_visibility(int k, vec3 point, vec3 n, vec3 l) {
    vec4 o = u_shadow_origin[k];
    vec4 t = u_shadow_texel[k];
    float texel = t.w * mix(1.0, dot(point - o.xyz, t.xyz), o.w);
    return shadow_test(k, shadow_moved(point, n, l, texel));
}

// The same for a point light at `origin` whose cube's faces are maps first .. first + 5: the
// face is the largest component's axis of the moved point's offset d (x before y before z),
// the texel the nearest one to where d crosses it (its edge texel off the face). Each face
// is a 90-degree view along its axis, so its projection is written out: across the face,
// (x, y) / m with m = |d| along the axis and (x, y) the components glphong.shadows.CUBE_FACES'
// views give (their right and up axes: +x (z, y), -x (-z, y), +y (-x, -z), -y (-x, z),
// +z (-x, y), -z (x, y)); the depth, u_shadow_depth[k].x + u_shadow_depth[k].y / m in NDC
// (the face's perspective along its axis). Every index is a constant once the light loop is
// unrolled: no per-fragment choice of a matrix.
float cube_visibility(int first, vec3 point, vec3 n, vec3 l, vec3 origin) {
    vec3 a = abs(point - origin);
    vec3 moved = shadow_moved(point, n, l, (2.0 / float(SHADOW_MAP_SIZE)) * max(a.x, max(a.y, a.z)));
    vec3 d = moved - origin;
    a = abs(d);
    float m;
    vec2 across, depth, corner;  // the face's: constants in each branch once the loop is unrolled
    if (a.x >= a.y && a.x >= a.z) {
        m = a.x;
        if (d.x > 0.0) {
            corner = map_corner(first + 0); across = vec2(d.z, d.y); depth = u_shadow_depth[first];
        } else {
            corner = map_corner(first + 1); across = vec2(-d.z, d.y); depth = u_shadow_depth[first + 1];
        }
    } else if (a.y >= a.z) {
        m = a.y;
        if (d.y > 0.0) {
            corner = map_corner(first + 2); across = vec2(-d.x, -d.z); depth = u_shadow_depth[first + 2];
        } else {
            corner = map_corner(first + 3); across = vec2(-d.x, d.z); depth = u_shadow_depth[first + 3];
        }
    } else {
        m = a.z;
        if (d.z > 0.0) {
            corner = map_corner(first + 4); across = vec2(-d.x, d.y); depth = u_shadow_depth[first + 4];
        } else {
            corner = map_corner(first + 5); across = vec2(d.x, d.y); depth = u_shadow_depth[first + 5];
        }
    }
    vec2 cell = clamp(floor((across / m + 1.0) * (0.5 * float(SHADOW_MAP_SIZE))), vec2(0.0),
                      vec2(float(SHADOW_MAP_SIZE - 1)));
    return shadow_compare(corner, cell, (depth.x + depth.y / m + 1.0) * 0.5);
}
#endif

#ifdef HAS_SPOT_LIGHTS
// Light i, a spot light: a point light's terms scaled by the cone's
// s = clamp((cos t - cos outer) / (cos inner - cos outer), 0, 1)^2, cos t = dot(axis, -L)
// (docs/conventions.md section 13, glTF KHR_lights_punctual's falloff).
vec3 spot_light(int i, vec3 n, vec3 v, vec3 point) {
    vec3 to_light = u_light_pos[i].xyz - point;
    float d = length(to_light);
    vec3 l = to_light / d;
    vec4 axis = u_spot_axis[i - NUM_POINT_LIGHTS];
    float s = clamp((dot(axis.xyz, -l) - axis.w) * u_spot_scale[i - NUM_POINT_LIGHTS], 0.0, 1.0);
    float term = reflected(n, v, l) * (s * s);
#ifdef LIGHT_RANGE
    term *= range_window(i, d);
#endif
#ifndef NO_ATTENUATION
    vec3 att = u_light_attenuation[i];
    term /= att.x + (att.y + att.z * d) * d;
#endif
    return term * u_light_intensity[i];
}
#endif

vec3 phong_lighting(vec3 point, vec3 normal, vec3 color) {
    vec3 n = normalize(normal);
    vec3 v = view_vector(point);
    if (TWO_SIDED_FACING) {
        vec3 plane = dot(surface_plane, surface_plane) > 0.0 ? surface_plane : n;
        if (dot(plane, n) * dot(plane, v) < 0.0) n = -n;
    }
    lit_normal = n;
    vec3 total = u_ka * u_ambient;
#ifdef NUM_POINT_LIGHTS
    // Point lights first (u_light_pos[i].xyz a position), then directional ones (a unit
    // vector towards the light).
    for (int i = 0; i < NUM_POINT_LIGHTS; ++i) {
        vec3 to_light = u_light_pos[i].xyz - point;
        float d = length(to_light);
        float term = reflected(n, v, to_light / d);
#ifdef SHADOW_MAP_SIZE
        // A constant after the loop is unrolled; a point the light does not reach (term 0:
        // facing away) needs no look-up.
        if (i < NUM_SHADOWED_POINTS && term > 0.0) {
            int first = NUM_SHADOWED_SUNS + NUM_SHADOWED_SPOTS + 6 * i;
            term *= cube_visibility(first, point, n, to_light / d, u_light_pos[i].xyz);
        }
#endif
#ifdef LIGHT_RANGE
        term *= range_window(i, d);
#endif
#ifdef NO_ATTENUATION
        total += term * u_light_intensity[i];
#else
        vec3 att = u_light_attenuation[i];
        total += term / (att.x + (att.y + att.z * d) * d) * u_light_intensity[i];
#endif
    }
#ifdef HAS_SPOT_LIGHTS
#ifdef SHADOW_MAP_SIZE
    for (int i = NUM_POINT_LIGHTS; i < NUM_POINT_LIGHTS + NUM_SHADOWED_SPOTS; ++i) {
        vec3 lit = spot_light(i, n, v, point);
        if (lit != vec3(0.0)) {  // outside the cone or facing away: no look-up
            vec3 l = normalize(u_light_pos[i].xyz - point);
            total += lit * shadow_visibility(NUM_SHADOWED_SUNS + i - NUM_POINT_LIGHTS, point, n, l);
        }
    }
    for (int i = NUM_POINT_LIGHTS + NUM_SHADOWED_SPOTS; i < FIRST_DIRECTIONAL; ++i) {
#else
    for (int i = NUM_POINT_LIGHTS; i < FIRST_DIRECTIONAL; ++i) {
#endif
        total += spot_light(i, n, v, point);
    }
#endif
#ifdef SHADOW_MAP_SIZE
    for (int i = FIRST_DIRECTIONAL; i < FIRST_DIRECTIONAL + NUM_SHADOWED_SUNS; ++i) {
        vec3 l = u_light_pos[i].xyz;
        float term = reflected(n, v, l);
        if (term > 0.0) {  // facing away: no look-up
            total += term * shadow_visibility(i - FIRST_DIRECTIONAL, point, n, l) * u_light_intensity[i];
        }
    }
    for (int i = FIRST_DIRECTIONAL + NUM_SHADOWED_SUNS; i < NUM_LIGHTS; ++i) {
#else
    for (int i = FIRST_DIRECTIONAL; i < NUM_LIGHTS; ++i) {
#endif
        total += reflected(n, v, u_light_pos[i].xyz) * u_light_intensity[i];
    }
#else
    for (int i = 0; i < NUM_LIGHTS; ++i) {
        vec4 light = u_light_pos[i];
        vec3 to_light = light.xyz - light.w * point;
        float d = length(to_light);
        vec3 att = u_light_attenuation[i];
        total += reflected(n, v, to_light / d) / (att.x + (att.y + att.z * d) * d) * u_light_intensity[i];
    }
#endif
    return clamp(surface_color_factor * color * total, 0.0, 1.0);
}
