"""Open SSP archives, SSD folders and FMUs in temporary folders that are always removed.

A :class:`Workspace` owns every temporary folder of one load or run and removes
them all when it is closed (it is a context manager, so this happens on errors
too). Archives are checked before anything is extracted: an entry that would
land outside the extraction folder (absolute path, drive letter, ``..``,
backslash, symbolic link) is a problem and nothing of that archive is
extracted.

Accepted inputs for a system:

- an ``.ssp`` file (a zip with ``SystemStructure.ssd`` at its root),
- a folder containing ``SystemStructure.ssd`` (resources beside it),
- an ``.ssd`` file (resources relative to its folder).

Examples
--------
>>> with Workspace() as ws:                                   # doctest: +SKIP
...     files = ws.open_system("system.ssp", problems := [])
...     fmu_dir = ws.extract_fmu(files.resolve("resources/plant.fmu", "component 'plant'", problems),
...                              "component 'plant'", problems)
"""

from __future__ import annotations

import os
import re
import shutil
import stat
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

import fmpy

from .procs import TAG_PATTERN, is_alive, process_tag

__all__ = ["Workspace", "SystemFiles", "check_zip_members", "remove_orphans", "SSD_NAME"]

SSD_NAME = "SystemStructure.ssd"
MAX_UNCOMPRESSED_BYTES = 4 * 1024**3  # assumed: far above any sane SSP/FMU, stops zip bombs
_URI_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.\-]*:")
_DRIVE = re.compile(r"^[A-Za-z]:")

PathLike = str | os.PathLike


def check_zip_members(zf: zipfile.ZipFile, label: str) -> list[str]:
    """List the entries of a zip that must not be extracted.

    Parameters
    ----------
    zf : zipfile.ZipFile
        The open archive.
    label : str
        How problems name the archive, e.g. ``"file 'system.ssp'"``.

    Returns
    -------
    list of str
        One problem per refused entry (absolute path, drive letter, ``..``
        component, backslash, symbolic link), plus one if the archive would
        expand beyond :data:`MAX_UNCOMPRESSED_BYTES`.
    """
    problems = []
    total = 0
    for info in zf.infolist():
        name = info.filename
        total += info.file_size
        why = None
        if "\\" in name:
            why = "contains a backslash"
        elif name.startswith("/") or _DRIVE.match(name):
            why = "is an absolute path"
        elif ".." in PurePosixPath(name).parts:
            why = "contains '..'"
        elif stat.S_ISLNK(info.external_attr >> 16):
            why = "is a symbolic link"
        if why:
            problems.append(f"{label}: entry '{name}' {why} and would land outside the extraction folder; refused")
    if total > MAX_UNCOMPRESSED_BYTES:
        problems.append(f"{label}: expands to {total} bytes, more than the limit of {MAX_UNCOMPRESSED_BYTES}")
    return problems


@dataclass(frozen=True)
class SystemFiles:
    """Where the SSD of a system and its resources are.

    Attributes
    ----------
    ssd : Path
        The ``SystemStructure.ssd`` (possibly inside a temporary folder).
    base : Path
        The folder that relative resource paths are resolved against.
    origin : Path
        What the caller passed (the ``.ssp``, folder or ``.ssd``).
    confined : bool
        True for archives: resources must stay inside ``base``.
    """

    ssd: Path
    base: Path
    origin: Path
    confined: bool

    def resolve(self, relative: str, label: str, problems: list[str]) -> Path | None:
        """Resolve a resource reference such as ``resources/plant.fmu``.

        Only relative paths are accepted (no URI scheme, no absolute path); for
        an archive the result must lie inside the extraction folder. A missing
        file is a problem.
        """
        if not relative:
            problems.append(f"{label}: has an empty source")
            return None
        if _URI_SCHEME.match(relative) and not _DRIVE.match(relative):
            problems.append(f"{label}: source '{relative}' is a URI; only paths relative to the SSD are supported")
            return None
        if relative.startswith("/") or _DRIVE.match(relative) or "\\" in relative:
            problems.append(f"{label}: source '{relative}' must be a relative path with forward slashes")
            return None
        path = (self.base / relative).resolve()
        if self.confined and not path.is_relative_to(self.base.resolve()):
            problems.append(f"{label}: source '{relative}' points outside the archive")
            return None
        if not path.is_file():
            problems.append(f"{label}: file '{relative}' not found")
            return None
        return path


_ORPHAN_DIR = re.compile(r"^auvcosim-" + TAG_PATTERN + r"-")
_SWEPT: set[tuple[int, str]] = set()  # (pid, folder) already swept by this process


def remove_orphans(temp_dir: PathLike | None = None) -> list[Path]:
    """Remove the temporary folders of dead processes from ``temp_dir`` (default: the system's).

    Returns the folders removed. Only names of the form ``auvcosim-p<pid>s<start>-...`` whose
    process no longer exists are touched (see :mod:`.procs`).
    """
    parent = Path(tempfile.gettempdir() if temp_dir is None else temp_dir)
    key = (os.getpid(), str(parent.resolve()) if parent.exists() else str(parent))
    if key in _SWEPT:
        return []
    _SWEPT.add(key)
    removed: list[Path] = []
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return removed
    for entry in entries:
        m = _ORPHAN_DIR.match(entry.name)
        if m is None or not entry.is_dir(follow_symlinks=False):
            continue
        if not is_alive(int(m.group(1)), int(m.group(2))):
            shutil.rmtree(entry.path, ignore_errors=True)
            removed.append(Path(entry.path))
    return removed


class Workspace:
    """Owner of the temporary folders of one load or run.

    Parameters
    ----------
    temp_dir : path-like, optional
        Parent of the temporary folders (default: :func:`tempfile.gettempdir`).

    Notes
    -----
    ``close()`` (or leaving the ``with`` block) removes every folder created
    through this object, whatever happened in between. Folders are named
    ``auvcosim-<process tag>-<kind>-<random>`` (:mod:`.procs`); a process that
    was killed cannot remove its folders, so creating a Workspace first removes
    the ``auvcosim-*`` folders of processes that no longer exist (once per
    process and parent folder).
    """

    def __init__(self, temp_dir: PathLike | None = None):
        self._temp_dir = None if temp_dir is None else os.fspath(temp_dir)
        self._dirs: list[Path] = []
        remove_orphans(self._temp_dir)

    def __enter__(self) -> Workspace:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def mkdtemp(self, prefix: str) -> Path:
        """Create a temporary folder that :meth:`close` will remove."""
        path = Path(tempfile.mkdtemp(prefix=f"auvcosim-{process_tag()}-{prefix}-", dir=self._temp_dir))
        self._dirs.append(path)
        return path

    def close(self) -> None:
        """Remove all temporary folders (most recent first)."""
        while self._dirs:
            shutil.rmtree(self._dirs.pop(), ignore_errors=True)

    def open_system(self, path: PathLike, problems: list[str]) -> SystemFiles | None:
        """Locate (and for an ``.ssp``, safely extract) a system.

        Returns None and appends to ``problems`` if the system cannot be opened.
        """
        origin = Path(path)
        label = f"file '{origin}'"
        if origin.is_dir():
            ssd = origin / SSD_NAME
            if not ssd.is_file():
                problems.append(f"{label}: folder has no {SSD_NAME}")
                return None
            return SystemFiles(ssd=ssd, base=origin, origin=origin, confined=False)
        if not origin.is_file():
            problems.append(f"{label}: not found")
            return None
        if origin.suffix.lower() == ".ssd":
            return SystemFiles(ssd=origin, base=origin.parent, origin=origin, confined=False)
        if not zipfile.is_zipfile(origin):
            problems.append(f"{label}: is neither an .ssp archive (zip), an .ssd file nor a folder")
            return None
        folder = self._extract_zip(origin, "ssp", label, problems)
        if folder is None:
            return None
        ssd = folder / SSD_NAME
        if not ssd.is_file():
            problems.append(f"{label}: archive has no {SSD_NAME} at its root")
            return None
        return SystemFiles(ssd=ssd, base=folder, origin=origin, confined=True)

    def extract_fmu(self, fmu: Path, label: str, problems: list[str]) -> Path | None:
        """Check an FMU's entries, then extract it with :func:`fmpy.extract`."""
        try:
            with zipfile.ZipFile(fmu) as zf:
                refused = check_zip_members(zf, label)
        except (zipfile.BadZipFile, OSError) as exc:
            problems.append(f"{label}: FMU '{fmu.name}' is not a readable zip archive ({exc})")
            return None
        if refused:
            problems.extend(refused)
            return None
        folder = self.mkdtemp("fmu")
        try:
            fmpy.extract(str(fmu), unzipdir=str(folder))
        except Exception as exc:  # fmpy raises bare Exception for illegal names
            problems.append(f"{label}: FMU '{fmu.name}' cannot be extracted ({exc})")
            return None
        return folder

    def _extract_zip(self, archive: Path, prefix: str, label: str, problems: list[str]) -> Path | None:
        try:
            with zipfile.ZipFile(archive) as zf:
                refused = check_zip_members(zf, label)
                if refused:
                    problems.extend(refused)
                    return None
                folder = self.mkdtemp(prefix)
                zf.extractall(folder)
        except (zipfile.BadZipFile, OSError) as exc:
            problems.append(f"{label}: cannot be extracted ({exc})")
            return None
        return folder
