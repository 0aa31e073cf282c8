"""Load a system once, run it many times: the :class:`Simulator`.

A Simulator opens an ``.ssp`` (or SSD folder, or ``.ssd``) once, extracts each
FMU once and reads every model description; each :meth:`Simulator.run` then
resolves a plan (:mod:`.plan`) and executes it (:mod:`.engine`). The FMU
instances are created by the first run and kept: later runs reset them with
``fmi2Reset`` instead of freeing and instantiating again, which is what a
campaign of thousands of runs of one system needs. A reset instance gives
bit-identical results to a fresh one (tested).

Examples
--------
>>> from auvcosim.master import Metrics, Simulator                       # doctest: +SKIP
>>> with Simulator("build/ssp/heading.ssp") as sim:                      # doctest: +SKIP
...     for c3 in (80.0, 104.32, 130.0):
...         m = Metrics(("plant.psi", "controller.psi_d"))
...         sim.run("C-asmc-do-aw-robust-bl", {"plant.c3": c3}, stop_time=20.0,
...                 record=[], observers=[m])
...         print(c3, m.values["IAE"])
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from .archive import Workspace
from .engine import CALL_CONVENTIONS, InstancePool, run_plan
from .errors import InvalidSystemError
from .fmuinfo import FmuInfo
from .limits import Limits
from .observers import Observer
from .plan import ALGORITHMS, Plan, build_plan
from .result import Result
from .ssd import System
from .system import open_system

__all__ = ["Simulator"]


class Simulator:
    """An opened system whose FMU instances are reused from run to run.

    Parameters
    ----------
    path_or_system : path-like or System
        An ``.ssp``, a folder with ``SystemStructure.ssd``, an ``.ssd``, or a
        :class:`System` from :func:`auvcosim.master.load_system`.
    temp_dir : path-like, optional
        Parent of the temporary folders (removed by :meth:`close`).
    logger : logging.Logger, optional
        Receives the FMUs' log messages, prefixed with the component name.
    call : {"auto", "release", "hold"}
        Calling convention: "auto" keeps the GIL during the calls of pythonfmu
        FMUs and releases it for native FMUs; "release" releases it for all;
        "hold" keeps it for all (see :mod:`auvcosim.master.engine`).
    limits : Limits, optional
        Extraction and step-count limits (default: :meth:`Limits.from_env`).

    Raises
    ------
    InvalidSystemError
        If the system cannot be opened or fails the static checks (every
        problem listed).

    Notes
    -----
    Use it as a context manager, or call :meth:`close`: that frees the
    instances and removes the extracted files. A Simulator is not
    thread-safe; use one per thread or process.
    """

    def __init__(
        self,
        path_or_system: str | os.PathLike | System,
        *,
        temp_dir: str | os.PathLike | None = None,
        logger: logging.Logger | None = None,
        call: str = "auto",
        limits: Limits | None = None,
    ):
        if call not in CALL_CONVENTIONS:
            raise ValueError(f"call = {call!r} is not one of {', '.join(CALL_CONVENTIONS)}")
        clock = time.perf_counter()
        self.logger = logger
        self._ws = Workspace(temp_dir, limits=limits)
        self._pool: InstancePool | None = None
        self.runs = 0
        problems: list[str] = []
        try:
            system, fmus, dirs = open_system(self._ws, path_or_system, problems)
            source = str(path_or_system if not isinstance(path_or_system, System) else path_or_system.origin)
            if system is None:
                raise InvalidSystemError(problems or ["system: cannot be read"], source=source)
            if problems or not system.components or any(fmus.get(c.name) is None for c in system.components):
                # the full pre-flight, so that the problems listed are exactly those of auvcosim validate
                build_plan(system, fmus, problems, max_steps=self._ws.limits.max_steps)
                raise InvalidSystemError(problems, source=source)
        except BaseException:
            self._ws.close()
            raise
        self.system: System = system
        self.fmus: dict[str, FmuInfo] = {n: f for n, f in fmus.items() if f is not None}
        self._dirs: dict[str, Path] = dirs
        self._call = call
        self.load_seconds = time.perf_counter() - clock
        """[s] wall time of opening the system: extracting, reading and checking every FMU."""

    # -- context -----------------------------------------------------------------------------
    def __enter__(self) -> Simulator:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def close(self) -> list[str]:
        """Free the instances and remove the extracted files; returns warnings (instances not freed)."""
        warnings: list[str] = []
        if self._pool is not None:
            warnings = self._pool.close()
            self._pool = None
        self._ws.close()
        return warnings

    @property
    def usable(self) -> bool:
        """False once an FMU of this system returned fmi2Fatal (no further run is possible)."""
        return self._pool is None or self._pool.usable

    # -- runs --------------------------------------------------------------------------------
    def plan(
        self,
        parameter_set: str | None = None,
        parameters: dict | None = None,
        *,
        start_time: float | None = None,
        stop_time: float | None = None,
        step_size: float | None = None,
        output_interval: float | None = None,
        record: Sequence[str] | None = None,
        algorithm: str = "gauss-seidel",
        observers: Sequence[Observer] = (),
        strict: bool = False,
    ) -> Plan:
        """Every pre-run check of one run; returns its plan or raises InvalidSystemError.

        Same arguments as :meth:`run`. Nothing is instantiated.
        """
        if algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm '{algorithm}' is not one of {', '.join(ALGORITHMS)}")
        observe: list[str] = []
        for ob in observers:
            observe += [n for n in ob.variables if n not in observe]
        return build_plan(
            self.system,
            dict(self.fmus),
            [],
            parameter_set=parameter_set,
            algorithm=algorithm,
            start_time=start_time,
            stop_time=stop_time,
            step_size=step_size,
            output_interval=output_interval,
            record=record,
            observe=observe,
            parameters=parameters,
            strict=strict,
            max_steps=self._ws.limits.max_steps,
        )

    check = plan

    def run(
        self,
        parameter_set: str | None = None,
        parameters: dict | None = None,
        *,
        start_time: float | None = None,
        stop_time: float | None = None,
        step_size: float | None = None,
        output_interval: float | None = None,
        record: Sequence[str] | None = None,
        algorithm: str = "gauss-seidel",
        observers: Sequence[Observer] = (),
        output_csv: str | os.PathLike | None = None,
        keep: bool = True,
        progress: Callable[[float], None] | None = None,
        timeout: float | None = None,
        strict: bool = False,
    ) -> Result:
        """Run the system once (arguments as :func:`auvcosim.master.simulate`).

        Raises
        ------
        InvalidSystemError
            Before any FMU call of this run.
        SimulationError
            If the run fails; ``.result`` is the partial result. The Simulator
            stays usable unless an FMU returned fmi2Fatal (:attr:`usable`).
        """
        plan = self.plan(
            parameter_set,
            parameters,
            start_time=start_time,
            stop_time=stop_time,
            step_size=step_size,
            output_interval=output_interval,
            record=record,
            algorithm=algorithm,
            observers=observers,
            strict=strict,
        )
        if self._pool is None:
            names = [c.name for c in self.system.components]
            self._pool = InstancePool(names, self.fmus, self._dirs, self.logger, self._call)
        self.runs += 1
        return run_plan(
            plan,
            self._pool,
            observers=observers,
            keep=keep,
            output_csv=output_csv,
            logger=self.logger,
            progress=progress,
            load_timing={"load_s": self.load_seconds},
            timeout=timeout,
            cleanups=(self._ws.close,),
        )
