#!/usr/bin/env python3
"""Benchmark: the cost of one FMU step of each of our FMUs beside an empty pythonfmu FMU.

For every FMU, a raw ctypes loop makes exactly the FMI calls a system makes on it per
communication step (the set and get calls of our master's Gauss-Seidel schedule for the heading
or the climb system, then fmi2DoStep), with inputs that change at every step. Beside it runs an
*empty* pythonfmu FMU of the same width: the same sequence of calls with the same numbers of
values, where get/set are the leanest Python possible (a list index per value) and doStep does
nothing. The ratio of the two is the figure that matters (target: <= 2x for every FMU). The pure
model's own work for the same inputs (no FMI at all) is timed too, so that

    ours - model  =  what the FMU interface costs ours per step (ctypes, the C layer, the glue of
                     src/auvcosim/fmi/base.py), to be read beside "empty", what pythonfmu's interface
                     costs a model that does nothing (the empty FMU is not ours: no fast path).

The calls are made as our master's compiled phases make them (src/auvcosim/master/phases.py):
``ctypes.PyDLL`` function objects without argtypes, every argument a ctypes object of its C type.

Each of our FMUs is timed twice, in the same rounds: on the C layer's fast path (the default:
fmi2DoStep and fmi2Get/SetReal read and write the Python instance's values directly, see
src/auvcosim/native/fmi/backend_python.c) and with ``AUVCOSIM_FMU_FAST=0`` at instantiation (the
layer calls the instance's do_step / get_real / set_real by name, as pythonfmu's C++ wrapper
did); "fast" says which path the instance took.

    python benchmarks/bench_fmu_step.py [--steps 4000] [--rounds 7] [--fmus NAME ...] [--baseline DIR]

``--baseline DIR`` also times the FMUs built in DIR (e.g. from an older commit: ``git worktree`` or
``git archive`` it, then ``python build_fmus.py --out X`` there and pass ``X/fmus``) in the same
interleaved rounds, so a before/after comparison shares one machine load.

Measured as process CPU time (``time.process_time``) in interleaved rounds: each round runs every
FMU, its empty twin and its model loop once, so a busy neighbour on the shared machine slows all
three alike. Prints figures; asserts nothing.
"""

import argparse
import ctypes
import math
import os
import statistics
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from fmu_probe import fast_path, instantiate_traced

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

# The empty FMU: n_in inputs, n_out outputs, values in one list indexed by value reference.
EMPTY_FMU = textwrap.dedent("""
    from pythonfmu import Fmi2Causality, Fmi2Slave, Real

    NIN, NOUT = {n_in}, {n_out}


    class {cls}(Fmi2Slave):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self._v = [0.0] * (NIN + NOUT)
            for i in range(NIN + NOUT):
                name = f"in{{i}}" if i < NIN else f"out{{i - NIN}}"
                setattr(self, name, 0.0)
                causality = Fmi2Causality.input if i < NIN else Fmi2Causality.output
                self.register_variable(Real(name, causality=causality))

        def set_real(self, vrs, values):
            v = self._v
            for i, x in zip(vrs, values):
                v[i] = x

        def get_real(self, vrs):
            v = self._v
            return [v[i] for i in vrs]

        def do_step(self, t, h):
            return True
""")


def heading_params():
    from auvcosim.models import params as P
    from auvcosim.systems.heading import DEFAULT_VARIANT, variant_parameters

    _, reading, law, mode, sw = {v[0]: v for v in P.variants()}[DEFAULT_VARIANT]
    return variant_parameters(reading, law, mode, sw)


def climb_params():
    from auvcosim.systems.climb import DEFAULT_VARIANT, variant_parameters

    return variant_parameters(DEFAULT_VARIANT)


# FMU -> (parameters, communication step [s], call sequence). A call is ("set", names) or
# ("get", names); the sequence is what our master's Gauss-Seidel schedule makes on this FMU in the
# heading system (plant, actuator, controller) or the climb system (6-DOF plant, guidance).
def cases():
    hp, cp = heading_params(), climb_params()
    return {
        "AuvHeadingPlant": (hp["plant"], 1e-3, [("get", ["psi", "w", "beta"]), ("set", ["delta_r"])]),
        "RudderActuator": (hp["actuator"], 1e-3, [("set", ["delta_r_cmd"]), ("get", ["delta_r", "du_r"])]),
        "AttitudeController": (
            hp["controller"],
            1e-3,
            [("set", ["angle", "rate", "regressor"]), ("get", ["u"]), ("set", ["delta", "du"])],
        ),
        "Auv6DofPlant": (
            {},
            1e-3,
            [
                ("get", ["y", "y_dot", "psi", "theta", "phi", "wx", "wy", "wz", "alpha", "beta"]),
                ("set", ["delta_r", "delta_e", "delta_d"]),
            ],
        ),
        "ClimbGuidance": (
            cp["guidance"],
            0.1,
            [
                ("set", ["y", "y_dot", "omega_z", "phi", "omega_x", "theta"]),
                ("get", ["theta_setpoint", "psi_setpoint"]),
                ("set", ["u_pitch", "u_yaw"]),
                ("get", ["delta_e_cmd", "delta_r_cmd", "delta_d_cmd"]),
            ],
        ),
    }


def _input_value(k, j):
    """A small input that changes at every step (so no output can be reused across steps) [SI]."""
    return 1e-3 * math.sin(1e-3 * k + 0.7 * j)


class Runner:
    """One instantiated FMU and its call sequence as ctypes arrays."""

    def __init__(self, unzipdir, name, params, step, calls, vr_of=None, skip_unknown=False, fast=True):
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave

        md = read_model_description(unzipdir)
        vars_ = {v.name: v for v in md.modelVariables}
        self.fmu = FMU2Slave(
            guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name
        )
        with fast_path(fast):
            self.fast = instantiate_traced(self.fmu)  # 1: the C layer took this instance for its fast path
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for k, v in params.items():
            if skip_unknown and k not in vars_:  # a baseline build older than the parameter
                continue
            var = vars_[k]
            if var.type == "Real":
                self.fmu.setReal([var.valueReference], [float(v)])
            elif var.type == "Integer":
                self.fmu.setInteger([var.valueReference], [int(v)])
            else:
                self.fmu.setBoolean([var.valueReference], [bool(v)])
        self.fmu.exitInitializationMode()
        dll = ctypes.PyDLL(None, handle=self.fmu.dll._handle)  # our master's convention (module docstring)
        for f in ("fmi2DoStep", "fmi2SetReal", "fmi2GetReal"):
            getattr(dll, f).restype = ctypes.c_int
        self.c = ctypes.c_void_p(self.fmu.component)
        self.step_size = step
        self.do_step = dll.fmi2DoStep
        self.ops = []
        j = 0
        for kind, names in calls:
            refs = [vr_of(kind, names, i) if vr_of else vars_[n].valueReference for i, n in enumerate(names)]
            vr = (ctypes.c_uint * len(refs))(*refs)
            buf = (ctypes.c_double * len(refs))()
            fn = dll.fmi2SetReal if kind == "set" else dll.fmi2GetReal
            self.ops.append((kind == "set", fn, vr, len(refs), buf, j, ctypes.c_size_t(len(refs))))
            if kind == "set":
                j += len(refs)
        self.k = 0

    def run(self, steps):
        """``steps`` communication steps; returns the process CPU time [s]."""
        ops, c, do_step, h = self.ops, self.c, self.do_step, self.step_size
        double, hc = ctypes.c_double, ctypes.c_double(h)
        k0 = self.k
        t0 = time.process_time()
        for k in range(k0, k0 + steps):
            for is_set, fn, vr, n, buf, j, nc in ops:
                if is_set:
                    for i in range(n):
                        buf[i] = _input_value(k, j + i)
                fn(c, vr, nc, buf)
            if do_step(c, double(k * h), hc, 1) != 0:
                raise RuntimeError(f"fmi2DoStep failed at step {k}")
        dt = time.process_time() - t0
        self.k = k0 + steps
        return dt

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def model_loop(name, params, step, calls):
    """A closure running the pure model the FMU wraps, with the calls the FMU makes on it per step
    (the unchecked ``advance`` after the glue's one input check, ``output_values``), no FMI."""
    from auvcosim.models import actuator as A
    from auvcosim.models import controller as C
    from auvcosim.models import guidance as G
    from auvcosim.models import heading as H
    from auvcosim.models import sixdof as S

    n_in = sum(len(n) for kind, n in calls if kind == "set")
    if name == "AuvHeadingPlant":
        keys = ("c1", "c2", "c3", "c4", "c5", "c6", "disturbance", "disturbance_scale")
        m = H.HeadingPlant(
            H.HeadingParams(**{k: params[k] for k in keys}), params["psi0"], params["w0"], params["beta0"]
        )

        def one(t, u):
            list(m.x)
            m.advance(t, step, u[0], 0.0)
    elif name == "RudderActuator":
        m = A.Actuator(A.ActuatorParams(**params))

        def one(t, u):
            m.output_values(u[0], 0.0, 0.0)
            m.advance(t, step, u[0], 0.0, 0.0)
    elif name == "AttitudeController":
        m = C.Controller(C.ControllerParams(**params))

        def one(t, u):
            inputs = [u[0], u[1], u[2], u[3], u[4], 0.0]
            m.output_values(inputs)
            m.advance(t, step, inputs)
    elif name == "Auv6DofPlant":
        m = S.SixDofPlant()

        def one(t, u):
            m.output_values()
            m.advance(t, step, [u[0], u[1], u[2], 540.0])
    else:
        m = G.ClimbGuidance(G.GuidanceParams(**params))

        def one(t, u):  # asked twice per step, before and after u_pitch and u_yaw are set
            m.output_values(u)
            m.output_values(u)
            m.advance(t, step, u)

    state = {"k": 0}

    def run(steps):
        k0 = state["k"]
        t0 = time.process_time()
        for k in range(k0, k0 + steps):
            one(k * step, [_input_value(k, j) for j in range(n_in)])
        dt = time.process_time() - t0
        state["k"] = k0 + steps
        return dt

    return run


def build_empty(folder, n_in, n_out):
    from pythonfmu.builder import FmuBuilder

    cls = f"Empty{n_in}x{n_out}"
    script = folder / f"{cls.lower()}_bench.py"
    script.write_text(EMPTY_FMU.format(n_in=n_in, n_out=n_out, cls=cls))
    return FmuBuilder.build_FMU(script, dest=folder / "out")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4000, help="communication steps per FMU and round")
    ap.add_argument("--rounds", type=int, default=7, help="interleaved rounds")
    ap.add_argument("--fmus", nargs="*", default=None, help="FMU names (default: all five)")
    ap.add_argument("--fmu-dir", default=None, help="use FMUs already built there (default: build them)")
    ap.add_argument("--baseline", default=None, help="folder of another build of the same FMUs to time alongside")
    args = ap.parse_args()
    # pythonfmu's builder (for the empty FMUs) imported before any of our FMUs is instantiated: an instance imports
    # the copy of pythonfmu in its resources, which has no binaries to build with, as "pythonfmu"
    import pythonfmu.builder  # noqa: F401
    from fmpy import extract

    from auvcosim.build import build_all

    with tempfile.TemporaryDirectory(prefix="auvcosim_bench_step_") as tmp:
        tmp = Path(tmp)
        fmu_dir = Path(args.fmu_dir) if args.fmu_dir else tmp / "fmus"
        if not args.fmu_dir:
            build_all(fmu_dir, log=lambda *a: None, validate=False)
        all_cases = cases()
        names = args.fmus or list(all_cases)
        runners = {}
        baselines = {}
        for name in names:
            params, step, calls = all_cases[name]
            n_in = sum(len(n) for kind, n in calls if kind == "set")
            n_out = sum(len(n) for kind, n in calls if kind == "get")
            unz = extract(str(fmu_dir / f"{name}.fmu"), unzipdir=str(tmp / name))
            ours = Runner(unz, name, params, step, calls)
            slow = Runner(unz, f"slow_{name}", params, step, calls, fast=False)
            empty_fmu = build_empty(tmp, n_in, n_out) if not (tmp / f"e{n_in}x{n_out}").exists() else None
            if empty_fmu is not None:
                extract(str(empty_fmu), unzipdir=str(tmp / f"e{n_in}x{n_out}"))
            counters = {"set": 0, "get": 0}

            def vr_of(kind, names_, i, counters=counters, n_in=n_in):
                # empty FMU: inputs are vr 0..n_in-1 in call order, outputs n_in.. in call order
                vr = counters[kind] + (0 if kind == "set" else n_in)
                counters[kind] += 1
                return vr

            empty = Runner(str(tmp / f"e{n_in}x{n_out}"), f"empty_{name}", {}, step, calls, vr_of=vr_of)
            runners[name] = (ours, empty, model_loop(name, params, step, calls), n_in, n_out, len(calls) + 1, slow)
            if args.baseline:
                unz = extract(str(Path(args.baseline) / f"{name}.fmu"), unzipdir=str(tmp / f"base_{name}"))
                baselines[name] = Runner(unz, f"base_{name}", params, step, calls, skip_unknown=True)
        times = {name: ([], [], [], [], []) for name in names}
        for name, (ours, empty, model, *_rest, slow) in runners.items():  # warm-up
            ours.run(200)
            slow.run(200)
            empty.run(200)
            model(200)
            if name in baselines:
                baselines[name].run(200)
        for _ in range(args.rounds):
            for name, (ours, empty, model, *_rest, slow) in runners.items():
                times[name][0].append(ours.run(args.steps))
                times[name][4].append(slow.run(args.steps))
                times[name][1].append(empty.run(args.steps))
                times[name][2].append(model(args.steps))
                if name in baselines:
                    times[name][3].append(baselines[name].run(args.steps))
        us = 1e6 / args.steps
        print(
            f"per FMU step (us, process CPU time, {args.rounds} interleaved rounds x {args.steps} steps; "
            f"Python {sys.version.split()[0]}, {os.cpu_count()} cores)"
        )
        hdr = (
            f"{'FMU':<20s}{'in/out':>7s}{'calls':>6s}{'ours min':>10s}{'median':>8s}{'empty min':>10s}"
            f"{'median':>8s}{'ratio':>7s}{'model':>8s}{'o-m':>7s}{'fast':>5s}{'off med':>9s}{'ratio':>7s}"
        )
        print(hdr)
        for name, (ours, _e, _m, n_in, n_out, ncalls, _slow) in runners.items():
            o, e, m, _b, sl = ([x * us for x in times[name][i]] for i in range(5))
            om, em, mm, sm = statistics.median(o), statistics.median(e), statistics.median(m), statistics.median(sl)
            print(
                f"{name:<20s}{f'{n_in}/{n_out}':>7s}{ncalls:>6d}{min(o):10.2f}{om:8.2f}{min(e):10.2f}{em:8.2f}"
                f"{om / em:6.2f}x{mm:8.2f}{om - mm:7.2f}{ours.fast:5d}{sm:9.2f}{sm / em:6.2f}x"
            )
        print("ratio = ours median / empty median (target <= 2x); model = the pure model's own work;")
        print("o-m = ours - model: what the FMU interface costs ours (ctypes, C layer, glue), beside empty")
        print("fast = 1: ours on the C layer's fast path; off = AUVCOSIM_FMU_FAST=0 (the methods called by name)")
        if baselines:
            print(f"baseline {args.baseline}: the same calls on its FMUs, same rounds")
            print(f"{'FMU':<20s}{'base min':>10s}{'median':>8s}{'ratio':>7s}{'base/ours':>11s}")
            for name in baselines:
                b, o, e = ([x * us for x in times[name][i]] for i in (3, 0, 1))
                bm, em, om = statistics.median(b), statistics.median(e), statistics.median(o)
                print(f"{name:<20s}{min(b):10.2f}{bm:8.2f}{bm / em:6.2f}x{bm / om:10.2f}x")
            for runner in baselines.values():
                runner.free()
        for ours, empty, *_rest, slow in runners.values():
            ours.free()
            slow.free()
            empty.free()


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    os._exit(0)  # skip pythonfmu's faulty exit handler (see auvcosim.cli.entry)
