#version 330 core
// Player HUD: screen rectangles in pixels (y down, origin top left) with per-vertex sRGB colour.
uniform vec2 u_size;
in vec2 in_position;
in vec4 in_color;
out vec4 v_color;

void main() {
    v_color = in_color;
    gl_Position = vec4(in_position.x / u_size.x * 2.0 - 1.0, 1.0 - in_position.y / u_size.y * 2.0, 0.0, 1.0);
}
