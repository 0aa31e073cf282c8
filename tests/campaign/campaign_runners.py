"""Run functions for testing the campaign engine's machinery without the co-simulation master.

The engine builds its run function in each worker's run host from ``module:function``; the
production one (``auvcosim.campaign.worker:make_runner``) co-simulates the SSP. These ones are
models whose answers are known in closed form, so the tests can check scheduling, retries,
timeouts, the store and the analysis against exact values.
"""

import errno
import math
import os
import signal
import time
from pathlib import Path

A, B = 7.0, 0.1  # Ishigami constants (Ishigami and Homma 1990; the usual test values)


def ishigami(x1, x2, x3):
    return math.sin(x1) + A * math.sin(x2) ** 2 + B * x3**4 * math.sin(x1)


def expected(parameters):
    """The metrics the ``behaving`` runner gives for these parameters (for serial comparison)."""
    c1, c2, c4 = parameters["plant.c1"], parameters["plant.c2"], parameters["plant.c4"]
    return {"IAE": ishigami(c1, c2, c4), "ISE": c1 * c2 + c4, "completed_time": 1.0}


def make_behaving(init):
    """Ishigami in IAE, a product in ISE; sleeps ``delay`` s per run (``AUVCOSIM_TEST_DELAY``)."""
    delay = float(os.environ.get("AUVCOSIM_TEST_DELAY", "0"))

    def runner(task, progress=None):
        if delay:
            time.sleep(delay)
        return {"metrics": expected(task["parameters"]), "status": "ok", "message": ""}

    return runner


def make_faulty(init):
    """Behaviour chosen by plant.c1: 1 hangs, 2 segfaults every time, 3 segfaults once per worker, else ok."""
    marker = Path(init["temp_dir"]) / "crashed-once"  # per worker: its local directory

    def runner(task, progress=None):
        c1 = task["parameters"]["plant.c1"]
        if c1 == 1:
            while True:  # a hung FMU call: nothing inside the process can interrupt it
                time.sleep(0.05)
                if progress:
                    progress(0.25)
        if c1 == 3 and not marker.exists():
            marker.touch()
            os.kill(os.getpid(), signal.SIGSEGV)
        if c1 == 2:
            os.kill(os.getpid(), signal.SIGSEGV)
        return {"metrics": {"IAE": float(c1)}, "status": "ok", "message": ""}

    return runner


def make_broken(init):
    raise RuntimeError("cannot load the system (test)")


def make_full_disk_on_w0(init):
    """Behaving, except on the worker named w0, whose every run fails writing its files (ENOSPC)."""
    behaving = make_behaving(init)
    full = "/w0/" in init["temp_dir"].replace(os.sep, "/")

    def runner(task, progress=None):
        if full:
            raise OSError(errno.ENOSPC, "No space left on device", task.get("output_csv") or "run.csv")
        return behaving(task, progress)

    return runner


def make_full_disk(init):
    """Every run fails writing its files (ENOSPC): a full disk on every worker."""

    def runner(task, progress=None):
        raise OSError(errno.ENOSPC, "No space left on device", "run.csv")

    return runner
