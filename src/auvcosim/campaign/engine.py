"""Run a campaign on Dask distributed: embedded local cluster by default, or an existing one.

:func:`run_campaign` checks the spec against the system, computes (or, on
resume, reads) the sample table, opens the results store, and submits every
missing (sample, variant) as one Dask task; rows are stored as tasks finish.

Workers and the system
----------------------
The .ssp's bytes travel once to each worker inside a
:class:`SystemPlugin` (registered with the scheduler, so a worker that joins
or is restarted later gets it too); the plugin writes them into the worker's
local directory. No shared file system is needed. Each worker process starts
one run host (:mod:`auvcosim.campaign.runhost`) that loads the system once
and keeps one ``Simulator`` for all its runs. The embedded cluster is a
``LocalCluster`` of process workers with one thread each (pythonfmu FMUs
share one interpreter per process: never threads).

Faults
------
- a run that diverges or fails is a row (:mod:`auvcosim.campaign.worker`);
- a run longer than ``run.timeout`` is stopped by its worker and recorded
  as failed (:mod:`auvcosim.campaign.runhost`);
- a run host that dies mid-run raises in the task, and Dask retries it up to
  ``run.retries`` times, then the row is failed with the reason;
- a Dask worker process that dies mid-run: the scheduler reschedules its
  tasks elsewhere; a task that was running on ``allowed-failures`` + 1 dying
  workers ends as ``KilledWorker`` and is recorded as failed (the embedded
  cluster sets ``distributed.scheduler.allowed-failures`` to
  ``run.retries``; an external scheduler keeps its own setting).
Each (sample, variant) has one task key; a row is stored once, when its
future is first resolved, so none is missing or duplicated.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import logging
import math
import os
import socket
import sys
import time
import zipfile
from collections import deque
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from distributed import WorkerPlugin

from .design import SampleTable, applied_parameters, sample_table, table_sha256
from .spec import (
    MAX_RUNS,
    Spec,
    SpecError,
    _q,
    check_against_system,
    load_spec,
    nominal_value,
    read_spec_text,
    variant_set,
)
from .store import DamagedStore, ResultStore, StoreError, read_samples

__all__ = [
    "run_campaign",
    "CampaignSummary",
    "prepare",
    "make_tasks",
    "iter_tasks",
    "task_of",
    "EnvironmentFault",
    "ClusterError",
    "system_bytes",
    "SystemPlugin",
    "execute_task",
    "DEFAULT_RUNNER",
]

DEFAULT_RUNNER = "auvcosim.campaign.worker:make_runner"
WINDOW_PER_THREAD = 4  # tasks queued per worker thread; assumed: keeps workers busy, client and scheduler light
POLL_SECONDS = 10.0  # s between checks for lost tasks while nothing finishes
EVENT_LOG_LENGTH = 1000  # events kept per topic by the embedded scheduler (Dask's default 10000: ~14 MB of run starts)
ENV_RETRIES = 3  # workers a run may go to after faults of their environment before the campaign stops
STALL_MARGIN = 120.0  # s; assumed: scheduling and transfer delays of a loaded cluster stay far below
_HOSTS: dict[str, Any] = {}  # per worker process: system hash -> RunHost
_SYSTEMS: dict[str, Path] = {}  # per worker process: system hash -> local .ssp copy


# --------------------------------------------------------------------------- the system's bytes


def system_bytes(path: Path) -> bytes:
    """The .ssp's bytes, or a deterministic .ssp zipped from an SSD folder."""
    from auvcosim.master.limits import ENV_MAX_EXTRACT_BYTES, Limits

    path = Path(path)
    cap = Limits.from_env().max_extract_bytes

    def too_large(size: int) -> SpecError:
        return SpecError(
            [
                f"system.path: {str(path)!r} is {size} bytes, over the {cap}-byte limit of a system "
                f"({ENV_MAX_EXTRACT_BYTES}); not read"
            ]  # fmt: skip
        )

    if path.is_file() and path.suffix.lower() == ".ssp":
        if path.stat().st_size > cap:
            raise too_large(path.stat().st_size)
        return path.read_bytes()
    if path.is_dir() and (path / "SystemStructure.ssd").is_file():
        files = sorted(p for p in path.rglob("*") if p.is_file())
        if sum(f.stat().st_size for f in files) > cap:
            raise too_large(sum(f.stat().st_size for f in files))
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
            for f in files:
                info = zipfile.ZipInfo(f.relative_to(path).as_posix(), date_time=(1980, 1, 1, 0, 0, 0))
                info.external_attr = 0o644 << 16
                z.writestr(info, f.read_bytes(), zipfile.ZIP_DEFLATED)
        return buf.getvalue()
    if not path.exists():
        raise SpecError(
            [f"system.path: {str(path)!r} does not exist (build the systems with: python build_fmus.py --out build)"]
        )
    raise SpecError([f"system.path: {str(path)!r} must be an .ssp archive or a folder with SystemStructure.ssd"])


class SystemPlugin(WorkerPlugin):
    """Dask worker plugin carrying the system's bytes to every worker, once.

    Parameters
    ----------
    data : bytes
        The .ssp.
    sha256 : str
        Its hash (names the plugin and the worker's copy).
    runner : str
        ``module:function`` building the run function in the run host.
    embedded : bool
        The workers are the client's own (embedded cluster): they ignore Ctrl-C, which is the client's to handle.
    """

    def __init__(self, data: bytes, sha256: str, runner: str = DEFAULT_RUNNER, embedded: bool = False):
        self.data = data
        self.sha256 = sha256
        self.runner = runner
        self.embedded = embedded
        self.name = f"auvcosim-system-{sha256[:16]}"

    def setup(self, worker) -> None:
        if self.embedded:  # a worker of the embedded cluster restarted by its nanny: Ctrl-C is the client's
            import signal

            with contextlib.suppress(ValueError):  # only possible in the process's main thread
                signal.signal(signal.SIGINT, signal.SIG_IGN)
        folder = Path(worker.local_directory) / self.name
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / "system.ssp"
        if not path.exists() or hashlib.sha256(path.read_bytes()).hexdigest() != self.sha256:
            tmp = folder / f".system.{os.getpid()}.tmp"
            tmp.write_bytes(self.data)
            os.replace(tmp, path)
        _SYSTEMS[self.sha256] = path

    def teardown(self, worker) -> None:
        host = _HOSTS.pop(self.sha256, None)
        if host is not None:
            host.close()


def _worker_label() -> str:
    try:
        from distributed import get_worker

        w = get_worker()
        return f"{w.address} (pid {os.getpid()})"
    except (ImportError, ValueError):
        return f"{socket.gethostname()} (pid {os.getpid()})"


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"{socket.gethostname()} (pid {os.getpid()})"


def execute_task(task: dict, runner: str = DEFAULT_RUNNER) -> dict:
    """Run one task in this worker's run host; the result row (without sample/variant columns filled by the client).

    Raises
    ------
    RunHostDied
        If the run host died during the run (Dask retries the task).
    """
    from .runhost import RunEnvironmentError, RunHost, RunHostError

    t0 = time.perf_counter()
    sha = task["system_sha256"]
    try:
        from distributed import get_worker

        get_worker().log_event("auvcosim-run-start", {"key": task["key"]})
    except (ImportError, ValueError):
        pass
    host = _HOSTS.get(sha)
    if host is None:
        path = _SYSTEMS.get(sha)
        if path is None or not path.is_file():
            lost = f"the system {sha[:12]} is not on this worker (its local folder was lost)"
            raise RunEnvironmentError(lost, _worker_address())
        log = path.parent / f"runhost-{os.getpid()}.log"
        host = RunHost(runner, {"system": str(path), "temp_dir": str(path.parent)}, log_path=log)
        _HOSTS[sha] = host
    try:
        out = host.run(task["run"], task["timeout"])
    except RunEnvironmentError as exc:
        raise RunEnvironmentError(str(exc.args[0]), _worker_address()) from None
    except RunHostError as exc:  # the system was checked by the client: a worker that cannot load it is at fault
        raise RunEnvironmentError(str(exc), _worker_address()) from None
    except OSError as exc:  # starting the run host, its log file
        raise RunEnvironmentError(f"{type(exc).__name__}: {exc}", _worker_address()) from None
    return {
        "metrics": out.get("metrics", {}),
        "status": out["status"],
        "message": out.get("message", ""),
        "worker": _worker_label() + (f", run host {host.pid}" if host.pid else ""),
        "wall_s": time.perf_counter() - t0,
    }


# --------------------------------------------------------------------------- preparation


def _column_units(spec: Spec, system) -> dict[str, str]:
    def unit(signal: str) -> str:
        comp, var = signal.split(".", 1)
        fmu = system.fmus.get(comp)
        v = fmu.variables.get(var) if fmu is not None else None
        return (v.unit if v is not None else None) or ""

    eu = unit(spec.metrics.error[0])
    units = {"IAE": f"{eu}*s", "ISE": f"{eu}^2*s", "ITAE": f"{eu}*s^2", "max_abs_e_after": eu}
    if spec.metrics.actuator:
        au = unit(spec.metrics.actuator)
        units.update(sat_fraction="1", tv_per_s=f"{au}/s", tv_grid_per_s=f"{au}/s")
    if spec.metrics.windows():
        units["max_abs_e_steady"] = eu
    for f in spec.metrics.fins:
        units.update({f"sat_fraction.{f}": "1", f"max_rate.{f}": f"{unit(f)}/s", f"rate_over_fraction.{f}": "1"})
    for s in spec.metrics.final:
        units[f"final.{s}"] = unit(s)
    units.update(completed_time="s", failure_time="s")
    for p in spec.parameters:
        units[p.name] = unit(p.name)
    return units


def prepare(spec: Spec, *, temp_dir=None) -> dict:
    """Check the spec against its system and compute what a run needs.

    Returns
    -------
    dict
        ``system`` (loaded), ``bytes``, ``system_sha256``, ``manifest``,
        ``table`` (SampleTable), ``settings`` per variant (start, stop, step,
        algorithm, parameter set, nominals of relative parameters).

    Raises
    ------
    SpecError
        For every problem of the spec against the system.
    """
    from auvcosim.master import InvalidSystemError, load_system

    data = system_bytes(spec.system)
    sha = hashlib.sha256(data).hexdigest()
    try:
        system = load_system(spec.system, spec.parameter_set, temp_dir=temp_dir)
    except InvalidSystemError as exc:
        system = None
        if spec.parameter_set is not None:  # perhaps only the set is wrong: the checks below say so, with a hint
            with contextlib.suppress(InvalidSystemError):
                system = load_system(spec.system, None, temp_dir=temp_dir)
        if system is None:
            raise SpecError(
                [f"system.path: {p}" for p in exc.problems], str(spec.source) if spec.source else None
            ) from None
    assert system is not None
    problems: list[str] = []
    try:
        check_against_system(spec, system)
    except SpecError as exc:
        problems += exc.problems
    start = spec.run.start_time if spec.run.start_time is not None else system.default_experiment.start
    stop = spec.run.stop_time if spec.run.stop_time is not None else system.default_experiment.stop
    if stop is None:
        problems.append("run.stop_time: is required (the system's ssd:DefaultExperiment gives none)")
    elif spec.metrics.settle_time >= stop:
        problems.append(
            f"metrics.settle_time: {spec.metrics.settle_time:g} s is not before the stop time {stop:g} s; "
            "max |e| after it would cover nothing"
        )
    settings = {}
    checked: dict[tuple, list[str]] = {}
    for v in spec.variants:
        step = v.step if v.step is not None else (spec.run.step if spec.run.step is not None else system.base_step)
        if step is None:
            problems.append(f"variants.{v.name}.step: is required (neither run.step nor the system gives a step)")
        vset = variant_set(spec, v, system)
        algorithm = v.algorithm or spec.run.algorithm
        settings[v.name] = {
            "start_time": start,
            "stop_time": stop,
            "step": step,
            "algorithm": algorithm,
            "parameter_set": vset,
            "nominals": {
                p.name: nominal_value(system, vset, p.name) for p in spec.parameters if p.distribution.relative
            },
        }
        if stop is None or step is None or (vset is not None and vset not in system.parameter_sets):
            continue
        # the master's own pre-flight of this variant's run (steps, horizon, output interval, max steps)
        options: dict[str, Any] = dict(
            parameter_set=vset, algorithm=algorithm, start_time=start, stop_time=stop, step_size=step
        )
        if spec.record is not None:
            options.update(output_interval=spec.record.interval, record=list(spec.record.signals))
        key = tuple(sorted((k, repr(x)) for k, x in options.items()))
        if key not in checked:
            try:
                load_system(spec.system, temp_dir=temp_dir, **options)
                checked[key] = []
            except InvalidSystemError as exc:
                checked[key] = list(exc.problems)
            except ValueError as exc:
                checked[key] = [str(exc)]
        problems += [f"variants.{_q(v.name)}: the run is refused: {p}" for p in checked[key]]
    if problems:
        raise SpecError(problems, str(spec.source) if spec.source else None)
    table = sample_table(spec)
    dtypes = {n: v.dtype.name for n, v in zip(table.names, table.values)}
    # a relative parameter's applied value is a float whatever its factor's type
    dtypes.update({p.name: "float64" for p in spec.parameters if p.distribution.relative})
    manifest = {
        "spec": spec.to_dict(),
        "spec_sha256": spec.sha256(),
        "system": str(spec.system),
        "system_sha256": sha,
        "samples_sha256": table_sha256(table),
        "n_samples": len(table),
        "variants": [v.name for v in spec.variants],
        "parameters": dtypes,
        "metrics": spec.metrics.columns(),
        "units": _column_units(spec, system),
        "settings": settings,
        "versions": _versions(),
    }
    return {"system": system, "bytes": data, "system_sha256": sha, "manifest": manifest, "table": table}


def _versions() -> dict:
    from importlib import metadata

    out = {"python": sys.version.split()[0]}
    for dist in ("numpy", "scipy", "SALib", "distributed", "pyarrow"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            pass
    return out


def samples_arrow(spec: Spec, table: SampleTable):
    """The sample table as an Arrow table (``sample``, values, ``u:<name>``: the design's coordinate in [0, 1])."""
    import numpy as np
    import pyarrow as pa

    cols: dict[str, Any] = {"sample": pa.array(np.arange(len(table), dtype=np.int64))}
    for n, v in zip(table.names, table.values):
        cols[n] = pa.array(v)
    for j, n in enumerate(table.names):
        cols[f"u:{n}"] = pa.array(table.unit[:, j])
    return pa.table(cols)


def _table_from_store(folder: Path, spec: Spec) -> SampleTable:
    import numpy as np

    df = read_samples(folder)
    names = spec.parameter_names()
    prefix = "u:" if all(f"u:{n}" in df.columns for n in names) else "unit:"  # "unit:" of earlier versions
    unit = np.ascontiguousarray(df[[f"{prefix}{n}" for n in names]].to_numpy(dtype=np.float64)).reshape(
        len(df), len(names)
    )
    return SampleTable(names, unit, [df[n].to_numpy() for n in names])


def make_tasks(spec: Spec, prep: dict, table: SampleTable, missing, runs_dir: Path | None = None) -> list[dict]:
    """The list of :func:`iter_tasks`."""
    return list(iter_tasks(spec, prep, table, missing, runs_dir))


def task_of(spec: Spec, prep: dict, sample: int, variant: str, sampled: dict, params: dict, settings: dict) -> dict:
    """The task of one run: sample ``sample`` as ``variant``, ``sampled`` the values its result row records,
    ``params`` the parameters applied, ``settings`` the run settings (an entry of the manifest's ``settings``)."""
    return {
        "key": f"auvcosim-{prep['manifest']['spec_sha256'][:8]}-s{sample}-{variant}",
        "sample": sample,
        "variant": variant,
        "sampled": sampled,
        "system_sha256": prep["system_sha256"],
        "timeout": spec.run.timeout,
        "run": {
            "parameter_set": settings["parameter_set"],
            "parameters": params,
            "start_time": settings["start_time"],
            "stop_time": settings["stop_time"],
            "step": settings["step"],
            "algorithm": settings["algorithm"],
            "metrics": spec.metrics.observer_kwargs(),
            "columns": spec.metrics.columns(),
        },
    }


def iter_tasks(spec: Spec, prep: dict, table: SampleTable, missing, runs_dir: Path | None = None) -> Iterator[dict]:
    """One task per missing (sample, variant), made when asked for: everything the worker needs, nothing more.

    With ``spec.record``, each task also asks for a CSV ``runs_dir/<variant>/<sample>.csv``.
    """
    settings = prep["manifest"]["settings"]
    for s, vname in missing:
        variant = spec.variant(vname)
        st = settings[vname]
        sampled = applied_parameters(spec, table.row(s), st["nominals"])
        params = dict(variant.parameters)
        params.update(sampled)
        task = task_of(spec, prep, s, vname, sampled, params, st)
        if spec.record is not None and runs_dir is not None:
            task["run"].update(
                record=list(spec.record.signals),
                output_interval=spec.record.interval,
                output_csv=str((runs_dir / vname / f"{s}.csv").resolve()),
            )
        yield task


def _row(task: dict, out: dict, attempts: int) -> dict:
    row = {"sample": task["sample"], "variant": task["variant"]}
    row.update(task["sampled"])
    row.update({k: out.get("metrics", {}).get(k, math.nan) for k in task["run"]["columns"]})
    row.update(
        status=out["status"],
        message=out.get("message", ""),
        worker=out.get("worker", ""),
        wall_s=out.get("wall_s", math.nan),
        attempts=attempts,
    )
    return row


# --------------------------------------------------------------------------- running


class CampaignSummary(dict):
    """What :func:`run_campaign` did: ``folder``, ``total``, ``already``, ``ran``, ``ok``, ``diverged``, ``failed``,
    ``seconds``, ``dashboard``."""


@contextlib.contextmanager
def _client(workers: int | None, scheduler: str | None, retries: int, log):
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        with _connect(scheduler) as client:
            yield client
        return
    _refuse_unguarded_script()
    n = workers or os.cpu_count() or 1
    # the scheduler lives in this process: its per-topic event logs (one run-start event per run) are kept short
    config = {"distributed.scheduler.allowed-failures": retries, "distributed.admin.log-length": EVENT_LOG_LENGTH}
    with dask.config.set(config), _quiet_interrupts():
        # the worker processes start with Ctrl-C ignored: the terminal sends it to the whole process group,
        # and the client alone stops the campaign (each worker would print its KeyboardInterrupt traceback)
        try:
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",
                silence_logs=logging.CRITICAL,  # a retried run host is logged as an error; rows say it all
            )
        except RuntimeError as exc:  # "Nanny failed to start": mostly a script without its __main__ guard
            raise ClusterError(
                f"the embedded cluster's worker processes did not start ({exc}); a script that calls run_campaign "
                'needs `if __name__ == "__main__":` around it, since each worker process imports the script again'
            ) from None
    with dask.config.set({"distributed.scheduler.allowed-failures": retries}):
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
            cluster.close()


def _is_main_test(test) -> bool:
    """``__name__ == "__main__"`` (either way round)."""
    import ast

    if not (isinstance(test, ast.Compare) and len(test.ops) == 1 and isinstance(test.ops[0], ast.Eq)):
        return False
    sides = [test.left, test.comparators[0]]
    names = [s.id for s in sides if isinstance(s, ast.Name)]
    values = [s.value for s in sides if isinstance(s, ast.Constant)]
    return names == ["__name__"] and values == ["__main__"]


def _refuse_unguarded_script() -> None:
    """Refuse, before any worker process starts, a call of ``run_campaign`` at the top level of the
    program's script outside ``if __name__ == "__main__":``: each worker process of the embedded
    cluster imports that script again (multiprocessing's spawn), which would call run_campaign again
    in the worker (some Dask releases then restart the worker for ever)."""
    import ast
    import types

    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if main is None or not path:
        return  # python -c, an interactive session: nothing is imported again
    frame: types.FrameType | None = sys._getframe()
    while frame is not None and not (frame.f_code.co_name == "<module>" and frame.f_globals is vars(main)):
        frame = frame.f_back
    if frame is None:
        return  # not called from the script's top level (a thread, a callback)
    line = frame.f_lineno
    try:
        tree = ast.parse(Path(path).read_bytes(), filename=str(path))
    except (OSError, SyntaxError, ValueError):
        return
    for node in tree.body:
        if isinstance(node, ast.If) and _is_main_test(node.test) and node.lineno <= line <= (node.end_lineno or line):
            return
    raise ClusterError(
        f"{path}:{line} calls run_campaign at the top level of the script: the embedded cluster's worker processes "
        'import the script again, so put `if __name__ == "__main__":` around the call'
    )


@contextlib.contextmanager
def _quiet_interrupts():
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _progress(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=initial,
        unit="run",
        disable=not enabled,
        dynamic_ncols=True,
        smoothing=0.1,
        file=sys.stderr,
    )


def run_campaign(
    spec: Spec | str | os.PathLike,
    out: str | os.PathLike,
    *,
    samples: int | None = None,
    stop_time: float | None = None,
    system: str | os.PathLike | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    runner: str = DEFAULT_RUNNER,
    progress: bool | None = None,
    log: Callable[[str], None] = print,
    part_rows: int | None = None,
    max_runs: int | None = None,
) -> CampaignSummary:
    """Run (or resume) a campaign into ``out``.

    Parameters
    ----------
    spec : Spec or path-like
        A spec or its TOML file.
    out : path-like
        Output folder (created; if it holds this campaign, only the missing
        (sample, variant) pairs run; if it holds another, it is refused).
    samples, stop_time, system : optional
        Overrides of ``design.samples``, ``run.stop_time`` [s] and
        ``system.path`` (only with a spec file; see :func:`load_spec`).
    workers : int, optional
        Process workers of the embedded cluster (default: the CPU count).
    scheduler : str, optional
        Address of an existing Dask scheduler to use instead.
    runner : str
        ``module:function`` building the run function in each run host.
    progress : bool, optional
        Progress bar on stderr (default: only if stderr is a terminal).
    log : callable
        Receives status lines (dashboard address, counts).
    part_rows : int, optional
        Rows per Parquet part.
    max_runs : int, optional
        Largest number of runs (samples x variants) accepted (default :data:`auvcosim.campaign.spec.MAX_RUNS`).

    Returns
    -------
    CampaignSummary

    Raises
    ------
    SpecError
        For a bad spec (before anything runs).
    StoreError
        For an output folder that holds another campaign, or is a file.
    DamagedStore
        For a folder whose files fail verification (``auvcosim campaign repair DIR``).
    FolderLocked
        If another client is using the folder.
    EnvironmentFault
        If the workers' environment keeps failing runs (nothing is recorded for those runs).
    """
    from .lock import FolderLock

    if workers is not None and scheduler is not None:
        raise ValueError("give either workers (embedded cluster) or scheduler (existing cluster), not both")
    if workers is not None and workers < 1:
        raise ValueError(f"workers = {workers}: must be >= 1")
    if scheduler is not None:
        _check_scheduler_address(scheduler)
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise StoreError(f"{folder}: exists and is not a folder; give a new or empty folder, or a campaign folder")
    text = None
    if not isinstance(spec, Spec):
        path = Path(spec)
        spec = load_checked_spec(
            path, samples=samples, stop_time=stop_time, system=system, max_runs=max_runs or MAX_RUNS
        )
        text = read_spec_text(path)
    elif samples is not None or stop_time is not None or system is not None:
        raise ValueError("samples/stop_time/system overrides need a spec file; pass them to load_spec")
    elif len(spec.variants) * len(spec.design.run_samples()) > (max_runs or MAX_RUNS):
        n = len(spec.design.run_samples()) * len(spec.variants)
        raise SpecError(
            [f"design.samples: {n} runs, over the limit of {max_runs or MAX_RUNS} runs of a campaign (max_runs=)"],
            str(spec.source) if spec.source else None,
        )
    prep = prepare(spec)  # every check before anything is made
    extra: dict[str, Any] = {}
    if spec.optimize is not None:
        from .optimize import make_driver, prepare_optimize

        prepare_optimize(spec, prep)
        extra = {"total": spec.optimize.budget * len(prep["table"])}
    kwargs = {} if part_rows is None else {"part_rows": part_rows}
    made = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    try:
        lock = FolderLock(folder, "campaign run")
    except BaseException:
        if made:
            with contextlib.suppress(OSError):
                (folder / ".lock").unlink(missing_ok=True)
                folder.rmdir()
        raise
    try:
        with lock:
            if not (folder / "campaign.json").exists():
                # a new folder: the cluster first, so that one whose workers cannot start leaves no folder behind
                with _client(workers, scheduler, spec.run.retries, log) as client:
                    store = ResultStore(
                        folder, prep["manifest"], spec_text=text, samples=samples_arrow(spec, prep["table"]), log=log,
                        **kwargs,
                    )  # fmt: skip
                    if spec.optimize is not None:
                        extra["driver"] = make_driver(spec, prep, prep["table"], folder, log)
                    return _run(spec, prep, prep["table"], store, folder, contextlib.nullcontext(client), scheduler,
                                runner, progress, log, **extra)  # fmt: skip
            store = ResultStore(
                folder, prep["manifest"], spec_text=text, samples=samples_arrow(spec, prep["table"]), log=log, **kwargs
            )
            table = _table_from_store(folder, spec)
            if store.manifest.get("samples_sha256") != table_sha256(table):
                raise DamagedStore(
                    f"{folder / 'samples.parquet'}: does not match the manifest's sample-table hash; the folder is "
                    "damaged"
                )
            if spec.optimize is not None:
                extra["driver"] = make_driver(spec, prep, table, folder, log)
            return _run(spec, prep, table, store, folder, _client(workers, scheduler, spec.run.retries, log),
                        scheduler, runner, progress, log, **extra)  # fmt: skip
    except BaseException:
        if made and not (folder / "campaign.json").exists():  # nothing of the campaign was made: leave no folder
            with contextlib.suppress(OSError):
                (folder / ".lock").unlink(missing_ok=True)
                folder.rmdir()
        raise


def load_checked_spec(path, **kwargs) -> Spec:
    """:func:`load_spec`; when it refuses the spec, what could be read is checked against the system too.

    So a spec's problems of both kinds (its fields, their meaning for the system) come in one list.
    """
    try:
        return load_spec(path, **kwargs)
    except SpecError as exc:
        partial = exc.partial
        if partial is None:
            raise
        extra: list[str] = []
        try:
            system_bytes(partial.system)  # its size is checked before anything reads it
            from auvcosim.master import InvalidSystemError, load_system

            try:
                system = load_system(partial.system, None)
            except InvalidSystemError as err:
                extra = [f"system.path: {p}" for p in err.problems]
            else:
                check_against_system(partial, system)
        except SpecError as err:
            extra = err.problems
        except (OSError, ValueError) as err:
            extra = [f"system.path: cannot be checked ({err})"]
        raise SpecError(exc.problems + [p for p in extra if p not in exc.problems], exc.source) from None


class ClusterError(RuntimeError):
    """The Dask scheduler given cannot be reached."""


@contextlib.contextmanager
def _connect(scheduler: str):
    from distributed import Client

    try:
        client = Client(scheduler)  # waits Dask's distributed.comm.timeouts.connect (30 s unless configured)
    except (OSError, TimeoutError) as exc:
        raise ClusterError(f"cannot reach the Dask scheduler at {scheduler} ({type(exc).__name__}: {exc})") from None
    try:
        yield client
    finally:
        client.close()


class EnvironmentFault(RuntimeError):
    """The workers' environment keeps failing runs (full disk, I/O errors, permissions): the campaign stopped."""


def _check_scheduler_address(address: str) -> None:
    from distributed.comm import parse_address

    try:
        scheme, loc = parse_address(address)
        from distributed.comm.registry import get_backend

        get_backend(scheme)
    except (ValueError, TypeError) as exc:
        raise ValueError(
            f"--scheduler {address!r}: not a Dask scheduler address ({exc}); e.g. tcp://host:8786"
        ) from None  # noqa: E501
    if not loc or (scheme in ("tcp", "tls") and ":" not in loc):
        raise ValueError(f"--scheduler {address!r}: not a Dask scheduler address; e.g. tcp://host:8786")


def _run(
    spec, prep, table, store, folder, connect, scheduler, runner, progress, log, driver=None, total=None
) -> CampaignSummary:
    """Run the missing pairs of ``store`` on the cluster ``connect`` (a context manager giving a Dask client).

    ``driver``, if given, is called as ``driver(drain, store)`` instead of running every missing pair:
    ``drain(tasks)`` runs an iterable of tasks (:func:`iter_tasks`' form) to the end on the one
    client and stores their rows, so a design that chooses its next runs from the last ones (the
    optimizer of :mod:`.optimize`) runs batch after batch on the same workers. ``total`` is then
    the largest number of runs it may make (for the progress bar and the summary).
    """
    from distributed import wait

    from .runhost import START_TIMEOUT, RunEnvironmentError, RunHostDied

    variants = [str(v) for v in store.manifest["variants"]]  # the optimize design's candidates, else the spec's
    n_done = store.n_done()
    n_samples = store.n_runs() // max(1, len(variants))  # design.only's samples, else the table's
    total = store.n_runs() if total is None else total
    summary = CampaignSummary(folder=str(folder), total=total, already=n_done, ran=0, ok=0, diverged=0, failed=0)
    if n_done == total and driver is None:
        log(f"{folder}: all {total} runs are already there")
        store.close()
        summary.update(seconds=0.0, dashboard=None)
        return summary
    log(
        f"campaign '{spec.name}': {n_samples} samples x "
        + (
            f"{len(variants)} variants = {total} runs"
            if driver is None
            else f"up to {len(variants)} candidates = {total} runs"
        )  # fmt: skip
        + (f", {n_done} already done, {total - n_done} to run" if n_done else "")
    )
    runs_dir = folder / "runs"
    if spec.record is not None:
        for v in variants:
            (runs_dir / v).mkdir(parents=True, exist_ok=True)
    pending: Iterator[dict] = iter(())
    t0 = time.monotonic()
    enabled = sys.stderr.isatty() if progress is None else progress
    with connect as client:
        dash = getattr(client, "dashboard_link", None)
        summary["dashboard"] = dash
        log(f"Dask dashboard: {dash}" if dash else "Dask dashboard: not available")
        plugin = SystemPlugin(prep["bytes"], prep["system_sha256"], runner, embedded=scheduler is None)
        client.register_plugin(plugin, name=plugin.name)
        starts: dict[str, int] = {}  # base task key in flight -> run starts reported by workers
        last_start: dict[str, float] = {}  # base task key in flight -> when it last started (client clock)
        in_flight: dict[str, tuple[Any, dict]] = {}  # Dask key -> (future, task)
        flying: set[str] = set()  # base keys of in_flight
        resubmitted: dict[str, int] = {}  # base key in flight -> resubmissions
        bad_workers: set[str] = set()  # workers whose environment failed a run
        retry: deque = deque()  # tasks to submit again (environment faults), before new ones
        restricted: dict[str, list[str]] = {}  # Dask key in flight -> the workers it may run on
        nthreads = max(1, sum(client.nthreads().values()))
        stall_after = spec.run.timeout + START_TIMEOUT + STALL_MARGIN

        def on_start(event):
            _, msg = event
            key = msg.get("key") if isinstance(msg, dict) else None
            if key in flying:  # late events of finished runs are ignored (nothing grows per finished run)
                starts[key] = starts.get(key, 0) + 1
                last_start[key] = time.monotonic()

        client.subscribe_topic("auvcosim-run-start", on_start)

        def submit(task, dask_key):
            restrict = {}
            if bad_workers:
                good = [w for w in client.nthreads() if w not in bad_workers]
                if not good:
                    raise EnvironmentFault(
                        f"every worker's environment failed a run (last: {task['env_error']}); nothing was recorded "
                        f"for those runs. Fix the workers (free disk space, permissions) and run the same command: "
                        f"it resumes"
                    )
                restrict = {"workers": good, "allow_other_workers": False}
            fut = client.submit(
                execute_task, task, runner, key=dask_key, pure=False, retries=spec.run.retries, **restrict
            )
            in_flight[dask_key] = (fut, task)
            flying.add(task["key"])
            if restrict:
                restricted[dask_key] = list(restrict["workers"])

        def resubmit_orphans():
            # a task kept off the faulty workers waits for the ones it may use: if they are all gone, it goes
            # to those left (or the campaign stops when only faulty ones are left)
            alive = set(client.nthreads())
            for dask_key, allowed in list(restricted.items()):
                entry = in_flight.get(dask_key)
                if entry is None:
                    del restricted[dask_key]
                elif not alive.intersection(allowed) and not entry[0].done():
                    del restricted[dask_key], in_flight[dask_key]
                    entry[0].cancel()
                    submit(entry[1], f"{dask_key}-moved")

        def submit_more():
            nonlocal pending
            while len(in_flight) < WINDOW_PER_THREAD * nthreads + 2:
                if retry:
                    task, dask_key = retry.popleft()
                else:
                    task = next(pending, None)
                    if task is None:
                        return
                    dask_key = task["key"]
                submit(task, dask_key)

        def forget(task):
            key = task["key"]
            flying.discard(key)
            starts.pop(key, None)
            last_start.pop(key, None)
            resubmitted.pop(key, None)

        def store_row(task, out_row, attempts):
            store.append(_row(task, out_row, attempts))
            forget(task)
            summary["ran"] += 1
            summary[out_row["status"]] += 1
            bar.update(1)
            bar.set_postfix(failed=summary["failed"], diverged=summary["diverged"], refresh=False)

        def environment_fault(task, exc):
            # not a result: the run goes to another worker; a run failed so by ENV_RETRIES workers stops it all
            where = str(exc.args[1]) if len(exc.args) > 1 else ""
            if where:
                bad_workers.add(where)
            n = task.get("env_faults", 0) + 1
            task = dict(task, env_faults=n, env_error=f"{exc.args[0]} on {where or 'a worker'}")
            if n > ENV_RETRIES:
                raise EnvironmentFault(
                    f"the run (sample {task['sample']}, variant {task['variant']}) failed {n} times for faults of the "
                    f"workers' environment, not of the run (last: {task['env_error']}); nothing was recorded for it. "
                    "Fix the workers (free disk space, permissions) and run the same command: it resumes"
                )
            log(f"auvcosim: warning: {task['env_error']}; the run goes to another worker")
            retry.append((task, f"{task['key']}-env{n}"))

        def collect(fut, task):
            attempts = max(1, starts.get(task["key"], 1))
            try:
                out_row = fut.result()
            except RunEnvironmentError as exc:
                fut.release()
                flying.discard(task["key"])
                environment_fault(task, exc)
                return
            except RunHostDied as exc:
                out_row = {"status": "failed", "message": f"{exc} ({attempts} attempts; run.retries)"}
            except (KeyboardInterrupt, SystemExit):
                raise
            except BaseException as exc:  # KilledWorker, a cancelled future, anything the scheduler reports
                name = type(exc).__name__
                if name == "KilledWorker":
                    message = f"the worker processes running it died {attempts} times ({name}: {exc})"
                else:
                    message = f"{name}: {exc}"
                out_row = {"status": "failed", "message": message}
            store_row(task, out_row, attempts)
            fut.release()

        def check_stalls():
            # A run host ends every run within run.timeout (+ its start); a task that started longer ago than
            # that and has no result is lost somewhere in the cluster: submit it once more, then give up on it.
            now = time.monotonic()
            for dask_key, (fut, task) in list(in_flight.items()):
                began = last_start.get(task["key"])
                if began is None or now - began <= stall_after or fut.done():
                    continue
                del in_flight[dask_key]
                fut.cancel()
                n = resubmitted.get(task["key"], 0)
                last_start.pop(task["key"], None)
                if n < 1:
                    resubmitted[task["key"]] = n + 1
                    submit(task, f"{task['key']}-resubmitted{n + 1}")
                else:
                    attempts = max(1, starts.get(task["key"], 1))
                    message = (
                        f"no result from the cluster {stall_after:g} s after the run last started "
                        f"(run.timeout + run host start + margin), also after one resubmission"
                    )
                    store_row(task, {"status": "failed", "message": message}, attempts)

        def drain(tasks) -> None:
            nonlocal pending, nthreads
            pending = iter(tasks)
            submit_more()
            while in_flight or retry:
                futures = [f for f, _ in in_flight.values()]
                try:
                    finished = wait(futures, timeout=POLL_SECONDS, return_when="FIRST_COMPLETED").done
                except TimeoutError:
                    finished = set()
                for fut in finished:
                    entry = in_flight.pop(fut.key, None)
                    if entry is not None:
                        collect(fut, entry[1])
                if not finished:
                    check_stalls()
                    resubmit_orphans()
                if summary["ran"] and summary["ran"] % 50 == 0:
                    nthreads = max(1, sum(client.nthreads().values()))
                submit_more()

        bar = _progress(total, n_done, enabled)
        try:
            if driver is None:
                drain(iter_tasks(spec, prep, table, store.missing(), runs_dir))  # lazily: memory flat in the runs
            else:
                driver(drain, store)
        except BaseException:
            for fut, _ in in_flight.values():
                fut.cancel()
            raise
        finally:
            bar.close()
            store.close()
    summary["seconds"] = time.monotonic() - t0
    log(
        f"{summary['ran']} runs in {summary['seconds']:.1f} s: {summary['ok']} ok, {summary['diverged']} diverged, "
        f"{summary['failed']} failed; results in {folder / 'results'}"
    )
    return summary
