"""FMI semantics of the five FMI 2.0 FMUs through fmpy's FMU2Slave and the FMUs' own binaries
(the C layer and its fast path, which serves gets and sets of inputs itself): outputs computed in
Initialization Mode, declared dependencies equal to the ones measured by perturbation."""

import pytest
from fmi_semantics import Probe, declared, fmi2_class, measure

from auvcosim.models import actuator as A
from auvcosim.models import params as P

NAMES = ("AuvHeadingPlant", "RudderActuator", "AttitudeController", "Auv6DofPlant", "ClimbGuidance")

# declared dependencies that the perturbation cannot show, each with the reason it is declared:
# (FMU, output) -> {"init": names, "outputs": names}
JUSTIFIED: dict = {}  # none: every declared dependency is measured


@pytest.fixture(params=["fast", "forwarded"])
def path(request, monkeypatch):
    """Both paths of the C layer: its fast path, and every call by the slave's method name (AUVCOSIM_FMU_FAST=0)."""
    if request.param == "forwarded":
        monkeypatch.setenv("AUVCOSIM_FMU_FAST", "0")
    else:
        monkeypatch.delenv("AUVCOSIM_FMU_FAST", raising=False)
    return request.param


def test_plant_reads_its_initial_state_in_initialization_mode(unzipped, path):
    p = Probe(unzipped["AuvHeadingPlant"], {"psi0": 0.3, "w0": -0.02, "beta0": 0.01})
    assert p.read()["psi"] == (0.3,)
    assert p.read()["w"] == (-0.02,)
    assert p.read()["beta"] == (0.01,)
    p.set("psi0", -0.1)  # a parameter set again: the next read follows it
    assert p.read()["psi"] == (-0.1,)
    p.free()


def test_actuator_reads_the_static_map_of_its_commands_in_initialization_mode(unzipped, path):
    p = Probe(unzipped["RudderActuator"], {"delta_r_cmd": 0.5})
    got = p.read()
    model = A.Actuator(A.ActuatorParams(**P.fmu_defaults()["actuator"]))
    model.initialize(0.5, 0.0, 0.0)
    want = model.output_values(0.5, 0.0, 0.0)
    assert [got[n][0] for n in p.outputs] == list(want)
    d = P.fmu_defaults()["actuator"]  # '+' layout: the rudder pair; right of the dead band, below the stop
    assert got["delta_r"][0] == pytest.approx(d["m_r"] * (0.5 - d["b_r"]), rel=1e-12)
    assert got["delta_r"][0] > 0.05
    p.set("delta_r_cmd", 0.05)  # an input through the fast path: the next read follows it
    model.initialize(0.05, 0.0, 0.0)
    assert [p.read()[n][0] for n in p.outputs] == list(model.output_values(0.05, 0.0, 0.0))
    p.free()


@pytest.mark.parametrize("name", NAMES)
def test_outputs_in_initialization_mode_equal_those_after_it(unzipped, name, path):
    """What Initialization Mode shows is what the instance starts from (before its first step),
    for the start values and for values set in Initialization Mode."""
    cls = fmi2_class(name)
    values = {v.name: v.start for v in cls.VARIABLES if v.kind != "output"}
    values.update({v.name: 0.01 * (i + 1) for i, v in enumerate(cls.VARIABLES) if v.kind == "input"})
    p = Probe(unzipped[name], values)
    during = p.read()
    p.exit()
    assert p.read() == during
    assert any(x != 0.0 for xs in during.values() for x in xs)
    p.free()


def test_a_parameter_the_model_refuses_shows_start_values_until_it_is_fixed(unzipped, path):
    p = Probe(unzipped["AuvHeadingPlant"], {"psi0": 0.3, "c3": -1.0})  # c3 > 0 is required
    assert p.read()["psi"] == (0.0,)
    p.set("c3", 1.0)
    assert p.read()["psi"] == (0.3,)
    p.exit()
    p.step(0.0, 0.001)  # fmpy raises on fmi2Discard: the instance is usable
    assert p.read()["psi"][0] != 0.3  # it moved (w0 = 3 deg/s)
    p.free()


def test_a_state_saved_in_initialization_mode_restores_what_the_outputs_show(unzipped, path):
    p = Probe(unzipped["AuvHeadingPlant"], {"psi0": 0.3})
    saved = p.fmu.getFMUstate()
    p.set("psi0", -0.1)
    assert p.read()["psi"] == (-0.1,)
    p.fmu.setFMUstate(saved)
    assert p.read()["psi"] == (0.3,)
    p.fmu.freeFMUstate(saved)
    p.free()


@pytest.mark.parametrize("name", NAMES)
def test_declared_dependencies_equal_the_measured_ones(unzipped, name):
    feed, init = measure(unzipped[name], fmi2_class(name))
    dfeed, dinit = declared(unzipped[name])
    assert sorted(feed) == sorted(dfeed) == sorted(dinit)
    for out in feed:
        extra = JUSTIFIED.get((name, out), {"init": set(), "outputs": set()})
        assert dfeed[out] == feed[out] | extra["outputs"], f"{name}.{out}: Outputs dependencies"
        assert dinit[out] == init[out] | extra["init"], f"{name}.{out}: InitialUnknowns dependencies"


@pytest.mark.parametrize("name", NAMES)
def test_sample_and_hold_outputs_are_declared_discrete(unzipped, name):
    """The controller and the guidance hold every output between samples: variability discrete,
    which FMI 2.0 allows for Real outputs in Co-Simulation (a master must not extrapolate them);
    the plants and the actuator are continuous."""
    from fmpy import read_model_description

    md = read_model_description(str(unzipped[name]))
    outs = {v.variability for v in md.modelVariables if v.causality == "output"}
    assert outs == ({"discrete"} if name in ("AttitudeController", "ClimbGuidance") else {"continuous"})
