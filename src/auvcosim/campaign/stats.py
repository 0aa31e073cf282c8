"""Statistics of a campaign's result table with their uncertainty: pure functions, no I/O.

* :func:`quantile_interval`: a percentile and its distribution-free confidence interval from order
  statistics (the binomial argument; exact coverage, no assumption on the distribution), with the
  interval open at an end where the sample is too small to bound it;
* :func:`paired_comparison`: how often variant A beats variant B on the same samples (common random
  numbers), with the Wilson interval of that fraction and the median paired difference;
* :func:`given_data_sensitivity`: sensitivity indices from any sample of the inputs (a Latin
  hypercube or Monte Carlo robustness sample), no Saltelli design needed: SALib's delta
  (moment-independent, with bootstrap intervals), RBD-FAST (first order) and PAWN (median KS);
* :func:`wrap_angle`: an angle error mapped to (-pi, pi], so a run that turns the long way round
  is not scored as one that lost the heading.

The Wilson interval itself is :func:`auvcosim.campaign.report.wilson`'s formula, repeated here as
:func:`wilson` so that this module stands alone (the report imports it from here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

Z95 = 1.959963984540054  # two-sided 95 % normal quantile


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


@dataclass(frozen=True)
class QuantileInterval:
    """A sample quantile and its distribution-free confidence interval.

    ``value``: numpy's default (linear) estimate. ``low``/``high``: the order statistics
    X_(l) <= xi_q <= X_(u) with P >= ``coverage``; ``-inf``/``inf`` where no order statistic of
    the sample bounds the quantile at that confidence (too few runs beyond it). ``n``: finite
    values used.
    """

    q: float
    value: float
    low: float
    high: float
    coverage: float
    n: int


def quantile_interval(values, q: float, confidence: float = 0.95) -> QuantileInterval:
    """The ``q`` quantile (0 < q < 1) of ``values`` and its ``confidence`` interval from order statistics.

    The number of values below the true quantile is Binomial(n, q); the interval [X_(l), X_(u)]
    (1-based ranks) is the narrowest near-symmetric pair with
    P(l <= B < u) >= confidence, B ~ Binomial(n, q). For q = 0.95 the upper end needs n >= 72
    (0.95^72 < 0.025); below that ``high`` is ``inf`` (the data do not bound p95 from above), and
    with n = 96 it is the sample's largest value.
    NaN values are dropped.
    """
    if not 0.0 < q < 1.0:
        raise ValueError(f"q = {q!r} is not in (0, 1)")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence = {confidence!r} is not in (0, 1)")
    x = np.sort(np.asarray(values, dtype=float))
    x = x[~np.isnan(x)]
    n = int(x.size)
    if n == 0:
        return QuantileInterval(q, math.nan, -math.inf, math.inf, 0.0, 0)
    from scipy.stats import binom

    value = float(np.quantile(x, q))
    alpha = 1.0 - confidence
    cdf = binom.cdf(np.arange(n + 1), n, q)  # cdf[k] = P(B <= k), B = values below the true quantile
    # lower rank l (1-based): the largest with P(B <= l - 1) <= alpha/2 (0: none, no lower bound)
    lo_rank = min(int(np.searchsorted(cdf, alpha / 2, side="right")), n)
    # upper rank u: the smallest with P(B >= u) = 1 - P(B <= u - 1) <= alpha/2 (n + 1: none)
    ok = np.nonzero(1.0 - cdf[:-1] <= alpha / 2)[0]
    up_rank = int(ok[0]) + 1 if ok.size else n + 1
    low = float(x[lo_rank - 1]) if lo_rank >= 1 else -math.inf
    high = float(x[up_rank - 1]) if up_rank <= n else math.inf
    coverage = float(cdf[up_rank - 1] - (cdf[lo_rank - 1] if lo_rank >= 1 else 0.0))  # P(l <= B <= u - 1)
    return QuantileInterval(q, value, low, high, float(coverage), n)


@dataclass(frozen=True)
class PairedComparison:
    """A beats B on ``wins`` of ``n`` common samples (lower is better), ``ties`` equal; the 95 % Wilson
    interval of the win fraction ``wins / n``; the median of B - A and its order-statistic interval."""

    wins: int
    ties: int
    n: int
    fraction: float
    low: float
    high: float
    median_difference: QuantileInterval


def paired_comparison(a, b) -> PairedComparison:
    """Compare metric values ``a`` and ``b`` of two variants on the same samples (NaN pairs dropped)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"paired values have different shapes {a.shape} and {b.shape}")
    keep = ~(np.isnan(a) | np.isnan(b))
    a, b = a[keep], b[keep]
    n = int(a.size)
    wins, ties = int(np.sum(a < b)), int(np.sum(a == b))
    low, high = wilson(wins, n)
    return PairedComparison(wins, ties, n, wins / n if n else math.nan, low, high, quantile_interval(b - a, 0.5))


def given_data_sensitivity(
    x, y, names, bounds, method: str = "delta", seed: int = 0, resamples: int = 100
) -> list[dict]:
    """Sensitivity indices of output ``y`` to inputs ``x`` (n x d) from any sample, e.g. an LHS robustness design.

    ``method``: ``"delta"`` (Borgonovo's moment-independent delta with bootstrap intervals, and the
    first-order S1 estimate beside it), ``"rbd_fast"`` (first-order S1 with bootstrap intervals) or
    ``"pawn"`` (median Kolmogorov-Smirnov distance over 10 slices; no interval). Rows hold
    ``parameter``, ``index``, ``value``, ``conf`` (the 95 % half-width, NaN where the method has
    none). Non-finite outputs are dropped with their inputs. ``seed`` fixes the bootstrap of
    ``resamples`` resamples, 0 included (SALib's delta and PAWN leave the global generator unseeded
    for a seed of 0, so it is seeded here for them).

    The estimators run with one BLAS thread: delta's bootstrap makes thousands of tiny triangular
    solves, each of which costs about a hundred times more CPU with OpenBLAS's thread pool woken than
    in one thread on a loaded machine; the values are the same bit for bit.
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        return _given_data(x, y, names, bounds, method, seed, resamples)


def _given_data(x, y, names, bounds, method, seed, resamples) -> list[dict]:
    from SALib.analyze import delta, pawn, rbd_fast

    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.ndim != 2 or x.shape[0] != y.shape[0] or x.shape[1] != len(names) or len(bounds) != len(names):
        raise ValueError(f"x must be n x {len(names)} with one y per row and one bound per name")
    keep = np.isfinite(y) & np.all(np.isfinite(x), axis=1)
    x, y = x[keep], y[keep]
    problem = {"num_vars": len(names), "names": list(names), "bounds": [list(map(float, b)) for b in bounds]}
    rows: list[dict] = []
    if method in ("delta", "pawn"):
        np.random.seed(seed)  # their "if seed:" skips a seed of 0
    if method == "delta":
        res = delta.analyze(problem, x, y, num_resamples=resamples, seed=seed, print_to_console=False)
        key = "delta" if "delta" in res else "delta_raw"  # SALib 1.6 renamed it (and added variants)
        for i, name in enumerate(names):
            rows.append({"parameter": name, "index": "delta", "value": float(res[key][i]),
                         "conf": float(res[key + "_conf"][i])})  # fmt: skip
            rows.append({"parameter": name, "index": "S1", "value": float(res["S1"][i]),
                         "conf": float(res["S1_conf"][i])})  # fmt: skip
    elif method == "rbd_fast":
        res = rbd_fast.analyze(problem, x, y, num_resamples=resamples, seed=seed, print_to_console=False)
        for i, name in enumerate(names):
            rows.append({"parameter": name, "index": "S1", "value": float(res["S1"][i]),
                         "conf": float(res["S1_conf"][i])})  # fmt: skip
    elif method == "pawn":
        res = pawn.analyze(problem, x, y, S=10, seed=seed, print_to_console=False)
        for i, name in enumerate(names):
            rows.append({"parameter": name, "index": "PAWN median", "value": float(res["median"][i]),
                         "conf": math.nan})  # fmt: skip
    else:
        raise ValueError(f"method {method!r} is not one of delta, rbd_fast, pawn")
    return rows


def wrap_angle(a):
    """Angle(s) mapped to (-pi, pi] [rad]; exact for |a| <= pi (returned unchanged)."""
    arr = np.asarray(a, dtype=float)
    out = np.where(np.abs(arr) <= math.pi, arr, np.mod(arr + math.pi, 2 * math.pi) - math.pi)
    out = np.where(out == -math.pi, math.pi, out)  # the half-open end
    return float(out) if np.ndim(a) == 0 else out
