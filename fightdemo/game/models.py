"""Everything the runtime loads from ``models/``: networks (onnxruntime), the reference clip database, layer masks."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from fightdemo import resources
from fightdemo.control.attacks import Strike, find_strikes
from fightdemo.control.clipdb import ClipDB, load_clipdb, precompute
from fightdemo.game.avoidance import avoidance_db
from fightdemo.game.matching import FrameDB
from fightdemo.game.reactions import ReactionDB, reaction_db
from fightdemo.game.targeting import strikes_at_an_opponent
from fightdemo.layering import LayerConfig, load_config
from fightdemo.nets.runtime import ModelRuntime, load_model

FILES = {"generator": "generator.onnx", "locomotion": "locomotion.onnx", "clips": "clips.npz"}


@dataclass
class Models:
    generator: ModelRuntime
    locomotion: ModelRuntime
    clips: ClipDB
    strikes: list[Strike]
    layers: LayerConfig
    avoidance: FrameDB | None = None  # motion-matching candidates for avoiding strikes (dodge, block, parry clips)
    reactions: ReactionDB | None = None  # hit reactions (stumbles, falls, get-ups)


def load_models(folder: str | Path | None = None, layers: str | Path | None = None, threads: int = 2) -> Models:
    """Load the shipped set (or ``folder``, or the user folder's models/, see :mod:`fightdemo.resources`); errors name
    the file and the reason.

    ``threads``: onnxruntime intra-op threads of the generator (the small locomotion network runs on one). Two
    measured faster on this 2-core machine when it is otherwise idle (int8 generator, batch 1: 0.58 against
    1.05 ms, the one-fighter step 3.4 against 3.9 ms in the same run).
    """
    folder = resources.models_dir(folder)
    missing = [n for n in FILES.values() if not (folder / n).is_file()]
    if missing:
        raise FileNotFoundError(
            f"{folder}: missing {', '.join(missing)} (train and export them, see README 'Training')"
        )
    clips = precompute(
        load_clipdb(folder / FILES["clips"])
    )  # every clip's series up front: memory stays flat while playing
    return Models(
        generator=load_model(folder / FILES["generator"], "generator", threads=threads),
        locomotion=load_model(folder / FILES["locomotion"], "locomotion", threads=1),
        clips=clips,
        strikes=strikes_at_an_opponent(clips, find_strikes(clips)),
        layers=load_config(layers),
        avoidance=avoidance_db(clips),
        reactions=reaction_db(clips),
    )
