"""The runtime builds the networks' inputs exactly as the training features do."""

import json
from pathlib import Path

import numpy as np
import pytest

from fightdemo.character import CharacterState, FootLock, History, generator_input
from fightdemo.control.locomotion import LocomotionState, locomotion_input
from fightdemo.control.locomotion_data import clip_phases, locomotion_pairs
from fightdemo.features import KEY_INDEX, control_series, generator_pairs, pose, world_frames
from fightdemo.layering import Series
from fightdemo.layout import FUTURE_SAMPLES, GENERATOR_INPUT, LOCOMOTION_INPUT, PRESENT
from tests.synthetic import walk_motion


def _state_at(f, i: int) -> CharacterState:
    rows = np.arange(i - 30, i + 1)
    keys = np.concatenate(
        [f.pos[rows][:, KEY_INDEX], f.fwd[rows][:, KEY_INDEX], f.up[rows][:, KEY_INDEX], f.vel[rows][:, KEY_INDEX]],
        axis=-1,
    )
    history = History(f.root.pos[rows], f.root.yaw[rows], f.root_vel[rows], f.length[rows], keys)
    feet = FootLock(np.zeros((2, 3)), np.zeros(2), np.zeros(2, bool), np.zeros(2, bool))
    return CharacterState(
        f.root.pos[i], float(f.root.yaw[i]), np.zeros((21, 4)), f.pos[i], pose(f, np.array([i]))[0], feet, history, i
    )


def test_runtime_generator_input_matches_training_features():
    m = walk_motion(5.0, speed=1.3)
    x, _ = generator_pairs(m)
    f = world_frames(m)
    for i in (40, 77, 101):
        root, keys = control_series(f, np.array([i + 1]), np.array([i]))
        future = Series(root[0, PRESENT:], keys[0, PRESENT:])
        xr = generator_input(_state_at(f, i), future)
        for part in GENERATOR_INPUT.parts:
            assert np.allclose(GENERATOR_INPUT.get(xr, part.name), GENERATOR_INPUT.get(x[i], part.name), atol=1e-4), (
                part.name
            )


def test_runtime_locomotion_input_matches_training_features():
    m = walk_motion(5.0, speed=1.3)
    x, _ = locomotion_pairs(m)
    f = world_frames(m)
    vectors, _ = clip_phases(f)
    i = 80
    loco = LocomotionState(
        facing_goal=0.0, phase_history=vectors[i - 30 : i + 1], phase_future=vectors[i + 5 : i + 31 : 5]
    )
    root, _ = control_series(f, np.array([i]), np.array([i]))
    xr = locomotion_input(_state_at(f, i), loco, root[0, PRESENT : PRESENT + FUTURE_SAMPLES])
    for part in LOCOMOTION_INPUT.parts:
        assert np.allclose(LOCOMOTION_INPUT.get(xr, part.name), LOCOMOTION_INPUT.get(x[i], part.name), atol=1e-4), (
            part.name
        )


def test_headless_run_on_the_shipped_models(tmp_path):
    """A fresh clone plays: the models in models/ load and drive a scripted fighter (JSON lines, BVH)."""
    import json

    from fightdemo.cli import main
    from fightdemo.mocap.bvh import read_bvh

    out, bvh = tmp_path / "run.jsonl", tmp_path / "run.bvh"
    assert (
        main(
            [
                "run",
                "--script",
                "assets/scripts/walk_punch.toml",
                "--frames",
                "45",
                "--out",
                str(out),
                "--export-bvh",
                str(bvh),
            ]
        )
        == 0
    )
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(rows) == 45 and set(rows[0]["ms"]) == {
        "logic",
        "modules",
        "layering",
        "inference",
        "character",
        "collisions",
    }
    walked = np.hypot(*np.subtract(rows[-1]["fighters"][0]["root"], rows[0]["fighters"][0]["root"]))
    assert walked > 0.2  # the script walks forward from the first frame
    assert all(r["fighters"][0]["head_height"] > r["fighters"][0]["hips_height"] for r in rows)
    motion = read_bvh(bvh)
    assert motion.frames == 45 and motion.names[0] == "Hips" and abs(motion.fps - 30) < 1e-6


def test_two_fighters_run_and_attacks_blend_out(tmp_path):
    import json

    from fightdemo.game.fighter import new_fighter
    from fightdemo.game.models import load_models
    from fightdemo.game.runner import run
    from fightdemo.game.sim import step
    from fightdemo.input.command import Command
    from fightdemo.input.script import ScriptInput

    models = load_models(threads=1)
    summary = run(ScriptInput("assets/scripts/showcase.toml"), models, frames=3, out=tmp_path / "two.jsonl")
    rows = [json.loads(line) for line in (tmp_path / "two.jsonl").read_text().splitlines()]
    assert summary["fighters"] == 2 and len(rows) == 3 and len(rows[0]["fighters"]) == 2
    fs = [new_fighter(models)]
    weights = []
    for frame in range(90):
        fs, info = step(fs, [Command(punch=frame == 0)], models)
        weights.append(info.behaviours[0].get("punch", 0.0))
    peak = int(np.argmax(weights))
    after = weights[peak:]
    ends = next(i for i, w in enumerate(after) if w == 0.0)
    assert max(weights) == 1.0 and ends > 2  # the punch's layer ramps out over several frames, not at once
    assert all(a >= b for a, b in zip(after[:ends], after[1:ends], strict=False))
    assert "punch" not in fs[0].attacks  # and leaves once its weight is 0


def test_cli_refuses_a_corrupt_model_with_a_message(tmp_path, capsys):
    import shutil

    from fightdemo.cli import main

    for name in ("generator.onnx", "generator.json", "locomotion.onnx", "locomotion.json", "clips.npz", "clips.json"):
        shutil.copy(f"models/{name}", tmp_path / name)
    (tmp_path / "generator.onnx").write_bytes(b"not a model")
    assert main(["run", "--script", "assets/scripts/walk_punch.toml", "--frames", "2", "--models", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "generator.onnx" in err and "Traceback" not in err


def test_sim_bench_alternates_rounds_and_reports_every_stage():
    from fightdemo.evals.bench_sim import bench_sims, format_sim
    from fightdemo.game.models import load_models
    from fightdemo.game.sim import STAGES

    res = bench_sims(load_models(threads=1), (1, 2), rounds=2, frames=6, warmup=3, matches=(1, 2), match_frames=3)
    rows = res["fighters"]
    assert [r["fighters"] for r in rows] == [1, 2] and res["baseline"] is None
    for r in rows:
        assert r["steps"] == 12 and r["rounds"] == 2  # warm-up steps are not counted
        assert set(r["stages_median_ms"]) == set(STAGES)
        assert r["step_median_ms"] > 0 and r["generator_alone_ms"] > 0 and r["locomotion_alone_ms"] > 0
        assert r["step_over_calls"] == r["step_median_ms"] / (r["generator_alone_ms"] + r["locomotion_alone_ms"])
        # the replayed steps follow the same motion, so the split into network calls and the rest is of the same steps
        assert r["replay_same_motion"] and r["without_networks_ms"] > 0
        assert r["networks_in_loop_ms"] == r["step_median_ms"] - r["without_networks_ms"]
        assert r["cpu_over_wall"] == r["step_cpu_median_ms"] / r["step_median_ms"]
        assert r["cpu_step_over_calls"] == r["step_cpu_median_ms"] / r["calls_alone_cpu_ms"]
        assert 0 < r["without_networks_cpu_ms"]
        # the calls again, each pair after as long a busy-wait as the step's time without them
        assert 0 < r["wait_ms"] and r["calls_after_wait_ms"] > 0
        assert r["after_wait_over_alone"] == r["calls_after_wait_ms"] / r["calls_alone_ms"]
    one, two = res["matches"]
    assert (one["matches"], two["matches"], two["fighters"], two["steps"]) == (1, 2, 4, 6)
    assert "added_match_ms" not in one
    assert two["added_match_ms"] == two["step_median_ms"] - one["step_median_ms"]
    assert two["network_share_ms"] == two["calls_alone_ms"] / 2
    rb = res["rollback"]  # restore 4 frames back and re-simulate them, every frame once 4 snapshots exist
    assert rb["frames_back"] == 4 and rb["rollbacks"] == 6 and rb["same_state"] and rb["snapshot_bytes"] > 10_000
    assert rb["rollback_over_steps"] == rb["rollback_median_ms"] / (4 * rb["step_median_ms"])
    assert {"load_before", "load_after", "busy"} <= rows[0].keys() and "load_max" in rb and "loads" in res["host"]
    text = format_sim(res)
    assert "restore the capture 4 frames back" in text and "host load average" in text
    assert "12 steps per row in 2 alternating rounds" in text and "WARNING" not in text
    from fightdemo.evals.bench import show_sim, sim_record

    assert show_sim(json.loads(json.dumps(sim_record(res)))) == text  # the docs' tables come from the JSON
    assert text.count("stage medians") == 2 and text.count("CPU time") == 2 and "matches stepped together" in text
    assert text.count("of busy-waiting") == 2
    res["baseline_matches"] = [dict(two, code="abc1234")]  # a baseline's match rows print under this code's
    assert format_sim(res).count("abc1234") == 1


def test_startup_line_marks_the_goal():
    from fightdemo.evals.bench_startup import format_startup

    r = {"warm_s": 2.5, "warm_cpu_s": 1.9, "warm_runs_s": [2.4, 2.5, 2.9], "cold_s": 30.0, "cold_cpu_s": 17.0}
    assert "warm 2.50 s (median of 2.40, 2.50, 2.90; within the 3 s goal" in format_startup(r | {"goal_s": 3.0})
    assert "OVER the 2 s goal" in format_startup(r | {"goal_s": 2.0})
    assert "first start" not in format_startup(r | {"goal_s": 2.0})  # a run saved before the shipped kernels
    first = r | {"goal_s": 1.5, "first_s": 1.4, "first_cpu_s": 1.2, "first_goal_s": 5.0}
    assert "first start after an install 1.40 s (the shipped compiled kernels; within the 5 s goal" in format_startup(
        first
    )
    assert "OVER the 5 s goal" in format_startup(first | {"first_s": 6.0})


def test_sim_bench_baseline_rows_take_the_median_of_its_rounds(tmp_path):
    """The baseline's fighter rows are the medians of its rounds; its matches step in a process of its own, on the
    baseline checkout's code (here this checkout), block by block."""
    from fightdemo.evals.bench_sim import _baseline_rows, _BaselineMatches

    def fighter(step):
        return {
            "step_median_ms": step,
            "step_p95_ms": step + 1,
            "step_cpu_median_ms": step,
            "generator_alone_ms": 0.4,
            "locomotion_alone_ms": 0.1,
            "without_networks_ms": step / 2,
            "steps": 10,
        }

    (f2,) = _baseline_rows([{"fighters": {2: fighter(s)}} for s in (1.0, 2.0, 3.0)], tmp_path)
    assert f2["step_median_ms"] == 2.0 and f2["step_over_calls"] == 2.0 / 0.5 and f2["code"] == tmp_path.name
    worker = _BaselineMatches(Path(__file__).resolve().parents[1])
    try:
        first, more = worker.steps(2, 3), worker.steps(2, 2)  # the second block goes on from the first
        assert len(first) == 3 and len(more) == 2 and all(wall > 0 and cpu >= 0 for wall, cpu in first + more)
    finally:
        worker.close()
    # a checkout whose step does not load: the error says why
    (tmp_path / "fightdemo").mkdir()
    (tmp_path / "fightdemo" / "__init__.py").write_text("raise ImportError('a broken checkout')\n")
    with pytest.raises(ValueError, match="its matches stopped.*a broken checkout"):
        _BaselineMatches(tmp_path)
