"""Load a system: open the archive, parse the SSD, read every FMU's description, check it all.

:func:`load_system` is the entry point for inspecting or validating a system
without running it; :func:`auvcosim.master.simulate` uses :func:`open_system`
with its own :class:`~auvcosim.master.archive.Workspace` so that the
extracted FMUs live until the run ends.
"""

from __future__ import annotations

import os
from pathlib import Path

from .archive import Workspace
from .errors import InvalidSystemError
from .fmuinfo import FmuInfo, read_fmu_info
from .ssd import System, parse_ssd
from .validate import check_system

__all__ = ["load_system", "open_system"]

PathOrSystem = str | os.PathLike | System


def open_system(
    ws: Workspace, path_or_system: PathOrSystem, problems: list[str]
) -> tuple[System, dict[str, FmuInfo | None], dict[str, Path]]:
    """Open a system inside ``ws`` and read its FMUs.

    Parameters
    ----------
    ws : Workspace
        Owns the extracted files.
    path_or_system : path-like or System
        An ``.ssp``, SSD folder or ``.ssd``; or a :class:`System` (its
        ``origin`` is reopened for the FMU files, its own components and
        connections are used as they are).
    problems : list of str
        Appended to; nothing is raised here.

    Returns
    -------
    system : System
    fmus : dict of str to FmuInfo or None
        Per component name (None where the FMU is missing or unusable).
    unzip_dirs : dict of str to Path
        Per component name, where its FMU is extracted.
    """
    given = path_or_system if isinstance(path_or_system, System) else None
    origin = given.origin if given is not None else Path(path_or_system)
    if origin is None:
        problems.append("system: has no origin to load its FMUs from")
        return given, {}, {}
    files = ws.open_system(origin, problems)
    if files is None:
        return given or System(name="", origin=Path(origin)), {}, {}
    system = given if given is not None else parse_ssd(files, problems)
    fmus: dict[str, FmuInfo | None] = {}
    dirs: dict[str, Path] = {}
    cache: dict[Path, tuple[FmuInfo | None, Path | None]] = {}
    for comp in system.components:
        label = f"component '{comp.name}'"
        fmu_path = files.resolve(comp.source, label, problems) if comp.source else None
        if fmu_path is None:
            fmus[comp.name] = None
            continue
        if fmu_path not in cache:
            folder = ws.extract_fmu(fmu_path, label, problems)
            info = read_fmu_info(fmu_path, folder, label, problems) if folder is not None else None
            cache[fmu_path] = (info, folder)
        fmus[comp.name], folder = cache[fmu_path]
        if folder is not None:
            dirs[comp.name] = folder
    return system, fmus, dirs


def load_system(
    path: str | os.PathLike,
    parameter_set: str | None = None,
    *,
    temp_dir: str | os.PathLike | None = None,
) -> System:
    """Read and check a system without running it.

    Parameters
    ----------
    path : path-like
        An ``.ssp`` archive, a folder with ``SystemStructure.ssd``, or an
        ``.ssd`` file.
    parameter_set : str, optional
        Variant to check the unconnected inputs against (default: the first).
    temp_dir : path-like, optional
        Parent of the temporary folders (all removed before returning).

    Returns
    -------
    System
        With :attr:`System.fmus` filled (component name -> FmuInfo).

    Raises
    ------
    InvalidSystemError
        With every problem found (archive, XML, SSD, FMUs, checks of
        :mod:`auvcosim.master.validate`; step size hints are checked against
        the SSD's base step if it has one).

    Examples
    --------
    >>> system = load_system("ssp/auv_yaw.ssp")            # doctest: +SKIP
    >>> [c.name for c in system.components]                # doctest: +SKIP
    ['plant', 'rudder', 'controller']
    """
    problems: list[str] = []
    with Workspace(temp_dir) as ws:
        system, fmus, _ = open_system(ws, path, problems)
        if system is not None and system.components:
            check_system(system, fmus, problems, parameter_set=parameter_set, base_step=system.base_step)
        elif not problems:
            problems.append("system: has no components")
    if problems:
        raise InvalidSystemError(problems, source=str(path))
    system.fmus = dict(fmus)
    return system
