"""The compiled stepping loop for systems whose FMUs are all native FMI 2.0 or 3.0 ones (``kernel.c``).

:func:`library` compiles ``kernel.c`` once per source and compiler (cached on disk) and loads it;
:func:`refusal` says why a run cannot use it; :class:`Kernel` turns the run's phases
(:mod:`.phases`) into the C program and drives it in chunks of macro steps, doing between chunks
what :mod:`.loops` does per step (stop flag, progress, handing rows over). docs/master.md, "Kernel".
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import os
import platform
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable
from ctypes import POINTER, Structure, c_double, c_int64, c_size_t, c_void_p
from pathlib import Path
from typing import Any

from .capture import Capture
from .fmitypes import CallFailed
from .phases import Phases
from .plan import Plan
from .signals import StopFlag

__all__ = ["KERNEL_ENV", "Kernel", "is_native", "library", "refusal", "MAX_PERIOD"]

KERNEL_ENV = "AUVCOSIM_KERNEL"
"""Environment variable: ``0`` runs every system on the Python loop (as ``kernel=False`` does)."""

SOURCE = Path(__file__).with_name("kernel.c")
_SOURCE_BYTES = SOURCE.read_bytes()  # read with this module, so that its structures match the library's
FLAGS = ("-std=c99", "-O2", "-g0", "-fno-fast-math", "-ffp-contract=off", "-fno-strict-aliasing", "-fPIC", "-shared")
X86_64_FLAGS = ("-msse2", "-mfpmath=sse")
MAX_PERIOD = 65536
"""Largest period of the rate pattern (lcm of the decimation factors) compiled into one program."""
CHUNK_SECONDS = 0.005
"""[s] wall time aimed at per chunk: the delay before a signal or the time limit is taken."""
FIRST_CHUNK = 16
"""Macro steps of the first chunk (then doubled or halved towards :data:`CHUNK_SECONDS`)."""
MAX_CHUNK = 1 << 20

_SET, _GET, _STEP, _RECORD, _SET3, _GET3, _STEP3 = 0, 1, 2, 3, 4, 5, 6
_COPY_F64, _COPY_I32, _AFFINE_F64, _COPY_I64 = 0, 1, 2, 3
_DONE, _STATUS, _FULL = 0, 1, 2


class _Copy(Structure):
    _fields_ = [("kind", c_int64), ("dst", c_void_p), ("src", c_void_p), ("a", c_double), ("b", c_double)]


class _Op(Structure):
    _fields_ = [
        ("kind", c_int64),
        ("fn", c_void_p),
        ("c", c_void_p),
        ("vr", c_void_p),
        ("n", c_size_t),
        ("values", c_void_p),
        ("copies", c_void_p),
        ("n_copies", c_int64),
        ("dt", c_double),
        ("n_values", c_size_t),
    ]


class _Phase(Structure):
    _fields_ = [("ops", c_void_p), ("n_ops", c_int64)]


class _Program(Structure):
    _fields_ = [
        ("phases", c_void_p),
        ("period", c_int64),
        ("regular_until", c_int64),
        ("tail", c_int64),
        ("t0", c_double),
        ("h", c_double),
        ("record_every", c_int64),
        ("record_shift", c_int64),
        ("views", c_void_p),
        ("view_bytes", c_void_p),
        ("n_views", c_int64),
        ("row_bytes", c_size_t),
        ("rows", c_void_p),
    ]


class _Where(Structure):
    _fields_ = [("k", c_int64), ("op", c_int64), ("rows", c_int64), ("status", c_int64)]


_LAYOUT = (
    ctypes.sizeof(_Copy)
    + 1000 * ctypes.sizeof(_Op)
    + 1000000 * ctypes.sizeof(_Phase)
    + 1000000000 * (ctypes.sizeof(_Program) + 1000 * ctypes.sizeof(_Where))
)

# ---------------------------------------------------------------------------------------- the library


def compiler() -> str | None:
    """The C compiler: ``$CC`` if set and found, else ``cc`` or ``gcc`` on PATH; None if there is none."""
    for cand in (os.environ.get("CC"), "cc", "gcc"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    return None


def _flags() -> tuple[str, ...]:
    return FLAGS + (X86_64_FLAGS if platform.machine() in ("x86_64", "AMD64") else ())


def cache_dir() -> Path:
    """Where built kernels are kept: ``$XDG_CACHE_HOME/auvcosim`` (default ``~/.cache/auvcosim``)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "auvcosim"


_LOADED: dict[tuple[str, bool], Any] = {}  # (library path, holds GIL) -> the function
_BUILT: dict[str, str] = {}  # source hash -> library path, once per process
_READY: dict[bool, Any] = {}  # holds GIL -> the function, once found (no file system access per run)
_NATIVE: dict[str, bool] = {}  # unzip folder -> is_native


def _compile(cc: str, out: Path) -> str | None:
    """Compile kernel.c (as read with this module) into ``out``; None, or the compiler's complaint in one line."""
    try:
        with tempfile.TemporaryDirectory(prefix="auvcosim_kernel_src_") as scratch:
            source = Path(scratch) / "kernel.c"
            source.write_bytes(_SOURCE_BYTES)
            cmd = [cc, *_flags(), str(source), "-o", str(out)]
            env = {**os.environ, "LC_ALL": "C"}
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
    except (OSError, subprocess.SubprocessError) as exc:
        return f"{Path(cc).name} could not be run ({exc})"
    if proc.returncode != 0:
        first = (proc.stderr.strip().splitlines() or [""])[0]
        return f"{Path(cc).name} failed (exit {proc.returncode}): {first[:300]}"
    return None


def library(holds_gil: bool = False) -> tuple[Callable | None, str | None]:
    """``auv_kernel_run`` of the built kernel, or None and a one-line reason.

    Built once per source, flags and compiler into :func:`cache_dir` (the file name carries their
    hash; written under a temporary name and renamed, so concurrent processes never load a half
    written file); where that folder cannot be written, into a temporary folder removed once the
    library is loaded. ``holds_gil``: called through ``ctypes.PyDLL`` (``call="hold"``).
    Found once per process.
    """
    ready = _READY.get(holds_gil)
    if ready is not None:
        return ready, None
    fn, note = _find(holds_gil)
    if fn is not None:
        _READY[holds_gil] = fn
    return fn, note


def _find(holds_gil: bool) -> tuple[Callable | None, str | None]:
    cc = compiler()
    if cc is None:
        return None, "no C compiler ($CC, cc or gcc on PATH) to build the compiled kernel"
    digest = hashlib.sha256(
        b"\0".join([_SOURCE_BYTES, " ".join(_flags()).encode(), cc.encode(), platform.machine().encode()])
    )
    key = digest.hexdigest()[:20]
    path = _BUILT.get(key)
    if path is None:
        folder = cache_dir()
        target = folder / f"kernel-{key}.so"
        if not target.is_file():
            problem: str | None
            try:
                folder.mkdir(parents=True, exist_ok=True)
                fd, tmp = tempfile.mkstemp(prefix=".kernel-", suffix=".so", dir=folder)
                os.close(fd)
            except OSError:
                tmp = ""
            if tmp:
                problem = _compile(cc, Path(tmp))
                if problem is None:
                    os.replace(tmp, target)
                else:
                    os.unlink(tmp)
                    return None, problem
            else:  # the cache cannot be written: build in a temporary folder, load, remove
                with tempfile.TemporaryDirectory(prefix="auvcosim_kernel_") as scratch:
                    out = Path(scratch) / "kernel.so"
                    problem = _compile(cc, out)
                    if problem is not None:
                        return None, problem
                    return _load(str(out), holds_gil, key)
        path = str(target)
    return _load(path, holds_gil, key)


def _load(path: str, holds_gil: bool, key: str) -> tuple[Callable | None, str | None]:
    fn = _LOADED.get((path, holds_gil))
    if fn is None:
        try:
            lib = (ctypes.PyDLL if holds_gil else ctypes.CDLL)(path)
        except OSError as exc:
            return None, f"the compiled kernel could not be loaded ({exc})"
        layout = lib.auv_kernel_layout
        layout.restype = c_int64
        if layout() != _LAYOUT:
            return None, f"the compiled kernel {path} does not match kernel.py (structure sizes differ)"
        fn = lib.auv_kernel_run
        fn.argtypes = (POINTER(_Program), c_int64, c_int64, c_int64, c_int64, POINTER(_Where))
        fn.restype = c_int64
        _LOADED[(path, holds_gil)] = fn
        _BUILT[key] = path
    return fn, None


# ---------------------------------------------------------------------------------------- eligibility


def is_native(unzip_dir: Path) -> bool:
    """True unless the FMU is a pythonfmu one: ``resources/slavemodule.txt``, or a ``*pythonfmu*``
    library in ``binaries/`` (its calls run Python code). Looked at once per folder."""
    key = str(unzip_dir)
    known = _NATIVE.get(key)
    if known is None:
        root = Path(unzip_dir)
        binaries = root / "binaries"
        python = (root / "resources" / "slavemodule.txt").is_file() or (
            binaries.is_dir() and any("pythonfmu" in p.name.lower() for p in binaries.rglob("*"))
        )
        known = _NATIVE[key] = not python
    return known


def refusal(slots: list) -> str | None:
    """Why these components cannot run in the kernel (None: they can): every one must be a native
    FMI 2.0 or 3.0 FMU. Other conditions on the calls are checked when the program is built."""
    for slot in slots:
        inst = slot.inst
        if inst.version not in ("2.0", "3.0"):
            return f"component '{slot.name}' is an FMI {inst.version} FMU"
        if not is_native(inst.unzip_dir):
            return f"component '{slot.name}' is a pythonfmu FMU"
    return None


class NotCompilable(Exception):
    """A call of the plan that the kernel does not make (internal: the run takes the Python loop)."""


def _code(arr: Any) -> str:
    return getattr(arr._type_, "_type_", "?")


def _copy_kind(dst: Any, src: Any) -> int | None:
    """How an element of ``src`` is copied into ``dst`` as Python's ``dst[i] = src[j]`` does; None:
    not by the kernel (a conversion between types, or a Boolean that Python would normalize)."""
    code = _code(dst)
    if code != _code(src):
        return None
    if code == "d":
        return _COPY_F64
    if code in "iIlLqQ" and ctypes.sizeof(dst._type_) in (4, 8):
        return _COPY_I32 if ctypes.sizeof(dst._type_) == 4 else _COPY_I64
    return None


def _element(arr: Any, index: int) -> int:
    return ctypes.addressof(arr) + index * ctypes.sizeof(arr._type_)


def _address(fn: Any) -> int:
    return ctypes.cast(fn, c_void_p).value or 0


# ---------------------------------------------------------------------------------------- the program


class Kernel:
    """The C program of one run, and the loop over its chunks (replaces :func:`.loops.gauss_seidel`
    and :func:`.loops.jacobi` for that run)."""

    def __init__(self, run_c: Callable, plan: Plan, phases: Phases, capture: Capture):
        self.run_c = run_c
        self.plan = plan
        self.capture = capture
        self.jacobi = plan.algorithm == "jacobi"
        n = plan.n_steps
        slots = phases.slots
        self.period = math.lcm(*[s.m for s in slots])
        if self.period > MAX_PERIOD:
            raise NotCompilable(f"the rate pattern's period of {self.period} steps is longer than {MAX_PERIOD}")
        self.regular_until = max(0, n - max(s.m for s in slots))
        self.k_stop = n if self.jacobi else n + 1
        self._keep: list[Any] = []  # every ctypes object the C program points into
        self._channels = {id(ch.values): (slot, ch) for slot in slots for ch in slot.gets + slot.sets}
        self._slots = {slot.name: slot for slot in slots}
        self.labels: list[list[tuple[str, str] | None]] = []
        tables = []
        for k in range(min(self.period, self.regular_until)):
            tables.append(self._phase(phases, k))
        self.tail = len(tables)
        for k in range(self.regular_until, self.k_stop):
            tables.append(self._phase(phases, k))
        phase_array = (_Phase * max(1, len(tables)))(*tables)
        self._keep.append(phase_array)
        # the row buffer: CHUNK_ROWS rows, the raw bytes of the captured buffers as capture.py copies them
        views = capture.views
        addresses = (c_void_p * len(views))(*[ctypes.addressof(ctypes.c_char.from_buffer(v)) for v in views])
        sizes = (c_size_t * len(views))(*[v.nbytes for v in views])
        self.row_bytes = sum(v.nbytes for v in views)
        self.limit = capture.chunk_bytes()
        self.buffer = (ctypes.c_char * max(1, self.limit))()
        self.view = memoryview(self.buffer).cast("B")
        self._keep += [addresses, sizes]
        self.program = _Program(
            phases=ctypes.addressof(phase_array),
            period=self.period,
            regular_until=self.regular_until,
            tail=self.tail,
            t0=plan.start_time,
            h=plan.base_step,
            record_every=capture.every if capture.every else n + 2,
            record_shift=1 if self.jacobi else 0,
            views=ctypes.addressof(addresses),
            view_bytes=ctypes.addressof(sizes),
            n_views=len(views),
            row_bytes=self.row_bytes,
            rows=ctypes.addressof(self.buffer),
        )
        self.where = _Where()
        self.pending_rows = 0  # rows in the buffer not yet appended to the capture (read by salvage)

    def _phase(self, phases: Phases, k: int) -> _Phase:
        """The operations of macro step ``k``'s phase, as :func:`.phases.compile_phase` writes them."""
        ops: list[_Op] = []
        labels: list[tuple[str, str] | None] = []

        def entry(op: str, fn: Any, arr: Any, hot: Any) -> tuple[int, int, int]:
            """(kind, function address, nValues) of a get or set: FMI 2.0's unchecked function, or
            FMI 3.0's raw one with the channel's number of values."""
            slot, ch = self._channels[id(arr)]
            if ch.family in ("String", "fmi3String"):
                raise NotCompilable(f"component '{slot.name}': String values are passed on the Python loop")
            if slot.inst.version == "3.0":
                raw = slot.inst.raw.get(f"{op}{ch.family}")
                if raw is None:
                    raise NotCompilable(f"component '{slot.name}': {getattr(fn, '__name__', op)} has no C entry")
                return (_SET3 if op == "Set" else _GET3), _address(raw), ch.n_values
            if hot is None:
                raise NotCompilable(f"component '{slot.name}': {getattr(fn, '__name__', op)} has no C entry")
            return (_SET if op == "Set" else _GET), _address(hot), 0

        def sets(name: str, c: Any, items: tuple) -> None:
            for fn, vr, nv, arr, ident, affine, hot in items:
                kind_of_call, address_of_call, n_values = entry("Set", fn, arr, hot)
                copies = []
                for di, sa, si in ident:
                    kind = _copy_kind(arr, sa)
                    if kind is None:
                        raise NotCompilable(f"component '{name}': a connection converts between types")
                    copies.append(_Copy(kind, _element(arr, di), _element(sa, si), 0.0, 0.0))
                for di, sa, si, fa, fb in affine:
                    if _code(arr) != "d" or _code(sa) != "d":
                        raise NotCompilable(f"component '{name}': a linear transformation of a non-Real value")
                    copies.append(_Copy(_AFFINE_F64, _element(arr, di), _element(sa, si), float(fa), float(fb)))
                table = (_Copy * max(1, len(copies)))(*copies)
                self._keep.append(table)
                address = ctypes.addressof
                ops.append(
                    _Op(kind_of_call, address_of_call, c, address(vr), nv, address(arr), address(table), len(copies))
                )
                ops[-1].n_values = n_values
                labels.append((name, getattr(fn, "__name__", "set")))

        def gets(name: str, c: Any, items: tuple) -> None:
            for fn, vr, nv, arr, hot in items:
                kind_of_call, address_of_call, n_values = entry("Get", fn, arr, hot)
                ops.append(_Op(kind_of_call, address_of_call, c, ctypes.addressof(vr), nv, ctypes.addressof(arr)))
                ops[-1].n_values = n_values
                labels.append((name, getattr(fn, "__name__", "get")))

        def communicate(comm: tuple, gets_first: bool) -> None:
            for name, c, set_ops, get_ops in comm:
                if gets_first:
                    gets(name, c, get_ops)
                    sets(name, c, set_ops)
                else:
                    sets(name, c, set_ops)
                    gets(name, c, get_ops)

        def step(steps: tuple) -> None:
            for name, c, _do_step, dt, hot in steps:
                inst = self._slots[name].inst
                if inst.version == "3.0":
                    ops.append(_Op(_STEP3, _address(inst.fmu.dll.fmi3DoStep), c, None, 0, None, None, 0, float(dt)))
                elif hot is None:
                    raise NotCompilable(f"component '{name}': fmi2DoStep has no C entry")
                else:
                    ops.append(_Op(_STEP, _address(hot), c, None, 0, None, None, 0, float(dt)))
                labels.append((name, "fmi2DoStep"))

        def record() -> None:
            ops.append(_Op(_RECORD))
            labels.append(None)

        if self.jacobi:
            steps, comm = phases.jacobi(k)
            step(steps)
            communicate(comm, True)
            record()
        else:
            comm, steps = phases.gauss_seidel(k if k < self.plan.n_steps else None)
            communicate(comm, False)
            record()
            step(steps)
        table = (_Op * max(1, len(ops)))(*ops)
        self._keep.append(table)
        self.labels.append(labels)
        return _Phase(ctypes.addressof(table), len(ops))

    def _labels_at(self, k: int) -> list[tuple[str, str] | None]:
        return self.labels[k % self.period if k < self.regular_until else self.tail + k - self.regular_until]

    def locate(self) -> tuple[str | None, str | None, int]:
        """(component, function, step) of the call being made now (read by the watchdog's thread)."""
        k, op = int(self.where.k), int(self.where.op)
        try:
            label = self._labels_at(k)[op]
        except IndexError:
            label = None
        return (label[0], label[1], k) if label else (None, None, k)

    def salvage(self) -> None:
        """Append the rows of the chunk being run to the capture (a hung call: the process ends)."""
        rows = int(self.where.rows) - self.pending_rows
        if rows > 0:
            start = self.pending_rows * self.row_bytes
            self.capture.rows += self.view[start : start + rows * self.row_bytes]
            self.pending_rows += rows

    def run(self, progress: Callable | None, stop: StopFlag, position: Any) -> None:
        """The run's macro steps, in chunks (the semantics of :mod:`.loops`)."""
        plan, capture = self.plan, self.capture
        t0, h, n = plan.start_time, plan.base_step, plan.n_steps
        k_stop, run_c, program, where = self.k_stop, self.run_c, ctypes.byref(self.program), self.where
        where_ref = ctypes.byref(where)
        rows, flush, limit, row_bytes, view = capture.rows, capture.flush, self.limit, self.row_bytes, self.view
        every = max(1, -(-n // 100)) if progress is not None and n > 0 else None
        next_progress = every if every else -1
        pending, take = stop.cell, stop.take
        chunk = FIRST_CHUNK
        k, op = 0, 0
        if self.jacobi and capture.every:  # the row at t0
            for v in capture.views:
                rows += v
        try:
            while k < k_stop:
                if pending[0]:
                    take()
                k_end = min(k_stop, k + chunk)
                if next_progress >= k:
                    k_end = min(k_end, next_progress + 1)
                clock = time.perf_counter()
                while True:
                    capacity = max(1, (limit - len(rows)) // row_bytes)
                    self.pending_rows = 0
                    why = run_c(program, k, op, k_end, capacity, where_ref)
                    got = where.rows - self.pending_rows
                    if got:
                        rows += view[self.pending_rows * row_bytes : where.rows * row_bytes]
                    self.pending_rows = where.rows
                    k, op = where.k, where.op
                    if why == _DONE:
                        break
                    if why == _FULL:
                        flush()
                        continue
                    status = where.status
                    if status == 1:  # fmi2Warning: the run goes on, as on the Python loop
                        op += 1
                        continue
                    label = self._labels_at(k)[op]
                    assert label is not None
                    raise CallFailed(label[0], label[1], int(status))
                if k - 1 == next_progress:
                    progress(next_progress / n)  # type: ignore[misc]
                    next_progress += every  # type: ignore[operator]
                elapsed = time.perf_counter() - clock
                if elapsed < CHUNK_SECONDS / 2 and chunk < MAX_CHUNK:
                    chunk *= 2
                elif elapsed > 2 * CHUNK_SECONDS and chunk > 1:
                    chunk //= 2
        finally:
            position.steps_done = min(k, n)
            position.time = t0 + min(k, n) * h
