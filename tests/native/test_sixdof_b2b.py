"""Back-to-back: the native 6-DOF plant (models/sixdof.c) against the pure model (models/sixdof.py),
bit for bit: every output and state at every step, every refusal with the same message.

Also here: the Section 6 climb, whose loop compares the plant and the climb guidance together.
"""

import ctypes
import dataclasses
import math
import os
import random
import re
import shutil
import subprocess
import threading

import pytest
from native_ctypes import (
    MSG,
    PARAM_NAMES,
    SixdofCoeffs,
    SixdofParams,
    assert_same,
    assert_same_guidance_state,
    assert_same_plant_state,
    bind,
    bits,
    c_coefficients,
    c_guidance,
    c_params,
    c_plant,
    c_rhs,
    check_layout,
    guidance_outputs,
    guidance_step,
    plant_outputs,
    plant_step,
)

from auvcosim.models import guidance as G
from auvcosim.models import sixdof as S
from auvcosim.models.actuator import Actuator, ActuatorParams
from auvcosim.models.controller import Controller, ControllerParams
from auvcosim.models.errors import ParameterError
from auvcosim.models.sixdof_params import SixDofParams, cruise_speed
from auvcosim.systems.climb import HORIZON, PLANT_STEP, VARIANTS, variant_parameters

try:
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st
except ImportError:  # pragma: no cover - hypothesis is a test dependency
    st = None

needs_hypothesis = pytest.mark.skipif(st is None, reason="hypothesis is not installed")
D = ctypes.c_double
NAN, INF = math.nan, math.inf


@pytest.fixture(scope="module")
def lib(native_lib):
    if not hasattr(native_lib, "sixdof_init"):
        pytest.skip("the native library has no 6-DOF plant")
    return bind(native_lib)


def test_ctypes_mirrors_have_the_c_layout(lib, tmp_path):
    assert check_layout(tmp_path) == []


def test_default_parameters_are_the_python_defaults(lib):
    p = SixdofParams()
    lib.sixdof_default_params(ctypes.byref(p))
    py = SixDofParams()
    assert_same(PARAM_NAMES, [getattr(p, n) for n in PARAM_NAMES], [getattr(py, n) for n in PARAM_NAMES], "defaults")


def test_coefficients_are_the_python_ones(lib):
    k = c_coefficients(lib, SixDofParams())
    py = S.coefficients(SixDofParams())
    names = [n for n, _ in SixdofCoeffs._fields_]
    assert_same(names, [getattr(k, n) for n in names], py, "coefficients")


def test_section6_state_is_the_python_one(lib):
    x = (D * S.NX)()
    msg = ctypes.create_string_buffer(MSG)
    assert lib.sixdof_section6_state(ctypes.byref(c_params(SixDofParams())), x, msg, MSG) == 0
    assert_same(S.STATE_NAMES, list(x), S.SixDofPlant.section6_state(SixDofParams()), "section6_state")


def _diameters_where_pow_is_not_a_product(count=40):
    """Diameters D whose D**2 (libm pow, what CPython's ** calls) differs from D*D in the last bit."""
    rng, found = random.Random(7), []
    while len(found) < count:
        d = rng.uniform(0.05, 2.0)
        if d**2 != d * d:
            found.append(d)
    return found


def test_area_is_pow_not_a_product(lib):
    """S = pi*D**2/4 with the pow() CPython calls: a compiler that rewrote pow(D, 2) as D*D would differ."""
    for d in _diameters_where_pow_is_not_a_product():
        p = dataclasses.replace(SixDofParams(), D=d)
        k = c_coefficients(lib, p)
        assert bits(k.area) == bits(S.coefficients(p)[1]), f"D = {d!r}: C {k.area.hex()}, Python {p.S.hex()}"


def test_the_models_need_no_glibc_newer_than_2_17(tmp_path):
    """The plant and the guidance alone, compiled as the FMUs will be: every versioned libc/libm symbol
    they import is from GLIBC_2.17 or older (pow is bound to its oldest version, see sixdof.c)."""
    from auvcosim.native import MODELS, compile_library

    if os.uname().machine != "x86_64" or not shutil.which("objdump"):
        pytest.skip("needs x86-64 and objdump")
    lib = compile_library(tmp_path / "libsixdof.so", [MODELS / "sixdof.c", MODELS / "guidance.c"])
    table = subprocess.run(["objdump", "-T", str(lib)], capture_output=True, text=True, check=True).stdout
    versions = {tuple(int(v) for v in m.split(".")) for m in re.findall(r"GLIBC_([0-9.]+)\)", table)}
    assert versions and max(versions) <= (2, 17), sorted(versions)
    assert re.search(r"GLIBC_2\.2\.5\)\s+pow\b", table), "pow is not bound to its oldest version"


@pytest.mark.parametrize(
    "field, value, code",
    [
        ("thrust_default", -1.0, -1),
        ("C_xs", 0.0, -1),
        ("C_xs", 0.3, -1),
        ("rho", -1.0, -4),
        ("rho", 0.0, -4),
        ("D", 0.0, -4),
        ("thrust_default", NAN, 0),
        ("thrust_default", INF, 0),
        ("thrust_default", 0.0, 0),
    ],
)
def test_cruise_speed_and_its_refusals(lib, field, value, code):
    """Refused as Python refuses: its ParameterError (-1), ValueError of math.sqrt and ZeroDivisionError (-4)."""
    p = dataclasses.replace(SixDofParams(), **{field: value})
    v, msg = D(), ctypes.create_string_buffer(MSG)
    rc = lib.sixdof_cruise_speed(ctypes.byref(c_params(p)), p.thrust_default, ctypes.byref(v), msg, MSG)
    try:
        expected = (0, "", cruise_speed(p))
    except (ValueError, ArithmeticError) as exc:
        expected = (-1 if isinstance(exc, ParameterError) else -4, str(exc), None)
    assert expected[0] == code
    assert (rc, msg.value.decode()) == expected[:2]
    if code == 0:
        assert_same(["v"], [v.value], [expected[2]], "cruise speed", nan_equal=True)


@pytest.mark.parametrize(
    "value",
    [
        0.0,
        -0.0,
        1.0,
        0.1,
        1e-4,
        1e-5,
        1.5e-5,
        123.456,
        1e15,
        1e16,
        1.2345678901234567e16,
        5e-324,
        1.7976931348623157e308,
        2.0**-30,
        2.0**-24,
        2.0**60,
        2.0**-1074 * 3,
        0.30000000000000004,
        1 / 3,
        -2.5,
        NAN,
        INF,
        -INF,
    ],
)
def test_values_in_messages_are_written_as_python_repr(lib, value):
    buf = ctypes.create_string_buffer(32)
    assert lib.sixdof_format_real(value, buf).decode() == repr(value)


# -- (a) the climb scenario: plant and guidance over the whole horizon ----------------------------


def climb_loop(variant, lib, t_end=HORIZON):
    """Run the climb ``variant`` (systems/climb.py) with the pure Python models, the C plant and the C
    guidance stepped beside the Python ones with the same inputs; return the number of steps.

    Every plant output and state, and every guidance output (both evaluations of a communication
    point: setpoints, then commands) and clock state, is compared bit for bit at every step; the first
    difference fails with the variable, the step and both values.
    """
    params = variant_parameters(variant)
    plant = S.SixDofPlant()
    act = Actuator(ActuatorParams(**params["actuator"]))
    pc, yc = Controller(ControllerParams(**params["pitch"])), Controller(ControllerParams(**params["yaw"]))
    gd = G.ClimbGuidance(G.GuidanceParams(**params["guidance"]))
    rc, msg, cpl = c_plant(lib, plant.params, plant.x)
    assert rc == 0, msg
    rc, msg, cg = c_guidance(lib, gd.params)
    assert rc == 0, msg
    thrust = 540.0  # N, the FMU's start value of T (the climb system leaves it unconnected)
    n = int(round(t_end / PLANT_STEP))
    for k in range(n + 1):
        t = k * PLANT_STEP
        where = f"{variant}, step {k} (t = {t!r} s)"
        ov = plant.output_values()
        assert_same(S.SixDofPlant.OUTPUT_NAMES, plant_outputs(lib, cpl), ov, where + ", plant outputs")
        o = dict(zip(S.SixDofPlant.OUTPUT_NAMES, ov))
        gin = [o["y"], o["y_dot"], o["wz"], o["phi"], o["wx"], o["theta"], 0.0, 0.0]
        sp = gd.output_values(gin)
        assert_same(G.OUTPUT_NAMES, guidance_outputs(lib, cg, gin), sp, where + ", guidance setpoints")
        pin = [o["theta"], o["wz"], o["alpha"], 0.0, 0.0, sp[3]]
        yin = [o["psi"], o["wy"], o["beta"], 0.0, 0.0, sp[4]]
        gin[6], gin[7] = pc.outputs(pin)["u"], yc.outputs(yin)["u"]
        cmd = gd.output_values(gin)
        assert_same(G.OUTPUT_NAMES, guidance_outputs(lib, cg, gin), cmd, where + ", guidance commands")
        a = act.outputs(cmd[1], cmd[0], cmd[2])
        pin[3:5], yin[3:5] = (a["delta_e"], a["du_e"]), (a["delta_r"], a["du_r"])
        if k == n:
            return n
        u = (a["delta_r"], a["delta_e"], a["delta_d"], thrust)
        surfaced_before = plant.surfaced_at is not None
        plant.step(t, PLANT_STEP, *u)
        rc, msg = plant_step(lib, cpl, t, PLANT_STEP, u)
        assert rc == (1 if plant.surfaced_at is not None and not surfaced_before else 0), f"{where}: rc {rc}: {msg}"
        assert_same_plant_state(cpl, plant, where + ", plant state")
        pc.step(t, PLANT_STEP, pin)
        yc.step(t, PLANT_STEP, yin)
        gd.step(t, PLANT_STEP, gin)
        rc, msg = guidance_step(lib, cg, t, PLANT_STEP, gin)
        assert rc == 0, msg
        assert_same_guidance_state(cg, gd, where + ", guidance state")
        act.step(t, PLANT_STEP, cmd[1], cmd[0], cmd[2])
    return n


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_climb_plant_and_guidance_bit_for_bit(lib, variant):
    """Each of the 7 climb parameter sets, 15 s at 1 ms: the C plant and the C guidance stepped beside the
    pure models with the inputs the closed loop of pure models gives them, equal at every step."""
    assert climb_loop(variant, lib) == int(round(HORIZON / 1e-3))


def test_surfacing_in_stop_mode_is_refused_with_the_same_message(lib):
    """Straight up from 0.5 m depth: the step that reaches y >= 0 is refused, state unchanged."""
    x0 = S.SixDofPlant.section6_state(SixDofParams())
    x0[S.Y], x0[S.THETA], x0[S.PHI] = -0.05, 1.2, 0.0
    plant = S.SixDofPlant(x0=x0, on_surface=S.SURFACE_STOP)
    rc, msg, pl = c_plant(lib, plant.params, x0, on_surface=S.SURFACE_STOP)
    assert rc == 0, msg
    for k in range(1000):
        t = k * 1e-3
        try:
            plant.step(t, 1e-3, 0.0, 0.0, 0.0, 540.0)
            expected = (0, "")
        except S.SixDofSurfaceError as exc:
            expected = (-3, str(exc))
        assert plant_step(lib, pl, t, 1e-3, (0.0, 0.0, 0.0, 540.0)) == expected
        assert_same_plant_state(pl, plant, f"step {k}")
        if expected[0]:
            return
    pytest.fail("the vehicle did not reach the surface")


def test_first_surfacing_in_flag_mode_returns_the_fmus_warning(lib):
    x0 = S.SixDofPlant.section6_state(SixDofParams())
    x0[S.Y], x0[S.THETA], x0[S.PHI] = -0.05, 1.2, 0.0
    plant = S.SixDofPlant(x0=x0)
    rc, msg, pl = c_plant(lib, plant.params, x0)
    codes = []
    for k in range(200):
        t = k * 1e-3
        plant.step(t, 1e-3, 0.0, 0.0, 0.0, 540.0)
        rc, msg = plant_step(lib, pl, t, 1e-3, (0.0, 0.0, 0.0, 540.0))
        assert_same_plant_state(pl, plant, f"step {k}")
        codes.append(rc)
        if rc == 1:
            assert msg == (
                f"the vehicle reached the free surface at t = {plant.surfaced_at!r} s (depth {-plant.x[S.Y]!r} m); "
                "the 6-DOF model has no free surface, so what follows is outside its validity (output surfaced = 1; "
                "on_surface = 1 stops the run instead)"
            )
    assert codes.count(1) == 1 and set(codes) == {0, 1}  # the warning once, the run goes on
    assert plant_outputs(lib, pl)[-1] == 1.0


def test_divergence_is_refused_with_the_same_message(lib):
    """A huge state overflows within one step: refused, naming the first non-finite state variable."""
    x0 = S.SixDofPlant.section6_state(SixDofParams())
    x0[S.VX] = 1e154
    plant = S.SixDofPlant(x0=x0)
    rc, msg, pl = c_plant(lib, plant.params, x0)
    with pytest.raises(S.SixDofDivergenceError) as exc:
        plant.step(0.0, 0.01, 0.0, 0.0, 0.0, 540.0)
    assert plant_step(lib, pl, 0.0, 0.01, (0.0, 0.0, 0.0, 540.0)) == (-2, str(exc.value))
    assert_same_plant_state(pl, plant, "after the refused step")


def test_euler_singularity_inside_a_step_is_refused_with_the_same_message(lib):
    """theta0 just inside pi/2 with a pitch rate: an RK4 stage lands on |cos(theta)| < 1e-9."""
    x0 = [0.0] * S.NX
    x0[S.Y], x0[S.THETA], x0[S.WZ], x0[S.VX] = -30.0, math.pi / 2 - 2e-9, 2e-9 / 0.5e-3, 5.0
    plant = S.SixDofPlant(x0=x0)
    rc, msg, pl = c_plant(lib, plant.params, x0)
    assert rc == 0, msg
    with pytest.raises(ParameterError) as exc:
        plant.step(0.0, 1e-3, 0.0, 0.0, 0.0, 540.0)
    assert "singularity" in str(exc.value)
    assert plant_step(lib, pl, 0.0, 1e-3, (0.0, 0.0, 0.0, 540.0)) == (-1, str(exc.value))
    assert_same_plant_state(pl, plant, "after the refused step")


@pytest.mark.parametrize(
    "index, value",
    [(i, v) for i in (S.PSI, S.THETA, S.PHI) for v in (INF, -INF, NAN)] + [(S.VX, INF), (S.WX, NAN), (S.Y, -INF)],
)
def test_right_hand_side_at_non_finite_values_like_python(lib, index, value):
    """CPython's math.cos raises ValueError on an infinite angle where C's returns NaN: refused alike (-4)."""
    x = S.SixDofPlant.section6_state(SixDofParams())
    x[index] = value
    u = [0.01, 0.02, 0.03, 540.0]
    rc, message, dx = c_rhs(lib, x, u, c_coefficients(lib, SixDofParams()))
    try:
        py = S.rhs(0.0, x, u, SixDofParams())
    except ValueError as exc:
        assert (rc, message) == (-4, str(exc)) == (-4, "math domain error")
        return
    assert rc == 0
    assert_same(S.STATE_NAMES, dx, py, "rhs", nan_equal=True)


def test_a_stage_that_overflows_an_angle_is_refused_like_python(lib):
    """Rates of 1.5e308 rad/s overflow theta' to inf, so the next RK4 stage calls cos(inf): Python raises
    ValueError (math domain error, not a DivergenceError), the C plant returns SIXDOF_ERR_DOMAIN."""
    x0 = S.SixDofPlant.section6_state(SixDofParams())
    x0[S.WY] = x0[S.WZ] = 1.5e308
    x0[S.PHI] = math.pi / 4
    plant = S.SixDofPlant(x0=x0)
    _, _, pl = c_plant(lib, plant.params, x0)
    with pytest.raises(ValueError) as exc:
        plant.step(0.0, 1e-3, 0.0, 0.0, 0.0, 540.0)
    assert plant_step(lib, pl, 0.0, 1e-3, (0.0, 0.0, 0.0, 540.0)) == (-4, str(exc.value))
    assert_same_plant_state(pl, plant, "after the refused step")


def test_instances_share_nothing_across_threads(lib):
    """Four plants stepped at once in four threads (ctypes releases the GIL in every call) end exactly where
    the same runs end one after the other: no state outside the plant struct."""

    def run(j, out):
        x0 = S.SixDofPlant.section6_state(SixDofParams())
        _, _, pl = c_plant(lib, SixDofParams(), x0)
        for k in range(3000):
            t = k * 1e-3
            plant_step(lib, pl, t, 1e-3, (0.01 * j * math.sin(t), 0.002 * j, -0.001 * j, 540.0 - j), checked=j % 2 == 0)
        out[j] = bytes(pl.s)

    serial, parallel = {}, {}
    for j in range(4):
        run(j, serial)
    threads = [threading.Thread(target=run, args=(j, parallel)) for j in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert parallel == serial and len(set(serial.values())) == 4


def test_messages_are_optional(lib):
    """A NULL message buffer: the same codes, nothing written."""
    plant = S.SixDofPlant()
    _, _, pl = c_plant(lib, plant.params, plant.x)
    assert lib.sixdof_step(ctypes.byref(pl), 0.0, -1.0, None, 0) == -1
    assert lib.sixdof_step(ctypes.byref(pl), 0.0, 1e-3, None, 0) == 0
    bad = c_params(dataclasses.replace(SixDofParams(), rho=NAN))
    assert lib.sixdof_check_params(ctypes.byref(bad), None, 0) == -1


# -- (c) every parameter refusal -------------------------------------------------------------------


def _py_init(p, x0, substeps=1, t0=0.0, on_surface=0):
    """(code, message) of SixDofPlant(...): 0, -1 for its ParameterError, -4 for an OverflowError of D**2."""
    try:
        S.SixDofPlant(p, x0, substeps=substeps, t0=t0, on_surface=on_surface)
    except ParameterError as exc:
        return -1, str(exc)
    except OverflowError as exc:
        return -4, str(exc)
    return 0, ""


def _assert_same_init(lib, p, x0, substeps=1, t0=0.0, on_surface=0):
    """Both refuse with the same message or both accept; returns Python's message (None: accepted)."""
    expected = _py_init(p, x0, substeps, t0, on_surface)
    rc, msg, _ = c_plant(lib, p, x0, substeps, t0, on_surface)
    assert (rc, msg) == expected
    return expected[1] or None


@pytest.mark.parametrize(
    "d, refusal",
    [
        (1e200, "(34, 'Numerical result out of range')"),
        (1.4e154, "(34, 'Numerical result out of range')"),
        (-1e200, "SixDofParams: D = -1e+200 m is out of range: allowed (0, +inf)"),
        (1e-200, None),
    ],
)
def test_an_overflowing_diameter_is_refused_like_python(lib, d, refusal):
    """D**2 overflows for |D| > 1.3e154 m: CPython raises OverflowError (the parameter check lets such a D
    through), the C plant returns SIXDOF_ERR_DOMAIN with the same message; a tiny D underflows silently."""
    p = dataclasses.replace(SixDofParams(), D=d)
    assert _assert_same_init(lib, p, S.SixDofPlant.section6_state(SixDofParams())) == refusal
    v, msg = D(), ctypes.create_string_buffer(MSG)
    rc = lib.sixdof_cruise_speed(ctypes.byref(c_params(p)), 540.0, ctypes.byref(v), msg, MSG)
    try:
        cruise_speed(p)
        assert rc == 0
    except (ValueError, ArithmeticError) as exc:
        assert (rc, msg.value.decode()) == (-1 if isinstance(exc, ParameterError) else -4, str(exc))


BAD = {
    **{n: [NAN, INF, -INF] for n in PARAM_NAMES},
    **{n: [0.0, -0.0, -1.0] for n in ("rho", "g", "L", "D", "m", "J_x", "J_y", "J_z")},
    **{n: [-1e-9, -5.0] for n in ("lambda11", "lambda22", "lambda33", "lambda44", "lambda55", "lambda66")},
    "x_c": [2.0, -2.0, 10.0],  # with lambda26 = lambda35 = 0: m*x_c beyond sqrt((m + l22)(J + l66)) = 70.3 kg m
    "lambda26": [80.0, -80.0],
    "lambda35": [80.0, -80.0],
}


@pytest.mark.parametrize("field, value", [(f, v) for f, vs in BAD.items() for v in vs])
def test_each_bad_parameter_is_refused_with_the_same_message(lib, field, value):
    p = dataclasses.replace(SixDofParams(), **{field: value})
    x0 = S.SixDofPlant.section6_state(SixDofParams())
    expected = _assert_same_init(lib, p, x0)
    assert expected is not None
    assert (f"{field} = " if field not in ("x_c", "lambda26", "lambda35") else "mass matrix singular") in expected
    msg = ctypes.create_string_buffer(MSG)
    assert lib.sixdof_check_params(ctypes.byref(c_params(p)), msg, MSG) == -1
    assert msg.value.decode() == "SixDofParams: " + "; ".join(p.problems())


def test_every_problem_is_listed_like_python(lib):
    p = dataclasses.replace(SixDofParams(), rho=NAN, m=INF, C_xs=-INF, lambda11=NAN)
    _assert_same_init(lib, p, S.SixDofPlant.section6_state(SixDofParams()))
    p = dataclasses.replace(SixDofParams(), rho=-1.0, g=0.0, J_z=-2.0, lambda22=-1.0, lambda66=-3.0)
    _assert_same_init(lib, p, S.SixDofPlant.section6_state(SixDofParams()))


def test_a_long_message_is_truncated_not_overrun(lib):
    p = SixdofParams(**{n: NAN for n in PARAM_NAMES})
    buf = ctypes.create_string_buffer(b"\xff" * 80)
    assert lib.sixdof_check_params(ctypes.byref(p), buf, 64) == -1
    assert len(buf.value) == 63 and buf.raw[64:80] == b"\xff" * 16


@pytest.mark.parametrize(
    "index, value",
    [(i, v) for i in range(S.NX) for v in (NAN, INF)]
    + [(S.THETA, v) for v in (math.pi / 2, -math.pi / 2, 1.5707963267948966 - 5e-10, 2.0, -3.0, math.pi)],
)
def test_each_bad_initial_state_is_refused_with_the_same_message(lib, index, value):
    x0 = S.SixDofPlant.section6_state(SixDofParams())
    x0[index] = value
    assert _assert_same_init(lib, SixDofParams(), x0) is not None


@pytest.mark.parametrize(
    "kw",
    [
        {"t0": NAN},
        {"t0": INF},
        {"t0": -INF},
        {"substeps": 0},
        {"substeps": -3},
        {"substeps": 100001},
        {"on_surface": 2},
        {"on_surface": -1},
        {"substeps": 100000},
        {"on_surface": 1},
        {"t0": -5.0},
    ],
)
def test_start_time_substeps_and_surface_action_like_python(lib, kw):
    _assert_same_init(lib, SixDofParams(), S.SixDofPlant.section6_state(SixDofParams()), **kw)


@pytest.mark.parametrize("h", [0.0, -0.0, -1e-3, NAN, INF, -INF])
def test_bad_step_size_is_refused_with_the_same_message(lib, h):
    plant = S.SixDofPlant()
    _, _, pl = c_plant(lib, plant.params, plant.x)
    with pytest.raises(ParameterError) as exc:
        plant.step(0.0, h, 0.0, 0.0, 0.0, 540.0)
    assert plant_step(lib, pl, 0.0, h, (0.0, 0.0, 0.0, 540.0)) == (-1, str(exc.value))


@pytest.mark.parametrize("index, value", [(i, v) for i in range(S.NU) for v in (NAN, INF, -INF)])
def test_non_finite_input_is_refused_with_the_same_message(lib, index, value):
    plant = S.SixDofPlant()
    _, _, pl = c_plant(lib, plant.params, plant.x)
    u = [0.01, -0.02, 0.003, 540.0]
    u[index] = value
    with pytest.raises(ParameterError) as exc:
        plant.step(0.0, 1e-3, *u)
    assert plant_step(lib, pl, 0.0, 1e-3, u) == (-1, str(exc.value))
    assert_same_plant_state(pl, plant, "after the refused step")


# -- (b) property-based: random parameters, states, inputs and step sizes --------------------------

if st is not None:
    SCALED = [n for n in PARAM_NAMES if n not in ("x_c", "z_c", "lambda26", "lambda35", "M_xp", "lambda44")]

    @st.composite
    def parameter_sets(draw):
        """Every parameter of the defaults scaled by [0.5, 1.5] (signs kept), plus CG offsets,
        couplings and propeller torque within the bounds the checks accept."""
        base = SixDofParams()
        kw = {n: getattr(base, n) * draw(st.floats(0.5, 1.5)) for n in SCALED}
        kw["x_c"] = draw(st.floats(-0.2, 0.2))
        kw["z_c"] = draw(st.floats(-0.02, 0.02))
        kw["lambda26"] = draw(st.floats(-5.0, 5.0))
        kw["lambda35"] = draw(st.floats(-5.0, 5.0))
        kw["lambda44"] = draw(st.floats(0.0, 0.5))
        kw["M_xp"] = draw(st.floats(-2.0, 2.0))
        return SixDofParams(**kw)

    def _state(draw):
        x = [
            draw(st.floats(-100.0, 100.0)),
            draw(st.floats(-100.0, -1.0)),
            draw(st.floats(-100.0, 100.0)),
            draw(st.floats(-math.pi, math.pi)),
            draw(st.floats(-1.3, 1.3)),
            draw(st.floats(-math.pi, math.pi)),
            draw(st.floats(-2.0, 12.0)),
            draw(st.floats(-2.0, 2.0)),
            draw(st.floats(-2.0, 2.0)),
            draw(st.floats(-1.0, 1.0)),
            draw(st.floats(-1.0, 1.0)),
            draw(st.floats(-1.0, 1.0)),
        ]
        return x

    states = st.composite(lambda draw: _state(draw))()
    fins = st.floats(-0.4, 0.4)
    inputs = st.tuples(fins, fins, fins, st.floats(0.0, 1000.0))

    @needs_hypothesis
    @settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
    @given(
        p=parameter_sets(),
        x0=states,
        substeps=st.integers(1, 4),
        t0=st.floats(-10.0, 10.0),
        on_surface=st.sampled_from([S.SURFACE_FLAG, S.SURFACE_STOP]),
        steps=st.lists(
            st.tuples(st.one_of(st.just(1e-3), st.floats(1e-5, 0.03)), inputs, st.booleans()), min_size=1, max_size=12
        ),
    )
    def test_random_runs_bit_for_bit(lib, p, x0, substeps, t0, on_surface, steps):
        """Fixed (1 ms) and variable step sizes, inputs changing at every step; each step checked
        (sixdof_step) or not (sixdof_advance, what the FMU calls after its own checks)."""
        expected = _assert_same_init(lib, p, x0, substeps, t0, on_surface)
        if expected is not None:
            return
        plant = S.SixDofPlant(p, x0, substeps=substeps, t0=t0, on_surface=on_surface)
        _, _, pl = c_plant(lib, p, x0, substeps, t0, on_surface)
        t = t0
        for k, (h, u, checked) in enumerate(steps):
            where = f"step {k} (t = {t!r} s, h = {h!r} s)"
            assert_same(S.SixDofPlant.OUTPUT_NAMES, plant_outputs(lib, pl), plant.output_values(), where + " outputs")
            before = plant.surfaced_at is None
            try:
                (plant.step if checked else lambda t, h, *u: plant.advance(t, h, u))(t, h, *u)
                py = (1 if before and plant.surfaced_at is not None else 0, None)
            except S.SixDofDivergenceError as exc:
                py = (-2, str(exc))
            except S.SixDofSurfaceError as exc:
                py = (-3, str(exc))
            except ParameterError as exc:
                py = (-1, str(exc))
            except ValueError as exc:  # math domain error of an overflowed stage
                py = (-4, str(exc))
            rc, msg = plant_step(lib, pl, t, h, u, checked)
            assert rc == py[0], f"{where}: C {rc} ({msg}), Python {py}"
            if py[1] is not None:
                assert msg == py[1]
            assert_same_plant_state(pl, plant, where + " state")
            if rc < 0:
                return
            t = plant.t

    @needs_hypothesis
    @settings(max_examples=300, deadline=None, derandomize=True)
    @given(
        p=parameter_sets(),
        x=st.lists(st.floats(-20.0, 20.0), min_size=S.NX, max_size=S.NX),
        u=st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-2000.0, 2000.0)),
    )
    def test_random_right_hand_sides_bit_for_bit(lib, p, x, u):
        """rhs over a wide box (any angle, backwards and sideways flow, the singularity refused alike)."""
        k = c_coefficients(lib, p)
        assert_same(
            [n for n, _ in SixdofCoeffs._fields_],
            [getattr(k, n) for n, _ in SixdofCoeffs._fields_],
            S.coefficients(p),
            "coefficients",
        )
        rc, message, dx = c_rhs(lib, x, u, k)
        try:
            py = S.rhs(0.0, x, u, p)
        except ParameterError as exc:
            assert (rc, message) == (-1, str(exc))
            return
        assert rc == 0
        assert_same(S.STATE_NAMES, dx, py, "rhs")

    @needs_hypothesis
    @settings(max_examples=300, deadline=None, derandomize=True)
    @given(
        x=st.lists(st.floats() | st.sampled_from([INF, -INF, NAN, 1e308, -1e308]), min_size=S.NX, max_size=S.NX),
        u=st.lists(st.floats(), min_size=S.NU, max_size=S.NU),
    )
    def test_right_hand_sides_at_any_double_like_python(lib, x, u):
        """Any doubles, infinities and NaNs: the same refusal (domain error, singularity) or the same
        derivatives (a NaN equal to any NaN)."""
        rc, message, dx = c_rhs(lib, x, u, c_coefficients(lib, SixDofParams()))
        try:
            py = S.rhs(0.0, x, u, SixDofParams())
        except ValueError as exc:
            assert (rc, message) == (-1 if isinstance(exc, ParameterError) else -4, str(exc))
            return
        assert rc == 0
        assert_same(S.STATE_NAMES, dx, py, "rhs", nan_equal=True)

    @needs_hypothesis
    @settings(max_examples=300, deadline=None, derandomize=True)
    @given(
        field=st.sampled_from(PARAM_NAMES),
        value=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, -0.0, -1.0, 1e308])),
        field2=st.sampled_from(PARAM_NAMES),
        value2=st.floats(-100.0, 100.0),
    )
    def test_random_parameter_refusals_like_python(lib, field, value, field2, value2):
        p = dataclasses.replace(SixDofParams(), **{field2: value2})
        p = dataclasses.replace(p, **{field: value})
        msg = ctypes.create_string_buffer(MSG)
        rc = lib.sixdof_check_params(ctypes.byref(c_params(p)), msg, MSG)
        problems = p.problems()
        assert (rc, msg.value.decode()) == ((-1, "SixDofParams: " + "; ".join(problems)) if problems else (0, ""))

    @needs_hypothesis
    @settings(max_examples=500, deadline=None, derandomize=True)
    @given(value=st.floats(allow_nan=False))
    def test_random_values_written_as_python_repr(lib, value):
        buf = ctypes.create_string_buffer(32)
        assert lib.sixdof_format_real(value, buf).decode() == repr(value)


def test_bits_distinguish_signed_zeros():
    assert bits(0.0) != bits(-0.0)
