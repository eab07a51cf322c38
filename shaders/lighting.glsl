// The Phong reflection model, per colour channel (CONVENTIONS 1; the seed report's formula with
// its defects fixed). Its NumPy twin is glphong/lighting.py; the tests hold the two together.
//
//   I = clamp(c * (ka*Ia + sum_i Ii * (kd*max(N.Li, 0) + ks*S_i)), 0, 1)
//   S_i = (N.Li > 0) ? max(Ri.V, 0)^n : 0,   Ri = 2 (N.Li) N - Li
//
// NUM_LIGHTS is defined by the loader for each program, so the loop has a constant bound.
// SHININESS is defined too where the exponent is a whole number in [0, 255] (the course's
// n = 1, say): the power is then a few multiplications instead of pow's log2 and exp2.

#ifndef NUM_LIGHTS
#define NUM_LIGHTS 1
#endif
#define LIGHT_SLOTS (NUM_LIGHTS > 0 ? NUM_LIGHTS : 1)

uniform vec3 u_eye;                          // camera position, world
uniform vec3 u_light_pos[LIGHT_SLOTS];       // world
uniform vec3 u_light_intensity[LIGHT_SLOTS]; // RGB
uniform vec3 u_ambient;                      // Ia, RGB
uniform float u_ka;
uniform float u_kd;
uniform float u_ks;
uniform float u_shininess;

// max(R.V, 0)^n, with 0^0 = 1 as in the formula (GLSL leaves pow(0, 0) undefined).
float phong_power(float x) {
#ifdef SHININESS
    float result = 1.0;
    float base = x;
    for (int bit = 0; bit < 8; ++bit) {  // constant bounds: unrolled, the ifs folded away
        if (((SHININESS >> bit) & 1) != 0) result *= base;
        base *= base;
    }
    return result;
#else
    return u_shininess == 0.0 ? 1.0 : pow(x, u_shininess);
#endif
}

vec3 phong_lighting(vec3 point, vec3 normal, vec3 color) {
    vec3 n = normalize(normal);
    vec3 v = normalize(u_eye - point);
    vec3 total = u_ka * u_ambient;
    for (int i = 0; i < NUM_LIGHTS; ++i) {
        vec3 l = normalize(u_light_pos[i] - point);
        float n_dot_l = dot(n, l);
        float diffuse = u_kd * max(n_dot_l, 0.0);
        float specular = 0.0;
        if (n_dot_l > 0.0) {
            vec3 r = 2.0 * n_dot_l * n - l;
            specular = u_ks * phong_power(max(dot(r, v), 0.0));
        }
        total += (diffuse + specular) * u_light_intensity[i];
    }
    return clamp(color * total, 0.0, 1.0);
}
