"""The optimize design: spec errors named by field, a real tuning on the native heading system that
improves the paper's PID, the same result from any number of workers, a resume that replays the
optimizer without running a stored candidate again, and a tuning that stops on the convergence rule
(not before its minimum, the same candidates, the same stop on a resume)."""

import copy
import math
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from auvcosim.campaign import SpecError, check_against_system, load_spec, run_campaign
from auvcosim.campaign.optimize import history, objective, statistic, statistic_interval
from auvcosim.campaign.spec import Decision, OptimizeSpec, parse_spec
from auvcosim.campaign.store import ResultStore, StoreError, read_manifest, read_results, read_samples

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

SPEC = """
name = "pid-tuning-test"
[system]
path = "{ssp}"
[run]
stop_time = 30.0          # s: the first 28.7 deg step of the square wave and 30 s of its response
step = 0.001
[design]
method = "optimize"
samples = 4
seed = 1
[parameters."plant.c3"]
distribution = "uniform"
relative = true
low = 0.5
high = 1.5
[parameters."plant.disturbance_scale"]
distribution = "uniform"
relative = true
low = 0.0
high = 2.0
[variants.pid]
parameter_set = "C-pid"
[optimize]
metric = "IAE"
statistic = "p90"
budget = 10
population = 5
seed = 2
tuned_variant = "pid-tuned"
[optimize.decision."controller.kp"]
low = 0.5
high = 40.0
log = true
[optimize.decision."controller.ki"]
low = 0.001
high = 10.0
log = true
[optimize.decision."controller.kd"]
low = 0.5
high = 40.0
log = true
[metrics]
error = ["plant.psi", "controller.psi_d"]
wrap_error = true
settle_time = 20.0
error_bound = 0.17453292519943295
"""
RAW = tomllib.loads(SPEC.format(ssp="heading.ssp"))


def problems_of(changes: dict) -> list[str]:
    raw = copy.deepcopy(RAW)
    for path, value in changes.items():
        node = raw
        keys = path.split("/")
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        if value is None:
            node.pop(keys[-1], None)
        else:
            node[keys[-1]] = value
    with pytest.raises(SpecError) as info:
        parse_spec(raw, base_dir=None)
    return info.value.problems


@pytest.mark.parametrize(
    "changes, field, phrase",
    [
        ({"optimize": None}, "optimize", "is required by the optimize design"),
        ({"design/method": "lhs"}, "optimize", 'applies to design.method = "optimize" only'),
        ({"optimize/metric": "IAEE"}, "optimize.metric", "did you mean 'IAE'"),
        ({"optimize/statistic": "p100"}, "optimize.statistic", "is not one of mean, median, max, pNN"),
        ({"optimize/statistic": "q90"}, "optimize.statistic", "is not one of"),
        ({"optimize/budget": 12}, "optimize.budget", "must be a multiple of optimize.population (5)"),
        ({"optimize/budget": 5}, "optimize.budget", "at least two generations"),
        ({"optimize/population": 4}, "optimize.population", "must be >= 5"),
        ({"optimize/seed": None}, "optimize.seed", "is required"),
        ({"optimize/method": "nelder-mead"}, "optimize.method", "is not one of differential-evolution"),
        ({"optimize/lost_penalty": 0}, "optimize.lost_penalty", "must be > 0"),
        ({"optimize/budgett": 10}, "optimize.budgett", "unknown key"),
        ({"optimize/decision/controller.kp/low": 50.0}, 'optimize.decision."controller.kp".high', "greater than low"),
        ({"optimize/decision/controller.kp/low": -1.0}, 'optimize.decision."controller.kp".low', "log scale"),
        ({"optimize/decision/controller.kp/step": 1}, 'optimize.decision."controller.kp".step', "unknown key"),
        ({"optimize/decision": {}}, "optimize.decision", "names no decision parameter"),
        ({"optimize/decision/plant.c3": {"low": 1, "high": 2}}, 'optimize.decision."plant.c3"', "uncertain"),
        ({"variants/pid/parameters": {"controller.kp": 3.0}}, 'optimize.decision."controller.kp"', "overridden"),
        ({"variants/asmc": {"parameter_set": "C-asmc-robust-bl"}}, "variants", "tunes one variant"),
        ({"record": {"signals": ["plant.psi"]}}, "record", "does not apply to the optimize design"),
        ({"optimize/limits": {"sat_fraction.x": 0.2}}, 'optimize.limits."sat_fraction.x"', "is not a metric"),
        ({"optimize/limits": {"IAE": "a lot"}}, "optimize.limits.IAE", "must be a number"),
        ({"optimize/stop": "never"}, "optimize.stop", "is not one of budget, converged"),
        ({"optimize/stop_tolerance": 0.01}, "optimize.stop_tolerance", 'applies to optimize.stop = "converged" only'),
        ({"optimize/stop_minimum": 5}, "optimize.stop_minimum", 'applies to optimize.stop = "converged" only'),
        ({"optimize/stop": "converged"}, "optimize.stop_generations", "leave the rule nothing to stop"),
        (
            {"optimize/stop": "converged", "optimize/stop_generations": 1, "optimize/stop_tolerance": -0.1},
            "optimize.stop_tolerance",
            "must be >= 0",
        ),
        (
            {"optimize/stop": "converged", "optimize/stop_generations": 1, "optimize/stop_minimum": 7},
            "optimize.stop_minimum",
            "must be a multiple of optimize.population (5) and at most optimize.budget (10)",
        ),
        (
            {"optimize/stop": "converged", "optimize/stop_generations": 1, "optimize/stop_minimum": 15},
            "optimize.stop_minimum",
            "at most optimize.budget (10)",
        ),
    ],
)
def test_static_problems_name_the_field(changes, field, phrase):
    problems = problems_of(changes)
    assert any(p.startswith(f"{field}:") and phrase in p for p in problems), problems
    assert all("\n" not in p for p in problems)


@pytest.fixture(scope="module")
def native_heading(request):
    """The native C heading system (build_fmus.py's build/native/ssp/heading.ssp) of the session's native build."""
    from auvcosim.native import NativeBuildError, compiler

    try:
        compiler()
    except NativeBuildError as exc:
        pytest.skip(str(exc))
    return request.getfixturevalue("native_dir") / "native" / "ssp" / "heading.ssp"


def test_system_problems_name_the_field(native_heading):
    from auvcosim.master import load_system

    system = load_system(native_heading)
    raw = copy.deepcopy(RAW)
    raw["optimize"]["decision"]["controller.kp"].update(low=5.0, high=40.0)  # the paper's kp = 4 is outside
    raw["optimize"]["decision"]["controller.law"] = {"low": 0.0, "high": 1.0}
    raw["optimize"]["decision"]["controller.kpp"] = {"low": 0.0, "high": 1.0}
    spec = parse_spec(raw, base_dir=None)
    with pytest.raises(SpecError) as info:
        check_against_system(spec, system)
    p = info.value.problems
    assert any(x.startswith('optimize.decision."controller.kp":') and "starts the search at 4.0" in x for x in p), p
    assert any(x.startswith('optimize.decision."controller.law":') and "only Real" in x for x in p), p
    assert any(x.startswith('optimize.decision."controller.kpp":') and "did you mean" in x for x in p), p


def test_a_run_above_a_limit_is_not_held():
    import pandas as pd

    from auvcosim.campaign.optimize import held

    rows = pd.DataFrame({"status": ["ok", "ok", "ok", "failed"], "e": [0.1, 0.1, 0.3, 0.1], "f": [0.1, 0.3, 0.1, 0.1]})
    assert held(rows, 0.2, "e").tolist() == [True, True, False, False]
    assert held(rows, 0.2, "e", (("f", 0.25),)).tolist() == [True, False, False, False]
    assert held(rows, None, "e", (("f", 0.3),)).tolist() == [True, True, True, False]  # at the limit: held


def test_objective_ranks_lost_samples_first_then_the_statistic():
    opt = OptimizeSpec("IAE", "p90", (Decision("c.kp", 1.0, 2.0),), 10, 5, 0, lost_penalty=1e6)
    x = np.array([1.0, 2.0, 3.0, 4.0])
    j, lost, stat = objective(x, [True] * 4, opt)
    assert (lost, stat) == (0, float(np.quantile(x, 0.9))) and j == stat
    j2, lost2, stat2 = objective(x, [True, True, True, False], opt)
    assert lost2 == 1 and stat2 == float(np.quantile(x[:3], 0.9)) and j2 == stat2 + 1e6
    assert objective(x, [False] * 4, opt)[0] == 5e6
    assert statistic([1.0, 5.0, 3.0], "max") == 5.0 and statistic([1.0, 5.0, 3.0], "median") == 3.0
    lo, hi = statistic_interval(np.arange(100.0), "mean")
    assert lo < 49.5 < hi and hi - lo < 15.0
    assert statistic_interval(np.arange(100.0), "max") == (99.0, math.inf)


@pytest.fixture(scope="module")
def tuned(native_heading, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("optimize")
    spec = tmp / "spec.toml"
    spec.write_text(SPEC.format(ssp=native_heading), "utf-8")
    out = tmp / "one"
    summary = run_campaign(spec, out, workers=1, log=lambda s: None)
    return spec, out, summary


def test_a_small_tuning_improves_the_papers_pid(tuned):
    spec, out, summary = tuned
    assert summary["ran"] == 40 and summary["ok"] == 40
    m = read_manifest(out)
    rows = history(read_results(out), m["spec"], m)
    assert len(rows) == 10
    start = rows[0]
    assert (start["controller.kp"], start["controller.ki"], start["controller.kd"]) == (4.0, 0.01, 9.0)
    best = min(rows, key=lambda r: r["objective"])
    assert best["lost"] == 0
    assert best["objective"] < 0.5 * start["objective"], (best, start)  # the paper's PID is far from tuned
    for r in rows:
        assert 0.5 <= r["controller.kp"] <= 40.0 and 0.001 <= r["controller.ki"] <= 10.0
    # every candidate ran on the same 4 samples of the box
    df = read_results(out)
    assert (df.groupby("variant")["plant.c3"].apply(tuple).nunique()) == 1


def test_report_shows_the_best_gains_history_and_interval(tuned, tmp_path):
    from auvcosim.campaign import write_report

    spec, out, _ = tuned
    write_report(out, tmp_path / "rep", log=lambda s: None)
    text = (tmp_path / "rep" / "report.md").read_text()
    assert "## Best candidate" in text and "95 % interval" in text and "## Convergence" in text
    tuned_toml = tomllib.loads((tmp_path / "rep" / "tuned.toml").read_text())
    gains = tuned_toml["variants"]["pid-tuned"]["parameters"]
    m = read_manifest(out)
    best = min(history(read_results(out), m["spec"], m), key=lambda r: r["objective"])
    assert gains == {k: best[k] for k in ("controller.kp", "controller.ki", "controller.kd")}
    assert tuned_toml["variants"]["pid-tuned"]["parameter_set"] == "C-pid"
    assert (tmp_path / "rep" / "figures" / "optimize-convergence.png").stat().st_size > 10_000
    # the tuned variant is a variant a campaign spec can run
    raw = tomllib.loads(SPEC.format(ssp="x.ssp"))
    raw["design"] = {"method": "lhs", "samples": 4, "seed": 1}
    del raw["optimize"]
    raw["variants"] = tuned_toml["variants"]
    parse_spec(raw, base_dir=None)


KEEP = ["sample", "variant", "plant.c3", "controller.kp", "controller.ki", "controller.kd", "IAE", "status"]


def test_two_workers_give_the_same_candidates_bit_for_bit(tuned, tmp_path):
    spec, out, _ = tuned
    run_campaign(spec, tmp_path / "two", workers=2, log=lambda s: None)
    a, b = read_results(out)[KEEP], read_results(tmp_path / "two")[KEEP]
    assert a.equals(b)


def _partial_copy(out: Path, dest: Path, candidates: int, tamper=None) -> None:
    """A folder of the same campaign holding only the rows of the first ``candidates`` candidates."""
    m = read_manifest(out)
    manifest = {k: v for k, v in m.items() if k not in ("parts", "files", "created", "store_format")}
    manifest.pop("manifest_sha256", None)
    import pyarrow as pa

    samples = pa.Table.from_pandas(read_samples(out), preserve_index=False)
    keep = set(m["variants"][:candidates])
    with ResultStore(dest, manifest, spec_text=(out / "spec.toml").read_text(), samples=samples) as store:
        for row in read_results(out).to_dict("records"):
            if row["variant"] in keep:
                if tamper is not None:
                    tamper(row)
                store.append(row)


def test_resume_replays_the_optimizer_and_runs_only_what_is_missing(tuned, tmp_path):
    spec, out, _ = tuned
    _partial_copy(out, tmp_path / "half", 5)
    summary = run_campaign(spec, tmp_path / "half", workers=1, log=lambda s: None)
    assert summary["already"] == 20 and summary["ran"] == 20
    assert read_results(out)[KEEP].equals(read_results(tmp_path / "half")[KEEP])


def test_a_stored_candidate_the_replay_does_not_ask_for_is_refused(tuned, tmp_path):
    spec, out, _ = tuned

    def tamper(row):
        if row["variant"] == "e0003":
            row["controller.kp"] = row["controller.kp"] * (1 + 2**-52)

    _partial_copy(out, tmp_path / "bad", 5, tamper)
    with pytest.raises(StoreError, match="candidate e0003 is stored with"):
        run_campaign(spec, tmp_path / "bad", workers=1, log=lambda s: None)
    shutil.rmtree(tmp_path / "bad")


def test_the_spec_file_loads(tuned):
    spec, _, _ = tuned
    s = load_spec(spec)
    assert s.optimize is not None and s.optimize.generations() == 2 and s.design.method == "optimize"
    assert "optimize" in s.to_dict()


def test_a_spec_that_runs_its_whole_budget_keeps_its_hash():
    """The stop keys enter the spec's dict only when set: every tuning that runs its budget keeps its hash."""
    plain = parse_spec(copy.deepcopy(RAW), base_dir=None)
    assert "stop" not in plain.to_dict()["optimize"] and plain.optimize.stop == "budget"
    raw = copy.deepcopy(RAW)
    raw["optimize"].update(stop="converged", stop_generations=1)
    conv = parse_spec(raw, base_dir=None)
    assert conv.to_dict()["optimize"]["stop"] == "converged" and conv.sha256() != plain.sha256()
    assert (conv.optimize.stop_tolerance, conv.optimize.stop_generations, conv.optimize.stop_minimum) == (1e-3, 1, 0)


@pytest.fixture(scope="module")
def stopped(native_heading, tmp_path_factory):
    """A tuning that stops on the convergence rule: a 4-generation cap, the rule over 1 generation with a tolerance
    no change of the statistic exceeds (it holds once the best loses as many runs as one generation before), and
    not before 15 evaluations."""
    tmp = tmp_path_factory.mktemp("optimize-stop")
    spec = tmp / "spec.toml"
    stop = 'budget = 20\nstop = "converged"\nstop_tolerance = 1e9\nstop_generations = 1\nstop_minimum = 15\n'
    text = SPEC.format(ssp=native_heading).replace("budget = 10\n", stop)
    spec.write_text(text, "utf-8")
    out = tmp / "one"
    lines: list[str] = []
    summary = run_campaign(spec, out, workers=1, log=lines.append)
    return spec, out, summary, lines


def test_a_converged_tuning_stops_at_the_first_generation_the_rule_allows(tuned, stopped):
    from auvcosim.campaign.convergence import convergence

    spec, out, summary, lines = stopped
    m = read_manifest(out)
    rows = history(read_results(out), m["spec"], m)
    c = convergence(rows, 1e9, 1)
    assert c.converged and c.lost == c.lost_before  # the rule holds after generation 3 ...
    assert len(rows) == 15 and summary["ran"] == 60 and summary["total"] == 80  # ... and the 4th of the cap never ran
    assert any(line.startswith("converged after generation 3 (15 evaluations of at most 20)") for line in lines), lines
    # not before stop_minimum: the rule held after generation 2 as well, and the tuning went on
    assert convergence(rows[:10], 1e9, 1).converged
    # the stop changes no candidate: the first 10 are those of the same tuning that runs its whole budget of 10
    _, out_budget, _ = tuned
    a = read_results(out_budget)[KEEP]
    b = read_results(out)[KEEP]
    b = b[b["variant"].isin(a["variant"].unique())].reset_index(drop=True)
    assert a.reset_index(drop=True).equals(b)


def test_a_resumed_converged_tuning_replays_and_stops_at_the_same_generation(stopped, tmp_path):
    spec, out, _, _ = stopped
    _partial_copy(out, tmp_path / "part", 10)
    lines: list[str] = []
    summary = run_campaign(spec, tmp_path / "part", workers=1, log=lines.append)
    assert summary["already"] == 40 and summary["ran"] == 20
    assert read_results(out)[KEEP].equals(read_results(tmp_path / "part")[KEEP])
    assert any(line.startswith("converged after generation 3") for line in lines), lines
