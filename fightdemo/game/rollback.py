"""Advancing a snapshotted game, and GGPO's sync test: roll back every frame and check the re-simulation agrees.

:func:`advance` is one frame of the game as rollback netplay sees it: a :class:`~fightdemo.game.snapshot.GameState`
and both fighters' commands in, the next state out. :func:`sync_test` restores the state ``window`` frames back on
every frame, re-simulates those frames from the same commands and compares each frame's checksum with the one the
first simulation recorded; the first frame that differs ends it, with the first differing field named. A game that
passes restores and re-simulates exactly what it played, which netplay's rollbacks rely on.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

from fightdemo.game import match as mt
from fightdemo.game.fighter import start_fighters
from fightdemo.game.models import Models
from fightdemo.game.rules import Rules
from fightdemo.game.sim import StepInfo, step
from fightdemo.game.snapshot import GameState, capture, checksum, first_difference, load_state, save_state
from fightdemo.input.command import Command


def new_game(models: Models, rules: Rules | None, seed: int = 0, ai_levels: tuple[str, ...] = ()) -> GameState:
    """Two fighters on their start marks (with a match when ``rules`` are given), as ``fightdemo run`` starts."""
    fs = start_fighters(models, 2, seed, ai_levels)
    return GameState(mt.new_match(rules) if rules is not None else None, fs, rules)


def advance(
    state: GameState,
    commands: list[Command],
    models: Models,
    seed: int = 0,
    targeting: bool = True,
    rematch: bool = False,
) -> tuple[GameState, StepInfo, bool]:
    """One 30 Hz frame: the match step (or the plain step without rules); whether the step ran (not on hit-stop).

    ``rematch``: a match that is over starts again (fresh match, fighters on their marks), so a long run keeps
    fighting; off, an over match keeps stepping its ``over`` phase.
    """
    if state.match is None:
        fighters, info = step(state.fighters, commands, models, targeting=targeting)
        return GameState(None, fighters, None), info, True
    m, fighters = state.match, state.fighters
    if rematch and m.over:
        m = replace(mt.new_match(state.rules), frame=m.frame)
        fighters = mt.restart_fighters(fighters, models, seed)
    m, fighters, info, stepped = mt.match_step(m, fighters, commands, models, state.rules, seed, targeting)
    return GameState(m, fighters, state.rules), info, stepped


@dataclass
class SyncResult:
    frames: int  # frames simulated (each re-simulated ``window`` times over)
    window: int
    rollbacks: int
    resimulated: int  # steps run again
    mismatch_frame: int | None  # the first frame whose re-simulated checksum differed
    difference: str  # the first differing field there ("" when none)
    checksum: str  # of the last state
    seconds: float
    snapshot_bytes: int  # of the last state

    @property
    def ok(self) -> bool:
        return self.mismatch_frame is None

    def line(self) -> str:
        head = (
            f"sync test: {self.frames} frames, rolled back {self.window} frames {self.rollbacks} times "
            f"({self.resimulated} steps re-simulated) in {self.seconds:.1f} s, snapshots {self.snapshot_bytes:,} bytes"
        )
        if self.ok:
            return f"{head}: 0 mismatches (last checksum {self.checksum})"
        return f"{head}: MISMATCH at frame {self.mismatch_frame}: {self.difference}"


def sync_test(
    command: Callable[[int, int], Command],
    models: Models,
    rules: Rules | None,
    frames: int,
    window: int = 4,
    seed: int = 0,
    targeting: bool = True,
    ai_levels: tuple[str, ...] = (),
    progress: bool = False,
) -> SyncResult:
    """Play ``frames`` frames with ``command(fighter, frame)``; after every frame restore the state ``window`` frames
    back, re-simulate to the present and compare every re-simulated frame's checksum with the first run's. The game
    goes on from the re-simulated state (so a restore that loses something shows up later too). Restores alternate
    between the snapshot's bytes (:func:`load_state`) and the in-memory capture netplay uses (:func:`capture`), so
    both the format and the state's immutability are checked."""
    if window < 1:
        raise ValueError(f"--sync-test needs a window of at least 1 frame, got {window}")
    t0 = time.perf_counter()
    state = new_game(models, rules, seed, ai_levels)
    snaps: list[bytes] = [save_state(state)]  # snaps[f]: the state before frame f
    caps: list[GameState | None] = [capture(state)]  # and as netplay keeps it in memory
    sums: list[str] = [checksum(snaps[0])]
    cmds: list[list[Command]] = []
    rollbacks = resim = 0
    for f in range(frames):
        cmds.append([command(k + 1, f) for k in range(2)])
        state, _, _ = advance(state, cmds[f], models, seed, targeting, rematch=True)
        snaps.append(save_state(state))
        caps.append(capture(state))
        sums.append(checksum(snaps[-1]))
        back = f + 1 - window
        if back >= 0:
            rollbacks += 1
            state = load_state(snaps[back]) if f % 2 else capture(caps[back])  # both ways of restoring
            for g in range(back, f + 1):
                state, _, _ = advance(state, cmds[g], models, seed, targeting, rematch=True)
                resim += 1
                again = save_state(state)
                if checksum(again) != sums[g + 1]:
                    where = first_difference(snaps[g + 1], again) or "the bytes (no field differs)"
                    return SyncResult(
                        f + 1, window, rollbacks, resim, g, where, sums[g + 1], time.perf_counter() - t0, len(again)
                    )
            snaps[f + 1], caps[f + 1] = again, capture(state)
        if back - 1 >= 0:
            snaps[back - 1], caps[back - 1] = b"", None  # only the last ``window`` + 1 are ever restored
        if progress and f % 300 == 299:
            print(f"\rsync test: frame {f + 1} / {frames}", end="", file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    return SyncResult(frames, window, rollbacks, resim, None, "", sums[-1], time.perf_counter() - t0, len(snaps[-1]))
