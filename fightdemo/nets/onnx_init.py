"""A torch :class:`~fightdemo.nets.generator.Generator` rebuilt from an exported ONNX file, for fine-tuning what ships.

The shipped networks are int8 (onnxruntime dynamic quantisation); no float checkpoint travels with them. The graph
keeps every weight under a name that leads back to its torch parameter: ``gen.<param>`` (float),
``gen.<param>_quantized`` and ``gen.<param>_Transposed_quantized`` (int8, with ``_scale`` and ``_zero_point`` beside
it), float16 storage as ``<name>__fp16`` plus a Cast, and the expert weight matrices that the exporter names
``onnx::MatMul_N``, found through the MatMul node of their module (``/gen/net/layers.0/MatMul``). Each int8 weight is
dequantised as ``(q - zero_point) * scale``, so the rebuilt model matches the file within its quantisation error.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from fightdemo.nets.generator import Generator
from fightdemo.nets.runtime import ModelError, read_sidecar

SIZE_KEYS = ("parameters",)  # sidecar model keys that are not constructor arguments


def _initializers(graph) -> dict[str, np.ndarray]:
    from onnx import numpy_helper

    return {i.name: numpy_helper.to_array(i) for i in graph.initializer}


def _dequantised(inits: dict[str, np.ndarray], base: str) -> np.ndarray | None:
    """The float value stored under ``base`` in any of the export's forms, or None."""
    if base in inits:
        return np.array(inits[base], np.float32)
    if base + "__fp16" in inits:
        return np.array(inits[base + "__fp16"], np.float32)
    if base + "_quantized" in inits:
        q = inits[base + "_quantized"].astype(np.float32)
        zp = inits[base + "_zero_point"].astype(np.float32)
        return (q - zp) * inits[base + "_scale"].astype(np.float32)
    return None


def _matmul_weight_names(graph) -> dict[str, str]:
    """Module path ("net.layers.0") -> the stored name of its first MatMul's weight (the quantised node's or the
    float node's second input, without the ``_quantized`` suffix)."""
    out = {}
    for node in graph.node:
        if node.op_type not in ("MatMul", "MatMulInteger") or not node.name.startswith("/gen/"):
            continue
        module, _, op = node.name[len("/gen/") :].rpartition("/")
        if op.removesuffix("_quant") != "MatMul":
            continue
        name = node.input[1].removesuffix("_quantized")
        out.setdefault(module.replace("/", "."), name)
    return out


def generator_from_onnx(path: str | os.PathLike, network: str) -> Generator:
    """The torch model of ``path`` (an exported ``network``, float, float16 or int8 weights), in training mode.

    Raises :class:`ModelError` naming the file when its sidecar does not validate or a parameter is not in the
    graph (an LSTM, or an export this code did not write)."""
    import onnx

    path = Path(path)
    meta = read_sidecar(path, network=network)
    model = dict(meta.get("model") or {})
    kind = model.pop("kind", None)
    if kind not in ("moe", "mlp"):
        raise ModelError(path, f"--init rebuilds MoE and MLP networks; this file is a {kind!r} model")
    for k in SIZE_KEYS:
        model.pop(k, None)
    try:
        graph = onnx.load(str(path)).graph
    except Exception as e:  # a damaged file: onnx raises DecodeError and friends
        raise ModelError(path, f"not a readable ONNX file ({type(e).__name__}: {e})") from None
    inits = _initializers(graph)
    matmuls = _matmul_weight_names(graph)
    stats = []
    for name in ("x_mean", "x_std", "y_mean", "y_std"):
        v = _dequantised(inits, f"gen.{name}")
        if v is None:
            raise ModelError(path, f"the graph has no normalisation tensor gen.{name}")
        stats.append(v)
    gen = Generator(kind, model, *stats, network=network)
    state = gen.state_dict()
    for name, ref in state.items():
        shape = tuple(ref.shape)
        v = _dequantised(inits, f"gen.{name}")
        if v is None and (t := _dequantised(inits, f"gen.{name}_Transposed")) is not None:
            v = t.T
        if v is None and name.endswith(".weight") and name.removesuffix(".weight") in matmuls:
            v = _dequantised(inits, matmuls[name.removesuffix(".weight")])
        if v is None:
            raise ModelError(path, f"parameter {name} {shape} is not in the graph")
        if v.size != ref.numel():
            raise ModelError(path, f"parameter {name}: the graph stores {v.shape}, the model needs {shape}")
        if v.shape != shape and v.ndim == 2 and v.T.shape == shape:
            v = v.T
        state[name] = torch.from_numpy(np.ascontiguousarray(v, np.float32).reshape(shape))
    gen.load_state_dict(state)
    return gen.train()
