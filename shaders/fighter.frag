#version 330 core
// Lit fighter: diffuse with shadows, hemisphere ambient, soft specular, rim light (fighter_lighting in lighting.glsl),
// per pixel, or per vertex with VERTEX_LIGHTING (skinned.vert), where the fragment only writes the colour.
#include "lighting.glsl"
uniform vec3 u_color;
uniform vec3 u_eye;
in vec3 v_world;
in vec3 v_normal;
in vec3 v_shadow;
#ifdef VERTEX_LIGHTING
in vec3 v_color;
#endif
out vec4 f_color;

void main() {
#ifdef VERTEX_LIGHTING
    f_color = vec4(v_color, 1.0);
#else
    vec3 unshadowed, shadowed;
    fighter_lighting(normalize(v_normal), normalize(u_eye - v_world), u_color, unshadowed, shadowed);
    f_color = vec4(to_display(unshadowed + shadowed * shadow_lookup(v_shadow)), 1.0);
#endif
}
