"""Per-frame joint positions of the showcase, recorded on one version of the code and compared on another.

Compiled arithmetic may change the last bits of the motion; the step counts as unchanged where every joint of every
fighter stays within 1e-6 m of the recording over the whole showcase. It imports only what every version of the
step has, so the same file records on an older checkout::

    PYTHONPATH=/tmp/base-speed python fightdemo/evals/motion_diff.py record /tmp/showcase_base.npy
    python fightdemo/evals/motion_diff.py compare /tmp/showcase_base.npy
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

TOLERANCE_M = 1e-6


def showcase_positions(frames: int | None = None) -> np.ndarray:
    """World joint positions (frames, fighters, 21, 3) of the showcase script on the shipped models."""
    from fightdemo.game.fighter import start_fighters
    from fightdemo.game.models import load_models
    from fightdemo.game.sim import step
    from fightdemo.input.script import SCRIPTS_DIR, ScriptInput

    script = ScriptInput(SCRIPTS_DIR / "showcase.toml")
    models = load_models(None)
    n = 2 if 2 in script.fighters() else 1
    fs = start_fighters(models, n, 0)
    out = []
    for frame in range(frames or script.frames):
        fs, _ = step(fs, [script.command(k + 1, frame) for k in range(n)], models)
        out.append([f.character.positions.copy() for f in fs])
    return np.array(out)


def largest_difference(a: np.ndarray, b: np.ndarray) -> tuple[float, int]:
    """The largest joint distance (m) between two recordings and the first frame where it occurs."""
    if a.shape != b.shape:
        raise ValueError(f"recordings differ in shape: {a.shape} and {b.shape}")
    d = np.linalg.norm(a - b, axis=-1).reshape(len(a), -1).max(axis=1)
    return float(d.max()), int(d.argmax())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("action", choices=["record", "compare"])
    parser.add_argument("path", help="recording (.npy) to write or to compare against")
    args = parser.parse_args(argv)
    pos = showcase_positions()
    if args.action == "record":
        np.save(args.path, pos)
        print(f"wrote {args.path}: {pos.shape[0]} frames, {pos.shape[1]} fighters")
        return 0
    if not Path(args.path).is_file():
        print(f"{args.path}: no such recording (record one first)", file=sys.stderr)
        return 2
    worst, frame = largest_difference(np.load(args.path), pos)
    ok = worst <= TOLERANCE_M
    print(
        f"showcase, {pos.shape[0]} frames: largest joint difference {worst:.3g} m (frame {frame}); "
        f"{'within' if ok else 'OVER'} {TOLERANCE_M:g} m"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
