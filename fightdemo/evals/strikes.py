"""Strike trials: one fighter strikes at a standing opponent placed at a random distance and bearing in front of it.

Measures the hit rate with targeting on and off, and with the opponent avoiding (pressing avoid one frame after the
launch) or not. ``python -m fightdemo.evals.strikes --trials 20`` prints the table; every trial is seeded.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from fightdemo.game.fighter import new_fighter
from fightdemo.game.models import Models, load_models
from fightdemo.game.sim import step
from fightdemo.input.command import Command

DISTANCE = (0.9, 1.3)  # metres between the roots
BEARING = 0.5  # rad either side of straight ahead
LAUNCH, FRAMES = 5, 50


def strike_trial(
    models: Models, kind: str, distance: float, bearing: float, seed: int, targeting: bool, avoid: bool
) -> bool:
    """Whether one strike of ``kind`` hits; the opponent stands (and presses avoid after the launch when ``avoid``)."""
    p2 = np.array([np.sin(bearing) * distance, 0.0, np.cos(bearing) * distance])
    fs = [new_fighter(models, np.zeros(3), 0.0, seed=seed), new_fighter(models, p2, np.pi + bearing, seed=1000 + seed)]
    for frame in range(FRAMES):
        cmds = [Command(**{kind: frame == LAUNCH}), Command(avoid=avoid and frame == LAUNCH + 1)]
        fs, info = step(fs, cmds, models, targeting=targeting)
        if any(e["type"] == "hit" for e in info.events):
            return True
    return False


def strike_rates(models: Models, kinds: tuple[str, ...] = ("punch", "kick"), trials: int = 20, seed: int = 0) -> dict:
    """Hit rate per kind for targeting on/off (opponent standing) and for targeting on against an avoiding opponent."""
    rng = np.random.default_rng(seed)
    out = {}
    for kind in kinds:
        rows = {"targeting_on": 0, "targeting_off": 0, "targeting_on_avoiding": 0}
        for t in range(trials):
            d, b = rng.uniform(*DISTANCE), rng.uniform(-BEARING, BEARING)
            rows["targeting_on"] += strike_trial(models, kind, d, b, t, True, False)
            rows["targeting_off"] += strike_trial(models, kind, d, b, t, False, False)
            rows["targeting_on_avoiding"] += strike_trial(models, kind, d, b, t, True, True)
        out[kind] = {k: v / trials for k, v in rows.items()} | {"trials": trials}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    print(json.dumps(strike_rates(load_models(threads=1), trials=args.trials, seed=args.seed), indent=1))


if __name__ == "__main__":
    main()
