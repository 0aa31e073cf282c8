"""The literal anti-windup law (36) as the controller FMU steps it: explicit Euler over one sample.

In continuous time, for |w_aw| >= iota, multiplying (36) by w_aw gives
w_aw*w_aw_dot <= -(kstar - 1/2)*w_aw^2 < 0, so |w_aw| can only shrink (and it reaches the band
in finite time, about w_aw0^2/(2*A) with A = |c3bar*s*du| + du^2/2). The controller is a sampled-
data controller: at each sample it evaluates the law and takes one explicit Euler step of length
T (``Controller.advance``, the FMU's stepper). The term A*w_aw/|w_aw|^2 is stiff: one step changes
w_aw by about -A*T/w_aw, which overshoots to the other sign with a larger magnitude as soon as
A*T > 2*w_aw^2. These tests measure that on the pure model (docs/paper-notes.md, "Defects").
"""

import math

import pytest

from auvcosim.models import controller as C
from auvcosim.monolithic import simulate_heading
from auvcosim.systems.heading import variant_parameters

DEG = math.pi / 180.0
W0 = 1.0 * DEG  # rad/s: a start of w_aw well above iota = 1e-4 rad/s
# (angle, rate, regressor, delta, du, setpoint): psi(0) = 10 deg, w(0) = 3 deg/s of the canonical case,
# the rudder held at its 12 deg stop.
AT_STOP = (10.0 * DEG, 3.0 * DEG, 0.0, 12.0 * DEG, 0.0, 0.0)


def _literal_bl(**overrides):
    prm = variant_parameters("C", C.LAW_ASMC_DO_AW, C.MODE_LITERAL, C.SWITCH_BOUNDARY)
    prm["controller"].update(overrides)
    return prm


def _one_sample(sample_period):
    """(w_aw before, w_aw after, rate of (36) at the sample, A, params) for one sample from W0."""
    p = C.ControllerParams(**_literal_bl(w_aw_0=W0, sample_period=sample_period)["controller"])
    ctl = C.Controller(p)
    out = ctl.outputs(AT_STOP)
    s, u = out["s"], out["u"]
    d_u = AT_STOP[3] - u  # literal mode: Delta u = delta - u
    a = abs(p.c3bar * s * d_u) + 0.5 * d_u * d_u
    rate = -p.kstar * W0 - a * W0 / (W0 * W0) + d_u  # (36), |w_aw| >= iota
    ctl.advance(0.0, sample_period, AT_STOP)
    return W0, ctl.x[C.I_WAW], rate, a, p


def test_one_1ms_sample_of_36_overshoots_although_the_continuous_law_decays():
    w0, w1, rate, a, p = _one_sample(1e-3)
    assert abs(w0) >= p.iota and w0 * rate < 0.0  # continuous time: |w_aw| shrinks here
    assert w1 == pytest.approx(w0 + 1e-3 * rate, rel=1e-12)  # the FMU's step is explicit Euler of (36)
    assert a * 1e-3 > 2.0 * w0 * w0  # the overshoot condition holds ...
    assert w1 < 0.0 and abs(w1) > 30.0 * abs(w0)  # ... and one step goes from +1 to about -31.6 deg/s
    assert w1 / DEG == pytest.approx(-31.627, abs=1e-3)


def test_a_short_enough_sample_keeps_the_decay_until_the_band():
    """At T = 0.1 us the same start shrinks at every sample until |w_aw| is near sqrt(A*T/2) (about
    0.04 deg/s here, after about w0^2/(2*A) = 15 us); the last step lands inside the band, where (36)
    freezes w_aw: |w_aw| never exceeds its start. A smaller T moves the overshoot towards the band."""
    w0, w1, rate, a, p = _one_sample(1e-7)
    assert abs(w1) < abs(w0)
    ctl = C.Controller(p)
    ws = [ctl.x[C.I_WAW]]
    for n in range(400):
        ctl.advance(n * 1e-7, 1e-7, AT_STOP)
        ws.append(ctl.x[C.I_WAW])
    first_growth = next(i for i in range(len(ws) - 1) if abs(ws[i + 1]) > abs(ws[i]))
    t_reach = w0 * w0 / (2.0 * a)  # s: continuous time to reach 0 from w0 with A held
    assert first_growth * 1e-7 == pytest.approx(t_reach, rel=0.05)
    assert abs(ws[first_growth]) < 3.0 * math.sqrt(a * 1e-7 / 2.0)
    assert max(abs(w) for w in ws) == abs(w0)
    assert abs(ws[-1]) < p.iota and ws[-1] == ws[-2]  # inside the band: frozen


@pytest.mark.parametrize(
    "switching, peak_deg_s",
    [(C.SWITCH_BOUNDARY, 37.780), (C.SWITCH_SGN, 42.264)],
)
def test_literal_36_in_the_canonical_loop_grows_from_1_deg_s_to_tens_within_2_ms(switching, peak_deg_s):
    """The Section 5 loop (reading C, pure models stepped as the FMUs step them), ASMC + observer +
    anti-windup in literal mode, started at w_aw = 1 deg/s: w_aw goes 1, 0.98, then about -38 (bl)
    or -42 (sgn) deg/s, although w_aw*w_aw_dot < 0 at every sample."""
    prm = variant_parameters("C", C.LAW_ASMC_DO_AW, C.MODE_LITERAL, switching)
    prm["controller"]["w_aw_0"] = W0
    run = simulate_heading(prm, stop_time=0.004, step=1e-3)
    w = run["controller.w_aw"]
    iota = C.ControllerParams(**prm["controller"]).iota
    assert w[0] == W0
    assert w[1] / DEG == pytest.approx(0.98, abs=0.005)
    for k in range(4):
        assert abs(w[k]) >= iota and w[k] * (w[k + 1] - w[k]) < 0.0  # the continuous decay condition
    assert abs(w[2]) > 30.0 * W0  # not monotone: |w_aw| grew by more than 30x in one sample
    assert abs(w[2]) / DEG == pytest.approx(peak_deg_s, abs=1e-3)


def test_from_zero_as_shipped_the_literal_compensator_never_acts():
    """The shipped literal variants start at w_aw = 0 < iota: (36) gives 0 there, and w_aw stays
    exactly 0 for the whole run (here 2 s of the canonical loop), although the rudder sits at its
    12 deg stop for 8 samples, t = 2 to 9 ms, where Delta u = delta - u reaches about +54 deg (u near -66 deg)."""
    run = simulate_heading(_literal_bl(), stop_time=2.0, step=1e-3)
    assert (run["controller.w_aw"] == 0.0).all()
    at_stop = abs(run["actuator.delta_r"]) >= 12.0 * DEG - 1e-12
    assert [round(t * 1e3) for t in run["time"][at_stop]] == [2, 3, 4, 5, 6, 7, 8, 9]
    assert max(run["actuator.delta_r"] - run["controller.u"]) > 50.0 * DEG  # a large Delta u


@pytest.mark.parametrize(
    "law, mode, stop_ms",
    [
        (C.LAW_ASMC, C.MODE_LITERAL, [3, 4, 5, 6, 7]),
        (C.LAW_ASMC, C.MODE_ROBUST, [3, 5]),
        (C.LAW_ASMC_DO, C.MODE_LITERAL, [2, 3, 4, 5, 6, 7, 8, 9]),
        (C.LAW_ASMC_DO, C.MODE_ROBUST, [2, 4, 5]),
        (C.LAW_ASMC_DO_AW, C.MODE_LITERAL, [2, 3, 4, 5, 6, 7, 8, 9]),
        (C.LAW_ASMC_DO_AW, C.MODE_ROBUST, [2, 4, 5]),
    ],
)
def test_boundary_layer_laws_reach_the_stop_only_in_the_first_10_ms(law, mode, stop_ms):
    """At 1 ms every reading-C boundary-layer law puts the rudder on its 12 deg stop for 2 to 8
    samples at t = 2 to 9 ms (the 10 ms record, sampled at 0 and 10 ms, shows none of them). With the
    full-rate time at the stop of docs/section5-metrics.csv (sat_fraction * 200 s / 1 ms = the same
    counts over the whole run) this places every sample at the stop of those runs."""
    run = simulate_heading(variant_parameters("C", law, mode, C.SWITCH_BOUNDARY), stop_time=0.05, step=1e-3)
    at_stop = abs(run["actuator.delta_r"]) >= 12.0 * DEG - 1e-12
    assert [round(t * 1e3) for t in run["time"][at_stop]] == stop_ms
    assert (run["actuator.delta_r"][at_stop] < 0.0).all()  # the negative side: b_l + 12 deg/m_l = 41.3 deg of command
