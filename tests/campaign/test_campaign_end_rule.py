"""Metrics that end at an event (``until``; a spec's metrics.end_signal/end_at): the climb stopped at
the surface. Every metric covers the rows up to and including the first point where the signal
reaches its level, whichever chunk it falls in; the master and the run are not changed."""

import copy
import sys

import numpy as np
import pytest

from auvcosim.campaign import SpecError
from auvcosim.campaign.spec import parse_spec
from auvcosim.master.observers import Metrics, RunInfo, RunOutcome

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib


def drive(metrics, t, values, cut):
    h = float(t[1] - t[0])
    metrics.start(RunInfo(float(t[0]), float(t[-1]), h, len(t) - 1, "gauss-seidel", None, units={"a.e": "rad"}))
    k = np.arange(len(t))
    for sl in (slice(0, cut), slice(cut, None)):
        metrics.rows(k[sl], t[sl], {n: v[sl] for n, v in values.items()})
    metrics.finish(RunOutcome("complete", time=float(t[-1]), steps=len(t) - 1))
    return metrics.values


def trapezoid(y, t):
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


@pytest.mark.parametrize("cut", [1, 300, 1200, 1201, 1202, 1900])
def test_every_metric_ends_at_the_first_point_at_the_level(cut):
    t = np.arange(2001) * 1e-3  # 0 .. 2 s
    y = -1.2 + t  # the height crosses 0 at t = 1.2 s (row 1200), and stays above
    e = np.sin(7 * t)
    x = 0.3 * np.cos(5 * t)
    m = Metrics("a.e", settle_time=0.5, actuator="a.x", actuator_limit=1.0, until=("a.y", 0.0))
    v = drive(m, t, {"a.e": e, "a.y": y, "a.x": x}, cut)
    end = int(np.flatnonzero(y >= 0.0)[0])
    assert t[end] == pytest.approx(1.2, abs=1e-12)
    assert v["completed_time"] == t[end]
    assert v["IAE"] == pytest.approx(trapezoid(np.abs(e[: end + 1]), t[: end + 1]), rel=1e-12)
    assert v["max_abs_e_after"] == np.max(np.abs(e[500 : end + 1]))
    assert v["tv_per_s"] == pytest.approx(np.sum(np.abs(np.diff(x[: end + 1]))) / t[end], rel=1e-12)
    whole = drive(Metrics("a.e", settle_time=0.5), t, {"a.e": e}, cut)
    assert whole["IAE"] > v["IAE"] and whole["completed_time"] == 2.0


def test_a_level_never_reached_changes_nothing():
    t = np.arange(1001) * 1e-3
    e = np.sin(4 * t)
    a = drive(Metrics("a.e", until=("a.y", 5.0)), t, {"a.e": e, "a.y": t}, 400)
    b = drive(Metrics("a.e"), t, {"a.e": e}, 400)
    assert a == b


SPEC = """
[system]
path = "climb.ssp"
[design]
method = "lhs"
samples = 4
seed = 1
[parameters."plant.m"]
distribution = "uniform"
relative = true
low = 0.9
high = 1.1
[metrics]
error = ["plant.theta", "guidance.theta_setpoint"]
end_signal = "plant.y"
end_at = 0.0
"""


def test_spec_fields_end_signal_and_end_at():
    raw = tomllib.loads(SPEC)
    spec = parse_spec(copy.deepcopy(raw), base_dir=None)
    assert spec.metrics.observer_kwargs()["until"] == ("plant.y", 0.0)
    assert spec.metrics.to_dict()["end_signal"] == "plant.y"
    assert ("metrics.end_signal", "plant.y") in spec.metrics.signals()
    del raw["metrics"]["end_at"]
    with pytest.raises(SpecError) as info:
        parse_spec(raw, base_dir=None)
    assert any(p.startswith("metrics.end_at:") and "go together" in p for p in info.value.problems)
    raw["metrics"]["end_at"] = "surface"
    with pytest.raises(SpecError) as info:
        parse_spec(raw, base_dir=None)
    assert any(p.startswith("metrics.end_at:") and "must be a number" in p for p in info.value.problems)


class _FakeSim:
    """Feeds the run's observers fixed rows in two chunks, as the master does, and completes."""

    def __init__(self, t, values):
        self.t, self.values = t, values

    def run(self, *, observers, **_kwargs):
        t = self.t
        k = np.arange(len(t))
        units = {"a.e": "rad", "a.y": "m"}
        for ob in observers:
            ob.start(RunInfo(float(t[0]), float(t[-1]), float(t[1] - t[0]), len(t) - 1, "gauss-seidel", None, units))
            for sl in (slice(0, 700), slice(700, None)):
                ob.rows(k[sl], t[sl], {n: v[sl] for n, v in self.values.items()})
            ob.finish(RunOutcome("complete", time=float(t[-1]), steps=len(t) - 1))


def _task(settle_time, windows=()):
    cols = ["IAE", "ISE", "ITAE", "max_abs_e_after"] + (["max_abs_e_steady"] if windows else [])
    kwargs = {"error": "a.e", "settle_time": settle_time, "steady_windows": windows, "until": ("a.y", 0.0)}
    return {
        "parameter_set": None,
        "parameters": {},
        "metrics": kwargs,
        "columns": cols + ["completed_time", "failure_time"],
    }


@pytest.mark.parametrize("windows", [(), ((1.5, 2.0),)])
def test_a_run_that_reaches_the_event_before_the_window_is_ok_and_not_held(windows):
    import pandas as pd

    from auvcosim.campaign.optimize import held
    from auvcosim.campaign.report import ended_mask, failure_rows, held_mask
    from auvcosim.campaign.worker import ENDED_BEFORE_WINDOW, run_task

    t = np.arange(2001) * 1e-3
    sim = _FakeSim(t, {"a.e": 0.01 * np.sin(7 * t), "a.y": -1.2 + t})  # the surface at 1.2 s, the window at 1.5 s
    out = run_task(sim, _task(1.5, windows))
    assert out["status"] == "ok" and out["message"].startswith(ENDED_BEFORE_WINDOW), out
    assert "t = 1.2 s" in out["message"] and "1.5 s" in out["message"]
    assert np.isnan(out["metrics"]["max_abs_e_after"]) and out["metrics"]["completed_time"] == t[1200]
    assert np.isfinite(out["metrics"]["IAE"])
    # the same run with the surface after the window: ok with every metric finite, and held
    late = run_task(_FakeSim(t, {"a.e": 0.01 * np.sin(7 * t), "a.y": -1.8 + t}), _task(1.5, windows))
    assert late["status"] == "ok" and late["message"] == "" and np.isfinite(late["metrics"]["max_abs_e_after"])
    rows = pd.DataFrame(
        [dict(r["metrics"], status=r["status"], variant="v", sample=i) for i, r in enumerate([out, late])]
        + [
            {"status": "ok", "variant": "v", "sample": 2, "max_abs_e_after": 0.5}
            | ({"max_abs_e_steady": 0.5} if windows else {})
        ]
    )  # the third run is lost (max |e| 0.5 rad above the 0.1 rad bound)
    loss = "max_abs_e_steady" if windows else "max_abs_e_after"
    assert ended_mask(rows).tolist() == [True, False, False]
    assert held_mask(rows, 0.1).tolist() == [False, True, False]
    assert held_mask(rows, None).tolist() == [False, True, True]
    assert held(rows, 0.1, loss).tolist() == [False, True, False]
    assert held(rows, None, loss).tolist() == [False, True, True]
    (f,) = failure_rows(rows, ["v"], 0.1, event=True)
    assert (f["ok"], f["diverged"], f["failed"], f["lost"], f["ended"]) == (3, 0, 0, 1, 1)
    assert f["p_ended"] == pytest.approx(1 / 3) and f["p_ended_low"] < 1 / 3 < f["p_ended_high"]
    assert f["p_not_held"] == pytest.approx(2 / 3)
    assert "ended" not in failure_rows(rows, ["v"], 0.1)[0]  # without an event: the columns of before


def test_a_non_finite_error_still_diverges_with_an_event():
    from auvcosim.campaign.worker import run_task

    t = np.arange(2001) * 1e-3
    e = 0.01 * np.sin(7 * t)
    e[400:] = np.nan  # the error becomes NaN at 0.4 s, before the surface at 1.2 s
    out = run_task(_FakeSim(t, {"a.e": e, "a.y": -1.2 + t}), _task(1.5))
    assert out["status"] == "diverged" and "IAE" in out["message"], out
    e2 = 0.01 * np.sin(7 * t)
    e2[1600:] = np.inf  # inside the window, the surface after it
    out2 = run_task(_FakeSim(t, {"a.e": e2, "a.y": -1.8 + t}), _task(1.5))
    assert out2["status"] == "diverged" and "max_abs_e_after" in out2["message"], out2
