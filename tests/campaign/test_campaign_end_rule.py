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
