"""A fixed-step FMI 2.0 co-simulation master for SSP systems, built on fmpy.

:class:`~auvcosim.master.simulator.Simulator` loads an SSP (see
:mod:`auvcosim.master.ssd`) and checks it (:mod:`auvcosim.master.validate`);
this module runs it: it instantiates every component with fmpy's
:class:`fmpy.fmi2.FMU2Slave` and steps them all with a fixed base step ``h``,
while observers (:mod:`auvcosim.master.observers`) watch. It knows nothing
about what the FMUs model. :func:`simulate` is one Simulator, one run.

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
through connections and feedthrough, on itself) is an algebraic loop and is
refused before the run.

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
preallocated arrays, so no Python wrapper runs per call; transformations use
precomputed index lists; which calls are made and which components step at
each macro step is computed once per phase of the rate pattern.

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
step). A CSV being written is finished with a ``# PARTIAL`` first line. After
``fmi2Fatal`` FMI 2.0 allows no further call to any instance of that FMU,
``fmi2FreeInstance`` included (pythonfmu FMUs corrupt the heap if freed
then): such instances are left loaded for the rest of the process, named in
``result.meta["warnings"]``, and a later run of the same Simulator refuses to
start (:attr:`Simulator.usable` is False).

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

import ctypes
import logging
import math
import os
from collections import deque
from collections.abc import Callable, Sequence
from ctypes import c_char_p, c_double, c_int, c_uint
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import calloc, free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from .errors import SimulationError
from .fmuinfo import FmuInfo
from .observers import CsvRecorder, MemoryRecorder, Observer, RunInfo, RunOutcome
from .plan import Endpoint, Op, Plan, read_variables
from .result import Result

__all__ = ["simulate", "LOG_LIMIT", "CHUNK_ROWS", "CALL_CONVENTIONS"]

LOG_LIMIT = 1000
"""Log messages kept per component (the most recent ones)."""

CHUNK_ROWS = 4096
"""Captured rows buffered before they are handed to the observers (bounds memory per run)."""

PROGRESS_CALLS = 100
CALL_CONVENTIONS = ("auto", "release", "hold")

STATUS_NAMES = {0: "fmi2OK", 1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal", 5: "fmi2Pending"}
_LOG_LEVELS = {0: logging.INFO, 1: logging.WARNING, 2: logging.ERROR, 3: logging.ERROR, 4: logging.CRITICAL}
_FMI_ERROR, _FMI_FATAL = 3, 4
_CTYPES: dict[str, Any] = {"Real": c_double, "Integer": c_int, "Boolean": c_int, "String": c_char_p}
_NUMPY = {"Real": "f8", "Integer": "i4", "Boolean": "?"}
_KIND = {"Real": "f", "Integer": "i", "Boolean": "b"}

# Kept alive for the whole process: FMUs may call them until freed.
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)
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
    state : str
        ``"none"`` (not instantiated), ``"instantiated"``, ``"initialized"``,
        ``"terminated"``, ``"error"`` (returned fmi2Error: only reset or free
        allowed) or ``"fatal"`` (returned fmi2Fatal: no call allowed).
    """

    def __init__(self, index: int, name: str, info: FmuInfo, unzip_dir: Path, holds_gil: bool):
        self.index = index
        self.name = name
        self.info = info
        self.unzip_dir = Path(unzip_dir)
        self.holds_gil = holds_gil
        self.fmu: FMU2Slave | None = None
        self.c = None
        self.callbacks = None
        self.fn: dict[str, Callable] = {}
        self.log: deque = deque(maxlen=LOG_LIMIT)
        self.state = "none"

    def bind(self) -> None:
        """Function objects for the engine's calls, with fmpy's argument types."""
        assert self.fmu is not None
        lib = ctypes.PyDLL(None, handle=self.fmu.dll._handle) if self.holds_gil else self.fmu.dll
        fns = {}
        for fname in _FUNCTIONS:
            ref = getattr(self.fmu.dll, fname)  # fmpy declared argtypes/restype on these
            f = getattr(lib, fname) if lib is not self.fmu.dll else ref
            if f is not ref:
                f.argtypes, f.restype = ref.argtypes, ref.restype
            fns[fname] = f
        self.fn = fns


def _log_handler(by_env: dict[int, Instance], logger: logging.Logger | None):
    """The fmi2CallbackLogger of a Simulator: store each message with its component, forward it to ``logger``."""

    def on_log(env, instance_name, status, category, message):
        # Called from C: must never raise. The message is the FMU's text as sent; printf
        # arguments cannot be received through ctypes, and fmpy's native formatting proxy
        # crashes on a plain '%' in a message, which pythonfmu FMUs send (see docs/interop.md).
        try:
            inst = by_env.get(env)
            text = (message or b"").decode("utf-8", "replace")
            cat = (category or b"").decode("utf-8", "replace")
            line = f"{STATUS_NAMES.get(status, status)} [{cat}] {text}"
            if inst is not None:
                inst.log.append(line)
            if logger is not None:
                name = inst.name if inst is not None else (instance_name or b"?").decode("utf-8", "replace")
                logger.log(_LOG_LEVELS.get(status, logging.ERROR), "%s: %s", name, line)
        except Exception:  # noqa: BLE001 - an exception here would be lost inside ctypes
            pass

    return on_log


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
        fmu = FMU2Slave(
            guid=info.guid,
            unzipDirectory=str(inst.unzip_dir),
            modelIdentifier=info.model_identifier,
            instanceName=inst.name,
        )
        inst.fmu = fmu
        cb = fmi2CallbackFunctions()
        cb.logger = self.log_callback
        cb.allocateMemory = _ALLOCATE
        cb.freeMemory = _FREE
        cb.componentEnvironment = inst.index + 1
        inst.callbacks = cb
        try:
            fmu.instantiate(callbacks=cb, loggingOn=True)
        except Exception as exc:  # fmpy raises bare Exception when fmi2Instantiate returns NULL
            try:
                fmu.freeLibrary()
            except Exception:  # noqa: BLE001
                pass
            inst.fmu = None
            log = list(inst.log)
            tail = f"; FMU log: {' | '.join(log[-3:])}" if log else ""
            raise SimulationError(
                f"component '{inst.name}': fmi2Instantiate failed ({exc}){tail}",
                component=inst.name,
                time=t0,
                fmu_log=log,
            ) from None
        inst.c = fmu.component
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
    """A batch of value references of one type of one component, with its value buffer."""

    __slots__ = ("affine", "endpoints", "family", "get", "ident", "labels", "n", "set", "values", "vr")

    def __init__(self, family: str, endpoints: Sequence[Endpoint]):
        self.family = family
        self.endpoints = list(endpoints)
        self.n = len(self.endpoints)
        self.vr = (c_uint * self.n)(*[e.variable.value_reference for e in self.endpoints])
        self.values = (_CTYPES[family] * self.n)()
        self.ident: list[tuple] = []
        self.affine: list[tuple] = []
        self.labels: list[str] = []
        self.get: Any = None  # the bound fmi2Get<family> / fmi2Set<family>
        self.set: Any = None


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
        return tuple((ch.get, ch.vr, ch.n, ch.values) for ch in channels)

    @staticmethod
    def set_ops(channels: list[_Channel]) -> tuple:
        return tuple((ch.set, ch.vr, ch.n, ch.values, tuple(ch.ident), tuple(ch.affine)) for ch in channels)


def _check(slot: _Slot, function: str, status: int) -> None:
    if status > 1:
        raise _CallFailed(slot.name, function, status)


class _Consumer:
    """An observer with the columns and interval it gets."""

    __slots__ = ("every", "names", "observer")

    def __init__(self, observer: Observer, names: tuple[str, ...], every: int):
        self.observer, self.names, self.every = observer, names, every


class _Run:
    """State of one simulation run (see the module docstring for the semantics)."""

    def __init__(
        self,
        plan: Plan,
        pool: InstancePool,
        observers: Sequence[Observer],
        logger: logging.Logger | None,
        progress: Callable[[float], None] | None,
    ):
        self.plan = plan
        self.pool = pool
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
                    ch = _Channel(family, endpoints)
                    slot.gets.append(ch)
                    chans.append(ch)
                    for i, e in enumerate(endpoints):
                        out_pos[(e.component, e.variable.name)] = (ch, i)
            channels.append(chans)

        in_pos: dict[tuple[str, str], tuple[_Channel, int]] = {}
        for op, chans in zip(ops, channels):
            if op.kind != "set":
                continue
            slot = self.by_name[op.component]
            for family, links in by_family(op.links, lambda link: link.target.channel).items():
                ch = _Channel(family, [link.target for link in links])
                slot.sets.append(ch)
                chans.append(ch)
                for i, link in enumerate(links):
                    src, si = out_pos[(link.source.component, link.source.variable.name)]
                    in_pos[(op.component, link.target.variable.name)] = (ch, i)
                    ch.labels.append(link.label)
                    if link.factor == 1.0 and link.offset == 0.0:
                        ch.ident.append((i, src.values, si))
                    else:
                        ch.affine.append((i, src.values, si, link.factor, link.offset))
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
                formats.append((np.float64 if ch.family == "Real" else np.int32, (ch.n,)))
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
            fn = slot.inst.fn
            for ch in slot.gets:
                ch.get = fn[f"fmi2Get{ch.family}"]
            for ch in slot.sets:
                ch.set = fn[f"fmi2Set{ch.family}"]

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
                cache[name] = col.astype(bool) if channel == "Boolean" else col.copy()
            return cache[name]

        for cons in self.consumers:
            step = cons.every // self.capture
            first = (-self.rows_done) % step  # first row of this chunk at a multiple of cons.every
            if first >= n:
                continue
            sel = slice(first, None, step)
            cons.observer.rows(k[sel], t[sel], {name: column(name)[sel] for name in cons.names})
        self.rows_done += n
        self.rec_bytes.clear()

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
            family = "Integer" if var.type == "Enumeration" else var.type
            by_family.setdefault(family, []).append((var.value_reference, value))
        fn = slot.inst.fn
        for family, items in by_family.items():
            n = len(items)
            vr = (c_uint * n)(*[v for v, _ in items])
            vals: Any
            if family == "String":
                vals = (c_char_p * n)(*[str(x).encode("utf-8") for _, x in items])
            elif family == "Boolean":
                vals = (c_int * n)(*[1 if x else 0 for _, x in items])
            else:
                vals = (_CTYPES[family] * n)(*[x for _, x in items])
            _check(slot, f"fmi2Set{family}", fn[f"fmi2Set{family}"](slot.c, vr, n, vals))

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
                _check(slot, f"fmi2Get{ch.family}", ch.get(slot.c, ch.vr, ch.n, ch.values))

    def _set_all(self) -> None:
        for slot in self.slots:
            for ch in slot.sets:
                _check(slot, f"fmi2Set{ch.family}", ch.set(slot.c, ch.vr, ch.n, ch.values))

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
        for slot in self.slots:
            self.pool.prepare(slot.inst, t0)
        self._bind_functions()
        for slot in self.slots:
            fn = slot.inst.fn
            _check(slot, "fmi2SetupExperiment", fn["fmi2SetupExperiment"](slot.c, 0, 0.0, t0, 1, stop))
            self._apply_start_values(slot, inputs=False)
        for slot in self.slots:
            _check(slot, "fmi2EnterInitializationMode", slot.inst.fn["fmi2EnterInitializationMode"](slot.c))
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
            _check(slot, "fmi2ExitInitializationMode", slot.inst.fn["fmi2ExitInitializationMode"](slot.c))
        if plan.algorithm == "jacobi":
            self._get_all()
            self._transfer_all(compare=False)
            self._set_all()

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
        steps = () if k is None else tuple((s.name, s.c, s.inst.fn["fmi2DoStep"], min(s.m, n - k) * h) for s in active)
        return comm_ops, steps

    def _jacobi_phase(self, k: int) -> tuple:
        """(step ops, communication ops) of macro step k (stepping from t_k, communicating at t_{k+1})."""
        n, h = self.plan.n_steps, self.plan.base_step
        steps = tuple((s.name, s.c, s.inst.fn["fmi2DoStep"], min(s.m, n - k) * h) for s in self.slots if k % s.m == 0)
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

    def _run_gauss_seidel(self) -> None:
        plan = self.plan
        t0, h, n = plan.start_time, plan.base_step, plan.n_steps
        period, regular_until, every, r = self._loops_setup()
        progress: Any = self.progress
        next_progress = every if every else -1
        cache: list[tuple | None] = [None] * period  # phase of the rate pattern, filled on first use
        rec_views, rec_bytes, flush, limit = self.rec_views, self.rec_bytes, self._flush, self._chunk_bytes()
        k = 0
        try:
            for k in range(n + 1):
                if k < regular_until:
                    phase = cache[k % period]
                    if phase is None:
                        phase = cache[k % period] = self._gs_phase(k)
                else:
                    phase = self._gs_phase(k if k < n else None)
                comm, steps = phase
                for name, c, sets, gets in comm:
                    for fn, vr, nv, arr, ident, affine in sets:
                        for di, sa, si in ident:
                            arr[di] = sa[si]
                        for di, sa, si, a, b in affine:
                            arr[di] = a * sa[si] + b
                        st = fn(c, vr, nv, arr)
                        if st > 1:
                            raise _CallFailed(name, fn.__name__, st)
                    for fn, vr, nv, arr in gets:
                        st = fn(c, vr, nv, arr)
                        if st > 1:
                            raise _CallFailed(name, fn.__name__, st)
                if k % r == 0:
                    for view in rec_views:
                        rec_bytes += view
                    if len(rec_bytes) >= limit:
                        flush()
                t = t0 + k * h
                for name, c, do_step, dt in steps:
                    st = do_step(c, t, dt, 1)
                    if st > 1:
                        raise _CallFailed(name, "fmi2DoStep", st)
                if k == next_progress:
                    progress(k / n)
                    next_progress += every
        finally:
            self.steps_done = k if k < n else n
            self.current_time = t0 + k * h

    def _run_jacobi(self) -> None:
        plan = self.plan
        t0, h, n = plan.start_time, plan.base_step, plan.n_steps
        period, regular_until, every, r = self._loops_setup()
        progress: Any = self.progress
        next_progress = every if every else -1
        cache: list[tuple | None] = [None] * period  # phase of the rate pattern, filled on first use
        rec_views, rec_bytes, flush, limit = self.rec_views, self.rec_bytes, self._flush, self._chunk_bytes()
        k = 0
        if self.capture:
            for view in rec_views:
                rec_bytes += view
        try:
            for k in range(n):
                if k < regular_until:
                    phase = cache[k % period]
                    if phase is None:
                        phase = cache[k % period] = self._jacobi_phase(k)
                else:
                    phase = self._jacobi_phase(k)
                steps, comm = phase
                t = t0 + k * h
                for name, c, do_step, dt in steps:
                    st = do_step(c, t, dt, 1)
                    if st > 1:
                        raise _CallFailed(name, "fmi2DoStep", st)
                for name, c, sets, gets in comm:
                    for fn, vr, nv, arr in gets:
                        st = fn(c, vr, nv, arr)
                        if st > 1:
                            raise _CallFailed(name, fn.__name__, st)
                    for fn, vr, nv, arr, ident, affine in sets:
                        for di, sa, si in ident:
                            arr[di] = sa[si]
                        for di, sa, si, a, b in affine:
                            arr[di] = a * sa[si] + b
                        st = fn(c, vr, nv, arr)
                        if st > 1:
                            raise _CallFailed(name, fn.__name__, st)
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
        outcome: RunOutcome | None = None
        try:
            info = self._info()
            for ob in self.observers:
                ob.start(info)
                started.append(ob)
            try:
                try:
                    self._initialize()
                    if self.plan.algorithm == "jacobi":
                        self._run_jacobi()
                    else:
                        self._run_gauss_seidel()
                except _CallFailed as f:
                    self.failed[f.component] = f.status  # decides what may still be called on it
                    raise
                finally:
                    self.pool.end_run(self.failed, self.warnings)
            except _CallFailed as f:
                slot = self.by_name[f.component]
                status = STATUS_NAMES.get(f.status, str(f.status))
                log = list(slot.inst.log)
                # the last three distinct messages (an FMU may repeat one, e.g. at init and at each doStep)
                distinct = list(dict.fromkeys(" ".join(line.split()) for line in reversed(log)))[:3]
                recent = " | ".join(reversed(distinct))
                tail = f"; FMU log: {recent}" if log else "; the FMU logged nothing"
                message = (
                    f"component '{f.component}': {f.function} returned {status} at t={self.current_time:.9g} s{tail}"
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
            except Exception as exc:
                outcome = self._outcome("failed", f"the run failed at t={self.current_time:.9g} s: {exc!r}", None)
                raise SimulationError(outcome.reason or "", component=None, time=self.current_time) from exc
            except BaseException as exc:
                outcome = self._outcome("interrupted", f"the run was interrupted ({type(exc).__name__})", None)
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
            self._finish_observers(started, outcome)

    def _finish_observers(self, started: list[Observer], outcome: RunOutcome | None) -> None:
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
) -> Result:
    """Execute a plan on a pool's instances; the Simulator's ``run`` in one function."""
    names = tuple(e.name for e in plan.columns)
    kinds = {e.name: _KIND.get(e.channel, "f") for e in plan.columns}
    dtypes = {e.name: _NUMPY.get(e.channel, "f8") for e in plan.columns}
    memory = MemoryRecorder(names, interval=None, dtypes=dtypes) if keep and names else None
    attached: list[Observer] = []
    if memory is not None:
        attached.append(memory)
    if output_csv is not None:
        attached.append(CsvRecorder(output_csv, names, interval=None, kinds=kinds))
    attached += list(observers)
    run = _Run(plan, pool, attached, logger, progress)
    try:
        outcome = run.execute()
        error = None
    except SimulationError as exc:
        outcome = run.outcome
        error = exc
    if memory is not None:
        data = memory.data
    else:
        data = np.zeros(0, dtype=[("time", "f8")] + [(n, dtypes[n]) for n in names])
    meta = {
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
        "calls": {s.name: ("PyDLL (GIL held)" if s.inst.holds_gil else "CDLL (GIL released)") for s in run.slots},
        "warnings": list(plan.warnings) + list(run.warnings),
    }
    units = {"time": "s"}
    units.update({e.name: e.unit for e in plan.columns})
    result = Result(data, units, meta, dict(outcome.fmu_log))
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
        :mod:`auvcosim.master.result`); marked ``# PARTIAL`` if the run fails.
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

    Returns
    -------
    Result

    Raises
    ------
    InvalidSystemError
        Before anything runs, with every problem of the system and options.
    SimulationError
        If an FMU fails or initialization does not converge; ``.result``
        holds the partial result.
    ValueError
        For an unknown ``algorithm``.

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
        )
