#!/usr/bin/env python3
"""Benchmark: per-step time of the native (C) heading plant, rudder actuator and attitude controller
against their Python twins, on the same case, with the results that show they compute the same.

    python benchmarks/bench_native_models.py [--stop-time 20] [--rounds 5]

The case: the Section 5 heading loop of variant ``C-asmc-do-aw-robust-bl`` (internal square-wave
setpoint, 1 ms step, ``--stop-time`` seconds), run once with the Python models to record every
model's inputs at every step (the loop of ``auvcosim.monolithic``). Each model then replays its
recorded inputs alone, doing per step what its FMU does: read every output for the current inputs,
then advance over the step (``advance``: the inputs are checked once by the FMU layer, not here):

- Python: the pure model (``auvcosim.models``), the methods the FMU calls;
- C through ctypes: the same two C calls per step from a Python loop (what a ctypes host pays);
- C loop: the same calls from a loop written in C (compiled here with the models' IEEE flags), so
  the time is the model's alone.

Times are process CPU time (``time.process_time``), min and median over ``--rounds`` interleaved
rounds, per step. Every way writes every output of every step into a preallocated array (for the
identity check) inside the timed loop; building the models and the arrays is not timed. Each way
prints the final outputs as hex floats and whether every output at every step was bit-identical to
the Python model's.
"""

import argparse
import ctypes
import statistics
import sys
import tempfile
import time
from array import array
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from auvcosim.models import controller as C  # noqa: E402
from auvcosim.models import params as P  # noqa: E402
from auvcosim.models.actuator import Actuator, ActuatorParams  # noqa: E402
from auvcosim.models.controller import Controller, ControllerParams  # noqa: E402
from auvcosim.models.heading import HeadingParams, HeadingPlant  # noqa: E402
from auvcosim.native import compile_library, model_sources  # noqa: E402

VARIANT = "C-asmc-do-aw-robust-bl"
d = ctypes.c_double
INT_PARAMS = ("law", "mode", "switching", "freeze_on_saturation", "setpoint_source", "du_source", "disturbance")
INT_PARAMS += ("n_substeps", "layout", "allocation")

# ctypes mirrors of the C structs (native/models/*.h); their sizes are checked against the library
HEADING_PARAMS = ("c1", "c2", "c3", "c4", "c5", "c6", "disturbance", "disturbance_scale", "psi0", "w0", "beta0")
HEADING_PARAMS += ("n_substeps",)
ACTUATOR_PARAMS = tuple(ActuatorParams.__dataclass_fields__)
CONTROLLER_PARAMS = tuple(C.param_names())


def params_struct(names):
    return type(
        "Params", (ctypes.Structure,), {"_fields_": [(n, ctypes.c_int if n in INT_PARAMS else d) for n in names]}
    )


HeadingP, ActuatorP, ControllerP = (params_struct(n) for n in (HEADING_PARAMS, ACTUATOR_PARAMS, CONTROLLER_PARAMS))


class HeadingM(ctypes.Structure):
    _fields_ = [("p", HeadingP), ("x", d * 3), ("t", d), ("d_valid", ctypes.c_int), ("d_time", d), ("d_value", d)]


class ActuatorM(ctypes.Structure):
    _fields_ = [("p", ActuatorP), ("fins", d * 4), ("dynamic", ctypes.c_int), ("m", d * 12), ("pinv", d * 12)]


NO, NX = len(C.OUTPUT_NAMES), len(C.STATE_NAMES)


class ControllerM(ctypes.Structure):
    _fields_ = [("p", ControllerP), ("n", ctypes.c_longlong), ("t", d), ("t0", d), ("held_valid", ctypes.c_int)]
    _fields_ += [("held", d * NO), ("x", d * NX), ("cache_valid", ctypes.c_int), ("cache_n", ctypes.c_longlong)]
    _fields_ += [("cache_key", d * 4), ("cache_r", d), ("cache_out", d * NO), ("cache_xdot", d * NX)]
    _fields_ += [("period", d), ("tol", d), ("decay", d), ("enable_from", d), ("square", ctypes.c_int)]


# The C loops: per step, every output for the current inputs, then advance (as each FMU does).
C_LOOPS = r"""
#include "heading.h"
#include "actuator.h"
#include "controller.h"

int bench_heading_loop(heading_model *m, long n, double h, const double *delta_r, double *out) {
    char msg[AUV_MSG_LEN];
    long k;
    for (k = 0; k < n; k++) {
        if (heading_outputs(m, out + 4 * k, msg, sizeof msg)) return 1;
        if (heading_advance(m, (double)k * h, h, delta_r[k], 0.0, msg, sizeof msg)) return 1;
    }
    return 0;
}

void bench_actuator_loop(actuator_model *m, long n, double h, const double *cmd, double *out) {
    long k;
    for (k = 0; k < n; k++) {
        actuator_outputs(m, cmd[k], 0.0, 0.0, out + 10 * k);
        actuator_advance(m, (double)k * h, h, cmd[k], 0.0, 0.0);
    }
}

int bench_controller_loop(controller_model *m, long n, double h, const double *read_in, const double *step_in,
                          double *out) {
    char msg[AUV_MSG_LEN];
    long k;
    for (k = 0; k < n; k++) {
        if (controller_outputs(m, read_in + 6 * k, out + 17 * k, msg, sizeof msg)) return 1;
        if (controller_advance(m, (double)k * h, h, step_in + 6 * k, msg, sizeof msg)) return 1;
    }
    return 0;
}
"""


def build(tmp):
    src = Path(tmp) / "bench_loops.c"
    src.write_text('#include "auv_common.h"\n' + C_LOOPS)
    lib = ctypes.CDLL(str(compile_library(Path(tmp) / "libbench.so", [*model_sources(), src])))
    for name, struct in (("heading", HeadingM), ("actuator", ActuatorM), ("controller", ControllerM)):
        getattr(lib, f"{name}_model_size").restype = ctypes.c_size_t
        size = getattr(lib, f"{name}_model_size")()
        if size != ctypes.sizeof(struct):
            raise SystemExit(f"the ctypes mirror of {name}_model has {ctypes.sizeof(struct)} bytes, C has {size}")
    hm, am, cm = (ctypes.POINTER(s) for s in (HeadingM, ActuatorM, ControllerM))
    vec, msg = ctypes.POINTER(d), ctypes.c_char_p
    lib.heading_init.argtypes = [hm, ctypes.POINTER(HeadingP), d, msg, ctypes.c_size_t]
    lib.heading_outputs.argtypes = [hm, vec, msg, ctypes.c_size_t]
    lib.heading_advance.argtypes = [hm, d, d, d, d, msg, ctypes.c_size_t]
    lib.actuator_init.argtypes = [am, ctypes.POINTER(ActuatorP), msg, ctypes.c_size_t]
    lib.actuator_initialize.argtypes = [am, d, d, d]
    lib.actuator_outputs.argtypes = [am, d, d, d, vec]
    lib.actuator_advance.argtypes = [am, d, d, d, d, d]
    lib.controller_init.argtypes = [cm, ctypes.POINTER(ControllerP), d, msg, ctypes.c_size_t]
    lib.controller_outputs.argtypes = [cm, vec, vec, msg, ctypes.c_size_t]
    lib.controller_advance.argtypes = [cm, d, d, vec, msg, ctypes.c_size_t]
    lib.bench_heading_loop.argtypes = [hm, ctypes.c_long, d, vec, vec]
    lib.bench_actuator_loop.argtypes = [am, ctypes.c_long, d, vec, vec]
    lib.bench_controller_loop.argtypes = [cm, ctypes.c_long, d, vec, vec, vec]
    return lib


def case(stop_time):
    """The variant's parameters and every model's inputs at every step of the Python loop."""
    v = next(v for v in P.variants() if v[0] == VARIANT)
    prm = P.section5(*v[1:])
    prm["controller"].update(setpoint_source=1, square_amplitude=P.SQUARE_AMPLITUDE, square_period=P.SQUARE_PERIOD)
    plant, act, ctrl = python_models(prm)
    h = P.SAMPLE_PERIOD
    n = int(round(stop_time / h))
    rec = {"delta_r": array("d"), "cmd": array("d"), "read": array("d"), "step": array("d")}
    delta = du = 0.0
    for k in range(n):
        t = k * h
        x = plant.x
        read = (x[0], x[1], x[2], delta, du, 0.0)
        u = ctrl.output_values(read)[0]
        a = act.output_values(u, 0.0, 0.0)
        delta, du = a[4], a[7]
        stepped = (x[0], x[1], x[2], delta, du, 0.0)
        plant.advance(t, h, delta, 0.0)
        ctrl.advance(t, h, stepped)
        act.advance(t, h, u, 0.0, 0.0)
        rec["delta_r"].append(delta)
        rec["cmd"].append(u)
        rec["read"].extend(read)
        rec["step"].extend(stepped)
    return prm, h, n, rec


def python_models(prm):
    pv = prm["plant"]
    keys = ("c1", "c2", "c3", "c4", "c5", "c6", "disturbance", "disturbance_scale")
    plant = HeadingPlant(
        HeadingParams(**{k: pv[k] for k in keys}), psi0=pv["psi0"], w0=pv["w0"], beta0=pv["beta0"], substeps=1
    )
    act = Actuator(ActuatorParams(**prm["actuator"]))
    act.initialize(0.0, 0.0, 0.0)
    return plant, act, Controller(ControllerParams(**prm["controller"]))


def c_models(lib, prm):
    buf = ctypes.create_string_buffer(1024)
    hp, ap, cp = HeadingP(), ActuatorP(), ControllerP()
    for struct, values in ((hp, prm["plant"]), (ap, prm["actuator"]), (cp, prm["controller"])):
        for name, value in values.items():
            setattr(struct, name, value)
    hm, am, cm = HeadingM(), ActuatorM(), ControllerM()
    for rc in (
        lib.heading_init(ctypes.byref(hm), ctypes.byref(hp), 0.0, buf, 1024),
        lib.actuator_init(ctypes.byref(am), ctypes.byref(ap), buf, 1024),
        lib.controller_init(ctypes.byref(cm), ctypes.byref(cp), 0.0, buf, 1024),
    ):
        if rc:
            raise SystemExit(f"C model refused the case: {buf.value.decode()}")
    lib.actuator_initialize(ctypes.byref(am), 0.0, 0.0, 0.0)
    return hm, am, cm


# -- the three ways, per model: set up (not timed), then run() (timed) records every output at every
# step into a preallocated array of doubles, for the identity check
def py_heading(prm, h, n, rec):
    plant = python_models(prm)[0]
    out, dist, adv, dr = array("d", bytes(8 * 4 * n)), plant.disturbance_now, plant.advance, rec["delta_r"]

    def run():
        for k in range(n):
            x = plant.x
            out[4 * k : 4 * k + 4] = array("d", (x[0], x[1], x[2], dist()))
            adv(k * h, h, dr[k], 0.0)
        return out

    return run


def py_actuator(prm, h, n, rec):
    act = python_models(prm)[1]
    out, values, adv, cmd = array("d", bytes(8 * 10 * n)), act.output_values, act.advance, rec["cmd"]

    def run():
        for k in range(n):
            out[10 * k : 10 * k + 10] = array("d", values(cmd[k], 0.0, 0.0))
            adv(k * h, h, cmd[k], 0.0, 0.0)
        return out

    return run


def py_controller(prm, h, n, rec):
    ctrl = python_models(prm)[2]
    out, values, adv = array("d", bytes(8 * NO * n)), ctrl.output_values, ctrl.advance
    read, stepped = (
        [tuple(rec["read"][6 * k : 6 * k + 6]) for k in range(n)],
        [tuple(rec["step"][6 * k : 6 * k + 6]) for k in range(n)],
    )

    def run():
        for k in range(n):
            out[NO * k : NO * k + NO] = array("d", values(read[k]))
            adv(k * h, h, stepped[k])
        return out

    return run


def ct_heading(lib, prm, h, n, rec):
    model = c_models(lib, prm)[0]
    m, out, outputs, adv, dr = (
        ctypes.byref(model),
        (d * (4 * n))(),
        lib.heading_outputs,
        lib.heading_advance,
        rec["delta_r"],
    )
    rows = [ctypes.cast(ctypes.byref(out, 8 * 4 * k), ctypes.POINTER(d)) for k in range(n)]
    buf = ctypes.create_string_buffer(1024)

    def run():
        for k in range(n):
            if outputs(m, rows[k], buf, 1024) or adv(m, k * h, h, dr[k], 0.0, buf, 1024):
                raise SystemExit(buf.value.decode())
        return array("d", out)

    return run


def ct_actuator(lib, prm, h, n, rec):
    model = c_models(lib, prm)[1]
    m, out, outputs, adv, cmd = (
        ctypes.byref(model),
        (d * (10 * n))(),
        lib.actuator_outputs,
        lib.actuator_advance,
        rec["cmd"],
    )
    rows = [ctypes.cast(ctypes.byref(out, 8 * 10 * k), ctypes.POINTER(d)) for k in range(n)]

    def run():
        for k in range(n):
            outputs(m, cmd[k], 0.0, 0.0, rows[k])
            adv(m, k * h, h, cmd[k], 0.0, 0.0)
        return array("d", out)

    return run


def ct_controller(lib, prm, h, n, rec):
    model = c_models(lib, prm)[2]
    m, out, buf = ctypes.byref(model), (d * (NO * n))(), ctypes.create_string_buffer(1024)
    rows = [ctypes.cast(ctypes.byref(out, 8 * NO * k), ctypes.POINTER(d)) for k in range(n)]
    read, stepped = (d * (6 * n)).from_buffer(rec["read"]), (d * (6 * n)).from_buffer(rec["step"])
    read = [ctypes.cast(ctypes.byref(read, 8 * 6 * k), ctypes.POINTER(d)) for k in range(n)]
    stepped = [ctypes.cast(ctypes.byref(stepped, 8 * 6 * k), ctypes.POINTER(d)) for k in range(n)]
    outputs, adv = lib.controller_outputs, lib.controller_advance

    def run():
        for k in range(n):
            if outputs(m, read[k], rows[k], buf, 1024) or adv(m, k * h, h, stepped[k], buf, 1024):
                raise SystemExit(buf.value.decode())
        return array("d", out)

    return run


def c_loop(lib, name, prm, h, n, rec):
    hm, am, cm = c_models(lib, prm)
    width = {"heading": 4, "actuator": 10, "controller": NO}[name]
    out = (d * (width * n))()

    def arr(a):
        return (d * len(a)).from_buffer(a)

    def run():
        if name == "heading":
            if lib.bench_heading_loop(ctypes.byref(hm), n, h, arr(rec["delta_r"]), out):
                raise SystemExit("the C heading loop stopped with an error")
        elif name == "actuator":
            lib.bench_actuator_loop(ctypes.byref(am), n, h, arr(rec["cmd"]), out)
        elif lib.bench_controller_loop(ctypes.byref(cm), n, h, arr(rec["read"]), arr(rec["step"]), out):
            raise SystemExit("the C controller loop stopped with an error")
        return out

    return run


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stop-time", type=float, default=20.0, help="s of the Section 5 case (default 20)")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved timing rounds (default 5)")
    args = ap.parse_args(argv)
    if not args.stop_time > 0.0 or args.rounds < 1:
        ap.error("--stop-time must be > 0 and --rounds >= 1")
    with tempfile.TemporaryDirectory() as tmp:
        lib = build(tmp)
        prm, h, n, rec = case(args.stop_time)
        ways = {
            "heading": (py_heading, ct_heading, HeadingPlant.OUTPUT_NAMES),
            "actuator": (py_actuator, ct_actuator, Actuator.OUTPUT_NAMES),
            "controller": (py_controller, ct_controller, C.OUTPUT_NAMES),
        }
        times = {(m, w): [] for m in ways for w in ("Python", "C via ctypes", "C loop")}
        results = {}
        for _ in range(args.rounds):
            for model, (py, ct, _names) in ways.items():
                for way, run in (
                    ("Python", py(prm, h, n, rec)),
                    ("C via ctypes", ct(lib, prm, h, n, rec)),
                    ("C loop", c_loop(lib, model, prm, h, n, rec)),
                ):
                    t0 = time.process_time()
                    res = run()
                    times[(model, way)].append((time.process_time() - t0) / n)
                    results[(model, way)] = array("d", res)
        print(f"Section 5 case {VARIANT}, {n} steps of {h} s, {args.rounds} rounds; us per step (CPU), min / median")
        for model, (_py, _ct, names) in ways.items():
            ref = results[(model, "Python")]
            py_min = min(times[(model, "Python")])
            for way in ("Python", "C via ctypes", "C loop"):
                ts = times[(model, way)]
                res = results[(model, way)]
                same = res.tobytes() == ref.tobytes()
                last = res[-len(names) :]
                shown = ", ".join(f"{nm}={v.hex()}" for nm, v in list(zip(names, last))[:4])
                print(
                    f"  {model:10s} {way:13s} {1e6 * min(ts):8.3f} / {1e6 * statistics.median(ts):8.3f} us"
                    f"  x{py_min / min(ts):6.1f}  bit-identical to Python at every step: {'yes' if same else 'NO'}"
                    f"  last outputs: {shown}"
                )
                if not same:
                    return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
