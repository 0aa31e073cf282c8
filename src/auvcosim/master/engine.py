"""One run of a plan: initialize the instances, run a loop, stop on failures, signals and the time limit,
and build the :class:`~auvcosim.master.result.Result`.

The parts: FMI bindings (:mod:`.fmi1`, :mod:`.fmi2`, :mod:`.fmi3`), instances (:mod:`.instance`,
:mod:`.pool`), buffers (:mod:`.channels`), generated calls (:mod:`.phases`), loops (:mod:`.loops`),
signals and time limit (:mod:`.signals`, :mod:`.watchdog`), captured rows (:mod:`.capture`),
observers (:mod:`.observers`). What the master does and why: docs/master.md.
"""

from __future__ import annotations

import logging
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from ctypes import c_char_p, c_uint
from typing import Any

import numpy as np

from . import channels, fmi1, fmi2, fmi3, instance, kernel, loops, pool
from .capture import CHUNK_ROWS, Capture
from .channels import Slot, check, wire
from .errors import SimulationError, SimulationTimeout
from .fmitypes import BOOLEAN_FAMILIES, CTYPES, KIND, NUMPY, CallFailed
from .instance import LOG_LIMIT
from .observers import CsvRecorder, MemoryRecorder, Observer, RunInfo, RunOutcome
from .phases import Phases
from .plan import Plan, family_of
from .pool import CALL_CONVENTIONS, InstancePool
from .result import Result
from .signals import Interrupted, StopFlag, Terminated, TimeLimitReached, interruption, taking_signals
from .watchdog import EXIT_TIMEOUT, Hung, Watchdog, Where, timeout_reason

__all__ = ["run_plan", "Run", "LOG_LIMIT", "CHUNK_ROWS", "CALL_CONVENTIONS", "EXIT_TIMEOUT", "Terminated"]

# the master's own files: a frame there holding ``slot`` or ``inst`` names the component of a hung call
_MASTER_FILES = frozenset(str(m.__file__) for m in (sys.modules[__name__], channels, fmi1, fmi2, fmi3, instance, pool))


class Run:
    """State of one simulation run (semantics: docs/master.md)."""

    def __init__(
        self,
        plan: Plan,
        pool: InstancePool,
        observers: Sequence[Observer],
        logger: logging.Logger | None,
        progress: Callable[[float], None] | None,
        timeout: float | None = None,
        cleanups: Sequence[Callable[[], object]] = (),
        use_kernel: bool = True,
    ):
        self.plan = plan
        self.pool = pool
        self.use_kernel = use_kernel
        self.kernel: kernel.Kernel | None = None
        self.loop = "python"  # or "kernel": which loop ran the steps
        self.timeout = timeout
        self.cleanups = list(cleanups)  # called before the process ends on a native hang
        self.watchdog: Watchdog | None = None
        self._started: list[Observer] = []
        self._finish_lock = threading.Lock()
        self._finished = False
        self.logger = logger
        self.progress = progress
        names = [c.name for c in plan.system.components]
        self.slots = [Slot(pool.instances[n], plan.components[n]) for n in names]
        self.by_name = {s.name: s for s in self.slots}
        self.observers = list(observers)
        self.capture = Capture(plan, self.observers)
        self.phases = Phases(plan, self.slots, [])
        self.stop = StopFlag()
        self.position = loops.Position(plan.start_time)
        self.failed: dict[str, int] = {}
        self.warnings: list[str] = []
        self.timing: dict[str, float] = {}  # [s] wall time of the phases of the run

    @property
    def steps_done(self) -> int:
        return self.position.steps_done

    @property
    def current_time(self) -> float:
        return self.position.time

    def _build_buffers(self) -> None:
        schedule, in_pos, out_pos = wire(self.plan, self.slots)
        self.phases = Phases(self.plan, self.slots, schedule)
        self.capture.layout(in_pos, out_pos)

    # ------------------------------------------------------------------ lifecycle

    def _apply_start_values(self, slot: Slot, inputs: bool) -> None:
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
            if CTYPES[family] is c_char_p:
                vals = (c_char_p * n)(*[str(x).encode("utf-8") for _, x in items])
            elif family in BOOLEAN_FAMILIES:
                vals = (CTYPES[family] * n)(*[1 if x else 0 for _, x in items])
            else:
                vals = (CTYPES[family] * n)(*[x for _, x in items])
            setter = inst.accessor("Set", family, n)
            check(slot, getattr(setter, "__name__", family), setter(slot.c, vr, n, vals))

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
                check(slot, ch.get.__name__, ch.get(slot.c, ch.vr, ch.n, ch.values))

    def _set_all(self) -> None:
        for slot in self.slots:
            for ch in slot.sets:
                check(slot, ch.set.__name__, ch.set(slot.c, ch.vr, ch.n, ch.values))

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
        take = self.stop.take  # a signal or the time limit, taken between FMU calls
        for slot in self.slots:
            take()
            self.pool.prepare(slot.inst, t0)
        self.timing["instantiate_s"] = time.perf_counter() - clock
        clock = time.perf_counter()
        for slot in self.slots:
            slot.bind_functions()
        for slot in self.slots:
            take()
            fn = slot.inst.fn
            check(slot, slot.inst.names["fmi2SetupExperiment"], fn["fmi2SetupExperiment"](slot.c, 0, 0.0, t0, 1, stop))
            self._apply_start_values(slot, inputs=False)
        for slot in self.slots:
            take()
            check(
                slot,
                slot.inst.names["fmi2EnterInitializationMode"],
                slot.inst.fn["fmi2EnterInitializationMode"](slot.c),
            )
            slot.inst.state = "initialized"
            self._apply_start_values(slot, inputs=True)
        limit = len(self.slots) + 2
        for iteration in range(limit):
            take()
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
        take()
        for slot in self.slots:
            check(
                slot, slot.inst.names["fmi2ExitInitializationMode"], slot.inst.fn["fmi2ExitInitializationMode"](slot.c)
            )
        if plan.algorithm == "jacobi":
            self._get_all()
            self._transfer_all(compare=False)
            self._set_all()
        self.timing["initialize_s"] = time.perf_counter() - clock

    def _choose_loop(self) -> Callable[[Callable | None, Any, Any], None]:
        """The compiled kernel where this run can use it, else the Python loop (docs/master.md, "Kernel")."""
        if self.use_kernel and os.environ.get(kernel.KERNEL_ENV, "").strip() != "0":
            if kernel.refusal(self.slots) is None:
                run_c, note = kernel.library(any(s.inst.holds_gil for s in self.slots))
                if run_c is None:
                    self.warnings.append(f"the steps ran on the Python loop: {note}")
                else:
                    try:
                        self.kernel = kernel.Kernel(run_c, self.plan, self.phases, self.capture)
                    except kernel.NotCompilable:
                        self.kernel = None
                    else:
                        self.loop = "kernel"
                        return self.kernel.run
        python_loop = loops.jacobi if self.plan.algorithm == "jacobi" else loops.gauss_seidel
        return lambda progress, stop, position: python_loop(
            self.plan, self.phases, self.capture, progress, stop, position
        )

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
        self.capture.attach()
        started: list[Observer] = []
        self._started = started
        outcome: RunOutcome | None = None
        watchdog = None
        if self.timeout is not None:
            watchdog = Watchdog(self.stop, self.timeout, self.abandon, _MASTER_FILES)
        self.watchdog = watchdog
        with taking_signals(self.stop):  # also while the observers finish (a CSV being closed)
            try:
                info = self._info()
                for ob in self.observers:
                    ob.start(info)
                    started.append(ob)
                if watchdog is not None:
                    watchdog.start()
                try:
                    try:
                        self._initialize()
                        clock = time.perf_counter()
                        loop = self._choose_loop()
                        self.timing["kernel_s"] = time.perf_counter() - clock
                        clock, cpu = time.perf_counter(), time.process_time()
                        try:
                            loop(self.progress, self.stop, self.position)
                            self.capture.flush()  # the last rows, under the time limit too
                            self.stop.take()  # a request that came during the last rows: not complete
                        finally:
                            self.timing["steps_s"] = time.perf_counter() - clock
                            self.timing["steps_cpu_s"] = time.process_time() - cpu
                    except CallFailed as f:
                        self.failed[f.component] = f.status  # decides what may still be called on it
                        raise
                    finally:
                        if watchdog is not None:
                            watchdog.stop()
                        self.pool.end_run(self.failed, self.warnings)
                except CallFailed as f:
                    if watchdog is not None and watchdog.fired:  # a hung call interrupted inside the FMU
                        outcome, error = self._timed_out(watchdog, f.component)
                        raise error from None
                    signum = self.stop.signum
                    if self.stop.forced and signum is not None:  # a second signal, inside the FMU's code
                        what = signal.Signals(signum).name
                        outcome = self._outcome("interrupted", f"the run was interrupted ({what})", None)
                        raise interruption(signum) from None
                    outcome, error = self._failed(f)
                    raise error from None
                except SimulationError as err:
                    comp = err.component
                    log = list(self.by_name[comp].inst.log) if comp in self.by_name else list(err.fmu_log)
                    outcome = self._outcome("failed", str(err), comp)
                    raise SimulationError(
                        str(err), component=comp, time=self.current_time, status=err.status, fmu_log=log
                    ) from None
                except TimeLimitReached:
                    outcome, error = self._timed_out(None, None)
                    raise error from None
                except Hung:
                    outcome, error = self._timed_out(watchdog, None)
                    raise error from None
                except Exception as exc:
                    outcome = self._outcome("failed", f"the run failed at t={self.current_time:.9g} s: {exc!r}", None)
                    raise SimulationError(outcome.reason or "", component=None, time=self.current_time) from exc
                except BaseException as exc:
                    what = signal.Signals(exc.signum).name if isinstance(exc, Interrupted) else type(exc).__name__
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

    def _failed(self, f: CallFailed) -> tuple[RunOutcome, SimulationError]:
        """Outcome and error of a run stopped by an FMI call that failed."""
        slot = self.by_name[f.component]
        status = slot.inst.status_name(f.status)
        log = list(slot.inst.log)
        # the last three distinct messages (an FMU may repeat one, e.g. at init and at each doStep)
        distinct = list(dict.fromkeys(" ".join(line.split()) for line in reversed(log)))[:3]
        recent = " | ".join(reversed(distinct))
        tail = f"; FMU log: {recent}" if log else "; the FMU logged nothing"
        function = slot.inst.names.get(f.function, f.function)
        message = f"component '{f.component}': {function} returned {status} at t={self.current_time:.9g} s{tail}"
        outcome = self._outcome("failed", message, f.component)
        error = SimulationError(message, component=f.component, time=self.current_time, status=status, fmu_log=log)
        return outcome, error

    def _timed_out(self, watchdog: Watchdog | None, component: str | None) -> tuple[RunOutcome, SimulationError]:
        """Outcome and error of a run stopped by its time limit: between calls (``watchdog`` None, no
        component to blame) or in a call that hung (located by the watchdog)."""
        where = watchdog.where if watchdog is not None else None
        comp = component or (where.component if where else None)
        reason = timeout_reason(self.timeout, where, comp, self.current_time)
        log = list(self.by_name[comp].inst.log) if comp in self.by_name else []
        outcome = self._outcome("timeout", reason, comp)
        return outcome, SimulationTimeout(reason, component=comp, time=self.current_time, status="timeout", fmu_log=log)

    def abandon(self, where: Where) -> None:
        """Called by the watchdog when the engine is stuck in native code: finish what can be finished.

        The engine's thread is blocked inside an FMU call and cannot be interrupted; this thread
        hands the rows captured so far to the observers, finishes them with a "timeout"
        outcome (a CSV is closed as partial), removes the temporary folders and ends the process
        (:data:`~auvcosim.master.watchdog.EXIT_TIMEOUT`).
        """
        if where.step is not None:
            self.position.steps_done = where.step
            self.position.time = self.plan.start_time + where.step * self.plan.base_step
        if self.kernel is not None:
            self.kernel.salvage()  # the rows of the chunk being run
        reason = timeout_reason(self.timeout, where, where.component, self.current_time)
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
            self.capture.flush()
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
    use_kernel: bool = True,
) -> Result:
    """Execute a plan on a pool's instances; the Simulator's ``run`` in one function.

    ``load_timing`` (the Simulator's ``load_s``) is copied into ``meta["timing"]``;
    ``cleanups`` are called if a native hang ends the process (see :mod:`.watchdog`);
    ``use_kernel`` False keeps the steps on the Python loop (see :mod:`.kernel`).
    """
    if timeout is not None and not (isinstance(timeout, (int, float)) and math.isfinite(timeout) and timeout > 0):
        raise ValueError(f"timeout = {timeout!r} s must be a positive finite number of seconds")
    names = tuple(e.name for e in plan.columns)
    kinds = {e.name: KIND.get(e.channel, "f") for e in plan.columns}
    dtypes = {e.name: NUMPY.get(e.channel, "f8") for e in plan.columns}
    memory = MemoryRecorder(names, interval=None, dtypes=dtypes) if keep and names else None
    attached: list[Observer] = []
    if memory is not None:
        attached.append(memory)
    csv_recorder = CsvRecorder(output_csv, names, interval=None, kinds=kinds) if output_csv is not None else None
    if csv_recorder is not None:
        attached.append(csv_recorder)
    attached += list(observers)
    run = Run(plan, pool, attached, logger, progress, timeout, cleanups, use_kernel)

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
        "loop": run.loop,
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
