"""Reproduce Sections 5 and 6 of the paper: the canonical Section 5 scenario of paper notes §5
(every variant) and the Section 6 climb (every climb variant).

``reproduce(out_dir)`` builds the FMUs and the heading SSP inside ``out_dir/build``, runs every
variant with the project's master (Gauss-Seidel, 1 ms) or, with ``engine="monolithic"``, with the
pure models, writes one CSV per variant (10 ms grid) under ``out_dir/runs``, figures like the
paper's Figs. 5-9 for each comparison group and the metrics table (Markdown and CSV); then the
climb system (``out_dir/climb``: one CSV per variant, Figs. 11-15, ``climb_metrics.md``/``.csv``).
Nothing is written outside ``out_dir``.
"""

import math
import multiprocessing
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


def _run_one(job):
    """Run one variant; returns (name, structured array, units). Top level for multiprocessing."""
    name, engine, ssp, stop_time, csv_path = job
    if engine == "monolithic":
        from .monolithic import simulate_heading
        from .systems.heading import variant_parameters

        _, reading, law, mode, sw = _variant_table()[name]
        every = int(round(OUTPUT_INTERVAL / P.SAMPLE_PERIOD))
        try:
            data = simulate_heading(
                variant_parameters(reading, law, mode, sw),
                stop_time=stop_time,
                step=P.SAMPLE_PERIOD,
                record_every=every,
            )
        except ValueError as exc:
            return name, None, {}, f"{type(exc).__name__}: {exc}"
        return name, data, {n: "" for n in data.dtype.names}, None
    from .master import SimulationError, simulate

    try:
        result = simulate(
            ssp,
            parameter_set=name,
            stop_time=stop_time,
            output_interval=OUTPUT_INTERVAL,
            record=list(RECORD),
            output_csv=csv_path,
        )
    except SimulationError as exc:  # a diverging law is a result too: keep what ran, say why
        return name, exc.result.data, exc.result.units, str(exc)
    return name, result.data, result.units, None


def _run_climb(job):
    """Run one climb variant with the master; returns (name, data, failure or None)."""
    name, ssp, csv_path = job
    from .climb_report import RECORD as CLIMB_RECORD
    from .master import SimulationError, simulate

    try:
        result = simulate(
            ssp, parameter_set=name, output_interval=OUTPUT_INTERVAL, record=list(CLIMB_RECORD), output_csv=csv_path
        )
    except SimulationError as exc:
        return name, exc.result.data, str(exc)
    return name, result.data, None


def reproduce_climb(out_dir, ssp, variants=None, log=print):
    """The Section 6 climb: every variant through the master, figures and table in ``out_dir``."""
    from .climb_report import climb_metrics, climb_table, write_climb_report
    from .systems.climb import VARIANTS

    out = Path(out_dir)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    names = list(VARIANTS) if not variants else list(variants)
    results, rows, notes = {}, [], []
    for name in names:
        name, data, failure = _run_climb((name, ssp, out / "runs" / f"{name}.csv"))
        log(f"ran climb {name}" + (f": FAILED: {failure}" if failure else ""))
        if data is not None and len(data) > 1:
            results[name] = data
            rows.append((name, climb_metrics(data, DELTA_MAX)))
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


def _drawn_union(drawn):
    return set().union(*drawn) if drawn else set()


def reproduce(out_dir, stop_time=None, variants=None, jobs=1, engine="cosim", log=print, climb=True):
    """Run the Section 5 variants and write figures, CSVs and the metrics table into ``out_dir``.

    Returns the list of written paths.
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
    out.mkdir(parents=True, exist_ok=True)
    ssp = None
    if engine == "cosim" or climb:
        build = out / "build"
        build_all(build / "fmus", log=lambda *a: None)
        packed = build_systems(build / "fmus", build / "ssp", log=lambda *a: None, ssd_folder=None)
        ssp = packed["heading"]
        log(f"built FMUs and {', '.join(str(p) for p in packed.values())}")
    runs = out / "runs"
    runs.mkdir(exist_ok=True)
    work = [(n, engine, ssp, stop_time, runs / f"{n}.csv") for n in names]
    results, failures = {}, {}

    def collect(item):
        name, data, _, failure = item
        if data is not None and len(data) > 1:
            results[name] = data
        if failure:
            failures[name] = failure
            log(f"ran {name}: FAILED: {failure}")
        else:
            log(f"ran {name}")

    if jobs > 1 and len(work) > 1:
        ctx = multiprocessing.get_context("spawn")
        with ctx.Pool(min(jobs, len(work))) as pool:
            for item in pool.imap(_run_one, work):
                collect(item)
    else:
        for job in work:
            collect(_run_one(job))
    written = [runs / f"{n}.csv" for n in names if engine == "cosim"]
    rows = []
    for n in names:
        if n in results:
            m = report.metrics(results[n], DELTA_MAX)
            m["completed_s"] = float(results[n]["time"][-1])
            rows.append((n, m))
    md, csv = report.metrics_table(rows)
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
        written += reproduce_climb(out / "climb", packed["climb"], log=log)
    log(f"wrote {len(written)} files into {out}")
    return written
