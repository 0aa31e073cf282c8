"""Pure models against closed forms and invariants (no FMI involved)."""

import math
import random

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.linalg import expm

from auvcosim.models import actuator as A
from auvcosim.models import controller as C
from auvcosim.models import heading as H
from auvcosim.models.errors import ParameterError
from auvcosim.models.integrators import rk4_integrate

DEG = math.pi / 180


def test_linear_heading_matches_matrix_exponential():
    p = H.HeadingParams()  # reading C, no disturbance
    a, b = H.state_matrices(p)
    a, b = np.array(a), np.array(b)
    u = np.array([2.0 * DEG, 0.05])  # delta_r, D held constant
    x0 = np.array([10 * DEG, 3 * DEG, 0.0])
    t_end = 2.0
    # augmented exponential: d/dt [x; u] = [[A, B], [0, 0]] [x; u]
    m = np.zeros((5, 5))
    m[:3, :3], m[:3, 3:] = a, b
    exact = (expm(m * t_end) @ np.concatenate([x0, u]))[:3]
    plant = H.HeadingPlant(p, *x0, substeps=1)
    for k in range(2000):
        plant.step(k * 1e-3, 1e-3, *u)
    assert_allclose(plant.x, exact, rtol=0, atol=1e-10)


def test_rk4_is_fourth_order():
    p = H.HeadingParams(disturbance=True)
    x0 = [10 * DEG, 3 * DEG, 0.0]
    u = (1.0 * DEG, 0.0)

    def run(h):
        n = int(round(1.0 / h))
        x = list(x0)
        for k in range(n):
            x = rk4_integrate(H.rhs, k * h, x, u, p, h, 1)
        return np.array(x)

    ref = run(1e-4)
    e1 = np.max(np.abs(run(0.04) - ref))
    e2 = np.max(np.abs(run(0.02) - ref))
    assert 14.0 < e1 / e2 < 18.0, e1 / e2


def test_open_loop_is_stable_with_notes_eigenvalues():
    a, _ = H.state_matrices(H.HeadingParams())
    ev = sorted(np.linalg.eigvals(np.array(a)[1:, 1:]).real)
    assert_allclose(ev, [-5.38, -0.588], atol=0.01)


@pytest.mark.parametrize("m_l,m_r,b_l,b_r", [(0.3, 0.12, 1.3 * DEG, 1.0 * DEG), (1.0, 2.0, 0.1, 0.3)])
def test_dead_zone_continuity_and_slopes(m_l, m_r, b_l, b_r):
    def dz(u):
        return A.dead_zone(u, m_l, m_r, b_l, b_r)

    eps = 1e-9
    assert abs(dz(b_r + eps) - dz(b_r - eps)) < 1e-8  # continuous at +b_r
    assert abs(dz(-b_l + eps) - dz(-b_l - eps)) < 1e-8  # continuous at -b_l
    assert dz(0.0) == 0.0 and dz(b_r * 0.99) == 0.0 and dz(-b_l * 0.99) == 0.0
    h = 1e-3
    assert_allclose((dz(b_r + 2 * h) - dz(b_r + h)) / h, m_r, rtol=1e-9)
    assert_allclose((dz(-b_l - h) - dz(-b_l - 2 * h)) / h, m_l, rtol=1e-9)
    # DZ(u) = m(u) u + sigma(u), eq. (21)-(22) corrected
    for u in (-1.0, -b_l, -0.5 * b_l, 0.0, 0.5 * b_r, b_r, 1.0):
        m = m_r if u > 0 else m_l
        assert_allclose(m * u + A.dead_zone_sigma(u, m_l, m_r, b_l, b_r), dz(u), atol=1e-15)


@pytest.mark.parametrize("layout", [A.LAYOUT_X, A.LAYOUT_PLUS])
def test_pseudo_inverse_times_mixing_is_identity(layout):
    m, pinv = A.mixing_matrix(layout)
    assert_allclose(np.array(pinv) @ np.array(m), np.eye(3), atol=1e-15)
    if layout == A.LAYOUT_X:
        assert_allclose(np.array(m).T @ np.array(m), 4 * np.eye(3), atol=0)


@pytest.mark.parametrize("layout", [A.LAYOUT_X, A.LAYOUT_PLUS])
def test_positive_delta_r_gives_positive_yaw_acceleration(layout):
    act = A.Actuator(A.ActuatorParams(layout=layout))
    out = act.outputs(5 * DEG, 0.0, 0.0)
    assert out["delta_r"] > 0 and abs(out["delta_e"]) < 1e-15
    if layout == A.LAYOUT_PLUS:
        assert abs(out["delta_d"]) < 1e-15
    else:  # X fins see +r and -r: the non-symmetric dead-zone (m_l != m_r) leaks into roll
        p = act.params

        def dz(u):
            return A.dead_zone(u, p.m_l, p.m_r, p.b_l, p.b_r)

        assert_allclose(out["delta_d"], (dz(5 * DEG) + dz(-5 * DEG)) / 2, atol=1e-15)
    w_dot = H.rhs(0.0, [0.0, 0.0, 0.0], (out["delta_r"], 0.0), H.HeadingParams())[H.W]
    assert w_dot > 0  # paper's frame: y up, yaw positive turning left


@pytest.mark.parametrize("allocation", [A.ALLOC_CLIP, A.ALLOC_SCALE])
@pytest.mark.parametrize("layout", [A.LAYOUT_X, A.LAYOUT_PLUS])
def test_saturation_never_exceeded(layout, allocation):
    rng = random.Random(1234)
    act = A.Actuator(A.ActuatorParams(layout=layout, allocation=allocation))
    limit = act.params.delta_max
    for _ in range(2000):
        cmd = [rng.uniform(-3.0, 3.0) for _ in range(3)]
        out = act.outputs(*cmd)
        assert max(abs(out[f"fin{i}"]) for i in range(1, 5)) <= limit + 1e-15


def test_clip_distorts_and_scale_keeps_direction_notes_example():
    unit = dict(m_l=1.0, m_r=1.0, b_l=0.0, b_r=0.0, delta_max=1.0, layout=A.LAYOUT_X)
    d, e, r = 0.2, 0.9, 0.6
    clip = A.Actuator(A.ActuatorParams(allocation=A.ALLOC_CLIP, **unit)).outputs(r, e, d)
    assert_allclose([clip["delta_d"], clip["delta_e"], clip["delta_r"]], [0.10, 0.65, 0.35], atol=1e-12)
    scale = A.Actuator(A.ActuatorParams(allocation=A.ALLOC_SCALE, **unit)).outputs(r, e, d)
    got = np.array([scale["delta_d"], scale["delta_e"], scale["delta_r"]])
    assert_allclose(got, np.array([d, e, r]) / 1.7, atol=1e-12)
    # deficit of anti-windup: M+ (delta - DZ(M u))
    assert_allclose(scale["du_r"], r / 1.7 - r, atol=1e-12)


def test_servo_lag_and_rate_limit():
    p = A.ActuatorParams(tau_servo=0.05, layout=A.LAYOUT_PLUS, m_l=1.0, m_r=1.0, b_l=0.0, b_r=0.0)
    act = A.Actuator(p)
    act.step(0.0, 0.05, 0.1, 0.0, 0.0)
    assert_allclose(act.outputs(0.1, 0, 0)["fin1"], 0.1 * (1 - math.exp(-1)), rtol=1e-12)
    act = A.Actuator(A.ActuatorParams(rate_max=1.0, m_l=1.0, m_r=1.0, b_l=0.0, b_r=0.0))
    act.step(0.0, 0.01, 0.1, 0.0, 0.0)
    assert_allclose(act.outputs(0.1, 0, 0)["fin1"], 0.01, rtol=1e-12)


def _aw_run(mode, steps=2000):
    p = C.ControllerParams(law=C.LAW_ASMC_DO_AW, mode=mode)
    ctl = C.Controller(p)
    for k in range(steps):
        ctl.step(k * 1e-3, 1e-3, (0.1, 0.0, 0.0, 12 * DEG, -0.05, 0.5))  # a saturated actuator
    return ctl.outputs((0.1, 0.0, 0.0, 12 * DEG, -0.05, 0.5))["w_aw"]


def test_literal_anti_windup_stays_zero_while_robust_activates():
    assert _aw_run(C.MODE_LITERAL) == 0.0
    w_aw = _aw_run(C.MODE_ROBUST)
    assert_allclose(w_aw, -0.05 / 20.0, rtol=1e-3)  # linear compensator settles at du/kstar


def test_literal_anti_windup_from_above_iota_decays_and_freezes():
    p = C.ControllerParams(law=C.LAW_ASMC_DO_AW, w_aw_0=0.01, iota=1e-3)
    ctl = C.Controller(p)
    for k in range(3000):
        ctl.step(k * 1e-3, 1e-3, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    w = ctl.x[C.I_WAW]
    assert 0.0 < w < 1e-3 + 20 * 1e-3 * 1e-3  # crossed into the band and froze just below iota


def test_sampled_and_held_output():
    p = C.ControllerParams(law=C.LAW_PID, sample_period=0.01)
    ctl = C.Controller(p)
    y = (0.1, 0.0, 0.0, 0.0, 0.0, 0.0)
    u0 = ctl.outputs(y)["u"]
    ctl.step(0.0, 0.004, y)
    # between samples the output is held even though the input changes
    assert ctl.outputs((0.3, 0.0, 0.0, 0.0, 0.0, 0.0))["u"] == u0
    ctl.step(0.004, 0.006, y)
    # at the next sample instant the output reflects the current input (feedthrough)
    assert ctl.outputs((0.3, 0.0, 0.0, 0.0, 0.0, 0.0))["u"] != u0


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("sample_period", 0.0, "sample_period"),
        ("tau", -1.0, "tau"),
        ("k1", -60.0, "k1"),
        ("law", 7, "law"),
        ("phi", 0.0, "phi"),
    ],
)
def test_controller_parameter_errors_name_variable_and_range(field, value, match):
    with pytest.raises(ParameterError, match=match) as info:
        C.ControllerParams(**{field: value}).check()
    assert "allowed" in str(info.value)


@pytest.mark.parametrize("field,value", [("b_l", -0.01), ("m_r", 0.0), ("delta_max", -0.1), ("m_l", -1.0)])
def test_actuator_parameter_errors(field, value):
    with pytest.raises(ParameterError, match=f"{field} = {value!r}.*allowed"):
        A.ActuatorParams(**{field: value}).check()


def test_reference_filter_exact_step_matches_the_ode():
    from auvcosim.models.integrators import rk4_integrate
    from auvcosim.models.reference import filter_accel, filter_step_exact

    wn, r = 0.3, 0.5009

    def rhs(t, x, u, p):
        return [x[1], filter_accel(x, u[0], p)]

    x0 = [0.1, -0.02]
    fine = rk4_integrate(rhs, 0.0, x0, (r,), wn, 2.0, 2000)
    assert_allclose(filter_step_exact(x0, r, wn, 2.0), fine, atol=1e-13)
    # critically damped: no overshoot of a step from rest
    x = [0.0, 0.0]
    peak = 0.0
    for _ in range(400):
        x = list(filter_step_exact(x, r, wn, 0.1))
        peak = max(peak, x[0])
    assert peak <= r and abs(x[0] - r) < 1e-4  # (1 + wn t) exp(-wn t) r at t = 40 s: 4.0e-5 rad


@pytest.mark.parametrize("substeps", [1, 3])
@pytest.mark.parametrize("disturbance", [False, True])
def test_unrolled_plant_rk4_is_bit_identical_to_the_generic_rk4(substeps, disturbance):
    """HeadingPlant.step writes RK4 out for three states; it must equal rk4_integrate(rhs) exactly."""
    p = H.HeadingParams(disturbance=disturbance, disturbance_scale=0.7)
    plant = H.HeadingPlant(p, 0.1, 0.02, -0.01, substeps=substeps, t0=0.25)
    x = list(plant.x)
    for k in range(2000):
        t = 0.25 + k * 2e-3
        u = (0.05 * math.sin(3 * t), 0.1 * math.cos(t))
        plant.step(t, 2e-3, *u)
        x = rk4_integrate(H.rhs, t, x, u, p, 2e-3, substeps)
        assert plant.x == x, k  # bit-identical, not merely close
    d = plant.outputs()["d"]
    assert d == (H.disturbance(plant.t, 0.7) if disturbance else 0.0)


@pytest.mark.parametrize("layout", [A.LAYOUT_X, A.LAYOUT_PLUS])
def test_written_out_actuator_chain_is_bit_identical_to_the_generic_one(layout):
    """Actuator.output_values writes the clip chain out per fin; it must equal static_fins + matvec."""
    rng = random.Random(7)
    act = A.Actuator(A.ActuatorParams(layout=layout))
    m, pinv = A.mixing_matrix(layout)
    for _ in range(3000):
        cmd = [rng.choice([0.0, -0.0, rng.uniform(-0.5, 0.5)]) for _ in range(3)]
        fins, dz = A.static_fins(act.params, cmd[2], cmd[1], cmd[0], m)
        d, e, r = A.matvec(pinv, fins)
        du_d, du_e, du_r = A.matvec(pinv, [a - b for a, b in zip(fins, dz)])
        want = fins + [r, e, d, du_r, du_e, du_d]
        got = act.output_values(*cmd)
        assert [repr(v) for v in got] == [repr(v) for v in want]  # signs of zeros included


def _aw_rate(mode, du_source, delta, du_input, w_aw_0=0.01):
    """w_aw_dot at the first sample, inputs (angle, rate, regressor, delta, du, setpoint)."""
    p = C.ControllerParams(law=C.LAW_ASMC_DO_AW, mode=mode, du_source=du_source, w_aw_0=w_aw_0, b_0=0.01)
    ctl = C.Controller(p)
    inputs = (0.1, 0.02, 0.0, delta, du_input, 0.5)
    u = ctl.outputs(inputs)["u"]
    ctl.step(0.0, 1e-3, inputs)
    return (ctl.x[C.I_WAW] - w_aw_0) / 1e-3, u, p


def test_literal_anti_windup_input_is_delta_minus_u_robust_takes_the_deficit_by_default():
    delta, deficit = 2 * DEG, -0.03  # a realised deflection and an unrelated stop deficit
    rate, u, p = _aw_rate(C.MODE_LITERAL, C.DU_DEFICIT, delta, deficit)
    d_u = delta - u  # the paper's Delta u, dead-zone and stop included
    s = C.Controller(p).outputs((0.1, 0.02, 0.0, delta, deficit, 0.5))["s"]
    w = 0.01
    expected = -p.kstar * w - (abs(p.c3bar * s * d_u) + 0.5 * d_u * d_u) * w / (w * w) + d_u  # (36)
    assert rate == pytest.approx(expected, rel=1e-9)  # du_source does not matter in literal mode
    assert _aw_rate(C.MODE_LITERAL, C.DU_PAPER, delta, deficit)[0] == rate
    rate_r, _, _ = _aw_rate(C.MODE_ROBUST, C.DU_DEFICIT, delta, deficit)
    assert rate_r == pytest.approx(-p.kstar * w + deficit, rel=1e-9)  # linear compensator, the stop deficit
    rate_p, u_p, _ = _aw_rate(C.MODE_ROBUST, C.DU_PAPER, delta, deficit)
    assert rate_p == pytest.approx(-p.kstar * w + (delta - u_p), rel=1e-9)


def test_literal_36_is_not_monotone_above_iota_at_1_ms():
    """In continuous time w_aw*w_aw_dot < 0 above iota, so |w_aw| can only shrink (paper notes §2).
    Explicit Euler at T = 1 ms overshoots: in the canonical loop started at w_aw = 1 deg/s, |w_aw|
    passes 20 deg/s within 4 ms while w_aw*w_aw_dot < 0 holds at every sample."""
    from auvcosim.monolithic import simulate_heading
    from auvcosim.systems.heading import variant_parameters

    prm = variant_parameters("C", C.LAW_ASMC_DO_AW, C.MODE_LITERAL, C.SWITCH_SGN)
    prm["controller"]["w_aw_0"] = 1 * DEG
    run = simulate_heading(prm, stop_time=0.004, step=1e-3)
    w = run["controller.w_aw"]
    assert w[0] == 1 * DEG and max(abs(w)) > 20 * DEG
    p = C.ControllerParams(**prm["controller"])
    for k in range(4):  # the decay condition holds at each sample, the Euler step still grows |w_aw|
        rate = (w[k + 1] - w[k]) / 1e-3
        assert w[k] * rate < 0.0 and abs(w[k]) >= p.iota
    grew = [k for k in range(4) if abs(w[k + 1]) > abs(w[k])]
    assert grew  # not monotone
