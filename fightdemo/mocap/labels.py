"""Content labels (walk, run, punch, kick, dodge, fall, block, idle, ...) from file names or a JSON sidecar."""

from __future__ import annotations

import json
import re
from pathlib import Path

_BANDAI = {
    "walk": "walk",
    "walk-back": "walk",
    "walk-left": "walk",
    "walk-right": "walk",
    "walk-turn-left": "turn",
    "walk-turn-right": "turn",
    "run": "run",
    "dash": "run",
    "punch": "punch",
    "kick": "kick",
    "slash": "slash",
    "bow": "gesture",
    "bye": "gesture",
    "byebye": "gesture",
    "guide": "gesture",
    "call": "gesture",
    "respond": "gesture",
    "dance-short": "dance",
    "dance-long": "dance",
}
# Ordered: the first pattern found in the lower-cased file name wins.
_PATTERNS = [
    ("getup", "getup"),
    ("spinkick", "kick"),
    ("kick", "kick"),
    ("punch", "punch"),
    ("dodge", "dodge"),
    ("fall", "fall"),
    ("block", "block"),
    ("parry", "block"),
    ("idle", "idle"),
    ("standoff", "idle"),
    ("taunt", "taunt"),
    ("combo", "combo"),
    ("counter", "combo"),
    ("slash", "slash"),
    ("stab", "slash"),
    ("atk_", "slash"),
    ("shield", "slash"),
    ("turn", "turn"),
    ("walk", "walk"),
    ("jog", "run"),
    ("run", "run"),
    ("crawl", "crawl"),
    ("dance", "dance"),
    ("roll", "acrobatics"),
    ("flip", "acrobatics"),
    ("cartwheel", "acrobatics"),
    ("jump", "acrobatics"),
    ("spin", "acrobatics"),
]


def label_for(path: str | Path) -> tuple[str, str | None]:
    """(label, style) of a clip: a ``<name>.json`` beside it with "label"/"style" wins over the name."""
    path = Path(path)
    side = path.with_suffix(".json")
    if side.is_file():
        try:
            data = json.loads(side.read_text())
            if isinstance(data, dict) and isinstance(data.get("label"), str):
                return data["label"], data.get("style")
        except (OSError, json.JSONDecodeError):
            pass
    stem = path.stem.lower()
    m = re.match(r"dataset-\d+_(.+?)_([a-z-]+)_\d+$", stem)
    if m and m.group(1) in _BANDAI:
        return _BANDAI[m.group(1)], m.group(2)
    for pattern, label in _PATTERNS:
        if pattern in stem:
            return label, None
    return "other", None
