#!/usr/bin/env python3
"""Benchmark of the master's compiled kernel on the heading system (printed, never asserted).

    python benchmarks/bench_kernel.py [--build DIR] [--stop-time 200] [--rounds 5]

``--build DIR``: a folder written by ``python build_fmus.py --out DIR`` (default ``build``), with
``ssp/heading.ssp`` (pythonfmu FMUs) and ``native/ssp/heading.ssp`` (native FMUs). The case: variant
``C-asmc-do-aw-robust-bl``, Gauss-Seidel, h = 1 ms, ``--stop-time`` s (200 000 macro steps).

1. Stepping, native FMUs: our master (the compiled kernel, ``record=["plant.psi"]``), our master
   with the Python loop forced (``kernel=False``), and a C host loop making the same FMI calls in
   the same order (per macro step: plant fmi2GetReal of psi, w, beta; controller fmi2SetReal of
   angle, rate, regressor and fmi2GetReal of u; actuator fmi2SetReal of delta_r_cmd and fmi2GetReal
   of delta_r, du_r; plant fmi2SetReal of delta_r; controller fmi2SetReal of delta, du; psi stored;
   fmi2DoStep of plant, controller, actuator), a C function called once through ctypes on the same
   FMU binaries, instantiated and initialized as our master does (parameters of the variant, the
   propagation of initialization). Process CPU of the steps (``meta["timing"]["steps_cpu_s"]``
   for ours, the C call for the host loop) and of the whole run.
2. A 200 s run with the campaigns' Metrics observer (campaigns/heading-robustness.toml), nothing
   recorded, as a campaign runs it: native FMUs in the kernel against the pythonfmu FMUs (the Python
   loop, today's path). Process CPU of ``Simulator.run``.
3. Start-up: opening the system (extracting, reading, checking), per run the plan, instantiating
   (first run) or resetting (later runs), initialization and building the kernel's program; wall
   seconds from ``meta["timing"]`` and a timed ``Simulator.plan``.
4. Where opening and closing a Simulator of the native system go (cProfile, 5 times).
5. The mechanism: building ``kernel.c`` with the C compiler, and, where numba is installed, its
   import and the compilation of one loop calling a ctypes function (a child process).

Interleaved rounds (every engine once per round), min and median of process CPU
(``time.process_time``). Every engine prints its final psi in hex: they agree bit for bit.
Targets: ours within 2x of the C host loop; the Metrics run at least 20x less CPU than pythonfmu.
"""

from __future__ import annotations

import argparse
import ctypes
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from ctypes import c_double, c_long, c_uint, c_void_p
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from auvcosim.campaign.spec import load_spec  # noqa: E402
from auvcosim.master import Metrics, Simulator  # noqa: E402
from auvcosim.master.kernel import compiler  # noqa: E402

VARIANT = "C-asmc-do-aw-robust-bl"

HOST_LOOP = r"""
#include <stddef.h>
typedef int (*get_t)(void *, const unsigned *, size_t, double *);
typedef int (*set_t)(void *, const unsigned *, size_t, const double *);
typedef int (*step_t)(void *, double, double, int);
typedef struct { void *c; get_t get; set_t set; step_t step; } fmu;

/* vr: plant out[3], controller in[3], controller out[1], actuator in[1], actuator out[2],
 * plant in[1], controller in[2]; psi[k] = plant's psi at t_k, k = 0..n */
long host_heading(const fmu *p, const fmu *c, const fmu *a, const unsigned *vr, long n, double t0, double h,
                  double *psi) {
    double yp[3], uc[3], yc[1], ua[1], ya[2], up[1], uc2[2];
    for (long k = 0; k <= n; k++) {
        if (p->get(p->c, vr + 0, 3, yp)) return k + 1;
        uc[0] = yp[0]; uc[1] = yp[1]; uc[2] = yp[2];
        if (c->set(c->c, vr + 3, 3, uc)) return k + 1;
        if (c->get(c->c, vr + 6, 1, yc)) return k + 1;
        ua[0] = yc[0];
        if (a->set(a->c, vr + 7, 1, ua)) return k + 1;
        if (a->get(a->c, vr + 8, 2, ya)) return k + 1;
        up[0] = ya[0];
        if (p->set(p->c, vr + 10, 1, up)) return k + 1;
        uc2[0] = ya[0]; uc2[1] = ya[1];
        if (c->set(c->c, vr + 11, 2, uc2)) return k + 1;
        psi[k] = yp[0];
        if (k < n) {
            double t = t0 + (double)k * h;
            if (p->step(p->c, t, h, 1) || c->step(c->c, t, h, 1) || a->step(a->c, t, h, 1)) return k + 1;
        }
    }
    return 0;
}
"""

# (component, variables) of each call of a macro step, in order
CALLS = (
    ("plant", ("psi", "w", "beta")),
    ("controller", ("angle", "rate", "regressor")),
    ("controller", ("u",)),
    ("actuator", ("delta_r_cmd",)),
    ("actuator", ("delta_r", "du_r")),
    ("plant", ("delta_r",)),
    ("controller", ("delta", "du")),
)


class _Fmu(ctypes.Structure):
    _fields_ = [("c", c_void_p), ("get", c_void_p), ("set", c_void_p), ("step", c_void_p)]


def build_host(folder: Path):
    cc = compiler()
    if cc is None:
        return None
    src, lib = folder / "host.c", folder / "host.so"
    src.write_text(HOST_LOOP)
    flags = ["-std=c99", "-O2", "-fno-fast-math", "-ffp-contract=off", "-fPIC", "-shared"]
    subprocess.run([cc, *flags, str(src), "-o", str(lib)], check=True)
    fn = ctypes.CDLL(str(lib)).host_heading
    fn.restype = c_long
    return fn


def host_run(host, ssp: Path, stop: float, folder: Path) -> tuple[float, float, float]:
    """(steps CPU s, run CPU s, final psi) of the C host loop on the native FMUs of ``ssp``."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    cpu0 = time.process_time()
    with Simulator(ssp) as sim:
        plan = sim.plan(VARIANT, stop_time=stop, record=["plant.psi"])
        infos = sim.fmus
    fmus = {}
    work = Path(tempfile.mkdtemp(dir=folder))
    with zipfile.ZipFile(ssp) as z:
        for comp in plan.system.components:
            fmu_file = work / Path(comp.source).name
            fmu_file.write_bytes(z.read(comp.source))
            info = infos[comp.name]
            f = FMU2Slave(
                guid=info.guid,
                unzipDirectory=extract(str(fmu_file), str(work / comp.name)),
                modelIdentifier=info.model_identifier,
                instanceName=comp.name,
            )
            f.instantiate(loggingOn=False)
            f.setupExperiment(startTime=plan.start_time, stopTime=plan.stop_time)
            fmus[comp.name] = f

    def put(name, items):
        for var, value in items:
            vr = [var.value_reference]
            if var.type == "Real":
                fmus[name].setReal(vr, [float(value)])
            elif var.type == "Boolean":
                fmus[name].setBoolean(vr, [bool(value)])
            else:
                fmus[name].setInteger(vr, [int(value)])

    for name, pc in plan.components.items():
        put(name, [(v, x) for v, x in pc.start_values if v.causality != "input"])
    for name, pc in plan.components.items():
        fmus[name].enterInitializationMode()
        put(name, [(v, x) for v, x in pc.start_values if v.causality == "input"])
    vr = {(name, v): infos[name].variables[v].value_reference for name, vs in CALLS for v in vs}
    # the master's propagation of initialization: read every output, set every input, until no input changes
    links = [
        (lk.source.component, lk.source.variable.name, lk.target.component, lk.target.variable.name)
        for lk in plan.links
    ]
    last = None
    for _ in range(len(fmus) + 2):
        values = {(s, sv): fmus[s].getReal([vr[(s, sv)]])[0] for s, sv, _, _ in links}
        inputs = {(t, tv): values[(s, sv)] for s, sv, t, tv in links}
        for (t, tv), x in inputs.items():
            fmus[t].setReal([vr[(t, tv)]], [x])
        if inputs == last:
            break
        last = inputs
    for f in fmus.values():
        f.exitInitializationMode()
    order = [vr[(name, v)] for name, vs in CALLS for v in vs]
    vrs = (c_uint * len(order))(*order)
    structs = {}
    for name, f in fmus.items():
        d = f.dll
        structs[name] = _Fmu(
            f.component,
            *(ctypes.cast(getattr(d, s), c_void_p).value for s in ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep")),
        )
    n = plan.n_steps
    psi = (c_double * (n + 1))()
    args = [ctypes.byref(structs[x]) for x in ("plant", "controller", "actuator")]
    cpu = time.process_time()
    bad = host(*args, vrs, n, c_double(plan.start_time), c_double(plan.base_step), psi)
    steps = time.process_time() - cpu
    if bad:
        raise RuntimeError(f"the C host loop failed at macro step {bad - 1}")
    for f in fmus.values():
        f.terminate()
        f.freeInstance()
    return steps, time.process_time() - cpu0, psi[n]


def master_run(sim: Simulator, stop: float, **kw) -> tuple[float, float, float, dict]:
    cpu = time.process_time()
    r = sim.run(VARIANT, stop_time=stop, **kw)
    total = time.process_time() - cpu
    psi = float(r["plant.psi"][-1]) if "plant.psi" in r.names else float("nan")
    return r.meta["timing"]["steps_cpu_s"], total, psi, r.meta


def summary(values: list[float]) -> str:
    return f"min {min(values):8.4f} s  median {statistics.median(values):8.4f} s"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", type=Path, default=ROOT / "build")
    ap.add_argument("--stop-time", type=float, default=200.0)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args(argv)
    native, pyfmu = args.build / "native" / "ssp" / "heading.ssp", args.build / "ssp" / "heading.ssp"
    for p in (native, pyfmu):
        if not p.is_file():
            print(f"{p}: not found; run python build_fmus.py --out {args.build}", file=sys.stderr)
            return 2
    stop, n = args.stop_time, round(args.stop_time / 1e-3)
    metrics_kw = load_spec(ROOT / "campaigns" / "heading-robustness.toml").metrics.observer_kwargs()
    with tempfile.TemporaryDirectory(prefix="bench_kernel_") as tmp:
        host = build_host(Path(tmp))
        if host is None:
            print("no C compiler: the C host loop cannot be built", file=sys.stderr)
            return 2
        fast, slow, py = Simulator(native), Simulator(native, kernel=False), Simulator(pyfmu)
        try:
            # warm-up (the kernel's library built or loaded, instances created)
            master_run(fast, 0.01, record=["plant.psi"])
            master_run(slow, 0.01, record=["plant.psi"])
            master_run(py, 0.01, record=["plant.psi"])
            cpu: dict[str, list[float]] = {}
            psi: dict[str, float] = {}
            for _ in range(args.rounds):
                s, t, x = host_run(host, native, stop, Path(tmp))
                cpu.setdefault("C host loop: steps", []).append(s)
                cpu.setdefault("C host loop: run", []).append(t)
                psi["C host loop"] = x
                s, t, x, meta = master_run(fast, stop, record=["plant.psi"])
                assert meta["loop"] == "kernel"
                cpu.setdefault("ours, kernel: steps", []).append(s)
                cpu.setdefault("ours, kernel: run", []).append(t)
                psi["ours, kernel"] = x
                s, t, x, meta = master_run(slow, stop, record=["plant.psi"])
                cpu.setdefault("ours, Python loop: steps", []).append(s)
                cpu.setdefault("ours, Python loop: run", []).append(t)
                psi["ours, Python loop"] = x
            print(f"1. heading system, native FMUs, {stop:g} s = {n} macro steps, {args.rounds} rounds, process CPU")
            for name, values in cpu.items():
                print(f"   {name:28s} {summary(values)}  {min(values) / n * 1e9:7.0f} ns/step")
            ratio = min(cpu["ours, kernel: steps"]) / min(cpu["C host loop: steps"])
            print(f"   ours (kernel) / C host loop, steps: {ratio:.2f}x (target <= 2x)")
            for name, x in psi.items():
                print(f"   final psi {name:20s} {x.hex()}  ({x!r} rad)")

            runs: dict[str, list[float]] = {}
            finals: dict[str, float] = {}
            for _ in range(max(1, args.rounds // 2 + 1)):
                for name, sim in (("native, kernel", fast), ("pythonfmu, Python loop", py)):
                    m = Metrics(**metrics_kw)
                    _, t, _, meta = master_run(sim, stop, record=[], observers=[m])
                    runs.setdefault(name, []).append(t)
                    finals[name] = m.values["final.plant.psi"]
            print(f"2. {stop:g} s heading run with the campaigns' Metrics observer, nothing recorded, process CPU")
            for name, values in runs.items():
                print(f"   {name:28s} {summary(values)}")
            ratio = min(runs["pythonfmu, Python loop"]) / min(runs["native, kernel"])
            print(f"   pythonfmu / native kernel: {ratio:.1f}x less CPU (target >= 20x)")
            for name, x in finals.items():
                print(f"   final psi {name:28s} {x.hex()}")
        finally:
            fast.close()
            slow.close()
            py.close()

        print("3. start-up: wall seconds, min of 3 Simulators (first run) and of 20 later runs (instances reset)")
        keys = ("instantiate_s", "initialize_s", "kernel_s")
        for label, path in (("native", native), ("pythonfmu", pyfmu)):
            first: dict[str, list[float]] = {}
            later: dict[str, list[float]] = {}
            for _ in range(3):
                cpu0 = time.process_time()
                with Simulator(path) as sim:
                    first.setdefault("open", []).append(sim.load_seconds)
                    first.setdefault("open CPU", []).append(time.process_time() - cpu0)
                    for i in range(21):
                        clock = time.perf_counter()
                        sim.plan(VARIANT, stop_time=0.01, record=["plant.psi"])
                        planned = time.perf_counter() - clock
                        cpu = time.process_time()
                        r = sim.run(VARIANT, stop_time=0.01, record=["plant.psi"])
                        into = first if i == 0 else later
                        into.setdefault("run CPU", []).append(time.process_time() - cpu)
                        into.setdefault("plan", []).append(planned)
                        for key in keys:
                            into.setdefault(key, []).append(r.meta["timing"].get(key, 0.0))
            for what, got in (("first run", first), ("later run", later)):
                parts = "  ".join(f"{k.removesuffix('_s')} {min(v):.4f}" for k, v in got.items())
                print(f"   {label:9s} {what}: {parts}")
        open_split(native)
    mechanism()
    return 0


NUMBA_PROBE = """
import ctypes, ctypes.util, time
cpu = time.process_time()
from numba import njit
imported = time.process_time() - cpu
cos = ctypes.CDLL(ctypes.util.find_library("m")).cos
cos.restype, cos.argtypes = ctypes.c_double, (ctypes.c_double,)

@njit
def loop(n):
    s = 0.0
    for k in range(n):
        s += cos(k * 1e-3)
    return s

cpu = time.process_time()
loop(10)
print(imported, time.process_time() - cpu)
"""


def mechanism() -> None:
    """What each way of compiling the loop costs: building kernel.c, and numba where it is installed."""
    from auvcosim.master import kernel

    cc = kernel.compiler()
    print("5. the mechanism")
    if cc is not None:
        with tempfile.TemporaryDirectory(prefix="bench_kernel_cc_") as tmp:
            clock = time.perf_counter()
            problem = kernel._compile(cc, Path(tmp) / "kernel.so")
            built = time.perf_counter() - clock
            size = (Path(tmp) / "kernel.so").stat().st_size if problem is None else 0
        print(f"   {Path(cc).name} building kernel.c: {built:.3f} s wall, {size / 1024:.0f} KiB (once per machine)")
    proc = subprocess.run([sys.executable, "-c", NUMBA_PROBE], capture_output=True, text=True)
    if proc.returncode != 0:
        print("   numba: not installed here (pip install numba to measure it)")
    else:
        imported, compiled = (float(x) for x in proc.stdout.split())
        print(f"   numba: import {imported:.3f} s CPU (every process), one loop calling a ctypes function", end="")
        print(f" compiled in {compiled:.3f} s CPU")


def open_split(path: Path, opens: int = 5) -> None:
    """Where opening and closing a Simulator go: cProfile's cumulative time of the master's parts."""
    import cProfile
    import pstats

    Simulator(path).close()  # imports and caches out of the way
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(opens):
        Simulator(path).close()
    prof.disable()
    stats: dict = pstats.Stats(prof).stats  # type: ignore[attr-defined]

    def cumulative(name: str) -> float:
        return sum(v[3] for k, v in stats.items() if k[2] == name)

    parts = {
        "extracting the SSP and its FMUs": cumulative("_extract_zip"),
        "parsing the SSD and its variants' .ssv files": cumulative("parse_ssd"),
        "reading the model descriptions": cumulative("read_fmu_info"),
        "removing the extracted files (close)": cumulative("rmtree"),
    }
    total = sum(parts.values())
    print(
        f"4. opening and closing {path.parent.parent.name}/{path.parent.name}/{path.name}, {opens} times under cProfile"
    )
    for name, seconds in parts.items():
        print(f"   {name:46s} {seconds / opens:.4f} s per Simulator ({100 * seconds / total:4.1f} %)")


if __name__ == "__main__":
    raise SystemExit(main())
