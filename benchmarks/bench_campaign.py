#!/usr/bin/env python3
"""Benchmark: the campaign engine (Dask, run hosts, results store). Prints figures, asserts nothing.

    python benchmarks/bench_campaign.py [--skip engine|real|memory|native|client ...] [--run-seconds 20]
                                        [--runs 16] [--memory-runs 1000] [--client-runs 1000 10000 100000]

Sections
--------
engine   the engine's own cost per run, with a run function that does nothing (no FMU): run host
         round trip, run host start, store append, and whole campaigns through the embedded
         cluster with 1 and 2 workers (scheduling + round trip + storing per run).
real     the heading system (needs the master API v2): runs of ``--run-seconds`` simulated seconds
         with 1 and 2 workers (runs per second and their ratio, target >= 1.8 on an idle 2-core
         machine), and the per-run overhead against the same run made directly with one
         ``Simulator`` in this process (target <= 5 % of a 20 s run).
memory   RSS of a worker and its run host every 100 runs over ``--memory-runs`` short runs (needs
         the master API v2; flat means no leak per run).
native   the same campaign (``--native-runs`` runs of ``--native-seconds`` simulated seconds, Metrics on, one
         worker) on the pythonfmu and on the native heading system, interleaved: runs per core-second
         (one worker is one core), the per-run overhead against the same run made directly with one
         ``Simulator`` (targets: native >= 15x the pythonfmu throughput, overhead <= 10 % of a run),
         and the final psi of one sample in both, to show they are the same case.
client   RSS of the client (the process that calls ``run_campaign``) for campaigns of 10^3, 10^4 and
         10^5 planned runs of a run function that does nothing, each in a fresh process: before the
         call, after the first 200 stored rows, after 900, 2400 and 6000 (then the campaign is
         interrupted). Flat across the sizes means tasks are made lazily; flat from 2400 to 6000 rows
         (past the first Parquet parts and the embedded scheduler's bounded logs) means nothing grows
         per finished run.

The machine is shared: compare ratios within one invocation; the 1- and 2-worker campaigns are
run in alternation (``--rounds``).
"""

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(Path(__file__).resolve().parent))


# --------------------------------------------------------------------------- run functions


def make_noop(init):
    """A run function that returns at once: what remains is the engine's cost."""

    def runner(task, progress=None):
        return {"metrics": {}, "status": "ok", "message": ""}

    return runner


def spec_text(ssp, method="lhs", samples=8, stop=20.0, variants=("C-asmc-do-aw-robust-bl",), final="controller.b_hat"):
    body = f"""
name = "bench"
[system]
path = "{ssp}"
[run]
stop_time = {stop}
step = 0.001
[design]
method = "{method}"
samples = {samples}
seed = 1
[parameters."plant.c3"]
distribution = "uniform"
relative = true
low = 0.5
high = 1.5
[metrics]
error = ["plant.psi", "controller.psi_d"]
settle_time = 0.0
actuator = "actuator.delta_r"
actuator_limit = 0.20943951023931956
final = ["{final}"]
"""
    for i, v in enumerate(variants):
        body += f'[variants.v{i}]\nparameter_set = "{v}"\n'
    return body


def build_ssp(tmp):
    from auvcosim.build import build_all, build_systems

    build_all(tmp / "fmus", log=lambda *a: None)
    return build_systems(tmp / "fmus", tmp / "ssp", log=lambda *a: None, ssd_folder=None)["heading"]


def build_native_ssp(tmp):
    """The native heading system beside the pythonfmu one of :func:`build_ssp` (built from its FMUs)."""
    from auvcosim.native.build import build_native

    build_native(tmp, log=lambda *a: None, versions=(2,))
    return tmp / "native" / "ssp" / "heading.ssp"


def campaign(tmp, ssp, name, workers, runner, samples, stop=20.0, rounds_tag="", final="controller.b_hat"):
    from auvcosim.campaign import read_results, run_campaign

    spec = tmp / f"{name}.toml"
    spec.write_text(spec_text(ssp, samples=samples, stop=stop, final=final))
    out = tmp / f"{name}{rounds_tag}-out"
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    summary = run_campaign(spec, out, workers=workers, runner=runner, progress=False, log=lambda s: None)
    wall = time.perf_counter() - t0
    return wall, summary, read_results(out)


# --------------------------------------------------------------------------- sections


def bench_engine(tmp, ssp, rounds):
    from auvcosim.campaign.runhost import RunHost
    from auvcosim.campaign.store import ResultStore

    print("engine (a run function that does nothing)")
    host = RunHost("bench_campaign:make_noop", {})
    t0 = time.perf_counter()
    host.run({"stop_time": 1.0}, 60)
    print(f"  run host start + first task      {1000 * (time.perf_counter() - t0):8.1f} ms")
    n = 2000
    t0 = time.perf_counter()
    for _ in range(n):
        host.run({"stop_time": 1.0, "parameters": {"plant.c3": 1.0}}, 60)
    print(f"  run host round trip              {1e6 * (time.perf_counter() - t0) / n:8.1f} us per run")
    host.close()
    manifest = {
        "spec": {"name": "b"},
        "spec_sha256": "0" * 64,
        "system_sha256": "0" * 64,
        "parameters": {f"p{i}": "float64" for i in range(10)},
        "metrics": [f"m{i}" for i in range(12)],
        "variants": ["a"],
        "n_samples": n,
    }
    row = {"variant": "a", "status": "ok", "message": "", "worker": "w", "wall_s": 1.0, "attempts": 1}
    row.update({f"p{i}": 0.5 for i in range(10)})
    row.update({f"m{i}": 1.5 for i in range(12)})
    with ResultStore(tmp / "store-bench", manifest) as store:
        t0 = time.perf_counter()
        for s in range(n):
            store.append(dict(row, sample=s))
        dt = time.perf_counter() - t0
    print(f"  store append (journal + parts)   {1e6 * dt / n:8.1f} us per row")
    walls = {(w, n): [] for w in (1, 2) for n in (100, 400)}
    for r in range(rounds):
        for w in (1, 2):
            for n in (100, 400):
                wall, _, _ = campaign(tmp, ssp, "noop", w, "bench_campaign:make_noop", n, rounds_tag=f"{w}-{n}-{r}")
                walls[(w, n)].append(wall)
    for w in (1, 2):
        t100, t400 = min(walls[(w, 100)]), min(walls[(w, 400)])
        print(f"  no-op campaigns, {w} worker(s): 100 runs {t100:6.2f} s, 400 runs {t400:6.2f} s (wall, cluster "
              f"start and stop included): {1000 * (t400 - t100) / 300:.2f} ms per added run")  # fmt: skip


def bench_real(tmp, ssp, runs, run_seconds, rounds):
    import auvcosim.master as master

    print(f"real runs (heading system, {run_seconds:g} s simulated each)")
    if not hasattr(master, "Simulator"):
        print("  skipped: needs the master API v2 (auvcosim.master.Simulator, Metrics)")
        return
    from auvcosim.campaign import load_spec

    spec_path = tmp / "direct.toml"
    spec_path.write_text(spec_text(ssp, samples=2, stop=run_seconds))
    spec = load_spec(spec_path)
    small, large = max(2, runs // 4), runs
    direct, in_worker = [], []
    walls = {(w, n): [] for w in (1, 2) for n in (small, large)}
    with master.Simulator(ssp) as sim:

        def one_direct(i):
            m = master.Metrics(**spec.metrics.observer_kwargs())
            t0 = time.perf_counter()
            sim.run(parameter_set="C-asmc-do-aw-robust-bl", parameters={"plant.c3": 104.3 * (0.9 + 0.01 * i)},
                    stop_time=run_seconds, step_size=0.001, record=[], observers=[m])  # fmt: skip
            direct.append(time.perf_counter() - t0)

        one_direct(0)  # the first run of a Simulator instantiates the FMUs
        direct.clear()
        for r in range(rounds):  # interleaved: direct runs, then campaigns of two sizes on 1 and 2 workers
            for w in (1, 2):
                one_direct(len(direct))
                for n in (small, large):
                    wall, summary, df = campaign(tmp, ssp, "real", w, "auvcosim.campaign.worker:make_runner", n,
                                                 stop=run_seconds, rounds_tag=f"{w}-{n}-{r}")  # fmt: skip
                    walls[(w, n)].append(wall)
                    in_worker += df["wall_s"].iloc[w:].tolist()  # the first run per worker also loads the system
    bare = statistics.median(direct)
    print(f"  direct Simulator.run in this process   {bare:8.3f} s per run (median of {len(direct)}, interleaved)")
    rate = {}
    for w in (1, 2):
        ts, tl = min(walls[(w, small)]), min(walls[(w, large)])
        rate[w] = (large - small) / (tl - ts)
        print(f"  {w} worker(s): {small} runs {ts:6.1f} s, {large} runs {tl:6.1f} s (wall, cluster start included): "
              f"{rate[w]:.3f} runs/s added")  # fmt: skip
    print(f"  throughput ratio 2 / 1 workers: {rate[2] / rate[1]:.2f} (target >= 1.8 on an idle 2-core machine)")
    per_run = 1.0 / rate[1]
    print(f"  wall per added run on 1 worker {per_run:.3f} s: overhead {per_run - bare:+.3f} s = "
          f"{100 * (per_run - bare) / bare:+.1f} % of a direct run (target <= 5 %)")  # fmt: skip
    med = statistics.median(in_worker)
    print(f"  one run inside a worker (row wall_s, median of {len(in_worker)}): {med:.3f} s = "
          f"{100 * (med - bare) / bare:+.1f} % against the direct run")  # fmt: skip


def bench_native(tmp, ssps, runs, run_seconds, rounds):
    import auvcosim.master as master
    from auvcosim.campaign import load_spec

    print(f"native against pythonfmu FMUs ({runs} runs of {run_seconds:g} s simulated, Metrics on, 1 worker)")
    small = max(2, runs // 4)
    direct = {k: [] for k in ssps}
    walls = {(k, n): [] for k in ssps for n in (small, runs)}
    psi = {}
    for kind, ssp in ssps.items():  # warm-up: the kernel's build, the first cluster, the file caches
        campaign(tmp, ssp, f"warm-{kind}", 1, "auvcosim.campaign.worker:make_runner", 2, stop=1.0)
    for r in range(rounds):
        for kind, ssp in ssps.items():  # interleaved kinds
            spec_path = tmp / f"direct-{kind}.toml"
            spec_path.write_text(spec_text(ssp, samples=2, stop=run_seconds))
            spec = load_spec(spec_path)
            with master.Simulator(ssp) as sim:
                for i in range(2):  # the first run of a Simulator instantiates the FMUs
                    m = master.Metrics(**spec.metrics.observer_kwargs())
                    c0 = time.process_time()
                    sim.run(parameter_set="C-asmc-do-aw-robust-bl", stop_time=run_seconds, step_size=0.001, record=[],
                            observers=[m])  # fmt: skip
                    if i:
                        direct[kind].append(time.process_time() - c0)
            for n in (small, runs):
                wall, _, df = campaign(tmp, ssp, f"native-{kind}", 1, "auvcosim.campaign.worker:make_runner", n,
                                       stop=run_seconds, rounds_tag=f"{n}-{r}", final="plant.psi")  # fmt: skip
                walls[(kind, n)].append(wall)
                psi[kind] = float(df.sort_values("sample")["final.plant.psi"].iloc[0])
    rate = {}
    for kind in ssps:
        ts, tl = min(walls[(kind, small)]), min(walls[(kind, runs)])
        rate[kind] = (runs - small) / (tl - ts)
        bare = min(direct[kind])
        per_run = 1.0 / rate[kind]
        print(f"  {kind:9s}: direct run {bare:7.4f} s CPU; campaign {rate[kind]:8.2f} runs per core-second "
              f"({small} runs {ts:5.1f} s, {runs} runs {tl:5.1f} s wall); overhead per run {per_run - bare:+.4f} s = "
              f"{100 * (per_run - bare) / bare:+.1f} % of the run; final psi of sample 0 {psi[kind]!r}")  # fmt: skip
    if "native" in rate and "pythonfmu" in rate:
        print(f"  throughput native / pythonfmu: {rate['native'] / rate['pythonfmu']:.1f}x (target >= 15x)")


def bench_memory(tmp, ssp, n_runs):
    import auvcosim.master as master

    print(f"memory ({n_runs} runs of 0.2 s simulated on one worker)")
    if not hasattr(master, "Simulator"):
        print("  skipped: needs the master API v2 (auvcosim.master.Simulator, Metrics)")
        return
    import threading

    import psutil
    import pyarrow.parquet as pq
    from distributed import Client

    from auvcosim.campaign import run_campaign

    spec = tmp / "mem.toml"
    spec.write_text(spec_text(ssp, method="montecarlo", samples=n_runs, stop=0.2))
    samples = []
    done = threading.Event()

    def watch(address):
        c = Client(address)
        pid = next(iter(c.run(os.getpid).values()))
        proc = psutil.Process(pid)
        start = time.monotonic()
        while not done.is_set():
            kids = proc.children()
            rss = [proc.memory_info().rss] + [k.memory_info().rss for k in kids]
            res = tmp / "mem-out" / "results"
            stored = sum(f.read_text().count("\n") for f in res.glob("_journal-*"))
            stored += sum(pq.read_metadata(p).num_rows for p in res.glob("part-*.parquet"))
            samples.append((time.monotonic() - start, stored, rss))
            time.sleep(2.0)
        c.close()

    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        t = threading.Thread(target=watch, args=(cluster.scheduler_address,), daemon=True)
        t.start()
        run_campaign(spec, tmp / "mem-out", scheduler=cluster.scheduler_address, progress=False, log=lambda s: None)
        done.set()
        t.join(timeout=10)
    for when, stored, rss in samples[:: max(1, len(samples) // 12)]:
        print(f"  t = {when:6.0f} s, {stored:5d} rows stored: worker {rss[0] / 2**20:7.1f} MiB, "
              f"run host {(rss[1] if len(rss) > 1 else 0) / 2**20:7.1f} MiB")  # fmt: skip


CLIENT = """
import _thread, glob, os, sys, threading, time
sys.path[:0] = [{src!r}, {here!r}]
from auvcosim.campaign import run_campaign

def rss():
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS")) / 1024

marks = {{"before": rss()}}

def watch():
    while True:
        rows = sum(open(j).read().count("\\n") for j in glob.glob({out!r} + "/results/_journal-*.jsonl"))
        rows += 500 * len(glob.glob({out!r} + "/results/part-*.parquet"))
        if rows >= 200 and "200" not in marks:
            marks["200"] = rss()
        if rows >= 900 and "900" not in marks:
            marks["900"] = rss()
        if rows >= 2400 and "2400" not in marks:
            marks["2400"] = rss()
        if rows >= 6000:
            marks["6000"] = rss()
            _thread.interrupt_main()
            return
        time.sleep(0.05)

threading.Thread(target=watch, daemon=True).start()
try:
    run_campaign({spec!r}, {out!r}, workers=1, runner="bench_campaign:make_noop", progress=False, log=lambda s: None)
except KeyboardInterrupt:
    pass
print(marks["before"], *(marks.get(k, float("nan")) for k in ("200", "900", "2400", "6000")))
sys.stdout.flush()
os._exit(0)
"""


def bench_client(tmp, ssp, sizes):
    import subprocess

    print("client (RSS of the process calling run_campaign; a run function that does nothing, 1 worker)")
    for n in sizes:
        spec = tmp / f"client-{n}.toml"
        spec.write_text(spec_text(ssp, samples=n, stop=1.0))
        out = tmp / f"client-{n}-out"
        code = CLIENT.format(src=str(ROOT / "src"), here=str(Path(__file__).resolve().parent), spec=str(spec),
                             out=str(out))  # fmt: skip
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=3600)
        try:
            before, early, late, later, last = (float(x) for x in res.stdout.split()[-5:])
        except ValueError:
            print(f"  {n:>7} planned runs: failed ({res.stderr.strip().splitlines()[-1:]})")
            continue
        tail = "".join(f", {x:6.1f} MiB after {k}" for k, x in (("2400", later), ("6000", last)) if x == x)
        if last == last:
            tail += f" ({1024 * (last - later) / 3600:+.2f} KiB per finished run from 2400 to 6000)"
        print(f"  {n:>7} planned runs: RSS {before:6.1f} MiB before, {early:6.1f} MiB after 200 rows, "
              f"{late:6.1f} MiB after 900{tail}")  # fmt: skip
        shutil.rmtree(out, ignore_errors=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip", nargs="*", default=[], choices=("engine", "real", "memory", "native", "client"))
    parser.add_argument("--native-runs", type=int, default=16)
    parser.add_argument("--native-seconds", type=float, default=200.0)
    parser.add_argument("--run-seconds", type=float, default=20.0)
    parser.add_argument("--runs", type=int, default=16)
    parser.add_argument("--memory-runs", type=int, default=1000)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--client-runs", type=int, nargs="+", default=[1000, 10000, 100000])
    args = parser.parse_args()
    os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), str(Path(__file__).resolve().parent)])
    tmp = Path(tempfile.mkdtemp(prefix="bench-campaign-"))
    try:
        ssp = build_ssp(tmp)
        if "engine" not in args.skip:
            bench_engine(tmp, ssp, args.rounds)
        if "real" not in args.skip:
            bench_real(tmp, ssp, args.runs, args.run_seconds, args.rounds)
        if "memory" not in args.skip:
            bench_memory(tmp, ssp, args.memory_runs)
        if "native" not in args.skip:
            ssps = {"pythonfmu": ssp, "native": build_native_ssp(tmp)}
            bench_native(tmp, ssps, args.native_runs, args.native_seconds, args.rounds)
        if "client" not in args.skip:
            bench_client(tmp, ssp, args.client_runs)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    sys.stdout.flush()
    os._exit(0)  # pythonfmu's exit handler (see auvcosim.cli.entry)


if __name__ == "__main__":
    main()
