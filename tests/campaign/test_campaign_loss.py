"""Loss separated from performance: the wrapped heading error, the rule for a lost run, the
statistics over held runs and the rudder-authority boundary."""

import math

import numpy as np
import pytest

from auvcosim.campaign.stats import wrap_angle
from auvcosim.master.observers import Metrics, RunInfo, RunOutcome

PI = math.pi


def trapezoid(y, t):
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def drive(metrics, t, values):
    """Feed rows to a Metrics observer in two chunks, as the master does; returns its values."""
    h = float(t[1] - t[0])
    metrics.start(RunInfo(float(t[0]), float(t[-1]), h, len(t) - 1, "gauss-seidel", None, units={"a.e": "rad"}))
    k = np.arange(len(t))
    cut = len(t) // 3
    for sl in (slice(0, cut), slice(cut, None)):
        metrics.rows(k[sl], t[sl], {n: v[sl] for n, v in values.items()})
    metrics.finish(RunOutcome("complete", time=float(t[-1]), steps=len(t) - 1))
    return metrics.values


def test_wrapped_error_scores_a_turn_the_long_way_round_as_the_short_one():
    # e(t) = 2*pi*t/10 + 0.1: the heading ran once round; wrapped, |e| is a sawtooth of mean pi/2
    t = np.linspace(0.0, 10.0, 10001)
    e = 2 * PI * t / 10 + 0.1
    raw = drive(Metrics("a.e", settle_time=5.0), t, {"a.e": e})
    wrapped = drive(Metrics("a.e", settle_time=5.0, wrap_error=True), t, {"a.e": e})
    assert raw["IAE"] == pytest.approx(trapezoid(np.abs(e), t), rel=1e-12)
    we = np.abs(wrap_angle(e))
    assert np.all(we <= PI) and wrapped["IAE"] == pytest.approx(trapezoid(we, t), rel=1e-12)
    assert wrapped["IAE"] == pytest.approx(10 * PI / 2, rel=2e-3)  # the trapezoid cuts the corner at the jump
    assert raw["max_abs_e_after"] == pytest.approx(2 * PI + 0.1) and wrapped["max_abs_e_after"] <= PI
    # within (-pi, pi] the error is left exactly as it is
    small = 0.3 * np.sin(t)
    assert drive(Metrics("a.e", wrap_error=True), t, {"a.e": small}) == drive(Metrics("a.e"), t, {"a.e": small})


LOSS = """
name = "loss"
[system]
path = "{ssp}"
[run]
stop_time = 200.0
step = 0.001
[design]
method = "lhs"
samples = 60
seed = 3
[parameters."plant.c2"]
distribution = "uniform"
relative = true
low = 0.7
high = 1.3
[parameters."plant.c3"]
distribution = "uniform"
relative = true
low = 0.02
high = 1.5
[parameters."plant.disturbance_scale"]
distribution = "uniform"
relative = true
low = 0.0
high = 2.0
[metrics]
error = ["plant.psi", "controller.psi_d"]
wrap_error = true
settle_time = 100.0
error_bound = 0.5
actuator = "actuator.delta_r"
actuator_limit = 0.2
[variants.a]
parameter_set = "C-pid"
[variants.b]
parameter_set = "C-asmc-robust-bl"
"""

C5, C6, DELTA_MAX = -1.274, -0.102 * 180 / PI, 12 * PI / 180  # Section 5 (reading C), eq. (35)


def section5_max_d():
    """max |d(t)| of the Section 5 d(t) on the 1 ms grid of 0 .. 200 s, evaluated with numpy."""
    t = np.arange(200001) * 1e-3
    d = 0.55 * np.sin(0.01 * t) + 0.33 * np.sin(0.1 * t) + 0.25 * np.cos(0.02 * t)
    return float(np.max(np.abs(d + 0.3 * np.sin(0.1 * t) * np.cos(0.2 * t))))


def test_lost_runs_apart_from_performance_and_the_authority_boundary(write_spec, tmp_path):
    from test_campaign_report import make_folder, read_csv

    from auvcosim.campaign import write_report
    from auvcosim.campaign.report import wilson

    need_of = section5_max_d()
    assert 0.5 < need_of < 0.7  # the value the docs quote (0.646 rad/s^2), to the bound of this check

    def below(p):
        return (p["plant.c3"] - p["plant.c2"] * C6 / C5) * DELTA_MAX < p["plant.disturbance_scale"] * need_of

    def metrics(v, p):
        # a loses exactly the plants below the boundary; b those and every plant with c2 > 1.2 x nominal
        lost = below(p) or (v == "b" and p["plant.c2"] > 1.2 * 10.735)
        iae = p["plant.c3"] + (0.5 if v == "b" else 0.0)  # b is worse by 0.5 rad*s on every plant
        return {"IAE": iae, "max_abs_e_after": 1.0 if lost else 0.1, "tv_per_s": 1.0}

    folder = tmp_path / "c"
    make_folder(write_spec(LOSS), folder, metrics)
    written = write_report(folder, log=lambda s: None)
    rep = folder / "report"
    auth = read_csv(rep / "authority.csv")
    rows_a = [r for r in auth if r["variant"] == "a"]
    assert len(rows_a) == 60
    n_below = sum(r["predicted_lost"] == "True" for r in rows_a)
    assert 5 <= n_below <= 55  # the box straddles the boundary
    for r in rows_a:  # the boundary recomputed here from the Section 5 constants
        a = (float(r["plant.c3"]) - float(r["plant.c2"]) * C6 / C5) * DELTA_MAX
        assert float(r["authority"]) == pytest.approx(a, rel=1e-6, abs=1e-9)
        assert (r["predicted_lost"] == "True") == (r["lost"] == "True")  # the metric above was built so
    lost_b = sum(r["lost"] == "True" for r in auth if r["variant"] == "b")
    fail = {r["variant"]: r for r in read_csv(rep / "failures.csv")}
    assert int(fail["a"]["lost"]) == n_below and int(fail["b"]["lost"]) == lost_b > n_below
    assert float(fail["a"]["p_lost"]) == pytest.approx(n_below / 60)
    lo, hi = wilson(n_below, 60)
    assert float(fail["a"]["p_lost_low"]) == pytest.approx(lo, rel=1e-6)
    assert float(fail["a"]["p_lost_high"]) == pytest.approx(hi, rel=1e-6)
    perf = {(r["metric"], r["over"], r["variant"]): r for r in read_csv(rep / "performance.csv")}
    assert perf[("IAE", "own held", "a")]["n_ok"] == str(60 - n_below)
    assert perf[("IAE", "own held", "b")]["n_ok"] == str(60 - lost_b)
    assert perf[("IAE", "common held", "a")]["n_ok"] == perf[("IAE", "common held", "b")]["n_ok"] == str(60 - lost_b)
    # on the common held samples b's IAE is a's + 0.5 rad*s: every percentile moves by that much
    for q in ("p5", "p50", "p95"):
        diff = float(perf[("IAE", "common held", "b")][q]) - float(perf[("IAE", "common held", "a")][q])
        assert diff == pytest.approx(0.5 * 180 / PI, rel=1e-6)
    pairs = {(r["metric"], r["A"], r["B"]): r for r in read_csv(rep / "pairwise.csv")}
    ab = pairs[("IAE", "a", "b")]
    assert ab["n_common"] == str(60 - lost_b) and float(ab["frac_A_better"]) == 1.0
    assert float(ab["wilson_low"]) == pytest.approx(wilson(60 - lost_b, 60 - lost_b)[0], rel=1e-6)
    assert ab["A_holds_B_not"] == str(lost_b - n_below) and ab["B_holds_A_not"] == "0"
    assert float(ab["median_A_minus_B"]) == pytest.approx(-0.5 * 180 / PI, rel=1e-6)
    md = (rep / "report.md").read_text()
    assert "P(lost)" in md and "common held" in md and "max|d| = 0.64" in md
    assert any(p.name == "authority-c2-c3.png" for p in written)
    assert (rep / "figures" / "authority-c2-c3.png").read_bytes()[:4] == b"\x89PNG"


def test_the_p95_interval_is_bounded_from_72_runs_and_the_disturbance_maximum_is_computed():
    from auvcosim.campaign.authority import max_disturbance
    from auvcosim.campaign.stats import quantile_interval

    assert quantile_interval(np.arange(71.0), 0.95).high == math.inf  # 0.95^71 > 0.025
    assert quantile_interval(np.arange(72.0), 0.95).high == 71.0  # 0.95^72 < 0.025: the maximum bounds it
    assert quantile_interval(np.arange(96.0), 0.95).high == 95.0
    assert max_disturbance(0.0, 200.0, 1e-3) == pytest.approx(section5_max_d(), rel=1e-12)
    assert round(section5_max_d(), 4) == 0.6459  # the value docs/robustness.md quotes


def test_wrap_error_in_the_spec(write_spec):
    from auvcosim.campaign import load_spec
    from auvcosim.campaign.spec import SpecError

    spec = load_spec(write_spec(LOSS))
    assert spec.metrics.wrap_error is True and spec.metrics.observer_kwargs()["wrap_error"] is True
    off = load_spec(write_spec(LOSS.replace("wrap_error = true\n", "")))
    assert off.metrics.wrap_error is False and "wrap_error" not in off.metrics.to_dict()  # hashes of older specs kept
    with pytest.raises(SpecError, match="metrics.wrap_error: must be true or false"):
        load_spec(write_spec(LOSS.replace("wrap_error = true", 'wrap_error = "yes"')))


def test_given_data_sensitivity_ranks_the_parameter_the_metric_depends_on(write_spec, tmp_path):
    from test_campaign_report import make_folder, read_csv

    from auvcosim.campaign import write_report

    spec = LOSS.replace("samples = 60", "samples = 120").replace("error_bound = 0.5\n", "")
    folder = tmp_path / "c"

    # IAE = c3 / nominal + 0.05 c2 / nominal: c3 explains ~99 % of the variance (c3 range 1.48 x, c2 0.6 x 0.05)
    def metrics(v, p):
        return {"IAE": p["plant.c3"] / 104.32 + 0.05 * p["plant.c2"] / 10.735, "tv_per_s": 1.0}

    make_folder(write_spec(spec), folder, metrics)
    write_report(folder, log=lambda s: None)
    rows = read_csv(folder / "report" / "sensitivity.csv")
    got = {(r["variant"], r["index"], r["parameter"]): float(r["value"]) for r in rows if r["metric"] == "IAE"}
    for v in ("a", "b"):
        assert got[(v, "S1 (RBD-FAST)", "plant.c3")] > 0.9
        assert abs(got[(v, "S1 (RBD-FAST)", "plant.disturbance_scale")]) < 0.15
        assert got[(v, "delta", "plant.c3")] > 3 * max(got[(v, "delta", "plant.c2")],
                                                       got[(v, "delta", "plant.disturbance_scale")])  # fmt: skip
    assert all(float(r["conf"]) > 0 for r in rows)  # every index with its bootstrap interval
    md = (folder / "report" / "report.md").read_text()
    assert "## Given-data sensitivity" in md and "sensitivity-IAE.png" in md


def test_sobol_convergence_recomputes_on_the_first_base_samples(write_spec, tmp_path):
    import campaign_runners as runners
    from test_campaign_report import SALTELLI, make_folder, read_csv

    from auvcosim.campaign import write_report

    folder = tmp_path / "c"
    make_folder(write_spec(SALTELLI), folder, lambda v, p: {"IAE": runners.expected(p)["IAE"], "tv_per_s": 1.0})
    write_report(folder, log=lambda s: None)
    conv = read_csv(folder / "report" / "sobol-convergence.csv")
    full = {
        (r["variant"], r["parameter"]): r for r in read_csv(folder / "report" / "sobol.csv") if r["metric"] == "IAE"
    }
    assert sorted({int(r["N"]) for r in conv}) == [8, 16, 32, 64, 128, 256, 512]
    for r in conv:
        if r["metric"] == "IAE" and r["N"] == "512":  # the whole design: the indices of sobol.csv
            assert r["ST"] == full[(r["variant"], r["parameter"])]["ST"]
    width = {
        int(r["N"]): float(r["ST_conf"])
        for r in conv
        if (r["variant"], r["metric"], r["parameter"]) == ("a", "IAE", "plant.c1")
    }
    assert width[512] < width[8] / 3  # about 1/sqrt(N): 8 x fewer base samples, ~2.8 x wider at least
    assert (folder / "report" / "figures" / "sobol-convergence-IAE.png").read_bytes()[:4] == b"\x89PNG"


def test_steady_windows_and_per_fin_saturation_and_rate():
    # e = 1 rad in the 1 s after each step at 0, 5 s, else 0.1 rad: only the steady part counts
    t = np.round(np.arange(10001) * 1e-3, 12)
    e = np.where(((t % 5.0) < 1.0) & (t < 9.5), 1.0, 0.1)
    fin1 = np.clip(2.0 * t, 0.0, 3.0)  # ramps at 2 units/s to the stop 3 at t = 1.5 s
    fin2 = 0.5 * np.sin(t)  # never at the stop, never faster than 0.5 units/s
    m = Metrics("a.e", steady_windows=[(2.0, 4.5), (7.0, math.inf)], fins=("a.f1", "a.f2"), fin_limit=3.0,
                fin_rate_limit=1.0)  # fmt: skip
    v = drive(m, t, {"a.e": e, "a.f1": fin1, "a.f2": fin2})
    assert v["max_abs_e_steady"] == pytest.approx(0.1) and v["max_abs_e_after"] == pytest.approx(1.0)
    # each point holds over its step: fin1 at the stop on [1.5, 10) s, 8.5 s of 10
    assert v["sat_fraction.a.f1"] == pytest.approx(8.5 / 10, abs=2e-4) and v["sat_fraction.a.f2"] == 0.0
    assert v["max_rate.a.f1"] == pytest.approx(2.0, rel=1e-9) and v["max_rate.a.f2"] == pytest.approx(0.5, rel=1e-6)
    assert v["rate_over_fraction.a.f1"] == pytest.approx(1.5 / 10, abs=2e-4) and v["rate_over_fraction.a.f2"] == 0.0
    assert m.units["max_rate.a.f1"] == "1/s"
    with pytest.raises(ValueError, match="fins need fin_limit"):
        Metrics("a.e", fins=("a.f1",))


def test_steady_windows_from_command_steps_rule_the_loss(write_spec, tmp_path):
    from test_campaign_report import make_folder, read_csv

    from auvcosim.campaign import load_spec, write_report
    from auvcosim.campaign.spec import SpecError

    steps = LOSS.replace("settle_time = 100.0\n", "command_steps = [0.0, 50.0, 100.0, 150.0]\nsettling_time = 25.0\n")
    spec = load_spec(write_spec(steps))
    assert spec.metrics.windows() == ((25.0, 50.0), (75.0, 100.0), (125.0, 150.0), (175.0, math.inf))
    assert "max_abs_e_steady" in spec.metrics.columns()
    with pytest.raises(SpecError, match="metrics.settling_time: is required"):
        load_spec(write_spec(steps.replace("settling_time = 25.0\n", "")))
    with pytest.raises(SpecError, match=r"metrics.steady_windows\[0\]: must be \[t0, t1\] with t0 < t1"):
        load_spec(write_spec(LOSS.replace("settle_time = 100.0\n", "steady_windows = [[5.0, 1.0]]\n")))
    with pytest.raises(SpecError, match="metrics.fin_limit: is required with metrics.fins"):
        load_spec(write_spec(LOSS.replace("wrap_error = true\n", 'fins = ["actuator.delta_r"]\n')))
    folder = tmp_path / "c"

    # max|e| after settling is large everywhere (a command step), in the steady windows only for c3 < nominal
    def metrics(v, p):
        steady = 1.0 if p["plant.c3"] < 104.32 else 0.1
        return {"IAE": 1.0, "max_abs_e_after": 1.0, "max_abs_e_steady": steady, "tv_per_s": 1.0}

    make_folder(write_spec(steps), folder, metrics)
    write_report(folder, log=lambda s: None)
    rows = {r["variant"]: r for r in read_csv(folder / "report" / "failures.csv")}
    samples = read_csv(folder / "report" / "authority.csv")
    expected = sum(float(r["plant.c3"]) < 104.32 for r in samples if r["variant"] == "a")
    assert 0 < expected < 60 and rows["a"]["lost"] == str(expected)
    md = (folder / "report" / "report.md").read_text()
    assert "max |e| in the steady windows (from 25 s after each command step at 0, 50, 100, 150 s" in md


def test_heatmap_colours_go_logarithmic_over_a_decade():
    import matplotlib.colors

    from auvcosim.campaign.report import color_norm

    assert isinstance(color_norm([0.5, 1.0, 60.0]), matplotlib.colors.LogNorm)  # one cell 120 x the smallest
    assert float(color_norm([0.5, 1.0, 60.0])(1.0)) == pytest.approx(math.log(2) / math.log(120))
    assert not isinstance(color_norm([1.0, 5.0, 9.0]), matplotlib.colors.LogNorm)
    assert not isinstance(color_norm([-1.0, 50.0]), matplotlib.colors.LogNorm)  # not positive: linear
