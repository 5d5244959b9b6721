"""One fighter's behaviour logic: which control modules are active, and the series each produces this step."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from fightdemo.character import CharacterState, initial_state
from fightdemo.control.attacks import Attack, attack_series, pick
from fightdemo.control.locomotion import LocomotionState, stick_goal
from fightdemo.evolve import evolve
from fightdemo.game import aims, avoidance, reactions, targeting
from fightdemo.game.ai import AIState, ai_level
from fightdemo.game.matching import Play
from fightdemo.game.models import Models
from fightdemo.input.command import NOTHING_PRESSED, Command, pressed
from fightdemo.layering import BlendState, LazySeries, Series, blend_keys, blend_root

# m/s of the root below which a fighter without stick input counts as standing, and the locomotion layer blends out
# (the idle stance holds it still): the locomotion network takes 2 s of settling steps at 0.1-0.3 m/s after a run, so
# at 0.15 a run took 3.0 s to come to a stand, at 0.5 1.7 s, with the feet skating 1.5 cm/s instead of 4.0 meanwhile
MOVING_SPEED = 0.5
IDLE_SWITCH_FRAMES = 12  # crossfade between two idle clips
AIM_REACH = 0.35  # metres of additive offset at full right-stick deflection


@dataclass
class Idle:
    clip: int
    frame: int = 0
    previous: tuple[int, int] | None = None  # (clip, frame) being faded out
    fade: int = 0


COMMIT = 6  # frames before its peak from which a strike's aim no longer follows the opponent (a dodge then escapes it)
REACH = {
    "punch": 1.25,
    "kick": 1.55,
    "signature": 1.7,
}  # metres root to target within which a strike counts as in range


@dataclass(frozen=True)
class Engagement:
    """Bookkeeping of one strike: launched at ``frame``; whether it was in range, hit, was avoided or blocked."""

    kind: str
    frame: int
    in_range: bool
    targeted: bool
    hit: bool = False
    reacted: bool = False  # the opponent started an avoidance while it was coming
    blocked: bool = False
    interrupted: bool = False  # cut off before it could connect (a hit on the attacker, or its own dodge)
    target: np.ndarray | None = None  # world point the strike is aimed at (held from COMMIT frames before its peak)
    aim: int | None = None  # the learned targeting's aim slot (game.aims), picked at the launch


@dataclass(frozen=True)
class Opponent:
    """What a fighter's logic sees of the other fighter this step."""

    root_pos: np.ndarray
    root_yaw: float
    positions: np.ndarray  # (21, 3) world
    velocity: np.ndarray  # (3,) root velocity
    strikes: dict[str, int]  # behaviour -> launch frame of the strikes it plays
    reacting: bool


@dataclass
class Fighter:
    character: CharacterState
    locomotion: LocomotionState
    blend: BlendState
    idle: Idle
    attacks: dict[str, Attack] = field(default_factory=dict)  # behaviour name -> strike being played
    command: Command = field(default_factory=Command.idle)
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    ai_rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng([0, 1]))  # the AI's own draws
    goal_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    engaged: dict[str, Engagement] = field(default_factory=dict)  # behaviour -> its strike's record
    finished: tuple[Engagement, ...] = ()  # strikes that ended this step
    avoid: Play | None = None
    reaction: Play | None = None
    pending: Play | None = None  # the get-up after a fall
    impact: np.ndarray = field(default_factory=lambda: np.zeros(3))  # last hit's impact velocity, own root space
    since_hit: int = 10**6
    ai: AIState = field(default_factory=AIState)
    lock_on: bool = True  # face the opponent (turning towards it while standing, attacking and moving)
    knocked_out: bool = False  # the fall reaction holds its last frame (no get-up) until the round ends

    @property
    def stunned(self) -> bool:
        """Hit-stun: input is ignored while a hit reaction (and the get-up after a fall) plays."""
        return self.reaction is not None


def new_fighter(models: Models, root_pos: np.ndarray | None = None, yaw: float = 0.0, seed: int = 0) -> Fighter:
    rng = np.random.default_rng(seed)
    idles = models.clips.find(label="idle")
    if not idles:
        raise ValueError("the clip database has no idle clips")
    clip = int(rng.choice(idles))
    character = initial_state(
        models.clips.start_poses[clip], root_pos=root_pos, root_yaw=yaw
    )  # the stance the idle clip starts in
    return Fighter(
        character,
        LocomotionState(facing_goal=yaw),
        BlendState({"idle": 1.0}, ("idle",)),
        Idle(clip),
        rng=rng,
        ai_rng=np.random.default_rng([seed, 1]),
    )


START = ((0.0, 0.0, 0.0), (0.0, 0.0, 2.5))  # the line-up of every run: facing each other 2.5 m apart along z
START_YAW = (0.0, math.pi)


def start_fighters(models: Models, n: int = 2, seed: int = 0, ai_levels: tuple[str, ...] = ()) -> list[Fighter]:
    """``n`` fighters at the start positions (fighter 1 at the origin facing +z, fighter 2 facing it; more pairs 5 m
    on); ``ai_levels``: the opponent AI's difficulty of the first fighters (:data:`fightdemo.game.ai.LEVELS`), the
    others normal."""
    fs = [
        new_fighter(
            models, np.array(START[k % 2]) + np.array([0.0, 0.0, 5.0 * (k // 2)]), START_YAW[k % 2], seed=seed + k
        )
        for k in range(n)
    ]
    return [replace(f, ai=AIState(level=ai_level(lv))) for f, lv in zip(fs, ai_levels, strict=False)] + fs[
        len(ai_levels) :
    ]


def _idle_arrays(
    models: Models, idle: Idle, rng: np.random.Generator
) -> tuple[Callable[[], tuple[np.ndarray, np.ndarray]], Idle]:
    """The idle stance clip's future series, as a function making its arrays (the clip's read-only float32 future
    outside a crossfade, so that the lock-on rotation converts and rotates them in one copy; the crossfade is blended
    only if the mix reads the series), and the next idle state: at the clip's end a random other idle clip takes over
    with a crossfade."""
    db = models.clips
    root, keys = db.future(idle.clip, idle.frame + 1)
    fading = idle.previous is not None and idle.fade > 0

    def make() -> tuple[np.ndarray, np.ndarray]:
        if not fading:
            return root, keys
        t = 1.0 - idle.fade / IDLE_SWITCH_FRAMES
        proot, pkeys = db.future(*idle.previous)
        return blend_root(proot, root, t), blend_keys(pkeys, keys, t)

    frame = idle.frame + 1
    previous = None if idle.previous is None or idle.fade <= 1 else (idle.previous[0], idle.previous[1] + 1)
    nxt = Idle(idle.clip, frame, previous, max(idle.fade - 1, 0))
    if frame >= db.clips[idle.clip]["frames"] - 31:
        choices = [k for k in db.find(label="idle") if k != idle.clip] or [idle.clip]
        nxt = Idle(int(rng.choice(choices)), 0, (idle.clip, frame), IDLE_SWITCH_FRAMES)
    return make, nxt


ATTACK_BUTTONS = ("punch", "kick", "signature", "advanced_l", "advanced_r")  # the inputs that launch moves


def opponent_view(f: Fighter) -> Opponent:
    c = f.character
    strikes = (
        {n: e.frame for n, e in f.engaged.items() if n in f.attacks and not f.attacks[n].done} if f.engaged else {}
    )
    return Opponent(c.root_pos, c.root_yaw, c.positions, c.history.root_vel[-1], strikes, f.reaction is not None)


def strike_goal(
    e: Engagement | None, opponent: Opponent, lead: int, peak_height: float, attacker_pos: np.ndarray
) -> np.ndarray:
    """The world point a strike ``lead`` frames before its peak is aimed at: held from COMMIT frames before the peak;
    else the learned aim's point if one was picked (game.aims), else the analytic target (led by the velocity)."""
    if e is not None and e.target is not None and lead <= COMMIT:
        return e.target
    if e is not None and e.aim is not None:
        return aims.aim_point(e.aim, opponent.positions, opponent.velocity, lead, attacker_pos)
    return targeting.target_point(opponent.positions, opponent.velocity, lead, peak_height)


def aimed_series(db, a: Attack, root, keys, pos: np.ndarray, yaw: float, goal: np.ndarray) -> Series:
    """The strike's series (root, keys: the clip's) bent so its limb's peak lands on ``goal`` (world), for an
    attacker at ``pos``, ``yaw``."""
    limb = targeting.striking_limb(db, a)
    return targeting.redirect_arrays(root, keys, a, targeting.aim(db, a, limb, targeting.to_local(pos, yaw, goal)))


def _in_range(kind: str, me: CharacterState, opp: Opponent | None) -> bool:
    if opp is None or opp.reacting:
        return False
    return float(np.hypot(*(opp.root_pos - me.root_pos)[[0, 2]])) <= REACH[kind]


def _advance_plays(f: Fighter, db) -> tuple[Play | None, Play | None, Play | None]:
    avoid = None if f.avoid is None or f.avoid.done else f.avoid.advance()
    reaction, pending = f.reaction, f.pending
    if reaction is not None and not (f.knocked_out and reaction.done):
        reaction = reaction.advance()
        if reaction.done and not f.knocked_out:
            reaction, pending = (pending, None) if pending is not None else (None, None)
    return avoid, reaction, pending


class Planned(NamedTuple):
    """One fighter after its behaviour logic (:func:`plan`): the fighter, the clip-based
    modules' series and the additive offsets per behaviour."""

    fighter: Fighter
    series: dict[str, Series]
    offsets: dict[str, np.ndarray | None]


def plan(
    f: Fighter,
    cmd: Command,
    models: Models,
    camera_yaw: float = 0.0,
    opponent: Opponent | None = None,
    targeting_on: bool = True,
) -> Planned:
    """Read the command: start/advance attacks, avoidance and hit reactions, aim strikes at the opponent, integrate the
    stick; returns the fighter (its ``goal_velocity`` and facing goal set for the springs, which the step runs for all
    fighters at once), the clip-based modules' series and the additive offsets per behaviour."""
    if not cmd.connected:  # an unplugged pad freezes this fighter's input
        cmd = Command.idle(connected=False)
    db, c = models.clips, f.character
    avoid, reaction, pending = _advance_plays(f, db)
    stunned = reaction is not None
    edges = NOTHING_PRESSED if stunned else pressed(f.command, cmd)
    move, sprint = ((0.0, 0.0), False) if stunned or avoid is not None else (cmd.move, cmd.sprint)
    # A finished strike keeps playing on into its clip while its layer blends out; it leaves when its weight is 0.
    # A hit reaction cuts every strike off.
    attacks = (
        {}
        if stunned
        else {name: a.advance() for name, a in f.attacks.items() if not a.done or f.blend.weights.get(name, 0.0) > 0.0}
    )
    finished = (
        [
            replace(e, interrupted=not e.hit and stunned and n in f.attacks and not f.attacks[n].done)
            for n, e in f.engaged.items()
            if n not in attacks or attacks[n].done
        ]
        if f.engaged
        else []
    )
    engaged = {n: e for n, e in f.engaged.items() if n in attacks and not attacks[n].done}
    launch = avoid is None and (edges.punch or edges.kick or edges.signature or edges.advanced_l or edges.advanced_r)
    for button in ATTACK_BUTTONS if launch else ():
        # a button launches one of its moves when no move of a kind it launches is still playing
        kinds = models.buttons.get(button, ())
        if getattr(edges, button) and kinds and all(k not in attacks or attacks[k].done for k in kinds):
            strike = pick(models.strikes, button, f.rng)
            behaviour = strike.kind  # the behaviour (its layer mask, reach and aim) is the move's kind
            attacks[behaviour] = Attack(strike)
            engaged[behaviour] = Engagement(
                behaviour, c.frame, _in_range(behaviour, c, opponent), targeting_on and opponent is not None
            )
    series = {}
    learned_aim = models.targeting_net is not None and models.layers.module("targeting") == "learned"
    for name, a in attacks.items():
        root, keys = attack_series(db, a)
        if targeting_on and opponent is not None and not a.done:
            limb = targeting.striking_limb(db, a)
            peak = targeting.peak_in_root_space(db, a, limb)
            lead = a.strike.peak - (a.strike.start + a.frame)
            e = engaged.get(name)
            goal = strike_goal(e, opponent, lead, float(peak[1]), c.root_pos)
            if e is not None and not (e.target is not None and lead <= COMMIT):
                engaged[name] = evolve(e, target=goal)
            if learned_aim and (e is None or e.aim is None):  # game.learned picks the aim (all fighters in one call)
                series[name] = Series(root, keys)
            else:
                series[name] = aimed_series(db, a, root, keys, c.root_pos, c.root_yaw, goal)
        else:
            series[name] = Series(root, keys)
    if edges.avoid and avoid is None and not stunned and models.avoidance is not None:
        at = (
            targeting.to_local(c.root_pos, c.root_yaw, opponent.root_pos)
            if opponent is not None
            else np.array([0.0, 0.0, 1.0])
        )
        height = 1.2
        if opponent is not None and opponent.strikes:
            height = 1.5 if "punch" in opponent.strikes else 1.0
        avoid = avoidance.choose_avoidance(models.avoidance, at, height)  # game.learned may pick another escape
        # dodging cuts the fighter's own strikes off
        finished += [replace(e, interrupted=not e.hit) for e in engaged.values()]
        engaged, attacks = {}, {}
        series = {}
    idle_arrays, idle_state = _idle_arrays(models, f.idle, f.rng)
    loco_in = f.locomotion
    facing = 0.0
    if opponent is not None and f.lock_on and not stunned:
        facing = targeting.bearing(c.root_pos, c.root_yaw, opponent.root_pos)
        loco_in = evolve(loco_in, facing_goal=c.root_yaw + facing)
        series["idle"] = LazySeries(lambda: targeting.rotate_arrays(*idle_arrays(), targeting.turn_angles(facing)))
    else:
        series["idle"] = LazySeries(idle_arrays)  # made (converted to float64) only if the mix reads it
    if avoid is not None:
        series["avoid"] = avoid.series(db)
    if reaction is not None:
        series["hit_reaction"] = reaction.series(db)
    goal, loco = stick_goal(loco_in, move, sprint, camera_yaw)
    if opponent is not None and f.lock_on and not stunned:
        loco = evolve(loco, facing_goal=c.root_yaw + facing)
    # the right stick offsets the strikes (scaled on floats: the same products as the array times AIM_REACH)
    aim = np.array([-cmd.aim[0] * AIM_REACH, cmd.aim[1] * AIM_REACH, 0.0 * AIM_REACH]) if attacks else None
    offsets = {name: aim for name in attacks}
    since = f.since_hit + 1
    if reaction is not None:
        offsets["hit_reaction"] = reactions.push_offset(f.impact, since)
    return Planned(
        evolve(
            f,
            locomotion=loco,
            idle=idle_state,
            attacks=attacks,
            command=cmd,
            goal_velocity=goal,
            engaged=engaged,
            finished=tuple(finished),
            avoid=avoid,
            reaction=reaction,
            pending=pending,
            since_hit=since,
        ),
        series,
        offsets,
    )


def active_behaviours(f: Fighter) -> list[str]:
    """Idle always (the lowest layer); locomotion while the stick moves or turns the fighter or it still moves; attacks
    until
    their strike ends (then they blend out)."""
    speed = math.hypot(*f.character.history.root_vel[-1].tolist())
    turning = abs((f.locomotion.facing_goal - f.character.root_yaw + math.pi) % (2 * math.pi) - math.pi) > 0.1
    moving = (
        any(f.goal_velocity.tolist()) or speed > MOVING_SPEED or turning
    )  # any() of the floats: ndarray.any's truth
    return (
        ["idle"]
        + (["locomotion"] if moving else [])
        + [name for name, a in f.attacks.items() if not a.done]
        + (["avoid"] if f.avoid is not None else [])
        + (["hit_reaction"] if f.reaction is not None else [])
    )
