"""The pre-flight of a run: open the archive, parse the SSD, read every FMU's description, check it all.

:func:`preflight` is the one function that decides whether a system can run
with given options; nothing is instantiated before it has passed. Both
``auvcosim run`` (through :func:`auvcosim.master.simulate`, which calls
:func:`open_system` and :func:`auvcosim.master.plan.build_plan`, the two halves
of :func:`preflight`) and ``auvcosim validate`` (:func:`validate_path`) go
through it; ``validate`` adds the SSP 1.0 schema of the SSD and ``.ssv`` files
and fmpy's checks of each FMU's model description (``schema=True``).

Problems are reported once, at their cause: a system that cannot be opened is
refused with that one problem; see :mod:`auvcosim.master.validate` for how
consequences of a refused element are left out.

:func:`load_system` is :func:`preflight` for a caller that wants the checked
:class:`~auvcosim.master.ssd.System` (its workspace is removed before it
returns).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from .archive import Workspace
from .errors import InvalidSystemError
from .fmuinfo import FmuInfo, fmu_schema_problems, read_fmu_info
from .limits import Limits
from .plan import Plan, build_plan
from .ssd import System, parse_ssd

__all__ = [
    "load_system",
    "open_system",
    "preflight",
    "Preflight",
    "Report",
    "validate_path",
    "validate_system",
    "check_fmu",
]

PathOrSystem = str | os.PathLike | System


def open_system(
    ws: Workspace, path_or_system: PathOrSystem, problems: list[str], *, schema: bool = False
) -> tuple[System, dict[str, FmuInfo | None], dict[str, Path]]:
    """Open a system inside ``ws`` and read its FMUs (the first half of :func:`preflight`).

    Parameters
    ----------
    ws : Workspace
        Owns the extracted files and the extraction limits.
    path_or_system : path-like or System
        An ``.ssp``, SSD folder or ``.ssd``; or a :class:`System` (its
        ``origin`` is reopened for the FMU files, its own components and
        connections are used as they are).
    problems : list of str
        Appended to; nothing is raised here.
    schema : bool
        Also check the SSD and ``.ssv`` files against the SSP 1.0 schema and
        each FMU with :func:`fmpy.validation.validate_fmu`.

    Returns
    -------
    system : System
        ``system.readable`` is False if it could not be opened or parsed.
    fmus : dict of str to FmuInfo or None
        Per component name (None where the FMU is missing or unusable).
    unzip_dirs : dict of str to Path
        Per component name, where its FMU is extracted.
    """
    given = path_or_system if isinstance(path_or_system, System) else None
    origin = given.origin if given is not None else Path(os.fspath(path_or_system))  # type: ignore[arg-type]
    if origin is None:
        problems.append("system: has no origin to load its FMUs from")
        return System(name="", readable=False), {}, {}
    files = ws.open_system(origin, problems)
    if files is None:
        return System(name="", origin=Path(origin), readable=False), {}, {}
    system = given if given is not None else parse_ssd(files, problems, schema=schema)
    fmus: dict[str, FmuInfo | None] = {}
    dirs: dict[str, Path] = {}
    if not system.readable:
        return system, fmus, dirs
    cache: dict[Path, tuple[FmuInfo | None, Path | None]] = {}
    for comp in system.components:
        label = f"component '{comp.name}'"
        fmu_path = files.resolve(comp.source, label, problems) if comp.source else None
        if fmu_path is None:
            fmus[comp.name] = None
            continue
        if fmu_path not in cache:
            folder = ws.extract_fmu(fmu_path, label, problems, shown=comp.source)
            info = read_fmu_info(fmu_path, folder, label, problems, shown=comp.source) if folder is not None else None
            if schema and info is not None and folder is not None:
                problems.extend(fmu_schema_problems(folder, f"{label}: FMU '{comp.source}'"))
            cache[fmu_path] = (info, folder)
        fmus[comp.name], folder = cache[fmu_path]
        if folder is not None:
            dirs[comp.name] = folder
    return system, fmus, dirs


@dataclass
class Preflight:
    """What :func:`preflight` found: a plan the engine can run.

    Attributes
    ----------
    system : System
    fmus : dict of str to FmuInfo
        Per component name.
    dirs : dict of str to Path
        Per component name, where its FMU is extracted (inside the workspace).
    plan : Plan
    warnings : list of str
        As in :attr:`Plan.warnings`.
    """

    system: System
    fmus: dict[str, FmuInfo]
    dirs: dict[str, Path]
    plan: Plan
    warnings: list[str] = field(default_factory=list)


def preflight(
    ws: Workspace,
    path_or_system: PathOrSystem,
    *,
    parameter_set: str | None = None,
    algorithm: str = "gauss-seidel",
    start_time: float | None = None,
    stop_time: float | None = None,
    step_size: float | None = None,
    output_interval: float | None = None,
    record: Sequence[str] | None = None,
    schema: bool = False,
    strict: bool = False,
) -> Preflight:
    """Every check a run makes before instantiating anything (and, with ``schema``, the schemas too).

    Parameters
    ----------
    ws : Workspace
        Owns the extracted FMUs (they live until ``ws`` is closed) and the
        limits (:attr:`Workspace.limits`: extraction and ``max_steps``).
    path_or_system : path-like or System
        As for :func:`open_system`.
    parameter_set, algorithm, start_time, stop_time, step_size, output_interval, record, strict
        As for :func:`auvcosim.master.simulate`.
    schema : bool
        As for :func:`open_system` (what ``auvcosim validate`` adds).

    Returns
    -------
    Preflight

    Raises
    ------
    InvalidSystemError
        With every problem found (one per cause).
    ValueError
        For an unknown ``algorithm``.
    """
    problems: list[str] = []
    system, fmus, dirs = open_system(ws, path_or_system, problems, schema=schema)
    warnings: list[str] = []
    plan = build_plan(
        system,
        fmus,
        problems,
        parameter_set=parameter_set,
        algorithm=algorithm,
        start_time=start_time,
        stop_time=stop_time,
        step_size=step_size,
        output_interval=output_interval,
        record=record,
        max_steps=ws.limits.max_steps,
        warnings=warnings,
        strict=strict,
    )
    loaded = {n: f for n, f in fmus.items() if f is not None}
    return Preflight(system=system, fmus=loaded, dirs=dirs, plan=plan, warnings=warnings)


def load_system(
    path: str | os.PathLike,
    parameter_set: str | None = None,
    *,
    temp_dir: str | os.PathLike | None = None,
    limits: Limits | None = None,
    schema: bool = False,
    **options,
) -> System:
    """Read and check a system without running it: :func:`preflight` in a workspace of its own.

    Parameters
    ----------
    path : path-like
        An ``.ssp`` archive, a folder with ``SystemStructure.ssd``, or an
        ``.ssd`` file.
    parameter_set : str, optional
        Variant to check (default: the first).
    temp_dir : path-like, optional
        Parent of the temporary folders (all removed before returning).
    limits : Limits, optional
        Default :meth:`Limits.from_env`.
    schema : bool
        Also check the SSP schema and fmpy's FMU checks (as ``auvcosim validate``).
    **options
        ``algorithm``, ``start_time``, ``stop_time``, ``step_size``,
        ``output_interval``, ``record`` as for :func:`auvcosim.master.simulate`:
        the system is refused if a run with these options would be.

    Returns
    -------
    System
        With :attr:`System.fmus` filled (component name -> FmuInfo).

    Raises
    ------
    InvalidSystemError
        With every problem found.

    Examples
    --------
    >>> system = load_system("ssp/auv_yaw.ssp")            # doctest: +SKIP
    >>> [c.name for c in system.components]                # doctest: +SKIP
    ['plant', 'rudder', 'controller']
    """
    with Workspace(temp_dir, limits) as ws:
        found = preflight(ws, path, parameter_set=parameter_set, schema=schema, **options)
    found.system.fmus = dict(found.fmus)
    return found.system


@dataclass
class Report:
    """What :func:`validate_path` found: problems (the input is refused) and warnings (it is not)."""

    problems: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    details: list[str] = field(default_factory=list)  # of the problems (e.g. an algebraic loop's pairs)


def check_fmu(
    path: str | os.PathLike,
    *,
    temp_dir: str | os.PathLike | None = None,
    limits: Limits | None = None,
    schema: bool = True,
) -> list[str]:
    """The problems of one ``.fmu`` file as this master sees it (and fmpy's, with ``schema``).

    The same checks as for a component's FMU (archive entries and limits, FMI
    version, Co-Simulation, binary), each problem naming the file.
    """
    path = Path(path)
    label = f"file '{path}'"
    problems: list[str] = []
    if path.is_dir():
        return [f"{label}: is a folder, not an FMU file"]
    if not path.is_file():
        return [f"{label}: not found"]
    with Workspace(temp_dir, limits) as ws:
        folder = ws.extract_fmu(path, label, problems, shown=str(path))
        if folder is None:
            return problems
        info = read_fmu_info(path, folder, label, problems, shown=str(path))
        if schema and info is not None:
            problems.extend(fmu_schema_problems(folder, f"{label}: FMU '{path}'"))
    return problems


def validate_path(
    path: str | os.PathLike,
    *,
    schema: bool = True,
    temp_dir: str | os.PathLike | None = None,
    limits: Limits | None = None,
    **options,
) -> Report:
    """Check an FMU or a system the way ``auvcosim validate`` does; never raises for a bad input.

    Parameters
    ----------
    path : path-like
        An ``.fmu`` (:func:`check_fmu`), or an ``.ssp``, SSD folder or ``.ssd``
        (:func:`preflight` with ``options``, as a run with those options would).
    schema : bool
        Add the schema checks (see :func:`open_system`).
    temp_dir, limits
        As for :func:`load_system`.
    **options
        Run options for systems (``parameter_set``, ``algorithm``, ``start_time``,
        ``stop_time``, ``step_size``, ``output_interval``, ``record``).

    Returns
    -------
    Report
    """
    if Path(path).suffix.lower() == ".fmu":
        return Report(problems=check_fmu(path, temp_dir=temp_dir, limits=limits, schema=schema))
    return validate_system(path, schema=schema, temp_dir=temp_dir, limits=limits, **options)


def validate_system(
    path_or_system: PathOrSystem,
    *,
    schema: bool = False,
    temp_dir: str | os.PathLike | None = None,
    limits: Limits | None = None,
    **options,
) -> Report:
    """:func:`preflight` in a workspace of its own, as a :class:`Report` (never raises for a bad system).

    What ``auvcosim run`` checks before it starts (``schema=False``) and
    ``auvcosim validate`` for a system (``schema=True``).
    """
    with Workspace(temp_dir, limits) as ws:
        try:
            found = preflight(ws, path_or_system, schema=schema, **options)
        except InvalidSystemError as exc:
            return Report(problems=list(exc.problems), details=list(exc.details))
    return Report(warnings=list(found.warnings))
