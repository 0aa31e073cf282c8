"""One FMU instance kept across the runs of a Simulator: its state, log and bound FMI calls.

What differs between FMI versions is bound once per instance by :mod:`.fmi1`, :mod:`.fmi2` or
:mod:`.fmi3`; the instances of a Simulator are managed by :mod:`.pool`.
"""

from __future__ import annotations

import ctypes
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

from . import fmi1, fmi2, fmi3
from .fmitypes import STATUS_NAMES
from .fmuinfo import FmuInfo

__all__ = ["Instance", "LOG_LIMIT", "is_pythonfmu", "BINDINGS"]

LOG_LIMIT = 1000
"""Log messages kept per component (the most recent ones)."""

BINDINGS: dict[str, Any] = {"1.0": fmi1, "2.0": fmi2, "3.0": fmi3}
"""The module binding each FMI version."""


def is_pythonfmu(unzip_dir: Path) -> bool:
    """True for an FMU made with pythonfmu (its binary runs Python under the GIL)."""
    return (Path(unzip_dir) / "resources" / "slavemodule.txt").is_file()


class Instance:
    """One FMU instance, kept across the runs of a Simulator.

    Attributes
    ----------
    name : str
        Component name (also the FMI instance name).
    info : FmuInfo
    unzip_dir : Path
    holds_gil : bool
        Calls keep the GIL (``ctypes.PyDLL``) instead of releasing it.
    version : str
        ``"1.0"``, ``"2.0"`` or ``"3.0"``.
    state : str
        ``"none"`` (not instantiated), ``"instantiated"``, ``"initialized"``,
        ``"terminated"``, ``"error"`` (returned an error: only reset or free
        allowed) or ``"fatal"`` (returned fatal: no call allowed).
    fn : dict
        The master's calls by *role*, named after the FMI 2.0 function whose
        part they play (``"fmi2DoStep"``, ``"fmi2GetReal"``, ...) and taking
        its arguments; for FMI 1.0 and 3.0 they are adapters built once by
        :meth:`bind`; :attr:`names` gives the real function names for messages.
    """

    def __init__(self, index: int, name: str, info: FmuInfo, unzip_dir: Path, holds_gil: bool):
        self.index = index
        self.name = name
        self.info = info
        self.unzip_dir = Path(unzip_dir)
        self.holds_gil = holds_gil
        self.version = info.fmi_version
        self.fmu: Any = None
        self.c = None
        self.callbacks = None
        self.fn: dict[str, Callable] = {}
        self.raw: dict[str, Callable] = {}  # Get<family>/Set<family> as the FMU exports them
        # FMI 2.0 only: the hot loop's get/set/doStep, declared without argtypes (docs/master.md)
        self.hot: dict[str, Callable] = {}
        self.names: dict[str, str] = {}
        self.log: deque = deque(maxlen=LOG_LIMIT)
        self.state = "none"
        self.experiment = (0.0, 0.0)  # (start, stop) for versions that take them when initialization starts
        # FMI 3.0 fmi3DoStep's out-parameters, allocated once
        self.flags3 = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double())

    @property
    def binding(self) -> Any:
        """The module of this instance's FMI version (:mod:`.fmi1`, :mod:`.fmi2`, :mod:`.fmi3`)."""
        return BINDINGS.get(self.version, fmi2)

    def status_name(self, status: int) -> str:
        name = STATUS_NAMES.get(status, str(status))
        if self.version == "3.0":
            return name.replace("fmi2", "fmi3")
        return name.replace("fmi2", "fmi") if self.version == "1.0" else name

    def function(self, lib, symbol: str, argtypes=None, restype: Any = False):
        """``symbol`` from ``lib`` with fmpy's argument types, or the ones given (ABI-equal ones)."""
        ref = getattr(self.fmu.dll, symbol)  # fmpy declared argtypes/restype on these
        f = getattr(lib, symbol) if lib is not self.fmu.dll else ref
        if f is not ref or argtypes is not None or restype is not False:
            if f is ref:  # never change fmpy's own object
                f = getattr(ctypes.CDLL(None, handle=self.fmu.dll._handle), symbol)
            f.argtypes = ref.argtypes if argtypes is None else argtypes
            f.restype = ref.restype if restype is False else restype
        return f

    def bind(self) -> None:
        """Function objects for the master's calls (see :attr:`fn`)."""
        assert self.fmu is not None
        lib = ctypes.PyDLL(None, handle=self.fmu.dll._handle) if self.holds_gil else self.fmu.dll
        self.binding.bind(self, lib)

    def accessor(self, op: str, family: str, n_values: int) -> Callable:
        """``f(c, vr, nvr, values)`` getting or setting ``family``; FMI 3.0's ``nValues`` bound in."""
        if self.version == "3.0":
            return fmi3.accessor(self, op, family, n_values)
        return self.raw[f"{op}{family}"]
