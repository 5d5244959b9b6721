#version 330 core
// Depth-only: the depth buffer is the output.
void main() {}
