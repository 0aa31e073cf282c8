"""Open SSP archives, SSD folders and FMUs in temporary folders that are always removed.

A :class:`Workspace` owns every temporary folder of one load or run and removes
them all when it is closed (it is a context manager, so this happens on errors
too). Archives are checked before anything is extracted (:func:`check_zip_members`):

- an entry that would land outside the extraction folder (absolute path, drive
  letter, ``..``, backslash, symbolic link), an entry that appears twice, an
  entry that is a file and a folder at once, an encrypted entry or one with a
  compression method that :mod:`zipfile` cannot read is a problem;
- the limits of :class:`auvcosim.master.limits.Limits` apply: the total
  uncompressed size of everything one workspace extracts (the ``.ssp`` and every
  FMU together; an FMU inside an SSP counts again when it is extracted), the
  compression ratio of each entry, and the number of entries per archive.

If an archive has any such problem, nothing of it is extracted. Extraction
itself never writes more than the sizes the archive declares (:mod:`zipfile`
stops there and reports a CRC error), and an archive whose data turns out to be
damaged is reported as a problem, its partial extraction removed.

Accepted inputs for a system:

- an ``.ssp`` file (a zip with ``SystemStructure.ssd`` at its root),
- a folder containing ``SystemStructure.ssd`` (resources beside it),
- an ``.ssd`` file (resources relative to its folder).

Examples
--------
>>> with Workspace() as ws:                                   # doctest: +SKIP
...     files = ws.open_system("system.ssp", problems := [])
...     fmu = files.resolve("resources/plant.fmu", "component 'plant'", problems)
...     fmu_dir = ws.extract_fmu(fmu, "component 'plant'", problems, shown="resources/plant.fmu")
"""

from __future__ import annotations

import os
import re
import shutil
import stat
import tempfile
import zipfile
import zlib
from collections import Counter
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from .limits import (
    ENV_MAX_COMPRESSION_RATIO,
    ENV_MAX_ENTRIES,
    ENV_MAX_EXTRACT_BYTES,
    MIB,
    RATIO_MIN_BYTES,
    Limits,
)
from .procs import TAG_PATTERN, is_alive, process_tag

__all__ = ["Workspace", "SystemFiles", "check_zip_members", "remove_orphans", "SSD_NAME", "MODEL_DESCRIPTION"]

SSD_NAME = "SystemStructure.ssd"
MODEL_DESCRIPTION = "modelDescription.xml"
_URI_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.\-]*:")
_DRIVE = re.compile(r"^[A-Za-z]:")
_METHODS = {
    zipfile.ZIP_STORED: "stored",
    zipfile.ZIP_DEFLATED: "deflate",
    zipfile.ZIP_BZIP2: "bzip2",
    zipfile.ZIP_LZMA: "lzma",
}
_CHUNK = 1 << 20  # bytes copied per read while extracting
_READ_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, OSError, NotImplementedError, RuntimeError, ValueError)

PathLike = str | os.PathLike


def _mib(n: float) -> str:
    return f"{n / MIB:.1f} MiB"


def _entry_problems(infos: list[zipfile.ZipInfo], label: str) -> list[str]:
    """Entries that must not be extracted, one problem each."""
    problems = []
    names = Counter(info.filename for info in infos)
    files = {info.filename for info in infos if not info.is_dir()}
    inside: Counter[str] = Counter()  # file entry -> number of entries below it
    for info in infos:
        for parent in list(PurePosixPath(info.filename.rstrip("/")).parents)[:-1]:
            if parent.as_posix() in files:
                inside[parent.as_posix()] += 1
    reported_dup = set()
    for info in infos:
        name = info.filename
        why = None
        if "\\" in name:
            why = "contains a backslash and would land outside the extraction folder"
        elif name.startswith("/") or _DRIVE.match(name):
            why = "is an absolute path and would land outside the extraction folder"
        elif ".." in PurePosixPath(name).parts:
            why = "contains '..' and would land outside the extraction folder"
        elif stat.S_ISLNK(info.external_attr >> 16):
            why = "is a symbolic link and could point outside the extraction folder"
        elif info.flag_bits & 0x1:
            why = "is encrypted; encrypted archives are not supported"
        elif info.compress_type not in _METHODS:
            why = (
                f"uses compression method {info.compress_type}, which cannot be read "
                f"(supported: {', '.join(_METHODS.values())})"
            )
        elif names[name] > 1:
            if name in reported_dup:
                continue
            reported_dup.add(name)
            why = f"appears {names[name]} times; which one is meant is ambiguous"
        elif inside[name] and not info.is_dir():
            why = f"is a file, and {inside[name]} other entries lie inside it"
        if why:
            problems.append(f"{label}: entry '{name}' {why}; refused")
    return problems


def check_zip_members(zf: zipfile.ZipFile, label: str, limits: Limits | None = None, already: int = 0) -> list[str]:
    """List the reasons not to extract an archive.

    Parameters
    ----------
    zf : zipfile.ZipFile
        The open archive.
    label : str
        How problems name the archive, e.g. ``"file 'system.ssp'"``.
    limits : Limits, optional
        Default :meth:`Limits.from_env`.
    already : int
        Bytes [B] the workspace has extracted before this archive (they count
        against :attr:`Limits.max_extract_bytes` too).

    Returns
    -------
    list of str
        One problem per refused entry (see the module docstring), plus at most one
        for the limits (entries, total size, or the worst compression ratio).
    """
    limits = Limits.from_env() if limits is None else limits
    infos = zf.infolist()
    problems = _entry_problems(infos, label)
    total = sum(info.file_size for info in infos)
    if len(infos) > limits.max_entries:
        problems.append(
            f"{label}: has {len(infos)} entries, more than the limit of {limits.max_entries} per archive "
            f"(raise it with the environment variable {ENV_MAX_ENTRIES})"
        )
    elif already + total > limits.max_extract_bytes:
        before = f" after {_mib(already)} already extracted for this system" if already else ""
        problems.append(
            f"{label}: would expand to {total} bytes ({_mib(total)}){before}, more than the limit of "
            f"{_mib(limits.max_extract_bytes)} for one system (a zip bomb? raise the limit with the "
            f"environment variable {ENV_MAX_EXTRACT_BYTES})"
        )
    else:
        big = [i for i in infos if i.file_size >= RATIO_MIN_BYTES]
        worst = max(big, key=lambda i: i.file_size / max(i.compress_size, 1), default=None)
        if worst is not None:
            ratio = worst.file_size / max(worst.compress_size, 1)
            if ratio > limits.max_compression_ratio:
                problems.append(
                    f"{label}: entry '{worst.filename}' expands from {worst.compress_size} to {worst.file_size} "
                    f"bytes, a compression ratio of {ratio:.0f}:1, more than the limit of "
                    f"{limits.max_compression_ratio:g}:1 (a zip bomb? raise the limit with the environment "
                    f"variable {ENV_MAX_COMPRESSION_RATIO})"
                )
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
        if path.is_dir():
            problems.append(f"{label}: source '{relative}' is a folder, not a file")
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
    """Owner of the temporary folders of one load or run, and of its extraction budget.

    Parameters
    ----------
    temp_dir : path-like, optional
        Parent of the temporary folders (default: :func:`tempfile.gettempdir`).
    limits : Limits, optional
        Default :meth:`Limits.from_env` (read when the workspace is created).

    Attributes
    ----------
    limits : Limits
    extracted : int
        Bytes [B] extracted so far (all archives of this workspace).

    Notes
    -----
    ``close()`` (or leaving the ``with`` block) removes every folder created
    through this object, whatever happened in between. Folders are named
    ``auvcosim-<process tag>-<kind>-<random>`` (:mod:`.procs`); a process that
    was killed cannot remove its folders, so creating a Workspace first removes
    the ``auvcosim-*`` folders of processes that no longer exist (once per
    process and parent folder).
    """

    def __init__(self, temp_dir: PathLike | None = None, limits: Limits | None = None):
        self._temp_dir = None if temp_dir is None else os.fspath(temp_dir)
        self._dirs: list[Path] = []
        self.limits = Limits.from_env() if limits is None else limits
        self.extracted = 0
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

    def _discard(self, folder: Path) -> None:
        shutil.rmtree(folder, ignore_errors=True)
        if folder in self._dirs:
            self._dirs.remove(folder)

    def open_system(self, path: PathLike, problems: list[str]) -> SystemFiles | None:
        """Locate (and for an ``.ssp``, check and extract) a system.

        Returns None and appends one problem to ``problems`` if the system cannot
        be opened.
        """
        origin = Path(path)
        label = f"file '{origin}'"
        if origin.is_dir():
            ssd = origin / SSD_NAME
            if not ssd.is_file():
                found = sorted(p.relative_to(origin).as_posix() for p in origin.glob(f"*/{SSD_NAME}"))
                where = f" (found {', '.join(repr(f) for f in found)}; give that folder instead)" if found else ""
                problems.append(f"folder '{origin}': has no {SSD_NAME}{where}")
                return None
            return SystemFiles(ssd=ssd, base=origin, origin=origin, confined=False)
        if not origin.is_file():
            problems.append(f"{label}: not found")
            return None
        if origin.suffix.lower() == ".ssd":
            return SystemFiles(ssd=origin, base=origin.parent, origin=origin, confined=False)
        try:
            with open(origin, "rb") as f:
                head = f.read(64)
        except OSError as exc:
            problems.append(f"{label}: cannot be read ({exc.strerror or exc})")
            return None
        if not head:
            problems.append(f"{label}: is empty, not an .ssp archive")
            return None
        if not zipfile.is_zipfile(origin):
            if head.lstrip().startswith(b"<"):
                why = "is an XML file, not an .ssp archive (zip); name it .ssd to read it as a system structure"
            elif head.startswith(b"PK"):
                why = "is not a readable zip archive (truncated or damaged?)"
            else:
                why = "is neither an .ssp archive (zip), an .ssd file nor a folder"
            problems.append(f"{label}: {why}")
            return None
        try:
            with zipfile.ZipFile(origin) as zf:
                names = zf.namelist()
        except _READ_ERRORS as exc:
            problems.append(f"{label}: is not a readable zip archive ({exc})")
            return None
        if SSD_NAME not in names:
            if MODEL_DESCRIPTION in names:
                problems.append(f"{label}: is an FMU, not an SSP archive (it has {MODEL_DESCRIPTION}, no {SSD_NAME})")
                return None
            found = [n for n in names if PurePosixPath(n).name == SSD_NAME]
            where = f" (found {', '.join(repr(f) for f in found[:3])}; it must be at the root)" if found else ""
            problems.append(f"{label}: archive has no {SSD_NAME} at its root{where}")
            return None
        folder = self._extract_zip(origin, "ssp", label, problems)
        if folder is None:
            return None
        return SystemFiles(ssd=folder / SSD_NAME, base=folder, origin=origin, confined=True)

    def extract_fmu(self, fmu: Path, label: str, problems: list[str], shown: str | None = None) -> Path | None:
        """Check an FMU archive against the entry rules and limits, then extract it.

        Parameters
        ----------
        fmu : Path
            The ``.fmu`` file.
        label : str
            How problems name the user of the FMU, e.g. ``"component 'plant'"``.
        problems : list of str
            Appended to (one problem if the archive cannot be read).
        shown : str, optional
            How problems name the file (default: its name), e.g. the SSD's
            ``resources/plant.fmu``.
        """
        shown = shown or fmu.name
        flabel = f"{label}: FMU '{shown}'"
        if not zipfile.is_zipfile(fmu):
            size = fmu.stat().st_size if fmu.exists() else 0
            why = "is empty" if size == 0 else "is not a zip archive (an FMU is a zip file)"
            problems.append(f"{flabel} {why}")
            return None
        return self._extract_zip(fmu, "fmu", flabel, problems)

    def _extract_zip(self, archive: Path, prefix: str, label: str, problems: list[str]) -> Path | None:
        try:
            zf = zipfile.ZipFile(archive)
        except _READ_ERRORS as exc:
            problems.append(f"{label}: is not a readable zip archive ({exc})")
            return None
        with zf:
            refused = check_zip_members(zf, label, self.limits, self.extracted)
            if refused:
                problems.extend(refused)
                return None
            folder = self.mkdtemp(prefix)
            try:
                written = _extract_all(zf, folder)
            except _READ_ERRORS as exc:
                self._discard(folder)
                problems.append(f"{label}: cannot be extracted, the archive is damaged ({exc})")
                return None
        self.extracted += written
        return folder


def _extract_all(zf: zipfile.ZipFile, folder: Path) -> int:
    """Extract every entry (already checked) below ``folder``; returns the bytes written."""
    root = folder.resolve()
    written = 0
    for info in zf.infolist():
        target = (root / info.filename).resolve()
        if not target.is_relative_to(root):  # cannot happen after check_zip_members; never write outside
            raise zipfile.BadZipFile(f"entry '{info.filename}' would land outside the extraction folder")
        if info.is_dir():
            target.mkdir(parents=True, exist_ok=True)
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        left = info.file_size
        with zf.open(info) as src, open(target, "wb") as dst:
            while chunk := src.read(min(_CHUNK, left + 1)):
                left -= len(chunk)
                if left < 0:
                    raise zipfile.BadZipFile(f"entry '{info.filename}' is longer than it declares")
                dst.write(chunk)
        written += info.file_size
    return written
