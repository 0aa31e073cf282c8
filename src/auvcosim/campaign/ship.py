"""Ship a study's data beside its docs: the result table, the report tables and what produced them.

``python -m auvcosim.campaign.ship DIR DEST`` reads the campaign folder ``DIR`` (verified, as every
reader of the store) and writes into ``DEST``:

``results.parquet``
    one row per (sample, variant): sample, variant, the sampled parameters (SI), every metric, status
    and message, ordered by sample then variant (the run host, worker and wall time are left out: they
    say where and how fast a run ran, not what it computed, and would change the file at every run);
``summary.csv``, ``failures.csv``, ``pairwise.csv`` (and ``performance.csv`` with an error bound)
    the report's tables recomputed from that table (:mod:`auvcosim.campaign.report`);
``study.json``
    the spec's name and SHA-256, the system's file name and SHA-256, the sample table's SHA-256, the
    kind of each FMU of the system (``native`` C or ``pythonfmu``, from its modelDescription's
    generationTool) and the library versions of the run;
``README.md``
    the key numbers in a table generated from the CSVs (:func:`key_numbers`).

An optimize campaign (:mod:`auvcosim.campaign.optimize`) ships ``history.csv`` (every candidate)
and ``tuned.toml`` (the best gains as a variant) instead of the law tables, and a README with the
best gains and the objective of the start and of the best.

A test recomputes every table and the README from ``results.parquet`` and ``study.json``, so no number
in them is copied by hand.
"""

from __future__ import annotations

import json
import re
import sys
import zipfile
from pathlib import Path

import numpy as np

DROP = ("worker", "wall_s", "attempts")  # where and how fast, not what: left out of the shipped table


def fmu_kinds(system_path: Path) -> dict[str, str]:
    """``{fmu file: "native" | "pythonfmu" | generationTool}`` of the FMUs in an SSP archive."""
    kinds: dict[str, str] = {}
    with zipfile.ZipFile(system_path) as ssp:
        for name in sorted(n for n in ssp.namelist() if n.endswith(".fmu")):
            with ssp.open(name) as raw, zipfile.ZipFile(raw) as fmu:
                md = fmu.read("modelDescription.xml").decode("utf-8", "replace")
            m = re.search(r'generationTool="([^"]*)"', md)
            tool = m.group(1) if m else ""
            kinds[Path(name).name] = (
                "native" if "native build" in tool else "pythonfmu" if "pythonfmu" in tool.lower() else tool
            )
    return kinds


def unit_samples(spec):
    """The sample table of ``spec`` (regenerated from the spec alone) as the DataFrame of unit
    coordinates the sensitivity analyses read: ``sample`` and one ``u:<parameter>`` column each."""
    import pandas as pd

    from .design import sample_table

    table = sample_table(spec)
    cols = {"sample": np.arange(len(table), dtype=np.int64)}
    cols.update({f"u:{p}": table.unit[:, j] for j, p in enumerate(table.names)})
    return pd.DataFrame(cols)


def tables(df, manifest: dict, samples=None, pairwise: bool = True, given=()) -> dict[str, list[dict]]:
    """The report's tables of a result table (the shipped one or a campaign folder's).

    Saltelli designs add ``sobol.csv`` and ``sobol-convergence.csv``; with ``samples`` (the unit
    coordinates, :func:`unit_samples`) and ``given`` (metric names) a Saltelli, LHS or Monte Carlo
    design also adds the given-data ``sensitivity.csv`` of those metrics (a Saltelli design's over the
    A and B rows of :func:`auvcosim.campaign.report.saltelli_ab_samples`), when it has enough held runs.
    ``pairwise=False`` leaves out ``pairwise.csv`` (a study of settings, e.g. sample periods, whose
    every-pair comparison on the same plant says nothing and would be most of the files)."""
    from .report import (
        KEY_METRICS,
        failure_rows,
        given_data_rows,
        pairwise_rows,
        performance_rows,
        saltelli_ab_samples,
        sobol_convergence_rows,
        sobol_rows,
        summary_rows,
    )

    units = manifest["units"]
    variants = list(manifest["variants"])
    ok = df[df["status"] == "ok"]
    metric_cols = [m for m in manifest["metrics"] if m in ok and np.isfinite(ok[m].to_numpy(float)).any()]
    from .report import _lower_is_better

    lower = [m for m in metric_cols if _lower_is_better(m)]
    bound = manifest["spec"]["metrics"].get("error_bound")
    out = {
        "summary.csv": summary_rows(df, metric_cols, units, variants),
        "failures.csv": failure_rows(df, variants, bound, event=bool(manifest["spec"]["metrics"].get("end_signal"))),
    }
    if pairwise:
        out["pairwise.csv"] = pairwise_rows(df, lower, units, variants, bound)
    if bound is not None:
        out["performance.csv"] = performance_rows(df, metric_cols, units, variants, bound)
    method = manifest["spec"]["design"]["method"]
    key = [m for m in KEY_METRICS if m in lower]
    if method == "saltelli":
        sob, _ = sobol_rows(df, manifest, lower, variants)
        if sob:
            out["sobol.csv"] = sob
            conv = sobol_convergence_rows(df, manifest, key, variants)
            if conv:
                out["sobol-convergence.csv"] = conv
    wanted = [m for m in given if m in lower]
    if samples is not None and wanted and manifest["parameters"] and method in ("saltelli", "lhs", "montecarlo"):
        part = df[df["sample"].isin(saltelli_ab_samples(manifest))] if method == "saltelli" else df
        rows, _ = given_data_rows(part, samples, manifest, wanted, variants, bound)
        if rows:
            out["sensitivity.csv"] = rows
    return out


def key_numbers(csv_tables: dict[str, list[dict]], study: dict) -> str:
    """README text: per variant P(lost) and the IAE percentiles with their intervals, and who beats whom."""

    def g(x) -> str:
        return f"{float(x):.4g}"

    lines = [
        f"# Study data: {study['spec_name']}\n\n",
        f"Spec `campaigns/{study['spec_name']}.toml` (SHA-256 {study['spec_sha256'][:12]}), system"
        f" `{study['system']}` (SHA-256 {study['system_sha256'][:12]}), FMUs: "
        + ", ".join(f"{k} ({v})" for k, v in study["fmu_kinds"].items())
        + f". {study['runs']} runs. Files: `results.parquet` (one row per run) and the report's CSV"
        " tables, all recomputed from it by `tests/campaign/test_campaign_shipped.py`.\n\n",
        "| variant | runs | P(lost) [95 % interval] | IAE p50 [95 % interval] | IAE p95 [95 % interval] |\n",
        "|---|---|---|---|---|\n",
    ]
    fail = {r["variant"]: r for r in csv_tables["failures.csv"]}
    summ = {r["variant"]: r for r in csv_tables["summary.csv"] if r["metric"] == "IAE"}
    for v, f in fail.items():
        s = summ.get(v)
        lost = f"{g(f['p_lost'])} [{g(f['p_lost_low'])}, {g(f['p_lost_high'])}]" if "p_lost" in f else ""
        iae = (
            [f"{g(s[q])} [{g(s[q + '_low'])}, {g(s[q + '_high'])}] {s['unit']}" for q in ("p50", "p95")]
            if s
            else ["", ""]
        )
        lines.append(f"| {v} | {f['runs']} | {lost} | {iae[0]} | {iae[1]} |\n")
    lines.append("\n")
    for r in csv_tables.get("pairwise.csv", []):
        if r["metric"] == "IAE":
            lines.append(
                f"- IAE of `{r['A']}` below `{r['B']}` on {round(float(r['frac_A_better']) * int(r['n_common']))} of"
                f" {r['n_common']} common samples"
                f" (95 % {g(r['wilson_low'])} to {g(r['wilson_high'])}), median A - B {g(r['median_A_minus_B'])}"
                f" {r['unit']}\n"
            )
    return "".join(lines)


def csv_text(rows: list[dict]) -> str:
    """The CSV text of report rows, formatted as :func:`auvcosim.campaign.report._write_csv` writes them."""
    if not rows:
        return ""
    head = ",".join(rows[0]) + "\n"
    body = "".join(",".join(f"{v:.10g}" if isinstance(v, float) else str(v) for v in r.values()) + "\n" for r in rows)
    return head + body


def read_csv_text(text: str) -> list[dict]:
    import csv
    import io

    return list(csv.DictReader(io.StringIO(text)))


def ship(folder, dest, metrics=None, parameters=True, pairwise=True, given=()) -> list[Path]:
    """Write the study data of the campaign ``folder`` into ``dest`` (see the module docstring).

    ``metrics`` (names) keeps only those metric columns, and ``parameters=False`` leaves out the
    sampled parameter columns, which the spec regenerates bit for bit (``study.json`` keeps the
    sample table's SHA-256, which a reader checks): a large design then still ships in a few hundred kB.
    ``pairwise=False`` ships no ``pairwise.csv``; ``given`` (metric names) ships their given-data
    ``sensitivity.csv`` (:func:`tables`).
    """
    from .spec import run_samples
    from .store import read_manifest, read_results, read_samples

    folder, dest = Path(folder), Path(dest)
    manifest = read_manifest(folder)
    df = read_results(folder)
    optimize = manifest["spec"]["design"]["method"] == "optimize"
    n = len(run_samples(manifest)) * len(manifest["variants"])  # design.only's samples, else the table's
    if optimize:  # every evaluated candidate complete (differential evolution may stop before its budget)
        counts = df.groupby("variant").size()
        n = len(df) if (counts == manifest["n_samples"]).all() and len(counts) else n
    if len(df) != n:
        raise SystemExit(f"auvcosim: error: {folder}: {len(df)} of {n} runs stored; finish the campaign first")
    order = {v: i for i, v in enumerate(manifest["variants"])}
    df = df.assign(_v=df["variant"].map(order)).sort_values(["sample", "_v"]).drop(columns=["_v", *DROP])
    df = df.reset_index(drop=True)
    dropped: list[str] = []
    if metrics is not None:
        unknown = sorted(set(metrics) - set(manifest["metrics"]))
        if unknown:
            raise SystemExit(f"auvcosim: error: {folder}: no metric {', '.join(unknown)} in the campaign")
        dropped += [m for m in manifest["metrics"] if m not in metrics and m in df]
    if not parameters:
        dropped += [p for p in manifest["parameters"] if p in df]
    df = df.drop(columns=dropped)
    dest.mkdir(parents=True, exist_ok=True)
    written = []
    df.to_parquet(dest / "results.parquet", index=False)
    written.append(dest / "results.parquet")
    study = {
        "spec_name": manifest["spec"]["name"],
        "spec_sha256": manifest["spec_sha256"],
        "system": Path(manifest["system"]).name,
        "system_sha256": manifest["system_sha256"],
        "samples_sha256": manifest["samples_sha256"],
        "fmu_kinds": fmu_kinds(Path(manifest["system"])),
        "runs": n,
        "manifest": {k: manifest[k] for k in ("spec", "units", "variants", "metrics", "n_samples", "parameters")},
        "settings": {
            v: {k: s[k] for k in ("start_time", "stop_time", "step", "algorithm", "parameter_set", "nominals")}
            for v, s in manifest["settings"].items()
        },
        "versions": manifest.get("versions", {}),
        "columns_left_out": dropped,
        "parameters_in_table": bool(parameters),
        "pairwise": bool(pairwise),
        "given_data": list(given),
    }
    (dest / "study.json").write_text(json.dumps(study, indent=1, sort_keys=True) + "\n", "utf-8")
    written.append(dest / "study.json")
    if optimize:
        study["manifest"]["optimize"] = manifest["optimize"]
        (dest / "study.json").write_text(json.dumps(study, indent=1, sort_keys=True) + "\n", "utf-8")
        return written + optimize_files(df, study, dest)
    samples = read_samples(folder)
    samples = samples[["sample", *[c for c in samples.columns if c.startswith("u:")]]]
    texts = {name: csv_text(rows) for name, rows in tables(df, study["manifest"], samples, pairwise, given).items()}
    for name, text in texts.items():
        (dest / name).write_text(text, "utf-8")
        written.append(dest / name)
    readme = key_numbers({k: read_csv_text(t) for k, t in texts.items()}, study)
    (dest / "README.md").write_text(readme, "utf-8")
    written.append(dest / "README.md")
    return written


def optimize_texts(df, study: dict) -> dict[str, str]:
    """``history.csv``, ``tuned.toml`` and ``README.md`` of a shipped optimize campaign, from its result table."""
    from .optimize import _decision_order, best_of, history, tuned_toml

    m = study["manifest"]
    o = m["spec"]["optimize"]
    rows = history(df, m["spec"], m)
    best, first = best_of(rows), rows[0]
    names = _decision_order(m)
    vset = study["settings"][m["optimize"]["variant"]]["parameter_set"]
    own = m["spec"]["variants"].get(m["optimize"]["variant"], {}).get("parameters", {})  # the variant's overrides
    comment = (
        f"Tuned by campaigns/{study['spec_name']}.toml (spec SHA-256 {study['spec_sha256'][:12]}): {o['statistic']} "
        f"of {o['metric']}\nover {m['n_samples']} Latin-hypercube samples of the box, candidate {best['candidate']} "
        f"of {len(rows)}."
    )

    def g(x) -> str:
        return f"{float(x):.6g}"

    unit = m["units"].get(o["metric"], "")
    readme = (
        f"# Study data: {study['spec_name']}\n\nSpec `campaigns/{study['spec_name']}.toml` (SHA-256 "
        f"{study['spec_sha256'][:12]}), system `{study['system']}` (SHA-256 {study['system_sha256'][:12]}), FMUs: "
        + ", ".join(f"{k} ({v})" for k, v in study["fmu_kinds"].items())
        + f". {study['runs']} runs: {len(rows)} candidates x {m['n_samples']} samples. Files: `results.parquet`,"
        " `history.csv` (every candidate) and `tuned.toml` (the best as a variant), recomputed from the"
        " table by `tests/campaign/test_numbers_robustness_climb.py`.\n\n"
        f"Objective: {o['statistic']} of {o['metric']} [{unit}] over the held runs + {g(o['lost_penalty'])} per run"
        " not held.\n\n| parameter | start | best |\n|---|---|---|\n"
        + "".join(f"| `{k}` | {g(m['optimize']['start'][k])} | {g(best[k])} |\n" for k in names)
        + f"\n- start (e0000): objective {g(first['objective'])}, {first['lost']} runs not held\n"
        f"- best ({best['candidate']}): objective {g(best['objective'])}, {best['lost']} runs not held\n"
    )
    return {
        "history.csv": csv_text(rows),
        "tuned.toml": tuned_toml(o["tuned_variant"], vset, {**own, **{k: best[k] for k in names}}, comment),
        "README.md": readme,
    }


def optimize_files(df, study: dict, dest: Path) -> list[Path]:
    out = []
    for name, text in optimize_texts(df, study).items():
        (dest / name).write_text(text, "utf-8")
        out.append(dest / name)
    return out


def main(argv=None) -> None:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m auvcosim.campaign.ship", description="Ship a study's data.")
    ap.add_argument("folder", help="campaign folder")
    ap.add_argument("dest", help="destination folder (docs/studies/<study>)")
    ap.add_argument("--metrics", help="comma-separated metric columns to keep (default: all)")
    ap.add_argument("--no-parameters", action="store_true", help="leave out the sampled parameter columns")
    ap.add_argument("--no-pairwise", action="store_true", help="ship no pairwise.csv (a study of settings)")
    ap.add_argument("--given-data", default="", help="comma-separated metrics whose given-data indices to ship")
    args = ap.parse_args(argv)
    keep = [m for m in args.metrics.split(",") if m] if args.metrics else None
    from .store import StoreError

    try:
        written = ship(args.folder, args.dest, metrics=keep, parameters=not args.no_parameters,
                       pairwise=not args.no_pairwise, given=[m for m in args.given_data.split(",") if m])  # fmt: skip
    except (StoreError, OSError) as exc:
        raise SystemExit(f"auvcosim: error: {exc}") from None
    for p in written:
        print(p)


if __name__ == "__main__":
    main(sys.argv[1:])
