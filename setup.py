"""Build hook: the wheel carries the top-level models/, shaders/ and assets/ as package data in fightdemo/_data/
(the repository keeps them top-level; fightdemo.resources finds either)."""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

DATA_FOLDERS = ("models", "shaders", "assets")  # as fightdemo.resources.DATA_FOLDERS


class BuildWithData(build_py):
    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return  # an editable install reads the folders in place
        root = Path(__file__).resolve().parent
        for name in DATA_FOLDERS:
            shutil.copytree(
                root / name,
                Path(self.build_lib) / "fightdemo" / "_data" / name,
                dirs_exist_ok=True,
                ignore=shutil.ignore_patterns("__pycache__", "*.pyc", ".*"),
            )


setup(cmdclass={"build_py": BuildWithData})
