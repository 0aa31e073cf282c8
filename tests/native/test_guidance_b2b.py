"""Back-to-back: the native climb guidance (models/guidance.c) against the pure model (models/guidance.py
with the sample-and-hold of models/sampling.py), bit for bit: every output before and after every
step, the clock state, every refusal with the same message.

The 7 climb parameter sets over the whole horizon are in test_sixdof_b2b.py (one loop compares the plant
and the guidance together).
"""

import ctypes
import dataclasses
import math

import pytest
from native_ctypes import (
    GUIDANCE_PARAM_TYPES,
    MSG,
    GuidanceParams,
    assert_same,
    assert_same_guidance_state,
    bind,
    c_guidance,
    guidance_outputs,
    guidance_step,
)

from auvcosim.models import guidance as G
from auvcosim.models.errors import ParameterError

try:
    from hypothesis import given, settings
    from hypothesis import strategies as st
except ImportError:  # pragma: no cover - hypothesis is a test dependency
    st = None

needs_hypothesis = pytest.mark.skipif(st is None, reason="hypothesis is not installed")
NAN, INF = math.nan, math.inf
NAMES = tuple(GUIDANCE_PARAM_TYPES)


@pytest.fixture(scope="module")
def lib(native_lib):
    if not hasattr(native_lib, "guidance_init"):
        pytest.skip("the native library has no climb guidance")
    return bind(native_lib)


def test_default_parameters_are_the_python_defaults(lib):
    p = GuidanceParams()
    lib.guidance_default_params(ctypes.byref(p))
    py = G.GuidanceParams()
    assert_same(NAMES, [getattr(p, n) for n in NAMES], [getattr(py, n) for n in NAMES], "defaults")
    assert [type(getattr(py, n)) for n in NAMES] == [
        int if t is ctypes.c_int else float for t in GUIDANCE_PARAM_TYPES.values()
    ]


def _run(lib, p, t0, steps, where=""):
    """Step the C and the Python guidance through ``steps`` = [(h, inputs)], comparing the outputs before
    and after each step (at the inputs of the step) and the clock state after it."""
    gd = G.ClimbGuidance(p, t0=t0)
    rc, msg, g = c_guidance(lib, p, t0)
    assert rc == 0, msg
    t = t0
    for k, (h, inputs) in enumerate(steps):
        at = f"{where}step {k} (t = {t!r} s, h = {h!r} s)"
        assert_same(G.OUTPUT_NAMES, guidance_outputs(lib, g, inputs), gd.output_values(inputs), at + ", outputs")
        gd.step(t, h, inputs)
        rc, msg = guidance_step(lib, g, t, h, inputs)
        assert rc == 0, f"{at}: {msg}"
        assert_same_guidance_state(g, gd, at + ", state")
        assert_same(G.OUTPUT_NAMES, guidance_outputs(lib, g, inputs), gd.output_values(inputs), at + ", outputs after")
        t = gd.t
    return gd, g


def _inputs(k):
    """Inputs varying with the step index k (not on any grid): y, y_dot, omega_z, phi, omega_x, theta, u's."""
    s = math.sin(0.37 * k)
    return [-30.0 + 0.3 * s, 0.05 * math.cos(k), 0.01 * s, -0.03 * s, 0.02 * math.cos(0.5 * k), 0.1 * s, 0.07 * s, -s]


@pytest.mark.parametrize("h", [1e-3, 0.01, 0.1, 0.03, 0.25])
def test_section6_run_over_the_climb_horizon(lib, h):
    """Default parameters, 15 s with synthetic inputs: the depth law, the switch at 4 s, the hold."""
    n = int(round(15.0 / h))
    gd, _ = _run(lib, G.GuidanceParams(), 0.0, [(h, _inputs(k)) for k in range(n)])
    assert gd.held[-1] == 1.0  # the run reached the climb phase


@pytest.mark.parametrize(
    "kw",
    [
        {"pre_switch_setpoint": G.SETPOINT_THETA_D},
        {"depth_law_sign": 1, "roll_law_sign": 1},
        {"t_switch": 0.35, "sample_period": 0.07},
        {"t_switch": -1.0},
        {"sample_period": 1e-3},
    ],
)
def test_variants_bit_for_bit(lib, kw):
    _run(lib, G.GuidanceParams(**kw), 0.0, [(2e-3, _inputs(k)) for k in range(3000)])


def test_state_copy_restores_the_run(lib):
    """The clock state is a plain struct: a copy taken mid-run and put back continues bit-identically."""
    p = G.GuidanceParams()
    _, _, g = c_guidance(lib, p)
    for k in range(37):
        guidance_step(lib, g, k * 0.01, 0.01, _inputs(k))
    saved = type(g.s).from_buffer_copy(g.s)
    runs = []
    for _ in range(2):
        g.s = type(g.s).from_buffer_copy(saved)
        outs = []
        for k in range(37, 80):
            guidance_step(lib, g, k * 0.01, 0.01, _inputs(k))
            outs.append(guidance_outputs(lib, g, _inputs(k)))
        runs.append(outs)
    assert runs[0] == runs[1]


# -- every refusal ---------------------------------------------------------------------------------

BAD = {
    "sample_period": [0.0, -0.0, -0.1, NAN, INF, -INF],
    "t_switch": [NAN, INF, -INF],
    **{n: [NAN, INF, -INF] for n in ("y_d", "theta_d", "psi_d", "k_y", "k_ydot", "k_wz", "k_phi", "k_wx")},
    "theta_d": [math.pi / 2, -math.pi / 2, 2.0, -7.0, NAN],
    "depth_law_sign": [0, 2, -2],
    "roll_law_sign": [0, 3, -5],
    "pre_switch_setpoint": [2, -1, 7],
}


def _py_error(fn):
    try:
        fn()
    except ParameterError as exc:
        return str(exc)
    return None


@pytest.mark.parametrize("field, value", [(f, v) for f, vs in BAD.items() for v in vs])
def test_each_bad_parameter_is_refused_with_the_same_message(lib, field, value):
    p = dataclasses.replace(G.GuidanceParams(), **{field: value})
    expected = _py_error(lambda: G.ClimbGuidance(p))
    assert expected is not None and expected.startswith(f"{field} = ")
    assert c_guidance(lib, p)[:2] == (-1, expected)


def test_the_first_problem_is_named_in_the_python_order(lib):
    p = dataclasses.replace(G.GuidanceParams(), k_wx=NAN, theta_d=3.0, roll_law_sign=0, t_switch=INF)
    expected = _py_error(lambda: G.ClimbGuidance(p))
    assert expected.startswith("t_switch") and c_guidance(lib, p)[:2] == (-1, expected)


@pytest.mark.parametrize("t0", [NAN, INF, -INF])
def test_bad_start_time_is_refused_with_the_same_message(lib, t0):
    expected = _py_error(lambda: G.ClimbGuidance(G.GuidanceParams(), t0=t0))
    assert c_guidance(lib, G.GuidanceParams(), t0)[:2] == (-1, expected)


@pytest.mark.parametrize("h", [0.0, -0.0, -0.1, NAN, -INF])
def test_bad_step_size_is_refused_with_the_same_message(lib, h):
    gd = G.ClimbGuidance()
    _, _, g = c_guidance(lib, G.GuidanceParams())
    expected = _py_error(lambda: gd.step(0.0, h, _inputs(1)))
    assert guidance_step(lib, g, 0.0, h, _inputs(1)) == (-1, expected)
    assert_same_guidance_state(g, gd, "after the refused step")


@pytest.mark.parametrize("index, value", [(i, v) for i in range(len(G.INPUT_NAMES)) for v in (NAN, INF, -INF)])
def test_non_finite_input_is_refused_with_the_same_message(lib, index, value):
    gd = G.ClimbGuidance()
    _, _, g = c_guidance(lib, G.GuidanceParams())
    inputs = _inputs(3)
    inputs[index] = value
    expected = _py_error(lambda: gd.step(0.0, 0.1, inputs))
    assert expected.startswith(G.INPUT_NAMES[index] + " = ")
    assert guidance_step(lib, g, 0.0, 0.1, inputs) == (-1, expected)


@pytest.mark.parametrize("t, h", [(0.0, INF), (NAN, 0.1), (INF, 0.1), (1e308, 1e308)])
def test_step_that_never_ends_is_refused(lib, t, h):
    """The Python model accepts these and its sample loop never ends; the C model refuses them."""
    _, _, g = c_guidance(lib, G.GuidanceParams())
    before = bytes(g.s)
    rc, msg = guidance_step(lib, g, t, h, _inputs(0))
    assert rc == -1 and msg == f"step from t = {t!r} s by h = {h!r} s does not end at a finite time: refused"
    assert bytes(g.s) == before


def test_minus_infinity_start_of_a_step_is_accepted_like_python(lib):
    gd = G.ClimbGuidance()
    _, _, g = c_guidance(lib, G.GuidanceParams())
    gd.step(-INF, 0.1, _inputs(0))
    assert guidance_step(lib, g, -INF, 0.1, _inputs(0)) == (0, "")
    assert_same_guidance_state(g, gd, "after the step")


# -- property-based ----------------------------------------------------------------------------------

if st is not None:
    finite = st.floats(-1e3, 1e3)

    @st.composite
    def parameter_sets(draw):
        return G.GuidanceParams(
            t_switch=draw(st.floats(-1.0, 3.0)),
            y_d=draw(st.floats(-100.0, 0.0)),
            theta_d=draw(st.floats(-1.5, 1.5)),
            psi_d=draw(st.floats(-math.pi, math.pi)),
            k_y=draw(st.floats(-2.0, 2.0)),
            k_ydot=draw(st.floats(-2.0, 2.0)),
            k_wz=draw(st.floats(-2.0, 2.0)),
            depth_law_sign=draw(st.sampled_from([1, -1])),
            k_phi=draw(st.floats(-2.0, 2.0)),
            k_wx=draw(st.floats(-2.0, 2.0)),
            roll_law_sign=draw(st.sampled_from([1, -1])),
            pre_switch_setpoint=draw(st.sampled_from([0, 1])),
            sample_period=draw(st.sampled_from([0.1, 0.05, 0.01, 0.03, 0.07, 1e-3]) | st.floats(1e-3, 0.5)),
        )

    @needs_hypothesis
    @settings(max_examples=200, deadline=None, derandomize=True)
    @given(
        p=parameter_sets(),
        t0=st.floats(-5.0, 5.0) | st.just(0.0),
        fixed=st.booleans(),
        data=st.data(),
    )
    def test_random_runs_bit_for_bit(lib, p, t0, fixed, data):
        """Fixed steps (the sample period divided by 1..5, or 1 ms) and variable ones (random, and steps that
        end within the tolerance of a sample instant), inputs changing at every step."""
        n = data.draw(st.integers(1, 60))
        inputs = data.draw(st.lists(st.lists(finite, min_size=8, max_size=8), min_size=n, max_size=n))
        if fixed:
            h = data.draw(st.sampled_from([p.sample_period / d for d in (1, 2, 3, 4, 5)] + [1e-3]))
            steps = [(h, u) for u in inputs]
        else:
            hs = data.draw(
                st.lists(
                    st.floats(1e-6, 0.3) | st.sampled_from([p.sample_period, p.sample_period * (1 - 1e-7)]),
                    min_size=n,
                    max_size=n,
                )
            )
            steps = list(zip(hs, inputs))
        _run(lib, p, t0, steps)

    @needs_hypothesis
    @settings(max_examples=300, deadline=None, derandomize=True)
    @given(
        field=st.sampled_from(NAMES),
        real=st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([0.0, -0.0, math.pi / 2, -math.pi / 2]),
        integer=st.integers(-3, 3),
    )
    def test_random_parameter_refusals_like_python(lib, field, real, integer):
        value = integer if GUIDANCE_PARAM_TYPES[field] is ctypes.c_int else real
        p = dataclasses.replace(G.GuidanceParams(), **{field: value})
        expected = _py_error(lambda: G.ClimbGuidance(p))
        msg = ctypes.create_string_buffer(MSG)
        rc = lib.guidance_check_params(ctypes.byref(GuidanceParams(**{n: getattr(p, n) for n in NAMES})), msg, MSG)
        assert (rc, msg.value.decode()) == ((0, "") if expected is None else (-1, expected))
