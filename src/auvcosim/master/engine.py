"""A fixed-step co-simulation master for SSP systems of FMI 1.0, 2.0 and 3.0 CS FMUs, built on fmpy.

:class:`~auvcosim.master.simulator.Simulator` loads an SSP (see
:mod:`auvcosim.master.ssd`) and checks it (:mod:`auvcosim.master.validate`);
this module runs it: it instantiates every component with fmpy's
:class:`fmpy.fmi2.FMU2Slave` (:class:`fmpy.fmi1.FMU1Slave`,
:class:`fmpy.fmi3.FMU3Slave` for the other versions) and steps them all with a
fixed base step ``h``, while observers (:mod:`auvcosim.master.observers`)
watch. It knows nothing about what the FMUs model. :func:`simulate` is one
Simulator, one run.

FMI versions
------------
The algorithms, checks, observers and error handling are the same for every
version; what differs is bound once per instance (:meth:`Instance.bind`), so
the stepping loop calls the same ``f(c, vr, n, values)`` and
``do_step(c, t, h, 1)`` for all:

- FMI 2.0: the functions themselves.
- FMI 1.0 CS: ``<modelIdentifier>_fmi*`` functions. There is no
  initialization mode: start values (parameters) are set after
  ``fmiInstantiateSlave``, ``fmiInitializeSlave(t0, stop)`` is called where
  FMI 2.0 components enter initialization mode, inputs are then propagated as
  for the others (they are inputs at ``t0``), and exiting initialization is a
  no-op. ``fmiBoolean`` is a C char (buffers of uint8). Logger messages are
  matched to their component by instance name. FMI 1.0 declares no output
  dependencies: outputs count as depending on every input.
- FMI 3.0 CS: ``fmi3InstantiateCoSimulation`` without event mode or early
  return, ``fmi3EnterInitializationMode(t0, stop)``; getters and setters take
  ``nValues``, bound per channel in a closure (a Python call more per FMI 3.0
  get/set than for FMI 2.0); ``fmi3DoStep``'s four out-parameters are
  preallocated once per instance, and ``terminateSimulation`` set by the FMU
  ends the run like a failed step, naming the component. Every FMI 3.0 type
  but Binary and Clock is transferred (Float64, Float32, Int8 ... UInt64 by
  their own functions; an Enumeration as Int64; Boolean as C ``bool``).
  Arrays are read and set whole (one value reference, ``size`` values); a
  connection names the whole array (to an array of the same size) or one
  element as ``name[i]`` (see :mod:`auvcosim.master.fmuinfo`); an input array
  whose elements are not all connected keeps its start values in the other
  elements, and all elements of one input array are set in one call.
  Converting between the types of a connection (Float64 -> Float32, Int32 ->
  Int8) is C's conversion (narrowing integers wrap).

pythonfmu and pythonfmu3 FMUs (``resources/slavemodule.txt``) are called
with the GIL kept (see "Calling convention" below), native ones with it
released, whatever their version.

Time
----
Communication points are ``t_k = t0 + k*h`` computed from the integer step
counter ``k`` (never by accumulating ``t += h``), for ``k = 0 .. N`` with
``N = (stop - t0)/h`` (an integer, or the system is invalid). With ``h = 0.1``
and ``stop = 1.0`` there are 11 communication points and the last is exactly
``1.0``.

Initialization
--------------
For every component, in SSD order: instantiate, or reset an instance kept
from an earlier run (with a logger that stores the FMU's messages per
component), ``fmi2SetupExperiment(t0, stop)``, set the parameter values of
the selected parameter set and the run's overrides (one batched call per
type), then ``fmi2EnterInitializationMode`` and set the input values they
give (FMI 2.0 allows inputs to be set from initialization mode on; a
connected input is overwritten by its source). Values are then propagated through the
connections until consistent: read all outputs, transform, set all inputs,
repeated until an iteration changes no input (at most ``n_components + 2``
iterations, else :class:`SimulationError`). Then
``fmi2ExitInitializationMode`` for every component, and outputs are read
again and passed on (Jacobi: one transfer, as libcosim does; Gauss-Seidel:
the ordered pass at ``t0`` described below). The first recorded row, at
``t0``, follows this.

Gauss-Seidel (``algorithm="gauss-seidel"``, the default)
---------------------------------------------------------
At each communication point ``t_k`` all FMUs are at ``t_k``. The master
makes the set and get calls of :attr:`Plan.schedule
<auvcosim.master.plan.Plan.schedule>`, a topological order of the graph of
variables (see :mod:`auvcosim.master.plan`): every input is set from its
source's output read at ``t_k`` before any output that depends on it is read,
so outputs with feedthrough already reflect the new inputs. Usually each
component is visited once, in a topological order of components: its inputs
fed by components earlier in the order are set, then its outputs are read;
inputs fed by components later in the order (necessarily inputs on which no
connected output depends, e.g. a plant's actuator input in a loop) are set
after the pass, and recorded outputs that depend on them are read after that.
A component that feeds another and is fed back by it without an algebraic
loop (a guidance whose setpoint output feeds a controller, whose output comes
back for another output of the guidance) is visited twice: set some inputs,
read the outputs that depend on nothing else, later set the other inputs and
read the outputs that depend on them, as FMI 2.0 allows before
``fmi2DoStep``. Then every FMU steps from ``t_k`` to ``t_{k+1}``. Every value
an FMU uses over ``[t_k, t_{k+1})`` is therefore the one at ``t_k``: **no
connection adds a delay**. A sampled-data loop plant (no feedthrough) ->
actuator (feedthrough) -> controller (feedthrough) -> plant applies
``u(t_k) = C(A(y(t_k)))`` over ``[t_k, t_{k+1})``, as a zero-order-hold
digital controller would. A cycle of variables (an output that depends,
through connections and feedthrough, on itself) is an algebraic loop: by
default Gauss-Seidel delays connections by one step to break it, as classical
Gauss-Seidel masters do, and says which (``Result.meta["delayed"]`` and
``warnings``; choice in :func:`auvcosim.master.plan.choose_delayed`); with
``strict=True`` it is refused before the run.

Jacobi (``algorithm="jacobi"``, libcosim's fixed-step algorithm)
-----------------------------------------------------------------
At each macro step, every FMU steps from ``t_k`` to ``t_{k+1}`` with the
inputs set at ``t_k``; then all outputs are read and all inputs set from
them (in the order of libcosim: step all, then transfer). Inputs over
``[t_k, t_{k+1})`` are the sources' outputs read at ``t_k``, i.e. after the
sources' previous step. An FMU without feedthrough (an integrator) reports
its own state at ``t_{k+1}`` after its step, so a connection from it adds no
delay; an FMU with feedthrough reports at ``t_{k+1}`` the output computed
from its inputs at ``t_k``, so **each feedthrough component adds one step of
delay** to the signal through it. For the loop above, the controller output
applied over ``[t_k, t_{k+1})`` is ``C(A(y(t_{k-2})))`` for ``k >= 2``: two
steps of delay (one for the actuator, one for the controller) that
Gauss-Seidel does not have. Algebraic loops are allowed (the delay breaks
them).

Multi-rate
----------
A component with ``osp:StepSizeHint = m*h`` (its decimation factor ``m``, an
integer) steps only at macro steps ``k`` with ``k % m == 0``, from ``t_k``
with step ``m*h`` (the last step is shortened to end at the stop time if
``N`` is not a multiple of ``m``). Its inputs are set only at its own
communication points ``t_k`` (sample and hold) and its outputs are read only
there, i.e. after its step ending at ``t_k``; other components see those
outputs held until its next communication point. In Gauss-Seidel a slow
component's operations in the schedule are made only at its communication
points (the others' keep their order); in Jacobi its outputs are read when
its step ends and its inputs set when its next step begins, which is
libcosim's rule whenever one of two connected components' steps divides the
other's (libcosim transfers only at multiples of the least common multiple of
the two factors).

Cost per step
-------------
Value references are batched per component and type: one ``fmi2SetReal``
and one ``fmi2GetReal`` per component per step (plus Integer, Boolean,
String families only if used), and only for variables that are connected or
captured. In Gauss-Seidel it is one call per type for each operation of the
schedule: a component fed both by components before and after it in the
order gets two set calls, one with captured outputs that depend on the late
inputs gets two get calls, and a component visited twice gets two of each
(also at steps where the component between its two visits does not
communicate). The calls are made directly on ctypes function pointers with
preallocated arrays, so no Python wrapper runs per call (FMI 3.0 getters and
setters excepted, see above); which calls are made and which components step
at each macro step is computed once per phase of the rate pattern and compiled
into two straight-line Python functions (:func:`_compile_phase`: the calls and
element copies written out, every object a local), so the loop itself does no
per-call unpacking; on the heading system this cut the master's own share of a
macro step from about 4 us (7 %) to about 1 us (2 %) (``benchmarks/bench_heading.py``).

In those compiled functions, an FMI 2.0 FMU's get, set and doStep functions are
called through a second ctypes object of the same symbol declared without
``argtypes`` (:attr:`Instance.hot`), with every argument already a ctypes
object of the exact C type (``c_void_p`` instance, ``c_uint``/``c_double``/
``c_int`` arrays, ``c_size_t`` count, ``c_double`` times): ctypes then passes
them as they are instead of converting each through the declared types, which
costs 150-250 ns per call instead of 370-450 ns (13 calls per macro step of
the heading system). The values passed are the same bits; every other call
(set-up, initialization, the observers' and the error path's reads) keeps the
declared types.

Calling convention: a pythonfmu FMU (``resources/slavemodule.txt``) runs
Python code under the GIL in every call, so its functions are called through
``ctypes.PyDLL`` (the GIL is kept across the call instead of released and
re-acquired twice). Any other (native) FMU is called through ``ctypes.CDLL``,
which releases the GIL: a native FMU that runs long lets other Python
threads go on, and one that calls back into Python from a thread of its own
(a logger callback, say) does not deadlock. ``Simulator(call="release")``
forces CDLL for every FMU.

Observers
---------
Captured values (the caller's ``record`` columns and every observer's
variables) are copied, as the raw bytes of the value buffers, into one row
buffer at the communication points that some consumer wants (every
``gcd`` of the intervals); every :data:`CHUNK_ROWS` rows (and at the end)
the chunk is handed to each observer (:mod:`.observers`) and dropped, so
memory does not grow with the run. Recording to memory, streaming to a CSV
and metrics are all observers; the loop itself does not change with them.

Instances
---------
A :class:`~auvcosim.master.simulator.Simulator` keeps its FMU instances from
one run to the next: a later run calls ``fmi2Reset`` on each (or instantiates
again one that cannot be reset) instead of ``fmi2FreeInstance`` and
``fmi2Instantiate``. Each run ends with ``fmi2Terminate`` (unless the FMU
returned fmi2Error); instances are freed when the Simulator is closed.

Failures
--------
Every FMI status is checked; anything but ``fmi2OK`` or ``fmi2Warning`` (or a
Python exception) stops the run: every observer is finished with the
outcome, and :class:`SimulationError` is raised with the component, time,
status, the FMU's log and the partial result (rows up to the last completed
step). A CSV being written is finished as ``<stem>.partial.csv`` with its sidecar saying why. After
``fmi2Fatal`` FMI 2.0 allows no further call to any instance of that FMU,
``fmi2FreeInstance`` included (pythonfmu FMUs corrupt the heap if freed
then): such instances are left loaded for the rest of the process, named in
``result.meta["warnings"]``, and a later run of the same Simulator refuses to
start (:attr:`Simulator.usable` is False).

Interruptions (SIGINT, SIGTERM)
-------------------------------
Ctrl-C raises KeyboardInterrupt in the main thread; during a run started from the main thread,
SIGTERM raises :class:`Terminated` (a KeyboardInterrupt) the same way, unless the program has
its own SIGTERM handler. Either one ends the run at the next Python bytecode of the engine (a
call into an FMU finishes first): every observer is finished with status "interrupted" (a CSV is
closed as partial), instances are terminated, temporary folders removed, and the exception
propagates (the CLI exits with 128 + the signal number: 130, 143).

Time limit (``timeout``)
------------------------
A watchdog thread waits ``timeout`` seconds of wall time; nothing is done per step. At the
limit it finds, from the engine thread's frames (``sys._current_frames()``), the component and
FMI function being called, and raises an exception asynchronously in the engine's thread. What
happens then depends on where that thread is:

- in Python code (the engine, an observer, or a pythonfmu FMU's Python code, which releases
  the GIL at regular intervals): the exception strikes at the next bytecode. In the engine or an
  observer the run ends as a failed one, with status "timeout"; inside a pythonfmu FMU, pythonfmu
  turns it into fmi2Fatal, so that FMU is treated as fatal (not freed, the Simulator is no longer
  usable). :class:`SimulationTimeout` is raised with the component and the partial result.
- in native code that released the GIL (a native FMU called through CDLL, or ``time.sleep``
  inside an FMU): a C call cannot be interrupted. After :data:`TIMEOUT_GRACE` the watchdog hands
  the rows captured so far to the observers, finishes them with status "timeout" (a CSV is
  written as partial, naming the component), removes the temporary folders, prints one line on
  stderr and ends the process with :data:`EXIT_TIMEOUT` (124). The stuck call is abandoned; the
  in-memory result is lost with the process.
- in native code that holds the GIL (a native FMU forced to ``call="hold"``): no Python thread
  can run. :data:`HARD_EXIT_MARGIN` later, :mod:`faulthandler` prints every thread's traceback
  (the engine's frame names the line) and ends the process with status 1; the CSV being written
  stays under its temporary name and is recognised as an orphan by the next run (see
  :mod:`.procs`).

The limit covers instantiation, initialization, the steps and the observers' ``rows`` calls;
the observers' ``finish`` calls come after it.

Logging
-------
Each instance gets ``loggingOn=True`` and a logger callback that stores its
messages (the last :data:`LOG_LIMIT` per component, in ``Result.fmu_log``
and ``SimulationError.fmu_log``) and forwards them to ``logger``. Messages
are kept as the FMU sent them: the printf arguments of the C signature
cannot be received through ctypes, and fmpy's native formatting proxy is not
used because it crashes on a plain ``%`` in a message.
"""

from __future__ import annotations

import contextlib
import ctypes
import faulthandler
import itertools
import linecache
import logging
import math
import os
import re
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from ctypes import c_char_p, c_double, c_int, c_uint
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import calloc, free
from fmpy.fmi1 import (
    FMU1Slave,
    fmi1CallbackAllocateMemoryTYPE,
    fmi1CallbackFreeMemoryTYPE,
    fmi1CallbackFunctions,
    fmi1CallbackLoggerTYPE,
)
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Slave, fmi3IntermediateUpdateCallback, fmi3LogMessageCallback

from .errors import SimulationError, SimulationTimeout
from .fmuinfo import FmuInfo
from .observers import CsvRecorder, MemoryRecorder, Observer, RunInfo, RunOutcome
from .plan import Endpoint, Op, Plan, family_of, read_variables
from .result import Result

__all__ = ["simulate", "LOG_LIMIT", "CHUNK_ROWS", "CALL_CONVENTIONS", "EXIT_TIMEOUT", "Terminated"]

LOG_LIMIT = 1000
"""Log messages kept per component (the most recent ones)."""

CHUNK_ROWS = 4096
"""Captured rows buffered before they are handed to the observers (bounds memory per run)."""

PROGRESS_CALLS = 100
CALL_CONVENTIONS = ("auto", "release", "hold")

STATUS_NAMES = {
    0: "fmi2OK",
    1: "fmi2Warning",
    2: "fmi2Discard",
    3: "fmi2Error",
    4: "fmi2Fatal",
    5: "fmi2Pending",
    6: "fmi2OK with terminateSimulation=true (the FMU asks to end the simulation)",
}
_LOG_LEVELS = {0: logging.INFO, 1: logging.WARNING, 2: logging.ERROR, 3: logging.ERROR, 4: logging.CRITICAL}
_FMI_ERROR, _FMI_FATAL = 3, 4
# buffer type of each get/set family (plan.family_of): FMI 2.0, FMI 1.0 (Boolean is a C char), FMI 3.0
_CTYPES: dict[str, Any] = {
    "Real": c_double,
    "Integer": c_int,
    "Boolean": c_int,
    "String": c_char_p,
    "fmi1Boolean": ctypes.c_uint8,
    "Float64": c_double,
    "Float32": ctypes.c_float,
    "Int8": ctypes.c_int8,
    "UInt8": ctypes.c_uint8,
    "Int16": ctypes.c_int16,
    "UInt16": ctypes.c_uint16,
    "Int32": ctypes.c_int32,
    "UInt32": ctypes.c_uint32,
    "Int64": ctypes.c_int64,
    "UInt64": ctypes.c_uint64,
    "fmi3Boolean": ctypes.c_bool,
    "fmi3String": c_char_p,
}
_BOOLEAN_FAMILIES = ("Boolean", "fmi1Boolean", "fmi3Boolean")
_NUMPY = {f: ("?" if f in _BOOLEAN_FAMILIES else np.dtype(t).str) for f, t in _CTYPES.items() if t is not c_char_p}
_KIND = {f: ("b" if f in _BOOLEAN_FAMILIES else np.dtype(t).kind) for f, t in _CTYPES.items() if t is not c_char_p}
# the FMI function that gets/sets a family, per FMI version
_FAMILY_SYMBOL = {"fmi1Boolean": "Boolean", "fmi3Boolean": "Boolean", "fmi3String": "String"}

# Kept alive for the whole process: FMUs may call them until freed.
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)
_ALLOCATE1 = fmi1CallbackAllocateMemoryTYPE(calloc)
_FREE1 = fmi1CallbackFreeMemoryTYPE(free)
_NO_INTERMEDIATE_UPDATE = fmi3IntermediateUpdateCallback()  # NULL
_LEAKED: list[tuple] = []  # instances that may not be freed (fmi2Fatal), kept with their callbacks

# The FMI functions the engine calls through its own ctypes function objects.
_FUNCTIONS = (
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2FreeInstance",
    "fmi2DoStep",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
)


class _CallFailed(Exception):
    """An FMI call returned a status other than OK/Warning (internal)."""

    def __init__(self, component: str, function: str, status: int):
        super().__init__(component, function, status)
        self.component, self.function, self.status = component, function, status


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
        The engine's calls by *role*, named after the FMI 2.0 function whose
        part they play (``"fmi2DoStep"``, ``"fmi2GetReal"``, ...) and taking
        its arguments; for FMI 1.0 and 3.0 they are adapters built once by
        :meth:`bind` (see the module docstring); :attr:`names` gives the real
        function names for messages.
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
        # FMI 2.0 only: the hot loop's get/set/doStep, declared without argtypes (module docstring)
        self.hot: dict[str, Callable] = {}
        self.names: dict[str, str] = {}
        self.log: deque = deque(maxlen=LOG_LIMIT)
        self.state = "none"
        self.experiment = (0.0, 0.0)  # (start, stop) for versions that take them when initialization starts
        # FMI 3.0 fmi3DoStep's out-parameters, allocated once
        self._flags = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double())

    def status_name(self, status: int) -> str:
        name = STATUS_NAMES.get(status, str(status))
        if self.version == "3.0":
            return name.replace("fmi2", "fmi3")
        return name.replace("fmi2", "fmi") if self.version == "1.0" else name

    def _function(self, lib, symbol: str, argtypes=None, restype: Any = False):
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
        """Function objects for the engine's calls (see :attr:`fn`)."""
        assert self.fmu is not None
        lib = ctypes.PyDLL(None, handle=self.fmu.dll._handle) if self.holds_gil else self.fmu.dll
        if self.version == "1.0":
            self._bind1(lib)
        elif self.version == "3.0":
            self._bind3(lib)
        else:
            self._bind2(lib)

    def _bind2(self, lib) -> None:
        fns = {}
        for role in _FUNCTIONS:
            fns[role] = self._function(lib, role)
            self.names[role] = role
        for family in ("Real", "Integer", "Boolean", "String"):
            self.raw[f"Get{family}"], self.raw[f"Set{family}"] = fns[f"fmi2Get{family}"], fns[f"fmi2Set{family}"]
        self.fn = fns
        # a separate function object of the same symbol (changing argtypes on one does not touch
        # the other): called only with arguments of the exact C types, see the module docstring
        unchecked_lib = (ctypes.PyDLL if self.holds_gil else ctypes.CDLL)(None, handle=self.fmu.dll._handle)
        self.hot = {}
        for role in ("fmi2DoStep", *(f"fmi2{op}{f}" for op in ("Get", "Set") for f in ("Real", "Integer", "Boolean"))):
            f = getattr(unchecked_lib, role)
            f.restype = c_int
            self.hot[role] = f

    def _bind1(self, lib) -> None:
        mid = self.info.model_identifier + "_fmi"
        vp, u8, d = ctypes.c_void_p, ctypes.c_uint8, c_double
        init = self._function(lib, mid + "InitializeSlave", [vp, d, u8, d], c_int)  # fmpy 0.3.32 says char*
        do_step = self._function(lib, mid + "DoStep", [vp, d, d, u8], c_int)

        def setup(c, tol_defined, tol, t0, stop_defined, stop):
            self.experiment = (t0, stop)
            return 0

        def enter(c):
            return init(c, self.experiment[0], 1, self.experiment[1])

        fns: dict[str, Callable] = {
            "fmi2SetupExperiment": setup,
            "fmi2EnterInitializationMode": enter,
            "fmi2ExitInitializationMode": lambda c: 0,
            "fmi2Terminate": self._function(lib, mid + "TerminateSlave", restype=c_int),
            "fmi2Reset": self._function(lib, mid + "ResetSlave", restype=c_int),
            "fmi2FreeInstance": self._function(lib, mid + "FreeSlaveInstance", restype=None),
            "fmi2DoStep": do_step,
        }
        self.names = {
            "fmi2SetupExperiment": "(none in FMI 1.0)",
            "fmi2EnterInitializationMode": "fmiInitializeSlave",
            "fmi2ExitInitializationMode": "(none in FMI 1.0)",
            "fmi2Terminate": "fmiTerminateSlave",
            "fmi2Reset": "fmiResetSlave",
            "fmi2FreeInstance": "fmiFreeSlaveInstance",
            "fmi2DoStep": "fmiDoStep",
        }
        for family in ("Real", "Integer", "fmi1Boolean", "String"):
            base = _FAMILY_SYMBOL.get(family, family)
            for op in ("Get", "Set"):
                argtypes = None
                if family == "fmi1Boolean":
                    argtypes = [vp, ctypes.POINTER(c_uint), ctypes.c_size_t, ctypes.POINTER(u8)]
                f = self._function(lib, f"{mid}{op}{base}", argtypes, c_int)
                f.__name__ = f"fmi{op}{base}"
                self.raw[f"{op}{family}"] = f
                fns[f"fmi2{op}{family}"] = f
                self.names[f"fmi2{op}{family}"] = f"fmi{op}{base}"
        self.fn = fns

    def _bind3(self, lib) -> None:
        enter = self._function(lib, "fmi3EnterInitializationMode")
        do_step = self._function(lib, "fmi3DoStep")
        event, terminate, early, last = self._flags
        e_ref, t_ref, r_ref, l_ref = (
            ctypes.byref(event),
            ctypes.byref(terminate),
            ctypes.byref(early),
            ctypes.byref(last),
        )

        def setup(c, tol_defined, tol, t0, stop_defined, stop):
            self.experiment = (t0, stop)
            return 0

        def enter_init(c):
            return enter(c, False, 0.0, self.experiment[0], True, self.experiment[1])

        def step3(c, t, h, flag):
            status = do_step(c, t, h, True, e_ref, t_ref, r_ref, l_ref)
            if status <= 1 and terminate.value:
                return _TERMINATE_REQUESTED
            return status

        step3.__name__ = "fmi3DoStep"
        fns: dict[str, Callable] = {
            "fmi2SetupExperiment": setup,
            "fmi2EnterInitializationMode": enter_init,
            "fmi2ExitInitializationMode": self._function(lib, "fmi3ExitInitializationMode"),
            "fmi2Terminate": self._function(lib, "fmi3Terminate"),
            "fmi2Reset": self._function(lib, "fmi3Reset"),
            "fmi2FreeInstance": self._function(lib, "fmi3FreeInstance"),
            "fmi2DoStep": step3,
        }
        self.names = {
            "fmi2SetupExperiment": "(none in FMI 3.0)",
            "fmi2EnterInitializationMode": "fmi3EnterInitializationMode",
            "fmi2ExitInitializationMode": "fmi3ExitInitializationMode",
            "fmi2Terminate": "fmi3Terminate",
            "fmi2Reset": "fmi3Reset",
            "fmi2FreeInstance": "fmi3FreeInstance",
            "fmi2DoStep": "fmi3DoStep",
        }
        for family in [f for f in _CTYPES if f[0].isupper() and f not in ("Real", "Integer", "Boolean", "String")] + [
            "fmi3Boolean",
            "fmi3String",
        ]:
            base = _FAMILY_SYMBOL.get(family, family)
            for op in ("Get", "Set"):
                f = self._function(lib, f"fmi3{op}{base}")
                self.raw[f"{op}{family}"] = f
                self.names[f"fmi2{op}{family}"] = f"fmi3{op}{base}"
        self.fn = fns

    def accessor(self, op: str, family: str, n_values: int) -> Callable:
        """``f(c, vr, nvr, values)`` getting or setting ``family``; FMI 3.0's ``nValues`` bound in."""
        raw = self.raw[f"{op}{family}"]
        if self.version != "3.0":
            return raw

        def call(c, vr, nvr, values, _f=raw, _n=n_values):
            return _f(c, vr, nvr, values, _n)

        call.__name__ = self.names[f"fmi2{op}{family}"]
        return call


_TERMINATE_REQUESTED = 6  # fmi3DoStep succeeded with terminateSimulation set (not an FMI status)


def _log_handler(by_env: dict[int, Instance], logger: logging.Logger | None, by_name: dict | None = None):
    """The logger callback of a Simulator: store each message with its component, forward it to ``logger``.

    FMI 2.0 passes our ``componentEnvironment`` (the instance's index + 1) first; FMI 1.0 passes
    the component pointer, so the instance is found by its name.
    """

    def on_log(env, instance_name, status, category, message):
        # Called from C: must never raise. The message is the FMU's text as sent; printf
        # arguments cannot be received through ctypes, and fmpy's native formatting proxy
        # crashes on a plain '%' in a message, which pythonfmu FMUs send (see docs/interop.md).
        try:
            inst = by_env.get(env)
            if inst is None and by_name is not None and instance_name:
                inst = by_name.get(instance_name.decode("utf-8", "replace"))
            text = (message or b"").decode("utf-8", "replace")
            cat = (category or b"").decode("utf-8", "replace")
            line = f"{inst.status_name(status) if inst else STATUS_NAMES.get(status, status)} [{cat}] {text}"
            if inst is not None:
                inst.log.append(line)
            if logger is not None:
                name = inst.name if inst is not None else (instance_name or b"?").decode("utf-8", "replace")
                logger.log(_LOG_LEVELS.get(status, logging.ERROR), "%s: %s", name, line)
        except Exception:  # noqa: BLE001 - an exception here would be lost inside ctypes
            pass

    return on_log


def _log_handler3(by_env: dict[int, Instance], logger: logging.Logger | None):
    """fmi3LogMessageCallback: (instanceEnvironment, status, category, message)."""
    inner = _log_handler(by_env, logger)

    def on_log3(env, status, category, message):
        inner(env, None, status, category, message)

    return on_log3


class InstancePool:
    """The instances of one Simulator, and what may still be called on them."""

    def __init__(
        self,
        names: Sequence[str],
        infos: dict[str, FmuInfo],
        dirs: dict[str, Path],
        logger: logging.Logger | None,
        call: str = "auto",
    ):
        if call not in CALL_CONVENTIONS:
            raise ValueError(f"call = {call!r} is not one of {', '.join(CALL_CONVENTIONS)}")
        self.instances: dict[str, Instance] = {}
        for i, n in enumerate(names):
            holds = call == "hold" or (call == "auto" and is_pythonfmu(dirs[n]))
            self.instances[n] = Instance(i, n, infos[n], dirs[n], holds)
        self.by_env = {inst.index + 1: inst for inst in self.instances.values()}
        # a closure over the instances, not over a run: an instance that cannot be freed then keeps
        # only this small mapping alive
        self.log_callback = fmi2CallbackLoggerTYPE(_log_handler(self.by_env, logger))
        by_name = {inst.name: inst for inst in self.instances.values()}
        self.log_callback1 = fmi1CallbackLoggerTYPE(_log_handler(self.by_env, logger, by_name))
        self.log_callback3 = fmi3LogMessageCallback(_log_handler3(self.by_env, logger))
        self.dead_fmus: set[Path] = set()  # FMU files that returned fmi2Fatal: no further call at all

    @property
    def usable(self) -> bool:
        return not self.dead_fmus

    def prepare(self, inst: Instance, t0: float) -> None:
        """Bring ``inst`` to the instantiated state: reset it, or instantiate it (again)."""
        inst.log.clear()
        if inst.state in ("initialized", "terminated", "error", "instantiated") and inst.c is not None:
            status = inst.fn["fmi2Reset"](inst.c)
            if status <= 1:
                inst.state = "instantiated"
                return
            inst.log.append(f"master: fmi2Reset returned {STATUS_NAMES.get(status, status)}; instantiating again")
            self._free(inst)
        if inst.state == "none":
            self._instantiate(inst, t0)

    def _instantiate(self, inst: Instance, t0: float) -> None:
        info = inst.info
        kwargs = dict(
            guid=info.guid,
            unzipDirectory=str(inst.unzip_dir),
            modelIdentifier=info.model_identifier,
            instanceName=inst.name,
        )
        function = {"1.0": "fmiInstantiateSlave", "3.0": "fmi3InstantiateCoSimulation"}.get(
            inst.version, "fmi2Instantiate"
        )
        fmu: Any = None
        try:
            if inst.version == "1.0":
                fmu = FMU1Slave(**kwargs)
                cb1 = fmi1CallbackFunctions()
                cb1.logger, cb1.allocateMemory, cb1.freeMemory = self.log_callback1, _ALLOCATE1, _FREE1
                inst.callbacks = cb1
                f = getattr(fmu.dll, info.model_identifier + "_fmiInstantiateSlave")
                component = f(
                    inst.name.encode("utf-8"),
                    info.guid.encode("utf-8"),
                    inst.unzip_dir.resolve().as_uri().encode("utf-8"),
                    b"application/x-fmu-sharedlibrary",
                    0.0,
                    b"\x00",
                    b"\x00",
                    cb1,
                    b"\x01",
                )
            elif inst.version == "3.0":
                fmu = FMU3Slave(**kwargs)
                inst.callbacks = self.log_callback3
                resources = os.path.join(str(inst.unzip_dir), "resources") + os.sep
                component = fmu.dll.fmi3InstantiateCoSimulation(
                    inst.name.encode("utf-8"),
                    info.guid.encode("utf-8"),
                    resources.encode("utf-8"),
                    False,
                    True,
                    False,
                    False,
                    None,
                    0,
                    ctypes.c_void_p(inst.index + 1),
                    self.log_callback3,
                    _NO_INTERMEDIATE_UPDATE,
                )
            else:
                fmu = FMU2Slave(**kwargs)
                cb = fmi2CallbackFunctions()
                cb.logger = self.log_callback
                cb.allocateMemory = _ALLOCATE
                cb.freeMemory = _FREE
                cb.componentEnvironment = inst.index + 1
                inst.callbacks = cb
                fmu.instantiate(callbacks=cb, loggingOn=True)
                component = fmu.component
            if not component:
                raise RuntimeError(f"{function} returned NULL")
        except Exception as exc:  # fmpy raises bare Exception when fmi2Instantiate returns NULL
            try:
                if fmu is not None:
                    fmu.freeLibrary()
            except Exception:  # noqa: BLE001
                pass
            inst.fmu = None
            log = list(inst.log)
            tail = f"; FMU log: {' | '.join(log[-3:])}" if log else ""
            raise SimulationError(
                f"component '{inst.name}': {function} failed ({exc}){tail}",
                component=inst.name,
                time=t0,
                fmu_log=log,
            ) from None
        inst.fmu = fmu
        inst.c = component
        inst.bind()
        inst.state = "instantiated"

    def end_run(self, failed: dict[str, int], warnings: list[str]) -> None:
        """After a run: terminate what may be terminated; note FMUs that returned fmi2Fatal."""
        newly_dead = set()
        for name, status in failed.items():
            inst = self.instances[name]
            if status == _FMI_FATAL:
                if inst.info.path not in self.dead_fmus:
                    newly_dead.add(inst.info.path)
                self.dead_fmus.add(inst.info.path)
            elif status == _FMI_ERROR:
                inst.state = "error"
        for inst in reversed(list(self.instances.values())):
            if inst.info.path in self.dead_fmus:
                if inst.info.path in newly_dead and inst.fmu is not None:
                    warnings.append(f"component '{inst.name}': not freed, its FMU returned fmi2Fatal")
                inst.state = "fatal"
                continue
            if inst.state == "initialized" and inst.c is not None:
                status = inst.fn["fmi2Terminate"](inst.c)
                if status > 1:
                    warnings.append(
                        f"component '{inst.name}': fmi2Terminate returned {STATUS_NAMES.get(status, status)}"
                    )
                    inst.state = "error"
                else:
                    inst.state = "terminated"

    def close(self) -> list[str]:
        """Free every instance except those of an FMU that returned fmi2Fatal; returns warnings.

        FMI 2.0 (section 2.1.3) forbids any further call to any instance of an FMU after
        fmi2Fatal; pythonfmu FMUs indeed corrupt the heap if freed then. Those instances and
        their library are left loaded for the rest of the process.
        """
        warnings = []
        for inst in reversed(list(self.instances.values())):
            if inst.fmu is None:
                continue
            if inst.info.path in self.dead_fmus:
                warnings.append(f"component '{inst.name}': not freed, its FMU returned fmi2Fatal")  # again
                _LEAKED.append((inst.fmu, inst.callbacks, self.log_callback))
                inst.fmu = None
                inst.c = None
                continue
            self._free(inst, warnings)
        return warnings

    def _free(self, inst: Instance, warnings: list[str] | None = None) -> None:
        fmu = inst.fmu
        try:
            if inst.c is not None:
                inst.fn["fmi2FreeInstance"](inst.c)
        except Exception as exc:  # noqa: BLE001 - free the others whatever happens
            if warnings is not None:
                warnings.append(f"component '{inst.name}': freeing failed ({exc!r})")
        finally:
            inst.c = None
            inst.fn = {}
            try:
                if fmu is not None:
                    fmu.freeLibrary()
            except Exception:  # noqa: BLE001
                pass
            inst.fmu = None
            inst.state = "none"


class _Channel:
    """A batch of value references of one type of one component, with its value buffer.

    Endpoints that are elements of one FMI 3.0 array share its value reference: the array is
    transferred whole (``size`` values) and each element endpoint is a position in the buffer
    (:attr:`pos`).
    """

    __slots__ = (
        "affine",
        "endpoints",
        "family",
        "get",
        "get_hot",
        "ident",
        "labels",
        "n",
        "n_values",
        "pos",
        "set",
        "set_hot",
        "values",
        "vr",
        "arrays",
    )

    def __init__(self, family: str, endpoints: Sequence[Endpoint], info: FmuInfo):
        self.family = family
        self.endpoints = list(endpoints)
        refs: list[int] = []
        offset: dict[str, int] = {}
        self.arrays: list[tuple[str, int]] = []  # (array variable, offset) of the arrays in the buffer
        total = 0
        for e in self.endpoints:
            var = e.variable
            key = var.parent or var.name
            if key not in offset:
                offset[key] = total
                refs.append(var.value_reference)
                size = info.variables[key].size if var.parent else 1
                if var.parent:
                    self.arrays.append((key, total))
                total += size
        self.pos = [offset[e.variable.parent or e.variable.name] + (e.variable.element or 0) for e in self.endpoints]
        self.n = len(refs)
        self.n_values = total
        self.vr = (c_uint * self.n)(*refs)
        self.values = (_CTYPES[family] * total)()
        self.ident: list[tuple] = []
        self.affine: list[tuple] = []
        self.labels: list[str | None] = [None] * total
        self.get: Any = None  # the bound get/set of this family
        self.set: Any = None
        self.get_hot: Any = None  # the same without argtypes (FMI 2.0), for the compiled phases
        self.set_hot: Any = None


def _prefill_arrays(ch: _Channel, info: FmuInfo) -> None:
    """Give the elements of an input array that no connection sets their start values (FMI 3.0 sets arrays whole)."""
    for array, at in ch.arrays:
        for var in info.variables.values():
            if var.parent == array and var.start is not None and var.element is not None:
                try:
                    value: Any = float(var.start) if var.type == "Real" else int(float(var.start))
                    if var.type == "Boolean":
                        value = var.start.strip().lower() in ("true", "1")
                    ch.values[at + var.element] = value
                except (TypeError, ValueError):
                    pass


class _Slot:
    """One instance's part in one run: decimation and buffers."""

    def __init__(self, inst: Instance, plan_component):
        self.inst = inst
        self.name = inst.name
        self.plan = plan_component
        self.m = plan_component.decimation
        self.gets: list[_Channel] = []
        self.sets: list[_Channel] = []

    @property
    def c(self):
        return self.inst.c

    # tuples used by the hot loop
    @staticmethod
    def get_ops(channels: list[_Channel]) -> tuple:
        return tuple((ch.get, ch.vr, ch.n, ch.values, ch.get_hot) for ch in channels)

    @staticmethod
    def set_ops(channels: list[_Channel]) -> tuple:
        return tuple((ch.set, ch.vr, ch.n, ch.values, tuple(ch.ident), tuple(ch.affine), ch.set_hot) for ch in channels)

    def step_op(self, dt: float) -> tuple:
        """``(name, c, fmi2DoStep, dt, unchecked doStep or None)`` of one step of this slot."""
        return (self.name, self.c, self.inst.fn["fmi2DoStep"], dt, self.inst.hot.get("fmi2DoStep"))


def _check(slot: _Slot, function: str, status: int) -> None:
    if status > 1:
        raise _CallFailed(slot.name, function, status)


class _Consumer:
    """An observer with the columns and interval it gets."""

    __slots__ = ("every", "names", "observer")

    def __init__(self, observer: Observer, names: tuple[str, ...], every: int):
        self.observer, self.names, self.every = observer, names, every


# ---------------------------------------------------------------------------- compiled phases

_PHASE_FILE = "<auvcosim phase {}>"
_PHASES = itertools.count()


def _compile_phase(comm: tuple, steps: tuple, gets_first: bool) -> tuple[Callable, Callable | None, list[str]]:
    """Straight-line Python functions making one phase's calls: ``comm()`` and ``step(t)``.

    ``comm`` entries are ``(name, c, set ops, get ops)`` (for each, the sets then the gets, or the
    gets first for Jacobi); ``steps`` entries ``(name, c, do_step, dt, unchecked do_step)``. Where
    an op carries an unchecked function (FMI 2.0, :attr:`Instance.hot`), it is called instead, with
    the component, count and times as ctypes objects of the exact C types. The generated code makes
    exactly the calls and element copies the tuples describe, in the same order and with the same
    floating-point operations (``a * x + b`` for linear transformations), with every object a local
    of the function (default arguments): no loops, no tuple unpacking per step. Each returns None,
    or ``(component, function, status)`` for the first call that fails. The source is registered
    in :mod:`linecache` (removed when the run ends) so that the time-limit watchdog reads, from
    the line being executed, which component and function are being called (a trailing comment).
    """
    consts: dict[int, str] = {}
    values: dict[str, Any] = {}

    def const(obj: Any) -> str:
        key = id(obj)
        if key not in consts:
            consts[key] = f"o{len(consts)}"
            values[consts[key]] = obj
        return consts[key]

    body: list[str] = []

    def call(component: str, fn: Any, args: str, label: str) -> None:
        f = const(fn)
        body.append(f"    st = {f}({args})  # {component}\t{label}")
        body.append(f"    if st > 1: return ({component!r}, {label!r}, st)")

    pointers: dict[int, ctypes.c_void_p] = {}

    def pointer(c: Any) -> str:
        # one c_void_p object per component (fmpy's component is a Python int)
        if id(c) not in pointers:
            pointers[id(c)] = ctypes.c_void_p(c)
        return const(pointers[id(c)])

    def emit_sets(name: str, cn: str, c: Any, sets: tuple) -> None:
        for fn, vr, nv, arr, ident, affine, hot in sets:
            a = const(arr)
            for di, sa, si in ident:
                body.append(f"    {a}[{di}] = {const(sa)}[{si}]")
            for di, sa, si, fa, fb in affine:
                body.append(f"    {a}[{di}] = {const(fa)} * {const(sa)}[{si}] + {const(fb)}")
            label = getattr(fn, "__name__", "set")
            if hot is None:
                call(name, fn, f"{cn}, {const(vr)}, {nv}, {a}", label)
            else:
                call(name, hot, f"{pointer(c)}, {const(vr)}, {const(ctypes.c_size_t(nv))}, {a}", label)

    def emit_gets(name: str, cn: str, c: Any, gets: tuple) -> None:
        for fn, vr, nv, arr, hot in gets:
            label = getattr(fn, "__name__", "get")
            if hot is None:
                call(name, fn, f"{cn}, {const(vr)}, {nv}, {const(arr)}", label)
            else:
                call(name, hot, f"{pointer(c)}, {const(vr)}, {const(ctypes.c_size_t(nv))}, {const(arr)}", label)

    for name, c, sets, gets in comm:
        cn = const(c)
        if gets_first:
            emit_gets(name, cn, c, gets)
            emit_sets(name, cn, c, sets)
        else:
            emit_sets(name, cn, c, sets)
            emit_gets(name, cn, c, gets)
    comm_body = body[:]
    body.clear()
    for name, c, do_step, dt, hot in steps:
        if hot is None:
            call(name, do_step, f"{const(c)}, t, {const(dt)}, 1", "fmi2DoStep")
        else:
            double = const(ctypes.c_double)
            call(name, hot, f"{pointer(c)}, {double}(t), {const(ctypes.c_double(dt))}, 1", "fmi2DoStep")
    step_body = body[:]
    files = []

    def build(kind: str, params: str, lines: list[str]) -> Callable:
        defaults = ", ".join(f"{k}={k}" for k in values)
        head = f"def {kind}({params}{', ' if params and defaults else ''}{defaults}):"
        source = "\n".join([head, *lines, "    return None", ""])
        filename = _PHASE_FILE.format(next(_PHASES))
        namespace: dict[str, Any] = dict(values)
        exec(compile(source, filename, "exec"), namespace)  # noqa: S102 - our own generated code
        linecache.cache[filename] = (len(source), None, source.splitlines(True), filename)
        files.append(filename)
        return namespace[kind]

    comm_fn = build("comm", "", comm_body)
    step_fn = build("step", "t", step_body) if steps else None
    return comm_fn, step_fn, files


# ---------------------------------------------------------------------------- signals and time limits

EXIT_TIMEOUT = 124
"""Exit status of a process ended because an FMU call into native code exceeded the time limit."""

TIMEOUT_GRACE = 2.0
"""[s] after the time limit, how long the engine may take to notice the interruption (Python code)
before the watchdog treats the call as stuck in native code."""

HARD_EXIT_MARGIN = 5.0
"""[s] after the grace period: faulthandler dumps every thread's traceback and ends the process,
for a call stuck in native code that also holds the GIL (the watchdog thread cannot run then)."""


class _Timeout(BaseException):
    """Raised asynchronously in the engine's thread when the time limit is reached (internal)."""


@dataclass
class _Where:
    """Where the engine's thread was when the time limit was reached."""

    component: str | None = None
    function: str | None = None
    step: int | None = None
    observer: str | None = None


_ENGINE_FILE = __file__


def _locate(frame) -> _Where:
    """Find the component and FMI function from the engine's frames (no per-step bookkeeping).

    Walks from the innermost frame outwards: an observer method on the way is named; a compiled
    phase (:func:`_compile_phase`) gives the component and FMI function from the comment of its
    current line; the stepping loop gives the step index ``k``; during initialization, the first
    frame of this module holding ``slot`` or ``inst`` gives the component and the function.
    """
    where = _Where()
    while frame is not None:
        code = frame.f_code
        try:
            local = frame.f_locals
        except Exception:  # noqa: BLE001
            local = {}
        me = local.get("self")
        if where.observer is None and isinstance(me, Observer) and code.co_filename != _ENGINE_FILE:
            where.observer = f"{type(me).__name__}.{code.co_name}"
        if code.co_filename.startswith("<auvcosim phase") and where.component is None:
            line = linecache.getline(code.co_filename, frame.f_lineno)
            if "#" in line:
                component, _, function = line.rsplit("#", 1)[1].strip().partition("\t")
                where.component, where.function = component, function
        elif code.co_filename == _ENGINE_FILE:
            if code.co_name in ("_run_gauss_seidel", "_run_jacobi"):
                k = local.get("k")
                where.step = k if isinstance(k, int) else None
                if where.observer is None and where.component is None:
                    pass  # between calls (recording, progress): no component to blame
                return where
            holder = local.get("slot") or local.get("inst")
            comp = getattr(holder, "name", None)
            if isinstance(comp, str) and where.component is None:
                line = linecache.getline(code.co_filename, frame.f_lineno)
                m = re.search(r"fmi2[A-Za-z]+", line)
                fn = local.get("fn")
                where.function = m.group(0) if m else getattr(fn, "__name__", None)
                where.component = comp
                return where
        frame = frame.f_back
    return where


def _timeout_reason(timeout: float | None, where: _Where | None, component: str | None, t: float) -> str:
    limit = f"the time limit of {timeout:g} s" if timeout is not None else "the time limit"
    if where is not None and where.observer is not None:
        return f"observer {where.observer} was still running at {limit} (t={t:.9g} s)"
    if component is not None:
        func = where.function if where is not None and where.function else "an FMI call"
        return f"component '{component}': {func} had not returned at {limit} (t={t:.9g} s)"
    return f"the run had not finished at {limit} (t={t:.9g} s)"


_SET_ASYNC_EXC = ctypes.pythonapi.PyThreadState_SetAsyncExc
_SET_ASYNC_EXC.argtypes = (ctypes.c_ulong, ctypes.py_object)
_SET_ASYNC_EXC.restype = ctypes.c_int
_CLEAR_ASYNC_EXC = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_ulong, ctypes.c_void_p)(
    ("PyThreadState_SetAsyncExc", ctypes.pythonapi)
)


class _Watchdog:
    """Wall-time limit of one run, at no per-step cost: a thread that waits, then interrupts.

    At the limit it locates the engine (:func:`_locate`) and raises :class:`_Timeout` in the
    engine's thread asynchronously. Python code (a pythonfmu FMU's, an observer's, the engine's)
    gets it at its next bytecode: the run ends with outcome "timeout" as any failed run does. If
    the engine has not noticed after :data:`TIMEOUT_GRACE`, it is blocked in native code that
    cannot be interrupted: :meth:`_Run.abandon` writes what can be written and ends the process.
    """

    def __init__(self, run: _Run, timeout: float):
        self.run = run
        self.timeout = float(timeout)
        self.fired = False
        self.where: _Where | None = None
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._target = threading.get_ident()
        self._thread = threading.Thread(target=self._watch, name="auvcosim-run-timeout", daemon=True)
        self._hard = False

    def start(self) -> None:
        try:
            faulthandler.dump_traceback_later(self.timeout + TIMEOUT_GRACE + HARD_EXIT_MARGIN, exit=True)
            self._hard = True
        except (RuntimeError, ValueError):  # e.g. no usable stderr
            self._hard = False
        self._thread.start()

    def stop(self) -> None:
        """End the watch; a pending asynchronous exception that has not struck yet is withdrawn."""
        with self._lock:
            if self._done.is_set():
                return
            self._done.set()
            if self.fired:
                _CLEAR_ASYNC_EXC(self._target, None)
        if self._hard:
            faulthandler.cancel_dump_traceback_later()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join()

    def _watch(self) -> None:
        if self._done.wait(self.timeout):
            return
        with self._lock:
            if self._done.is_set():
                return
            frame = sys._current_frames().get(self._target)
            self.where = _locate(frame)
            self.fired = True
            _SET_ASYNC_EXC(self._target, _Timeout)
        if self._done.wait(TIMEOUT_GRACE):
            return
        with self._lock:
            if self._done.is_set():
                return
        self.run.abandon(self.where)


class Terminated(KeyboardInterrupt):
    """SIGTERM received during a run: handled like Ctrl-C (an interrupted run).

    Attributes
    ----------
    signum : int
    """

    def __init__(self, signum: int):
        super().__init__(f"received {signal.Signals(signum).name}")
        self.signum = signum


def _raise_terminated(signum, frame):
    raise Terminated(signum)


@contextlib.contextmanager
def _sigterm_raises():
    """While a run goes, SIGTERM raises :class:`Terminated` in the main thread (as SIGINT raises
    KeyboardInterrupt), unless the program installed its own SIGTERM handler."""
    installed = False
    previous = None
    if threading.current_thread() is threading.main_thread():
        try:
            previous = signal.getsignal(signal.SIGTERM)
            if previous == signal.SIG_DFL:
                signal.signal(signal.SIGTERM, _raise_terminated)
                installed = True
        except (ValueError, OSError):
            installed = False
    try:
        yield
    finally:
        if installed:
            signal.signal(signal.SIGTERM, previous)


class _Run:
    """State of one simulation run (see the module docstring for the semantics)."""

    def __init__(
        self,
        plan: Plan,
        pool: InstancePool,
        observers: Sequence[Observer],
        logger: logging.Logger | None,
        progress: Callable[[float], None] | None,
        timeout: float | None = None,
        cleanups: Sequence[Callable[[], object]] = (),
    ):
        self.plan = plan
        self.pool = pool
        self.timeout = timeout
        self.cleanups = list(cleanups)  # called before the process ends on a native hang
        self.watchdog: _Watchdog | None = None
        self._started: list[Observer] = []
        self._finish_lock = threading.Lock()
        self._finished = False
        self._generated: list[str] = []  # linecache entries of the compiled phases of this run
        self.logger = logger
        self.progress = progress
        names = [c.name for c in plan.system.components]
        self.slots = [_Slot(pool.instances[n], plan.components[n]) for n in names]
        self.by_name = {s.name: s for s in self.slots}
        self.order = [self.by_name[n] for n in plan.order]
        self.ops: list[tuple[_Slot, str, list[_Channel]]] = []  # Gauss-Seidel: plan.schedule with its channels
        self.rec_views: list[memoryview] = []  # buffers copied, one after the other, into each row
        self.rec_bytes = bytearray()  # captured rows not yet handed to the observers, raw
        self.rows_done = 0  # rows already handed over
        self.row_dtype: np.dtype | None = None
        self.fields: dict[str, tuple[str, int, str]] = {}  # variable -> (row field, index in it, channel)
        self.capture = 0  # capture rows every `capture` steps (0: never)
        self.consumers: list[_Consumer] = []
        self.observers = list(observers)
        self.steps_done = 0
        self.failed: dict[str, int] = {}
        self.warnings: list[str] = []
        self.current_time = plan.start_time
        self.timing: dict[str, float] = {}  # [s] wall time of the phases of the run

    # ------------------------------------------------------------------ buffers

    def _build_buffers(self) -> None:
        plan = self.plan
        if plan.algorithm == "gauss-seidel":
            ops = list(plan.schedule)
        else:  # per component: read everything in one batch, set every connected input in one batch
            reads = read_variables(plan.links, plan.record)
            ops = []
            for slot in self.slots:
                mine = tuple(e for e in reads if e.component == slot.name)
                into = tuple(link for link in plan.links if link.target.component == slot.name)
                ops += ([Op(slot.name, "get", reads=mine)] if mine else []) + (
                    [Op(slot.name, "set", links=into)] if into else []
                )

        def by_family(items, channel_of) -> dict[str, list]:
            groups: dict[str, list] = {}
            for item in items:
                groups.setdefault(channel_of(item), []).append(item)
            return groups

        # one channel per op and type; reads first, so that every input can refer to its source's buffer
        out_pos: dict[tuple[str, str], tuple[_Channel, int]] = {}
        channels: list[list[_Channel]] = []
        for op in ops:
            chans = []
            if op.kind == "get":
                slot = self.by_name[op.component]
                for family, endpoints in by_family(op.reads, lambda e: e.channel).items():
                    ch = _Channel(family, endpoints, slot.inst.info)
                    slot.gets.append(ch)
                    chans.append(ch)
                    for i, e in enumerate(endpoints):
                        out_pos[(e.component, e.variable.name)] = (ch, ch.pos[i])
            channels.append(chans)

        in_pos: dict[tuple[str, str], tuple[_Channel, int]] = {}
        for op, chans in zip(ops, channels):
            if op.kind != "set":
                continue
            slot = self.by_name[op.component]
            for family, links in by_family(op.links, lambda link: link.target.channel).items():
                ch = _Channel(family, [link.target for link in links], slot.inst.info)
                _prefill_arrays(ch, slot.inst.info)
                slot.sets.append(ch)
                chans.append(ch)
                for i, link in enumerate(links):
                    src, si = out_pos[(link.source.component, link.source.variable.name)]
                    di = ch.pos[i]
                    in_pos[(op.component, link.target.variable.name)] = (ch, di)
                    ch.labels[di] = link.label
                    if link.factor == 1.0 and link.offset == 0.0:
                        ch.ident.append((di, src.values, si))
                    else:
                        ch.affine.append((di, src.values, si, link.factor, link.offset))
        if plan.algorithm == "gauss-seidel":
            self.ops = [(self.by_name[op.component], op.kind, chans) for op, chans in zip(ops, channels)]

        # capture: each row is the raw bytes of the buffers holding captured values
        buffers: dict[int, str] = {}
        names: list[str] = []
        formats: list[Any] = []
        offsets: list[int] = []
        offset = 0
        for e in plan.record:
            key = (e.component, e.variable.name)
            ch, idx = in_pos[key] if key in in_pos else out_pos[key]
            if id(ch.values) not in buffers:
                buffers[id(ch.values)] = f"b{len(buffers)}"
                self.rec_views.append(memoryview(ch.values).cast("B"))
                names.append(buffers[id(ch.values)])
                formats.append((np.dtype(_CTYPES[ch.family]), (ch.n_values,)))
                offsets.append(offset)
                offset += ctypes.sizeof(ch.values)
            self.fields[e.name] = (buffers[id(ch.values)], idx, e.channel)
        if offset == 0:  # rows without variables (an observer of time only): one pad byte counts them
            self._pad = (ctypes.c_char * 1)()
            self.rec_views.append(memoryview(self._pad).cast("B"))
            names, formats, offsets, offset = ["pad"], [np.uint8], [0], 1
        self.row_dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": offset})

    def _attach(self) -> list[_Consumer]:
        """Consumers of the captured rows, and the capture interval (gcd of theirs)."""
        every = self.plan.record_every
        consumers = []
        for ob in self.observers:
            wanted = int(ob.interval) if ob.interval else every
            if wanted < 1:
                raise ValueError(f"observer {type(ob).__name__}: interval {ob.interval!r} must be >= 1 step")
            consumers.append(_Consumer(ob, tuple(ob.variables), wanted))
        self.capture = math.gcd(*[c.every for c in consumers]) if consumers else 0
        self.consumers = consumers
        return consumers

    def _bind_functions(self) -> None:
        for slot in self.slots:
            inst = slot.inst
            for ch in slot.gets:
                ch.get = inst.accessor("Get", ch.family, ch.n_values)
                ch.get_hot = inst.hot.get(f"fmi2Get{ch.family}")
            for ch in slot.sets:
                ch.set = inst.accessor("Set", ch.family, ch.n_values)
                ch.set_hot = inst.hot.get(f"fmi2Set{ch.family}")

    # ------------------------------------------------------------------ rows to observers

    def _flush(self) -> None:
        """Hand the captured rows over to the observers and drop them."""
        assert self.row_dtype is not None
        n = len(self.rec_bytes) // self.row_dtype.itemsize
        if n == 0:
            return
        plan = self.plan
        k = (self.rows_done + np.arange(n, dtype=np.int64)) * self.capture
        t = plan.start_time + k.astype(float) * plan.base_step
        rows = np.frombuffer(bytes(self.rec_bytes), dtype=self.row_dtype, count=n)
        cache: dict[str, np.ndarray] = {}

        def column(name: str) -> np.ndarray:
            if name not in cache:
                field, idx, channel = self.fields[name]
                col = rows[field][:, idx]
                cache[name] = col.astype(bool) if channel in _BOOLEAN_FAMILIES else col.copy()
            return cache[name]

        done = self.rows_done
        self.rows_done += n  # handed over once, even if an observer raises below
        self.rec_bytes.clear()
        error: BaseException | None = None
        for cons in self.consumers:
            step = cons.every // self.capture
            first = (-done) % step  # first row of this chunk at a multiple of cons.every
            if first >= n:
                continue
            sel = slice(first, None, step)
            try:
                cons.observer.rows(k[sel], t[sel], {name: column(name)[sel] for name in cons.names})
            except BaseException as exc:  # the others still get the chunk (a CSV keeps its rows)
                error = error or exc
        if error is not None:
            raise error

    # ------------------------------------------------------------------ lifecycle

    def _apply_start_values(self, slot: _Slot, inputs: bool) -> None:
        """Set the run's values: parameters before initialization mode (``inputs=False``), inputs in it.

        FMI 2.0 lets a master set variables with ``initial`` exact or approx after instantiation and
        inputs from initialization mode on.
        """
        by_family: dict[str, list[tuple[int, object]]] = {}
        for var, value in slot.plan.start_values:
            if (var.causality == "input") != inputs:
                continue
            by_family.setdefault(family_of(var), []).append((var.value_reference, value))
        inst = slot.inst
        for family, items in by_family.items():
            n = len(items)
            vr = (c_uint * n)(*[v for v, _ in items])
            vals: Any
            if _CTYPES[family] is c_char_p:
                vals = (c_char_p * n)(*[str(x).encode("utf-8") for _, x in items])
            elif family in _BOOLEAN_FAMILIES:
                vals = (_CTYPES[family] * n)(*[1 if x else 0 for _, x in items])
            else:
                vals = (_CTYPES[family] * n)(*[x for _, x in items])
            setter = inst.accessor("Set", family, n)
            _check(slot, getattr(setter, "__name__", family), setter(slot.c, vr, n, vals))

    # ------------------------------------------------------------------ communication helpers

    def _transfer_all(self, compare: bool) -> list[str]:
        """Compute every input from its source (all groups); return labels of inputs that changed."""
        changed = []
        for slot in self.slots:
            for ch in slot.sets:
                vals = ch.values
                for i, sa, si in ch.ident:
                    new = sa[si]
                    if compare and vals[i] != new and not (new != new and vals[i] != vals[i]):
                        changed.append(ch.labels[i])
                    vals[i] = new
                for i, sa, si, a, b in ch.affine:
                    new = a * sa[si] + b
                    if compare and vals[i] != new and not (new != new and vals[i] != vals[i]):
                        changed.append(ch.labels[i])
                    vals[i] = new
        return changed

    def _get_all(self) -> None:
        for slot in self.slots:
            for ch in slot.gets:
                _check(slot, ch.get.__name__, ch.get(slot.c, ch.vr, ch.n, ch.values))

    def _set_all(self) -> None:
        for slot in self.slots:
            for ch in slot.sets:
                _check(slot, ch.set.__name__, ch.set(slot.c, ch.vr, ch.n, ch.values))

    def _initialize(self) -> None:
        plan = self.plan
        t0, stop = plan.start_time, plan.stop_time
        if not self.pool.usable:
            dead = sorted(
                self.by_name[n].name for n in self.by_name if self.by_name[n].inst.info.path in self.pool.dead_fmus
            )
            raise SimulationError(
                f"component '{dead[0]}': its FMU returned fmi2Fatal in an earlier run; FMI allows no further "
                "call to it in this process (start a new process)",
                component=dead[0],
                time=t0,
            )
        clock = time.perf_counter()
        for slot in self.slots:
            self.pool.prepare(slot.inst, t0)
        self.timing["instantiate_s"] = time.perf_counter() - clock
        clock = time.perf_counter()
        self._bind_functions()
        for slot in self.slots:
            fn = slot.inst.fn
            _check(slot, slot.inst.names["fmi2SetupExperiment"], fn["fmi2SetupExperiment"](slot.c, 0, 0.0, t0, 1, stop))
            self._apply_start_values(slot, inputs=False)
        for slot in self.slots:
            _check(
                slot,
                slot.inst.names["fmi2EnterInitializationMode"],
                slot.inst.fn["fmi2EnterInitializationMode"](slot.c),
            )
            slot.inst.state = "initialized"
            self._apply_start_values(slot, inputs=True)
        limit = len(self.slots) + 2
        for iteration in range(limit):
            self._get_all()
            changed = self._transfer_all(compare=True)
            self._set_all()
            if iteration > 0 and not changed:
                break
        else:
            raise SimulationError(
                f"initialization did not converge after {limit} propagation iterations; still changing: "
                + ", ".join(f"'{c}'" for c in changed[:10]),
                component=None,
                time=t0,
            )
        for slot in self.slots:
            _check(
                slot, slot.inst.names["fmi2ExitInitializationMode"], slot.inst.fn["fmi2ExitInitializationMode"](slot.c)
            )
        if plan.algorithm == "jacobi":
            self._get_all()
            self._transfer_all(compare=False)
            self._set_all()
        self.timing["initialize_s"] = time.perf_counter() - clock

    # ------------------------------------------------------------------ phases

    def _gs_phase(self, k: int | None) -> tuple:
        """(communication ops, step ops) at macro step k (None: the final pass at t_N)."""
        n, h = self.plan.n_steps, self.plan.base_step
        active = [s for s in self.order if k is None or k % s.m == 0]
        comm: list[list] = []  # [slot, set channels, get channels]: a set op and the get op after it, one entry
        for slot, kind, chans in self.ops:
            if k is not None and k % slot.m:
                continue  # a slow component communicates only at its own communication points
            if kind == "get" and comm and comm[-1][0] is slot and not comm[-1][2]:
                comm[-1][2] = chans
            elif kind == "get":
                comm.append([slot, [], chans])
            else:
                comm.append([slot, chans, []])
        comm_ops = tuple((s.name, s.c, s.set_ops(sets), s.get_ops(gets)) for s, sets, gets in comm)
        steps = () if k is None else tuple(s.step_op(min(s.m, n - k) * h) for s in active)
        return comm_ops, steps

    def _jacobi_phase(self, k: int) -> tuple:
        """(step ops, communication ops) of macro step k (stepping from t_k, communicating at t_{k+1})."""
        n, h = self.plan.n_steps, self.plan.base_step
        steps = tuple(s.step_op(min(s.m, n - k) * h) for s in self.slots if k % s.m == 0)
        at = k + 1
        due = [s for s in self.slots if at % s.m == 0 or at == n]
        comm = [(s.name, s.c, (), s.get_ops(s.gets)) for s in due if s.gets]
        comm += [(s.name, s.c, s.set_ops(s.sets), ()) for s in due if s.sets]
        return steps, tuple(comm)

    # ------------------------------------------------------------------ loops

    def _chunk_bytes(self) -> int:
        assert self.row_dtype is not None
        return CHUNK_ROWS * self.row_dtype.itemsize

    def _loops_setup(self):
        plan = self.plan
        period = math.lcm(*[s.m for s in self.slots])
        regular_until = max(0, plan.n_steps - max(s.m for s in self.slots))
        if self.progress is not None and plan.n_steps > 0:
            every = max(1, -(-plan.n_steps // PROGRESS_CALLS))
        else:
            every = None
        # rows are captured at k % r == 0; r = 0 (nobody wants rows): at no step
        r = self.capture if self.capture else plan.n_steps + 2
        return period, regular_until, every, r

    def _compiled(self, comm: tuple, steps: tuple, gets_first: bool) -> tuple:
        """The calls of one phase as two straight-line functions (see :func:`_compile_phase`)."""
        comm_fn, step_fn, files = _compile_phase(comm, steps, gets_first)
        self._generated.extend(files)
        return comm_fn, step_fn

    def _forget_generated(self) -> None:
        for filename in self._generated:
            linecache.cache.pop(filename, None)
        self._generated.clear()

    def _run_gauss_seidel(self) -> None:
        plan = self.plan
        t0, h, n = plan.start_time, plan.base_step, plan.n_steps
        period, regular_until, every, r = self._loops_setup()
        progress: Any = self.progress
        next_progress = every if every else -1
        cache: list[tuple | None] = [None] * period  # phase of the rate pattern, compiled on first use
        rec_views, rec_bytes, flush, limit = self.rec_views, self.rec_bytes, self._flush, self._chunk_bytes()
        compiled = self._compiled
        k = 0
        try:
            for k in range(n + 1):
                if k < regular_until:
                    phase = cache[k % period]
                    if phase is None:
                        comm, steps = self._gs_phase(k)
                        phase = cache[k % period] = compiled(comm, steps, False)
                else:
                    comm, steps = self._gs_phase(k if k < n else None)
                    phase = compiled(comm, steps, False)
                comm_fn, step_fn = phase
                bad = comm_fn()
                if bad is not None:
                    raise _CallFailed(*bad)
                if k % r == 0:
                    for view in rec_views:
                        rec_bytes += view
                    if len(rec_bytes) >= limit:
                        flush()
                if step_fn is not None:
                    bad = step_fn(t0 + k * h)
                    if bad is not None:
                        raise _CallFailed(*bad)
                if k == next_progress:
                    progress(k / n)
                    next_progress += every
        finally:
            self.steps_done = k if k < n else n
            self.current_time = t0 + k * h
            self._forget_generated()

    def _run_jacobi(self) -> None:
        plan = self.plan
        t0, h, n = plan.start_time, plan.base_step, plan.n_steps
        period, regular_until, every, r = self._loops_setup()
        progress: Any = self.progress
        next_progress = every if every else -1
        cache: list[tuple | None] = [None] * period  # phase of the rate pattern, compiled on first use
        rec_views, rec_bytes, flush, limit = self.rec_views, self.rec_bytes, self._flush, self._chunk_bytes()
        compiled = self._compiled
        k = 0
        if self.capture:
            for view in rec_views:
                rec_bytes += view
        try:
            for k in range(n):
                if k < regular_until:
                    phase = cache[k % period]
                    if phase is None:
                        steps, comm = self._jacobi_phase(k)
                        phase = cache[k % period] = compiled(comm, steps, True)
                else:
                    steps, comm = self._jacobi_phase(k)
                    phase = compiled(comm, steps, True)
                comm_fn, step_fn = phase
                if step_fn is not None:
                    bad = step_fn(t0 + k * h)
                    if bad is not None:
                        raise _CallFailed(*bad)
                bad = comm_fn()
                if bad is not None:
                    raise _CallFailed(*bad)
                if (k + 1) % r == 0:
                    for view in rec_views:
                        rec_bytes += view
                    if len(rec_bytes) >= limit:
                        flush()
                if k == next_progress:
                    progress(k / n)
                    next_progress += every
            k = n
        finally:
            self.steps_done = k
            self.current_time = t0 + k * h
            self._forget_generated()

    # ------------------------------------------------------------------ main

    def _info(self) -> RunInfo:
        plan = self.plan
        return RunInfo(
            start_time=plan.start_time,
            stop_time=plan.stop_time,
            base_step=plan.base_step,
            n_steps=plan.n_steps,
            algorithm=plan.algorithm,
            parameter_set=plan.parameter_set,
            parameters=dict(plan.parameters or {}),
            variables=tuple(e.name for e in plan.record),
            units={e.name: e.unit for e in plan.record},
            system=plan.system.name,
        )

    def _outcome(self, status: str, reason: str | None, component: str | None) -> RunOutcome:
        return RunOutcome(
            status=status,
            reason=reason,
            component=component,
            time=self.current_time,
            steps=self.steps_done,
            fmu_log={s.name: list(s.inst.log) for s in self.slots},
        )

    def execute(self) -> RunOutcome:
        """Run; always returns or raises after every observer has been finished."""
        self._build_buffers()
        self._attach()
        started: list[Observer] = []
        self._started = started
        outcome: RunOutcome | None = None
        watchdog = _Watchdog(self, self.timeout) if self.timeout is not None else None
        self.watchdog = watchdog
        try:
            with _sigterm_raises():
                info = self._info()
                for ob in self.observers:
                    ob.start(info)
                    started.append(ob)
                if watchdog is not None:
                    watchdog.start()
                try:
                    try:
                        self._initialize()
                        clock, cpu = time.perf_counter(), time.process_time()
                        try:
                            if self.plan.algorithm == "jacobi":
                                self._run_jacobi()
                            else:
                                self._run_gauss_seidel()
                            self._flush()  # the last rows, under the time limit too
                        finally:
                            self.timing["steps_s"] = time.perf_counter() - clock
                            self.timing["steps_cpu_s"] = time.process_time() - cpu
                    except _CallFailed as f:
                        self.failed[f.component] = f.status  # decides what may still be called on it
                        raise
                    finally:
                        if watchdog is not None:
                            watchdog.stop()
                        self.pool.end_run(self.failed, self.warnings)
                except _CallFailed as f:
                    if watchdog is not None and watchdog.fired:  # the time limit's exception, inside the FMU
                        outcome, error = self._timed_out(watchdog, f.component)
                        raise error from None
                    slot = self.by_name[f.component]
                    status = slot.inst.status_name(f.status)
                    log = list(slot.inst.log)
                    # the last three distinct messages (an FMU may repeat one, e.g. at init and at each doStep)
                    distinct = list(dict.fromkeys(" ".join(line.split()) for line in reversed(log)))[:3]
                    recent = " | ".join(reversed(distinct))
                    tail = f"; FMU log: {recent}" if log else "; the FMU logged nothing"
                    function = slot.inst.names.get(f.function, f.function)
                    message = (
                        f"component '{f.component}': {function} returned {status} at t={self.current_time:.9g} s{tail}"
                    )
                    outcome = self._outcome("failed", message, f.component)
                    raise SimulationError(
                        message, component=f.component, time=self.current_time, status=status, fmu_log=log
                    ) from None
                except SimulationError as err:
                    comp = err.component
                    log = list(self.by_name[comp].inst.log) if comp in self.by_name else list(err.fmu_log)
                    outcome = self._outcome("failed", str(err), comp)
                    raise SimulationError(
                        str(err), component=comp, time=self.current_time, status=err.status, fmu_log=log
                    ) from None
                except _Timeout:
                    outcome, error = self._timed_out(watchdog, None)
                    raise error from None
                except Exception as exc:
                    outcome = self._outcome("failed", f"the run failed at t={self.current_time:.9g} s: {exc!r}", None)
                    raise SimulationError(outcome.reason or "", component=None, time=self.current_time) from exc
                except BaseException as exc:
                    what = signal.Signals(exc.signum).name if isinstance(exc, Terminated) else type(exc).__name__
                    outcome = self._outcome("interrupted", f"the run was interrupted ({what})", None)
                    raise
                outcome = self._outcome("complete", None, None)
                if self.progress is not None:
                    self.progress(1.0)
                if self.logger is not None:
                    self.logger.info(
                        "simulated %d steps of %g s (%s)", self.steps_done, self.plan.base_step, self.plan.algorithm
                    )
                return outcome
        finally:
            if watchdog is not None:
                watchdog.stop()
            self._finish_observers(started, outcome)

    def _timed_out(self, watchdog: _Watchdog | None, component: str | None) -> tuple[RunOutcome, SimulationError]:
        """Outcome and error of a run stopped by its time limit (Python code interrupted in time)."""
        where = watchdog.where if watchdog is not None else None
        comp = component or (where.component if where else None)
        reason = _timeout_reason(self.timeout, where, comp, self.current_time)
        log = list(self.by_name[comp].inst.log) if comp in self.by_name else []
        outcome = self._outcome("timeout", reason, comp)
        return outcome, SimulationTimeout(reason, component=comp, time=self.current_time, status="timeout", fmu_log=log)

    def abandon(self, where: _Where) -> None:
        """Called by the watchdog when the engine is stuck in native code: finish what can be finished.

        The engine's thread is blocked inside an FMU call and cannot be interrupted; this thread
        hands the rows captured so far to the observers, finishes them with a "timeout"
        outcome (a CSV is closed as partial), removes the temporary folders and ends the process
        (:data:`EXIT_TIMEOUT`).
        """
        if where.step is not None:
            self.steps_done = where.step
            self.current_time = self.plan.start_time + where.step * self.plan.base_step
        reason = _timeout_reason(self.timeout, where, where.component, self.current_time)
        outcome = self._outcome("timeout", reason, where.component)
        try:
            self._finish_observers(self._started, outcome)
        except BaseException as exc:  # noqa: BLE001 - the process ends below in any case
            reason += f" (finishing the observers failed: {exc!r})"
        for cleanup in self.cleanups:
            try:
                cleanup()
            except BaseException:  # noqa: BLE001
                pass
        try:
            sys.stderr.write(
                f"auvcosim: error: {reason}; a call into native code cannot be interrupted, so the process "
                f"ends now (exit status {EXIT_TIMEOUT}); partial results were written where requested\n"
            )
            sys.stderr.flush()
            sys.stdout.flush()
        finally:
            os._exit(EXIT_TIMEOUT)

    def _finish_observers(self, started: list[Observer], outcome: RunOutcome | None) -> None:
        with self._finish_lock:
            if self._finished:
                return
            self._finished = True
        if outcome is None:
            outcome = self._outcome("failed", "the run failed before it started", None)
        errors = []
        try:
            self._flush()
        except Exception as exc:  # noqa: BLE001 - every observer must still be finished
            errors.append(exc)
        for ob in started:
            try:
                ob.finish(outcome)
            except Exception as exc:  # noqa: BLE001
                errors.append(exc)
        self.outcome = outcome
        if errors and outcome.complete:
            raise errors[0]


def run_plan(
    plan: Plan,
    pool: InstancePool,
    *,
    observers: Sequence[Observer] = (),
    keep: bool = True,
    output_csv: str | os.PathLike | None = None,
    logger: logging.Logger | None = None,
    progress: Callable[[float], None] | None = None,
    load_timing: dict[str, float] | None = None,
    timeout: float | None = None,
    cleanups: Sequence[Callable[[], object]] = (),
) -> Result:
    """Execute a plan on a pool's instances; the Simulator's ``run`` in one function.

    ``load_timing`` (the Simulator's ``load_s``) is copied into ``meta["timing"]``;
    ``cleanups`` are called if a native hang ends the process (see :class:`_Watchdog`).
    """
    if timeout is not None and not (isinstance(timeout, (int, float)) and math.isfinite(timeout) and timeout > 0):
        raise ValueError(f"timeout = {timeout!r} s must be a positive finite number of seconds")
    names = tuple(e.name for e in plan.columns)
    kinds = {e.name: _KIND.get(e.channel, "f") for e in plan.columns}
    dtypes = {e.name: _NUMPY.get(e.channel, "f8") for e in plan.columns}
    memory = MemoryRecorder(names, interval=None, dtypes=dtypes) if keep and names else None
    attached: list[Observer] = []
    if memory is not None:
        attached.append(memory)
    csv_recorder = CsvRecorder(output_csv, names, interval=None, kinds=kinds) if output_csv is not None else None
    if csv_recorder is not None:
        attached.append(csv_recorder)
    attached += list(observers)
    run = _Run(plan, pool, attached, logger, progress, timeout, cleanups)

    wall, cpu = time.perf_counter(), time.process_time()
    try:
        outcome = run.execute()
        error = None
    except SimulationError as exc:
        outcome = run.outcome
        error = exc
    timing = dict(load_timing or {})
    timing.update(run.timing)
    timing["run_s"] = time.perf_counter() - wall
    timing["run_cpu_s"] = time.process_time() - cpu
    if memory is not None:
        data = memory.data
    else:
        data = np.zeros(0, dtype=[("time", "f8")] + [(n, dtypes[n]) for n in names])
    meta: dict[str, Any] = {
        "algorithm": plan.algorithm,
        "parameter_set": plan.parameter_set,
        "parameters": dict(plan.parameters or {}),
        "start_time": plan.start_time,
        "stop_time": plan.stop_time,
        "base_step": plan.base_step,
        "output_interval": plan.record_every * plan.base_step,
        "steps": run.steps_done,
        "partial": not outcome.complete,
        "status": outcome.status,
        "reason": None if outcome.complete else f"stopped at t={outcome.time:.9g} s because {outcome.reason}",
        "decimation": {s.name: s.m for s in run.slots},
        "order": list(plan.order),
        "delayed": list(plan.delayed),
        "calls": {s.name: ("PyDLL (GIL held)" if s.inst.holds_gil else "CDLL (GIL released)") for s in run.slots},
        "warnings": list(plan.warnings) + list(run.warnings),
        "timing": timing,
    }
    units = {"time": "s"}
    units.update({e.name: e.unit for e in plan.columns})
    result = Result(data, units, meta, dict(outcome.fmu_log))
    if csv_recorder is not None:
        run_meta = {k: v for k, v in meta.items() if k not in ("timing", "partial", "reason", "status")}
        run_meta.update(system=plan.system.name, n_steps=plan.n_steps)
        try:
            csv_recorder.update_sidecar({"run": run_meta, "timing": timing})
        except OSError as exc:
            meta["warnings"].append(f"output '{output_csv}': the sidecar could not be completed ({exc})")
        meta["output_csv"] = str(csv_recorder.written) if csv_recorder.written else None
    if error is not None:
        error.result = result
        raise error
    return result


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
        Communication scheme (see the module docstring for the delays).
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
        Calling convention (see the module docstring).
    timeout : float, optional
        [s] wall-time limit of the run (see "Time limit" in the module
        docstring); None: no limit.
    strict : bool
        Gauss-Seidel: refuse cycles of direct feedthrough instead of
        delaying connections to break them (see :mod:`.plan`).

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
    Terminated
        (a ``KeyboardInterrupt``) when SIGTERM arrives during the run; like
        Ctrl-C, observers are finished first with status "interrupted".
    ValueError
        For an unknown ``algorithm`` or a bad ``timeout``.

    Examples
    --------
    >>> r = simulate("build/ssp/heading.ssp", stop_time=10.0, record=["plant.psi"])   # doctest: +SKIP
    >>> r.time[-1]                                                                   # doctest: +SKIP
    10.0
    """
    from .plan import ALGORITHMS
    from .simulator import Simulator

    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm '{algorithm}' is not one of {', '.join(ALGORITHMS)}")
    with Simulator(path_or_system, temp_dir=temp_dir, logger=logger, call=call) as sim:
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
