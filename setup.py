"""Packaging hook: the wheel carries the FMU scripts of ``fmus/`` and ``fmus3/`` (with their readmes)
as package data under ``auvcosim/fmu_sources/``, so an installed ``auvcosim build`` can build the
FMUs (``auvcosim.sources`` finds them there). Everything else is declared in pyproject.toml."""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
FOLDERS = ("fmus", "fmus3")


class BuildPyWithFmuSources(build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return  # an editable install reads the repository's folders
        target = Path(self.build_lib) / "auvcosim" / "fmu_sources"
        for folder in FOLDERS:
            for src in sorted((HERE / folder).rglob("*")):
                if src.is_file() and src.suffix in (".py", ".md") and "__pycache__" not in src.parts:
                    dest = target / src.relative_to(HERE)
                    dest.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(src, dest)


setup(cmdclass={"build_py": BuildPyWithFmuSources})
