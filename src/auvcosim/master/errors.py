"""Exceptions raised by the co-simulation master.

Both subclass builtins so that callers may catch either the specific class or
the builtin (``ValueError`` for a system that cannot run, ``RuntimeError`` for a
run that failed).

Examples
--------
>>> err = InvalidSystemError(["connection 'a.y -> b.u': unknown component 'b'"])
>>> isinstance(err, ValueError), err.problems
(True, ["connection 'a.y -> b.u': unknown component 'b'"])
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

__all__ = ["InvalidSystemError", "SimulationError", "SimulationTimeout"]


class InvalidSystemError(ValueError):
    """A system that cannot be simulated, with every problem found.

    Parameters
    ----------
    problems : sequence of str
        One sentence per problem, each starting with the element it concerns
        (``file '...'``, ``component '...'``, ``connector 'comp.var'``,
        ``connection 'a.y -> b.u'``, ``parameter set '...'``, ...).
    source : str, optional
        The SSP/SSD that was checked, for the message.
    details : sequence of str, optional
        Longer explanations of some problems (e.g. every dependency pair of
        an algebraic loop), kept out of the message.

    Attributes
    ----------
    problems : list of str
        The problems, in the order they were found.
    details : list of str
    """

    def __init__(self, problems: Sequence[str], source: str | None = None, details: Sequence[str] = ()):
        self.problems = list(problems)
        self.details = list(details)
        self.source = source
        where = f" in {source}" if source else ""
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{len(self.problems)} problem(s){where}:\n{lines}")


class SimulationError(RuntimeError):
    """A run that stopped before its stop time.

    Parameters
    ----------
    message : str
        What happened, naming the component, the FMI function and the time.
    component : str or None
        Name of the component whose call failed (None if no single component
        is to blame).
    time : float or None
        Communication point [s] at which the failing call was made.
    status : str or None
        FMI status name of the failing call (``"fmi2Discard"``,
        ``"fmi2Error"``, ``"fmi2Fatal"``, ``"fmi2Pending"``), or None for a
        Python exception or a master-side failure (e.g. initialization that
        does not converge).
    fmu_log : list of str
        The log messages of ``component`` received during the run, oldest
        first (bounded, see :data:`auvcosim.master.instance.LOG_LIMIT`).
    result : Result or None
        The partial result, recorded up to the last completed step
        (``result.meta["partial"]`` is True).
    """

    def __init__(
        self,
        message: str,
        *,
        component: str | None = None,
        time: float | None = None,
        status: str | None = None,
        fmu_log: Sequence[str] = (),
        result: Any = None,
    ):
        super().__init__(message)
        self.component = component
        self.time = time
        self.status = status
        self.fmu_log = list(fmu_log)
        self.result = result


class SimulationTimeout(SimulationError, TimeoutError):
    """A run stopped by its wall-time limit (``timeout``); ``status`` is ``"timeout"``.

    ``component`` names the component whose call had still not returned a grace period after
    the limit (None when the run stopped between FMU calls, as a healthy run does, or an
    observer was running; docs/master.md, "Time limit").
    """
