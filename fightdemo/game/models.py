"""Everything the runtime loads from ``models/``: networks (onnxruntime), the reference clip database, layer masks."""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

from fightdemo import resources
from fightdemo.control.attacks import Strike, find_strikes
from fightdemo.control.clipdb import ClipDB, load_clipdb, precompute
from fightdemo.control.moves import DEFAULT_PATH as MOVES_PATH
from fightdemo.control.moves import MovesError, load_moves
from fightdemo.game.avoidance import avoidance_db
from fightdemo.game.escapes import Escape, EscapeError, escape_plays
from fightdemo.game.matching import FrameDB, Play
from fightdemo.game.reactions import ReactionDB, reaction_db
from fightdemo.game.targeting import strikes_at_an_opponent
from fightdemo.layering import LayerConfig, load_config
from fightdemo.nets.runtime import ModelError, ModelRuntime, load_model, sidecar_path

FILES = {"generator": "generator.onnx", "locomotion": "locomotion.onnx", "clips": "clips.npz"}
OPTIONAL = {"avoid": ("avoidance", "avoidance.onnx"), "targeting": ("targeting", "targeting.onnx")}  # learned modules


@dataclass
class Models:
    generator: ModelRuntime
    locomotion: ModelRuntime
    clips: ClipDB
    strikes: list[Strike]
    layers: LayerConfig
    avoidance: FrameDB | None = None  # motion-matching candidates for avoiding strikes (dodge, block, parry clips)
    reactions: ReactionDB | None = None  # hit reactions (stumbles, falls, get-ups)
    moves_error: str | None = None  # why the designer's moves file was not taken (the game plays without it)
    buttons: dict[str, frozenset[str]] = field(default_factory=dict)  # button -> kinds of the moves it launches
    avoidance_net: ModelRuntime | None = None  # learned avoidance (layers.toml: avoid.module = "learned")
    targeting_net: ModelRuntime | None = None  # learned targeting (targeting.module = "learned")
    escapes: list[Play] | None = None  # the avoidance network's slots as plays of ``clips`` (its sidecar's escapes)

    def __post_init__(self) -> None:
        if not self.buttons:
            self.buttons = button_kinds(self.strikes)


def button_kinds(strikes: list[Strike]) -> dict[str, frozenset[str]]:
    """Each button that launches a move, with the kinds (punch, kick, signature) of its moves."""
    out: dict[str, set[str]] = {}
    for s in strikes:
        out.setdefault(s.trigger, set()).add(s.kind)
    return {k: frozenset(v) for k, v in out.items()}


def move_set(clips: ClipDB, moves: str | Path | None) -> tuple[ClipDB, list[Strike], str | None]:
    """The clip database, the strikes the game plays (cut from the clips, those that go at someone in front, then the
    designer's moves from ``moves``) and why the moves file was not taken, if it was not (the strikes cut from the
    clips are kept then)."""
    strikes = strikes_at_an_opponent(clips, find_strikes(clips))
    if moves is None or not Path(moves).is_file():
        return clips, strikes, None if moves is None or moves == MOVES_PATH else f"{moves}: no such file"
    try:
        extended, extra = load_moves(moves, clips)
    except MovesError as e:
        return clips, strikes, str(e)
    return extended, strikes + extra, None


def load_models(
    folder: str | Path | None = None,
    layers: str | Path | None = None,
    threads: int | str = "auto",
    moves: str | Path | None = MOVES_PATH,
    warm: bool = True,
) -> Models:
    """Load the shipped set (or ``folder``, or the user folder's models/, see :mod:`fightdemo.resources`); errors name
    the file and the reason.

    ``threads``: onnxruntime intra-op threads of the generator and the locomotion network. ``"auto"`` (the default)
    keeps a one- and a two-thread session of each and runs, per batch size, the one measured faster in the last
    calls (:class:`fightdemo.nets.runtime.ModelRuntime`): a second thread helps only while a core sits idle for it.
    On a quiet 2-vCPU host two threads made the 2-fighter step 1.64 ms against 1.83 (the generator's stage 0.50 against
    0.69); on the same machine shared with other sessions' tests (load 11-16) two threads once took 1.2-14 ms against
    1.1-1.4, which is why the choice is measured, and measured again, rather than fixed. Both give the same bits.
    An integer fixes the generator's count (the locomotion network then runs on one).
    ``moves``: the designer's moves file
    (default ``assets/moves.toml``; None: only the strikes cut from the clips); a broken one is reported on stderr
    and left out. ``warm``: on a machine's first start, compile the step's kernels first, in parallel and with a
    line saying so (:func:`fightdemo.warmup.precompile`), rather than silently at the first step.
    """
    if warm:
        from fightdemo.warmup import precompile

        precompile()
    folder = resources.models_dir(folder)
    missing = [n for n in FILES.values() if not (folder / n).is_file()]
    if missing:
        raise FileNotFoundError(
            f"{folder}: missing {', '.join(missing)} (train and export them, see README 'Training')"
        )
    clips, strikes, error = move_set(load_clipdb(folder / FILES["clips"]), moves)
    if error:
        print(f"fightdemo: {error}; playing the moves cut from the clips only", file=sys.stderr)
    clips = precompute(clips)  # every clip's series up front: memory stays flat while playing
    config = load_config(layers)
    nets = {}
    for behaviour, (network, name) in OPTIONAL.items():
        if (folder / name).is_file():
            nets[behaviour] = load_model(folder / name, network, threads=1)
        elif config.module(behaviour) == "learned":
            print(f"fightdemo: {folder / name} missing; {behaviour} plays its stand-in", file=sys.stderr)
    return Models(
        generator=load_model(folder / FILES["generator"], "generator", threads=threads),
        locomotion=load_model(folder / FILES["locomotion"], "locomotion", threads="auto" if threads == "auto" else 1),
        clips=clips,
        strikes=strikes,
        moves_error=error,
        layers=config,
        avoidance=avoidance_db(clips),
        reactions=reaction_db(clips),
        avoidance_net=nets.get("avoid"),
        targeting_net=nets.get("targeting"),
        escapes=sidecar_escapes(nets["avoid"], clips) if "avoid" in nets else None,
    )


def sidecar_escapes(net: ModelRuntime, clips: ClipDB) -> list[Play]:
    """The escapes the avoidance network scores, from its sidecar, as plays of ``clips``; a :class:`ModelError` when
    the sidecar lists none (a network from before the searched escapes) or the clips lack one."""
    where = sidecar_path(net.path)
    try:
        listed = net.meta["training"]["data_summary"]["escape_search"]["escapes"]
        escapes = [Escape.from_json(v) for v in listed]
    except (KeyError, TypeError, ValueError, IndexError):
        raise ModelError(net.path, "its sidecar lists no escapes (re-train it on `fightdemo data escapes`)") from None
    try:
        return escape_plays(clips, escapes, str(where))
    except EscapeError as e:
        raise ModelError(net.path, str(e)) from None
