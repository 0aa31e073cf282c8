"""Back-to-back tests: the C attitude controller (native/models/controller.c) against the Python
model (auvcosim.models.controller with sampling.py and reference.py), bit for bit.

(a) the Section 5 closed loop of every parameter variant (every law, mode and switching), driven by
    the Python models: the C controller gets the very inputs the Python controller gets at every
    step and must give the same 17 outputs and the same 13 internal states, and diverge where the
    Python law diverges, with the same message;
(b) property-based: random laws, modes, switchings, gains, sample periods, enable times, setpoint
    sources, inputs (signed zeros included), fixed and variable communication steps shorter and
    longer than the sample period, outputs read with other inputs than the step's;
(c) every refusal: the C check refuses exactly what the Python check refuses, with the same message;
    state save/restore mid-run.

A difference is reported with the first differing variable, the step and both values as hex floats.
"""

import ctypes
import math

import pytest
from native_ctypes import (
    CONTROLLER_INT_PARAMS,
    NO,
    NX,
    CController,
    ControllerModelC,
    ControllerParamsC,
    ControllerStateC,
    assert_same,
    c_default_params,
    python_plant,
    python_refusal,
    refused_alike,
    section5_params,
)

from auvcosim.models import controller as C
from auvcosim.models import params as P
from auvcosim.models.actuator import Actuator, ActuatorParams
from auvcosim.models.controller import Controller, ControllerParams
from auvcosim.models.errors import DivergenceError, ParameterError

try:
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st
except ImportError:  # the property-based tests need hypothesis (pip install hypothesis)
    given = None

OUTPUTS = C.OUTPUT_NAMES
STATES = C.STATE_NAMES
NAMES = C.param_names()
INT_PARAMS = CONTROLLER_INT_PARAMS


def py_clock(ctrl):
    return ctrl.n, ctrl.t, ctrl.t0, None if ctrl.held is None else list(ctrl.held)


def test_struct_layout_matches_the_header(lib):
    assert ctypes.sizeof(ControllerModelC) == lib.controller_model_size()


def test_default_params_are_the_python_defaults(lib):
    p = c_default_params(lib, "controller", ControllerParamsC)
    py = ControllerParams()
    for name in NAMES:
        assert float(getattr(p, name)).hex() == float(getattr(py, name)).hex(), name


ROW = [f"output {n}" for n in OUTPUTS] + [f"state {n}" for n in STATES]


def run_section5(lib, reading, law, mode, switching, horizon, extra=None):
    """The Section 5 loop of auvcosim.monolithic with Python models; the C controller shadows the Python one.
    Returns the Python values (17 outputs and 13 states per step) and the divergence message (or None)."""
    prm = section5_params(reading, law, mode, switching)
    plant = python_plant(prm["plant"])
    prm["controller"].update(extra or {})
    act = Actuator(ActuatorParams(**prm["actuator"]))
    ctrl, cctrl = Controller(ControllerParams(**prm["controller"])), CController(lib, prm["controller"])
    assert cctrl.rc == 0, cctrl.message
    act.initialize(0.0, 0.0, 0.0)
    h = P.SAMPLE_PERIOD
    n_steps = int(round(horizon / h))
    py_vals, c_vals = [], []
    delta = du = 0.0
    diverged = None
    name = P.variant_name(reading, law, mode, switching)
    for k in range(n_steps):
        t = k * h
        y = plant.outputs()
        inputs = (y["psi"], y["w"], y["beta"], delta, du, 0.0)
        out = ctrl.output_values(inputs)
        py_vals += out
        c_vals += cctrl.output_values(inputs)
        aout = act.output_values(out[0], 0.0, 0.0)
        delta, du = aout[4], aout[7]
        inputs = (y["psi"], y["w"], y["beta"], delta, du, 0.0)
        plant.step(t, h, delta, 0.0)
        rc = cctrl.step(t, h, inputs)
        try:
            ctrl.step(t, h, inputs)
        except DivergenceError as exc:
            diverged = str(exc)
            assert rc == (2, diverged), f"{name}: C {rc}, Python diverged: {diverged}"
            assert cctrl.clock() == py_clock(ctrl)
            break
        assert rc == (0, ""), f"{name}: C {rc}, Python took the step at t = {t!r}"
        py_vals += ctrl.x
        c_vals += cctrl.x
        act.step(t, h, out[0], 0.0, 0.0)
    assert_same(ROW, c_vals, py_vals, f"Section 5 {name}")
    return py_vals, diverged


@pytest.mark.parametrize("name,reading,law,mode,switching", P.variants(), ids=[v[0] for v in P.variants()])
def test_section5_every_variant_5s(lib, name, reading, law, mode, switching):
    vals, diverged = run_section5(lib, reading, law, mode, switching, horizon=5.0)
    if name == "U1-asmc-do-literal-bl":  # the law as printed in reading U1 diverges at once
        assert diverged is not None and diverged.startswith("the control law diverged at the sample t = 0.01 s")
    else:
        assert diverged is None and len(vals) == (NO + NX) * 5000


@pytest.mark.parametrize("variant", ["C-asmc-do-aw-robust-bl", "C-asmc-literal-sgn", "U1-asmc-do-aw-literal-bl"])
def test_section5_full_horizon(lib, variant):
    v = next(v for v in P.variants() if v[0] == variant)
    vals, diverged = run_section5(lib, *v[1:], horizon=P.HORIZON)
    assert diverged is None and len(vals) == (NO + NX) * 200000


@pytest.mark.parametrize(
    "extra",
    [
        {"dz_inverse": 1},  # the nominal inverse of the Section 5 dead-zone
        {"dz_inverse": 1, "dzi_m_l": 1.0, "dzi_m_r": 1.0, "dzi_b_l": 0.05, "dzi_b_r": 0.0},  # off nominal
        {"dz_inverse": 0, "dzi_m_l": 7.0, "dzi_b_r": 0.3},  # off: the inverse's values change nothing
    ],
    ids=["nominal", "off-nominal", "off"],
)
def test_section5_pid_with_dead_zone_inverse_full_horizon(lib, extra):
    vals, diverged = run_section5(lib, "C", C.LAW_PID, C.MODE_LITERAL, C.SWITCH_SGN, P.HORIZON, extra)
    assert diverged is None and len(vals) == (NO + NX) * 200000
    u = vals[0 :: NO + NX]
    if extra["dz_inverse"]:  # the command jumps over the dead band: |u| >= the inverse's width at every nonzero u
        b_l, b_r = extra.get("dzi_b_l", 1.3 * P.DEG), extra.get("dzi_b_r", P.DEG)
        assert all(x >= b_r or x <= -b_l or x == 0.0 for x in u[1:])


def test_literal_antiwindup_active(lib):
    """(36) as printed, started at |w_aw| = 1 deg/s >= iota: the stiff branch acts (and diverges) in C as in Python."""
    values = dict(P.controller_params("C", 3, 0, 0), setpoint_source=1, w_aw_0=math.radians(1.0))
    check_trajectory(lib, values, 0.0, [(1e-3, [0.1 - 1e-3 * k, 0.01, 0.0, 0.2, 0.0, 0.0], None) for k in range(400)])
    py = Controller(ControllerParams(**values))
    py.step(0.0, 1e-3, [0.1, 0.01, 0.0, 0.2, 0.0, 0.0])
    assert py.x[C.I_WAW] != values["w_aw_0"]  # below the band (36) would leave w_aw where it is


def test_law_cache_keeps_pythons_choice_of_signed_zeros(lib):
    """Outputs read with psi = 0.0, then a step with psi = -0.0: Python's cache of the law (keyed by
    ==) serves the first evaluation, so e is +0.0; so must C's."""
    py, c = Controller(), CController(lib, {})
    read, stepped = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [-0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    assert math.copysign(1.0, py.output_values(stepped)[2]) == -1.0  # e = -0.0 - 0.0 without the cache
    py, c = Controller(), CController(lib, {})
    py.output_values(read)
    c.output_values(read)
    py.step(0.0, 1e-3, stepped)
    c.step(0.0, 1e-3, stepped)
    assert math.copysign(1.0, py.held[2]) == 1.0
    assert_same(OUTPUTS, c.clock()[3], py.held, "held outputs")


def test_state_save_and_restore_mid_run(lib):
    values = dict(P.controller_params("C", 3, 1, 1), setpoint_source=1)
    py, c = Controller(ControllerParams(**values)), CController(lib, values)
    inputs = [0.1, 0.02, 0.001, 0.05, 0.0, 0.0]

    def run(k0, k1):
        py_vals, c_vals = [], []
        for k in range(k0, k1):
            inputs[0] = 0.1 + 0.001 * k
            inputs[4] = 0.01 if k % 3 == 0 else 0.0
            py_vals += py.output_values(inputs)
            c_vals += c.output_values(inputs)
            py.step(k * 7e-4, 7e-4, inputs)
            assert c.step(k * 7e-4, 7e-4, inputs) == (0, "")
            py_vals += py.x
            c_vals += c.x
        return py_vals, c_vals

    run(0, 50)
    py_saved, c_saved = py.get_state(), ControllerStateC.from_buffer_copy(c.m.s)
    first = run(50, 120)
    py.set_state(py_saved)
    c.lib.controller_set_state(ctypes.byref(c.m), ctypes.byref(c_saved))
    again = run(50, 120)
    assert_same(ROW, again[1], first[0], "after restore, against the Python run before it")
    assert_same(ROW, again[1], again[0], "after restore")


def test_antiwindup_division_by_an_underflowed_square(lib):
    """(36) divides by |w_aw|^2, which is 0 for |w_aw| < 1.5e-162: Python raises ZeroDivisionError
    (iota below that lets it happen); C returns AUV_E_INTERNAL with the same text, nothing taken."""
    values = {"law": 3, "mode": 0, "iota": 1e-200, "w_aw_0": 1e-170}
    py, c = Controller(ControllerParams(**values)), CController(lib, values)
    inputs = [0.1, 0.0, 0.0, 0.2, 0.0, 0.0]
    with pytest.raises(ZeroDivisionError) as exc:
        py.step(0.0, 1e-3, inputs)
    assert c.step(0.0, 1e-3, inputs) == (3, f"ZeroDivisionError: {exc.value}")
    assert c.clock() == py_clock(py) and c.x == py.x


def test_square_wave_phase_overflow_is_an_error_not_a_crash(lib):
    values = {"setpoint_source": 1, "square_period": 5e-324}
    py, c = Controller(ControllerParams(**values)), CController(lib, values)
    inputs = [0.0] * 6
    py.step(0.0, 1e-3, inputs)
    assert c.step(0.0, 1e-3, inputs) == (0, "")
    with pytest.raises(OverflowError) as exc:
        py.output_values(inputs)
    assert c.output_values(inputs) == (3, f"OverflowError: {exc.value}")
    with pytest.raises(OverflowError):
        py.step(1e-3, 1e-3, inputs)
    assert c.step(1e-3, 1e-3, inputs) == (3, f"OverflowError: {exc.value}")
    assert c.clock() == py_clock(py)


@pytest.mark.parametrize("t,h", [(math.nan, 1e-3), (math.inf, 1e-3), (0.0, math.inf), (1e308, 1e308)])
def test_step_with_no_finite_end_is_refused_not_endless(lib, t, h):
    """Python's sample loop never ends for these (the FMU layer refuses them first); C refuses them."""
    c = CController(lib, {})
    inputs = [0.1, 0.0, 0.0, 0.0, 0.0, 0.2]
    before = (c.clock(), c.x)
    rc, message = c.step(t, h, inputs)
    assert rc == 1 and message.endswith("is not allowed: its end must be a finite time")
    assert (c.clock(), c.x) == before


# -- refusals --------------------------------------------------------------------------------------
def assert_same_refusal(lib, values, t0=0.0):
    py = python_refusal(lambda: Controller(ControllerParams(**values), t0=t0))
    return refused_alike(CController(lib, values, t0), py)


FLOATS = [n for n in NAMES if n not in INT_PARAMS]


@pytest.mark.parametrize("name", FLOATS)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, -1e-300, -0.0, 0.0, 1e300])
def test_every_float_parameter_bound(lib, name, bad):
    py = assert_same_refusal(lib, {name: bad})
    if py is not None:
        assert py.split(" = ")[0] in (name, "b_max", "c3_min")  # b_min and c3bar bound b_max and c3_min


@pytest.mark.parametrize("name", INT_PARAMS)
@pytest.mark.parametrize("value", [-1, 0, 1, 2, 3, 4, 99])
def test_choices(lib, name, value):
    py = assert_same_refusal(lib, {name: value})
    assert (py is None) == (value in ((0, 1, 2, 3) if name == "law" else (0, 1)))


@pytest.mark.parametrize("t0", [math.nan, math.inf, -math.inf])
def test_start_time_refused(lib, t0):
    assert assert_same_refusal(lib, {}, t0).startswith("start time = ")


@pytest.mark.parametrize("h", [0.0, -0.0, -1.0, math.nan])
@pytest.mark.parametrize("bad_input", [None, 0, 3, 5])
def test_step_refusals_change_nothing(lib, h, bad_input):
    py, c = Controller(), CController(lib, {})
    inputs = [0.1, 0.0, 0.0, 0.0, 0.0, 0.2]
    py.step(0.0, 1e-3, inputs)
    c.step(0.0, 1e-3, inputs)
    if bad_input is not None:
        inputs[bad_input] = math.nan
        h = 1e-3
    with pytest.raises(ParameterError) as exc:
        py.step(1e-3, h, inputs)
    assert c.step(1e-3, h, inputs) == (1, str(exc.value))
    assert c.clock() == py_clock(py) and c.x == py.x


# -- property-based --------------------------------------------------------------------------------
if given is not None:
    SETTINGS = settings(
        max_examples=200, deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow]
    )
    gain = st.floats(0.0, 100.0)
    positive = st.floats(1e-3, 50.0)
    finite = st.floats(-5.0, 5.0)

    @st.composite
    def controller_values(draw):
        v = {
            "law": draw(st.integers(0, 3)),
            "mode": draw(st.integers(0, 1)),
            "switching": draw(st.integers(0, 1)),
            "freeze_on_saturation": draw(st.integers(0, 1)),
            "setpoint_source": draw(st.integers(0, 1)),
            "du_source": draw(st.integers(0, 1)),
            "dz_inverse": draw(st.integers(0, 1)),
            "dzi_m_l": draw(positive),
            "dzi_m_r": draw(positive),
            "dzi_b_l": draw(st.floats(0.0, 0.5)),
            "dzi_b_r": draw(st.floats(0.0, 0.5)),
            "sample_period": draw(st.sampled_from([1e-3, 0.1, 0.02]) | st.floats(1e-4, 0.2)),
            "t_enable": draw(st.just(0.0) | st.floats(0.0, 0.3)),
            "square_amplitude": draw(finite),
            "square_period": draw(st.floats(1e-3, 200.0)),
        }
        for name in ("wn_ref", "lam", "tau", "phi", "kstar"):
            v[name] = draw(positive)
        v["iota"] = draw(st.floats(1e-6, 0.1))  # the dead band of (36): small, so the literal law acts
        for name in ("k", "k1", "k2", "k3", "k01", "k02", "k03", "k04", "k05", "k06", "k07", "k08", "kp", "ki", "kd"):
            v[name] = draw(gain)
        for name in ("h1_0", "h2_0", "b_0", "g_0", "mu_0", "w_hat_0", "D_hat_0", "c3_hat_0", "w_aw_0"):
            v[name] = draw(finite)
        v["rho_0"], v["sigma_rho"], v["rho_max"] = draw(gain), draw(gain), draw(gain)
        v["c3bar"] = draw(st.floats(1e-2, 500.0))
        v["c3_min"] = draw(st.floats(0.0, v["c3bar"], exclude_max=True))
        v["b_min"] = draw(st.floats(0.0, 1.0))
        v["b_max"] = draw(st.floats(v["b_min"], 10.0, exclude_min=True))
        return v

    signal = st.sampled_from([0.0, -0.0]) | st.floats(-1.0, 1.0)
    inputs6 = st.lists(signal, min_size=6, max_size=6)
    # (h, inputs of the step, inputs the outputs are read with before it: None = none, "flip": the step's
    # inputs with the sign of every zero flipped, equal to them for the cache of the law, not in their bits)
    probes = st.none() | inputs6 | st.just("flip")
    step = st.tuples(st.floats(1e-5, 0.3), inputs6, probes)

    @SETTINGS
    @given(values=controller_values(), t0=st.just(0.0) | st.floats(-100.0, 100.0), steps=st.lists(step, max_size=40))
    def test_random_variable_step(lib, values, t0, steps):
        check_trajectory(lib, values, t0, steps)

    @SETTINGS
    @given(
        values=controller_values(),
        h=st.sampled_from([1e-3, 1e-4, 0.1, 3e-3]) | st.floats(1e-5, 0.3),
        inputs=st.lists(st.tuples(inputs6, probes), max_size=40),
    )
    def test_random_fixed_step(lib, values, h, inputs):
        check_trajectory(lib, values, 0.0, [(h, a, b) for a, b in inputs])

    def any_value(name):
        if name in INT_PARAMS:
            return st.integers(-1, 4)
        return st.floats() | st.sampled_from([0.0, -0.0, 5e-324, 1.0, 2.0, 1e-3])

    @SETTINGS
    @given(values=st.fixed_dictionaries({n: any_value(n) for n in NAMES}), t0=st.just(0.0) | st.floats())
    def test_random_refusals(lib, values, t0):
        assert_same_refusal(lib, values, t0)

    @SETTINGS
    @given(values=controller_values(), name=st.sampled_from(NAMES), data=st.data())
    def test_random_single_refusal(lib, values, name, data):
        values[name] = data.draw(any_value(name))
        assert_same_refusal(lib, values)

else:

    def test_property_based_needs_hypothesis():
        pytest.skip("hypothesis is not installed (pip install hypothesis)")


TRAJECTORY_ROW = [f"output {n} (read with the probe inputs)" for n in OUTPUTS] + [f"output {n}" for n in OUTPUTS]
TRAJECTORY_ROW += [f"state {n} after the step" for n in STATES] + ["clock n", "clock t", "clock t0"]
TRAJECTORY_ROW += [f"held {n} after the step" for n in OUTPUTS]


def check_trajectory(lib, values, t0, steps):
    """Per step: outputs read with the probe inputs (zeros when there is none), outputs read with the
    step's inputs, then the step: states and clock after it; the held outputs are compared too."""
    py, c = Controller(ControllerParams(**values), t0=t0), CController(lib, values, t0)
    assert c.rc == 0, c.message
    py_vals, c_vals = [], []
    t = t0
    for k, (h, inputs, probe) in enumerate(steps):
        if probe == "flip":
            probe = [(-0.0 if math.copysign(1.0, v) > 0 else 0.0) if v == 0.0 else v for v in inputs]
        if probe is None:
            py_vals += [0.0] * NO
            c_vals += [0.0] * NO
        else:
            py_vals += py.output_values(probe)
            c_vals += c.output_values(probe)
        py_vals += py.output_values(inputs)
        c_vals += c.output_values(inputs)
        rc = c.step(t, h, inputs)
        try:
            py.step(t, h, inputs)
        except DivergenceError as exc:
            assert rc == (2, str(exc)), f"step {k}"
            assert c.clock() == py_clock(py)
            py_vals += [0.0] * (NX + 3 + NO)
            c_vals += [0.0] * (NX + 3 + NO)
            break
        assert rc == (0, ""), f"step {k}: C {rc}, Python took the step"
        py_vals += py.x + [float(py.n), py.t, py.t0] + (list(py.held) if py.held is not None else [0.0] * NO)
        c_vals += c.x + [float(c.m.s.n), c.m.s.t, c.m.s.t0] + (c.clock()[3] or [0.0] * NO)
        assert (c.m.s.held_valid == 1) == (py.held is not None), f"held outputs after step {k}"
        t = t + h
    assert_same(TRAJECTORY_ROW, c_vals, py_vals, f"random controller {values}, t0 = {t0!r}")
