"""The campaign engine on real Dask clusters: scheduling, worker deaths, hangs, crashes, resume.

The cluster is started as a user would (``dask scheduler`` and two ``dask worker`` processes on
127.0.0.1). The run function is swapped for models with closed-form answers (``campaign_runners.py``), so
each row can be compared exactly with a serial evaluation; the co-simulation itself goes through
the same engine in ``test_campaign_e2e.py``.
"""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import campaign_runners as runners
import pytest
from campaign_support import HERE, ISHIGAMI_FACTORS
from campaign_support import campaign_env as _env

from auvcosim.build import ROOT
from auvcosim.campaign import read_manifest, read_results, run_campaign
from auvcosim.campaign.engine import EnvironmentFault


def _spec(tmp_path, ssp, body, name="spec.toml"):
    path = tmp_path / name
    path.write_text(f'name = "t"\n[system]\npath = "{ssp}"\nparameter_set = "C-pid"\n' + body, "utf-8")
    return path


ISHIGAMI = (
    """
[run]
stop_time = 1.0
retries = 3
[design]
method = "lhs"
samples = 20
seed = 5
"""
    + ISHIGAMI_FACTORS
)


def _rows_in(folder: Path) -> int:
    n = 0
    for j in (folder / "results").glob("_journal-*.jsonl"):
        n += j.read_text().count("\n")
    return n


def _check_complete_and_exact(folder, n_samples, variants):
    df = read_results(folder)
    keys = list(zip(df["sample"], df["variant"]))
    assert sorted(keys) == sorted((s, v) for s in range(n_samples) for v in variants)  # each exactly once
    assert (df["status"] == "ok").all(), df[df["status"] != "ok"][["sample", "variant", "message"]]
    for _, r in df.iterrows():
        want = runners.expected({p: r[p] for p in ("plant.c1", "plant.c2", "plant.c4")})
        assert r["IAE"] == want["IAE"] and r["ISE"] == want["ISE"]  # bit for bit: same function, same inputs
    return df


def _wait_workers(client, n=2):
    client.wait_for_workers(n, timeout=60)
    deadline = time.monotonic() + 30
    while len(client.scheduler_info()["workers"]) < n and time.monotonic() < deadline:
        time.sleep(0.2)


def test_a_worker_killed_mid_campaign_loses_nothing(cluster, tmp_path, heading_ssp):
    _wait_workers(cluster["client"])
    spec = _spec(tmp_path, heading_ssp, ISHIGAMI)
    out = tmp_path / "out"
    result = {}

    def go():
        result["summary"] = run_campaign(
            spec, out, scheduler=cluster["address"], runner="campaign_runners:make_behaving", log=lambda s: None
        )

    t = threading.Thread(target=go)
    t.start()
    deadline = time.monotonic() + 120
    while _rows_in(out) < 8 and time.monotonic() < deadline and t.is_alive():
        time.sleep(0.05)
    pids = cluster["client"].run(os.getpid)
    victim = sorted(pids.values())[0]
    os.kill(victim, signal.SIGKILL)  # the worker process itself; its nanny starts a new one
    t.join(timeout=300)
    assert not t.is_alive()
    assert result["summary"]["ran"] == 40 and result["summary"]["failed"] == 0
    df = _check_complete_and_exact(out, 20, ["a", "b"])
    assert df["attempts"].max() >= 2  # the run that was on the killed worker ran again elsewhere
    manifest = read_manifest(out)
    assert manifest["n_samples"] == 20 and manifest["variants"] == ["a", "b"]


FAULTY = """
[run]
stop_time = 1.0
timeout = 2.0
retries = 2
[design]
method = "grid"
[parameters."plant.c1"]
distribution = "levels"
values = [0.0, 1.0, 2.0, 3.0, 4.0]
[metrics]
error = ["plant.psi", "controller.psi_d"]
"""


def test_hangs_and_crashes_become_failed_rows_and_transient_crashes_are_retried(cluster, tmp_path, heading_ssp):
    _wait_workers(cluster["client"])
    spec = _spec(tmp_path, heading_ssp, FAULTY)
    t0 = time.monotonic()
    summary = run_campaign(
        spec, tmp_path / "out", scheduler=cluster["address"], runner="campaign_runners:make_faulty", log=lambda s: None
    )
    assert time.monotonic() - t0 < 60
    df = read_results(tmp_path / "out").set_index("plant.c1")
    assert summary["ran"] == 5 and summary["failed"] == 2
    assert df.loc[1.0, "status"] == "failed"
    assert "timeout" in df.loc[1.0, "message"] and "run.timeout" in df.loc[1.0, "message"]
    assert "simulated time 0.25 s" in df.loc[1.0, "message"]  # how far it got (progress from the run host)
    assert df.loc[1.0, "wall_s"] >= 2.0 and df.loc[1.0, "attempts"] == 1  # a hang is not retried
    assert df.loc[2.0, "status"] == "failed" and "SIGSEGV" in df.loc[2.0, "message"]
    assert df.loc[2.0, "attempts"] == 3  # run.retries = 2
    assert df.loc[3.0, "status"] == "ok" and df.loc[3.0, "IAE"] == 3.0 and df.loc[3.0, "attempts"] >= 2
    assert df.loc[0.0, "status"] == "ok" and df.loc[4.0, "IAE"] == 4.0
    # the workers survived all of it
    assert len(cluster["client"].scheduler_info()["workers"]) == 2


def test_a_run_host_that_cannot_start_stops_the_campaign_without_rows(cluster, tmp_path, heading_ssp):
    # the client loaded the system: a worker that cannot is at fault, not the run
    spec = _spec(tmp_path, heading_ssp, FAULTY.replace("retries = 2", "retries = 0").replace(", 3.0, 4.0", ""))
    with pytest.raises(EnvironmentFault, match=r"cannot load the system \(test\).*run the same command"):
        run_campaign(
            spec,
            tmp_path / "out",
            scheduler=cluster["address"],
            runner="campaign_runners:make_broken",
            log=lambda s: None,
        )
    assert len(read_results(tmp_path / "out")) == 0


def test_a_full_disk_on_one_worker_sends_its_runs_to_the_other(cluster, tmp_path, heading_ssp):
    _wait_workers(cluster["client"])
    spec = _spec(tmp_path, heading_ssp, ISHIGAMI.replace("samples = 20", "samples = 6"))
    notes = []
    summary = run_campaign(
        spec, tmp_path / "out", scheduler=cluster["address"], runner="campaign_runners:make_full_disk_on_w0",
        log=notes.append,
    )  # fmt: skip
    assert summary["failed"] == 0 and summary["ok"] == 12
    _check_complete_and_exact(tmp_path / "out", 6, ["a", "b"])
    assert any("No space left on device" in n and "another worker" in n for n in notes)


def test_a_full_disk_everywhere_stops_with_no_failed_rows_and_the_same_command_resumes(cluster, tmp_path, heading_ssp):
    _wait_workers(cluster["client"])
    spec = _spec(tmp_path, heading_ssp, ISHIGAMI.replace("samples = 20", "samples = 3"))
    out = tmp_path / "out"
    with pytest.raises(EnvironmentFault, match="No space left on device.*nothing was recorded"):
        run_campaign(spec, out, scheduler=cluster["address"], runner="campaign_runners:make_full_disk", log=lambda s: 0)
    assert (read_results(out)["status"] != "failed").all()
    summary = run_campaign(
        spec, out, scheduler=cluster["address"], runner="campaign_runners:make_behaving", log=lambda s: 0
    )
    assert summary["failed"] == 0
    _check_complete_and_exact(out, 3, ["a", "b"])


CLIENT = """
import signal, sys
# Ctrl-C raises KeyboardInterrupt even when this process inherited SIGINT ignored (a background job
# of a non-interactive shell does: Python then installs no handler of its own)
signal.signal(signal.SIGINT, signal.default_int_handler)
sys.path[:0] = [{src!r}, {tests!r}]
from auvcosim.campaign import run_campaign
run_campaign({spec!r}, {out!r}, scheduler={address!r}, runner="campaign_runners:make_behaving", log=print)
"""


def test_resume_after_the_client_is_interrupted(cluster, tmp_path, heading_ssp):
    _wait_workers(cluster["client"])
    spec = _spec(tmp_path, heading_ssp, ISHIGAMI)
    out = tmp_path / "out"
    code = CLIENT.format(src=str(ROOT / "src"), tests=str(HERE), spec=str(spec), out=str(out),
                         address=cluster["address"])  # fmt: skip
    proc = subprocess.Popen([sys.executable, "-c", code], env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while _rows_in(out) < 6 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)  # Ctrl-C
    _, err = proc.communicate(timeout=60)
    assert proc.returncode != 0 and b"KeyboardInterrupt" in err
    assert not list((out / "results").glob("_journal-*"))  # the interrupted client stored what it had
    stored = len(read_results(out))
    assert 6 <= stored < 40
    summary = run_campaign(
        spec, out, scheduler=cluster["address"], runner="campaign_runners:make_behaving", log=lambda s: None
    )
    assert summary["already"] == stored and summary["ran"] == 40 - stored
    _check_complete_and_exact(out, 20, ["a", "b"])
    again = run_campaign(
        spec, out, scheduler=cluster["address"], runner="campaign_runners:make_behaving", log=lambda s: None
    )
    assert again["ran"] == 0 and again["already"] == 40


def test_embedded_local_cluster_runs_and_prints_the_dashboard(tmp_path, heading_ssp, monkeypatch):
    body = ISHIGAMI.replace("samples = 20", "samples = 4")
    spec = _spec(tmp_path, heading_ssp, body)
    lines = []
    for key, value in _env().items():  # the local cluster's workers import the test runners too
        monkeypatch.setenv(key, value)
    monkeypatch.setenv("AUVCOSIM_TEST_DELAY", "0")
    summary = run_campaign(spec, tmp_path / "out", workers=2, runner="campaign_runners:make_behaving", log=lines.append)
    assert summary["ran"] == 8 and summary["ok"] == 8, read_results(tmp_path / "out")["message"].tolist()
    assert any(line.startswith("Dask dashboard: http://") for line in lines), lines
    _check_complete_and_exact(tmp_path / "out", 4, ["a", "b"])
