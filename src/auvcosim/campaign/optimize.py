"""The optimize design: tune a variant's gains on a fixed sample of the uncertainty box.

A spec with ``design.method = "optimize"`` and an ``[optimize]`` table (``docs/campaigns.md``)
minimizes a named statistic (``mean``, ``median``, ``max`` or the percentile ``pNN``) of a named
metric over ``design.samples`` points of the box (``[parameters]``), drawn once as a Latin
hypercube with ``design.seed`` and common to every candidate, over the decision parameters of
``[optimize.decision]`` (each in ``[low, high]``, optionally on a log scale).

Optimizer
---------
:func:`scipy.optimize.differential_evolution` (``best1bin``, mutation (0.5, 1), recombination 0.7):
bounded by construction and derivative-free (the objective is a statistic of co-simulations, with
jumps where a run is lost: no gradient exists), global rather than local, and deterministic for a
given seed. ``updating = "deferred"``: a whole generation of ``population`` candidates is made
before any is evaluated, so a generation runs as one batch of ``population x samples`` runs on the
campaign's Dask workers. The initial population is a Latin hypercube of the decision box (seeded
with ``optimize.seed``) whose first member is replaced by the variant's own gains (its parameter
set's values, exactly), so the first candidate ``e0000`` is the law as it is, and the best found is never
worse than it on the sample. ``tol = atol = 0`` and ``polish = False``: exactly ``budget``
evaluations (``budget / population`` generations), no local refinement beyond the budget.
With ``optimize.stop = "converged"`` the budget is a cap: after each generation the rule of
:mod:`auvcosim.campaign.convergence` (``stop_tolerance``, ``stop_generations``) is applied to the
candidates evaluated so far (from ``stop_minimum`` evaluations on), and once it holds no further
generation is made. The rule reads only
the objectives, so a resumed run (replaying the stored candidates) stops after the same generation.

Objective and lost runs
-----------------------
A run of a candidate is *held* if its status is ``ok``, it did not end before the steady window (its
metrics ending at ``metrics.end_signal`` first) and, with ``metrics.error_bound``, its max
|e| in the steady windows (else after ``settle_time``) is not above the bound: the rule of the
report (:func:`auvcosim.campaign.report.held_mask`). The objective of a candidate is::

    J = statistic(metric over its held runs) + lost_penalty * (number of runs not held)

with ``lost_penalty`` far above any statistic of held runs (default 1e6 in the metric's unit), so
candidates are ranked first by how many samples they lose, then by the statistic: a candidate that
loses a sample another holds always ranks below it. A sample that no candidate can hold (outside
the rudder's authority) adds the same constant to every candidate and changes no ranking. A
candidate that holds no run gets ``J = lost_penalty * (samples + 1)``.

Store and resume
----------------
Candidate ``k`` is the variant ``e{k:04d}`` of the store: each of its runs is one verified row
(sample, candidate) with the decision values as columns. Resuming replays the optimizer from the
seed: a candidate whose rows are stored is not run again, and its stored decision values must equal
the replayed ones bit for bit (else the folder was made by another optimizer and is refused).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .convergence import convergence
from .spec import OptimizeSpec, Spec, percentile_of

__all__ = [
    "candidate_name",
    "statistic",
    "objective",
    "initial_population",
    "to_values",
    "prepare_optimize",
    "make_driver",
    "history",
    "tuned_toml",
    "BOOTSTRAP_RESAMPLES",
]

BOOTSTRAP_RESAMPLES = 4000  # resamples of the mean's percentile bootstrap interval; assumed: +-0.01 on its ends
BOOTSTRAP_SEED = 0  # the interval is a fixed function of the data


def candidate_name(k: int) -> str:
    """The store's variant name of candidate ``k`` (0-based evaluation order)."""
    return f"e{k:04d}"


def statistic(values, name: str) -> float:
    """``mean``, ``median``, ``max`` or the percentile ``pNN`` (numpy's linear) of ``values`` (NaN if empty)."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return math.nan
    if name == "mean":
        return float(np.mean(x))
    if name == "median":
        return float(np.quantile(x, 0.5))
    if name == "max":
        return float(np.max(x))
    q = percentile_of(name)
    if q is None:
        raise ValueError(f"unknown statistic {name!r}")
    return float(np.quantile(x, q / 100.0))


def held(rows, error_bound: float | None, loss_metric: str, limits=()) -> np.ndarray:
    """Held runs among ``rows`` (a DataFrame): status ok, not ended before the steady window (the
    report's rule, :func:`auvcosim.campaign.report.ended_mask`), not above ``error_bound`` in
    ``loss_metric`` and not above any of ``limits`` (``(metric, largest value)`` pairs)."""
    from .report import ended_mask

    ok = (rows["status"] == "ok").to_numpy().copy() & ~ended_mask(rows)
    if error_bound is not None and loss_metric in rows:
        ok &= ~(rows[loss_metric].to_numpy(float) > error_bound)
    for metric, largest in limits:
        ok &= ~(rows[metric].to_numpy(float) > largest)
    return ok


def objective(metric_values, held_mask, opt: OptimizeSpec) -> tuple[float, int, float]:
    """``(J, lost, stat)`` of one candidate: the penalized objective, its runs not held and the statistic."""
    x = np.asarray(metric_values, dtype=float)
    keep = np.asarray(held_mask, dtype=bool) & np.isfinite(x)
    lost = int(x.size - keep.sum())
    if not keep.any():
        return opt.lost_penalty * (x.size + 1), lost, math.nan
    stat = statistic(x[keep], opt.statistic)
    return stat + opt.lost_penalty * lost, lost, stat


def _bounds(opt: OptimizeSpec) -> list[tuple[float, float]]:
    return [(math.log(d.low), math.log(d.high)) if d.log else (d.low, d.high) for d in opt.decisions]


def to_values(z, opt: OptimizeSpec) -> dict[str, float]:
    """Decision values of the optimizer's point ``z`` (``exp`` of the log-scaled coordinates), clipped to the bounds."""
    out = {}
    for d, zi in zip(opt.decisions, np.asarray(z, dtype=float).tolist()):
        v = math.exp(zi) if d.log else float(zi)
        out[d.name] = min(max(v, d.low), d.high)
    return out


def to_coordinates(values: dict[str, float], opt: OptimizeSpec) -> np.ndarray:
    return np.array([math.log(values[d.name]) if d.log else float(values[d.name]) for d in opt.decisions])


def initial_population(opt: OptimizeSpec, start: dict[str, float]) -> np.ndarray:
    """The first generation in optimizer coordinates: a seeded Latin hypercube, row 0 the gains ``start``."""
    from scipy.stats import qmc

    from .design import _qmc_kwargs

    rng = np.random.Generator(np.random.PCG64(opt.seed))
    unit = qmc.LatinHypercube(len(opt.decisions), scramble=True, **_qmc_kwargs(qmc.LatinHypercube, rng)).random(
        opt.population
    )
    b = np.array(_bounds(opt))
    pop = b[:, 0] + unit * (b[:, 1] - b[:, 0])
    pop[0] = np.clip(to_coordinates(start, opt), b[:, 0], b[:, 1])
    return pop


def prepare_optimize(spec: Spec, prep: dict) -> None:
    """Turn ``prep`` (:func:`auvcosim.campaign.engine.prepare`) into the optimize design's: one variant per
    candidate in the manifest, the decision values as float columns, the start gains recorded."""
    opt = spec.optimize
    assert opt is not None
    m = prep["manifest"]
    base = spec.variants[0]
    system = prep["system"]
    from .spec import nominal_value

    vset = m["settings"][base.name]["parameter_set"]
    start = {d.name: float(nominal_value(system, vset, d.name)) for d in opt.decisions}
    m["variants"] = [candidate_name(k) for k in range(opt.budget)]
    m["parameters"] = dict(m["parameters"], **{d.name: "float64" for d in opt.decisions})
    for d in opt.decisions:
        comp, var = d.name.split(".", 1)
        fmu = system.fmus.get(comp)
        v = fmu.variables.get(var) if fmu is not None else None
        m["units"][d.name] = (v.unit if v is not None else None) or ""
    m["optimize"] = {"variant": base.name, "start": start, "decisions": [d.name for d in opt.decisions]}


def _tasks(spec: Spec, prep: dict, table, name: str, values: dict[str, float], samples) -> list[dict]:
    from .design import applied_parameters
    from .engine import task_of

    base = spec.variants[0]
    st = prep["manifest"]["settings"][base.name]
    out = []
    for s in samples:
        sampled = applied_parameters(spec, table.row(s), st["nominals"])
        params = dict(base.parameters)
        params.update(values)
        params.update(sampled)
        out.append(task_of(spec, prep, s, name, dict(sampled, **values), params, st))
    return out


def loss_metric_of(spec: Spec) -> str:
    return "max_abs_e_steady" if spec.metrics.windows() else "max_abs_e_after"


def _loss_metric_of_dict(spec: dict) -> str:
    """:func:`loss_metric_of` for a normalized spec (a manifest's or a shipped study's ``spec``)."""
    windows = spec["metrics"].get("steady_windows") or spec["metrics"].get("command_steps")
    return "max_abs_e_steady" if windows else "max_abs_e_after"


def make_driver(spec: Spec, prep: dict, table, folder: Path, log):
    """The driver of :func:`auvcosim.campaign.engine._run`: differential evolution whose generations run as batches."""
    import pandas as pd
    from scipy.optimize import differential_evolution

    from .store import StoreError, read_results

    opt = spec.optimize
    assert opt is not None
    start = prep["manifest"]["optimize"]["start"]
    n = len(table)
    loss = loss_metric_of(spec)

    def driver(drain, store) -> None:
        rows: dict[str, list[dict]] = {}
        if store.n_done():
            for r in read_results(folder).to_dict("records"):
                rows.setdefault(r["variant"], []).append(r)
        append = store.append

        def capture(row: dict) -> None:
            append(row)
            rows.setdefault(row["variant"], []).append(row)

        store.append = capture
        counter = 0
        best: list[Any] = [math.inf, None]
        scored: list[dict] = []  # every candidate evaluated, in order: the convergence rule's rows
        stopped: list[Any] = []  # the rule's numbers once optimize.stop = "converged" holds

        raised: list[BaseException] = []

        def evaluate(_func, points) -> list[float]:
            try:
                return generation(points)
            except BaseException as exc:  # scipy turns an error of the map into a RuntimeError: keep the original
                raised.append(exc)
                raise

        def generation(points) -> list[float]:
            nonlocal counter
            zs = [np.asarray(z, dtype=float) for z in points]
            names = [candidate_name(counter + i) for i in range(len(zs))]
            if counter + len(zs) > opt.budget:
                raise RuntimeError(f"the optimizer asked for {counter + len(zs)} evaluations, over its budget")
            values = [to_values(z, opt) for z in zs]
            if counter == 0 and np.allclose(zs[0], to_coordinates(start, opt), rtol=1e-12, atol=1e-12):
                values[0] = dict(start)  # e0000 is the variant's own gains, exactly (not their log's exp)
            tasks: list[dict] = []
            for name, vals in zip(names, values):
                have = rows.get(name, [])
                for r in have:
                    stored = {k: float(r[k]) for k in vals}
                    if stored != vals:
                        raise StoreError(
                            f"{folder}: candidate {name} is stored with {stored} but the optimizer replayed from "
                            f"its seed asks for {vals}: the folder was made by another optimizer (scipy version); "
                            "use another --out folder"
                        )
                done = {int(r["sample"]) for r in have}
                tasks += _tasks(spec, prep, table, name, vals, [s for s in range(n) if s not in done])
            if tasks:
                drain(tasks)
            out = []
            for name in names:
                df = pd.DataFrame(rows[name]).sort_values("sample")
                j, lost, stat = objective(
                    df[opt.metric].to_numpy(float), held(df, spec.metrics.error_bound, loss, opt.limits), opt
                )
                out.append(j)
                scored.append(
                    {"generation": counter // opt.population, "objective": j, "statistic": stat, "lost": lost}
                )
                if j < best[0]:
                    best[:] = [j, name]
            counter += len(zs)
            log(
                f"generation {counter // opt.population} of {opt.generations()}: best {opt.statistic} of "
                f"{opt.metric} so far {best[0]:.6g} ({best[1]})"
            )
            if (
                opt.stop == "converged"
                and counter // opt.population > opt.stop_generations
                and counter >= opt.stop_minimum
            ):
                c = convergence(scored, opt.stop_tolerance, opt.stop_generations)
                if c.converged:
                    stopped.append(c)
                    log(
                        f"converged after generation {c.generations} ({counter} evaluations of at most {opt.budget}): "
                        f"the best's {opt.statistic} improved by {c.relative_improvement:.3g} (relative) over the last "
                        f"{c.window} generations, at most {c.tolerance:g}, with as many runs not held ({c.lost})"
                    )
            return out

        def stop_when_converged(intermediate_result) -> None:
            if stopped:  # the rule held after the last generation: make no other
                raise StopIteration

        import inspect

        seed_key = "rng" if "rng" in inspect.signature(differential_evolution).parameters else "seed"
        kwargs: dict[str, Any] = {seed_key: opt.seed}
        try:
            differential_evolution(
                lambda z: math.nan,  # never called: every point goes through `evaluate`, the map of a generation
                _bounds(opt),
                init=initial_population(opt, start),
                maxiter=opt.generations() - 1,
                tol=0.0,
                atol=0.0,
                polish=False,
                updating="deferred",
                workers=evaluate,
                strategy="best1bin",
                mutation=(0.5, 1.0),
                recombination=0.7,
                callback=stop_when_converged,
                **kwargs,
            )
        except Exception:
            if raised:  # the error of a generation (a refused store, an environment fault), not scipy's wrapper
                raise raised[0] from None
            raise

    return driver


def _decision_order(manifest: dict) -> list[str]:
    """The decision parameters in spec order (a JSON copy with sorted keys keeps it in ``optimize.decisions``)."""
    return list(manifest.get("optimize", {}).get("decisions") or manifest["spec"]["optimize"]["decision"])


def history(df, spec_dict: dict, manifest: dict) -> list[dict]:
    """One row per evaluated candidate, in evaluation order: its gains, runs not held, statistic, objective and the
    best objective so far (recomputed from the stored rows alone)."""
    from .spec import Decision

    o = spec_dict["optimize"]
    opt = OptimizeSpec(
        o["metric"],
        o["statistic"],
        tuple(
            Decision(k, o["decision"][k]["low"], o["decision"][k]["high"], bool(o["decision"][k].get("log")))
            for k in _decision_order(manifest)
        ),  # fmt: skip
        o["budget"],
        o["population"],
        o["seed"],
        o["lost_penalty"],
        o["method"],
        o["tuned_variant"],
        tuple((k, float(v)) for k, v in o.get("limits", {}).items()),
    )
    loss = _loss_metric_of_dict(spec_dict)
    n = manifest["n_samples"]
    out: list[dict] = []
    best = math.inf
    for k, name in enumerate(manifest["variants"]):
        rows = df[df["variant"] == name].sort_values("sample")
        if len(rows) < n:
            break  # not evaluated (a budget cut short) or not finished
        keep = held(rows, spec_dict["metrics"].get("error_bound"), loss, opt.limits)
        j, lost, stat = objective(rows[opt.metric].to_numpy(float), keep, opt)
        best = min(best, j)
        row: dict[str, Any] = {"evaluation": k, "candidate": name, "generation": k // opt.population}
        row.update({d.name: float(rows[d.name].iloc[0]) for d in opt.decisions})
        row.update(lost=lost, statistic=stat, objective=j, best_objective=best)
        out.append(row)
    return out


def tuned_toml(name: str, parameter_set: str | None, values: dict[str, float], comment: str) -> str:
    """A ``[variants.<name>]`` table that a campaign spec can use (the tuned gains over the tuned variant's set)."""
    lines = [f"# {line}" for line in comment.splitlines()]
    lines.append(f"[variants.{name}]")
    if parameter_set is not None:
        lines.append(f'parameter_set = "{parameter_set}"')
    lines.append(f"[variants.{name}.parameters]")
    lines += [f'"{k}" = {v!r}' for k, v in values.items()]
    return "\n".join(lines) + "\n"


def statistic_interval(values, name: str) -> tuple[float, float]:
    """95 % interval of the statistic ``name`` of ``values`` over the box the sample was drawn from.

    Percentiles and the median: the distribution-free order-statistic interval
    (:func:`auvcosim.campaign.stats.quantile_interval`); the mean: the percentile bootstrap
    (:data:`BOOTSTRAP_RESAMPLES` resamples, seeded); the max: ``[max, inf)`` (no sample bounds the
    largest value of a box from above).
    """
    from .stats import quantile_interval

    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan
    if name == "max":
        return float(x.max()), math.inf
    if name == "mean":
        rng = np.random.Generator(np.random.PCG64(BOOTSTRAP_SEED))
        means = x[rng.integers(0, x.size, size=(BOOTSTRAP_RESAMPLES, x.size))].mean(axis=1)
        return float(np.quantile(means, 0.025)), float(np.quantile(means, 0.975))
    q = 0.5 if name == "median" else float(percentile_of(name) or 50.0) / 100.0
    qi = quantile_interval(x, q)
    return qi.low, qi.high


def best_of(rows: list[dict]) -> dict:
    """The history row of the best candidate (the first of equal objectives)."""
    return min(rows, key=lambda r: (r["objective"], r["evaluation"]))


def write_report(folder: Path, out: Path, manifest: dict, df, log=print) -> list[Path]:
    """The report of an optimize campaign: ``history.csv``, ``tuned.toml``, ``report.md`` and the convergence figure.

    Everything is recomputed from the verified store (``df``); nothing is read from the optimizer's log.
    """
    from .report import _figure, _layout, _save, _write_csv

    spec = manifest["spec"]
    o = spec["optimize"]
    units = manifest["units"]
    rows = history(df, spec, manifest)
    written = [_write_csv(out / "history.csv", rows)]
    if not rows:
        text = f"# Optimize campaign '{spec['name']}'\n\nNo candidate has all its runs stored yet.\n"
        (out / "report.md").write_text(text, "utf-8")
        return [*written, out / "report.md"]
    best = best_of(rows)
    first = rows[0]
    info = manifest.get("optimize", {})
    start = info.get("start", {})
    names = _decision_order(manifest)
    values = {n: best[n] for n in names}
    base = info.get("variant", "")
    vset = manifest["settings"].get(base, {}).get("parameter_set")
    comment = (
        f"Tuned by the optimize campaign '{spec['name']}' (spec SHA-256 {manifest['spec_sha256'][:12]}): "
        f"{o['statistic']} of {o['metric']}\nover {manifest['n_samples']} Latin-hypercube samples of the box, "
        f"candidate {best['candidate']} of {len(rows)}."
    )
    own = spec["variants"].get(base, {}).get("parameters", {})  # the tuned variant's own overrides stay
    (out / "tuned.toml").write_text(tuned_toml(o["tuned_variant"], vset, {**own, **values}, comment), "utf-8")
    written.append(out / "tuned.toml")
    sel = df[df["variant"] == best["candidate"]].sort_values("sample")
    limits = tuple((k, float(v)) for k, v in o.get("limits", {}).items())
    keep = held(sel, spec["metrics"].get("error_bound"), _loss_metric_of_dict(spec), limits)
    lo, hi = statistic_interval(sel[o["metric"]].to_numpy(float)[keep], o["statistic"])
    unit = units.get(o["metric"], "")

    fig, axes = _figure(1, 1, (6.4, 3.8))
    ax = axes[0][0]
    ev = np.array([r["evaluation"] for r in rows])
    obj = np.array([r["objective"] for r in rows])
    lost = np.array([r["lost"] for r in rows]) > 0
    ax.scatter(ev[~lost], obj[~lost], s=10, color="#1f77b4", label="candidate (every sample held)")
    if lost.any():
        ax.scatter(ev[lost], obj[lost], s=12, marker="x", color="#d62728", label="candidate losing samples")
    ax.step(ev, [r["best_objective"] for r in rows], where="post", color="k", lw=1.2, label="best so far")
    ax.scatter([0], [first["objective"]], s=40, facecolor="none", edgecolor="#ff7f0e", label="start (e0000)")
    ax.set_yscale("log")
    ax.set_xlabel("evaluation")
    ax.set_ylabel(f"objective: {o['statistic']} of {o['metric']} [{unit}]")
    ax.legend(fontsize=7)
    _layout(fig, f"{spec['name']}: convergence ({o['population']} candidates per generation)")
    written.append(_save(fig, out / "figures" / "optimize-convergence.png"))

    def g(x) -> str:
        return f"{x:.6g}"

    table = "| parameter | low | high | scale | start | best |\n|---|---|---|---|---|---|\n"
    for n in names:
        d = o["decision"][n]
        scale = "log" if d.get("log") else "linear"
        table += f"| `{n}` | {g(d['low'])} | {g(d['high'])} | {scale} | {g(start.get(n, math.nan))} | {g(best[n])} |\n"
    gens = [r for r in rows if r["evaluation"] % o["population"] == o["population"] - 1]
    conv = "| generation | evaluations | best objective |\n|---|---|---|\n" + "".join(
        f"| {r['generation'] + 1} | {r['evaluation'] + 1} | {g(r['best_objective'])} |\n" for r in gens
    )
    limits_text = "".join(f", or above {g(v)} in {k}" for k, v in limits)
    text = f"""# Optimize campaign '{spec["name"]}'

Minimizes the **{o["statistic"]} of {o["metric"]}** [{unit}] over a fixed sample of
{manifest["n_samples"]} Latin-hypercube points of the box (design seed {spec["design"]["seed"]}), common
to every candidate, with scipy's differential evolution (seed {o["seed"]}, {o["population"]} candidates per
generation, budget {o["budget"]} evaluations; {len(rows)} evaluated). A run not held (not ok, or above
the error bound{limits_text}) adds {g(o["lost_penalty"])} {unit} to its candidate's objective.

## Best candidate: {best["candidate"]}

{table}
- objective {g(best["objective"])} ({best["lost"]} runs not held); {o["statistic"]} of {o["metric"]} over its
  {int(keep.sum())} held runs: **{g(best["statistic"])} {unit}**, 95 % interval [{g(lo)}, {g(hi)}]
- start (the variant's own gains, e0000): objective {g(first["objective"])} ({first["lost"]} runs not held),
  {o["statistic"]} {g(first["statistic"])} {unit}

The interval is the sampling uncertainty of the statistic over the box for these gains. The best of
{len(rows)} candidates on one sample is biased low on that sample (it was chosen on it); a campaign on a
fresh, larger sample gives its unbiased value.

## Convergence

{conv}
![convergence](figures/optimize-convergence.png)

Tables: `history.csv` (every candidate: gains, runs not held, statistic, objective, best so far).
Tuned variant for a campaign spec: `tuned.toml`.
"""
    (out / "report.md").write_text(text, "utf-8")
    written.append(out / "report.md")
    log(f"report of {len(rows)} candidates in {out}: best {best['candidate']} {values}")
    return written
