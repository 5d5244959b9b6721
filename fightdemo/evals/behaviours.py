"""One fighter on the shipped models, behaviour by behaviour: what each command makes the body do, measured.

``fightdemo eval behaviours`` prints the table; the tests (tests/test_behaviours.py) assert on the same
measurements. Speeds are root speeds over seconds 3-6 of a start from standing; foot skating is the
layering evaluation's metric (horizontal travel of planted feet per second).
"""

from __future__ import annotations

import numpy as np

from fightdemo.control.attacks import Attack, Strike
from fightdemo.control.spring import DEFAULT_SPEEDS
from fightdemo.evals.layering import foot_skating, jitter
from fightdemo.game.fighter import new_fighter
from fightdemo.game.models import Models
from fightdemo.game.sim import step
from fightdemo.input.command import Command
from fightdemo.skeleton import CANONICAL, KEY_JOINTS

J = CANONICAL.index


def simulate(
    models: Models, commands: list[Command], seed: int = 0, attack: tuple[str, Strike] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, float]]]:
    """World positions (T, 21, 3), roots (T, 3), yaws (T,) and per-frame behaviour weights of one commanded fighter."""
    fs = [new_fighter(models, np.zeros(3), 0.0, seed=seed)]
    if attack is not None:
        fs[0].attacks[attack[0]] = Attack(attack[1])
    pos, root, yaw, weights = [], [], [], []
    for c in commands:
        fs, info = step(fs, [c], models)
        ch = fs[0].character
        pos.append(ch.positions.copy())
        root.append(ch.root_pos.copy())
        yaw.append(ch.root_yaw)
        weights.append(info.behaviours[0])
    return np.array(pos), np.array(root), np.array(yaw), weights


def root_space(pos: np.ndarray, root: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Joint positions relative to the root, in its frame: x to the fighter's left, y up, z forward."""
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    d = pos - root[:, None]
    return np.stack([c * d[..., 0] - s * d[..., 2], d[..., 1], s * d[..., 0] + c * d[..., 2]], axis=-1)


def speed(root: np.ndarray, a: int, b: int) -> float:
    """Mean horizontal root speed (m/s) from frame a to frame b."""
    return float(np.linalg.norm(root[b, [0, 2]] - root[a, [0, 2]]) / ((b - a) / 30))


def reach(pos: np.ndarray, root: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Per frame, how far (m) the further forward hand is in front of the chest."""
    local = root_space(pos, root, yaw)
    return np.maximum(local[:, J("Hand_L"), 2], local[:, J("Hand_R"), 2]) - local[:, J("Chest"), 2]


def turn_commands(frames: int = 120, tilt: float = 0.3) -> list[Command]:
    """The stick rolled round twice at a tilt inside the turn zone (turning on the spot), then released."""
    return [
        Command(move=(tilt * np.sin(2 * np.pi * f / 60), tilt * np.cos(2 * np.pi * f / 60))) for f in range(frames)
    ] + [Command()] * 30


def evaluate_behaviours(models: Models, seeds: tuple[int, ...] = (0, 1, 2)) -> list[dict]:
    """One row per behaviour: what was commanded and what the fighter did (speeds, skating, jitter, reach, heights)."""
    rows = []
    for name, move, sprint, goal in (
        ("walk", (0.0, 0.6), False, DEFAULT_SPEEDS.walk),
        ("run", (0.0, 1.0), False, DEFAULT_SPEEDS.run),
        ("sprint", (0.0, 1.0), True, DEFAULT_SPEEDS.sprint),
        ("sidestep", (0.6, 0.0), False, DEFAULT_SPEEDS.walk),
    ):
        pos, root, yaw, _ = simulate(models, [Command(move=move, sprint=sprint)] * 180)
        d = root[179, [0, 2]] - root[90, [0, 2]]
        rows.append(
            {
                "behaviour": name,
                "command": f"stick {move}{' pressed' if sprint else ''}",
                "goal_m_per_s": goal,
                "speed_m_per_s": speed(root, 90, 179),
                "heading_deg": float(np.degrees(np.arctan2(d[0], d[1]))),
                "foot_skating_cm_per_s": foot_skating(pos[90:]),
                "jitter_m_per_s3": jitter(pos[90:]),
            }
        )
    pos, root, yaw, _ = simulate(models, [Command(move=(0.0, 0.6))] * 90)
    moving = np.linalg.norm(root[5:, [0, 2]] - root[:-5, [0, 2]], axis=-1) * 30 / 5  # over 5 frames, at the end
    reached = np.flatnonzero(moving >= 0.9 * DEFAULT_SPEEDS.walk)
    rows.append(
        {
            "behaviour": "start",
            "command": "stick (0.0, 0.6) from standing",
            "goal_m_per_s": DEFAULT_SPEEDS.walk,
            "seconds_to_90pct_of_goal": None if not len(reached) else (int(reached[0]) + 5) / 30,
        }
    )
    pos, root, yaw, _ = simulate(models, turn_commands())
    rows.append(
        {
            "behaviour": "turn on the spot",
            "command": "stick rolled round twice inside the turn zone",
            "turned_deg": float(np.degrees(yaw[-1] - yaw[0])),
            "root_travel_m": float(np.linalg.norm(root[-1, [0, 2]] - root[0, [0, 2]])),
        }
    )
    pos, root, yaw, weights = simulate(models, [Command(move=(0.0, 1.0))] * 90 + [Command()] * 120)
    moving = np.linalg.norm(np.diff(root[:, [0, 2]], axis=0), axis=-1) * 30
    still = next((i for i in range(90, len(moving) - 10) if moving[i : i + 10].max() < 0.1), None)
    rows.append(
        {
            "behaviour": "stop",
            "command": "run, then release the stick",
            "speed_at_release_m_per_s": speed(root, 80, 89),
            "seconds_to_stand": None if still is None else (still - 89) / 30,
        }
    )
    pos, root, yaw, _ = simulate(models, [Command()] * 150)
    rows.append(
        {
            "behaviour": "idle",
            "command": "nothing",
            "drift_m_per_s": speed(root, 30, 149),
            "foot_skating_cm_per_s": foot_skating(pos[30:]),
            "jitter_m_per_s3": jitter(pos[30:]),
        }
    )
    punches = [
        100 * reach(*simulate(models, [Command(punch=f == 10) for f in range(60)], seed=s)[:3]).max() for s in seeds
    ]
    rows.append({"behaviour": "punch", "command": "A", "reach_cm": punches})
    kicks = [
        100
        * simulate(models, [Command(kick=f == 10) for f in range(60)], seed=s)[0][
            :, [J("Foot_L"), J("Foot_R")], 1
        ].max()
        for s in seeds
    ]
    rows.append({"behaviour": "kick", "command": "X", "foot_height_cm": kicks})
    pos, root, yaw, _ = simulate(models, [Command(move=(0.0, 0.6), punch=f in (90, 125)) for f in range(160)])
    rows.append(
        {
            "behaviour": "walk punch",
            "command": "stick forward + A",
            "speed_m_per_s": speed(root, 90, 159),
            "reach_cm": 100 * float(reach(pos, root, yaw)[90:].max()),
            "foot_skating_cm_per_s": foot_skating(pos[90:]),
        }
    )
    kick = next(s for s in models.strikes if s.kind == "kick" and s.limb == "Foot_R")
    high = simulate(models, [Command()] * 40, attack=("kick", kick))[0][:, J("Foot_R"), 1].max()
    low = simulate(models, [Command(aim=(0.0, -1.0))] * 40, attack=("kick", kick))[0][:, J("Foot_R"), 1].max()
    rows.append(
        {
            "behaviour": "low kick",
            "command": "X + right stick down",
            "foot_height_cm": 100 * float(low),
            "unaimed_cm": 100 * float(high),
        }
    )
    punch = [s for s in models.strikes if s.kind == "punch" and s.limb == "Hand_R"][3]
    hands = {}
    for aim in ((0.0, 0.0), (1.0, 0.0), (-1.0, 0.0), (0.0, 1.0)):
        p, r, y, _ = simulate(models, [Command(aim=aim)] * 30, attack=("punch", punch))
        hands[aim] = root_space(p, r, y)[5:25, J("Hand_R")].mean(axis=0)
    rows.append(
        {
            "behaviour": "aimed punch",
            "command": "A + right stick",
            "right_cm": 100 * float(hands[(0.0, 0.0)][0] - hands[(1.0, 0.0)][0]),
            "left_cm": 100 * float(hands[(-1.0, 0.0)][0] - hands[(0.0, 0.0)][0]),
            "up_cm": 100 * float(hands[(0.0, 1.0)][1] - hands[(0.0, 0.0)][1]),
        }
    )
    return rows


def strike_fidelity(models: Models) -> list[dict]:
    """Every punch and kick of the move set played alone from standing (no opponent, so no redirect): how far the
    striking hand gets from the chest horizontally (punches and arm strikes) or how high the foot gets (kicks), against
    the same measure on the strike's own clip frames. The generator follows the clip's control series; a ratio below 1
    is what it loses."""
    db = models.clips
    chest = KEY_JOINTS.index("Chest")
    rows = []
    for strike in models.strikes:
        if strike.kind not in ("punch", "kick"):
            continue
        frames = strike.end - strike.start + 1
        pos = simulate(models, [Command()] * frames, attack=(strike.kind, strike))[0]
        clip = db.frames_of(strike.clip).pos[strike.start : strike.end + 1]
        j, cj = J(strike.limb), KEY_JOINTS.index(strike.limb)
        if strike.kind == "punch":
            made = np.hypot(*(pos[:, j] - pos[:, J("Chest")])[:, [0, 2]].T).max()
            ref = np.hypot(*(clip[:, cj] - clip[:, chest])[:, [0, 2]].T).max()
        else:
            made, ref = pos[:, j, 1].max(), clip[:, cj, 1].max()
        rows.append(
            {
                "kind": strike.kind,
                "clip": strike.name,
                "limb": strike.limb,
                "frames": [strike.start, strike.end],
                "made_cm": round(100 * float(made), 1),
                "clip_cm": round(100 * float(ref), 1),
                "ratio": round(float(made / ref), 3),
            }
        )
    return rows


def fidelity_summary(rows: list[dict]) -> dict:
    """Per kind: moves, the smallest, median and largest ratio to the clip, and how many reach 90 % and 95 %."""
    out = {}
    for kind in ("punch", "kick"):
        r = np.array([x["ratio"] for x in rows if x["kind"] == kind])
        if len(r):
            out[kind] = {
                "moves": len(r),
                "ratio_min": float(r.min()),
                "ratio_median": float(np.median(r)),
                "ratio_max": float(r.max()),
                "at_least_90pct": int((r >= 0.9).sum()),
                "at_least_95pct": int((r >= 0.95).sum()),
            }
    return out


_UNITS = (("_m_per_s3", "m/s³"), ("_cm_per_s", "cm/s"), ("_m_per_s", "m/s"), ("_deg", "°"), ("_cm", "cm"), ("_m", "m"))


def _measure(key: str, value) -> str:
    unit = ""
    for suffix, u in _UNITS:
        if key.endswith(suffix):
            key, unit = key[: -len(suffix)], u
            break
    if key.startswith("seconds_"):
        key, unit = key[len("seconds_") :], "s"
    if isinstance(value, list):
        text = " / ".join(f"{v:.0f}" for v in value)
    elif isinstance(value, float):
        text = f"{value:.2f}" if abs(value) < 10 else f"{value:.0f}"
    else:
        text = str(value)
    return f"{key.replace('_', ' ')} {text}{' ' + unit if unit and unit != '°' else unit}"


def format_behaviours(rows: list[dict]) -> str:
    """The rows as a markdown table (behaviour, command, measurements with units)."""
    lines = ["| behaviour | command | measured |", "| --- | --- | --- |"]
    for r in rows:
        meas = ", ".join(_measure(k, v) for k, v in r.items() if k not in ("behaviour", "command"))
        lines.append(f"| {r['behaviour']} | {r['command']} | {meas} |")
    return "\n".join(lines)
