"""``fightdemo play``: the game in a window.

Per display frame: poll events -> the menus (:mod:`fightdemo.app.menus`: title, pause, results) -> the fixed 30 Hz
clock says how many simulation steps are due (slowed by the KO slow-down) -> the poses are interpolated to the
display time -> the fighting-game camera (or the designer's orbit and zoom) -> render -> the player HUD and menus
(one quad shader) -> designer panel and timing HUD (imgui, only while open) -> swap. The due steps run
:meth:`Session.advance` (the match; panel masks apply there) before drawing, or with ``overlap_steps`` (and the panel
and timing HUD closed) in a worker thread while the frame is swapped onto the screen, so a frame shows the steps of
the frame before (measured on the shared 2-core host: no clear gain, see docs/game.md).

Keys: F1 designer panel, F2 timing HUD (both closed unless ``--designer``), F3 freeze, F4 step once while frozen, F5
back to the fighting-game camera; a player's pause (Start, Esc, Numpad Enter) opens the pause menu. With the panel or
timing HUD open a mouse drag orbits and the wheel zooms; on a gamepad the shoulder buttons orbit and the d-pad
up/down zooms.

Keys are read held each frame and from glfw's key callback, so a tap between two frames still counts: for the menus
in the next frame, for the fighters in the next simulation step (a frame that runs no step keeps its presses, the
gamepads' too, for the next).
"""

from __future__ import annotations

import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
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
    designer: bool = False,
    rules: Any = None,
    difficulty: str = "normal",
    skip_title: bool = False,
    save_replay: str | None = None,
    overlap_steps: bool = False,
    netplay: Any = None,
) -> int:
    """Open the window and run the game until it is closed (or for ``frames`` display frames, then save the window's
    last image to ``screenshot``); exit code 3 with a one-line message where no window can open.

    ``designer`` opens the designer panel and the timing HUD (F1 / F2 toggle them); ``rules`` plays matches with the
    player HUD; ``skip_title`` (and a ``script``) goes straight into the fight; ``save_replay`` writes the last
    match's commands as an input script at exit. ``overlap_steps`` runs the simulation steps due each frame while the
    frame is being swapped onto the screen (the frame shows the state of the steps before), unless the panel or timing
    HUD is open; by default they run before the frame is drawn. ``netplay`` (a
    :class:`fightdemo.app.netplay.NetplayOptions`) plays an online match (:class:`~fightdemo.app.netplay.WindowNetplay`)
    instead of the title screen; when it ends the window goes to the title with the reason."""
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

    opts = dict(
        players=players,
        designer=designer,
        rules=rules,
        difficulty=difficulty,
        skip_title=skip_title or script is not None,
        save_replay=save_replay,
        overlap_steps=overlap_steps,
        netplay=netplay,
    )
    try:
        return _run(window, models_dir, layers, script, frames, screenshot, character, overlays, **opts)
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
    designer: bool = False,
    rules: Any = None,
    difficulty: str = "normal",
    skip_title: bool = False,
    save_replay: str | None = None,
    overlap_steps: bool = False,
    netplay: Any = None,
) -> int:
    import glfw
    import moderngl

    from fightdemo.app.clock import FixedStep
    from fightdemo.app.hud import Timings
    from fightdemo.app.menus import MENU_CODES, Flow, flow_step, menu_input, menu_of, pressed_actions
    from fightdemo.app.overlays import build_overlays
    from fightdemo.app.player_hud import next_lost, player_hud, spark_lines
    from fightdemo.app.record import character_renderer, follow_camera, opening_camera
    from fightdemo.app.scene import fighter_poses
    from fightdemo.app.session import Session
    from fightdemo.app.ui import draw_hud, draw_panel
    from fightdemo.game.match import player_name, result_line, time_scale
    from fightdemo.game.models import load_models
    from fightdemo.input.gamepad import GamepadSlots, load_mappings
    from fightdemo.input.keyboard import KeyboardInput, KeyLatch, install_key_callback
    from fightdemo.input.script import ScriptInput
    from fightdemo.render.camera import frame_fighters, orbit
    from fightdemo.render.hud import HudRenderer, PlayerHud
    from fightdemo.render.interpolate import interpolate_poses
    from fightdemo.render.offscreen import all_joint_positions

    ctx = moderngl.create_context(require=330)
    from fightdemo.warmup import pending

    if pending():  # the window would stay blank while the kernels compile: say so on it
        _first_start_screen(ctx, window)
    models = load_models(models_dir, layers=layers)
    flow = Flow(screen="fight" if skip_title or netplay else "title", players=max(players, 1), difficulty=difficulty)
    session = Session.start(models, n=2, overlays=overlays, rules=rules)
    net, net_message = None, ""
    if netplay is not None:
        from fightdemo.app.netplay import WindowNetplay

        net = WindowNetplay(netplay, models, rules)
    session.set_difficulty(difficulty, players=players)
    source = ScriptInput(script) if script else None
    keyboard = KeyboardInput(window)
    designer_keys = (glfw.KEY_F1, glfw.KEY_F2, glfw.KEY_F3, glfw.KEY_F4, glfw.KEY_F5)
    frame_keys = KeyLatch(MENU_CODES | set(designer_keys))  # taps since the last frame, for the menus and F1-F5

    def on_key(key: int, action: int) -> None:
        keyboard.key(key, action)
        frame_keys.key(key, action)

    install_key_callback(window, on_key)
    try:
        load_mappings()
    except Exception as e:  # an unreadable mapping file must not stop the game; pads glfw knows still work
        print(f"gamepad mappings not loaded: {e}", file=sys.stderr)
    pads = GamepadSlots()
    fb = glfw.get_framebuffer_size(window)
    renderer = character_renderer(ctx, fb, character)
    hud_renderer = HudRenderer(ctx)
    gui = imgui = None
    clock, timings = FixedStep(), Timings()
    cam = follow_camera(opening_camera(session.fighters), session.current, fb[0] / max(fb[1], 1), dt=None)
    show_panel = show_hud = designer
    frozen, step_once, follow = False, False, True
    debug = None
    keys_down: set[int] = set()
    menu_prev = menu_input(())
    lost = (1.0, 1.0)
    names = _names(2 if net is not None else players, player_name)  # online: both fighters are players
    last = time.perf_counter()
    shown, started, steps_total = 0, None, 0

    def advance(n: int, cam: Any, lost: tuple, commands: list) -> tuple:
        """Run ``n`` due steps; returns the camera (snapped at a new round), the bars' red stretches, the next
        commands (a script's) and the last step's info."""
        if net is not None:
            return net_advance(n, cam, lost, commands)
        for _ in range(n):
            info = session.advance(commands)
            if session.restarted:
                cam = follow_camera(cam, session.current, fb[0] / max(fb[1], 1), dt=None)
            if session.match is not None:
                lost = next_lost(lost, tuple(h / rules.health for h in session.match.health))
            if source is not None:
                source.poll()
                commands = [source.command(k + 1, session.frame) for k in range(2)]
            timings.add_all(info.times_ms)
        return cam, lost, commands, info

    def net_advance(n: int, cam: Any, lost: tuple, commands: list) -> tuple:
        """Netplay: one peer tick per due step with the local player's command (player 1's keys or first pad); the
        window shows the peer's state, its predicted frames included."""
        for _ in range(n):
            before = session.match.round if session.match is not None else 0
            t = time.perf_counter()
            net.tick(commands[0])
            timings.add("netplay", (time.perf_counter() - t) * 1e3)
            st = net.state
            session.frame = net.peer.game.frame if net.peer.game is not None else 0
            if st is not None:
                session.fighters, session.match = st.fighters, st.match
                poses = fighter_poses(st.fighters)
                restarted = st.match is not None and st.match.round != before
                session.previous, session.current = (poses if restarted else session.current), poses
                if restarted:
                    cam = follow_camera(cam, session.current, fb[0] / max(fb[1], 1), dt=None)
                if st.match is not None:
                    lost = next_lost(lost, tuple(h / rules.health for h in st.match.health))
        return cam, lost, commands, None

    def net_end(net: Any, why: str) -> str:
        """Close the online match: its line on the terminal, its replay (``save_replay``); the title's message."""
        print(net.status_line(), file=sys.stderr)
        g = net.peer.game
        if save_replay and g is not None and g.finished:
            from fightdemo.input.replay import write_replay

            write_replay(save_replay, g.replay_commands(), name="replay of an online match", seed=g.seed)
            print(f"replay: {save_replay} ({g.frames_played()} frames; fightdemo run --script {save_replay})")
        message = why or net.peer.error or (result_line(g.state.match) if g is not None and g.state.match else "")
        net.close()
        return message

    def step_overlays(info: Any, cam: Any) -> Any:
        """The debug overlays and hit sparks of the last step (input is read once a frame)."""
        timings.add("input", input_ms)
        if info is None:  # netplay: the peer's steps report no stage times or series
            return spark_lines(session.match, rules, None) if session.match is not None else None
        debug = (
            build_overlays(session.overlays, session.fighters, info, session.views, models, cam.yaw)
            if session.overlays.any()
            else None
        )
        return spark_lines(session.match, rules, debug) if session.match is not None else debug

    pool = ThreadPoolExecutor(1, thread_name_prefix="simulation")
    input_ms = 0.0
    while not glfw.window_should_close(window) and (frames is None or shown < frames):
        glfw.poll_events()
        tapped = frame_keys.take()
        if gui is not None:
            gui.process_inputs()
        now = time.perf_counter()
        elapsed, last = now - last, now
        timings.frame(elapsed)
        if shown == WARMUP_FRAMES:
            started, steps_total = now, 0
        want_keyboard = want_mouse = False
        if imgui is not None and (show_panel or show_hud):
            io = imgui.get_io()
            want_keyboard, want_mouse = io.want_capture_keyboard, io.want_capture_mouse
        for key in designer_keys:  # toggles on press edges
            down = glfw.get_key(window, key) == glfw.PRESS or key in tapped
            if down and key not in keys_down:
                show_panel ^= key == glfw.KEY_F1
                show_hud ^= key == glfw.KEY_F2
                frozen ^= key == glfw.KEY_F3 and net is None  # an online match cannot be frozen
                step_once |= key == glfw.KEY_F4 and frozen
                follow |= key == glfw.KEY_F5
            (keys_down.add if down else keys_down.discard)(key)
        if (show_panel or show_hud) and gui is None:
            imgui, gui = _open_imgui(window)
            install_key_callback(window, on_key)  # imgui set its own key callback: ours goes first and calls it
        t0 = time.perf_counter()
        pad_states = [glfw.get_gamepad_state(j) for j in pads.assignment().values() if j is not None]
        if source is not None:
            source.poll()
            commands = [source.command(k + 1, session.frame) for k in range(2)]
        else:
            keyboard.poll()
            pads.poll()
            commands = merge_commands(2, keyboard, pads, keyboard_enabled=not want_keyboard, players=players)
        held_keys = (
            set() if want_keyboard else {c for c in MENU_CODES if glfw.get_key(window, c) == glfw.PRESS} | tapped
        )
        menu_now = menu_input(held_keys, {b for st in pad_states for b, v in enumerate(st.buttons) if v})
        menu_now = replace(menu_now, pause=menu_now.pause or any(c.pause for c in commands))  # any pad's Start
        over = session.match is not None and session.match.over and session.match.phase_frame >= RESULTS_AFTER
        pressed = pressed_actions(menu_prev, menu_now)
        menu_prev = menu_now
        if net is not None:  # online, pause leaves the match (the other player's game cannot wait)
            if pressed.pause or net.over:
                net_message = net_end(net, "you left the online match" if not net.over else "")
                net, flow = None, Flow(screen="title", players=max(players, 1), difficulty=flow.difficulty)
                session.restart()
                lost = (1.0, 1.0)
            pressed = replace(pressed, pause=False)
        flow, action = flow_step(flow, pressed, over)
        if action == "quit":
            break
        if action == "start":
            players = flow.players
            names = _names(players, player_name)
            session.set_difficulty(flow.difficulty, players=players)
            session.restart()
        elif action in ("restart", "title"):
            session.restart()
        if action in ("start", "restart", "title"):
            lost = (1.0, 1.0)
            cam = follow_camera(cam, session.current, fb[0] / max(fb[1], 1), dt=None)
        input_ms = (time.perf_counter() - t0) * 1e3
        running = flow.screen == "fight" and not frozen
        scale = time_scale(session.match, rules) if session.match is not None and net is None else 1.0
        steps, alpha = clock.tick(elapsed * scale, not running)
        if frozen and step_once:
            steps, alpha, step_once = 1, 1.0, False
        if source is None and running and not steps:  # no step used this frame's input: its presses wait for one
            if not want_keyboard:
                keyboard.keep()
            pads.keep()
        overlap = overlap_steps and not (show_panel or show_hud) and steps > 0  # the panel reads the session
        if steps and not overlap:
            cam, lost, commands, info = advance(steps, cam, lost, commands)
            debug = step_overlays(info, cam)
        steps_total += steps
        t0 = time.perf_counter()
        fb = glfw.get_framebuffer_size(window)
        if fb[0] > 0 and fb[1] > 0:
            if imgui is not None and not want_mouse and (show_panel or show_hud):
                io = imgui.get_io()
                dragging = io.mouse_down[1] or io.mouse_down[2] or io.mouse_down[0]
                d = io.mouse_delta
                if dragging and (d.x or d.y):
                    follow = False  # the user orbits: no fighting-game camera until F5
                cam = orbit(
                    cam,
                    d_yaw=-0.005 * d.x if dragging else 0.0,
                    d_pitch=0.005 * d.y if dragging else 0.0,
                    zoom_factor=0.9**io.mouse_wheel,
                )
            if flow.screen == "fight":
                pad_yaw, pad_zoom = pad_camera(pad_states, elapsed)
                if pad_yaw:
                    follow = False
                cam = orbit(cam, d_yaw=pad_yaw, zoom_factor=pad_zoom)
            poses = interpolate_poses(session.previous, session.current, alpha)
            aspect = fb[0] / fb[1]
            if follow:
                cam = follow_camera(cam, poses, aspect, dt=elapsed)
            else:
                cam = frame_fighters(cam, all_joint_positions(poses), aspect, dt=elapsed)
            renderer.resize(fb)
            renderer.draw(poses, cam, debug)
            renderer.present(ctx.screen)
            t1 = time.perf_counter()
            timings.add("render", (t1 - t0) * 1e3)
            title, items = menu_of(flow)
            hud = player_hud(session.match, rules, names, lost) if session.match is not None else PlayerHud(timer=None)
            if items:
                hud = replace(
                    hud, banner="", caption="", menu_title=title or hud.banner, menu=items, selected=flow.selected
                )
            elif frozen:
                hud = replace(hud, caption="PAUSED (F3)")
            if net is not None and net.banner():
                hud = replace(hud, banner=net.banner())
            elif items and net_message and flow.screen == "title":
                hud = replace(hud, caption=net_message.upper())
            if session.match is not None or items:
                hud_renderer.draw(hud, fb, ctx.screen)
            timings.add("player HUD", (time.perf_counter() - t1) * 1e3)
        t1 = time.perf_counter()
        if imgui is not None and (show_panel or show_hud):
            imgui.new_frame()
            if show_panel:
                draw_panel(
                    session.panel,
                    session.overlays,
                    session.info.behaviours if session.info else (),
                    expanded=("punch",),
                )
            if show_hud:
                io = imgui.get_io()
                draw_hud(
                    timings,
                    session.info.gating if session.info else None,
                    (io.display_size.x, io.display_size.y),
                    frozen,
                )
            imgui.render()
            ctx.screen.use()  # the renderer leaves its offscreen framebuffer bound; imgui draws into whatever is bound
            gui.render(imgui.get_draw_data())
            timings.add("ui", (time.perf_counter() - t1) * 1e3)
        shown += 1
        if screenshot and frames is not None and shown == frames:
            ctx.finish()
            _save_screen(ctx, screenshot)
        pending = pool.submit(advance, steps, cam, lost, commands) if overlap else None
        t2 = time.perf_counter()
        glfw.swap_buffers(window)  # releases the GIL while Mesa finishes the frame: the steps run meanwhile
        timings.add("swap", (time.perf_counter() - t2) * 1e3)
        if pending is not None:
            cam, lost, commands, info = pending.result()
            debug = step_overlays(info, cam)
    pool.shutdown()
    if net is not None:
        net_end(net, "")
    _ = ctx.error  # clear a pending GL error so PyOpenGL's checks in the imgui backend do not report it as theirs
    if gui is not None:
        try:
            gui.shutdown()
        except Exception as e:  # releasing the UI's textures at exit must not turn a clean quit into a traceback
            print(f"imgui shutdown: {type(e).__name__}", file=sys.stderr)
    if save_replay and session.commands:
        from fightdemo.input.replay import write_replay

        write_replay(save_replay, session.commands, name="replay of fightdemo play", seed=session.seed)
        print(f"replay: {save_replay} ({len(session.commands)} frames; fightdemo run --script {save_replay})")
    wall = time.perf_counter() - started if started is not None else 0.0
    measured = shown - WARMUP_FRAMES
    fps = measured / wall if wall > 0 and measured > 0 else timings.fps
    print(
        f"played {shown} frames, {session.frame} simulation steps, {fps:.1f} fps "
        f"({'frames after the first ' + str(WARMUP_FRAMES) if measured > 0 else 'smoothed'}) at {fb[0]}x{fb[1]}"
    )
    print("per frame (smoothed ms): " + frame_breakdown(timings, steps_total / max(measured, 1)))
    return 0


WARMUP_FRAMES = 10  # display frames left out of the fps a --frames run reports (shader compiles, first uploads)
RESULTS_AFTER = 60  # frames of the match's end (the winner's banner) before the results menu opens


def _names(players: int, name: Any) -> tuple[str, str]:
    return (name(1, ai=players < 1), name(2, ai=players < 2))


def frame_breakdown(t: Any, steps_per_frame: float) -> str:
    """Where a display frame's time goes: the simulation steps it ran, the scene, the player HUD, imgui, the swap."""
    sim = sum(t.ms.get(s, 0.0) for s in ("logic", "modules", "layering", "inference", "character", "collisions"))
    parts = [f"simulation {sim * steps_per_frame:.1f} ({steps_per_frame:.2f} steps of {sim:.1f})"]
    for key, label in (
        ("netplay", "netplay tick (steps, rollbacks, network)"),
        ("render", "scene"),
        ("player HUD", "player HUD"),
        ("ui", "panel + timing HUD"),
        ("swap", "swap"),
    ):
        if key in t.ms:
            parts.append(f"{label} {t.ms[key]:.1f}")
    return ", ".join(parts)


def _open_imgui(window: Any) -> tuple[Any, Any]:
    """Dear ImGui on the window, made the first time the panel or the timing HUD opens."""
    from imgui_bundle import imgui
    from imgui_bundle.python_backends.glfw_backend import GlfwRenderer

    imgui.create_context()
    imgui.get_io().set_ini_filename("")  # no imgui.ini in the working directory: the panel opens where it always does
    return imgui, GlfwRenderer(window)


def _first_start_screen(ctx: Any, window: Any) -> None:
    """One frame saying that the simulation is being compiled for this CPU (the first start on a machine)."""
    import glfw

    from fightdemo.render.hud import HudRenderer, PlayerHud

    fb = glfw.get_framebuffer_size(window)
    ctx.screen.use()
    ctx.clear(0.55, 0.6, 0.66)
    hud = PlayerHud(names=("", ""), menu_title="FIRST START", menu=("COMPILING FOR THIS CPU", "ONCE: ABOUT 10 S"))
    HudRenderer(ctx).draw(replace(hud, selected=-1), fb, ctx.screen)
    glfw.swap_buffers(window)
    glfw.poll_events()


def _save_screen(ctx: Any, path: str) -> None:
    import numpy as np

    from fightdemo.render.offscreen import save_png

    w, h = ctx.screen.viewport[2:]
    img = np.frombuffer(ctx.screen.read(viewport=(0, 0, w, h), components=3, alignment=1), np.uint8).reshape(h, w, 3)[
        ::-1
    ]
    save_png(path, img)
