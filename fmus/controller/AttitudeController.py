"""FMU class of the one-channel attitude controller (pure model: auvcosim.models.controller).

The build points the ``auvcosim`` imports below at the FMU's bundled copy (src/auvcosim/build.py).
"""

from auvcosim.fmi import base as _base
from auvcosim.fmi import spec as _spec
from auvcosim.models import controller as _ctl
from auvcosim.models import params as _params

Var = _spec.Var
# Start values: the law of the heading system's default parameter set (C-asmc-do-aw-robust-bl) with
# the internal square-wave setpoint on, i.e. the canonical Section 5 case (paper notes §5)
_D = _params.fmu_defaults()["controller"]

# open lower bound 0 (the value must be > 0): FMI 2.0 cannot declare it; the description says
# so and the model checks it (src/auvcosim/fmi/spec.py)
_GT0 = ("exclusive", 0.0)
_HALF_PI = 1.5707963267948966  # rad, the largest dead-zone width (the actuator's bound of b_l, b_r)
_QUAD = "; quadratic in the angle (reading U1 scales it by (180/pi)^2, paper notes §4)"

# parameter name -> (unit, description, type, min, max); min may be _GT0
_PARAMS = {
    "law": (
        "1",
        "Control law: 0 = PID, 1 = ASMC (13)-(14), 2 = ASMC + disturbance observer (26)-(30), "
        "3 = ASMC + observer + anti-windup (36)-(39)",
        "Integer",
        0,
        3,
    ),
    "mode": (
        "1",
        "0 = literal (the paper as printed), 1 = robust (projection, leakage, linear anti-windup)",
        "Integer",
        0,
        1,
    ),
    "switching": ("1", "0 = sgn(s), 1 = boundary layer sat(s/phi), eq. (19)", "Integer", 0, 1),
    "sample_period": (
        "s",
        "Controller sample period T > 0 (zero-order hold between samples; 0 is refused, an open bound "
        "FMI cannot declare)",
        "Real",
        _GT0,
        None,
    ),
    "t_enable": ("s", "Output held at 0 and states frozen before this time, >= 0", "Real", 0.0, None),
    "wn_ref": (
        "1/s",
        "Natural frequency > 0 of the critically damped reference filter (paper notes §5)",
        "Real",
        _GT0,
        None,
    ),
    "lam": ("1/s", "Sliding-surface slope lambda > 0, eq. (7)", "Real", _GT0, None),
    "tau": ("1/s", "Reaching-law gain tau > 0", "Real", _GT0, None),
    "k": ("rad/s2", "Switching gain k >= 0", "Real", 0.0, None),
    "phi": ("rad/s", "Boundary-layer width phi > 0, eq. (19)", "Real", _GT0, None),
    "k1": (
        "1/rad2",
        "Adaptation gain of h_hat, eq. (14), >= 0 (unit of the h_hat1 row; Phi = [w, beta] mixes rad/s and rad, "
        "so the h_hat2 row implies a further 1/s2)" + _QUAD,
        "Real",
        0.0,
        None,
    ),
    "k2": ("s4/rad2", "Adaptation gain of b_hat, eq. (14), >= 0" + _QUAD, "Real", 0.0, None),
    "k3": ("1/s2", "Adaptation gain of rho_hat, eq. (14), >= 0", "Real", 0.0, None),
    "k01": (
        "1/rad2",
        "Adaptation gain of h_hat, eqs. (30)/(39), >= 0 (unit of the h_hat1 row, as k1)" + _QUAD,
        "Real",
        0.0,
        None,
    ),
    "k02": ("s4/rad2", "Adaptation gain of b1_hat / b_hat, eqs. (30)/(39), >= 0" + _QUAD, "Real", 0.0, None),
    "k03": ("1/s2", "Adaptation gain of rho_hat, eqs. (30)/(39), >= 0", "Real", 0.0, None),
    "k04": ("1/s2", "Adaptation gain of g_hat, eq. (30), >= 0", "Real", 0.0, None),
    "k05": ("1/(rad2.s2)", "Adaptation gain of mu_hat, eq. (30), >= 0" + _QUAD, "Real", 0.0, None),
    "k06": ("1/s2", "Observer gain of D_hat, eqs. (26)/(38), >= 0", "Real", 0.0, None),
    "k07": ("1/s", "Observer gain of w_hat, eqs. (26)/(38), >= 0", "Real", 0.0, None),
    "k08": (
        "1/(rad2.s2)",
        "Adaptation gain of c3_hat (implicit 1 in eq. 39), >= 0" + _QUAD,
        "Real",
        0.0,
        None,
    ),
    "kstar": ("1/s", "Anti-windup gain k* > 0, eq. (36)", "Real", _GT0, None),
    "iota": ("rad/s", "Dead band iota > 0 of the literal anti-windup law (36)", "Real", _GT0, None),
    "c3bar": ("1/s2", "Known upper bound c3bar > 0 of c3 (Assumption 2)", "Real", _GT0, None),
    "kp": ("1", "PID proportional gain, >= 0", "Real", 0.0, None),
    "ki": ("1/s", "PID integral gain, >= 0", "Real", 0.0, None),
    "kd": ("s", "PID derivative gain, >= 0", "Real", 0.0, None),
    "h1_0": ("1/s", "Initial estimate of c1", "Real", None, None),
    "h2_0": ("1/s2", "Initial estimate of c2", "Real", None, None),
    "rho_0": ("rad/s2", "Initial rho_hat >= 0 (also the leakage target in robust mode)", "Real", 0.0, None),
    "b_0": ("s2", "Initial b_hat (b1_hat for law 2)", "Real", None, None),
    "g_0": ("rad/s2", "Initial g_hat", "Real", None, None),
    "mu_0": ("1/s2", "Initial mu_hat", "Real", None, None),
    "w_hat_0": ("rad/s", "Initial observer state w_hat", "Real", None, None),
    "D_hat_0": ("rad/s2", "Initial disturbance estimate D_hat", "Real", None, None),
    "c3_hat_0": ("1/s2", "Initial c3_hat", "Real", None, None),
    "w_aw_0": ("rad/s", "Initial anti-windup state w_aw", "Real", None, None),
    "b_min": ("s2", "Robust mode: lower projection bound of b_hat, >= 0", "Real", 0.0, None),
    "b_max": (
        "s2",
        "Robust mode: upper projection bound of b_hat, b_max > b_min >= 0 (open bound, checked)",
        "Real",
        _GT0,
        None,
    ),
    "c3_min": (
        "1/s2",
        "Robust mode: lower projection bound of c3_hat, 0 <= c3_min < c3bar (checked)",
        "Real",
        0.0,
        None,
    ),
    "rho_max": ("rad/s2", "Robust mode: upper bound of rho_hat, >= 0", "Real", 0.0, None),
    "sigma_rho": ("1/s", "Robust mode: leakage rate of rho_hat towards rho_0, >= 0", "Real", 0.0, None),
    "freeze_on_saturation": ("1", "Robust mode: 1 = freeze b_hat and rho_hat while |du| > 0", "Integer", 0, 1),
    "setpoint_source": ("1", "0 = the setpoint input, 1 = internal square wave (paper notes §5)", "Integer", 0, 1),
    "square_amplitude": ("rad", "Internal square wave amplitude (paper notes §5: 28.7 deg)", "Real", None, None),
    "square_period": ("s", "Internal square wave period > 0 (paper notes §5: 100 s)", "Real", _GT0, None),
    "du_source": (
        "1",
        "Robust mode: input error of the anti-windup law, 0 = delta - u (the paper's, dead-zone and stop), "
        "1 = the du input (the actuator's stop deficit); literal mode always uses delta - u",
        "Integer",
        0,
        1,
    ),
    "dz_inverse": (
        "1",
        "PID only: 1 = the PID output v through the nominal dead-zone inverse DZI (paper notes §3): "
        "u = v/dzi_m_r + dzi_b_r for v > 0, 0 for v = 0, v/dzi_m_l - dzi_b_l for v < 0; 0 = off",
        "Integer",
        0,
        1,
    ),
    "dzi_m_l": ("1", "Nominal dead-zone slope left > 0 of the inverse DZI, eqs. (20)-(22)", "Real", _GT0, None),
    "dzi_m_r": ("1", "Nominal dead-zone slope right > 0 of the inverse DZI, eqs. (20)-(22)", "Real", _GT0, None),
    "dzi_b_l": ("rad", "Nominal dead-zone width left of the inverse DZI, in [0, pi/2]", "Real", 0.0, _HALF_PI),
    "dzi_b_r": ("rad", "Nominal dead-zone width right of the inverse DZI, in [0, pi/2]", "Real", 0.0, _HALF_PI),
}
_IN = ("angle", "rate", "regressor", "delta", "du", "setpoint")
# output -> (unit, description, inputs it depends on at a sample instant)
_OUTS = {
    "u": ("rad", "Commanded deflection u, held between samples", ("angle", "rate", "regressor", "setpoint")),
    "s": ("rad/s", "Sliding surface s = (w - psi_d_dot) + lam*e, eq. (7)", ("angle", "rate")),
    "e": ("rad", "Tracking error e = psi - psi_d", ("angle",)),
    "r": ("rad", "Setpoint used at the last sample", ("setpoint",)),
    "psi_d": ("rad", "Filtered reference psi_d", ()),
    "psi_d_dot": ("rad/s", "Reference rate psi_d_dot", ()),
    "psi_d_ddot": ("rad/s2", "Reference acceleration psi_d_ddot", ("setpoint",)),
    "h_hat1": ("1/s", "Estimate of c1", ()),
    "h_hat2": ("1/s2", "Estimate of c2", ()),
    "b_hat": ("s2", "Estimate of b = 1/c3 (laws 1, 3) or b1 = 1/mu (law 2)", ()),
    "rho_hat": ("rad/s2", "Estimate of the disturbance bound rho", ()),
    "D_hat": ("rad/s2", "Observer estimate of the lumped disturbance D", ()),
    "g_hat": ("rad/s2", "Estimate of g = c3*sigma (dead-zone offset)", ()),
    "mu_hat": ("1/s2", "Estimate of mu = m*c3 (dead-zone slope times c3)", ()),
    "c3_hat": ("1/s2", "Estimate of c3 (law 3)", ()),
    "w_hat": ("rad/s", "Observer state w_hat (estimate of the rate)", ()),
    "w_aw": ("rad/s", "Anti-windup compensator state w_aw", ()),
}

# output -> the parameters its initial value depends on (with the inputs above): the outputs at t0
# are the law evaluated at the first sample with the initial estimates, so u depends on the law's
# static gains (PID kp, kd; ASMC lam, tau, k, phi, switching), the initial estimates the law uses,
# the enable time and the reference, not on the adaptation, observer and anti-windup gains or the
# projection bounds (they act from the first step on); each estimate on its own initial value only
_INIT_PARAMS = {
    "u": (
        "law",
        "switching",
        "t_enable",
        "wn_ref",
        "lam",
        "tau",
        "k",
        "phi",
        "kp",
        "kd",
        "dz_inverse",
        "dzi_m_l",
        "dzi_m_r",
        "dzi_b_l",
        "dzi_b_r",
        "h1_0",
        "h2_0",
        "rho_0",
        "b_0",
        "g_0",
        "D_hat_0",
        "w_aw_0",
        "setpoint_source",
        "square_amplitude",
    ),
    "s": ("lam",),
    "e": (),
    "r": ("setpoint_source", "square_amplitude"),
    "psi_d": (),
    "psi_d_dot": (),
    "psi_d_ddot": ("wn_ref", "setpoint_source", "square_amplitude"),
    "h_hat1": ("h1_0",),
    "h_hat2": ("h2_0",),
    "b_hat": ("b_0",),
    "rho_hat": ("rho_0",),
    "D_hat": ("D_hat_0",),
    "g_hat": ("g_0",),
    "mu_hat": ("mu_0",),
    "c3_hat": ("c3_hat_0",),
    "w_hat": ("w_hat_0",),
    "w_aw": ("w_aw_0",),
}


def _param_var(name):
    unit, desc, typ, lo, hi = _PARAMS[name]
    if lo is _GT0:
        return Var(name, "parameter", desc, unit, _D[name], type=typ, exclusive_min=0.0, max=hi)
    return Var(name, "parameter", desc, unit, _D[name], type=typ, min=lo, max=hi)


class AttitudeController(_base.ModelSlave):
    """Sampled-data PID / adaptive sliding-mode attitude controller for one channel."""

    description = (
        "One-channel AUV attitude controller: PID baseline, ASMC (13)-(14), ASMC + "
        "disturbance observer (26)-(30), ASMC + observer + anti-windup (36)-(39); literal or "
        "robust; sampled with zero-order hold"
    )
    SAMPLED = True  # every output is held between samples (sample-and-hold, zero-order hold)
    VARIABLES = (
        (
            Var("angle", "input", "Measured angle (psi for yaw, theta for pitch)", "rad"),
            Var("rate", "input", "Measured angular rate (omega_y for yaw, omega_z for pitch)", "rad/s"),
            Var(
                "regressor",
                "input",
                "Second regressor signal (sideslip beta for yaw, angle of attack for pitch)",
                "rad",
            ),
            Var("delta", "input", "Realised deflection of this channel (observer, eq. 38)", "rad"),
            Var(
                "du",
                "input",
                "Stop deficit of this channel from the actuator: the anti-windup input in robust mode "
                "(du_source = 1) and the freeze condition; literal mode uses delta - u (eq. 36)",
                "rad",
            ),
            Var("setpoint", "input", "Commanded angle r before the reference filter", "rad"),
        )
        + tuple(_param_var(n) for n in _ctl.param_names())
        + tuple(
            Var(
                n,
                "output",
                _OUTS[n][1],
                _OUTS[n][0],
                0.0,
                depends=_OUTS[n][2],
                init_depends=_OUTS[n][2] + _INIT_PARAMS[n],
            )
            for n in _ctl.OUTPUT_NAMES
        )
    )

    MODEL_STATE = _ctl.Controller.STATE_SCHEMA

    def make_model(self, v, t0):
        return _ctl.Controller(_ctl.ControllerParams(**{n: v[n] for n in _ctl.param_names()}), t0=t0)

    def output_functions(self, model):
        return (model.output_values,)

    def stepper(self, model):
        return model.advance
