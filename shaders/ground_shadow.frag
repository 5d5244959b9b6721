#version 330 core
// Multiplies the lit ground (blend DST_COLOR, ZERO) by the shadowed/lit ratio: (ambient + direct * s) / (ambient + direct).
#include "lighting.glsl"
uniform vec3 u_ambient;     // ambient light on an upward surface (linear)
uniform vec3 u_direct;      // direct light on an upward surface (linear)
in vec3 v_shadow;
out vec4 f_color;

void main() {
    float s = shadow_lookup(v_shadow);
    vec3 ratio = (u_ambient + u_direct * s) / (u_ambient + u_direct);
    f_color = vec4(sqrt(ratio), 1.0);  // display gamma 2.0: sqrt(c * k) = sqrt(c) * sqrt(k)
}
