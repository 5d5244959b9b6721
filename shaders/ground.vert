#version 330 core
// Ground plane y = 0: one quad (a subdivided grid costs llvmpipe more in binning than per-pixel fog costs).
uniform mat4 u_view_proj;
in vec3 in_position;
out vec3 v_world;

void main() {
    v_world = in_position;
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}
