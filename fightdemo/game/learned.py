"""The learned targeting and avoidance modules at run time: one batched onnxruntime call per network per step.

:func:`fighter.plan` leaves the series these modules make as the stand-ins' (a strike's clip series unredirected,
the motion-matched avoidance clip) when ``layers.toml`` picks ``module = "learned"``; :func:`apply` then builds every
fighter's rows with the pair synthesis' own input code (:mod:`fightdemo.game.pairspace`) and runs each network once
for all fighters that need it:

- targeting, once, at a strike's launch: the network scores the aims (:mod:`fightdemo.game.aims`) and the strike is
  aimed at the best one from then on (it follows the opponent until the strike commits), bent there by the analytic
  redirect's arithmetic;
- avoidance, once, at the press: the network scores the escapes (:mod:`fightdemo.game.escapes`) and the best one
  replaces the motion-matched clip, played from the clip database as motion matching plays its own (a block counts
  as a block).

Targeting runs first, so a defender's avoidance reads the strike's redirected series.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fightdemo.features import KEY_INDEX
from fightdemo.game.fighter import COMMIT, Fighter, Planned, aimed_series, opponent_view, strike_goal
from fightdemo.game.models import Models
from fightdemo.game.pairspace import avoidance_input, carry, opponent_root, relative, rotate_y, targeting_input
from fightdemo.game.targeting import peak_in_root_space, striking_limb
from fightdemo.layering import Series
from fightdemo.layout import AVOIDANCE_OUTPUT, TARGETING_OUTPUT


def uses(models: Models, behaviour: str) -> bool:
    """Whether ``behaviour`` (avoid, targeting) runs its learned network: picked in the layer masks and loaded."""
    net = models.avoidance_net if behaviour == "avoid" else models.targeting_net
    ready = net is not None and (behaviour != "avoid" or models.escapes is not None)
    return ready and models.layers.module(behaviour) == "learned"


def _targeting(planned: list[Planned], before: list[Fighter], models: Models) -> None:
    rows, where = [], []
    for k, (f, series, _) in enumerate(planned):
        opp, c = before[1 - k].character, f.character
        for name, a in f.attacks.items():
            e = f.engaged.get(name)
            if a.done or e is None or not e.targeted or e.aim is not None or name not in series:
                continue  # only a strike without an aim picks one (once: at its launch)
            s = series[name]  # the clip's series, as fighter.plan leaves it for the learned aim
            rows.append(
                (
                    s.root,
                    s.keys,
                    rotate_y(opp.positions[KEY_INDEX] - c.root_pos, -c.root_yaw),
                    opponent_root(opp.root_pos, opp.root_yaw, opp.history.root_vel[-1], c.root_pos, c.root_yaw),
                )
            )
            where.append((k, name))
    if not rows:
        return
    x = targeting_input(*(np.stack(col) for col in zip(*rows, strict=True)))
    y, _ = models.targeting_net.run(x)
    scores = TARGETING_OUTPUT.get(y, "aim")
    for i, (k, name) in enumerate(where):
        f, series, offsets = planned[k]
        a, c, s = f.attacks[name], f.character, series[name]
        e = replace(f.engaged[name], aim=int(np.argmax(scores[i])))  # ties: the lowest slot
        lead = a.strike.peak - (a.strike.start + a.frame)
        peak = peak_in_root_space(models.clips, a, striking_limb(models.clips, a))
        goal = strike_goal(e, opponent_view(before[1 - k]), lead, float(peak[1]), c.root_pos)
        e = replace(e, target=goal) if not (f.engaged[name].target is not None and lead <= COMMIT) else e
        fighter = replace(f, engaged={**f.engaged, name: e})
        aimed = aimed_series(models.clips, a, s.root, s.keys, c.root_pos, c.root_yaw, goal)
        planned[k] = Planned(fighter, {**series, name: aimed}, offsets)


def _strike_series(f: Fighter, series: dict[str, Series]) -> Series:
    """The series a fighter's opponent sees coming: its strike's (the first still playing), else its idle's."""
    for name, a in f.attacks.items():
        if not a.done and name in series:
            return series[name]
    return series["idle"]


def _avoidance(planned: list[Planned], before: list[Fighter], models: Models) -> None:
    rows, where = [], []
    for k, (f, series, _) in enumerate(planned):
        if f.avoid is None or before[k].avoid is not None or "avoid" not in series:
            continue  # only an avoidance that starts this step picks its escape
        of, oseries, _ = planned[1 - k]
        o, c = of.character, f.character
        s = _strike_series(of, oseries)
        yaw, off = relative(o.root_pos, o.root_yaw, c.root_pos, c.root_yaw)
        r, ks = carry(s.root, s.keys, yaw, off)
        rows.append((r, ks, c.pose[KEY_INDEX]))
        where.append(k)
    if not rows:
        return
    x = avoidance_input(*(np.stack(col) for col in zip(*rows, strict=True)))
    y, _ = models.avoidance_net.run(x)
    scores = AVOIDANCE_OUTPUT.get(y, "escape")[:, : len(models.escapes)]
    for i, k in enumerate(where):
        play = models.escapes[int(np.argmax(scores[i]))]
        f, series, offsets = planned[k]
        planned[k] = Planned(replace(f, avoid=play), {**series, "avoid": play.series(models.clips)}, offsets)


def apply(planned: list[Planned], before: list[Fighter], models: Models) -> list[Planned]:
    """Replace the stand-ins' series (and a starting avoidance's clip) by the learned modules' where the layer masks
    pick them (two fighters only); ``before`` are the fighters as the step found them."""
    if len(planned) != 2:
        return planned
    planned = list(planned)
    if uses(models, "targeting"):
        _targeting(planned, before, models)
    if uses(models, "avoid"):
        _avoidance(planned, before, models)
    return planned
