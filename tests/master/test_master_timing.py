"""Known answers for the communication schemes, time axis, recording and multi-rate."""

import numpy as np
import pytest
from master_support import GAIN, INTEGRATOR, RAMP, chain_system, write_system
from numpy.testing import assert_allclose, assert_array_equal

from auvcosim.master import simulate

H = 0.1
K = 3.0  # gain
A = 2.0  # ramp slope


@pytest.fixture(scope="module")
def chain(fixture_fmus, tmp_path_factory):
    return chain_system(tmp_path_factory.mktemp("chain") / "chain", fixture_fmus, slope=A, k=K, ssp=True)


def test_gauss_seidel_chain_has_no_delay(chain):
    r = simulate(chain)
    n = np.arange(11)
    # every FMU uses the values at t_k over [t_k, t_k+1): u_int(t_n) = K*A*t_n, x_n = K*A*h^2*n(n-1)/2
    assert_allclose(r["gain.u"], A * n * H, rtol=0, atol=1e-12)
    assert_allclose(r["gain.y"], K * A * n * H, rtol=0, atol=1e-12)
    assert_allclose(r["int.u"], K * A * n * H, rtol=0, atol=1e-12)
    assert_allclose(r["int.x"], K * A * H**2 * n * (n - 1) / 2, rtol=0, atol=1e-12)
    assert r.meta["order"] == ["src", "gain", "int"]


def test_jacobi_chain_delays_one_step_per_feedthrough_component(chain):
    r = simulate(chain, algorithm="jacobi")
    n = np.arange(11)
    # the ramp has no feedthrough: its value at t_n is exact and reaches gain.u without delay
    assert_allclose(r["gain.u"], A * n * H, rtol=0, atol=1e-12)
    # the gain reports at t_n what it computed from its input at t_{n-1}: one step of delay
    assert_allclose(r["gain.y"], K * A * np.maximum(n - 1, 0) * H, rtol=0, atol=1e-12)
    assert_allclose(r["int.u"], r["gain.y"], rtol=0, atol=0)
    # x_n = h * sum_{j<n} u_j with u_j = K*A*h*(j-1)^+  ->  K*A*h^2*(n-1)(n-2)/2
    expected = K * A * H**2 * np.maximum(n - 1, 0) * np.maximum(n - 2, 0) / 2
    assert_allclose(r["int.x"], expected, rtol=0, atol=1e-12)


def test_time_is_t0_plus_n_h_exactly(fixture_fmus, tmp_path):
    folder = chain_system(tmp_path / "c", fixture_fmus)
    r = simulate(folder, stop_time=1.0, step_size=0.1)
    assert len(r) == 11
    assert_array_equal(r.time, 0.0 + np.arange(11) * 0.1)
    assert r.time[-1] == 1.0
    # the communication point of each doStep comes from the counter too
    assert_array_equal(r["int.t_last"][1:], np.arange(10) * 0.1)
    assert_array_equal(r["int.h_last"][1:], np.full(10, 0.1))

    r = simulate(folder, start_time=0.5, stop_time=1.5, step_size=0.1)
    assert len(r) == 11
    assert_array_equal(r.time, 0.5 + np.arange(11) * 0.1)
    assert_allclose(r["src.y"], r.time, rtol=0, atol=1e-12)


def test_output_interval_takes_every_third_row(fixture_fmus, tmp_path):
    folder = chain_system(tmp_path / "c", fixture_fmus, stop=1.2)
    full = simulate(folder)
    every3 = simulate(folder, output_interval=0.3)
    assert_array_equal(every3.time, np.arange(0, 13, 3) * 0.1)
    for name in full.names:
        assert_array_equal(every3[name], full[name][::3])
    assert every3.meta["output_interval"] == pytest.approx(0.3)


def test_record_selection_includes_locals_and_keeps_order(fixture_fmus, tmp_path):
    folder = chain_system(tmp_path / "c", fixture_fmus)
    r = simulate(folder, record=["int.steps", "int.x", "gain.u"])
    assert r.names == ["time", "int.steps", "int.x", "gain.u"]
    assert_array_equal(r["int.steps"], np.arange(11))
    assert r.data.dtype["int.steps"] == np.int32


def test_default_record_is_every_input_and_output(chain):
    r = simulate(chain, stop_time=0.2)
    assert r.names == [
        "time",
        "src.y",
        "src.n",
        "src.odd",
        "gain.u",
        "gain.y",
        "int.u",
        "int.x",
        "int.h_last",
        "int.t_last",
    ]
    assert r.units["time"] == "s"


def test_initialization_propagates_parameters_before_the_first_step(fixture_fmus, tmp_path):
    # document order opposite to the data flow, so one pass would not be enough
    comps = [
        dict(name="int", fmu="mfx_integrator", connectors=INTEGRATOR, bindings=[("base", {"x0": 7.0})]),
        dict(name="g2", fmu="mfx_gain", connectors=GAIN, bindings=[("base", {"k": 3.0})]),
        dict(name="g1", fmu="mfx_gain", connectors=GAIN, bindings=[("base", {"k": 2.0})]),
        dict(name="src", fmu="mfx_ramp", connectors=RAMP, bindings=[("base", {"offset": 5.0, "slope": 0.0})]),
    ]
    folder = write_system(
        tmp_path / "init", fixture_fmus, comps, [("src.y", "g1.u"), ("g1.y", "g2.u"), ("g2.y", "int.u")], stop=0.3
    )
    for algorithm in ("gauss-seidel", "jacobi"):
        r = simulate(folder, algorithm=algorithm)
        row0 = r.data[0]
        assert row0["time"] == 0.0
        assert row0["g1.u"] == 5.0
        assert row0["g2.u"] == 10.0
        assert row0["int.u"] == 30.0
        assert row0["int.x"] == 7.0
        # the integrator integrates 30 from the very first step with either scheme (constant signals)
        assert_allclose(r["int.x"], 7.0 + 30.0 * r.time, rtol=0, atol=1e-12)


def _loop(fixture_fmus, folder, k_act, k_ctrl, x0):
    comps = [
        dict(name="plant", fmu="mfx_integrator", connectors=INTEGRATOR, bindings=[("base", {"x0": x0})]),
        dict(name="act", fmu="mfx_gain", connectors=GAIN, bindings=[("base", {"k": k_act})]),
        dict(name="ctrl", fmu="mfx_gain", connectors=GAIN, bindings=[("base", {"k": k_ctrl})]),
    ]
    return write_system(
        folder, fixture_fmus, comps, [("plant.x", "ctrl.u"), ("ctrl.y", "act.u"), ("act.y", "plant.u")], stop=2.0
    )


def test_sampled_data_loop_gauss_seidel_no_delay_jacobi_two_steps(fixture_fmus, tmp_path):
    ka, kc, x0 = 1.0, -2.0, 1.0
    folder = _loop(fixture_fmus, tmp_path / "loop", ka, kc, x0)
    n = np.arange(21)

    gs = simulate(folder)
    assert gs.meta["order"] == ["plant", "ctrl", "act"]
    # x_{n+1} = x_n + h*ka*kc*x_n
    assert_allclose(gs["plant.x"], x0 * (1 + H * ka * kc) ** n, rtol=1e-12, atol=0)
    assert_allclose(gs["plant.u"], ka * kc * gs["plant.x"], rtol=1e-12, atol=0)

    ja = simulate(folder, algorithm="jacobi")
    x = [x0]
    u = []
    for i in range(20):  # u_0 = u_1 = k*x_0 (consistent initialization), u_n = k*x_{n-2}
        u.append(ka * kc * x[max(i - 2, 0)])
        x.append(x[-1] + H * u[-1])
    assert_allclose(ja["plant.x"], x, rtol=1e-12, atol=0)
    assert_allclose(ja["plant.u"][:20], u, rtol=1e-12, atol=0)


def test_multirate_sample_and_hold(fixture_fmus, tmp_path):
    comps = [
        dict(name="src", fmu="mfx_ramp", connectors=RAMP),
        dict(name="slow", fmu="mfx_integrator", connectors=INTEGRATOR, hint=0.5),
        dict(name="copy", fmu="mfx_gain", connectors=GAIN, bindings=[("base", {"k": 1.0})]),
    ]
    folder = write_system(tmp_path / "mr", fixture_fmus, comps, [("src.y", "slow.u"), ("slow.x", "copy.u")], stop=2.0)
    k = np.arange(21)
    held = (k // 5) * 5  # last communication point of the slow component, in base steps
    for algorithm in ("gauss-seidel", "jacobi"):
        r = simulate(folder, algorithm=algorithm)
        assert r.meta["decimation"] == {"src": 1, "slow": 5, "copy": 1}
        # the slow integrator samples u = t at 0, 0.5, 1.0, 1.5 and steps by 0.5
        x_at = {0: 0.0, 5: 0.0, 10: 0.25, 15: 0.75, 20: 1.5}
        expected_x = np.array([x_at[j] for j in held])
        assert_allclose(r["slow.x"], expected_x, rtol=0, atol=1e-12)
        assert_allclose(r["copy.u"], expected_x, rtol=0, atol=1e-12)  # held for the fast reader
        if algorithm == "gauss-seidel":
            assert_allclose(r["copy.y"], expected_x, rtol=0, atol=1e-12)
        else:  # the feedthrough copy adds its one step of Jacobi delay
            assert_allclose(r["copy.y"][1:], expected_x[:-1], rtol=0, atol=1e-12)
        assert_allclose(r["slow.u"][:20], held[:20] * H, rtol=0, atol=1e-12)  # sample and hold of the input
        assert_allclose(r["slow.h_last"][5:], 0.5, rtol=0, atol=1e-15)
        assert_allclose(r["slow.t_last"][5:], (held[5:] - 5) * H, rtol=0, atol=1e-12)


def test_multirate_last_step_is_shortened_to_the_stop_time(fixture_fmus, tmp_path):
    comps = [
        dict(name="src", fmu="mfx_ramp", connectors=RAMP),
        dict(name="slow", fmu="mfx_integrator", connectors=INTEGRATOR, hint=0.5),
    ]
    folder = write_system(tmp_path / "mr", fixture_fmus, comps, [("src.y", "slow.u")], stop=2.2)
    for algorithm in ("gauss-seidel", "jacobi"):
        r = simulate(folder, algorithm=algorithm)
        assert r["slow.h_last"][-1] == pytest.approx(0.2, abs=1e-12)
        assert r["slow.x"][-1] == pytest.approx(1.5 + 0.2 * 2.0, abs=1e-12)


def test_integer_boolean_string_values(fixture_fmus, tmp_path):
    comps = [
        dict(name="src", fmu="mfx_ramp", connectors=RAMP + [("n", "output", "Integer"), ("odd", "output", "Boolean")]),
        dict(
            name="typ",
            fmu="mfx_types",
            connectors=[("ui", "input", "Integer"), ("ub", "input", "Boolean")],
            bindings=[("base", {"label": "hello", "scale": 3})],
        ),
    ]
    folder = write_system(tmp_path / "types", fixture_fmus, comps, [("src.n", "typ.ui"), ("src.odd", "typ.ub")])
    r = simulate(folder)
    k = np.arange(11)
    assert_array_equal(r["typ.ui"], k)
    assert_array_equal(r["typ.yi"], 3 * k)
    assert_array_equal(r["typ.yb"], k % 2 == 0)
    assert_array_equal(r["typ.ylen"], np.full(11, 5))
    assert r.data.dtype["typ.yb"] == np.bool_


def test_progress_is_called_at_most_about_100_times(chain):
    seen = []
    simulate(chain, stop_time=100.0, record=["int.x"], progress=seen.append)
    assert 50 <= len(seen) <= 102
    assert seen == sorted(seen) and seen[-1] == 1.0 and 0.0 <= seen[0] < 0.05
