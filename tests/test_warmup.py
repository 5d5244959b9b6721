"""The first start: the shipped compiled kernels are the current kernels' and load without compiling; where they do
not fit, the parallel compile (the recorded argument types are the step's, a cached machine skips it, a new one
compiles in one worker per share and leaves the marker)."""

import json
import os
import subprocess
import sys
import zipfile

import pytest

from fightdemo import kernels, warmup
from fightdemo.kernels import shipped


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
    monkeypatch.setattr(kernels, "SEEDED", False)  # the shipped kernels do not fit (another numba, say)
    _Worker.started = []
    monkeypatch.setattr(warmup.subprocess, "Popen", _Worker)
    lines = []
    assert warmup.precompile(log=lines.append, jobs=3) >= 0.0
    assert [a[-1] for a in _Worker.started] == ["0/3", "1/3", "2/3"] and marker.is_file()
    assert lines[0].startswith("fightdemo: first start on this machine: compiling the simulation") and len(lines) == 2
    _Worker.started = []
    assert warmup.precompile(log=lines.append) == 0.0 and _Worker.started == [] and len(lines) == 2  # cached: silent


def test_precompile_with_the_shipped_kernels_starts_no_worker(tmp_path, monkeypatch):
    marker = tmp_path / "cache" / "fightdemo-warm-x"
    monkeypatch.setattr(warmup, "_marker", lambda: marker)
    monkeypatch.setattr(kernels, "SEEDED", True)
    monkeypatch.setattr(warmup, "load_cached", lambda: True)
    _Worker.started = []
    monkeypatch.setattr(warmup.subprocess, "Popen", _Worker)
    assert warmup.pending() is False  # no marker yet, but nothing to compile
    lines = []
    assert warmup.precompile(log=lines.append) == 0.0 and _Worker.started == [] and lines == []
    assert marker.read_text().startswith("loaded the shipped kernels")


def test_shipped_kernels_that_do_not_load_are_compiled(tmp_path, monkeypatch):
    marker = tmp_path / "cache" / "fightdemo-warm-x"
    monkeypatch.setattr(warmup, "_marker", lambda: marker)
    monkeypatch.setattr(kernels, "SEEDED", True)
    monkeypatch.setattr(warmup, "load_cached", lambda: False)  # copied, but numba finds them unfit
    _Worker.started = []
    monkeypatch.setattr(warmup.subprocess, "Popen", _Worker)
    lines = []
    assert warmup.precompile(log=lines.append, jobs=2) >= 0.0
    assert [a[-1] for a in _Worker.started] == ["0/2", "1/2"] and lines[0].startswith("fightdemo: first start")


def test_the_shipped_archive_is_the_current_kernels():
    """compiled.zip was compiled from these kernels' source and argument types, for numba's generic CPU."""
    made = shipped.manifest()
    assert made is not None, f"{shipped.ARCHIVE}: missing or unreadable"
    assert made["sources"] == shipped.sources_key(), (
        "the kernels changed since compiled.zip was made: run `python -m fightdemo.warmup --ship`"
    )
    assert made["cpu"] == "generic" and made["features"] == ""
    with zipfile.ZipFile(shipped.ARCHIVE) as z:
        names = set(z.namelist())
    for name in json.loads(warmup.SIGNATURES.read_text()):
        module, function = name.split(".")
        assert any(n.startswith(f"{module}.{function}-") and n.endswith(".nbi") for n in names), name


def test_seed_copies_once_and_only_what_fits(tmp_path, monkeypatch):
    monkeypatch.setattr(shipped, "cache_folder", lambda: tmp_path)
    assert shipped.seed()
    with zipfile.ZipFile(shipped.ARCHIVE) as z:
        files = [n for n in z.namelist() if n != shipped.MANIFEST]
        assert all((tmp_path / n).read_bytes() == z.read(n) for n in files)
    (tmp_path / files[0]).write_bytes(b"numba's own since")
    assert shipped.seed() and (tmp_path / files[0]).read_bytes() == b"numba's own since"  # once per target
    assert not [f for f in tmp_path.iterdir() if f.name.startswith(".")]  # no half-written file left
    other = tmp_path / "other"
    monkeypatch.setattr(shipped, "cache_folder", lambda: other)
    monkeypatch.setattr(shipped, "target", lambda: {**shipped.manifest(), "numba": "0.0"})
    assert not shipped.seed() and not other.exists()


def test_a_damaged_archive_copies_nothing_and_raises_nothing(tmp_path, monkeypatch):
    data = bytearray(shipped.ARCHIVE.read_bytes())
    with zipfile.ZipFile(shipped.ARCHIVE) as z:
        info = next(i for i in z.infolist() if i.filename.endswith(".nbc"))
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    data[start : start + 64] = bytes(64)  # the member's deflate stream
    broken = tmp_path / "compiled.zip"
    broken.write_bytes(bytes(data))
    monkeypatch.setattr(shipped, "ARCHIVE", broken)
    monkeypatch.setattr(shipped, "cache_folder", lambda: tmp_path / "cache")
    assert shipped.seed() is False and not (tmp_path / "cache" / info.filename).exists()


def test_the_seeded_folder_is_the_one_numba_loads_from():
    from pathlib import Path

    assert shipped.cache_folder() == Path(kernels.locomotion.pull_root._cache._cache_path)


def test_a_fresh_cache_loads_the_shipped_kernels_without_compiling(tmp_path):
    """A new machine (an empty numba cache): every kernel of the step comes from the archive, none compiles."""
    if not shipped.fits_platform():
        pytest.skip(f"compiled.zip is for another OS, machine or Python: {shipped.manifest()}")
    assert shipped.manifest() == shipped.target(), "run `python -m fightdemo.warmup --ship` (or install numba 0.68.1)"
    code = (
        "import json; from fightdemo import kernels, warmup; t = warmup.precompile(); "
        "sigs = json.loads(warmup.SIGNATURES.read_text()); "
        "print(json.dumps([kernels.SEEDED, t, sum(sum(warmup._kernel(n).stats.cache_misses.values()) for n in sigs),"
        " sum(sum(warmup._kernel(n).stats.cache_hits.values()) for n in sigs), sum(map(len, sigs.values()))]))"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True, timeout=300)
    seeded, seconds, misses, hits, n = json.loads(out.stdout.strip().splitlines()[-1])
    assert seeded and seconds == 0.0 and misses == 0 and hits == n, out.stderr
