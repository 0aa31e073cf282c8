#!/usr/bin/env python3
"""Re-run some runs of a shipped study on the current build and compare them with the shipped rows, bit for bit.

    python build_fmus.py --out build
    python benchmarks/recheck_shipped.py heading-robustness [--samples 0 137 512 999] [--variants pid pid-tuned]
                                         [--system OTHER_BUILD/native/ssp/heading.ssp]

Reads the study's spec (``campaigns/<study>.toml``) and shipped table (``docs/studies/<study>/results.parquet``),
makes the campaign's own tasks for the chosen (sample, variant) pairs (the sample table regenerated from the
spec, checked against the SHA-256 in ``study.json``), runs each on the spec's system as a campaign worker does
(:func:`auvcosim.campaign.worker.run_task`) and prints, per run, whether its status and every metric column the
table ships equal the shipped values bit for bit (NaN equal to NaN). Exit status 1 if any differs. Use it
after a change that must not move a shipped number (a new parameter set in the SSP, a new build).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import pandas as pd  # noqa: E402

from auvcosim.campaign import load_spec, sample_table, table_sha256  # noqa: E402
from auvcosim.campaign.engine import iter_tasks, prepare  # noqa: E402
from auvcosim.campaign.worker import run_task  # noqa: E402
from auvcosim.master import Simulator  # noqa: E402


def same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study")
    ap.add_argument("--samples", type=int, nargs="+", default=[0, 137, 512, 999])
    ap.add_argument("--variants", nargs="+", default=None, help="default: every variant of the study")
    ap.add_argument("--system", type=Path, default=None, help="another build's system (default: the spec's)")
    args = ap.parse_args(argv)
    folder = ROOT / "docs" / "studies" / args.study
    meta = json.loads((folder / "study.json").read_text("utf-8"))
    spec = load_spec(ROOT / "campaigns" / f"{meta['spec_name']}.toml", system=args.system)
    if spec.sha256() != meta["spec_sha256"]:
        print(f"error: campaigns/{meta['spec_name']}.toml is not the spec the study ran", file=sys.stderr)
        return 2
    table = sample_table(spec)
    if table_sha256(table) != meta["samples_sha256"]:
        print("error: the spec's sample table is not the one the study ran", file=sys.stderr)
        return 2
    shipped = pd.read_parquet(folder / "results.parquet").set_index(["sample", "variant"])
    variants = args.variants or list(meta["manifest"]["variants"])
    pairs = [(s, v) for s in args.samples for v in variants]
    prep = prepare(spec)
    metrics = [c for c in spec.metrics.columns() if c in shipped.columns]
    bad = 0
    with Simulator(spec.system) as sim:
        for task in iter_tasks(spec, prep, table, pairs):
            out = run_task(sim, task["run"])
            row = shipped.loc[(task["sample"], task["variant"])]
            diff = [m for m in metrics if not same(float(out["metrics"][m]), float(row[m]))]
            if out["status"] != row["status"]:
                diff.insert(0, "status")
            bad += bool(diff)
            verdict = "identical" if not diff else "DIFFERS in " + ", ".join(diff)
            print(f"sample {task['sample']:4d} {task['variant']:32s} {verdict} ({len(metrics)} metrics)")
    print(f"{len(pairs) - bad} of {len(pairs)} runs identical to the shipped rows bit for bit")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
