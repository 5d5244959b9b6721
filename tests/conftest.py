"""The fuzz tests' hypothesis profile: ``deep`` when FIGHTDEMO_FUZZ=deep or when ``-m`` selects the fuzz tests
(``pytest -m fuzz``), else ``ci``."""

from __future__ import annotations

import os

from hypothesis import settings

import tests.fuzzing  # noqa: F401  (registers the profiles)


def pytest_configure(config) -> None:
    deep = os.environ.get("FIGHTDEMO_FUZZ") == "deep" or "fuzz" in (config.getoption("markexpr", "") or "")
    settings.load_profile("deep" if deep else "ci")
