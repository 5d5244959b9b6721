"""Attack module (paper appendix A.2): single strikes cut from the reference clips, played by index.

A strike is a window around a peak of a hand's or foot's speed relative to the root, where the
limb is far out (hands in front of the chest, feet high or in front of the hips). Its control
series slides along the clip, one frame per step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fightdemo import quat
from fightdemo.control.clipdb import ClipDB
from fightdemo.skeleton import KEY_JOINTS

LIMBS = {"Hand_L": "punch", "Hand_R": "punch", "Foot_L": "kick", "Foot_R": "kick"}
MIN_SPEED = {"punch": 2.5, "kick": 4.0}  # m/s relative to the root; Bandai's calm punches peak at 3-5 m/s
# What makes a strike: the hand this far (m) in front of the chest; the foot this high. Half the punches the peak
# detector finds in the clips reach 40 cm or less (guard jabs, slashes, combo set-ups); the generator brings a
# hand to about 7 cm short of its clip, so 47 cm keeps the punches that land 40 cm out. 60 cm keeps the kicks
# above the knee (the low sweeps of the combos are left out).
PUNCH_REACH, KICK_HEIGHT = 0.47, 0.6
BEFORE, AFTER = 15, 20  # frames around the peak: wind-up and recovery
SIGNATURE = ("spinkick", "Atk_Spin", "Atk_Jump")


@dataclass(frozen=True)
class Strike:
    clip: int
    start: int
    peak: int
    end: int
    limb: str
    kind: str  # punch, kick or signature
    speed: float
    name: str


def find_strikes(db: ClipDB, labels: tuple[str, ...] = ("punch", "kick", "slash", "combo")) -> list[Strike]:
    """Every strike in the clips with these labels, plus whole signature clips (spin kick, spinning slash, jump
    attack)."""
    out: list[Strike] = []
    chest = KEY_JOINTS.index("Chest")
    for k, c in enumerate(db.clips):
        if any(s.lower() in c["name"].lower() for s in SIGNATURE):
            out.append(Strike(k, 0, c["frames"] // 2, c["frames"] - 1, "all", "signature", 0.0, c["name"]))
            continue
        if c["label"] not in labels:
            continue
        f = db.frames_of(k)
        inv = quat.inv(f.root.rot)[:, None]
        local = quat.rotate(inv, f.pos - f.root.pos[:, None])
        for limb, kind in LIMBS.items():
            j = KEY_JOINTS.index(limb)
            speed = np.linalg.norm(f.vel[:, j] - f.root_vel, axis=-1)
            if kind == "punch":
                out_far = local[:, j, 2] - local[:, chest, 2] > PUNCH_REACH
            else:
                out_far = local[:, j, 1] > KICK_HEIGHT
            peaks = (
                np.flatnonzero(
                    (speed[1:-1] > MIN_SPEED[kind]) & (speed[1:-1] >= speed[:-2]) & (speed[1:-1] >= speed[2:])
                )
                + 1
            )
            last = -(10**9)
            for p in peaks:
                # the strike's extension follows its speed peak within a few frames
                ext = out_far[p : min(p + 6, f.frames)].any()
                if not ext or p - last < BEFORE + AFTER:
                    continue
                last = p
                out.append(
                    Strike(
                        k,
                        max(p - BEFORE, 0),
                        int(p),
                        min(p + AFTER, f.frames - 1),
                        limb,
                        kind,
                        float(speed[p]),
                        c["name"],
                    )
                )
    return out


@dataclass(frozen=True)
class Attack:
    """A strike being played: ``frame`` counts from the strike's start."""

    strike: Strike
    frame: int = 0

    @property
    def done(self) -> bool:
        return self.strike.start + self.frame >= self.strike.end

    def advance(self) -> Attack:
        return Attack(self.strike, self.frame + 1)


def attack_series(db: ClipDB, attack: Attack) -> tuple[np.ndarray, np.ndarray]:
    """Future control series (7, 8), (7, 11, 12) of the strike at its current frame (next frame's window)."""
    return db.future(attack.strike.clip, attack.strike.start + attack.frame + 1)


def pick(strikes: list[Strike], kind: str, rng: np.random.Generator, limb: str | None = None) -> Strike:
    """A random strike of ``kind`` (and limb), e.g. for the A button: a punch."""
    pool = [s for s in strikes if s.kind == kind and (limb is None or s.limb == limb)]
    if not pool:
        raise ValueError(f"no {kind} strikes{' with ' + limb if limb else ''} in the clip database")
    return pool[int(rng.integers(len(pool)))]
