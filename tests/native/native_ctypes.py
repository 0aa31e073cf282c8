"""ctypes mirrors of the five native models (native/models/*.h), for the back-to-back tests: one place
that declares each model's structs and functions, thin wrappers of the calls the FMUs make, the
refusal comparison and the bit-for-bit comparison that reports the first difference.

The structs here must have the C layout: :func:`check_layout` compiles a probe that prints the C
``sizeof`` and ``offsetof`` of every field and compares them with these mirrors.
"""

import ctypes
import dataclasses
import math
import struct
import subprocess
from array import array

from auvcosim.models import controller as C
from auvcosim.models import guidance as G
from auvcosim.models import sixdof as S
from auvcosim.models.actuator import ActuatorParams
from auvcosim.models.errors import ParameterError
from auvcosim.models.heading import HeadingParams, HeadingPlant
from auvcosim.models.sixdof_params import SixDofParams

D = ctypes.c_double
MSG = 4096  # bytes of the message buffers (the longest parameter message is about 2 kB)

# -- heading plant (heading.h) ------------------------------------------------------------------

HEADING_OUTPUTS = ("psi", "w", "beta", "d")
HEADING_PARAMS = tuple(f.name for f in dataclasses.fields(HeadingParams))


class HeadingParamsC(ctypes.Structure):
    _fields_ = [(n, ctypes.c_int if n == "disturbance" else D) for n in HEADING_PARAMS]
    _fields_ += [("psi0", D), ("w0", D), ("beta0", D), ("n_substeps", ctypes.c_int)]


class HeadingStateC(ctypes.Structure):
    _fields_ = [("x", D * 3), ("t", D), ("d_valid", ctypes.c_int), ("d_time", D), ("d_value", D)]


class HeadingModelC(ctypes.Structure):
    _fields_ = [("p", HeadingParamsC), ("s", HeadingStateC)]


# -- rudder actuator (actuator.h) ---------------------------------------------------------------

ACTUATOR_PARAMS = tuple(f.name for f in dataclasses.fields(ActuatorParams))
ACTUATOR_INT_PARAMS = ("layout", "allocation")


class ActuatorParamsC(ctypes.Structure):
    _fields_ = [(n, ctypes.c_int if n in ACTUATOR_INT_PARAMS else D) for n in ACTUATOR_PARAMS]


class ActuatorStateC(ctypes.Structure):
    _fields_ = [("fins", D * 4)]


class ActuatorModelC(ctypes.Structure):
    _fields_ = [("p", ActuatorParamsC), ("s", ActuatorStateC), ("dynamic", ctypes.c_int), ("m", (D * 3) * 4)]
    _fields_ += [("pinv", (D * 4) * 3)]


# -- attitude controller (controller.h) ---------------------------------------------------------

CONTROLLER_PARAMS = C.param_names()
CONTROLLER_INT_PARAMS = (
    "law",
    "mode",
    "switching",
    "freeze_on_saturation",
    "setpoint_source",
    "du_source",
    "dz_inverse",
)
NO, NX = len(C.OUTPUT_NAMES), len(C.STATE_NAMES)


class ControllerParamsC(ctypes.Structure):
    _fields_ = [(n, ctypes.c_int if n in CONTROLLER_INT_PARAMS else D) for n in CONTROLLER_PARAMS]


class ControllerStateC(ctypes.Structure):
    _fields_ = [
        ("n", ctypes.c_longlong),
        ("t", D),
        ("t0", D),
        ("held_valid", ctypes.c_int),
        ("held", D * NO),
        ("x", D * NX),
        ("cache_valid", ctypes.c_int),
        ("cache_n", ctypes.c_longlong),
        ("cache_key", D * 4),
        ("cache_r", D),
        ("cache_out", D * NO),
        ("cache_xdot", D * NX),
    ]


class ControllerModelC(ctypes.Structure):
    _fields_ = [("p", ControllerParamsC), ("s", ControllerStateC), ("period", D), ("tol", D), ("decay", D)]
    _fields_ += [("enable_from", D), ("square", ctypes.c_int)]


# -- 6-DOF plant (sixdof.h) and climb guidance (guidance.h) ---------------------------------------

PARAM_NAMES = tuple(f.name for f in dataclasses.fields(SixDofParams))
COEFF_NAMES = (
    "half_rho area length m neg_m g_w dg m11 c_xs c_y_alpha c_y_delta_e c_y_omega_z c_z_beta c_z_delta_r "
    "c_z_omega_y m_x_beta m_x_delta_r m_x_delta_d m_x_omega_x m_x_omega_y m_y_beta m_y_delta_r m_y_omega_x "
    "m_y_omega_y m_z_alpha m_z_delta_e m_z_omega_z x_c y_c z_c m_xp j44 a11 a12 a22 det_a b11 b12 b22 det_b"
).split()
GUIDANCE_PARAM_TYPES = {
    f.name: (ctypes.c_int if f.type in (int, "int") else D) for f in dataclasses.fields(G.GuidanceParams)
}


class SixdofParams(ctypes.Structure):
    _fields_ = [(n, D) for n in PARAM_NAMES]


class SixdofCoeffs(ctypes.Structure):
    _fields_ = [(n, D) for n in COEFF_NAMES]


class SixdofState(ctypes.Structure):
    _fields_ = [("x", D * S.NX), ("t", D), ("surfaced", ctypes.c_int), ("surfaced_at", D)]


class SixdofPlant(ctypes.Structure):
    _fields_ = [
        ("params", SixdofParams),
        ("k", SixdofCoeffs),
        ("substeps", ctypes.c_int),
        ("on_surface", ctypes.c_int),
        ("u", D * S.NU),
        ("s", SixdofState),
    ]


class GuidanceParams(ctypes.Structure):
    _fields_ = list(GUIDANCE_PARAM_TYPES.items())


class GuidanceState(ctypes.Structure):
    _fields_ = [("n", ctypes.c_longlong), ("t", D), ("t0", D), ("has_held", ctypes.c_int), ("held", D * 6)]


class GuidanceModel(ctypes.Structure):
    _fields_ = [
        ("params", GuidanceParams),
        ("period", D),
        ("tol", D),
        ("u", D * len(G.INPUT_NAMES)),
        ("s", GuidanceState),
    ]


MIRRORS = {
    "heading_params": HeadingParamsC,
    "heading_state": HeadingStateC,
    "heading_model": HeadingModelC,
    "actuator_params": ActuatorParamsC,
    "actuator_state": ActuatorStateC,
    "actuator_model": ActuatorModelC,
    "controller_params": ControllerParamsC,
    "controller_state": ControllerStateC,
    "controller_model": ControllerModelC,
    "sixdof_params": SixdofParams,
    "sixdof_coeffs": SixdofCoeffs,
    "sixdof_state": SixdofState,
    "sixdof_plant": SixdofPlant,
    "guidance_params": GuidanceParams,
    "guidance_state": GuidanceState,
    "guidance_model": GuidanceModel,
}


def check_layout(tmp_path):
    """Problems (a list of strings, empty when none) of the mirrors against the C layout."""
    from auvcosim.native import IEEE_FLAGS, MODELS, compiler

    lines = [
        "#include <stdio.h>",
        "#include <stddef.h>",
        '#include "heading.h"',
        '#include "actuator.h"',
        '#include "controller.h"',
        '#include "sixdof.h"',
        '#include "guidance.h"',
        "int main(void) {",
    ]
    for cname, mirror in MIRRORS.items():
        lines.append(f'printf("{cname} sizeof %zu\\n", sizeof({cname}));')
        for fname, _ in mirror._fields_:
            lines.append(f'printf("{cname} {fname} %zu\\n", offsetof({cname}, {fname}));')
    lines += ["return 0;", "}"]
    src = tmp_path / "layout.c"
    src.write_text("\n".join(lines) + "\n")
    exe = tmp_path / "layout"
    subprocess.run([compiler(), *IEEE_FLAGS, "-I", str(MODELS), str(src), "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    problems = []
    for line in out.splitlines():
        cname, fname, value = line.split()
        mirror = MIRRORS[cname]
        got = ctypes.sizeof(mirror) if fname == "sizeof" else getattr(mirror, fname).offset
        if got != int(value):
            problems.append(f"{cname}.{fname}: C {value}, ctypes {got}")
    return problems


def bind(lib, models=("heading", "actuator", "controller", "sixdof", "guidance")):
    """Declare the signatures of the native functions of ``models`` on ``lib`` (a ctypes.CDLL); returns it."""
    P, INT, CP, SZ = ctypes.POINTER, ctypes.c_int, ctypes.c_char_p, ctypes.c_size_t
    sig = {
        "heading_default_params": (None, [P(HeadingParamsC)]),
        "heading_init": (INT, [P(HeadingModelC), P(HeadingParamsC), D, CP, SZ]),
        "heading_outputs": (INT, [P(HeadingModelC), P(D), CP, SZ]),
        "heading_step": (INT, [P(HeadingModelC), D, D, D, D, CP, SZ]),
        "heading_disturbance": (D, [D, D]),
        "heading_model_size": (SZ, []),
        "actuator_default_params": (None, [P(ActuatorParamsC)]),
        "actuator_init": (INT, [P(ActuatorModelC), P(ActuatorParamsC), CP, SZ]),
        "actuator_initialize": (None, [P(ActuatorModelC), D, D, D]),
        "actuator_outputs": (None, [P(ActuatorModelC), D, D, D, P(D)]),
        "actuator_step": (INT, [P(ActuatorModelC), D, D, D, D, D, CP, SZ]),
        "actuator_model_size": (SZ, []),
        "controller_default_params": (None, [P(ControllerParamsC)]),
        "controller_init": (INT, [P(ControllerModelC), P(ControllerParamsC), D, CP, SZ]),
        "controller_outputs": (INT, [P(ControllerModelC), P(D), P(D), CP, SZ]),
        "controller_step": (INT, [P(ControllerModelC), D, D, P(D), CP, SZ]),
        "controller_set_state": (None, [P(ControllerModelC), P(ControllerStateC)]),
        "controller_model_size": (SZ, []),
        "sixdof_default_params": (None, [P(SixdofParams)]),
        "sixdof_check_params": (INT, [P(SixdofParams), CP, SZ]),
        "sixdof_coefficients": (INT, [P(SixdofParams), P(SixdofCoeffs), CP, SZ]),
        "sixdof_cruise_speed": (INT, [P(SixdofParams), D, P(D), CP, SZ]),
        "sixdof_section6_state": (INT, [P(SixdofParams), P(D), CP, SZ]),
        "sixdof_rhs": (INT, [D, P(D), P(D), P(SixdofCoeffs), P(D), CP, SZ]),
        "sixdof_init": (INT, [P(SixdofPlant), P(SixdofParams), P(D), INT, D, INT, CP, SZ]),
        "sixdof_set_inputs": (None, [P(SixdofPlant), D, D, D, D]),
        "sixdof_outputs": (None, [P(SixdofPlant), P(D)]),
        "sixdof_step": (INT, [P(SixdofPlant), D, D, CP, SZ]),
        "sixdof_advance": (INT, [P(SixdofPlant), D, D, CP, SZ]),
        "sixdof_format_real": (CP, [D, CP]),
        "guidance_default_params": (None, [P(GuidanceParams)]),
        "guidance_check_params": (INT, [P(GuidanceParams), CP, SZ]),
        "guidance_init": (INT, [P(GuidanceModel), P(GuidanceParams), D, CP, SZ]),
        "guidance_outputs": (None, [P(GuidanceModel), P(D)]),
        "guidance_step": (INT, [P(GuidanceModel), D, D, CP, SZ]),
        "guidance_advance": (None, [P(GuidanceModel), D, D]),
    }
    for name, (res, args) in sig.items():
        if name.split("_")[0] not in models:
            continue
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = res, args
    return lib


# -- bit-for-bit comparison ---------------------------------------------------------------------


def bits(x):
    """The 64 bits of the double ``x`` (so that -0.0 != 0.0 and every last bit counts)."""
    return struct.unpack("<Q", struct.pack("<d", float(x)))[0]


def hexf(x):
    return float(x).hex()


def first_difference(names, c_values, py_values, where, nan_equal=False):
    """None when every value is bit-for-bit equal, else a message naming the first differing one.

    ``c_values`` and ``py_values`` hold ``len(names)`` values per step, steps one after the other (one
    step: one value per name); the message names the variable, the step (when there are several) and
    both values in hex and decimal. ``nan_equal``: any NaN equals any NaN (CPython's math.atan2 returns
    its own NaN where C's passes the argument's on, so sign and payload of a NaN may differ; no state or
    output of a run is ever NaN)."""
    a, b = array("d", map(float, c_values)), array("d", map(float, py_values))
    if a.tobytes() == b.tobytes():
        return None
    if len(a) != len(b):
        return f"{where}: {len(a)} C values, {len(b)} Python values"
    n = len(names)
    for i, (c, py) in enumerate(zip(a, b)):
        if nan_equal and math.isnan(c) and math.isnan(py):
            continue
        if bits(c) != bits(py):
            step = f" at step {i // n}" if len(a) > n else ""
            return f"{where}: first difference in {names[i % n]}{step}: C {hexf(c)} ({c!r}), Python {hexf(py)} ({py!r})"
    return None


def assert_same(names, c_values, py_values, where, nan_equal=False):
    diff = first_difference(names, list(c_values), list(py_values), where, nan_equal)
    assert diff is None, diff


def hexes(values):
    return ", ".join(float(v).hex() for v in values)


# -- refusals -----------------------------------------------------------------------------------


def python_refusal(make, *args, **kwargs):
    """The message of the ParameterError ``make(*args, **kwargs)`` raises, or None when it raises none."""
    try:
        make(*args, **kwargs)
    except ParameterError as exc:
        return str(exc)
    return None


def refused_alike(c, py):
    """``c`` (a wrapper with ``rc`` and ``message``) refuses exactly when the Python model refused with
    message ``py`` (None: accepted), with the same message; returns ``py``."""
    if py is None:
        assert c.rc == 0, f"C refuses what Python accepts: {c.message}"
    else:
        assert c.rc == 1, f"C accepts what Python refuses: {py}"
        assert c.message == py
    return py


# -- instances ----------------------------------------------------------------------------------


def _init_struct(lib, prefix, params_type, values):
    """A ``params_type`` struct with the C defaults (``<prefix>_default_params``) and ``values`` set."""
    p = c_default_params(lib, prefix, params_type)
    for name, value in values.items():
        setattr(p, name, value)
    return p


class CPlant:
    """The C heading plant behind the methods of HeadingPlant that the FMU uses."""

    def __init__(self, lib, values, t0=0.0):
        self.lib, self.m = lib, HeadingModelC()
        self.out, self.msg = (D * len(HEADING_OUTPUTS))(), ctypes.create_string_buffer(MSG)
        p = _init_struct(lib, "heading", HeadingParamsC, values)
        self.rc = lib.heading_init(ctypes.byref(self.m), ctypes.byref(p), t0, self.msg, MSG)
        self.message = self.msg.value.decode()

    def outputs(self):
        rc = self.lib.heading_outputs(ctypes.byref(self.m), self.out, self.msg, MSG)
        return (rc, self.msg.value.decode()) if rc else list(self.out)

    def step(self, t, h, delta_r, d_in):
        rc = self.lib.heading_step(ctypes.byref(self.m), t, h, delta_r, d_in, self.msg, MSG)
        return rc, self.msg.value.decode() if rc else ""


def section5_params(reading, law, mode, switching):
    """The parameters of the Section 5 loop of auvcosim.monolithic for one variant, the square-wave
    setpoint on: {"plant", "actuator", "controller": {name: value}}."""
    from auvcosim.models import params as P

    prm = P.section5(reading, law, mode, switching)
    prm["controller"].update(setpoint_source=1, square_amplitude=P.SQUARE_AMPLITUDE, square_period=P.SQUARE_PERIOD)
    return prm


def python_plant(values, t0=0.0):
    """The Python heading plant of the C plant's parameter struct values (``HeadingParamsC`` names)."""
    return HeadingPlant(
        HeadingParams(**{k: values[k] for k in HEADING_PARAMS}),
        psi0=values["psi0"],
        w0=values["w0"],
        beta0=values["beta0"],
        substeps=values["n_substeps"],
        t0=t0,
    )


class CActuator:
    """The C actuator behind the methods of Actuator that the FMU uses."""

    def __init__(self, lib, values):
        self.lib, self.m = lib, ActuatorModelC()
        self.out, self.msg = (D * 10)(), ctypes.create_string_buffer(MSG)
        p = _init_struct(lib, "actuator", ActuatorParamsC, values)
        self.rc = lib.actuator_init(ctypes.byref(self.m), ctypes.byref(p), self.msg, MSG)
        self.message = self.msg.value.decode()

    def initialize(self, cmd_r, cmd_e, cmd_d):
        self.lib.actuator_initialize(ctypes.byref(self.m), cmd_r, cmd_e, cmd_d)

    def output_values(self, cmd_r, cmd_e, cmd_d):
        self.lib.actuator_outputs(ctypes.byref(self.m), cmd_r, cmd_e, cmd_d, self.out)
        return list(self.out)

    def step(self, t, h, cmd_r, cmd_e, cmd_d):
        rc = self.lib.actuator_step(ctypes.byref(self.m), t, h, cmd_r, cmd_e, cmd_d, self.msg, MSG)
        return rc, self.msg.value.decode() if rc else ""

    @property
    def fins(self):
        return list(self.m.s.fins)


class CController:
    """The C controller behind the methods of Controller that the FMU uses."""

    def __init__(self, lib, values, t0=0.0):
        self.lib, self.m = lib, ControllerModelC()
        self.out, self.inp, self.msg = (D * NO)(), (D * 6)(), ctypes.create_string_buffer(MSG)
        p = _init_struct(lib, "controller", ControllerParamsC, values)
        self.rc = lib.controller_init(ctypes.byref(self.m), ctypes.byref(p), t0, self.msg, MSG)
        self.message = self.msg.value.decode()

    def output_values(self, inputs):
        self.inp[:] = inputs
        rc = self.lib.controller_outputs(ctypes.byref(self.m), self.inp, self.out, self.msg, MSG)
        return (rc, self.msg.value.decode()) if rc else list(self.out)

    def step(self, t, h, inputs):
        self.inp[:] = inputs
        rc = self.lib.controller_step(ctypes.byref(self.m), t, h, self.inp, self.msg, MSG)
        return rc, self.msg.value.decode() if rc else ""

    def clock(self):
        s = self.m.s
        return s.n, s.t, s.t0, list(s.held) if s.held_valid else None

    @property
    def x(self):
        return list(self.m.s.x)


def c_params(p):
    """A SixdofParams struct from a Python SixDofParams."""
    return SixdofParams(**{n: getattr(p, n) for n in PARAM_NAMES})


def c_coefficients(lib, p):
    """The SixdofCoeffs struct of the Python parameters ``p`` (which sixdof_coefficients must accept)."""
    k = SixdofCoeffs()
    assert lib.sixdof_coefficients(ctypes.byref(c_params(p)), ctypes.byref(k), None, 0) == 0
    return k


def c_rhs(lib, x, u, k):
    """(rc, message, derivatives as a list) of sixdof_rhs at t = 0 with the coefficients ``k``."""
    dx, msg = (D * S.NX)(), ctypes.create_string_buffer(MSG)
    rc = lib.sixdof_rhs(0.0, (D * S.NX)(*x), (D * S.NU)(*u), ctypes.byref(k), dx, msg, MSG)
    return rc, msg.value.decode(), list(dx)


def c_default_params(lib, prefix, params_type):
    """The C defaults (``<prefix>_default_params``) in a fresh ``params_type`` struct."""
    p = params_type()
    getattr(lib, f"{prefix}_default_params")(ctypes.byref(p))
    return p


def c_guidance_params(p):
    return GuidanceParams(**{n: getattr(p, n) for n in GUIDANCE_PARAM_TYPES})


def c_plant(lib, p, x0, substeps=1, t0=0.0, on_surface=S.SURFACE_FLAG):
    """(rc, message, plant struct) of sixdof_init."""
    pl, msg = SixdofPlant(), ctypes.create_string_buffer(MSG)
    rc = lib.sixdof_init(
        ctypes.byref(pl), ctypes.byref(c_params(p)), (D * S.NX)(*x0), substeps, t0, on_surface, msg, MSG
    )
    return rc, msg.value.decode(), pl


def c_guidance(lib, p, t0=0.0):
    g, msg = GuidanceModel(), ctypes.create_string_buffer(MSG)
    rc = lib.guidance_init(ctypes.byref(g), ctypes.byref(c_guidance_params(p)), t0, msg, MSG)
    return rc, msg.value.decode(), g


def plant_outputs(lib, pl):
    y = (D * len(S.SixDofPlant.OUTPUT_NAMES))()
    lib.sixdof_outputs(ctypes.byref(pl), y)
    return list(y)


def plant_step(lib, pl, t, h, u, checked=True):
    """(rc, message) of sixdof_step (or sixdof_advance with ``checked=False``) with inputs ``u``."""
    for i, v in enumerate(u):
        pl.u[i] = v
    msg = ctypes.create_string_buffer(MSG)
    fn = lib.sixdof_step if checked else lib.sixdof_advance
    rc = fn(ctypes.byref(pl), t, h, msg, MSG)
    return rc, msg.value.decode()


def guidance_outputs(lib, g, inputs):
    for i, v in enumerate(inputs):
        g.u[i] = v
    y = (D * len(G.OUTPUT_NAMES))()
    lib.guidance_outputs(ctypes.byref(g), y)
    return list(y)


def guidance_step(lib, g, t, h, inputs):
    for i, v in enumerate(inputs):
        g.u[i] = v
    msg = ctypes.create_string_buffer(MSG)
    rc = lib.guidance_step(ctypes.byref(g), t, h, msg, MSG)
    return rc, msg.value.decode()


def plant_state_values(pl):
    """State of a C plant as the values of SixDofPlant.get_state() (surfaced_at None or a float)."""
    return list(pl.s.x), pl.s.t, (pl.s.surfaced_at if pl.s.surfaced else None)


PLANT_STATE_NAMES = (*S.STATE_NAMES, "t")
GUIDANCE_STATE_NAMES = ("n", "t", "t0", *(f"held.{n}" for n in G.OUTPUT_NAMES))


def assert_same_plant_state(pl, plant, where):
    x, t, surfaced_at = plant_state_values(pl)
    assert_same(PLANT_STATE_NAMES, [*x, t], [*plant.x, plant.t], where)
    assert (surfaced_at is None) == (plant.surfaced_at is None), (
        f"{where}: surfaced_at {surfaced_at} vs {plant.surfaced_at}"
    )
    if surfaced_at is not None:
        assert_same(("surfaced_at",), [surfaced_at], [plant.surfaced_at], where)


def assert_same_guidance_state(g, gd, where):
    assert (g.s.has_held == 1) == (gd.held is not None), f"{where}: held {g.s.has_held} vs {gd.held}"
    held_c = list(g.s.held) if g.s.has_held else [0.0] * 6
    held_py = list(gd.held) if gd.held is not None else [0.0] * 6
    assert g.s.n == gd.n, f"{where}: first differing variable n: C {g.s.n}, Python {gd.n}"
    assert_same(GUIDANCE_STATE_NAMES[1:], [g.s.t, g.s.t0, *held_c], [gd.t, gd.t0, *held_py], where)
