"""Load a system once, run it many times: the :class:`Simulator`; :func:`simulate` is one Simulator, one run.

A Simulator opens an ``.ssp`` (or SSD folder, or ``.ssd``) once, extracts each
FMU once and reads every model description; each :meth:`Simulator.run` then
resolves a plan (:mod:`.plan`) and executes it (:mod:`.engine`). The FMU
instances are created by the first run and kept (:mod:`.pool`): later runs reset them with
``fmi2Reset`` instead of freeing and instantiating again, which is what a
campaign of thousands of runs of one system needs. A reset instance gives
bit-identical results to a fresh one (tested). What a run does: docs/master.md.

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
from .engine import run_plan
from .errors import InvalidSystemError
from .fmuinfo import FmuInfo
from .limits import Limits
from .observers import Observer
from .plan import ALGORITHMS, Plan, build_plan
from .pool import CALL_CONVENTIONS, InstancePool
from .result import Result
from .ssd import System
from .system import open_system

__all__ = ["Simulator", "simulate"]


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
        "hold" keeps it for all (docs/master.md, "Calling convention").
    limits : Limits, optional
        Extraction and step-count limits (default: :meth:`Limits.from_env`).
    kernel : bool
        Step systems whose FMUs are all native (FMI 2.0, 3.0) in the compiled
        kernel (bit for bit the results of the Python loop); False, or the
        environment variable ``AUVCOSIM_KERNEL=0``, keeps every run on the
        Python loop (docs/master.md, "Kernel").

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
        kernel: bool = True,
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
        self._kernel = bool(kernel)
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
            use_kernel=self._kernel,
        )


def simulate(
    path_or_system,
    parameter_set: str | None = None,
    start_time: float | None = None,
    stop_time: float | None = None,
    step_size: float | None = None,
    output_interval: float | None = None,
    record: Sequence[str] | None = None,
    algorithm: str = "gauss-seidel",
    output_csv: str | os.PathLike | None = None,
    progress: Callable[[float], None] | None = None,
    logger: logging.Logger | None = None,
    *,
    parameters: dict | None = None,
    observers: Sequence[Observer] = (),
    keep: bool = True,
    temp_dir: str | os.PathLike | None = None,
    call: str = "auto",
    timeout: float | None = None,
    strict: bool = False,
    kernel: bool = True,
) -> Result:
    """Run an FMI 2.0 Co-Simulation SSP with a fixed base step: one :class:`Simulator`, one run.

    Parameters
    ----------
    path_or_system : path-like or System
        An ``.ssp``, a folder with ``SystemStructure.ssd``, an ``.ssd``, or a
        :class:`System` from :func:`auvcosim.master.load_system`.
    parameter_set : str, optional
        Variant (``ssv:ParameterSet`` name) to apply; default the first one.
    start_time, stop_time : float, optional
        [s]; default the SSD's ``ssd:DefaultExperiment``.
    step_size : float, optional
        Base step ``h`` [s]; default ``osp:FixedStepAlgorithm baseStepSize``.
    output_interval : float, optional
        [s], a multiple of ``h``; default ``h``. Rows are recorded at
        ``t0 + j*output_interval`` (the stop time is recorded only if it is
        such a point).
    record : sequence of str, optional
        ``component.variable`` names to record; default every input and
        output (Real, Integer, Boolean, Enumeration) of every component;
        ``[]`` records nothing (observers still get what they ask for).
    algorithm : {"gauss-seidel", "jacobi"}
        Communication scheme (docs/master.md: "Gauss-Seidel", "Jacobi", and their delays).
    output_csv : path-like, optional
        CSV of the recorded columns, streamed while the run goes (format in
        :mod:`auvcosim.master.result`) with a JSON sidecar; a run that does
        not complete leaves ``<stem>.partial.csv`` (and ``.partial.json``).
    progress : callable, optional
        Called with the completed fraction (0..1), at most about 100 times.
    logger : logging.Logger, optional
        Receives the FMUs' log messages (prefixed with the component name) and
        a summary line.
    parameters : dict, optional
        ``component.variable -> value`` applied after the parameter set.
    observers : sequence of Observer
        Watch the run (:mod:`auvcosim.master.observers`).
    keep : bool
        Keep the recorded rows in memory (``Result.data``); False keeps
        nothing, e.g. when they stream to ``output_csv``.
    temp_dir : path-like, optional
        Parent of the temporary folders (all removed before returning).
    call : {"auto", "release", "hold"}
        Calling convention (docs/master.md, "Calling convention").
    timeout : float, optional
        [s] wall-time limit of the run (docs/master.md, "Time limit");
        None: no limit.
    strict : bool
        Gauss-Seidel: refuse cycles of direct feedthrough instead of
        delaying connections to break them (see :mod:`.plan`).
    kernel : bool
        False keeps the steps on the Python loop even where every FMU is
        native (docs/master.md, "Kernel"; also ``AUVCOSIM_KERNEL=0``).

    Returns
    -------
    Result

    Raises
    ------
    InvalidSystemError
        Before anything runs, with every problem of the system and options.
    SimulationError
        If an FMU fails or initialization does not converge; ``.result``
        holds the partial result. :class:`SimulationTimeout` (also a
        ``TimeoutError``) when the time limit stopped the run.
    Interrupted
        (a ``KeyboardInterrupt``; :class:`Terminated` for SIGTERM) when SIGINT
        or SIGTERM arrives during the run: the master takes it between FMU
        calls, observers are finished first with status "interrupted".
    ValueError
        For an unknown ``algorithm`` or a bad ``timeout``.

    Examples
    --------
    >>> r = simulate("build/ssp/heading.ssp", stop_time=10.0, record=["plant.psi"])   # doctest: +SKIP
    >>> r.time[-1]                                                                   # doctest: +SKIP
    10.0
    """
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm '{algorithm}' is not one of {', '.join(ALGORITHMS)}")
    try:
        sim = Simulator(path_or_system, temp_dir=temp_dir, logger=logger, call=call, kernel=kernel)
    except InvalidSystemError as exc:
        # the Simulator checked the system with its own defaults; list the problems with this run's options
        from .system import validate_system

        report = validate_system(
            path_or_system,
            temp_dir=temp_dir,
            parameter_set=parameter_set,
            algorithm=algorithm,
            start_time=start_time,
            stop_time=stop_time,
            step_size=step_size,
            output_interval=output_interval,
            record=record,
            strict=strict,
        )
        if report.problems:
            raise InvalidSystemError(report.problems, details=report.details, source=exc.source) from None
        raise
    with sim:
        return sim.run(
            parameter_set,
            parameters,
            start_time=start_time,
            stop_time=stop_time,
            step_size=step_size,
            output_interval=output_interval,
            record=record,
            algorithm=algorithm,
            output_csv=output_csv,
            progress=progress,
            observers=observers,
            keep=keep,
            timeout=timeout,
            strict=strict,
        )
