"""FMI semantics of the five FMI 3.0 FMUs through fmpy's FMU3Slave (pythonfmu3's binaries and
src/auvcosim/fmi3/adapter.py): outputs computed in Initialization Mode, declared dependencies
(Output / InitialUnknown) equal to the ones measured by perturbation."""

import pytest
from fmi_semantics import Probe, declared, fmi2_class, measure

from auvcosim.models import actuator as A
from auvcosim.models import params as P

NAMES = ("AuvHeadingPlant", "RudderActuator", "AttitudeController", "Auv6DofPlant", "ClimbGuidance")

# declared dependencies the perturbation cannot show (the same as FMI 2.0's, tests/test_fmi_semantics.py)
JUSTIFIED: dict = {}  # none: every declared dependency is measured


def test_plant_reads_its_initial_state_in_initialization_mode(unzipped_models3):
    p = Probe(unzipped_models3["AuvHeadingPlant"], {"psi0": 0.3})
    assert p.read()["psi"] == (0.3,)
    p.set("psi0", -0.1)
    assert p.read()["psi"] == (-0.1,)
    p.free()


def test_actuator_reads_the_static_map_of_its_commands_in_initialization_mode(unzipped_models3):
    p = Probe(unzipped_models3["RudderActuator"], {"delta_r_cmd": 0.5})
    got = p.read()
    model = A.Actuator(A.ActuatorParams(**P.fmu_defaults()["actuator"]))
    model.initialize(0.5, 0.0, 0.0)
    want = model.output_values(0.5, 0.0, 0.0)  # fin1..fin4, then the equivalent deflections and deficits
    assert list(got["fin"]) + [got[n][0] for n in p.outputs if n != "fin"] == list(want)
    assert got["delta_r"][0] > 0.05
    p.free()


@pytest.mark.parametrize("name", NAMES)
def test_outputs_in_initialization_mode_equal_those_after_it(unzipped_models3, name):
    cls = fmi2_class(name)
    values = {v.name: v.start for v in cls.VARIABLES if v.kind != "output"}
    values.update({v.name: 0.01 * (i + 1) for i, v in enumerate(cls.VARIABLES) if v.kind == "input"})
    p = Probe(unzipped_models3[name], values)
    during = p.read()
    p.exit()
    assert p.read() == during
    assert any(x != 0.0 for xs in during.values() for x in xs)
    p.free()


@pytest.mark.parametrize("name", NAMES)
def test_declared_dependencies_equal_the_measured_ones(unzipped_models3, name):
    feed, init = measure(unzipped_models3[name], fmi2_class(name))
    dfeed, dinit = declared(unzipped_models3[name])
    assert sorted(feed) == sorted(dfeed) == sorted(dinit)
    for out in feed:
        extra = JUSTIFIED.get((name, out), {"init": set(), "outputs": set()})
        assert dfeed[out] == feed[out] | extra["outputs"], f"{name}.{out}: Output dependencies"
        assert dinit[out] == init[out] | extra["init"], f"{name}.{out}: InitialUnknown dependencies"


@pytest.mark.parametrize("name", NAMES)
def test_sample_and_hold_outputs_are_declared_discrete(unzipped_models3, name):
    from fmpy import read_model_description

    md = read_model_description(str(unzipped_models3[name]))
    outs = {v.variability for v in md.modelVariables if v.causality == "output"}
    assert outs == ({"discrete"} if name in ("AttitudeController", "ClimbGuidance") else {"continuous"})
