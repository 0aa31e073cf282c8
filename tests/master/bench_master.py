"""Measure the master's cost per FMU step (not a test; run by hand).

    python tests/master/bench_master.py [n_steps]

Runs the 3-FMU chain ramp -> gain -> integrator for n_steps (default 10^5)
with each algorithm and prints microseconds per FMU step, next to the cost
of the bare ctypes calls on one FMU.

If a C compiler is available it then repeats the runs with every FMI call of
the hot loop replaced by a no-op C function (same ctypes signatures), and
compares with a bare loop making the same calls: the difference is the
master's own Python overhead per FMU step.
"""

import ctypes
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1] / "src"))
sys.path.insert(0, str(HERE))

from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from master_support import build_fixture_fmus, chain_system  # noqa: E402

from auvcosim.master import loops, phases, simulate  # noqa: E402


def bare_calls(fmu_path: Path, n: int) -> dict:
    """us per raw ctypes call (fmi2SetReal, fmi2GetReal, fmi2DoStep) on the gain FMU, no master."""
    folder = extract(str(fmu_path))
    md = read_model_description(folder)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    c, dll = fmu.component, fmu.dll
    vin, xin = (ctypes.c_uint * 1)(1), (ctypes.c_double * 1)(1.0)
    vout, xout = (ctypes.c_uint * 1)(2), (ctypes.c_double * 1)()
    set_real, get_real, do_step = dll.fmi2SetReal, dll.fmi2GetReal, dll.fmi2DoStep
    cost = {}
    t0 = time.perf_counter()
    for _ in range(n):
        set_real(c, vin, 1, xin)
    cost["set"] = (time.perf_counter() - t0) / n * 1e6
    t0 = time.perf_counter()
    for _ in range(n):
        get_real(c, vout, 1, xout)
    cost["get"] = (time.perf_counter() - t0) / n * 1e6
    t0 = time.perf_counter()
    for k in range(n):
        do_step(c, k * 1e-3, 1e-3, 1)
    cost["step"] = (time.perf_counter() - t0) / n * 1e6
    fmu.terminate()
    fmu.freeInstance()
    return cost


def main(n_steps: int = 100_000) -> None:
    work = Path(tempfile.mkdtemp(prefix="bench-master-"))
    fmus = build_fixture_fmus(work / "fmus")
    ssp = chain_system(work / "chain", fmus, stop=n_steps * 1e-3, step=1e-3, ssp=True)
    cost = bare_calls(fmus["mfx_gain"], n_steps)
    print("bare ctypes calls on one pythonfmu FMU: " + ", ".join(f"{k} {v:.2f} us" for k, v in cost.items()))
    for algorithm in ("gauss-seidel", "jacobi"):
        for record in (["int.x"], None):
            t0 = time.perf_counter()
            r = simulate(ssp, algorithm=algorithm, record=record)
            elapsed = time.perf_counter() - t0
            label = "all 9 variables" if record is None else "1 variable"
            print(
                f"{algorithm:12s} recording {label:15s}: {elapsed:5.2f} s for {n_steps} steps x 3 FMUs = "
                f"{elapsed / n_steps / 3 * 1e6:.2f} us per FMU step ({len(r)} rows)"
            )
    stubbed(ssp, n_steps, work)


NOOP_C = """
int noop_values(void *c, const unsigned *vr, unsigned long n, void *v) { return 0; }
int noop_step(void *c, double t, double h, int flag) { return 0; }
"""


def stubbed(ssp: Path, n_steps: int, work: Path) -> None:
    """Master overhead with no-op FMI calls (patches the loops and phases: a measurement only)."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        print("no C compiler: skipping the no-op measurement")
        return
    (work / "noop.c").write_text(NOOP_C)
    lib = work / "libnoop.so"
    subprocess.run([cc, "-O2", "-shared", "-fPIC", "-o", str(lib), str(work / "noop.c")], check=True)
    noop = ctypes.CDLL(str(lib))
    F = ctypes.CFUNCTYPE
    vp, u, sz = ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t
    addr_v = ctypes.cast(noop.noop_values, vp).value
    stubs = {
        fam: F(ctypes.c_int, vp, u, sz, ctypes.POINTER(ct))(addr_v)
        for fam, ct in (("Real", ctypes.c_double), ("Integer", ctypes.c_int), ("Boolean", ctypes.c_int))
    }
    step = F(ctypes.c_int, vp, ctypes.c_double, ctypes.c_double, ctypes.c_int)(ctypes.cast(noop.noop_step, vp).value)

    phases_cls = phases.Phases
    originals = {"loops": (loops.gauss_seidel, loops.jacobi), "phases": (phases_cls.gauss_seidel, phases_cls.jacobi)}

    def with_stubs(loop):
        def run(plan, run_phases, *rest):
            for slot in run_phases.slots:
                for ch in slot.gets + slot.sets:
                    ch.get = ch.set = stubs[ch.family]
                    ch.get_hot = ch.set_hot = None  # the stubs take the declared types
            return loop(plan, run_phases, *rest)

        return run

    def stub_steps(ops):
        return tuple((name, c, step, dt, None) for name, c, _, dt, _hot in ops)

    gs_phase, jacobi_phase = originals["phases"]
    loops.gauss_seidel, loops.jacobi = (with_stubs(f) for f in originals["loops"])
    phases_cls.gauss_seidel = lambda self, k: (lambda c, s: (c, stub_steps(s)))(*gs_phase(self, k))
    phases_cls.jacobi = lambda self, k: (lambda s, c: (stub_steps(s), c))(*jacobi_phase(self, k))
    try:
        for algorithm in ("gauss-seidel", "jacobi"):
            t0 = time.perf_counter()
            simulate(ssp, algorithm=algorithm, record=["int.x"])
            elapsed = time.perf_counter() - t0
            print(f"{algorithm:12s} with no-op FMI calls: {elapsed / n_steps / 3 * 1e6:.2f} us per FMU step")
    finally:
        loops.gauss_seidel, loops.jacobi = originals["loops"]
        phases_cls.gauss_seidel, phases_cls.jacobi = originals["phases"]
    vr, val = (ctypes.c_uint * 1)(1), (ctypes.c_double * 1)()
    real = stubs["Real"]
    t0 = time.perf_counter()
    for k in range(n_steps):  # the same 2 sets, 3 gets and 3 doSteps per macro step, nothing else
        real(1, vr, 1, val)
        real(1, vr, 1, val)
        real(1, vr, 1, val)
        real(1, vr, 1, val)
        real(1, vr, 1, val)
        t = k * 1e-3
        step(1, t, 1e-3, 1)
        step(1, t, 1e-3, 1)
        step(1, t, 1e-3, 1)
    elapsed = time.perf_counter() - t0
    print(
        f"bare loop of the same no-op calls : {elapsed / n_steps / 3 * 1e6:.2f} us per FMU step "
        "(the difference is the master's own overhead)"
    )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100_000)
