"""Campaigns of the real heading system through the master.

These need the master's run-many API (``Simulator`` with instance reuse, the streaming ``Metrics``
observer); until it is on this branch they are skipped with that reason.
"""

import csv
import math
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import auvcosim.master as master
from auvcosim.build import ROOT
from auvcosim.campaign import load_spec, read_results, run_campaign, sample_table

pytestmark = pytest.mark.skipif(
    not (hasattr(master, "Simulator") and hasattr(master, "Metrics")),
    reason="needs the master API v2 (auvcosim.master.Simulator and Metrics)",
)

STOP = 2.0  # s of simulated time per run: a few hundred ms of CPU
LIMIT = 0.20943951023931956  # rad, the 12 deg stop of (35)

SPEC = """
name = "e2e"
[system]
path = "{ssp}"
[run]
stop_time = {stop}
step = 0.001
[design]
method = "lhs"
samples = {samples}
seed = 3
[parameters."plant.c3"]
distribution = "uniform"
relative = true
low = 0.5
high = 1.5
[parameters."actuator.b_l"]
distribution = "uniform"
low = 0.008726646259971648
high = 0.05235987755982988
[variants.pid]
parameter_set = "C-pid"
[variants.robust]
parameter_set = "C-asmc-do-aw-robust-bl"
[metrics]
error = ["plant.psi", "controller.psi_d"]
settle_time = 1.0
actuator = "actuator.delta_r"
actuator_limit = {limit}
final = ["controller.b_hat"]
grid = 0.01
"""


def metrics_from_csv(path, settle_time, limit, tol=1e-9):
    """The metrics of the master API contract, computed from a full-rate results CSV."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    names = rows[0]
    data = np.array([[float(x) for x in r] for r in rows[1:]])
    col = {n: data[:, i] for i, n in enumerate(names)}
    t, e = col["time"], col["plant.psi"] - col["controller.psi_d"]
    x = col["actuator.delta_r"]
    dur = t[-1] - t[0]
    h = np.diff(t)
    return {
        "IAE": float(np.sum(h * (np.abs(e[1:]) + np.abs(e[:-1])) / 2)),
        "ISE": float(np.sum(h * (e[1:] ** 2 + e[:-1] ** 2) / 2)),
        "ITAE": float(np.sum(h * (t[1:] * np.abs(e[1:]) + t[:-1] * np.abs(e[:-1])) / 2)),
        "max_abs_e_after": float(np.abs(e[t >= settle_time]).max()),
        "sat_fraction": float(np.sum(h * (np.abs(x[:-1]) >= limit - tol)) / dur),
        "tv_per_s": float(np.abs(np.diff(x)).sum() / dur),
        "final.controller.b_hat": float(col["controller.b_hat"][-1]),
        "completed_time": float(t[-1]),
    }


def cli(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run(
        [sys.executable, "-m", "auvcosim.cli", *map(str, args)], capture_output=True, text=True, env=env, timeout=600
    )


def test_a_campaign_row_equals_a_direct_auvcosim_run(write_spec, tmp_path, heading_ssp, monkeypatch):
    text = SPEC.format(ssp=heading_ssp, stop=STOP, samples=2, limit=LIMIT)
    # no uncertain parameter: one sample, the variants' own values, which `auvcosim run` can reproduce
    text = text[: text.index('[parameters."plant.c3"]')] + text[text.index("[variants.pid]") :]
    text = text.replace('method = "lhs"\nsamples = 2\nseed = 3', 'method = "grid"')
    spec = write_spec(text)
    out = cli("campaign", "run", spec, "--out", tmp_path / "c", "--workers", "1")
    assert out.returncode == 0, out.stderr
    df = read_results(tmp_path / "c").set_index("variant")
    for variant, pset in (("pid", "C-pid"), ("robust", "C-asmc-do-aw-robust-bl")):
        csv_path = tmp_path / f"{variant}.csv"
        run = cli("run", heading_ssp, "--parameter-set", pset, "--stop-time", STOP, "--output", csv_path,
                  "--record", "plant.psi", "controller.psi_d", "actuator.delta_r", "controller.b_hat")  # fmt: skip
        assert run.returncode == 0, run.stderr
        want = metrics_from_csv(csv_path, 1.0, LIMIT)
        row = df.loc[variant]
        assert row["status"] == "ok", row["message"]
        for key, value in want.items():
            assert row[key] == pytest.approx(value, rel=1e-9, abs=1e-12), (variant, key)


def test_real_cluster_with_a_worker_killed_equals_serial_runs(cluster, write_spec, tmp_path, heading_ssp):
    spec_path = write_spec(SPEC.format(ssp=heading_ssp, stop=STOP, samples=6, limit=LIMIT))
    out = tmp_path / "c"
    done = {}

    def go():
        try:
            done["s"] = run_campaign(spec_path, out, scheduler=cluster["address"], log=print)
        except BaseException as exc:  # shown by the assertion below
            done["error"] = repr(exc)

    t = threading.Thread(target=go)
    t.start()
    deadline = time.monotonic() + 300
    while not list((out / "results").glob("_journal-*")) and time.monotonic() < deadline:
        time.sleep(0.05)
    os.kill(sorted(cluster["client"].run(os.getpid).values())[0], signal.SIGKILL)
    t.join(timeout=600)
    assert not t.is_alive() and "error" not in done, done
    df = read_results(out)
    assert sorted(zip(df["sample"], df["variant"])) == sorted((s, v) for s in range(6) for v in ("pid", "robust"))
    # serial: one Simulator in this process, same parameters, same metrics bit for bit
    spec = load_spec(spec_path)
    table = sample_table(spec)
    with master.Simulator(heading_ssp) as sim:
        for _, r in df.iterrows():
            m = master.Metrics(**spec.metrics.observer_kwargs())
            pset = spec.variant(r["variant"]).parameter_set
            params = {"plant.c3": r["plant.c3"], "actuator.b_l": r["actuator.b_l"]}
            assert params["actuator.b_l"] == table.row(int(r["sample"]))["actuator.b_l"]
            sim.run(parameter_set=pset, parameters=params, stop_time=STOP, step_size=0.001, record=[], observers=[m])
            for key in spec.metrics.columns():
                got, want = r[key], m.values.get(key)
                want = math.nan if want is None else want  # failure_time of a run that did not fail
                assert (got == want) or (math.isnan(got) and math.isnan(want)), (r["sample"], r["variant"], key)


def test_cli_campaign_run_and_report_of_a_small_campaign(write_spec, tmp_path, heading_ssp):
    spec = write_spec(SPEC.format(ssp=heading_ssp, stop=STOP, samples=3, limit=LIMIT))
    out = cli("campaign", "run", spec, "--out", tmp_path / "c", "--workers", "2")
    assert out.returncode == 0, out.stderr
    assert "Dask dashboard:" in out.stdout and "6 runs" in out.stdout
    rep = cli("campaign", "report", tmp_path / "c")
    assert rep.returncode == 0, rep.stderr
    md = (tmp_path / "c" / "report" / "report.md").read_text()
    assert "## Failures" in md and "IAE [deg*s]" in md
    again = cli("campaign", "run", spec, "--out", tmp_path / "c", "--workers", "2")
    assert again.returncode == 0 and "all 6 runs are already there" in again.stdout
