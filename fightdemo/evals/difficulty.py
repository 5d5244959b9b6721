"""AI difficulty measured: seeded headless AI-vs-AI matches between two levels, sides alternating, and who won.

Each match is ``fightdemo run --random SECONDS --ai-both --difficulty A,B --seed K`` (B,A on odd seeds, so neither
level always starts on the left): the shipped rules, played until the match is over or ``max_seconds`` ran out.
"""

from __future__ import annotations

import sys
import time
from concurrent.futures import ProcessPoolExecutor

from tqdm import tqdm

from fightdemo.game.models import load_models
from fightdemo.game.rules import Rules
from fightdemo.game.runner import run
from fightdemo.input.script import ScriptInput, random_script

_MODELS: dict = {}


def one_match(models_dir: str | None, rules: Rules, a: str, b: str, seed: int, max_seconds: float) -> dict:
    """One seeded match (level ``a`` as fighter 1 on even seeds, as fighter 2 on odd ones) and who won it."""
    if models_dir not in _MODELS:  # once per worker process
        _MODELS[models_dir] = load_models(models_dir, threads=1)
    levels = (a, b) if seed % 2 == 0 else (b, a)
    t = time.perf_counter()
    s = run(
        ScriptInput(random_script(max_seconds, seed=seed)), _MODELS[models_dir], seed=seed, ai_both=True, rules=rules,
        ai_levels=levels,
    )  # fmt: skip
    m = s["match"]
    won = None if m["winner"] is None else "draw" if m["winner"] == 0 else levels[m["winner"] - 1]
    return {
        "seed": seed,
        "fighter1": levels[0],
        "fighter2": levels[1],
        "winner": won,
        "wins": m["wins"],
        "seconds": round(s["frames"] / 30, 1),
        "wall_s": round(time.perf_counter() - t, 1),
        "result": m["result"],
    }


def difficulty_matches(
    models_dir: str | None,
    rules: Rules,
    a: str,
    b: str,
    matches: int = 20,
    first_seed: int = 0,
    max_seconds: float = 300.0,
    jobs: int = 1,
) -> list[dict]:
    """One row per match, in seed order: seed, the levels' sides, the winning level (None: unfinished, "draw"), result.

    ``jobs`` > 1 plays matches in that many worker processes (each match is deterministic, so the rows are the same).
    """
    seeds = list(range(first_seed, first_seed + matches))
    bar = tqdm(total=len(seeds), desc=f"{a} vs {b}", unit="match", file=sys.stderr)
    rows = []
    if jobs <= 1:
        for seed in seeds:
            rows.append(one_match(models_dir, rules, a, b, seed, max_seconds))
            bar.update()
    else:
        with ProcessPoolExecutor(jobs) as pool:
            futures = [pool.submit(one_match, models_dir, rules, a, b, seed, max_seconds) for seed in seeds]
            for f in futures:
                rows.append(f.result())
                bar.update()
    bar.close()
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
