"""Contacts between two fighters after the character update: torso push-apart and strike hits.

Both use the 16 capsules per fighter (:mod:`fightdemo.game.colliders`). Torsos that overlap are pushed
apart along the line between the roots, half each (the whole pose, its root, history sample and foot
locks move together). A strike connects when one of its limb's capsules touches any opponent capsule
during the strike's active frames; the contact gives the region hit and the striking joint's velocity.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from fightdemo import kernels
from fightdemo.character import CharacterState
from fightdemo.game import colliders
from fightdemo.game.fighter import Fighter
from fightdemo.game.targeting import striking_limb, to_local
from fightdemo.layout import FPS, POS, VEL
from fightdemo.skeleton import CANONICAL, KEY_JOINTS

ACTIVE = (
    -6,
    14,
)  # frames around a strike's peak in which it can connect (the generator follows the series a little late)
APPROACH_FRAMES = 4  # the impact velocity is the striking joint's fastest over the last frames (it slows as it arrives)
MIN_IMPACT = 1.0  # m/s: a slower touch of the striking limb is contact, not a hit
PUSH_MARGIN = 0.005  # metres of clearance the push-apart leaves
PUSH_ITERATIONS = 8
_JOINT = {n: CANONICAL.index(n) for n in ("Hand_L", "Hand_R", "Foot_L", "Foot_R")}
_LIMB_OF = {
    "forearm_l": "Hand_L",
    "hand_l": "Hand_L",
    "forearm_r": "Hand_R",
    "hand_r": "Hand_R",
    "shin_l": "Foot_L",
    "foot_l": "Foot_L",
    "shin_r": "Foot_R",
    "foot_r": "Foot_R",
}


@dataclass(frozen=True)
class Contact:
    attacker: int
    defender: int
    behaviour: str
    region: str
    velocity: np.ndarray  # (3,) world, of the striking joint
    blocked: bool
    position: np.ndarray  # (3,) world, of the striking joint


def shift_character(c: CharacterState, delta: np.ndarray) -> CharacterState:
    """The same pose moved by ``delta`` (3,) on the floor: root, joints, the newest history sample, foot locks."""
    d = np.array([delta[0], 0.0, delta[2]])
    h = c.history
    hpos, keys = h.root_pos.copy(), h.keys.copy()
    hpos[-1] += d
    keys[-1, :, POS] += d
    return replace(
        c,
        root_pos=c.root_pos + d,
        positions=c.positions + d,
        history=replace(h, root_pos=hpos, keys=keys),
        feet=replace(c.feet, target=c.feet.target + d),
    )


_TORSO_RADII = colliders.RADII[colliders.TORSO, None] + colliders.RADII[None, colliders.TORSO]  # (3, 3) radius sums
_TORSO = slice(
    int(colliders.TORSO[0]), int(colliders.TORSO[-1]) + 1
)  # the torso capsules as a slice (a view, no gather)
assert (np.arange(len(colliders.NAMES))[_TORSO] == colliders.TORSO).all()


def _torso_overlap(ta: np.ndarray, tb: np.ndarray) -> float:
    """:func:`torso_penetration` of the torso capsules alone (3, 2, 3) each; nine pairs, compiled
    (:func:`fightdemo.kernels.contacts.deepest_overlap`, :func:`colliders.deepest_overlap`'s arithmetic)."""
    return float(kernels.contacts.deepest_overlap(ta, tb, _TORSO_RADII))


def torso_penetration(a: np.ndarray, b: np.ndarray) -> float:
    """Deepest overlap (m, negative: the gap) between two fighters' torso capsules (16, 2, 3) each."""
    return _torso_overlap(a[_TORSO], b[_TORSO])


def push_apart(
    fa: Fighter, fb: Fighter, caps_a: np.ndarray, caps_b: np.ndarray
) -> tuple[Fighter, Fighter, float, float, np.ndarray]:
    """Resolve torso overlap; returns both fighters, the overlap before and after (m), and fighter b's shift (a moved by
    minus it)."""
    ta, tb = caps_a[_TORSO], caps_b[_TORSO]
    before = _torso_overlap(ta, tb)
    if before <= 0.0:
        return fa, fb, before, before, np.zeros(3)
    d = fb.character.root_pos - fa.character.root_pos
    d[1] = 0.0
    n = float(np.linalg.norm(d))
    u = d / n if n > 1e-6 else np.array([0.0, 0.0, 1.0])
    total, after = 0.0, before
    for i in range(PUSH_ITERATIONS):  # the deepest pair need not lie along the roots' line: push until clear
        total += (after + PUSH_MARGIN) / (2 if i == 0 else 1)
        after = _torso_overlap(ta - u * total, tb + u * total)
        if after <= 0.0:
            break
    fa = replace(fa, character=shift_character(fa.character, -u * total))
    fb = replace(fb, character=shift_character(fb.character, u * total))
    return fa, fb, before, after, u * total


def _approach_velocity(c: CharacterState, joint: int, previous_positions: np.ndarray) -> np.ndarray:
    """The striking joint's fastest velocity over the last :data:`APPROACH_FRAMES` frames (the generator's predicted
    velocities in the history), or this step's finite difference if that is faster."""
    k = KEY_JOINTS.index(CANONICAL.names[joint])
    v = np.concatenate(
        [c.history.keys[-APPROACH_FRAMES:, k, VEL], ((c.positions[joint] - previous_positions[joint]) * FPS)[None]]
    )
    return v[int(np.argmax(np.linalg.norm(v, axis=1)))]


def strike_contacts(
    k: int,
    attacker: Fighter,
    defender: Fighter,
    caps_a: np.ndarray,
    caps_d: np.ndarray,
    previous_positions: np.ndarray,
    db,
) -> list[Contact]:
    """Contacts of ``attacker``'s strikes (in their active frames, not yet connected) with ``defender``."""
    out = []
    if defender.reaction is not None:  # a fighter already reeling is not hit again until it recovers
        return out
    for name, a in attacker.attacks.items():
        e = attacker.engaged.get(name)
        if e is None or e.hit or e.blocked:
            continue
        rel = a.strike.start + a.frame - a.strike.peak
        if not ACTIVE[0] <= rel <= ACTIVE[1]:
            continue
        limb = a.strike.limb
        rows = colliders.STRIKING_INDEX[limb]
        if colliders.apart(caps_a, caps_d, rows):  # the same answer as the exact test below, cheaper
            continue
        pen = colliders.penetration(caps_a, caps_d, rows)
        if pen.max() <= 0.0:
            continue
        i, j = np.unravel_index(int(np.argmax(pen)), pen.shape)
        joint = _JOINT[_LIMB_OF[colliders.NAMES[rows[i]]]] if limb == "all" else _JOINT[striking_limb(db, a)]
        vel = _approach_velocity(attacker.character, joint, previous_positions)
        if float(np.linalg.norm(vel)) < MIN_IMPACT:
            continue
        region = colliders.REGIONS[colliders.REGION[j]]
        blocked = defender.avoid is not None and defender.avoid.kind == "block" and region == "arms"
        out.append(Contact(k, 1 - k, name, region, vel, blocked, attacker.character.positions[joint].copy()))
    return out


def impact_local(defender: Fighter, velocity: np.ndarray) -> np.ndarray:
    """Impact velocity in the defender's root space."""
    c = defender.character
    return to_local(np.zeros(3), c.root_yaw, velocity)
