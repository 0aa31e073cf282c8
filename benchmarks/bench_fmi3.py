#!/usr/bin/env python3
"""Benchmark: the cost of one FMU step, FMI 3.0 FMUs beside FMI 2.0 ones and an empty FMU of each kind.

Per FMU: set every Float64/Real input, ``doStep`` and get every Float64/Real output through fmpy's
raw ctypes functions (what any master pays per component and communication step), with the FMU's
default parameters and a 1 ms step. The FMUs:

* our five FMI 2.0 FMUs (``build_fmus.py --fmi 2``) and their FMI 3.0 twins (``--fmi 3``, the same
  models served through ``auvcosim.fmi3.adapter``), each fed the same input sequence;
* ``EmptyController3``: our FMI 3.0 adapter with the controller's width (6 in, 17 out) and no model;
* an empty FMU of each kind built by the library alone, same width: pythonfmu (FMI 2.0) and
  pythonfmu3 (FMI 3.0) with their own variable registration (the floor of each library).

Measured as process CPU time (``time.process_time``) in interleaved rounds: each round steps every
FMU ``--steps`` times, and the figure of an FMU is its median over ``--rounds`` rounds, so a load
change on the shared machine hits every FMU alike. Each line also prints the FMU's first output
after the last step (the same case for both versions of a model: the two values must agree).
Prints figures only; asserts nothing.

    python benchmarks/bench_fmi3.py [--steps 5000] [--rounds 5]
"""

import argparse
import ctypes
import os
import statistics
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

EMPTY2 = textwrap.dedent(
    """
    from pythonfmu import Fmi2Slave, Fmi2Causality, Real

    class Empty2(Fmi2Slave):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            for i in range(6):
                setattr(self, f"in{i}", 0.0)
                self.register_variable(Real(f"in{i}", causality=Fmi2Causality.input))
            for i in range(17):
                setattr(self, f"out{i}", 0.0)
                self.register_variable(Real(f"out{i}", causality=Fmi2Causality.output))

        def do_step(self, t, h):
            return True
    """
)
EMPTY3 = textwrap.dedent(
    """
    from pythonfmu3 import Fmi3Slave, Fmi3Causality, Fmi3Variability, Float64

    class Empty3(Fmi3Slave):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.time = 0.0
            self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                           variability=Fmi3Variability.continuous))
            for i in range(6):
                setattr(self, f"in{i}", 0.0)
                self.register_variable(Float64(f"in{i}", causality=Fmi3Causality.input,
                                               variability=Fmi3Variability.continuous, start=0.0))
            for i in range(17):
                setattr(self, f"out{i}", 0.0)
                self.register_variable(Float64(f"out{i}", causality=Fmi3Causality.output,
                                               variability=Fmi3Variability.continuous))

        def do_step(self, t, h):
            return True
    """
)


class Stepper:
    """One instance of an FMU and its raw set/doStep/get loop (FMI 2.0 or 3.0)."""

    H = 1e-3

    def __init__(self, label, fmu_path, unzip_root):
        from fmpy import extract, read_model_description

        self.label = label
        # a plain folder name: pythonfmu 0.7 fails on (and then crashes after) some characters in
        # the resource URI, such as parentheses
        folder = "".join(ch if ch.isalnum() else "_" for ch in label)
        unz = extract(str(fmu_path), unzipdir=str(Path(unzip_root) / folder))
        md = read_model_description(unz)
        self.version = md.fmiVersion
        real = ("Real", "Float64")

        def size(v):
            n = 1
            for d in getattr(v, "shape", ()) or ():
                n *= d
            return n

        ins = [v for v in md.modelVariables if v.causality == "input" and v.type in real]
        outs = [v for v in md.modelVariables if v.causality == "output" and v.type in real]
        self.n_in, self.n_out = sum(map(size, ins)), sum(map(size, outs))
        self.vin = (ctypes.c_uint * len(ins))(*[v.valueReference for v in ins])
        self.vout = (ctypes.c_uint * len(outs))(*[v.valueReference for v in outs])
        self.bin = (ctypes.c_double * self.n_in)()
        self.bout = (ctypes.c_double * self.n_out)()
        kw = dict(
            guid=md.guid, unzipDirectory=unz, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench"
        )
        if self.version == "2.0":
            from fmpy.fmi2 import FMU2Slave

            self.fmu = FMU2Slave(**kw)
            self.fmu.instantiate()
            self.fmu.setupExperiment(startTime=0.0)
        else:
            from fmpy.fmi3 import FMU3Slave

            self.fmu = FMU3Slave(**kw)
            self.fmu.instantiate()
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.k = 0

    def run(self, steps):
        """Step ``steps`` times; returns the process CPU seconds spent."""
        c, vin, vout, bin_, bout, h = self.fmu.component, self.vin, self.vout, self.bin, self.bout, self.H
        nvi, nvo, ni, no = len(vin), len(vout), self.n_in, self.n_out
        k0 = self.k
        if self.version == "2.0":
            set_, step, get = self.fmu.fmi2SetReal, self.fmu.fmi2DoStep, self.fmu.fmi2GetReal
            t0 = time.process_time()
            for k in range(k0, k0 + steps):
                if ni:
                    bin_[0] = 1e-3 * (k % 100)
                    set_(c, vin, nvi, bin_)
                step(c, k * h, h, 1)
                get(c, vout, nvo, bout)
            dt = time.process_time() - t0
        else:
            set_, step, get = self.fmu.fmi3SetFloat64, self.fmu.fmi3DoStep, self.fmu.fmi3GetFloat64
            ev, term, early, last = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()
            refs = ctypes.byref(ev), ctypes.byref(term), ctypes.byref(early), ctypes.byref(last)
            t0 = time.process_time()
            for k in range(k0, k0 + steps):
                if ni:
                    bin_[0] = 1e-3 * (k % 100)
                    set_(c, vin, nvi, bin_, ni)
                step(c, k * h, h, True, *refs)
                get(c, vout, nvo, bout, no)
            dt = time.process_time() - t0
        self.k = k0 + steps
        return dt


def build(tmp):
    """{label: .fmu path} of every FMU measured."""
    from pythonfmu.builder import FmuBuilder as Builder2
    from pythonfmu3 import FmuBuilder as Builder3

    from auvcosim.build import FMU_SOURCES, build_all
    from auvcosim.build3 import FMU3_SOURCES, build_all3, build_fmu3

    fmus = {}
    built2 = build_all(tmp / "fmus", log=lambda *a: None)
    for name in FMU_SOURCES:
        fmus[f"{name} (FMI 2.0)"] = built2[name].path
    built3 = build_all3(tmp / "fmus3", log=lambda *a: None)
    for name in FMU3_SOURCES:
        fmus[f"{name} (FMI 3.0)"] = built3[name].path
    fmus["EmptyController3 (FMI 3.0, our adapter)"] = build_fmu3("EmptyController3", tmp / "fmus3").path
    for label, text, builder in (("pythonfmu", EMPTY2, Builder2), ("pythonfmu3", EMPTY3, Builder3)):
        src = tmp / f"empty_{label}"
        src.mkdir()
        script = src / ("Empty2.py" if label == "pythonfmu" else "Empty3.py")
        script.write_text(text)
        fmus[f"empty {label} FMU ({'FMI 2.0' if label == 'pythonfmu' else 'FMI 3.0'})"] = builder.build_FMU(
            script, dest=tmp / f"out_{label}"
        )
    return fmus


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000, help="steps per FMU and round (default 5000)")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default 5)")
    args = parser.parse_args(argv)
    import fmpy
    import pythonfmu
    import pythonfmu3

    print(
        f"CPython {sys.version.split()[0]}, fmpy {fmpy.__version__}, pythonfmu {pythonfmu.__version__}, "
        f"pythonfmu3 {pythonfmu3.__version__}; {args.rounds} rounds x {args.steps} steps, 1 ms steps"
    )
    with tempfile.TemporaryDirectory(prefix="auvcosim_bench_fmi3_") as tmp:
        tmp = Path(tmp)
        steppers = [Stepper(label, path, tmp / "unzip") for label, path in build(tmp).items()]
        times = {s.label: [] for s in steppers}
        for s in steppers:  # warm-up: imports, first allocations
            s.run(200)
        for _ in range(args.rounds):
            for s in steppers:
                times[s.label].append(s.run(args.steps))
        per = {label: 1e6 * statistics.median(t) / args.steps for label, t in times.items()}
        floor2 = per["empty pythonfmu FMU (FMI 2.0)"]
        floor3 = per["empty pythonfmu3 FMU (FMI 3.0)"]
        print("per FMU step: set all Real/Float64 inputs + doStep + get all outputs (median CPU time of the rounds)")
        print(f"  {'FMU':44s} {'in':>3s} {'out':>3s} {'us/step':>8s} {'x empty of its kind':>20s}  first output, end")
        for s in steppers:
            floor = floor2 if s.version == "2.0" else floor3
            print(
                f"  {s.label:44s} {s.n_in:3d} {s.n_out:3d} {per[s.label]:8.1f} {per[s.label] / floor:20.2f}"
                f"  {s.bout[0]!r}"
            )
        print(f"  empty pythonfmu3 / empty pythonfmu: {floor3 / floor2:.2f}x")
        ours = per["EmptyController3 (FMI 3.0, our adapter)"]
        print(f"  our FMI 3.0 adapter (empty) / empty pythonfmu3: {ours / floor3:.2f}x")
        for s in steppers:
            if s.version == "3.0" and s.label.endswith("(FMI 3.0)"):
                twin = s.label.replace("(FMI 3.0)", "(FMI 2.0)")
                if twin in per:
                    print(f"  {s.label}: {per[s.label] / per[twin]:.2f}x its FMI 2.0 twin")
        for s in steppers:
            s.fmu.terminate()
            s.fmu.freeInstance()
    sys.stdout.flush()
    # pythonfmu's and pythonfmu3's libraries read freed memory at exit (docs/fmi3.md): leave at once
    os._exit(0)


if __name__ == "__main__":
    main()
