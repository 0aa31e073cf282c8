"""Simulator: instances reused with fmi2Reset give the results of fresh ones; overrides; calling conventions."""

import numpy as np
import pytest
from master_support import FAULTY, GAIN, INTEGRATOR, RAMP, chain_system, write_system
from native_support import build_native_fmu
from numpy.testing import assert_allclose, assert_array_equal

from auvcosim.master import InvalidSystemError, SimulationError, Simulator, simulate

K, A, H = 3.0, 2.0, 0.1


@pytest.fixture(scope="module")
def chain(fixture_fmus, tmp_path_factory):
    return chain_system(tmp_path_factory.mktemp("chain") / "chain", fixture_fmus, slope=A, k=K, ssp=True)


def _same(a, b):
    assert a.names == b.names
    for name in a.names:
        assert_array_equal(a[name], b[name], err_msg=name)


def test_reset_instances_give_the_results_of_fresh_ones(heading_ssp):
    kw = dict(stop_time=2.0, output_interval=0.01)
    fresh = {v: simulate(heading_ssp, v, **kw) for v in ("C-asmc-do-aw-robust-bl", "C-pid")}
    with Simulator(heading_ssp) as sim:
        first = sim.run("C-asmc-do-aw-robust-bl", **kw)
        pointers = {n: i.c for n, i in sim._pool.instances.items()}
        second = sim.run("C-pid", **kw)
        third = sim.run("C-asmc-do-aw-robust-bl", **kw)
        # the same instances were reset, not freed and instantiated again
        assert {n: i.c for n, i in sim._pool.instances.items()} == pointers
        assert sim.runs == 3
    _same(first, fresh["C-asmc-do-aw-robust-bl"])
    _same(second, fresh["C-pid"])
    _same(third, fresh["C-asmc-do-aw-robust-bl"])
    assert first["plant.psi"][-1] != second["plant.psi"][-1]


def test_a_failed_run_leaves_the_simulator_usable(fixture_fmus, tmp_path):
    ssp = write_system(
        tmp_path / "f",
        fixture_fmus,
        [
            dict(name="src", fmu="mfx_ramp", connectors=RAMP),
            dict(name="pump", fmu="mfx_faulty", connectors=FAULTY, bindings=[("base", {"fail_at": 0.5})]),
        ],
        [("src.y", "pump.u")],
        ssp=True,
    )
    fresh = simulate(ssp, parameters={"pump.fail_at": 10.0})
    with Simulator(ssp) as sim:
        with pytest.raises(SimulationError, match="pump seized"):
            sim.run()
        assert sim.usable
        again = sim.run(parameters={"pump.fail_at": 10.0})
    _same(again, fresh)
    assert not again.partial and again.meta["parameters"] == {"pump.fail_at": 10.0}


def test_after_fatal_the_simulator_refuses_to_run(fixture_fmus, tmp_path):
    ssp = write_system(
        tmp_path / "f",
        fixture_fmus,
        [
            dict(
                name="pump",
                fmu="mfx_faulty",
                connectors=FAULTY,
                bindings=[("base", {"fail_at": 0.2, "mode": 1, "u": 0.0})],
            )
        ],
        ssp=True,
    )
    with Simulator(ssp) as sim:
        with pytest.raises(SimulationError) as info:
            sim.run()
        assert info.value.status == "fmi2Fatal"
        assert any("not freed" in w for w in info.value.result.meta["warnings"])
        assert not sim.usable
        with pytest.raises(SimulationError, match="returned fmi2Fatal in an earlier run"):
            sim.run()


def test_parameters_override_the_parameter_set(chain):
    r = simulate(chain, parameters={"src.slope": 5.0, "gain.k": 0.5}, record=["gain.y"])
    assert_allclose(r["gain.y"], 0.5 * 5.0 * np.arange(11) * H, rtol=0, atol=1e-12)
    assert r.meta["parameters"] == {"src.slope": 5.0, "gain.k": 0.5}


@pytest.mark.parametrize(
    "parameters, message",
    [
        ({"nope.k": 1.0}, "parameter 'nope.k': no component of that name"),
        ({"gain.nope": 1.0}, "parameter 'gain.nope': component 'gain' has no variable 'nope'"),
        ({"gain.y": 1.0}, "parameter 'gain.y': cannot be given a value: it is an output"),
        ({"gain.k": float("nan")}, "parameter 'gain.k': value nan is not finite"),
        ({"gain.k": "3"}, "parameter 'gain.k': value '3' is not a real number"),
        ({"gain.k": True}, "parameter 'gain.k': value True is not a real number"),
    ],
)
def test_bad_overrides_are_refused_before_the_run(chain, parameters, message):
    with pytest.raises(InvalidSystemError, match=message.replace("(", r"\(").replace(")", r"\)")):
        simulate(chain, parameters=parameters)


def test_integer_override_must_be_integral(fixture_fmus, tmp_path):
    ssp = write_system(
        tmp_path / "f",
        fixture_fmus,
        [dict(name="pump", fmu="mfx_faulty", connectors=FAULTY, bindings=[("base", {"u": 0.0})])],
        ssp=True,
    )
    with pytest.raises(InvalidSystemError, match="parameter 'pump.mode': value 1.5 is not an integer"):
        simulate(ssp, parameters={"pump.mode": 1.5})


# ----------------------------------------------------------------------------- calling conventions


@pytest.fixture(scope="module")
def native_chain(fixture_fmus, tmp_path_factory):
    """ramp (pythonfmu) -> native gain/integrator (C) -> integrator (pythonfmu)."""
    folder = tmp_path_factory.mktemp("native")
    native = build_native_fmu(folder / "fmus")
    fmus = dict(fixture_fmus, native=native)
    return write_system(
        folder / "sys",
        fmus,
        [
            dict(name="src", fmu="mfx_ramp", connectors=RAMP, bindings=[("base", {"slope": A})]),
            dict(name="gain", fmu="native", connectors=GAIN, bindings=[("base", {"k": K})]),
            dict(name="int", fmu="mfx_integrator", connectors=INTEGRATOR),
        ],
        [("src.y", "gain.u"), ("gain.y", "int.u")],
        ssp=True,
    )


def test_native_and_pythonfmu_fmus_get_their_own_calling_convention(native_chain, chain):
    r = simulate(native_chain, record=["gain.y", "int.x"])
    assert r.meta["calls"] == {
        "src": "PyDLL (GIL held)",
        "gain": "CDLL (GIL released)",
        "int": "PyDLL (GIL held)",
    }
    reference = simulate(chain, record=["gain.y", "int.x"])  # the same chain, all pythonfmu
    _same(r, reference)
    released = simulate(native_chain, record=["gain.y", "int.x"], call="release")
    assert set(released.meta["calls"].values()) == {"CDLL (GIL released)"}
    _same(released, reference)


def test_a_native_fmu_may_call_back_from_its_own_thread(native_chain):
    # with the GIL held during its doStep, the logger callback from the FMU's thread would wait for ever
    r = simulate(native_chain, parameters={"gain.thread_log": 1}, record=["gain.y"])
    hello = [line for line in r.fmu_log["gain"] if "hello from a thread" in line]
    assert len(hello) == 10  # one per doStep


def test_native_fmu_failure_is_reported_and_the_simulator_stays_usable(native_chain):
    with Simulator(native_chain) as sim:
        with pytest.raises(SimulationError) as info:
            sim.run(parameters={"gain.fail_at": 0.45})
        err = info.value
        assert err.component == "gain" and err.status == "fmi2Error" and err.time == pytest.approx(0.5)
        assert "failing as asked" in str(err)
        ok = sim.run(record=["gain.y"])
        assert not ok.partial and ok["gain.y"][-1] == pytest.approx(K * A * 1.0)
