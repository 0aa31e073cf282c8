#!/usr/bin/env python3
"""Benchmark: one step of the native 6-DOF plant and climb guidance (C) against the pure Python models.

Same case for every engine: the Section 6 start (depth 30 m, cruise speed, psi 2.4 deg, phi -2.2 deg),
a communication step of 1 ms (one RK4 sub-step) over the 15 s of the climb, inputs that change at
every step (fins and guidance inputs from sin/cos of the step time, computed alike in C and Python;
open loop, so the plant pitches up and rises through y = 0 within the 15 s, as the uncontrolled
vehicle does, and goes on in the default surface mode 'flag').
Per step the plant gets its outputs and steps; the guidance gets its outputs (a sample instant every
0.1 s) and steps. Engines:

- ``python``: the pure models (SixDofPlant.output_values + advance, ClimbGuidance.output_values + advance),
  what the pythonfmu FMUs call per step;
- ``C loop``: the native models in a loop written in C (what a native FMU or a C host pays);
- ``C ctypes``: the native models called from Python through ctypes per step (outputs and step).

Each engine prints a result value (the final height y and pitch theta of the plant, the sum of the
guidance's elevator commands) in hex, to show that all three computed the same numbers.

    python benchmarks/bench_native_sixdof.py [--steps 15000] [--rounds 5]

CPU time per step (``time.process_time``), the median over interleaved rounds (a busy neighbour on a
shared machine slows every engine of a round alike). Prints figures; asserts nothing.
"""

import argparse
import ctypes
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests" / "native"))

H = 1e-3  # s, the climb system's plant step

# The C loop: the same case as the Python loops below, operation for operation.
C_LOOP = r"""
#include <math.h>
#include "sixdof.h"
#include "guidance.h"

int bench_plant(long n, double *result)
{
    sixdof_params p;
    sixdof_plant pl;
    double x0[SIXDOF_NX], y[SIXDOF_NY];
    long k;
    sixdof_default_params(&p);
    if (sixdof_section6_state(&p, x0, 0, 0) || sixdof_init(&pl, &p, x0, 1, 0.0, SIXDOF_SURFACE_FLAG, 0, 0))
        return -1;
    for (k = 0; k < n; ++k) {
        double t = k * 1e-3;
        sixdof_outputs(&pl, y);
        sixdof_set_inputs(&pl, 0.002 * sin(t), 0.003 * cos(2.0 * t), 0.001 * sin(3.0 * t), 540.0);
        if (sixdof_advance(&pl, t, 1e-3, 0, 0) < 0)
            return -1;
    }
    result[0] = pl.s.x[SIXDOF_Y];
    result[1] = pl.s.x[SIXDOF_THETA];
    return 0;
}

int bench_guidance(long n, double *result)
{
    guidance_params p;
    guidance_model g;
    double y[GUIDANCE_NY], acc = 0.0;
    long k;
    guidance_default_params(&p);
    if (guidance_init(&g, &p, 0.0, 0, 0))
        return -1;
    for (k = 0; k < n; ++k) {
        double t = k * 1e-3;
        double s = sin(t);
        g.u[GUIDANCE_IN_Y] = -30.0 + s;
        g.u[GUIDANCE_IN_Y_DOT] = 0.1 * s;
        g.u[GUIDANCE_IN_WZ] = 0.01 * s;
        g.u[GUIDANCE_IN_PHI] = -0.02 * s;
        g.u[GUIDANCE_IN_WX] = 0.03 * s;
        g.u[GUIDANCE_IN_THETA] = 0.5 * s;
        g.u[GUIDANCE_IN_U_PITCH] = 0.2 * s;
        g.u[GUIDANCE_IN_U_YAW] = -0.1 * s;
        guidance_outputs(&g, y);
        acc = acc + y[GUIDANCE_OUT_DELTA_E_CMD];
        guidance_advance(&g, t, 1e-3);
    }
    result[0] = acc;
    return 0;
}
"""


def guidance_inputs(t):
    s = math.sin(t)
    return [-30.0 + s, 0.1 * s, 0.01 * s, -0.02 * s, 0.03 * s, 0.5 * s, 0.2 * s, -0.1 * s]


def python_plant(n):
    from auvcosim.models.sixdof import SixDofPlant

    plant = SixDofPlant()
    for k in range(n):
        t = k * H
        plant.output_values()
        plant.advance(t, H, (0.002 * math.sin(t), 0.003 * math.cos(2.0 * t), 0.001 * math.sin(3.0 * t), 540.0))
    return plant.x[1], plant.x[4]


def python_guidance(n):
    from auvcosim.models.guidance import ClimbGuidance

    g, acc = ClimbGuidance(), 0.0
    for k in range(n):
        t = k * H
        u = guidance_inputs(t)
        acc = acc + g.output_values(u)[0]
        g.advance(t, H, u)
    return (acc,)


def ctypes_plant(lib, n):
    import native_ctypes as m

    from auvcosim.models.sixdof import SixDofPlant

    plant = SixDofPlant()
    _, _, pl = m.c_plant(lib, plant.params, plant.x)
    ref, y = ctypes.byref(pl), (ctypes.c_double * 18)()
    outputs, set_inputs, advance = lib.sixdof_outputs, lib.sixdof_set_inputs, lib.sixdof_advance
    for k in range(n):
        t = k * H
        outputs(ref, y)
        set_inputs(ref, 0.002 * math.sin(t), 0.003 * math.cos(2.0 * t), 0.001 * math.sin(3.0 * t), 540.0)
        advance(ref, t, H, None, 0)
    return pl.s.x[1], pl.s.x[4]


def ctypes_guidance(lib, n):
    import native_ctypes as m

    from auvcosim.models.guidance import GuidanceParams

    _, _, g = m.c_guidance(lib, GuidanceParams())
    ref, y, u, acc = ctypes.byref(g), (ctypes.c_double * 6)(), g.u, 0.0
    outputs, advance = lib.guidance_outputs, lib.guidance_advance
    for k in range(n):
        t = k * H
        u[:] = guidance_inputs(t)
        outputs(ref, y)
        acc = acc + y[0]
        advance(ref, t, H)
    return (acc,)


def c_loop(lib, name, n, width):
    result = (ctypes.c_double * width)()
    if getattr(lib, name)(ctypes.c_long(n), result) != 0:
        raise RuntimeError(f"{name} failed")
    return tuple(result)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=15000, help="steps per run (default 15000: 15 s at 1 ms)")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default 5)")
    args = ap.parse_args(argv)

    import native_ctypes as m

    from auvcosim.native import compile_library, model_sources

    with tempfile.TemporaryDirectory() as tmp:
        loop = Path(tmp) / "bench_loop.c"
        loop.write_text(C_LOOP)
        sources = [s for s in model_sources() if s.stem in ("sixdof", "guidance")] + [loop]
        lib = m.bind(ctypes.CDLL(str(compile_library(Path(tmp) / "libbench.so", sources))), ("sixdof", "guidance"))
        for name in ("bench_plant", "bench_guidance"):
            getattr(lib, name).restype = ctypes.c_int
        n = args.steps
        cases = {
            "plant": {
                "python": lambda: python_plant(n),
                "C loop": lambda: c_loop(lib, "bench_plant", n, 2),
                "C ctypes": lambda: ctypes_plant(lib, n),
            },
            "guidance": {
                "python": lambda: python_guidance(n),
                "C loop": lambda: c_loop(lib, "bench_guidance", n, 1),
                "C ctypes": lambda: ctypes_guidance(lib, n),
            },
        }
        times = {(c, e): [] for c, engines in cases.items() for e in engines}
        results = {}
        for _ in range(args.rounds):
            for c, engines in cases.items():
                for e, fn in engines.items():
                    t0 = time.process_time()
                    results[c, e] = fn()
                    times[c, e].append(time.process_time() - t0)

    print(f"{n} steps of {H * 1e3:g} ms, median of {args.rounds} rounds, CPU time per step")
    print(f"{'model':<9} {'engine':<9} {'us/step':>9} {'python/C':>9}  result")
    for c, engines in cases.items():
        py = statistics.median(times[c, "python"])
        for e in engines:
            med = statistics.median(times[c, e])
            res = " ".join(v.hex() for v in results[c, e])
            print(f"{c:<9} {e:<9} {med / n * 1e6:9.3f} {py / med:9.1f}  {res}")
        same = len({tuple(results[c, e]) for e in engines}) == 1
        print(f"{c:<9} results bit-for-bit equal across engines: {'yes' if same else 'NO'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
