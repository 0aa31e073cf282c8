"""Where the FMU scripts (``fmus/``, ``fmus3/``) and their readmes are read from.

In a source checkout (or an editable install) they are the repository's own folders; an installed
wheel carries copies of them as package data under ``auvcosim/fmu_sources/`` (``setup.py`` puts
them there), so ``auvcosim build`` and ``reproduce-paper`` work from any folder.
"""

from pathlib import Path

PACKAGED = Path(__file__).resolve().parent / "fmu_sources"
REPOSITORY = Path(__file__).resolve().parents[2]


def root() -> Path:
    """The folder holding ``fmus/`` and ``fmus3/``: the packaged copy if present, else the repository."""
    return PACKAGED if (PACKAGED / "fmus").is_dir() else REPOSITORY
