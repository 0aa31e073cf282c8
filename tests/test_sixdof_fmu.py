"""The 6-DOF plant as a stateful model (SixDofPlant) and as the Auv6DofPlant FMU run through fmpy.

Layers: the stateful model against the pure functions of eqs. (1)-(3); then the FMU: validation,
model description, FMU == SixDofPlant to 1e-12, state save/restore, errors, readme table.
"""

import dataclasses
import math
import re

import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmu_util import Instance, state_round_trip

from auvcosim.models import sixdof
from auvcosim.models.sixdof import PHI, PSI, THETA, VX, SixDofPlant, Y, rhs
from auvcosim.models.sixdof_params import SixDofParameterError, SixDofParams, cruise_speed

DEG = math.pi / 180
H_STEP = 1e-3
OUTS = SixDofPlant.OUTPUT_NAMES


@pytest.fixture(scope="module")
def unz(unzipped):
    return unzipped["Auv6DofPlant"]


def _inputs(k):
    """A deterministic input sequence exercising all four inputs: t, (delta_r, delta_e, delta_d, T)."""
    t = k * H_STEP
    return t, (
        0.05 * math.sin(3 * t),
        -0.01 + 0.04 * math.cos(2 * t),
        0.02 * math.sin(7 * t),
        540.0 + 60.0 * math.sin(t),
    )


# ------------------------------------------------------------------------ stateful pure model


def test_default_initial_state_is_section6():
    plant = SixDofPlant()
    x = plant.x
    assert x[Y] == -30.0 and x[PSI] == 2.4 * DEG and x[THETA] == 0.0 and x[PHI] == -2.2 * DEG
    assert x[VX] == cruise_speed(SixDofParams())
    assert abs(x[VX] - 8.633) < 1e-3
    out = plant.outputs()
    assert out["depth"] == 30.0 and out["v"] == x[VX] and out["y_dot"] == 0.0


def test_step_equals_the_module_step_function():
    p = dataclasses.replace(SixDofParams(), x_c=0.01, lambda26=2.0)
    x0 = SixDofPlant.section6_state(p)
    plant = SixDofPlant(p, x0, substeps=3, t0=0.5)
    x = list(x0)
    for k in range(200):
        t, u = _inputs(k)
        t += 0.5
        plant.step(t, H_STEP, *u)
        x = sixdof.step(t, x, u, p, H_STEP, 3)
    assert plant.x == x  # bit-identical: the class adds bookkeeping only
    assert plant.t == 0.5 + 199 * H_STEP + H_STEP


def test_y_dot_is_the_vertical_speed_of_the_kinematics():
    plant = SixDofPlant()
    for k in range(300):
        t, u = _inputs(k)
        plant.step(t, H_STEP, *u)
    out = plant.outputs()
    assert abs(out["theta"]) > 1e-3 and abs(out["phi"]) > 1e-3  # a non-trivial attitude
    assert abs(out["y_dot"] - rhs(plant.t, plant.x, (0.0, 0.0, 0.0, 540.0), plant.params)[Y]) <= 1e-12


def test_get_set_state_round_trip():
    import json

    plant = SixDofPlant(substeps=2)
    for k in range(50):
        plant.step(*_inputs(k)[:1], H_STEP, *_inputs(k)[1])
    saved = json.loads(json.dumps(plant.get_state()))
    first = []
    for k in range(50, 100):
        t, u = _inputs(k)
        plant.step(t, H_STEP, *u)
        first.append(tuple(plant.x))
    plant.set_state(saved)
    second = []
    for k in range(50, 100):
        t, u = _inputs(k)
        plant.step(t, H_STEP, *u)
        second.append(tuple(plant.x))
    assert first == second


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"params": dataclasses.replace(SixDofParams(), m=-1.0)}, r"m = -1.0 kg is out of range"),
        ({"x0": [0.0] * 11}, r"len\(x0\) = 11"),
        ({"x0": [0.0, 0.0, 0.0, 0.0, math.pi / 2] + [0.0] * 7}, r"theta0 = .* singularity"),
        ({"x0": [math.nan] + [0.0] * 11}, r"x0 = nan is not allowed"),
        ({"substeps": 0}, r"n_substeps = 0 is out of range"),
    ],
)
def test_bad_construction_raises_parameter_error(kwargs, match):
    with pytest.raises(SixDofParameterError, match=match):
        SixDofPlant(**kwargs)


@pytest.mark.parametrize(
    "args,match",
    [
        ((0.0, 1e-3, math.nan, 0.0, 0.0, 540.0), r"delta_r = nan"),
        ((0.0, 1e-3, 0.0, 0.0, 0.0, math.inf), r"T = inf"),
        ((0.0, -1e-3, 0.0, 0.0, 0.0, 540.0), r"step size = -0.001 s is out of range"),
    ],
)
def test_bad_step_raises_and_leaves_state(args, match):
    plant = SixDofPlant()
    before = plant.get_state()
    with pytest.raises(ValueError, match=match):  # SixDofParameterError is a ValueError
        plant.step(*args)
    assert plant.get_state() == before


def test_non_finite_state_raises_divergence_and_keeps_the_last_state():
    from auvcosim.models.errors import DivergenceError

    plant = SixDofPlant()  # RK4 at h = 1 s is far outside the roll pole's stability region
    with pytest.raises(sixdof.SixDofDivergenceError, match="became non-finite") as info:
        for k in range(100):
            last = plant.get_state()
            plant.step(float(k), 1.0, 0.1, 0.1, 0.1, 540.0)
    assert isinstance(info.value, DivergenceError) and isinstance(info.value, SixDofParameterError)
    assert plant.get_state() == last


# ------------------------------------------------------------------------------------ the FMU


def test_model_description_units_and_no_feedthrough(unz):
    md = read_model_description(unz)
    assert md.outputs and all(o.dependencies == [] for o in md.outputs)
    names = [o.variable.name for o in md.outputs]
    assert names == list(OUTS)
    var = {v.name: v for v in md.modelVariables}
    for n in ("psi", "theta", "phi", "alpha", "beta", "psi0", "phi0", "delta_e"):
        assert var[n].unit == "rad" and var[n].displayUnit == "deg", n
    assert var["wz"].unit == "rad/s" and var["wz"].displayUnit == "deg/s"
    assert var["T"].unit == "N" and float(var["T"].start) == 540.0
    assert var["J_y"].unit == "kg.m2" and var["rho"].unit == "kg/m3"
    assert var["g"].unit == "m/s2" and var["M_xp"].unit == "N.m" and var["lambda26"].unit == "kg.m"
    fields = set(SixDofParams.__dataclass_fields__)
    params = {v.name for v in md.modelVariables if v.causality == "parameter"}
    assert fields <= params
    assert params - fields == {n + "0" for n in sixdof.STATE_NAMES} | {"n_substeps", "on_surface"}


def test_fmu_equals_model(unz):
    p = dataclasses.replace(SixDofParams(), y_c=-0.02, m_x_delta_r=0.01)
    x0 = [1.0, -25.0, 0.5, 0.1, 0.05, -0.03, 8.0, 0.1, -0.05, 0.02, 0.01, -0.02]
    params = {"y_c": -0.02, "m_x_delta_r": 0.01, "n_substeps": 2}
    params.update({n + "0": v for n, v in zip(sixdof.STATE_NAMES, x0)})
    inst = Instance(unz, params=params)
    inst.exit_init()
    model = SixDofPlant(p, x0, substeps=2)
    worst = 0.0
    for k in range(500):
        t, u = _inputs(k)
        for n, v in zip(sixdof.INPUT_NAMES, u):
            inst.set(n, v)
        got = inst.get(list(OUTS))
        ref = model.outputs()
        worst = max(worst, max(abs(a - ref[n]) for a, n in zip(got, OUTS)))
        inst.step(t, H_STEP)
        model.step(t, H_STEP, *u)
    inst.free()
    assert model.outputs()["depth"] < 25.0 - 0.1  # the run went somewhere
    assert worst <= 1e-12


def test_fmu_outputs_after_initialization_are_the_initial_state(unz):
    inst = Instance(unz)
    inst.exit_init()
    got = dict(zip(OUTS, inst.get(list(OUTS))))
    inst.free()
    assert got == SixDofPlant().outputs()


def test_fmu_state_round_trip_continues_bit_identically(unz):
    inst = Instance(unz, params={"n_substeps": 2})
    inst.exit_init()
    for k in range(100):
        t, u = _inputs(k)
        for n, v in zip(sixdof.INPUT_NAMES, u):
            inst.set(n, v)
        inst.step(t, H_STEP)

    def continue_run():
        out = []
        for k in range(100, 300):
            t, u = _inputs(k)
            for n, v in zip(sixdof.INPUT_NAMES, u):
                inst.set(n, v)
            out.append(tuple(inst.get(list(OUTS))))
            inst.step(t, H_STEP)
        return out

    first, second, third = state_round_trip(inst, continue_run)
    inst.free()
    assert first == second == third


@pytest.mark.parametrize(
    "params,match",
    [
        ({"m": -51.6}, r"m = -51.6 kg is out of range: allowed \(0, \+inf\)"),
        ({"lambda22": -1.0}, r"lambda22 = -1.0 kg is out of range: allowed \[0, \+inf\)"),
        (
            {"theta0": math.pi / 2},
            r"theta0 = 1.57\d* rad is out of range: allowed \(-pi/2, pi/2\) rad, away from the Euler-angle singularity",
        ),
        ({"lambda26": 1e3}, r"makes the \(v_y, omega_z\) mass matrix singular"),
    ],
)
def test_bad_parameter_gives_message_and_discard(unz, capsys, params, match):
    inst = Instance(unz, params=params)
    with pytest.raises(FMICallException) as info:
        inst.exit_init()  # the model refuses the parameter: the C layer answers fmi2Error
    assert info.value.status == 3
    assert re.search("ERROR.*" + match, capsys.readouterr().out)
    with pytest.raises(FMICallException) as info:
        inst.step(0.0, H_STEP)
    assert info.value.status == 2  # fmi2Discard on every step of the unusable instance
    inst.free()
    assert re.search(match, capsys.readouterr().out)
    ok = Instance(unz)  # a later instance works normally
    ok.exit_init()
    ok.step(0.0, H_STEP)
    ok.free()


@pytest.mark.parametrize("var", ["delta_e", "T"])
@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_input_gives_discard_and_message(unz, capsys, var, bad):
    inst = Instance(unz)
    inst.exit_init()
    inst.step(0.0, H_STEP)
    before = inst.get(list(OUTS))
    inst.set(var, bad)
    with pytest.raises(FMICallException) as info:
        inst.step(H_STEP, H_STEP)
    assert info.value.status == 2
    inst.set(var, 540.0 if var == "T" else 0.0)
    assert inst.get(list(OUTS)) == before  # state unchanged: the importer may retry
    inst.step(H_STEP, H_STEP)
    inst.free()
    assert f"input {var} = {bad!r}" in capsys.readouterr().out


def test_euler_singularity_during_a_step_gives_discard(unz, capsys):
    inst = Instance(unz, params={"theta0": math.pi / 2 - 1e-10, "wz0": 1.0})
    with pytest.raises(FMICallException) as info:
        inst.exit_init()  # so close to the singularity, theta0 itself is refused (fmi2Error)
    assert info.value.status == 3
    with pytest.raises(FMICallException) as info:
        inst.step(0.0, 0.01)
    assert info.value.status == 2
    inst.free()
    assert "Euler-angle singularity" in capsys.readouterr().out


# ------------------------------------------------------------------------ the free surface

NEAR_SURFACE = {"y0": -0.02, "vy0": 1.0}  # 2 cm below the surface, rising at 1 m/s


def _near_surface_state():
    x = SixDofPlant.section6_state(SixDofParams())
    x[Y], x[sixdof.VY] = NEAR_SURFACE["y0"], NEAR_SURFACE["vy0"]
    return x


def test_surface_flag_mode_keeps_running_and_flags():
    plant = SixDofPlant(x0=_near_surface_state())
    assert plant.outputs()["surfaced"] == 0.0 and plant.surfaced_at is None
    for k in range(100):
        plant.step(k * H_STEP, H_STEP, 0.0, 0.0, 0.0, 540.0)
    assert plant.surfaced_at is not None and 0.0 < plant.surfaced_at < 0.05
    assert plant.outputs()["surfaced"] == 1.0 and plant.outputs()["depth"] < 0.0
    first = plant.surfaced_at
    restored = SixDofPlant(x0=_near_surface_state())
    restored.set_state(plant.get_state())
    assert restored.surfaced_at == first  # part of the state


def test_surface_stop_mode_refuses_the_step_that_surfaces_and_keeps_the_state():
    plant = SixDofPlant(x0=_near_surface_state(), on_surface=sixdof.SURFACE_STOP)
    k = 0
    with pytest.raises(sixdof.SixDofSurfaceError, match="free surface .* step not taken"):
        while True:
            before = list(plant.x)
            plant.step(k * H_STEP, H_STEP, 0.0, 0.0, 0.0, 540.0)
            k += 1
    assert plant.x == before and before[Y] < 0.0  # the last state below the surface
    with pytest.raises(SixDofParameterError, match="on_surface = 2 is not allowed"):
        SixDofPlant(on_surface=2)


def test_fmu_at_the_surface_warns_once_by_default(unz, capsys):
    inst = Instance(unz, params=NEAR_SURFACE)
    inst.exit_init()
    flags = []
    for k in range(100):
        inst.step(k * H_STEP, H_STEP)
        flags.append(inst.get(["surfaced"])[0])
    inst.free()
    out = capsys.readouterr().out
    assert out.count("reached the free surface") == 1 and "outside its validity" in out
    assert flags[0] == 0.0 and flags[-1] == 1.0


def test_fmu_at_the_surface_stops_with_discard_when_asked(unz, capsys):
    inst = Instance(unz, params=dict(NEAR_SURFACE, on_surface=1))
    inst.exit_init()
    with pytest.raises(FMICallException) as info:
        for k in range(100):
            inst.step(k * H_STEP, H_STEP)
    assert info.value.status == 2  # fmi2Discard
    assert inst.get(["depth"])[0] > 0.0  # the state stayed below the surface
    inst.free()
    assert "no free surface (on_surface = 1: stop); step not taken" in capsys.readouterr().out
