"""A glfw window with an OpenGL 3.3 core context, or a :class:`NoDisplay` error that says why in one line."""

from __future__ import annotations

import os
import sys
from typing import Any


class NoDisplay(RuntimeError):
    """No window can be opened here (no display server, no OpenGL 3.3 driver)."""


def display_available(environ: dict[str, str] | None = None, platform: str = sys.platform) -> str | None:
    """None when a display may exist, else the reason there is none (Linux without DISPLAY / WAYLAND_DISPLAY)."""
    env = os.environ if environ is None else environ
    if platform.startswith("linux") and not env.get("DISPLAY") and not env.get("WAYLAND_DISPLAY"):
        return "no display (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    return None


def open_window(
    size: tuple[int, int], title: str, fullscreen: bool = False, vsync: bool = True, glfw: Any = None
) -> Any:
    """Initialise glfw and open a window with a current OpenGL 3.3 core context; raises NoDisplay with glfw's reason."""
    if glfw is None:
        import glfw
    errors: list[str] = []
    glfw.set_error_callback(lambda code, msg: errors.append(msg.decode() if isinstance(msg, bytes) else str(msg)))
    if not glfw.init():
        raise NoDisplay(errors[-1] if errors else "glfw could not initialise")
    glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
    glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
    glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
    glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
    glfw.window_hint(glfw.SAMPLES, 0)  # the renderer multisamples offscreen where that is cheap
    monitor = glfw.get_primary_monitor() if fullscreen else None
    if monitor:
        mode = glfw.get_video_mode(monitor)
        size = (mode.size.width, mode.size.height)
    window = glfw.create_window(int(size[0]), int(size[1]), title, monitor, None)
    if not window:
        reason = errors[-1] if errors else "unknown reason"
        glfw.terminate()
        raise NoDisplay(f"could not open an OpenGL 3.3 core window: {reason}")
    glfw.make_context_current(window)
    glfw.swap_interval(1 if vsync else 0)
    return window
