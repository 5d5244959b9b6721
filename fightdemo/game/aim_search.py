"""Targeting labels found by search in the game: for each training strike x placement, every aim
(:mod:`fightdemo.game.aims`) played out by the game's own step, scored, the scores kept as the network's targets.

A situation is the evaluation's duel (:func:`fightdemo.game.escape_duels.duel_start`): the attacker at the origin
launches a training strike of the shipped move set at a defender who stands at a placement drawn as the evaluation
draws them (every placement, not only those where the analytic redirect lands). The duel is copied once per aim and
per defender's move (it stands, or walks in a seeded direction from the launch: :data:`MOVING` walks), each copy's
strike is aimed there through the runtime's own learned-targeting path (a stand-in network that records the input
row and scores the queued aim highest), and the copies are stepped together to the strike's end + 12 frames.

Score of an aim: the mean over the defender's moves of ``hit - CHANGE_COST * change``, where ``hit`` is 1 when the
strike hits the defender and ``change`` the metres between the aim point at the launch and where the clip's limb
peaks as cut: the aims that land whether the defender stands or walks score best, and of those the smallest change
(ties: the lowest slot). The network regresses every aim's score and the game aims at the best.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from fightdemo.control.attacks import Attack, Strike, find_strikes
from fightdemo.control.clipdb import build_clipdb
from fightdemo.evolve import evolve
from fightdemo.game import aims, sim
from fightdemo.game.escape_duels import Forced, Placement, _copies, duel_start, in_workers, placements
from fightdemo.game.fighter import Engagement, new_fighter
from fightdemo.game.models import Models
from fightdemo.game.pairs import PairsError, _Writer, held_out, strike_id
from fightdemo.game.pairspace import rotate_y
from fightdemo.game.targeting import peak_in_root_space, strikes_at_an_opponent, striking_limb
from fightdemo.input.command import Command
from fightdemo.layout import TARGETING_OUTPUT
from fightdemo.mocap.library import read_index
from fightdemo.skating import foot_skating

PER_STRIKE = 16  # placements per training strike
MOVING = 0  # walks of the defender (a seeded direction, from the launch) each placement is also played with
WALK = 0.6  # the walking defender's stick (of 1)
PREWALK = 0  # frames a walking defender has walked when the strike launches (0: it starts walking at the launch)
CHANGE_COST = 0.1  # score per metre between the aim and the clip's own peak
TAIL = 12  # frames played past the strike's end (as the evaluation)
OUTCOME_FIELDS = ("hit", "change", "skating")


def _learned_aim(models: Models):
    b = models.layers.behaviours
    return replace(models.layers, behaviours={**b, "targeting": replace(b["targeting"], module="learned")})


def changes(models: Models, strike: Strike, state: list) -> tuple[np.ndarray, int]:
    """Metres between each aim's point at the launch and where the clip's limb peaks as cut (both world), and the
    slot of the analytic redirect's aim."""
    a, d = state[0].character, state[1].character
    attack = Attack(strike)
    local = peak_in_root_space(models.clips, attack, striking_limb(models.clips, attack))
    peak = a.root_pos + rotate_y(local, a.root_yaw)
    lead = strike.peak - strike.start
    goals = [aims.aim_point(k, d.positions, d.history.root_vel[-1], lead, a.root_pos) for k in range(len(aims.AIMS))]
    return np.linalg.norm(np.array(goals) - peak, axis=1), aims.analytic_slot(d.positions, float(peak[1]))


def walked_start(models: Models, strike: Strike, at: Placement, stick: tuple, frames: int) -> list:
    """The duel at ``at`` launched after the defender has walked ``frames`` frames with ``stick`` (the attacker idle,
    both facing each other), from where the walk ends at the placement: the state at the launch, the defender
    moving. ``frames`` 0: :func:`duel_start`."""
    if frames <= 0 or stick == (0.0, 0.0):
        return duel_start(models, strike, at)
    idle, walk = Command.idle(), Command(move=stick)
    first = duel_start(models, strike, at)
    goal = first[1].character.root_pos
    shift = np.zeros(3)
    for _ in range(2):  # walk from the placement, then again from as far back as that walk went
        a = new_fighter(models, np.zeros(3), 0.0, seed=0)
        d = new_fighter(models, goal - shift, first[1].character.root_yaw, seed=1)
        fs = [a, d]
        for _ in range(frames):
            fs, _ = sim.step(fs, [idle, walk], models)
        shift = shift + fs[1].character.root_pos - goal
        shift[1] = 0.0
    a = fs[0]
    frame = a.character.frame
    a = evolve(
        a, attacks={strike.kind: Attack(strike)}, engaged={strike.kind: Engagement(strike.kind, frame, True, True)}
    )
    return [a, fs[1]]


def play_aims(
    models: Models,
    strike: Strike,
    at: Placement,
    slots: list[int],
    moves: tuple = ((0.0, 0.0),),
    prewalk: int = PREWALK,
) -> tuple[np.ndarray, np.ndarray, int]:
    """The duel at ``at`` once per aim of ``slots`` and per defender's stick of ``moves`` (held from the launch, or
    ``prewalk`` frames before it: :func:`walked_start`; (0, 0): it stands), all stepped together: the input rows the
    game built at the launch (moves, input size: the same for every aim), the outcomes (moves, slots, 3: hit,
    change, the attacker's skating) and the analytic redirect's slot (of the standing duel)."""
    forced = Forced([k for _ in moves for k in slots], TARGETING_OUTPUT.size)
    m = replace(models, targeting_net=forced, layers=_learned_aim(models))
    starts = [walked_start(models, strike, at, mv, prewalk) for mv in moves]
    n = len(moves) * len(slots)
    groups = [g for start in starts for g in _copies(start, len(slots))]
    idle = Command.idle()
    cmds = [[idle, Command(move=mv) if mv != (0.0, 0.0) else idle] for mv in moves for _ in slots]
    hit = np.zeros(n, bool)
    motion: list[list[np.ndarray]] = [[] for _ in range(n)]
    for _ in range(strike.end - strike.start + TAIL):
        groups, infos = sim.step_groups(groups, cmds, m)
        for k, (g, info) in enumerate(zip(groups, infos, strict=True)):
            hit[k] |= any(e["type"] == "hit" and e["attacker"] == 1 for e in info.events)
            motion[k].append(g[0].character.positions.copy())
    if len(forced.inputs) != n:
        raise RuntimeError(f"{len(forced.inputs)} aims picked for {n} copies (the launch did not pick one)")
    per_start = [changes(models, strike, start) for start in starts]
    moved = np.concatenate([c[0][slots] for c in per_start])
    analytic = per_start[0][1]
    skating = np.array([foot_skating(np.stack(p)) for p in motion])
    out = np.stack([hit.astype(float), moved, skating], axis=1)
    rows = np.stack([forced.inputs[i * len(slots)][0] for i in range(len(moves))])
    return rows, out.reshape(len(moves), len(slots), 3), analytic


def aim_score(outcomes: np.ndarray, change_cost: float = CHANGE_COST) -> np.ndarray:
    """Each aim's score from its outcomes (..., moves, aims, 3) in the order of :data:`OUTCOME_FIELDS`: the mean
    over the defender's moves of hit - ``change_cost`` * change -> (..., aims)."""
    o = np.asarray(outcomes, float)
    return np.round((o[..., 0] - change_cost * o[..., 1]).mean(axis=-2), 6)


def defender_moves(rng: np.random.Generator, moving: int) -> tuple:
    """The defender's sticks a placement is played with: standing, and ``moving`` walks in seeded directions."""
    angles = rng.uniform(-np.pi, np.pi, moving)
    return ((0.0, 0.0), *((WALK * float(np.cos(a)), WALK * float(np.sin(a))) for a in angles))


_WORKER: dict = {}


def _worker_init(models_dir: str, seed: int, per_strike: int, moving: int = MOVING, prewalk: int = PREWALK) -> None:
    from fightdemo.game.models import load_models

    _WORKER.update(
        models=load_models(models_dir, threads=1), seed=seed, per_strike=per_strike, moving=moving, prewalk=prewalk
    )


def situations(rows: np.ndarray, outcomes: np.ndarray, analytic: int, prewalk: int) -> list[tuple]:
    """The training rows of one placement's :func:`play_aims`: (input row, outcomes (moves, aims, 3), analytic slot,
    walked) each. A defender who walks from the launch shows the launch's input row to every move: one row, scored
    over them all; one who walked before the launch (``prewalk``) shows one row per move, scored by its own."""
    if prewalk <= 0:
        return [(rows[0], outcomes, analytic, False)]
    return [(rows[i], outcomes[i : i + 1], analytic, i > 0) for i in range(len(rows))]


def strike_situations(job: tuple[int, Strike]) -> list[tuple]:
    """Every placement of one training strike, every aim played: :func:`situations` each. Seeded by the job's index,
    so the result does not depend on the number of workers."""
    n, s = job
    w = _WORKER
    rng = np.random.default_rng([w["seed"], n])
    spots = placements(s, w["per_strike"], rng)
    every = list(range(len(aims.AIMS)))
    out = []
    for at in spots:
        played = play_aims(w["models"], s, at, every, defender_moves(rng, w["moving"]), w["prewalk"])
        out += situations(*played, w["prewalk"])
    return out


def synthesise_aims(
    library: str | Path,
    models_dir: str | Path,
    out: str | Path,
    per_strike: int = PER_STRIKE,
    seed: int = 0,
    hold_out: float = 0.2,
    progress: bool = True,
    jobs_n: int | None = None,
    moving: int = MOVING,
    prewalk: int = PREWALK,
) -> dict:
    """Search every aim of each training strike x placement in the game; write the targeting dataset (X, Y the
    scores, labels.npy the best aims, outcomes.npz what the game did) and aims.json (the held-out strikes: the same
    ones as `fightdemo data escapes` with this seed and share) under ``out``; returns the summary."""
    from fightdemo.game.models import load_models

    t_start = time.time()
    out, models_dir = Path(out), Path(models_dir)
    lib = build_clipdb(library)
    held = held_out(strikes_at_an_opponent(lib, find_strikes(lib)), hold_out, seed)
    library_names = {e["name"] for e in read_index(library)}
    train = [
        s for s in load_models(models_dir, threads=1).strikes if strike_id(s) not in held and s.name in library_names
    ]
    if not train:
        raise PairsError(f"{models_dir}: no training strike of the move set is in {library}")
    jobs = list(enumerate(train))
    workers = max(1, min(jobs_n or (os.cpu_count() or 1), len(jobs)))
    init = (str(models_dir), seed, per_strike, moving, prewalk)
    writer, outcomes, analytic, walked = _Writer("targeting"), [], [], []
    with in_workers(strike_situations, jobs, workers, _worker_init, init) as results:
        bar = tqdm(results, total=len(jobs), desc="aims in the game", unit="strike", disable=not progress)
        for (n, s), rows in zip(jobs, bar, strict=True):
            if not rows:
                continue
            o = np.stack([r[1] for r in rows])
            writer.add(np.stack([r[0] for r in rows]), aim_score(o), f"s{n}", s.name, s.kind, False)
            outcomes.append(o)
            analytic += [r[2] for r in rows]
            walked += [r[3] for r in rows]
    if not outcomes:
        raise PairsError(f"{models_dir}: no placement to search (--per-strike is 0?)")
    o = np.concatenate(outcomes)  # (placements, moves, aims, 3)
    best = np.argmax(aim_score(o), axis=1)  # ties: the lowest slot
    rows, an, stands = np.arange(len(o)), np.array(analytic), ~np.array(walked)
    lands = o[..., 0]  # (placements, moves, aims)
    summary = {
        "method": "closed loop",
        "seed": seed,
        "per_strike": per_strike,
        "hold_out": hold_out,
        "library": str(library),
        "models": str(models_dir),
        "aims": [a.name for a in aims.AIMS],
        "training_strikes": len(train),
        "held_out_strikes": len(held),
        "moving": moving,
        "prewalk": prewalk,
        "best_aim_lands": round(float(lands[rows, :, best].mean()), 3),
        "analytic_aim_lands": round(float(lands[rows, :, an].mean()), 3),
        "best_aim_lands_standing": round(float(lands[rows, 0, best][stands].mean()), 3),
        "analytic_aim_lands_standing": round(float(lands[rows, 0, an][stands].mean()), 3),
        "aim_lands": {a.name: round(float(lands[:, :, i].mean()), 3) for i, a in enumerate(aims.AIMS)},
        "score": {
            "change_cost": CHANGE_COST,
            "tail": TAIL,
            "mean_over": "one row per walk (walked before the launch)" if prewalk > 0 else "standing and walking",
        },
    }
    meta = writer.write(out / "targeting", {"aim_search": summary})
    np.save(out / "targeting" / "labels.npy", best.astype(np.int16))
    np.savez_compressed(
        out / "targeting" / "outcomes.npz",
        outcomes=o.astype(np.float32),
        analytic=np.array(analytic, np.int16),
        fields=np.array(OUTCOME_FIELDS),
    )
    summary["rows"] = meta["summary"]["rows"]
    summary["seconds"] = round(time.time() - t_start, 1)
    (out / "aims.json").write_text(json.dumps({"summary": summary, "held_out": sorted(held)}, indent=1))
    return summary
