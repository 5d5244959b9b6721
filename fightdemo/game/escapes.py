"""The escapes a learned avoidance chooses from: windows of the clip database's dodge, block and parry clips and of
its steps back and aside, each at several start offsets.

The list is made from the clip database alone, in a fixed order (clip index, then start frame), so the pair search
that labels it (:mod:`fightdemo.game.escape_search`) and the game that plays the network's choice
(:mod:`fightdemo.game.learned`) agree on every slot; the sidecar of ``models/avoidance.onnx`` carries it by clip name
and the game refuses a network whose escapes its clips lack.
"""

from __future__ import annotations

from dataclasses import dataclass

from fightdemo.control.clipdb import STEP_LABEL, ClipDB
from fightdemo.game.avoidance import WINDOW
from fightdemo.game.matching import Play
from fightdemo.layout import ESCAPE_SLOTS

ESCAPE_LABELS = ("dodge", "block", STEP_LABEL)
OFFSET_STEP = 6  # frames between two start offsets of one clip
MIN_WINDOW = 24  # frames an escape plays at least (a later start would end it while the strike still comes)


class EscapeError(ValueError):
    pass


@dataclass(frozen=True)
class Escape:
    """A window of a clip to play as an avoidance: frames [frame, end) of clip ``clip`` (its name), played as
    ``kind`` (dodge or block; a step plays as a dodge)."""

    clip: str
    frame: int
    end: int
    kind: str

    def to_json(self) -> list:
        return [self.clip, self.frame, self.end, self.kind]

    @staticmethod
    def from_json(v: list) -> Escape:
        return Escape(str(v[0]), int(v[1]), int(v[2]), str(v[3]))


def escape_candidates(db: ClipDB, offset_step: int = OFFSET_STEP, window: int = WINDOW) -> list[Escape]:
    """Every escape of ``db``: each dodge, block and step clip from frame 0 every ``offset_step`` frames while
    :data:`MIN_WINDOW` frames remain, ``window`` frames long (at most to the clip's end)."""
    out = []
    for c in db.clips:
        if c["label"] not in ESCAPE_LABELS:
            continue
        n = c["frames"]
        kind = "block" if c["label"] == "block" else "dodge"
        for f in range(0, max(n - MIN_WINDOW, 1), offset_step):
            out.append(Escape(c["name"], f, min(f + window, n), kind))
    if len(out) > ESCAPE_SLOTS:
        raise EscapeError(
            f"{len(out)} escapes in the clip database, more than the avoidance network's {ESCAPE_SLOTS} slots "
            f"(layout.ESCAPE_SLOTS); use a larger offset step than {offset_step}"
        )
    return out


def escape_plays(db: ClipDB, escapes: list[Escape], where: str) -> list[Play]:
    """The escapes as plays of ``db``'s clips; an :class:`EscapeError` naming ``where`` (the sidecar) and the clip
    when ``db`` lacks one or it is shorter than the escape."""
    index = {c["name"]: k for k, c in enumerate(db.clips)}
    out = []
    for e in escapes:
        k = index.get(e.clip)
        if k is None:
            raise EscapeError(
                f"{where}: escape clip {e.clip!r} is not in the clip database (rebuild it with the steps)"
            )
        if e.end > db.clips[k]["frames"]:
            n = db.clips[k]["frames"]
            raise EscapeError(f"{where}: escape {e.clip}[{e.frame}:{e.end}] ends past its {n} frames")
        out.append(Play(k, e.frame, e.end, e.kind))
    return out
