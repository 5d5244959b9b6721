"""The fixed-step (30 Hz) simulation, top to bottom (the headless run around it: :mod:`fightdemo.game.runner`).

Per step: input -> behaviour logic -> control modules (root springs and locomotion network batched over
fighters, clips) -> control interface (blend ramps, override, additive) -> generator (one call for all
fighters) -> character update (root, FK, foot locks, IK). The same ``step`` serves windowed play.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from fightdemo import rotmat
from fightdemo.character import batch, generator_inputs, update_many
from fightdemo.control.locomotion import apply_outputs, locomotion_inputs, spring_trajectories
from fightdemo.evolve import evolve
from fightdemo.game import colliders, combat, learned, reactions
from fightdemo.game.ai import ai_command
from fightdemo.game.fighter import Fighter, Planned, active_behaviours, opponent_view, plan
from fightdemo.game.models import Models
from fightdemo.input.command import Command
from fightdemo.layering import Series, mix_fighters, step_blend
from fightdemo.layout import FPS, GENERATOR_OUTPUT
from fightdemo.skeleton import CANONICAL

DT = 1.0 / FPS
STAGES = ("logic", "modules", "layering", "inference", "character", "collisions")


class Module(NamedTuple):
    """A control module's part in a step: the series it produced and its blend weight."""

    series: Series
    weight: float


@dataclass
class StepInfo:
    times_ms: dict[str, float]
    behaviours: list[dict[str, float]]  # per fighter: behaviour -> blend weight
    gating: np.ndarray | None  # (fighters, K) expert weights of the generator
    events: list[dict] = field(default_factory=list)  # launches, strike outcomes, avoidances, hits of this step
    penetration: tuple[float, float] | None = (
        None  # deepest torso overlap (m) before and after the push-apart (two fighters)
    )
    modules: list[dict[str, Module]] = field(default_factory=list)  # per fighter: behaviour -> its series and weight
    mixed: list[Series] = field(
        default_factory=list
    )  # per fighter: the mixed series the generator was fed (root space before the step)


def _logic(
    fighters: list[Fighter], commands: list[Command], models: Models, targeting: bool
) -> tuple[list[Planned], list[dict]]:
    """Opponent AI, behaviour logic and strike bookkeeping of one fighter alone or of two facing each other; returns
    the planned fighters and events."""
    n = len(fighters)
    views = [opponent_view(f) for f in fighters] if n == 2 else []
    planned: list[Planned] = []
    events: list[dict] = []
    for k, (f, cmd) in enumerate(zip(fighters, commands, strict=True)):
        opp = views[1 - k] if n == 2 else None
        if cmd.ai and cmd.connected and opp is not None:
            busy = bool(f.attacks) or f.avoid is not None or f.reaction is not None
            cmd, ai = ai_command(
                f.ai, f.character.root_pos, opp.root_pos, opp.strikes, busy, f.ai_rng, f.character.frame
            )
            f = evolve(f, ai=ai)
        p = plan(f, cmd, models, opponent=opp, targeting_on=targeting)
        nf = p.fighter
        for name, e in nf.engaged.items():
            if name not in f.engaged or f.engaged[name].frame != e.frame:
                events.append(
                    {"type": "launch", "fighter": k + 1, "kind": e.kind, "in_range": e.in_range, "targeted": e.targeted}
                )
        events += [
            {
                "type": "strike",
                "fighter": k + 1,
                "kind": e.kind,
                "in_range": e.in_range,
                "hit": e.hit,
                "reacted": e.reacted,
                "blocked": e.blocked,
                "interrupted": e.interrupted,
            }
            for e in nf.finished
        ]
        planned.append(p)
    planned = learned.apply(planned, fighters, models)
    if n == 2:  # an avoidance that starts while the opponent's strike is still coming counts as reacting to it
        for k in range(2):
            f = planned[k].fighter
            if f.avoid is not None and fighters[k].avoid is None:
                o = planned[1 - k].fighter
                coming = {
                    nm
                    for nm, a in o.attacks.items()
                    if nm in o.engaged and a.strike.start + a.frame <= a.strike.peak + combat.ACTIVE[1]
                }
                if coming:
                    eng = {nm: replace(e, reacted=True) if nm in coming else e for nm, e in o.engaged.items()}
                    planned[1 - k] = planned[1 - k]._replace(fighter=replace(o, engaged=eng))
                events.append(
                    {
                        "type": "avoid",
                        "fighter": k + 1,
                        "clip": models.clips.clips[f.avoid.clip]["name"],
                        "against": sorted(coming),
                    }
                )
    return planned, events


def _contacts(
    before: list[Fighter], fighters: list[Fighter], caps: list[np.ndarray], models: Models
) -> tuple[list[Fighter], list[dict], tuple[float, float]]:
    """Torso push-apart and strike hits between two fighters with capsules ``caps`` (16, 2, 3) each; hits start the
    defender's reaction."""
    fa, fb, pen0, pen1, shift = combat.push_apart(fighters[0], fighters[1], caps[0], caps[1])
    fs = [fa, fb]
    if pen0 > 0.0:  # the push moved them: move their capsules with them
        caps = [caps[0] - shift, caps[1] + shift]
    events = []
    for k in range(2):
        for ct in combat.strike_contacts(
            k, fs[k], fs[1 - k], caps[k], caps[1 - k], before[k].character.positions, models.clips
        ):
            a, d = fs[k], fs[1 - k]
            a = replace(
                a,
                engaged={
                    **a.engaged,
                    ct.behaviour: replace(a.engaged[ct.behaviour], hit=not ct.blocked, blocked=ct.blocked),
                },
            )
            row = {
                "type": "block" if ct.blocked else "hit",
                "attacker": k + 1,
                "defender": 2 - k,
                "kind": a.engaged[ct.behaviour].kind,
                "region": ct.region,
                "velocity": [round(float(v), 3) for v in ct.velocity],
                "speed": round(float(np.linalg.norm(ct.velocity)), 3),
                "position": [round(float(v), 4) for v in ct.position],
            }
            if not ct.blocked and models.reactions is not None:
                imp = combat.impact_local(d, ct.velocity)
                moving = combat.impact_local(d, d.character.history.root_vel[-1])
                r = reactions.choose_reaction(models.reactions, ct.region, imp, moving)
                pending = reactions.getup_after(models.reactions, models.clips, r) if r.kind == "fall" else None
                d = replace(d, reaction=r, pending=pending, impact=imp, since_hit=0, avoid=None)
                row["reaction"] = models.clips.clips[r.clip]["name"]
                row["reaction_kind"] = r.kind
            fs[k], fs[1 - k] = a, d
            events.append(row)
    return fs, events, (pen0, pen1)


def step(
    fighters: list[Fighter], commands: list[Command], models: Models, targeting: bool = True
) -> tuple[list[Fighter], StepInfo]:
    """Advance every fighter by one 30 Hz step (two fighters: aimed at, avoiding, colliding with and hitting each
    other; any other count: each on its own)."""
    groups = [fighters] if len(fighters) == 2 else [[f] for f in fighters]
    cmds = [commands] if len(fighters) == 2 else [[c] for c in commands]
    out, infos = step_groups(groups, cmds, models, targeting)
    if len(groups) == 1:
        return out[0], infos[0]
    merged = StepInfo(
        infos[0].times_ms if infos else dict.fromkeys(STAGES, 0.0),
        [b for i in infos for b in i.behaviours],
        np.concatenate([i.gating for i in infos]) if infos and infos[0].gating is not None else None,
        [{**e, "fighter": k + 1} for k, i in enumerate(infos) for e in i.events],
        None,
        [m for i in infos for m in i.modules],
        [m for i in infos for m in i.mixed],
    )
    return [f for g in out for f in g], merged


def step_groups(
    groups: list[list[Fighter]], commands: list[list[Command]], models: Models, targeting: bool = True
) -> tuple[list[list[Fighter]], list[StepInfo]]:
    """One 30 Hz step of several independent groups (a fighter alone, or two fighting each other), each network
    called once for all of their fighters; the new groups and one :class:`StepInfo` per group (the stage times are
    the whole step's).

    Behaviour logic and contacts stay within a group; the springs, the locomotion network, the control interface,
    the generator and the character update run over every fighter at once, each stage an array pass over all of them.
    """
    marks = [time.perf_counter()]
    planned, events = _logic_stage(groups, commands, models, targeting)
    marks.append(time.perf_counter())
    chars = [p.fighter.character for p in planned]
    to_root = rotmat.yaw_matrices(np.array([c.root_yaw for c in chars]))  # every fighter's root space, shared below
    future_roots, springs = spring_trajectories(
        chars, [p.fighter.locomotion for p in planned], [p.fighter.goal_velocity for p in planned], to_root
    )
    y_loc, _ = models.locomotion.run(locomotion_inputs(chars, springs, future_roots, to_root))
    marks.append(time.perf_counter())
    loco = apply_outputs(y_loc, springs, future_roots)
    series = [{**p.series, "locomotion": ls} for p, (ls, _) in zip(planned, loco, strict=True)]
    blends = [step_blend(p.fighter.blend, active_behaviours(p.fighter), DT, models.layers) for p in planned]
    futures = mix_fighters(blends, series, [p.offsets for p in planned], models.layers)
    x_gen = generator_inputs(chars, futures, to_root)
    marks.append(time.perf_counter())
    y_gen, gating = models.generator.run(x_gen)
    marks.append(time.perf_counter())
    moved = [
        evolve(p.fighter, locomotion=state, blend=blend, character=c)
        for p, (_, state), blend, c in zip(planned, loco, blends, update_many(chars, y_gen), strict=True)
    ]
    marks.append(time.perf_counter())
    out, pens = _contacts_stage(groups, moved, events, models)
    marks.append(time.perf_counter())
    times = {s: (b - a) * 1e3 for s, a, b in zip(STAGES, marks[:-1], marks[1:], strict=True)}
    modules = [
        {name: Module(sr[name], w) for name, w in b.weights.items() if name in sr}
        for b, sr in zip(blends, series, strict=True)
    ]
    infos, k = [], 0
    for g, ev, pen in zip(out, events, pens, strict=True):
        n = len(g)
        infos.append(
            StepInfo(
                times,
                [dict(f.blend.weights) for f in g],
                None if gating is None else gating[k : k + n],
                ev,
                pen,
                modules[k : k + n],
                futures[k : k + n],
            )
        )
        k += n
    return out, infos


def _logic_stage(
    groups: list[list[Fighter]], commands: list[list[Command]], models: Models, targeting: bool
) -> tuple[list[Planned], list[list[dict]]]:
    """Every group's behaviour logic (:func:`_logic`): the planned fighters of all groups in order, the events per
    group."""
    planned: list[Planned] = []
    events: list[list[dict]] = []
    for g, c in zip(groups, commands, strict=True):
        p, e = _logic(g, c, models, targeting)
        planned += p
        events.append(e)
    return planned, events


def _contacts_stage(
    groups: list[list[Fighter]], moved: list[Fighter], events: list[list[dict]], models: Models
) -> tuple[list[list[Fighter]], list[tuple[float, float] | None]]:
    """Every fighter's capsules at once, then each pair's push-apart and hits (:func:`_contacts`, their events added to
    the group's); the new groups and each group's torso overlap before and after (None for a fighter alone)."""
    chars = [f.character for f in moved]
    caps = colliders.capsules_many(batch([c.rotations for c in chars]), batch([c.positions for c in chars]))
    out, pens, k = [], [], 0
    for i, g in enumerate(groups):
        group, pen = moved[k : k + len(g)], None
        if len(g) == 2:
            group, hits, pen = _contacts(g, group, [caps[k], caps[k + 1]], models)
            events[i] += hits
        out.append(group)
        pens.append(pen)
        k += len(g)
    return out, pens


assert GENERATOR_OUTPUT.part("pose").shape[0] == len(CANONICAL.names)
