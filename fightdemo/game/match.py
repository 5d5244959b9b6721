"""The match around the fight: health, rounds, the round timer, KO, hit-stop, combos and hit sparks.

:func:`match_step` wraps :func:`fightdemo.game.sim.step` for two fighters and reads its hit and block events; it never
reaches into the step. Phases of a round: ``intro`` ("Round N", "Fight": both fighters idle), ``fight`` (the players'
commands, the timer runs), then ``ko`` (a fighter's health reached zero: it falls and stays down) or ``timeout`` (more
health wins the round, equal health is a draw round), then the next round from the start marks or ``over``.

Game feel stays deterministic: hit-stop holds both fighters' whole state for a few frames (the step is not called), and
the KO slow-down is only a presentation time scale (:func:`time_scale`) that the window and the recorder apply to the
display; the simulated frames are the same with or without it. The button presses of a hit-stop frame are kept in the
match (the input buffer: :func:`buffer_presses`) and land on the first frame the step runs again, so a tap during
hit-stop is not lost; the buffer is plain data in :class:`MatchState`, so a match stays a function of its inputs.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import dataclass, replace

import numpy as np

from fightdemo.evolve import evolve
from fightdemo.game import combat, reactions
from fightdemo.game.ai import AIState
from fightdemo.game.fighter import Fighter, start_fighters
from fightdemo.game.models import Models
from fightdemo.game.rules import Rules
from fightdemo.game.sim import StepInfo, step
from fightdemo.input.command import Command
from fightdemo.layout import FPS

PHASES = ("intro", "fight", "ko", "timeout", "over")
IDLE = (Command.idle(), Command.idle())
# the inputs the step acts on at their press edge: what the input buffer keeps during hit-stop
BUFFERED = ("punch", "kick", "signature", "avoid", "advanced_l", "advanced_r")
Presses = tuple[tuple[str, int], ...]  # one fighter's buffered presses: (button, match frame of the press)


def frames(seconds: float) -> int:
    return int(round(seconds * FPS))


@dataclass(frozen=True)
class Spark:
    """A hit spark at the contact position (world), ``age`` frames old."""

    position: tuple[float, float, float]
    age: int
    blocked: bool


@dataclass(frozen=True)
class RoundResult:
    winner: int  # 1, 2, or 0 for a draw round
    how: str  # "KO", "double KO", "time"
    health: tuple[float, float]


@dataclass(frozen=True)
class MatchState:
    round: int
    phase: str
    phase_frame: int  # frames since the phase began
    timer: int  # frames left on the round timer
    health: tuple[float, float]
    results: tuple[RoundResult, ...] = ()  # the finished rounds
    hitstop: int = 0  # frames both fighters are still held
    combo: tuple[int, int] = (0, 0)  # each fighter's current run of unanswered hits
    last_hit: tuple[int, int] = (-(10**6), -(10**6))  # match frame of each fighter's last clean hit
    sparks: tuple[Spark, ...] = ()
    frame: int = 0  # frames since the match began
    round_result: RoundResult | None = None  # of the round that just ended (ko / timeout phases)
    winner: int | None = None  # once over: 1, 2, or 0 for a draw match
    buttons: tuple[tuple[str, ...], tuple[str, ...]] = ((), ())  # each fighter's BUFFERED buttons down last frame
    buffered: tuple[Presses, Presses] = ((), ())  # each fighter's presses during hit-stop, not yet stepped

    @property
    def wins(self) -> tuple[int, int]:
        return (sum(r.winner == 1 for r in self.results), sum(r.winner == 2 for r in self.results))

    @property
    def over(self) -> bool:
        return self.phase == "over"

    @property
    def timer_seconds(self) -> int:
        return math.ceil(self.timer / FPS)


def new_match(rules: Rules) -> MatchState:
    return MatchState(
        round=1,
        phase="intro" if frames(rules.intro_seconds) > 0 else "fight",
        phase_frame=0,
        timer=frames(rules.round_seconds),
        health=(rules.health, rules.health),
    )


def knock_out(f: Fighter, models: Models, velocity: np.ndarray, region: str) -> Fighter:
    """The fall reaction for the hit that took the last health, held down (no get-up) until the round ends."""
    if models.reactions is None:
        return replace(f, knocked_out=True)
    imp = combat.impact_local(f, velocity)
    fall = reactions.choose_reaction(models.reactions, region, imp, knockout=True)
    return replace(
        f, reaction=fall, pending=None, impact=imp, since_hit=0, avoid=None, knocked_out=True, attacks={}, engaged={}
    )


def held_info(fighters: list[Fighter]) -> StepInfo:
    """The StepInfo of a hit-stop frame: nothing ran, the behaviours are as they were."""
    return StepInfo({}, [dict(f.blend.weights) for f in fighters], None)


def _score(state: MatchState, events: list[dict], rules: Rules) -> tuple[MatchState, dict[int, dict]]:
    """Health, combos, sparks and hit-stop from this step's hit and block events; returns the last blow per defender."""
    health, combo, last = list(state.health), list(state.combo), list(state.last_hit)
    sparks, hitstop, blows = list(state.sparks), 0, {}
    window = frames(rules.combo_window_seconds)
    for e in events:
        if e["type"] not in ("hit", "block"):
            continue
        a, d, blocked = e["attacker"] - 1, e["defender"] - 1, e["type"] == "block"
        dmg = rules.damage(e["region"], e["speed"], blocked)
        e["damage"] = round(dmg, 3)
        health[d] = max(health[d] - dmg, 0.0)
        sparks.append(Spark(tuple(e["position"]), 0, blocked))
        blows[d] = e
        if not blocked:
            unanswered = last[d] < last[a] and state.frame - last[a] <= window
            combo[a] = combo[a] + 1 if unanswered else 1
            combo[d] = 0
            last[a] = state.frame
            hitstop = rules.hitstop_frames
    state = replace(
        state, health=(health[0], health[1]), combo=(combo[0], combo[1]), last_hit=(last[0], last[1]), hitstop=hitstop
    )
    return replace(state, sparks=tuple(sparks)), blows


def _end_round(state: MatchState, rules: Rules, fighters: list[Fighter], models: Models, seed: int):
    """After the end-of-round pause: the match is over, or the next round starts from the start marks."""
    results = state.results + (state.round_result,)
    wins = (sum(r.winner == 1 for r in results), sum(r.winner == 2 for r in results))
    if max(wins) >= rules.wins_needed or len(results) >= rules.rounds:
        winner = 1 if wins[0] > wins[1] else 2 if wins[1] > wins[0] else 0
        return replace(state, results=results, phase="over", phase_frame=0, winner=winner), fighters
    nxt = replace(new_match(rules), round=state.round + 1, results=results, frame=state.frame, sparks=state.sparks)
    return nxt, restart_fighters(fighters, models, seed)


def restart_fighters(fighters: list[Fighter], models: Models, seed: int = 0) -> list[Fighter]:
    """The fighters back on their start marks as at the match's start, keeping each one's AI difficulty."""
    fresh = start_fighters(models, 2, seed)
    return [replace(f, ai=AIState(level=old.ai.level)) for f, old in zip(fresh, fighters, strict=True)]


def down_buttons(c: Command) -> tuple[str, ...]:
    """The :data:`BUFFERED` buttons down in ``c``; none for a vanished pad or an AI fighter (their buttons press
    nothing)."""
    if not c.connected or c.ai:
        return ()
    return tuple(b for b in BUFFERED if getattr(c, b))


def buffer_presses(
    buffered: Presses, before: Collection[str], now: Collection[str], frame: int, window: int
) -> Presses:
    """One fighter's buffer after hit-stop frame ``frame``: the buttons down ``now`` but not ``before`` added (a
    button pressed again keeps its newest press), presses more than ``window`` frames old dropped (0: no buffer)."""
    if window <= 0:
        return ()
    new = [b for b in now if b not in before]
    kept = tuple((b, f) for b, f in buffered if b not in new and frame - f <= window)
    return kept + tuple((b, frame) for b in new)


def with_presses(c: Command, presses: Collection[str]) -> Command:
    """``c`` with the ``presses`` held, so that the step sees them go down."""
    return replace(c, **dict.fromkeys(presses, True)) if presses else c


def _release(f: Fighter, presses: Collection[str]) -> Fighter:
    """``f`` as if the ``presses`` were up at its last step: each buffered press is an edge even when the button was
    held then (released and pressed again during hit-stop)."""
    if not any(getattr(f.command, b) for b in presses):
        return f
    return evolve(f, command=replace(f.command, **dict.fromkeys(presses, False)))


def _apply_buffer(
    state: MatchState, fighters: list[Fighter], commands: list[Command], window: int
) -> tuple[list[Fighter], list[Command]]:
    """The fighters and commands of the first frame the step runs after hit-stop, with the buffered presses at most
    ``window`` frames old merged in."""
    fighters, commands = list(fighters), list(commands)
    for k, presses in enumerate(state.buffered):
        due = [b for b, f in presses if state.frame - f <= window]
        if due:
            fighters[k], commands[k] = _release(fighters[k], due), with_presses(commands[k], due)
    return fighters, commands


def match_step(
    state: MatchState,
    fighters: list[Fighter],
    commands: list[Command],
    models: Models,
    rules: Rules,
    seed: int = 0,
    targeting: bool = True,
) -> tuple[MatchState, list[Fighter], StepInfo, bool]:
    """One 30 Hz frame of the match: the step (or a held hit-stop frame), scoring, KO, timer and round changes.

    Returns the match, the fighters, the step's info (its hit and block events carry ``damage``) and whether the step
    ran (False on a hit-stop frame: both fighters held). Outside the ``fight`` phase both fighters get idle commands.
    The presses of a hit-stop frame (press edges against the frame before) are buffered in the match and merged into
    the commands of the first frame the step runs again, if at most ``rules.input_buffer_frames`` old.
    """
    sparks = tuple(replace(s, age=s.age + 1) for s in state.sparks if s.age + 1 < rules.spark_frames)
    state = replace(state, sparks=sparks)
    if state.hitstop > 0:
        now = (down_buttons(commands[0]), down_buttons(commands[1]))
        buffered = tuple(
            buffer_presses(q, b, n, state.frame, rules.input_buffer_frames)
            for q, b, n in zip(state.buffered, state.buttons, now, strict=True)
        )
        state = replace(state, hitstop=state.hitstop - 1, frame=state.frame + 1, buttons=now, buffered=buffered)
        return state, fighters, held_info(fighters), False
    fighting = state.phase == "fight"
    if fighting and any(state.buffered):
        fighters, commands = _apply_buffer(state, fighters, commands, rules.input_buffer_frames)
    acted = list(commands) if fighting else list(IDLE)
    fighters, info = step(fighters, acted, models, targeting=targeting)
    state = replace(state, buttons=(down_buttons(acted[0]), down_buttons(acted[1])), buffered=((), ()))
    if fighting:
        state, blows = _score(state, info.events, rules)
        if min(state.health) <= 0.0:
            down = [k for k in (0, 1) if state.health[k] <= 0.0]
            for d in down:
                b = blows.get(d)
                vel = np.array(b["velocity"]) if b else np.zeros(3)
                fighters[d] = knock_out(fighters[d], models, vel, b["region"] if b else "torso")
            winner = 0 if len(down) == 2 else 2 - down[0]
            result = RoundResult(winner, "double KO" if winner == 0 else "KO", state.health)
            info.events.append(
                {"type": "ko", "round": state.round, "winner": winner, "knocked_out": [d + 1 for d in down]}
            )
            state = replace(state, phase="ko", phase_frame=0, round_result=result)
        else:
            timer = state.timer - 1
            state = replace(state, timer=timer, phase_frame=state.phase_frame + 1)
            if timer <= 0:
                h = state.health
                winner = 1 if h[0] > h[1] else 2 if h[1] > h[0] else 0
                result = RoundResult(winner, "time", h)
                info.events.append({"type": "timeout", "round": state.round, "winner": winner})
                state = replace(state, phase="timeout", phase_frame=0, round_result=result)
    else:
        state = replace(state, phase_frame=state.phase_frame + 1)
        if state.phase == "intro" and state.phase_frame >= frames(rules.intro_seconds):
            state = replace(state, phase="fight", phase_frame=0)
        elif state.phase in ("ko", "timeout") and state.phase_frame >= frames(rules.end_seconds):
            state, fighters = _end_round(state, rules, fighters, models, seed)
            info.events.append({"type": "round_over" if not state.over else "match_over", "round": state.round})
    return replace(state, frame=state.frame + 1), fighters, info, True


def time_scale(state: MatchState, rules: Rules) -> float:
    """Display speed: the KO slow-down just after a KO, else 1 (presentation only; the simulation is unchanged)."""
    if state.phase == "ko" and state.phase_frame < frames(rules.ko_slowmo_seconds):
        return rules.ko_slowmo
    return 1.0


def player_name(k: int, ai: bool = False) -> str:
    return f"CPU {k}" if ai else f"PLAYER {k}"


def banner(state: MatchState, rules: Rules, names: tuple[str, str] = ("PLAYER 1", "PLAYER 2")) -> str:
    """The big centred text of this frame: ROUND n / FIGHT, K.O. / TIME, who won the round, who won the match."""
    if state.phase == "intro":
        if state.phase_frame < frames(rules.intro_seconds) * 0.6:
            return "FINAL ROUND" if state.round == rules.rounds and state.round > 1 else f"ROUND {state.round}"
        return "FIGHT"
    if state.phase == "fight":
        return ""
    if state.phase in ("ko", "timeout"):
        r = state.round_result
        if state.phase_frame < frames(rules.end_seconds) * 0.5:
            return ("DOUBLE K.O." if r.how == "double KO" else "K.O.") if state.phase == "ko" else "TIME"
        return "DRAW" if r.winner == 0 else f"{names[r.winner - 1]} WINS THE ROUND"
    return "DRAW GAME" if state.winner == 0 else f"{names[state.winner - 1]} WINS"


def result_line(state: MatchState) -> str:
    """One line for the terminal: who won, the round score and how each round ended."""
    w = state.wins
    rounds = ", ".join(
        f"round {i + 1}: " + ("draw" if r.winner == 0 else f"player {r.winner}") + f" ({r.how})"
        for i, r in enumerate(state.results + ((state.round_result,) if state.phase in ("ko", "timeout") else ()))
    )
    if not state.over:
        head = f"match unfinished in round {state.round} ({state.phase}, {state.timer_seconds} s left)"
    elif state.winner == 0:
        head = "draw match"
    else:
        head = f"player {state.winner} wins"
    health = "/".join(str(math.ceil(h)) for h in state.health)  # a sliver of health never reads 0
    return f"{head} {w[0]}-{w[1]}; health {health}" + (f"; {rounds}" if rounds else "")


def match_summary(state: MatchState) -> dict:
    """The match part of a run's summary (and of every JSON line: :func:`match_row`)."""
    return {
        **match_row(state),
        "winner": state.winner,
        "wins": list(state.wins),
        "rounds": [
            {"winner": r.winner, "how": r.how, "health": [round(h, 2) for h in r.health]} for r in state.results
        ],
        "result": result_line(state),
    }


def match_row(state: MatchState) -> dict:
    return {
        "round": state.round,
        "phase": state.phase,
        "timer_s": state.timer_seconds,
        "health": [round(h, 2) for h in state.health],
        "combo": list(state.combo),
        "hitstop": state.hitstop,
    }
