"""Section 6 climb guidance (auvcosim.models.guidance) and its FMU, and the climb in closed loop.

Layers: the laws and the switch with exact numbers; sample-and-hold; the law signs checked on
the 6-DOF plant; the FMU through fmpy (validation, FMU == model to 1e-12, errors, readme); the
whole Section 6 climb built from pure models (no FMI).
"""

import dataclasses
import math
import re

import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmu_util import Instance, state_round_trip

from auvcosim.models import guidance as G
from auvcosim.models.actuator import LAYOUT_X, Actuator, ActuatorParams
from auvcosim.models.controller import LAW_ASMC_DO_AW, MODE_ROBUST, SWITCH_BOUNDARY, Controller, ControllerParams
from auvcosim.models.errors import ParameterError
from auvcosim.models.sixdof import SixDofParams, SixDofPlant
from auvcosim.models.sixdof_params import cruise_speed

DEG = math.pi / 180
H_PLANT = 1e-3  # s, plant step and sensor period of Section 6
P = G.GuidanceParams()
# y, y_dot, omega_z, phi, omega_x, theta, u_pitch, u_yaw
INPUTS = (-29.0, 0.5, 0.1, 0.1, -0.2, 0.05, 0.07, -0.03)


def _inputs(k, h):
    """A deterministic input sequence in INPUT_NAMES order at step k of size h."""
    t = k * h
    return (
        -30.0 + 0.5 * math.sin(t),
        0.3 * math.cos(2 * t),
        0.1 * math.sin(3 * t),
        0.05 * math.cos(t),
        -0.2 * math.sin(5 * t),
        0.1 * math.sin(0.7 * t),
        0.08 * math.cos(1.3 * t),
        -0.02 * math.sin(t),
    )


# --------------------------------------------------------------------------------- the laws


def test_depth_law_exact_numbers():
    # 0.25*(y - y_d) + 0.1*y_dot + 0.2*omega_z with y - y_d = 1 m, y_dot = 0.5 m/s, omega_z = 0.1 rad/s
    printed = dataclasses.replace(P, depth_law_sign=1)
    assert G.depth_law(-29.0, 0.5, 0.1, printed) == pytest.approx(0.32, abs=1e-15)
    assert G.depth_law(-29.0, 0.5, 0.1, P) == pytest.approx(-0.32, abs=1e-15)  # default: reversed
    assert G.depth_law(-30.0, 0.0, 0.0, P) == 0.0


def test_roll_law_exact_numbers():
    # -0.5*phi + 0.1*omega_x with phi = 0.1 rad, omega_x = -0.2 rad/s: -0.07 as printed
    assert G.roll_law(0.1, -0.2, dataclasses.replace(P, roll_law_sign=1)) == pytest.approx(-0.07, abs=1e-15)
    assert G.roll_law(0.1, -0.2, P) == pytest.approx(0.07, abs=1e-15)


def test_outputs_in_each_phase():
    before = G.evaluate(3.9, INPUTS, P)
    assert before == {
        "delta_e_cmd": G.depth_law(-29.0, 0.5, 0.1, P),
        "delta_r_cmd": -0.03,
        "delta_d_cmd": G.roll_law(0.1, -0.2, P),
        "theta_setpoint": 0.05,
        "psi_setpoint": 0.0,
        "phase": 0.0,
    }
    after = G.evaluate(4.0, INPUTS, P)
    assert after == {
        "delta_e_cmd": 0.07,
        "delta_r_cmd": -0.03,
        "delta_d_cmd": G.roll_law(0.1, -0.2, P),
        "theta_setpoint": 40 * DEG,
        "psi_setpoint": 0.0,
        "phase": 1.0,
    }
    fixed = G.evaluate(3.9, INPUTS, dataclasses.replace(P, pre_switch_setpoint=G.SETPOINT_THETA_D))
    assert fixed["theta_setpoint"] == 40 * DEG


@pytest.mark.parametrize("t_switch,first_climb", [(4.0, 4.0), (4.05, 4.1), (3.99, 4.0)])
def test_switch_time_on_the_sample_grid(t_switch, first_climb):
    g = G.ClimbGuidance(dataclasses.replace(P, t_switch=t_switch))
    phases = []
    for k in range(4500):
        t = k * H_PLANT
        phases.append((t, g.outputs(INPUTS)["phase"]))
        g.step(t, H_PLANT, INPUTS)
    first = next(t for t, ph in phases if ph == 1.0)
    assert first == pytest.approx(first_climb, abs=1e-9)
    assert all(ph == (1.0 if t >= first - 1e-9 else 0.0) for t, ph in phases)


def test_sampled_and_held_output():
    g = G.ClimbGuidance(t0=0.5)
    a = INPUTS
    b = (-25.0, 1.0, 0.0, -0.1, 0.3, 0.2, 0.0, 0.01)
    out0 = g.outputs(a)
    assert out0 == G.evaluate(0.5, a, P)  # at a sample instant: computed from the inputs now
    g.step(0.5, 0.04, a)
    assert g.outputs(b) == out0  # between samples: held, whatever the inputs
    g.step(0.54, 0.06, a)
    assert g.outputs(b) == G.evaluate(0.6, b, P)  # the next sample instant (0.6 s) uses the inputs present
    g.step(0.6, 0.35, b)  # h > T: samples 0.6, 0.7, 0.8, 0.9 with b held
    assert g.n == 5 and g.outputs(a) == G.evaluate(0.9, b, P)
    g.step(0.95, 0.05, a)
    assert g.outputs(b) == G.evaluate(1.0, b, P)


def test_state_round_trip():
    import json

    g = G.ClimbGuidance()
    for k in range(3950):
        g.step(k * H_PLANT, H_PLANT, _inputs(k, H_PLANT))
    saved = json.loads(json.dumps(g.get_state()))

    def continue_run(model):
        out = []
        for k in range(3950, 4200):
            u = _inputs(k, H_PLANT)
            out.append(model.outputs(u))
            model.step(k * H_PLANT, H_PLANT, u)
        return out

    first = continue_run(g)
    g2 = G.ClimbGuidance()
    g2.set_state(saved)
    assert continue_run(g2) == first
    assert {o["phase"] for o in first} == {0.0, 1.0}


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("sample_period", 0.0, r"sample_period = 0.0 s is out of range: allowed \(0.0, \+inf\) s"),
        ("sample_period", -0.1, r"sample_period = -0.1 s is out of range"),
        ("depth_law_sign", 0, r"depth_law_sign = 0 is not allowed: allowed values are 1 .*-1"),
        ("roll_law_sign", 2, r"roll_law_sign = 2 is not allowed"),
        ("pre_switch_setpoint", 3, r"pre_switch_setpoint = 3 is not allowed"),
        ("theta_d", math.pi / 2, r"theta_d = 1.57\d* rad is out of range"),
        ("k_y", math.nan, r"k_y = nan is not allowed"),
    ],
)
def test_parameter_errors_name_variable_and_range(field, value, match):
    with pytest.raises(ParameterError, match=match):
        G.ClimbGuidance(dataclasses.replace(P, **{field: value}))


def test_bad_step_raises():
    g = G.ClimbGuidance()
    with pytest.raises(ParameterError, match="u_pitch = nan"):
        g.step(0.0, H_PLANT, INPUTS[:6] + (math.nan, 0.0))
    with pytest.raises(ParameterError, match="step size = 0.0 s is out of range"):
        g.step(0.0, 0.0, INPUTS)
    assert g.n == 0 and g.held is None


# ------------------------------------------------------------- law signs on the 6-DOF plant


def _fixed_laws(gp, t_end, plant_params=None, actuator=None):
    """Plant at 1 ms with the guidance's depth law and roll PD only (no controllers, no yaw).

    Fins directly (actuator None) or through an actuator. Returns the list of plant outputs, or
    the ParameterError raised when the state diverges.
    """
    plant = SixDofPlant(plant_params)
    g = G.ClimbGuidance(dataclasses.replace(gp, t_switch=1e9))  # never switches
    act = Actuator(actuator) if actuator is not None else None
    rows = []
    for k in range(int(round(t_end / H_PLANT))):
        t = k * H_PLANT
        o = plant.outputs()
        rows.append(o)
        gin = (o["y"], o["y_dot"], o["wz"], o["phi"], o["wx"], o["theta"], 0.0, 0.0)
        c = g.outputs(gin)
        fins = (0.0, c["delta_e_cmd"], c["delta_d_cmd"])
        if act is not None:
            a = act.outputs(*fins)
            fins = (a["delta_r"], a["delta_e"], a["delta_d"])
        try:
            plant.step(t, H_PLANT, *fins, 540.0)
        except ParameterError as exc:
            return exc
        g.step(t, H_PLANT, gin)
    return rows


def test_depth_law_needs_its_sign_reversed_in_our_frame():
    """+delta_e pitches the bow up here, so the printed depth law diverges and the reversed one holds."""
    fast = dataclasses.replace(P, sample_period=0.01)  # separates the sign question from sampling
    held = _fixed_laws(fast, 10.0)
    assert max(abs(o["y"] + 30.0) for o in held[5000:]) < 0.1
    assert max(abs(o["theta"]) for o in held) < 5 * DEG
    printed = _fixed_laws(dataclasses.replace(fast, depth_law_sign=1), 10.0)
    assert isinstance(printed, ParameterError) or max(abs(o["y"] + 30.0) for o in printed) > 5.0


def test_depth_law_at_the_section6_rate_with_the_x_actuator():
    act = ActuatorParams(layout=LAYOUT_X)  # Section 5 dead-zone and saturation, X fins
    held = _fixed_laws(P, 10.0, actuator=act)
    assert max(abs(o["y"] + 30.0) for o in held[3000:]) < 0.5
    printed = _fixed_laws(dataclasses.replace(P, depth_law_sign=1), 10.0, actuator=act)
    assert max(abs(o["y"] + 30.0) for o in printed) > 3.0


def test_depth_law_rate_term_is_too_strong_for_ideal_fins_at_0_1_s():
    """Documented limit: with unit-slope fins c3 = 125 1/s^2 > about 100, the sampled k_wz term diverges."""
    out = _fixed_laws(P, 5.0)
    assert isinstance(out, ParameterError) or max(abs(o["theta"]) for o in out) > 30 * DEG


def test_roll_law_needs_its_sign_reversed_in_our_frame():
    """Closed-form roll poles at cruise and the simulated growth/decay agree."""
    p = dataclasses.replace(SixDofParams(), delta_G=0.0)  # neutral: straight cruise is an equilibrium
    v = cruise_speed(p)
    q_sl = 0.5 * p.rho * v * v * p.S * p.L
    damping = 0.5 * p.rho * v * p.S * p.L**2 * p.m_x_omega_x

    def slow_pole(sign):
        # (J_x + l44) wx' = damping*wx + G*y_c*phi + q*S*L*m_x^dd*sign*(k_phi*phi + k_wx*wx)
        a2 = p.J_x + p.lambda44
        a1 = -(damping + q_sl * p.m_x_delta_d * sign * P.k_wx)
        a0 = -(p.G * p.y_c + q_sl * p.m_x_delta_d * sign * P.k_phi)
        return (-a1 + math.sqrt(a1 * a1 - 4 * a2 * a0)) / (2 * a2)

    assert slow_pole(1) == pytest.approx(0.431, abs=1e-3)  # printed: unstable
    assert slow_pole(-1) == pytest.approx(-0.750, abs=1e-3)  # reversed: stable
    # reversed, the D term feeds omega_x back positively (m_x^delta_d < 0): slightly anti-damping,
    # about 11 % of the hull's roll damping at cruise (fmus/guidance/readme.md)
    d_term = q_sl * p.m_x_delta_d * -1 * P.k_wx
    assert d_term > 0.0 and d_term / -damping == pytest.approx(0.114, abs=0.002)
    no_depth = dataclasses.replace(P, k_y=0.0, k_ydot=0.0, k_wz=0.0)
    for sign in (1, -1):
        rows = _fixed_laws(dataclasses.replace(no_depth, roll_law_sign=sign), 4.0, plant_params=p)
        rate = math.log(rows[-1]["phi"] / rows[0]["phi"]) / 4.0  # 1/s, sampled at 0.1 s
        assert rate == pytest.approx(slow_pole(sign), abs=0.05), sign


# ------------------------------------------------------------------------------------ the FMU


@pytest.fixture(scope="module")
def unz(unzipped):
    return unzipped["ClimbGuidance"]


def test_fmu_dependencies_are_the_feedthrough_of_a_sample(unz):
    md = read_model_description(unz)
    deps = {o.variable.name: tuple(d.name for d in o.dependencies) for o in md.outputs}
    assert deps == G.DEPENDS
    assert "u_pitch" not in deps["theta_setpoint"]  # no loop through the pitch controller


@pytest.mark.parametrize("h,n", [(0.005, 1000), (0.03, 200), (0.25, 24)])
def test_fmu_equals_model(unz, h, n):
    params = {"t_switch": 3.0, "k_y": 0.3, "pre_switch_setpoint": 1}
    inst = Instance(unz, params=params)
    inst.exit_init()
    model = G.ClimbGuidance(dataclasses.replace(P, t_switch=3.0, k_y=0.3))
    worst = 0.0
    phases = set()
    for k in range(n):
        t = k * h
        u = _inputs(k, h)
        for name, v in zip(G.INPUT_NAMES, u):
            inst.set(name, v)
        got = inst.get(list(G.OUTPUT_NAMES))
        ref = model.outputs(u)
        worst = max(worst, max(abs(a - ref[name]) for a, name in zip(got, G.OUTPUT_NAMES)))
        phases.add(ref["phase"])
        inst.step(t, h)
        model.step(t, h, u)
    inst.free()
    assert phases == {0.0, 1.0}
    assert worst <= 1e-12


def test_fmu_state_round_trip_continues_bit_identically(unz):
    inst = Instance(unz)
    inst.exit_init()
    for k in range(3950):
        if k % 10 == 0:
            for name, v in zip(G.INPUT_NAMES, _inputs(k, H_PLANT)):
                inst.set(name, v)
        inst.step(k * H_PLANT, H_PLANT)

    def continue_run():
        out = []
        for k in range(3950, 4150, 5):
            for name, v in zip(G.INPUT_NAMES, _inputs(k, H_PLANT)):
                inst.set(name, v)
            out.append(tuple(inst.get(list(G.OUTPUT_NAMES))))
            inst.step(k * H_PLANT, 5 * H_PLANT)
        return out

    first, second, third = state_round_trip(inst, continue_run)
    inst.free()
    assert {row[-1] for row in first} == {0.0, 1.0}  # the continuation crosses the switch
    assert first == second == third


@pytest.mark.parametrize(
    "params,match",
    [
        ({"sample_period": 0.0}, r"sample_period = 0.0 s is out of range"),
        ({"sample_period": -0.1}, r"sample_period = -0.1 s is out of range"),
        ({"depth_law_sign": 0}, r"depth_law_sign = 0 is not allowed"),
    ],
)
def test_bad_parameter_gives_message_and_discard(unz, capsys, params, match):
    inst = Instance(unz, params=params)
    with pytest.raises(FMICallException) as info:
        inst.exit_init()  # the model refuses the parameter: the C layer answers fmi2Error
    assert info.value.status == 3
    assert re.search("ERROR.*" + match, capsys.readouterr().out)
    with pytest.raises(FMICallException) as info:
        inst.step(0.0, H_PLANT)
    assert info.value.status == 2  # fmi2Discard
    inst.free()
    assert re.search(match, capsys.readouterr().out)
    ok = Instance(unz)
    ok.exit_init()
    ok.step(0.0, H_PLANT)
    ok.free()


@pytest.mark.parametrize("var", ["y", "u_pitch"])
def test_non_finite_input_gives_discard_and_message(unz, capsys, var):
    inst = Instance(unz)
    inst.exit_init()
    inst.step(0.0, H_PLANT)
    inst.set(var, float("nan"))
    with pytest.raises(FMICallException) as info:
        inst.step(H_PLANT, H_PLANT)
    assert info.value.status == 2
    inst.free()
    assert f"input {var} = nan" in capsys.readouterr().out


# ------------------------------------------------------------------- the climb in closed loop

# Law 3 (ASMC + observer + anti-windup), robust, boundary layer, sampled at the Section 6 rate.
SECTION6_CONTROLLER = dict(
    law=LAW_ASMC_DO_AW, mode=MODE_ROBUST, switching=SWITCH_BOUNDARY, sample_period=0.1, t_enable=0.4
)
# Retuned for T = 0.1 s (the Section 5 gains were chosen for 1 ms; see test below and the report):
# tau*T = 0.2 instead of 2, adaptation gains 1 instead of 60, b_hat bounded by 0.3 s^2 (about
# 10/c3_eff), pitch reference filter wn = 0.6 rad/s so the 40 deg climb settles within the run.
RETUNED = dict(tau=2.0, k01=1.0, k02=1.0, k03=1.0, b_max=0.3)


def climb(pitch, yaw, guidance=None, actuator=None, t_end=15.0):
    """The Section 6 climb from pure models, in our master's Gauss-Seidel order, plant at 1 ms.

    Returns rows (t, plant outputs, realised fins, fins at a stop, u_pitch, u_yaw).
    """
    plant, act = SixDofPlant(), Actuator(actuator or ActuatorParams(layout=LAYOUT_X))
    pc, yc = Controller(ControllerParams(**pitch)), Controller(ControllerParams(**yaw))
    g = G.ClimbGuidance(guidance)
    rows = []
    for k in range(int(round(t_end / H_PLANT)) + 1):
        t = k * H_PLANT
        o = plant.outputs()
        gin = [o["y"], o["y_dot"], o["wz"], o["phi"], o["wx"], o["theta"], 0.0, 0.0]
        sp = g.outputs(gin)  # setpoints do not depend on u_pitch, u_yaw
        pin = [o["theta"], o["wz"], o["alpha"], 0.0, 0.0, sp["theta_setpoint"]]
        yin = [o["psi"], o["wy"], o["beta"], 0.0, 0.0, sp["psi_setpoint"]]
        gin[6], gin[7] = pc.outputs(pin)["u"], yc.outputs(yin)["u"]
        cmd = g.outputs(gin)
        a = act.outputs(cmd["delta_r_cmd"], cmd["delta_e_cmd"], cmd["delta_d_cmd"])
        pin[3:5], yin[3:5] = (a["delta_e"], a["du_e"]), (a["delta_r"], a["du_r"])
        stop = max(abs(a[f]) for f in ("fin1", "fin2", "fin3", "fin4")) >= act.params.delta_max - 1e-12
        rows.append((t, o, a, stop, gin[6], gin[7]))
        if k * H_PLANT >= t_end:
            return rows
        plant.step(t, H_PLANT, a["delta_r"], a["delta_e"], a["delta_d"], 540.0)
        pc.step(t, H_PLANT, pin)
        yc.step(t, H_PLANT, yin)
        g.step(t, H_PLANT, gin)
        act.step(t, H_PLANT, cmd["delta_r_cmd"], cmd["delta_e_cmd"], cmd["delta_d_cmd"])


def test_section6_climb_with_retuned_gains():
    rows = climb(dict(SECTION6_CONTROLLER, **RETUNED, wn_ref=0.6), dict(SECTION6_CONTROLLER, **RETUNED))
    y = [o["y"] for _, o, *_ in rows]
    keep = [r for r in rows if r[0] <= 4.0]
    settled = [r for r in rows if r[0] >= 10.0]
    late = [r for r in rows if r[0] >= 4.0]
    assert max(abs(o["y"] + 30.0) for _, o, *_ in keep) < 0.5  # depth kept for 4 s
    assert max(abs(o["theta"] - 40 * DEG) for _, o, *_ in settled) < 3 * DEG  # 40 deg +- 3 after 10 s
    assert y[-1] > 0.0 and y[-1] - y[4000] > 30.0  # climbed through the surface
    assert max(abs(o["psi"]) for _, o, *_ in late) < 1 * DEG  # yaw held (psi0 = 2.4 deg)
    assert max(abs(o["phi"]) for _, o, *_ in late) < 1 * DEG  # roll small (phi0 = -2.2 deg)
    assert sum(stop for *_, stop, _, _ in rows) * H_PLANT < 0.1  # fins (almost) never at a stop


def test_section5_gains_diverge_at_the_section6_sample_period():
    """Documented: with the Section 5 gains (tau*T = 2, adaptation 60) the yaw command runs away."""
    rows = climb(SECTION6_CONTROLLER, SECTION6_CONTROLLER, t_end=3.0)
    assert max(abs(u_yaw) for *_, u_yaw in rows) > 100.0  # rad: the estimates drift
    assert sum(stop for *_, stop, _, _ in rows[:3000]) * H_PLANT > 1.0  # fins pinned at the stops


def test_theta_d_from_the_start_winds_up_the_pitch_controller():
    """The reason for pre_switch_setpoint = 1: fed 40 deg from t_enable, the same loop loses the climb."""
    wound = G.GuidanceParams(pre_switch_setpoint=G.SETPOINT_THETA_D)
    rows = climb(dict(SECTION6_CONTROLLER, **RETUNED, wn_ref=0.6), dict(SECTION6_CONTROLLER, **RETUNED), guidance=wound)
    assert max(abs(o["theta"] - 40 * DEG) for t, o, *_ in rows if t >= 10.0) > 10 * DEG
