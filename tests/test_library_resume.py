"""Resumable import: the index is written as clips arrive, and a second import skips files whose content is
unchanged."""

from __future__ import annotations

import json

import pytest

from fightdemo.mocap import library
from fightdemo.mocap.bvh import write_bvh
from tests.synthetic import canonical_bvh, punch_motion, walk_motion


@pytest.fixture
def folder(tmp_path):
    src = tmp_path / "bvh"
    src.mkdir()
    for i in range(3):
        write_bvh(src / f"walk_{i}.bvh", canonical_bvh(walk_motion(1.0 + i)))
    return src


def test_an_interrupted_import_keeps_what_it_did(folder, tmp_path, monkeypatch):
    out = tmp_path / "clips"
    real, calls = library._work, []

    def work(args):
        calls.append(args)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(args)

    monkeypatch.setattr(library, "_work", work)
    with pytest.raises(KeyboardInterrupt):
        library.import_library([folder], out, jobs=1, progress=False)
    index = json.loads((out / "index.json").read_text())
    assert not index["complete"] and index["done"] == 2 and len(index["clips"]) == 2 and index["files"] == 3
    assert "the import stopped after 2 of 3 files; the library has 2 clips (2 bvh)" in library.library_status(out)


def test_import_again_skips_unchanged_files(folder, tmp_path):
    out = tmp_path / "clips"
    entries, _ = library.import_library([folder], out, jobs=1, progress=False)
    stamp = {e["key"]: (out / f"{e['key']}.npz").stat().st_mtime_ns for e in entries}
    write_bvh(folder / "walk_1.bvh", canonical_bvh(punch_motion(seconds=1.5)))  # changed content: imported again
    again, _ = library.import_library([folder], out, jobs=1, progress=False)
    assert [e["key"] for e in again] == [e["key"] for e in entries]
    changed = {e["key"] for e in again if (out / f"{e['key']}.npz").stat().st_mtime_ns != stamp[e["key"]]}
    assert changed == {"walk_1"}
    assert again[1]["frames"] != entries[1]["frames"] and library.library_status(out) is None
    assert library.load_motion(out, again[0]).info.get("source_sha256") is None  # bookkeeping, not clip info
