#version 330 core
// Shadow receiver on the ground: a patch on y = 0 covering the shadow map's footprint.
uniform mat4 u_view_proj;
uniform mat4 u_light_view_proj;
in vec3 in_position;
out vec3 v_shadow;

void main() {
    vec4 ls = u_light_view_proj * vec4(in_position, 1.0);
    v_shadow = ls.xyz / ls.w * 0.5 + 0.5 - vec3(0.0, 0.0, 0.002);
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}
