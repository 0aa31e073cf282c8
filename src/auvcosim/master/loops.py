"""The fixed-step loops: Gauss-Seidel and Jacobi over the compiled phases of :mod:`.phases`.

Per macro step a loop checks the stop flag (:mod:`.signals`: a signal or the time limit, taken
here, between FMU calls), calls the phase's generated functions, copies the captured row
(:mod:`.capture`) and reports progress. Semantics: docs/master.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from .capture import Capture
from .fmitypes import CallFailed
from .phases import Phases
from .plan import Plan
from .signals import StopFlag

__all__ = ["PROGRESS_CALLS", "Position", "gauss_seidel", "jacobi"]

PROGRESS_CALLS = 100
"""The progress callback is called at most about this many times per run."""


class Position:
    """Where a loop stopped: macro steps done and the time reached [s] (set however the loop ends)."""

    __slots__ = ("steps_done", "time")

    def __init__(self, start_time: float):
        self.steps_done = 0
        self.time = start_time


def _setup(plan: Plan, phases: Phases, capture: Capture, progress: Callable | None) -> tuple[int, int, Any, int]:
    slots = phases.slots
    period = math.lcm(*[s.m for s in slots])
    regular_until = max(0, plan.n_steps - max(s.m for s in slots))
    if progress is not None and plan.n_steps > 0:
        every = max(1, -(-plan.n_steps // PROGRESS_CALLS))
    else:
        every = None
    # rows are captured at k % r == 0; r = 0 (nobody wants rows): at no step
    r = capture.every if capture.every else plan.n_steps + 2
    return period, regular_until, every, r


def gauss_seidel(
    plan: Plan, phases: Phases, capture: Capture, progress: Callable | None, stop: StopFlag, position: Position
) -> None:
    t0, h, n = plan.start_time, plan.base_step, plan.n_steps
    period, regular_until, every, r = _setup(plan, phases, capture, progress)
    prog: Any = progress
    next_progress = every if every else -1
    cache: list[tuple | None] = [None] * period  # phase of the rate pattern, compiled on first use
    rec_views, rec_bytes, flush, limit = capture.views, capture.rows, capture.flush, capture.chunk_bytes()
    compiled, phase_at = phases.compiled, phases.gauss_seidel
    pending, take = stop.cell, stop.take
    k = 0
    try:
        for k in range(n + 1):
            if pending[0]:
                take()
            if k < regular_until:
                phase = cache[k % period]
                if phase is None:
                    comm, steps = phase_at(k)
                    phase = cache[k % period] = compiled(comm, steps, False)
            else:
                comm, steps = phase_at(k if k < n else None)
                phase = compiled(comm, steps, False)
            comm_fn, step_fn = phase
            bad = comm_fn()
            if bad is not None:
                raise CallFailed(*bad)
            if k % r == 0:
                for view in rec_views:
                    rec_bytes += view
                if len(rec_bytes) >= limit:
                    flush()
            if step_fn is not None:
                bad = step_fn(t0 + k * h)
                if bad is not None:
                    raise CallFailed(*bad)
            if k == next_progress:
                prog(k / n)
                next_progress += every
    finally:
        position.steps_done = k if k < n else n
        position.time = t0 + k * h
        phases.forget()


def jacobi(
    plan: Plan, phases: Phases, capture: Capture, progress: Callable | None, stop: StopFlag, position: Position
) -> None:
    t0, h, n = plan.start_time, plan.base_step, plan.n_steps
    period, regular_until, every, r = _setup(plan, phases, capture, progress)
    prog: Any = progress
    next_progress = every if every else -1
    cache: list[tuple | None] = [None] * period  # phase of the rate pattern, compiled on first use
    rec_views, rec_bytes, flush, limit = capture.views, capture.rows, capture.flush, capture.chunk_bytes()
    compiled, phase_at = phases.compiled, phases.jacobi
    pending, take = stop.cell, stop.take
    k = 0
    if capture.every:
        for view in rec_views:
            rec_bytes += view
    try:
        for k in range(n):
            if pending[0]:
                take()
            if k < regular_until:
                phase = cache[k % period]
                if phase is None:
                    steps, comm = phase_at(k)
                    phase = cache[k % period] = compiled(comm, steps, True)
            else:
                steps, comm = phase_at(k)
                phase = compiled(comm, steps, True)
            comm_fn, step_fn = phase
            if step_fn is not None:
                bad = step_fn(t0 + k * h)
                if bad is not None:
                    raise CallFailed(*bad)
            bad = comm_fn()
            if bad is not None:
                raise CallFailed(*bad)
            if (k + 1) % r == 0:
                for view in rec_views:
                    rec_bytes += view
                if len(rec_bytes) >= limit:
                    flush()
            if k == next_progress:
                prog(k / n)
                next_progress += every
        k = n
    finally:
        position.steps_done = k
        position.time = t0 + k * h
        phases.forget()
