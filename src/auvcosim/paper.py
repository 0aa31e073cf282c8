"""Reproduce Sections 5 and 6 of the paper: the canonical Section 5 scenario of paper notes §5
(every variant) and the Section 6 climb (every climb variant).

``reproduce(out_dir)`` builds the FMUs and the SSP systems inside ``out_dir/build`` and runs every
variant as a grid campaign of :mod:`auvcosim.campaign` (one sample, one run per variant, on an
embedded Dask cluster of ``jobs`` process workers; the campaign folders are ``out_dir/campaign`` and
``out_dir/climb/campaign``), or, with ``engine="monolithic"``, the pure models one after the other.
It writes one CSV per variant (10 ms grid) under ``out_dir/runs``, figures like the paper's
Figs. 5-9 for each comparison group and the metrics table (Markdown and CSV); then the climb
(``out_dir/climb``: one CSV per variant, Figs. 11-15, ``climb_metrics.md``/``.csv``). Nothing is
written outside ``out_dir``.

Metrics of the co-simulation come from the master's streaming ``Metrics`` observer at every 1 ms
communication step: IAE, ISE, the time at the stop, the rudder's total variation per second at
every step (``TV_delta_step_deg_per_s``) and on the 10 ms grid (``TV_delta_deg_per_s``, the
chattering measure of paper notes §2, comparable with earlier tables), max |e| over the second
half of the run, |e| at the end. ``max_abs_delta_deg`` is read from the 10 ms record.
"""

import math
import shutil
from pathlib import Path

from .models import params as P

RECORD = (
    "plant.psi",
    "plant.w",
    "plant.beta",
    "plant.d",
    "actuator.delta_r",
    "actuator.du_r",
    "controller.u",
    "controller.s",
    "controller.e",
    "controller.r",
    "controller.psi_d",
    "controller.h_hat1",
    "controller.h_hat2",
    "controller.b_hat",
    "controller.rho_hat",
    "controller.D_hat",
    "controller.g_hat",
    "controller.mu_hat",
    "controller.c3_hat",
    "controller.w_aw",
)
OUTPUT_INTERVAL = 0.01  # s: the 10 ms grid of the chattering metric (paper notes §2 and §5)
DELTA_MAX = 12.0 * math.pi / 180.0  # rad, Section 5 saturation (35)

# Comparison groups -> variants (figures are drawn per group, like the paper's Figs. 5-9).
GROUPS = {
    "C-literal-sgn": ("C-pid", "C-asmc-literal-sgn", "C-asmc-do-literal-sgn", "C-asmc-do-aw-literal-sgn"),
    "C-literal-bl": ("C-pid", "C-asmc-literal-bl", "C-asmc-do-literal-bl", "C-asmc-do-aw-literal-bl"),
    "C-robust-bl": ("C-pid", "C-asmc-robust-bl", "C-asmc-do-robust-bl", "C-asmc-do-aw-robust-bl"),
    "U1-bl": ("U1-pid", "U1-asmc-literal-bl", "U1-asmc-do-aw-literal-bl", "U1-asmc-do-aw-robust-bl"),
}


def _variant_table():
    return {v[0]: v for v in P.variants()}


def _monolithic(name, stop_time):
    """One variant with the pure models; returns (structured array or None, failure or None)."""
    from .monolithic import simulate_heading
    from .systems.heading import variant_parameters

    _, reading, law, mode, sw = _variant_table()[name]
    every = int(round(OUTPUT_INTERVAL / P.SAMPLE_PERIOD))
    try:
        data = simulate_heading(
            variant_parameters(reading, law, mode, sw), stop_time=stop_time, step=P.SAMPLE_PERIOD, record_every=every
        )
    except ValueError as exc:
        return None, f"{type(exc).__name__}: {exc}"
    return data, None


def _grid_campaign(name, ssp, variants, stop_time, record, metrics):
    """The spec of a grid campaign without uncertain parameters: one run per variant (its parameter set)."""
    from .campaign.spec import parse_spec

    run = {"timeout": 7200.0}
    if stop_time is not None:
        run["stop_time"] = float(stop_time)
    raw = {
        "name": name,
        "system": {"path": str(Path(ssp).resolve())},
        "run": run,
        "design": {"method": "grid"},
        "variants": {v: {"parameter_set": v} for v in variants},
        "metrics": metrics,
        "record": {"signals": list(record), "interval": OUTPUT_INTERVAL},
    }
    return parse_spec(raw, base_dir=None, source=name)


def _run_campaign(spec, folder, runs_dir, jobs, log):
    """Run a grid campaign afresh into ``folder``; move each run's CSV to ``runs_dir/<variant>.csv``.

    Returns {variant: (Result or None, row)}.
    """
    from .campaign import read_results, run_campaign
    from .master import Result
    from .master.result import sidecar_path

    shutil.rmtree(folder, ignore_errors=True)  # a reproduction starts from nothing, like the files it writes
    run_campaign(spec, folder, workers=jobs, log=log)
    runs_dir.mkdir(parents=True, exist_ok=True)
    out = {}
    for _, row in read_results(folder).iterrows():
        result = None
        # a run that did not complete left 0.partial.csv (the master never gives it the final name)
        for name, target in (("0.csv", f"{row['variant']}.csv"), ("0.partial.csv", f"{row['variant']}.partial.csv")):
            src, dst = folder / "runs" / row["variant"] / name, runs_dir / target
            if src.is_file():
                src.replace(dst)
                if sidecar_path(src).is_file():  # units, status and run metadata travel with it
                    sidecar_path(src).replace(sidecar_path(dst))
                result = Result.from_csv(dst)
                break
        out[row["variant"]] = (result, row)
    return out


def _failure(row):
    return None if row["status"] == "ok" else f"{row['status']}: {row['message']}"


def reproduce_climb(out_dir, ssp, variants=None, log=print, jobs=1):
    """The Section 6 climb: every variant through the campaign engine, figures and table in ``out_dir``."""
    from .climb_report import RECORD as CLIMB_RECORD
    from .climb_report import climb_metrics, climb_table, write_climb_report
    from .systems.climb import VARIANTS

    out = Path(out_dir)
    names = list(VARIANTS) if not variants else list(variants)
    metrics = {"error": ["plant.theta", "guidance.theta_setpoint"]}  # the table is computed from the records
    spec = _grid_campaign("climb", ssp, names, None, CLIMB_RECORD, metrics)
    runs = _run_campaign(spec, out / "campaign", out / "runs", jobs, log)
    results, rows, notes = {}, [], []
    for name in names:
        result, row = runs[name]
        failure = _failure(row)
        log(f"ran climb {name}" + (f": FAILED: {failure}" if failure else ""))
        if result is not None and len(result.data) > 1:
            results[name] = result.data
            rows.append((name, climb_metrics(result.data, DELTA_MAX)))
        if failure:
            notes.append(f"- `{name}`: {failure}\n")
    md, csv = climb_table(rows)
    if notes:
        md += "\nRuns that stopped before the horizon:\n\n" + "".join(notes)
    (out / "climb_metrics.md").write_text(md, "utf-8")
    (out / "climb_metrics.csv").write_text(csv, "utf-8")
    written = [out / "climb_metrics.md", out / "climb_metrics.csv"]
    if results:
        written += write_climb_report(results, out / "figures", DELTA_MAX)
    return written


def _cosim_metrics(row, result, stop_time):
    """The metrics table row of one co-simulated variant (full-rate metrics; max |delta| from the 10 ms record)."""
    import numpy as np

    deg = 180.0 / math.pi
    m = {
        "IAE_deg_s": row["IAE"] * deg,
        "ISE_deg2_s": row["ISE"] * deg * deg,
        "sat_fraction": row["sat_fraction"],
        "TV_delta_deg_per_s": row["tv_grid_per_s"] * deg,
        "TV_delta_step_deg_per_s": row["tv_per_s"] * deg,
        "max_abs_e_tail_deg": row["max_abs_e_after"] * deg,
        "final_abs_e_deg": abs(row["final.plant.psi"] - row["final.controller.psi_d"]) * deg,
        "tail_start_s": 0.5 * stop_time,
        "completed_s": row["completed_time"],
    }
    if result is not None and len(result.data):
        m["max_abs_delta_deg"] = float(np.max(np.abs(result.data["actuator.delta_r"]))) * deg
    return m


def _drawn_union(drawn):
    return set().union(*drawn) if drawn else set()


def reproduce(out_dir, stop_time=None, variants=None, jobs=1, engine="cosim", log=print, climb=True, fmus="pythonfmu"):
    """Run the Section 5 variants and write figures, CSVs and the metrics table into ``out_dir``.

    ``fmus``: co-simulate the pythonfmu FMUs (default) or their native C twins (``"native"``; the
    same numbers bit for bit, in the master's compiled kernel). Returns the list of written paths.
    """
    from . import report
    from .build import build_all, build_systems

    out = Path(out_dir)
    stop_time = P.HORIZON if stop_time is None else float(stop_time)
    table = _variant_table()
    names = list(table) if not variants else list(dict.fromkeys(variants))
    unknown = [n for n in names if n not in table]
    if unknown:
        raise ValueError(f"unknown variant(s) {', '.join(unknown)}; known: {', '.join(table)}")
    if engine not in ("cosim", "monolithic"):
        raise ValueError(f"engine = {engine!r} is not allowed: cosim or monolithic")
    if jobs < 1:
        raise ValueError(f"jobs = {jobs} is not allowed: it must be >= 1")
    if fmus not in ("pythonfmu", "native"):
        raise ValueError(f"fmus = {fmus!r} is not allowed: pythonfmu or native")
    out.mkdir(parents=True, exist_ok=True)
    packed = None
    if engine == "cosim" or climb:
        build = out / "build"
        build_all(build / "fmus", log=lambda *a: None)
        packed = build_systems(build / "fmus", build / "ssp", log=lambda *a: None, ssd_folder=None)
        if fmus == "native":
            from .native.build import build_native

            build_native(build, log=lambda *a: None, versions=(2,))
            packed = {name: build / "native" / "ssp" / path.name for name, path in packed.items()}
        log(f"built {fmus} FMUs and {', '.join(str(p) for p in packed.values())}")
    runs = out / "runs"
    runs.mkdir(exist_ok=True)
    results, failures, rows = {}, {}, []
    if engine == "cosim":
        metrics = {
            "error": ["plant.psi", "controller.psi_d"],
            "settle_time": 0.5 * stop_time,  # max |e| over the second half, after the first transient
            "actuator": "actuator.delta_r",
            "actuator_limit": DELTA_MAX,
            "final": ["plant.psi", "controller.psi_d"],
            "grid": OUTPUT_INTERVAL,
        }
        spec = _grid_campaign("reproduce-paper", packed["heading"], names, stop_time, RECORD, metrics)
        done = _run_campaign(spec, out / "campaign", runs, jobs, log)
        for n in names:
            result, row = done[n]
            failure = _failure(row)
            log(f"ran {n}" + (f": FAILED: {failure}" if failure else ""))
            if failure:
                failures[n] = failure
            if result is not None and len(result.data) > 1:
                results[n] = result.data
                rows.append((n, _cosim_metrics(row, result, stop_time)))
    else:
        for n in names:
            data, failure = _monolithic(n, stop_time)
            log(f"ran {n}" + (f": FAILED: {failure}" if failure else ""))
            if failure:
                failures[n] = failure
            if data is not None and len(data) > 1:
                results[n] = data
                m = report.metrics(data, DELTA_MAX)
                m["completed_s"] = float(data["time"][-1])
                rows.append((n, m))
    written = [runs / f"{n}.csv" for n in names if engine == "cosim" and (runs / f"{n}.csv").is_file()]
    md, csv = report.metrics_table(rows)
    if engine == "cosim":
        md += (
            "\nIAE, ISE, time at the stop and `TV_delta_step_deg_per_s` at every 1 ms communication step; "
            "`TV(delta_r)` on the 10 ms grid; max |delta_r| from the 10 ms record.\n"
        )
    if failures:
        md += "\nRuns that stopped before the horizon (metrics over the completed part):\n\n"
        md += "".join(f"- `{n}`: {msg}\n" for n, msg in failures.items())
    (out / "metrics.md").write_text(md, "utf-8")
    (out / "metrics.csv").write_text(csv, "utf-8")
    written += [out / "metrics.md", out / "metrics.csv"]
    drawn: set = set()  # a group whose present variants were all drawn already adds only copies
    for group, members in GROUPS.items():
        present = {n: results[n] for n in members if n in results}
        if present and not set(present) <= _drawn_union(drawn):
            drawn.add(frozenset(present))
            written += report.write_report(present, out / "figures", DELTA_MAX, prefix=f"{group}_")
    if climb:
        written += reproduce_climb(out / "climb", packed["climb"], log=log, jobs=jobs)
    log(f"wrote {len(written)} files into {out}")
    return written
