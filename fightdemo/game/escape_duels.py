"""Closed-loop avoidance labels: the escapes the rigid search ranks highest, each played out by the game's own step.

The rigid replay (:mod:`fightdemo.game.escape_search`) does not know what the game does to a strike and an escape:
the analytic redirect turns the strike onto the defender and follows it until its aim commits, and the generator
plays a new series a few frames late and in its own way. Measured on the held-out strikes, the rigid search's own
best escape avoided fewer strikes in the game than motion matching. So each situation is played in the game:

- a duel as ``fightdemo eval modules`` plays it (the attacker at the origin launches a training strike, the defender
  stands at a placement drawn as the evaluation draws them, the strike aimed by the analytic redirect), kept when the
  strike lands on a defender who only stands;
- at each reaction delay the state is copied once per escape (every one, or the rigid search's ``top`` best), and every
  copy presses avoid with that escape forced through the runtime's own learned-avoidance path (a stand-in network
  that records the input row and scores the queued slot highest), all copies stepped together
  (:func:`fightdemo.game.sim.step_groups`) until 12 frames after the strike's end (the evaluation's window);
- each escape scores ``escaped + margin - TRAVEL_COST * travel - GAME_SKATE_COST * skating`` from what the game did: not
  hit (a block counts), the smallest capsule clearance of the striking limb (a blocked strike counts
  :data:`~fightdemo.game.escape_search.BLOCK_MARGIN`), the defender's travel and its feet's skating. Every escape's
  score is a target of the network (which regresses them; the game plays the best), the single best is kept as the
  label (ties: the lowest slot), and the input row is the one the game built at the press.
"""

from __future__ import annotations

import multiprocessing
from contextlib import contextmanager
from dataclasses import dataclass, replace

import numpy as np

from fightdemo.control.attacks import Attack, Strike
from fightdemo.evolve import evolve
from fightdemo.features import KEY_INDEX
from fightdemo.game import colliders, sim
from fightdemo.game.combat import ACTIVE
from fightdemo.game.escape_search import (
    BLOCK_MARGIN,
    GAME_SKATE_COST,
    MARGIN_CAP,
    TRAVEL_COST,
    Material,
    score_escapes,
)
from fightdemo.game.fighter import REACH, Engagement, Fighter, new_fighter
from fightdemo.game.models import Models
from fightdemo.game.pairs import Clip, Pair, place, replay
from fightdemo.game.snapshot import GameState, capture
from fightdemo.input.command import Command
from fightdemo.layout import AVOIDANCE_OUTPUT
from fightdemo.skating import foot_skating

TOP = 0  # escapes per situation played in the game: the rigid search's best; 0: every one


@dataclass(frozen=True)
class Placement:
    distance: float
    bearing: float  # rad: the defender's direction from the attacker's facing
    facing: float  # rad: the defender's facing off straight at the attacker


def placements(strike: Strike, count: int, rng: np.random.Generator) -> list[Placement]:
    """Placements in reach of the strike's kind, all round the front (the evaluation's distribution)."""
    return [
        Placement(
            float(rng.uniform(0.6, REACH[strike.kind])), float(rng.uniform(-0.8, 0.8)), float(rng.uniform(-0.4, 0.4))
        )
        for _ in range(count)
    ]


def duel_start(models: Models, strike: Strike, at: Placement, seed: int = 0, targeting: bool = True) -> list[Fighter]:
    """The attacker at the origin launching ``strike`` (aimed unless ``targeting`` is off), the defender at ``at``:
    the evaluation's duel."""
    pos = at.distance * np.array([np.sin(at.bearing), 0.0, np.cos(at.bearing)])
    yaw = float(np.arctan2(-pos[0], -pos[2]) + at.facing)
    a = new_fighter(models, np.zeros(3), 0.0, seed=seed)
    d = new_fighter(models, pos, yaw, seed=seed + 1)
    a = evolve(
        a, attacks={strike.kind: Attack(strike)}, engaged={strike.kind: Engagement(strike.kind, 0, True, targeting)}
    )
    return [a, d]


class Forced:
    """A stand-in network (avoidance by default): records each input row and scores the next queued slot highest, so
    the game's learned path plays exactly that escape (or aim, with the targeting output's ``size``)."""

    def __init__(self, slots: list[int], size: int = AVOIDANCE_OUTPUT.size):
        self.queue, self.inputs, self.size = list(slots), [], size

    def run(self, x: np.ndarray):
        self.inputs.append(np.array(x))
        y = np.zeros((len(x), self.size), np.float32)
        for i in range(len(x)):
            y[i, self.queue.pop(0)] = 1.0
        return y, None


@contextmanager
def in_workers(fn, jobs: list, workers: int, init, initargs: tuple):
    """``fn`` over ``jobs`` in order, in ``workers`` forked processes each set up by ``init(*initargs)`` (here, when
    one)."""
    if workers <= 1:
        init(*initargs)
        yield map(fn, jobs)
        return
    pool = multiprocessing.get_context("fork").Pool(workers, init, initargs)
    try:
        yield pool.imap(fn, jobs)
    finally:
        pool.close()
        pool.join()


def _copies(fighters: list[Fighter], n: int) -> list[list[Fighter]]:
    return [capture(GameState(None, fighters, None)).fighters for _ in range(n)]


def _clearance(a: Fighter, d: Fighter, rows: np.ndarray) -> float:
    ca = colliders.capsules(a.character.rotations, a.character.positions)[rows]
    cd = colliders.capsules(d.character.rotations, d.character.positions)
    radii = colliders.RADII[rows][:, None] + colliders.RADII[None, :]
    return float((colliders.segment_distances(ca, cd) - radii).min())


def standing_run(models: Models, strike: Strike, spots: list[Placement], delays: tuple[int, ...]):
    """Every placement's duel with a defender who only stands, stepped together: whether the strike lands, the first
    frame it lands, and the state before each delay's step (copied)."""
    groups = [duel_start(models, strike, p) for p in spots]
    end = strike.peak - strike.start + ACTIVE[1]
    idle = Command.idle()
    hit_at = [None] * len(spots)
    states: dict[int, list[list[Fighter]]] = {}
    for frame in range(end + 1):
        if frame in delays:
            states[frame] = [capture(GameState(None, g, None)).fighters for g in groups]
        groups, infos = sim.step_groups(groups, [[idle, idle]] * len(groups), models)
        for k, info in enumerate(infos):
            if hit_at[k] is None and any(e["type"] == "hit" and e["attacker"] == 1 for e in info.events):
                hit_at[k] = frame
    return hit_at, states


def play_escapes(models: Models, strike: Strike, state: list[Fighter], slots: list[int]) -> tuple[np.ndarray, list]:
    """Every escape of ``slots`` pressed from ``state`` (a copy each, stepped together to the strike's end +
    :data:`SKATE_TAIL` frames, the evaluation's window): the input row the game built at the press and per slot (hit,
    blocked, clearance, travel to the end of the active frames, skating from the press to the window's end)."""
    forced = Forced(slots)
    m = replace(models, avoidance_net=forced, layers=_learned_avoid(models))
    groups = _copies(state, len(slots))
    frame0 = state[0].attacks[strike.kind].frame if strike.kind in state[0].attacks else 0
    end = strike.peak - strike.start + ACTIVE[1]
    last = max(end, strike.end - strike.start + SKATE_TAIL - 1)
    rows = colliders.STRIKING_INDEX[strike.limb]
    idle, press = Command.idle(), Command(avoid=True)
    hit, blocked = np.zeros(len(slots), bool), np.zeros(len(slots), bool)
    clear = np.full(len(slots), np.inf)
    motion: list[list[np.ndarray]] = [[g[1].character.positions.copy()] for g in groups]
    start_root = np.array([g[1].character.root_pos for g in groups])
    end_root = start_root
    for i, frame in enumerate(range(frame0, last + 1)):
        cmds = [[idle, press if i == 0 else idle]] * len(groups)
        groups, infos = sim.step_groups(groups, cmds, m)
        rel = strike.start + frame + 1 - strike.peak
        for k, (g, info) in enumerate(zip(groups, infos, strict=True)):
            hit[k] |= any(e["type"] == "hit" and e["attacker"] == 1 for e in info.events)
            blocked[k] |= any(e["type"] == "block" and e["attacker"] == 1 for e in info.events)
            if ACTIVE[0] <= rel <= ACTIVE[1]:
                clear[k] = min(clear[k], _clearance(g[0], g[1], rows))
            motion[k].append(g[1].character.positions.copy())
        if frame == end:
            end_root = np.array([g[1].character.root_pos for g in groups])
    if len(forced.inputs) != len(slots):
        raise RuntimeError(
            f"{len(forced.inputs)} avoidance picks for {len(slots)} escapes (the press did not start one)"
        )
    travel = np.hypot(*(end_root - start_root)[:, [0, 2]].T)
    skating = np.array([foot_skating(np.stack(p)) for p in motion])
    return forced.inputs[0][0], list(zip(hit, blocked, clear, travel, skating, strict=True))


def _learned_avoid(models: Models):
    b = models.layers.behaviours
    return replace(models.layers, behaviours={**b, "avoid": replace(b["avoid"], module="learned")})


OUTCOME_FIELDS = ("hit", "blocked", "clearance", "travel", "skating")  # the columns of an outcome row


def closed_loop_score(outcomes, travel_cost: float = TRAVEL_COST, skate_cost: float = GAME_SKATE_COST) -> np.ndarray:
    """The score of each escape from what the game did (see the module's docstring): ``outcomes`` (..., 5) in the
    order of :data:`OUTCOME_FIELDS` (NaN rows, escapes not played, score NaN)."""
    o = np.asarray(outcomes, float)
    hit, blocked, clear, travel, skating = np.moveaxis(o, -1, 0)
    escaped = hit == 0
    margin = np.where(
        escaped & (blocked != 0), BLOCK_MARGIN, np.where(escaped, np.minimum(clear, MARGIN_CAP), np.minimum(clear, 0.0))
    )
    score = escaped + margin - travel_cost * travel - skate_cost * skating
    return np.round(np.where(np.isnan(hit), np.nan, score), 6)


def rigid_top(
    s: Strike,
    clips: dict[tuple[str, bool], Clip],
    idle: str,
    at: Placement,
    state: list[Fighter],
    delay: int,
    m: Material,
    top: int = TOP,
) -> list[int]:
    """The rigid search's ``top`` best slots for the defender of ``state`` pressing ``delay`` frames into ``s``: the
    strike as cut, the defender where it lands (where the redirect would turn it), in the defender's pose."""
    b = clips[(s.name, False)]
    pb0 = place(b, np.arange(s.start, s.end + 1), s.start, np.zeros(3), 0.0)
    tip = pb0.caps[s.peak - s.start, colliders.STRIKING_INDEX[s.limb][-1], 1]
    reach, bearing = float(np.hypot(tip[0], tip[2])), float(np.arctan2(tip[0], tip[2]))
    pair = Pair(0, False, "", idle, 0, max(reach - 0.1, 0.3), bearing, at.facing, 0)
    pb, segs, _ = replay(pair, s, b, clips[(idle, False)], None)
    pa = segs[0]
    caps_b = pb.caps[:, colliders.STRIKING_INDEX[s.limb]].astype(np.float32)
    keys = state[1].character.pose[KEY_INDEX, :3]
    d = min(delay, len(pa.idx) - 1)
    scored = score_escapes(
        s, caps_b, pa.caps, pa.root_pos[d] * np.array([1.0, 0.0, 1.0]), float(pa.root_yaw[d]), d, m, keys
    )
    if scored is None:
        return list(range(min(top, len(m.caps))))
    return sorted(int(k) for k in np.argsort(-scored[0], kind="stable")[:top])


DELAYS = (0, 3, 6, 9, 12)  # frames from the launch to the press
PER_STRIKE = 5  # placements drawn per training strike (those where it lands on a standing defender are kept)
SKATE_TAIL = 12  # frames after the strike's end over which skating is scored, as `fightdemo eval modules` measures it
OFFSET_STEP = 12  # frames between two start offsets of one escape clip (every escape is played: fewer, coarser)
_WORKER: dict = {}


def _worker_init(
    models_dir: str,
    clips,
    idle: str,
    material: Material,
    escapes,
    seed: int,
    per_strike: int,
    top: int,
    travel_cost: float = TRAVEL_COST,
    skate_cost: float = GAME_SKATE_COST,
):
    from fightdemo.game.escapes import escape_plays
    from fightdemo.game.models import load_models

    models = load_models(models_dir, threads=1)
    models = replace(models, escapes=escape_plays(models.clips, escapes, f"{models_dir}/clips.npz"))
    _WORKER.update(
        models=models,
        clips=clips,
        idle=idle,
        material=material,
        seed=seed,
        per_strike=per_strike,
        top=top,
        travel_cost=travel_cost,
        skate_cost=skate_cost,
    )


def strike_situations(job: tuple[int, Strike]) -> list[tuple]:
    """Every landing placement x delay of one training strike, played in the game: (x, best slot, slots tried,
    their scores, whether the best escaped, delay, the outcomes (slots, 5)) per situation. Seeded by the job's
    index."""
    n, s = job
    w = _WORKER
    models, rng = w["models"], np.random.default_rng([w["seed"], n])
    spots = placements(s, w["per_strike"], rng)
    hit_at, states = standing_run(models, s, spots, DELAYS)
    out = []
    for k, spot in enumerate(spots):
        if hit_at[k] is None:
            continue  # the strike misses a defender who only stands: nothing to escape
        for d in DELAYS:
            if d > hit_at[k] or d not in states:
                continue
            state = states[d][k]
            n_esc = len(w["material"].caps)
            if 0 < w["top"] < n_esc:
                slots = rigid_top(s, w["clips"], w["idle"], spot, state, d, w["material"], w["top"])
            else:
                slots = list(range(n_esc))
            x, outcomes = play_escapes(models, s, state, slots)
            o = np.array(outcomes, float)
            score = closed_loop_score(o, w["travel_cost"], w["skate_cost"])
            i = int(np.argmax(score))  # slots ascend: ties go to the lowest
            out.append((x, slots[i], slots, score, bool(not outcomes[i][0]), d, o))
    return out
