"""Rendering: a code-generated skinned mannequin, GLSL shaders, a moderngl renderer, offscreen capture."""
