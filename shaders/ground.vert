#version 330 core
// Ground plane y = 0 (a subdivided quad); fog per vertex.
uniform mat4 u_view_proj;
uniform vec3 u_eye;
uniform float u_fog_distance;
in vec3 in_position;
out vec3 v_world;
out float v_fog;

void main() {
    v_world = in_position;
    float f = clamp(length(in_position - u_eye) / u_fog_distance, 0.0, 1.0);
    v_fog = f * f;
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}
