"""Where the data is found: the clone's folders (or the wheel's package data), overridden by the user folder and the
command line; the wheel carries models/, shaders/ and assets/."""

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fightdemo import resources

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def home(tmp_path, monkeypatch):
    monkeypatch.setenv("FIGHTDEMO_HOME", str(tmp_path / "home"))
    return tmp_path / "home"


def test_a_clone_reads_its_top_level_folders(home):
    for name in resources.DATA_FOLDERS:
        assert resources.data_dir(name) == ROOT / name
    assert resources.models_dir() == ROOT / "models"
    assert resources.layers_path() == ROOT / "assets" / "layers.toml"
    assert (resources.shader_dir() / "skinned.vert").is_file()
    assert resources.gamepad_mappings() == ROOT / "assets" / "gamepads" / "gamecontrollerdb.txt"
    with pytest.raises(ValueError, match="unknown data folder"):
        resources.data_dir("data")


def test_the_user_folder_overrides_and_the_command_line_overrides_it(home, tmp_path):
    (home / "models").mkdir(parents=True)
    (home / "models" / "generator.onnx").write_bytes(b"")
    assert resources.models_dir() == ROOT / "models"  # half a set is not a set
    for f in resources.MODEL_FILES:
        (home / "models" / f).write_bytes(b"")
    assert resources.models_dir() == home / "models"
    assert resources.models_dir(tmp_path / "mine") == tmp_path / "mine"
    (home / "layers.toml").write_text("")
    assert resources.layers_path() == home / "layers.toml"
    assert resources.layers_path("x.toml") == Path("x.toml")
    (home / "gamecontrollerdb.txt").write_text("")
    assert resources.gamepad_mappings() == home / "gamecontrollerdb.txt"


def test_scripts_by_name(home, tmp_path):
    assert resources.script_path("showcase") == ROOT / "assets" / "scripts" / "showcase.toml"
    assert resources.script_path("walk_punch.toml") == ROOT / "assets" / "scripts" / "walk_punch.toml"
    (home / "scripts").mkdir(parents=True)
    (home / "scripts" / "showcase.toml").write_text("")
    (home / "scripts" / "mine.toml").write_text("")
    assert resources.script_path("showcase") == home / "scripts" / "showcase.toml"
    given = tmp_path / "given.toml"
    given.write_text("")
    assert resources.script_path(given) == given
    with pytest.raises(FileNotFoundError, match=r"named: cpu_match, mine, showcase, walk_punch"):
        resources.script_path("nosuch")
    with pytest.raises(FileNotFoundError, match="no such input script"):
        resources.script_path("some/dir/showcase")  # a path is a path, not a name


def test_xdg_config_home(monkeypatch, tmp_path):
    monkeypatch.delenv("FIGHTDEMO_HOME")
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path))
    assert resources.user_home() == tmp_path / "fightdemo"
    monkeypatch.delenv("XDG_CONFIG_HOME")
    assert resources.user_home() == Path.home() / ".config" / "fightdemo"


def test_no_module_builds_a_data_path_of_its_own():
    """Every data folder goes through fightdemo.resources (the wheel has no top-level folders to climb to)."""
    bad = [
        str(p.relative_to(ROOT))
        for p in (ROOT / "fightdemo").rglob("*.py")
        if p.name != "resources.py" and ("parents[1]" in p.read_text() or "parents[2]" in p.read_text())
    ]
    assert not bad, bad


def test_the_wheel_carries_the_data(tmp_path):
    """Build the wheel from a copy of the tree (no install) and check the package data is in it."""
    pytest.importorskip("setuptools", reason="building without isolation needs setuptools (.ci/run builds it too)")
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md"):
        shutil.copy(ROOT / name, src / name)
    for name in ("fightdemo", *resources.DATA_FOLDERS):
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    cmd = [sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "--no-build-isolation", "-q", "-w"]
    r = subprocess.run([*cmd, str(tmp_path / "dist")], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    (wheel,) = (tmp_path / "dist").glob("fightdemo-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = {
        f"fightdemo/_data/{p.relative_to(ROOT).as_posix()}"
        for name in resources.DATA_FOLDERS
        for p in (ROOT / name).rglob("*")
        if p.is_file() and "__pycache__" not in p.parts
    }
    assert shipped <= names, sorted(shipped - names)
    assert {"fightdemo/resources.py", "fightdemo/mocap/skeletons/bandai.toml"} <= names
    assert not any(n.startswith(("models/", "assets/", "shaders/", "tests/")) for n in names)
    assert 5e6 < wheel.stat().st_size < 30e6  # the networks are ~17 MB unpacked


def test_an_installed_game_saves_layer_edits_to_the_user_folder(home, tmp_path, monkeypatch):
    from fightdemo.app.panel_state import PanelState
    from fightdemo.layering import load_config

    shipped = tmp_path / "site" / "fightdemo" / "_data"
    shutil.copytree(ROOT / "assets", shipped / "assets")
    monkeypatch.setattr(resources, "packaged_root", lambda: shipped)
    assert resources.layers_path() == shipped / "assets" / "layers.toml"
    state = PanelState.from_config(load_config())
    state.set_gain("kick", "leg_r", 0.5)
    assert state.save() == home / "layers.toml"
    assert (shipped / "assets" / "layers.toml").read_text() == (ROOT / "assets" / "layers.toml").read_text()
    assert resources.layers_path() == home / "layers.toml"  # read first from now on
    assert PanelState.from_config(load_config()).gain("kick", "leg_r") == 0.5
    assert (home / "layers.toml").read_text().count("#") == (ROOT / "assets" / "layers.toml").read_text().count("#")
    assert resources.layers_save_path(tmp_path / "mine.toml") == tmp_path / "mine.toml"  # anyone else's file: itself


def test_characters_by_name_with_their_bone_map_beside(home, tmp_path):
    from tests.gltf_synth import write_glb

    (home / "characters").mkdir(parents=True)
    bones, _ = write_glb(home / "characters" / "rig.glb", root="z_up_cm")
    (home / "characters" / "rig.toml").write_text("[joints]\n" + "".join(f'{c} = "{b}"\n' for c, b in bones.items()))
    assert resources.character_path("rig") == home / "characters" / "rig.glb"
    assert resources.bone_map_beside(home / "characters" / "rig.glb") == home / "characters" / "rig.toml"
    with pytest.raises(FileNotFoundError, match=r"named: rig\)"):
        resources.character_path("nobody")
    from argparse import Namespace

    from fightdemo.app.cli import character_from_args

    char = character_from_args(Namespace(character="rig", bone_map=None))
    assert char.scale == pytest.approx(1.0, rel=1e-5)
    (home / "characters" / "rig.toml").unlink()
    with pytest.raises(ValueError, match="needs --bone-map"):
        character_from_args(Namespace(character="rig", bone_map=None))
