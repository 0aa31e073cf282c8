"""One-channel attitude controller (yaw; pitch uses the same pattern), Sections 3 and 4.

Notation (paper notes §2, with the errata of paper notes §7 applied): measured angle ``psi`` and rate
``w``, second regressor ``beta``, reference ``psi_d`` with derivatives from the reference filter,
``Phi = [w, beta]``, tracking error ``e = psi - psi_d`` and the sliding surface (7)-(8)::

    s = (w - psi_d_dot) + lam*e

Switching function: ``sgn(s)`` or the boundary layer (19) ``sat(s/phi)`` (erratum: s/phi).

Laws (parameter ``law``):

* ``LAW_PID`` (0): ``u = -kp*e - ki*int(e) - kd*e_dot`` (Section 5 baseline). With
  ``dz_inverse = 1`` the command is the PID output ``v`` through the inverse of the nominal
  dead-zone (20)-(22) (paper notes §3, eq. (DZI))::

      u = DZI(v) = v/m_r + b_r    if v > 0
                 = 0              if v = 0
                 = v/m_l - b_l    if v < 0

  with the nominal ``dzi_m_l, dzi_m_r, dzi_b_l, dzi_b_r``, so that ``DZ(DZI(v)) = v`` when the
  actuator's dead-zone is the nominal one: the PID output is then the deflection asked for. No
  smoothing width: the jump of ``u`` at ``v = 0`` (from ``-b_l`` to ``b_r``) lands on the two
  edges of the dead band, where ``DZ`` is 0 on both sides, so the realised deflection is
  continuous in ``v``; against a dead-zone off the nominal one it jumps by at most
  ``m*|b - b_nominal|`` there. Off (``dz_inverse = 0``, the default) every result is unchanged.
* ``LAW_ASMC`` (1), eqs. (13)-(14)::

      L = -tau*s - (k + rho_hat)*sw(s) - h_hat'Phi + psi_d_ddot - lam*(w - psi_d_dot)
      u = b_hat*L;   h_hat_dot = k1*Phi*s;  b_hat_dot = -k2*L*s;  rho_hat_dot = k3*|s|

* ``LAW_ASMC_DO`` (2), ASMC with the nonlinear disturbance observer for the dead-zone, (23), (26)-(30)::

      w_tilde = w_hat - w
      D_hat_dot = -k06*w_tilde;  w_hat_dot = D_hat + mu_hat*u + g_hat + h_hat'Phi - k07*w_tilde
      L1 = -tau*s - (k + rho_hat)*sw(s) - g_hat - h_hat'Phi - D_hat + psi_d_ddot - lam*(w - psi_d_dot)
      u = b1_hat*L1  (the ``b_hat`` output holds b1_hat = estimate of 1/mu)
      h_hat_dot = k01*(Phi*s - w_tilde*Phi);  b1_hat_dot = -k02*L1*s;  rho_hat_dot = k03*|s|
      g_hat_dot = k04*(s - w_tilde);  mu_hat_dot = -k05*w_tilde*u

* ``LAW_ASMC_DO_AW`` (3), with the anti-windup compensator for saturation, (34)-(39)::

      L2 = -tau*(s - w_aw) - (k + rho_hat)*sw(s) - h_hat'Phi - D_hat + psi_d_ddot - lam*(w - psi_d_dot)
      u = b_hat*L2
      D_hat_dot = -k06*w_tilde;  w_hat_dot = D_hat + c3_hat*delta + h_hat'Phi - k07*w_tilde
      h_hat_dot = k01*(Phi*s - w_tilde*Phi);  b_hat_dot = -k02*L2*s;  rho_hat_dot = k03*|s|
      c3_hat_dot = -k08*w_tilde*delta    (k08 = 1 in the paper, implicit)
      literal (36):  w_aw_dot = -kstar*w_aw - (|c3bar*s*du| + du^2/2)*w_aw/|w_aw|^2 + du   if |w_aw| >= iota
                              = 0                                                         otherwise
      robust:        w_aw_dot = -kstar*w_aw + du     (the linear auxiliary system)

  ``delta`` is the realised deflection. ``du`` is the input error Delta u: in literal mode the
  paper's ``delta - u`` (realised deflection minus this sample's command, so it contains the
  dead-zone as well as the stop, paper notes §2); in robust mode, by default (``du_source = 1``),
  the ``du`` input, i.e. the actuator's stop deficit ``sat(DZ(u)) - DZ(u)`` (paper notes §3):
  a compensator meant to react to the stop must not also integrate the dead-zone's offset,
  which the observer already estimates (D_hat, g_hat); ``du_source = 0`` gives ``delta - u`` in
  robust mode too. As printed, (36) never activates from w_aw = 0 (paper notes §2): for
  |w_aw| >= iota, w_aw*w_aw_dot <= -(kstar - 1/2)*w_aw^2 < 0, so from w_aw_0 = 0 the choice of
  Delta u changes nothing in literal mode. That decay holds in continuous time only: explicit
  Euler over T = 1 ms is not monotone above iota, because the term
  (|c3bar*s*du| + du^2/2)*w_aw/|w_aw|^2 is stiff near the band: from |w_aw| = 1 deg/s with the
  rudder at its stop one Euler step overshoots to the other sign with a larger magnitude, and
  |w_aw| grows past 20 deg/s within 4 ms (tests/test_models.py, fmus/controller/readme.md).

Modes (parameter ``mode``): ``MODE_LITERAL`` (0) follows the paper exactly. ``MODE_ROBUST`` (1)
adds: projection of b_hat (and b1_hat) onto [b_min, b_max], of c3_hat onto [c3_min, c3bar] and
mu_hat onto [0, c3bar]; leakage ``-sigma_rho*(rho_hat - rho0)`` and the bound [0, rho_max] on
rho_hat; optionally (``freeze_on_saturation``) no update of b_hat and rho_hat while the actuator
reports a stop deficit (the ``du`` input is not 0); and the linear anti-windup compensator above.

Sampled data. The controller is a digital controller with period ``T = sample_period``. Sample
instants are ``t_n = t0 + n*T`` (integer counter, no accumulated time). At a sample instant the
outputs are computed from the inputs present at that instant (direct feedthrough from the
measured angle, rate, regressor and setpoint to u, s, e); the internal states (reference filter:
exact discretisation over T with the setpoint held; estimates, observer, integrator and
anti-windup: explicit Euler over T) are then advanced once, using the realised deflection and deficit present when the
communication step is taken. Between sample instants every output holds its value from the last
sample (zero-order hold). ``u`` does not depend on ``delta`` or ``du`` at the same instant (they
only enter state updates), so the actuator -> controller connection closes no algebraic loop.
See ``fmus/controller/readme.md`` for how this maps onto FMI communication steps.
"""

import math
from dataclasses import dataclass, fields

from .errors import DivergenceError, ParameterError, require_choice, require_finite, require_range
from .reference import filter_step_exact, square_wave
from .sampling import SampledSystem

LAW_PID, LAW_ASMC, LAW_ASMC_DO, LAW_ASMC_DO_AW = 0, 1, 2, 3
LAWS = {
    LAW_PID: "PID baseline",
    LAW_ASMC: "ASMC (13)-(14)",
    LAW_ASMC_DO: "ASMC + disturbance observer (26)-(30)",
    LAW_ASMC_DO_AW: "ASMC + observer + anti-windup (36)-(39)",
}
MODE_LITERAL, MODE_ROBUST = 0, 1
MODES = {
    MODE_LITERAL: "literal (the paper as printed)",
    MODE_ROBUST: "robust (projection, leakage, linear anti-windup)",
}
SWITCH_SGN, SWITCH_BOUNDARY = 0, 1
SWITCHINGS = {SWITCH_SGN: "sgn(s)", SWITCH_BOUNDARY: "boundary layer sat(s/phi), eq. (19)"}
SETPOINT_INPUT, SETPOINT_SQUARE = 0, 1
SETPOINT_SOURCES = {SETPOINT_INPUT: "the setpoint input", SETPOINT_SQUARE: "internal square wave (paper notes §5)"}
DU_PAPER, DU_DEFICIT = 0, 1
DU_SOURCES = {
    DU_PAPER: "delta - u, the paper's input error (dead-zone and stop)",
    DU_DEFICIT: "the du input, the actuator's stop deficit sat(DZ(u)) - DZ(u)",
}

C3_NOMINAL = 1.8207 * 180.0 / math.pi  # 1/s^2, Section 5 in reading C (paper notes §4)

# Names of the internal state vector (all SI).
STATE_NAMES = (
    "psi_d",
    "psi_d_dot",
    "h_hat1",
    "h_hat2",
    "b_hat",
    "rho_hat",
    "D_hat",
    "g_hat",
    "mu_hat",
    "c3_hat",
    "w_hat",
    "w_aw",
    "int_e",
)
(I_PSI_D, I_PSI_D_DOT, I_H1, I_H2, I_B, I_RHO, I_D, I_G, I_MU, I_C3, I_WHAT, I_WAW, I_INT) = range(13)

OUTPUT_NAMES = (
    "u",
    "s",
    "e",
    "r",
    "psi_d",
    "psi_d_dot",
    "psi_d_ddot",
    "h_hat1",
    "h_hat2",
    "b_hat",
    "rho_hat",
    "D_hat",
    "g_hat",
    "mu_hat",
    "c3_hat",
    "w_hat",
    "w_aw",
)


@dataclass(frozen=True)
class ControllerParams:
    """Controller parameters (SI). Defaults: Section 5 gains and initial estimates, reading C.

    Sources: Section 5 (gains, initial estimates, PID gains); paper notes §5 (wn_ref = 0.3 rad/s,
    T = 1 ms); paper notes §2 (phi = 0.5 rad/s, c3bar = 2*c3 chosen); robust-mode bounds are assumed
    (see each comment).
    """

    law: int = LAW_ASMC_DO_AW
    mode: int = MODE_LITERAL
    switching: int = SWITCH_SGN
    sample_period: float = 1e-3  # s, paper notes §5 (Section 6: 0.1 s)
    t_enable: float = 0.0  # s, controller output held at 0 before this time (Section 6: 0.4 s)
    wn_ref: float = 0.3  # rad/s, reference filter, paper notes §5
    lam: float = 1.0  # 1/s, surface (7), Section 5
    tau: float = 20.0  # 1/s, reaching law, Section 5
    k: float = 0.02  # rad/s^2, switching gain, Section 5
    phi: float = 0.5  # rad/s, boundary layer (19), paper notes §2
    k1: float = 60.0  # (14), Section 5
    k2: float = 60.0
    k3: float = 60.0
    k01: float = 60.0  # (30)/(39), Section 5
    k02: float = 60.0
    k03: float = 60.0
    k04: float = 60.0
    k05: float = 60.0
    k06: float = 1.0
    k07: float = 1.0
    k08: float = 1.0  # gain of c3_hat_dot, implicit 1 in (39)
    kstar: float = 20.0  # 1/s, anti-windup (36), Section 5
    iota: float = 1e-4  # rad/s, dead band of (36) on |w_aw|: not given in the paper, assumed
    c3bar: float = 2.0 * C3_NOMINAL  # 1/s^2, Assumption 2 upper bound: chosen 2*c3 (paper notes §2)
    kp: float = 4.0  # PID, Section 5
    ki: float = 0.01
    kd: float = 9.0
    h1_0: float = -1.0  # initial estimates, Section 5
    h2_0: float = 2.0
    rho_0: float = 0.5
    b_0: float = 0.0
    g_0: float = 0.0
    mu_0: float = 0.0
    w_hat_0: float = 0.0
    D_hat_0: float = 0.6
    c3_hat_0: float = 0.0
    w_aw_0: float = 0.0
    b_min: float = 0.0  # s^2, robust projection of b_hat: keeps the sign of control (assumed)
    b_max: float = 1.0  # s^2, about 100x the nominal 1/c3 (assumed)
    c3_min: float = 0.0  # 1/s^2, robust projection lower bound for c3_hat (assumed)
    rho_max: float = 2.0  # rad/s^2, bound on rho_hat, above max|d| = 1.43 (assumed)
    sigma_rho: float = 0.1  # 1/s, leakage of rho_hat towards rho_0 (assumed)
    freeze_on_saturation: int = 1  # robust mode: freeze b_hat, rho_hat while |du| > 0
    setpoint_source: int = 0  # 0: the setpoint input; 1: internal square wave (paper notes §5)
    square_amplitude: float = 0.5009  # rad, paper notes §5 (28.7 deg)
    square_period: float = 100.0  # s, paper notes §5
    du_source: int = DU_DEFICIT  # robust mode: input error of the anti-windup law (literal: always delta - u)
    dz_inverse: int = 0  # PID only: 1 = the command through the nominal dead-zone inverse DZI (paper notes §3)
    dzi_m_l: float = 0.3  # 1, nominal dead-zone slope left of DZI, Section 5 (20)-(22)
    dzi_m_r: float = 0.12  # 1, nominal dead-zone slope right of DZI, Section 5 (20)-(22)
    dzi_b_l: float = 1.3 * (math.pi / 180.0)  # rad, nominal dead-zone width left of DZI, Section 5: 1.3 deg
    dzi_b_r: float = 1.0 * (math.pi / 180.0)  # rad, nominal dead-zone width right of DZI, Section 5: 1 deg

    def check(self):
        """Raise ParameterError naming the first parameter out of its allowed range."""
        require_choice("law", self.law, LAWS)
        require_choice("mode", self.mode, MODES)
        require_choice("switching", self.switching, SWITCHINGS)
        require_choice("freeze_on_saturation", self.freeze_on_saturation, {0: "off", 1: "on"})
        require_choice("setpoint_source", self.setpoint_source, SETPOINT_SOURCES)
        require_choice("du_source", self.du_source, DU_SOURCES)
        require_choice("dz_inverse", self.dz_inverse, {0: "off", 1: "on"})
        require_range("dzi_m_l", self.dzi_m_l, low=0.0, low_open=True)
        require_range("dzi_m_r", self.dzi_m_r, low=0.0, low_open=True)
        require_range("dzi_b_l", self.dzi_b_l, low=0.0, high=math.pi / 2, unit="rad")
        require_range("dzi_b_r", self.dzi_b_r, low=0.0, high=math.pi / 2, unit="rad")
        require_finite("square_amplitude", self.square_amplitude)
        require_range("square_period", self.square_period, low=0.0, low_open=True, unit="s")
        require_range("sample_period", self.sample_period, low=0.0, low_open=True, unit="s")
        require_range("t_enable", self.t_enable, low=0.0, unit="s")
        for name in ("wn_ref", "lam", "tau", "phi", "iota", "c3bar", "kstar"):
            require_range(name, getattr(self, name), low=0.0, low_open=True)
        for name in (
            "k",
            "k1",
            "k2",
            "k3",
            "k01",
            "k02",
            "k03",
            "k04",
            "k05",
            "k06",
            "k07",
            "k08",
            "kp",
            "ki",
            "kd",
            "rho_0",
            "sigma_rho",
            "rho_max",
            "c3_min",
        ):
            require_range(name, getattr(self, name), low=0.0)
        for name in ("h1_0", "h2_0", "b_0", "g_0", "mu_0", "w_hat_0", "D_hat_0", "c3_hat_0", "w_aw_0"):
            require_finite(name, getattr(self, name))
        require_range("b_max", self.b_max, low=self.b_min, low_open=True, unit="s2")
        require_range("b_min", self.b_min, low=0.0, unit="s2")
        require_range("c3_min", self.c3_min, high=self.c3bar, high_open=True, unit="1/s2")


def param_names():
    """Names of all ControllerParams fields, in declaration order."""
    return [f.name for f in fields(ControllerParams)]


def initial_state(p):
    """The internal state at the start (reference filter at 0, Section 5 initial estimates)."""
    x = [0.0] * len(STATE_NAMES)
    x[I_H1], x[I_H2] = p.h1_0, p.h2_0
    x[I_B], x[I_RHO], x[I_D], x[I_G] = p.b_0, p.rho_0, p.D_hat_0, p.g_0
    x[I_MU], x[I_C3], x[I_WHAT], x[I_WAW] = p.mu_0, p.c3_hat_0, p.w_hat_0, p.w_aw_0
    return x


def dead_zone_inverse(v, m_l, m_r, b_l, b_r):
    """The inverse DZI of the dead-zone (20)-(22) (paper notes §3): the command whose dead-zone output is ``v``."""
    if v > 0.0:
        return v / m_r + b_r
    if v < 0.0:
        return v / m_l - b_l
    return 0.0


def evaluate_outputs(x, psi, w, beta, r, p, enabled=True):
    """Outputs and the part of the state derivative that does not depend on delta and du.

    Returns ``(out, xdot)``: ``out`` a tuple in OUTPUT_NAMES order, ``xdot`` a list in
    STATE_NAMES order (the reference-filter entries are unused: that filter is discretised
    exactly). Complete ``xdot`` with :func:`feedback_rates`. ``u`` never depends on delta or du
    (no algebraic loop through the actuator).
    """
    psi_d, psi_d_dot, h1, h2, b_hat, rho, d_hat, g_hat, mu_hat, c3_hat, w_hat, w_aw, int_e = x
    wn = p.wn_ref
    psi_d_ddot = wn * wn * (r - psi_d) - 2.0 * wn * psi_d_dot  # reference filter (paper notes §5)
    e = psi - psi_d
    e_dot = w - psi_d_dot
    lam = p.lam
    s = e_dot + lam * e  # sliding surface (7)-(8)
    dh1 = dh2 = db = drho = dd = dg = dmu = dwhat = 0.0  # state derivatives (STATE_NAMES)
    law = p.law
    if law == LAW_PID:
        u = -p.kp * e - p.ki * int_e - p.kd * e_dot  # Section 5 PID baseline
        if p.dz_inverse:
            u = dead_zone_inverse(u, p.dzi_m_l, p.dzi_m_r, p.dzi_b_l, p.dzi_b_r)  # paper notes §3 (DZI)
    else:
        # switching function: sgn(s) or the boundary layer (19), sat(s/phi)
        if p.switching == SWITCH_BOUNDARY:
            sw = s / p.phi
            if not -1.0 <= sw <= 1.0:
                sw = 1.0 if sw > 0.0 else -1.0
        else:
            sw = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
        hphi = h1 * w + h2 * beta
        common = psi_d_ddot - lam * e_dot
        if law == LAW_ASMC:
            big_l = -p.tau * s - (p.k + rho) * sw - hphi + common  # (13)
            u = b_hat * big_l
            dh1, dh2 = p.k1 * w * s, p.k1 * beta * s  # (14)
            db = -p.k2 * big_l * s
            drho = p.k3 * abs(s)
        else:
            w_tilde = w_hat - w
            dd = -p.k06 * w_tilde  # (26)/(38)
            dh1 = p.k01 * (w * s - w_tilde * w)  # (30)/(39)
            dh2 = p.k01 * (beta * s - w_tilde * beta)
            drho = p.k03 * abs(s)
            if law == LAW_ASMC_DO:
                big_l = -p.tau * s - (p.k + rho) * sw - g_hat - hphi - d_hat + common  # (27)-(29)
                u = b_hat * big_l
                dwhat = d_hat + mu_hat * u + g_hat + hphi - p.k07 * w_tilde  # (26)
                db = -p.k02 * big_l * s
                dg = p.k04 * (s - w_tilde)
                dmu = -p.k05 * w_tilde * u
            else:
                big_l = -p.tau * (s - w_aw) - (p.k + rho) * sw - hphi - d_hat + common  # (37)
                u = b_hat * big_l
                dwhat = d_hat + hphi - p.k07 * w_tilde  # (38) without c3_hat*delta
                db = -p.k02 * big_l * s
        if p.mode == MODE_ROBUST:
            drho -= p.sigma_rho * (rho - p.rho_0)
    if not enabled:
        u = 0.0
    out = (u, s, e, r, psi_d, psi_d_dot, psi_d_ddot, h1, h2, b_hat, rho, d_hat, g_hat, mu_hat, c3_hat, w_hat, w_aw)
    return out, [0.0, 0.0, dh1, dh2, db, drho, dd, dg, dmu, 0.0, dwhat, 0.0, e]


def feedback_rates(x, xdot, w, s, u, delta, du, p):
    """Add the terms driven by the realised deflection ``delta`` and the input error to ``xdot``
    (in place): (38) c3_hat*delta, (39) c3_hat_dot, (36) or the linear anti-windup, and the
    robust-mode freezing of b_hat and rho_hat during saturation.

    The input error Delta u of the anti-windup law: in literal mode the paper's ``delta - u``
    (realised deflection minus ``u``, this sample's command: dead-zone and stop); in robust mode
    the ``du`` input (the actuator's stop deficit) when ``du_source = 1`` (default), else
    ``delta - u`` too. The freezing always looks at ``du`` (the stop deficit): the dead-zone
    alone does not freeze the adaptation.
    """
    robust = p.mode == MODE_ROBUST
    if p.law == LAW_ASMC_DO_AW:
        w_tilde = x[I_WHAT] - w
        w_aw = x[I_WAW]
        xdot[I_WHAT] += x[I_C3] * delta  # (38)
        xdot[I_C3] = -p.k08 * w_tilde * delta  # (39)
        d_u = du if robust and p.du_source == DU_DEFICIT else delta - u  # Delta u of (34)-(36)
        if robust:
            xdot[I_WAW] = -p.kstar * w_aw + d_u
        elif abs(w_aw) >= p.iota:  # (36)
            xdot[I_WAW] = -p.kstar * w_aw - (abs(p.c3bar * s * d_u) + 0.5 * d_u * d_u) * w_aw / (w_aw * w_aw) + d_u
    if robust and p.law != LAW_PID and p.freeze_on_saturation and du != 0.0:
        xdot[I_B] = 0.0
        xdot[I_RHO] = 0.0
    return xdot


def evaluate(x, psi, w, beta, delta, du, r, p, enabled=True):
    """Outputs and the complete state derivative at one sample instant: ``(out, xdot)``, ``out`` a
    dict with OUTPUT_NAMES."""
    out, xdot = evaluate_outputs(x, psi, w, beta, r, p, enabled)
    return dict(zip(OUTPUT_NAMES, out)), feedback_rates(x, xdot, w, out[1], out[0], delta, du, p)


def advance(x, xdot, r, p, decay=None):
    """New state after one sample period: the exact reference-filter step, explicit Euler for the
    rest, then the robust-mode projections. ``decay`` is exp(-wn_ref*T) when the caller has it."""
    T = p.sample_period
    psi_d, psi_d_dot = filter_step_exact(x, r, p.wn_ref, T, decay)
    _, _, h1, h2, b_hat, rho, d_hat, g_hat, mu_hat, c3_hat, w_hat, w_aw, int_e = x
    _, _, dh1, dh2, db, drho, dd, dg, dmu, dc3, dwhat, dwaw, dint = xdot
    h1, h2, b_hat, rho = h1 + T * dh1, h2 + T * dh2, b_hat + T * db, rho + T * drho
    d_hat, g_hat, mu_hat, c3_hat = d_hat + T * dd, g_hat + T * dg, mu_hat + T * dmu, c3_hat + T * dc3
    w_hat, w_aw, int_e = w_hat + T * dwhat, w_aw + T * dwaw, int_e + T * dint
    if p.mode == MODE_ROBUST:  # projections: clamp(v, lo, hi) = lo if v < lo else (hi if v > hi else v)
        lo, hi = p.b_min, p.b_max
        b_hat = lo if b_hat < lo else (hi if b_hat > hi else b_hat)
        lo, hi = p.c3_min, p.c3bar
        c3_hat = lo if c3_hat < lo else (hi if c3_hat > hi else c3_hat)
        mu_hat = 0.0 if mu_hat < 0.0 else (hi if mu_hat > hi else mu_hat)
        hi = p.rho_max
        rho = 0.0 if rho < 0.0 else (hi if rho > hi else rho)
    return [psi_d, psi_d_dot, h1, h2, b_hat, rho, d_hat, g_hat, mu_hat, c3_hat, w_hat, w_aw, int_e]


INPUT_NAMES = ("angle", "rate", "regressor", "delta", "du", "setpoint")


class Controller(SampledSystem):
    """Sampled-data controller stepped in communication steps (the object the FMU wraps).

    Sample-and-hold semantics of :class:`~.sampling.SampledSystem`: ``outputs(inputs)`` (a dict)
    or ``output_values(inputs)`` (a tuple in OUTPUT_NAMES order) at the current time,
    ``step(t, h, inputs)`` over every sample instant in ``[t, t + h)``. ``inputs`` is a sequence
    in INPUT_NAMES order: angle, rate, regressor, delta, du, setpoint.

    The law is evaluated once per sample: reading the outputs at a sample instant and then
    stepping over it reuses that evaluation (keyed by the sample index and the inputs it used).
    """

    INPUT_NAMES = INPUT_NAMES
    OUTPUT_NAMES = OUTPUT_NAMES
    STATE_SCHEMA = dict(SampledSystem.clock_schema(len(OUTPUT_NAMES)), x=[float, len(STATE_NAMES)])

    def __init__(self, params=None, t0=0.0):
        self.params = params if params is not None else ControllerParams()
        self.params.check()
        p = self.params
        super().__init__(p.sample_period, t0, len(OUTPUT_NAMES))
        self.x = initial_state(p)
        self._cache = None  # (key, out, xdot) of the pending sample, reused by step()
        self._decay = math.exp(-p.wn_ref * p.sample_period)  # reference filter over one period
        self._enable_from = p.t_enable - self._tol  # samples at or after this time are enabled
        self._square = p.setpoint_source == SETPOINT_SQUARE

    def _evaluate(self, ts, inputs):
        """(setpoint used, outputs, xdot without the delta/du terms) at the sample ``ts``; cached
        per sample, so reading outputs and then stepping evaluates the law once."""
        psi, w, beta = inputs[0], inputs[1], inputs[2]
        key = (self.n, psi, w, beta, None if self._square else inputs[5])
        c = self._cache
        if c is not None and c[0] == key:
            return c[1], c[2], c[3]
        if self._square:
            p = self.params
            r = square_wave(ts, p.square_amplitude, p.square_period, self.t0)
        else:
            r = inputs[5]
        out, xdot = evaluate_outputs(self.x, psi, w, beta, r, self.params, ts >= self._enable_from)
        self._cache = (key, r, out, xdot)
        return r, out, xdot

    def _compute(self, ts, inputs):
        return self._evaluate(ts, inputs)[1]

    def _process(self, ts, inputs):
        r, out, xdot = self._evaluate(ts, inputs)
        self._cache = None
        if ts >= self._enable_from:
            p = self.params
            feedback_rates(self.x, xdot, inputs[1], out[1], out[0], inputs[3], inputs[4], p)
            new = advance(self.x, xdot, r, p, self._decay)
            if not math.isfinite(out[0] + sum(new)):
                bad = [n for n, v in zip(STATE_NAMES, new) if not math.isfinite(v)]
                raise DivergenceError(
                    f"the control law diverged at the sample t = {ts!r} s: u = {out[0]!r}"
                    + (f", non-finite states {', '.join(bad)}" if bad else "")
                )
            self.x = new
        return out

    def get_state(self):
        return dict(self.clock_state(), x=list(self.x))

    def set_state(self, state):
        x = [float(v) for v in state["x"]]
        if len(x) != len(STATE_NAMES):
            raise ParameterError(f"controller state has {len(x)} entries, expected {len(STATE_NAMES)}")
        self.set_clock_state(state)
        self.x = x
        self._cache = None
