import json
import signal
import subprocess
import textwrap
import time

import pytest
from campaign_support import BASE, _dask, campaign_env


@pytest.fixture
def write_spec(tmp_path, heading_ssp):
    """Write a spec file (BASE by default) with the heading.ssp built for the tests; returns its path."""
    counter = [0]

    def write(text=BASE, **fmt):
        counter[0] += 1
        path = tmp_path / f"spec{counter[0]}.toml"
        path.write_text(textwrap.dedent(text).format(ssp=heading_ssp, **fmt), "utf-8")
        return path

    return write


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
