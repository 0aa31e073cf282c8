"""The time limit of a run: a thread that waits, asks the loop to stop, and deals with calls that hang.

At the limit it requests the run's :class:`~auvcosim.master.signals.StopFlag`; the loop takes it
between FMU calls and the run ends as "the time limit of ... was reached at t = ...". Only if the
run has not stopped :data:`TIMEOUT_GRACE` later does a call hang: the watchdog then names it
and interrupts it (docs/master.md, "Time limit").
"""

from __future__ import annotations

import ctypes
import faulthandler
import linecache
import re
import sys
import threading
from collections.abc import Callable, Collection
from dataclasses import dataclass

from . import kernel, loops
from .observers import Observer
from .phases import PHASE_FILE_PREFIX
from .signals import TIME_LIMIT, StopFlag

__all__ = ["EXIT_TIMEOUT", "TIMEOUT_GRACE", "HARD_EXIT_MARGIN", "Hung", "Watchdog", "Where", "timeout_reason"]

EXIT_TIMEOUT = 124
"""Exit status of a process ended because an FMU call into native code hung past the time limit."""

TIMEOUT_GRACE = 2.0
"""[s] after the time limit, how long the loop may take to stop between FMU calls before the call
being made counts as hanging; the same again, after it was interrupted, before it counts as stuck
in native code (the process then ends)."""

HARD_EXIT_MARGIN = 5.0
"""[s] after both grace periods: faulthandler dumps every thread's traceback and ends the process,
for a call stuck in native code that also holds the GIL (the watchdog thread cannot run then)."""

_LOOPS = ("gauss_seidel", "jacobi")
_LOOPS_FILE = loops.__file__
_KERNEL_FILE = kernel.__file__


class Hung(BaseException):
    """Raised asynchronously in the engine's thread in a call that hangs past the time limit (internal)."""


@dataclass
class Where:
    """Where the engine's thread was when a call hung."""

    component: str | None = None
    function: str | None = None
    step: int | None = None
    observer: str | None = None


def locate(frame, files: Collection[str]) -> Where:
    """Find the component and FMI function from the engine's frames (no per-step bookkeeping).

    Walks from the innermost frame outwards: an observer method on the way is named; a compiled
    phase (:func:`auvcosim.master.phases.compile_phase`) gives the component and FMI function
    from the comment of its current line; a stepping loop (:mod:`.loops`) gives the step index
    ``k``, the compiled kernel (:mod:`.kernel`) the step and the call it is making; during
    initialization, the first frame of the master's ``files`` holding ``slot`` or
    ``inst`` gives the component and the function.
    """
    where = Where()
    while frame is not None:
        code = frame.f_code
        try:
            local = frame.f_locals
        except Exception:  # noqa: BLE001
            local = {}
        me = local.get("self")
        if where.observer is None and isinstance(me, Observer) and code.co_filename not in files:
            where.observer = f"{type(me).__name__}.{code.co_name}"
        if code.co_filename.startswith(PHASE_FILE_PREFIX) and where.component is None:
            line = linecache.getline(code.co_filename, frame.f_lineno)
            if "#" in line:
                component, _, function = line.rsplit("#", 1)[1].strip().partition("\t")
                where.component, where.function = component, function
        elif code.co_filename == _KERNEL_FILE and code.co_name == "run" and isinstance(me, kernel.Kernel):
            # the compiled kernel keeps the step and operation it is at in memory
            where.component, where.function, where.step = me.locate()
            return where
        elif code.co_filename == _LOOPS_FILE and code.co_name in _LOOPS:
            k = local.get("k")
            where.step = k if isinstance(k, int) else None
            return where  # between calls (recording, progress): no component to blame
        elif code.co_filename in files:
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


def timeout_reason(timeout: float | None, where: Where | None, component: str | None, t: float) -> str:
    """The sentence of a run stopped by its time limit; ``where`` is None if the loop stopped in time."""
    limit = f"the time limit of {timeout:g} s" if timeout is not None else "the time limit"
    if where is None:
        return f"{limit} was reached at t={t:.9g} s"
    late = f"{TIMEOUT_GRACE:g} s after {limit}"
    if where.observer is not None:
        return f"observer {where.observer} was still running {late} (t={t:.9g} s)"
    if component is not None:
        func = where.function if where.function else "an FMI call"
        return f"component '{component}': {func} had not returned {late} (t={t:.9g} s)"
    return f"the run had not stopped {late} (t={t:.9g} s)"


_SET_ASYNC_EXC = ctypes.pythonapi.PyThreadState_SetAsyncExc
_SET_ASYNC_EXC.argtypes = (ctypes.c_ulong, ctypes.py_object)
_SET_ASYNC_EXC.restype = ctypes.c_int
_CLEAR_ASYNC_EXC = ctypes.PYFUNCTYPE(ctypes.c_int, ctypes.c_ulong, ctypes.c_void_p)(
    ("PyThreadState_SetAsyncExc", ctypes.pythonapi)
)


class Watchdog:
    """Wall-time limit of one run, at no per-step cost beyond the loop's test of the stop flag.

    At the limit it requests ``flag`` (:data:`~auvcosim.master.signals.TIME_LIMIT`). If the run
    has not stopped :data:`TIMEOUT_GRACE` later, it locates the engine (:func:`locate`) and
    raises :class:`Hung` in the engine's thread asynchronously: Python code (a pythonfmu FMU's,
    an observer's) gets it at its next bytecode. If the engine has still not stopped after
    another :data:`TIMEOUT_GRACE`, it is blocked in native code that cannot be interrupted:
    ``abandon(where)`` writes what can be written and ends the process.
    """

    def __init__(self, flag: StopFlag, timeout: float, abandon: Callable[[Where], None], files: Collection[str]):
        self.flag = flag
        self.timeout = float(timeout)
        self.abandon = abandon
        self.files = frozenset(files)
        self.fired = False  # Hung was raised: a call hung
        self.where: Where | None = None
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._target = threading.get_ident()
        self._thread = threading.Thread(target=self._watch, name="auvcosim-run-timeout", daemon=True)
        self._hard = False

    def start(self) -> None:
        try:
            faulthandler.dump_traceback_later(self.timeout + 2 * TIMEOUT_GRACE + HARD_EXIT_MARGIN, exit=True)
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
        self.flag.request(TIME_LIMIT)  # taken by the loop between FMU calls
        if self._done.wait(TIMEOUT_GRACE):
            return
        with self._lock:
            if self._done.is_set():
                return
            frame = sys._current_frames().get(self._target)
            self.where = locate(frame, self.files)
            self.fired = True
            _SET_ASYNC_EXC(self._target, Hung)
        if self._done.wait(TIMEOUT_GRACE):
            return
        with self._lock:
            if self._done.is_set():
                return
        self.abandon(self.where)
