"""Match rules: health, rounds, timer, damage by region and impact speed, and the game-feel numbers, from a TOML file.

``assets/rules.toml`` holds the shipped numbers; :func:`load_rules` reads any such file and refuses bad values with a
one-line :class:`RulesError` naming the file, the table and the key. Plain data: the match state machine
(:mod:`fightdemo.game.match`) reads it, nothing here changes during a match.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from fightdemo import resources

REGIONS = ("head", "torso", "arms", "legs")


class RulesError(ValueError):
    """A malformed rules file; the message names the file, table and key."""


@dataclass(frozen=True)
class Rules:
    health: float = 100.0
    rounds: int = 3
    wins_needed: int = 2
    round_seconds: float = 45.0
    intro_seconds: float = 1.5
    end_seconds: float = 3.0
    head: float = 30.0
    torso: float = 20.0
    arms: float = 11.0
    legs: float = 12.0
    reference_speed: float = 5.0
    min_scale: float = 0.6
    max_scale: float = 1.5
    chip: float = 0.15
    hitstop_frames: int = 4
    input_buffer_frames: int = 6
    ko_slowmo: float = 0.35
    ko_slowmo_seconds: float = 1.2
    combo_window_seconds: float = 1.5
    spark_frames: int = 8

    def damage(self, region: str, speed: float, blocked: bool) -> float:
        """Health a hit on ``region`` at ``speed`` m/s takes (a blocked one: the chip share of it)."""
        scale = min(max(speed / self.reference_speed, self.min_scale), self.max_scale)
        d = getattr(self, region) * scale
        return d * self.chip if blocked else d


# table -> key -> (type, lowest allowed, highest allowed); the tables group the keys in the file only
SCHEMA: dict[str, dict[str, tuple[type, float, float]]] = {
    "match": {
        "health": (float, 1.0, 1e6),
        "rounds": (int, 1, 99),
        "wins_needed": (int, 1, 99),
        "round_seconds": (float, 1.0, 3600.0),
        "intro_seconds": (float, 0.0, 60.0),
        "end_seconds": (float, 0.0, 60.0),
    },
    "damage": {
        **{r: (float, 0.0, 1e6) for r in REGIONS},
        "reference_speed": (float, 0.01, 100.0),
        "min_scale": (float, 0.0, 100.0),
        "max_scale": (float, 0.0, 100.0),
        "chip": (float, 0.0, 1.0),
    },
    "feel": {
        "hitstop_frames": (int, 0, 60),
        "input_buffer_frames": (int, 0, 60),
        "ko_slowmo": (float, 0.05, 1.0),
        "ko_slowmo_seconds": (float, 0.0, 60.0),
        "combo_window_seconds": (float, 0.0, 60.0),
        "spark_frames": (int, 0, 300),
    },
}
assert {k for t in SCHEMA.values() for k in t} == {f.name for f in fields(Rules)}


def _value(source: str, table: str, key: str, v: Any) -> float | int:
    kind, lo, hi = SCHEMA[table][key]
    where = f"{source}: [{table}] {key}"
    if isinstance(v, bool) or not isinstance(v, int | float) or (kind is int and not isinstance(v, int)):
        want = "an integer" if kind is int else "a number"
        raise RulesError(f"{where}: must be {want}, got {v!r}")
    if not (isinstance(v, int) or math.isfinite(v)) or not lo <= v <= hi:
        shown = repr(v) if not isinstance(v, int) or abs(v) < 10**30 else "a number that large"
        raise RulesError(f"{where} = {shown} is outside [{lo:g}, {hi:g}]")
    return kind(v)


def rules_from_dict(data: dict, source: str = "<rules>") -> Rules:
    """Rules from a parsed TOML document; keys left out keep their defaults."""
    values: dict[str, float | int] = {}
    for table, body in data.items():
        if table not in SCHEMA:
            raise RulesError(f"{source}: unknown table [{table}] (tables: {', '.join(SCHEMA)})")
        if not isinstance(body, dict):
            raise RulesError(f"{source}: [{table}] must be a table, got {body!r}")
        for key, v in body.items():
            if key not in SCHEMA[table]:
                raise RulesError(f"{source}: [{table}] unknown key {key!r} (keys: {', '.join(SCHEMA[table])})")
            values[key] = _value(source, table, key, v)
    rules = Rules(**values)
    if rules.wins_needed > rules.rounds:
        raise RulesError(
            f"{source}: [match] wins_needed = {rules.wins_needed} can never be reached in rounds = {rules.rounds}"
        )
    if rules.min_scale > rules.max_scale:
        raise RulesError(f"{source}: [damage] min_scale = {rules.min_scale} is above max_scale = {rules.max_scale}")
    return rules


def load_rules(path: str | Path | None = None) -> Rules:
    """The rules in ``path`` (default: ``assets/rules.toml``)."""
    path = resources.rules_path(path)
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except OSError as e:
        raise RulesError(f"{path}: cannot read the rules: {e.strerror or e}") from e
    except tomllib.TOMLDecodeError as e:
        raise RulesError(f"{path}: not valid TOML: {e}") from e
    except UnicodeDecodeError as e:
        raise RulesError(f"{path}: not UTF-8 text (byte {e.start})") from e
    except ValueError as e:  # tomllib's int() past 4300 digits
        raise RulesError(f"{path}: not valid TOML: {e}") from e
    return rules_from_dict(data, str(path))
