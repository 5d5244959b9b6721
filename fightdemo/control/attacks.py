"""Attack module (paper appendix A.2): single strikes cut from the reference clips, played by index.

A strike is a window around a peak of a hand's or foot's speed relative to the root, where the
limb is far out (hands in front of the chest, feet high or in front of the hips). Its control
series slides along the clip, one frame per step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fightdemo import quat
from fightdemo.control.clipdb import ClipDB
from fightdemo.skeleton import KEY_JOINTS

LIMBS = {"Hand_L": "punch", "Hand_R": "punch", "Foot_L": "kick", "Foot_R": "kick"}
MIN_SPEED = {"punch": 2.5, "kick": 3.5}  # m/s relative to the root; Bandai's calm jabs peak at 2.7-3.1 m/s
# What makes a strike, at the limb's farthest point within a few frames of its speed peak, in the root space of the
# strike's first frame (where the fighter stands when it launches): an arm strike (punch, slash, stab, swipe) takes
# the hand this far (m) out from the chest, horizontally, in any direction that is not behind the fighter; a kick takes
# the foot this high. 45 cm keeps the sword combos' wide swings as well as the straight punches and leaves out guard
# moves and wind-ups (25-40 cm); 45 cm keeps every kick above the knee (the combos' low steps stay under 35 cm).
PUNCH_REACH, KICK_HEIGHT = 0.45, 0.45
AHEAD = {"punch": 0.0, "kick": 0.0}  # m in front of the root the limb must be (behind is a wind-up or a turn)
SPACING = 12  # frames between two strikes of one limb (the Reallusion combos chain strikes 13-20 frames apart)
BEFORE, AFTER = 15, 20  # frames around the peak: wind-up and recovery
# Whole-body moves on the signature button: (clip name part, first frame, last frame; None: the clip's end).
SIGNATURE = (
    ("spinkick", 0, None),
    ("Atk_Spin", 0, None),
    ("Atk_Jump", 0, None),
    ("Atk_ShieldCharge", 0, None),
    ("Kill_2xCombo02", 10, 100),  # thrust and uppercut
    ("Atk_4xCombo01", 15, 95),  # two kicks and a slash
)
ATTACK_LABELS = ("punch", "kick", "slash", "combo")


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
    button: str = ""  # the input that launches it (punch, kick, signature, advanced_l, advanced_r); "" is its kind
    # "auto" (cut by find_strikes) or where a designer's move was defined (file:line, as the designer's working folder
    # shows it): for listings only, so not compared and not part of a match snapshot (two folders, one motion)
    origin: str = field(default="auto", compare=False, metadata={"snapshot": False})

    @property
    def trigger(self) -> str:
        return self.button or self.kind


def _root_space(f, frame: int, pos: np.ndarray) -> np.ndarray:
    """World positions (..., 3) in the root space of clip frame ``frame``."""
    return quat.rotate(quat.inv(f.root.rot[frame]), pos - f.root.pos[frame])


def limb_speed(db: ClipDB, k: int, limb: str) -> np.ndarray:
    """Speed (m/s) of a key joint relative to the root over clip ``k``."""
    f = db.frames_of(k)
    j = KEY_JOINTS.index(limb)
    return np.linalg.norm(f.vel[:, j] - f.root_vel, axis=-1)


def signature_peak(db: ClipDB, k: int, start: int, end: int) -> int:
    """The frame inside [start, end] where a hand or foot moves fastest relative to the root: a whole-body move's
    strike."""
    speed = np.max([limb_speed(db, k, limb)[start : end + 1] for limb in LIMBS], axis=0)
    return start + int(np.argmax(speed))


def _signature(db: ClipDB, k: int) -> Strike | None:
    c = db.clips[k]
    for part, first, last in SIGNATURE:
        if part.lower() in c["name"].lower():
            end = c["frames"] - 1 if last is None else min(last, c["frames"] - 1)
            return Strike(k, first, signature_peak(db, k, first, end), end, "all", "signature", 0.0, c["name"])
    return None


def find_strikes(db: ClipDB, labels: tuple[str, ...] = ATTACK_LABELS) -> list[Strike]:
    """Every strike in the clips with these labels: each speed peak of a hand (not in kick clips, where the arms only
    balance) or a foot that reaches out (:data:`PUNCH_REACH`, :data:`KICK_HEIGHT`), at least :data:`SPACING` frames
    after the limb's previous one; plus the signature moves (:data:`SIGNATURE`). Arm strikes that land within 45
    degrees of straight ahead are punches on A; wider swings (the sword combos' side cuts) go on LT (advanced_l)."""
    out: list[Strike] = []
    chest = KEY_JOINTS.index("Chest")
    for k, c in enumerate(db.clips):
        sig = _signature(db, k)
        if sig is not None:
            out.append(sig)
            continue
        if c["label"] not in labels:
            continue
        f = db.frames_of(k)
        for limb, kind in LIMBS.items():
            if kind == "punch" and c["label"] == "kick":
                continue
            j = KEY_JOINTS.index(limb)
            speed = limb_speed(db, k, limb)
            peaks = (
                np.flatnonzero(
                    (speed[1:-1] > MIN_SPEED[kind]) & (speed[1:-1] >= speed[:-2]) & (speed[1:-1] >= speed[2:])
                )
                + 1
            )
            last = -(10**9)
            for p in peaks:
                if p - last < SPACING:  # the same strike's second speed peak (extension, then retraction)
                    continue
                # the extension follows the speed peak within a few frames: the strike's peak is its farthest point
                near = np.arange(max(p - 2, 0), min(p + 7, f.frames))
                loc = _root_space(f, max(int(p) - BEFORE, 0), f.pos[near][:, [j, chest]])
                limb_at, chest_at = loc[:, 0], loc[:, 1]
                out_by = np.hypot(*(limb_at - chest_at)[:, [0, 2]].T) if kind == "punch" else limb_at[:, 1]
                ok = (out_by > (PUNCH_REACH if kind == "punch" else KICK_HEIGHT)) & (limb_at[:, 2] > AHEAD[kind])
                if not ok.any():
                    continue
                at = int(near[np.argmax(np.where(ok, out_by, -np.inf))])
                if out and out[-1].clip == k and out[-1].limb == limb and at - out[-1].peak < SPACING:
                    continue
                last = p
                start, end = max(at - BEFORE, 0), min(at + AFTER, f.frames - 1)
                lx, _, lz = limb_at[at - near[0]]
                button = "advanced_l" if kind == "punch" and abs(lx) > lz else ""  # a wide swing: LT; straight: A
                out.append(Strike(k, start, at, end, limb, kind, float(speed[p]), c["name"], button))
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


def pick(strikes: list[Strike], button: str, rng: np.random.Generator, limb: str | None = None) -> Strike:
    """A random strike launched by ``button`` (and of that limb), e.g. for the A button (punch): a punch."""
    pool = [s for s in strikes if s.trigger == button and (limb is None or s.limb == limb)]
    if not pool:
        raise ValueError(f"no {button} strikes{' with ' + limb if limb else ''} in the move set")
    return pool[int(rng.integers(len(pool)))]
