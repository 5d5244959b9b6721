"""Tests read the shipped data only: a developer's own ~/.config/fightdemo (models, layer masks, scripts) must not
change what they see, so the user folder points at a folder that does not exist (subprocesses inherit it).

And the fuzz tests' hypothesis profile: ``deep`` when FIGHTDEMO_FUZZ=deep or when ``-m`` selects the fuzz tests
(``pytest -m fuzz``), else ``ci``.
"""

import os
import tempfile
from pathlib import Path

from hypothesis import settings

import tests.fuzzing  # noqa: F401  (registers the profiles)

os.environ["FIGHTDEMO_HOME"] = str(Path(tempfile.gettempdir()) / "fightdemo-tests-no-user-folder")


def pytest_configure(config) -> None:
    deep = os.environ.get("FIGHTDEMO_FUZZ") == "deep" or "fuzz" in (config.getoption("markexpr", "") or "")
    settings.load_profile("deep" if deep else "ci")
