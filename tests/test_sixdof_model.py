"""Tests of the 6-DOF plant (auvcosim.models.sixdof, eqs. (1)-(3)) and its parameters.

Layers: closed forms (hydrostatic periods, surge tanh law, reduced-model formulas), invariants
(rest, trim, energy, signs), and integrator order. Everything runs in a few seconds.
"""

import ast
import dataclasses
import math
import pathlib
import random

import numpy as np
import pytest
from numpy.testing import assert_allclose

from auvcosim.models import sixdof
from auvcosim.models.sixdof import (
    DELTA_D,
    DELTA_E,
    DELTA_R,
    NX,
    PHI,
    PSI,
    THETA,
    THRUST,
    VX,
    VY,
    VZ,
    WX,
    WY,
    WZ,
    Y,
    Z,
    cruise_inputs,
    cruise_state,
    level_trim,
    mechanical_energy,
    outputs,
    rhs,
    rk4_step,
    step,
)
from auvcosim.models.sixdof_params import (
    SECTION5_YAW,
    SIXDOF_SOURCES,
    SIXDOF_UNITS,
    V_REF,
    SixDofParameterError,
    SixDofParams,
    cruise_speed,
    reduced_pitch,
    reduced_yaw,
    validate_params,
)

ROOT = pathlib.Path(__file__).resolve().parents[1]
P = SixDofParams()
NEUTRAL = dataclasses.replace(P, delta_G=0.0)
COUPLED = dataclasses.replace(P, x_c=0.02, lambda26=3.0, lambda35=-3.0, z_c=0.004)


def simulate(p, x, u, t_end, h):
    """Fixed-step RK4 from t = 0; returns (times, states) with the initial state included."""
    n = int(round(t_end / h))
    xs = [list(x)]
    for i in range(n):
        x = rk4_step(rhs, i * h, x, u, p, h)
        xs.append(x)
    return np.arange(n + 1) * h, np.array(xs)


def jacobian(p, x0, u0, eps=1e-6):
    """Central-difference Jacobians (A, B) of rhs at (x0, u0)."""

    def f(x, u):
        return np.array(rhs(0.0, list(x), list(u), p))

    x0 = np.asarray(x0, float)
    u0 = np.asarray(u0, float)
    a = np.zeros((NX, NX))
    b = np.zeros((NX, len(u0)))
    for j in range(NX):
        d = np.zeros(NX)
        d[j] = eps * max(1.0, abs(x0[j]))
        a[:, j] = (f(x0 + d, u0) - f(x0 - d, u0)) / (2.0 * d[j])
    for j in range(len(u0)):
        d = np.zeros(len(u0))
        d[j] = eps * max(1.0, abs(u0[j]))
        b[:, j] = (f(x0, u0 + d) - f(x0, u0 - d)) / (2.0 * d[j])
    return a, b


def zero_crossing_period(t, s):
    """Mean period from the upward zero crossings of s(t) (linear interpolation)."""
    up = [t[i] - s[i] * (t[i + 1] - t[i]) / (s[i + 1] - s[i]) for i in range(len(s) - 1) if s[i] < 0.0 <= s[i + 1]]
    assert len(up) >= 2, "need two upward zero crossings"
    return (up[-1] - up[0]) / (len(up) - 1)


# ------------------------------------------------------------------ bundling constraint, params


@pytest.mark.parametrize("module", ["sixdof.py", "sixdof_params.py"])
def test_models_import_only_the_standard_library(module):
    tree = ast.parse((ROOT / "src" / "auvcosim" / "models" / module).read_text(encoding="utf-8"))
    absolute = set()
    relative = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            absolute.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                relative.add(node.module)
            else:
                absolute.add(node.module.split(".")[0])
    assert absolute <= {"math", "dataclasses", "typing"}
    assert relative <= {"sixdof_params", "errors", "integrators"}


def test_every_parameter_has_unit_source_and_doc_row():
    names = [f.name for f in dataclasses.fields(SixDofParams)]
    assert set(SIXDOF_UNITS) == set(names)
    assert set(SIXDOF_SOURCES) == set(names)
    assert all(SIXDOF_SOURCES[n].strip() for n in names)
    doc = (ROOT / "docs" / "sixdof-parameters.md").read_text(encoding="utf-8")
    missing = [n for n in names if f"`{n}`" not in doc]
    assert missing == []


def test_table1_values_are_kept_as_printed():
    printed = {
        "C_xs": -0.45,
        "thrust_default": 540.0,
        "delta_G": 102.0,
        "C_y_alpha": 1.98,
        "C_z_beta": -1.92,
        "m_x_beta": -0.01,
        "C_y_delta_e": 4.62,
        "C_z_delta_r": -5.89,
        "m_x_delta_d": -0.04,
        "C_y_omega_z": 0.67,
        "C_z_omega_y": -0.67,
        "m_x_omega_x": -0.15,
        "m_z_alpha": 0.31,
        "m_x_omega_y": 0.002,
        "J_y": 23.8,
        "J_z": 23.8,
        "J_x": 0.56,
        "L": 2.015,
        "D": 0.2,
    }
    for name, value in printed.items():
        assert getattr(P, name) == value, name
        assert "Table 1" in SIXDOF_SOURCES[name] or "Section 6" in SIXDOF_SOURCES[name], name
    assert P.m_y_beta == pytest.approx(P.m_z_alpha)  # the corrected m_y^beta (paper notes §6)
    assert P.S == pytest.approx(math.pi * 0.2**2 / 4.0, rel=1e-15)


def test_validate_params_lists_problems_by_name():
    assert validate_params(P) == []
    assert P.problems() == []
    bad = dataclasses.replace(P, m=-1.0, lambda22=-2.0)
    found = validate_params(bad)
    assert any(msg.startswith("m = -1.0 kg") for msg in found)
    singular = dataclasses.replace(P, x_c=10.0)
    assert any("mass matrix singular" in msg for msg in validate_params(singular))
    with pytest.raises(ValueError, match=r"m = -1\.0 kg is out of range"):
        bad.check()
    with pytest.raises(SixDofParameterError, match="finite"):
        dataclasses.replace(P, rho=float("nan")).check()


# ------------------------------------------------------------------ hydrostatics at zero speed


def test_neutral_vehicle_at_rest_stays_at_rest():
    x0 = cruise_state(NEUTRAL, v=0.0, depth=30.0)
    assert rhs(0.0, x0, [0.0] * 4, NEUTRAL) == [0.0] * NX
    x = step(0.0, x0, [0.0] * 4, NEUTRAL, 5.0, substeps=50)
    assert_allclose(x, x0, atol=0.0)


def test_heavy_vehicle_at_rest_sinks():
    x0 = cruise_state(P, v=0.0, depth=30.0)
    dx = rhs(0.0, x0, [0.0] * 4, P)
    assert dx[VY] == pytest.approx(-P.delta_G / (P.m + P.lambda22), rel=1e-14)
    assert [dx[i] for i in range(NX) if i != VY] == [0.0] * (NX - 1)
    t, xs = simulate(P, x0, [0.0] * 4, 0.2, 0.002)
    depth = -xs[:, Y]
    assert np.all(np.diff(depth) > 0.0)
    # free fall with the added mass, before the cross-flow force builds up (< 3 % at 0.2 s)
    assert depth[-1] - 30.0 == pytest.approx(0.5 * P.delta_G / (P.m + P.lambda22) * 0.2**2, rel=0.03)


@pytest.mark.parametrize("axis", ["roll", "pitch"])
def test_cg_below_cb_restores_with_closed_form_period(axis):
    angle, rate, inertia = {
        "roll": (PHI, WX, NEUTRAL.J_x + NEUTRAL.lambda44),
        "pitch": (THETA, WZ, NEUTRAL.J_z + NEUTRAL.lambda66),
    }[axis]
    h_cg = -NEUTRAL.y_c  # CG 1.5 cm below CB
    stiffness = NEUTRAL.m * NEUTRAL.g * h_cg  # G*h [N m/rad]
    x0 = cruise_state(NEUTRAL, v=0.0)
    x0[angle] = 0.01
    d0 = rhs(0.0, x0, [0.0] * 4, NEUTRAL)
    assert d0[rate] < 0.0  # restoring
    assert d0[rate] == pytest.approx(-stiffness * math.sin(0.01) / inertia, rel=1e-12)
    period = 2.0 * math.pi * math.sqrt(inertia / stiffness)
    h = period / 400.0
    t, xs = simulate(NEUTRAL, x0, [0.0] * 4, 2.2 * period, h)
    assert zero_crossing_period(t, xs[:, angle]) == pytest.approx(period, rel=1e-3)
    assert np.max(np.abs(xs[:, angle])) == pytest.approx(0.01, rel=1e-6)  # undamped at v = 0
    energy = [mechanical_energy(x, NEUTRAL) for x in xs]
    assert np.ptp(energy) < 1e-9 * stiffness


# ------------------------------------------------------------------ straight cruise


def test_cruise_speed_is_thrust_drag_balance():
    v_star = cruise_speed(P)
    assert v_star == pytest.approx(math.sqrt(2 * 540.0 / (1025.0 * P.S * 0.45)), rel=1e-14)
    assert v_star == pytest.approx(8.633, abs=1e-3)


def test_neutral_straight_cruise_holds_speed():
    v_star = cruise_speed(NEUTRAL)
    x0 = cruise_state(NEUTRAL, depth=30.0)
    t, xs = simulate(NEUTRAL, x0, cruise_inputs(NEUTRAL), 10.0, 0.01)
    speed = np.sqrt(xs[:, VX] ** 2 + xs[:, VY] ** 2 + xs[:, VZ] ** 2)
    assert_allclose(speed, v_star, rtol=1e-12)
    assert_allclose(xs[:, Y], -30.0, atol=1e-12)
    assert_allclose(xs[:, 0], v_star * t, rtol=1e-12)


def test_surge_from_half_speed_follows_tanh_closed_form():
    v_star = cruise_speed(NEUTRAL)
    mass = NEUTRAL.m + NEUTRAL.lambda11
    k = 0.5 * NEUTRAL.rho * NEUTRAL.S * -NEUTRAL.C_xs
    x0 = cruise_state(NEUTRAL, v=0.5 * v_star)
    t, xs = simulate(NEUTRAL, x0, cruise_inputs(NEUTRAL), 10.0, 0.01)
    # (m + l11) v' = T - k v^2  ->  v = v* tanh(k v* t / (m + l11) + atanh(1/2))
    exact = v_star * np.tanh(k * v_star * t / mass + math.atanh(0.5))
    assert_allclose(xs[:, VX], exact, rtol=1e-9)
    assert np.all(np.diff(xs[:, VX]) >= 0.0)
    assert abs(xs[-1, VX] - v_star) < 1e-6 * v_star


def test_level_trim_of_the_heavy_vehicle_is_an_equilibrium():
    x0, u0 = level_trim(P, depth=30.0)
    d0 = rhs(0.0, x0, u0, P)
    assert max(abs(d0[i]) for i in range(PSI, NX)) < 1e-12
    assert abs(d0[Y]) < 1e-12  # level path
    assert 0.0 < x0[THETA] < 0.1 and x0[THETA] == pytest.approx(outputs(x0).alpha, abs=1e-15)
    assert -0.02 < u0[DELTA_E] < 0.0  # about -0.5 deg of elevator
    t, xs = simulate(P, x0, u0, 10.0, 0.01)
    speed = np.sqrt(xs[:, VX] ** 2 + xs[:, VY] ** 2)
    assert_allclose(speed, speed[0], rtol=1e-9)
    assert_allclose(-xs[:, Y], 30.0, atol=1e-6)
    # with DeltaG = 0 the trim is the straight cruise at v*
    xn, un = level_trim(NEUTRAL)
    assert_allclose(xn, cruise_state(NEUTRAL), atol=1e-12)
    assert_allclose(un, cruise_inputs(NEUTRAL), atol=1e-12)


def test_untrimmed_heavy_vehicle_keeps_speed_but_pitches_up():
    """Zero fins, default DeltaG: the net weight needs alpha > 0, whose moment (m_z^alpha > 0)
    pitches the bow up; the speed changes only through DeltaG*sin(theta)."""
    v_star = cruise_speed(P)
    t, xs = simulate(P, cruise_state(P, depth=30.0), cruise_inputs(P), 10.0, 0.01)
    speed = np.sqrt(xs[:, VX] ** 2 + xs[:, VY] ** 2 + xs[:, VZ] ** 2)
    assert np.max(np.abs(speed / v_star - 1.0)) < 0.1
    assert xs[-1, THETA] > 0.5
    assert_allclose(xs[:, [PSI, PHI, VZ, WX, WY, Z]], 0.0, atol=1e-12)  # planes decoupled


# ------------------------------------------------------------------ linearisation, reduced models


@pytest.mark.parametrize("p", [P, COUPLED], ids=["default", "coupled-added-mass"])
def test_yaw_sub_block_matches_derived_c1_to_c6(p):
    v = cruise_speed(p)
    x0 = cruise_state(p)
    a, b = jacobian(p, x0, cruise_inputs(p))
    y = reduced_yaw(p, v)
    fd = {
        "c1": a[WY, WY],
        "c2": v * a[WY, VZ],
        "c3": b[WY, DELTA_R],
        "c4": a[VZ, WY] / v,
        "c5": a[VZ, VZ],
        "c6": b[VZ, DELTA_R] / v,
    }
    for name, value in fd.items():
        assert value == pytest.approx(getattr(y, name), rel=1e-6, abs=1e-9), name
    # sign pattern of paper notes §1 / Section 5
    assert y.c1 < 0 < y.c2 and y.c3 > 0 and y.c4 > 0 and y.c5 < 0 and y.c6 < 0
    # psi_dot = omega_y at level cruise (eq. (2))
    assert a[PSI, WY] == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("p", [P, COUPLED], ids=["default", "coupled-added-mass"])
def test_pitch_sub_block_matches_derived_analogue(p):
    v = cruise_speed(p)
    x0 = cruise_state(p)
    a, b = jacobian(p, x0, cruise_inputs(p))
    d0 = rhs(0.0, x0, cruise_inputs(p), p)
    pt = reduced_pitch(p, v)
    fd = {
        "c1": a[WZ, WZ],
        "c2": -v * a[WZ, VY],
        "c3": b[WZ, DELTA_E],
        "c4": -a[VY, WZ] / v,
        "c5": a[VY, VY],
        "c6": -b[VY, DELTA_E] / v,
        "g1": a[WZ, THETA],
        "g2": -a[VY, THETA] / v,
        "f1": d0[WZ],
        "f2": -d0[VY] / v,
    }
    for name, value in fd.items():
        assert value == pytest.approx(getattr(pt, name), rel=1e-6, abs=1e-9), name
    assert pt.c1 < 0 < pt.c2 and pt.c3 > 0 and pt.c4 > 0 and pt.c5 < 0 and pt.c6 < 0
    assert pt.g1 < 0  # CG below CB restores pitch
    assert a[THETA, WZ] == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("plane", ["yaw", "pitch"])
def test_small_fin_step_response_follows_reduced_model(plane):
    """6-DOF response to a 0.002 rad fin step from neutral cruise vs the reduced linear model."""
    p = NEUTRAL
    v = cruise_speed(p)
    delta = 0.002
    x0 = cruise_state(p)
    u = cruise_inputs(p)
    if plane == "yaw":
        r = reduced_yaw(p, v)
        u[DELTA_R] = delta
    else:
        r = reduced_pitch(p, v)
        u[DELTA_E] = delta

    def reduced(t, z, uu, pp):  # z = [angle, w, flow angle]
        return [
            z[1],
            r.c1 * z[1] + r.c2 * z[2] + r.c3 * uu[0] + r.g1 * z[0],
            r.c4 * z[1] + r.c5 * z[2] + r.c6 * uu[0] + r.g2 * z[0],
        ]

    h = 0.002
    t, xs = simulate(p, x0, u, 2.0, h)
    z = [0.0, 0.0, 0.0]
    zs = [z]
    for i in range(len(t) - 1):
        z = rk4_step(reduced, i * h, z, [delta], None, h)
        zs.append(z)
    zs = np.array(zs)
    if plane == "yaw":
        full = np.column_stack([xs[:, PSI], xs[:, WY], [outputs(x).beta for x in xs]])
    else:
        full = np.column_stack([xs[:, THETA], xs[:, WZ], [outputs(x).alpha for x in xs]])
    for k in range(3):
        scale = np.max(np.abs(zs[:, k]))
        assert scale > 0.0
        assert np.max(np.abs(full[:, k] - zs[:, k])) < 1e-3 * scale, k


def test_derived_yaw_model_reproduces_section5_at_reference_speed():
    y = reduced_yaw(P, V_REF)
    s5 = SECTION5_YAW
    # exact up to the rounding of m, lambda and the fitted moment coefficients
    for name, rel in (("c1", 2e-3), ("c3", 2e-3), ("c4", 3e-3), ("c6", 5e-3)):
        assert getattr(y, name) == pytest.approx(s5[name], rel=rel), name
    # documented mismatches: c2 with m_y^beta = m_z^alpha, c5 fixed by Table 1's C_z^beta
    assert y.c2 == pytest.approx(s5["c2"], rel=0.06)
    assert y.c5 / s5["c5"] == pytest.approx(1.49, abs=0.01)
    # closed forms of the docstring (x_c = lambda35 = 0)
    q_s = 0.5 * P.rho * V_REF**2 * P.S
    assert y.c3 == pytest.approx(q_s * P.L * P.m_y_delta_r / (P.J_y + P.lambda55), rel=1e-14)
    assert y.c4 == pytest.approx((P.m + 0.5 * P.rho * P.S * P.L * P.C_z_omega_y) / (P.m + P.lambda33), rel=1e-14)


def test_tail_fin_reading_would_flip_c6():
    """The documented alternative: fin forces of a tail fin with our deflection signs."""
    tail = dataclasses.replace(P, C_z_delta_r=-P.C_z_delta_r, C_y_delta_e=-P.C_y_delta_e)
    y = reduced_yaw(tail, V_REF)
    assert y.c3 > 0 and y.c6 > 0
    assert reduced_pitch(tail, V_REF).c6 > 0


@pytest.mark.parametrize("v", [V_REF, cruise_speed(P)])
def test_open_loop_yaw_and_pitch_modes_are_stable(v):
    y = reduced_yaw(P, v)
    ev_yaw = np.linalg.eigvals([[y.c1, y.c2], [y.c4, y.c5]])
    assert np.all(ev_yaw.real < 0.0) and np.all(ev_yaw.imag == 0.0)
    assert y.c1 * y.c5 > y.c2 * y.c4  # stable despite m_y^beta > 0 (Munk)
    pt = reduced_pitch(P, v)
    ev_pitch = np.linalg.eigvals([[pt.c1, pt.c2, pt.g1], [pt.c4, pt.c5, pt.g2], [1.0, 0.0, 0.0]])
    assert np.all(ev_pitch.real < 0.0)
    # Section 5's own model, for comparison: eigenvalues -5.38 and -0.588 (paper notes §1)
    s5 = SECTION5_YAW
    assert_allclose(
        sorted(np.linalg.eigvals([[s5["c1"], s5["c2"]], [s5["c4"], s5["c5"]]]).real), [-5.381, -0.588], atol=1e-3
    )


def test_full_linearisation_at_trim_has_no_unstable_mode():
    x0, u0 = level_trim(P)
    a, _ = jacobian(P, x0, u0)
    ev = np.linalg.eigvals(a)
    assert np.max(ev.real) < 1e-7
    assert np.sum(np.abs(ev) < 1e-7) == 4  # x, y, z and psi are cyclic
    assert np.min(ev.real) == pytest.approx(-150.3, abs=1.0)  # roll damping (step-size limit)


# ------------------------------------------------------------------ energy and signs


def test_unpowered_vehicle_does_not_gain_mechanical_energy():
    rng = random.Random(20160628)
    for _ in range(8):
        x = cruise_state(P, v=rng.uniform(1.0, 9.0), depth=30.0)
        for i, s in ((VY, 1.0), (VZ, 1.0), (WX, 1.0), (WY, 0.5), (WZ, 0.5), (THETA, 0.5), (PHI, 0.5), (PSI, 1.0)):
            x[i] = rng.uniform(-s, s)
        _, xs = simulate(P, x, [0.0] * 4, 1.0, 0.002)
        energy = np.array([mechanical_energy(xi, P) for xi in xs])
        assert np.max(np.diff(energy)) <= 1e-9 * abs(energy[0])
        assert energy[-1] < energy[0]


def test_positive_rudder_turns_left():
    x0, u0 = level_trim(P)
    u = list(u0)
    u[DELTA_R] = 0.05
    d0 = rhs(0.0, x0, u, P)
    assert d0[WY] > 0.0
    assert d0[WY] == pytest.approx(reduced_yaw(P, outputs(x0).v).c3 * 0.05, rel=0.01)
    t, xs = simulate(P, x0, u, 1.0, 0.005)
    assert np.all(np.diff(xs[:, PSI]) > 0.0) and xs[-1, PSI] > 0.05


def test_positive_elevator_pitches_bow_up():
    x0, u0 = level_trim(P)
    u = list(u0)
    u[DELTA_E] += 0.05
    assert rhs(0.0, x0, u, P)[WZ] > 0.0
    t, xs = simulate(P, x0, u, 1.0, 0.005)
    assert np.all(np.diff(xs[:, THETA]) > 0.0) and xs[-1, THETA] - x0[THETA] > 0.05


def test_positive_differential_deflection_rolls_to_port():
    """Documented sign: m_x^delta_d < 0 (Table 1), so a positive delta_d gives omega_x_dot < 0."""
    x0, u0 = level_trim(P)
    u = list(u0)
    u[DELTA_D] = 0.05
    d0 = rhs(0.0, x0, u, P)
    v = outputs(x0).v
    expected = 0.5 * P.rho * v * v * P.S * P.L * P.m_x_delta_d * 0.05 / (P.J_x + P.lambda44)
    assert d0[WX] < 0.0 and d0[WX] == pytest.approx(expected, rel=1e-12)
    t, xs = simulate(P, x0, u, 0.5, 0.002)
    assert xs[-1, PHI] < 0.0


# ------------------------------------------------------------------ integrator, interface


def test_rk4_is_fourth_order_on_the_full_model():
    x0 = cruise_state(P, depth=30.0)
    x0[WY], x0[WX], x0[VZ], x0[PHI], x0[WZ] = 0.2, 0.5, 0.3, 0.2, -0.1
    u = [0.05, -0.03, 0.02, 540.0]

    def final(h):
        return simulate(P, x0, u, 1.0, h)[1][-1]

    ref = final(0.00025)
    e1 = np.linalg.norm(final(0.002) - ref)
    e2 = np.linalg.norm(final(0.001) - ref)
    assert 12.0 <= e1 / e2 <= 20.0


def test_rk4_step_is_generic_and_step_uses_substeps():
    # any rhs: x' = -x, one step of h against the RK4 polynomial 1 - h + h^2/2 - h^3/6 + h^4/24
    h = 0.1
    x1 = rk4_step(lambda t, x, u, p: [-x[0]], 0.0, [1.0], None, None, h)
    assert x1[0] == pytest.approx(1 - h + h**2 / 2 - h**3 / 6 + h**4 / 24, rel=1e-15)
    x0, u0 = level_trim(P)
    u = list(u0)
    u[DELTA_R] = 0.02
    manual = list(x0)
    for i in range(4):
        manual = rk4_step(rhs, 1.0 + i * 0.0025, manual, u, P, 0.0025)
    assert step(1.0, x0, u, P, 0.01, substeps=4) == manual
    assert x0 == level_trim(P)[0]  # caller's list not mutated


def test_step_rejects_bad_arguments_by_name():
    x0 = cruise_state(P)
    u = cruise_inputs(P)
    with pytest.raises(ValueError, match=r"h = 0\.0 s is out of range"):
        step(0.0, x0, u, P, 0.0)
    with pytest.raises(ValueError, match="substeps = 0"):
        step(0.0, x0, u, P, 0.01, substeps=0)
    with pytest.raises(ValueError, match=r"len\(u\) = 3"):
        step(0.0, x0, u[:3], P, 0.01)
    bad = list(x0)
    bad[THETA] = math.pi / 2
    with pytest.raises(SixDofParameterError, match="singularity"):
        rhs(0.0, bad, u, P)


def test_outputs_flow_angles_and_depth():
    o = outputs(cruise_state(P, v=0.0, depth=12.5))
    assert (o.v, o.alpha, o.beta, o.depth) == (0.0, 0.0, 0.0, 12.5)
    x = cruise_state(P, v=8.0)
    x[VY], x[VZ] = -0.8, 0.4
    o = outputs(x)
    assert o.alpha == pytest.approx(math.atan(0.8 / 8.0), rel=1e-15)  # -atan(v_y/v_x)
    assert o.beta == pytest.approx(math.atan(0.4 / math.hypot(8.0, 0.8)), rel=1e-15)
    assert o.v == pytest.approx(math.sqrt(64.0 + 0.64 + 0.16), rel=1e-15)
    assert set(o.as_dict()) >= {
        "x",
        "y",
        "z",
        "depth",
        "psi",
        "theta",
        "phi",
        "wx",
        "wy",
        "wz",
        "vx",
        "vy",
        "vz",
        "v",
        "alpha",
        "beta",
    }
    assert sixdof.STATE_NAMES[WY] == "wy" and sixdof.INPUT_NAMES[THRUST] == "T"


def test_kinematics_match_rotation_conventions():
    """Eq. (1)-(2): yaw positive turning left (body x towards -Z), pitch bow up (x towards +Y)."""
    x = cruise_state(P, v=1.0)
    x[PSI] = 0.3
    d = rhs(0.0, x, [0.0] * 4, NEUTRAL)
    assert d[0] == pytest.approx(math.cos(0.3)) and d[Z] == pytest.approx(-math.sin(0.3))
    x = cruise_state(P, v=1.0)
    x[THETA] = 0.3
    d = rhs(0.0, x, [0.0, 0.0, 0.0, 0.0], NEUTRAL)
    assert d[Y] == pytest.approx(math.sin(0.3))
    r = np.array(sixdof.rotation_matrix(0.4, -0.3, 0.7))
    assert_allclose(r @ r.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-15)  # right-handed frame
