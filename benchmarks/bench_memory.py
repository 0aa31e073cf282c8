#!/usr/bin/env python3
"""Benchmark: memory over a long run stays flat (target: the resident size does not grow with the run).

    python benchmarks/bench_memory.py [--steps 10000000] [--skip cli api]

1. ``auvcosim run heading.ssp --stop-time T --output run.csv`` with the default recording (every
   input and output of every component, 42 columns, every 1 ms step), as a user types it: the
   rows stream to the CSV and none is kept in memory. The child process's RSS (``VmRSS``) is
   sampled twice a second; the CSV goes to a temporary folder that is removed afterwards
   (10^7 rows of 42 columns are about 8 GB: make sure the disk has room, or pass fewer steps).
2. The Python API: ``Simulator.run(..., keep=False, observers=[Metrics(...)])`` with the default
   recording, in this process; RSS sampled at every progress call (100 per run).

Prints RSS figures only (KiB); asserts nothing. Flat means: the RSS at the end is that at 10 %
of the run, give or take the allocator's noise (a few MiB), whatever the number of steps.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

H = 1e-3  # [s] the heading system's step (docs/paper-notes.md §5)


def rss_kib(pid: int | str = "self") -> int | None:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def summary(label: str, samples: list[tuple[float, int]], extra: str = "") -> None:
    """Print RSS at 0, 10, ..., 100 % of the samples, the peak and the growth from 10 % to the end."""
    if not samples:
        print(f"{label}: no samples")
        return
    rss = [s for _, s in samples]
    at = [rss[min(len(rss) - 1, round(i * (len(rss) - 1) / 10))] for i in range(11)]
    print(f"{label}{extra}")
    print("  RSS [KiB] at 0%, 10%, ..., 100% of the run: " + " ".join(str(x) for x in at))
    print(f"  peak {max(rss)} KiB, growth from 10% to the end {at[-1] - at[1]:+d} KiB ({len(rss)} samples)")


def run_cli(ssp: Path, steps: int, out_dir: Path) -> None:
    csv = out_dir / "run.csv"
    cmd = [sys.executable, "-m", "auvcosim.cli", "run", str(ssp), "--stop-time", repr(steps * H), "--output", str(csv)]
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    start = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)
    samples = []
    while proc.poll() is None:
        r = rss_kib(proc.pid)
        if r is not None:
            samples.append((time.monotonic() - start, r))
        time.sleep(0.5)
    out, err = proc.communicate()
    elapsed = time.monotonic() - start
    size = csv.stat().st_size if csv.exists() else 0
    print(" ".join(cmd[2:4]) + f" ... (exit status {proc.returncode})")
    if proc.returncode:
        print("  " + err.strip().replace("\n", "\n  "))
    summary(
        f"CLI run, {steps} steps, default recording, --output",
        samples,
        f": {elapsed:.0f} s, CSV {size / 1e9:.2f} GB",
    )


def run_api(ssp: Path, steps: int) -> None:
    from auvcosim.master import Metrics, Simulator

    samples = []
    start = time.monotonic()
    metrics = Metrics(("plant.psi", "controller.psi_d"), actuator="actuator.delta_r")
    with Simulator(ssp) as sim:
        before = rss_kib()
        sim.run(
            stop_time=steps * H,
            keep=False,
            observers=[metrics],
            progress=lambda f: samples.append((time.monotonic() - start, rss_kib())),
        )
    summary(
        f"Python API, {steps} steps, default recording, keep=False, Metrics observer",
        samples,
        f": {time.monotonic() - start:.0f} s, RSS before the run {before} KiB, IAE {metrics.values['IAE']:.6g}",
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=10_000_000, help="macro steps of 1 ms (default 10^7)")
    ap.add_argument("--skip", nargs="*", default=[], choices=["cli", "api"])
    args = ap.parse_args()
    from auvcosim.build import build_all, build_systems

    tmp = Path(tempfile.mkdtemp(prefix="auvcosim_bench_memory_"))
    try:
        build_all(tmp / "fmus", log=lambda *a: None)
        ssp = build_systems(tmp / "fmus", tmp / "ssp", log=lambda *a: None, ssd_folder=None)["heading"]
        print(f"heading system, {args.steps} macro steps of 1 ms, Python {sys.version.split()[0]}")
        if "cli" not in args.skip:
            run_cli(ssp, args.steps, tmp)
        if "api" not in args.skip:
            run_api(ssp, args.steps)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    os._exit(0)  # skip pythonfmu's faulty exit handler (see auvcosim.cli.entry)
