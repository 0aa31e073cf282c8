"""The FMUs' start values are the canonical cases (paper notes §5, Section 6), so a tool that ignores
SSP parameter sets (fmpy's simulate_ssp, fmucontainer) or loads one FMU with its defaults runs
something meaningful."""

import math

import numpy as np
from fmpy import read_model_description, simulate_fmu

from auvcosim.models import params as P
from auvcosim.models.guidance import GuidanceParams
from auvcosim.models.sixdof import STATE_NAMES, SixDofPlant
from auvcosim.models.sixdof_params import SixDofParams
from auvcosim.systems.heading import DEFAULT_VARIANT, variant_parameters

HEADING = {"plant": "AuvHeadingPlant", "actuator": "RudderActuator", "controller": "AttitudeController"}


def _starts(unzipdir):
    md = read_model_description(unzipdir)
    conv = {"Real": float, "Integer": int, "Boolean": lambda s: s in (True, "true", "1", 1)}
    return {v.name: conv[v.type](v.start) for v in md.modelVariables if v.causality == "parameter"}


def test_heading_fmu_start_values_are_the_default_parameter_set(unzipped):
    _, reading, law, mode, sw = {v[0]: v for v in P.variants()}[DEFAULT_VARIANT]
    assert (reading, law, mode, sw) == P.DEFAULT_VARIANT
    default_set = variant_parameters(reading, law, mode, sw)
    for comp, fmu in HEADING.items():
        starts = _starts(unzipped[fmu])
        assert set(default_set[comp]) == set(starts), comp  # the sets stay explicit: every parameter
        for name, value in default_set[comp].items():
            assert repr(type(starts[name])(value)) == repr(starts[name]), (comp, name)
    assert _starts(unzipped["AttitudeController"])["setpoint_source"] == 1  # the internal square wave


def test_climb_fmu_start_values_are_the_section6_case(unzipped):
    plant = _starts(unzipped["Auv6DofPlant"])
    x0 = SixDofPlant.section6_state(SixDofParams())
    assert [plant[n + "0"] for n in STATE_NAMES] == x0  # depth 30 m, psi 2.4 deg, phi -2.2 deg, cruise speed
    assert plant["y0"] == -30.0 and math.isclose(plant["psi0"], 2.4 * math.pi / 180)
    for name, value in vars(SixDofParams()).items():
        assert plant[name] == value, name
    guidance = _starts(unzipped["ClimbGuidance"])
    for name, value in vars(GuidanceParams()).items():
        assert guidance[name] == value, name  # t_switch 4 s, depth 30 m, theta_d 40 deg, 0.1 s


def test_fmpy_simulate_ssp_without_parameter_set_runs_the_default_set(heading_ssp):
    """fmpy's simulate_ssp ignores parameter sets; with our start values it runs the canonical case.

    Compared with our master's Jacobi run of the default set (the same algorithm) over 20 s at 1 ms.
    Two things differ, both in fmpy: it does no initialization propagation, so every connection
    starts at 0.0 and the controller's first sample sees psi = 0 instead of psi0 = 10 deg; and it
    accumulates time (``time += step``), so its time stamps, sample instants and d(t) drift by up
    to 3.4e-12 s over the run. The first makes a transient of at most 2.4e-4 rad that the closed
    loop damps out (1.3e-7 rad from 10 s on); the second is far below both tolerances. fmpy's row
    i holds the outputs after its step from t_i, our row i + 1 those at t_{i+1}.
    """
    from fmpy.ssp.simulation import simulate_ssp

    from auvcosim.master import simulate

    f = simulate_ssp(str(heading_ssp), stop_time=20.0, step_size=1e-3)
    r = simulate(heading_ssp, stop_time=20.0, algorithm="jacobi", record=["plant.psi", "controller.u"])
    assert len(f) == len(r["time"]) - 1 == 20000
    assert np.max(np.abs(f["time"] - r["time"][:-1])) < 1e-9
    d = np.abs(f["plant.psi"] - r["plant.psi"][1:])
    late = r["time"][:-1] >= 10.0
    assert d.max() <= 5e-4  # rad (0.03 deg): the first-step transient
    assert d[late].max() <= 1e-6  # rad, from 10 s on
    assert abs(f["plant.psi"][-1] - P.SQUARE_AMPLITUDE) < 0.02  # it tracks the 28.7 deg command


def test_one_fmu_with_its_defaults_does_what_it_does_in_the_system(fmu_dir):
    plant = simulate_fmu(str(fmu_dir / "AuvHeadingPlant.fmu"), stop_time=1.0, step_size=1e-3, output=["psi", "d"])
    assert plant["psi"][0] == P.PSI0 and plant["psi"][-1] != plant["psi"][0]  # starts at 10 deg, moves
    assert plant["d"][0] == 0.25 and plant["d"][-1] != 0.0  # the Section 5 disturbance is on
    ctl = simulate_fmu(str(fmu_dir / "AttitudeController.fmu"), stop_time=1.0, step_size=1e-3, output=["r", "u"])
    assert ctl["r"][-1] == P.SQUARE_AMPLITUDE  # the internal square wave
