"""Campaign spec files (TOML): read, validate, normalize, hash.

The schema is documented in ``docs/campaigns.md``; this module is its
implementation. :func:`load_spec` reads a file and runs every *static* check
(types, unknown keys, distributions and their bounds, design and sample
count); :func:`check_against_system` then runs the checks that need the
system (:func:`auvcosim.master.load_system`): unknown ``component.variable``,
a variable that cannot be tuned, a value outside the FMU's min/max, an
unknown parameter set, an unknown metric signal. Both collect every problem
and raise one :class:`SpecError` naming each field, before anything runs.

Field names in messages are TOML paths as a user would write them, e.g.
``parameters."plant.c3".low`` or ``variants.pid.parameter_set``.
"""

from __future__ import annotations

import difflib
import hashlib
import json
import math
import os
import re
import stat
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on CPython 3.10 only
    import tomli as tomllib

__all__ = [
    "SpecError",
    "Distribution",
    "Parameter",
    "Variant",
    "Design",
    "run_samples",
    "Decision",
    "OptimizeSpec",
    "RunSettings",
    "MetricSpec",
    "RecordSpec",
    "Spec",
    "load_spec",
    "parse_spec",
    "check_against_system",
    "DISTRIBUTIONS",
    "METHODS",
    "ALGORITHMS",
]

DISTRIBUTIONS = ("uniform", "normal", "truncnormal", "loguniform", "levels")
METHODS = ("montecarlo", "lhs", "saltelli", "morris", "grid", "optimize")
ALGORITHMS = ("gauss-seidel", "jacobi")
SPEC_FORMAT = 1  # version of the normalized form that is hashed; bump when its meaning changes

DEFAULT_RUN_TIMEOUT = 3600.0  # s; assumed: far above a 200 s heading run (about 20 s of CPU), a hang is caught
DEFAULT_RETRIES = 2  # assumed: a run whose process dies 3 times is not a transient fault
DEFAULT_MORRIS_LEVELS = 4  # SALib's default number of grid levels p
DEFAULT_SETTLE_TIME = 0.0  # s; max|e| over the whole run unless the spec says otherwise
DEFAULT_LIMIT_TOL = 1e-9  # same unit as the actuator limit; assumed: far below any real margin

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]*")  # always with fullmatch: "$" would let "pid\n" through
_SIGNAL = re.compile(r"[A-Za-z_][A-Za-z0-9_\[\]]*\.[A-Za-z_][A-Za-z0-9_.\[\]]*")
MAX_NAME = 64  # characters of a variant name (a folder name of runs/); assumed: far below any file system's 255
MAX_SIGNAL = 256  # characters of component.variable
MAX_RUN_TIMEOUT = 7 * 86400.0  # s; assumed: a single run longer than a week is a mistake, not a campaign
MAX_RUNS = 10**6  # runs (samples x variants) of a campaign unless raised (--max-runs): 10^6 rows, ~0.3 GB of store


class SpecError(ValueError):
    """A campaign spec that cannot be run, with every problem found.

    Parameters
    ----------
    problems : sequence of str
        One sentence per problem, each starting with the TOML field it
        concerns (``design.samples``, ``parameters."plant.c3".low``, ...).
    source : str, optional
        The spec file, for the message.

    partial : Spec, optional
        What of the spec could be read (the fields without problems), so that it can still be checked
        against its system: every problem is then listed in one pass.

    Attributes
    ----------
    problems : list of str
    """

    def __init__(self, problems, source: str | None = None, partial=None):
        self.problems = list(problems)
        self.source = source
        self.partial = partial
        where = f" in {source}" if source else ""
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{len(self.problems)} problem(s){where}:\n{lines}")


# --------------------------------------------------------------------------- model


@dataclass(frozen=True)
class Distribution:
    """An uncertain parameter's distribution.

    Attributes
    ----------
    kind : str
        One of :data:`DISTRIBUTIONS`.
    low, high : float or None
        Bounds of ``uniform``, ``loguniform`` (both > 0) and ``truncnormal``.
    mean, std : float or None
        Of ``normal`` and ``truncnormal`` (before truncation), ``std > 0``.
    values : tuple or None
        The levels of ``levels`` (numbers or booleans), in the given order.
    relative : bool
        If true every number above is a factor of the parameter's nominal
        value (read per variant from its parameter set, else the FMU's start
        value); the sample table holds the factor, the result rows the
        applied value.
    points : int or None
        Grid design only: number of equally spaced points from ``low`` to
        ``high`` (in log space for ``loguniform``).
    """

    kind: str
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    values: tuple | None = None
    relative: bool = False
    points: int | None = None

    def support(self) -> tuple[float, float]:
        """Smallest and largest value the distribution can give (in its own scale)."""
        if self.kind == "levels":
            nums = [float(v) for v in self.values or ()]
            return min(nums), max(nums)
        if self.kind == "normal":
            return -math.inf, math.inf
        return float(self.low), float(self.high)  # type: ignore[arg-type]

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"distribution": self.kind}
        for key in ("low", "high", "mean", "std", "points"):
            value = getattr(self, key)
            if value is not None:
                d[key] = value
        if self.values is not None:
            d["values"] = list(self.values)
        if self.relative:
            d["relative"] = True
        return d


@dataclass(frozen=True)
class Parameter:
    """An uncertain parameter ``component.variable`` and its distribution."""

    name: str
    distribution: Distribution

    @property
    def component(self) -> str:
        return self.name.split(".", 1)[0]

    @property
    def variable(self) -> str:
        return self.name.split(".", 1)[1]


@dataclass(frozen=True)
class Variant:
    """One law/configuration to compare: a parameter set of the SSP plus overrides.

    Attributes
    ----------
    name : str
    parameter_set : str or None
        ``ssv:ParameterSet`` name (None: the spec's ``system.parameter_set``).
    parameters : dict of str to value
        ``component.variable`` -> value applied after the set's values.
    step : float or None
        [s] base step of this variant (None: ``run.step``).
    algorithm : str or None
        None: ``run.algorithm``.
    """

    name: str
    parameter_set: str | None = None
    parameters: dict[str, Any] = field(default_factory=dict)
    step: float | None = None
    algorithm: str | None = None

    def to_dict(self) -> dict:
        d: dict[str, Any] = {}
        if self.parameter_set is not None:
            d["parameter_set"] = self.parameter_set
        if self.parameters:
            d["parameters"] = dict(self.parameters)
        if self.step is not None:
            d["step"] = self.step
        if self.algorithm is not None:
            d["algorithm"] = self.algorithm
        return d


@dataclass(frozen=True)
class Design:
    """The sampling design.

    Attributes
    ----------
    method : str
        One of :data:`METHODS`.
    samples : int
        Number of rows of the sample table (each run once per variant).
    seed : int or None
        Seed of every random draw (required except for ``grid``).
    second_order : bool
        Saltelli: include the second-order cross matrices (``N*(2D+2)``
        rows instead of ``N*(D+2)``).
    levels : int
        Morris: number of grid levels ``p`` (even).
    only : tuple of int or None
        The sample numbers to run (``[design] only``, in increasing order), or None for every row.
        The sample table is the full design's (``samples`` rows, the same values and numbers), so
        the rows of a campaign run on a subset join those of the full design by sample.
    """

    method: str
    samples: int
    seed: int | None = None
    second_order: bool = False
    levels: int = DEFAULT_MORRIS_LEVELS
    only: tuple[int, ...] | None = None

    def run_samples(self) -> list[int]:
        """The sample numbers that run: ``only``, or every row of the table."""
        return list(self.only) if self.only is not None else list(range(self.samples))

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"method": self.method, "samples": self.samples}
        if self.seed is not None:
            d["seed"] = self.seed
        if self.method == "saltelli":
            d["second_order"] = self.second_order
        if self.method == "morris":
            d["levels"] = self.levels
        if self.only is not None:  # only when given: the hash of every spec without it is unchanged
            d["only"] = list(self.only)
        return d


def run_samples(manifest: dict) -> list[int]:
    """The sample numbers a campaign runs, from its manifest (or a shipped study's): the normalized
    spec's ``design.only``, or every sample of the table (``n_samples``)."""
    only = manifest["spec"]["design"].get("only")
    return [int(s) for s in only] if only is not None else list(range(int(manifest["n_samples"])))


@dataclass(frozen=True)
class RunSettings:
    """How every run is simulated (None: the SSD's default experiment and base step).

    Attributes
    ----------
    start_time, stop_time, step : float or None
        [s].
    algorithm : str
    timeout : float
        [s] wall-time limit of one run; a run still going then is stopped and
        recorded as failed.
    retries : int
        How often a run whose process died is tried again before it is
        recorded as failed.
    """

    start_time: float | None = None
    stop_time: float | None = None
    step: float | None = None
    algorithm: str = "gauss-seidel"
    timeout: float = DEFAULT_RUN_TIMEOUT
    retries: int = DEFAULT_RETRIES

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"algorithm": self.algorithm, "timeout": self.timeout, "retries": self.retries}
        for key in ("start_time", "stop_time", "step"):
            value = getattr(self, key)
            if value is not None:
                d[key] = value
        return d


@dataclass(frozen=True)
class MetricSpec:
    """Arguments of the master's streaming :class:`~auvcosim.master.Metrics` observer.

    Attributes
    ----------
    error : tuple of str
        ``(a,)`` for ``e = a`` or ``(a, b)`` for ``e = a - b``.
    settle_time : float
        [s] start of the max|e| window.
    actuator : str or None
        Signal whose time at the stop and total variation are counted.
    actuator_limit : float or None
        [unit of the actuator] the stop.
    limit_tol : float
    final : tuple of str
        Signals whose final values are reported.
    grid : float or None
        [s] total variation also on this fixed grid.
    error_bound : float or None
        [unit of e] a run that completes but whose max|e| after ``settle_time`` exceeds it has
        lost track: the report counts it beside the failures (it changes no run).
    wrap_error : bool
        ``e`` mapped to (-pi, pi] before every metric (an angle error in rad).
    steady_windows : tuple of (float, float)
        [s] windows of ``max_abs_e_steady`` as given (``metrics.steady_windows``).
    command_steps : tuple of float
        [s] times of the command steps; with ``settling_time`` they give the windows
        ``[step_i + settling_time, step_{i+1}]`` (the last open to the stop).
    settling_time : float or None
        [s] time after each command step before the error counts as steady.
    fins : tuple of str
        Signals measured one by one (time at ``fin_limit``, max rate, time over ``fin_rate_limit``).
    fin_limit, fin_rate_limit : float or None
        The fins' stop [fin unit] and servo rate limit [fin unit/s].
    end_signal, end_at : str and float, or None
        Every metric ends at the first point where ``end_signal >= end_at`` (e.g. the climb at the
        surface: ``plant.y >= 0``); ``completed_time`` is then that point.
    """

    error: tuple[str, ...]
    settle_time: float = DEFAULT_SETTLE_TIME
    actuator: str | None = None
    actuator_limit: float | None = None
    limit_tol: float = DEFAULT_LIMIT_TOL
    final: tuple[str, ...] = ()
    grid: float | None = None
    error_bound: float | None = None
    wrap_error: bool = False
    steady_windows: tuple[tuple[float, float], ...] = ()
    command_steps: tuple[float, ...] = ()
    settling_time: float | None = None
    fins: tuple[str, ...] = ()
    fin_limit: float | None = None
    fin_rate_limit: float | None = None
    end_signal: str | None = None
    end_at: float | None = None

    def windows(self) -> tuple[tuple[float, float], ...]:
        """The steady windows: as given, or after each command step has settled, up to the next step."""
        if self.steady_windows:
            return self.steady_windows
        if self.command_steps and self.settling_time is not None:
            steps = sorted(self.command_steps)
            ends = [*steps[1:], math.inf]
            return tuple((a + self.settling_time, b) for a, b in zip(steps, ends) if a + self.settling_time <= b)
        return ()

    def signals(self) -> list[tuple[str, str]]:
        """(field, signal) of every signal named."""
        out = [(f"metrics.error[{i}]", s) for i, s in enumerate(self.error)]
        if self.actuator:
            out.append(("metrics.actuator", self.actuator))
        out += [(f"metrics.final[{i}]", s) for i, s in enumerate(self.final)]
        out += [(f"metrics.fins[{i}]", s) for i, s in enumerate(self.fins)]
        if self.end_signal:
            out.append(("metrics.end_signal", self.end_signal))
        return out

    def columns(self) -> list[str]:
        """Names of the metric columns of a result row, in order."""
        cols = ["IAE", "ISE", "ITAE", "max_abs_e_after"]
        if self.actuator:
            cols += ["sat_fraction", "tv_per_s"]
            if self.grid is not None:
                cols.append("tv_grid_per_s")
        if self.windows():
            cols.append("max_abs_e_steady")
        for f in self.fins:
            cols += [f"sat_fraction.{f}", f"max_rate.{f}"]
            if self.fin_rate_limit is not None:
                cols.append(f"rate_over_fraction.{f}")
        cols += [f"final.{s}" for s in self.final]
        cols += ["completed_time", "failure_time"]
        return cols

    def observer_kwargs(self) -> dict:
        """Keyword arguments of ``Metrics(...)`` (master API v2)."""
        return {
            "error": self.error[0] if len(self.error) == 1 else tuple(self.error),
            "settle_time": self.settle_time,
            "actuator": self.actuator,
            "actuator_limit": self.actuator_limit,
            "limit_tol": self.limit_tol,
            "final": tuple(self.final),
            "grid": self.grid,
            "wrap_error": self.wrap_error,
            "steady_windows": self.windows(),
            "fins": tuple(self.fins),
            "fin_limit": self.fin_limit,
            "fin_rate_limit": self.fin_rate_limit,
        } | ({"until": (self.end_signal, self.end_at)} if self.end_signal else {})

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"error": list(self.error), "settle_time": self.settle_time, "limit_tol": self.limit_tol}
        if self.actuator:
            d["actuator"] = self.actuator
        if self.actuator_limit is not None:
            d["actuator_limit"] = self.actuator_limit
        if self.final:
            d["final"] = list(self.final)
        if self.grid is not None:
            d["grid"] = self.grid
        if self.error_bound is not None:
            d["error_bound"] = self.error_bound
        if self.wrap_error:  # only when on: the hash of a spec without it is unchanged
            d["wrap_error"] = True
        if self.steady_windows:
            d["steady_windows"] = [list(w) for w in self.steady_windows]
        if self.command_steps:
            d["command_steps"] = list(self.command_steps)
        if self.settling_time is not None:
            d["settling_time"] = self.settling_time
        if self.fins:
            d["fins"] = list(self.fins)
        for key in ("fin_limit", "fin_rate_limit", "end_signal", "end_at"):  # only when set: hashes unchanged
            if getattr(self, key) is not None:
                d[key] = getattr(self, key)
        return d


OPTIMIZERS = ("differential-evolution",)
STOPS = ("budget", "converged")  # optimize.stop: run the whole budget, or stop once the convergence rule holds
DEFAULT_STOP_TOLERANCE = 1e-3  # relative, of the best's statistic (auvcosim.campaign.convergence's default)
DEFAULT_STOP_GENERATIONS = 10  # K, generations the rule looks back (auvcosim.campaign.convergence's default)
STATISTICS = ("mean", "median", "max", "pNN (a percentile, 0 < NN < 100, e.g. p90)")
DEFAULT_LOST_PENALTY = 1e6  # [metric unit] per lost run; assumed: far above any statistic of a held run
MIN_POPULATION = 5  # scipy's differential_evolution needs at least 5 members in an initial population array


@dataclass(frozen=True)
class Decision:
    """A decision parameter of the optimize design: ``component.variable`` in ``[low, high]``.

    ``log``: searched on a logarithmic scale (``low > 0``): the optimizer sees ``log(x)``.
    """

    name: str
    low: float
    high: float
    log: bool = False

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"low": self.low, "high": self.high}
        if self.log:
            d["log"] = True
        return d


@dataclass(frozen=True)
class OptimizeSpec:
    """The ``[optimize]`` table: what the optimize design minimizes, over what, with what effort.

    Attributes
    ----------
    metric : str
        A metric column (``metrics`` of the spec, e.g. ``IAE``).
    statistic : str
        ``mean``, ``median``, ``max`` or ``pNN`` (numpy's linear percentile NN) of ``metric`` over the
        held runs of a candidate on the fixed sample.
    decisions : tuple of Decision
        In file order.
    budget : int
        Evaluations (candidates), a multiple of ``population``.
    population : int
        Candidates per generation of differential evolution.
    seed : int
        Seed of the optimizer (initial Latin hypercube and mutations).
    lost_penalty : float
        [unit of ``metric``] added to the objective per lost run (see :mod:`auvcosim.campaign.optimize`).
    method : str
        One of :data:`OPTIMIZERS`.
    tuned_variant : str
        Name of the variant in the written ``tuned.toml``.
    limits : tuple of (str, float)
        ``(metric, largest value)``: a run above any of them is not held (penalized as a lost run),
        e.g. the time a fin spends at its stop.
    stop : str
        ``budget`` (every generation of the budget runs) or ``converged`` (no generation is made
        once the rule of :mod:`auvcosim.campaign.convergence` holds; the budget is then a cap).
    stop_tolerance : float
        The rule's relative tolerance (``converged`` only).
    stop_generations : int
        The rule's ``K``, generations looked back (``converged`` only).
    stop_minimum : int
        Evaluations before which the rule stops nothing (``converged`` only; a multiple of
        ``population``), e.g. another tuning's budget that this one must at least match.
    """

    metric: str
    statistic: str
    decisions: tuple[Decision, ...]
    budget: int
    population: int
    seed: int
    lost_penalty: float = DEFAULT_LOST_PENALTY
    method: str = "differential-evolution"
    tuned_variant: str = "tuned"
    limits: tuple[tuple[str, float], ...] = ()
    stop: str = "budget"
    stop_tolerance: float = DEFAULT_STOP_TOLERANCE
    stop_generations: int = DEFAULT_STOP_GENERATIONS
    stop_minimum: int = 0

    def generations(self) -> int:
        return self.budget // self.population

    def to_dict(self) -> dict:
        d = {
            "metric": self.metric,
            "statistic": self.statistic,
            "decision": {d.name: d.to_dict() for d in self.decisions},
            "budget": self.budget,
            "population": self.population,
            "seed": self.seed,
            "lost_penalty": self.lost_penalty,
            "method": self.method,
            "tuned_variant": self.tuned_variant,
        }
        if self.limits:
            d["limits"] = dict(self.limits)
        if self.stop != "budget":  # only when set: the hash of a spec that runs its whole budget is unchanged
            d.update(
                stop=self.stop,
                stop_tolerance=self.stop_tolerance,
                stop_generations=self.stop_generations,
                stop_minimum=self.stop_minimum,
            )
        return d


def percentile_of(statistic: str) -> float | None:
    """NN of a ``pNN`` statistic (None for mean, median, max or a malformed name)."""
    m = re.fullmatch(r"p(\d+(?:\.\d+)?)", statistic)
    if m is None:
        return None
    q = float(m.group(1))
    return q if 0.0 < q < 100.0 else None


@dataclass(frozen=True)
class RecordSpec:
    """Time series kept per run (``[record]``): CSV files ``DIR/runs/<variant>/<sample>.csv``.

    Attributes
    ----------
    signals : tuple of str
        ``component.variable`` columns.
    interval : float or None
        [s] output interval, a multiple of the step (None: every step).

    Notes
    -----
    The workers write the files, so they must see the campaign folder (always true for the
    embedded cluster; on a cluster, a shared file system).
    """

    signals: tuple[str, ...]
    interval: float | None = None

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"signals": list(self.signals)}
        if self.interval is not None:
            d["interval"] = self.interval
        return d


@dataclass(frozen=True)
class Spec:
    """A validated campaign spec.

    Attributes
    ----------
    name, description : str
    source : Path or None
        The spec file (relative system paths are resolved against its folder).
    system : Path
        The ``.ssp`` (or SSD folder / ``.ssd``), resolved.
    parameter_set : str or None
        Base parameter set: the default of variants that name none.
    variants : tuple of Variant
        In file order; at least one.
    parameters : tuple of Parameter
        In file order.
    design : Design
    run : RunSettings
    metrics : MetricSpec
    """

    name: str
    system: Path
    variants: tuple[Variant, ...]
    parameters: tuple[Parameter, ...]
    design: Design
    run: RunSettings
    metrics: MetricSpec
    parameter_set: str | None = None
    description: str = ""
    source: Path | None = None
    record: RecordSpec | None = None
    optimize: OptimizeSpec | None = None

    def parameter_names(self) -> list[str]:
        return [p.name for p in self.parameters]

    def variant(self, name: str) -> Variant:
        for v in self.variants:
            if v.name == name:
                return v
        raise KeyError(name)

    def to_dict(self) -> dict:
        """The normalized spec (defaults filled in); what is hashed, without the system's path."""
        d = {
            "format": SPEC_FORMAT,
            "name": self.name,
            "description": self.description,
            "system": {"parameter_set": self.parameter_set},
            "variants": {v.name: v.to_dict() for v in self.variants},
            "parameters": {p.name: p.distribution.to_dict() for p in self.parameters},
            "design": self.design.to_dict(),
            "run": self.run.to_dict(),
            "metrics": self.metrics.to_dict(),
        }
        if self.record is not None:
            d["record"] = self.record.to_dict()
        if self.optimize is not None:  # only for the optimize design: the hash of every other spec is unchanged
            d["optimize"] = self.optimize.to_dict()
        return d

    def canonical_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"), allow_nan=False)

    def sha256(self) -> str:
        """SHA-256 of :meth:`canonical_json` (the system's *content* hash is kept beside it by the store)."""
        return hashlib.sha256(self.canonical_json().encode("utf-8")).hexdigest()


# --------------------------------------------------------------------------- parsing helpers


class _Checker:
    """Collects problems; typed getters that name the field."""

    def __init__(self):
        self.problems: list[str] = []

    def add(self, where: str, message: str) -> None:
        self.problems.append(f"{where}: {message}")

    def table(self, raw: dict, key: str, where: str, required=False) -> dict:
        if key not in raw:
            if required:
                self.add(where, "is required")
            return {}
        value = raw[key]
        if not isinstance(value, dict):
            self.add(where, f"must be a table, got {type(value).__name__}")
            return {}
        return value

    def keys(self, raw: dict, allowed: tuple[str, ...], where: str) -> None:
        for key in raw:
            if key not in allowed:
                self.add(
                    f"{where}.{_q(key)}" if where else _q(key),
                    f"unknown key{did_you_mean(key, allowed)}; allowed: {', '.join(allowed)}",
                )

    def number(self, raw, key, where, *, required=False, positive=False, nonneg=False, default=None):
        if key not in raw:
            if required:
                self.add(where, "is required")
            return default
        value = raw[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.add(where, f"must be a number, got {value!r}")
            return default
        value = float(value)
        if not math.isfinite(value):
            self.add(where, f"must be finite, got {value!r}")
            return default
        if positive and not value > 0:
            self.add(where, f"must be > 0, got {value!r}")
            return default
        if nonneg and value < 0:
            self.add(where, f"must be >= 0, got {value!r}")
            return default
        return value

    def integer(self, raw, key, where, *, required=False, minimum=None, default=None):
        if key not in raw:
            if required:
                self.add(where, "is required")
            return default
        value = raw[key]
        if isinstance(value, bool) or not isinstance(value, int):
            self.add(where, f"must be an integer, got {value!r}")
            return default
        if minimum is not None and value < minimum:
            self.add(where, f"must be >= {minimum}, got {value}")
            return default
        return value

    def string(self, raw, key, where, *, required=False, choices=None, default=None):
        if key not in raw:
            if required:
                self.add(where, "is required")
            return default
        value = raw[key]
        if not isinstance(value, str) or not value:
            self.add(where, f"must be a non-empty string, got {value!r}")
            return default
        if choices is not None and value not in choices:
            self.add(where, f"{value!r} is not one of {', '.join(choices)}")
            return default
        return value

    def boolean(self, raw, key, where, default=False):
        if key not in raw:
            return default
        value = raw[key]
        if not isinstance(value, bool):
            self.add(where, f"must be true or false, got {value!r}")
            return default
        return value

    def signal(self, value, where) -> str | None:
        if not isinstance(value, str) or not _SIGNAL.fullmatch(value) or len(value) > MAX_SIGNAL:
            shown = value if not isinstance(value, str) or len(value) <= 80 else value[:80] + "..."
            self.add(
                where, f"must be a signal named component.variable (at most {MAX_SIGNAL} characters), got {shown!r}"
            )
            return None
        return value


def did_you_mean(word: str, options) -> str:
    """ " (did you mean 'x'?)" for the closest of ``options``, or "" if none is close."""
    close = difflib.get_close_matches(str(word), [str(o) for o in options], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _q(key: str) -> str:
    """A TOML key as it is written in a path (quoted if it is not bare)."""
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key)  # "$" would pass "pid\n"


# --------------------------------------------------------------------------- sections

TOP_KEYS = (
    "name",
    "description",
    "system",
    "run",
    "design",
    "parameters",
    "variants",
    "metrics",
    "record",
    "optimize",
)
OPTIMIZE_KEYS = (
    "metric",
    "statistic",
    "decision",
    "budget",
    "population",
    "seed",
    "lost_penalty",
    "method",
    "tuned_variant",
    "limits",
    "stop",
    "stop_tolerance",
    "stop_generations",
    "stop_minimum",
)
DECISION_KEYS = ("low", "high", "log")
RECORD_KEYS = ("signals", "interval")
SYSTEM_KEYS = ("path", "parameter_set")
RUN_KEYS = ("start_time", "stop_time", "step", "algorithm", "timeout", "retries")
DESIGN_KEYS = ("method", "samples", "seed", "second_order", "levels", "trajectories", "only")
#: designs whose runs may be a subset of the sample table (``design.only``): the others' analyses
#: (Sobol, Morris) need every row, and the optimize design's sample is its objective
SUBSET_METHODS = ("montecarlo", "lhs", "grid")
PARAM_KEYS = ("distribution", "low", "high", "mean", "std", "values", "relative", "points")
VARIANT_KEYS = ("parameter_set", "parameters", "step", "algorithm")
METRIC_KEYS = (
    "error",
    "settle_time",
    "actuator",
    "actuator_limit",
    "limit_tol",
    "final",
    "grid",
    "error_bound",
    "wrap_error",
    "steady_windows",
    "command_steps",
    "settling_time",
    "fins",
    "fin_limit",
    "fin_rate_limit",
    "end_signal",
    "end_at",
)
_NEEDS = {
    "uniform": ("low", "high"),
    "loguniform": ("low", "high"),
    "normal": ("mean", "std"),
    "truncnormal": ("mean", "std", "low", "high"),
    "levels": ("values",),
}


def _parse_distribution(c: _Checker, raw: Any, where: str, method: str | None) -> Distribution | None:
    if not isinstance(raw, dict):
        c.add(where, f"must be a table with a distribution, got {raw!r}")
        return None
    c.keys(raw, PARAM_KEYS, where)
    kind = c.string(raw, "distribution", f"{where}.distribution", required=True)
    if kind is None:
        return None
    if kind not in DISTRIBUTIONS:
        c.add(f"{where}.distribution", f"unknown distribution {kind!r}; known: {', '.join(DISTRIBUTIONS)}")
        return None
    for key in PARAM_KEYS[1:]:
        if key in raw and key not in _NEEDS[kind] and key not in ("relative", "points"):
            c.add(f"{where}.{key}", f"does not apply to distribution {kind!r} (it takes {', '.join(_NEEDS[kind])})")
    relative = c.boolean(raw, "relative", f"{where}.relative")
    n0 = len(c.problems)
    low = high = mean = std = None
    values = None
    if kind in ("uniform", "loguniform", "truncnormal"):
        low = c.number(raw, "low", f"{where}.low", required=True)
        high = c.number(raw, "high", f"{where}.high", required=True)
        if low is not None and high is not None and not low < high:
            c.add(f"{where}.high", f"must be greater than low ({low!r}), got {high!r}")
        if low is not None and high is not None and low < high and not math.isfinite(high - low):
            c.add(where, f"the interval [{low!r}, {high!r}] is too wide to sample (high - low overflows)")
        if kind == "loguniform" and low is not None and low <= 0:
            c.add(f"{where}.low", f"must be > 0 for a log-uniform distribution, got {low!r}")
    if kind in ("normal", "truncnormal"):
        mean = c.number(raw, "mean", f"{where}.mean", required=True)
        std = c.number(raw, "std", f"{where}.std", required=True, positive=True)
    if kind == "truncnormal" and None not in (low, high, mean, std) and len(c.problems) == n0:
        za, zb = (low - mean) / std, (high - mean) / std  # type: ignore[operator]
        if za > 8.0 or zb < -8.0:
            c.add(where, f"the interval [{low!r}, {high!r}] lies more than 8 std from the mean: nothing to sample")
    if kind == "levels":
        vals = raw.get("values")
        if not isinstance(vals, list) or not vals:
            c.add(f"{where}.values", f"must be a non-empty list of numbers or booleans, got {vals!r}")
        elif not (all(isinstance(v, bool) for v in vals) or all(_is_num(v) for v in vals)):
            c.add(f"{where}.values", "must be all numbers or all booleans")
        elif len(set(vals)) != len(vals):
            c.add(f"{where}.values", f"has a repeated level: {vals!r}")
        elif any(isinstance(v, float) and not math.isfinite(v) for v in vals):
            c.add(f"{where}.values", "must be finite")
        else:
            values = tuple(vals)
        if relative and values is not None and isinstance(values[0], bool):
            c.add(f"{where}.relative", "boolean levels cannot be relative to a nominal value")
    points = None
    if "points" in raw:
        if method != "grid":
            c.add(f"{where}.points", "applies to the grid design only")
        elif kind not in ("uniform", "loguniform"):
            c.add(f"{where}.points", f"applies to uniform and loguniform parameters, not {kind!r}")
        else:
            points = c.integer(raw, "points", f"{where}.points", minimum=2)
    if method == "grid" and kind not in ("levels",) and points is None and "points" not in raw:
        if kind in ("uniform", "loguniform"):
            c.add(f"{where}.points", "is required by the grid design (number of grid points from low to high)")
        else:
            c.add(f"{where}.distribution", f"{kind!r} cannot be gridded; use levels, or uniform/loguniform with points")
    if method == "morris" and kind == "normal":
        c.add(f"{where}.distribution", "the Morris design needs bounded distributions; use truncnormal")
    if len(c.problems) > n0:
        return None
    return Distribution(kind, low, high, mean, std, values, relative, points)


def _is_num(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def saltelli_rows_per_base(d: int, second_order: bool) -> int:
    """Rows of a Saltelli design per base sample with ``d`` parameters: D + 2, or 2D + 2 with the
    second-order cross matrices."""
    return 2 * d + 2 if second_order else d + 2


def _parse_only(c: _Checker, design_raw: dict, method: str, samples: int | None, has_table: bool):
    """``design.only``: unique sample numbers of the table, in increasing order (None if not given)."""
    if "only" not in design_raw:
        return None
    value = design_raw["only"]
    if method not in SUBSET_METHODS:
        c.add("design.only", f"applies to the {', '.join(SUBSET_METHODS)} designs only, not to {method}")
        return None
    if not has_table:
        c.add("design.only", "needs a sample table: the design has no uncertain parameter, so only sample 0")
        return None
    if not isinstance(value, list) or not value:
        c.add("design.only", f"must be a non-empty list of sample numbers, got {value!r}")
        return None
    bad = [x for x in value if isinstance(x, bool) or not isinstance(x, int)]
    if bad:
        c.add("design.only", f"must hold integer sample numbers, got {bad[0]!r}")
        return None
    if samples is not None:
        out = [x for x in value if not 0 <= x < samples]
        if out:
            c.add(
                "design.only", f"sample {out[0]} is outside the table (0 to {samples - 1}, design.samples = {samples})"
            )
            return None
    ordered = sorted(value)
    repeated = [a for a, b in zip(ordered, ordered[1:]) if a == b]
    if repeated:
        c.add("design.only", f"sample {repeated[0]} is given more than once")
        return None
    return tuple(ordered)


def _design_rows(method: str, d: int, design_raw: dict, dists: list[Distribution]) -> str | None:
    """None if ``samples`` fits the design, else the sentence saying what would."""
    n = design_raw["samples"]
    if method == "saltelli":
        per = saltelli_rows_per_base(d, bool(design_raw.get("second_order")))
        base, rest = divmod(n, per)
        if d == 0:
            return "the Saltelli design needs at least one parameter"
        if rest or base < 1 or base & (base - 1):
            lo = 1 << max(0, (max(base, 1)).bit_length() - 1)
            options = sorted({lo * per, 2 * lo * per, max(1, lo // 2) * per})
            return (
                f"{n} cannot be used by the Saltelli design with {d} parameters: it needs N*({per}) rows "
                f"with N a power of two, e.g. {', '.join(map(str, options))}"
            )
    elif method == "morris":
        if d == 0:
            return "the Morris design needs at least one parameter"
        if n % (d + 1) or n < 2 * (d + 1):
            r = max(2, round(n / (d + 1)))
            return (
                f"{n} cannot be used by the Morris design with {d} parameters: it needs trajectories*({d + 1}) "
                f"rows with at least 2 trajectories, e.g. {r * (d + 1)}"
            )
    elif method == "grid":
        total = 1
        for dist in dists:
            total *= len(dist.values or ()) if dist.kind == "levels" else int(dist.points or 0)
        if n != total:
            return f"{n} does not match the grid: the product of the levels is {total}"
    elif n < 1:
        return f"must be >= 1, got {n}"
    return None


def _parse_optimize(c: _Checker, raw: dict, method: str | None, metrics, parameters, variants) -> OptimizeSpec | None:
    """The ``[optimize]`` table (required by, and only allowed with, ``design.method = "optimize"``)."""
    if "optimize" not in raw:
        if method == "optimize":
            c.add("optimize", "is required by the optimize design (metric, statistic, decision, budget, population)")
        return None
    if method != "optimize":
        c.add("optimize", 'applies to design.method = "optimize" only')
        return None
    o = c.table(raw, "optimize", "optimize")
    c.keys(o, OPTIMIZE_KEYS, "optimize")
    n0 = len(c.problems)
    metric = c.string(o, "metric", "optimize.metric", required=True)
    if metric is not None and metrics is not None and metric not in metrics.columns():
        c.add(
            "optimize.metric",
            f"{metric!r} is not a metric of this spec{did_you_mean(metric, metrics.columns())}; "
            f"metrics: {', '.join(metrics.columns()[:-2])}",
        )
    statistic = c.string(o, "statistic", "optimize.statistic", required=True)
    if statistic is not None and statistic not in ("mean", "median", "max") and percentile_of(statistic) is None:
        c.add("optimize.statistic", f"{statistic!r} is not one of {', '.join(STATISTICS)}")
    method_name = c.string(o, "method", "optimize.method", choices=OPTIMIZERS, default="differential-evolution")
    population = c.integer(o, "population", "optimize.population", required=True, minimum=MIN_POPULATION)
    budget = c.integer(o, "budget", "optimize.budget", required=True, minimum=1)
    if budget is not None and population is not None and (budget % population or budget < 2 * population):
        c.add(
            "optimize.budget",
            f"{budget} evaluations: must be a multiple of optimize.population ({population}) and at least two "
            f"generations, e.g. {max(2, round(budget / population)) * population}",
        )
    seed = c.integer(o, "seed", "optimize.seed", required=True, minimum=0)
    if seed is not None and seed >= 2**63:
        c.add("optimize.seed", f"must be < 2**63, got {seed}")
    penalty = c.number(o, "lost_penalty", "optimize.lost_penalty", positive=True, default=DEFAULT_LOST_PENALTY)
    tuned = c.string(o, "tuned_variant", "optimize.tuned_variant", default="tuned")
    if tuned is not None and (not _NAME.fullmatch(tuned) or len(tuned) > MAX_NAME):
        c.add("optimize.tuned_variant", f"a variant name is 1 to {MAX_NAME} letters, digits and . _ + -")
    stop = c.string(o, "stop", "optimize.stop", choices=STOPS, default="budget")
    stop_tol = c.number(o, "stop_tolerance", "optimize.stop_tolerance", nonneg=True, default=DEFAULT_STOP_TOLERANCE)
    stop_gens = c.integer(
        o, "stop_generations", "optimize.stop_generations", minimum=1, default=DEFAULT_STOP_GENERATIONS
    )
    stop_min = c.integer(o, "stop_minimum", "optimize.stop_minimum", minimum=0, default=0)
    if stop != "converged":
        for key in ("stop_tolerance", "stop_generations", "stop_minimum"):
            if key in o:
                c.add(f"optimize.{key}", 'applies to optimize.stop = "converged" only')
    elif stop_gens is not None and budget is not None and population is not None and stop_gens >= budget // population:
        c.add(
            "optimize.stop_generations",
            f"{stop_gens} generations looked back: the budget's {budget // population} generations leave the rule "
            "nothing to stop",
        )
    elif stop_min is not None and budget is not None and population is not None:
        if stop_min % population or stop_min > budget:
            c.add(
                "optimize.stop_minimum",
                f"{stop_min} evaluations: must be a multiple of optimize.population ({population}) and at most "
                f"optimize.budget ({budget})",
            )
    limits: list[tuple[str, float]] = []
    for lname, lvalue in c.table(o, "limits", "optimize.limits").items():
        where = f"optimize.limits.{_q(lname)}"
        if metrics is not None and lname not in metrics.columns():
            c.add(where, f"{lname!r} is not a metric of this spec{did_you_mean(lname, metrics.columns())}")
            continue
        v = c.number({"v": lvalue}, "v", where)
        if v is not None:
            limits.append((lname, v))
    dec_raw = c.table(o, "decision", "optimize.decision", required=True)
    decisions: list[Decision] = []
    sampled = {p.name for p in parameters}
    overridden = {k for v in variants for k in v.parameters}
    for dname, draw in dec_raw.items():
        where = f"optimize.decision.{_q(dname)}"
        if c.signal(dname, where) is None:
            continue
        if not isinstance(draw, dict):
            c.add(where, f"must be a table with low and high, got {draw!r}")
            continue
        c.keys(draw, DECISION_KEYS, where)
        if dname in sampled:
            c.add(where, "is also an uncertain parameter of [parameters]; a decision parameter cannot be sampled")
        if dname in overridden:
            c.add(where, "is also set by the variant; a decision parameter cannot be overridden")
        low = c.number(draw, "low", f"{where}.low", required=True)
        high = c.number(draw, "high", f"{where}.high", required=True)
        log = c.boolean(draw, "log", f"{where}.log")
        if low is None or high is None:
            continue
        if not low < high:
            c.add(f"{where}.high", f"must be greater than low ({low!r}), got {high!r}")
            continue
        if log and low <= 0:
            c.add(f"{where}.low", f"must be > 0 on a log scale, got {low!r}")
            continue
        decisions.append(Decision(dname, low, high, log))
    if not dec_raw and "decision" in o:
        c.add("optimize.decision", "names no decision parameter")
    if len(variants) != 1:
        c.add(
            "variants", f"the optimize design tunes one variant (the law whose gains it searches), got {len(variants)}"
        )
    if len(c.problems) > n0 or None in (
        metric, statistic, population, budget, seed, method_name, tuned, stop, stop_tol, stop_gens, stop_min
    ):  # fmt: skip
        return None
    return OptimizeSpec(
        metric,
        statistic,
        tuple(decisions),
        budget,
        population,
        seed,
        penalty,
        method_name,
        tuned,
        tuple(limits),
        stop,
        float(stop_tol),
        stop_gens,
        stop_min,
    )


def parse_spec(raw: dict, *, base_dir: Path | None, source: str | None = None, max_runs: int = MAX_RUNS) -> Spec:
    """Validate a spec given as a dict (the parsed TOML) and return the normalized :class:`Spec`.

    Parameters
    ----------
    raw : dict
    base_dir : Path or None
        Folder that a relative ``system.path`` is resolved against (the spec
        file's folder); None leaves it as it is.
    source : str, optional
        For messages.
    max_runs : int
        Largest number of runs (samples x variants) accepted.

    Raises
    ------
    SpecError
        With every static problem (see the module docstring).
    """
    c = _Checker()
    if not isinstance(raw, dict):
        raise SpecError(["spec: must be a TOML table"], source)
    c.keys(raw, TOP_KEYS, "")
    name = c.string(raw, "name", "name", default=None)
    if name is None and "name" not in raw:
        name = Path(source).stem if source else "campaign"
    description = raw.get("description", "")
    if not isinstance(description, str):
        c.add("description", "must be a string")
        description = ""

    sys_raw = c.table(raw, "system", "system", required=True)
    c.keys(sys_raw, SYSTEM_KEYS, "system")
    path_text = c.string(sys_raw, "path", "system.path", required=True)
    system = Path(path_text) if path_text else Path()
    if path_text and base_dir is not None and not system.is_absolute():
        system = (base_dir / system).resolve()
    base_set = c.string(sys_raw, "parameter_set", "system.parameter_set")

    run_raw = c.table(raw, "run", "run")
    c.keys(run_raw, RUN_KEYS, "run")
    run = RunSettings(
        start_time=c.number(run_raw, "start_time", "run.start_time", nonneg=True),
        stop_time=c.number(run_raw, "stop_time", "run.stop_time", positive=True),
        step=c.number(run_raw, "step", "run.step", positive=True),
        algorithm=c.string(run_raw, "algorithm", "run.algorithm", choices=ALGORITHMS, default="gauss-seidel"),
        timeout=c.number(run_raw, "timeout", "run.timeout", positive=True, default=DEFAULT_RUN_TIMEOUT),
        retries=c.integer(run_raw, "retries", "run.retries", minimum=0, default=DEFAULT_RETRIES),
    )
    if run.timeout is not None and run.timeout > MAX_RUN_TIMEOUT:
        c.add("run.timeout", f"{run.timeout!r} s is over the limit of {MAX_RUN_TIMEOUT:g} s (a week) per run")
    if run.start_time is not None and run.stop_time is not None and not run.stop_time > run.start_time:
        c.add("run.stop_time", f"must be after run.start_time ({run.start_time!r}), got {run.stop_time!r}")

    design_raw = c.table(raw, "design", "design", required=True)
    c.keys(design_raw, DESIGN_KEYS, "design")
    method = c.string(design_raw, "method", "design.method", required=True)
    if method is not None and method not in METHODS:
        c.add("design.method", f"unknown design {method!r}; known: {', '.join(METHODS)}")
        method = None

    params_raw = c.table(raw, "parameters", "parameters")
    parameters: list[Parameter] = []
    for pname, praw in params_raw.items():  # TOML itself refuses a key given twice
        where = f"parameters.{_q(pname)}"
        if c.signal(pname, where) is None:
            continue
        dist = _parse_distribution(c, praw, where, method)
        if dist is not None:
            parameters.append(Parameter(pname, dist))

    samples = None
    seed = None
    only: tuple[int, ...] | None = None
    second_order = False
    levels = DEFAULT_MORRIS_LEVELS
    if method is not None:
        second_order = c.boolean(design_raw, "second_order", "design.second_order")
        if "second_order" in design_raw and method != "saltelli":
            c.add("design.second_order", "applies to the saltelli design only")
        if method == "morris":
            levels = c.integer(design_raw, "levels", "design.levels", minimum=2, default=DEFAULT_MORRIS_LEVELS)
            if levels % 2:
                c.add("design.levels", f"the Morris design needs an even number of levels, got {levels}")
        elif "levels" in design_raw:
            c.add("design.levels", "applies to the morris design only")
        if "trajectories" in design_raw:
            if method != "morris":
                c.add("design.trajectories", "applies to the morris design only")
            else:
                r = c.integer(design_raw, "trajectories", "design.trajectories", minimum=2)
                if r is not None:
                    implied = r * (len(params_raw) + 1)
                    if "samples" in design_raw and design_raw["samples"] != implied:
                        c.add("design.samples", f"{design_raw['samples']!r} disagrees with trajectories {r}: {implied}")
                    design_raw = dict(design_raw, samples=implied)
        if method == "grid":
            if "samples" not in design_raw:
                total = 1
                for p in parameters:
                    d = p.distribution
                    total *= len(d.values or ()) if d.kind == "levels" else int(d.points or 0)
                design_raw = dict(design_raw, samples=total)
            if "seed" in design_raw:
                c.add("design.seed", "the grid design draws nothing at random; remove the seed")
        else:
            seed = c.integer(design_raw, "seed", "design.seed", required=True, minimum=0)
            if seed is not None and seed >= 2**63:
                c.add("design.seed", f"must be < 2**63, got {seed}")
                seed = None
        samples = c.integer(design_raw, "samples", "design.samples", required=True, minimum=1)
        if samples is not None and len(parameters) == len(params_raw):
            problem = _design_rows(method, len(parameters), dict(design_raw, samples=samples),
                                   [p.distribution for p in parameters])  # fmt: skip
            if problem:
                c.add("design.samples", problem)
        if method != "grid" and not params_raw and method in ("montecarlo", "lhs", "optimize"):
            c.add("parameters", f"the {method} design needs at least one uncertain parameter")
        only = _parse_only(c, design_raw, method, samples, bool(params_raw))

    variants_raw = c.table(raw, "variants", "variants")
    variants: list[Variant] = []
    sampled = {p.name for p in parameters}
    for vname, vraw in variants_raw.items():
        where = f"variants.{_q(vname)}"
        if not _NAME.fullmatch(vname) or len(vname) > MAX_NAME:
            c.add(
                where,
                f"a variant name is 1 to {MAX_NAME} letters, digits and . _ + - (starting with a letter or digit)",
            )
            continue
        if not isinstance(vraw, dict):
            c.add(where, f"must be a table, got {vraw!r}")
            continue
        c.keys(vraw, VARIANT_KEYS, where)
        pset = c.string(vraw, "parameter_set", f"{where}.parameter_set")
        overrides = c.table(vraw, "parameters", f"{where}.parameters")
        clean: dict[str, Any] = {}
        for oname, value in overrides.items():
            owhere = f"{where}.parameters.{_q(oname)}"
            if c.signal(oname, owhere) is None:
                continue
            if oname in sampled:
                c.add(owhere, "is also an uncertain parameter of [parameters]; a variant cannot override it")
                continue
            if not (isinstance(value, bool | str) or _is_num(value)) or (
                isinstance(value, float) and not math.isfinite(value)
            ):
                c.add(owhere, f"must be a finite number, a boolean or a string, got {value!r}")
                continue
            clean[oname] = value
        step = c.number(vraw, "step", f"{where}.step", positive=True)
        algorithm = c.string(vraw, "algorithm", f"{where}.algorithm", choices=ALGORITHMS)
        variants.append(Variant(vname, pset, clean, step, algorithm))
    if not variants_raw:
        variants.append(Variant("base"))
    n_run = len(only) if only is not None else samples
    if n_run is not None and n_run * max(1, len(variants_raw)) > max_runs:
        c.add(
            "design.samples",
            f"{n_run} samples x {max(1, len(variants_raw))} variants = {n_run * max(1, len(variants_raw))} runs, "
            f"over the limit of {max_runs} runs of a campaign (raise it with --max-runs, or max_runs= of "
            "run_campaign and load_spec)",
        )

    metrics_raw = c.table(raw, "metrics", "metrics", required=True)
    c.keys(metrics_raw, METRIC_KEYS, "metrics")
    err = metrics_raw.get("error")
    error: tuple[str, ...] = ()
    if isinstance(err, str):
        err = [err]
    if not isinstance(err, list) or len(err) not in (1, 2):
        c.add("metrics.error", f"must be a signal or a list [a, b] of two signals (e = a - b), got {err!r}")
    else:
        error = tuple(s for i, s in enumerate(err) if c.signal(s, f"metrics.error[{i}]"))
    actuator = metrics_raw.get("actuator")
    if actuator is not None:
        actuator = c.signal(actuator, "metrics.actuator")
    limit = c.number(metrics_raw, "actuator_limit", "metrics.actuator_limit", positive=True)
    if limit is not None and actuator is None:
        c.add("metrics.actuator_limit", "needs metrics.actuator")
    if actuator is not None and limit is None and "actuator_limit" not in metrics_raw:
        c.add("metrics.actuator_limit", "is required with metrics.actuator (the stop, in the actuator's unit)")
    final_raw = metrics_raw.get("final", [])
    final: list[str] = []
    if not isinstance(final_raw, list):
        c.add("metrics.final", f"must be a list of signals, got {final_raw!r}")
    else:
        for i, s in enumerate(final_raw):
            if c.signal(s, f"metrics.final[{i}]") is not None:
                if s in final:
                    c.add(f"metrics.final[{i}]", f"duplicate signal {s!r}")
                else:
                    final.append(s)
    metrics = MetricSpec(
        error=error,
        settle_time=c.number(metrics_raw, "settle_time", "metrics.settle_time", nonneg=True, default=0.0),
        actuator=actuator,
        actuator_limit=limit,
        limit_tol=c.number(metrics_raw, "limit_tol", "metrics.limit_tol", nonneg=True, default=DEFAULT_LIMIT_TOL),
        final=tuple(final),
        grid=c.number(metrics_raw, "grid", "metrics.grid", positive=True),
        error_bound=c.number(metrics_raw, "error_bound", "metrics.error_bound", positive=True),
        wrap_error=c.boolean(metrics_raw, "wrap_error", "metrics.wrap_error"),
        end_signal=c.signal(metrics_raw["end_signal"], "metrics.end_signal") if "end_signal" in metrics_raw else None,
        end_at=c.number(metrics_raw, "end_at", "metrics.end_at"),
        **_steady_and_fins(c, metrics_raw),
    )
    if (metrics.end_signal is None) != (metrics.end_at is None):
        c.add("metrics.end_at" if metrics.end_signal else "metrics.end_signal", "end_signal and end_at go together")
    if metrics.grid is not None and actuator is None:
        c.add("metrics.grid", "needs metrics.actuator (the grid is for its total variation)")

    record = None
    if "record" in raw:
        rec_raw = c.table(raw, "record", "record")
        c.keys(rec_raw, RECORD_KEYS, "record")
        sig_raw = rec_raw.get("signals")
        if not isinstance(sig_raw, list) or not sig_raw:
            c.add("record.signals", f"must be a non-empty list of signals, got {sig_raw!r}")
        else:
            sigs = [s for i, s in enumerate(sig_raw) if c.signal(s, f"record.signals[{i}]") is not None]
            if len(set(sigs)) != len(sigs):
                c.add("record.signals", "names a signal twice")
            record = RecordSpec(tuple(sigs), c.number(rec_raw, "interval", "record.interval", positive=True))

    optimize = _parse_optimize(c, raw, method, metrics, parameters, variants)
    if method == "optimize" and record is not None:
        c.add("record", "does not apply to the optimize design (its candidates are not kept as time series)")
    if optimize is not None and samples is not None and samples * optimize.budget > max_runs:
        c.add(
            "optimize.budget",
            f"{optimize.budget} evaluations x {samples} samples = {samples * optimize.budget} runs, over the limit "
            f"of {max_runs} runs of a campaign (raise it with --max-runs)",
        )
    spec = Spec(
        name=name or "campaign",
        description=description,
        source=Path(source) if source else None,
        system=system,
        parameter_set=base_set,
        variants=tuple(variants),
        parameters=tuple(parameters),
        design=Design(method or "montecarlo", samples or 1, seed, second_order, levels, only),
        run=run,
        metrics=metrics,
        record=record,
        optimize=optimize,
    )
    if c.problems:  # what could be read is still checked against the system (all problems in one pass)
        raise SpecError(c.problems, source, partial=spec if path_text else None)
    return spec


def load_spec(
    path: str | os.PathLike,
    *,
    samples: int | None = None,
    stop_time: float | None = None,
    system: str | os.PathLike | None = None,
    max_runs: int = MAX_RUNS,
) -> Spec:
    """Read a spec file and run every static check.

    Parameters
    ----------
    path : path-like
        The ``.toml`` file.
    samples, stop_time : optional
        Overrides of ``design.samples`` and ``run.stop_time`` [s] (the command
        line's ``--samples`` and ``--stop-time``), checked like the file's.
    system : path-like, optional
        Override of ``system.path`` (relative to the current folder, not the
        spec's; the command line's ``--fmus`` gives the system's native or
        pythonfmu twin).
    max_runs : int
        Largest number of runs (samples x variants) accepted (``--max-runs``).

    Raises
    ------
    SpecError
        For a file that cannot be read or parsed, and every problem of the spec.
    """
    p = Path(path)
    text = read_spec_text(p)
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError([f"spec file: is not valid TOML ({exc})"], str(p)) from None
    except RecursionError:
        raise SpecError(["spec file: is nested too deeply to be a campaign spec"], str(p)) from None
    if samples is not None:
        raw.setdefault("design", {})
        if isinstance(raw["design"], dict):
            raw["design"]["samples"] = samples
            raw["design"].pop("trajectories", None)
    if stop_time is not None:
        raw.setdefault("run", {})
        if isinstance(raw["run"], dict):
            raw["run"]["stop_time"] = stop_time
    if system is not None:
        raw.setdefault("system", {})
        if isinstance(raw["system"], dict):
            raw["system"]["path"] = str(Path(system).resolve())
    try:
        return parse_spec(raw, base_dir=p.resolve().parent, source=str(p), max_runs=max_runs)
    except RecursionError:
        raise SpecError(["spec file: is nested too deeply to be a campaign spec"], str(p)) from None


MAX_SPEC_BYTES = 1 << 20  # assumed: the largest spec in campaigns/ is 4 KB; 1 MiB leaves room for long lists


def read_spec_text(path: Path) -> str:
    """The text of a spec file: a regular file of at most :data:`MAX_SPEC_BYTES`, UTF-8 (:class:`SpecError`)."""
    try:
        info = path.stat()
        if not stat.S_ISREG(info.st_mode):
            raise SpecError(["spec file: is not a regular file"], str(path))
        if info.st_size > MAX_SPEC_BYTES:
            raise SpecError(
                [f"spec file: is {info.st_size} bytes; a spec is at most {MAX_SPEC_BYTES} bytes"], str(path)
            )
        with open(path, "rb") as f:
            data = f.read(MAX_SPEC_BYTES + 1)
    except OSError as exc:
        raise SpecError([f"spec file: cannot be read ({exc.strerror or exc})"], str(path)) from None
    if len(data) > MAX_SPEC_BYTES:
        raise SpecError([f"spec file: is over {MAX_SPEC_BYTES} bytes; a spec is at most that"], str(path))
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError([f"spec file: is not UTF-8 text (byte {exc.start})"], str(path)) from None


# --------------------------------------------------------------------------- against the system


def _number_list(c, value, where: str) -> list[float] | None:
    if not isinstance(value, list) or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in value):
        c.add(where, f"must be a list of numbers, got {value!r}")
        return None
    if not all(math.isfinite(float(x)) and float(x) >= 0 for x in value):
        c.add(where, f"must hold finite times >= 0 s, got {value!r}")
        return None
    return [float(x) for x in value]


def _steady_and_fins(c, raw: dict) -> dict:
    """The steady windows (given, or from command steps and a settling time) and the fins of ``[metrics]``."""
    out: dict[str, Any] = {}
    if "steady_windows" in raw:
        if "command_steps" in raw or "settling_time" in raw:
            c.add("metrics.steady_windows", "give either steady_windows or command_steps with settling_time, not both")
        windows = raw["steady_windows"]
        if not isinstance(windows, list) or not windows:
            c.add("metrics.steady_windows", f"must be a non-empty list of [t0, t1] windows in s, got {windows!r}")
        else:
            got = []
            for i, w in enumerate(windows):
                pair = _number_list(c, w, f"metrics.steady_windows[{i}]")
                if pair is None:
                    continue
                if len(pair) != 2 or not pair[0] < pair[1]:
                    c.add(f"metrics.steady_windows[{i}]", f"must be [t0, t1] with t0 < t1 (s), got {w!r}")
                    continue
                got.append((pair[0], pair[1]))
            out["steady_windows"] = tuple(got)
    if "command_steps" in raw or "settling_time" in raw:
        steps = _number_list(c, raw.get("command_steps"), "metrics.command_steps")
        settling = c.number(raw, "settling_time", "metrics.settling_time", nonneg=True, required=True)
        if steps is not None:
            if not steps:
                c.add("metrics.command_steps", "must name at least one step time")
            out["command_steps"] = tuple(steps)
        out["settling_time"] = settling
    fins_raw = raw.get("fins", [])
    fins: list[str] = []
    if not isinstance(fins_raw, list):
        c.add("metrics.fins", f"must be a list of signals, got {fins_raw!r}")
    else:
        for i, s in enumerate(fins_raw):
            if c.signal(s, f"metrics.fins[{i}]") is not None:
                if s in fins:
                    c.add(f"metrics.fins[{i}]", f"duplicate signal {s!r}")
                else:
                    fins.append(s)
    limit = c.number(raw, "fin_limit", "metrics.fin_limit", positive=True)
    rate = c.number(raw, "fin_rate_limit", "metrics.fin_rate_limit", positive=True)
    if fins and limit is None and "fin_limit" not in raw:
        c.add("metrics.fin_limit", "is required with metrics.fins (the fins' stop, in their unit)")
    if not fins and (limit is not None or rate is not None):
        c.add("metrics.fins", "is required with metrics.fin_limit and metrics.fin_rate_limit")
    out.update(fins=tuple(fins), fin_limit=limit, fin_rate_limit=rate)
    return out


def nominal_value(system, variant_set: str | None, name: str):
    """Nominal value of ``component.variable``: the parameter set's, else the FMU's start value.

    Returns None if neither gives one.
    """
    comp, var = name.split(".", 1)
    if variant_set is not None and variant_set in system.parameter_sets:
        pv = system.parameter_sets[variant_set].values.get(comp, {}).get(var)
        if pv is not None:
            return pv.value
    fmu = system.fmus.get(comp)
    v = fmu.variables.get(var) if fmu is not None else None
    if v is None or v.start is None:
        return None
    if v.type == "Boolean":
        return v.start.strip().lower() in ("true", "1")
    if v.type in ("Integer", "Enumeration"):
        return int(v.start)
    if v.type == "Real":
        return float(v.start)
    return v.start


def variant_set(spec: Spec, variant: Variant, system) -> str | None:
    """The parameter set a variant runs with (its own, the spec's base set, else the SSP's first)."""
    if variant.parameter_set is not None:
        return variant.parameter_set
    if spec.parameter_set is not None:
        return spec.parameter_set
    return next(iter(system.parameter_sets), None)


def _settable(v) -> bool:
    return v.causality in ("parameter", "input") and v.variability != "constant"


def check_against_system(spec: Spec, system) -> None:
    """Check the spec against a loaded system; raise :class:`SpecError` with every problem.

    Parameters
    ----------
    spec : Spec
    system : auvcosim.master.System
        From :func:`auvcosim.master.load_system` (``system.fmus`` filled).

    Checks: every parameter set named exists; every uncertain parameter and
    override names a variable of a component that can be set before a run
    (causality parameter or input, not constant) and of a type its
    distribution or value can give; the distribution's support (or the
    override, or nominal times the relative bounds, per variant) lies inside
    the variable's min/max; a relative parameter has a nonzero numeric
    nominal value in every variant; every metric signal exists; the run's
    and variants' steps divide the horizon is left to the master.
    """
    c = _Checker()
    sets = list(system.parameter_sets)
    listed = ", ".join(repr(s) for s in sets) or "none"
    if spec.parameter_set is not None and spec.parameter_set not in system.parameter_sets:
        hint = did_you_mean(spec.parameter_set, sets)
        c.add(
            "system.parameter_set", f"the system has no parameter set {spec.parameter_set!r}{hint}; available: {listed}"
        )
    for v in spec.variants:
        if v.parameter_set is not None and v.parameter_set not in system.parameter_sets:
            c.add(
                f"variants.{_q(v.name)}.parameter_set",
                f"unknown variant: the system has no parameter set {v.parameter_set!r}"
                f"{did_you_mean(v.parameter_set, sets)}; available: {listed}",
            )

    def lookup(name: str, where: str, *, settable: bool):
        comp, var = name.split(".", 1)
        if system.component(comp) is None:
            comps = ", ".join(repr(x.name) for x in system.components)
            hint = did_you_mean(comp, [x.name for x in system.components])
            c.add(where, f"unknown component {comp!r} in {name!r}{hint}; components: {comps}")
            return None
        fmu = system.fmus.get(comp)
        if fmu is None:
            c.add(where, f"component {comp!r} has no readable FMU")
            return None
        variable = fmu.variables.get(var)
        if variable is None:
            hint = did_you_mean(name, [f"{comp}.{n}" for n in fmu.variables])
            c.add(where, f"unknown variable {var!r} of component {comp!r} (FMU {fmu.path.name}){hint}")
            return None
        if settable and not _settable(variable):
            c.add(
                where,
                f"{name!r} cannot be tuned (causality {variable.causality!r}, variability "
                f"{variable.variability!r}); only parameters and inputs that are not constant can be set",
            )
            return None
        return variable

    def in_range(variable, lo: float, hi: float, where: str, what: str) -> None:
        if variable.min is not None and lo < variable.min:
            c.add(where, f"{what} reaches {lo:g}, below the FMU's minimum {variable.min:g} of {variable.name!r}")
        if variable.max is not None and hi > variable.max:
            c.add(where, f"{what} reaches {hi:g}, above the FMU's maximum {variable.max:g} of {variable.name!r}")

    variant_sets = [(v, variant_set(spec, v, system)) for v in spec.variants]
    for p in spec.parameters:
        where = f"parameters.{_q(p.name)}"
        variable = lookup(p.name, where, settable=True)
        if variable is None:
            continue
        d = p.distribution
        boolean = d.kind == "levels" and isinstance(d.values[0], bool)  # type: ignore[index]
        if variable.type == "Boolean" and not boolean:
            c.add(where, f"{p.name!r} is Boolean: use levels = [false, true]")
            continue
        if variable.type != "Boolean" and boolean:
            c.add(where, f"{p.name!r} is {variable.type}, not Boolean")
            continue
        if variable.type in ("Integer", "Enumeration"):
            if d.kind != "levels" or not all(isinstance(x, int) for x in d.values or ()) or d.relative:
                c.add(where, f"{p.name!r} is {variable.type}: use levels of integers (not relative)")
                continue
        if variable.type == "String":
            c.add(where, f"{p.name!r} is a String; only numbers and booleans can be sampled")
            continue
        if boolean:
            continue
        lo, hi = d.support()
        if not d.relative:
            in_range(variable, lo, hi, where, f"{d.kind} distribution")
            continue
        for v, vset in variant_sets:
            nominal = nominal_value(system, vset, p.name)
            if not _is_num(nominal) or nominal == 0:
                c.add(where, f"relative to the nominal value, but variant {v.name!r} has {nominal!r} for {p.name!r}")
                continue
            a, b = sorted((lo * nominal, hi * nominal))
            if not (math.isfinite(a) and math.isfinite(b)):
                c.add(where, f"relative {d.kind} in variant {v.name!r} (nominal {nominal:g}) reaches an infinite value")
                continue
            in_range(variable, a, b, where, f"relative {d.kind} in variant {v.name!r} (nominal {nominal:g})")
    for v in spec.variants:
        for oname, value in v.parameters.items():
            where = f"variants.{_q(v.name)}.parameters.{_q(oname)}"
            variable = lookup(oname, where, settable=True)
            if variable is None:
                continue
            if variable.type == "Boolean" and not isinstance(value, bool):
                c.add(where, f"{oname!r} is Boolean, got {value!r}")
            elif variable.type in ("Integer", "Enumeration") and (
                isinstance(value, bool) or not isinstance(value, int)
            ):
                c.add(where, f"{oname!r} is {variable.type}, got {value!r}")
            elif variable.type == "Real" and not _is_num(value):
                c.add(where, f"{oname!r} is Real, got {value!r}")
            elif variable.type == "String" and not isinstance(value, str):
                c.add(where, f"{oname!r} is a String, got {value!r}")
            elif _is_num(value):
                in_range(variable, float(value), float(value), where, "the value")
    for dec in spec.optimize.decisions if spec.optimize is not None else ():
        where = f"optimize.decision.{_q(dec.name)}"
        variable = lookup(dec.name, where, settable=True)
        if variable is None:
            continue
        if variable.type != "Real":
            c.add(where, f"{dec.name!r} is {variable.type}; only Real parameters can be decision parameters")
            continue
        in_range(variable, dec.low, dec.high, where, "the decision interval")
        for v, vset in variant_sets:
            nominal = nominal_value(system, vset, dec.name)
            if not _is_num(nominal) or not dec.low <= float(nominal) <= dec.high:
                c.add(
                    where,
                    f"the variant {v.name!r} starts the search at {nominal!r}, outside [{dec.low:g}, {dec.high:g}]: "
                    "the interval must hold the gains being tuned",
                )
    for where, signal in spec.metrics.signals():
        lookup(signal, where, settable=False)
    for i, signal in enumerate(spec.record.signals if spec.record else ()):
        lookup(signal, f"record.signals[{i}]", settable=False)
    if c.problems:
        raise SpecError(c.problems, str(spec.source) if spec.source else None)
