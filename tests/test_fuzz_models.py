"""Fuzzing the model loader: any sidecar (bytes, or any value in any field) and a damaged ONNX file give a loaded
model or a ModelError naming the file, never another exception."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from fightdemo.nets.runtime import ModelError, load_model, read_sidecar
from tests.fuzzing import examples, field_mutated, mutated, parse_or_refuse

pytestmark = pytest.mark.fuzz

MODELS = Path(__file__).resolve().parents[1] / "models"
SIDECAR = (MODELS / "locomotion.json").read_bytes()
DOC = json.loads(SIDECAR)


@pytest.fixture(scope="module")
def model(tmp_path_factory) -> Path:
    """A copy of the shipped locomotion model whose sidecar the tests overwrite."""
    folder = tmp_path_factory.mktemp("model")
    shutil.copy(MODELS / "locomotion.onnx", folder / "locomotion.onnx")
    return folder / "locomotion.onnx"


def _load(onnx: Path, full: bool):
    meta = read_sidecar(onnx, network="locomotion")
    if full:
        rt = load_model(onnx, "locomotion", threads=1)
        y, g = rt.run(np.zeros((1, rt.n_in), np.float32))
        assert y.shape == (1, rt.n_out) and np.isfinite(y).all()
    return meta


@settings(max_examples=examples(200))
@given(mutated([SIDECAR], max_mutations=3))
def test_sidecar_any_bytes(model, data):
    model.with_suffix(".json").write_bytes(data)
    parse_or_refuse(lambda: _load(model, full=False), ModelError, str(model.parent), len(data) + (2 << 20))


@settings(max_examples=examples(80))
@given(field_mutated(DOC, max_mutations=2))
@example({**DOC, "layouts": []})  # a list where a table belongs: AttributeError before
@example({**DOC, "layouts": {"input": {"size": 288, "parts": [1]}, "output": {}}})
@example({**DOC, "model": None})
@example({**DOC, "model": {**DOC["model"], "experts": "4"}})
def test_sidecar_any_values(model, doc):
    text = json.dumps(doc).encode()
    model.with_suffix(".json").write_bytes(text)
    parse_or_refuse(lambda: _load(model, full=True), ModelError, str(model.parent), 64 << 20)


@settings(max_examples=examples(30))
@given(st.data())
def test_damaged_onnx_refused(model, tmp_path_factory, data):
    raw = (MODELS / "locomotion.onnx").read_bytes()
    cut = data.draw(st.integers(0, len(raw)))
    damaged = bytearray(raw[:cut] if data.draw(st.booleans()) else raw)
    for _ in range(data.draw(st.integers(0, 8))):
        i = data.draw(st.integers(0, min(4096, len(damaged)) - 1)) if damaged else None
        if i is not None:
            damaged[i] = data.draw(st.integers(0, 255))
    folder = tmp_path_factory.getbasetemp() / "damaged"
    folder.mkdir(exist_ok=True)
    onnx = folder / "locomotion.onnx"
    onnx.write_bytes(bytes(damaged))
    onnx.with_suffix(".json").write_text(json.dumps({**DOC, "sha256": hashlib.sha256(damaged).hexdigest()}))
    parse_or_refuse(lambda: _load(onnx, full=True), ModelError, str(folder), 64 << 20)
