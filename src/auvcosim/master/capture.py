"""Captured rows of one run: the raw bytes of the value buffers, copied at the communication points
some observer wants and handed to the observers in chunks (docs/master.md, "Observers").
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .channels import Position
from .fmitypes import BOOLEAN_FAMILIES, CTYPES
from .observers import Observer
from .plan import Plan

__all__ = ["CHUNK_ROWS", "Capture", "Consumer"]

CHUNK_ROWS = 4096
"""Captured rows buffered before they are handed to the observers (bounds memory per run)."""


class Consumer:
    """An observer with the columns and interval it gets."""

    __slots__ = ("every", "names", "observer")

    def __init__(self, observer: Observer, names: tuple[str, ...], every: int):
        self.observer, self.names, self.every = observer, names, every


class Capture:
    """The row buffer of one run and the observers it is handed to.

    Attributes
    ----------
    every : int
        Rows are captured every ``every`` macro steps (the gcd of the observers' intervals; 0: never).
    views : list of memoryview
        The buffers copied, one after the other, into each row.
    rows : bytearray
        Captured rows not yet handed over, raw.
    """

    def __init__(self, plan: Plan, observers: Sequence[Observer]):
        self.plan = plan
        self.observers = list(observers)
        self.views: list[memoryview] = []
        self.rows = bytearray()
        self.rows_done = 0  # rows already handed over
        self.dtype: np.dtype | None = None
        self.fields: dict[str, tuple[str, int, str]] = {}  # variable -> (row field, index in it, channel)
        self.every = 0
        self.consumers: list[Consumer] = []

    def layout(self, in_pos: Position, out_pos: Position) -> None:
        """Each row is the raw bytes of the buffers holding captured values."""
        buffers: dict[int, str] = {}
        names: list[str] = []
        formats: list[Any] = []
        offsets: list[int] = []
        offset = 0
        for e in self.plan.record:
            key = (e.component, e.variable.name)
            ch, idx = in_pos[key] if key in in_pos else out_pos[key]
            if id(ch.values) not in buffers:
                buffers[id(ch.values)] = f"b{len(buffers)}"
                self.views.append(memoryview(ch.values).cast("B"))
                names.append(buffers[id(ch.values)])
                formats.append((np.dtype(CTYPES[ch.family]), (ch.n_values,)))
                offsets.append(offset)
                offset += ctypes.sizeof(ch.values)
            self.fields[e.name] = (buffers[id(ch.values)], idx, e.channel)
        if offset == 0:  # rows without variables (an observer of time only): one pad byte counts them
            self._pad = (ctypes.c_char * 1)()
            self.views.append(memoryview(self._pad).cast("B"))
            names, formats, offsets, offset = ["pad"], [np.uint8], [0], 1
        # typed Any: numpy's stubs type this dict form of dtype differently from one release to the next
        layout: Any = {"names": names, "formats": formats, "offsets": offsets, "itemsize": offset}
        self.dtype = np.dtype(layout)

    def attach(self) -> list[Consumer]:
        """Consumers of the captured rows, and the capture interval (gcd of theirs)."""
        every = self.plan.record_every
        consumers = []
        for ob in self.observers:
            wanted = int(ob.interval) if ob.interval else every
            if wanted < 1:
                raise ValueError(f"observer {type(ob).__name__}: interval {ob.interval!r} must be >= 1 step")
            consumers.append(Consumer(ob, tuple(ob.variables), wanted))
        self.every = math.gcd(*[c.every for c in consumers]) if consumers else 0
        self.consumers = consumers
        return consumers

    def chunk_bytes(self) -> int:
        assert self.dtype is not None
        return CHUNK_ROWS * self.dtype.itemsize

    def flush(self) -> None:
        """Hand the captured rows over to the observers and drop them."""
        assert self.dtype is not None
        n = len(self.rows) // self.dtype.itemsize
        if n == 0:
            return
        plan = self.plan
        k = (self.rows_done + np.arange(n, dtype=np.int64)) * self.every
        t = plan.start_time + k.astype(float) * plan.base_step
        rows = np.frombuffer(bytes(self.rows), dtype=self.dtype, count=n)
        cache: dict[str, np.ndarray] = {}

        def column(name: str) -> np.ndarray:
            if name not in cache:
                field, idx, channel = self.fields[name]
                col = rows[field][:, idx]
                cache[name] = col.astype(bool) if channel in BOOLEAN_FAMILIES else col.copy()
            return cache[name]

        done = self.rows_done
        self.rows_done += n  # handed over once, even if an observer raises below
        self.rows.clear()
        error: BaseException | None = None
        for cons in self.consumers:
            step = cons.every // self.every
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
