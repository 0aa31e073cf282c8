"""Observers: the one way to watch a run while it goes.

An :class:`Observer` names the variables it needs and how often it wants them;
the engine records those values at the communication points and hands them
over in bounded chunks (:meth:`Observer.rows`), so memory stays flat whatever
the length of the run, and the stepping loop never grows with a new need.
This is libcosim's idea of observers attached to an execution.

Shipped observers:

- :class:`MemoryRecorder` keeps the rows (the ``data`` of a :class:`Result`);
- :class:`EnvelopeRecorder` keeps a bounded decimated copy (min and max per
  bucket of rows), e.g. for a plot of a run of any length;
- :class:`CsvRecorder` streams them to a CSV file (format in :mod:`.result`);
- :class:`Metrics` accumulates tracking and actuator metrics at the full step
  rate without storing anything per step.

Call sequence, for every run the observer is given to::

    start(info)                 before the first FMU call of the run
    rows(k, t, values) ...      zero or more chunks, in time order, without gaps
    finish(outcome)             always, after the last chunk (also when the run
                                fails or is interrupted)

Examples
--------
>>> class PeakPsi(Observer):                                     # doctest: +SKIP
...     variables = ("plant.psi",)
...     interval = 1                                             # every macro step
...     def start(self, info): self.peak = 0.0
...     def rows(self, k, t, values): self.peak = max(self.peak, abs(values["plant.psi"]).max())
>>> simulate("heading.ssp", observers=[p := PeakPsi()]); p.peak   # doctest: +SKIP
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .result import CsvWriter

__all__ = ["Observer", "RunInfo", "RunOutcome", "MemoryRecorder", "EnvelopeRecorder", "CsvRecorder", "Metrics"]


@dataclass(frozen=True)
class RunInfo:
    """What an observer learns when a run starts.

    Attributes
    ----------
    start_time, stop_time, base_step : float
        [s]; communication points are ``t_k = start_time + k*base_step``.
    n_steps : int
        Number of macro steps (``k = 0 .. n_steps``).
    algorithm : str
    parameter_set : str or None
    parameters : dict
        ``component.variable -> value`` overrides of this run.
    variables : tuple of str
        Every variable recorded in this run (a superset of the observer's).
    units : dict of str to str
        Unit of each recorded variable (``""`` if unknown).
    system : str
        Name of the system (the SSD's ``ssd:System`` name).
    """

    start_time: float
    stop_time: float
    base_step: float
    n_steps: int
    algorithm: str
    parameter_set: str | None
    parameters: dict = field(default_factory=dict)
    variables: tuple = ()
    units: dict = field(default_factory=dict)
    system: str = ""


@dataclass(frozen=True)
class RunOutcome:
    """How a run ended.

    Attributes
    ----------
    status : str
        ``"complete"``, ``"failed"`` (an FMU call failed or initialization did
        not converge), ``"interrupted"`` (KeyboardInterrupt, SIGTERM) or
        ``"timeout"``.
    reason : str or None
        Why it stopped early (None when complete).
    component : str or None
        The component to blame, if one is.
    time : float
        Last communication point reached [s].
    steps : int
        Macro steps completed.
    fmu_log : dict of str to list of str
        Log messages of each component during the run.
    """

    status: str
    reason: str | None = None
    component: str | None = None
    time: float = 0.0
    steps: int = 0
    fmu_log: dict = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        return self.status == "complete"


class Observer:
    """Base class of observers (every method is optional).

    Attributes
    ----------
    variables : tuple of str
        ``component.variable`` names the observer needs.
    interval : int or None
        Rows every ``interval`` macro steps; None: the run's output interval;
        1: every macro step (full rate).
    """

    variables: tuple[str, ...] = ()
    interval: int | None = None

    def start(self, info: RunInfo) -> None:
        """Called once before the run's first FMU call."""

    def rows(self, k: np.ndarray, t: np.ndarray, values: dict[str, np.ndarray]) -> None:
        """A chunk of consecutive recorded communication points.

        Parameters
        ----------
        k : numpy.ndarray of int64
            Macro-step indices (multiples of the observer's interval).
        t : numpy.ndarray of float64
            Times [s], ``t = start_time + k*base_step``.
        values : dict of str to numpy.ndarray
            One array per variable of :attr:`variables`, aligned with ``k``.
        """

    def finish(self, outcome: RunOutcome) -> None:
        """Called once after the last chunk, however the run ended."""


class MemoryRecorder(Observer):
    """Keep the recorded rows in memory; :attr:`data` is one structured array.

    Parameters
    ----------
    variables : sequence of str
    interval : int or None
    dtypes : dict, optional
        numpy dtype per variable (default float64).
    """

    def __init__(self, variables: Sequence[str], interval: int | None = None, dtypes: dict | None = None):
        self.variables = tuple(variables)
        self.interval = interval
        self._dtypes = dict(dtypes or {})
        self._chunks: list[tuple[np.ndarray, dict[str, np.ndarray]]] = []

    def start(self, info: RunInfo) -> None:
        self._chunks = []

    def rows(self, k, t, values) -> None:
        self._chunks.append((t.copy(), {n: values[n].copy() for n in self.variables}))

    @property
    def data(self) -> np.ndarray:
        """Structured array: ``time`` then one field per variable."""
        dtype = [("time", "f8")] + [(n, self._dtypes.get(n, "f8")) for n in self.variables]
        size = sum(len(t) for t, _ in self._chunks)
        out = np.zeros(size, dtype=dtype)
        i = 0
        for t, cols in self._chunks:
            j = i + len(t)
            out["time"][i:j] = t
            for n in self.variables:
                out[n][i:j] = cols[n]
            i = j
        return out


class EnvelopeRecorder(Observer):
    """Keep a bounded, decimated copy of the rows: per bucket of consecutive rows, min and max.

    Memory is bounded by ``max_buckets`` whatever the length of the run: when
    ``2 * max_buckets`` buckets are full, neighbouring buckets are merged and
    the bucket length doubles. While the run has fewer rows than
    ``max_buckets``, every bucket holds one row (min == max: the exact values).
    Unlike keeping every n-th row, the envelope cannot hide a spike or alias a
    chattering signal into a smooth one: what a plot of it shows is what the
    signal spans.

    Parameters
    ----------
    variables : sequence of str
    max_buckets : int
        At least this many buckets are kept once the run has that many rows
        (at most twice as many).
    interval : int or None
        As for :class:`Observer`.

    Attributes
    ----------
    rows_seen : int
        Rows received.
    """

    def __init__(self, variables: Sequence[str], max_buckets: int = 4000, interval: int | None = None):
        if max_buckets < 1:
            raise ValueError(f"EnvelopeRecorder: max_buckets = {max_buckets!r} must be >= 1")
        self.variables = tuple(variables)
        self.interval = interval
        self.max_buckets = int(max_buckets)
        self._reset()

    def _reset(self) -> None:
        self.rows_seen = 0
        self.bucket_rows = 1  # rows per bucket
        self._t: list[np.ndarray] = []  # per chunk: time of the first row of each bucket
        self._lo: list[dict[str, np.ndarray]] = []
        self._hi: list[dict[str, np.ndarray]] = []
        self._n = 0  # buckets held
        self._open: tuple | None = None  # (t0, rows in it, {name: lo}, {name: hi}) of an unfinished bucket

    def start(self, info: RunInfo) -> None:
        self._reset()

    def rows(self, k, t, values) -> None:
        i = 0
        n = len(t)
        self.rows_seen += n
        while i < n:
            if self._open is not None:  # fill the unfinished bucket first
                t0, have, lo, hi = self._open
                take = min(self.bucket_rows - have, n - i)
                for name in self.variables:
                    seg = values[name][i : i + take]
                    lo[name] = min(lo[name], seg.min())
                    hi[name] = max(hi[name], seg.max())
                i += take
                if have + take < self.bucket_rows:
                    self._open = (t0, have + take, lo, hi)
                    return
                self._append(np.array([t0]), {m: np.array([lo[m]]) for m in lo}, {m: np.array([hi[m]]) for m in hi})
                self._open = None
                continue
            b = self.bucket_rows
            full = (n - i) // b
            if full:
                j = i + full * b
                tt = t[i:j:b].copy()
                lo = {m: values[m][i:j].reshape(full, b).min(axis=1) for m in self.variables}
                hi = {m: values[m][i:j].reshape(full, b).max(axis=1) for m in self.variables}
                self._append(tt, lo, hi)
                i = j
            if i < n:
                seg = {m: values[m][i:] for m in self.variables}
                self._open = (
                    float(t[i]),
                    n - i,
                    {m: seg[m].min() for m in self.variables},
                    {m: seg[m].max() for m in self.variables},
                )
                i = n

    def _append(self, t: np.ndarray, lo: dict, hi: dict) -> None:
        self._t.append(t)
        self._lo.append(lo)
        self._hi.append(hi)
        self._n += len(t)
        while self._n >= 2 * self.max_buckets:
            self._merge()

    def _merge(self) -> None:
        """Halve the number of buckets (pairs merged) and double their length."""
        t, lo, hi = self._arrays()
        even = len(t) - len(t) % 2
        rest = slice(even, None)
        self._t = [np.concatenate((t[:even:2], t[rest]))]
        self._lo = [
            {m: np.concatenate((np.minimum(lo[m][:even:2], lo[m][1:even:2]), lo[m][rest])) for m in self.variables}
        ]
        self._hi = [
            {m: np.concatenate((np.maximum(hi[m][:even:2], hi[m][1:even:2]), hi[m][rest])) for m in self.variables}
        ]
        self._n = len(self._t[0])
        # an odd last bucket stays as it is (buckets need not be of equal length); the open
        # bucket, if any, keeps its rows and now fills up to the doubled length
        self.bucket_rows *= 2

    def _arrays(self) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray]]:
        if not self._t:
            empty = np.zeros(0)
            return empty, {m: empty for m in self.variables}, {m: empty for m in self.variables}
        t = np.concatenate(self._t)
        lo = {m: np.concatenate([c[m] for c in self._lo]) for m in self.variables}
        hi = {m: np.concatenate([c[m] for c in self._hi]) for m in self.variables}
        return t, lo, hi

    def envelope(self) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray]]:
        """``(t, lo, hi)``: start time [s] of each bucket and each variable's min and max in it."""
        t, lo, hi = self._arrays()
        if self._open is not None:
            t0, _, lo_o, hi_o = self._open
            t = np.append(t, t0)
            lo = {m: np.append(lo[m], lo_o[m]) for m in self.variables}
            hi = {m: np.append(hi[m], hi_o[m]) for m in self.variables}
        return t, lo, hi


class CsvRecorder(Observer):
    """Stream the rows to a CSV file (see :mod:`auvcosim.master.result` for the format).

    The file is written under a temporary name beside ``path`` and renamed
    when the run ends: to ``path`` with a sidecar ``<stem>.json`` if the run
    completed, else to ``<stem>.partial.csv`` with ``<stem>.partial.json``
    (see :mod:`auvcosim.master.result`). :attr:`written` is the CSV's final path.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        variables: Sequence[str],
        interval: int | None = None,
        kinds: dict | None = None,
    ):
        self.path = path
        self.variables = tuple(variables)
        self.interval = interval
        self._kinds = dict(kinds or {})
        self._writer: CsvWriter | None = None
        self.written: Path | None = None

    def start(self, info: RunInfo) -> None:
        names = ["time", *self.variables]
        units = [info.units.get(n, "") if n != "time" else "s" for n in names]
        kinds = ["f"] + [self._kinds.get(n, "f") for n in self.variables]
        self._info = info
        self._writer = CsvWriter(self.path, names, units, kinds)

    def rows(self, k, t, values) -> None:
        assert self._writer is not None
        self._writer.write_columns([t.tolist()] + [values[n].tolist() for n in self.variables])

    def finish(self, outcome: RunOutcome) -> None:
        if self._writer is None:
            return
        reason = None
        if not outcome.complete:
            reason = f"stopped at t={outcome.time:.9g} s because {outcome.reason}"
        info = self._info
        run = {
            "system": info.system,
            "parameter_set": info.parameter_set,
            "parameters": dict(info.parameters),
            "algorithm": info.algorithm,
            "start_time": info.start_time,
            "stop_time": info.stop_time,
            "base_step": info.base_step,
            "n_steps": info.n_steps,
            "steps": outcome.steps,
        }
        sidecar = {
            "outcome": outcome.status,
            "component": outcome.component,
            "time": outcome.time,
            "run": run,
            "fmu_log": outcome.fmu_log,
        }
        self.written = self._writer.finish(reason, sidecar)
        self.writer = self._writer
        self._writer = None

    def update_sidecar(self, entries: dict) -> None:
        """Merge ``entries`` into the sidecar's ``run`` (dicts) or top level (the rest)."""
        writer = getattr(self, "writer", None)
        if writer is None:
            return
        writer.update_sidecar(entries)


def _fsum(a: np.ndarray) -> float:
    """Correctly rounded sum (independent of numpy's summation order and SIMD paths)."""
    return math.fsum(a.tolist())


class Metrics(Observer):
    """Tracking and actuator metrics at every communication point, nothing stored per step.

    Parameters
    ----------
    error : str or (str, str)
        The error signal: one variable, or ``(a, b)`` for ``e = a - b``
        (e.g. ``("plant.psi", "controller.psi_d")``).
    settle_time : float, optional
        [s] start of the window of :data:`max_abs_e_after` (default: the start time).
    actuator : str, optional
        Signal whose time at the stop and total variation are measured.
    actuator_limit : float, optional
        The stop, in the actuator's unit; ``|x| >= actuator_limit - limit_tol``
        counts as at the stop.
    limit_tol : float
        [actuator unit] tolerance of the stop test.
    final : sequence of str
        Variables whose last value is reported (``final.<name>``).
    grid : float, optional
        [s] also compute the actuator's total variation on the fixed grid
        ``t0 + n*grid`` (a multiple of the base step), e.g. 0.01 to compare with
        results recorded every 10 ms.
    wrap_error : bool
        Map ``e`` to (-pi, pi] before every metric (an angle error in rad): a run
        that turns the long way round to the same heading is not scored as lost by
        2*pi per turn. Default off (the error as it is).
    steady_windows : sequence of (float, float)
        [s] closed windows ``t0 <= t <= t1`` (``t1`` may be ``inf``) of
        :data:`max_abs_e_steady`, e.g. from each command step's settling to the next step.
    fins : sequence of str
        Signals (e.g. the four fins of an X tail) each measured on its own: time at
        ``fin_limit`` and rate.
    fin_limit : float, optional
        The stop of each of ``fins`` (required with ``fins``), in their unit.
    fin_rate_limit : float, optional
        [fin unit/s] a servo's rate limit: the time each fin moves faster is measured.
    until : (str, float), optional
        ``(signal, level)``: every metric ends at the first communication point where
        ``signal >= level`` (an event such as reaching the surface): the rows after it are not
        looked at, and ``completed_time`` is that point. The run itself goes on to its stop time
        (the master knows nothing of the event).

    Notes
    -----
    Values (keys of :attr:`values`), with ``t`` the communication points
    ``t_0 .. t_K`` reached and ``dt_k = t_{k+1} - t_k``:

    ``IAE``, ``ISE``, ``ITAE``
        trapezoidal sums of ``|e|``, ``e^2`` and ``t*|e|`` over every
        communication point [unit of e * s, (unit of e)^2 * s, unit of e * s^2].
    ``max_abs_e_after``
        max ``|e|`` over ``t >= settle_time`` (NaN if the run ended before).
    ``sat_fraction``
        sum of ``dt_k`` over the points at the stop divided by ``t_K - t_0``
        (each value held over its step, as a zero-order hold).
    ``tv_per_s``
        ``sum |x_{k+1} - x_k| / (t_K - t_0)`` over every communication step.
    ``tv_grid_per_s``
        the same on the fixed grid (only with ``grid``).
    ``max_abs_e_steady``
        max ``|e|`` over the points inside ``steady_windows`` (only with them).
    ``sat_fraction.<fin>``, ``max_rate.<fin>``, ``rate_over_fraction.<fin>``
        per fin: time at ``fin_limit`` over ``t_K - t_0`` (as ``sat_fraction``),
        max ``|x_{k+1} - x_k| / dt_k``, and the time moving faster than
        ``fin_rate_limit`` over ``t_K - t_0`` (only with it).
    ``final.<name>``
        the last value of each ``final`` variable.
    ``status``, ``failed``, ``message``, ``failure_time``, ``completed_time``
        how the run ended (``completed_time`` is ``t_K``).

    Sums are formed with :func:`math.fsum` per chunk of rows; chunk boundaries
    are fixed multiples of the step index, so results are bit-identical across
    machines, numpy builds and Python versions.
    """

    interval = 1

    def __init__(
        self,
        error: str | Sequence[str],
        *,
        settle_time: float | None = None,
        actuator: str | None = None,
        actuator_limit: float | None = None,
        limit_tol: float = 1e-9,
        final: Sequence[str] = (),
        grid: float | None = None,
        wrap_error: bool = False,
        steady_windows: Sequence[Sequence[float]] = (),
        fins: Sequence[str] = (),
        fin_limit: float | None = None,
        fin_rate_limit: float | None = None,
        until: tuple[str, float] | None = None,
    ):
        if isinstance(error, str):
            self._error: tuple[str, ...] = (error,)
        else:
            self._error = tuple(error)
            if len(self._error) not in (1, 2):
                raise ValueError(f"Metrics: error must be one variable or a pair (a, b), got {error!r}")
        if actuator_limit is not None and actuator is None:
            raise ValueError("Metrics: actuator_limit needs actuator")
        if actuator_limit is not None and not (math.isfinite(actuator_limit) and actuator_limit > 0):
            raise ValueError(f"Metrics: actuator_limit = {actuator_limit!r} must be > 0 and finite")
        if grid is not None and not (math.isfinite(grid) and grid > 0):
            raise ValueError(f"Metrics: grid = {grid!r} s must be > 0 and finite")
        self.settle_time = settle_time
        self.actuator = actuator
        self.actuator_limit = actuator_limit
        self.limit_tol = float(limit_tol)
        self.final = tuple(final)
        self.grid = grid
        self.wrap_error = bool(wrap_error)
        self.steady_windows = tuple((float(a), float(b)) for a, b in steady_windows)
        for a, b in self.steady_windows:
            if not (math.isfinite(a) and a <= b):
                raise ValueError(f"Metrics: steady window ({a!r}, {b!r}) must have a finite start <= its end")
        self.fins = tuple(fins)
        if self.fins and not (fin_limit is not None and math.isfinite(fin_limit) and fin_limit > 0):
            raise ValueError(f"Metrics: fins need fin_limit > 0 and finite, got {fin_limit!r}")
        if fin_rate_limit is not None and not (self.fins and math.isfinite(fin_rate_limit) and fin_rate_limit > 0):
            raise ValueError(f"Metrics: fin_rate_limit = {fin_rate_limit!r} needs fins and must be > 0 and finite")
        self.fin_limit = fin_limit
        self.fin_rate_limit = fin_rate_limit
        if until is not None and not (len(until) == 2 and math.isfinite(float(until[1]))):
            raise ValueError(f"Metrics: until = {until!r} must be (signal, finite level)")
        self.until = None if until is None else (str(until[0]), float(until[1]))
        names = list(self._error)
        extra = [self.until[0]] if self.until else []
        for n in ([actuator] if actuator else []) + list(self.final) + list(self.fins) + extra:
            if n not in names:
                names.append(n)
        self.variables = tuple(names)
        self.values: dict[str, Any] = {}
        self.units: dict[str, str] = {}

    # -- run ---------------------------------------------------------------------------------
    def start(self, info: RunInfo) -> None:
        self._t0 = info.start_time
        self._h = info.base_step
        self._settle = info.start_time if self.settle_time is None else float(self.settle_time)
        self._grid_every = None
        if self.grid is not None:
            ratio = self.grid / info.base_step
            every = round(ratio)
            if every < 1 or abs(ratio - every) > 1e-9 * max(1.0, ratio):
                raise ValueError(
                    f"Metrics: grid {self.grid:g} s is not an integer multiple of the step {info.base_step:g} s"
                )
            self._grid_every = every
        self._iae: list[float] = []
        self._ise: list[float] = []
        self._itae: list[float] = []
        self._sat: list[float] = []
        self._tv: list[float] = []
        self._tvg: list[float] = []
        self._max_after = -math.inf
        self._max_steady = -math.inf
        self._fin_sat: dict[str, list[float]] = {f: [] for f in self.fins}
        self._fin_over: dict[str, list[float]] = {f: [] for f in self.fins}
        self._fin_rate: dict[str, float] = {f: 0.0 for f in self.fins}
        self._fin_last: dict[str, float] = {}
        self._last: tuple | None = None  # (t, e, x) of the previous row
        self._last_grid: float | None = None
        self._t_first: float | None = None
        self._t_last: float | None = None
        self._final: dict[str, float] = {}
        self._ended = False  # the until event has been reached: no row after it counts
        eu = info.units.get(self._error[0], "")
        au = info.units.get(self.actuator, "") if self.actuator else ""
        self.units = {
            "IAE": f"{eu}.s" if eu else "s",
            "ISE": f"({eu})2.s" if eu else "s",
            "ITAE": f"{eu}.s2" if eu else "s2",
            "max_abs_e_after": eu,
            "sat_fraction": "1",
            "tv_per_s": f"{au}/s" if au else "1/s",
            "completed_time": "s",
            "failure_time": "s",
        }
        if self._grid_every is not None:
            self.units["tv_grid_per_s"] = self.units["tv_per_s"]
        if self.steady_windows:
            self.units["max_abs_e_steady"] = eu
        for f in self.fins:
            fu = info.units.get(f, "")
            self.units[f"sat_fraction.{f}"] = "1"
            self.units[f"max_rate.{f}"] = f"{fu}/s" if fu else "1/s"
            if self.fin_rate_limit is not None:
                self.units[f"rate_over_fraction.{f}"] = "1"
        for n in self.final:
            self.units[f"final.{n}"] = info.units.get(n, "")
        self.values = {}

    def rows(self, k, t, values) -> None:
        if self._ended:
            return
        if self.until is not None:
            hit = np.flatnonzero(np.asarray(values[self.until[0]], dtype=float) >= self.until[1])
            if hit.size:  # the rows up to and including the event's point
                cut = int(hit[0]) + 1
                k, t = k[:cut], t[:cut]
                values = {name: v[:cut] for name, v in values.items()}
                self._ended = True
        e = values[self._error[0]]
        if len(self._error) == 2:
            e = e - values[self._error[1]]
        if self.wrap_error:
            e = np.asarray(e, dtype=float)
            far = np.abs(e) > math.pi  # |e| <= pi is kept exactly as it is
            if far.any():
                e = np.where(far, np.mod(e + math.pi, 2.0 * math.pi) - math.pi, e)
                e = np.where(e == -math.pi, math.pi, e)  # the half-open end
        x = values[self.actuator] if self.actuator else None
        if self._last is not None:  # join with the previous chunk
            t = np.concatenate(([self._last[0]], t))
            k = np.concatenate(([self._last[3]], k))
            e = np.concatenate(([self._last[1]], e))
            if x is not None:
                x = np.concatenate(([self._last[2]], x))
            first_new = 1
        else:
            first_new = 0
            self._t_first = float(t[0])
        ae = np.abs(e)
        if len(t) > 1:
            dt = np.diff(t)
            self._iae.append(_fsum(0.5 * (ae[1:] + ae[:-1]) * dt))
            self._ise.append(_fsum(0.5 * (e[1:] * e[1:] + e[:-1] * e[:-1]) * dt))
            tae = t * ae
            self._itae.append(_fsum(0.5 * (tae[1:] + tae[:-1]) * dt))
            if x is not None:
                self._tv.append(_fsum(np.abs(np.diff(x))))
                if self.actuator_limit is not None:
                    at_stop = np.abs(x[:-1]) >= self.actuator_limit - self.limit_tol
                    self._sat.append(_fsum(dt[at_stop]))
        if x is not None and self._grid_every is not None:
            on_grid = x[first_new:][k[first_new:] % self._grid_every == 0]
            if len(on_grid):
                if self._last_grid is not None:
                    on_grid = np.concatenate(([self._last_grid], on_grid))
                if len(on_grid) > 1:
                    self._tvg.append(_fsum(np.abs(np.diff(on_grid))))
                self._last_grid = float(on_grid[-1])
        after = ae[first_new:][t[first_new:] >= self._settle - 1e-9 * max(1.0, abs(self._settle))]
        if len(after):
            m = float(np.max(after))
            if m != m:  # NaN propagates
                self._max_after = m
            elif self._max_after == self._max_after:
                self._max_after = max(self._max_after, m)
        if self.steady_windows:
            tn = t[first_new:]
            inside = np.zeros(len(tn), dtype=bool)
            for a, b in self.steady_windows:
                tol = 1e-9 * max(1.0, abs(a))
                inside |= (tn >= a - tol) & (tn <= b + 1e-9 * max(1.0, abs(b) if math.isfinite(b) else 1.0))
            if inside.any():
                m = float(np.max(ae[first_new:][inside]))
                if m != m:
                    self._max_steady = m
                elif self._max_steady == self._max_steady:
                    self._max_steady = max(self._max_steady, m)
        fin_stop = math.inf if self.fin_limit is None else float(self.fin_limit) - self.limit_tol
        for f in self.fins:
            xf = np.asarray(values[f], dtype=float)
            if f in self._fin_last:
                xf = np.concatenate(([self._fin_last[f]], xf))
            if len(xf) > 1 and len(t) == len(xf):
                dtf = np.diff(t)
                at_stop = np.abs(xf[:-1]) >= fin_stop
                self._fin_sat[f].append(_fsum(dtf[at_stop]))
                rate = np.abs(np.diff(xf)) / dtf
                self._fin_rate[f] = max(self._fin_rate[f], float(np.max(rate)))
                if self.fin_rate_limit is not None:
                    self._fin_over[f].append(_fsum(dtf[rate > self.fin_rate_limit]))
            self._fin_last[f] = float(xf[-1])
        self._last = (float(t[-1]), float(e[-1]), None if x is None else float(x[-1]), int(k[-1]))
        self._t_last = float(t[-1])
        for n in self.final:
            self._final[n] = float(values[n][-1])

    def finish(self, outcome: RunOutcome) -> None:
        nan = math.nan
        span = None if self._t_first is None or self._t_last is None else self._t_last - self._t_first
        v: dict[str, Any] = {
            "IAE": math.fsum(self._iae) if self._t_first is not None else nan,
            "ISE": math.fsum(self._ise) if self._t_first is not None else nan,
            "ITAE": math.fsum(self._itae) if self._t_first is not None else nan,
            "max_abs_e_after": self._max_after if self._max_after != -math.inf else nan,
        }
        if self.actuator_limit is not None:
            v["sat_fraction"] = math.fsum(self._sat) / span if span else nan
        if self.actuator is not None:
            v["tv_per_s"] = math.fsum(self._tv) / span if span else nan
        if self._grid_every is not None:
            first_grid = self._grid_span()
            v["tv_grid_per_s"] = math.fsum(self._tvg) / first_grid if first_grid else nan
        if self.steady_windows:
            v["max_abs_e_steady"] = self._max_steady if self._max_steady != -math.inf else nan
        for f in self.fins:
            v[f"sat_fraction.{f}"] = math.fsum(self._fin_sat[f]) / span if span else nan
            v[f"max_rate.{f}"] = self._fin_rate[f] if span else nan
            if self.fin_rate_limit is not None:
                v[f"rate_over_fraction.{f}"] = math.fsum(self._fin_over[f]) / span if span else nan
        for n in self.final:
            v[f"final.{n}"] = self._final.get(n, nan)
        v["status"] = outcome.status
        v["failed"] = not outcome.complete
        v["message"] = outcome.reason
        v["failure_time"] = None if outcome.complete else outcome.time
        v["completed_time"] = self._t_last if self._t_last is not None else nan
        self.values = v

    def _grid_span(self) -> float | None:
        """Span of the fixed grid points reached: from t0 to the last grid point."""
        if self._grid_every is None or self._last is None:
            return None
        grid_k = (self._last[3] // self._grid_every) * self._grid_every
        return grid_k * self._h
