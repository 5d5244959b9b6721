#version 330 core
// Lit fighter: diffuse with shadows, hemisphere ambient, soft specular, rim light.
#include "lighting.glsl"
uniform vec3 u_color;
uniform vec3 u_eye;
in vec3 v_world;
in vec3 v_normal;
in vec3 v_shadow;
out vec4 f_color;

void main() {
    vec3 n = normalize(v_normal);
    vec3 v = normalize(u_eye - v_world);
    float ndl = max(dot(n, u_light_dir), 0.0);
    float sh = shadow_lookup(v_shadow);
    vec3 h = normalize(u_light_dir + v);
    float nh = max(dot(n, h), 0.0);
    float nh2 = nh * nh, nh4 = nh2 * nh2, nh8 = nh4 * nh4;
    float spec = nh8 * nh8 * nh8 * 0.22 * sh * step(0.0, ndl);   // (n.h)^24
    float f = 1.0 - max(dot(n, v), 0.0);
    float rim = f * f * f * 0.25;
    vec3 c = u_color * (hemisphere(n) + u_light_color * ndl * sh) + u_light_color * spec + rim * u_sky_color;
    f_color = vec4(to_display(c), 1.0);
}
