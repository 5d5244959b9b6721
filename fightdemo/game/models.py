"""Everything the runtime loads from ``models/``: networks (onnxruntime), the reference clip database, layer masks."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from fightdemo.control.attacks import Strike, find_strikes
from fightdemo.control.clipdb import ClipDB, load_clipdb, precompute
from fightdemo.game.avoidance import avoidance_db
from fightdemo.game.matching import FrameDB
from fightdemo.game.reactions import ReactionDB, reaction_db
from fightdemo.game.targeting import strikes_at_an_opponent
from fightdemo.layering import LayerConfig, load_config
from fightdemo.nets.runtime import ModelRuntime, load_model

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT / "models"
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


def load_models(folder: str | Path | None = None, layers: str | Path | None = None, threads: int = 1) -> Models:
    """Load the shipped set (or another folder with the same file names); errors name the file and the reason.

    ``threads``: onnxruntime intra-op threads of the generator (the small locomotion network runs on one). One: a
    second thread only helps while a core sits idle for it. On this shared 2-core machine (load 11-16, other
    sessions' tests) the generator's stage inside the step took 1.1-1.4 ms on one thread in every block timed,
    against 1.2-14 ms on two (waiting for the second thread to be scheduled), the calls alone about the same; an idle
    machine measured 0.58 against 1.05 ms at batch 1 for two threads (an earlier round), which the step's 33 ms frame
    does not need.
    """
    folder = Path(folder) if folder else MODELS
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
        layers=load_config(layers) if layers else load_config(),
        avoidance=avoidance_db(clips),
        reactions=reaction_db(clips),
    )
