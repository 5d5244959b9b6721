// Directional light, hemisphere ambient, shadow map with PCF, display gamma.
// SHADOW_TAPS: 1 = one bilinear compare tap (2x2 PCF, cheap on software GL), 4 = four taps (3x3-texel footprint).
#ifndef SHADOW_TAPS
#define SHADOW_TAPS 4
#endif
uniform vec3 u_light_dir;        // unit vector towards the light
uniform vec3 u_light_color;      // linear, times intensity
uniform vec3 u_sky_color;        // hemisphere ambient from above (linear)
uniform vec3 u_ground_color;     // hemisphere ambient from below (linear)
uniform mat4 u_light_view_proj;
uniform sampler2DShadow u_shadow_map;
uniform float u_shadow_texel;    // 1 / shadow map size
uniform float u_shadow_strength; // 0 disables shadows

// c: shadow-map coordinates in [0, 1]^3 (xy texture, z depth); 1 = lit
float shadow_lookup(vec3 c) {
    if (c.x <= 0.0 || c.x >= 1.0 || c.y <= 0.0 || c.y >= 1.0 || c.z >= 1.0) return 1.0;
#if SHADOW_TAPS == 1
    float s = texture(u_shadow_map, c);
#else
    float t = 0.5 * u_shadow_texel;
    float s = 0.25 * (texture(u_shadow_map, vec3(c.x - t, c.y - t, c.z)) + texture(u_shadow_map, vec3(c.x + t, c.y - t, c.z))
                    + texture(u_shadow_map, vec3(c.x - t, c.y + t, c.z)) + texture(u_shadow_map, vec3(c.x + t, c.y + t, c.z)));
#endif
    return mix(1.0, s, u_shadow_strength);
}

vec3 hemisphere(vec3 normal) {
    return mix(u_ground_color, u_sky_color, 0.5 + 0.5 * normal.y);
}

// Display gamma 2.0 (sqrt): close to sRGB and much cheaper than pow() on software rasterisers.
vec3 to_display(vec3 linear) {
    return sqrt(clamp(linear, 0.0, 1.0));
}

// Fighter shading split by what the shadow dims: unshadowed = hemisphere ambient and rim, shadowed = diffuse
// and a soft (n.h)^24 specular; the colour is unshadowed + shadowed * shadow.
void fighter_lighting(vec3 n, vec3 v, vec3 albedo, out vec3 unshadowed, out vec3 shadowed) {
    float ndl = max(dot(n, u_light_dir), 0.0);
    vec3 h = normalize(u_light_dir + v);
    float nh = max(dot(n, h), 0.0);
    float nh2 = nh * nh, nh4 = nh2 * nh2, nh8 = nh4 * nh4;
    float spec = nh8 * nh8 * nh8 * 0.22 * step(0.0, ndl);
    float f = 1.0 - max(dot(n, v), 0.0);
    unshadowed = albedo * hemisphere(n) + f * f * f * 0.25 * u_sky_color;
    shadowed = u_light_color * (albedo * ndl + spec);
}
