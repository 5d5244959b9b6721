"""Where the game's data lives: the networks (``models/``), the GLSL sources (``shaders/``) and the designer's files
(``assets/``: layer masks, input scripts, gamepad mappings).

In a clone (or an editable install) they are the repository's top-level folders; an installed wheel carries them as
package data in ``fightdemo/_data/`` (the build copies them there, see setup.py), found with ``importlib.resources``.
The user's own files override them, in this order:

1. the command line: ``--models FOLDER``, ``--layers FILE``, ``--script FILE``;
2. the user folder, ``$FIGHTDEMO_HOME``, else ``$XDG_CONFIG_HOME/fightdemo``, else ``~/.config/fightdemo``:
   ``models/`` (a whole set: generator.onnx, locomotion.onnx, clips.npz), ``layers.toml``, ``rules.toml``,
   ``scripts/NAME.toml``, ``gamecontrollerdb.txt``;
3. the shipped data.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

DATA_FOLDERS = ("models", "shaders", "assets")
REPO = Path(__file__).resolve().parents[1]  # the clone's root, where the folders are in a checkout
MODEL_FILES = ("generator.onnx", "locomotion.onnx", "clips.npz")


def packaged_root() -> Path | None:
    """The installed package's data folder (fightdemo/_data), or None in a clone."""
    packaged = resources.files("fightdemo") / "_data"
    return Path(str(packaged)) if packaged.is_dir() else None


def data_dir(name: str) -> Path:
    """The shipped folder ``name`` (models, shaders or assets): the wheel's package data, else the clone's folder."""
    if name not in DATA_FOLDERS:
        raise ValueError(f"unknown data folder {name!r} (one of {', '.join(DATA_FOLDERS)})")
    root = packaged_root()
    return root / name if root is not None else REPO / name


def user_home() -> Path:
    """The user folder whose files override the shipped ones (it need not exist)."""
    if os.environ.get("FIGHTDEMO_HOME"):
        return Path(os.environ["FIGHTDEMO_HOME"]).expanduser()
    config = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(config) / "fightdemo"


def models_dir(override: str | Path | None = None) -> Path:
    """The networks' folder: ``override``, else the user folder's ``models/`` when it holds a whole set, else the
    shipped one."""
    if override:
        return Path(override)
    mine = user_home() / "models"
    if all((mine / f).is_file() for f in MODEL_FILES):
        return mine
    return data_dir("models")


def layers_path(override: str | Path | None = None) -> Path:
    """The layer-mask config: ``override``, else the user folder's ``layers.toml``, else the shipped one."""
    if override:
        return Path(override)
    mine = user_home() / "layers.toml"
    return mine if mine.is_file() else data_dir("assets") / "layers.toml"


def rules_path(override: str | Path | None = None) -> Path:
    """The match rules: ``override``, else the user folder's ``rules.toml``, else the shipped one."""
    if override:
        return Path(override)
    mine = user_home() / "rules.toml"
    return mine if mine.is_file() else data_dir("assets") / "rules.toml"


def layers_save_path(path: str | Path) -> Path:
    """Where the designer panel saves an edit of the masks read from ``path``: that file, except the installed
    package's own copy, whose edits go to the user folder's layers.toml (read first from then on)."""
    path, root = Path(path), packaged_root()
    if root is not None and path.resolve().is_relative_to(root.resolve()):
        return user_home() / "layers.toml"
    return path


def scripts_dir() -> Path:
    """The shipped input scripts."""
    return data_dir("assets") / "scripts"


def script_path(name: str | Path) -> Path:
    """An input script: a file path as given, else a script by name (``showcase``) from the user folder's
    ``scripts/`` or the shipped ones; a name that is neither says which names there are."""
    path = Path(name)
    if path.is_file():
        return path
    if len(path.parts) == 1:  # a bare name: showcase or showcase.toml
        stem = path.stem if path.suffix == ".toml" else path.name
        for folder in (user_home() / "scripts", scripts_dir()):
            if (folder / f"{stem}.toml").is_file():
                return folder / f"{stem}.toml"
    names = sorted({p.stem for d in (user_home() / "scripts", scripts_dir()) if d.is_dir() for p in d.glob("*.toml")})
    raise FileNotFoundError(
        f"{name}: no such input script file, and no script of that name (named: {', '.join(names)})"
    )


def character_path(name: str | Path) -> Path:
    """A glTF character: a file path as given, else ``NAME.glb`` / ``NAME.gltf`` from the user folder's
    ``characters/`` or the shipped ``assets/characters/``."""
    path = Path(name)
    if path.is_file():
        return path
    folders = (user_home() / "characters", data_dir("assets") / "characters")
    if len(path.parts) == 1:
        for folder in folders:
            for suffix in (".glb", ".gltf"):
                if (folder / f"{path.name}{suffix}").is_file():
                    return folder / f"{path.name}{suffix}"
    names = sorted({p.stem for d in folders if d.is_dir() for p in d.iterdir() if p.suffix in (".glb", ".gltf")})
    raise FileNotFoundError(
        f"{name}: no such character file, and no character of that name (named: {', '.join(names) or 'none'})"
    )


def bone_map_beside(character: Path) -> Path | None:
    """The bone map that sits next to a character file under the same name (.toml, else .json), if any."""
    for suffix in (".toml", ".json"):
        if character.with_suffix(suffix).is_file():
            return character.with_suffix(suffix)
    return None


def shader_dir() -> Path:
    """The GLSL sources."""
    return data_dir("shaders")


def gamepad_mappings() -> Path:
    """The SDL gamepad mappings: the user folder's ``gamecontrollerdb.txt``, else the shipped one."""
    mine = user_home() / "gamecontrollerdb.txt"
    return mine if mine.is_file() else data_dir("assets") / "gamepads" / "gamecontrollerdb.txt"
