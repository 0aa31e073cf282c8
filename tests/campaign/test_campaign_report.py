"""Campaign reports from campaign folders whose metrics are known functions of the samples."""

import csv
import math

import campaign_runners as runners
import numpy as np
import pytest

from auvcosim.campaign import ResultStore, load_spec, sample_table, write_report
from auvcosim.campaign.design import applied_parameters
from auvcosim.campaign.engine import prepare, samples_arrow
from auvcosim.campaign.report import display, wilson

PI = math.pi
DEG = 180.0 / math.pi  # the store is SI (rad); reports show degrees


def make_folder(spec_path, folder, metrics_of, status_of=lambda s, v: "ok"):
    """A campaign folder filled in-process: metrics_of(variant, applied parameters) -> dict."""
    spec = load_spec(spec_path)
    prep = prepare(spec)
    table = sample_table(spec)
    settings = prep["manifest"]["settings"]
    with ResultStore(folder, prep["manifest"], samples=samples_arrow(spec, table)) as store:
        for s in range(len(table)):
            for v in spec.variants:
                applied = applied_parameters(spec, table.row(s), settings[v.name]["nominals"])
                status = status_of(s, v.name)
                row = {"sample": s, "variant": v.name, **applied, **metrics_of(v.name, applied)}
                row.update(status=status, message="" if status == "ok" else "test failure", worker="here",
                           wall_s=0.0, attempts=1)  # fmt: skip
                store.append(row)
    return spec


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


HEAD = """
name = "r"
[system]
path = "{ssp}"
[run]
stop_time = 1.0
[metrics]
error = ["plant.psi", "controller.psi_d"]
actuator = "actuator.delta_r"
actuator_limit = 0.2
[variants.a]
parameter_set = "C-pid"
[variants.b]
parameter_set = "C-asmc-robust-bl"
"""

SALTELLI = (
    HEAD
    + """
[design]
method = "saltelli"
samples = 2560         # N = 512, D = 3
seed = 2
"""
    + "".join(
        f'[parameters."plant.{c}"]\ndistribution = "uniform"\nlow = {-PI!r}\nhigh = {PI!r}\n'
        for c in ("c1", "c2", "c4")
    )
)

# Ishigami with a = 7, b = 0.1: closed-form first-order and total indices (Sobol' 1990 decomposition)
_V = 0.5 + 7**2 / 8 + 0.1 * PI**4 / 5 + 0.1**2 * PI**8 / 18
_V1 = 0.5 * (1 + 0.1 * PI**4 / 5) ** 2
_V13 = 0.1**2 * PI**8 * (1 / 18 - 1 / 50)
S1 = {"plant.c1": _V1 / _V, "plant.c2": (7**2 / 8) / _V, "plant.c4": 0.0}
ST = {"plant.c1": (_V1 + _V13) / _V, "plant.c2": (7**2 / 8) / _V, "plant.c4": _V13 / _V}


def test_sobol_indices_of_the_ishigami_function(write_spec, tmp_path):
    spec_path = write_spec(SALTELLI)
    folder = tmp_path / "c"
    failed_b = {3, 100, 2000}
    make_folder(
        spec_path,
        folder,
        lambda v, p: {"IAE": runners.expected(p)["IAE"], "tv_per_s": 1.0},
        status_of=lambda s, v: "failed" if v == "b" and s in failed_b else "ok",
    )
    written = write_report(folder, log=lambda s: None)
    rows = read_csv(folder / "report" / "sobol.csv")
    got = {r["parameter"]: r for r in rows if r["variant"] == "a" and r["metric"] == "IAE"}
    for p in S1:
        assert abs(float(got[p]["S1"]) - S1[p]) < 0.03, (p, got[p])
        assert abs(float(got[p]["ST"]) - ST[p]) < 0.03, (p, got[p])
        assert 0 < float(got[p]["ST_conf"]) < 0.2  # bootstrap half-width at N = 512
    md = (folder / "report" / "report.md").read_text()
    assert "Sobol indices of IAE for `b` not computed: 3 of 2560 runs are not ok" in md
    assert not any(r["variant"] == "b" for r in rows)
    assert "tv_per_s" not in {r["metric"] for r in rows}  # constant: nothing to attribute
    fail = {r["variant"]: r for r in read_csv(folder / "report" / "failures.csv")}
    assert fail["b"]["failed"] == "3" and float(fail["b"]["p_fail"]) == pytest.approx(3 / 2560)
    lo, hi = wilson(3, 2560)
    assert float(fail["b"]["wilson_low"]) == pytest.approx(lo, rel=1e-5)
    assert float(fail["b"]["wilson_high"]) == pytest.approx(hi, rel=1e-5)
    pngs = [p for p in written if p.suffix == ".png"]
    assert {p.name for p in pngs} >= {"distributions.png", "sobol-IAE.png", "vs-parameters-IAE.png"}
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)


def test_sobol_of_a_heavy_tailed_metric_also_on_its_logarithm(write_spec, tmp_path):
    # IAE = 10^(2 c1 / pi) (1 + 0.1 c2) spans 4 decades over c1 in [-pi, pi]; its log10 is additive:
    # Var(2 c1 / pi) = 4/3, Var(log10(1 + 0.1 c2)) ~ 0.0062, so S1 = ST ~ 0.995 (c1), 0.005 (c2), 0 (c4)
    folder = tmp_path / "c"
    make_folder(
        write_spec(SALTELLI),
        folder,
        lambda v, p: {"IAE": 10 ** (2 * p["plant.c1"] / PI) * (1 + 0.1 * p["plant.c2"]), "tv_per_s": 1.0},
    )
    written = write_report(folder, log=lambda s: None)
    rows = read_csv(folder / "report" / "sobol.csv")
    log = {r["parameter"]: r for r in rows if r["variant"] == "a" and r["metric"] == "log10(IAE)"}
    v1, v2 = 4 / 3, (0.1 / math.log(10)) ** 2 * PI**2 / 3  # variance of log10(1 + 0.1 x) to first order
    assert float(log["plant.c1"]["S1"]) == pytest.approx(v1 / (v1 + v2), abs=0.02)
    assert float(log["plant.c1"]["ST"]) == pytest.approx(v1 / (v1 + v2), abs=0.02)
    assert abs(float(log["plant.c4"]["ST"])) < 0.01
    assert any(r["metric"] == "IAE" for r in rows)  # the raw metric's indices stay
    md = (folder / "report" / "report.md").read_text()
    assert "IAE of `a` spans 4.3 decades" in md  # 4 from c1, 0.28 from (1 + 0.1 c2) and "### log10 of IAE" in md
    assert "too wide to rank" not in md  # N = 512: narrow intervals
    assert "sobol-log10-IAE.png" in {p.name for p in written}


def test_sobol_notes_intervals_too_wide_to_rank(write_spec, tmp_path):
    spec = SALTELLI.replace("samples = 2560         # N = 512, D = 3", "samples = 20")  # N = 4
    folder = tmp_path / "c"
    make_folder(write_spec(spec), folder, lambda v, p: {"IAE": runners.expected(p)["IAE"], "tv_per_s": 1.0})
    write_report(folder, log=lambda s: None)
    md = (folder / "report" / "report.md").read_text()
    assert "Sobol indices of IAE for `a`: bootstrap half-widths up to" in md and "at N = 4 base samples" in md


MORRIS = (
    HEAD
    + """
[design]
method = "morris"
trajectories = 10
levels = 4
seed = 4
[parameters."plant.c1"]
distribution = "uniform"
low = -1.0
high = 3.0
[parameters."plant.c2"]
distribution = "uniform"
low = 0.0
high = 1.0
"""
)


def test_morris_mu_star_of_a_linear_metric(write_spec, tmp_path):
    folder = tmp_path / "c"
    make_folder(write_spec(MORRIS), folder, lambda v, p: {"IAE": 3.0 * p["plant.c1"] + (v == "b") * p["plant.c2"]})
    write_report(folder, log=lambda s: None)
    rows = {(r["variant"], r["parameter"]): r for r in read_csv(folder / "report" / "morris.csv")}
    # IAE is in rad*s: 3 per unit of c1 over a range of 4 is 12 rad*s per range, shown in deg*s
    assert float(rows[("a", "plant.c1")]["mu_star"]) == pytest.approx(12.0 * DEG, rel=1e-5)
    assert float(rows[("a", "plant.c1")]["sigma"]) == pytest.approx(0.0, abs=1e-6)
    assert float(rows[("a", "plant.c2")]["mu_star"]) == pytest.approx(0.0, abs=1e-9)
    assert float(rows[("b", "plant.c2")]["mu_star"]) == pytest.approx(1.0 * DEG, rel=1e-5)
    assert rows[("a", "plant.c1")]["unit"] == "deg*s"
    assert (folder / "report" / "figures" / "morris-IAE.png").exists()


GRID = (
    HEAD
    + """
[design]
method = "grid"
[parameters."controller.phi"]
distribution = "loguniform"
low = 0.1
high = 1.0
points = 3
[parameters."controller.k"]
distribution = "levels"
values = [0.0, 0.02, 0.5]
"""
)


def grid_metrics(v, p):
    iae = p["controller.phi"] * 10 + p["controller.k"] + (1.0 if v == "b" else 0.0)
    return {"IAE": iae, "tv_per_s": 1.0 / p["controller.phi"], "sat_fraction": 0.1}


def test_grid_report_percentiles_pairwise_and_heatmaps(write_spec, tmp_path):
    folder = tmp_path / "c"
    make_folder(
        write_spec(GRID), folder, grid_metrics, status_of=lambda s, v: "diverged" if (s, v) == (4, "a") else "ok"
    )
    write_report(folder, log=lambda s: None)
    rep = folder / "report"
    summary = {(r["variant"], r["metric"]): r for r in read_csv(rep / "summary.csv")}
    phis = np.exp(np.linspace(math.log(0.1), 0.0, 3))
    iae_a = np.array([phi * 10 + k for phi in phis for k in (0.0, 0.02, 0.5)])
    iae_a = np.delete(iae_a, 4) * DEG  # sample 4 of a diverged: not in the percentiles
    assert summary[("a", "IAE")]["n_ok"] == "8" and summary[("a", "IAE")]["unit"] == "deg*s"
    assert float(summary[("a", "IAE")]["p50"]) == pytest.approx(np.percentile(iae_a, 50), rel=1e-5)
    assert float(summary[("a", "IAE")]["p95"]) == pytest.approx(np.percentile(iae_a, 95), rel=1e-5)
    assert float(summary[("a", "IAE")]["max"]) == pytest.approx(iae_a.max(), rel=1e-5)
    assert summary[("a", "tv_per_s")]["unit"] == "deg/s"
    pairs = {(r["metric"], r["A"], r["B"]): r for r in read_csv(rep / "pairwise.csv")}
    ab = pairs[("IAE", "a", "b")]
    assert ab["n_common"] == "8" and float(ab["frac_A_better"]) == 1.0
    assert float(ab["median_A_minus_B"]) == pytest.approx(-DEG, rel=1e-5)
    assert ab["B_ok_A_not"] == "1" and ab["A_ok_B_not"] == "0"
    assert float(pairs[("tv_per_s", "a", "b")]["frac_ties"]) == 1.0
    fail = {r["variant"]: r for r in read_csv(rep / "failures.csv")}
    assert fail["a"]["diverged"] == "1" and float(fail["a"]["p_fail"]) == pytest.approx(1 / 9)
    md = (rep / "report.md").read_text()
    assert "sample 4, `a`: diverged: test failure" in md
    assert "`controller.phi`: loguniform [5.73, 57.3] deg/s, 3 grid points" in md
    for name in ("heatmap-IAE.png", "heatmap-tv_per_s.png", "distributions.png"):
        assert (rep / "figures" / name).read_bytes()[:4] == b"\x89PNG"


def test_error_bound_counts_completed_runs_that_lost_track(write_spec, tmp_path):
    # 9 grid samples per variant; max|e| = phi (rad): above the bound 0.5 rad for phi = 1 only
    # (3 samples); sample 4 of a diverged (phi = 0.316: not lost, but a failure)
    spec = GRID.replace("[variants.a]", "error_bound = 0.5\n[variants.a]")
    folder = tmp_path / "c"

    def metrics(v, p):
        return {**grid_metrics(v, p), "max_abs_e_after": p["controller.phi"]}

    make_folder(write_spec(spec), folder, metrics, status_of=lambda s, v: "diverged" if (s, v) == (4, "a") else "ok")
    write_report(folder, log=lambda s: None)
    rep = folder / "report"
    fail = {r["variant"]: r for r in read_csv(rep / "failures.csv")}
    assert (fail["a"]["diverged"], fail["a"]["lost"], fail["b"]["lost"]) == ("1", "3", "3")
    assert float(fail["a"]["p_fail_or_lost"]) == pytest.approx(4 / 9)
    assert float(fail["b"]["p_fail_or_lost"]) == pytest.approx(3 / 9)
    lo, hi = wilson(4, 9)
    assert float(fail["a"]["lost_wilson_low"]) == pytest.approx(lo, rel=1e-5)
    assert float(fail["a"]["lost_wilson_high"]) == pytest.approx(hi, rel=1e-5)
    md = (rep / "report.md").read_text()
    assert "`metrics.error_bound` = 28.65 deg" in md and "P(failure or lost)" in md
    # without the bound: no such columns
    plain = tmp_path / "p"
    make_folder(write_spec(GRID), plain, metrics)
    write_report(plain, log=lambda s: None)
    assert "lost" not in read_csv(plain / "report" / "failures.csv")[0]


def test_wilson_interval_and_display_units():
    lo, hi = wilson(0, 320)
    assert lo == 0.0 and hi == pytest.approx(1.959963984540054**2 / (320 + 1.959963984540054**2))
    for n in range(1, 200):  # no rounding residue at the ends (seen: 1.4e-17 for 0 of 25)
        assert wilson(0, n)[0] == 0.0 and wilson(n, n)[1] == 1.0
    assert wilson(25, 25)[0] == pytest.approx(1 - wilson(0, 25)[1])
    lo, hi = wilson(5, 10)
    assert (round(lo, 4), round(hi, 4)) == (0.2366, 0.7634)
    assert display("rad^2*s") == (pytest.approx(DEG**2), "deg^2*s")
    assert display("rad/s") == (pytest.approx(DEG), "deg/s")
    assert display("1") == (1.0, "1")
