"""Sample tables: the design in the unit hypercube, then each parameter's distribution.

:func:`sample_table` computes, once per campaign, the table that every
variant runs on (common random numbers): ``unit`` (samples x parameters, each
coordinate in [0, 1]) from the design, and ``values`` from it by each
parameter's inverse CDF. For a parameter with ``relative = true`` the value
is the factor of the nominal value (applied per variant by
:func:`applied_parameters`).

Designs
-------
``montecarlo``
    ``numpy.random.Generator(PCG64(seed)).random((n, d))``.
``lhs``
    :class:`scipy.stats.qmc.LatinHypercube` (scrambled, strength 1) seeded
    with the same generator.
``saltelli``
    :func:`SALib.sample.sobol.sample` (scrambled Sobol' base sequence,
    Saltelli's cross matrices), ``N*(D+2)`` rows, or ``N*(2D+2)`` with
    second-order indices, ``N`` a power of two; analysed by
    :func:`SALib.analyze.sobol.analyze` in the report.
``morris``
    :func:`SALib.sample.morris.sample` with ``p`` levels, ``r*(D+1)`` rows
    (``r`` trajectories); analysed by :func:`SALib.analyze.morris.analyze` on
    the unit coordinates, so mu* is the mean absolute change of the metric
    per unit of quantile (a whole range for uniform parameters).
``grid``
    Full factorial, the last parameter varying fastest; unit coordinate
    ``i/(n-1)`` of level ``i`` (0 for a single level).

Inverse CDFs
------------
uniform ``low + u*(high-low)``; log-uniform ``exp(log low + u*(log high -
log low))``; normal ``mean + std*ndtri(u)``; truncated normal by inverting
the normal CDF between the bounds (on the lower tail for accuracy: the upper
tail is mirrored); levels ``values[min(floor(u*n), n-1)]``; grid points are
the levels or ``linspace`` of the bounds. Unit coordinates of unbounded
distributions are kept inside ``[2**-53, 1 - 2**-53]`` so that no value is
infinite.

Determinism
-----------
Only integer seeds and IEEE arithmetic in numpy/scipy/SALib are used; the
table is stored with the results and never recomputed on resume, so runs of
one campaign never mix tables. ``table_sha256`` of a table is what the tests
compare across processes.
"""

from __future__ import annotations

import hashlib
import inspect
import math
from dataclasses import dataclass

import numpy as np

from .spec import Distribution, Spec, saltelli_rows_per_base

__all__ = ["SampleTable", "sample_table", "unit_design", "transform", "applied_parameters", "table_sha256"]

_EPS = 2.0**-53  # keeps ndtri finite at u = 0 or 1


@dataclass
class SampleTable:
    """The campaign's samples.

    Attributes
    ----------
    names : list of str
        Parameter names, in spec order.
    unit : ndarray, shape (n, d), float64
        Design coordinates in [0, 1].
    values : list of ndarray
        Per parameter, the sampled values (float64, int64 or bool); the factor
        for relative parameters.
    """

    names: list[str]
    unit: np.ndarray
    values: list[np.ndarray]

    def __len__(self) -> int:
        return int(self.unit.shape[0])

    def row(self, i: int) -> dict:
        """Sample ``i`` as ``{name: python value}``."""
        return {n: v[i].item() for n, v in zip(self.names, self.values)}


def _grid_points(n: int, low: float, high: float, log: bool) -> np.ndarray:
    """``n`` grid points from ``low`` to ``high`` (both exact), evenly spaced (in log space if ``log``).

    Computed point by point with Python floats (libm's exp), not with numpy's ``linspace`` and
    ``exp``, whose results may differ in the last bit between numpy versions and SIMD paths: the
    sample table must be the same on every machine.
    """
    if n == 1:
        return np.array([low], dtype=np.float64)
    if log:
        a, b = math.log(low), math.log(high)
        inner = [math.exp(a + i / (n - 1) * (b - a)) for i in range(1, n - 1)]
    else:
        inner = [low + i / (n - 1) * (high - low) for i in range(1, n - 1)]
    vals = [low, *inner, high]
    return np.array(vals, dtype=np.float64)


def _grid(spec: Spec) -> tuple[np.ndarray, list[np.ndarray]]:
    axes_unit, axes_vals = [], []
    for p in spec.parameters:
        d = p.distribution
        if d.kind == "levels":
            n = len(d.values or ())
            vals = np.asarray(d.values)
        elif d.kind == "uniform":
            n = int(d.points or 0)
            vals = _grid_points(n, float(d.low or 0.0), float(d.high or 0.0), log=False)
        else:  # loguniform
            n = int(d.points or 0)
            vals = _grid_points(n, float(d.low or 0.0), float(d.high or 0.0), log=True)
        axes_unit.append(np.arange(n) / (n - 1) if n > 1 else np.zeros(1))
        axes_vals.append(vals)
    if not axes_unit:
        return np.zeros((1, 0)), []
    idx = np.indices([len(a) for a in axes_unit]).reshape(len(axes_unit), -1)
    unit = np.stack([a[i] for a, i in zip(axes_unit, idx)], axis=1).astype(np.float64)
    values = [v[i] for v, i in zip(axes_vals, idx)]
    return unit, values


def _qmc_kwargs(cls, rng: np.random.Generator) -> dict:
    return {"rng": rng} if "rng" in inspect.signature(cls.__init__).parameters else {"seed": rng}


def unit_design(spec: Spec) -> np.ndarray:
    """The design's points in the unit hypercube, shape (samples, parameters)."""
    d = len(spec.parameters)
    n = spec.design.samples
    method = spec.design.method
    if method == "grid":
        return _grid(spec)[0]
    seed = int(spec.design.seed or 0)
    if method == "montecarlo":
        return np.random.Generator(np.random.PCG64(seed)).random((n, d))
    if method in ("lhs", "optimize"):  # the optimize design's fixed sample of the box is a Latin hypercube
        from scipy.stats import qmc

        rng = np.random.Generator(np.random.PCG64(seed))
        return qmc.LatinHypercube(d, scramble=True, **_qmc_kwargs(qmc.LatinHypercube, rng)).random(n)
    problem = {"num_vars": d, "names": spec.parameter_names(), "bounds": [[0.0, 1.0]] * d}
    if method == "saltelli":
        import warnings

        from SALib.sample import sobol

        per = saltelli_rows_per_base(d, spec.design.second_order)
        with warnings.catch_warnings():  # SALib passes scipy's deprecated `seed` keyword
            warnings.simplefilter("ignore", DeprecationWarning)
            warnings.simplefilter("ignore", FutureWarning)
            out = sobol.sample(problem, n // per, calc_second_order=spec.design.second_order, seed=seed)
        return np.ascontiguousarray(out, dtype=np.float64)
    if method == "morris":
        from SALib.sample import morris

        out = morris.sample(problem, n // (d + 1), num_levels=spec.design.levels, seed=seed)
        return np.ascontiguousarray(out, dtype=np.float64)
    raise ValueError(f"design.method: unknown design {method!r}")


def _ndtri(u: np.ndarray) -> np.ndarray:
    from scipy.special import ndtri

    return ndtri(np.clip(u, _EPS, 1.0 - _EPS))


def transform(dist: Distribution, u: np.ndarray) -> np.ndarray:
    """Values of ``dist`` at unit coordinates ``u`` (its inverse CDF)."""
    u = np.asarray(u, dtype=np.float64)
    if dist.kind == "uniform":
        return dist.low + u * (dist.high - dist.low)  # type: ignore[operator]
    if dist.kind == "loguniform":
        a, b = math.log(dist.low), math.log(dist.high)  # type: ignore[arg-type]
        # libm's exp point by point: numpy's vectorised exp may differ in the last bit between CPUs
        x = (a + u * (b - a)).ravel()
        e = np.array([math.exp(v) for v in x.tolist()], dtype=np.float64).reshape(u.shape)
        return np.clip(e, dist.low, dist.high)
    if dist.kind == "normal":
        return dist.mean + dist.std * _ndtri(u)  # type: ignore[operator]
    if dist.kind == "truncnormal":
        from scipy.special import ndtr

        za = (dist.low - dist.mean) / dist.std  # type: ignore[operator]
        zb = (dist.high - dist.mean) / dist.std  # type: ignore[operator]
        if za > -zb:  # mostly in the upper tail: mirror to the lower one, where ndtr keeps its digits
            pa, pb = ndtr(-zb), ndtr(-za)
            z = -_ndtri(pb - u * (pb - pa))
        else:
            pa, pb = ndtr(za), ndtr(zb)
            z = _ndtri(pa + u * (pb - pa))
        return np.clip(dist.mean + dist.std * z, dist.low, dist.high)  # type: ignore[operator]
    if dist.kind == "levels":
        levels = np.asarray(dist.values)
        idx = np.minimum((u * len(levels)).astype(np.int64), len(levels) - 1)
        return levels[idx]
    raise ValueError(f"unknown distribution {dist.kind!r}")


def sample_table(spec: Spec) -> SampleTable:
    """The campaign's sample table (computed from the spec alone, deterministic)."""
    names = spec.parameter_names()
    if spec.design.method == "grid":
        unit, values = _grid(spec)
    else:
        unit = unit_design(spec)
        values = [transform(p.distribution, unit[:, j]) for j, p in enumerate(spec.parameters)]
    if unit.shape != (spec.design.samples, len(names)):
        raise RuntimeError(f"design produced {unit.shape} points, expected {(spec.design.samples, len(names))}")
    fixed = []
    for p, v in zip(spec.parameters, values):
        if p.distribution.kind == "levels" and isinstance(p.distribution.values[0], bool):  # type: ignore[index]
            fixed.append(np.asarray(v, dtype=bool))
        elif p.distribution.kind == "levels" and all(isinstance(x, int) for x in p.distribution.values):  # type: ignore[union-attr]
            fixed.append(np.asarray(v, dtype=np.int64))
        else:
            fixed.append(np.asarray(v, dtype=np.float64))
    return SampleTable(names, np.ascontiguousarray(unit, dtype=np.float64), fixed)


def table_sha256(table: SampleTable) -> str:
    """SHA-256 over the names, dtypes and raw bytes of the table (unit and values)."""
    h = hashlib.sha256()
    h.update(repr(table.names).encode())
    h.update(np.ascontiguousarray(table.unit).tobytes())
    for v in table.values:
        h.update(v.dtype.str.encode())
        h.update(np.ascontiguousarray(v).tobytes())
    return h.hexdigest()


def applied_parameters(spec: Spec, sample: dict, nominals: dict[str, float]) -> dict:
    """Values to set for one (sample, variant): relative factors times the variant's nominals.

    Parameters
    ----------
    spec : Spec
    sample : dict
        :meth:`SampleTable.row`.
    nominals : dict
        Per relative parameter, the variant's nominal value.
    """
    out = {}
    for p in spec.parameters:
        value = sample[p.name]
        if p.distribution.relative:
            value = float(value) * float(nominals[p.name])
        out[p.name] = value
    return out
