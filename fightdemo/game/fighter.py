"""One fighter's behaviour logic: which control modules are active, and the series each produces this step."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from fightdemo.character import CharacterState, initial_state
from fightdemo.control.attacks import Attack, attack_series, pick
from fightdemo.control.locomotion import LocomotionState, spring_trajectory, stick_goal
from fightdemo.game.models import Models
from fightdemo.input.command import Command, pressed
from fightdemo.layering import BlendState, Series, blend_keys, blend_root

MOVING_SPEED = 0.15  # m/s of the root below which a fighter without stick input counts as standing
IDLE_SWITCH_FRAMES = 12  # crossfade between two idle clips
AIM_REACH = 0.35  # metres of additive offset at full right-stick deflection


@dataclass
class Idle:
    clip: int
    frame: int = 0
    previous: tuple[int, int] | None = None  # (clip, frame) being faded out
    fade: int = 0


@dataclass
class Fighter:
    character: CharacterState
    locomotion: LocomotionState
    blend: BlendState
    idle: Idle
    attacks: dict[str, Attack] = field(default_factory=dict)  # behaviour name -> strike being played
    command: Command = field(default_factory=Command.idle)
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    goal_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))


def new_fighter(models: Models, root_pos: np.ndarray | None = None, yaw: float = 0.0, seed: int = 0) -> Fighter:
    rng = np.random.default_rng(seed)
    idles = models.clips.find(label="idle")
    if not idles:
        raise ValueError("the clip database has no idle clips")
    clip = int(rng.choice(idles))
    character = initial_state(models.clips.start_poses[clip], root_pos=root_pos, root_yaw=yaw)  # the stance the idle clip starts in
    return Fighter(character, LocomotionState(facing_goal=yaw), BlendState({"idle": 1.0}, ("idle",)), Idle(clip), rng=rng)


def idle_series(models: Models, idle: Idle, rng: np.random.Generator) -> tuple[Series, Idle]:
    """The idle stance clip's series; at its end a random other idle clip takes over with a crossfade."""
    db = models.clips
    root, keys = db.future(idle.clip, idle.frame + 1)
    if idle.previous is not None and idle.fade > 0:
        t = 1.0 - idle.fade / IDLE_SWITCH_FRAMES
        proot, pkeys = db.future(*idle.previous)
        root, keys = blend_root(proot, root, t), blend_keys(pkeys, keys, t)
    nxt = replace(idle, frame=idle.frame + 1, fade=max(idle.fade - 1, 0),
                  previous=None if idle.previous is None or idle.fade <= 1 else (idle.previous[0], idle.previous[1] + 1))
    if nxt.frame >= db.clips[idle.clip]["frames"] - 31:
        choices = [k for k in db.find(label="idle") if k != idle.clip] or [idle.clip]
        nxt = Idle(int(rng.choice(choices)), 0, (idle.clip, nxt.frame), IDLE_SWITCH_FRAMES)
    return Series(root, keys), nxt


ATTACK_BUTTONS = {"punch": "punch", "kick": "kick", "signature": "signature"}


def plan(f: Fighter, cmd: Command, models: Models, camera_yaw: float = 0.0
         ) -> tuple[Fighter, dict[str, Series], dict[str, np.ndarray], np.ndarray]:
    """Read the command: start/advance attacks, integrate the stick; returns the fighter, the clip-based
    modules' series, the additive offsets per behaviour, and the springs' future root trajectory (7, 8)."""
    if not cmd.connected:  # an unplugged pad freezes this fighter's input
        cmd = Command.idle(connected=False)
    edges = pressed(f.command, cmd)
    # A finished strike keeps playing on into its clip while its layer blends out; it leaves when its weight is 0.
    attacks = {name: a.advance() for name, a in f.attacks.items() if not a.done or f.blend.weights.get(name, 0.0) > 0.0}
    for button, behaviour in ATTACK_BUTTONS.items():
        if getattr(edges, button) and (behaviour not in attacks or attacks[behaviour].done):
            attacks[behaviour] = Attack(pick(models.strikes, behaviour, f.rng))
    series = {name: Series(*attack_series(models.clips, a)) for name, a in attacks.items()}
    idle, idle_state = idle_series(models, f.idle, f.rng)
    series["idle"] = idle
    goal, loco = stick_goal(f.locomotion, cmd.move, cmd.sprint, camera_yaw)
    future_root, loco = spring_trajectory(f.character, loco, goal)
    aim = np.array([-cmd.aim[0], cmd.aim[1], 0.0]) * AIM_REACH
    offsets = {name: aim for name in attacks}
    return replace(f, locomotion=loco, idle=idle_state, attacks=attacks, command=cmd, goal_velocity=goal), series, offsets, future_root


def active_behaviours(f: Fighter) -> list[str]:
    """Idle always (the lowest layer); locomotion while the stick moves or turns the fighter or it still moves; attacks until
    their strike ends (then they blend out)."""
    speed = float(np.linalg.norm(f.character.history.root_vel[-1]))
    turning = abs(np.angle(np.exp(1j * (f.locomotion.facing_goal - f.character.root_yaw)))) > 0.1
    moving = np.linalg.norm(f.goal_velocity) > 0 or speed > MOVING_SPEED or turning
    return ["idle"] + (["locomotion"] if moving else []) + [name for name, a in f.attacks.items() if not a.done]
