"""Every number that docs/robustness.md quotes in "(a) Heading robustness", "Baselines and their
tuning" and the conclusions resting on them, recomputed from the shipped study data
(docs/studies/heading-robustness, docs/studies/heading-robustness-smooth*, docs/studies/*-tuning-*)
and formatted as the document writes it: each string must appear in the document.
``python tests/campaign/test_numbers_robustness_climb.py`` prints them."""

import json
import math
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

import numpy as np
import pandas as pd
import pytest

from auvcosim.campaign.convergence import rank

ROOT = Path(__file__).resolve().parents[2]
STUDIES = ROOT / "docs" / "studies"
DOC = ROOT / "docs" / "robustness.md"
DEG = 180.0 / math.pi
ROB = STUDIES / "heading-robustness"
LAWS = (
    "pid",
    "asmc-bl-literal",
    "asmc-bl-robust",
    "asmc-do-aw-bl-robust",
    "pid-tuned",
    "pid-dzi-tuned",
    "asmc-do-aw-bl-robust-tuned",
)
# pairs "A beats B" quoted in the document (A first)
PAIRS = (
    ("pid-tuned", "pid"),
    ("asmc-do-aw-bl-robust", "pid"),
    ("asmc-do-aw-bl-robust", "pid-tuned"),
    ("asmc-bl-robust", "pid-tuned"),
    ("asmc-do-aw-bl-robust-tuned", "pid-tuned"),
    ("asmc-do-aw-bl-robust-tuned", "asmc-do-aw-bl-robust"),
    ("pid-dzi-tuned", "pid-tuned"),
    ("asmc-bl-robust", "asmc-do-aw-bl-robust"),
)
SMOOTH_TUNINGS = (
    "heading-tuning-pid-smooth",
    "heading-tuning-pid-dzi-smooth",
    "heading-tuning-asmc-smooth",
    "heading-tuning-asmc-bl-smooth",
)
TUNINGS = ("heading-tuning-pid", "heading-tuning-pid-dzi", "heading-tuning-asmc", "climb-tuning-pid", *SMOOTH_TUNINGS)
CHATTER = 1.0  # deg/s of rudder total variation per second: above it a run chatters (the doc's rule)


def pct(p: float) -> str:
    return f"{100 * float(p):.1f} %"


def interval(lo: float, hi: float, fmt=".1f") -> str:
    def f(x):
        return "inf" if math.isinf(float(x)) else format(float(x), fmt)

    return f"[{f(lo)}, {f(hi)}]"


def history_numbers(name: str, out: dict[str, str]) -> tuple[pd.DataFrame, pd.Series]:
    """A tuning's evaluations, each decision's start -> best and the start's statistic (rad*s -> deg*s)
    into ``out``; returns the history and its best candidate."""
    h = pd.read_csv(STUDIES / name / "history.csv")
    # by runs not held, then the statistic: the CSV's objective (10 digits, a 1e6 penalty) cannot rank them
    best = h.loc[min(h.index, key=lambda i: (*rank(h.loc[i]), i))]
    start = h.iloc[0]
    out[f"{name}.evaluations"] = f"{len(h)} evaluations"
    for col in h.columns[3:-4]:  # the decision parameters
        out[f"{name}.{col}"] = f"`{col}` {start[col]:.3g} -> {best[col]:.3g}"
    if int(start["lost"]) == 0:
        out[f"{name}.start"] = f"{start['statistic'] * DEG:.1f} deg*s"
    else:
        out[f"{name}.start"] = f"{int(start['lost'])} of 16 runs not held"
    return h, best


def tuning_numbers() -> dict[str, str]:
    out: dict[str, str] = {}
    for name in TUNINGS:
        _, best = history_numbers(name, out)
        out[f"{name}.best"] = f"{best['statistic'] * DEG:.1f} deg*s"
        out[f"{name}.best_lost"] = f"{int(best['lost'])} of 16 runs not held"
        runs = pd.read_parquet(STUDIES / name / "results.parquet")
        if name.startswith("heading"):  # candidates with a run that chatters, and the best's chattering runs
            chatters = runs["tv_per_s"].to_numpy(float) * DEG > CHATTER
            per = pd.Series(chatters).groupby(runs["variant"].to_numpy()).sum()
            out[f"{name}.chattering_candidates"] = f"{int((per > 0).sum())} of {len(per)} candidates"
            out[f"{name}.best_chatters"] = f"chatters on {int(per[best['candidate']])} of 16"
    return out


def law_numbers(key: str, v: str, f, perf: pd.DataFrame, own: pd.DataFrame) -> dict[str, str]:
    """One heading law's quoted numbers, under ``key``: its lost and not-ok runs (``f``, a failures row),
    IAE over the common held samples and TV over its own (``perf``, performance rows), and over its
    own held runs ``own`` the chattering runs and the median time at the stop."""
    out = {
        f"{key}.lost": f"{int(f['lost'])} of {int(f['runs'])}",
        f"{key}.p_lost": f"{pct(f['p_lost'])} {interval(100 * f['p_lost_low'], 100 * f['p_lost_high'])}",
        f"{key}.not_ok": f"{int(f['runs'] - f['ok'])} not ok",
    }
    for q in ("p50", "p95"):
        r = perf[(perf["metric"] == "IAE") & (perf["over"] == "common held") & (perf["variant"] == v)].iloc[0]
        out[f"{key}.IAE.{q}"] = f"{r[q]:.1f} {interval(r[q + '_low'], r[q + '_high'])}"
        r = perf[(perf["metric"] == "tv_per_s") & (perf["over"] == "own held") & (perf["variant"] == v)].iloc[0]
        out[f"{key}.TV.{q}"] = f"{r[q]:.3g}"
    tv = own["tv_per_s"].to_numpy(float) * DEG
    out[f"{key}.chatter"] = f"{int((tv > CHATTER).sum())} of {len(own)}"
    out[f"{key}.sat.p50"] = pct(np.median(own["sat_fraction"].to_numpy(float)))
    return out


def robustness_numbers() -> dict[str, str]:
    out = {}
    fail = pd.read_csv(ROB / "failures.csv").set_index("variant")
    perf = pd.read_csv(ROB / "performance.csv")
    pair = pd.read_csv(ROB / "pairwise.csv")
    df = pd.read_parquet(ROB / "results.parquet")
    bound = 10.0 / DEG
    out["runs"] = f"{len(df)} runs"
    held = (df["status"] == "ok") & ~(df["max_abs_e_steady"] > bound)
    common = held.groupby(df["sample"]).all()
    out["common"] = f"{int(common.sum())} of {len(common)} samples"
    out["lost_by_all"] = f"{int((~held).groupby(df['sample']).all().sum())} samples lost by every law"
    for v in LAWS:
        out |= law_numbers(v, v, fail.loc[v], perf, df[(df["variant"] == v) & held])
    for a, b in PAIRS:
        r = pair[(pair["metric"] == "IAE") & (pair["A"] == a) & (pair["B"] == b)].iloc[0]
        n = int(r["n_common"])
        wins = round(float(r["frac_A_better"]) * n)
        out[f"{a}>{b}"] = (
            f"{wins} of {n} {interval(r['wilson_low'], r['wilson_high'], '.3f')}, median A - B "
            f"{r['median_A_minus_B']:.1f} deg*s"
        )
    return out


# the laws tuned with a rudder-activity limit, run on the samples of heading-robustness (same box and seed) in
# the studies heading-robustness-smooth-*; their runs pair with heading-robustness's by sample. The PID's
# tuning with the limit found C-pid-tuned's gains, so the smooth PID is pid-tuned
SMOOTH_LAWS = ("pid-dzi-smooth", "asmc-do-aw-bl-robust-smooth", "asmc-bl-robust-smooth")
SMOOTH_PAIRS = (
    ("asmc-do-aw-bl-robust-smooth", "pid-tuned"),
    ("asmc-bl-robust-smooth", "pid-tuned"),
    ("pid-dzi-smooth", "pid-tuned"),
    ("asmc-bl-robust-smooth", "asmc-do-aw-bl-robust-smooth"),
    ("asmc-do-aw-bl-robust-smooth", "asmc-do-aw-bl-robust-tuned"),
    ("asmc-do-aw-bl-robust-smooth", "asmc-do-aw-bl-robust"),
    ("asmc-bl-robust-smooth", "asmc-bl-robust"),
    ("pid-dzi-smooth", "pid-dzi-tuned"),
)
KEEP = ["sample", "variant", "status", "IAE", "max_abs_e_steady", "tv_per_s", "sat_fraction"]


def smooth_studies() -> list[Path]:
    return sorted(p for p in STUDIES.glob("heading-robustness-smooth*") if (p / "study.json").exists())


def joined_robustness() -> tuple[pd.DataFrame, dict]:
    """heading-robustness's runs and those of the smooth studies in one table (one row per sample and law),
    after checking that every study ran the same sample table; and the metric units."""
    meta = json.loads((ROB / "study.json").read_text("utf-8"))
    frames = [pd.read_parquet(ROB / "results.parquet")[KEEP]]
    for study in smooth_studies():
        m = json.loads((study / "study.json").read_text("utf-8"))
        assert m["samples_sha256"] == meta["samples_sha256"], f"{study.name} ran other samples"
        frames.append(pd.read_parquet(study / "results.parquet")[KEEP])
    df = pd.concat(frames, ignore_index=True)
    assert not df.duplicated(["sample", "variant"]).any()
    return df, meta["manifest"]["units"]


def smooth_numbers() -> dict[str, str]:
    """The smooth-tuned laws against each other and against the references, over the joined table."""
    from auvcosim.campaign.report import failure_rows, pairwise_rows, performance_rows

    out = {}
    df, units = joined_robustness()
    bound = 10.0 / DEG
    laws = [*LAWS, *[v for v in SMOOTH_LAWS if v in set(df["variant"])]]
    d = df[df["variant"].isin(laws)]
    held = (d["status"] == "ok") & ~(d["max_abs_e_steady"] > bound)
    common = held.groupby(d["sample"]).all()
    out["smooth.common"] = f"{int(common.sum())} of {len(common)} samples held by all {len(laws)}"
    lost_all = (~held).groupby(d["sample"]).all()
    out["smooth.lost_by_all"] = f"{int(lost_all.sum())} samples lost by all {len(laws)}"
    fail = {r["variant"]: r for r in failure_rows(d, laws, bound)}
    perf = pd.DataFrame(performance_rows(d, ["IAE", "tv_per_s"], units, laws, bound))
    for v in laws:
        out |= law_numbers(f"smooth.{v}", v, fail[v], perf, d[(d["variant"] == v) & held])
    pair = pd.DataFrame(pairwise_rows(df, ["IAE"], units, sorted({v for ab in SMOOTH_PAIRS for v in ab}), bound))
    for a, b in SMOOTH_PAIRS:
        if a not in laws or b not in laws:
            continue
        r = pair[(pair["A"] == a) & (pair["B"] == b)].iloc[0]
        n = int(r["n_common"])
        wins = round(float(r["frac_A_better"]) * n)
        out[f"smooth.{a}>{b}"] = (
            f"{wins} of {n} {interval(r['wilson_low'], r['wilson_high'], '.3f')}, median A - B "
            f"{r['median_A_minus_B']:.1f} deg*s {interval(r['median_low'], r['median_high'])}"
        )
    return out


CLIMB = STUDIES / "climb-uncertainty"
CLIMB_LAWS = (
    "asmc-do-aw-bl-robust",
    "asmc-bl-robust",
    "pid",
    "pid-tuned",
    "pid-box-tuned",
    "asmc-bl-robust-box-tuned",
    "pid-box-tuned-800",
)
CLIMB_PAIRS = (
    ("asmc-bl-robust-box-tuned", "pid-box-tuned"),
    ("asmc-bl-robust", "pid-box-tuned"),
    ("asmc-do-aw-bl-robust", "pid-box-tuned"),
    ("asmc-bl-robust-box-tuned", "pid-box-tuned-800"),
    ("asmc-bl-robust", "pid-box-tuned-800"),
    ("pid-box-tuned", "pid-box-tuned-800"),
    ("pid-box-tuned", "pid-tuned"),
    ("asmc-bl-robust-box-tuned", "asmc-bl-robust"),
    ("asmc-bl-robust", "asmc-do-aw-bl-robust"),
)
CLIMB_TUNINGS = ("climb-tuning-pid-box", "climb-tuning-asmc-box")
FINS = [f"actuator.fin{i}" for i in range(1, 5)]


def climb_numbers() -> dict[str, str]:
    out = {}
    fail = pd.read_csv(CLIMB / "failures.csv").set_index("variant")
    perf = pd.read_csv(CLIMB / "performance.csv")
    pair = pd.read_csv(CLIMB / "pairwise.csv")
    df = pd.read_parquet(CLIMB / "results.parquet")
    out["climb.runs"] = f"{len(df)} runs"
    common = perf[(perf["metric"] == "IAE") & (perf["over"] == "common held")]
    out["climb.common"] = f"{int(common['n_ok'].iloc[0])} of {df['sample'].nunique()} samples"
    for v in CLIMB_LAWS:
        f = fail.loc[v]
        n = int(f["runs"])
        out[f"climb.{v}.failed"] = f"{int(f['diverged'] + f['failed'])} of {n}"
        out[f"climb.{v}.ended"] = (
            f"{int(f['ended'])} of {n} {interval(100 * f['p_ended_low'], 100 * f['p_ended_high'])}"
        )
        out[f"climb.{v}.lost"] = f"{int(f['lost'])} of {n} {interval(100 * f['p_lost_low'], 100 * f['p_lost_high'])}"
        out[f"climb.{v}.not_held"] = (
            f"{round(f['p_not_held'] * n)} of {n} {interval(100 * f['not_held_low'], 100 * f['not_held_high'])}"
        )
        for over in ("own held", "common held"):
            rows = perf[(perf["metric"] == "IAE") & (perf["over"] == over) & (perf["variant"] == v)]
            if len(rows) and rows.iloc[0]["n_ok"] > 0:
                r = rows.iloc[0]
                for q in ("p50", "p95"):
                    out[f"climb.{v}.IAE.{over}.{q}"] = f"{r[q]:.1f} {interval(r[q + '_low'], r[q + '_high'])}"
        d = df[df["variant"] == v]
        ok = d[d["status"] == "ok"]
        cells = []
        for x in FINS:
            sat = ok[f"sat_fraction.{x}"].to_numpy(float)
            cells.append(f"{pct(np.median(sat))} / {pct(np.percentile(sat, 95))}")
        out[f"climb.{v}.fins"] = " | ".join(cells)
        out[f"climb.{v}.surface.p50"] = f"{np.nanmedian(ok['completed_time'].to_numpy(float)):.2f} s"
    for a, b in CLIMB_PAIRS:
        r = pair[(pair["metric"] == "IAE") & (pair["A"] == a) & (pair["B"] == b)].iloc[0]
        n = int(r["n_common"])
        lo, hi = r["median_low"], r["median_high"]
        out[f"climb.{a}>{b}"] = (
            f"{round(float(r['frac_A_better']) * n)} of {n} {interval(r['wilson_low'], r['wilson_high'], '.3f')}, "
            f"median A - B {r['median_A_minus_B']:.1f} deg*s {interval(lo, hi)}"
        )
    return out


def climb_tuning_numbers() -> dict[str, str]:
    """The climb tunings over the whole box (equal effort, the convergence rule of the document)."""
    from auvcosim.campaign.convergence import best_by_generation, convergence

    out: dict[str, str] = {}
    for name in CLIMB_TUNINGS:
        h, best = history_numbers(name, out)
        out[f"{name}.best"] = f"p90 {best['statistic'] * DEG:.1f} deg*s with {int(best['lost'])} of 16 runs not held"
        c = convergence(h.astype(str).to_dict("records"), 1e-3, 10)
        out[f"{name}.convergence"] = (
            f"{c.relative_improvement * 100:.2g} % over its last 10 generations "
            f"({'converged' if c.converged else 'not converged'}; last improvement in generation {c.last_improvement})"
        )
        rows = h.astype(str).to_dict("records")
        first = next(
            (
                g
                for g in range(11, c.generations + 1)
                if convergence([r for r in rows if int(r["generation"]) < g], 1e-3, 10).converged
            ),
            None,
        )
        out[f"{name}.first_converged"] = f"first met the rule after generation {first}"
        per = best_by_generation(rows)
        if per[-1]["lost"]:  # since when the best loses as many as at the end
            since = next(g for g in range(len(per), 0, -1) if g == 1 or per[g - 2]["lost"] != per[-1]["lost"])
            out[f"{name}.lost_since"] = f"{per[-1]['lost']} of the 16 samples (that count since generation {since})"
    return out


def numbers() -> dict[str, str]:
    out = {**tuning_numbers(), **robustness_numbers()}
    if smooth_studies():
        out.update(smooth_numbers())
    if (CLIMB / "study.json").exists():
        out.update(climb_numbers())
    if all((STUDIES / name / "history.csv").exists() for name in CLIMB_TUNINGS):
        out.update(climb_tuning_numbers())
    return out


NUMBERS = numbers() if (ROB / "results.parquet").exists() else {}


# each tuning with a rudder-activity limit and the tuning it repeats with that limit
SMOOTH_OF = {
    "heading-tuning-pid-smooth": "heading-tuning-pid",
    "heading-tuning-pid-dzi-smooth": "heading-tuning-pid-dzi",
    "heading-tuning-asmc-smooth": "heading-tuning-asmc",
    "heading-tuning-asmc-bl-smooth": "heading-tuning-asmc",
}


@pytest.mark.parametrize("name", SMOOTH_TUNINGS)
def test_the_smooth_tunings_are_the_tunings_with_the_chattering_threshold_as_a_rudder_limit(name):
    """Equal effort: the sample, objective, optimizer, budget and decision box of the tuning they repeat; the
    only other differences are the limit (rudder TV per second at most CHATTER_TV, the report's chattering
    threshold, in rad/s) and, for the robust ASMC without observer, the law tuned."""
    from auvcosim.campaign import load_spec
    from auvcosim.campaign.periods import CHATTER_TV

    spec = load_spec(ROOT / "campaigns" / f"{name}.toml").to_dict()
    base = load_spec(ROOT / "campaigns" / f"{SMOOTH_OF[name]}.toml").to_dict()
    assert spec["optimize"]["limits"] == {"tv_per_s": CHATTER_TV}
    assert CHATTER_TV == pytest.approx(math.radians(1.0), rel=1e-15)
    for key in ("run", "design", "parameters", "metrics", "system"):
        assert spec.get(key) == base.get(key), key
    o, b = dict(spec["optimize"]), dict(base["optimize"])
    for d in (o, b):
        d.pop("limits", None)
        d.pop("tuned_variant")
    assert o == b
    (variant,) = spec["variants"].values()
    if name == "heading-tuning-asmc-bl-smooth":
        assert variant["parameter_set"] == "C-asmc-robust-bl"
    else:
        assert spec["variants"] == base["variants"]


def test_the_climb_tunings_solve_one_problem_and_the_pid_has_at_least_the_asmcs_effort():
    """The climb PID and ASMC box tunings: the same sample, metrics, objective and optimizer; the PID runs until
    the document's rule (0.1 % over 10 generations) holds, not before the ASMC's budget, and its history says so."""
    from auvcosim.campaign import load_spec
    from auvcosim.campaign.convergence import convergence

    pid = load_spec(ROOT / "campaigns" / "climb-tuning-pid-box.toml").to_dict()
    asmc = load_spec(ROOT / "campaigns" / "climb-tuning-asmc-box.toml").to_dict()
    for key in ("run", "design", "parameters", "metrics", "system"):
        assert pid.get(key) == asmc.get(key), key
    o, a = pid["optimize"], asmc["optimize"]
    for key in ("metric", "statistic", "population", "seed", "lost_penalty", "method", "limits"):
        assert o[key] == a[key], key
    assert "stop" not in a and o["stop"] == "converged"
    assert (o["stop_tolerance"], o["stop_generations"]) == (1e-3, 10)
    assert o["stop_minimum"] == a["budget"] <= o["budget"]
    assert o["decision"]["pitch.kd"]["low"] == 1e-4 and o["decision"]["yaw.kd"]["low"] == 0.01
    h = pd.read_csv(STUDIES / "climb-tuning-pid-box" / "history.csv")
    assert a["budget"] <= len(h) <= o["budget"] and len(h) % o["population"] == 0
    assert convergence(h.astype(str).to_dict("records"), 1e-3, 10).converged or len(h) == o["budget"]


def _tuned(study: str) -> tuple[str, dict]:
    (variant,) = tomllib.loads((STUDIES / study / "tuned.toml").read_text("utf-8"))["variants"].values()
    return variant["parameter_set"], variant["parameters"]


def test_the_tuned_parameter_sets_are_the_shipped_best_candidates_bit_for_bit():
    """Each tuned set of heading.ssp is its tuning study's tuned.toml; the PID's tuning with the rudder limit
    found the gains of the tuning without it, so its robustness runs are those of C-pid-tuned."""
    from auvcosim.systems.heading import TUNED

    for name, (base, controller, source) in TUNED.items():
        study = source.split("docs/studies/")[1]
        pset, values = _tuned(study)
        assert pset == base, name
        assert {f"controller.{k}": v for k, v in controller.items()} == values, name
    assert _tuned("heading-tuning-pid-smooth") == _tuned("heading-tuning-pid")


def test_the_smooth_robustness_studies_run_the_tuned_gains_on_the_robustness_samples():
    from auvcosim.campaign import load_spec, sample_table, table_sha256

    rob = json.loads((ROB / "study.json").read_text("utf-8"))
    studies = smooth_studies()
    assert studies
    seen = set()
    for study in studies:
        spec = load_spec(ROOT / "campaigns" / f"{study.name}.toml")
        assert table_sha256(sample_table(spec)) == rob["samples_sha256"]
        for v in spec.variants:
            tuning = {
                "pid-dzi-smooth": "heading-tuning-pid-dzi-smooth",
                "asmc-do-aw-bl-robust-smooth": "heading-tuning-asmc-smooth",
                "asmc-bl-robust-smooth": "heading-tuning-asmc-bl-smooth",
            }[v.name]
            assert (v.parameter_set, v.parameters) == _tuned(tuning)
            seen.add(v.name)
    assert len(seen) == sum(len(load_spec(ROOT / "campaigns" / f"{s.name}.toml").variants) for s in studies)


@pytest.mark.parametrize("key", sorted(NUMBERS))
def test_every_quoted_number_is_recomputed_from_the_shipped_data(key):
    assert NUMBERS[key] in DOC.read_text("utf-8"), f"{key}: {NUMBERS[key]!r} is not in docs/robustness.md"


@pytest.mark.parametrize("name", ("climb-tuning-pid", *CLIMB_TUNINGS))
def test_the_climb_tuned_parameter_sets_are_the_shipped_best_candidates(name):
    import sys

    from auvcosim.systems import climb

    if sys.version_info >= (3, 11):
        import tomllib
    else:
        import tomli as tomllib

    path = STUDIES / name / "tuned.toml"
    if not path.exists():
        pytest.skip(f"{name} is not shipped")
    ((variant, table),) = tomllib.loads(path.read_text("utf-8"))["variants"].items()
    base, over, source = climb.TUNED[variant]
    assert base == table["parameter_set"] and name in source
    flat = {f"{comp}.{k}": v for comp, values in over.items() for k, v in values.items()}
    assert flat == table["parameters"]  # bit for bit: the set is the best candidate, not a rounded copy


def test_the_numbers_have_data():
    assert len(NUMBERS) > 50


if __name__ == "__main__":
    for k, v in numbers().items():
        print(f"{k}: {v}")
