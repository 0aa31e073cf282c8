"""FMI 1.0, 2.0 and 3.0 Co-Simulation components in one master: same algorithms, checks, observers.

The FMI 1.0 and FMI 3.0 components are small C FMUs compiled by the test (``native/``); the FMI 3.0
one has arrays (connected whole and element by element), Float32, Int32 and Boolean variables.
A pythonfmu3 FMU (the FMI 3.0 build's ArrayProbe3) runs too, with the GIL kept as for pythonfmu.
"""

from pathlib import Path

import numpy as np
import pytest
from master_support import GAIN, RAMP, write_system
from native_support import build_native_fmi1, build_native_fmi3
from numpy.testing import assert_allclose, assert_array_equal

from auvcosim.master import InvalidSystemError, Result, SimulationError, Simulator, simulate

SLOPE, H = 2.0, 0.1
T = np.arange(11) * H
RAMP_ODD = RAMP + [("odd", "output", "Boolean")]
NATIVE1 = [
    ("u", "input", "Real"),
    ("y", "output", "Real"),
    ("x", "output", "Real"),
    ("flag", "input", "Boolean"),
    ("nflag", "output", "Boolean"),
]


@pytest.fixture(scope="module")
def fmus(fixture_fmus, tmp_path_factory):
    folder = tmp_path_factory.mktemp("versions")
    return dict(fixture_fmus, fmi1=build_native_fmi1(folder / "1"), fmi3=build_native_fmi3(folder / "3"))


@pytest.fixture(scope="module")
def fmi1_system(fmus, tmp_path_factory):
    """ramp (FMI 2.0) -> FMI 1.0 gain/integrator -> gain (FMI 2.0); the ramp's odd -> the FMI 1.0 flag."""
    return write_system(
        tmp_path_factory.mktemp("s1") / "s",
        fmus,
        [
            dict(name="src", fmu="mfx_ramp", connectors=RAMP_ODD, bindings=[("base", {"slope": SLOPE})]),
            dict(name="f1", fmu="fmi1", connectors=NATIVE1, bindings=[("base", {"k": 3.0})]),
            dict(name="g", fmu="mfx_gain", connectors=GAIN, bindings=[("base", {"k": 0.5})]),
        ],
        [("src.y", "f1.u"), ("f1.y", "g.u"), ("src.odd", "f1.flag")],
        ssp=True,
    )


def test_an_fmi1_component_with_fmi2_ones(fmi1_system):
    r = simulate(fmi1_system, record=["f1.y", "f1.x", "f1.nflag", "g.y", "src.odd"])
    u = SLOPE * T
    assert_allclose(r["f1.y"], 3.0 * u, rtol=1e-14, atol=1e-15)
    assert_allclose(r["g.y"], 1.5 * u, rtol=1e-14, atol=1e-15)
    assert_allclose(r["f1.x"], np.concatenate(([0.0], np.cumsum(H * u)[:-1])), rtol=1e-14, atol=1e-15)
    assert r["f1.nflag"].dtype == bool and list(r["f1.nflag"]) == [not odd for odd in r["src.odd"]]
    assert r.meta["calls"]["f1"] == "CDLL (GIL released)"
    assert any("native FMI 1.0 FMU: initialized" in line for line in r.fmu_log["f1"])
    # Jacobi: every feedthrough component adds one step (f1 and g read the step before)
    j = simulate(fmi1_system, algorithm="jacobi", record=["f1.y", "g.y"])
    assert_allclose(j["f1.y"][1:], 3.0 * u[:-1], rtol=1e-14, atol=1e-15)
    assert_allclose(j["g.y"][2:], 1.5 * u[:-2], rtol=1e-14, atol=1e-15)


def test_reset_fmi1_and_fmi3_instances_give_the_results_of_fresh_ones(fmi1_system, fmi3_system):
    for ssp in (fmi1_system, fmi3_system):
        fresh = simulate(ssp)
        with Simulator(ssp) as sim:
            sim.run()
            again = sim.run()
        assert again.names == fresh.names
        for name in fresh.names:
            assert_array_equal(again[name], fresh[name], err_msg=name)


@pytest.fixture(scope="module")
def fmi3_system(fmus, tmp_path_factory):
    """ramp -> a (FMI 3.0): a.y[2] -> g (FMI 2.0) -> b.u; a.y (array) -> b.v (array); ramp -> a.v[2]."""
    native3 = [("u", "input", "Real"), ("b", "input", "Boolean")]
    return write_system(
        tmp_path_factory.mktemp("s3") / "s",
        fmus,
        [
            dict(name="src", fmu="mfx_ramp", connectors=RAMP_ODD, bindings=[("base", {"slope": SLOPE})]),
            dict(
                name="a",
                fmu="fmi3",
                connectors=native3 + [("y", "output", "Real"), ("y[2]", "output", "Real"), ("v[2]", "input", "Real")],
            ),
            dict(name="g", fmu="mfx_gain", connectors=GAIN, bindings=[("base", {"k": 0.5})]),
            dict(
                name="b",
                fmu="fmi3",
                connectors=[("u", "input", "Real"), ("v", "input", "Real")],
                bindings=[("base", {"k": 1.0})],
            ),
        ],
        [
            ("src.y", "a.u"),
            ("a.y[2]", "g.u"),
            ("src.y", "a.v[2]"),
            ("src.odd", "a.b"),
            ("a.y", "b.v"),
            ("g.y", "b.u"),
        ],
        ssp=True,
    )


def test_fmi3_arrays_connected_whole_and_by_element_with_known_answers(fmi3_system, tmp_path):
    r = simulate(fmi3_system, record=["a.y", "a.s", "a.nb", "a.n", "a.z", "a.x", "g.y", "b.s", "b.y[3]", "src.odd"])
    u = SLOPE * T
    for i in (1, 2, 3):  # a.y recorded whole: one column per element
        assert_allclose(r[f"a.y[{i}]"], 2.0 * u * i, rtol=1e-14, atol=1e-15)
    assert_allclose(r["a.s"], 0.5 + u, rtol=1e-14, atol=1e-15)  # v = (0.5 start, ramp, 0 start)
    assert_allclose(r["g.y"], 0.5 * 4.0 * u, rtol=1e-14, atol=1e-15)
    assert_allclose(r["b.s"], 12.0 * u, rtol=1e-14, atol=1e-15)  # sum of a.y, connected whole
    assert_allclose(r["b.y[3]"], 3.0 * r["g.y"], rtol=1e-15, atol=0)
    assert r["a.z"].dtype == np.float32
    assert_array_equal(r["a.z"], (2.0 * u).astype(np.float32))
    assert r["a.n"].dtype == np.int32 and list(r["a.n"]) == list(range(11))
    assert list(r["a.nb"]) == [not odd for odd in r["src.odd"]]
    assert_allclose(r["a.x"], np.concatenate(([0.0], np.cumsum(H * u)[:-1])), rtol=1e-14, atol=1e-15)
    assert r.meta["delayed"] == [] and r.meta["calls"]["a"] == "CDLL (GIL released)"
    assert any("fmi3OK [log] native FMI 3.0 FMU: initialization mode" in line for line in r.fmu_log["a"])
    # the CSV and its sidecar keep the types
    r.to_csv(tmp_path / "r.csv")
    back = Result.from_csv(tmp_path / "r.csv")
    assert back["a.n"].dtype == np.int32 and back["a.nb"].dtype == bool
    assert_array_equal(back["a.y[2]"], r["a.y[2]"])
    j = simulate(fmi3_system, algorithm="jacobi", record=["a.y[2]", "g.y"])
    assert_allclose(j["a.y[2]"][1:], 4.0 * u[:-1], rtol=1e-14, atol=1e-15)  # one step of delay through a


def test_array_connections_of_different_sizes_and_array_parameters_are_refused(fmus, tmp_path):
    comps = [
        dict(name="a", fmu="fmi3", connectors=[("y", "output", "Real")]),
        dict(name="g", fmu="mfx_gain", connectors=GAIN),
    ]
    folder = write_system(tmp_path / "bad", fmus, comps, [("a.y", "g.u")])
    with pytest.raises(InvalidSystemError, match=r"connection 'a.y -> g.u': sizes differ \(3 value\(s\) -> 1\)"):
        simulate(folder)
    ok = write_system(tmp_path / "ok", fmus, [dict(name="a", fmu="fmi3", connectors=[])])
    with pytest.raises(InvalidSystemError, match=r"parameter 'a.v\[2\]': an FMI 3.0 array or array element"):
        simulate(ok, parameters={"a.v[2]": 1.0})


def test_fmi1_values_are_checked_before_the_run(fmus, tmp_path):
    comps = [dict(name="f1", fmu="fmi1", connectors=[("u", "input", "Real")], bindings=[("base", {"u": 1.0})])]
    folder = write_system(tmp_path / "f", fmus, comps)
    # 'y' is an output: setting it is refused by the FMU at run time (the master refuses it before)
    with pytest.raises(InvalidSystemError, match="parameter 'f1.y': cannot be given a value: it is an output"):
        simulate(folder, parameters={"f1.y": 1.0})
    r = simulate(folder, record=["f1.x"])
    assert_allclose(r["f1.x"], T, rtol=1e-14, atol=1e-15)


@pytest.fixture(scope="module")
def probe3(tmp_path_factory):
    """The FMI 3.0 build's pythonfmu3 test FMU (arrays cmd[3] -> fin[4], total = sum(cmd))."""
    pytest.importorskip("pythonfmu3")
    from auvcosim.build3 import build_fmu3

    out = tmp_path_factory.mktemp("probe3")
    script = Path(__file__).resolve().parents[1] / "fmi3" / "fixtures" / "ArrayProbe3" / "ArrayProbe3.py"
    return build_fmu3("ArrayProbe3", out, script=script).path


def test_a_pythonfmu3_fmu_runs_with_the_gil_kept(fixture_fmus, probe3, tmp_path):
    fmus = dict(fixture_fmus, probe=Path(probe3))
    ssp = write_system(
        tmp_path / "p",
        fmus,
        [
            dict(name="src", fmu="mfx_ramp", connectors=RAMP, bindings=[("base", {"slope": SLOPE})]),
            dict(name="probe", fmu="probe", connectors=[("cmd[2]", "input", "Real"), ("total", "output", "Real")]),
            dict(name="g", fmu="mfx_gain", connectors=GAIN, bindings=[("base", {"k": 0.5})]),
        ],
        [("src.y", "probe.cmd[2]"), ("probe.total", "g.u")],
        ssp=True,
    )
    try:
        r = simulate(ssp, record=["probe.fin", "probe.total", "g.y"])
    except SimulationError as exc:  # pragma: no cover - shows the FMU's log
        raise AssertionError(f"{exc}: {exc.fmu_log}") from None
    u = SLOPE * T
    assert r.meta["calls"]["probe"] == "PyDLL (GIL held)"  # pythonfmu3 runs Python in every call
    assert_allclose(r["probe.total"], u, rtol=1e-14, atol=1e-15)  # feedthrough from cmd
    assert_allclose(r["g.y"], 0.5 * u, rtol=1e-14, atol=1e-15)
    # fin[i] = k*cmd[i % 3] + offsets[i] at the end of each step (k = 2): fin[2] follows cmd[2] a step late
    assert_allclose(r["probe.fin[2]"][1:], 2.0 * u[:-1] + 0.2, rtol=1e-14, atol=1e-15)
    assert_allclose(r["probe.fin[1]"], 0.1, rtol=1e-14, atol=1e-15)
