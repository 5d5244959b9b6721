"""Rollback: simulate ahead on a predicted remote input, and re-simulate when the real one arrives (GGPO's model).

:class:`RollbackGame` holds one peer's view of a two-fighter match and nothing about sockets or clocks. The local
player's command sampled now is for frame ``frame + delay`` (input delay); a frame whose remote command has not come
yet is simulated with the last remote command known (the prediction), at most ``prediction`` frames ahead of the last
confirmed one; a remote command that differs from what was predicted rolls the game back to that frame's snapshot and
re-simulates to the present. Frames before ``delay`` are idle for both players, on both peers.

A frame is *confirmed* once both players' commands for it are known; its state is then final and the same on both
peers, and every :data:`CHECKSUM_EVERY` frames its checksum is exchanged (:meth:`due_checksums`). The motion of every
frame is kept so that, once the match is over, its hash can be compared with an offline run of the same commands.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np

from fightdemo.game.models import Models
from fightdemo.game.rollback import advance, new_game
from fightdemo.game.rules import Rules
from fightdemo.game.snapshot import GameState, capture, checksum, save_state
from fightdemo.input.command import Command
from fightdemo.net.protocol import encode_command

CHECKSUM_EVERY = 30  # frames: a checksum a second


def same(a: Command, b: Command) -> bool:
    """Bit for bit the same command. Not ``==``: -0.0 == 0.0, yet a stick at (-0.0, 0.0) turns another way than one at
    (0.0, 0.0) (its angle is an atan2), so a prediction equal to the real command by ``==`` could still be wrong."""
    return a is b or encode_command(a) == encode_command(b)


@dataclass
class RollbackStats:
    rollbacks: int = 0  # re-simulations started
    resimulated: int = 0  # steps run again
    longest: int = 0  # most frames re-simulated at once
    predicted: int = 0  # frames first simulated on a predicted remote command
    mispredicted: int = 0  # of them, how many the real command changed
    stalls: int = 0  # ticks that could not advance (the remote command too far behind)
    waits: int = 0  # ticks skipped to let a peer that is behind catch up (time sync)
    resim_ms: list[float] = field(default_factory=list)  # time of each re-simulation

    def row(self) -> dict:
        return {
            "rollbacks": self.rollbacks,
            "resimulated_steps": self.resimulated,
            "longest_rollback_frames": self.longest,
            "predicted_frames": self.predicted,
            "mispredicted_frames": self.mispredicted,
            "stalls": self.stalls,
            "time_sync_waits": self.waits,
            "longest_resimulation_ms": round(max(self.resim_ms, default=0.0), 2),
        }


class RollbackGame:
    """One peer's match: ``local`` (0 or 1) is the fighter this peer's player controls."""

    def __init__(
        self,
        models: Models,
        rules: Rules | None,
        local: int,
        seed: int = 0,
        delay: int = 1,
        prediction: int = 4,
        targeting: bool = True,
        end_frame: int | None = None,
    ) -> None:
        if local not in (0, 1):
            raise ValueError(f"local player must be 0 or 1, got {local}")
        if delay < 0 or prediction < 0:
            raise ValueError(f"input delay and prediction must be >= 0, got {delay} and {prediction}")
        self.models, self.rules, self.seed, self.targeting = models, rules, seed, targeting
        self.local, self.remote = local, 1 - local
        self.delay, self.prediction, self.end_frame = delay, prediction, end_frame
        self.state = new_game(models, rules, seed)
        self.frame = 0  # the next frame to simulate
        self.inputs: list[dict[int, Command]] = [{}, {}]  # player -> frame -> its command (known)
        for f in range(delay):
            for p in (0, 1):
                self.inputs[p][f] = Command.idle()
        self.next_local = delay  # the frame the next local command is for
        self.confirmed = delay - 1  # all remote commands up to here are known
        self.used: dict[int, Command] = {}  # frame -> the remote command it was simulated with
        self.snaps: dict[int, GameState] = {}  # frame -> the state before it (a capture: no bytes, 0.07 ms)
        self.sums: dict[int, str] = {}  # confirmed frame -> checksum of the state before it
        self.sent_sums = 0  # checksums up to this frame were handed out
        self.settled = -1  # frames up to here were checked for checksums and the match's end
        self.over_after: dict[int, bool] = {}  # frame -> whether the match was over after it
        self.acted: dict[int, list[Command]] = {}  # frame -> the commands the step acted on (the AI's), the replay
        self.motion: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}  # frame -> per fighter (rotations, positions)
        self.rollback_from: int | None = None
        self.stats = RollbackStats()
        self.over_frame: int | None = None  # the confirmed frame after which the match was over

    # -- inputs
    def add_local(self, command: Command) -> int:
        """Queue the local player's command for frame ``next_local``; returns that frame."""
        f = self.next_local
        self.inputs[self.local][f] = command
        self.next_local += 1
        return f

    def local_inputs(self, start: int) -> tuple[int, list[Command]]:
        """The local commands from ``start`` (the peer's ack) on, for sending."""
        start = max(start, 0)
        return start, [self.inputs[self.local][f] for f in range(start, self.next_local)]

    def add_remote(self, frame: int, command: Command) -> str:
        """Take the remote player's command for ``frame``: "new", "duplicate", "conflict" (a different command for a
        frame already known: refused) or "late" (before the game's first frame, or absurdly far ahead)."""
        known = self.inputs[self.remote]
        if frame in known:
            return "duplicate" if same(known[frame], command) else "conflict"
        if frame < 0 or frame > self.frame + 600:
            return "late"
        known[frame] = command
        if frame < self.frame and not same(self.used[frame], command):
            self.rollback_from = frame if self.rollback_from is None else min(self.rollback_from, frame)
            self.stats.mispredicted += 1
        while self.confirmed + 1 in known:
            self.confirmed += 1
        return "new"

    def ack(self) -> int:
        """The first remote frame not yet known (what the peer need not send again)."""
        return self.confirmed + 1

    # -- simulation
    def can_advance(self) -> bool:
        return (
            self.frame in self.inputs[self.local]
            and self.frame - self.confirmed <= self.prediction
            and (self.end_frame is None or self.frame < self.end_frame)
            and not self.finished
        )

    @property
    def finished(self) -> bool:
        """The match is over at a confirmed frame, or ``end_frame`` frames were simulated and confirmed."""
        return self.over_frame is not None or (self.end_frame is not None and self.final_frame() >= self.end_frame - 1)

    def final_frame(self) -> int:
        """The last frame whose state is final (simulated with both real commands)."""
        pending = 10**9 if self.rollback_from is None else self.rollback_from
        return min(self.confirmed, self.frame - 1, pending - 1)

    def _remote_for(self, frame: int) -> Command:
        known = self.inputs[self.remote]
        if frame in known:
            return known[frame]
        return known.get(self.confirmed, Command.idle())  # the last command confirmed: held sticks, held buttons

    def _simulate(self, frame: int) -> None:
        remote = self._remote_for(frame)
        self.used[frame] = remote
        cmds = [self.inputs[0][frame], remote] if self.local == 0 else [remote, self.inputs[1][frame]]
        self.snaps[frame] = capture(self.state)
        self.state, _, stepped = advance(self.state, cmds, self.models, self.seed, self.targeting)
        self.acted[frame] = [f.command for f in self.state.fighters] if stepped else cmds
        self.over_after[frame] = self.state.match is not None and self.state.match.over
        self.motion[frame] = [(f.character.rotations.copy(), f.character.positions.copy()) for f in self.state.fighters]

    def roll_back(self) -> int:
        """Re-simulate from the earliest mispredicted frame to the present; the frames re-simulated."""
        if self.rollback_from is None:
            return 0
        import time

        start, end = self.rollback_from, self.frame
        self.rollback_from = None
        t = time.perf_counter()
        self.state = capture(self.snaps[start])  # the stored capture stays as it was, for another rollback
        for f in range(start, end):
            self._simulate(f)
        self.stats.rollbacks += 1
        self.stats.resimulated += end - start
        self.stats.longest = max(self.stats.longest, end - start)
        self.stats.resim_ms.append((time.perf_counter() - t) * 1e3)
        return end - start

    def advance(self) -> bool:
        """Roll back if a remote command changed the past, then simulate one frame if the window allows; whether a
        frame was simulated."""
        self.roll_back()
        if not self.can_advance():
            self._settle()
            return False
        if self.frame not in self.inputs[self.remote]:
            self.stats.predicted += 1
        self._simulate(self.frame)
        self.frame += 1
        self._settle()
        return True

    def _settle(self) -> None:
        """Checksums of the newly final frames, the match's end, and what no rollback can reach any more dropped."""
        final = self.final_frame()
        for f in range(self.settled + 1, final + 1):
            if self.over_frame is None and self.over_after.get(f):
                self.over_frame = f
            after = f + 1  # the state after frame f is the one before frame f + 1
            if after % CHECKSUM_EVERY == 0:
                self.sums[after] = checksum(save_state(self.snaps[after] if after < self.frame else self.state))
        self.settled = max(self.settled, final)
        for table in (self.snaps, self.used, self.over_after):
            for f in [f for f in table if f <= min(self.confirmed, self.settled) and f < self.frame - 1]:
                del table[f]

    def due_checksums(self) -> list[tuple[int, str]]:
        """The checksums of confirmed frames not handed out yet (to send to the peer)."""
        out = sorted((f, c) for f, c in self.sums.items() if f >= self.sent_sums)
        if out:
            self.sent_sums = out[-1][0] + 1
        return out

    # -- results
    def frames_played(self) -> int:
        """Frames of the finished match (the offline run's length)."""
        if self.over_frame is not None:
            return self.over_frame + 1
        return self.end_frame if self.end_frame is not None else self.final_frame() + 1

    def replay_commands(self) -> list[list[Command]]:
        """The commands the step acted on in every played frame (the AI's too), as ``fightdemo run`` records them for
        its replay."""
        return [self.acted[f] for f in range(self.frames_played())]

    def motion_sha256(self) -> str:
        """The motion hash ``fightdemo run`` prints for the same commands (every fighter's positions, frame by frame,
        fighter after fighter)."""
        n = self.frames_played()
        return hashlib.sha256(
            b"".join(np.stack([self.motion[f][k][1] for f in range(n)]).tobytes() for k in range(2))
        ).hexdigest()
