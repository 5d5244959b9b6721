#version 330 core
// Debug lines and points: world positions with per-vertex colour.
uniform mat4 u_view_proj;
uniform float u_point_size;
in vec3 in_position;
in vec4 in_color;
out vec4 v_color;

void main() {
    v_color = in_color;
    gl_Position = u_view_proj * vec4(in_position, 1.0);
    gl_PointSize = u_point_size;
}
