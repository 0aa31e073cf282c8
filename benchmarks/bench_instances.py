#!/usr/bin/env python3
"""Benchmark: memory over many instantiate/free and instantiate/reset cycles of one FMU.

    python benchmarks/bench_instances.py [--cycles 10000] [--fmu AuvHeadingPlant] [--build DIR]

Builds the FMU (or takes ``DIR/fmus/<fmu>.fmu``) and derives four variants of it:

* ``before``: as the build made it until the checking layer: pythonfmu's library is the FMU's
  binary and the FMU script is pythonfmu's slave module;
* ``stub``: pythonfmu's library, with the build's stub slave module (``auvcosim.build.slave_module``);
* ``shim, no reuse``: the FMU as built now, with AUVCOSIM_SHIM_POOL=0;
* ``shim``: the FMU as built now (the checking layer keeps freed pythonfmu instances for reuse).

Each runs in a fresh process for each kind of cycle:

* ``fmpy free``: fmpy's FMU2Slave per cycle (instantiate, setupExperiment, initialization, one
  fmi2DoStep, terminate, freeInstance; fmpy unloads the library after each, as simulate_fmu does);
* ``ctypes free``: the same calls through raw ctypes with the library loaded once (as libcosim
  or a C host keep it);
* ``ctypes reset``: one instance, per cycle fmi2Reset and the same calls;
* ``fmpy folder``: as ``fmpy free`` but every cycle from its own copy of the unzipped FMU (a host
  that extracts the FMU anew for each run, like our master's simulate), ``--cycles`` / 10 cycles.

Prints RSS (VmRSS) at checkpoints, the growth per cycle over the second half, sys.path's length
and the CPU time per cycle. Prints figures only; asserts nothing (a shared machine: compare the
rows of one run).
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

CHILD = r"""
import ctypes, gc, json, os, shutil, sys, time
from ctypes import byref, c_char_p, c_double, c_int, c_void_p
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
unzip, kind, cycles = sys.argv[1], sys.argv[2], int(sys.argv[3])
md = read_model_description(unzip)
ident = md.coSimulation.modelIdentifier
def rss():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
def fmpy_cycle(folder):
    s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=ident, instanceName="bench")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, 1e-3)
    s.terminate()
    s.freeInstance()
if kind.startswith("ctypes"):  # only then: a handle held here would keep the library loaded for fmpy too
    lib = ctypes.CDLL(os.path.join(unzip, "binaries", "linux64", ident + ".so"))
    lib.fmi2Instantiate.restype = c_void_p
    lib.fmi2Instantiate.argtypes = [c_char_p, c_int, c_char_p, c_char_p, c_void_p, c_int, c_int]
    for f in ("FreeInstance", "EnterInitializationMode", "ExitInitializationMode", "Terminate", "Reset"):
        getattr(lib, "fmi2" + f).argtypes = [c_void_p]
    lib.fmi2SetupExperiment.argtypes = [c_void_p, c_int, c_double, c_double, c_int, c_double]
    lib.fmi2DoStep.argtypes = [c_void_p, c_double, c_double, c_int]
cb = fmi2CallbackFunctions()
cb.logger = fmi2CallbackLoggerTYPE(lambda *a: None)
uri = ("file://" + os.path.join(unzip, "resources")).encode()
def run(c):
    assert lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == 0
    assert lib.fmi2EnterInitializationMode(c) == 0
    assert lib.fmi2ExitInitializationMode(c) == 0
    assert lib.fmi2DoStep(c, 0.0, 1e-3, 1) == 0
def new():
    c = lib.fmi2Instantiate(b"bench", 1, md.guid.encode(), uri, byref(cb), 0, 0)
    assert c
    return c
keep = new() if kind == "ctypes reset" else None
points = sorted({0, cycles // 10, cycles // 4, cycles // 2, 3 * cycles // 4, cycles - 1})
rows = []
t0 = time.process_time()
for i in range(cycles):
    if kind == "fmpy free":
        fmpy_cycle(unzip)
    elif kind == "fmpy folder":
        folder = unzip + f".copy{i}"
        shutil.copytree(unzip, folder)
        fmpy_cycle(folder)
        shutil.rmtree(folder)
    elif kind == "ctypes free":
        c = new()
        run(c)
        lib.fmi2Terminate(c)
        lib.fmi2FreeInstance(c)
    else:
        assert lib.fmi2Reset(keep) == 0
        run(keep)
    if i in points:
        gc.collect()
        rows.append((i + 1, rss(), len(sys.path)))
cpu = time.process_time() - t0
print(json.dumps({"rows": rows, "cpu": cpu}))
sys.stdout.flush()
os._exit(0)  # the variants without the checking layer have pythonfmu's faulty exit handler
"""

KINDS = ("fmpy free", "ctypes free", "ctypes reset", "fmpy folder")


def variants(fmu, tmp):
    """{label: (unzip dir, extra environment)} of one built FMU (see the module docstring)."""
    from fmpy import extract

    ident = fmu.stem
    out = {}
    for label in ("before", "stub", "shim"):
        unzip = Path(extract(str(fmu), unzipdir=str(tmp / label)))
        if label != "shim":
            lib = unzip / "binaries" / "linux64"
            shutil.copyfile(lib / f"{ident}_pythonfmu.so", lib / f"{ident}.so")  # no checking layer
        if label == "before":  # the FMU script itself as the slave module, as before the stub
            res = unzip / "resources"
            module = (res / "slavemodule.txt").read_text().strip()
            (package,) = [p for p in res.iterdir() if p.name.startswith("auvcosim_")]
            shutil.copyfile(package / f"{ident}.py", res / f"{module}.py")
        out[label] = (unzip, {})
    out["shim, no reuse"] = (out["shim"][0], {"AUVCOSIM_SHIM_POOL": "0"})
    return {k: out[k] for k in ("before", "stub", "shim, no reuse", "shim")}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=10000, help="cycles per run (default 10000)")
    ap.add_argument("--fmu", default="AuvHeadingPlant", help="model identifier (default AuvHeadingPlant)")
    ap.add_argument("--build", type=Path, help="a build folder with fmus/ (default: build into a temp folder)")
    ap.add_argument("--kinds", nargs="+", default=list(KINDS), choices=KINDS, metavar="KIND", help="cycle kinds")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_instances_") as tmp:
        tmp = Path(tmp)
        if args.build:
            fmu = args.build / "fmus" / f"{args.fmu}.fmu"
        else:
            from auvcosim.build import build_fmu

            fmu = build_fmu(args.fmu, tmp / "fmus", validate=False, platforms=("linux64",)).path
        print(f"{args.fmu}: {args.cycles} cycles per run, CPython {sys.version.split()[0]}", flush=True)
        for kind in args.kinds:
            cycles = max(args.cycles // 10, 4) if kind == "fmpy folder" else args.cycles
            print(f"\n{kind} ({cycles} cycles)")
            for label, (unzip, env) in variants(fmu, tmp / kind.replace(" ", "_")).items():
                t = time.perf_counter()
                proc = subprocess.run(
                    [sys.executable, "-c", CHILD, str(unzip), kind, str(cycles)],
                    capture_output=True,
                    text=True,
                    env={**os.environ, **env},
                )
                if proc.returncode != 0:
                    print(f"  {label:<15s} failed (exit {proc.returncode}): {proc.stderr.strip()[-300:]}")
                    continue
                res = json.loads(proc.stdout.strip().splitlines()[-1])
                rows = res["rows"]
                half = [r for r in rows if r[0] >= cycles // 2]
                slope = (half[-1][1] - half[0][1]) / max(half[-1][0] - half[0][0], 1)
                points = "  ".join(f"{n}: {kib / 1024:.1f}" for n, kib, _ in rows)
                print(
                    f"  {label:<15s} RSS MiB after cycle {points}\n"
                    f"  {'':<15s} {slope:+.2f} KiB/cycle over the second half, sys.path {rows[0][2]} -> "
                    f"{rows[-1][2]} entries, {1e3 * res['cpu'] / cycles:.3f} ms CPU/cycle "
                    f"({time.perf_counter() - t:.0f} s)",
                    flush=True,
                )


if __name__ == "__main__":
    main()
