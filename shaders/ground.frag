#version 330 core
// Lit ground: anti-aliased 1 m grid lines (0.25 m minor lines nearby) and distance fog.
// Shadows are received in a second pass over the shadow region only (ground_shadow.frag), so the
// full-screen ground does no shadow-map lookups (they dominate the frame time on llvmpipe).
// The ground covers most of the screen, so the colours come in display space (lit albedo, lit line
// colour and fog already gamma-encoded on the CPU) and the lines and fog mix there: no per-pixel sqrt,
// one reciprocal instead of four divisions (about half the fragment cost on llvmpipe). FOG: the ground
// beyond the near square around the eye (renderer.NEAR_GROUND); the near square, most of the screen, skips it.
uniform vec3 u_base;        // display colour of the lit ground
uniform vec3 u_line;        // display colour of a lit major grid line
uniform vec3 u_fog_color;   // display colour of the fog (the sky)
uniform vec3 u_eye;
uniform float u_inv_fog2;   // 1 / fog distance^2: fog = (distance / fog distance)^2, no sqrt
in vec3 v_world;
out vec4 f_color;

void main() {
    vec2 p = v_world.xz;
    vec2 inv = 1.0 / max(fwidth(p), vec2(1e-5));  // pixels per metre along x and z
    // per axis: distance to the nearest line in pixels, faded out before lines get dense enough to alias (moire)
    vec2 major2 = clamp(1.4 - abs(fract(p - 0.5) - 0.5) * inv, 0.0, 1.0) * clamp(0.2 * inv - 1.0, 0.0, 1.0);
    vec2 minor2 = clamp(1.0 - abs(fract(p * 4.0 - 0.5) - 0.5) * (0.25 * inv), 0.0, 1.0) * clamp(0.03125 * inv - 1.0, 0.0, 1.0);
    float a = max(max(major2.x, major2.y), 0.4 * max(minor2.x, minor2.y));
    vec3 c = mix(u_base, u_line, a);
#ifdef FOG
    vec3 e = v_world - u_eye;
    c = mix(c, u_fog_color, min(dot(e, e) * u_inv_fog2, 1.0));
#endif
    f_color = vec4(c, 1.0);
}
