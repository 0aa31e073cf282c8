"""Benchmark of the native FMUs: per-step cost of each one, and the heading system native against pythonfmu.

    python benchmarks/bench_native.py [--build DIR] [--stop-time 20] [--rounds 3] [--steps 200000]
                                      [--skip master fmpy libcosim ecos]

``--build DIR``: a folder written by ``python build_fmus.py --out DIR`` (default: a fresh build in a
temporary folder). Printed, never asserted:

1. per FMU step of each native FMU (FMI 2.0) in a C host loop: a small C program (compiled here)
   dlopens the FMU's binary and runs set input / fmi2DoStep / get outputs ``--steps`` times; CPU
   time per step from ``clock()``;
2. per FMU step through our master: the CPU time of a run of the heading (3 FMUs) and climb
   (5 FMUs) systems (opened beforehand) divided by steps and components, native and pythonfmu;
3. the heading system, default parameter set, ``--stop-time`` s with h = 1 ms: in our master (a
   ``Simulator`` opened once, the run timed) the native system with the compiled kernel, without it
   (``kernel=False``: the Python loop, with its default calling convention, which releases the GIL
   around each call of a native FMU, and with ``call="hold"``) and the pythonfmu system; an fmpy loop
   (``fmpy.ssp.simulation.simulate_ssp``), libcosim (libcosimpy) and Ecos (ecospy, its Python API;
   skipped where it cannot load, its library needs libtbb12) on both systems: process CPU seconds,
   min and median of ``--rounds`` interleaved rounds (every row once per round, so load drift hits
   all), the ratio to the pythonfmu system in our master, the loop that ran, and the final plant.psi
   of each run in hex (the same case: every row computes the same psi).

libcosim and Ecos run in a child process per run that reports its own CPU time.
Target: the native heading system in our master at least 3x faster than the pythonfmu one.
"""

from __future__ import annotations

import argparse
import ctypes.util
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

H = 1e-3  # s, the heading system's base step
VARIANT = "C-asmc-do-aw-robust-bl"

C_LOOP = r"""
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
typedef void *C;
typedef struct { void (*logger)(void *, const char *, int, const char *, const char *, ...);
                 void *(*a)(size_t, size_t); void (*f)(void *); void (*s)(void *, int); void *env; } CB;
static void logger(void *e, const char *n, int s, const char *c, const char *m, ...) { (void)e; (void)n; (void)c;
    if (s >= 3) fprintf(stderr, "%s\n", m); }
int main(int argc, char **argv) {
    if (argc < 7) return 2;
    void *lib = dlopen(argv[1], RTLD_NOW);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 1; }
    C (*inst)(const char *, int, const char *, const char *, const CB *, int, int) = (C (*)(const char *, int,
        const char *, const char *, const CB *, int, int))dlsym(lib, "fmi2Instantiate");
    int (*setup)(C, int, double, double, int, double) = (int (*)(C, int, double, double, int, double))dlsym(lib,
        "fmi2SetupExperiment");
    int (*enter)(C) = (int (*)(C))dlsym(lib, "fmi2EnterInitializationMode");
    int (*exit_)(C) = (int (*)(C))dlsym(lib, "fmi2ExitInitializationMode");
    int (*set)(C, const unsigned *, size_t, const double *) = (int (*)(C, const unsigned *, size_t,
        const double *))dlsym(lib, "fmi2SetReal");
    int (*get)(C, const unsigned *, size_t, double *) = (int (*)(C, const unsigned *, size_t, double *))dlsym(lib,
        "fmi2GetReal");
    int (*step)(C, double, double, int) = (int (*)(C, double, double, int))dlsym(lib, "fmi2DoStep");
    void (*free_)(C) = (void (*)(C))dlsym(lib, "fmi2FreeInstance");
    CB cb = {logger, calloc, free, NULL, NULL};
    C c = inst("bench", 1, argv[2], argv[3], &cb, 0, 0);
    if (!c) return 1;
    long n = atol(argv[4]);
    unsigned in_vr = (unsigned)atoi(argv[5]);
    unsigned out_vr[64]; size_t nout = 0;
    for (char *p = argv[6]; *p && nout < 64;) { out_vr[nout++] = (unsigned)strtoul(p, &p, 10); if (*p == ',') p++; }
    double out[64], u;
    if (setup(c, 0, 0.0, 0.0, 0, 0.0) || enter(c) || exit_(c)) return 1;
    clock_t t0 = clock();
    for (long k = 0; k < n; k++) {
        u = 0.01 * (double)((k / 500) % 2 ? -1 : 1);
        set(c, &in_vr, 1, &u);
        if (step(c, (double)k * 1e-3, 1e-3, 1) > 1) return 1;
        get(c, out_vr, nout, out);
    }
    clock_t t1 = clock();
    printf("%.6f %a\n", (double)(t1 - t0) / CLOCKS_PER_SEC, out[0]);
    free_(c);
    return 0;
}
"""

LOOP_CASES = {  # native FMU -> (input, outputs) of the C loop
    "AuvHeadingPlant": ("delta_r", ["psi", "w", "beta", "d"]),
    "RudderActuator": ("delta_r_cmd", ["delta_r", "du_r", "fin1", "fin2", "fin3", "fin4"]),
    "AttitudeController": ("angle", ["u", "s", "e", "psi_d"]),
    "Auv6DofPlant": ("delta_r", ["x", "y", "z", "psi", "theta", "phi", "v"]),
    "ClimbGuidance": ("theta", ["delta_e_cmd", "delta_r_cmd", "delta_d_cmd", "theta_setpoint"]),
}

CHILD = {
    "libcosim": textwrap.dedent(
        """
        import sys, time
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
        log_output_level(CosimLogLevel.ERROR)
        c0 = time.process_time()
        ex = CosimExecution.from_ssp_file(sys.argv[1], step_size=1000000)
        obs = CosimObserver.create_last_value()
        ex.add_observer(obs)
        ex.step(int(sys.argv[2]))
        idx = {s.name.decode(): s.index for s in ex.slave_infos()}
        vr = {v.name.decode(): v.reference for v in ex.slave_variables(idx["plant"])}["psi"]
        print(time.process_time() - c0, float(obs.last_real_values(idx["plant"], [vr])[0]).hex())
        """
    ),
    "Ecos": textwrap.dedent(
        """
        import os, sys, time
        from ecospy import EcosSimulation
        c0 = time.process_time()
        sim = EcosSimulation(ssp_path=sys.argv[1], step_size=1e-3)
        sim.init(parameter_set=sys.argv[3])
        sim.step(int(sys.argv[2]))
        psi = sim.get_real("plant::psi")
        print(time.process_time() - c0, float(psi).hex())
        sys.stdout.flush()
        os._exit(0)
        """
    ),
}


def build(folder: Path) -> None:
    from auvcosim.build import build_all, build_systems
    from auvcosim.build3 import build_all3
    from auvcosim.native.build import build_native

    quiet = lambda *a: None  # noqa: E731
    build_all(folder / "fmus", log=quiet)
    build_systems(folder / "fmus", folder / "ssp", log=quiet, ssd_folder=None)
    build_all3(folder / "fmus3", log=quiet)
    build_native(folder, log=quiet)


def c_loop(folder: Path, steps: int) -> None:
    from fmpy import extract, read_model_description

    from auvcosim.native.build import native_id

    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        print("C host loop: skipped (no C compiler)")
        return
    with tempfile.TemporaryDirectory() as tmp:
        src, exe = Path(tmp) / "loop.c", Path(tmp) / "loop"
        src.write_text(C_LOOP)
        subprocess.run([cc, "-O2", "-o", str(exe), str(src), "-ldl"], check=True, capture_output=True)
        print(f"1. per FMU step in a C host loop ({steps} steps: set 1 input, fmi2DoStep, get the outputs)")
        for name, (inp, outs) in LOOP_CASES.items():
            nid = native_id(name)
            unz = extract(str(folder / "native" / "fmus" / f"{nid}.fmu"), unzipdir=str(Path(tmp) / nid))
            md = read_model_description(unz)
            vr = {v.name: v.valueReference for v in md.modelVariables}
            lib = Path(unz, "binaries", "linux64", f"{nid}.so")
            args = [str(exe), str(lib), md.guid, Path(unz, "resources").as_uri(), str(steps), str(vr[inp])]
            args.append(",".join(str(vr[o]) for o in outs))
            r = subprocess.run(args, capture_output=True, text=True, timeout=600)
            if r.returncode != 0:
                print(f"   {nid:26s} failed: {r.stderr.strip()[-300:]}")
                continue
            cpu, first = r.stdout.split()
            print(f"   {nid:26s} {1e9 * float(cpu) / steps:9.1f} ns/step   ({outs[0]} at the end: {first})")


def cpu(fn):
    c0 = time.process_time()
    out = fn()
    return time.process_time() - c0, out


def engines(folder: Path, stop: float, skip: list[str]) -> dict:
    """{row: (fn, kinds)}: ``fn(ssp)`` runs the case on one system and returns (CPU s, final psi, loop), for
    each FMU kind of ``kinds``."""
    n = int(round(stop / H))
    both = ("native", "pythonfmu")
    out = {}
    if "master" not in skip:
        from auvcosim.master import Simulator

        def master(ssp, call="auto", kernel=True):
            # the run only: the system opened (extracted, instantiated) once per Simulator, outside the timing
            with Simulator(ssp, call=call, kernel=kernel) as sim:
                sim.run(parameter_set=VARIANT, stop_time=10 * H, record=["plant.psi"])
                seconds, r = cpu(lambda: sim.run(parameter_set=VARIANT, stop_time=stop, record=["plant.psi"]))
            return seconds, float(r["plant.psi"][-1]), r.meta.get("loop", "?")

        out["our master, kernel"] = (master, ("native",))
        out["our master, kernel=False"] = (lambda ssp: master(ssp, kernel=False), ("native",))
        out["our master, kernel=False hold"] = (lambda ssp: master(ssp, call="hold", kernel=False), ("native",))
        out["our master"] = (master, ("pythonfmu",))
    if "fmpy" not in skip:

        def fmpy_loop(ssp):
            from fmpy.ssp.simulation import simulate_ssp
            from fmpy.ssp.ssd import Parameter, ParameterSet

            from auvcosim.build import systems

            values = systems()["heading"].parameter_sets[VARIANT]
            params = [
                Parameter(name=f"{comp}.{k}", type={bool: "Boolean", int: "Integer"}.get(type(v), "Real"), value=v)
                for comp, vals in values.items()
                for k, v in vals.items()
            ]
            ps = ParameterSet(name=VARIANT, parameters=params)
            seconds, rows = cpu(lambda: simulate_ssp(str(ssp), stop_time=stop, step_size=H, parameter_set=ps))
            return seconds, float(rows["plant.psi"][-1]), "fmpy"

        out["fmpy simulate_ssp"] = (fmpy_loop, both)
    for engine, module in (("libcosim", "libcosimpy"), ("Ecos", "ecospy")):
        if engine.lower() in skip:
            continue
        probe = subprocess.run([sys.executable, "-c", f"import {module}"], capture_output=True, text=True)
        if probe.returncode != 0:
            last = (probe.stderr.strip().splitlines() or ["?"])[-1]
            print(f"   {engine}: not available ({last})")
            continue

        def child(ssp, engine=engine):
            r = subprocess.run([sys.executable, "-c", CHILD[engine], str(ssp), str(n), VARIANT],
                               capture_output=True, text=True, timeout=1800)  # fmt: skip
            if r.returncode != 0:
                raise RuntimeError(r.stderr.strip()[-300:])
            seconds, psi = r.stdout.split()[-2:]
            return float(seconds), float.fromhex(psi), engine

        out[engine] = (child, both)
    return out


def heading_system(folder: Path, stop: float, rounds: int, skip: list[str]) -> None:
    cases = {"pythonfmu": folder / "ssp" / "heading.ssp", "native": folder / "native" / "ssp" / "heading.ssp"}
    print(
        f"3. heading system, {VARIANT}, {stop} s at h = {H} s: process CPU s of the run, min and median of "
        f"{rounds} interleaved rounds (every row and kind once per round)"
    )
    rows = engines(folder, stop, skip)
    cpu_s: dict[tuple[str, str], list[float]] = {(r, k): [] for r, (_, kinds) in rows.items() for k in kinds}
    psi: dict[tuple[str, str], float] = {}
    loop: dict[tuple[str, str], str] = {}
    failed: dict[str, str] = {}
    for _ in range(rounds):
        for row, (fn, kinds) in rows.items():
            for kind in kinds:
                if row in failed:
                    continue
                try:
                    seconds, value, ran = fn(cases[kind])
                except Exception as exc:  # noqa: BLE001 - a host that fails is reported, the others still run
                    failed[row] = f"{type(exc).__name__}: {exc}"
                    continue
                cpu_s[row, kind].append(seconds)
                psi[row, kind], loop[row, kind] = value, ran
    base = cpu_s.get(("our master", "pythonfmu")) or []
    reference = min(base) if base else float("nan")
    for (row, kind), values in cpu_s.items():
        if row in failed:
            print(f"   {row:30s} {kind:9s} failed: {failed[row]}")
            continue
        best, median = min(values), statistics.median(values)
        ratio = reference / best if best > 0 else float("nan")
        print(
            f"   {row:30s} {kind:9s} {best:8.3f} s  (median {median:7.3f})  {ratio:6.2f}x   loop {loop[row, kind]:8s} "
            f"final psi {psi[row, kind].hex()}"
        )
    print("   (x: CPU of the pythonfmu system in our master / CPU of the row)")
    for engine in dict.fromkeys(row.split(",")[0] for row, _ in psi):  # each engine's own algorithm
        values = {v for (row, _), v in psi.items() if row.split(",")[0] == engine}
        verdict = "the same for native and pythonfmu" if len(values) == 1 else f"DIFFERENT: {sorted(values)}"
        print(f"   final psi, {engine}: {verdict}")
    for row in ("our master, kernel", "our master, kernel=False"):
        if (row, "native") in cpu_s and cpu_s[row, "native"] and base:
            print(
                f"   target, native heading system in our master >= 3x faster than the pythonfmu one: {row}: "
                f"{reference / min(cpu_s[row, 'native']):.2f}x"
            )


def per_step_in_master(folder: Path) -> None:
    from auvcosim.master import Simulator

    print("2. per FMU step through our master (CPU of the run, the system opened beforehand, / steps / components)")
    for system, comps, stop in (("heading", 3, 20.0), ("climb", 5, 15.0)):
        for kind, ssp in (("pythonfmu", folder / "ssp"), ("native", folder / "native" / "ssp")):
            with Simulator(ssp / f"{system}.ssp") as sim:
                sim.run(stop_time=10 * H)
                seconds, r = cpu(lambda sim=sim, stop=stop: sim.run(stop_time=stop))
            steps = len(r) - 1
            loop = r.meta.get("loop", "?")
            print(
                f"   {system:8s} {kind:10s} {1e6 * seconds / steps / comps:7.2f} us per FMU step ({steps} steps, "
                f"{loop} loop)"
            )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", type=Path, help="a build_fmus.py output folder (default: build afresh)")
    ap.add_argument("--stop-time", type=float, default=20.0)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=200000)
    ap.add_argument("--skip", nargs="*", default=[], choices=["master", "fmpy", "libcosim", "ecos", "loop"])
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_native_") as tmp:
        folder = args.build
        if folder is None:
            folder = Path(tmp)
            build(folder)
        if not (folder / "native" / "ssp" / "heading.ssp").is_file():
            print(f"{folder}: no native/ssp/heading.ssp (run python build_fmus.py --out {folder})")
            return 2
        print(json.dumps({"python": sys.version.split()[0], "libc": ctypes.util.find_library("c")}))
        if "loop" not in args.skip:
            c_loop(folder, args.steps)
        per_step_in_master(folder)
        heading_system(folder, args.stop_time, args.rounds, args.skip)
    return 0


if __name__ == "__main__":
    sys.exit(main())
