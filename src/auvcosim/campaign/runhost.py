"""Run hosts: the child process in which a worker's FMUs live, with a wall-time limit per run.

Why a child process
-------------------
A hung FMU call cannot be interrupted inside the process that made it, and a
pythonfmu FMU can take its process down (segmentation fault after repeated
fmi2Fatal, the exit handler's abort). Each Dask worker process therefore
starts one *run host*: ``python -m auvcosim.campaign.runhost``, fed through
its stdin/stdout with length-prefixed pickles. The run host builds the run
function once (by default :func:`auvcosim.campaign.worker.make_runner`: one
``Simulator`` of the worker's copy of the .ssp, FMUs extracted once) and
keeps it for all the runs of that worker. The worker process itself never
loads an FMU.

:class:`RunHost` (in the worker) sends a task and waits for the row at most
``timeout`` seconds:

- the row arrives: it is returned;
- the limit passes: the run host is killed (SIGKILL), the row says
  ``failed``, how long it ran and how far the simulated time had come (the
  host reports progress while it runs); the next task starts a new host;
- the run host dies (signal, abort, exit): :class:`RunHostDied` is raised;
  the engine's task lets Dask retry it (bounded), then records a failed row
  with the reason.

The run host leaves with ``os._exit`` (pythonfmu's exit handler is never
run), ends itself when its worker disappears (stdin closes or the parent pid
changes; checked every :data:`PARENT_POLL` seconds), and sends FMU prints to
stderr so they cannot corrupt the protocol.

Cost: one pickle round trip per run (well under a millisecond, see
``benchmarks/bench_campaign.py``) and one process start per worker.
"""

from __future__ import annotations

import contextlib
import importlib
import math
import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

__all__ = ["RunHost", "RunHostDied", "RunHostError", "RunEnvironmentError", "main"]

PARENT_POLL = 1.0  # s between checks that the worker that started the host is still there
START_TIMEOUT = 300.0  # s; assumed: loading and extracting a system takes seconds, not minutes
PROGRESS_EVERY = 0.25  # s of wall time between progress reports of a running run (the first is sent at once)
_HEADER = struct.Struct(">Q")


class RunHostError(RuntimeError):
    """The run host could not start (the run function could not be built)."""


class RunHostDied(RuntimeError):
    """The run host process ended while it was running a task."""


class RunEnvironmentError(RuntimeError):
    """The worker's environment failed the run (an OSError: full disk, I/O error, permissions, a lost folder).

    Not a result of the run: the engine retries the task elsewhere or stops the campaign.
    """


def _send(stream, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


def _read_exact(stream, n: int) -> bytes | None:
    buf = b""
    while len(buf) < n:
        chunk = stream.read(n - len(buf))
        if not chunk:
            return None
        buf += chunk
    return buf


def _recv(stream):
    head = _read_exact(stream, _HEADER.size)
    if head is None:
        raise EOFError
    body = _read_exact(stream, _HEADER.unpack(head)[0])
    if body is None:
        raise EOFError
    return pickle.loads(body)


def _signal_name(code: int | None) -> str:
    if code is None:
        return "is still running"
    if code < 0:
        try:
            return f"was killed by signal {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with status {code}"


class RunHost:
    """The worker side of a run host.

    Parameters
    ----------
    factory : str
        ``"module:function"`` building the run function from ``init`` in the
        child.
    init : dict
        Passed to the factory (e.g. the system's path).
    log_path : path-like, optional
        The child's stderr (appended to); default: discarded.
    """

    def __init__(self, factory: str, init: dict, log_path=None):
        self.factory = factory
        self.init = dict(init)
        self.log_path = Path(log_path) if log_path else None
        self.proc: subprocess.Popen | None = None
        self.starts = 0
        self.load_seconds = 0.0

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc is not None else None

    def _start(self) -> None:
        env = dict(os.environ)
        paths = [p for p in sys.path if p and Path(p).exists()]
        env["PYTHONPATH"] = os.pathsep.join(paths + [env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
        err: Any = open(self.log_path, "ab") if self.log_path else subprocess.DEVNULL  # noqa: SIM115
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "auvcosim.campaign.runhost", str(os.getpid())],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=err,
                close_fds=True,
            )
        finally:
            if err is not subprocess.DEVNULL:
                err.close()
        self.starts += 1
        _send(self.proc.stdin, {"factory": self.factory, "init": self.init})
        reply = self._wait(START_TIMEOUT)
        if reply is None:
            self.kill()
            raise RunHostError(f"the run host did not start within {START_TIMEOUT:g} s")
        if "error" in reply:
            self.kill()
            raise RunHostError(f"the run host could not load the system: {reply['error']}")
        self.load_seconds = float(reply.get("load_seconds", 0.0))

    def _wait(self, timeout: float, on_progress=None):
        """The next non-progress message, or None if ``timeout`` passes; RunHostDied on EOF.

        Reads the pipe unbuffered: ``select`` sees only what is still in the pipe, so a buffered
        reader that had taken a progress message and the row in one read would leave the row in
        its buffer and wait for the whole ``timeout`` (the run then counted as hung).
        """
        assert self.proc is not None and self.proc.stdout is not None
        stream = getattr(self.proc.stdout, "raw", self.proc.stdout)  # never read through the buffer
        deadline = time.monotonic() + timeout
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            ready, _, _ = select.select([stream], [], [], remaining)
            if not ready:
                return None
            try:
                msg = _recv(stream)
            except EOFError:
                code = self.proc.wait()
                self.proc = None
                raise RunHostDied(f"the run host process {_signal_name(code)}") from None
            if "progress" in msg:
                if on_progress is not None:
                    on_progress(msg["progress"])
                continue
            return msg

    def run(self, task: dict, timeout: float) -> dict:
        """Run ``task``; the run function's dict, or a failed one on timeout.

        Raises
        ------
        RunHostDied
            If the process ended during the task.
        RunHostError
            If a new run host could not start.
        """
        if self.proc is None or self.proc.poll() is not None:
            self._start()
        assert self.proc is not None
        reached = [task.get("start_time") or 0.0]
        t0 = time.monotonic()
        try:
            _send(self.proc.stdin, {"task": task})
        except (BrokenPipeError, OSError):
            code = self.proc.wait()
            self.proc = None
            raise RunHostDied(f"the run host process {_signal_name(code)} before the run started") from None
        reply = self._wait(timeout, on_progress=lambda t: reached.__setitem__(0, t))
        if reply is None:  # read what was sent just before the limit (progress, or the row itself)
            with contextlib.suppress(RunHostDied, OSError, EOFError):
                reply = self._wait(0.05, on_progress=lambda t: reached.__setitem__(0, t))
        if reply is None:
            pid = self.pid
            self.kill()
            return {
                "metrics": {},
                "status": "failed",
                "message": (
                    f"timeout: the run exceeded the wall-time limit of {timeout:g} s (run.timeout) and was stopped "
                    f"at simulated time {reached[0]:g} s (run host {pid} killed after {time.monotonic() - t0:.1f} s)"
                ),
            }
        if "environment" in reply:  # an OSError of the worker's files: not a result of the run
            raise RunEnvironmentError(reply["environment"])
        if "crash" in reply:  # the run function raised: a bug, not a result; the host is still usable
            return {"metrics": {}, "status": "failed", "message": f"the run function raised {reply['crash']}"}
        return reply["row"]

    def kill(self) -> None:
        if self.proc is None:
            return
        try:
            self.proc.kill()
        except ProcessLookupError:
            pass
        self.proc.wait()
        for stream in (self.proc.stdin, self.proc.stdout):
            try:
                if stream is not None:
                    stream.close()
            except OSError:
                pass
        self.proc = None

    def close(self, grace: float = 10.0) -> None:
        """Ask the run host to leave; kill it if it has not after ``grace`` seconds."""
        if self.proc is None:
            return
        try:
            _send(self.proc.stdin, {"stop": True})
            self.proc.wait(timeout=grace)
        except (OSError, subprocess.TimeoutExpired):
            pass
        self.kill()


# --------------------------------------------------------------------------- the child


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(PARENT_POLL)
        if os.getppid() != parent:
            os._exit(3)


def main(argv=None) -> None:
    """Entry of the run host process (``python -m auvcosim.campaign.runhost PARENT_PID``)."""
    argv = sys.argv[1:] if argv is None else argv
    parent = int(argv[0]) if argv else os.getppid()
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True, name="parent-watch").start()
    proto_in = os.fdopen(os.dup(0), "rb")
    proto_out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything printed by FMUs goes to stderr, never into the protocol
    devnull = os.open(os.devnull, os.O_RDONLY)
    os.dup2(devnull, 0)
    sys.stdout = sys.stderr
    lock = threading.Lock()

    def send(obj):
        with lock:
            _send(proto_out, obj)

    try:
        hello = _recv(proto_in)
        t0 = time.perf_counter()
        module, _, func = hello["factory"].partition(":")
        runner = getattr(importlib.import_module(module), func)(hello["init"])
    except EOFError:
        os._exit(0)
    except BaseException as exc:  # report any failure to build the runner, then leave
        try:
            send({"error": f"{type(exc).__name__}: {exc}"})
        finally:
            os._exit(2)
    send({"ready": True, "pid": os.getpid(), "load_seconds": time.perf_counter() - t0})
    while True:
        try:
            msg = _recv(proto_in)
        except EOFError:
            break
        if "stop" in msg:
            break
        task = msg["task"]
        start, stop = task.get("start_time") or 0.0, task.get("stop_time")
        last = [-math.inf]

        def progress(fraction, start=start, stop=stop, last=last):
            now = time.monotonic()
            if now - last[0] >= PROGRESS_EVERY and stop is not None:
                last[0] = now
                send({"progress": start + fraction * (stop - start)})

        try:
            row = runner(task, progress)
        except OSError as exc:  # writing the run's files (ENOSPC, EIO, EACCES): the environment, not the run
            send({"environment": f"{type(exc).__name__}: {exc}"})
            continue
        except Exception as exc:  # a bug of the run function: say so, keep serving
            send({"crash": f"{type(exc).__name__}: {exc}"})
            continue
        send({"row": row})
    try:
        close = getattr(runner, "close", None)
        if close is not None:
            close()
    finally:
        sys.stderr.flush()
        os._exit(0)


if __name__ == "__main__":
    main()
