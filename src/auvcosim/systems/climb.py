"""The Section 6 experiment as an SSP system: 6-DOF plant, X-fin actuator, yaw and pitch
controllers, and the climb guidance (paper notes §6).

Components and rates (as in the experiment: sensors every 1 ms, control every 0.1 s)::

    plant        Auv6DofPlant        1 ms   initial state: depth 30 m, psi 2.4 deg, theta 0, phi -2.2 deg
    actuator     RudderActuator      1 ms   layout 'x', Section 5 dead-zone and 12 deg stop per fin
    yaw, pitch   AttitudeController  0.1 s  two instances, t_enable = 0.4 s
    guidance     ClimbGuidance       0.1 s  phase switch, depth law, roll PD, setpoints

The guidance both feeds the pitch controller (theta_setpoint) and is fed by it (u_pitch); no
variable depends on itself (theta_setpoint does not depend on u_pitch), so our master's
variable-level Gauss-Seidel visits the guidance twice per communication point: setpoints first,
commands after the controllers.

Parameter sets: the laws (PID, ASMC, ASMC + observer + anti-windup) with the fin allocations
'clip' (per-fin saturation) and 'scale' (direction-keeping). The adaptive laws use gains retuned
for the 0.1 s sample period (tau = 2, adaptation gains 1, b_max = 0.3 s^2, pitch wn_ref
0.6 rad/s; the Section 5 gains give tau*T = 2 and run away at T = 0.1 s); the set
``paper-gains-asmc-do-aw-literal-sgn-clip`` keeps the Section 5 gains to show that. The canonical
set, bound in the SSD (what every SSP 1.0 importer runs), is ``asmc-do-aw-robust-bl-clip``; the
others are listed per component for our master (:mod:`.sspwriter`).
"""

import math

from ..fmi.spec import UNITS
from ..models import params as P
from ..models.actuator import ALLOC_CLIP, ALLOC_SCALE, LAYOUT_X
from ..models.controller import (
    LAW_ASMC,
    LAW_ASMC_DO_AW,
    LAW_PID,
    MODE_LITERAL,
    MODE_ROBUST,
    SWITCH_BOUNDARY,
    SWITCH_SGN,
)
from ..models.sixdof import SECTION6_DEPTH, SECTION6_PHI0, SECTION6_PSI0
from .sspwriter import ComponentSpec, ConnectionSpec, Connector, SystemSpec

DEG = math.pi / 180.0
CONTROL_PERIOD = 0.1  # s, Section 6: "the control implements every 0.1 s"
PLANT_STEP = 1e-3  # s, Section 6: sensors every 0.001 s
HORIZON = 15.0  # s: 4 s depth keeping, then the climb (the model reaches y = 0 at about 12.6 s)
T_ENABLE = 0.4  # s, Section 6: "the controller starts its control computation at 0.4 s"
DEFAULT_VARIANT = "asmc-do-aw-robust-bl-clip"
# Retuned adaptive gains for T = 0.1 s (see the module docstring and tests/test_guidance.py)
RETUNED = {"tau": 2.0, "k1": 1.0, "k2": 1.0, "k3": 1.0, "k01": 1.0, "k02": 1.0, "k03": 1.0, "b_max": 0.3}

R = "rad"
COMPONENTS = (
    ComponentSpec(
        "plant",
        "Auv6DofPlant.fmu",
        [
            Connector("delta_r", "input", unit=R),
            Connector("delta_e", "input", unit=R),
            Connector("delta_d", "input", unit=R),
            Connector("y", "output", unit="m"),
            Connector("y_dot", "output", unit="m/s"),
            Connector("psi", "output", unit=R),
            Connector("theta", "output", unit=R),
            Connector("phi", "output", unit=R),
            Connector("wx", "output", unit="rad/s"),
            Connector("wy", "output", unit="rad/s"),
            Connector("wz", "output", unit="rad/s"),
            Connector("alpha", "output", unit=R),
            Connector("beta", "output", unit=R),
        ],
    ),
    ComponentSpec(
        "actuator",
        "RudderActuator.fmu",
        [
            Connector("delta_r_cmd", "input", unit=R),
            Connector("delta_e_cmd", "input", unit=R),
            Connector("delta_d_cmd", "input", unit=R),
            Connector("delta_r", "output", unit=R),
            Connector("delta_e", "output", unit=R),
            Connector("delta_d", "output", unit=R),
            Connector("du_r", "output", unit=R),
            Connector("du_e", "output", unit=R),
        ],
    ),
    ComponentSpec(
        "yaw",
        "AttitudeController.fmu",
        [
            Connector("angle", "input", unit=R),
            Connector("rate", "input", unit="rad/s"),
            Connector("regressor", "input", unit=R),
            Connector("delta", "input", unit=R),
            Connector("du", "input", unit=R),
            Connector("setpoint", "input", unit=R),
            Connector("u", "output", unit=R),
        ],
        step_size=CONTROL_PERIOD,
    ),
    ComponentSpec(
        "pitch",
        "AttitudeController.fmu",
        [
            Connector("angle", "input", unit=R),
            Connector("rate", "input", unit="rad/s"),
            Connector("regressor", "input", unit=R),
            Connector("delta", "input", unit=R),
            Connector("du", "input", unit=R),
            Connector("setpoint", "input", unit=R),
            Connector("u", "output", unit=R),
        ],
        step_size=CONTROL_PERIOD,
    ),
    ComponentSpec(
        "guidance",
        "ClimbGuidance.fmu",
        [
            Connector("y", "input", unit="m"),
            Connector("y_dot", "input", unit="m/s"),
            Connector("omega_z", "input", unit="rad/s"),
            Connector("phi", "input", unit=R),
            Connector("omega_x", "input", unit="rad/s"),
            Connector("theta", "input", unit=R),
            Connector("u_pitch", "input", unit=R),
            Connector("u_yaw", "input", unit=R),
            Connector("theta_setpoint", "output", unit=R),
            Connector("psi_setpoint", "output", unit=R),
            Connector("delta_e_cmd", "output", unit=R),
            Connector("delta_r_cmd", "output", unit=R),
            Connector("delta_d_cmd", "output", unit=R),
        ],
        step_size=CONTROL_PERIOD,
    ),
)

CONNECTIONS = tuple(
    ConnectionSpec(a, b)
    for a, b in (
        ("plant.psi", "yaw.angle"),
        ("plant.wy", "yaw.rate"),
        ("plant.beta", "yaw.regressor"),
        ("actuator.delta_r", "yaw.delta"),
        ("actuator.du_r", "yaw.du"),
        ("guidance.psi_setpoint", "yaw.setpoint"),
        ("plant.theta", "pitch.angle"),
        ("plant.wz", "pitch.rate"),
        ("plant.alpha", "pitch.regressor"),
        ("actuator.delta_e", "pitch.delta"),
        ("actuator.du_e", "pitch.du"),
        ("guidance.theta_setpoint", "pitch.setpoint"),
        ("plant.y", "guidance.y"),
        ("plant.y_dot", "guidance.y_dot"),
        ("plant.wz", "guidance.omega_z"),
        ("plant.phi", "guidance.phi"),
        ("plant.wx", "guidance.omega_x"),
        ("plant.theta", "guidance.theta"),
        ("pitch.u", "guidance.u_pitch"),
        ("yaw.u", "guidance.u_yaw"),
        ("guidance.delta_e_cmd", "actuator.delta_e_cmd"),
        ("guidance.delta_r_cmd", "actuator.delta_r_cmd"),
        ("guidance.delta_d_cmd", "actuator.delta_d_cmd"),
        ("actuator.delta_r", "plant.delta_r"),
        ("actuator.delta_e", "plant.delta_e"),
        ("actuator.delta_d", "plant.delta_d"),
    )
)

# variant -> (law, mode, switching, allocation, retuned)
VARIANTS = {
    "asmc-do-aw-robust-bl-clip": (LAW_ASMC_DO_AW, MODE_ROBUST, SWITCH_BOUNDARY, ALLOC_CLIP, True),
    "asmc-do-aw-robust-bl-scale": (LAW_ASMC_DO_AW, MODE_ROBUST, SWITCH_BOUNDARY, ALLOC_SCALE, True),
    "asmc-robust-bl-clip": (LAW_ASMC, MODE_ROBUST, SWITCH_BOUNDARY, ALLOC_CLIP, True),
    "asmc-robust-bl-scale": (LAW_ASMC, MODE_ROBUST, SWITCH_BOUNDARY, ALLOC_SCALE, True),
    "pid-clip": (LAW_PID, MODE_LITERAL, SWITCH_SGN, ALLOC_CLIP, False),
    "pid-scale": (LAW_PID, MODE_LITERAL, SWITCH_SGN, ALLOC_SCALE, False),
    "paper-gains-asmc-do-aw-literal-sgn-clip": (LAW_ASMC_DO_AW, MODE_LITERAL, SWITCH_SGN, ALLOC_CLIP, False),
}


# Tuned variants: name -> (the variant they start from, {component: values over it}, source). The
# values are the best candidate of an optimize campaign, shipped with its runs
# (docs/studies/<study>/tuned.toml; docs/robustness.md, "Baselines and their tuning"): pid-tuned-clip
# over the fins' effectiveness and the dead-zone of the climb-uncertainty box, scored over the whole
# 15 s; the *-box-tuned-clip sets over the whole box, scored up to the surface, on one problem, the
# PID's until the convergence rule held (no fewer evaluations than the ASMC's). Not in VARIANTS:
# reproduce-paper runs the paper's variants only.
TUNED = {
    "pid-tuned-clip": (
        "pid-clip",
        {
            "pitch": {"kp": 0.15321701486106654, "ki": 0.015424880549521167, "kd": 0.09405326548695445},
            "yaw": {"kp": 0.22221221384754378, "ki": 0.0575969487045656, "kd": 0.01866156052859769},
        },  # kp [1], ki [1/s], kd [s] of each channel
        "campaigns/climb-tuning-pid.toml, docs/studies/climb-tuning-pid",
    ),
    "pid-box-tuned-clip": (
        "pid-clip",
        {
            "pitch": {"kp": 0.07567680608963381, "ki": 0.01762948920684422, "kd": 0.0007130965529411408},
            "yaw": {"kp": 6.675630111811994, "ki": 0.032888151646404455, "kd": 0.16796584210538026},
        },  # kp [1], ki [1/s], kd [s] of each channel
        "campaigns/climb-tuning-pid-box.toml, docs/studies/climb-tuning-pid-box",
    ),
    "asmc-robust-bl-box-tuned-clip": (
        "asmc-robust-bl-clip",
        {
            "pitch": {"lam": 0.1443987963095583, "tau": 2.7104860795126697, "k2": 10.190960986387887},
            "yaw": {"lam": 0.38055776793915475, "tau": 0.3585321740586473, "k2": 0.08622862947703144},
        },  # lam [1/s], tau [1/s], k2 of each channel
        "campaigns/climb-tuning-asmc-box.toml, docs/studies/climb-tuning-asmc-box",
    ),
}


def variant_parameters(name):
    """{component: {parameter: value}} of one climb variant (of VARIANTS or TUNED)."""
    if name in TUNED:
        base, over, _source = TUNED[name]
        prm = variant_parameters(base)
        for comp, values in over.items():
            prm[comp] = dict(prm[comp], **values)
        return prm
    if name not in VARIANTS:
        raise ValueError(f"unknown climb variant {name!r}; known: {', '.join([*VARIANTS, *TUNED])}")
    law, mode, sw, alloc, retuned = VARIANTS[name]
    actuator = dict(P.actuator_params("C"), layout=LAYOUT_X, allocation=alloc)
    ctl = {
        "law": law,
        "mode": mode,
        "switching": sw,
        "sample_period": CONTROL_PERIOD,
        "t_enable": T_ENABLE,
        "setpoint_source": 0,
    }
    if retuned:
        ctl.update(RETUNED)
    pitch = dict(ctl, wn_ref=0.6) if retuned else dict(ctl)
    # the Section 6 initial attitude and depth, stated in every variant (the FMU's start values, so
    # the numbers do not change; a variant that named no plant value left readers to guess them)
    plant = {"y0": -SECTION6_DEPTH, "psi0": SECTION6_PSI0, "theta0": 0.0, "phi0": SECTION6_PHI0}
    return {
        "plant": plant,
        "actuator": actuator,
        "yaw": dict(ctl),
        "pitch": pitch,
        "guidance": {"sample_period": CONTROL_PERIOD},
    }


def climb_system(variants=None, stop_time=HORIZON):
    """SystemSpec of the climb with the given variants (default: all, VARIANTS then TUNED)."""
    names = [*VARIANTS, *TUNED] if variants is None else list(variants)
    sets = {n: variant_parameters(n) for n in names}
    used = sorted({k.unit for c in COMPONENTS for k in c.connectors if k.unit})
    return SystemSpec(
        name="climb",
        components=list(COMPONENTS),
        connections=list(CONNECTIONS),
        parameter_sets=sets,
        units={u: UNITS[u][0] for u in used},
        start_time=0.0,
        stop_time=stop_time,
        base_step=PLANT_STEP,
        description="Section 6 experiment: 6-DOF AUV, X fins, yaw and pitch controllers, climb guidance",
        default_variant=DEFAULT_VARIANT if DEFAULT_VARIANT in sets else None,
    )
