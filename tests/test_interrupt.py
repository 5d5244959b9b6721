"""Ctrl-C (SIGINT) and SIGTERM: every command stops within 2 s, leaves no process, says what it kept, exits 130.

The command tests run the real ``fightdemo`` in a subprocess (its own session, so every process it started can be
found), wait until it is doing its work, signal it and check the exit status, the latency, the one line, the
processes left and the files kept.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest

from fightdemo import interrupt
from fightdemo.mocap.bvh import write_bvh
from tests.synthetic import canonical_bvh, walk_motion

ROOT = Path(__file__).resolve().parents[1]
LATENCY_S = 2.0


class Command:
    """``python -m fightdemo.cli ARGS`` in its own session, output to files (a full pipe never blocks it)."""

    def __init__(self, tmp: Path, *args: str) -> None:
        self.out, self.err = tmp / "stdout.txt", tmp / "stderr.txt"
        env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
        with self.out.open("wb") as o, self.err.open("wb") as e:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "fightdemo.cli", *args],
                cwd=ROOT,
                env=env,
                stdout=o,
                stderr=e,
                start_new_session=True,
            )

    def wait_for(self, ready, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while not ready():
            assert self.proc.poll() is None, f"ended before it was signalled: {self.err.read_text()[-2000:]}"
            assert time.monotonic() < deadline, "never got going"
            time.sleep(0.05)

    def interrupt(self, sig: int = signal.SIGINT) -> tuple[int, float, list[str]]:
        """Signal it; (exit status, seconds to exit, the lines of stderr after the signal)."""
        before = len(self.err.read_bytes())
        t0 = time.monotonic()
        os.kill(self.proc.pid, sig)
        try:
            rc = self.proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            pytest.fail(f"still running 10 s after {signal.Signals(sig).name}")
        latency = time.monotonic() - t0
        time.sleep(0.1)
        assert leftover(self.proc.pid) == [], "processes left behind"
        return rc, latency, self.err.read_bytes()[before:].decode(errors="replace").splitlines()


def leftover(session: int) -> list[int]:
    """Live processes of ``session`` (zombies aside)."""
    out = []
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            if os.getsid(int(name)) == session and Path("/proc", name, "stat").read_text().split(") ")[1][0] != "Z":
                out.append(int(name))
        except (OSError, IndexError):
            pass
    return out


def kept_line(lines: list[str], signame: str) -> str:
    found = [ln for ln in lines if ln.startswith("fightdemo: interrupted")]
    assert len(found) == 1, lines
    assert found[0].startswith(f"fightdemo: interrupted ({signame}); kept: ")
    assert not any("Traceback" in ln for ln in lines), lines
    return found[0]


# ---------------------------------------------------------------------------------------------- in process


def test_run_command_turns_a_signal_into_130_and_one_line(capsys):
    def work(args):
        interrupt.keep(lambda: "the frames so far")
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the signal lands here
        return 0

    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    assert interrupt.run_command(work, None) == interrupt.EXIT_INTERRUPTED
    assert capsys.readouterr().err == "fightdemo: interrupted (SIGTERM); kept: the frames so far\n"
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    assert interrupt.run_command(lambda args: 3, None) == 3  # and without a signal, the command's own status


def test_a_signal_a_compiled_call_wrapped_is_still_an_interrupt(capsys):
    def work(args):
        interrupt.keep(lambda: "the frames so far")
        try:
            raise interrupt.Interrupted(signal.SIGINT)
        except KeyboardInterrupt as e:  # what numba's dispatcher does with a signal that lands inside it
            raise SystemError("CPUDispatcher(<function character_pose>) returned a result with an exception set") from e

    assert interrupt.run_command(work, None) == interrupt.EXIT_INTERRUPTED
    assert capsys.readouterr().err == "fightdemo: interrupted (SIGINT); kept: the frames so far\n"

    def broken(args):
        raise SystemError("not an interrupt")

    with pytest.raises(SystemError, match="not an interrupt"):
        interrupt.run_command(broken, None)


def test_deferred_holds_a_signal_until_the_section_ends(capsys):
    done = []

    def work(args):
        with interrupt.deferred():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
            done.append(True)  # not interrupted inside
        time.sleep(5)
        return 0

    assert interrupt.run_command(work, None) == 130 and done == [True]
    assert "kept: nothing complete" in capsys.readouterr().err


def test_complete_lines_cuts_a_half_written_line(tmp_path):
    f = tmp_path / "x.jsonl"
    f.write_bytes(b'{"a": 1}\n{"a": 2}\n{"a"')
    assert interrupt.complete_lines(f) == 2 and f.read_bytes() == b'{"a": 1}\n{"a": 2}\n'
    assert interrupt.complete_lines(tmp_path / "missing") == 0


# ---------------------------------------------------------------------------------------------- commands


@pytest.fixture(scope="module")
def bvh_folder(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("bvh")
    write_bvh(folder / "walk_000.bvh", canonical_bvh(walk_motion(3.0, fps=120.0)))
    text = (folder / "walk_000.bvh").read_text()
    for i in range(1, 40):
        (folder / f"walk_{i:03d}.bvh").write_text(text)
    return folder


def _index(folder: Path) -> dict:
    try:
        return json.loads((folder / "index.json").read_text())
    except (OSError, ValueError):
        return {}


def test_import_interrupted_keeps_its_index_and_resumes(tmp_path, bvh_folder):
    out = tmp_path / "clips"
    cmd = Command(tmp_path, "data", "import", str(bvh_folder), "--out", str(out), "--jobs", "2", "--quiet")
    cmd.wait_for(lambda: len(list(out.glob("*.npz"))) >= 3)
    rc, latency, lines = cmd.interrupt(signal.SIGINT)
    assert rc == 130 and latency < LATENCY_S
    line = kept_line(lines, "SIGINT")
    index = _index(out)
    assert not index["complete"] and 0 < len(index["clips"]) < 40
    assert f"kept: {len(index['clips'])} clips and their index in {out}" in line
    assert all((out / f"{e['key']}.npz").is_file() for e in index["clips"])
    assert not list(out.glob("*.tmp"))
    first = {e["key"]: (out / f"{e['key']}.npz").stat().st_mtime_ns for e in index["clips"]}

    from fightdemo.mocap.library import import_library, library_status

    assert f"has {len(first)} clips" in library_status(out)  # what `data build` prints about it
    entries, errors = import_library([bvh_folder], out, jobs=1, progress=False)
    assert len(entries) == 40 and not errors and _index(out)["complete"] and library_status(out) is None
    assert all((out / f"{k}.npz").stat().st_mtime_ns == t for k, t in first.items())  # not imported again


def test_run_interrupted_keeps_complete_json_lines(tmp_path):
    out = tmp_path / "run.jsonl"
    cmd = Command(tmp_path, "run", "--random", "600", "--out", str(out))
    cmd.wait_for(lambda: out.is_file() and out.stat().st_size > 20000)
    rc, latency, lines = cmd.interrupt(signal.SIGINT)
    assert rc == 130 and latency < LATENCY_S
    data = out.read_bytes()
    rows = [json.loads(r) for r in data.splitlines()]
    assert data.endswith(b"\n") and rows
    assert f"kept: {len(rows)} complete JSON lines in {out}" in kept_line(lines, "SIGINT")


def test_train_interrupted_keeps_the_last_epoch_and_resumes(tmp_path):
    from tests.synthetic_dataset import make_dataset

    data = make_dataset(tmp_path / "data", clips=4, frames=40)
    out = tmp_path / "run"
    args = ["train", "generator", "--data", str(data), "--out", str(out), "--experts", "2", "--hidden", "16"]
    args += ["--gating-hidden", "8", "--batch", "32", "--threads", "1", "--no-progress"]
    cmd = Command(tmp_path, *args, "--epochs", "100000")
    cmd.wait_for(lambda: (out / "log.jsonl").is_file() and (out / "log.jsonl").read_text().count("\n") >= 1)
    rc, latency, lines = cmd.interrupt(signal.SIGTERM)
    assert rc == 130 and latency < LATENCY_S
    line = kept_line(lines, "SIGTERM")
    assert f"kept: {out / 'last.pt'}, the checkpoint of epoch " in line and "--resume" in line
    epoch = int(line.split("the checkpoint of epoch ")[1].split()[0])
    assert epoch >= 1 and not list(out.glob("*.tmp"))
    from fightdemo.nets.train import TrainConfig, train_network

    cfg = TrainConfig(
        data=str(data), out=str(out), experts=2, hidden=16, gating_hidden=8, batch=32, threads=1, progress=False
    )
    r = train_network(replace(cfg, epochs=epoch + 1, resume=True))
    assert [h["epoch"] for h in r["history"]] == list(range(1, epoch + 2))


def test_soak_interrupted_says_nothing_was_kept(tmp_path):
    cmd = Command(tmp_path, "soak", "--seconds", "600")
    cmd.wait_for(lambda: "frame/s" in cmd.err.read_text(errors="replace"))
    rc, latency, lines = cmd.interrupt(signal.SIGINT)
    assert rc == 130 and latency < LATENCY_S
    assert kept_line(lines, "SIGINT").endswith("kept: nothing complete (the command had not finished)")  # the default


def test_record_interrupted_leaves_a_playable_video(tmp_path):
    from fightdemo.render.offscreen import create_context

    try:
        create_context().release()
    except Exception as e:
        pytest.skip(f"no EGL OpenGL 3.3 context: {e}")
    import imageio_ffmpeg

    out = tmp_path / "fight.mp4"
    cmd = Command(tmp_path, "record", "--script", "assets/scripts/showcase.toml", "--out", str(out), "--size", "64x36")
    cmd.wait_for(lambda: "step 31/" in cmd.err.read_text(errors="replace"))
    rc, latency, lines = cmd.interrupt(signal.SIGINT)
    assert rc == 130 and latency < LATENCY_S
    line = kept_line(lines, "SIGINT")
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames >= 31 and f"kept: a playable video of the {frames} frames so far: {out}" in line
    first = next(imageio_ffmpeg.read_frames(str(out)))  # decodes
    assert isinstance(first, dict) and first["size"] == (64, 36)
