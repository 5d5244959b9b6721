"""Export a trained network (generator, locomotion, ...) to ONNX (normalisation inside the graph) plus its JSON sidecar.

The ONNX takes raw inputs ``x`` (batch, input size) and returns raw outputs ``y`` (and ``gating``
(batch, K) for the MoE; ``h``/``c`` state in and out for the LSTM). The sidecar (same name,
``.json``) carries what the runtime checks before it runs anything: the network's name and
layouts, sha256, sizes.
"""

from __future__ import annotations

import json
import os
import tempfile
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import nn

import fightdemo
from fightdemo.layout import FPS, FUTURE_SAMPLES, NETWORKS, PRESENT, WINDOW_SAMPLES, WINDOW_STEP
from fightdemo.nets.generator import Generator, generator_from_state, load_checkpoint
from fightdemo.nets.runtime import SIDECAR_FORMAT, sha256_file, sidecar_path
from fightdemo.skeleton import CANONICAL

OPSET = 17
DATA_LICENCE = (
    "Trained on motion data under non-commercial licences; the model inherits them and is for non-commercial use only. "
    "Bandai Namco Research Motion Dataset: CC BY-NC 4.0 (Bandai Namco Research Inc.). "
    "Reallusion motion clips: Reallusion non-commercial licence. "
    "DeepMimic reference motions: MIT repository, motion derived from the CMU Graphics Lab Motion Capture Database "
    "(mocap.cs.cmu.edu, NSF EIA-0196217) and the SFU Motion Capture Database (mocap.cs.sfu.ca); "
    "SIE clips (sie_*): CC BY-NC 4.0 (Sony Interactive Entertainment)."
)


class _Frame(nn.Module):
    def __init__(self, gen: Generator):
        super().__init__()
        self.gen = gen

    def forward(self, x):
        y, g, _ = self.gen(x)
        return (y, g) if g is not None else y


class _Step(nn.Module):
    def __init__(self, gen: Generator):
        super().__init__()
        self.gen = gen

    def forward(self, x, h, c):
        y, _, (h, c) = self.gen(x.unsqueeze(1), (h, c))
        return y[:, 0], h, c


def io_names(gen: Generator) -> tuple[list[str], list[str]]:
    if gen.kind == "lstm":
        return ["x", "h", "c"], ["y", "h_out", "c_out"]
    return ["x"], (["y", "gating"] if gen.kind == "moe" else ["y"])


def export_onnx(gen: Generator, path: str | os.PathLike, opset: int = OPSET) -> Path:
    """Write ``gen`` (CPU, eval) as ONNX with a dynamic batch axis, atomically."""
    gen = gen.cpu().eval()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ins, outs = io_names(gen)
    x = torch.zeros(2, NETWORKS[gen.network].input.size)
    if gen.kind == "lstm":
        hs = gen.config["hidden"]
        module, args = _Step(gen), (x, torch.zeros(1, 2, hs), torch.zeros(1, 2, hs))
        axes = {
            "x": {0: "batch"},
            "h": {1: "batch"},
            "c": {1: "batch"},
            "y": {0: "batch"},
            "h_out": {1: "batch"},
            "c_out": {1: "batch"},
        }
    else:
        module, args = _Frame(gen), (x,)
        axes = {n: {0: "batch"} for n in ins + outs}
    # torch.onnx.export restores the wrapper's mode afterwards, recursively: a new module is in training mode
    module.eval()
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        with warnings.catch_warnings(), torch.no_grad():
            warnings.simplefilter("ignore")
            torch.onnx.export(
                module,
                args,
                tmp,
                input_names=ins,
                output_names=outs,
                dynamic_axes=axes,
                opset_version=opset,
                dynamo=False,
            )
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)
    return path


def halve_weights(path: Path, min_size: int = 4096) -> int:
    """Store the large float32 weights of an ONNX file as float16, each followed by a Cast back to float32.

    The arithmetic stays float32 (onnxruntime folds the casts when it loads the model); the file
    halves. Returns the number of weight tensors converted.
    """
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    model = onnx.load(str(path))
    graph = model.graph
    casts = []
    for init in graph.initializer:
        if init.data_type == TensorProto.FLOAT and int(np.prod(init.dims)) >= min_size:
            name = init.name
            half = numpy_helper.from_array(numpy_helper.to_array(init).astype(np.float16), name + "__fp16")
            init.CopyFrom(half)
            casts.append(
                helper.make_node("Cast", [name + "__fp16"], [name], to=TensorProto.FLOAT, name=name + "__cast")
            )
    for k, node in enumerate(casts):
        graph.node.insert(k, node)
    onnx.checker.check_model(model)
    tmp = path.with_suffix(".half.tmp")
    onnx.save(model, str(tmp))
    os.replace(tmp, path)
    return len(casts)


def quantize_int8(path: Path, exact: bool = False) -> int:
    """Store the MatMul/Gemm weight matrices as int8 (onnxruntime dynamic quantisation: per-tensor weight scales,
    activations quantised per call). A batch-1 generator call streams every expert's weights, so a quarter of
    the bytes is what makes it faster. Returns the number of integer matrix products in the new graph.

    ``exact`` keeps the weights within [-64, 64] (onnxruntime's ``reduce_range``, 7 bits): without VNNI, AVX2 sums
    pairs of uint8 x int8 products in int16, which saturates for full-range weights (255 * 127 * 2 > 32767), so
    the same file gives other outputs on CPUs with and without VNNI; with 7-bit weights every pair fits and the
    integer products are exact everywhere. The lost bit is won back by a scale per weight column (per-channel
    quantisation): a fine-tuned generator's idle foot skating (docs/networks.md, stage 2 after 5 epochs) was 5.6
    cm/s with 7-bit per-tensor weights, 4.2 with 8-bit per-tensor, 2.0 with 7-bit per-column weights and 2.0 in
    float32 (`fightdemo eval behaviours`).
    """
    import onnx
    from onnxruntime.quantization import QuantType, quantize_dynamic

    tmp = path.with_suffix(".int8.tmp")
    try:
        quantize_dynamic(
            str(path),
            str(tmp),
            weight_type=QuantType.QInt8,
            op_types_to_quantize=["MatMul", "Gemm"],
            reduce_range=exact,
            per_channel=exact,
        )
        model = onnx.load(str(tmp))
        onnx.checker.check_model(model)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return sum(
        n.op_type in ("MatMulInteger", "DynamicQuantizeMatMul", "MatMulIntegerToFloat") for n in model.graph.node
    )


def quantize_int4(path: Path, block: int = 32) -> int:
    """Store the MatMul weight matrices as 4-bit integers in blocks of ``block`` with a float scale each
    (onnxruntime's MatMulNBits, int8 arithmetic): an eighth of the float bytes, so the batch-1 call that
    streams every expert's weights is faster again than int8. Returns the number of MatMulNBits nodes.
    """
    import onnx
    from onnxruntime.quantization.matmul_nbits_quantizer import MatMulNBitsQuantizer

    quantizer = MatMulNBitsQuantizer(onnx.load(str(path)), block_size=block, is_symmetric=True, accuracy_level=4)
    quantizer.process()
    tmp = path.with_suffix(".int4.tmp")
    try:
        quantizer.model.save_model_to_file(str(tmp), use_external_data_format=False)
        model = onnx.load(str(tmp))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return sum(n.op_type == "MatMulNBits" for n in model.graph.node)


def round_weights_to_half(gen: Generator, min_size: int = 4096) -> Generator:
    """The same network with the weights :func:`halve_weights` stores rounded to float16 (for parity checks)."""
    import copy

    twin = copy.deepcopy(gen)
    with torch.no_grad():
        for p in twin.parameters():
            if p.numel() >= min_size:
                p.copy_(p.half().float())
    return twin


def sidecar(gen: Generator, onnx_path: Path, ck: dict | None = None) -> dict:
    ck = ck or {}
    ds = ck.get("dataset") or {}
    ins, outs = io_names(gen)
    net = NETWORKS[gen.network]
    return {
        "format": SIDECAR_FORMAT,
        "network": net.name,
        "onnx": onnx_path.name,
        "sha256": sha256_file(onnx_path),
        "opset": OPSET,
        "inputs": ins,
        "outputs": outs,
        "model": gen.sizes(),
        "layouts": {"input": net.input.to_json(), "output": net.output.to_json()},
        "gating_input": net.gating if gen.kind == "moe" else None,
        "skeleton": list(CANONICAL.names),
        "fps": int(ds.get("fps", FPS)),
        "window": {"step": WINDOW_STEP, "samples": WINDOW_SAMPLES, "future": FUTURE_SAMPLES, "present": PRESENT},
        "training": {
            "checkpoint": ck.get("path"),
            "epoch": ck.get("epoch"),
            "val_loss": ck.get("val_loss"),
            "config": ck.get("train"),
            "data_summary": ds.get("summary"),
            "sampling": ds.get("sampling"),
            "recipe": {  # what `fightdemo train` needs to make this model again
                "command": (ck.get("train") or {}).get("command"),
                "seed": (ck.get("train") or {}).get("seed"),
                "epochs": (ck.get("train") or {}).get("epochs"),
                "balance": (ck.get("train") or {}).get("balance"),
                "data": {
                    k: (ds.get("summary") or {}).get(k) for k in ("rows", "clips", "frames_original", "hours_original")
                }
                | {
                    "path": ds.get("path"),
                    "train_rows": ds.get("train_rows"),
                    "val_clips": len(ds.get("val_clips") or []),
                },
                "fightdemo_version": ck.get("version"),
            },
        },
        "licence": DATA_LICENCE,
        "fightdemo_version": fightdemo.__version__,
    }


def parity(gen: Generator, onnx_path: Path, batch: int = 3, seed: int = 0, stat: str = "max") -> float:
    """Max (or mean, ``stat="mean"``) |onnxruntime - torch| over random raw inputs near the training distribution."""
    import onnxruntime as ort

    rng = np.random.default_rng(seed)
    x = (gen.x_mean.numpy() + gen.x_std.numpy() * rng.standard_normal((batch, gen.x_mean.numel()))).astype(np.float32)
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    feeds = {"x": x}
    with torch.no_grad():
        if gen.kind == "lstm":
            hs = gen.config["hidden"]
            feeds |= {"h": np.zeros((1, batch, hs), np.float32), "c": np.zeros((1, batch, hs), np.float32)}
            ref = gen(torch.from_numpy(x).unsqueeze(1))[0][:, 0].numpy()
        else:
            ref = gen(torch.from_numpy(x))[0].numpy()
    diff = np.abs(sess.run(["y"], feeds)[0] - ref)
    return float(diff.max() if stat == "max" else diff.mean())


def export_checkpoint(
    checkpoint: str | os.PathLike,
    out: str | os.PathLike,
    check: bool = True,
    half_weights: bool = False,
    int8: bool = False,
    int4: bool = False,
    exact: bool = False,
) -> dict:
    """Checkpoint (or run folder) of any network -> ``out`` ONNX + ``out`` with .json sidecar; returns the sidecar.

    ``half_weights`` stores the weights as float16 (half the file, float32 arithmetic); the parity check
    then compares with the torch model whose weights are rounded the same way, and the sidecar also
    records the deviation from the unrounded model. ``int8`` stores the weight matrices as int8 instead
    (a quarter of the file, about twice as fast at batch 1-2; the sidecar records the deviation), ``exact`` in the
    7-bit range whose integer products are the same on every x86-64 CPU (:func:`quantize_int8`); ``int4``
    as 4-bit blocks (an eighth, faster again).
    """
    if half_weights + int8 + int4 > 1:
        raise ValueError("choose one of half_weights, int8 and int4")
    ck = load_checkpoint(checkpoint)
    gen = generator_from_state(ck)
    out = export_onnx(gen, out)
    if half_weights:
        halve_weights(out)
    if exact and not int8:
        raise ValueError("exact applies to int8 weights (give int8 too)")
    if int8:
        quantize_int8(out, exact)
    if int4:
        quantize_int4(out)
    meta = sidecar(gen, out, ck)
    meta["weights"] = (
        "float16 storage, float32 arithmetic"
        if half_weights
        else f"int8 weights (dynamic quantisation{', 7-bit range per column: exact integer products' if exact else ''})"
        if int8
        else "int4 weight blocks of 32 (MatMulNBits)"
        if int4
        else "float32"
    )
    if check:
        meta["export_parity_max_abs"] = parity(round_weights_to_half(gen) if half_weights else gen, out)
        if half_weights:
            meta["half_weights_deviation_max_abs"] = parity(gen, out)
        if int8 or int4:
            meta["quantised_deviation_mean_abs"] = parity(gen, out, batch=64, stat="mean")
    tmp = sidecar_path(out).with_suffix(".json.tmp")
    tmp.write_text(json.dumps(meta, indent=1))
    os.replace(tmp, sidecar_path(out))
    return meta


export_generator = export_checkpoint  # the name from when every checkpoint was the generator's
