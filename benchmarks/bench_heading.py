#!/usr/bin/env python3
"""Benchmark: the Section 5 heading system, 200 s at a 1 ms communication step.

Runs, in one invocation and on the same FMUs: our master (Gauss-Seidel and Jacobi), fmpy's
``simulate_ssp``, libcosim (libcosimpy) and the monolithic reference (pure models, no FMI), and
prints wall times and ratios. Then the per-FMU-step cost of our AttitudeController beside an empty
pythonfmu FMU with the same numbers of inputs and outputs (raw ctypes set/doStep/get loop), and
the peak memory and its growth over a run of 10^6 macro steps of our master.

    python benchmarks/bench_heading.py [--stop-time 200] [--memory-steps 1000000] [--skip ...]

Prints figures only; asserts nothing (the machines are shared and noisy: compare the ratios of
one run). Notes: fmpy's simulate_ssp does not apply parameter bindings, so it runs the FMUs'
default parameters (same amount of work per step, other numbers); every engine records plant.psi
only, at every step.
"""

import argparse
import ctypes
import math
import os
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))


def rss_kib():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return -1


def timed(label, fn, results):
    t0 = time.perf_counter()
    value = fn()
    dt = time.perf_counter() - t0
    results[label] = dt
    print(f"  {label:<28s} {dt:8.2f} s", flush=True)
    return value


def run_ours(ssp, stop, algorithm):
    from auvcosim.master import simulate

    return simulate(ssp, stop_time=stop, record=["plant.psi"], algorithm=algorithm)


def run_fmpy(ssp, stop):
    from fmpy.ssp.simulation import simulate_ssp

    return simulate_ssp(str(ssp), stop_time=stop, step_size=1e-3)


def run_libcosim(ssp, stop):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    ex = CosimExecution.from_ssp_file(str(ssp), step_size=round(1e-3 * 1e9))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    n = int(round(stop / 1e-3))
    ex.step(n)
    idx = {s.name.decode(): s.index for s in ex.slave_infos()}
    vr = {v.name.decode(): v.reference for v in ex.slave_variables(idx["plant"])}["psi"]
    return obs.last_real_values(idx["plant"], [vr])[0]


def run_monolithic(stop, variant):
    from auvcosim.models import params as P
    from auvcosim.monolithic import simulate_heading
    from auvcosim.systems.heading import variant_parameters

    _, reading, law, mode, sw = {v[0]: v for v in P.variants()}[variant]
    return simulate_heading(variant_parameters(reading, law, mode, sw), stop_time=stop, step=1e-3)


EMPTY_FMU = textwrap.dedent("""
    from pythonfmu import Fmi2Slave, Fmi2Causality, Real

    class EmptyController(Fmi2Slave):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            for i in range(NIN):
                setattr(self, f"in{i}", 0.0)
                self.register_variable(Real(f"in{i}", causality=Fmi2Causality.input))
            for i in range(NOUT):
                setattr(self, f"out{i}", 0.0)
                self.register_variable(Real(f"out{i}", causality=Fmi2Causality.output))

        def do_step(self, t, h):
            return True
""")


def per_step_cost(fmu_path, n_in, n_out, steps=20000):
    """Microseconds per set(inputs) + doStep + get(outputs) through fmpy's ctypes functions."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    unz = extract(str(fmu_path))
    md = read_model_description(unz)
    ins = [v.valueReference for v in md.modelVariables if v.causality == "input"][:n_in]
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output"][:n_out]
    fmu = FMU2Slave(
        guid=md.guid, unzipDirectory=unz, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench"
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    vin = (ctypes.c_uint * len(ins))(*ins)
    vout = (ctypes.c_uint * len(outs))(*outs)
    bin_ = (ctypes.c_double * len(ins))()
    bout = (ctypes.c_double * len(outs))()
    c = fmu.component
    t0 = time.perf_counter()
    for k in range(steps):
        bin_[0] = 1e-3 * math.sin(k * 1e-3)
        fmu.fmi2SetReal(c, vin, len(ins), bin_)
        fmu.fmi2DoStep(c, k * 1e-3, 1e-3, 1)
        fmu.fmi2GetReal(c, vout, len(outs), bout)
    dt = time.perf_counter() - t0
    fmu.terminate()
    fmu.freeInstance()
    return 1e6 * dt / steps


def bare_fmi_loop(fmu_dir, stop, variant):
    """The FMI calls of one Gauss-Seidel macro step of the heading system, in a bare ctypes loop.

    The minimum any master pays for these FMUs (no recording, no checks, no bookkeeping):
    plant get psi, w, beta; controller set angle, rate, regressor; get u; actuator set
    delta_r_cmd; get delta_r, du_r; controller set delta, du; plant set delta_r; three doSteps.
    """
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from auvcosim.models import params as P
    from auvcosim.systems.heading import variant_parameters

    _, reading, law, mode, sw = {v[0]: v for v in P.variants()}[variant]
    values = variant_parameters(reading, law, mode, sw)
    fmus, vrs = {}, {}
    for comp, name in (
        ("plant", "AuvHeadingPlant"),
        ("actuator", "RudderActuator"),
        ("controller", "AttitudeController"),
    ):
        unz = extract(str(fmu_dir / f"{name}.fmu"))
        md = read_model_description(unz)
        vr = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
        f = FMU2Slave(guid=md.guid, unzipDirectory=unz, modelIdentifier=name, instanceName=comp)
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        for k, v in values[comp].items():
            ref, typ = vr[k]
            if typ == "Real":
                f.setReal([ref], [float(v)])
            elif typ == "Integer":
                f.setInteger([ref], [int(v)])
            else:
                f.setBoolean([ref], [bool(v)])
        f.exitInitializationMode()
        fmus[comp], vrs[comp] = f, vr

    def arr(comp, names):
        return (ctypes.c_uint * len(names))(*[vrs[comp][n][0] for n in names]), (ctypes.c_double * len(names))()

    p_out, p_out_v = arr("plant", ["psi", "w", "beta"])
    c_in1, c_in1_v = arr("controller", ["angle", "rate", "regressor"])
    c_out, c_out_v = arr("controller", ["u"])
    a_in, a_in_v = arr("actuator", ["delta_r_cmd"])
    a_out, a_out_v = arr("actuator", ["delta_r", "du_r"])
    c_in2, c_in2_v = arr("controller", ["delta", "du"])
    p_in, p_in_v = arr("plant", ["delta_r"])
    P_, A_, C_ = fmus["plant"], fmus["actuator"], fmus["controller"]
    pc, ac, cc = P_.component, A_.component, C_.component
    n = int(round(stop / 1e-3))
    t0 = time.perf_counter()
    for k in range(n):
        P_.fmi2GetReal(pc, p_out, 3, p_out_v)
        c_in1_v[0], c_in1_v[1], c_in1_v[2] = p_out_v[0], p_out_v[1], p_out_v[2]
        C_.fmi2SetReal(cc, c_in1, 3, c_in1_v)
        C_.fmi2GetReal(cc, c_out, 1, c_out_v)
        a_in_v[0] = c_out_v[0]
        A_.fmi2SetReal(ac, a_in, 1, a_in_v)
        A_.fmi2GetReal(ac, a_out, 2, a_out_v)
        c_in2_v[0], c_in2_v[1] = a_out_v[0], a_out_v[1]
        C_.fmi2SetReal(cc, c_in2, 2, c_in2_v)
        p_in_v[0] = a_out_v[0]
        P_.fmi2SetReal(pc, p_in, 1, p_in_v)
        t = k * 1e-3
        P_.fmi2DoStep(pc, t, 1e-3, 1)
        C_.fmi2DoStep(cc, t, 1e-3, 1)
        A_.fmi2DoStep(ac, t, 1e-3, 1)
    dt = time.perf_counter() - t0
    for f in fmus.values():
        f.terminate()
        f.freeInstance()
    return dt


def memory_run(ssp, steps):
    from auvcosim.master import simulate

    samples = []

    def progress(fraction):
        samples.append((fraction, rss_kib()))

    before = rss_kib()
    simulate(ssp, stop_time=steps * 1e-3, record=["plant.psi"], output_interval=1.0, progress=progress)
    return before, samples


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop-time", type=float, default=200.0)
    ap.add_argument("--memory-steps", type=int, default=1_000_000)
    ap.add_argument("--skip", nargs="*", default=[], choices=["fmpy", "libcosim", "memory", "jacobi"])
    args = ap.parse_args()
    from auvcosim.build import build_all, build_systems
    from auvcosim.systems.heading import DEFAULT_VARIANT

    with tempfile.TemporaryDirectory(prefix="auvcosim_bench_") as tmp:
        tmp = Path(tmp)
        build_all(tmp / "fmus", log=lambda *a: None)
        ssp = build_systems(tmp / "fmus", tmp / "ssp", log=lambda *a: None, ssd_folder=None)["heading"]
        n = int(round(args.stop_time / 1e-3))
        print(f"heading system, {args.stop_time:g} s at 1 ms = {n} macro steps, 3 FMUs, variant {DEFAULT_VARIANT}")
        print(f"machine: {os.cpu_count()} cores, Python {sys.version.split()[0]}")
        res = {}
        timed("ours (gauss-seidel)", lambda: run_ours(ssp, args.stop_time, "gauss-seidel"), res)
        if "jacobi" not in args.skip:
            timed("ours (jacobi)", lambda: run_ours(ssp, args.stop_time, "jacobi"), res)
        if "fmpy" not in args.skip:
            timed("fmpy simulate_ssp", lambda: run_fmpy(ssp, args.stop_time), res)
        if "libcosim" not in args.skip:
            timed("libcosim (libcosimpy)", lambda: run_libcosim(ssp, args.stop_time), res)
        timed("monolithic reference", lambda: run_monolithic(args.stop_time, DEFAULT_VARIANT), res)
        timed("bare FMI calls (floor)", lambda: bare_fmi_loop(tmp / "fmus", args.stop_time, DEFAULT_VARIANT), res)
        ours = res["ours (gauss-seidel)"]
        print("ratios (higher = ours faster):")
        for k in ("fmpy simulate_ssp", "libcosim (libcosimpy)"):
            if k in res:
                print(f"  {k} / ours            {res[k] / ours:6.2f}x   (target >= 3)")
        print(f"  ours / monolithic            {ours / res['monolithic reference']:6.2f}x   (target <= 4)")
        floor = res["bare FMI calls (floor)"]
        print(f"  ours / bare FMI calls        {ours / floor:6.2f}x   (our master's own overhead)")
        if "fmpy simulate_ssp" in res:
            print(
                f"  simulate_ssp / bare FMI calls {res['fmpy simulate_ssp'] / floor:5.2f}x   "
                "(the best ratio any master could reach against simulate_ssp with these FMUs)"
            )
        print(f"  ours per macro step          {1e6 * ours / n:6.1f} us  ({1e6 * ours / n / 3:.1f} us per FMU step)")

        empty_dir = tmp / "empty"
        empty_dir.mkdir()
        script = empty_dir / "emptycontroller_bench.py"
        script.write_text(EMPTY_FMU.replace("NIN", "6").replace("NOUT", "17"))
        from pythonfmu.builder import FmuBuilder

        empty = FmuBuilder.build_FMU(script, dest=tmp / "empty_out")
        ours_step = per_step_cost(tmp / "fmus" / "AttitudeController.fmu", 6, 17)
        empty_step = per_step_cost(empty, 6, 17)
        print("per FMU step, set 6 inputs + doStep + get 17 outputs (ctypes, 20000 steps):")
        print(f"  AttitudeController            {ours_step:6.1f} us")
        print(f"  empty pythonfmu FMU           {empty_step:6.1f} us")
        print(f"  ratio                         {ours_step / empty_step:6.2f}x")

        if "memory" not in args.skip:
            before, samples = memory_run(ssp, args.memory_steps)
            rss = [s for _, s in samples]
            tenth = next(s for f, s in samples if f >= 0.1)
            print(
                f"memory over {args.memory_steps} macro steps (RSS, KiB): before {before}, "
                f"at 10% {tenth}, peak {max(rss)}, end {rss[-1]}, growth 10%->end {rss[-1] - tenth}"
            )


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    os._exit(0)  # skip pythonfmu's faulty exit handler (see auvcosim.cli.entry)
