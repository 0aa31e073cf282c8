"""Section 6 climb guidance: phase switch, depth-keeping law, roll PD and the attitude setpoints.

The experiment of Section 6 (paper notes §6): the AUV starts at 30 m depth, keeps that depth for
``t_switch`` = 4 s with a fixed depth law, then climbs with the pitch controller of the paper
(setpoint theta_d = 40 deg); yaw is held at psi_d = 0 by the yaw controller throughout and roll by
a PD law; the control runs every 0.1 s. This model is the glue between the plant, the two
attitude controllers (:class:`auvcosim.models.controller.Controller`, setpoint input = commanded
angle) and the actuator, so that the system needs component-to-component connections only.

Laws, as printed in Section 6, with a sign factor each (see below)::

    depth keeping (t < t_switch):  delta_e = s_y * (k_y*(y - y_d) + k_ydot*y_dot + k_wz*omega_z)
                                             paper: 0.25*(y - y_d) + 0.1*y_dot + 0.2*omega_z, s_y = +1
    roll PD (always):              delta_d = s_phi * (k_phi*phi + k_wx*omega_x)
                                             paper: -0.5*phi + 0.1*omega_x, s_phi = +1

Outputs: ``delta_e_cmd`` (depth law in phase 0, the pitch controller's ``u_pitch`` in phase 1),
``delta_r_cmd = u_yaw``, ``delta_d_cmd`` (roll PD), ``theta_setpoint``, ``psi_setpoint = psi_d`` and
``phase`` (0 depth keeping, 1 climb).

Units: y in m (height, up; depth = -y), y_dot in m/s, angles in rad, rates in rad/s, deflections
in rad. The paper gives the gains without units; we read them in SI like the rest of reading C
(paper notes §4): k_y [rad/m], k_ydot [rad s/m], k_wz [s], k_phi [1], k_wx [s].

Sign conventions (the reason for ``depth_law_sign`` and ``roll_law_sign``). In our 6-DOF frame
(:mod:`.sixdof`: y up, +delta_e pitches the bow up, +delta_d rolls to port, i.e. gives a negative
roll acceleration) the printed depth law is destabilising: above the target depth (y > y_d) it
commands +delta_e, bow up, and the vehicle climbs further; its rate terms likewise feed back
positively. Reversed (``depth_law_sign = -1``, the default) all three terms act the right way
(tested on the 6-DOF model in tests/test_guidance.py). The printed roll law has P and D terms of
opposite effect for either sign of m_x^delta_d (docs/sixdof-parameters.md 4.3): with our
m_x^delta_d < 0 the printed P term -0.5*phi is anti-restoring (about six times the hydrostatic
restoring moment G*abs(y_c) at cruise speed) and the D term damping, which is unstable (a real pole
near +0.4 1/s). Reversed (``roll_law_sign = -1``, the default) P restores and D is slightly
anti-damping: it removes about 11 % of the large hydrodynamic roll damping (m_x^omega_x) at
cruise, which keeps the loop stable; tested too. The paper does not state the elevator's or the
differential's sign: +delta_e pitching the bow up is Assumption 2 (a positive control gain)
applied to pitch.

Pitch setpoint before the switch (``pre_switch_setpoint``): the pitch controller runs, with its
reference filter and adaptation, from its own ``t_enable`` on, although its output is not used
before t_switch. With the setpoint at theta_d from the start its reference filter would rise
towards 40 deg during depth keeping (about 12 deg by t = 4 s with wn = 0.3 rad/s) while the
vehicle stays level, and the controller would adapt on a growing error it cannot influence; at
the switch it would meet a large error and a reference already moving. So by default
(``SETPOINT_TRACK``) the setpoint is the measured pitch ``theta`` before t_switch (the filter
follows the vehicle, the error stays small) and theta_d from the switch on; ``SETPOINT_THETA_D``
gives theta_d always.

Sampled data, exactly as :class:`auvcosim.models.controller.Controller`: sample instants
``t_n = t0 + n*T`` (integer counter), ``T = sample_period``. At a sample instant the outputs are
computed from the inputs present then (direct feedthrough: ``delta_e_cmd`` from y, y_dot,
omega_z, u_pitch; ``delta_r_cmd`` from u_yaw; ``delta_d_cmd`` from phi, omega_x;
``theta_setpoint`` from theta) and held until the next sample instant. The phase of a sample
instant t_n is 1 when ``t_n >= t_switch`` (within 1e-6*T), so with T = 0.1 s and t_switch = 4 s the
sample at 4.0 s is the first of the climb. No output depends on u_pitch or u_yaw except the
pass-through commands, and ``theta_setpoint`` does not depend on u_pitch: a master that orders by
variables (like ours; or two instances of this model, one for the setpoints and one for the
commands, for a master that orders components) sees no algebraic loop in
plant -> guidance -> controller -> guidance -> actuator -> plant.
"""

import math
from dataclasses import dataclass, fields

from .errors import require_choice, require_finite, require_range
from .sampling import SampledSystem

DEG = math.pi / 180.0

INPUT_NAMES = ("y", "y_dot", "omega_z", "phi", "omega_x", "theta", "u_pitch", "u_yaw")
(I_Y, I_Y_DOT, I_WZ, I_PHI, I_WX, I_THETA, I_U_PITCH, I_U_YAW) = range(8)
OUTPUT_NAMES = ("delta_e_cmd", "delta_r_cmd", "delta_d_cmd", "theta_setpoint", "psi_setpoint", "phase")

PHASE_DEPTH, PHASE_CLIMB = 0, 1
SIGNS = {1: "as printed in Section 6", -1: "reversed"}
SETPOINT_THETA_D, SETPOINT_TRACK = 0, 1
SETPOINT_CHOICES = {
    SETPOINT_THETA_D: "theta_d always",
    SETPOINT_TRACK: "the measured pitch before t_switch, theta_d after",
}

# Output -> inputs it depends on at a sample instant (direct feedthrough).
DEPENDS = {
    "delta_e_cmd": ("y", "y_dot", "omega_z", "u_pitch"),
    "delta_r_cmd": ("u_yaw",),
    "delta_d_cmd": ("phi", "omega_x"),
    "theta_setpoint": ("theta",),
    "psi_setpoint": (),
    "phase": (),
}


@dataclass(frozen=True)
class GuidanceParams:
    """Parameters of the climb guidance (SI). Defaults: Section 6, signs for our 6-DOF frame.

    Sources: Section 6 (t_switch = 4 s, y_d: depth 30 m, theta_d = 40 deg, psi_d = 0, the depth
    law gains 0.25, 0.1, 0.2, the roll PD gains -0.5, 0.1, the control period 0.1 s); the
    signs and the pre-switch setpoint are our choices (module docstring).
    """

    t_switch: float = 4.0  # s, Section 6: depth keeping for the first 4 s
    y_d: float = -30.0  # m, Section 6: depth 30 m (y is height)
    theta_d: float = 40.0 * DEG  # rad, Section 6: climb with theta_d = 40 deg
    psi_d: float = 0.0  # rad, Section 6: desired yaw 0
    k_y: float = 0.25  # rad/m, Section 6 depth law, coefficient of (y - y_d)
    k_ydot: float = 0.1  # rad s/m, Section 6 depth law, coefficient of y_dot
    k_wz: float = 0.2  # s, Section 6 depth law, coefficient of omega_z
    depth_law_sign: int = -1  # +1 as printed; -1 stabilises our 6-DOF model (tested)
    k_phi: float = -0.5  # 1, Section 6 roll PD, coefficient of phi
    k_wx: float = 0.1  # s, Section 6 roll PD, coefficient of omega_x
    roll_law_sign: int = -1  # +1 as printed; -1 stabilises our 6-DOF model (tested)
    pre_switch_setpoint: int = SETPOINT_TRACK
    sample_period: float = 0.1  # s, Section 6: "the control implements every 0.1 s"

    def check(self):
        """Raise ParameterError naming the first parameter out of its allowed range."""
        require_range("sample_period", self.sample_period, low=0.0, low_open=True, unit="s")
        require_finite("t_switch", self.t_switch)
        for name in ("y_d", "theta_d", "psi_d", "k_y", "k_ydot", "k_wz", "k_phi", "k_wx"):
            require_finite(name, getattr(self, name))
        require_range(
            "theta_d", self.theta_d, low=-math.pi / 2, high=math.pi / 2, low_open=True, high_open=True, unit="rad"
        )
        require_choice("depth_law_sign", self.depth_law_sign, SIGNS)
        require_choice("roll_law_sign", self.roll_law_sign, SIGNS)
        require_choice("pre_switch_setpoint", self.pre_switch_setpoint, SETPOINT_CHOICES)


def param_names():
    """Names of all GuidanceParams fields, in declaration order."""
    return [f.name for f in fields(GuidanceParams)]


def depth_law(y, y_dot, omega_z, p):
    """Depth-keeping elevator command of Section 6 [rad], with the sign factor::

    delta_e = depth_law_sign * (k_y*(y - y_d) + k_ydot*y_dot + k_wz*omega_z)
    """
    return p.depth_law_sign * (p.k_y * (y - p.y_d) + p.k_ydot * y_dot + p.k_wz * omega_z)


def roll_law(phi, omega_x, p):
    """Roll PD command of Section 6 [rad]: ``delta_d = roll_law_sign * (k_phi*phi + k_wx*omega_x)``."""
    return p.roll_law_sign * (p.k_phi * phi + p.k_wx * omega_x)


def phase_at(ts, p, tol=0.0):
    """Phase of the sample instant ``ts``: PHASE_CLIMB when ``ts >= t_switch - tol``."""
    return PHASE_CLIMB if ts >= p.t_switch - tol else PHASE_DEPTH


def evaluate_values(ts, inputs, p, tol=0.0):
    """Outputs (tuple in OUTPUT_NAMES order) at the sample instant ``ts`` for ``inputs`` (INPUT_NAMES order)."""
    phase = phase_at(ts, p, tol)
    climb = phase == PHASE_CLIMB
    if climb:
        d_e = inputs[I_U_PITCH]
    else:
        d_e = depth_law(inputs[I_Y], inputs[I_Y_DOT], inputs[I_WZ], p)
    if climb or p.pre_switch_setpoint == SETPOINT_THETA_D:
        theta_sp = p.theta_d
    else:
        theta_sp = inputs[I_THETA]
    return (d_e, inputs[I_U_YAW], roll_law(inputs[I_PHI], inputs[I_WX], p), theta_sp, p.psi_d, float(phase))


def evaluate(ts, inputs, p, tol=0.0):
    """Outputs (dict, OUTPUT_NAMES) at the sample instant ``ts`` for ``inputs`` (INPUT_NAMES order)."""
    return dict(zip(OUTPUT_NAMES, evaluate_values(ts, inputs, p, tol)))


class ClimbGuidance(SampledSystem):
    """Sampled-data climb guidance stepped in communication steps (the object the FMU wraps).

    Sample-and-hold semantics of :class:`~.sampling.SampledSystem`; ``inputs`` is a sequence in
    INPUT_NAMES order. The guidance has no state besides its sample clock and held outputs.
    """

    INPUT_NAMES = INPUT_NAMES
    OUTPUT_NAMES = OUTPUT_NAMES
    STATE_SCHEMA = SampledSystem.clock_schema(len(OUTPUT_NAMES))

    def __init__(self, params=None, t0=0.0):
        self.params = params if params is not None else GuidanceParams()
        self.params.check()
        super().__init__(self.params.sample_period, t0)

    def _compute(self, ts, inputs):
        return evaluate_values(ts, inputs, self.params, self._tol)

    _process = _compute

    def get_state(self):
        return self.clock_state()

    def set_state(self, state):
        self.set_clock_state(state)
