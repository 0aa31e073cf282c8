"""How close our Jacobi master is to libcosim on the heading system: rows bit-equal and the largest difference.

    python benchmarks/jacobi_vs_libcosim.py [SSP] [--stop-time T]

Runs SSP (default build/ssp/heading.ssp, its default parameter set, which is the one libcosim
applies) for T seconds (default 20) at the SSD's step in both engines and compares ``plant.psi``
after each step. libcosim keeps time in integer nanoseconds and we use t0 + k*h, so the two agree
to rounding, not bit for bit.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "master"))

from test_master_libcosim import _libcosim_run  # noqa: E402

from auvcosim.master import Simulator, simulate  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("ssp", nargs="?", default="build/ssp/heading.ssp")
    parser.add_argument("--stop-time", type=float, default=20.0)
    args = parser.parse_args()
    with Simulator(args.ssp) as sim:
        plan = sim.plan(stop_time=args.stop_time, algorithm="jacobi", record=["plant.psi"])
    ours = simulate(args.ssp, algorithm="jacobi", record=["plant.psi"], stop_time=args.stop_time)
    theirs = _libcosim_run(args.ssp, plan.base_step, plan.n_steps, ["plant.psi"])[:, 0]
    a = np.asarray(ours["plant.psi"][1 : plan.n_steps + 1])
    print(f"{args.ssp}, parameter set {plan.parameter_set}, {plan.n_steps} steps of {plan.base_step} s:")
    equal, worst = int(np.sum(a == theirs)), float(np.max(np.abs(a - theirs)))
    print(f"rows bit-equal {equal} of {plan.n_steps}, max |diff| {worst:.3g}")


if __name__ == "__main__":
    main()
