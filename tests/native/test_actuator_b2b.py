"""Back-to-back tests: the C rudder actuator (native/models/actuator.c) against the Python model
(auvcosim.models.actuator), bit for bit.

(a) the Section 5 closed loop of every parameter variant, driven by the Python models: the C
    actuator gets the very commands the Python actuator gets at every step and must give the same
    ten outputs;
(b) property-based: random layouts, allocations, dead-zones, stops, servo lag and rate limit,
    commands beyond the stops, fixed and variable step sizes;
(c) every refusal: the C check refuses exactly what the Python check refuses, with the same message.

A difference is reported with the first differing variable, the step and both values as hex floats.
"""

import ctypes
import math

import pytest
from native_ctypes import (
    ACTUATOR_PARAMS,
    ActuatorModelC,
    ActuatorParamsC,
    ActuatorStateC,
    CActuator,
    assert_same,
    c_default_params,
    python_plant,
    python_refusal,
    refused_alike,
    section5_params,
)

from auvcosim.models import params as P
from auvcosim.models.actuator import Actuator, ActuatorParams
from auvcosim.models.controller import Controller, ControllerParams
from auvcosim.models.errors import DivergenceError, ParameterError

try:
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st
except ImportError:  # the property-based tests need hypothesis (pip install hypothesis)
    given = None

OUTPUTS = Actuator.OUTPUT_NAMES
PARAMS = ACTUATOR_PARAMS


def test_struct_layout_matches_the_header(lib):
    assert ctypes.sizeof(ActuatorModelC) == lib.actuator_model_size()


def test_default_params_are_the_python_defaults(lib):
    p = c_default_params(lib, "actuator", ActuatorParamsC)
    py = ActuatorParams()
    for name in PARAMS:
        assert float(getattr(p, name)).hex() == float(getattr(py, name)).hex(), name


@pytest.mark.parametrize("layout", [0, 1])
def test_mixing_matrices_are_the_python_ones(lib, layout):
    c, py = CActuator(lib, {"layout": layout}), Actuator(ActuatorParams(layout=layout))
    assert [list(r) for r in c.m.m] == [list(r) for r in py._m]
    assert [list(r) for r in c.m.pinv] == [list(r) for r in py._pinv]


def run_section5(lib, reading, law, mode, switching, horizon):
    """The Section 5 loop of auvcosim.monolithic with Python models; the C actuator shadows the Python one."""
    prm = section5_params(reading, law, mode, switching)
    plant = python_plant(prm["plant"])
    act, cact = Actuator(ActuatorParams(**prm["actuator"])), CActuator(lib, prm["actuator"])
    assert cact.rc == 0, cact.message
    ctrl = Controller(ControllerParams(**prm["controller"]))
    act.initialize(0.0, 0.0, 0.0)
    cact.initialize(0.0, 0.0, 0.0)
    h = P.SAMPLE_PERIOD
    n_steps = int(round(horizon / h))
    py_vals, c_vals = [], []
    delta = du = 0.0
    for k in range(n_steps):
        t = k * h
        y = plant.outputs()
        inputs = (y["psi"], y["w"], y["beta"], delta, du, 0.0)
        u = ctrl.output_values(inputs)[0]
        aout = act.output_values(u, 0.0, 0.0)
        py_vals += aout
        c_vals += cact.output_values(u, 0.0, 0.0)
        delta, du = aout[4], aout[7]
        inputs = (y["psi"], y["w"], y["beta"], delta, du, 0.0)
        plant.step(t, h, delta, 0.0)
        try:
            ctrl.step(t, h, inputs)
        except DivergenceError:  # U1-asmc-do-literal-bl: the law as printed diverges within 10 ms
            break
        act.step(t, h, u, 0.0, 0.0)
        assert cact.step(t, h, u, 0.0, 0.0) == (0, "")
    assert_same(OUTPUTS, c_vals, py_vals, f"Section 5 {P.variant_name(reading, law, mode, switching)}")
    return py_vals


@pytest.mark.parametrize("name,reading,law,mode,switching", P.variants(), ids=[v[0] for v in P.variants()])
def test_section5_every_variant_5s(lib, name, reading, law, mode, switching):
    vals = run_section5(lib, reading, law, mode, switching, horizon=5.0)
    assert len(vals) == 10 * 5000 or name == "U1-asmc-do-literal-bl"


def test_section5_full_horizon(lib):
    vals = run_section5(lib, "C", 3, 1, 1, horizon=P.HORIZON)
    assert len(vals) == 10 * 200000
    # the loop drives the rudder into its stop (12 deg) and through the dead-zone: both are exercised
    assert max(abs(v) for v in vals[0::10]) == pytest.approx(12.0 * math.pi / 180.0, abs=1e-12)
    assert any(v == 0.0 for v in vals[0::10])


def test_state_copy_saves_and_restores(lib):
    """actuator_state is the FMU state: a copy taken mid-run, put back, continues as Python's restore."""
    values = {"layout": 1, "allocation": 1, "tau_servo": 0.03, "rate_max": 2.0}
    py, c = Actuator(ActuatorParams(**values)), CActuator(lib, values)

    def run(k0, k1):
        py_vals, c_vals = [], []
        for k in range(k0, k1):
            cmd = (0.3 * math.sin(0.05 * k), -0.2, 0.1 * math.cos(0.03 * k))
            py_vals += py.output_values(*cmd)
            c_vals += c.output_values(*cmd)
            py.step(k * 2e-3, 2e-3, *cmd)
            c.step(k * 2e-3, 2e-3, *cmd)
        return py_vals, c_vals

    run(0, 40)
    py_saved, c_saved = py.get_state(), ActuatorStateC.from_buffer_copy(c.m.s)
    first = run(40, 90)
    py.set_state(py_saved)
    c.m.s = c_saved
    again = run(40, 90)
    assert_same(OUTPUTS, again[1], first[0], "after restore, against the Python run before it")
    assert_same(OUTPUTS, again[1], again[0], "after restore")


# -- refusals --------------------------------------------------------------------------------------
def assert_same_refusal(lib, values):
    return refused_alike(CActuator(lib, values), python_refusal(lambda: Actuator(ActuatorParams(**values))))


FLOATS = ("m_l", "m_r", "b_l", "b_r", "delta_max", "tau_servo", "rate_max")


@pytest.mark.parametrize("name", FLOATS)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, -1e-300, -0.0, 0.0, math.pi / 2, 1.5707963267948968])
def test_every_float_parameter_bound(lib, name, bad):
    py = assert_same_refusal(lib, {name: bad})
    if py is not None:
        assert py.startswith(f"{name} = ")


@pytest.mark.parametrize("name", ["layout", "allocation"])
@pytest.mark.parametrize("value", [-1, 0, 1, 2, 7])
def test_choices(lib, name, value):
    py = assert_same_refusal(lib, {name: value})
    assert (py is None) == (value in (0, 1))


@pytest.mark.parametrize(
    "h,cmd",
    [(0.0, (0.0, 0.0, 0.0)), (-1.0, (0.0, 0.0, 0.0)), (math.nan, (0.0, 0.0, 0.0)), (1e-3, (0.0, math.inf, 0.0))],
)
@pytest.mark.parametrize("servo", [{}, {"tau_servo": 0.05, "rate_max": 1.0}])
def test_step_refusals_change_nothing(lib, h, cmd, servo):
    py, c = Actuator(ActuatorParams(**servo)), CActuator(lib, servo)
    py.step(0.0, 1e-3, 0.1, 0.0, 0.0)
    c.step(0.0, 1e-3, 0.1, 0.0, 0.0)
    with pytest.raises(ParameterError) as exc:
        py.step(1e-3, h, *cmd)
    assert c.step(1e-3, h, *cmd) == (1, str(exc.value))
    assert [v.hex() for v in c.fins] == [v.hex() for v in py.fins]


# -- property-based --------------------------------------------------------------------------------
if given is not None:
    SETTINGS = settings(
        max_examples=200, deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow]
    )
    angle = st.floats(0.0, math.pi / 2)
    actuator_values = st.fixed_dictionaries(
        {
            "layout": st.sampled_from([0, 1]),
            "allocation": st.sampled_from([0, 1]),
            "m_l": st.floats(1e-3, 5.0),
            "m_r": st.floats(1e-3, 5.0),
            "b_l": angle,
            "b_r": angle,
            "delta_max": st.floats(1e-4, math.pi / 2),
            "tau_servo": st.one_of(st.just(0.0), st.floats(1e-4, 2.0)),
            "rate_max": st.one_of(st.just(0.0), st.floats(1e-3, 20.0)),
        }
    )
    command = st.floats(-2.0, 2.0)
    commands = st.tuples(command, command, command)

    @SETTINGS
    @given(values=actuator_values, init=commands, h=st.floats(1e-5, 0.2), cmds=st.lists(commands, max_size=40))
    def test_random_fixed_step(lib, values, init, h, cmds):
        check_trajectory(lib, values, init, [(h, *c) for c in cmds])

    @SETTINGS
    @given(
        values=actuator_values,
        init=commands,
        steps=st.lists(st.tuples(st.floats(1e-6, 0.5), command, command, command), max_size=40),
    )
    def test_random_variable_step(lib, values, init, steps):
        check_trajectory(lib, values, init, steps)

    @SETTINGS
    @given(
        values=st.fixed_dictionaries(
            {
                name: st.one_of(st.floats(), st.sampled_from([0.0, -0.0, 5e-324, math.pi / 2, 1.5707963267948968, 0.3]))
                for name in FLOATS
            }
        ),
        layout=st.integers(-1, 2),
        allocation=st.integers(-1, 2),
    )
    def test_random_refusals(lib, values, layout, allocation):
        assert_same_refusal(lib, dict(values, layout=layout, allocation=allocation))

else:

    def test_property_based_needs_hypothesis():
        pytest.skip("hypothesis is not installed (pip install hypothesis)")


def check_trajectory(lib, values, init, steps):
    py, c = Actuator(ActuatorParams(**values)), CActuator(lib, values)
    assert c.rc == 0, c.message
    py.initialize(*init)
    c.initialize(*init)
    py_vals, c_vals = list(py.fins), c.fins
    t = 0.0
    for h, *cmd in steps:
        # outputs for the command (feedthrough) and for a probe command, then the servo states after the step
        py_vals += py.output_values(*cmd) + py.output_values(cmd[1], cmd[2], cmd[0])
        c_vals += c.output_values(*cmd) + c.output_values(cmd[1], cmd[2], cmd[0])
        py.step(t, h, *cmd)
        assert c.step(t, h, *cmd) == (0, "")
        py_vals += py.fins
        c_vals += c.fins
        t = t + h
    fins = ["fin1", "fin2", "fin3", "fin4"]
    names = list(OUTPUTS) + [f"{n} (probe command)" for n in OUTPUTS] + [f"{n} state after the step" for n in fins]
    assert_same(fins, c_vals[:4], py_vals[:4], f"initialized actuator {values}")
    assert_same(names, c_vals[4:], py_vals[4:], f"random actuator {values}, initial command {init}")
