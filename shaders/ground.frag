#version 330 core
// Lit ground: anti-aliased 1 m grid lines (0.25 m minor lines nearby) and distance fog.
// Shadows are received in a second pass over the shadow region only (ground_shadow.frag), so the
// full-screen ground does no shadow-map lookups (they dominate the frame time on llvmpipe).
uniform vec3 u_lit;         // linear radiance of a fully lit upward surface per unit albedo
uniform vec3 u_albedo;
uniform vec3 u_line_color;
uniform vec3 u_fog_color;
in vec3 v_world;
in float v_fog;
out vec4 f_color;

void main() {
    vec2 p = v_world.xz;
    vec2 d = max(fwidth(p), vec2(1e-5));
    // per axis: distance to the nearest line in pixels, faded out before lines get dense enough to alias (moire)
    vec2 g1 = abs(fract(p - 0.5) - 0.5) / d;
    vec2 major2 = clamp(1.4 - g1, 0.0, 1.0) * clamp(1.0 / (5.0 * d) - 1.0, 0.0, 1.0);
    vec2 g2 = abs(fract(p * 4.0 - 0.5) - 0.5) / (4.0 * d);
    vec2 minor2 = clamp(1.0 - g2, 0.0, 1.0) * clamp(0.25 / (8.0 * d) - 1.0, 0.0, 1.0);
    float major = max(major2.x, major2.y);
    float minor = max(minor2.x, minor2.y);
    vec3 albedo = mix(u_albedo, u_line_color, max(major, 0.4 * minor));
    vec3 c = mix(albedo * u_lit, u_fog_color, v_fog);
    f_color = vec4(sqrt(clamp(c, 0.0, 1.0)), 1.0);
}
