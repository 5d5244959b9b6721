#version 330 core
// Depth-only shadow pass: skinned positions in light clip space.
#include "skinning.glsl"
uniform mat4 u_light_view_proj;
in vec3 in_position;
in uvec4 in_joints;
in vec4 in_weights;

void main() {
    gl_Position = u_light_view_proj * (skin_matrix(in_joints, in_weights) * vec4(in_position, 1.0));
}
