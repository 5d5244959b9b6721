#version 330 core
// Skinned mannequin: world position, normal and shadow-map coordinates for the lit pass
// (v_world/v_normal are also read back by transform feedback in the tests).
// VERTEX_LIGHTING (software rasterisers): the lighting and the shadow-map lookup (self-shadowing, softer) are done
// here per vertex, ten times fewer than per pixel, and the fragment only writes the colour; per pixel otherwise
// (fighter.frag). The fighters' shadows on the ground are per pixel either way (ground_shadow.frag).
#include "skinning.glsl"
#include "lighting.glsl"
uniform mat4 u_view_proj;
uniform vec3 u_color;
uniform vec3 u_eye;
in vec3 in_position;
in vec3 in_normal;
in uvec4 in_joints;
in vec4 in_weights;
out vec3 v_world;
out vec3 v_normal;
out vec3 v_shadow;
#ifdef VERTEX_LIGHTING
out vec3 v_color;  // display colour
#endif

void main() {
    mat4 skin = skin_matrix(in_joints, in_weights);
    vec4 world = skin * vec4(in_position, 1.0);
    v_world = world.xyz;
    v_normal = mat3(skin) * in_normal;
    // normal offset + slope-scaled bias against shadow acne, per vertex (cheaper than per pixel)
    vec3 n = normalize(v_normal);
    vec3 p = world.xyz + n * (0.02 * (1.0 - dot(n, u_light_dir)) + 0.004);
    vec4 ls = u_light_view_proj * vec4(p, 1.0);
    v_shadow = ls.xyz / ls.w * 0.5 + 0.5 - vec3(0.0, 0.0, 0.0015);
#ifdef VERTEX_LIGHTING
    vec3 unshadowed, shadowed;
    fighter_lighting(n, normalize(u_eye - world.xyz), u_color, unshadowed, shadowed);
    v_color = to_display(unshadowed + shadowed * shadow_lookup(v_shadow));
#endif
    gl_Position = u_view_proj * world;
}
