"""Tests of fightdemo.nets: MoE, training (resume, DDP), export parity, runtime checks, evaluation, bench; generator and
locomotion networks."""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from fightdemo.cli import build_parser
from fightdemo.evals.generator import (
    EvalConfig,
    OnnxModel,
    TorchModel,
    axes_to_matrix,
    category,
    evaluate_generators,
    pose_deviation,
    rollout,
)
from fightdemo.layout import GENERATOR_INPUT, GENERATOR_OUTPUT, LOCOMOTION_INPUT, LOCOMOTION_OUTPUT, NETWORKS
from fightdemo.nets import data as D
from fightdemo.nets.export import export_checkpoint, export_generator
from fightdemo.nets.generator import atomic_save, load_checkpoint, load_generator
from fightdemo.nets.moe import ExpertLinear, MoE, MoEConfig
from fightdemo.nets.runtime import (
    GeneratorRuntime,
    ModelError,
    ModelRuntime,
    load_generator_model,
    load_model,
    sidecar_path,
)
from fightdemo.nets.train import TrainConfig, train_generator, train_network

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_dataset import make_dataset  # noqa: E402

torch.set_num_threads(1)
TINY = {"experts": 4, "hidden": 48, "gating_hidden": 16, "threads": 1, "progress": False}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("data"), clips=8, frames=80)


@pytest.fixture(scope="module")
def loco_dataset(tmp_path_factory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("loco_data"), clips=6, frames=60, network="locomotion")


@pytest.fixture(scope="module")
def loco_run(loco_dataset, tmp_path_factory) -> Path:
    """A tiny locomotion MoE trained through the CLI (`train locomotion`)."""
    out = tmp_path_factory.mktemp("loco_runs") / "moe"
    args = _parser().parse_args(
        [
            "train",
            "locomotion",
            "--data",
            str(loco_dataset),
            "--out",
            str(out),
            "--experts",
            "4",
            "--hidden",
            "48",
            "--gating-hidden",
            "16",
            "--dropout",
            "0",
            "--epochs",
            "8",
            "--batch",
            "32",
            "--lr",
            "3e-3",
            "--restart-period",
            "100",
            "--threads",
            "1",
            "--no-progress",
        ]
    )
    assert args.func(args) == 0
    return out


@pytest.fixture(scope="module")
def runs(dataset, tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("runs")
    out = {}
    for kind in ("moe", "mlp", "lstm"):
        train_generator(
            TrainConfig(data=str(dataset), out=str(root / kind), model=kind, epochs=3, batch=64, lr=3e-3, **TINY)
        )
        out[kind] = root / kind
    return out


def test_output_blending_equals_weight_blending():
    torch.manual_seed(0)
    a = ExpertLinear(37, 23, 5, mode="outputs")
    b = ExpertLinear(37, 23, 5, mode="weights")
    b.load_state_dict(a.state_dict())
    x = torch.randn(11, 37, dtype=torch.float64)
    g = torch.softmax(torch.randn(11, 5, dtype=torch.float64), -1)
    a, b = a.double(), b.double()
    explicit = torch.stack(
        [x[i] @ (g[i, :, None, None] * a.weight.permute(1, 0, 2)).sum(0) + g[i] @ a.bias for i in range(11)]
    )
    assert torch.allclose(a(x, g), explicit, atol=1e-12)
    assert torch.allclose(b(x, g), explicit, atol=1e-12)
    cfg = MoEConfig(n_in=40, n_out=9, gating_slice=(30, 40), experts=3, hidden=16, gating_hidden=8, dropout=0.0)
    m1 = MoE(cfg).eval()
    m2 = MoE(MoEConfig(**{**cfg.to_json(), "blend": "weights"})).eval()
    m2.load_state_dict(m1.state_dict())
    x = torch.randn(6, 40)
    assert torch.allclose(m1(x)[0], m2(x)[0], atol=1e-5)
    assert torch.allclose(m1(x)[1].sum(-1), torch.ones(6))


def test_split_holds_out_mirrors_and_is_deterministic(dataset):
    clips = D.open_dataset(dataset).clips
    train, val = D.split_clips(clips, 0.08)
    assert val and train and not set(train) & set(val)
    assert D.split_clips(clips, 0.08) == (train, val)
    val_groups = {D.clip_group(clips[i]) for i in val}
    assert all(D.clip_group(clips[i]) not in val_groups for i in train)
    assert any(clips[i]["mirrored"] for i in val) and any(not clips[i]["mirrored"] for i in val)


def test_dataset_layout_mismatch_refused(dataset, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(dataset, bad)
    meta = json.loads((bad / "meta.json").read_text())
    meta["layouts"]["input"]["parts"][0]["shape"] = [12, 8]
    (bad / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(D.DataError, match="layout"):
        D.open_dataset(bad)


def test_moe_overfits_tiny_dataset(dataset, tmp_path):
    r = train_generator(
        TrainConfig(
            data=str(dataset),
            out=str(tmp_path / "fit"),
            model="moe",
            epochs=12,
            batch=32,
            lr=3e-3,
            dropout=0.0,
            restart_period=100,
            **TINY,
        )
    )
    first, last = r["history"][0]["train_loss"], r["history"][-1]["train_loss"]
    assert last < first / 10, (first, last)
    assert r["history"][-1]["val_loss"] < 0.2
    assert (tmp_path / "fit" / "best.pt").exists() and (tmp_path / "fit" / "log.jsonl").exists()


def test_resume_is_bit_for_bit(dataset, tmp_path):
    kw = dict(data=str(dataset), model="moe", batch=48, lr=2e-3, restart_period=1, restart_mult=2, subset=0.5, **TINY)
    full = train_generator(TrainConfig(out=str(tmp_path / "full"), epochs=3, **kw))
    train_generator(TrainConfig(out=str(tmp_path / "part"), epochs=2, **kw))
    resumed = train_generator(TrainConfig(out=str(tmp_path / "part"), epochs=3, resume=True, **kw))
    assert [h["train_loss"] for h in full["history"]] == [h["train_loss"] for h in resumed["history"]]
    assert [h["val_loss"] for h in full["history"]] == [h["val_loss"] for h in resumed["history"]]
    a = torch.load(tmp_path / "full" / "last.pt", weights_only=False)
    b = torch.load(tmp_path / "part" / "last.pt", weights_only=False)
    for k in a["model"]:
        assert torch.equal(a["model"][k], b["model"][k]), k
    assert a["scheduler"]["last_epoch"] == b["scheduler"]["last_epoch"]


def test_lstm_checkpoint_is_stateful(runs):
    gen = load_generator(runs["lstm"])
    assert gen.stateful and gen.kind == "lstm"
    x = torch.zeros(2, 5, GENERATOR_INPUT.size)
    y, _, (h, c) = gen(x)
    assert y.shape == (2, 5, GENERATOR_OUTPUT.size) and h.shape == (1, 2, gen.config["hidden"])


@pytest.mark.parametrize("kind", ["moe", "mlp", "lstm"])
def test_export_parity(runs, tmp_path, kind):
    path = tmp_path / f"{kind}.onnx"
    meta = export_generator(runs[kind], path)
    assert meta["layouts"]["input"] == GENERATOR_INPUT.to_json() and "CC BY-NC 4.0" in meta["licence"]
    assert (
        meta["network"] == "generator" and meta["export_parity_max_abs"] < 1e-4
    )  # parity measured in eval mode (no dropout)
    rt = GeneratorRuntime(path)
    gen = load_generator(runs[kind])
    X = np.load(Path(load_checkpoint(runs[kind])["dataset"]["path"]) / "X.npy")
    x = X[[3, 50, 120]] * 1.1  # raw inputs, a bit off the data
    for step in range(2):  # second step exercises the LSTM state carried by the runtime
        y, g = rt.run(x)
        with torch.no_grad():
            if kind == "lstm":
                yt, _, _ = gen(torch.from_numpy(np.stack([x, x], 1)))
                yt = yt[:, step].numpy()
            else:
                yt, gt, _ = gen(torch.from_numpy(x))
                yt = yt.numpy()
        np.testing.assert_allclose(y, yt, atol=1e-4, rtol=1e-4)
    if kind == "moe":
        np.testing.assert_allclose(g, gt.numpy(), atol=1e-5)
        assert g.shape == (3, 4)
    else:
        assert g is None
    y1, _ = rt.run(x[0])
    assert y1.shape == (GENERATOR_OUTPUT.size,)


def test_half_weight_export_halves_the_file_and_keeps_parity(runs, tmp_path):
    from fightdemo.nets.export import round_weights_to_half

    full, half = tmp_path / "full.onnx", tmp_path / "half.onnx"
    export_generator(runs["moe"], full)
    meta = export_generator(runs["moe"], half, half_weights=True)
    assert half.stat().st_size < 0.6 * full.stat().st_size and meta["weights"].startswith("float16")
    assert meta["export_parity_max_abs"] < 1e-5  # same arithmetic as torch with the rounded weights
    X = np.load(Path(load_checkpoint(runs["moe"])["dataset"]["path"]) / "X.npy")[[3, 50]]
    y, _ = GeneratorRuntime(half).run(X)
    with torch.no_grad():
        ref = round_weights_to_half(load_generator(runs["moe"]))(torch.from_numpy(X))[0].numpy()
    np.testing.assert_allclose(y, ref, atol=1e-4, rtol=1e-4)


def test_int8_export_quarters_the_weights_and_stays_close(runs, tmp_path):
    full, q = tmp_path / "full.onnx", tmp_path / "q.onnx"
    export_generator(runs["moe"], full)
    meta = export_generator(runs["moe"], q, int8=True)
    assert q.stat().st_size < 0.4 * full.stat().st_size and meta["weights"].startswith("int8")
    X = np.load(Path(load_checkpoint(runs["moe"])["dataset"]["path"]) / "X.npy")[:64]
    y, g = GeneratorRuntime(q).run(X)
    yf, gf = GeneratorRuntime(full).run(X)
    scale = np.abs(yf).mean()
    assert np.abs(y - yf).mean() < 0.05 * scale  # quantisation error small against the outputs' size
    assert meta["quantised_deviation_mean_abs"] > 0  # it is a different model, and the sidecar says by how much
    assert np.allclose(g.sum(-1), 1, atol=1e-5)
    with pytest.raises(ValueError, match="one of"):
        export_generator(runs["moe"], q, half_weights=True, int8=True)
    q4 = tmp_path / "q4.onnx"
    meta = export_generator(runs["moe"], q4, int4=True)
    assert q4.stat().st_size < 0.25 * full.stat().st_size and meta["weights"].startswith("int4")
    y4, _ = GeneratorRuntime(q4).run(X)
    assert np.abs(y4 - yf).mean() < 0.05 * scale


@pytest.mark.parametrize("network", ["generator", "locomotion"])
def test_runtime_refuses_bad_models(runs, loco_run, tmp_path, network):
    good = tmp_path / "g.onnx"
    export_checkpoint(runs["mlp"] if network == "generator" else loco_run, good, check=False)
    load = GeneratorRuntime if network == "generator" else (lambda p: load_model(p, network))
    load(good)

    def variant(name: str) -> Path:
        p = tmp_path / f"{name}.onnx"
        shutil.copy(good, p)
        shutil.copy(sidecar_path(good), sidecar_path(p))
        return p

    p = variant("layout")
    meta = json.loads(sidecar_path(p).read_text())
    meta["layouts"]["output"]["parts"][1]["shape"][0] += 1
    meta["layouts"]["output"]["size"] += 1
    sidecar_path(p).write_text(json.dumps(meta))
    with pytest.raises(ModelError, match="output layout differs"):
        load(p)

    p = variant("nosidecar")
    sidecar_path(p).unlink()
    with pytest.raises(ModelError, match="sidecar .* is missing"):
        load(p)

    p = variant("truncated")
    p.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(ModelError, match="sha256"):
        load(p)
    meta = json.loads(sidecar_path(p).read_text())
    from fightdemo.nets.runtime import sha256_file

    meta["sha256"] = sha256_file(p)  # consistent hash: the ONNX parser must catch it
    sidecar_path(p).write_text(json.dumps(meta))
    with pytest.raises(ModelError, match="onnxruntime cannot load"):
        load(p)

    p = variant("othernet")
    meta = json.loads(sidecar_path(p).read_text())
    other = next(n for n in NETWORKS if n != network)
    meta["network"] = other  # layouts still this network's: the name alone is refused
    sidecar_path(p).write_text(json.dumps(meta))
    with pytest.raises(ModelError, match=f"this is a {other} model, not a {network} model"):
        load(p)


def test_runtime_does_not_import_torch(runs, tmp_path):
    path = tmp_path / "m.onnx"
    export_generator(runs["moe"], path, check=False)
    code = (
        "import sys, numpy as np\nfrom fightdemo.nets.runtime import load_generator_model\n"
        f"m = load_generator_model({str(path)!r})\ny, g = m.run(np.zeros((2, m.n_in), np.float32))\n"
        "assert y.shape == (2, m.n_out) and g.shape == (2, 4)\nassert 'torch' not in sys.modules, 'torch imported'\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr


def test_rotation_deviation():
    rng = np.random.default_rng(0)
    ref = rng.normal(size=(4, GENERATOR_OUTPUT.size)).astype(np.float32)
    cm, deg = pose_deviation(ref, ref)
    assert np.allclose(cm, 0) and np.allclose(deg, 0, atol=1e-3)
    pred = ref.copy()
    pose = GENERATOR_OUTPUT.get(pred, "pose").copy()
    fields = GENERATOR_OUTPUT.part("pose").fields
    f, u = [fields.index(c) for c in ("fx", "fy", "fz")], [fields.index(c) for c in ("ux", "uy", "uz")]
    pose[..., f], pose[..., u] = (0, 0, 1), (0, 1, 0)
    pose[..., fields.index("px")] += 0.1
    ref_pose = GENERATOR_OUTPUT.get(ref, "pose").copy()
    ref_pose[..., f], ref_pose[..., u] = (1, 0, 0), (0.3, 1, 0)  # 90 degrees about y, up not orthogonal yet
    GENERATOR_OUTPUT.set(pred, "pose", pose)
    GENERATOR_OUTPUT.set(ref, "pose", ref_pose)
    cm, deg = pose_deviation(pred, ref)
    assert np.allclose(cm, 10.0, atol=1e-4) and np.allclose(deg, 90.0, atol=1e-3)
    M = axes_to_matrix(np.array([0.0, 0, 2]), np.array([0.0, 1, 1]))
    assert np.allclose(M @ M.T, np.eye(3))
    assert [category(s) for s in ("walk", "Run_fast", "punch_jab", "kick", "idle", None)] == [
        "locomotion",
        "locomotion",
        "punch",
        "kick",
        "other",
        "other",
    ]


def test_evaluate_writes_table_and_plots(dataset, runs, tmp_path):
    res = evaluate_generators(
        EvalConfig(
            data=str(dataset),
            models=[str(runs[k]) for k in ("moe", "mlp", "lstm")],
            out=str(tmp_path / "ev"),
            max_frames=40,
            combo_clip="clip04_idle",
            threads=1,
        )
    )
    assert set(res) == {"MOE", "MLP", "LSTM"}
    assert res["MOE"]["total"]["frames"] > 0 and np.isfinite(res["MOE"]["total"]["cm"])
    text = (tmp_path / "ev" / "README.md").read_text()
    assert "| locomotion |" in text and "MOE cm" in text
    # every training punch and kick clip has its peak, and the README its table
    peaks = res["MOE"]["_strikes"]
    assert {p["kind"] for p in peaks} == {"punch", "kick"} and all(p["ratio"] > 0 for p in peaks)
    assert "## Strike peaks" in text and "MOE ratio" in text
    assert (tmp_path / "ev" / "trajectories.png").exists() and (tmp_path / "ev" / "gating.png").exists()
    held = evaluate_generators(
        EvalConfig(data=str(dataset), models=[str(runs["moe"])], out=str(tmp_path / "ho"), heldout=True, threads=1)
    )
    val = set(load_checkpoint(runs["moe"])["dataset"]["val_clips"])
    assert (
        json.loads((tmp_path / "ho" / "results.json").read_text())["clips"][0] in val
        and held["MOE"]["total"]["clips"] >= 1
    )


def test_evaluate_onnx_beside_its_checkpoint(dataset, runs, tmp_path):
    """An exported file evaluates through onnxruntime to the checkpoint's numbers (float32 export), LSTM included."""
    onnx = {}
    for kind in ("moe", "lstm"):
        onnx[kind] = tmp_path / f"{kind}.onnx"
        export_generator(runs[kind], onnx[kind], check=False)
    data = D.open_dataset(dataset)
    ids = [i for i in range(len(data.clips)) if not data.clips[i]["mirrored"]][:3]
    for kind in ("moe", "lstm"):
        a = rollout(TorchModel(load_checkpoint(runs[kind])), data, ids, 30)
        b = rollout(OnnxModel(onnx[kind], threads=1), data, ids, 30)
        assert max(float(np.abs(x.pred - y.pred).max()) for x, y in zip(a, b, strict=True)) < 1e-3
    res = evaluate_generators(
        EvalConfig(
            data=str(dataset),
            models=[str(runs["moe"]), str(onnx["moe"]), str(onnx["lstm"])],
            out=str(tmp_path / "ev"),
            max_frames=30,
            threads=1,
            table2=True,
        )
    )
    assert set(res) == {"MOE", "MOE onnx", "LSTM onnx"}
    assert abs(res["MOE"]["total"]["cm"] - res["MOE onnx"]["total"]["cm"]) < 1e-3
    assert res["MOE onnx"]["_model"]["source"] == "onnx" and "within" in res["MOE onnx"]["_table2"]
    assert "| MOE onnx cm | MOE onnx deg |" in (tmp_path / "ev" / "README.md").read_text()


def test_evaluate_clips_from_bvh_files(runs, tmp_path, capsys):
    """``--clips PATH``: BVH files outside any dataset are imported, built and evaluated; labels the model never
    trained on are the outside class."""
    from fightdemo.cli import main
    from fightdemo.mocap.bvh import write_bvh
    from tests.synthetic import canonical_bvh, punch_motion, walk_motion

    raw = tmp_path / "raw"
    raw.mkdir()
    write_bvh(raw / "mine_walk_001.bvh", canonical_bvh(walk_motion(2.0)))
    write_bvh(raw / "mine_punch_001.bvh", canonical_bvh(punch_motion("R")))
    write_bvh(raw / "mine_dance_001.bvh", canonical_bvh(walk_motion(1.5, speed=0.5)))
    onnx = tmp_path / "moe.onnx"
    export_generator(runs["moe"], onnx, check=False)
    out = tmp_path / "ev"
    argv = ["eval", "generator", "--clips", str(raw), "--models", str(onnx), "--out", str(out), "--table2"]
    assert main([*argv, "--max-frames", "20", "--threads", "1"]) == 0
    res = json.loads((out / "results.json").read_text())
    assert sorted(res["clips"]) == ["mine_dance_001", "mine_punch_001", "mine_walk_001"]
    t1 = res["results"]["MOE onnx"]
    assert t1["locomotion"]["clips"] == 1 and t1["punch"]["clips"] == 1 and t1["other"]["clips"] == 1
    t2 = t1["_table2"]  # the synthetic training data has walk and punch, no dance
    assert t2["within"]["clips"] == 2 and t2["outside"]["clips"] == 1 and np.isfinite(t2["outside"]["cm"])
    assert main(["eval", "generator", "--clips", str(raw), "*walk*", "--models", str(onnx)]) == 2
    assert "not both" in capsys.readouterr().err


def _parser() -> argparse.ArgumentParser:
    return build_parser()


def test_cli_export_and_bench(runs, tmp_path, capsys):
    p = _parser()
    args = p.parse_args(["export", "--checkpoint", str(runs["moe"]), "--out", str(tmp_path / "gen.onnx")])
    assert args.func(args) == 0
    assert json.loads((tmp_path / "gen.json").read_text())["model"]["kind"] == "moe"
    args = p.parse_args(
        [
            "bench",
            "--model",
            str(tmp_path / "gen.onnx"),
            "--iters",
            "20",
            "--train-steps",
            "2",
            "--threads",
            "1",
            "--json",
            str(tmp_path / "b.json"),
        ]
    )
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert "ort/torch" in out and "samples/s" in out
    assert json.loads((tmp_path / "b.json").read_text())["latency"]["batches"]["2"]["ort"]["median_ms"] > 0
    args = p.parse_args(["train", "generator", "--data", "d", "--out", "o", "--model", "lstm", "--subset", "0.5"])
    assert args.model == "lstm" and args.subset == 0.5 and args.epochs == 30


def test_torchrun_two_cpu_processes(dataset, tmp_path):
    torchrun = shutil.which("torchrun") or str(Path(sys.executable).parent / "torchrun")
    out = tmp_path / "ddp"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "CUDA_VISIBLE_DEVICES": ""}
    cmd = [
        torchrun,
        "--standalone",
        "--nproc_per_node",
        "2",
        "-m",
        "fightdemo.nets.cli",
        "train",
        "generator",
        "--data",
        str(dataset),
        "--out",
        str(out),
        "--experts",
        "2",
        "--hidden",
        "32",
        "--epochs",
        "2",
        "--batch",
        "64",
        "--threads",
        "1",
        "--no-progress",
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "2 process(es)" in r.stdout
    log = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert len(log) == 2 and all(np.isfinite(e["val_loss"]) for e in log)  # one line per epoch: only rank 0 writes
    assert load_generator(out).kind == "moe"


def test_dataset_network(dataset, loco_dataset, tmp_path):
    assert D.open_dataset(dataset).network is NETWORKS["generator"]  # no "network" in meta.json: the generator
    loco = D.open_dataset(loco_dataset, "locomotion")
    assert (
        loco.network is NETWORKS["locomotion"]
        and loco.X.shape[1] == LOCOMOTION_INPUT.size
        and loco.Y.shape[1] == LOCOMOTION_OUTPUT.size
    )
    with pytest.raises(D.DataError, match="for the locomotion network, not the generator network"):
        D.open_dataset(loco_dataset, "generator")
    with pytest.raises(D.DataError, match="for the locomotion network"):
        train_generator(TrainConfig(data=str(loco_dataset), out=str(tmp_path / "x"), epochs=1, **TINY))
    for name, (network, match) in {
        "unknown": ("dance", "unknown network 'dance'"),
        "mixed": ("generator", "layout"),
    }.items():
        bad = tmp_path / name
        shutil.copytree(loco_dataset, bad)
        meta = json.loads((bad / "meta.json").read_text())
        meta["network"] = network
        (bad / "meta.json").write_text(json.dumps(meta))
        with pytest.raises(D.DataError, match=match):
            D.open_dataset(bad)


def test_locomotion_moe_trains(loco_run):
    log = [json.loads(line) for line in (loco_run / "log.jsonl").read_text().splitlines()]
    assert log[-1]["train_loss"] < log[0]["train_loss"] / 3, (log[0], log[-1])
    assert json.loads((loco_run / "config.json").read_text())["network"] == "locomotion"
    ck = load_checkpoint(loco_run)
    assert (
        ck["network"] == "locomotion"
        and ck["train"]["network"] == "locomotion"
        and ck["dataset"]["network"] == "locomotion"
    )
    g = LOCOMOTION_INPUT.part(NETWORKS["locomotion"].gating)
    assert ck["config"]["gating_slice"] == [g.start, g.stop] and ck["config"]["n_out"] == LOCOMOTION_OUTPUT.size
    gen = load_generator(loco_run)
    assert gen.network == "locomotion" and gen.net.g1 - gen.net.g0 == g.size


def test_locomotion_export_parity_and_wrong_network(loco_run, loco_dataset, dataset, runs, tmp_path, capsys):
    path = tmp_path / "locomotion.onnx"
    args = _parser().parse_args(["export", "--checkpoint", str(loco_run), "--out", str(path)])
    assert args.func(args) == 0
    assert "locomotion moe" in capsys.readouterr().out
    meta = json.loads(sidecar_path(path).read_text())
    assert meta["network"] == "locomotion" and meta["gating_input"] == "phases" and meta["export_parity_max_abs"] < 1e-4
    assert meta["layouts"] == {"input": LOCOMOTION_INPUT.to_json(), "output": LOCOMOTION_OUTPUT.to_json()}
    rt = load_model(path, "locomotion")
    assert (
        isinstance(rt, ModelRuntime)
        and rt.network is NETWORKS["locomotion"]
        and (rt.n_in, rt.n_out) == (LOCOMOTION_INPUT.size, LOCOMOTION_OUTPUT.size)
    )
    x = np.load(loco_dataset / "X.npy")[[2, 40, 300]] * 1.1
    y, g = rt.run(x)
    with torch.no_grad():
        yt, gt, _ = load_generator(loco_run)(torch.from_numpy(x))
    np.testing.assert_allclose(y, yt.numpy(), atol=1e-4, rtol=1e-4)
    np.testing.assert_allclose(g, gt.numpy(), atol=1e-5)
    with pytest.raises(ValueError, match="the locomotion takes 288"):
        rt.run(np.zeros((1, 5), np.float32))
    with pytest.raises(ModelError, match="this is a locomotion model, not a generator model"):
        load_generator_model(path)
    with pytest.raises(ModelError, match="this is a locomotion model, not a generator model"):
        GeneratorRuntime(path)
    gpath = tmp_path / "generator.onnx"
    export_generator(runs["mlp"], gpath, check=False)
    assert isinstance(load_model(gpath, "generator"), GeneratorRuntime)
    with pytest.raises(ModelError, match="this is a generator model, not a locomotion model"):
        load_model(gpath, "locomotion")
    with pytest.raises(ValueError, match="unknown network"):
        load_model(gpath, "dance")
    with pytest.raises(ValueError, match="generators only"):
        evaluate_generators(EvalConfig(data=str(dataset), models=[str(loco_run)], out=str(tmp_path / "ev")))


def _strip_network(d: dict) -> dict:
    """A checkpoint as written before there were several networks: no network name anywhere."""
    d = {k: v for k, v in d.items() if k != "network"}
    for key in ("train", "dataset"):
        if isinstance(d.get(key), dict):
            d[key] = {k: v for k, v in d[key].items() if k != "network"}
    return d


def test_old_style_run_is_the_generator(dataset, runs, tmp_path):
    old = tmp_path / "old"
    shutil.copytree(runs["moe"], old)
    for f in ("best.pt", "last.pt"):
        atomic_save(_strip_network(torch.load(old / f, weights_only=False)), old / f)
    (old / "config.json").write_text(json.dumps(_strip_network(json.loads((old / "config.json").read_text()))))
    assert "network" not in torch.load(old / "best.pt", weights_only=False)
    assert load_generator(old).network == "generator"
    path = tmp_path / "old.onnx"
    meta = export_generator(old, path)
    assert (
        meta["network"] == "generator"
        and meta["layouts"]["input"] == GENERATOR_INPUT.to_json()
        and meta["export_parity_max_abs"] < 1e-4
    )
    side = json.loads(sidecar_path(path).read_text())
    del side["network"]  # a sidecar exported before there were several networks
    sidecar_path(path).write_text(json.dumps(side))
    assert load_generator_model(path).network.name == "generator"
    with pytest.raises(ModelError, match="this is a generator model, not a locomotion model"):
        load_model(path, "locomotion")
    res = evaluate_generators(
        EvalConfig(data=str(dataset), models=[str(old)], out=str(tmp_path / "ev"), max_frames=10, threads=1)
    )
    assert np.isfinite(res["MOE"]["total"]["cm"])
    kw = dict(data=str(dataset), model="moe", batch=64, lr=3e-3, **TINY)
    r = train_network(TrainConfig(out=str(old), epochs=4, resume=True, **kw))  # the dataset names no network either
    assert len(r["history"]) == 4 and load_checkpoint(old / "last.pt")["network"] == "generator"


def test_label_weights_give_the_fight_its_share():
    from fightdemo.nets.train import label_weights

    w = label_weights({"walk": 800, "turn": 100, "punch": 60, "kick": 40}, 0.4)
    assert w["walk"] == w["turn"] == 1.0 and w["punch"] == w["kick"] == pytest.approx(0.4 * 900 / (0.6 * 100))
    share = (w["punch"] * 60 + w["kick"] * 40) / (900 + w["punch"] * 60 + w["kick"] * 40)
    assert share == pytest.approx(0.4)
    assert set(label_weights({"walk": 10, "punch": 90}, 0.4).values()) == {1.0}  # already fighting enough
    with pytest.raises(ValueError, match="between 0 and 1"):
        label_weights({"walk": 1}, 1.5)


def test_balanced_training_samples_the_fight_and_records_its_recipe(dataset, tmp_path):
    from fightdemo.cli import main
    from fightdemo.nets.train import FIGHT_LABELS

    out = tmp_path / "bal"
    argv = ["train", "generator", "--data", str(dataset), "--out", str(out), "--balance", "0.8", "--epochs", "2"]
    argv += ["--experts", "2", "--hidden", "16", "--gating-hidden", "8", "--batch", "64", "--threads", "1"]
    assert main([*argv, "--no-progress", "--seed", "5"]) == 0
    config = json.loads((out / "config.json").read_text())
    weights = config["label_weights"]
    assert config["balance"] == 0.8 and weights["punch"] > 1.0 and weights["walk"] == 1.0
    log = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert len(log) == 2 and all(r["fight_share"] > 0.7 for r in log)
    data = D.open_dataset(dataset)
    train_ids, _ = D.split_clips(data.clips, 0.08)
    natural = sum(data.clips[i]["rows"] for i in train_ids if data.clips[i]["label"] in FIGHT_LABELS)
    assert natural / sum(data.clips[i]["rows"] for i in train_ids) < 0.7  # what uniform sampling would give
    ck = load_checkpoint(out / "last.pt")
    assert ck["dataset"]["sampling"] == {"balance": 0.8, "label_weights": weights}
    meta = export_generator(out, tmp_path / "bal.onnx", check=False)
    recipe = meta["training"]["recipe"]
    assert recipe["command"].startswith("fightdemo train generator") and "--balance 0.8" in recipe["command"]
    assert (recipe["seed"], recipe["epochs"], recipe["balance"]) == (5, 2, 0.8) and recipe["data"]["rows"] > 0
    assert meta["training"]["sampling"]["label_weights"] == weights


def test_cli_train_commands():
    p = _parser()
    for name in NETWORKS:
        args = p.parse_args(["train", name, "--data", "d", "--out", "o", "--epochs", "2"])
        assert args.what == name and args.epochs == 2 and args.model == "moe"


def test_layered_rollout_takes_the_donors_limbs(dataset, runs):
    from fightdemo.evals.generator import ARM_JOINTS, _parts_of, layered_rollout

    data = D.open_dataset(dataset)
    r = layered_rollout(TorchModel(load_checkpoint(runs["moe"])), data, 0, 1, ARM_JOINTS, 20)
    _, arms = _parts_of(ARM_JOINTS)
    sa, sb = data.clips[0]["start"], data.clips[1]["start"]
    base, donor = (
        GENERATOR_OUTPUT.get(np.asarray(data.Y[sa : sa + 20]), "pose"),
        GENERATOR_OUTPUT.get(np.asarray(data.Y[sb : sb + 20]), "pose"),
    )
    ref = GENERATOR_OUTPUT.get(r.ref, "pose")
    others = [j for j in range(ref.shape[1]) if j not in arms]
    assert np.allclose(ref[:, arms], donor[:, arms]) and np.allclose(ref[:, others], base[:, others])
    assert r.pred.shape == r.ref.shape and np.isfinite(r.pred).all() and r.gating.shape == (20, 4)


def test_network_commands_help_shows_each_default_once(capsys):
    from fightdemo.cli import main

    texts = {}
    for argv in (["bench", "--help"], ["train", "generator", "--help"], ["export", "--help"]):
        with pytest.raises(SystemExit):
            main(argv)
        texts[argv[0]] = text = " ".join(capsys.readouterr().out.split())
        assert "(default: None)" not in text and "(default: False)" not in text
        assert not re.search(r"\(default[^)]*\) \(default:", text)  # a help that names its default gets no second one
    assert "number of experts K (moe) (default: 8)" in texts["train"]  # the others still show theirs
    assert "per number of matches (default 4)" in texts["bench"]


def test_strike_peaks_measure_the_limb_that_reaches_furthest(dataset):
    """A rollout whose kicking foot rises half as high, and whose punching hand reaches 0.8 of the clip's."""
    from fightdemo.evals.generator import Rollout, strike_peaks
    from fightdemo.skeleton import CANONICAL

    data = D.open_dataset(dataset, "generator")
    pose = GENERATOR_OUTPUT.part("pose")
    kick = next(i for i, c in enumerate(data.clips) if c["label"] == "kick")
    punch = next(i for i, c in enumerate(data.clips) if c["label"] == "punch")
    walk = next(i for i, c in enumerate(data.clips) if c["label"] == "walk")
    T = 20
    rolls = []
    for clip, joint in ((kick, "Foot_R"), (punch, "Hand_L"), (walk, "Foot_L")):
        ref = np.zeros((T, GENERATOR_OUTPUT.size), np.float32)
        p = ref[:, pose.slice].reshape(T, *pose.shape)
        p[:, :, 1] = 0.1  # every joint 10 cm up, at the chest's horizontal place
        p[:, CANONICAL.index("Chest"), 1] = 1.3
        j = CANONICAL.index(joint)
        p[:, j, 1] = np.linspace(0.1, 1.1, T)
        p[:, j, 2] = np.linspace(0.0, 0.6, T)
        pred = ref.copy()
        q = pred[:, pose.slice].reshape(T, *pose.shape)
        q[:, j, 1] = 0.1 + 0.5 * (p[:, j, 1] - 0.1)
        q[:, j, 2] *= 0.8
        ref[:, pose.slice], pred[:, pose.slice] = p.reshape(T, -1), q.reshape(T, -1)
        rolls.append(Rollout(clip, pred, ref))
    rows = {r["kind"]: r for r in strike_peaks(data, rolls)}
    assert set(rows) == {"kick", "punch"}  # the walk is no strike
    assert rows["kick"]["limb"] == "Foot_R" and rows["kick"]["ratio"] == pytest.approx(0.6 / 1.1, abs=1e-3)
    assert rows["kick"]["clip_cm"] == pytest.approx(110.0)
    assert rows["punch"]["limb"] == "Hand_L" and rows["punch"]["ratio"] == pytest.approx(0.8, abs=1e-3)
