"""Tests read the shipped data only: a developer's own ~/.config/fightdemo (models, layer masks, scripts) must not
change what they see, so the user folder points at a folder that does not exist (subprocesses inherit it)."""

import os
import tempfile
from pathlib import Path

os.environ["FIGHTDEMO_HOME"] = str(Path(tempfile.gettempdir()) / "fightdemo-tests-no-user-folder")
