"""The calls of each macro step, generated once per phase of the rate pattern as straight-line Python.

Which components communicate and step at macro step ``k`` repeats with the period of the
decimation factors: :class:`Phases` works it out per phase (Gauss-Seidel: the plan's schedule;
Jacobi: step all, then transfer) and :func:`compile_phase` writes its calls out as two functions
(docs/master.md, "Gauss-Seidel", "Jacobi", "Multi-rate", "Cost per step").
"""

from __future__ import annotations

import ctypes
import itertools
import linecache
from collections.abc import Callable, Sequence
from typing import Any

from .channels import Channel, Slot
from .plan import Plan

__all__ = ["PHASE_FILE_PREFIX", "Phases", "compile_phase"]

PHASE_FILE_PREFIX = "<auvcosim phase"
_PHASE_FILE = PHASE_FILE_PREFIX + " {}>"
_PHASES = itertools.count()


def compile_phase(comm: tuple, steps: tuple, gets_first: bool) -> tuple[Callable, Callable | None, list[str]]:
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


class Phases:
    """The compiled phases of one run: ``(comm, step)`` per macro step, cached per phase of the period."""

    def __init__(self, plan: Plan, slots: Sequence[Slot], schedule: Sequence[tuple[Slot, str, list[Channel]]]):
        self.plan = plan
        self.slots = list(slots)
        by_name = {s.name: s for s in self.slots}
        self.order = [by_name[n] for n in plan.order]
        self.schedule = list(schedule)  # Gauss-Seidel: plan.schedule with its channels
        self.generated: list[str] = []  # linecache entries of the compiled phases of this run

    def gauss_seidel(self, k: int | None) -> tuple:
        """(communication ops, step ops) at macro step k (None: the final pass at t_N)."""
        n, h = self.plan.n_steps, self.plan.base_step
        active = [s for s in self.order if k is None or k % s.m == 0]
        comm: list[list] = []  # [slot, set channels, get channels]: a set op and the get op after it, one entry
        for slot, kind, chans in self.schedule:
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

    def jacobi(self, k: int) -> tuple:
        """(step ops, communication ops) of macro step k (stepping from t_k, communicating at t_{k+1})."""
        n, h = self.plan.n_steps, self.plan.base_step
        steps = tuple(s.step_op(min(s.m, n - k) * h) for s in self.slots if k % s.m == 0)
        at = k + 1
        due = [s for s in self.slots if at % s.m == 0 or at == n]
        comm = [(s.name, s.c, (), s.get_ops(s.gets)) for s in due if s.gets]
        comm += [(s.name, s.c, s.set_ops(s.sets), ()) for s in due if s.sets]
        return steps, tuple(comm)

    def compiled(self, comm: tuple, steps: tuple, gets_first: bool) -> tuple:
        """The calls of one phase as two straight-line functions (see :func:`compile_phase`)."""
        comm_fn, step_fn, files = compile_phase(comm, steps, gets_first)
        self.generated.extend(files)
        return comm_fn, step_fn

    def forget(self) -> None:
        """Remove this run's generated sources from :mod:`linecache`."""
        for filename in self.generated:
            linecache.cache.pop(filename, None)
        self.generated.clear()
