"""FMU class of the Section 6 climb guidance (pure model: auvcosim.models.guidance).

The build points the ``auvcosim`` imports below at the FMU's bundled copy (src/auvcosim/build.py).
"""

from auvcosim.fmi import base as _base
from auvcosim.fmi import spec as _spec
from auvcosim.models import guidance as _gd

Var = _spec.Var
_P = _gd.GuidanceParams()

_HALF_PI = 1.5707963267948966  # rad


def _open(value):
    """An open bound (the value must differ from it): stated in the description, not declarable."""
    return ("exclusive", value)


# parameter name -> (unit, description, type, min, max); min and max may be _open(...)
_PARAMS = {
    "t_switch": (
        "s",
        "End of depth keeping: samples at t >= t_switch use the climb phase (Section 6: 4 s)",
        "Real",
        None,
        None,
    ),
    "y_d": ("m", "Height to keep before t_switch; depth = -y_d (Section 6: depth 30 m)", "Real", None, None),
    "theta_d": (
        "rad",
        "Pitch setpoint of the climb, -90 deg < theta_d < 90 deg (Section 6: 40 deg; open bounds, not declarable)",
        "Real",
        _open(-_HALF_PI),
        _open(_HALF_PI),
    ),
    "psi_d": ("rad", "Yaw setpoint, whole run (Section 6: 0)", "Real", None, None),
    "k_y": ("rad/m", "Depth law gain on (y - y_d) (Section 6: 0.25)", "Real", None, None),
    "k_ydot": ("rad.s/m", "Depth law gain on y_dot (Section 6: 0.1)", "Real", None, None),
    "k_wz": ("s", "Depth law gain on omega_z (Section 6: 0.2)", "Real", None, None),
    "depth_law_sign": (
        "1",
        "Sign factor of the depth law: +1 as printed, -1 reversed (default: stabilises "
        "our 6-DOF frame, where +delta_e pitches the bow up); 0 is refused",
        "Integer",
        -1,
        1,
    ),
    "k_phi": ("1", "Roll PD gain on phi (Section 6: -0.5)", "Real", None, None),
    "k_wx": ("s", "Roll PD gain on omega_x (Section 6: 0.1)", "Real", None, None),
    "roll_law_sign": (
        "1",
        "Sign factor of the roll PD: +1 as printed, -1 reversed (default: stabilises "
        "our 6-DOF frame, where +delta_d rolls to port); 0 is refused",
        "Integer",
        -1,
        1,
    ),
    "pre_switch_setpoint": (
        "1",
        "theta_setpoint before t_switch: 0 = theta_d, 1 = the measured pitch theta "
        "(default: no reference wind-up in the pitch controller)",
        "Integer",
        0,
        1,
    ),
    "sample_period": (
        "s",
        "Sample period T > 0 of the laws, zero-order hold (Section 6: 0.1 s; 0 is refused, an open bound)",
        "Real",
        _open(0.0),
        None,
    ),
}
_IN = {
    "y": ("m", "Height y of the vehicle (up; depth = -y)"),
    "y_dot": ("m/s", "Vertical speed dy/dt (plant output y_dot)"),
    "omega_z": ("rad/s", "Pitch rate omega_z"),
    "phi": ("rad", "Roll angle phi"),
    "omega_x": ("rad/s", "Roll rate omega_x"),
    "theta": ("rad", "Pitch angle theta (setpoint before t_switch when pre_switch_setpoint = 1)"),
    "u_pitch": ("rad", "Pitch controller's command u (used from t_switch on)"),
    "u_yaw": ("rad", "Yaw controller's command u"),
}
_OUTS = {
    "delta_e_cmd": ("rad", "Commanded elevator: depth law before t_switch, u_pitch after"),
    "delta_r_cmd": ("rad", "Commanded rudder = u_yaw"),
    "delta_d_cmd": ("rad", "Commanded differential deflection: roll PD"),
    "theta_setpoint": ("rad", "Setpoint for the pitch controller"),
    "psi_setpoint": ("rad", "Setpoint for the yaw controller = psi_d"),
    "phase": ("1", "0 = depth keeping, 1 = climb (phase of the last sample)", {"min": 0.0, "max": 1.0}),
}

# output -> the parameters its initial value depends on (with its inputs, _gd.DEPENDS): the first
# sample at t0 is in the climb phase when t_switch <= t0
_INIT_PARAMS = {
    "delta_e_cmd": ("t_switch", "y_d", "k_y", "k_ydot", "k_wz", "depth_law_sign"),
    "delta_r_cmd": (),
    "delta_d_cmd": ("k_phi", "k_wx", "roll_law_sign"),
    "theta_setpoint": ("t_switch", "theta_d", "pre_switch_setpoint"),
    "psi_setpoint": ("psi_d",),
    "phase": ("t_switch",),
}


def _param_var(name):
    unit, desc, typ, lo, hi = _PARAMS[name]
    bounds = {}
    for key, value in (("min", lo), ("max", hi)):
        if isinstance(value, tuple):
            bounds[f"exclusive_{key}"] = value[1]
        elif value is not None:
            bounds[key] = value
    return Var(name, "parameter", desc, unit, getattr(_P, name), type=typ, **bounds)


class ClimbGuidance(_base.ModelSlave):
    """Section 6 climb guidance: phase switch at t_switch, depth law, roll PD, attitude setpoints."""

    description = (
        "Section 6 climb guidance: depth keeping delta_e = s_y*(0.25 (y - y_d) + 0.1 y_dot + "
        "0.2 omega_z) before t_switch, the pitch controller's u after; roll PD delta_d = "
        "s_phi*(-0.5 phi + 0.1 omega_x); pitch and yaw setpoints; sampled with zero-order hold"
    )
    SAMPLED = True  # every output is held between samples (sample-and-hold, zero-order hold)
    VARIABLES = (
        tuple(Var(n, "input", d, u) for n, (u, d) in _IN.items())
        + tuple(_param_var(n) for n in _gd.param_names())
        + tuple(
            Var(n, "output", d, u, 0.0, depends=_gd.DEPENDS[n], init_depends=_gd.DEPENDS[n] + _INIT_PARAMS[n], **b)
            for n, (u, d, *extra) in _OUTS.items()
            for b in (extra[0] if extra else {},)
        )
    )

    MODEL_STATE = _gd.ClimbGuidance.STATE_SCHEMA

    def make_model(self, v, t0):
        return _gd.ClimbGuidance(_gd.GuidanceParams(**{n: v[n] for n in _gd.param_names()}), t0=t0)

    def output_functions(self, model):
        return (model.output_values,)

    def stepper(self, model):
        return model.advance
