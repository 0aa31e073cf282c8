"""Observers: chunks, intervals, finish on failure, and the streaming Metrics against known answers."""

import numpy as np
import pytest
from master_support import FAULTY, chain_system, write_system
from numpy.testing import assert_allclose, assert_array_equal

from auvcosim.master import Metrics, Observer, SimulationError, simulate
from auvcosim.master import capture as capture_module

H = 0.1
K = 3.0  # gain
A = 2.0  # ramp slope


class Collect(Observer):
    """Keeps every chunk it gets (a test observer)."""

    def __init__(self, variables, interval=None):
        self.variables = tuple(variables)
        self.interval = interval
        self.chunks = []
        self.started = self.outcome = None

    def start(self, info):
        self.started = info

    def rows(self, k, t, values):
        self.chunks.append((k.copy(), t.copy(), {n: v.copy() for n, v in values.items()}))

    def finish(self, outcome):
        self.outcome = outcome

    def column(self, name):
        return np.concatenate([c[2][name] for c in self.chunks])

    @property
    def k(self):
        return np.concatenate([c[0] for c in self.chunks])

    @property
    def t(self):
        return np.concatenate([c[1] for c in self.chunks])


@pytest.fixture(scope="module")
def chain(fixture_fmus, tmp_path_factory):
    # ramp -> gain -> integrator over 0 .. 10 s in steps of 0.1 s: 101 communication points
    return chain_system(tmp_path_factory.mktemp("chain") / "chain", fixture_fmus, slope=A, k=K, stop=10.0, ssp=True)


def test_chunks_are_bounded_consecutive_and_cover_every_point(chain, monkeypatch):
    monkeypatch.setattr(capture_module, "CHUNK_ROWS", 7)
    every = Collect(["gain.y", "int.x"], interval=1)
    third = Collect(["int.x"], interval=3)
    r = simulate(chain, output_interval=0.2, record=["int.x"], observers=[every, third])
    assert every.started.n_steps == 100 and every.started.base_step == H
    assert every.started.units["gain.y"] == ""
    assert max(len(c[0]) for c in every.chunks) <= 7 and len(every.chunks) >= 100 // 7
    assert_array_equal(every.k, np.arange(101))
    assert_array_equal(every.t, np.arange(101) * H)  # t = t0 + k*h exactly, no accumulated time
    assert_allclose(every.column("gain.y"), K * A * np.arange(101) * H, rtol=0, atol=1e-12)
    assert_array_equal(third.k, np.arange(0, 101, 3))
    assert_array_equal(third.column("int.x"), every.column("int.x")[::3])
    # the in-memory result is another observer: every 2 steps (output interval 0.2 s)
    assert_array_equal(r.time, np.arange(0, 101, 2) * H)
    assert_array_equal(r["int.x"], every.column("int.x")[::2])
    assert every.outcome.status == "complete" and every.outcome.steps == 100


def test_jacobi_rows_and_observers_agree(chain):
    every = Collect(["int.x"], interval=1)
    r = simulate(chain, algorithm="jacobi", record=["int.x"], observers=[every])
    assert_array_equal(every.k, np.arange(101))
    assert_array_equal(every.column("int.x"), r["int.x"])


def test_observer_of_time_only_gets_rows(chain):
    clock = Collect([], interval=10)
    simulate(chain, record=[], observers=[clock])
    assert_array_equal(clock.k, np.arange(0, 101, 10))
    assert clock.chunks[0][2] == {}


def test_record_nothing_keeps_nothing(chain):
    r = simulate(chain, record=[])
    assert len(r) == 0 and r.names == ["time"] and r.meta["steps"] == 100


def test_finish_is_called_with_the_failure_and_rows_up_to_it(fixture_fmus, tmp_path):
    ssp = write_system(
        tmp_path / "f",
        fixture_fmus,
        [dict(name="pump", fmu="mfx_faulty", connectors=FAULTY, bindings=[("base", {"fail_at": 0.5, "u": 0.0})])],
        ssp=True,
    )
    seen = Collect(["pump.y"], interval=1)
    with pytest.raises(SimulationError) as info:
        simulate(ssp, observers=[seen])
    out = seen.outcome
    assert out.status == "failed" and out.component == "pump" and out.steps == 5
    assert out.time == pytest.approx(0.5) and "pump seized" in out.reason
    assert any("pump seized" in line for line in out.fmu_log["pump"])
    assert_array_equal(seen.k, np.arange(6))  # the rows up to the failing step
    assert info.value.result.partial


def test_observer_variables_are_checked_before_the_run(chain):
    from auvcosim.master import InvalidSystemError

    with pytest.raises(InvalidSystemError, match="record 'gain.nope': component 'gain' has no variable 'nope'"):
        simulate(chain, observers=[Collect(["gain.nope"])])


# ----------------------------------------------------------------------------- Metrics


def test_metrics_known_answers_on_a_ramp(chain):
    """gain.y = K*A*t (Gauss-Seidel, no delay): every metric has a closed form."""
    T, lim = 10.0, 30.0
    m = Metrics(
        "gain.y",
        settle_time=4.0,
        actuator="gain.y",
        actuator_limit=lim,
        final=("int.x", "gain.y"),
        grid=0.5,
    )
    simulate(chain, record=[], observers=[m])
    v, c = m.values, K * A
    assert v["IAE"] == pytest.approx(c * T**2 / 2, rel=1e-12)  # trapezoid is exact on a line
    # trapezoid of c^2 t^2 on a uniform grid: c^2 (T^3/3 + h^2 T/6)
    assert v["ISE"] == pytest.approx(c**2 * (T**3 / 3 + H**2 * T / 6), rel=1e-12)
    assert v["ITAE"] == pytest.approx(c * (T**3 / 3 + H**2 * T / 6), rel=1e-12)
    assert v["max_abs_e_after"] == pytest.approx(c * T, rel=1e-12)
    # |y| >= 30 from t = 5 s on; each point holds over its step; the last point (t = T) holds no time
    at_stop = [k for k in range(100) if c * k * H >= lim - 1e-9]
    assert v["sat_fraction"] == pytest.approx(len(at_stop) * H / T, rel=1e-12)
    assert v["tv_per_s"] == pytest.approx(c, rel=1e-12)
    assert v["tv_grid_per_s"] == pytest.approx(c, rel=1e-12)
    assert v["final.gain.y"] == pytest.approx(c * T, rel=1e-12)
    assert v["final.int.x"] == pytest.approx(c * H**2 * 100 * 99 / 2, rel=1e-12)
    assert v["status"] == "complete" and v["failed"] is False and v["completed_time"] == pytest.approx(T)
    assert m.units["IAE"] == "s" and m.units["sat_fraction"] == "1"


def test_metrics_error_as_a_difference_and_chunk_independence(chain, monkeypatch):
    """e = gain.y - gain.u = (K-1)*A*t; results do not depend on how rows are chunked."""
    values = []
    for chunk in (4096, 3, 1):
        monkeypatch.setattr(capture_module, "CHUNK_ROWS", chunk)
        m = Metrics(("gain.y", "gain.u"), actuator="gain.u", grid=0.3)
        simulate(chain, record=[], observers=[m])
        values.append(m.values)
    assert values[0]["IAE"] == pytest.approx((K - 1) * A * 10.0**2 / 2, rel=1e-12)
    for v in values[1:]:
        assert {k: v[k] for k in ("IAE", "ISE", "ITAE", "tv_per_s")} == {
            k: values[0][k] for k in ("IAE", "ISE", "ITAE", "tv_per_s")
        }
    # grid 0.3 s = 3 steps: points 0, 0.3, ..., 9.9 s; TV of A*t over them is A*9.9, per its span 9.9 s
    assert values[0]["tv_grid_per_s"] == pytest.approx(A, rel=1e-12)


def test_metrics_of_a_failed_run(fixture_fmus, tmp_path):
    ssp = write_system(
        tmp_path / "f",
        fixture_fmus,
        [dict(name="pump", fmu="mfx_faulty", connectors=FAULTY, bindings=[("base", {"fail_at": 0.5, "u": 0.0})])],
        ssp=True,
    )
    m = Metrics("pump.y")
    with pytest.raises(SimulationError):
        simulate(ssp, observers=[m])
    v = m.values
    assert v["failed"] is True and v["status"] == "failed" and v["failure_time"] == pytest.approx(0.5)
    assert v["completed_time"] == pytest.approx(0.5) and "pump seized" in v["message"]
    # y = t over 0 .. 0.5 s (the FMU time lags: y(t_k) = t_k)
    assert v["IAE"] == pytest.approx(0.5**2 / 2, rel=1e-12)


def test_metrics_arguments_are_checked():
    with pytest.raises(ValueError, match="actuator_limit needs actuator"):
        Metrics("a.b", actuator_limit=1.0)
    with pytest.raises(ValueError, match="grid"):
        Metrics("a.b", grid=0.0)
    with pytest.raises(ValueError, match="one variable or a pair"):
        Metrics(("a.b", "c.d", "e.f"))


def test_metrics_grid_must_divide_the_step(chain):
    m = Metrics("gain.y", actuator="gain.y", grid=0.25)
    with pytest.raises(ValueError, match="grid 0.25 s is not an integer multiple of the step 0.1 s"):
        simulate(chain, record=[], observers=[m])
