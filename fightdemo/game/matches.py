"""Many independent two-fighter matches stepped together: each network called once per step for all their fighters.

This is what fills CI with matches and tunes the AI: N matches cost one generator call at batch 2N per step
instead of N calls at batch 2. Every match keeps its own script, seed, events and summary; a match's summary is the
one ``runner.run`` gives for it alone (the same motion: the networks treat the rows of a batch independently).
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace

import numpy as np
from tqdm import tqdm

from fightdemo.game.fighter import start_fighters
from fightdemo.game.models import Models
from fightdemo.game.runner import reload_layers, summarise
from fightdemo.game.sim import DT, step_groups

TOTAL_KEYS = ("attacks_launched", "attacks_in_range", "hits", "blocked", "avoidances", "reactions")


def run_matches(
    scripts: list,
    models: Models,
    seeds: list[int],
    frames: int | None = None,
    targeting: bool = True,
    ai_both: bool = False,
    progress: bool = False,
) -> dict:
    """Run one two-fighter match per script (ScriptInput), match m's fighters seeded ``seeds[m]``, all stepped
    together; returns ``{"matches": [summary per match], "totals": {...}}``.

    Step times are the whole batch's (every match shares them); the totals add the matches' counts and say whether
    the batch stepped in real time (median step within one 30 Hz frame).
    """
    if len(scripts) != len(seeds):
        raise ValueError(f"{len(scripts)} scripts but {len(seeds)} seeds: give one seed per match")
    frames = frames or max(s.frames for s in scripts)
    groups = [start_fighters(models, 2, seed) for seed in seeds]
    n = len(groups)
    positions = np.empty((n, 2, frames) + groups[0][0].character.positions.shape)
    roots = np.empty((n, frames, 2, 3))
    events: list[list[dict]] = [[] for _ in groups]
    pens: list[list[tuple[float, float]]] = [[] for _ in groups]
    totals, last_error = [], ""
    for frame in tqdm(range(frames), desc=f"{n} matches", unit="step", disable=not progress, file=sys.stderr):
        last_error = reload_layers(models, last_error)
        commands = []
        for s in scripts:
            s.poll()
            cmds = [s.command(k + 1, frame) for k in range(2)]
            commands.append([replace(c, ai=True) for c in cmds] if ai_both else cmds)
        t = time.perf_counter()
        groups, infos = step_groups(groups, commands, models, targeting)
        totals.append((time.perf_counter() - t) * 1e3)
        for m, (g, info) in enumerate(zip(groups, infos, strict=True)):
            for k, f in enumerate(g):
                positions[m, k, frame] = f.character.positions
                roots[m, frame, k] = f.character.root_pos
            events[m] += [{**e, "frame": frame} for e in info.events]
            if info.penetration is not None:
                pens[m].append(info.penetration)
    matches = [
        {"match": m + 1, "seed": seeds[m]}
        | summarise(frames, groups[m], list(positions[m]), totals, list(roots[m]), events[m], pens[m], targeting)
        for m in range(n)
    ]
    step_ms = float(np.median(totals))
    out = {
        "matches": n,
        "fighters": 2 * n,
        "frames": frames,
        "step_ms_median": step_ms,
        "step_ms_p95": float(np.percentile(totals, 95)),
        "ms_per_match": step_ms / n,
        "real_time": step_ms <= DT * 1e3,
        "finite": all(s["finite"] for s in matches),
    }
    out |= {k: sum(s[k] for s in matches) for k in TOTAL_KEYS}
    return {"matches": matches, "totals": out}


def format_matches(result: dict) -> str:
    """One line per match and a line of totals."""
    lines = []
    for s in result["matches"]:
        lines.append(
            f"match {s['match']:>3} (seed {s['seed']}): {s['attacks_launched']} strikes, {s['hits']} hits, "
            f"{s['blocked']} blocked, {s['avoidances']} avoidances, {s['reactions']} reactions; "
            f"motion {s['motion_sha256'][:12]}{'' if s['finite'] else ', NOT FINITE'}"
        )
    t = result["totals"]
    lines.append(
        f"{t['matches']} matches ({t['fighters']} fighters), {t['frames']} steps: "
        f"step median {t['step_ms_median']:.2f} ms, p95 {t['step_ms_p95']:.2f} ms "
        f"({t['ms_per_match']:.2f} ms per match; "
        f"{'real time' if t['real_time'] else 'slower than real time'} at 30 Hz); "
        + ", ".join(f"{t[k]} {k.replace('_', ' ')}" for k in TOTAL_KEYS)
    )
    return "\n".join(lines)
