"""threads="auto": one- and two-thread sessions give the same bits, each batch size runs on the count measured faster,
and the other is tried again now and then."""

import os

import numpy as np
import pytest

from fightdemo.nets import runtime
from fightdemo.nets.runtime import load_model

pytestmark = pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="needs two cores for a two-thread session")


@pytest.mark.parametrize("network", ["generator", "locomotion"])
def test_two_threads_give_the_same_bits(network):
    m = load_model(f"models/{network}.onnx", network, threads="auto")
    assert set(m.sessions) == {1, 2}
    rng = np.random.default_rng(1)
    for batch in (1, 2, 5, 32):
        x = rng.standard_normal((batch, m.n_in)).astype(np.float32)
        a = m.sessions[1].run(None, {"x": x})
        b = m.sessions[2].run(None, {"x": x})
        assert all(np.array_equal(p, q) for p, q in zip(a, b, strict=True))


def test_each_batch_size_runs_on_the_faster_count_and_tries_the_other(monkeypatch):
    m = load_model("models/locomotion.onnx", "locomotion", threads="auto")
    x = np.zeros((2, m.n_in), np.float32)
    used = []
    pick = m._pick
    monkeypatch.setattr(m, "_pick", lambda b: used.append(pick(b)) or used[-1])
    for _ in range(2 * runtime.MIN_SAMPLES):
        m.run(x)
    assert sorted(used) == [1] * runtime.MIN_SAMPLES + [2] * runtime.MIN_SAMPLES  # both timed first
    report = m.thread_report()[2]
    assert set(report) == {1, 2} and all(
        v["calls"] == runtime.MIN_SAMPLES and v["wall_ms"] > 0 for v in report.values()
    )
    best = m.choices[2]
    assert best == min(report, key=lambda t: report[t]["wall_ms"])
    used.clear()
    for _ in range(runtime.EXPLORE_EVERY):
        m.run(x)
    assert 3 - best in used and used.count(best) > used.count(3 - best)  # mostly the best, and a try of the other
    with pytest.raises(ValueError, match="positive integer or 'auto'"):
        load_model("models/locomotion.onnx", "locomotion", threads="many")
