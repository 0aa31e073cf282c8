"""Back-to-back tests: the C heading plant (native/models/heading.c) against the Python model
(auvcosim.models.heading), bit for bit.

(a) the Section 5 closed loop of every parameter variant, driven by the Python models: the C plant
    gets the very inputs the Python plant gets at every step and must give the same outputs;
(b) property-based: random parameters, initial states, inputs, fixed and variable step sizes;
(c) every refusal: the C check refuses exactly what the Python check refuses, with the same message.

A difference is reported with the first differing variable, the step and both values as hex floats.
"""

import ctypes
import math

import pytest
from native_ctypes import (
    HEADING_OUTPUTS,
    HEADING_PARAMS,
    CPlant,
    HeadingModelC,
    HeadingParamsC,
    HeadingStateC,
    assert_same,
    c_default_params,
    hexes,
    python_plant,
    python_refusal,
    refused_alike,
    section5_params,
)

from auvcosim.models import params as P
from auvcosim.models.actuator import Actuator, ActuatorParams
from auvcosim.models.controller import Controller, ControllerParams
from auvcosim.models.errors import DivergenceError, ParameterError
from auvcosim.models.heading import HeadingParams, disturbance

try:
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st
except ImportError:  # the property-based tests need hypothesis (pip install hypothesis)
    given = None

OUTPUTS = HEADING_OUTPUTS


def test_struct_layout_matches_the_header(lib):
    assert ctypes.sizeof(HeadingModelC) == lib.heading_model_size()


def test_default_params_are_the_python_defaults(lib):
    p = c_default_params(lib, "heading", HeadingParamsC)
    py = HeadingParams()
    for name in HEADING_PARAMS:
        assert float(getattr(p, name)).hex() == float(getattr(py, name)).hex(), name
    assert (p.psi0, p.w0, p.beta0, p.n_substeps) == (0.0, 0.0, 0.0, 1)


def run_section5(lib, reading, law, mode, switching, horizon, substeps=None):
    """The Section 5 loop of auvcosim.monolithic with Python models; the C plant shadows the Python one."""
    prm = section5_params(reading, law, mode, switching)
    pv = dict(prm["plant"])
    if substeps is not None:
        pv["n_substeps"] = substeps
    plant, cplant = python_plant(pv), CPlant(lib, pv)
    assert cplant.rc == 0, cplant.message
    act = Actuator(ActuatorParams(**prm["actuator"]))
    ctrl = Controller(ControllerParams(**prm["controller"]))
    act.initialize(0.0, 0.0, 0.0)
    h = P.SAMPLE_PERIOD
    n_steps = int(round(horizon / h))
    py_vals, c_vals = [], []
    delta = du = 0.0
    for k in range(n_steps + 1):
        t = k * h
        y = plant.outputs()
        py_vals += (y["psi"], y["w"], y["beta"], y["d"])
        c_vals += cplant.outputs()
        if k == n_steps:
            break
        inputs = (y["psi"], y["w"], y["beta"], delta, du, 0.0)
        u = ctrl.output_values(inputs)[0]
        aout = act.output_values(u, 0.0, 0.0)
        delta, du = aout[4], aout[7]
        inputs = (y["psi"], y["w"], y["beta"], delta, du, 0.0)
        plant.step(t, h, delta, 0.0)
        assert cplant.step(t, h, delta, 0.0) == (0, "")
        try:
            ctrl.step(t, h, inputs)
        except DivergenceError:  # U1-asmc-do-literal-bl: the law as printed diverges within 10 ms
            py_vals += plant.outputs().values()
            c_vals += cplant.outputs()
            break
        act.step(t, h, u, 0.0, 0.0)
    assert_same(OUTPUTS, c_vals, py_vals, f"Section 5 {P.variant_name(reading, law, mode, switching)}")
    return py_vals


@pytest.mark.parametrize("name,reading,law,mode,switching", P.variants(), ids=[v[0] for v in P.variants()])
def test_section5_every_variant_5s(lib, name, reading, law, mode, switching):
    vals = run_section5(lib, reading, law, mode, switching, horizon=5.0)
    assert len(vals) == 4 * 5001 or name == "U1-asmc-do-literal-bl"


@pytest.mark.parametrize("variant", ["C-asmc-do-aw-robust-bl", "U1-asmc-do-aw-literal-bl"])
def test_section5_full_horizon(lib, variant):
    v = next(v for v in P.variants() if v[0] == variant)
    vals = run_section5(lib, *v[1:], horizon=P.HORIZON)
    assert len(vals) == 4 * 200001
    assert all(math.isfinite(x) for x in vals[-4:])


def test_section5_with_substeps(lib):
    run_section5(lib, "C", 3, 1, 1, horizon=2.0, substeps=7)


def test_disturbance_function(lib):
    for i in range(-2000, 2000):
        t = i * 0.173
        for scale in (1.0, math.pi / 180.0, -2.5):
            assert lib.heading_disturbance(t, scale).hex() == disturbance(t, scale).hex(), (t, scale)


def test_messages_print_numbers_as_python_repr(lib):
    """Every power of two (where the shortest decimal that reads back is not the correctly rounded
    one at each length) and the extremes, through the refusal of c3 <= 0."""
    values = [-math.ldexp(1.0, e) for e in range(-1074, 1024)] + [-5e-324, -1.7976931348623157e308, -0.1, -1e16]
    values += [-1e-5, -1e-4, -123456789012345.6, -1234567890123456.7, -0.0, 0.0]
    for v in values:
        assert CPlant(lib, {"c3": v}).message == f"c3 = {v!r} 1/s2 is out of range: allowed (0.0, +inf) 1/s2"


@pytest.mark.parametrize("disturbance_on", [False, True])
@pytest.mark.parametrize("t,h", [(0.0, math.inf), (math.nan, 1e-3), (math.inf, 1e-3), (1e308, 1e308)])
def test_steps_that_end_nowhere(lib, t, h, disturbance_on):
    """An infinite h passes Python's check (``not h > 0.0``), t is not checked: without d(t) both twins
    step and give the same (NaN) numbers; with d(t) at an infinite time math.sin raises ValueError
    ("math domain error") in Python and C returns AUV_E_INTERNAL with that message, the state unchanged."""
    values = dict(section5_plant(), disturbance=disturbance_on)
    py, c = python_plant(values), CPlant(lib, values)
    x0 = list(c.m.s.x)
    rc = c.step(t, h, 0.01, 0.0)
    try:
        py.step(t, h, 0.01, 0.0)
    except ValueError as exc:
        assert not isinstance(exc, ParameterError)
        assert rc == (3, f"ValueError: {exc}")
        assert list(c.m.s.x) == x0 == py.x and c.m.s.t == py.t == 0.0
        return
    assert rc == (0, "")
    py_out = list(py.outputs().values()) if not (disturbance_on and math.isinf(py.t)) else None
    c_out = c.outputs()
    if py_out is None:
        assert c_out == (3, "ValueError: math domain error")
    else:
        assert_same(OUTPUTS, c_out, py_out, f"step from {t!r} over {h!r}")
    assert_same(["t"], [c.m.s.t], [py.t], f"step from {t!r} over {h!r}")


def test_state_copy_saves_and_restores(lib):
    """heading_state is the FMU state: a copy taken mid-run, put back, continues as Python's restore."""
    values = dict(section5_plant(), n_substeps=3)
    py, c = python_plant(values), CPlant(lib, values)

    def run(k0, k1):
        py_vals, c_vals = [], []
        for k in range(k0, k1):
            py.step(k * 1e-2, 1e-2, 0.05 * math.sin(0.1 * k), 0.01)
            c.step(k * 1e-2, 1e-2, 0.05 * math.sin(0.1 * k), 0.01)
            py_vals += py.outputs().values()
            c_vals += c.outputs()
        return py_vals, c_vals

    run(0, 30)
    py_saved, c_saved = py.get_state(), HeadingStateC.from_buffer_copy(c.m.s)
    first = run(30, 80)
    py.set_state(py_saved)
    c.m.s = c_saved
    again = run(30, 80)
    assert_same(OUTPUTS, again[1], first[0], "after restore, against the Python run before it")
    assert_same(OUTPUTS, again[1], again[0], "after restore")


# -- refusals --------------------------------------------------------------------------------------
def assert_same_refusal(lib, values, t0=0.0):
    return refused_alike(CPlant(lib, values, t0), python_refusal(python_plant, values, t0))


def section5_plant():
    return dict(P.plant_params("C"))


BAD_FLOATS = (math.nan, math.inf, -math.inf)


@pytest.mark.parametrize("name", ["c1", "c2", "c3", "c4", "c5", "c6", "disturbance_scale", "psi0", "w0", "beta0"])
@pytest.mark.parametrize("bad", BAD_FLOATS)
def test_every_non_finite_parameter_refused_with_its_name(lib, name, bad):
    values = section5_plant()
    values[name] = bad
    py = assert_same_refusal(lib, values)
    assert py is not None and py.startswith(f"{name} = ")


@pytest.mark.parametrize("c3", [0.0, -0.0, -1e-300, -5.0, 5e-324])
def test_c3_must_be_positive(lib, c3):
    values = section5_plant()
    values["c3"] = c3
    py = assert_same_refusal(lib, values)
    assert (py is None) == (c3 > 0.0)


@pytest.mark.parametrize("n", [-1, 0, 1, 2, 100000, 100001, 2**31 - 1])
def test_n_substeps_range(lib, n):
    values = section5_plant()
    values["n_substeps"] = n
    py = assert_same_refusal(lib, values)
    assert (py is None) == (1 <= n <= 100000)


@pytest.mark.parametrize("t0", [math.nan, math.inf, -math.inf])
def test_start_time_refused(lib, t0):
    py = assert_same_refusal(lib, section5_plant(), t0)
    assert py is not None and py.startswith("t0 = ")


@pytest.mark.parametrize(
    "h,delta_r,d_in",
    [
        (0.0, 0.0, 0.0),
        (-0.0, 0.0, 0.0),
        (-1e-3, 0.0, 0.0),
        (math.nan, 0.0, 0.0),
        (-math.inf, 0.0, 0.0),
        (1e-3, math.nan, 0.0),
        (1e-3, 0.0, math.inf),
        (1e-3, -math.inf, math.nan),
    ],
)
def test_step_refusals_change_nothing(lib, h, delta_r, d_in):
    values = section5_plant()
    py, c = python_plant(values), CPlant(lib, values)
    py.step(0.0, 1e-3, 0.01, 0.0)
    c.step(0.0, 1e-3, 0.01, 0.0)
    before = c.outputs()
    with pytest.raises(ParameterError) as exc:
        py.step(1e-3, h, delta_r, d_in)
    assert c.step(1e-3, h, delta_r, d_in) == (1, str(exc.value))
    assert hexes(c.outputs()) == hexes(before)
    assert hexes(c.outputs()) == hexes(py.outputs().values())


# -- property-based --------------------------------------------------------------------------------
if given is not None:
    SETTINGS = settings(
        max_examples=200, deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow]
    )
    coef = st.floats(-50.0, 50.0, allow_nan=False)
    plant_values = st.fixed_dictionaries(
        {
            "c1": coef,
            "c2": coef,
            "c3": st.floats(1e-3, 500.0),
            "c4": coef,
            "c5": coef,
            "c6": coef,
            "disturbance": st.booleans(),
            "disturbance_scale": st.floats(-10.0, 10.0),
            "psi0": st.floats(-4.0, 4.0),
            "w0": st.floats(-2.0, 2.0),
            "beta0": st.floats(-1.0, 1.0),
            "n_substeps": st.integers(1, 12),
        }
    )
    step_inputs = st.tuples(st.floats(-0.3, 0.3), st.floats(-5.0, 5.0))

    @SETTINGS
    @given(
        values=plant_values,
        t0=st.floats(-1e3, 1e3),
        h=st.floats(1e-5, 0.2),
        inputs=st.lists(step_inputs, min_size=1, max_size=60),
    )
    def test_random_fixed_step(lib, values, t0, h, inputs):
        check_trajectory(lib, values, t0, [(h, *u) for u in inputs])

    @SETTINGS
    @given(
        values=plant_values,
        t0=st.floats(-1e3, 1e3),
        steps=st.lists(st.tuples(st.floats(1e-6, 0.5), st.floats(-0.3, 0.3), st.floats(-5.0, 5.0)), max_size=60),
    )
    def test_random_variable_step(lib, values, t0, steps):
        check_trajectory(lib, values, t0, steps)

    @SETTINGS
    @given(
        values=st.fixed_dictionaries(
            {
                name: st.one_of(
                    st.floats(),
                    st.sampled_from([0.0, -0.0, 5e-324, -5e-324, 1e308, math.pi, -1.5]),
                )
                for name in ("c1", "c2", "c3", "c4", "c5", "c6", "disturbance_scale", "psi0", "w0", "beta0")
            }
        ),
        n=st.integers(-3, 100003),
        dist_on=st.booleans(),
        t0=st.one_of(st.floats(), st.just(0.0)),
    )
    def test_random_refusals(lib, values, n, dist_on, t0):
        values = dict(values, n_substeps=n, disturbance=dist_on)
        assert_same_refusal(lib, values, t0)

    @SETTINGS
    @given(value=st.floats(max_value=0.0) | st.floats())
    def test_random_repr_in_messages(lib, value):
        """Any float as c3: refused (c3 <= 0, non-finite) with Python's message, repr() of the value in it."""
        assert (assert_same_refusal(lib, dict(section5_plant(), c3=value)) is None) == (0.0 < value < math.inf)

else:

    def test_property_based_needs_hypothesis():
        pytest.skip("hypothesis is not installed (pip install hypothesis)")


def check_trajectory(lib, values, t0, steps):
    py, c = python_plant(values, t0), CPlant(lib, values, t0)
    assert c.rc == 0, c.message
    py_vals, c_vals = list(py.outputs().values()), c.outputs()
    t = t0
    for h, delta_r, d_in in steps:
        py.step(t, h, delta_r, d_in)
        assert c.step(t, h, delta_r, d_in) == (0, "")
        py_vals += py.outputs().values()
        c_vals += c.outputs()
        t = t + h
    assert_same(OUTPUTS, c_vals, py_vals, f"random plant {values}, t0 = {t0!r}")
