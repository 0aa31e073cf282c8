#!/usr/bin/env python3
"""Benchmark: the Section 5 heading system in every engine, on the same case and the same FMUs.

    python benchmarks/bench_heading.py [--stop-time 20] [--rounds 5] [--skip fmpy libcosim ecos jacobi fastoff]
                                       [--replay-steps 20000] [--callgrind]

The case: the heading system (plant, actuator, controller), variant ``C-asmc-do-aw-robust-bl``,
1 ms communication step, ``--stop-time`` seconds (20 s = 20 000 macro steps by default). Every engine
loads one .ssp packed for this benchmark with that variant as its *only* parameter set, so each
engine's rule for choosing a binding picks it:

- ours: ``Simulator(ssp).run("C-asmc-do-aw-robust-bl", record=["plant.psi"])``, Gauss-Seidel
  (default) and Jacobi; and Gauss-Seidel with ``AUVCOSIM_FMU_FAST=0`` ("fast path off": the C
  layer calls the Python instances' do_step / get_real / set_real by name instead of reading and
  writing their values directly, see src/auvcosim/native/fmi/backend_python.c), which must print
  the same psi;
- fmpy ``simulate_ssp(ssp, parameter_set=...)``: fmpy applies no ParameterBinding of the SSD itself;
  its documented ``parameter_set`` argument takes an ``fmpy.ssp.ssd.ParameterSet`` whose parameter
  names are hierarchical (``plant.c3``) and whose values fmpy converts with ``float()``, ``int()``
  and ``value != 0.0`` (Boolean). We build it from the .ssv files of the archive, with the names
  prefixed by the component and typed Python values (fmpy would read the string ``"false"`` as
  True). fmpy accumulates time (``t += h``) and records every step;
- libcosim (libcosimpy ``CosimExecution.from_ssp_file``): applies the first ParameterBinding of each
  component, here the only one;
- Ecos (``pip install ecospy``; its library needs Debian's ``libtbb12``):
  ``EcosSimulation(ssp_path=...).init(parameter_set="C-asmc-do-aw-robust-bl")``;
- the monolithic reference: the same pure models stepped without FMI (``auvcosim.monolithic``).

Each engine prints its final psi: Gauss-Seidel and the monolithic reference agree to rounding; the
Jacobi engines (ours in Jacobi mode, fmpy, libcosim, Ecos) compute the same Jacobi scheme and agree
with each other (fmpy starts from zero inputs instead of the initialized outputs: a tiny offset).

Times are process CPU time (``time.process_time``, all threads of the process) beside wall time,
measured in interleaved rounds (every engine once per round), reported as min and median. Start-up
(load, extract, instantiate) is separated from stepping where the engine's API allows it (fmpy: a
run of one step is its start-up). The ratios use the stepping CPU time per macro step.
libcosim and Ecos run in a fresh child process per run, which exits before the next engine: both
start worker threads (Ecos's TBB pool) that outlive their runs and keep using CPU, which in this
process would be charged to every engine timed after them and, kept alive, compete for the cores
(measured: our Gauss-Seidel step read 21.2 us instead of 13.6 in the decomposition; the monolithic
reference 18.0 instead of 11.2 beside a live Ecos child). Their own figures count all their threads.

Then, per FMU: each of our FMUs replays, alone, the calls our master makes on it in this system
(same value references, same widths, the recorded inputs of the run), beside an empty pythonfmu FMU
with minimal get/set (a list indexed by value reference) and the same numbers of inputs and
outputs, making the same calls. And the decomposition of one macro step of our master, by
subtracting measured loops that differ by one layer each (same Python loop, other functions):

    master loop      = ours - bare FMI loop (the same calls on our FMUs, no master)
    FMU layer        = bare FMI loop - no-op C loop - model equations (on the fast path: the C
                       layer's checks and CPython calls plus the glue, src/auvcosim/fmi/base.py)
    ctypes calls     = no-op C loop
    model equations  = the pure models' work per step as the FMUs do it (the three model loops of
                       benchmarks/bench_fmu_step.py: ``advance`` and the outputs that are read; not
                       the monolithic reference, which computes every output into dicts and records
                       every row, more than the FMUs do)

and, for comparison, the same bare loop with the fast path off and the empty FMUs' loop:

    pythonfmu wrapper = empty FMUs loop - no-op C loop (same ctypes signatures)
    fast path saves  = bare loop, fast path off - bare loop

``--callgrind`` also counts instructions per macro step (valgrind's callgrind, deterministic unlike
timings on a shared machine) of our master with the GIL kept across the calls of the pythonfmu FMUs
(``ctypes.PyDLL``, the default for them) and released (``ctypes.CDLL``), from two run lengths.

Prints figures only; asserts nothing (the machines are shared and noisy: compare the ratios of one
run). Targets: ours >= 3x faster than simulate_ssp and >= 5x than libcosim; each FMU
<= 2x the empty FMU of its width; the master's own share <= 5 % of a step.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from fmu_probe import fast_path, instantiate_traced

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

H = 1e-3  # [s] communication step of the Section 5 case (docs/paper-notes.md §5)


# ----------------------------------------------------------------------------- the case


def make_case(tmp: Path, variant: str) -> dict:
    """Build the FMUs and an .ssp whose only parameter set is ``variant``."""
    from auvcosim.build import build_all
    from auvcosim.master import load_system
    from auvcosim.systems.heading import heading_system
    from auvcosim.systems.sspwriter import pack_ssp

    fmus = tmp / "fmus"
    build_all(fmus, log=lambda *a: None)
    ssp = pack_ssp(heading_system(variants=[variant]), fmus, tmp / "heading-one-variant.ssp")
    system = load_system(ssp)
    values = {
        comp: {name: pv.value for name, pv in params.items()}
        for comp, params in system.parameter_sets[variant].values.items()
    }
    return {"fmus": fmus, "ssp": Path(ssp), "variant": variant, "values": values, "system": system}


def timed(fn):
    """(value, wall s, cpu s) of ``fn()``."""
    w, c = time.perf_counter(), time.process_time()
    value = fn()
    return value, time.perf_counter() - w, time.process_time() - c


# ----------------------------------------------------------------------------- engines
# each returns dict(psi=final psi, setup=(wall, cpu), steps=(wall, cpu), n=macro steps)


def engine_ours(case, stop, algorithm, call="auto", fast=True):
    from auvcosim.master import Simulator

    w, c = time.perf_counter(), time.process_time()
    with fast_path(fast), Simulator(case["ssp"], call=call) as sim:
        r = sim.run(case["variant"], stop_time=stop, record=["plant.psi"], algorithm=algorithm)
    wall, cpu = time.perf_counter() - w, time.process_time() - c
    t = r.meta["timing"]
    return dict(
        psi=float(r["plant.psi"][-1]),
        setup=(wall - t["steps_s"], cpu - t["steps_cpu_s"]),
        steps=(t["steps_s"], t["steps_cpu_s"]),
        n=r.meta["steps"],
        timing=t,
    )


def fmpy_parameter_set(case):
    """The variant as fmpy's ParameterSet: hierarchical names, typed values."""
    from fmpy.ssp.ssd import Parameter, ParameterSet

    params = []
    for comp, values in case["values"].items():
        for name, value in values.items():
            typ = {bool: "Boolean", int: "Integer", float: "Real"}.get(type(value), "String")
            params.append(Parameter(name=f"{comp}.{name}", type=typ, value=value))
    return ParameterSet(name=case["variant"], parameters=params)


def engine_fmpy(case, stop):
    from fmpy.ssp.simulation import simulate_ssp

    ps = fmpy_parameter_set(case)
    _, w1, c1 = timed(lambda: simulate_ssp(str(case["ssp"]), stop_time=H, step_size=H, parameter_set=ps))
    rows, w, c = timed(lambda: simulate_ssp(str(case["ssp"]), stop_time=stop, step_size=H, parameter_set=ps))
    return dict(psi=float(rows["plant.psi"][-1]), setup=(w1, c1), steps=(w - w1, c - c1), n=len(rows))


def engine_libcosim(case, stop):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    n = int(round(stop / H))

    def setup():
        ex = CosimExecution.from_ssp_file(str(case["ssp"]), step_size=round(H * 1e9))
        obs = CosimObserver.create_last_value()
        ex.add_observer(obs)
        return ex, obs

    (ex, obs), w1, c1 = timed(setup)
    _, w, c = timed(lambda: ex.step(n))
    idx = {s.name.decode(): s.index for s in ex.slave_infos()}
    vr = {v.name.decode(): v.reference for v in ex.slave_variables(idx["plant"])}["psi"]
    psi = obs.last_real_values(idx["plant"], [vr])[0]
    return dict(psi=float(psi), setup=(w1, c1), steps=(w, c), n=n)


def engine_ecos(case, stop):
    from ecospy import EcosSimulation

    n = int(round(stop / H))

    def setup():
        sim = EcosSimulation(ssp_path=str(case["ssp"]), step_size=H)
        if not sim.init(parameter_set=case["variant"]):
            raise RuntimeError("Ecos: init failed")
        return sim

    sim, w1, c1 = timed(setup)
    _, w, c = timed(lambda: sim.step(n))
    psi = sim.get_real("plant::psi")
    sim.terminate()
    sim.free()
    return dict(psi=float(psi), setup=(w1, c1), steps=(w, c), n=n)


def in_child(fn, case, stop):
    """``fn(case, stop)`` in a fresh child process, which exits (with every thread it started) before
    the next engine runs."""
    import concurrent.futures
    import multiprocessing

    with concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        return pool.submit(fn, case, stop).result()


def engine_monolithic(case, stop):
    from auvcosim.monolithic import simulate_heading

    rows, w, c = timed(lambda: simulate_heading(case["values"], stop_time=stop, step=H))
    return dict(psi=float(rows["plant.psi"][-1]), setup=(0.0, 0.0), steps=(w, c), n=len(rows) - 1)


def ecos_available() -> str | None:
    try:
        import ecospy  # noqa: F401
    except Exception as exc:  # noqa: BLE001 - ImportError, or OSError for a missing libtbb
        return f"{type(exc).__name__}: {exc}"
    return None


# ----------------------------------------------------------------------------- FMI call loops


EMPTY_FMU = textwrap.dedent("""
    from pythonfmu import Fmi2Causality, Fmi2Slave, Real


    class CLASSNAME(Fmi2Slave):
        \"\"\"NIN inputs, NOUT outputs, nothing computed: get/set index a list by value reference.\"\"\"

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self._v = [0.0] * (NIN + NOUT)
            for i in range(NIN):
                setattr(self, f"in{i}", 0.0)
                self.register_variable(Real(f"in{i}", causality=Fmi2Causality.input))
            for i in range(NOUT):
                setattr(self, f"out{i}", 0.0)
                self.register_variable(Real(f"out{i}", causality=Fmi2Causality.output))

        def get_real(self, vrs):
            v = self._v
            return [v[i] for i in vrs]

        def set_real(self, vrs, values):
            v = self._v
            for i, x in zip(vrs, values):
                v[i] = x

        def do_step(self, current_time, step_size):
            return True
""")

NOOP_C = """
int noop_values(void *c, const unsigned *vr, unsigned long n, void *v) { return 0; }
int noop_step(void *c, double t, double h, int flag) { return 0; }
"""

# the calls our master makes per macro step in the heading system (Gauss-Seidel schedule):
# component -> inputs and outputs by name, in the order of the schedule
HEADING_PORTS = {
    "plant": {"get": ["psi", "w", "beta"], "set": ["delta_r"]},
    "controller": {"set1": ["angle", "rate", "regressor"], "get": ["u"], "set2": ["delta", "du"]},
    "actuator": {"set": ["delta_r_cmd"], "get": ["delta_r", "du_r"]},
}
FMU_NAMES = {"plant": "AuvHeadingPlant", "actuator": "RudderActuator", "controller": "AttitudeController"}


class Loaded:
    """One FMU instance opened with fmpy, its functions taken the way our master takes them."""

    def __init__(
        self, fmu_path: Path, name: str, work: Path, hold_gil: bool, values: dict | None = None, fast: bool = True
    ):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.unz = extract(str(fmu_path), unzipdir=str(work / f"unz-{name}-{os.getpid()}-{id(self)}"))
        md = read_model_description(self.unz)
        self.vr = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
        self.inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        self.outputs = [v.name for v in md.modelVariables if v.causality == "output"]
        self.fmu = FMU2Slave(
            guid=md.guid, unzipDirectory=self.unz, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name
        )
        with fast_path(fast):
            self.fast = instantiate_traced(self.fmu)  # 1: the C layer took this instance for its fast path
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for k, v in (values or {}).items():
            ref, typ = self.vr[k]
            if typ == "Real":
                self.fmu.setReal([ref], [float(v)])
            elif typ in ("Integer", "Enumeration"):
                self.fmu.setInteger([ref], [int(v)])
            else:
                self.fmu.setBoolean([ref], [bool(v)])
        self.fmu.exitInitializationMode()
        # called as our master's compiled phases call them: function objects without argtypes, every
        # argument already a ctypes object of its exact C type (src/auvcosim/master/phases.py)
        self.c = ctypes.c_void_p(self.fmu.component)
        lib = (ctypes.PyDLL if hold_gil else ctypes.CDLL)(None, handle=self.fmu.dll._handle)
        self.fn = {}
        for f in ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep"):
            g = getattr(lib, f)
            g.restype = ctypes.c_int
            self.fn[f] = g

    def refs(self, names):
        return (ctypes.c_uint * len(names))(*[self.vr[n][0] for n in names])

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        self.fmu.freeLibrary()
        shutil.rmtree(self.unz, ignore_errors=True)


def heading_loop(fns: dict, refs: dict, n: int) -> tuple[float, float, float]:
    """The Gauss-Seidel calls of one macro step of the heading system, in a bare loop; (psi, wall, cpu).

    ``fns[comp]`` = (set, get, doStep, component handle); ``refs[comp][port]`` = value references.
    Values flow as in the system (plant -> controller -> actuator -> controller, plant).
    """
    ps, pg, pd, pc = fns["plant"]
    cs, cg, cd, cc = fns["controller"]
    as_, ag, ad, ac = fns["actuator"]
    p_out, p_in = refs["plant"]["get"], refs["plant"]["set"]
    c_in1, c_out, c_in2 = refs["controller"]["set1"], refs["controller"]["get"], refs["controller"]["set2"]
    a_in, a_out = refs["actuator"]["set"], refs["actuator"]["get"]
    n1, n2, n3 = ctypes.c_size_t(1), ctypes.c_size_t(2), ctypes.c_size_t(3)
    double, h = ctypes.c_double, ctypes.c_double(H)
    p_out_v, p_in_v = (ctypes.c_double * 3)(), (ctypes.c_double * 1)()
    c_in1_v, c_out_v, c_in2_v = (ctypes.c_double * 3)(), (ctypes.c_double * 1)(), (ctypes.c_double * 2)()
    a_in_v, a_out_v = (ctypes.c_double * 1)(), (ctypes.c_double * 2)()
    w, c = time.perf_counter(), time.process_time()
    for k in range(n):
        pg(pc, p_out, n3, p_out_v)
        c_in1_v[0], c_in1_v[1], c_in1_v[2] = p_out_v[0], p_out_v[1], p_out_v[2]
        cs(cc, c_in1, n3, c_in1_v)
        cg(cc, c_out, n1, c_out_v)
        a_in_v[0] = c_out_v[0]
        as_(ac, a_in, n1, a_in_v)
        ag(ac, a_out, n2, a_out_v)
        p_in_v[0] = a_out_v[0]
        ps(pc, p_in, n1, p_in_v)
        c_in2_v[0], c_in2_v[1] = a_out_v[0], a_out_v[1]
        cs(cc, c_in2, n2, c_in2_v)
        t = k * H
        pd(pc, double(t), h, 1)
        cd(cc, double(t), h, 1)
        ad(ac, double(t), h, 1)
    wall, cpu = time.perf_counter() - w, time.process_time() - c
    pg(pc, p_out, n3, p_out_v)
    return p_out_v[0], wall, cpu


def bare_loop(case, work, n, hold_gil=True, fast=True):
    """The loop on our three FMUs with the variant's parameters: the floor any master pays for them."""
    loaded = {
        comp: Loaded(case["fmus"] / f"{name}.fmu", comp, work, hold_gil, case["values"].get(comp), fast)
        for comp, name in FMU_NAMES.items()
    }
    try:
        fns = {k: (f.fn["fmi2SetReal"], f.fn["fmi2GetReal"], f.fn["fmi2DoStep"], f.c) for k, f in loaded.items()}
        refs = {k: {port: f.refs(names) for port, names in HEADING_PORTS[k].items()} for k, f in loaded.items()}
        return heading_loop(fns, refs, n)
    finally:
        for f in loaded.values():
            f.close()


def build_empty_fmus(case, work: Path) -> dict:
    """One empty pythonfmu FMU per component, with as many inputs and outputs as ours."""
    from pythonfmu.builder import FmuBuilder

    out = {}
    for comp, name in FMU_NAMES.items():
        probe = Loaded(case["fmus"] / f"{name}.fmu", f"probe-{comp}", work, True)
        n_in, n_out = len(probe.inputs), len(probe.outputs)
        probe.close()
        cls = f"BenchEmpty{comp.capitalize()}"
        folder = work / f"empty-{comp}"
        folder.mkdir(exist_ok=True)
        script = folder / f"bench_empty_{comp}.py"
        script.write_text(
            EMPTY_FMU.replace("CLASSNAME", cls).replace("NIN", str(n_in)).replace("NOUT", str(n_out)), "utf-8"
        )
        out[comp] = (Path(FmuBuilder.build_FMU(script, dest=work / "empty-fmus", project_files=[])), n_in, n_out)
    return out


def empty_refs(n_in: int, ports: dict) -> dict:
    """Value references of the empty FMU for the same widths: inputs 0.., outputs n_in.."""
    refs, i_in, i_out = {}, 0, n_in
    for port, names in ports.items():
        if port.startswith("set"):
            refs[port] = (ctypes.c_uint * len(names))(*range(i_in, i_in + len(names)))
            i_in += len(names)
        else:
            refs[port] = (ctypes.c_uint * len(names))(*range(i_out, i_out + len(names)))
            i_out += len(names)
    return refs


def empty_loop(empties, work, n):
    loaded = {comp: Loaded(path, f"empty-{comp}", work, True) for comp, (path, _, _) in empties.items()}
    try:
        fns = {k: (f.fn["fmi2SetReal"], f.fn["fmi2GetReal"], f.fn["fmi2DoStep"], f.c) for k, f in loaded.items()}
        refs = {k: empty_refs(empties[k][1], HEADING_PORTS[k]) for k in loaded}
        return heading_loop(fns, refs, n)
    finally:
        for f in loaded.values():
            f.close()


def noop_functions(work: Path):
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        return None
    (work / "noop.c").write_text(NOOP_C)
    lib_path = work / "libnoop.so"
    subprocess.run([cc, "-O2", "-shared", "-fPIC", "-o", str(lib_path), str(work / "noop.c")], check=True)
    lib = ctypes.PyDLL(str(lib_path))  # the same convention as ours for pythonfmu FMUs
    vals, step = lib.noop_values, lib.noop_step  # no argtypes: called as Loaded's functions are
    vals.restype = ctypes.c_int
    step.restype = ctypes.c_int
    return vals, step


def noop_loop(noop, n):
    vals, step = noop
    fns = {k: (vals, vals, step, ctypes.c_void_p(1)) for k in HEADING_PORTS}
    refs = {k: empty_refs(8, ports) for k, ports in HEADING_PORTS.items()}
    return heading_loop(fns, refs, n)


# ----------------------------------------------------------------------------- per FMU


def recorded_inputs(case, n):
    """Each component's connected inputs at every communication point of our Gauss-Seidel run."""
    from auvcosim.master import simulate

    names = [
        f"{comp}.{v}" for comp, ports in HEADING_PORTS.items() for p, vs in ports.items() if "set" in p for v in vs
    ]
    r = simulate(case["ssp"], case["variant"], stop_time=n * H, record=names)
    return {name: r[name] for name in names}


def replay(fmu: Loaded, ports: dict, refs: dict, inputs: dict | None, comp: str, n: int):
    """One FMU alone: per step the master's set/get calls on it (recorded inputs), then doStep; cpu s."""
    set_, get, do_step, c = fmu.fn["fmi2SetReal"], fmu.fn["fmi2GetReal"], fmu.fn["fmi2DoStep"], fmu.c
    plan = []  # per port: (is_set, refs, width, per-step value arrays or one output buffer)
    for port, names in ports.items():
        width = len(names)
        if port.startswith("set"):
            if inputs is None:
                per_step = [(ctypes.c_double * width)()] * n
            else:
                cols = [inputs[f"{comp}.{v}"] for v in names]
                per_step = [(ctypes.c_double * width)(*[float(col[k]) for col in cols]) for k in range(n)]
            plan.append((True, refs[port], ctypes.c_size_t(width), per_step))
        else:
            plan.append((False, refs[port], ctypes.c_size_t(width), (ctypes.c_double * width)()))
    calls = []
    for k in range(n):
        calls.append(tuple((set_ if s else get, r, w, v[k] if s else v) for s, r, w, v in plan))
    double, h = ctypes.c_double, ctypes.c_double(H)
    c0 = time.process_time()
    for k in range(n):
        for f, r, w, v in calls[k]:
            f(c, r, w, v)
        do_step(c, double(k * H), h, 1)
    return time.process_time() - c0


# ----------------------------------------------------------------------------- callgrind


CALLGRIND_CHILD = textwrap.dedent("""
    import os, sys
    sys.path.insert(0, SRC)
    from auvcosim.master import simulate
    simulate(SSP, VARIANT, stop_time=float(sys.argv[1]), record=["plant.psi"], call=sys.argv[2])
    sys.stdout.flush()
    os._exit(0)
""")


def callgrind(case, work: Path, n1: int, n2: int):
    """Instructions per macro step of our master, GIL held (PyDLL) vs released (CDLL)."""
    if shutil.which("valgrind") is None:
        print("  valgrind not found: skipped")
        return
    child = work / "callgrind_child.py"
    child.write_text(
        CALLGRIND_CHILD.replace("SRC", repr(str(ROOT / "src")))
        .replace("SSP", repr(str(case["ssp"])))
        .replace("VARIANT", repr(case["variant"]))
    )
    counts = {}
    for call in ("hold", "release"):
        for n in (n1, n2):
            out = work / f"cg.{call}.{n}.out"
            subprocess.run(
                [
                    "valgrind",
                    "--tool=callgrind",
                    f"--callgrind-out-file={out}",
                    sys.executable,
                    str(child),
                    repr(n * H),
                    call,
                ],
                check=True,
                capture_output=True,
            )
            total = None
            for line in out.read_text().splitlines():
                if line.startswith("summary:") or line.startswith("totals:"):
                    total = int(line.split()[1])
            counts[(call, n)] = total
    per = {call: (counts[(call, n2)] - counts[(call, n1)]) / (n2 - n1) for call in ("hold", "release")}
    print(f"  instructions per macro step (from {n1} and {n2} steps):")
    print(f"    PyDLL, GIL kept across the calls (default for pythonfmu FMUs) {per['hold']:12.0f}")
    print(f"    CDLL, GIL released and re-acquired around each call          {per['release']:12.0f}")
    print(f"    CDLL / PyDLL                                                  {per['release'] / per['hold']:12.3f}")


# ----------------------------------------------------------------------------- report


def us(x, n):
    return 1e6 * x / n


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop-time", type=float, default=20.0, help="[s] horizon of each engine run (default 20)")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default 5)")
    ap.add_argument("--replay-steps", type=int, default=20000, help="macro steps of the per-FMU and loop figures")
    ap.add_argument("--skip", nargs="*", default=[], choices=["fmpy", "libcosim", "ecos", "jacobi", "fastoff"])
    ap.add_argument("--callgrind", action="store_true", help="also count instructions: PyDLL vs CDLL")
    args = ap.parse_args()
    from auvcosim.systems.heading import DEFAULT_VARIANT

    tmp = Path(tempfile.mkdtemp(prefix="auvcosim_bench_"))
    try:
        run(args, tmp, DEFAULT_VARIANT)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def run(args, tmp: Path, variant: str):
    import fmpy

    case = make_case(tmp, variant)
    stop, n = args.stop_time, int(round(args.stop_time / H))
    print(f"heading system, variant {variant}, {stop:g} s at 1 ms = {n} macro steps, 3 FMUs, {args.rounds} rounds")
    print(f"machine: {os.cpu_count()} cores, Python {sys.version.split()[0]}, fmpy {fmpy.__version__}")

    engines = {"ours, Gauss-Seidel": lambda: engine_ours(case, stop, "gauss-seidel")}
    if "fastoff" not in args.skip:
        engines["ours, fast path off"] = lambda: engine_ours(case, stop, "gauss-seidel", fast=False)
    if "jacobi" not in args.skip:
        engines["ours, Jacobi"] = lambda: engine_ours(case, stop, "jacobi")
    if "fmpy" not in args.skip:
        engines["fmpy simulate_ssp"] = lambda: engine_fmpy(case, stop)
    if "libcosim" not in args.skip:
        engines["libcosim"] = lambda: in_child(engine_libcosim, case, stop)
    if "ecos" not in args.skip:
        why = ecos_available()
        if why is None:
            engines["Ecos"] = lambda: in_child(engine_ecos, case, stop)
        else:
            print(f"Ecos: not available ({why}); install with 'pip install ecospy' (needs libtbb12)")
    engines["monolithic reference"] = lambda: engine_monolithic(case, stop)

    results: dict[str, list[dict]] = {k: [] for k in engines}
    for _ in range(args.rounds):
        for name, fn in engines.items():
            results[name].append(fn())

    print("\nsame case: final psi [rad] of each engine")
    for name, rs in results.items():
        print(f"  {name:<22s} {rs[0]['psi']:.17g}   ({rs[0]['n']} steps)")

    def stat(rs, key, i):
        values = [r[key][i] for r in rs]
        return min(values), statistics.median(values)

    print("\nper macro step [us], stepping only (min / median over rounds); start-up [s] (median)")
    print(f"  {'engine':<22s} {'CPU min':>9s} {'CPU med':>9s} {'wall min':>9s} {'wall med':>9s} {'start-up':>9s}")
    for name, rs in results.items():
        cmin, cmed = stat(rs, "steps", 1)
        wmin, wmed = stat(rs, "steps", 0)
        _, smed = stat(rs, "setup", 0)
        k = rs[0]["n"]
        print(f"  {name:<22s} {us(cmin, k):9.1f} {us(cmed, k):9.1f} {us(wmin, k):9.1f} {us(wmed, k):9.1f} {smed:9.3f}")
    ours_cpu = stat(results["ours, Gauss-Seidel"], "steps", 1)[1] / n
    print("\nratios of the median stepping CPU time per macro step (higher = ours faster)")
    for name, target in (
        ("fmpy simulate_ssp", 3),
        ("libcosim", 5),
        ("Ecos", None),
        ("ours, Jacobi", None),
        ("ours, fast path off", None),
    ):
        if name in results:
            theirs = stat(results[name], "steps", 1)[1] / results[name][0]["n"]
            goal = f"   (target >= {target}x)" if target else ""
            print(f"  {name + ' / ours':<30s} {theirs / ours_cpu:6.2f}x{goal}")
    mono = stat(results["monolithic reference"], "steps", 1)[1] / n
    print(f"  {'ours / monolithic':<30s} {ours_cpu / mono:6.2f}x")

    t = results["ours, Gauss-Seidel"][0]["timing"]
    tims = [r["timing"] for r in results["ours, Gauss-Seidel"]]
    print("\nstart-up of ours [s] (median over rounds)")
    for key, label in (
        ("load_s", "load: open .ssp, extract and read 3 FMUs"),
        ("instantiate_s", "instantiate 3 FMUs"),
        ("initialize_s", "initialize (setup, parameters, propagation)"),
    ):
        if key in t:
            print(f"  {label:<46s} {statistics.median(x[key] for x in tims):7.3f}")

    # ---- per FMU and decomposition
    m = args.replay_steps
    work = tmp / "work"
    work.mkdir()
    print(f"\nper FMU step, alone, the master's calls on it in this system (CPU us, {m} steps, {args.rounds} rounds)")
    inputs = recorded_inputs(case, m)
    empties = build_empty_fmus(case, work)
    ours_fmu: dict[str, list[float]] = {k: [] for k in FMU_NAMES}
    off_fmu: dict[str, list[float]] = {k: [] for k in FMU_NAMES}
    empty_fmu: dict[str, list[float]] = {k: [] for k in FMU_NAMES}
    flags = {}
    for _ in range(args.rounds):
        for comp, name in FMU_NAMES.items():
            for fast, into in ((True, ours_fmu), (False, off_fmu)):
                f = Loaded(case["fmus"] / f"{name}.fmu", comp, work, True, case["values"].get(comp), fast)
                flags[(comp, fast)] = f.fast
                refs = {p: f.refs(v) for p, v in HEADING_PORTS[comp].items()}
                into[comp].append(replay(f, HEADING_PORTS[comp], refs, inputs, comp, m))
                f.close()
            path, n_in, _ = empties[comp]
            e = Loaded(path, f"empty-{comp}", work, True)
            empty_fmu[comp].append(replay(e, HEADING_PORTS[comp], empty_refs(n_in, HEADING_PORTS[comp]), None, comp, m))
            e.close()
    print(
        f"  {'FMU':<20s} {'calls/step':<22s} {'ours min/med':>14s} {'empty min/med':>14s} {'ratio':>6s}"
        f" {'fast':>4s} {'off med':>8s} {'ratio':>6s}"
    )
    for comp, name in FMU_NAMES.items():
        ports = HEADING_PORTS[comp]
        width = " ".join(f"{'set' if p.startswith('set') else 'get'} {len(v)}" for p, v in ports.items()) + " step"
        o = (us(min(ours_fmu[comp]), m), us(statistics.median(ours_fmu[comp]), m))
        e = (us(min(empty_fmu[comp]), m), us(statistics.median(empty_fmu[comp]), m))
        off = us(statistics.median(off_fmu[comp]), m)
        print(
            f"  {name:<20s} {width:<22s} {o[0]:6.1f} /{o[1]:6.1f} {e[0]:6.1f} /{e[1]:6.1f} {o[1] / e[1]:5.2f}x"
            f" {flags[(comp, True)]:4d} {off:8.1f} {off / e[1]:5.2f}x"
        )
    print("  (empty: a pythonfmu FMU with as many inputs/outputs as ours, get/set indexing a list; target <= 2x;")
    print("   fast = 1: ours on the C layer's fast path; off: the same FMU with AUVCOSIM_FMU_FAST=0, methods by name)")

    noop = noop_functions(work)
    loops: dict[str, list[float]] = {
        "bare": [],
        "bare_off": [],
        "empty": [],
        "noop": [],
        "ours": [],
        "model": [],
        "bare_cdll": [],
    }
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bench_fmu_step  # the per-FMU benchmark's pure-model loops

    model_cases = bench_fmu_step.cases()
    model_runs = [bench_fmu_step.model_loop(name, *model_cases[name]) for name in FMU_NAMES.values()]
    psi_bare = psi_off = None
    for _ in range(args.rounds):
        psi_bare, _, c = bare_loop(case, work, m, hold_gil=True)
        loops["bare"].append(c)
        psi_off, _, c = bare_loop(case, work, m, hold_gil=True, fast=False)
        loops["bare_off"].append(c)
        _, _, c = bare_loop(case, work, m, hold_gil=False)
        loops["bare_cdll"].append(c)
        loops["empty"].append(empty_loop(empties, work, m)[2])
        if noop is not None:
            loops["noop"].append(noop_loop(noop, m)[2])
        loops["ours"].append(engine_ours(case, m * H, "gauss-seidel")["steps"][1])
        loops["model"].append(sum(run(m) for run in model_runs))
    med = {k: us(statistics.median(v), m) if v else float("nan") for k, v in loops.items()}
    print(
        f"\ndecomposition of one macro step of ours (Gauss-Seidel), CPU us, median of {args.rounds} rounds of {m} steps"
    )
    parts = [
        ("model equations (pure models, the FMUs' calls)", med["model"]),
        ("FMU layer: C layer + glue (bare - no-op C - model)", med["bare"] - med["noop"] - med["model"]),
        ("ctypes calls (10 + 3 doStep, no-op C)", med["noop"]),
        ("master loop (ours - bare FMI loop)", med["ours"] - med["bare"]),
    ]
    for label, value in parts:
        print(f"  {label:<50s} {value:7.2f}   {100 * value / med['ours']:5.1f} %")
    print(f"  {'total (ours)':<50s} {med['ours']:7.2f}")
    same = "identical" if psi_bare == inputs["controller.angle"][-1] else "DIFFERENT"
    print(f"  bare FMI loop, final psi {psi_bare:.17g}: {same} to ours (the same calls on the same FMUs)")
    same_off = "identical" if psi_off == psi_bare else "DIFFERENT"
    print(
        f"  for comparison: bare loop with the fast path off {med['bare_off']:.2f} us (final psi {same_off}), "
        f"fast path saves {med['bare_off'] - med['bare']:.2f} us per macro step;"
    )
    print(
        f"  pythonfmu's wrapper alone (empty FMUs - no-op C) {med['empty'] - med['noop']:.2f} us, "
        f"empty FMUs loop {med['empty']:.2f} us"
    )
    print(f"  master's own share of a step: {100 * (med['ours'] - med['bare']) / med['ours']:.1f} %   (target <= 5 %)")
    print(
        f"  calling convention, bare loop: PyDLL {med['bare']:.2f} us, CDLL {med['bare_cdll']:.2f} us per macro step "
        f"(CDLL/PyDLL {med['bare_cdll'] / med['bare']:.3f})"
    )

    if args.callgrind:
        print("\ncallgrind (valgrind --tool=callgrind), our master on this case")
        callgrind(case, work, 500, 2500)


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    os._exit(0)  # skip pythonfmu's faulty exit handler (see auvcosim.cli.entry)
