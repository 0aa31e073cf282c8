import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from auvcosim.build import ROOT

HERE = Path(__file__).resolve().parent
DELAY = 0.15  # s of wall time per run of the behaving runner (makes "mid-campaign" last a few seconds)

BASE = """
name = "t"
[system]
path = "{ssp}"
parameter_set = "C-asmc-robust-bl"
[run]
stop_time = 2.0
[design]
method = "lhs"
samples = 8
seed = 7
[parameters."plant.c3"]
distribution = "uniform"
low = 0.7
high = 1.3
relative = true
[parameters."actuator.b_l"]
distribution = "truncnormal"
mean = 0.0227
std = 0.01
low = 0.0087
high = 0.0524
[variants.pid]
parameter_set = "C-pid"
[variants.robust]
parameter_set = "C-asmc-robust-bl"
[metrics]
error = ["plant.psi", "controller.psi_d"]
settle_time = 1.0
actuator = "actuator.delta_r"
actuator_limit = 0.20943951023931956
final = ["controller.b_hat"]
"""


@pytest.fixture
def write_spec(tmp_path, heading_ssp):
    """Write a spec file (BASE by default) with the session's heading.ssp; returns its path."""
    counter = [0]

    def write(text=BASE, **fmt):
        counter[0] += 1
        path = tmp_path / f"spec{counter[0]}.toml"
        path.write_text(textwrap.dedent(text).format(ssp=heading_ssp, **fmt), "utf-8")
        return path

    return write


def campaign_env():
    path = os.pathsep.join([str(ROOT / "src"), str(HERE), os.environ.get("PYTHONPATH", "")])
    return dict(os.environ, PYTHONPATH=path.rstrip(os.pathsep), AUVCOSIM_TEST_DELAY=str(DELAY))


def _dask():
    return str(Path(sys.executable).with_name("dask"))


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A scheduler and two single-threaded workers (each with its nanny), all on 127.0.0.1."""
    from distributed import Client

    tmp = tmp_path_factory.mktemp("dask")
    sched_file = tmp / "scheduler.json"
    log = open(tmp / "cluster.log", "wb")  # noqa: SIM115
    procs = [
        subprocess.Popen(
            [
                _dask(),
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(sched_file),
            ],
            env=campaign_env(),
            stdout=log,
            stderr=log,
        )  # fmt: skip
    ]
    deadline = time.monotonic() + 60
    while not sched_file.exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    address = json.loads(sched_file.read_text())["address"]
    for i in range(2):
        procs.append(
            subprocess.Popen(
                [
                    _dask(),
                    "worker",
                    address,
                    "--nthreads",
                    "1",
                    "--nworkers",
                    "1",
                    "--host",
                    "127.0.0.1",
                    "--no-dashboard",
                    "--name",
                    f"w{i}",
                    "--local-directory",
                    str(tmp / f"w{i}"),
                ],
                env=campaign_env(),
                stdout=log,
                stderr=log,
            )  # fmt: skip
        )
    client = Client(address, timeout="30s")
    client.wait_for_workers(2, timeout=60)
    try:
        yield {"address": address, "client": client, "tmp": tmp}
    finally:
        client.close()
        for p in reversed(procs):
            p.send_signal(signal.SIGTERM)
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        log.close()
