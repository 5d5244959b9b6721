"""The move set: strikes cut from every attack clip, the designer's moves.toml (errors with file and line), and
``fightdemo moves``."""

from __future__ import annotations

import json

import pytest

from fightdemo import resources
from fightdemo.cli import main
from fightdemo.control.clipdb import load_clipdb
from fightdemo.control.moves import MovesError, load_moves, move_rows
from fightdemo.game.models import FILES, button_kinds, move_set
from fightdemo.mocap.bvh import write_bvh
from tests.synthetic import canonical_bvh, punch_motion


@pytest.fixture(scope="module")
def clips():
    return load_clipdb(resources.data_dir("models") / FILES["clips"])


def test_every_attack_clip_gives_strikes(clips):
    _, strikes, error = move_set(clips, None)
    kinds = {k: sum(s.kind == k for s in strikes) for k in ("punch", "kick", "signature")}
    assert error is None and kinds["punch"] >= 40 and kinds["kick"] >= 15 and kinds["signature"] >= 6
    sources = {clips.clips[s.clip]["source"] for s in strikes}
    assert sources == {"bandai", "deepmimic", "reallusion"}
    for s in strikes:  # a strike's peak lies inside its frames, and no limb repeats a strike within 12 frames
        assert s.start <= s.peak <= s.end < clips.clips[s.clip]["frames"]
    same = {}
    for s in strikes:
        same.setdefault((s.clip, s.limb), []).append(s.peak)
    assert all(
        b - a >= 12 for peaks in same.values() for a, b in zip(sorted(peaks)[:-1], sorted(peaks)[1:], strict=True)
    )


def _write(tmp_path, text: str):
    path = tmp_path / "moves.toml"
    path.write_text(text)
    return path


GOOD = """# a comment
[[move]]
clip = "Atk_Kick"
frames = [5, 50]
button = "RT"

  kind = "kick"
"""


def test_a_designer_adds_a_move(clips, tmp_path):
    path = _write(tmp_path, GOOD)
    db, moves = load_moves(path, clips)
    (m,) = moves
    assert (m.trigger, m.kind, m.start, m.end) == ("advanced_r", "kick", 5, 50) and m.limb in ("Foot_L", "Foot_R")
    assert 5 <= m.peak <= 50 and m.origin.endswith("moves.toml:2") and db is clips
    _, strikes, error = move_set(clips, path)
    assert error is None and strikes[-1] == m and button_kinds(strikes)["advanced_r"] == {"kick"}


def test_a_move_from_a_bvh_file(clips, tmp_path):
    write_bvh(tmp_path / "my_jab.bvh", canonical_bvh(punch_motion("R")))
    path = _write(tmp_path, '[[move]]\nbvh = "my_jab.bvh"\nbutton = "A"\nlimb = "Hand_R"\n')
    db, (m,) = load_moves(path, clips)
    assert len(db.clips) == len(clips.clips) + 1 and m.clip == len(clips.clips) and m.trigger == "punch"
    assert (
        db.clips[-1]["name"] == "my_jab"
        and db.arrays["key_pos"].shape[0] == db.clips[-1]["start"] + db.clips[-1]["frames"]
    )
    row = move_rows(db, [m])[0]
    assert row["clip"] == "my_jab" and row["reach_cm"] > 0


@pytest.mark.parametrize(
    "text, line, words",
    [
        (GOOD.replace('"Atk_Kick"', '"Atk_Nope"'), 3, "clip 'Atk_Nope' is not in the clip database"),
        (GOOD.replace("[5, 50]", "[5, 500]"), 4, "frames [5, 500] out of range: clip 'Atk_Kick' has frames 0..72"),
        (GOOD.replace('"RT"', '"Z"'), 5, "unknown button 'Z'"),
        (GOOD.replace('"kick"', '"dance"'), 7, "kind 'dance'"),
        (GOOD + 'colour = "red"\n', 8, "unknown key 'colour'"),
        (GOOD + '[[move]]\nclip = "Atk_Kick"\n', 8, "no button"),
        (GOOD.replace('clip = "Atk_Kick"', 'bvh = "missing.bvh"'), 3, "bvh file 'missing.bvh' not found"),
        ("[[move]\n", 1, "not valid TOML"),
    ],
)
def test_a_bad_move_names_the_file_and_line(clips, tmp_path, text, line, words):
    path = _write(tmp_path, text)
    with pytest.raises(MovesError) as e:
        load_moves(path, clips)
    assert str(e.value).startswith(f"{path}:{line}: ") and words in str(e.value)
    db, strikes, error = move_set(clips, path)  # the game keeps the moves it had
    assert error == str(e.value) and db is clips and all(s.origin == "auto" for s in strikes)


def test_moves_command(tmp_path, capsys):
    assert main(["moves", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert all({"kind", "button", "clip", "frames", "targeted_peak_m"} <= set(r) for r in rows)
    assert {r["button"] for r in rows} >= {"punch", "kick", "signature", "advanced_l", "advanced_r"}
    assert all(("reach_cm" in r) != ("height_cm" in r) for r in rows)
    bad = _write(tmp_path, GOOD.replace('"RT"', '"Z"'))
    assert main(["moves", "--moves", str(bad)]) == 2
    out, err = capsys.readouterr()
    assert f"{bad}:5: unknown button 'Z'" in err and "| X (kick) | kick |" in out
