"""The first start's parallel kernel compile: the recorded argument types are the step's, a cached machine skips it,
a new one compiles in one worker per share and leaves the marker."""

import json
import subprocess
import sys

from fightdemo import warmup


def test_recorded_signatures_are_the_steps(tmp_path):
    """A fresh process (no other test's calls) records the same kernels and argument types as the shipped file."""
    out = tmp_path / "sigs.json"
    subprocess.run([sys.executable, "-m", "fightdemo.warmup", "--record", "--out", str(out)], check=True, timeout=300)
    assert json.loads(out.read_text()) == json.loads(warmup.SIGNATURES.read_text())
    expected = {"character.character_pose", "character.solve_legs", "locomotion.spring_roots", "layering.blend_keys"}
    assert expected <= set(json.loads(out.read_text()))


def test_every_recorded_signature_parses():
    for name, sigs in json.loads(warmup.SIGNATURES.read_text()).items():
        assert name in warmup.entry_points()
        for s in sigs:
            assert len(warmup._signature(s)) >= 2


class _Worker:
    def __init__(self, args, **kw):
        _Worker.started.append(args)

    def wait(self):
        return 0


def test_precompile_runs_once_per_machine(tmp_path, monkeypatch):
    marker = tmp_path / "cache" / "fightdemo-warm-x"
    monkeypatch.setattr(warmup, "_marker", lambda: marker)
    _Worker.started = []
    monkeypatch.setattr(warmup.subprocess, "Popen", _Worker)
    lines = []
    assert warmup.precompile(log=lines.append, jobs=3) >= 0.0
    assert [a[-1] for a in _Worker.started] == ["0/3", "1/3", "2/3"] and marker.is_file()
    assert lines[0].startswith("fightdemo: first start on this machine: compiling the simulation") and len(lines) == 2
    _Worker.started = []
    assert warmup.precompile(log=lines.append) == 0.0 and _Worker.started == [] and len(lines) == 2  # cached: silent
