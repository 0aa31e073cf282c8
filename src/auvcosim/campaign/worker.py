"""The run function: one (sample, variant) through the master, as a result row.

It runs inside a worker's run host (:mod:`auvcosim.campaign.runhost`), a child
process of the Dask worker that keeps one :class:`auvcosim.master.Simulator`
for all the runs of that worker (instances reset with ``fmi2Reset`` between
runs by the master). Nothing is recorded per step: the master's streaming
:class:`~auvcosim.master.Metrics` observer computes every metric at the full
step rate while the run goes.

Status of a row
---------------
``ok``
    the run reached its stop time and every metric is finite, except the
    max |e| of a window that the metrics never reached: with an event that
    ends the metrics (``metrics.end_signal``, the observer's ``until``) at a
    point before the window starts (``settle_time``, the first steady
    window), that max |e| is NaN and the message says so (the run *ended
    before the steady window*: it holds nothing, and the report counts it
    apart from lost and failed runs);
``diverged``
    an FMU refused a step (``fmi2Discard``) after the start, e.g. a state
    that became infinite or NaN, or the run completed with any other
    non-finite metric;
``failed``
    anything else: the system refused the parameters, initialization
    failed, an FMU returned fmi2Error/fmi2Fatal, the run exceeded its
    wall-time limit or its process died (the last two are decided by the
    caller, :mod:`auvcosim.campaign.runhost`).
"""

from __future__ import annotations

import math
import time

__all__ = ["make_runner", "run_task", "classify", "unreached_windows", "ENDED_BEFORE_WINDOW"]

#: start of the message of an ok run whose metrics ended before the steady window (see the module's notes)
ENDED_BEFORE_WINDOW = "ended before the steady window"


def classify(status: str | None, time_s: float | None, start_time: float) -> str:
    """``diverged`` for an fmi2Discard after the start, else ``failed``."""
    if status == "fmi2Discard" and time_s is not None and time_s > start_time:
        return "diverged"
    return "failed"


def unreached_windows(metrics: dict, observer_kwargs: dict) -> dict[str, float]:
    """The window metrics (``max_abs_e_after``, ``max_abs_e_steady``) whose window starts after the last
    point the metrics looked at, each with that start [s]: empty unless the metrics end at an event
    (``until``). ``metrics`` holds ``completed_time``, the last point looked at."""
    if not observer_kwargs.get("until"):
        return {}
    end = metrics.get("completed_time", math.nan)
    if not isinstance(end, float) or not math.isfinite(end):
        return {}
    starts = {"max_abs_e_after": observer_kwargs.get("settle_time")}
    windows = observer_kwargs.get("steady_windows") or ()
    if windows:
        starts["max_abs_e_steady"] = min(float(a) for a, _ in windows)
    out = {}
    for name, t0 in starts.items():
        if t0 is None:  # the window starts at the start time: the metrics reached it
            continue
        t0 = float(t0)
        if end < t0 - 1e-9 * max(1.0, abs(t0)):  # the observer's own tolerance of the window's start
            out[name] = t0
    return out


def run_task(sim, task: dict, progress=None) -> dict:
    """Run one task on ``sim`` and return ``{"metrics": {...}, "status": ..., "message": ...}``.

    Parameters
    ----------
    sim : auvcosim.master.Simulator
        Reused across tasks.
    task : dict
        ``parameter_set``, ``parameters`` (``component.variable`` -> value,
        the sample's values and the variant's overrides), ``start_time``,
        ``stop_time``, ``step``, ``algorithm``, ``metrics`` (keyword arguments
        of ``Metrics``), ``columns`` (metric column names); optionally ``record``,
        ``output_interval`` and ``output_csv`` (a CSV of those columns, written by the master).
    progress : callable, optional
        Called with the completed fraction.
    """
    from auvcosim.master import InvalidSystemError, Metrics, SimulationError

    observer = Metrics(**task["metrics"])
    status, message = "ok", ""
    start = task.get("start_time") or 0.0
    try:
        sim.run(
            parameter_set=task["parameter_set"],
            parameters=task["parameters"],
            start_time=task.get("start_time"),
            stop_time=task.get("stop_time"),
            step_size=task.get("step"),
            algorithm=task.get("algorithm") or "gauss-seidel",
            record=list(task.get("record") or ()),
            output_interval=task.get("output_interval"),
            output_csv=task.get("output_csv"),
            observers=[observer],
            progress=progress,
        )
    except InvalidSystemError as exc:
        status, message = "failed", "the system refused the run: " + "; ".join(exc.problems)
    except SimulationError as exc:
        status, message = classify(exc.status, exc.time, start), str(exc)
        if exc.fmu_log:
            message += " | last FMU message: " + str(exc.fmu_log[-1])
    values = observer.values
    metrics = {}
    for col in task["columns"]:
        v = values.get(col)
        metrics[col] = float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan
    if status == "ok":
        # failure_time is NaN for a run that did not fail; everything else must be a number
        unreached = unreached_windows(metrics, task["metrics"])
        bad = [
            c
            for c in task["columns"]
            if c != "failure_time" and not math.isfinite(metrics[c]) and not (c in unreached and math.isnan(metrics[c]))
        ]
        if bad:
            status, message = "diverged", f"completed with non-finite {', '.join(bad)}"
        elif unreached:
            end = task["metrics"]["until"]
            message = (
                f"{ENDED_BEFORE_WINDOW}: the metrics ended at t = {metrics['completed_time']:.6g} s "
                f"({end[0]} reached {end[1]:g}), before the window starting at {min(unreached.values()):g} s"
            )
    elif not message and values.get("message"):
        message = str(values["message"])
    return {"metrics": metrics, "status": status, "message": message}


def make_runner(init: dict):
    """Build the run function of a run host: one Simulator for the system, kept for every run.

    Parameters
    ----------
    init : dict
        ``system`` (path of the worker's copy of the .ssp), ``temp_dir``.

    Returns
    -------
    callable
        ``runner(task, progress) -> dict`` (see :func:`run_task`); it has a
        ``close()`` attribute.
    """
    from auvcosim.master import Simulator

    t0 = time.perf_counter()
    sim = Simulator(init["system"], temp_dir=init.get("temp_dir"))
    sim.__enter__()

    def runner(task, progress=None):
        return run_task(sim, task, progress)

    runner.close = lambda: sim.__exit__(None, None, None)  # type: ignore[attr-defined]
    runner.load_seconds = time.perf_counter() - t0  # type: ignore[attr-defined]
    return runner
