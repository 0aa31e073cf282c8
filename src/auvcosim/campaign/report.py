"""Campaign report: ``report.md``, CSV summaries and figures from a campaign folder.

:func:`write_report` reads the folder (:mod:`auvcosim.campaign.store`) and writes, into
``DIR/report`` unless told otherwise:

``summary.csv``
    per variant and metric: runs that count (status ok), p5, p50, p95, max, mean;
``failures.csv``
    per variant: runs, ok, diverged, failed, the failure probability
    (diverged + failed) / runs with its 95 % Wilson score interval; with
    ``metrics.error_bound`` also the ok runs whose max|e| after the settling time
    exceeds it ("lost": they completed but lost track) and the probability of a
    failure or a loss, with its interval;
``pairwise.csv``
    per metric where lower is better and ordered pair of variants (A, B),
    on the samples where both are ok (common random numbers): the fraction of
    samples where A is lower than B (with its Wilson interval), ties, and the
    median of A - B; and how often one failed where the other did not;
``sobol.csv`` (Saltelli designs)
    S1 and ST with 95 % bootstrap confidence half-widths, from
    :func:`SALib.analyze.sobol.analyze`, per variant and metric, when every
    run of that variant is ok (a failed run has no metric to analyse); for a
    positive metric spanning more than three decades also those of its log10
    (metric ``log10(IAE)``), since a few runs would carry its variance;
``morris.csv`` (Morris designs)
    mu*, its 95 % confidence half-width, mu and sigma
    (:func:`SALib.analyze.morris.analyze`, on the unit coordinates);
``figures/*.png``
    distributions of each metric per variant, each key metric against each
    parameter, heatmaps of 2-D grids, Sobol bars, Morris mu*-sigma.

Units. The store is SI; here every quantity whose unit contains ``rad`` is
shown in degrees (``rad^2`` as ``deg^2``), the only place where degrees appear.
Seeds of the bootstrap are fixed (:data:`BOOTSTRAP_SEED`), so the same folder
gives the same report.
"""

from __future__ import annotations

import contextlib
import io
import math
import re
import tempfile
import warnings
from pathlib import Path

import numpy as np

from .spec import run_samples, saltelli_rows_per_base
from .store import _atomic_write, read_manifest, read_results, read_samples

__all__ = ["write_report", "wilson", "display", "summary_rows", "failure_rows", "pairwise_rows", "LOWER_IS_BETTER"]

Z95 = 1.959963984540054  # standard normal quantile of 0.975 (two-sided 95 %)
BOOTSTRAP_SEED = 12345  # fixed seed of SALib's bootstrap confidence intervals (any fixed value)
BOOTSTRAP_RESAMPLES = 1000  # SALib's resamples for the confidence intervals; assumed: stable to 2 digits
DPI = 120
PNG_METADATA = {"Software": None}
LOWER_IS_BETTER = (
    "IAE",
    "ISE",
    "ITAE",
    "max_abs_e_after",
    "max_abs_e_steady",
    "sat_fraction",
    "tv_per_s",
    "tv_grid_per_s",
)
PER_FIN = ("sat_fraction.", "max_rate.", "rate_over_fraction.")  # prefixes of per-fin metrics (lower is better)
KEY_METRICS = ("IAE", "max_abs_e_after", "max_abs_e_steady", "tv_per_s")  # figures against every parameter
LABELS = {
    "IAE": "IAE",
    "ISE": "ISE",
    "ITAE": "ITAE",
    "max_abs_e_after": "max |e| after settling",
    "max_abs_e_steady": "max |e| in the steady windows",
    "sat_fraction": "time at the stop",
    "tv_per_s": "actuator TV per second",
    "tv_grid_per_s": "actuator TV per second (grid)",
    "completed_time": "completed time",
    "failure_time": "failure time",
}
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22")


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion ``k/n`` (``(nan, nan)`` for n = 0)."""
    if n <= 0:
        return math.nan, math.nan
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # at k = 0 (k = n) the bound is exactly 0 (1); centre - half would leave a rounding residue
    low = 0.0 if k == 0 else max(0.0, centre - half)
    high = 1.0 if k == n else min(1.0, centre + half)
    return low, high


def display(unit: str) -> tuple[float, str]:
    """Factor and unit to show an SI quantity: every ``rad`` becomes ``deg`` (powers respected)."""
    unit = unit or ""
    factor = 1.0
    for m in re.finditer(r"rad(?:\^(\d+)|(\d+))?", unit):
        factor *= (180.0 / math.pi) ** int(m.group(1) or m.group(2) or 1)
    return factor, unit.replace("rad", "deg")


def _lower_is_better(metric: str) -> bool:
    return metric in LOWER_IS_BETTER or metric.startswith(PER_FIN)


def loss_metric(df) -> str:
    """The metric of the rule for a lost run: max |e| in the steady windows where the campaign has
    them (``metrics.steady_windows`` or ``command_steps``), else max |e| after the settling time."""
    return "max_abs_e_steady" if "max_abs_e_steady" in df else "max_abs_e_after"


FIN_LABELS = {
    "sat_fraction.": ("time at the stop, {}", "fraction of the run"),
    "rate_over_fraction.": ("time over the rate limit, {}", "fraction of the run"),
    "max_rate.": ("max rate of {}", None),
}


def _label(metric: str, unit: str) -> str:
    for prefix, (text, fin_unit) in FIN_LABELS.items():
        if metric.startswith(prefix):
            return f"{text.format(metric.removeprefix(prefix))} [{fin_unit or unit}]"
    name = LABELS.get(metric, metric)
    if metric == "sat_fraction":
        return f"{name} [fraction of the run]"
    return f"{name} [{unit if unit else '1'}]"


# --------------------------------------------------------------------------- tables


def _ok(df, variant: str | None = None):
    sel = df["status"] == "ok"
    if variant is not None:
        sel &= df["variant"] == variant
    return df[sel]


def ended_mask(df):
    """Runs that *ended before the steady window*: status ok, but the metrics ended at their event
    (``metrics.end_signal``, e.g. the surface) before the window of the loss rule started, so the
    window's max |e| is NaN (:mod:`auvcosim.campaign.worker`). Such a run holds nothing: it is neither
    lost nor failed, and counted on its own by :func:`failure_rows`. The worker's message names it;
    a table without messages falls back on the NaN window metric."""
    from .worker import ENDED_BEFORE_WINDOW

    ended = (df["status"] == "ok").to_numpy().copy()
    if "message" in df:
        return ended & df["message"].fillna("").str.startswith(ENDED_BEFORE_WINDOW).to_numpy()
    if loss_metric(df) not in df:
        return np.zeros(len(df), dtype=bool)
    return ended & np.isnan(df[loss_metric(df)].to_numpy(float))


def held_mask(df, error_bound: float | None):
    """Runs that hold: status ok, not ended before the steady window (:func:`ended_mask`) and, with
    ``error_bound``, max |e| after the settling time not above it (a run above it is ``lost``: the rule
    of :func:`failure_rows`)."""
    held = (df["status"] == "ok").to_numpy().copy() & ~ended_mask(df)
    if error_bound is not None and loss_metric(df) in df:
        held &= ~(df[loss_metric(df)].to_numpy(float) > error_bound)
    return held


def _stats(x) -> dict:
    """n, p5/p50/p95 each with its 95 % order-statistic interval, max and mean of the finite ``x``."""
    from .stats import quantile_interval

    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    q = np.percentile(x, [5, 50, 95]) if len(x) else [math.nan] * 3
    row: dict = {"n_ok": len(x), "p5": float(q[0]), "p50": float(q[1]), "p95": float(q[2])}
    row["max"] = float(x.max()) if len(x) else math.nan
    row["mean"] = float(x.mean()) if len(x) else math.nan
    for name, level in (("p5", 0.05), ("p50", 0.5), ("p95", 0.95)):
        qi = quantile_interval(x, level)
        row[f"{name}_low"], row[f"{name}_high"] = (qi.low, qi.high) if len(x) else (math.nan, math.nan)
    return row


def summary_rows(df, metrics: list[str], units: dict, variants: list[str]) -> list[dict]:
    """p5/p50/p95/max/mean per variant and metric over the ok runs, in display units, with the 95 %
    order-statistic interval of each percentile (``p95_high`` = inf: the sample does not bound p95)."""
    rows = []
    for m in metrics:
        f, u = display(units.get(m, ""))
        for v in variants:
            rows.append({"metric": m, "unit": u, "variant": v, **_stats(_ok(df, v)[m].to_numpy(dtype=float) * f)})
    return rows


def performance_rows(df, metrics: list[str], units: dict, variants: list[str], error_bound: float | None):
    """Statistics of :func:`_stats` over the runs that hold (:func:`held_mask`): ``over`` =
    ``common held`` (the samples that every variant holds: the same plants for every law) and
    ``own held`` (each variant's own held runs)."""
    held = df.assign(_held=held_mask(df, error_bound))
    wide = held.pivot(index="sample", columns="variant", values="_held").reindex(columns=variants)
    common = set(wide.index[wide.fillna(False).astype(bool).all(axis=1)])
    rows = []
    for m in metrics:
        f, u = display(units.get(m, ""))
        for over in ("common held", "own held"):
            for v in variants:
                d = held[(held["variant"] == v) & held["_held"]]
                if over == "common held":
                    d = d[d["sample"].isin(common)]
                rows.append({"metric": m, "unit": u, "over": over, "variant": v,
                             **_stats(d[m].to_numpy(float) * f)})  # fmt: skip
    return rows


def failure_rows(df, variants: list[str], error_bound: float | None = None, event: bool = False) -> list[dict]:
    """Per variant: status counts and P(failure) = (diverged + failed) / runs with its Wilson
    interval; with ``error_bound``, also ``lost`` (ok runs with max|e| after the settling time
    above it), P(lost) = lost / runs and P(failure or lost), each with its Wilson interval. With
    ``event`` (the metrics end at an event, ``metrics.end_signal``), also ``ended``: the ok runs that
    ended before the steady window (:func:`ended_mask`), P(ended) with its Wilson interval, and
    P(not held) = (diverged + failed + lost + ended) / runs with its Wilson interval."""
    ended_all = ended_mask(df)
    rows = []
    for v in variants:
        d = df[df["variant"] == v]
        n = len(d)
        counts = {s: int((d["status"] == s).sum()) for s in ("ok", "diverged", "failed")}
        k = counts["diverged"] + counts["failed"]
        lo, hi = wilson(k, n)
        p_fail = k / n if n else math.nan
        row = {"variant": v, "runs": n, **counts, "p_fail": p_fail, "wilson_low": lo, "wilson_high": hi}
        lost = 0
        if error_bound is not None:
            ok = d[d["status"] == "ok"]
            lost = int((ok[loss_metric(df)].to_numpy(float) > error_bound).sum())
            lo2, hi2 = wilson(k + lost, n)
            lo3, hi3 = wilson(lost, n)
            row.update(
                lost=lost, p_fail_or_lost=(k + lost) / n if n else math.nan, lost_wilson_low=lo2, lost_wilson_high=hi2
            )
            row.update(p_lost=lost / n if n else math.nan, p_lost_low=lo3, p_lost_high=hi3)
        if event:
            ended = int(ended_all[(df["variant"] == v).to_numpy()].sum())
            lo4, hi4 = wilson(ended, n)
            bad = k + ended + lost
            lo5, hi5 = wilson(bad, n)
            row.update(ended=ended, p_ended=ended / n if n else math.nan, p_ended_low=lo4, p_ended_high=hi4)
            row.update(p_not_held=bad / n if n else math.nan, not_held_low=lo5, not_held_high=hi5)
        rows.append(row)
    return rows


def pairwise_rows(df, metrics: list[str], units: dict, variants: list[str], error_bound: float | None = None):
    """A against B on common samples, for every metric where lower is better: over the samples both
    hold (:func:`held_mask`; both ok without ``error_bound``), with the Wilson interval of the
    fraction A < B and the median of A - B with its order-statistic interval
    (:func:`auvcosim.campaign.stats.paired_comparison`)."""
    from .stats import paired_comparison

    rows = []
    wide_status = df.pivot(index="sample", columns="variant", values="status")
    wide_held = df.assign(_held=held_mask(df, error_bound)).pivot(index="sample", columns="variant", values="_held")
    wide_held = wide_held.fillna(False).astype(bool)
    for m in metrics:
        if not _lower_is_better(m):
            continue
        f, u = display(units.get(m, ""))
        wide = df.pivot(index="sample", columns="variant", values=m)
        for a in variants:
            for b in variants:
                if a == b or a not in wide or b not in wide:
                    continue
                both = wide_held[a] & wide_held[b]
                xa, xb = wide.loc[both, a].to_numpy(float), wide.loc[both, b].to_numpy(float)
                pc = paired_comparison(xa, xb)
                n = pc.n
                med = pc.median_difference  # of B - A
                rows.append(
                    {
                        "metric": m,
                        "unit": u,
                        "A": a,
                        "B": b,
                        "n_common": n,
                        "frac_A_better": pc.fraction,
                        "wilson_low": pc.low,
                        "wilson_high": pc.high,
                        "frac_ties": pc.ties / n if n else math.nan,
                        "median_A_minus_B": -med.value * f if n else math.nan,
                        "median_low": -med.high * f if n else math.nan,
                        "median_high": -med.low * f if n else math.nan,
                        "A_ok_B_not": int(((wide_status[a] == "ok") & (wide_status[b] != "ok")).sum()),
                        "B_ok_A_not": int(((wide_status[b] == "ok") & (wide_status[a] != "ok")).sum()),
                        "A_holds_B_not": int((wide_held[a] & ~wide_held[b]).sum()),
                        "B_holds_A_not": int((wide_held[b] & ~wide_held[a]).sum()),
                    }
                )
    return rows


def _problem(names: list[str]) -> dict:
    return {"num_vars": len(names), "names": list(names), "bounds": [[0.0, 1.0]] * len(names)}


def sobol_rows(df, manifest: dict, metrics: list[str], variants: list[str]) -> tuple[list[dict], list[str]]:
    """Sobol indices per variant and metric; and notes on what could not be analysed."""
    from SALib.analyze import sobol

    names = list(manifest["parameters"])
    second = bool(manifest["spec"]["design"].get("second_order", False))
    n = manifest["n_samples"]
    rows, notes = [], []
    for v in variants:
        d = df[df["variant"] == v].set_index("sample").reindex(range(n))
        for m in metrics:
            y = d[m].to_numpy(dtype=float)
            bad = int((~np.isfinite(y) | (d["status"] != "ok").to_numpy()).sum())
            if bad:
                notes.append(f"Sobol indices of {m} for `{v}` not computed: {bad} of {n} runs are not ok.")
                continue
            if np.ptp(y) == 0:
                notes.append(f"Sobol indices of {m} for `{v}` not computed: {m} is the same in every run.")
                continue
            targets = [(m, y)]
            if _spans(y, 3):
                # a few runs (e.g. a lost heading) then carry nearly all of the variance and the
                # indices of the raw metric say little; those of its logarithm, of relative changes, do
                targets.append((log_name(m), np.log10(y)))
                notes.append(
                    f"{m} of `{v}` spans {math.log10(y.max() / y.min()):.1f} decades, so a few runs carry"
                    f" most of its variance: the indices of {log_name(m)}, less ruled by those runs, are given too."
                )
            for name, values in targets:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    res = sobol.analyze(
                        _problem(names),
                        values,
                        calc_second_order=second,
                        num_resamples=BOOTSTRAP_RESAMPLES,
                        conf_level=0.95,
                        seed=BOOTSTRAP_SEED,
                    )
                widest = float(np.nanmax(res["ST_conf"]))
                if not widest <= WIDE_INTERVAL:
                    base = n // saltelli_rows_per_base(len(names), second)
                    notes.append(
                        f"Sobol indices of {name} for `{v}`: bootstrap half-widths up to {widest:.3g}, too wide to"
                        f" rank the parameters at N = {base} base samples; only the indices with narrow intervals"
                        " (e.g. a parameter whose ST is near 0 within a few hundredths) say something. More samples"
                        " resolve the rest (the half-widths shrink about as 1/sqrt(N))."
                    )
                rows += _index_rows(v, name, names, res, ("S1", "S1_conf", "ST", "ST_conf"))
    return rows, notes


def sobol_convergence_rows(df, manifest: dict, metrics: list[str], variants: list[str]) -> list[dict]:
    """Sobol indices recomputed on the first 2^k base samples of the Saltelli design (k = 3 .. log2 N;
    the design's rows come in blocks of one base sample), with their bootstrap half-widths: how the
    indices and their intervals move with N. Only where :func:`sobol_rows` analyses the metric."""
    from SALib.analyze import sobol

    names = list(manifest["parameters"])
    second = bool(manifest["spec"]["design"].get("second_order", False))
    n = manifest["n_samples"]
    per = saltelli_rows_per_base(len(names), second)
    base = n // per
    rows: list[dict] = []
    sizes = [2**k for k in range(3, int(math.log2(base)) + 1)] if base >= 8 else []
    if sizes and sizes[-1] != base:
        sizes.append(base)
    for v in variants:
        d = df[df["variant"] == v].set_index("sample").reindex(range(n))
        if (d["status"] != "ok").any():
            continue
        for m in metrics:
            y = d[m].to_numpy(dtype=float)
            if not np.all(np.isfinite(y)) or np.ptp(y) == 0:
                continue
            targets = [(m, y)] + ([(log_name(m), np.log10(y))] if _spans(y, 3) else [])
            for name, values in targets:
                for size in sizes:
                    part = values[: size * per]
                    if np.ptp(part) == 0:
                        continue
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        res = sobol.analyze(_problem(names), part, calc_second_order=second,
                                            num_resamples=BOOTSTRAP_RESAMPLES, conf_level=0.95,
                                            seed=BOOTSTRAP_SEED)  # fmt: skip
                    rows += _index_rows(v, name, names, res, ("S1", "S1_conf", "ST", "ST_conf"), N=size)
    return rows


GIVEN_DATA_BASE = 256  # base samples of a Saltelli design whose A and B rows the given-data indices read


def saltelli_ab_samples(manifest: dict, base: int | None = GIVEN_DATA_BASE) -> np.ndarray:
    """Sample indices of the A and B rows of a Saltelli design (the first and the last row of each
    base sample's block, SALib's layout) of its first ``base`` base samples (all with None): points
    of the base sequence, with no row repeating another's coordinates as the cross rows AB_i do, the
    sample a given-data analysis reads. 2 x 256 rows by default: SALib's delta with its bootstrap costs
    about 50 s of CPU per metric on 1024 rows, and the ranking is there to compare, not to refine."""
    names = list(manifest["parameters"])
    per = saltelli_rows_per_base(len(names), bool(manifest["spec"]["design"].get("second_order", False)))
    n = int(manifest["n_samples"]) if base is None else min(int(manifest["n_samples"]), base * per)
    first = np.arange(0, n, per, dtype=np.int64)
    return np.sort(np.concatenate([first, first + per - 1]))


def _no_warning(*args, **kwargs) -> None:
    return None


MIN_GIVEN_DATA = 20  # held runs below which no given-data index is computed
# RBD-FAST (SALib, M = 10 harmonics) bootstraps on halves of the sample: below ~2 x (2M + 1) runs a half
# cannot resolve the harmonics and every resample gives the same value (a half-width of 0, seen at n = 43)
MIN_RBD_FAST = 50


def given_data_rows(df, samples, manifest: dict, metrics: list[str], variants: list[str], error_bound):
    """Given-data sensitivity (:func:`auvcosim.campaign.stats.given_data_sensitivity`: Borgonovo's delta
    with S1, and RBD-FAST's S1, with 95 % bootstrap half-widths) of each metric per variant over its
    runs that hold (:func:`held_mask`), on the design's unit coordinates of each parameter; and notes."""
    from .stats import given_data_sensitivity

    names = list(manifest["parameters"])
    prefix = "u:" if all(f"u:{p}" in samples.columns for p in names) else "unit:"
    coords = samples.set_index("sample")[[f"{prefix}{p}" for p in names]]
    held = held_mask(df, error_bound)
    rows: list[dict] = []
    notes: list[str] = []
    for v in variants:
        d = df[(df["variant"] == v) & held]
        if len(d) < MIN_GIVEN_DATA:
            notes.append(f"Given-data sensitivity for `{v}` not computed: {len(d)} held runs (at least"
                         f" {MIN_GIVEN_DATA} needed).")  # fmt: skip
            continue
        x = coords.loc[d["sample"].to_numpy()].to_numpy(float)
        for m in metrics:
            y = d[m].to_numpy(float)
            if np.ptp(y[np.isfinite(y)]) == 0 if np.isfinite(y).any() else True:
                continue
            for method, label in (("delta", "delta"), ("rbd_fast", "RBD-FAST")):
                if method == "rbd_fast" and len(d) < MIN_RBD_FAST:
                    notes.append(f"RBD-FAST indices of {m} for `{v}` not computed: {len(d)} held runs (at least"
                                 f" {MIN_RBD_FAST} needed for its bootstrap).")  # fmt: skip
                    continue
                try:
                    with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
                        warnings.simplefilter("ignore")
                        # SALib's delta resets the filter to "once" and warns of every bin merge: the
                        # notices stay out of the log (catch_warnings restores showwarning on exit)
                        warnings.showwarning = _no_warning
                        got = given_data_sensitivity(x, y, names, [[0.0, 1.0]] * len(names), method=method,
                                                     seed=BOOTSTRAP_SEED, resamples=100)  # fmt: skip
                except (ValueError, ZeroDivisionError, np.linalg.LinAlgError) as exc:
                    notes.append(f"{label} indices of {m} for `{v}` not computed: {exc}")
                    continue
                if not all(math.isfinite(r["value"]) for r in got):
                    notes.append(f"{label} indices of {m} for `{v}` not computed: SALib gave NaN on {len(d)} runs.")
                    continue
                for r in got:
                    index = "delta" if r["index"] == "delta" else f"S1 ({label})"
                    rows.append({"variant": v, "metric": m, "n": len(d), "method": label, "parameter": r["parameter"],
                                 "index": index, "value": r["value"], "conf": r["conf"]})  # fmt: skip
    return rows, notes


def _index_rows(variant: str, metric: str, names: list[str], res, keys, **extra) -> list[dict]:
    """One row per parameter of a SALib result: variant, metric, ``extra``, parameter, ``keys``."""
    return [
        {"variant": variant, "metric": metric, **extra, "parameter": p, **{k: float(res[k][j]) for k in keys}}
        for j, p in enumerate(names)
    ]


WIDE_INTERVAL = 0.25  # a bootstrap half-width of an ST beyond which the indices cannot rank parameters


def log_name(metric: str) -> str:
    """Name of the indices of ``log10(metric)`` in ``sobol.csv``."""
    return f"log10({metric})"


def _spans(y, decades: float) -> bool:
    """Whether ``y`` is non-empty, positive and spans more than ``decades`` decades (figures go
    logarithmic at 2; Sobol indices of the log10 are added at 3)."""
    return bool(len(y)) and float(np.min(y)) > 0 and float(np.max(y)) / float(np.min(y)) > 10.0**decades


def _base_metric(name: str) -> str:
    """The metric whose indices ``name`` holds (``log10(IAE)`` -> ``IAE``)."""
    return name.removeprefix("log10(").removesuffix(")") if name.startswith("log10(") else name


def morris_rows(df, samples, manifest: dict, metrics: list[str], units: dict, variants: list[str]):
    from SALib.analyze import morris

    names = list(manifest["parameters"])
    n = manifest["n_samples"]
    levels = int(manifest["spec"]["design"].get("levels", 4))
    prefix = "u:" if all(f"u:{p}" in samples.columns for p in names) else "unit:"  # "unit:" of earlier versions
    x = samples[[f"{prefix}{p}" for p in names]].to_numpy(dtype=float)
    rows, notes = [], []
    for v in variants:
        d = df[df["variant"] == v].set_index("sample").reindex(range(n))
        for m in metrics:
            y = d[m].to_numpy(dtype=float)
            bad = int((~np.isfinite(y) | (d["status"] != "ok").to_numpy()).sum())
            if bad:
                notes.append(f"Morris indices of {m} for `{v}` not computed: {bad} of {n} runs are not ok.")
                continue
            f, u = display(units.get(m, ""))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                res = morris.analyze(
                    _problem(names), x, y * f, num_resamples=BOOTSTRAP_RESAMPLES, num_levels=levels, seed=BOOTSTRAP_SEED
                )
            rows += _index_rows(v, m, names, res, ("mu_star", "mu_star_conf", "mu", "sigma"), unit=u)
    return rows, notes


def _write_csv(path: Path, rows: list[dict]) -> Path:
    import csv

    def write(tmp):
        with open(tmp, "w", newline="", encoding="utf-8") as f:
            if rows:
                w = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
                w.writeheader()
                for r in rows:
                    w.writerow({k: (f"{v:.10g}" if isinstance(v, float) else v) for k, v in r.items()})

    _atomic_write(path, write)  # complete or absent; a symlink at path is replaced, never written through
    return path


# --------------------------------------------------------------------------- figures


def _figure(nrows: int, ncols: int, size):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def _layout(fig, title: str) -> None:
    """The suptitle 0.1 in below the top edge and the axes below it, whatever the figure's height
    (at matplotlib's default position, a fraction of the height, a tall figure's title ran into
    the first row)."""
    height = fig.get_figheight()
    fig.suptitle(title, fontsize=10, y=1.0 - 0.1 / height, va="top")
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - 0.3 / height))


def _save(fig, path: Path) -> Path:
    _atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=DPI, format="png", metadata=dict(PNG_METADATA)))
    return path


def _fig_distributions(df, metrics, units, variants, path: Path) -> Path:
    """Box and dots per variant for every metric that varies (a metric equal in every ok run, e.g. a
    time at the stop that is 0 everywhere, would be an empty panel: it is named in the title instead)."""
    constant = []
    for m in list(metrics):
        x = _ok(df)[m].to_numpy(float)
        x = x[np.isfinite(x)]
        if len(x) and np.ptp(x) == 0:
            constant.append(f"{LABELS.get(m, m)} = {x[0] * display(units.get(m, ''))[0]:.3g}")
    metrics = [m for m in metrics if not any(c.startswith(LABELS.get(m, m) + " =") for c in constant)] or metrics
    ncols = 2 if len(metrics) > 1 else 1
    nrows = math.ceil(len(metrics) / ncols)
    fig, axes = _figure(nrows, ncols, (6.0 * ncols, 0.45 * len(variants) * nrows + 1.4 * nrows + 0.6))
    rng = np.random.default_rng(0)  # jitter of the dots only
    for i, m in enumerate(metrics):
        ax = axes[i // ncols][i % ncols]
        f, u = display(units.get(m, ""))
        data = [_ok(df, v)[m].to_numpy(float) * f for v in variants]
        data = [x[np.isfinite(x)] for x in data]
        pos = np.arange(len(variants))[::-1]
        nonempty = [(p, x) for p, x in zip(pos, data) if len(x)]
        if nonempty:
            ax.boxplot(
                [x for _, x in nonempty],
                positions=[p for p, _ in nonempty],
                orientation="horizontal",
                widths=0.6,
                whis=(5, 95),
                showfliers=False,
                medianprops={"color": "black"},
            )
        for k, (p, x) in enumerate(zip(pos, data)):
            ax.scatter(x, p + rng.uniform(-0.18, 0.18, len(x)), s=9, alpha=0.5, color=COLORS[k % len(COLORS)], lw=0)
        ax.set_yticks(pos, variants, fontsize=8)
        allx = np.concatenate(data) if data else np.array([])
        if _spans(allx, 2):
            ax.set_xscale("log")
        ax.set_xlabel(_label(m, u), fontsize=9)
        ax.grid(True, axis="x", lw=0.3)
    for j in range(len(metrics), nrows * ncols):
        axes[j // ncols][j % ncols].set_visible(False)
    title = "Metric distributions per variant (ok runs; box 25-75 %, whiskers 5-95 %)"
    if constant:
        title += "\nthe same in every run: " + ", ".join(constant)
    _layout(fig, title)
    return _save(fig, path)


def _fig_paired(df, metric, units, variants, error_bound, path: Path) -> Path:
    """Per sample that both hold, B - A of ``metric`` for A = the first variant and each other B:
    sorted, with the median, the zero line and the fraction of samples where B is lower (one panel per B)."""
    from .stats import paired_comparison

    f, u = display(units.get(metric, ""))
    ref = variants[0]
    others = variants[1:]
    held = df.assign(_held=held_mask(df, error_bound))
    wide = held.pivot(index="sample", columns="variant", values=metric)
    hold = held.pivot(index="sample", columns="variant", values="_held").fillna(False).astype(bool)
    ncols = min(2, len(others))
    nrows = math.ceil(len(others) / ncols)
    fig, axes = _figure(nrows, ncols, (5.4 * ncols, 3.4 * nrows + 0.6))
    for i, b in enumerate(others):
        ax = axes[i // ncols][i % ncols]
        both = hold[ref] & hold[b]
        d = (wide.loc[both, b] - wide.loc[both, ref]).to_numpy(float) * f
        order = np.sort(d)
        ax.plot(np.arange(1, len(order) + 1), order, "o", ms=3, color=COLORS[(i + 1) % len(COLORS)])
        ax.axhline(0, color="black", lw=0.6)
        if len(order):
            ax.axhline(
                float(np.median(order)), color="#7f7f7f", ls="--", lw=0.8, label=f"median {np.median(order):.3g}"
            )
            pc = paired_comparison(wide.loc[both, b].to_numpy(float), wide.loc[both, ref].to_numpy(float))
            ax.set_title(f"{b} - {ref}: {b} lower on {pc.wins}/{pc.n} (95 % {pc.low:.2f} to {pc.high:.2f})", fontsize=8)
            if float(np.min(np.abs(order[order != 0]), initial=np.inf)) > 0 and _spans(np.abs(order[order != 0]), 2):
                ax.set_yscale("symlog", linthresh=float(np.percentile(np.abs(order[order != 0]), 10)))
            ax.legend(fontsize=7, loc="upper left")
        ax.set_xlabel("sample, sorted by the difference [rank]", fontsize=9)
        ax.set_ylabel(f"delta {_label(metric, u)}", fontsize=9)
        ax.grid(True, lw=0.3)
    for j in range(len(others), nrows * ncols):
        axes[j // ncols][j % ncols].set_visible(False)
    title = f"Paired difference of {LABELS.get(metric, metric)} per sample"
    _layout(fig, f"{title} (samples both hold; below 0: the law named first in a panel is better)")
    return _save(fig, path)


def _fig_vs_parameters(df, metric, params, units, variants, path: Path) -> Path:
    """``metric`` against each parameter, one row of panels per variant (laws whose values lie decades
    apart would hide each other in one panel): each row has its own y axis, logarithmic where its
    values span two decades; a run that was not ok is a dotted vertical line at its parameter value."""
    ncols = len(params)
    nrows = len(variants)
    fig, axes = _figure(nrows, ncols, (2.3 * ncols + 0.6, 1.9 * nrows + 0.7))
    f, u = display(units.get(metric, ""))
    for k, v in enumerate(variants):
        d = _ok(df, v)
        ys = d[metric].to_numpy(float) * f
        log_y = _spans(ys[np.isfinite(ys)], 2)
        bad = df[(df["variant"] == v) & (df["status"] != "ok")]
        for i, p in enumerate(params):
            ax = axes[k][i]
            fp, up = display(units.get(p, ""))
            ax.scatter(d[p].to_numpy(float) * fp, ys, s=6, alpha=0.6, lw=0, color=COLORS[k % len(COLORS)])
            for x in bad[p].to_numpy(float) * fp:
                ax.axvline(x, color=COLORS[k % len(COLORS)], lw=0.6, ls=":", alpha=0.6)
            if log_y:
                ax.set_yscale("log")
            ax.tick_params(labelsize=6)
            ax.grid(True, lw=0.3)
            if k == nrows - 1:
                ax.set_xlabel(_axis_label(p, up), fontsize=7)
            if i == 0:
                ax.set_ylabel(f"{v}\n{_label(metric, u)}", fontsize=7)
        axes[k][0].set_title(f"{v}: {len(d)} ok runs", fontsize=7, loc="left")
    _layout(fig, f"{LABELS.get(metric, metric)} against each parameter, one row per variant (dotted: runs not ok)")
    return _save(fig, path)


def _axis_label(name: str, unit: str) -> str:
    """``name [unit]``, ``[1]`` for a dimensionless quantity: every axis states its unit."""
    return f"{name} [{unit if unit else '1'}]"


def color_norm(values):
    """Colour scale of a heatmap: logarithmic for a positive metric over more than a decade (e.g. a
    TV that one cell drives up, which would saturate the colours of all the others), else linear."""
    import matplotlib.colors

    vals = np.asarray(values, float)
    vals = vals[np.isfinite(vals)]
    vmin, vmax = (float(vals.min()), float(vals.max())) if len(vals) else (0.0, 1.0)
    return matplotlib.colors.LogNorm(vmin, vmax) if _spans(vals, 1) else matplotlib.colors.Normalize(vmin, vmax)


def _fig_heatmaps(df, metric, params, units, variants, path: Path) -> Path:
    import matplotlib

    pa, pb = params
    f, u = display(units.get(metric, ""))
    fa, ua = display(units.get(pa, ""))
    fb, ub = display(units.get(pb, ""))
    ncols = min(2, len(variants))
    nrows = math.ceil(len(variants) / ncols)
    fig, axes = _figure(nrows, ncols, (5.2 * ncols, 4.0 * nrows + 0.5))
    xa = np.unique(df[pa].to_numpy(float))
    xb = np.unique(df[pb].to_numpy(float))
    vals = df[df["status"] == "ok"][metric].to_numpy(float) * f
    vals = vals[np.isfinite(vals)]
    vmin, vmax = (float(vals.min()), float(vals.max())) if len(vals) else (0.0, 1.0)
    norm = color_norm(vals)
    im = None
    for i, v in enumerate(variants):
        ax = axes[i // ncols][i % ncols]
        grid = np.full((len(xb), len(xa)), np.nan)
        d = df[df["variant"] == v]
        for _, r in d.iterrows():
            ia = int(np.searchsorted(xa, r[pa]))
            ib = int(np.searchsorted(xb, r[pb]))
            grid[ib, ia] = r[metric] * f if r["status"] == "ok" else np.nan
        cmap = matplotlib.colormaps["viridis"].with_extremes(bad="#d0d0d0")
        im = ax.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto", cmap=cmap, norm=norm)
        ax.set_xticks(range(len(xa)), [f"{x * fa:.3g}" for x in xa], fontsize=7, rotation=45)
        ax.set_yticks(range(len(xb)), [f"{x * fb:.3g}" for x in xb], fontsize=7)
        for ib in range(len(xb)):
            for ia in range(len(xa)):
                value = grid[ib, ia]
                if np.isnan(value):
                    ax.text(ia, ib, "x", ha="center", va="center", fontsize=9, color="black")
                    continue
                bright = float(norm(value)) > 0.6 if vmax > vmin else False
                ax.text(ia, ib, f"{value:.3g}", ha="center", va="center", fontsize=7,
                        color="black" if bright else "white")  # fmt: skip
        ax.set_xlabel(_axis_label(pa, ua), fontsize=8)
        ax.set_ylabel(_axis_label(pb, ub), fontsize=8)
        ax.set_title(v, fontsize=9)
    for j in range(len(variants), nrows * ncols):
        axes[j // ncols][j % ncols].set_visible(False)
    if im is not None:
        scale = " (log scale)" if isinstance(norm, matplotlib.colors.LogNorm) else ""
        fig.colorbar(im, ax=[a for row in axes for a in row if a.get_visible()], label=_label(metric, u) + scale,
                     shrink=0.9)  # fmt: skip
    fig.suptitle(f"{LABELS.get(metric, metric)} over the grid (grey x: run not ok)", fontsize=10)
    return _save(fig, path)


def _fig_authority(rows_by_variant: dict, nominal: dict, dmax: float, units: dict, path: Path) -> Path:
    """One panel per variant: every sample on the c2-c3 plane, the lost (or not ok) ones marked, and
    the boundary (c3 - c2 c6 / c5) delta_max = scale max|d| at the smallest and largest scale sampled."""
    from .authority import boundary_c3

    present = list(rows_by_variant)
    ncols = min(3, len(present))
    nrows = math.ceil(len(present) / ncols)
    fig, axes = _figure(nrows, ncols, (4.6 * ncols, 3.8 * nrows + 0.6))
    f2, u2 = display(units.get("plant.c2", ""))
    f3, u3 = display(units.get("plant.c3", ""))
    c5, c6, dm = (float(nominal[k]) for k in ("plant.c5", "plant.c6", "actuator.delta_max"))
    for i, v in enumerate(present):
        ax = axes[i // ncols][i % ncols]
        rs = rows_by_variant[v]
        c2 = np.array([r["plant.c2"] for r in rs])
        c3 = np.array([r["plant.c3"] for r in rs])
        lost = np.array([r["lost"] or r["not_ok"] for r in rs])
        pred = np.array([r["predicted_lost"] for r in rs])
        ax.scatter(c2[~lost] * f2, c3[~lost] * f3, s=9, color="#7f7f7f", lw=0, alpha=0.7, label="held")
        ax.scatter(c2[lost] * f2, c3[lost] * f3, s=28, marker="x", color="#d62728", lw=1.2, label="lost or not ok")
        ax.scatter(c2[pred] * f2, c3[pred] * f3, s=60, facecolors="none", edgecolors="black", lw=0.7,
                   label="below the boundary")  # fmt: skip
        line = np.linspace(c2.min(), c2.max(), 50) if len(c2) else np.array([])
        needs = sorted({round(r["scale_max_d"], 12) for r in rs})
        for need, ls in ((needs[0], "--"), (needs[-1], "-")) if needs else ():
            ax.plot(line * f2, boundary_c3(line, c5, c6, dm, need) * f3, color="black", ls=ls, lw=1.0,
                    label=f"boundary, scale*max|d| = {need:.3g} rad/s^2")  # fmt: skip
            if needs[0] == needs[-1]:
                break
        ax.set_xlabel(_axis_label("plant.c2", u2), fontsize=9)
        ax.set_ylabel(_axis_label("plant.c3", u3), fontsize=9)
        ax.set_title(f"{v}: {int(lost.sum())} lost, {int(pred.sum())} below the boundary", fontsize=9)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=6, loc="best")
    for j in range(len(present), nrows * ncols):
        axes[j // ncols][j % ncols].set_visible(False)
    _layout(fig, "Lost samples against the rudder-authority boundary (c3 - c2*c6/c5)*delta_max = scale*max|d|")
    return _save(fig, path)


def _sobol_label(name: str) -> str:
    base = _base_metric(name)
    label = LABELS.get(base, base)
    return f"log10 of {label}" if base != name else label


def _fig_sobol(rows, metric, variants, params, path: Path) -> Path:
    present = [v for v in variants if any(r["variant"] == v and r["metric"] == metric for r in rows)]
    fig, axes = _figure(1, len(present), (max(4.5, 1.1 * len(params) + 1.5) * len(present), 3.8))
    for i, v in enumerate(present):
        ax = axes[0][i]
        rs = {r["parameter"]: r for r in rows if r["variant"] == v and r["metric"] == metric}
        x = np.arange(len(params))
        s1 = [rs[p]["S1"] for p in params]
        st = [rs[p]["ST"] for p in params]
        ax.bar(x - 0.2, s1, 0.4, yerr=[rs[p]["S1_conf"] for p in params], capsize=3, label="S1 (first order)")
        ax.bar(x + 0.2, st, 0.4, yerr=[rs[p]["ST_conf"] for p in params], capsize=3, label="ST (total)")
        ax.set_xticks(x, params, rotation=30, ha="right", fontsize=8)
        _clip_index_axis(ax, s1 + st, [rs[p]["S1_conf"] for p in params] + [rs[p]["ST_conf"] for p in params])
        ax.axhline(0, color="black", lw=0.5)
        ax.set_title(v, fontsize=9)
        ax.grid(True, axis="y", lw=0.3)
    axes[0][0].set_ylabel(f"Sobol index of {_sobol_label(metric)} [1]", fontsize=9)
    axes[0][0].legend(fontsize=8)
    _layout(fig, "Sobol indices with 95 % bootstrap intervals")
    return _save(fig, path)


INDEX_AXIS = (-0.1, 1.1)  # the axis of an index in [0, 1], whatever its interval; wider bars are clipped


def _clip_index_axis(ax, values, conf) -> None:
    """Index axis fixed to :data:`INDEX_AXIS` (an estimate outside shows the axis it needs); an
    interval reaching beyond it is marked with a note of how far."""
    lo, hi = INDEX_AXIS
    values = np.asarray(values, float)
    conf = np.asarray(conf, float)
    ax.set_ylim(min(lo, float(np.nanmin(values)) - 0.05), max(hi, float(np.nanmax(values)) + 0.05))
    widest = float(np.nanmax(conf)) if len(conf) else 0.0
    if widest > 0.5:
        ax.text(0.02, 0.98, f"intervals clipped: half-widths up to {widest:.2g}", transform=ax.transAxes,
                fontsize=7, va="top", color="#d62728")  # fmt: skip
    ax.axhline(0, color="black", lw=0.5)


def _fig_sobol_convergence(rows, metric, variants, params, path: Path) -> Path:
    """ST (and S1) of each parameter against the number N of base samples, with 95 % bootstrap
    intervals, and below them the largest half-width of each against N with the 1/sqrt(N) slope."""
    present = [v for v in variants if any(r["variant"] == v and r["metric"] == metric for r in rows)]
    fig, axes = _figure(3, len(present), (max(8.0, 5.2 * len(present)), 9.4))
    for i, v in enumerate(present):
        mine = [r for r in rows if r["variant"] == v and r["metric"] == metric]
        for j, key in enumerate(("ST", "S1")):
            ax = axes[j][i]
            for k, p in enumerate(params):
                rs = sorted((r for r in mine if r["parameter"] == p), key=lambda r: r["N"])
                n = np.array([r["N"] for r in rs], float) * (1.0 + 0.03 * (k - len(params) / 2))  # dodge
                ax.errorbar(n, [r[key] for r in rs], yerr=[r[f"{key}_conf"] for r in rs], fmt="o-", ms=3, lw=0.8,
                            capsize=2, color=COLORS[k % len(COLORS)], label=p)  # fmt: skip
            ax.set_xscale("log", base=2)
            ax.set_ylim(*INDEX_AXIS)
            ax.axhline(0, color="black", lw=0.5)
            ax.set_xlabel("N (base samples of the Saltelli design) [1]", fontsize=9)
            ax.set_ylabel(f"{key} of {_sobol_label(metric)} [1]", fontsize=9)
            ax.set_title(f"{v}: {key}", fontsize=9)
            ax.grid(True, lw=0.3)
        ax = axes[2][i]
        sizes = sorted({r["N"] for r in mine})
        for key, color in (("ST", COLORS[0]), ("S1", COLORS[1])):
            widest = [max(r[f"{key}_conf"] for r in mine if r["N"] == n) for n in sizes]
            ax.plot(sizes, widest, "o-", ms=3, lw=0.9, color=color, label=f"largest half-width of {key}")
        if sizes:
            last = max(r["S1_conf"] for r in mine if r["N"] == sizes[-1])
            ref = last * np.sqrt(sizes[-1] / np.asarray(sizes, float))
            ax.plot(sizes, ref, color="#7f7f7f", ls=":", lw=0.9, label="slope 1/sqrt(N)")
        ax.axhline(0.05, color="black", ls="--", lw=0.8, label="0.05")
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xlabel("N (base samples of the Saltelli design) [1]", fontsize=9)
        ax.set_ylabel("95 % bootstrap half-width [1]", fontsize=9)
        ax.set_title(f"{v}: largest interval half-width", fontsize=9)
        ax.grid(True, lw=0.3, which="both")
        ax.legend(fontsize=7, loc="upper right")
    axes[0][0].legend(fontsize=7, loc="best", ncols=2)
    _layout(fig, "Sobol indices against N with 95 % bootstrap intervals (index axes clipped to the index range)")
    return _save(fig, path)


def _fig_given_data(rows, metric, variants, params, path: Path) -> Path:
    """delta and the first-order S1 (delta's and RBD-FAST's) per parameter, with 95 % bootstrap intervals."""
    present = [v for v in variants if any(r["variant"] == v and r["metric"] == metric for r in rows)]
    fig, axes = _figure(1, len(present), (max(4.5, 1.1 * len(params) + 1.5) * len(present), 3.8))
    kinds = ("delta", "S1 (delta)", "S1 (RBD-FAST)")
    for i, v in enumerate(present):
        ax = axes[0][i]
        x = np.arange(len(params))
        vals, confs = [], []
        for k, kind in enumerate(kinds):
            rs = {r["parameter"]: r for r in rows if r["variant"] == v and r["metric"] == metric and r["index"] == kind}
            if not rs:
                continue
            y = [rs[p]["value"] if p in rs else math.nan for p in params]
            c = [rs[p]["conf"] if p in rs else math.nan for p in params]
            ax.bar(x + (k - 1) * 0.27, y, 0.27, yerr=c, capsize=2, label=kind, color=COLORS[k])
            vals += y
            confs += c
        ax.set_xticks(x, params, rotation=30, ha="right", fontsize=8)
        _clip_index_axis(ax, vals, confs)
        n = next((r["n"] for r in rows if r["variant"] == v and r["metric"] == metric), 0)
        ax.set_title(f"{v} (n = {n} held runs)", fontsize=9)
        ax.set_ylabel(f"index of {LABELS.get(metric, metric)} [1]", fontsize=9)
        ax.grid(True, axis="y", lw=0.3)
    axes[0][0].legend(fontsize=7)
    _layout(fig, "Given-data sensitivity (delta moment-independent, first order S1) with 95 % bootstrap intervals")
    return _save(fig, path)


def _fig_morris(rows, metric, variants, path: Path) -> Path:
    present = [v for v in variants if any(r["variant"] == v and r["metric"] == metric for r in rows)]
    fig, axes = _figure(1, len(present), (4.8 * len(present), 4.0))
    for i, v in enumerate(present):
        ax = axes[0][i]
        rs = [r for r in rows if r["variant"] == v and r["metric"] == metric]
        ax.errorbar([r["mu_star"] for r in rs], [r["sigma"] for r in rs], xerr=[r["mu_star_conf"] for r in rs],
                    fmt="o", ms=4, capsize=3)  # fmt: skip
        for r in rs:
            ax.annotate(r["parameter"], (r["mu_star"], r["sigma"]), fontsize=7, xytext=(3, 3),
                        textcoords="offset points")  # fmt: skip
        unit = rs[0]["unit"] if rs else ""
        ax.set_xlabel(f"mu* [{unit}]", fontsize=9)
        ax.set_ylabel(f"sigma [{unit}]", fontsize=9)
        ax.set_title(v, fontsize=9)
        ax.grid(True, lw=0.3)
    _layout(fig, f"Morris screening of {LABELS.get(metric, metric)} (per whole range of each parameter)")
    return _save(fig, path)


# --------------------------------------------------------------------------- report


def _windows_text(metrics: dict) -> str:
    """The steady windows of a spec's ``[metrics]`` in words."""
    if metrics.get("steady_windows"):
        return ", ".join(f"[{a:g}, {b:g}] s" for a, b in metrics["steady_windows"])
    steps = ", ".join(f"{t:g}" for t in metrics.get("command_steps", []))
    return f"(from {metrics.get('settling_time', 0):g} s after each command step at {steps} s to the next)"


def _with_intervals(row: dict) -> dict:
    """A copy of a statistics row whose p5/p50/p95 read ``value [low, high]``."""

    def g(x):
        return "" if isinstance(x, float) and math.isnan(x) else f"{x:.4g}"

    out = dict(row)
    for k in ("p5", "p50", "p95"):
        if not math.isnan(row[k]):
            out[k] = f"{g(row[k])} [{g(row[k + '_low'])}, {g(row[k + '_high'])}]"
    return out


def _md_table(rows: list[dict], columns: list[tuple[str, str]]) -> str:
    def fmt(v):
        if isinstance(v, float):
            return "" if math.isnan(v) else f"{v:.4g}"
        return str(v)

    head = "| " + " | ".join(h for _, h in columns) + " |\n"
    head += "|" + "---|" * len(columns) + "\n"
    return head + "".join("| " + " | ".join(fmt(r[k]) for k, _ in columns) + " |\n" for r in rows)


def _describe(name: str, dist: dict, unit: str) -> str:
    f, u = display(unit)
    rel = dist.get("relative", False)
    if rel:
        f = 1.0
    kind = dist["distribution"]

    def s(x):
        return f"{x * f:.4g}"

    if kind in ("uniform", "loguniform"):
        text = f"{kind} [{s(dist['low'])}, {s(dist['high'])}]"
    elif kind == "normal":
        text = f"normal(mean {s(dist['mean'])}, std {s(dist['std'])})"
    elif kind == "truncnormal":
        text = f"normal(mean {s(dist['mean'])}, std {s(dist['std'])})"
        text += f" truncated to [{s(dist['low'])}, {s(dist['high'])}]"
    else:
        vals = dist["values"]
        text = "levels " + ", ".join(str(v) if isinstance(v, bool) else s(v) for v in vals)
    if u and u != "1" and not rel:
        text += f" {u}"
    elif rel:
        text += " (x nominal)"
    if "points" in dist:
        text += f", {dist['points']} grid points"
    return f"`{name}`: {text}"


class ReportError(ValueError):
    """The report cannot be written where asked."""


def write_report(folder, out=None, log=print) -> list[Path]:
    """Write the report of the campaign in ``folder``; returns the written paths.

    Parameters
    ----------
    folder : path-like
        A campaign folder (``run_campaign``'s output).
    out : path-like, optional
        Where to write (default ``folder/report``).
    log : callable
        Receives one line at the end.
    """
    folder = Path(folder)
    manifest = read_manifest(folder)
    df = read_results(folder)
    samples = read_samples(folder)
    out = Path(out) if out is not None else folder / "report"
    figs = out / "figures"
    for d in (out, figs):
        if d.is_symlink() or (d.exists() and not d.is_dir()):
            raise ReportError(f"{d}: exists and is not a folder (or is a symlink); give another --out")
    try:
        figs.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=figs, prefix=".probe-")  # noqa: SIM115
        probe.close()
    except OSError as exc:
        raise ReportError(f"{out}: cannot write the report there ({exc.strerror or exc})") from None
    spec = manifest["spec"]
    if spec["design"]["method"] == "optimize":  # candidates, not laws: history, best gains, convergence
        from .optimize import write_report as optimize_report

        return optimize_report(folder, out, manifest, df, log)
    units = manifest["units"]
    variants = list(manifest["variants"])
    params = list(manifest["parameters"])
    ok = df[df["status"] == "ok"]
    # metrics that no ok run has (e.g. failure_time) say nothing per variant
    metric_cols = [m for m in manifest["metrics"] if m in ok and np.isfinite(ok[m].to_numpy(float)).any()]
    lower = [m for m in metric_cols if _lower_is_better(m)]
    method = spec["design"]["method"]
    ran = run_samples(manifest)  # design.only's samples, else every sample of the table
    total = len(ran) * len(variants)
    written: list[Path] = []

    summary = summary_rows(df, metric_cols, units, variants)
    error_bound = spec["metrics"].get("error_bound")
    failures = failure_rows(df, variants, error_bound, event=bool(spec["metrics"].get("end_signal")))
    pairs = pairwise_rows(df, lower, units, variants, error_bound)
    written += [_write_csv(out / "summary.csv", summary), _write_csv(out / "failures.csv", failures)]
    written.append(_write_csv(out / "pairwise.csv", pairs))
    perf: list[dict] = []
    if error_bound is not None:
        perf = performance_rows(df, metric_cols, units, variants, error_bound)
        written.append(_write_csv(out / "performance.csv", perf))
    authority_rows: dict[str, list[dict]] = {}
    authority_text = ""
    authority_notes: list[str] = []
    if error_bound is not None and {"plant.c2", "plant.c3"} <= set(params) and len(df):
        from .authority import boundary_rows, describe, max_disturbance, plant_constants

        for v in variants:
            rows_v, why = boundary_rows(df, manifest, v, error_bound)
            if why:
                authority_notes.append(f"Rudder-authority boundary for `{v}` not drawn: {why}.")
                continue
            authority_rows[v] = rows_v
        if authority_rows:
            first = next(iter(authority_rows))
            nominal, _ = plant_constants(manifest, first)
            st = manifest["settings"][first]
            dmax = max_disturbance(float(st["start_time"] or 0.0), float(st["stop_time"]), float(st["step"]))
            authority_text = describe(nominal, dmax)
            flat = [{"variant": v, **r} for v, rs in authority_rows.items() for r in rs]
            written.append(_write_csv(out / "authority.csv", flat))
            written.append(_fig_authority(authority_rows, nominal, dmax, units, figs / "authority-c2-c3.png"))
    sob: list[dict] = []
    notes: list[str] = []
    mor: list[dict] = []
    if method == "saltelli":
        sob, notes = sobol_rows(df, manifest, lower, variants)
        written.append(_write_csv(out / "sobol.csv", sob))
    if method == "morris":
        mor, notes = morris_rows(df, samples, manifest, lower, units, variants)
        written.append(_write_csv(out / "morris.csv", mor))
    conv: list[dict] = []
    if sob:
        conv = sobol_convergence_rows(df, manifest, [m for m in KEY_METRICS if m in lower], variants)
        if conv:
            written.append(_write_csv(out / "sobol-convergence.csv", conv))
    given: list[dict] = []
    if method in ("lhs", "montecarlo", "saltelli") and params and len(df):
        part = df[df["sample"].isin(saltelli_ab_samples(manifest))] if method == "saltelli" else df
        given, given_notes = given_data_rows(part, samples, manifest, [m for m in KEY_METRICS if m in lower],
                                             variants, error_bound)  # fmt: skip
        notes = notes + given_notes
        if given:
            written.append(_write_csv(out / "sensitivity.csv", given))

    fig_links = []
    if authority_rows:
        fig_links.append(
            ("Lost samples on the c2-c3 plane and the rudder-authority boundary", "figures/authority-c2-c3.png")
        )
    if lower and len(df):
        written.append(_fig_distributions(df, lower, units, variants, figs / "distributions.png"))
        fig_links.append(("Metric distributions per variant", "figures/distributions.png"))
    if len(variants) > 1 and "IAE" in lower and len(df):
        written.append(_fig_paired(df, "IAE", units, variants, error_bound, figs / "paired-IAE.png"))
        fig_links.append((f"Paired IAE difference per sample against `{variants[0]}`", "figures/paired-IAE.png"))
    if params and len(df):
        for m in [k for k in KEY_METRICS if k in lower]:
            name = f"vs-parameters-{m}.png"
            written.append(_fig_vs_parameters(df, m, params, units, variants, figs / name))
            fig_links.append((f"{LABELS.get(m, m)} against each parameter", f"figures/{name}"))
    if method == "grid" and len(params) == 2 and len(df):
        for m in [k for k in ("IAE", "tv_per_s", "max_abs_e_after") if k in lower]:
            name = f"heatmap-{m}.png"
            written.append(_fig_heatmaps(df, m, params, units, variants, figs / name))
            fig_links.append((f"{LABELS.get(m, m)} over the grid", f"figures/{name}"))
    for m in [k for k in KEY_METRICS if k in lower]:
        for sm in (m, log_name(m)):
            if sob and any(r["metric"] == sm for r in sob):
                name = f"sobol-{sm.replace('(', '-').replace(')', '')}.png"
                written.append(_fig_sobol(sob, sm, variants, params, figs / name))
                fig_links.append((f"Sobol indices of {_sobol_label(sm)}", f"figures/{name}"))
        for sm in (m, log_name(m)):
            if conv and any(r["metric"] == sm for r in conv):
                name = f"sobol-convergence-{sm.replace('(', '-').replace(')', '')}.png"
                written.append(_fig_sobol_convergence(conv, sm, variants, params, figs / name))
                fig_links.append((f"Sobol indices of {_sobol_label(sm)} against N", f"figures/{name}"))
        if given and any(r["metric"] == m for r in given):
            name = f"sensitivity-{m}.png"
            written.append(_fig_given_data(given, m, variants, params, figs / name))
            fig_links.append((f"Given-data sensitivity of {LABELS.get(m, m)}", f"figures/{name}"))
        if mor and any(r["metric"] == m for r in mor):
            name = f"morris-{m}.png"
            written.append(_fig_morris(mor, m, variants, figs / name))
            fig_links.append((f"Morris screening of {LABELS.get(m, m)}", f"figures/{name}"))

    md = [f"# Campaign report: {spec['name']}\n\n"]
    if spec.get("description"):
        md.append(spec["description"].strip() + "\n\n")
    run = spec["run"]
    md.append(
        f"- system: `{Path(manifest['system']).name}` (SHA-256 {manifest['system_sha256'][:12]}), "
        f"spec hash {manifest['spec_sha256'][:12]}\n"
        f"- design: {method}, {manifest['n_samples']} samples"
        + (f", seed {spec['design']['seed']}" if "seed" in spec["design"] else "")
        + (f"; {len(ran)} of them run (design.only)" if "only" in spec["design"] else "")
        + f"; {len(variants)} variants on the same samples; {len(df)} of {total} runs stored\n"
        f"- runs: stop time {manifest['settings'][variants[0]]['stop_time']:g} s, "
        f"algorithm {run['algorithm']}, steps "
        + ", ".join(sorted({f"{s['step']:g} s" for s in manifest["settings"].values()}))
        + f", wall-time limit {run['timeout']:g} s per run\n"
        f"- metrics at every communication step; error {' - '.join(spec['metrics']['error'])}, "
        f"max |e| after {spec['metrics']['settle_time']:g} s"
        + (f", actuator {spec['metrics']['actuator']}" if spec["metrics"].get("actuator") else "")
        + "\n- angles in degrees here only (the store is SI)\n\n"
    )
    if params:
        md.append("Uncertain parameters:\n\n")
        md += [f"- {_describe(p, spec['parameters'][p], units.get(p, ''))}\n" for p in params]
        md.append("\n")
    md.append("Variants: " + ", ".join(f"`{v}`" for v in variants) + "\n\n")
    if len(df) < total:
        md.append(f"**Incomplete:** {total - len(df)} runs are missing; run the campaign again to finish it.\n\n")

    md.append("## Failures\n\nFailure = diverged or failed; 95 % Wilson score interval.")
    columns = [
        ("variant", "variant"),
        ("runs", "runs"),
        ("ok", "ok"),
        ("diverged", "diverged"),
        ("failed", "failed"),
        ("p_fail", "P(failure)"),
        ("wilson_low", "95 % low"),
        ("wilson_high", "95 % high"),
    ]
    if error_bound is not None:
        scale, unit = display(units.get("max_abs_e_after", ""))
        if loss_metric(df) == "max_abs_e_steady":
            where = "in the steady windows " + _windows_text(spec["metrics"])
        else:
            where = f"after {spec['metrics']['settle_time']:g} s"
        md.append(
            f" Lost = completed (ok) but max |e| {where} above the bound"
            f" `metrics.error_bound` = {error_bound * scale:.4g} {unit}."
        )
        columns += [
            ("lost", "lost"),
            ("p_lost", "P(lost)"),
            ("p_lost_low", "95 % low"),
            ("p_lost_high", "95 % high"),
            ("p_fail_or_lost", "P(failure or lost)"),
            ("lost_wilson_low", "95 % low"),
            ("lost_wilson_high", "95 % high"),
        ]
    if spec["metrics"].get("end_signal"):
        md.append(
            f" Ended = completed (ok) but the metrics ended at `{spec['metrics']['end_signal']}` reaching"
            f" {spec['metrics'].get('end_at', 0.0):g} before the steady window started: no max |e| there, so"
            " the run holds nothing, and it is neither lost nor failed. Not held = failure, lost or ended."
        )
        columns += [
            ("ended", "ended"),
            ("p_ended", "P(ended)"),
            ("p_ended_low", "95 % low"),
            ("p_ended_high", "95 % high"),
            ("p_not_held", "P(not held)"),
            ("not_held_low", "95 % low"),
            ("not_held_high", "95 % high"),
        ]
    md.append("\n\n")
    md.append(_md_table(failures, columns))
    bad = df[df["status"] != "ok"]
    if len(bad):
        md.append("\nFirst runs that were not ok:\n\n")
        for _, r in bad.head(10).iterrows():
            md.append(f"- sample {r['sample']}, `{r['variant']}`: {r['status']}: {str(r['message'])[:300]}\n")
    if authority_rows:
        md.append(
            "\nRudder authority: a plant with (c3 - c2*c6/c5) * delta_max below scale * max|d| cannot hold a"
            " heading against d(t) whatever the law (the static balance of the heading and sideslip rows; see"
            f" docs/robustness.md). Here {authority_text}. Per sample: `authority.csv`.\n\n"
        )
        for v, rs in authority_rows.items():
            pred = {r["sample"] for r in rs if r["predicted_lost"]}
            lost = {r["sample"] for r in rs if r["lost"] or r["not_ok"]}
            md.append(
                f"- `{v}`: {len(pred)} samples below the boundary, {len(lost)} lost or not ok;"
                f" {len(pred & lost)} in both, {len(lost - pred)} lost above it, {len(pred - lost)} held below it\n"
            )
    notes = notes + authority_notes
    pct = [("variant", "variant"), ("n_ok", "n"), ("p5", "p5 [95 % interval]"), ("p50", "p50 [95 % interval]"),
           ("p95", "p95 [95 % interval]"), ("max", "max"), ("mean", "mean")]  # fmt: skip
    md.append(
        "\n## Metrics per variant (ok runs)\n\nEach percentile with its 95 % distribution-free interval from"
        " order statistics (inf: the sample is too small to bound it on that side).\n\n"
    )
    for m in metric_cols:
        rows = [r for r in summary if r["metric"] == m]
        if not rows:
            continue
        md.append(f"### {_label(m, rows[0]['unit'])}\n\n")
        md.append(_md_table([_with_intervals(r) for r in rows], pct) + "\n")
    if perf:
        md.append(
            "## Performance over the runs that hold\n\nRuns that are ok and not lost. *common held*: the samples"
            " that every variant holds (the same plants for every law); *own held*: each variant's held runs."
            " All metrics: `performance.csv`.\n\n"
        )
        for m in [k for k in KEY_METRICS if k in metric_cols]:
            rows = [r for r in perf if r["metric"] == m]
            md.append(f"### {_label(m, rows[0]['unit'])}\n\n")
            md.append(_md_table([_with_intervals(r) for r in rows], [("over", "over"), *pct]) + "\n")
    if pairs and len(variants) > 1:
        md.append(
            "## Pairwise comparison on common samples\n\nFraction of samples "
            + ("that both variants hold (ok and not lost)" if error_bound is not None else "(both runs ok)")
            + " where A's metric is lower than B's, with its 95 % Wilson interval, and the median of A - B"
            " with its 95 % order-statistic interval. All metrics: `pairwise.csv`.\n\n"
        )
        for m in [k for k in ("IAE", "tv_per_s") if k in lower]:
            rows = [r for r in pairs if r["metric"] == m and variants.index(r["A"]) < variants.index(r["B"])]
            md.append(f"### {_label(m, rows[0]['unit'] if rows else '')}\n\n")
            md.append(
                _md_table(
                    rows,
                    [
                        ("A", "A"),
                        ("B", "B"),
                        ("n_common", "n"),
                        ("frac_A_better", "A < B"),
                        ("wilson_low", "95 % low"),
                        ("wilson_high", "95 % high"),
                        ("median_A_minus_B", "median A - B"),
                        ("median_low", "95 % low"),
                        ("median_high", "95 % high"),
                        ("A_holds_B_not", "A holds, B not"),
                        ("B_holds_A_not", "B holds, A not"),
                    ],
                )  # fmt: skip
                + "\n"
            )
    if sob:
        md.append("## Sobol indices (Saltelli design)\n\nS1: first order, ST: total; +- 95 % bootstrap half-width.\n\n")
        order = {m: (lower.index(_base_metric(m)), m != _base_metric(m)) for m in {r["metric"] for r in sob}}
        for m in sorted(order, key=lambda k: order[k]):
            md.append(f"### {_sobol_label(m)}\n\n")
            md.append(
                _md_table(
                    [r for r in sob if r["metric"] == m],
                    [
                        ("variant", "variant"),
                        ("parameter", "parameter"),
                        ("S1", "S1"),
                        ("S1_conf", "+-"),
                        ("ST", "ST"),
                        ("ST_conf", "+-"),
                    ],
                )  # fmt: skip
                + "\n"
            )
    if conv:
        md.append(
            "## Convergence of the Sobol indices\n\nThe indices recomputed on the first N base samples of the"
            " design (N = 8, 16, ...), each with its 95 % bootstrap half-width: `sobol-convergence.csv` and the"
            " figures. A ranking holds only where the intervals at the largest N separate.\n\n"
        )
        last = max(r["N"] for r in conv)
        widest: dict[tuple, float] = {}
        for r in conv:
            if r["N"] == last:
                key = (r["variant"], r["metric"])
                widest[key] = max(widest.get(key, 0.0), r["ST_conf"])
        md += [
            f"- `{v}`, {_sobol_label(m)}: largest ST half-width {w:.3g} at N = {last}\n" for (v, m), w in widest.items()
        ]
        md.append("\n")
    if given:
        md.append(
            "## Given-data sensitivity\n\nFrom the robustness sample itself (no Saltelli design), over each"
            " variant's held runs, on the design's unit coordinates: Borgonovo's moment-independent delta and"
            " first-order S1 (SALib delta) and RBD-FAST's S1, +- 95 % bootstrap half-width (100 resamples)."
            " All rows: `sensitivity.csv`.\n\n"
        )
        for m in [k for k in KEY_METRICS if any(r["metric"] == k for r in given)]:
            md.append(f"### {LABELS.get(m, m)}\n\n")
            table: dict[tuple, dict] = {}
            for r in given:
                if r["metric"] == m:
                    t = table.setdefault(
                        (r["variant"], r["parameter"]), {"variant": r["variant"], "parameter": r["parameter"]}
                    )
                    t[r["index"]] = f"{r['value']:.3f} +- {r['conf']:.3f}"
            cols = [("variant", "variant"), ("parameter", "parameter")]
            cols += [(k, k) for k in ("delta", "S1 (delta)", "S1 (RBD-FAST)")]
            md.append(_md_table([{k: t.get(k, "") for k, _ in cols} for t in table.values()], cols) + "\n")
    if mor:
        md.append(
            "## Morris screening\n\nmu*: mean |elementary effect| per whole range of a parameter (quantile scale).\n\n"
        )
        for m in sorted({r["metric"] for r in mor}, key=lower.index):
            md.append(f"### {LABELS.get(m, m)}\n\n")
            md.append(
                _md_table(
                    [r for r in mor if r["metric"] == m],
                    [
                        ("variant", "variant"),
                        ("parameter", "parameter"),
                        ("mu_star", "mu*"),
                        ("mu_star_conf", "+-"),
                        ("sigma", "sigma"),
                        ("unit", "unit"),
                    ],
                )  # fmt: skip
                + "\n"
            )
    if notes:
        md.append("## Notes\n\n" + "".join(f"- {n}\n" for n in notes) + "\n")
    if fig_links:
        md.append("## Figures\n\n" + "".join(f"![{t}]({p})\n\n" for t, p in fig_links))
    md.append(
        "Files: `summary.csv`, `failures.csv`, `pairwise.csv`"
        + (", `performance.csv`" if perf else "")
        + (", `authority.csv`" if authority_rows else "")
        + (", `sobol.csv`" if method == "saltelli" else "")
        + (", `morris.csv`" if method == "morris" else "")
        + (", `sobol-convergence.csv`" if conv else "")
        + (", `sensitivity.csv`" if given else "")
        + "; the rows themselves: `results/*.parquet` in the campaign folder.\n"
    )
    _atomic_write(out / "report.md", lambda tmp: Path(tmp).write_text("".join(md), "utf-8"))
    written.insert(0, out / "report.md")
    log(f"wrote {len(written)} files into {out}")
    return written
