"""The learned targeting and avoidance modules at run time: one batched onnxruntime call per network per step.

:func:`fighter.plan` leaves the series these modules make as the stand-ins' (a strike's clip series unredirected,
the motion-matched avoidance clip) when ``layers.toml`` picks ``module = "learned"``; :func:`apply` then builds every
fighter's rows with the pair synthesis' own input code (:mod:`fightdemo.game.pairspace`), runs each network once for
all fighters that need it, and carries the outputs back from T_B^A into each fighter's root space.

Targeting runs first, so a defender's avoidance reads the strike's redirected series.
"""

from __future__ import annotations

import numpy as np

from fightdemo.features import KEY_INDEX
from fightdemo.game.fighter import COMMIT, Fighter, Planned
from fightdemo.game.models import Models
from fightdemo.game.pairspace import (
    avoidance_input,
    carry,
    opponent_root,
    redirected_space,
    relative,
    rigid_in_redirected_space,
    rotate_y,
    targeting_input,
)
from fightdemo.layering import Series
from fightdemo.layout import AVOIDANCE_OUTPUT, TARGETING_OUTPUT


def uses(models: Models, behaviour: str) -> bool:
    """Whether ``behaviour`` (avoid, targeting) runs its learned network: picked in the layer masks and loaded."""
    net = models.avoidance_net if behaviour == "avoid" else models.targeting_net
    return net is not None and models.layers.module(behaviour) == "learned"


def _back(root: np.ndarray, keys: np.ndarray, t_origin, t_yaw, pos, yaw) -> Series:
    """A series in T_B^A (origin, yaw) carried into the root space (pos, yaw)."""
    y, off = relative(t_origin, t_yaw, pos, yaw)
    r, k = carry(root, keys, y, off)
    return Series(r, k)


def _targeting(planned: list[Planned], models: Models) -> None:
    rows, where = [], []
    for k, (f, series, _) in enumerate(planned):
        opp = planned[1 - k][0].character
        c = f.character
        for name, a in f.attacks.items():
            e = f.engaged.get(name)
            if a.done or e is None or not e.targeted or name not in series:
                continue
            lead = a.strike.peak - (a.strike.start + a.frame)
            aim_at = e.target if e.target is not None and lead <= COMMIT else opp.root_pos
            s = series[name]
            rows.append(
                (
                    s.root,
                    s.keys,
                    rotate_y(opp.positions[KEY_INDEX] - c.root_pos, -c.root_yaw),
                    opponent_root(opp.root_pos, opp.root_yaw, opp.history.root_vel[-1], c.root_pos, c.root_yaw),
                )
            )
            where.append((k, name, aim_at))
    if not rows:
        return
    x = targeting_input(*(np.stack(col) for col in zip(*rows, strict=True)))
    y, _ = models.targeting_net.run(x)
    roots, keys = TARGETING_OUTPUT.get(y, "control_root"), TARGETING_OUTPUT.get(y, "control_keys")
    for i, (k, name, aim_at) in enumerate(where):
        c, s = planned[k][0].character, planned[k][1][name]
        aim_at = np.asarray(aim_at, dtype=float)
        base_root, base_keys = rigid_in_redirected_space(s.root, s.keys, c.root_pos, c.root_yaw, aim_at)
        origin, yaw = redirected_space(c.root_pos, aim_at)
        planned[k][1][name] = _back(base_root + roots[i], base_keys + keys[i], origin, yaw, c.root_pos, c.root_yaw)


def _strike_series(f: Fighter, series: dict[str, Series]) -> Series:
    """The series a fighter's opponent sees coming: its strike's (the first still playing), else its idle's."""
    for name, a in f.attacks.items():
        if not a.done and name in series:
            return series[name]
    return series["idle"]


def _avoidance(planned: list[Planned], models: Models) -> None:
    rows, where = [], []
    for k, (f, series, _) in enumerate(planned):
        if f.avoid is None or "avoid" not in series:
            continue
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
    roots, keys = AVOIDANCE_OUTPUT.get(y, "control_root"), AVOIDANCE_OUTPUT.get(y, "control_keys")
    for i, k in enumerate(where):
        c, o = planned[k][0].character, planned[1 - k][0].character
        origin, t_yaw = redirected_space(o.root_pos, c.root_pos)
        planned[k][1]["avoid"] = _back(roots[i], keys[i], origin, t_yaw, c.root_pos, c.root_yaw)


def apply(planned: list[Planned], models: Models) -> list[Planned]:
    """Replace the stand-ins' series by the learned modules' where the layer masks pick them (two fighters only)."""
    if len(planned) != 2:
        return planned
    if uses(models, "targeting"):
        _targeting(planned, models)
    if uses(models, "avoid"):
        _avoidance(planned, models)
    return planned
