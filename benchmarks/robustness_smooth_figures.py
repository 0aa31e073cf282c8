#!/usr/bin/env python3
"""The figures of docs/robustness.md (a) for the laws tuned with a rudder limit, from the shipped tables.

    python benchmarks/robustness_smooth_figures.py [--out docs/figures/robustness]

The smooth-tuned laws ran in their own studies (docs/studies/heading-robustness-smooth-*) on the sample table
of heading-robustness (checked here by its SHA-256), so their runs pair by sample with that study's. This joins
the shipped tables and draws, with the campaign report's own figure functions
(:mod:`auvcosim.campaign.report`):

* ``robustness-smooth-paired-IAE.png``: per sample that both hold, the IAE of each smooth-tuned law and of the
  best untuned law minus that of the tuned PID (the PID's tuning with the limit found the same gains), sorted
  (short names: :data:`SHORT`, "lim" = tuned with the rudder limit);
* ``robustness-smooth-distributions.png``: IAE and rudder TV per second of every law of (a), ok runs;
* ``robustness-smooth-tv-vs-parameters.png``: the rudder TV of the smooth-tuned laws against the parameters of
  :data:`TV_PARAMETERS` (the values regenerated from heading-robustness.toml, which heading-robustness's shipped
  table leaves out).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import pandas as pd  # noqa: E402

from auvcosim.campaign import load_spec, sample_table, table_sha256  # noqa: E402
from auvcosim.campaign.design import applied_parameters  # noqa: E402
from auvcosim.campaign.report import _fig_distributions, _fig_paired, _fig_vs_parameters  # noqa: E402

STUDIES = ROOT / "docs" / "studies"
ROB = STUDIES / "heading-robustness"
REFERENCE = "pid-tuned"  # = the PID tuned with the rudder limit
PAIRED = ("asmc-do-aw-bl-robust-smooth", "asmc-bl-robust-smooth", "pid-dzi-smooth", "asmc-bl-robust")
# the parameters the rudder TV of the smooth-tuned laws moves with (the loop gain c3*m_l, the left band, the first
# turn); the others draw flat clouds (the report of each study draws all nine)
TV_PARAMETERS = ("plant.c3", "actuator.m_l", "actuator.b_l", "plant.disturbance_scale", "plant.psi0")
# short names for the paired figure, whose panel titles carry two names each
SHORT = {
    "pid-tuned": "PID tuned",
    "asmc-do-aw-bl-robust-smooth": "ASMC+DO+AW lim",
    "asmc-bl-robust-smooth": "ASMC bl lim",
    "pid-dzi-smooth": "PID+DZI lim",
    "asmc-bl-robust": "ASMC bl untuned",
}
SMOOTH = ("asmc-do-aw-bl-robust-smooth", "asmc-bl-robust-smooth", "pid-dzi-smooth")


def joined() -> tuple[pd.DataFrame, dict, list[str]]:
    meta = json.loads((ROB / "study.json").read_text("utf-8"))
    frames, variants = [pd.read_parquet(ROB / "results.parquet")], list(meta["manifest"]["variants"])
    for study in sorted(STUDIES.glob("heading-robustness-smooth*")):
        m = json.loads((study / "study.json").read_text("utf-8"))
        if m["samples_sha256"] != meta["samples_sha256"]:
            raise SystemExit(f"error: {study.name} ran other samples than heading-robustness")
        frames.append(pd.read_parquet(study / "results.parquet"))
        variants += m["manifest"]["variants"]
    df = pd.concat(frames, ignore_index=True)
    spec = load_spec(ROOT / "campaigns" / "heading-robustness.toml")
    table = sample_table(spec)
    if table_sha256(table) != meta["samples_sha256"]:
        raise SystemExit("error: heading-robustness.toml's sample table is not the one its study ran")
    nominals = meta["settings"]["pid"]["nominals"]  # the same for every law of the box
    params = pd.DataFrame([applied_parameters(spec, table.row(i), nominals) for i in range(len(table))])
    params["sample"] = range(len(table))
    df = df.drop(columns=[c for c in params.columns if c != "sample" and c in df]).merge(params, on="sample")
    return df, meta["manifest"]["units"], variants


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "figures" / "robustness")
    args = ap.parse_args(argv)
    df, units, variants = joined()
    bound = 10.0 / 57.29577951308232  # rad: the specs' error_bound (10 deg)
    args.out.mkdir(parents=True, exist_ok=True)
    present = [v for v in PAIRED if v in variants]
    for path in (
        _fig_paired(
            df.assign(variant=df["variant"].map(lambda v: SHORT.get(v, v))),
            "IAE",
            units,
            [SHORT[v] for v in (REFERENCE, *present)],
            bound,
            args.out / "robustness-smooth-paired-IAE.png",
        ),
        _fig_distributions(df, ["IAE", "tv_per_s"], units, variants, args.out / "robustness-smooth-distributions.png"),
        _fig_vs_parameters(
            df,
            "tv_per_s",
            list(TV_PARAMETERS),
            units,
            [v for v in SMOOTH if v in variants],
            args.out / "robustness-smooth-tv-vs-parameters.png",
        ),
    ):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
