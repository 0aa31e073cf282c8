"""A fixed-step FMI 2.0 co-simulation master for SSP systems, built on fmpy.

:func:`simulate` loads an SSP (see :mod:`auvcosim.master.ssd`), checks it
(:mod:`auvcosim.master.validate`), instantiates every component with fmpy's
:class:`fmpy.fmi2.FMU2Slave` and steps them all with a fixed base step ``h``.
It knows nothing about what the FMUs model.

Time
----
Communication points are ``t_k = t0 + k*h`` computed from the integer step
counter ``k`` (never by accumulating ``t += h``), for ``k = 0 .. N`` with
``N = (stop - t0)/h`` (an integer, or the system is invalid). With ``h = 0.1``
and ``stop = 1.0`` there are 11 communication points and the last is exactly
``1.0``.

Initialization
--------------
For every component, in SSD order: instantiate (with a logger that stores
the FMU's messages per component), ``fmi2SetupExperiment(t0, stop)``, set the
values of the selected parameter set (one batched call per type), then
``fmi2EnterInitializationMode``. Values are then propagated through the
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
String families only if used). In Gauss-Seidel it is one call per type for
each operation of the schedule: a component fed both by components before
and after it in the order gets two set calls, one with recorded outputs
that depend on the late inputs gets two get calls, and a component visited
twice gets two of each (also at steps where the component between its two
visits does not communicate). The calls are made directly on the ctypes
functions fmpy loaded (``fmu.dll.fmi2GetReal`` ...) with preallocated arrays,
so no Python wrapper runs per call; transformations use precomputed index
lists; which calls are made and which components step at each macro step is
computed once per phase of the rate pattern. A recorded row is
the raw bytes of the value buffers appended to one ``bytearray``; nothing
else is allocated per step. See ``tests/master/bench_master.py``.

Failures
--------
Every FMI status is checked; anything but ``fmi2OK`` or ``fmi2Warning`` (or a
Python exception) stops the run. Every FMU is then freed (``fmi2Terminate``
unless the FMU itself returned fmi2Error, then ``fmi2FreeInstance``), the
temporary folders are removed, and :class:`SimulationError` is raised with
the component, time, status, the FMU's log and the partial result (rows up
to the last completed step). A CSV being written is finished with a
``# PARTIAL`` first line. After ``fmi2Fatal`` FMI 2.0 allows no further call
to any instance of that FMU, ``fmi2FreeInstance`` included (pythonfmu FMUs
corrupt the heap if freed then): such instances are left loaded for the rest
of the process and named in ``result.meta["warnings"]``.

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

import numpy as np
from fmpy import calloc, free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from .archive import Workspace
from .errors import SimulationError
from .plan import ALGORITHMS, Endpoint, Op, Plan, build_plan, read_variables
from .result import CsvWriter, Result
from .ssd import System
from .system import open_system

__all__ = ["simulate", "LOG_LIMIT"]

LOG_LIMIT = 1000
"""Log messages kept per component (the most recent ones)."""

CSV_CHUNK_ROWS = 500  # assumed: rows buffered between writes to an output CSV
PROGRESS_CALLS = 100

STATUS_NAMES = {0: "fmi2OK", 1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal", 5: "fmi2Pending"}
_LOG_LEVELS = {0: logging.INFO, 1: logging.WARNING, 2: logging.ERROR, 3: logging.ERROR, 4: logging.CRITICAL}
_FMI_ERROR, _FMI_FATAL = 3, 4
_CTYPES = {"Real": c_double, "Integer": c_int, "Boolean": c_int, "String": c_char_p}
_NUMPY = {"Real": "f8", "Integer": "i4", "Boolean": "?"}

# Kept alive for the whole process: FMUs may call them until freed.
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)
_LEAKED: list[FMU2Slave] = []  # instances that may not be freed (fmi2Fatal), kept with their callbacks


class _CallFailed(Exception):
    """An FMI call returned a status other than OK/Warning (internal)."""

    def __init__(self, component: str, function: str, status: int):
        super().__init__(component, function, status)
        self.component, self.function, self.status = component, function, status


class _Channel:
    """A batch of value references of one type of one component, with its value buffer."""

    __slots__ = ("family", "endpoints", "vr", "values", "n", "get", "set", "ident", "affine", "labels")

    def __init__(self, family: str, endpoints: Sequence[Endpoint]):
        self.family = family
        self.endpoints = list(endpoints)
        self.n = len(self.endpoints)
        self.vr = (c_uint * self.n)(*[e.variable.value_reference for e in self.endpoints])
        self.values = (_CTYPES[family] * self.n)()
        self.ident: list[tuple] = []
        self.affine: list[tuple] = []
        self.labels: list[str] = []


class _Slot:
    """One FMU instance, its lifecycle state and its buffers."""

    def __init__(self, index: int, plan_component, unzip_dir: Path):
        self.index = index
        self.name = plan_component.name
        self.plan = plan_component
        self.m = plan_component.decimation
        self.unzip_dir = unzip_dir
        self.fmu: FMU2Slave | None = None
        self.c = None
        self.callbacks = None
        self.log: deque = deque(maxlen=LOG_LIMIT)
        self.exited_init = False
        self.failed_status: int | None = None
        self.gets: list[_Channel] = []
        self.sets: list[_Channel] = []

    # tuples used by the hot loop
    @staticmethod
    def get_ops(channels: list[_Channel]) -> tuple:
        return tuple((ch.get, ch.vr, ch.n, ch.values) for ch in channels)

    @staticmethod
    def set_ops(channels: list[_Channel]) -> tuple:
        return tuple((ch.set, ch.vr, ch.n, ch.values, tuple(ch.ident), tuple(ch.affine)) for ch in channels)


def _log_handler(by_env: dict[int, _Slot], logger: logging.Logger | None):
    """The fmi2CallbackLogger of one run: store each message with its component, forward it to ``logger``."""

    def on_log(env, instance_name, status, category, message):
        # Called from C: must never raise. The message is the FMU's text as sent; printf
        # arguments cannot be received through ctypes, and fmpy's native formatting proxy
        # crashes on a plain '%' in a message, which pythonfmu FMUs send (see docs/interop.md).
        try:
            slot = by_env.get(env)
            text = (message or b"").decode("utf-8", "replace")
            cat = (category or b"").decode("utf-8", "replace")
            line = f"{STATUS_NAMES.get(status, status)} [{cat}] {text}"
            if slot is not None:
                slot.log.append(line)
            if logger is not None:
                name = slot.name if slot is not None else (instance_name or b"?").decode("utf-8", "replace")
                logger.log(_LOG_LEVELS.get(status, logging.ERROR), "%s: %s", name, line)
        except Exception:  # noqa: BLE001 - an exception here would be lost inside ctypes
            pass

    return on_log


def _check(slot: _Slot, function: str, status: int) -> None:
    if status > 1:
        raise _CallFailed(slot.name, function, status)


class _Run:
    """State of one simulation run (see the module docstring for the semantics)."""

    def __init__(
        self,
        plan: Plan,
        dirs: dict[str, Path],
        logger: logging.Logger | None,
        progress: Callable[[float], None] | None,
        output_csv,
    ):
        self.plan = plan
        self.logger = logger
        self.progress = progress
        self.output_csv = output_csv
        names = [c.name for c in plan.system.components]
        self.slots = [_Slot(i, plan.components[n], dirs[n]) for i, n in enumerate(names)]
        self.by_name = {s.name: s for s in self.slots}
        self.order = [self.by_name[n] for n in plan.order]
        self.ops: list[tuple[_Slot, str, list[_Channel]]] = []  # Gauss-Seidel: plan.schedule with its channels
        self.by_env = {s.index + 1: s for s in self.slots}
        # a closure, not a bound method: an instance that cannot be freed then keeps the slots alive,
        # not the whole run with its recorded data
        self.log_callback = fmi2CallbackLoggerTYPE(_log_handler(self.by_env, logger))
        self.rec_k: list[int] = []  # step index of each recorded row
        self.rec_views: list[memoryview] = []  # buffers copied, one after the other, into each row
        self.rec_bytes = bytearray()  # the recorded rows, raw
        self.row_dtype: np.dtype | None = None
        self.columns: list[tuple[str, int, str]] = []  # (row field, index in it, channel) per column
        self.steps_done = 0
        self.csv: CsvWriter | None = None
        self.csv_rows = 0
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

        # recording: each row is the raw bytes of the buffers holding recorded values
        fields: dict[int, str] = {}
        names, formats, offsets, offset = [], [], [], 0
        for e in plan.record:
            key = (e.component, e.variable.name)
            ch, idx = in_pos[key] if key in in_pos else out_pos[key]
            if id(ch.values) not in fields:
                fields[id(ch.values)] = f"b{len(fields)}"
                self.rec_views.append(memoryview(ch.values).cast("B"))
                names.append(fields[id(ch.values)])
                formats.append((np.float64 if ch.family == "Real" else np.int32, (ch.n,)))
                offsets.append(offset)
                offset += ctypes.sizeof(ch.values)
            self.columns.append((fields[id(ch.values)], idx, e.channel))
        self.row_dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": offset})

    def _bind_functions(self, slot: _Slot) -> None:
        dll = slot.fmu.dll
        for ch in slot.gets:
            ch.get = getattr(dll, f"fmi2Get{ch.family}")
        for ch in slot.sets:
            ch.set = getattr(dll, f"fmi2Set{ch.family}")

    # ------------------------------------------------------------------ lifecycle

    def _instantiate(self, slot: _Slot) -> None:
        info = slot.plan.fmu
        fmu = FMU2Slave(
            guid=info.guid,
            unzipDirectory=str(slot.unzip_dir),
            modelIdentifier=info.model_identifier,
            instanceName=slot.name,
        )
        slot.fmu = fmu
        cb = fmi2CallbackFunctions()
        cb.logger = self.log_callback
        cb.allocateMemory = _ALLOCATE
        cb.freeMemory = _FREE
        cb.componentEnvironment = slot.index + 1
        slot.callbacks = cb
        try:
            fmu.instantiate(callbacks=cb, loggingOn=True)
        except Exception as exc:  # fmpy raises bare Exception when fmi2Instantiate returns NULL
            raise SimulationError(
                f"component '{slot.name}': fmi2Instantiate failed ({exc})",
                component=slot.name,
                time=self.plan.start_time,
            ) from None
        slot.c = fmu.component
        self._bind_functions(slot)

    def _apply_start_values(self, slot: _Slot) -> None:
        by_family: dict[str, list[tuple[int, object]]] = {}
        for var, value in slot.plan.start_values:
            family = "Integer" if var.type == "Enumeration" else var.type
            by_family.setdefault(family, []).append((var.value_reference, value))
        dll = slot.fmu.dll
        for family, items in by_family.items():
            n = len(items)
            vr = (c_uint * n)(*[v for v, _ in items])
            if family == "String":
                vals = (c_char_p * n)(*[str(x).encode("utf-8") for _, x in items])
            elif family == "Boolean":
                vals = (c_int * n)(*[1 if x else 0 for _, x in items])
            else:
                vals = (_CTYPES[family] * n)(*[x for _, x in items])
            _check(slot, f"fmi2Set{family}", getattr(dll, f"fmi2Set{family}")(slot.c, vr, n, vals))

    def _release(self) -> None:
        """Terminate and free every instance, except those of an FMU that returned fmi2Fatal.

        FMI 2.0 (section 2.1.3) forbids any further call to any instance of an FMU after
        fmi2Fatal; pythonfmu FMUs indeed corrupt the heap if freed then. Those instances and
        their library are left loaded for the rest of the process.
        """
        dead = {s.plan.fmu.path for s in self.slots if s.failed_status == _FMI_FATAL}
        for slot in reversed(self.slots):
            fmu = slot.fmu
            if fmu is None:
                continue
            if slot.plan.fmu.path in dead:
                self.warnings.append(f"component '{slot.name}': not freed, its FMU returned fmi2Fatal")
                _LEAKED.append(fmu)
                slot.fmu = None
                continue
            try:
                if slot.c is not None:
                    if slot.exited_init and slot.failed_status != _FMI_ERROR:
                        status = fmu.dll.fmi2Terminate(slot.c)
                        if status > 1:
                            self.warnings.append(
                                f"component '{slot.name}': fmi2Terminate returned {STATUS_NAMES.get(status, status)}"
                            )
                    fmu.dll.fmi2FreeInstance(slot.c)
            except Exception as exc:  # noqa: BLE001 - free the others whatever happens
                self.warnings.append(f"component '{slot.name}': freeing failed ({exc!r})")
            finally:
                slot.c = None
                try:
                    fmu.freeLibrary()
                except Exception:  # noqa: BLE001
                    pass
                slot.fmu = None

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
        for slot in self.slots:
            self._instantiate(slot)
            _check(slot, "fmi2SetupExperiment", slot.fmu.dll.fmi2SetupExperiment(slot.c, 0, 0.0, t0, 1, stop))
            self._apply_start_values(slot)
        for slot in self.slots:
            _check(slot, "fmi2EnterInitializationMode", slot.fmu.dll.fmi2EnterInitializationMode(slot.c))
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
            _check(slot, "fmi2ExitInitializationMode", slot.fmu.dll.fmi2ExitInitializationMode(slot.c))
            slot.exited_init = True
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
        comm = tuple((s.name, s.c, s.set_ops(sets), s.get_ops(gets)) for s, sets, gets in comm)
        steps = () if k is None else tuple((s.name, s.c, s.fmu.dll.fmi2DoStep, min(s.m, n - k) * h) for s in active)
        return comm, steps

    def _jacobi_phase(self, k: int) -> tuple:
        """(step ops, communication ops) of macro step k (stepping from t_k, communicating at t_{k+1})."""
        n, h = self.plan.n_steps, self.plan.base_step
        steps = tuple((s.name, s.c, s.fmu.dll.fmi2DoStep, min(s.m, n - k) * h) for s in self.slots if k % s.m == 0)
        at = k + 1
        due = [s for s in self.slots if at % s.m == 0 or at == n]
        comm = [(s.name, s.c, (), s.get_ops(s.gets)) for s in due if s.gets]
        comm += [(s.name, s.c, s.set_ops(s.sets), ()) for s in due if s.sets]
        return steps, tuple(comm)

    # ------------------------------------------------------------------ loops

    def _loops_setup(self):
        plan = self.plan
        period = math.lcm(*[s.m for s in self.slots])
        regular_until = max(0, plan.n_steps - max(s.m for s in self.slots))
        if self.progress is not None and plan.n_steps > 0:
            every = max(1, -(-plan.n_steps // PROGRESS_CALLS))
        else:
            every = None
        return period, regular_until, every

    def _run_gauss_seidel(self) -> None:
        plan = self.plan
        t0, h, n, r = plan.start_time, plan.base_step, plan.n_steps, plan.record_every
        period, regular_until, every = self._loops_setup()
        progress = self.progress
        next_progress = every if every else -1
        cache: list[tuple | None] = [None] * period  # phase of the rate pattern, filled on first use
        rec_k, rec_views, rec_bytes = self.rec_k, self.rec_views, self.rec_bytes
        csv = self.csv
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
                    rec_k.append(k)
                    for view in rec_views:
                        rec_bytes += view
                    if csv is not None and len(rec_k) - self.csv_rows >= CSV_CHUNK_ROWS:
                        self._flush_csv()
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
        t0, h, n, r = plan.start_time, plan.base_step, plan.n_steps, plan.record_every
        period, regular_until, every = self._loops_setup()
        progress = self.progress
        next_progress = every if every else -1
        cache: list[tuple | None] = [None] * period  # phase of the rate pattern, filled on first use
        rec_k, rec_views, rec_bytes = self.rec_k, self.rec_views, self.rec_bytes
        csv = self.csv
        k = 0
        rec_k.append(0)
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
                    rec_k.append(k + 1)
                    for view in rec_views:
                        rec_bytes += view
                    if csv is not None and len(rec_k) - self.csv_rows >= CSV_CHUNK_ROWS:
                        self._flush_csv()
                if k == next_progress:
                    progress(k / n)
                    next_progress += every
            k = n
        finally:
            self.steps_done = k
            self.current_time = t0 + k * h

    # ------------------------------------------------------------------ results

    def _column_names(self) -> list[str]:
        return ["time"] + [e.name for e in self.plan.record]

    def _units(self) -> dict[str, str]:
        units = {"time": "s"}
        units.update({e.name: e.unit for e in self.plan.record})
        return units

    def _columns(self, start: int, stop: int) -> list[np.ndarray]:
        """Recorded rows ``start:stop`` as one array per column, ``time`` first."""
        plan = self.plan
        times = plan.start_time + np.asarray(self.rec_k[start:stop], dtype=float) * plan.base_step
        size = self.row_dtype.itemsize
        if size == 0:
            return [times]
        rows = np.frombuffer(bytes(self.rec_bytes[start * size : stop * size]), dtype=self.row_dtype)
        cols = [times]
        for field, idx, channel in self.columns:
            col = rows[field][:, idx]
            cols.append(col.astype(bool) if channel == "Boolean" else col.copy())
        return cols

    def _rows(self, start: int, stop: int):
        return zip(*[c.tolist() for c in self._columns(start, stop)])

    def _open_csv(self) -> None:
        if self.output_csv is None:
            return
        names = self._column_names()
        kinds = ["f"] + [np.dtype(_NUMPY[e.channel]).kind for e in self.plan.record]
        units = self._units()
        self.csv = CsvWriter(self.output_csv, names, [units[n] for n in names], kinds)

    def _flush_csv(self) -> None:
        end = len(self.rec_k)
        self.csv.write_rows(self._rows(self.csv_rows, end))
        self.csv_rows = end

    def _result(self, partial_reason: str | None) -> Result:
        plan = self.plan
        names = self._column_names()
        dtype = [("time", "f8")] + [(e.name, _NUMPY[e.channel]) for e in plan.record]
        data = np.zeros(len(self.rec_k), dtype=dtype)
        for name, col in zip(names, self._columns(0, len(self.rec_k))):
            data[name] = col
        meta = {
            "algorithm": plan.algorithm,
            "parameter_set": plan.parameter_set,
            "start_time": plan.start_time,
            "stop_time": plan.stop_time,
            "base_step": plan.base_step,
            "output_interval": plan.record_every * plan.base_step,
            "steps": self.steps_done,
            "partial": partial_reason is not None,
            "reason": partial_reason,
            "decimation": {s.name: s.m for s in self.slots},
            "order": list(plan.order),
            "warnings": list(self.warnings),
        }
        return Result(data, self._units(), meta, {s.name: list(s.log) for s in self.slots})

    # ------------------------------------------------------------------ main

    def execute(self) -> Result:
        self._build_buffers()
        self._open_csv()
        try:
            try:
                self._initialize()
                if self.plan.algorithm == "jacobi":
                    self._run_jacobi()
                else:
                    self._run_gauss_seidel()
            except _CallFailed as f:
                self.by_name[f.component].failed_status = f.status  # decides whether to terminate it
                raise
            finally:
                self._release()
        except _CallFailed as f:
            slot = self.by_name[f.component]
            status = STATUS_NAMES.get(f.status, str(f.status))
            log = list(slot.log)
            recent = " | ".join(" ".join(line.split()) for line in log[-3:])
            tail = f"; FMU log: {recent}" if log else "; the FMU logged nothing"
            message = f"component '{f.component}': {f.function} returned {status} at t={self.current_time:.9g} s{tail}"
            raise self._fail(message, f.component, status, log) from None
        except SimulationError as err:
            comp = err.component
            log = list(self.by_name[comp].log) if comp in self.by_name else []
            raise self._fail(str(err), comp, err.status, log) from None
        except Exception as exc:
            raise self._fail(f"the run failed at t={self.current_time:.9g} s: {exc!r}", None, None, []) from exc
        except BaseException:
            self._finish_csv("the run was interrupted")
            raise
        self._finish_csv(None)
        if self.progress is not None:
            self.progress(1.0)
        result = self._result(None)
        if self.logger is not None:
            self.logger.info(
                "simulated %d steps of %g s (%s)", self.steps_done, self.plan.base_step, self.plan.algorithm
            )
        return result

    def _finish_csv(self, reason: str | None) -> None:
        if self.csv is None:
            return
        self._flush_csv()
        self.csv.finish(None if reason is None else f"stopped at t={self.current_time:.9g} s because {reason}")
        self.csv = None

    def _fail(self, message: str, component, status, log) -> SimulationError:
        self._finish_csv(message)
        result = self._result(f"stopped at t={self.current_time:.9g} s because {message}")
        return SimulationError(
            message, component=component, time=self.current_time, status=status, fmu_log=log, result=result
        )


def simulate(
    path_or_system: str | os.PathLike | System,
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
    temp_dir: str | os.PathLike | None = None,
) -> Result:
    """Run an FMI 2.0 Co-Simulation SSP with a fixed base step.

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
        output (Real, Integer, Boolean, Enumeration) of every component.
    algorithm : {"gauss-seidel", "jacobi"}
        Communication scheme (see the module docstring for the delays).
    output_csv : path-like, optional
        CSV written while the run goes (format in :mod:`auvcosim.master.result`);
        marked ``# PARTIAL`` on its first line if the run fails.
    progress : callable, optional
        Called with the completed fraction (0..1), at most about 100 times.
    logger : logging.Logger, optional
        Receives the FMUs' log messages (prefixed with the component name) and
        a summary line.
    temp_dir : path-like, optional
        Parent of the temporary folders (all removed before returning).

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
    >>> r = simulate("ssp/auv_yaw.ssp", stop_time=10.0, record=["plant.psi"])   # doctest: +SKIP
    >>> r.time[-1]                                                              # doctest: +SKIP
    10.0
    """
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm '{algorithm}' is not one of {', '.join(ALGORITHMS)}")
    problems: list[str] = []
    with Workspace(temp_dir) as ws:
        system, fmus, dirs = open_system(ws, path_or_system, problems)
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
        )
        return _Run(plan, dirs, logger, progress, output_csv).execute()
