#!/usr/bin/env python3
"""Why a stronger disturbance lowers the robust ASMC's IAE over the holdable box (docs/robustness.md, (b)).

    python build_fmus.py --out build
    python benchmarks/disturbance_iae.py [--samples 64] [--seed 7] [--scales 0 1 2] [--csv out/disturbance-iae.csv]

Runs the robust ASMC with boundary layer (``C-asmc-robust-bl``, the law of heading-sobol.toml) on the
native heading system, on ``--samples`` Latin-hypercube plants of the holdable box of
``campaigns/heading-sobol.toml`` (its nine parameters and ranges, this script's own seed), each plant
at every ``--scales`` value of ``plant.disturbance_scale`` (everything else the same: common random
numbers), 200 s at 1 ms, every step recorded. Per run it splits the wrapped-error IAE into the *turns*
(the first 25 s after each of the four command steps, the report's settling time) and the *holds*
(the remaining 25 s of each half period), and measures over the holds the fraction of time the
commanded rudder u lies inside the dead band (-b_l < u < b_r, where the actuator gives 0), the mean
b_hat and the mean abs(e), the fraction of time the realised rudder is idle (abs(delta_r) < 0.01 deg)
the median distance of u to the nearer band edge [deg] and the fraction of time u is on the left side of
the band (u <= -b_l). It prints the medians over the plants per scale and the median over the
plants of the paired change from the first to the last scale; ``--csv`` writes every run's row.
Deterministic: the same arguments print the same figures.
"""

from __future__ import annotations

import argparse
import copy
import math
import sys
from pathlib import Path

import numpy as np

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from auvcosim.campaign.design import applied_parameters, sample_table  # noqa: E402
from auvcosim.campaign.spec import parse_spec  # noqa: E402
from auvcosim.master import Simulator  # noqa: E402

DEG = 180.0 / math.pi
LAW = "C-asmc-robust-bl"
STEPS = (0.0, 50.0, 100.0, 150.0)  # s: the square-wave command's steps (paper notes §5)
SETTLING = 25.0  # s: the heading specs' settling_time: a turn is the first 25 s after a step
# the variant's nominals of the relative parameters (the Section 5 set, paper notes §5)
NOMINALS = {
    "plant.c1": -4.695,
    "plant.c2": 10.735,
    "plant.c3": 104.31842575946898,
    "actuator.m_l": 0.3,
    "actuator.m_r": 0.12,
    "plant.disturbance_scale": 1.0,
}
IDLE = math.radians(0.01)  # rad: a realised rudder below 0.01 deg is idle (the dead band's output is 0)
RECORD = ["plant.psi", "controller.psi_d", "controller.u", "actuator.delta_r", "controller.b_hat"]


def plants(samples: int, seed: int) -> list[dict]:
    """``samples`` Latin-hypercube plants of heading-sobol.toml's box, absolute values."""
    raw = tomllib.loads((ROOT / "campaigns" / "heading-sobol.toml").read_text("utf-8"))
    raw = copy.deepcopy(raw)
    raw["design"] = {"method": "lhs", "samples": samples, "seed": seed}
    raw["system"]["path"] = str(ROOT / "build" / "native" / "ssp" / "heading.ssp")
    spec = parse_spec(raw, base_dir=ROOT / "campaigns")
    table = sample_table(spec)
    return [applied_parameters(spec, table.row(i), NOMINALS) for i in range(len(table))]


def measures(res, b_l: float, b_r: float) -> dict:
    t = np.asarray(res.time, float)
    e = np.asarray(res["plant.psi"], float) - np.asarray(res["controller.psi_d"], float)
    e = (e + math.pi) % (2 * math.pi) - math.pi  # wrapped to [-pi, pi)
    u = np.asarray(res["controller.u"], float)
    b_hat = np.asarray(res["controller.b_hat"], float)
    dt = t[1] - t[0]
    after = np.zeros_like(t)  # time since the last command step
    for s in STEPS:
        after = np.where(t >= s, t - s, after)
    turn = after < SETTLING
    hold = ~turn
    delta = np.asarray(res["actuator.delta_r"], float)
    band = (u > -b_l) & (u < b_r)
    idle = np.abs(delta) < IDLE
    edge = np.minimum(np.abs(u + b_l), np.abs(u - b_r))  # distance of the command to the nearer band edge
    return {
        "IAE": float(np.sum(np.abs(e[1:])) * dt) * DEG,  # deg*s, rectangle rule at the 1 ms steps
        "IAE_turns": float(np.sum(np.abs(e[1:])[turn[1:]]) * dt) * DEG,
        "IAE_holds": float(np.sum(np.abs(e[1:])[hold[1:]]) * dt) * DEG,
        "band_holds": float(band[hold].mean()),
        "idle_holds": float(idle[hold].mean()),
        "left_holds": float((u <= -b_l)[hold].mean()),
        "edge_holds": float(np.median(edge[hold])) * DEG,
        "b_hat_holds": float(b_hat[hold].mean()),
        "b_hat_final": float(b_hat[-1]),
        "abs_e_holds": float(np.abs(e[hold]).mean()) * DEG,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=64)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--scales", type=float, nargs="+", default=[0.0, 1.0, 2.0])
    ap.add_argument("--csv", type=Path, default=None)
    args = ap.parse_args(argv)
    ssp = ROOT / "build" / "native" / "ssp" / "heading.ssp"
    if not ssp.exists():
        print(f"error: {ssp} not found: run python build_fmus.py --out build first", file=sys.stderr)
        return 2
    rows = []
    with Simulator(ssp) as sim:
        for i, p in enumerate(plants(args.samples, args.seed)):
            for scale in args.scales:
                prm = {**p, "plant.disturbance_scale": scale}
                res = sim.run(LAW, prm, stop_time=200.0, step_size=0.001, record=RECORD)
                rows.append({"plant": i, "scale": scale, **measures(res, p["actuator.b_l"], p["actuator.b_r"])})
    keys = [k for k in rows[0] if k not in ("plant", "scale")]
    print(f"{LAW}, {args.samples} plants of the holdable box (seed {args.seed}), medians over the plants:")
    print("scale " + " ".join(f"{k:>12}" for k in keys))
    for scale in args.scales:
        sel = [r for r in rows if r["scale"] == scale]
        print(f"{scale:5.2f} " + " ".join(f"{np.median([r[k] for r in sel]):12.4g}" for k in keys))
    lo, hi = args.scales[0], args.scales[-1]
    a = {r["plant"]: r for r in rows if r["scale"] == lo}
    b = {r["plant"]: r for r in rows if r["scale"] == hi}
    print(f"paired change x{lo:g} -> x{hi:g}, median and mean over the plants [fraction of plants where negative]:")
    for k in keys:
        d = np.array([b[i][k] - a[i][k] for i in a])
        print(f"  {k:>12}: median {np.median(d):+.4g}, mean {np.mean(d):+.4g} [{np.mean(d < 0):.2f}]")
    if args.csv:
        import pandas as pd

        args.csv.parent.mkdir(parents=True, exist_ok=True)
        pd.DataFrame(rows).to_csv(args.csv, index=False)
        print(f"wrote {args.csv}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
