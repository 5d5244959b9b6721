"""``fightdemo play``: the game in a window.

Per display frame: poll events -> the fixed 30 Hz clock says how many simulation steps are due -> each step polls
the keyboard and gamepads and runs :meth:`Session.advance` (panel masks apply there) -> the poses are interpolated
to the display time -> camera framing (with the user's mouse orbit and zoom) -> render -> designer panel and HUD
(imgui) -> swap. Keys: F1 panel, F2 HUD, F3 (or a player's pause: Start, Esc, Numpad Enter) pause, F4 step once while
paused, F5 camera back to the side-on
follow; a mouse drag (any button, where the panel does not take the mouse) orbits, the wheel zooms; on a gamepad
the shoulder buttons orbit and the d-pad up/down zooms.
"""

from __future__ import annotations

import sys
import time
from typing import Any

from fightdemo.app.window import NoDisplay, display_available, open_window
from fightdemo.input.command import Command

TITLE = "fightdemo: neural animation layering"
EXIT_NO_DISPLAY = 3


def merge_commands(
    n: int, keyboard: Any | None, pads: Any | None, keyboard_enabled: bool = True, players: int = 2
) -> list[Command]:
    """Per fighter: its gamepad when one is assigned, else its keys (idle while the UI has the keyboard); fighters
    beyond ``players`` without a gamepad go to the opponent AI."""
    assigned = pads.assignment() if pads is not None else {}
    out = []
    for k in range(1, n + 1):
        if k > players and assigned.get(k) is None:
            out.append(Command(ai=True))
        elif assigned.get(k) is not None:
            out.append(pads.command(k))
        elif keyboard is not None and keyboard_enabled:
            out.append(keyboard.command(k))
        else:
            out.append(Command.idle())
    return out


PAD_ORBIT = {4: -1.0, 5: 1.0}  # glfw GAMEPAD_BUTTON_LEFT_BUMPER / RIGHT_BUMPER: orbit left / right
PAD_ZOOM = {11: 1.0, 13: -1.0}  # DPAD_UP zooms in, DPAD_DOWN out


def pad_camera(states: list[Any], dt: float, speed: float = 1.5) -> tuple[float, float]:
    """(yaw change in radians, zoom factor) from the shoulder buttons and d-pad of the gamepads' states (glfw
    layout)."""
    d_yaw = zoom = 0.0
    for st in states:
        if st is None:
            continue
        d_yaw += sum(v for b, v in PAD_ORBIT.items() if st.buttons[b])
        zoom += sum(v for b, v in PAD_ZOOM.items() if st.buttons[b])
    return d_yaw * speed * dt, 0.5 ** (zoom * dt)


def toggle_pause(paused: bool, previous: list[Command], current: list[Command]) -> bool:
    """Flip ``paused`` when any fighter's pause button goes down this frame."""
    pressed = any(c.pause and not p.pause for p, c in zip(previous, current, strict=False))
    return not paused if pressed else paused


def no_display_message(reason: str) -> str:
    return (
        f"fightdemo play: cannot open a window: {reason}. Run it on a desktop session, or render offscreen instead: "
        "fightdemo record --script assets/scripts/showcase.toml --out fight.mp4"
    )


def play(
    models_dir: str | None = None,
    layers: str | None = None,
    size: tuple[int, int] = (1280, 720),
    script: str | None = None,
    fullscreen: bool = False,
    vsync: bool = True,
    frames: int | None = None,
    screenshot: str | None = None,
    character: Any = None,
    overlays: Any = None,
    players: int = 1,
) -> int:
    """Open the window and run the game until it is closed (or for ``frames`` display frames, then save the window's
    last image, panel and HUD included, to ``screenshot``); exit code 3 with a one-line message where no window can
    open."""
    reason = display_available()
    if reason:
        print(no_display_message(reason), file=sys.stderr)
        return EXIT_NO_DISPLAY
    try:
        window = open_window(size, TITLE, fullscreen=fullscreen, vsync=vsync)
    except NoDisplay as e:
        print(no_display_message(str(e)), file=sys.stderr)
        return EXIT_NO_DISPLAY
    import glfw

    try:
        return _run(window, models_dir, layers, script, frames, screenshot, character, overlays, players)
    finally:
        glfw.terminate()


def _run(
    window: Any,
    models_dir: str | None,
    layers: str | None,
    script: str | None,
    frames: int | None,
    screenshot: str | None,
    character: Any,
    overlays: Any,
    players: int = 1,
) -> int:
    import glfw
    import moderngl
    from imgui_bundle import imgui
    from imgui_bundle.python_backends.glfw_backend import GlfwRenderer

    from fightdemo.app.clock import FixedStep
    from fightdemo.app.hud import Timings
    from fightdemo.app.overlays import build_overlays
    from fightdemo.app.record import character_renderer, opening_camera
    from fightdemo.app.session import Session
    from fightdemo.app.ui import draw_hud, draw_panel
    from fightdemo.game.models import load_models
    from fightdemo.input.gamepad import GamepadSlots, load_mappings
    from fightdemo.input.keyboard import KeyboardInput
    from fightdemo.input.script import ScriptInput
    from fightdemo.render.camera import follow_side_on, frame_fighters, orbit
    from fightdemo.render.interpolate import interpolate_poses
    from fightdemo.render.offscreen import all_joint_positions

    ctx = moderngl.create_context(require=330)
    models = load_models(models_dir, layers=layers)
    session = Session.start(models, n=2, overlays=overlays)
    source = ScriptInput(script) if script else None
    keyboard = KeyboardInput(window)
    try:
        load_mappings()
    except Exception as e:  # an unreadable mapping file must not stop the game; pads glfw knows still work
        print(f"gamepad mappings not loaded: {e}", file=sys.stderr)
    pads = GamepadSlots()
    fb = glfw.get_framebuffer_size(window)
    renderer = character_renderer(ctx, fb, character)
    imgui.create_context()
    imgui.get_io().set_ini_filename("")  # no imgui.ini in the working directory: the panel opens where it always does
    gui = GlfwRenderer(window)
    clock, timings = FixedStep(), Timings()
    cam = opening_camera(session.fighters)
    cam = frame_fighters(cam, all_joint_positions(session.current), fb[0] / max(fb[1], 1))
    show_panel, show_hud, paused, step_once, follow = True, True, False, False, True
    debug = None
    keys_down: set[int] = set()
    last = time.perf_counter()
    shown = 0
    last_commands = [Command.idle(), Command.idle()]
    while not glfw.window_should_close(window) and (frames is None or shown < frames):
        glfw.poll_events()
        gui.process_inputs()
        now = time.perf_counter()
        elapsed, last = now - last, now
        timings.frame(elapsed)
        io = imgui.get_io()
        for key in (glfw.KEY_F1, glfw.KEY_F2, glfw.KEY_F3, glfw.KEY_F4, glfw.KEY_F5):  # toggles on press edges
            down = glfw.get_key(window, key) == glfw.PRESS
            if down and key not in keys_down:
                show_panel ^= key == glfw.KEY_F1
                show_hud ^= key == glfw.KEY_F2
                paused ^= key == glfw.KEY_F3
                step_once |= key == glfw.KEY_F4 and paused
                follow |= key == glfw.KEY_F5
            (keys_down.add if down else keys_down.discard)(key)
        t0 = time.perf_counter()
        if source is not None:
            source.poll()
            commands = [source.command(k + 1, session.frame) for k in range(2)]
        else:
            keyboard.poll()
            pads.poll()
            commands = merge_commands(2, keyboard, pads, keyboard_enabled=not io.want_capture_keyboard, players=players)
        input_ms = (time.perf_counter() - t0) * 1e3
        paused = toggle_pause(paused, last_commands, commands)  # Start / Esc / Numpad Enter, on the press edge
        last_commands = commands
        steps, alpha = clock.tick(elapsed, paused)
        if paused and step_once:
            steps, alpha, step_once = 1, 1.0, False
        for _ in range(steps):
            info = session.advance(commands)
            if source is not None:
                source.poll()
                commands = [source.command(k + 1, session.frame) for k in range(2)]
            timings.add_all(info.times_ms)
        if steps:  # input is read once a frame; the overlays show the last step
            timings.add("input", input_ms)
            debug = (
                build_overlays(session.overlays, session.fighters, info, session.views, models, cam.yaw)
                if session.overlays.any()
                else None
            )
        t0 = time.perf_counter()
        fb = glfw.get_framebuffer_size(window)
        if fb[0] > 0 and fb[1] > 0:
            if not io.want_capture_mouse:
                dragging = io.mouse_down[1] or io.mouse_down[2] or io.mouse_down[0]
                d = io.mouse_delta
                if dragging and (d.x or d.y):
                    follow = False  # the user orbits: stop turning side-on until F5
                cam = orbit(
                    cam,
                    d_yaw=-0.005 * d.x if dragging else 0.0,
                    d_pitch=0.005 * d.y if dragging else 0.0,
                    zoom_factor=0.9**io.mouse_wheel,
                )
            pad_yaw, pad_zoom = pad_camera(
                [glfw.get_gamepad_state(j) for j in pads.assignment().values() if j is not None], elapsed
            )
            if pad_yaw:
                follow = False
            cam = orbit(cam, d_yaw=pad_yaw, zoom_factor=pad_zoom)
            poses = interpolate_poses(session.previous, session.current, alpha)
            if follow and len(poses) >= 2:
                cam = follow_side_on(cam, poses[0].positions[0], poses[1].positions[0], dt=elapsed)
            cam = frame_fighters(cam, all_joint_positions(poses), fb[0] / fb[1], dt=elapsed)
            renderer.resize(fb)
            renderer.draw(poses, cam, debug)
            renderer.present(ctx.screen)
            ctx.finish()  # so the scene's time is not billed to the UI
        t1 = time.perf_counter()
        timings.add("render", (t1 - t0) * 1e3)
        imgui.new_frame()
        if show_panel:
            draw_panel(
                session.panel, session.overlays, session.info.behaviours if session.info else (), expanded=("punch",)
            )
        if show_hud:
            draw_hud(
                timings, session.info.gating if session.info else None, (io.display_size.x, io.display_size.y), paused
            )
        imgui.render()
        ctx.screen.use()  # the renderer leaves its offscreen framebuffer bound; imgui draws into whatever is bound
        gui.render(imgui.get_draw_data())
        ctx.finish()
        timings.add("ui", (time.perf_counter() - t1) * 1e3)
        shown += 1
        if screenshot and frames is not None and shown == frames:
            _save_screen(ctx, screenshot)
        glfw.swap_buffers(window)
    _ = ctx.error  # clear a pending GL error so PyOpenGL's checks in the imgui backend do not report it as theirs
    try:
        gui.shutdown()
    except Exception as e:  # releasing the UI's textures at exit must not turn a clean quit into a traceback
        print(f"imgui shutdown: {type(e).__name__}", file=sys.stderr)
    print(
        f"played {shown} frames, {session.frame} simulation steps, {timings.fps:.1f} fps (smoothed) at {fb[0]}x{fb[1]}"
    )
    return 0


def _save_screen(ctx: Any, path: str) -> None:
    import numpy as np

    from fightdemo.render.offscreen import save_png

    w, h = ctx.screen.viewport[2:]
    img = np.frombuffer(ctx.screen.read(viewport=(0, 0, w, h), components=3, alignment=1), np.uint8).reshape(h, w, 3)[
        ::-1
    ]
    save_png(path, img)
