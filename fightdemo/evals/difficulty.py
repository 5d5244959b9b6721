"""AI difficulty measured: seeded headless AI-vs-AI matches between two levels, sides alternating, and who won.

Each match is ``fightdemo run --random SECONDS --ai-both --difficulty A,B --seed K`` (B,A on odd seeds, so neither
level always starts on the left): the shipped rules, played until the match is over or ``max_seconds`` ran out.
"""

from __future__ import annotations

import sys
import time

from tqdm import tqdm

from fightdemo.game.models import Models
from fightdemo.game.rules import Rules
from fightdemo.game.sim import run
from fightdemo.input.script import ScriptInput, random_script


def difficulty_matches(
    models: Models, rules: Rules, a: str, b: str, matches: int = 20, first_seed: int = 0, max_seconds: float = 300.0
) -> list[dict]:
    """One row per match: seed, which fighter played ``a``, the winning level (None: unfinished, "draw"), result."""
    rows = []
    for seed in tqdm(range(first_seed, first_seed + matches), desc=f"{a} vs {b}", unit="match", file=sys.stderr):
        levels = (a, b) if seed % 2 == 0 else (b, a)
        t = time.perf_counter()
        s = run(
            ScriptInput(random_script(max_seconds, seed=seed)), models, seed=seed, ai_both=True, rules=rules,
            ai_levels=levels,
        )  # fmt: skip
        m = s["match"]
        won = None if m["winner"] is None else "draw" if m["winner"] == 0 else levels[m["winner"] - 1]
        rows.append(
            {
                "seed": seed,
                "fighter1": levels[0],
                "fighter2": levels[1],
                "winner": won,
                "wins": m["wins"],
                "seconds": round(s["frames"] / 30, 1),
                "wall_s": round(time.perf_counter() - t, 1),
                "result": m["result"],
            }
        )
    return rows


def format_difficulty(rows: list[dict], a: str, b: str) -> str:
    """A Markdown table of the matches and the share each level won."""
    lines = [
        "| seed | fighter 1 | fighter 2 | winner | rounds | match s | result |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(
            f"| {r['seed']} | {r['fighter1']} | {r['fighter2']} | {r['winner']} | {r['wins'][0]}-{r['wins'][1]} "
            f"| {r['seconds']} | {r['result']} |"
        )
    n = len(rows)
    won = {lv: sum(r["winner"] == lv for r in rows) for lv in (a, b, "draw", None)}
    lines.append("")
    lines.append(
        f"{a} won {won[a]}/{n} ({100 * won[a] / max(n, 1):.0f} %), {b} won {won[b]}/{n}, draws {won['draw']}, "
        f"unfinished {won[None]}"
    )
    return "\n".join(lines)
