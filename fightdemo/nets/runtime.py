"""onnxruntime wrapper for an exported network (generator, locomotion, ...): numpy in, numpy out, a batch of fighters
per call.

Never imports torch. Loading checks the sidecar (present, for the network asked for, same layouts
and skeleton as this code, sha256 of the ONNX file) and the ONNX itself, and refuses with
:class:`ModelError` otherwise. A sidecar without ``"network"`` (exported before there were several
networks) is the generator's.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections import deque
from pathlib import Path

import numpy as np

from fightdemo.layout import DEFAULT_NETWORK, get_network, layout_mismatch
from fightdemo.skeleton import CANONICAL

SIDECAR_FORMAT = "fightdemo.generator.onnx/1"  # the sidecar schema (every network's, the name predates the others)
# Measured at paper size (K=8, H=512), batch 2, on the 2-core dev CPU: 2 intra-op threads 1.3 ms, 1 thread 2.3 ms.
DEFAULT_THREADS = min(2, os.cpu_count() or 1)
MIN_SAMPLES, WINDOW, EXPLORE_EVERY = 5, 31, 50  # threads="auto": calls per count first, recent calls kept, tries


class ModelError(ValueError):
    """A model file that this code refuses to run, and why."""

    def __init__(self, path: str | os.PathLike, reason: str):
        self.path, self.reason = str(path), reason
        super().__init__(f"{path}: {reason}")


def sidecar_path(onnx_path: str | os.PathLike) -> Path:
    return Path(onnx_path).with_suffix(".json")


def sha256_file(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def read_sidecar(onnx_path: str | os.PathLike, check_hash: bool = True, network: str = DEFAULT_NETWORK) -> dict:
    """The validated sidecar of ``onnx_path``, a model of ``network``; raises :class:`ModelError` on any mismatch."""
    net = get_network(network)
    onnx_path = Path(onnx_path)
    side = sidecar_path(onnx_path)
    if not onnx_path.exists():
        raise ModelError(onnx_path, "model file not found")
    if not side.exists():
        raise ModelError(onnx_path, f"sidecar {side.name} is missing (re-export with `fightdemo export`)")
    try:
        meta = json.loads(side.read_text())
    except (OSError, ValueError) as e:
        raise ModelError(side, f"sidecar is not readable JSON ({e})") from None
    if not isinstance(meta, dict) or meta.get("format") != SIDECAR_FORMAT:
        raise ModelError(
            side,
            f"sidecar format {meta.get('format') if isinstance(meta, dict) else None!r}, expected {SIDECAR_FORMAT!r}",
        )
    found = meta.get("network") or DEFAULT_NETWORK
    if found != net.name:
        raise ModelError(
            onnx_path,
            f"this is a {found} model, not a {net.name} model (sidecar network {found!r}, expected {net.name!r})",
        )
    layouts = meta.get("layouts")
    for key, lay in (("input", net.input), ("output", net.output)):
        found = layouts.get(key) if isinstance(layouts, dict) else None
        why = layout_mismatch(lay, found) if isinstance(found, dict) else f"no {key} layout table in the sidecar"
        if why:
            raise ModelError(
                onnx_path, f"{key} layout differs from this code's ({why}); retrain or re-export the model"
            )
    if meta.get("skeleton") != list(CANONICAL.names):
        raise ModelError(onnx_path, "skeleton joint names differ from this code's canonical skeleton")
    why = _model_problem(meta)
    if why:
        raise ModelError(side, why)
    if check_hash:
        digest = sha256_file(onnx_path)
        if digest != meta.get("sha256"):
            raise ModelError(
                onnx_path,
                f"sha256 {digest[:12]}... does not match the sidecar's {str(meta.get('sha256'))[:12]}... "
                "(file changed or truncated)",
            )
    return meta


def _model_problem(meta: dict) -> str | None:
    """What is wrong with the sidecar's graph names and ``model`` table for running it, or None."""

    def names(v) -> bool:
        return isinstance(v, list) and bool(v) and all(isinstance(n, str) for n in v)

    def count(v) -> bool:
        return isinstance(v, int) and not isinstance(v, bool) and v >= 1

    if not (names(meta.get("inputs")) and names(meta.get("outputs"))):
        return "sidecar 'inputs' and 'outputs' must be lists of graph names"
    model = meta.get("model")
    if not isinstance(model, dict) or not isinstance(model.get("kind"), str):
        return "sidecar 'model' must be a table with a 'kind'"
    if model["kind"] == "moe" and not count(model.get("experts")):
        return f"sidecar model.experts must be a positive integer, is {model.get('experts')!r}"
    if model["kind"] == "lstm" and not count(model.get("hidden")):
        return f"sidecar model.hidden must be a positive integer, is {model.get('hidden')!r}"
    return None


def session_options(threads: int = DEFAULT_THREADS):
    """One sequential graph on ``threads`` intra-op threads whose idle workers sleep instead of spinning.

    onnxruntime's workers spin between calls by default: in a 30 Hz loop that does other work between its network
    calls, a spinning worker burned a second core for nothing (CPU time per step 2.3x its wall time).
    """
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    so.log_severity_level = 3
    so.add_session_config_entry("session.intra_op.allow_spinning", "0")
    so.add_session_config_entry("session.inter_op.allow_spinning", "0")
    return so


class ModelRuntime:
    """A loaded network. ``run(x (B, input size))`` -> (y (B, output size), gating (B, K) or None).

    ``network`` is its entry of ``NETWORKS`` (``input``/``output`` its layouts). The LSTM baseline keeps
    its recurrent state between calls (per batch row); ``reset()`` clears it.

    ``threads="auto"`` holds a one-thread and a two-thread session and times every call: per batch size it runs the
    one whose recent calls were faster (:attr:`choices`, :meth:`thread_report`: wall and CPU ms per call), trying the
    other now and then. The two give the same bits (onnxruntime splits the rows and columns of a product between
    its threads, never the sums; tests check it), so the choice changes the time only, never the motion.
    """

    def __init__(
        self, path: str | os.PathLike, network: str, threads: int | str = DEFAULT_THREADS, check_hash: bool = True
    ):
        import onnxruntime as ort

        path = Path(path)
        if path.suffix == ".json":
            path = path.with_suffix(".onnx")
        self.path = path
        self.network = get_network(network)
        self.input, self.output = self.network.input, self.network.output
        self.meta = read_sidecar(path, check_hash, network)
        if threads == "auto":
            counts = (1, 2) if (os.cpu_count() or 1) >= 2 else (1,)
        elif isinstance(threads, int) and threads >= 1:
            counts = (threads,)
        else:
            raise ValueError(f"threads must be a positive integer or 'auto', got {threads!r}")
        try:
            self.sessions = {
                t: ort.InferenceSession(str(path), session_options(t), providers=["CPUExecutionProvider"])
                for t in counts
            }
        except Exception as e:  # onnxruntime raises its own pybind exception types
            raise ModelError(path, f"onnxruntime cannot load the file ({type(e).__name__}: {str(e)[:200]})") from None
        self.session = self.sessions[counts[0]]
        self.choices: dict[int, int] = {}  # batch size -> the thread count it runs on
        self._times: dict[int, dict[int, tuple[deque, deque]]] = {}  # batch -> threads -> recent (wall, CPU) ms
        self._calls: dict[int, int] = {}
        names = [i.name for i in self.session.get_inputs()]
        outs = [o.name for o in self.session.get_outputs()]
        if names != self.meta.get("inputs") or outs != self.meta.get("outputs"):
            raise ModelError(
                path,
                f"graph inputs/outputs {names}/{outs} differ from the sidecar's "
                f"{self.meta.get('inputs')}/{self.meta.get('outputs')}",
            )
        self.kind = self.meta["model"]["kind"]
        self.n_in, self.n_out = self.input.size, self.output.size
        self.experts = self.meta["model"].get("experts") if self.kind == "moe" else None
        self._out_names = outs
        self._state: tuple[np.ndarray, np.ndarray] | None = None

    def reset(self) -> None:
        self._state = None

    def run(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        x = np.ascontiguousarray(x, dtype=np.float32)
        single = x.ndim == 1
        if single:
            x = x[None]
        if x.shape[-1] != self.n_in:
            raise ValueError(f"input has {x.shape[-1]} features, the {self.network.name} takes {self.n_in}")
        gating = None
        pick = None if len(self.sessions) == 1 else self._pick(len(x))
        session = self.session if pick is None else self.sessions[pick]
        if pick is not None:
            w, c = time.perf_counter(), time.process_time()
        if self.kind == "lstm":
            hs = self.meta["model"]["hidden"]
            if self._state is None or self._state[0].shape[1] != len(x):
                self._state = (np.zeros((1, len(x), hs), np.float32), np.zeros((1, len(x), hs), np.float32))
            y, h, c = session.run(self._out_names, {"x": x, "h": self._state[0], "c": self._state[1]})
            self._state = (h, c)
        elif self.kind == "moe":
            y, gating = session.run(self._out_names, {"x": x})
        else:
            (y,) = session.run(self._out_names, {"x": x})
        if pick is not None:
            self._record(len(x), pick, (time.perf_counter() - w) * 1e3, (time.process_time() - c) * 1e3)
        if single:
            return y[0], None if gating is None else gating[0]
        return y, gating

    __call__ = run

    def _pick(self, batch: int) -> int:
        """The thread count for this call: each count a few times first, then the one with the lowest recent median
        wall time, and every :data:`EXPLORE_EVERY` calls another one (the host's load moves, so the choice does)."""
        st = self._times.setdefault(batch, {t: (deque(maxlen=WINDOW), deque(maxlen=WINDOW)) for t in self.sessions})
        n = self._calls[batch] = self._calls.get(batch, 0) + 1
        fewest = min(st, key=lambda t: len(st[t][0]))
        if len(st[fewest][0]) < MIN_SAMPLES:
            return fewest
        best = self.choices.get(batch, fewest)
        if n % EXPLORE_EVERY == 0:
            return next(t for t in st if t != best)
        return best

    def _record(self, batch: int, t: int, wall_ms: float, cpu_ms: float) -> None:
        st = self._times[batch]
        st[t][0].append(wall_ms)
        st[t][1].append(cpu_ms)
        if t != self.choices.get(batch) or batch not in self.choices:  # a try of another count: choose again
            if all(len(v[0]) >= MIN_SAMPLES for v in st.values()):
                self.choices[batch] = min(st, key=lambda k: sorted(st[k][0])[len(st[k][0]) // 2])

    def thread_report(self) -> dict[int, dict[int, dict[str, float]]]:
        """Per batch size and thread count: the recent median wall and CPU ms per call, and the calls timed."""
        return {
            b: {
                t: {"wall_ms": float(np.median(w)), "cpu_ms": float(np.median(c)), "calls": len(w)}
                for t, (w, c) in st.items()
                if len(w)
            }
            for b, st in self._times.items()
        }


class GeneratorRuntime(ModelRuntime):
    """A loaded motion generator (:class:`ModelRuntime` of the "generator" network)."""

    def __init__(self, path: str | os.PathLike, threads: int | str = DEFAULT_THREADS, check_hash: bool = True):
        super().__init__(path, "generator", threads, check_hash)


def load_model(
    path: str | os.PathLike, network: str, threads: int | str = DEFAULT_THREADS, check_hash: bool = True
) -> ModelRuntime:
    """Load an exported model of ``network`` (a name in ``NETWORKS``; ``.onnx`` with its ``.json`` sidecar) for
    inference."""
    if network == "generator":
        return GeneratorRuntime(path, threads, check_hash)
    return ModelRuntime(path, network, threads, check_hash)


def load_generator_model(path: str | os.PathLike, threads: int = DEFAULT_THREADS) -> GeneratorRuntime:
    """Load an exported generator (``.onnx`` with its ``.json`` sidecar) for inference."""
    return GeneratorRuntime(path, threads)
