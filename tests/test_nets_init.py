"""`train --init ONNX`: an exported network (int8, float16, float) rebuilt as a torch model to fine-tune."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from fightdemo.nets.export import export_checkpoint
from fightdemo.nets.generator import load_checkpoint, load_generator
from fightdemo.nets.onnx_init import generator_from_onnx
from fightdemo.nets.runtime import GeneratorRuntime, ModelError
from fightdemo.nets.train import TrainConfig, train_generator

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_dataset import make_dataset  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TINY = {"experts": 4, "hidden": 48, "gating_hidden": 16, "threads": 1, "progress": False}


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("init")
    data = make_dataset(root / "data", clips=6, frames=60)
    out = root / "moe"
    train_generator(TrainConfig(data=str(data), out=str(out), epochs=2, batch=64, lr=3e-3, **TINY))
    return data, out


def _inputs(gen, n=32, seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (gen.x_mean.numpy() + gen.x_std.numpy() * rng.standard_normal((n, gen.x_mean.numel()))).astype(np.float32)


@pytest.mark.parametrize("weights", ["float", "half", "int8", "exact"])
def test_init_rebuilds_the_exported_weights(trained, tmp_path, weights):
    _, run = trained
    path = tmp_path / f"{weights}.onnx"
    export_checkpoint(
        run, path, half_weights=weights == "half", int8=weights in ("int8", "exact"), exact=weights == "exact"
    )
    ref = load_generator(run)
    gen = generator_from_onnx(path, "generator")
    assert (gen.kind, gen.config) == (ref.kind, ref.config) and gen.training
    for (name, a), (_, b) in zip(gen.state_dict().items(), ref.state_dict().items(), strict=True):
        a, b = a.numpy(), b.numpy()
        # float: exact; float16: half-precision rounding; int8: half a quantisation step of the tensor's range
        # exact int8: 7 bits per weight column, so half a step of the whole tensor's 7-bit range bounds it
        rng = b.max() - min(b.min(), 0)
        tol = {"float": 0.0, "half": 1e-3 * np.abs(b).max(), "int8": 0.51 * rng / 127, "exact": 0.51 * rng / 63}[
            weights
        ]
        assert np.abs(a - b).max() <= tol + 1e-7, (name, np.abs(a - b).max(), tol)


def test_init_matches_the_shipped_generator_within_its_quantisation_error():
    """The int8 file that ships, through onnxruntime, against the torch model dequantised from it."""
    path = ROOT / "models" / "generator.onnx"
    gen = generator_from_onnx(path, "generator").eval()
    x = _inputs(gen, 64)
    y, _ = GeneratorRuntime(path).run(x)
    with torch.no_grad():
        t = gen(torch.from_numpy(x))[0].numpy()
    meta = json.loads(path.with_suffix(".json").read_text())
    err = np.abs(y - t).mean()
    # onnxruntime also quantises the activations per call; the export recorded the weights' own deviation
    assert err < 2 * meta["quantised_deviation_mean_abs"], err
    assert err < 0.01 * np.abs(y).mean()
    # and it is the file's model, not any model of that size: a fresh initialisation is far off
    torch.manual_seed(0)
    fresh = type(gen)(gen.kind, gen.config, *(getattr(gen, k).numpy() for k in ("x_mean", "x_std", "y_mean", "y_std")))
    with torch.no_grad():
        assert np.abs(fresh.eval()(torch.from_numpy(x))[0].numpy() - y).mean() > 50 * err


def test_train_init_fine_tunes_from_the_file(trained, tmp_path):
    from fightdemo.cli import main

    data, run = trained
    q = tmp_path / "q.onnx"
    export_checkpoint(run, q, int8=True)
    out = tmp_path / "ft"
    # sizes differ on purpose: --init's file decides them
    argv = ["train", "generator", "--data", str(data), "--out", str(out), "--init", str(q), "--epochs", "1"]
    argv += ["--experts", "2", "--hidden", "16", "--batch", "64", "--lr", "1e-6", "--threads", "1", "--no-progress"]
    assert main(argv) == 0
    ck = load_checkpoint(out / "last.pt")
    assert ck["config"]["experts"] == 4 and ck["config"]["hidden"] == 48 and ck["train"]["init"] == str(q)
    ref = load_checkpoint(run)
    for k in ("x_mean", "x_std", "y_mean", "y_std"):
        assert torch.equal(ck["model"][k], ref["model"][k])
    # one epoch at a tiny learning rate stays next to the file's weights
    start = generator_from_onnx(q, "generator").state_dict()
    w = "net.layers.0.weight"
    assert (ck["model"][w] - start[w]).abs().max() < 1e-3
    # a resumed run ignores --init and continues from last.pt
    assert main([*argv[:-1], "--no-progress", "--resume"]) == 0


def test_init_refuses_what_it_cannot_rebuild(trained, tmp_path):
    _, run = trained
    with pytest.raises(ModelError, match="not found"):
        generator_from_onnx(tmp_path / "missing.onnx", "generator")
    path = tmp_path / "m.onnx"
    export_checkpoint(run, path)
    with pytest.raises(ModelError, match="not a locomotion model"):
        generator_from_onnx(path, "locomotion")
    side = json.loads(path.with_suffix(".json").read_text())
    side["model"]["kind"] = "lstm"
    path.with_suffix(".json").write_text(json.dumps(side))
    with pytest.raises(ModelError, match="rebuilds MoE and MLP"):
        generator_from_onnx(path, "generator")


def _int8_range(path: Path) -> int:
    """The largest |q| over the file's int8 weight tensors."""
    import onnx
    from onnx import TensorProto, numpy_helper

    inits = onnx.load(str(path)).graph.initializer
    q = [numpy_helper.to_array(i) for i in inits if i.data_type == TensorProto.INT8 and i.name.endswith("_quantized")]
    assert q, f"{path} has no int8 weights"
    return max(int(np.abs(t.astype(np.int32)).max()) for t in q)


def _outputs(path: Path, x: np.ndarray, x64: bool) -> np.ndarray:
    import onnxruntime as ort

    from fightdemo.nets.runtime import session_options

    so = session_options(1)
    if x64:  # onnxruntime's slower int8 kernels whose pair sums cannot saturate (what a VNNI CPU computes)
        so.add_session_config_entry("session.x64quantprecision", "1")
    sess = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
    return sess.run(["y"], {"x": x})[0]


def test_exact_int8_export_computes_the_same_with_either_integer_kernel(trained, tmp_path):
    """--int8 --exact keeps the weights in 7 bits, so the AVX2 kernel's int16 pair sums cannot saturate: it and the
    exact kernel agree to the bit (on a VNNI CPU both are exact; the weight range is what guarantees it elsewhere)."""
    from fightdemo.cli import main

    _, run = trained
    path = tmp_path / "exact.onnx"
    assert main(["export", "--checkpoint", str(run), "--out", str(path), "--int8", "--exact"]) == 0
    meta = json.loads(path.with_suffix(".json").read_text())
    assert "exact integer products" in meta["weights"]
    assert 32 < _int8_range(path) <= 64
    full = tmp_path / "full.onnx"
    export_checkpoint(run, full, int8=True)
    assert _int8_range(full) > 64  # a full-range export uses the int8 range the AVX2 pair sums saturate on
    gen = load_generator(run)
    x = _inputs(gen, 64) * 4  # far inputs: large activations, where full-range products would saturate
    a, b = _outputs(path, x, False), _outputs(path, x, True)
    assert np.array_equal(a, b)
    assert meta["quantised_deviation_mean_abs"] > 0
    with pytest.raises(ValueError, match="int8"):
        export_checkpoint(run, tmp_path / "no.onnx", exact=True)


@pytest.mark.parametrize("name", ["generator", "locomotion", "avoidance", "targeting"])
def test_shipped_networks_that_say_exact_are_exact(name):
    path = ROOT / "models" / f"{name}.onnx"
    meta = json.loads(path.with_suffix(".json").read_text())
    if "exact integer products" not in meta.get("weights", ""):
        pytest.skip(f"{name}.onnx is a full-range int8 export ({meta.get('weights')})")
    assert _int8_range(path) <= 64
    rng = np.random.default_rng(1)
    n = meta["layouts"]["input"]["size"]
    x = rng.standard_normal((16, n)).astype(np.float32) * 3
    assert np.array_equal(_outputs(path, x, False), _outputs(path, x, True))
