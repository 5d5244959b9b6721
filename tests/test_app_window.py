"""``fightdemo play`` without a display: one clear line and exit code 3, no traceback; with Xvfb, a short windowed
run."""

import os
import shutil
import subprocess
import sys
import time

import pytest

from fightdemo.app.play import EXIT_NO_DISPLAY, merge_commands, play
from fightdemo.app.window import NoDisplay, display_available, open_window
from fightdemo.input.command import Command


def test_play_without_display_prints_one_line(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert play() == EXIT_NO_DISPLAY
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot open a window" in err[0] and "fightdemo record" in err[0]


def test_cli_play_with_unreachable_display_exits_cleanly():
    env = {**os.environ, "DISPLAY": ":987"}
    env.pop("WAYLAND_DISPLAY", None)
    p = subprocess.run(
        [sys.executable, "-m", "fightdemo.cli", "play"], env=env, capture_output=True, text=True, timeout=60
    )
    assert p.returncode == EXIT_NO_DISPLAY
    assert "Traceback" not in p.stderr and "cannot open a window" in p.stderr and ":987" in p.stderr


def test_open_window_reports_glfw_reason():
    class FakeGlfw:
        def set_error_callback(self, cb):
            self.cb = cb

        def init(self):
            self.cb(65550, b"X11: The DISPLAY environment variable is missing")
            return False

    with pytest.raises(NoDisplay, match="DISPLAY environment variable is missing"):
        open_window((640, 480), "t", glfw=FakeGlfw())
    assert (
        display_available({}, "linux")
        and display_available({"DISPLAY": ":0"}, "linux") is None
        and display_available({}, "win32") is None
    )


def test_merge_commands_prefers_pads():
    class Pads:
        def assignment(self):
            return {1: None, 2: 0}

        def command(self, k):
            return Command(move=(0.0, -1.0))

    class Keys:
        def command(self, k):
            return Command(move=(1.0, 0.0))

    a, b = merge_commands(2, Keys(), Pads())
    assert a.move == (1.0, 0.0) and b.move == (0.0, -1.0)
    a, b = merge_commands(2, Keys(), Pads(), keyboard_enabled=False)
    assert a == Command.idle() and b.move == (0.0, -1.0)

    class NoPads:
        def assignment(self):
            return {1: None, 2: None}

    a, b = merge_commands(2, Keys(), NoPads(), players=1)  # one person: fighter 2 is the opponent AI
    assert a.move == (1.0, 0.0) and not a.ai and b.ai
    a, b = merge_commands(2, Keys(), Pads(), players=1)  # until a second pad is plugged in
    assert b.move == (0.0, -1.0) and not b.ai
    assert all(c.ai for c in merge_commands(2, Keys(), NoPads(), players=0))


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="needs Xvfb (apt install xvfb) for a real glfw window")
def test_play_window_under_xvfb(tmp_path):
    from tests.test_render_gl import blue_mask, red_mask

    shot = tmp_path / "play.png"
    cmd = [
        "xvfb-run",
        "-a",
        "-s",
        "-screen 0 960x540x24",
        sys.executable,
        "-m",
        "fightdemo.cli",
        "play",
        "--size",
        "960x540",
        "--frames",
        "12",
        "--no-vsync",
        "--designer",
        "--skip-title",
        "--screenshot",
        str(shot),
    ]
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = {**os.environ, "PYTHONPATH": root + os.pathsep + os.environ.get("PYTHONPATH", "")}
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=240, cwd=tmp_path, env=env)
    assert p.returncode == 0, p.stderr[-2000:]
    assert not (tmp_path / "imgui.ini").exists()  # the window leaves no imgui settings file behind
    assert "Traceback" not in p.stderr and "played 12 frames" in p.stdout
    img = _read_png(shot)
    assert img.shape == (540, 960, 3)
    assert red_mask(img).sum() + blue_mask(img).sum() > 2000  # fighters drawn
    panel = img[30:300, 20:300].astype(int)
    assert (panel.max(axis=2) < 60).mean() > 0.3  # the dark designer panel is on top, left


def _read_png(path):
    import struct
    import zlib

    import numpy as np

    data = path.read_bytes()
    i, idat, w, h = 8, b"", 0, 0
    while i < len(data):
        n, tag = struct.unpack(">I", data[i : i + 4])[0], data[i + 4 : i + 8]
        if tag == b"IHDR":
            w, h = struct.unpack(">II", data[i + 8 : i + 16])
        elif tag == b"IDAT":
            idat += data[i + 8 : i + 8 + n]
        i += 12 + n
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, -1)
    assert (raw[:, 0] == 0).all()  # encode_png writes filter type 0 only
    return raw[:, 1:].reshape(h, w, 3)


def test_pad_camera_buttons():
    from fightdemo.app.play import pad_camera
    from fightdemo.input.gamepad import GamepadState

    held = [0] * 15
    held[5] = held[11] = 1  # right bumper, d-pad up
    d_yaw, zoom = pad_camera([GamepadState(buttons=tuple(held)), None], dt=0.5)
    assert d_yaw == 0.75 and zoom == 0.5**0.5
    assert pad_camera([GamepadState()], dt=0.5) == (0.0, 1.0)


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="needs Xvfb (apt install xvfb) for a real glfw window")
def test_play_shows_the_player_hud_without_the_designer_panel_and_saves_a_replay(tmp_path):
    import numpy as np

    from fightdemo.input.script import ScriptInput

    shot, replay = tmp_path / "play.png", tmp_path / "replay.toml"
    cmd = [
        "xvfb-run", "-a", "-s", "-screen 0 960x540x24", sys.executable, "-m", "fightdemo.cli", "play",
        "--size", "960x540", "--frames", "14", "--no-vsync", "--skip-title", "--screenshot", str(shot),
        "--save-replay", str(replay),
    ]  # fmt: skip
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = {**os.environ, "PYTHONPATH": root + os.pathsep + os.environ.get("PYTHONPATH", "")}
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=240, cwd=tmp_path, env=env)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "fps (frames after the first 10)" in p.stdout and "per frame (smoothed ms): simulation" in p.stdout
    img = _read_png(shot).astype(int)
    bar = np.abs(img[20:50] - [250, 209, 46]).max(axis=2) <= 12  # the health bars' yellow, in the top strip
    assert bar[:, :480].sum() > 2000 and bar[:, 480:].sum() > 2000
    assert (img[30:300, 20:300].max(axis=2) < 60).mean() < 0.1  # no designer panel
    assert ScriptInput(replay).frames >= 1


def _xvfb() -> tuple[subprocess.Popen, str]:
    """A private Xvfb server and its display (``-displayfd``: the first free number)."""
    import select

    r, w = os.pipe()
    server = subprocess.Popen(
        ["Xvfb", "-displayfd", str(w), "-screen", "0", "640x360x24", "-nolisten", "tcp"],
        pass_fds=(w,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(w)
    number = b""
    while not number.endswith(b"\n"):  # the whole line: closing the pipe before it is written stops the server
        chunk = os.read(r, 16) if select.select([r], [], [], 20)[0] else b""
        if not chunk:
            server.kill()
            pytest.fail("Xvfb did not start")
        number += chunk
    os.close(r)
    return server, ":" + number.decode().strip()


@pytest.mark.skipif(
    shutil.which("Xvfb") is None or shutil.which("xdotool") is None,
    reason="needs Xvfb and xdotool (apt install xvfb xdotool) to type into a real glfw window",
)
def test_quick_key_taps_reach_the_menus_and_the_fighters_under_xvfb(tmp_path):
    """``xdotool key`` presses and releases within a few ms, between two frames: Enter on the title (which opens on
    FIGHT) starts the match, each J tap is one punch press in the replay, and Esc, Up, Enter quit from the pause
    menu."""
    from fightdemo.input.command import pressed
    from fightdemo.input.script import ScriptInput

    (tmp_path / "rules.toml").write_text("[match]\nintro_seconds = 0.0\n")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    server, display = _xvfb()
    env = {**os.environ, "DISPLAY": display, "PYTHONPATH": root + os.pathsep + os.environ.get("PYTHONPATH", "")}
    env.pop("WAYLAND_DISPLAY", None)
    cmd = [sys.executable, "-m", "fightdemo.cli", "play", "--size", "480x270", "--no-vsync"]
    cmd += ["--rules", "rules.toml", "--save-replay", "replay.toml"]
    game = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def xdotool(*args: str) -> str:
        return subprocess.run(["xdotool", *args], env=env, capture_output=True, text=True, timeout=30).stdout.strip()

    try:
        window = xdotool("search", "--sync", "--onlyvisible", "--name", "fightdemo")
        xdotool("windowfocus", window)
        time.sleep(2.0)  # the models load after the window opens; then the loop polls every frame
        for key, wait in [("Return", 0.6), ("j", 0.35), ("j", 0.35), ("j", 0.35), ("Escape", 0.3), ("Up", 0.3)]:
            xdotool("key", key)
            time.sleep(wait)
        xdotool("key", "Return")
        out, err = game.communicate(timeout=30)
    finally:
        if game.poll() is None:
            game.kill()
            game.wait()
        server.terminate()
        server.wait()
    assert game.returncode == 0 and "Traceback" not in err, err[-2000:]
    replay = ScriptInput(tmp_path / "replay.toml")
    punches = [
        f for f in range(replay.frames) if pressed(replay.command(1, f - 1) if f else None, replay.command(1, f)).punch
    ]
    assert len(punches) == 3, (punches, out)


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="needs Xvfb (apt install xvfb) for a real glfw window")
def test_online_match_in_the_window_against_a_scripted_peer(tmp_path):
    """``play --host`` under Xvfb, a headless scripted joiner through an emulated 100 ms link: they connect, play with
    rollbacks and compare checksums; the window reports the netplay line and its fps."""
    from fightdemo.net.headless import free_port

    port = free_port()
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = {**os.environ, "PYTHONPATH": root + os.pathsep + os.environ.get("PYTHONPATH", "")}
    link = ["--rtt-ms", "100", "--jitter-ms", "20", "--loss", "0.05"]
    join = subprocess.Popen(  # first: it says HELLO for 10 s, while the window opens and loads the models
        [sys.executable, "-m", "fightdemo.net.headless", "join", "--address", f"127.0.0.1:{port}", "--script",
         "walk_punch", "--timeout", "90", "--json", str(tmp_path / "join.json"), *link, "--link-seed", "1"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    host = subprocess.run(
        ["xvfb-run", "-a", "-s", "-screen 0 640x360x24", sys.executable, "-m", "fightdemo.cli", "play", "--size",
         "640x360", "--host", str(port), "--frames", "900", *link],
        capture_output=True, text=True, cwd=tmp_path, env=env, timeout=180,
    )  # fmt: skip
    out, err = host.stdout, host.stderr
    join_err = join.communicate(timeout=120)[1]
    assert host.returncode == 0, err[-2000:]
    assert "joined" in out and "netplay: playing;" in err, out + err[-2000:] + join_err[-2000:]
    assert "checksums compared" in err and "0 packets dropped" in err
    assert "netplay tick" in out and "fps (frames after the first 10)" in out
    assert "the other player left" in join_err or "connection lost" in join_err  # the window closed first
