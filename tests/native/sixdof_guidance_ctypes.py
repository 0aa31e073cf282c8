"""ctypes mirrors of the native 6-DOF plant and climb guidance (models/sixdof.h, guidance.h), the
bit-for-bit comparison the back-to-back tests use, and the Section 6 climb loop they replay.

The structs here must have the C layout: :func:`check_layout` compiles a probe that prints the C
``sizeof`` and ``offsetof`` of every field and compares them with these mirrors.
"""

import ctypes
import dataclasses
import math
import struct
import subprocess

from auvcosim.models import guidance as G
from auvcosim.models import sixdof as S
from auvcosim.models.actuator import Actuator, ActuatorParams
from auvcosim.models.controller import Controller, ControllerParams
from auvcosim.models.sixdof_params import SixDofParams
from auvcosim.systems.climb import HORIZON, PLANT_STEP, variant_parameters

D = ctypes.c_double
MSG = 4096  # bytes of the message buffers (the longest parameter message is about 2 kB)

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


def bind(lib):
    """Declare the signatures of the native functions on ``lib`` (a ctypes.CDLL); returns it."""
    P, INT, CP, SZ = ctypes.POINTER, ctypes.c_int, ctypes.c_char_p, ctypes.c_size_t
    sig = {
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

    ``nan_equal``: any NaN equals any NaN (CPython's math.atan2 returns its own NaN where C's passes the
    argument's on, so sign and payload of a NaN may differ; no state or output of a run is ever NaN)."""
    for name, c, py in zip(names, c_values, py_values, strict=True):
        if nan_equal and math.isnan(c) and math.isnan(py):
            continue
        if bits(c) != bits(py):
            return f"{where}: first differing variable {name}: C {hexf(c)} ({c!r}), Python {hexf(py)} ({py!r})"
    return None


def assert_same(names, c_values, py_values, where, nan_equal=False):
    diff = first_difference(names, list(c_values), list(py_values), where, nan_equal)
    assert diff is None, diff


# -- instances ----------------------------------------------------------------------------------


def c_params(p):
    """A SixdofParams struct from a Python SixDofParams."""
    return SixdofParams(**{n: getattr(p, n) for n in PARAM_NAMES})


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


# -- the Section 6 climb, pure models in our master's Gauss-Seidel order ---------------------------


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
