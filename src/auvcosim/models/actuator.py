"""Rudder actuator: fin mixing, non-symmetric dead-zone, saturation, allocation, servo dynamics.

Per fin the servo chain is ``delta = sat(DZ(u))`` (paper notes §3):

Non-symmetric dead-zone, eqs. (20)-(22) as corrected in paper notes §3 / errata (22)::

    DZ(u) = m_r*(u - b_r)   if u >= b_r
          = 0               if -b_l < u < b_r
          = m_l*(u + b_l)   if u <= -b_l

Saturation, eq. (35): ``sat(v) = clip(v, -delta_max, +delta_max)``.

Fin layouts (equivalent deflections d = delta_d roll, e = delta_e pitch, r = delta_r yaw):

* ``LAYOUT_X`` (the missing eq. 48, paper notes §3). Fins numbered 1..4 at roll angles
  +45 deg (upper starboard), -45 deg... see the table in ``fmus/actuator/readme.md``::

      [d1 d2 d3 d4]' = M [d e r]',   M = [[1, 1,-1], [1, 1, 1], [1,-1, 1], [1,-1,-1]]
      M'M = 4 I,  M+ = M'/4

* ``LAYOUT_PLUS`` (cruciform, Section 5): fins 1, 2 are the upper and lower rudder, fins 3, 4
  the starboard and port elevator; roll is commanded differentially::

      d1 = r + d,  d2 = r - d,  d3 = e + d,  d4 = e - d
      r = (d1 + d2)/2,  e = (d3 + d4)/2,  d = (d1 - d2 + d3 - d4)/4   (the pseudo-inverse)

  With d = 0 each rudder fin sees delta_r alone, which is the Section 5 actuator.

Allocation of the four fin commands ``f = M u``:

* ``ALLOC_CLIP``: each fin is saturated on its own (the mechanical stop); with shared fins this
  distorts the direction of the equivalent command.
* ``ALLOC_SCALE``: one common factor ``0 < s <= 1`` scales all four fin commands so that no fin
  goes past the command at which its dead-zone output reaches the stop
  (``b_r + delta_max/m_r`` upwards, ``-(b_l + delta_max/m_l)`` downwards); the direction of the
  fin-command vector, hence of the equivalent command, is kept.

Saturation deficit for anti-windup, per equivalent channel: ``du = M+ (delta - DZ(f))``, i.e. what
the stop (and the scaling) removed from the dead-zone output, expressed in the equivalent
channels; the dead-zone itself is not counted (the observer of (26)-(30) handles it).

Optional servo dynamics per fin, both off by default: a first-order lag with time constant
``tau_servo`` (exact discretisation over each communication step) and a rate limit
``rate_max`` (rad/s) applied to each step's change.
"""

import math
from dataclasses import dataclass

from .errors import ParameterError, require_all_finite, require_choice, require_range

DEG = math.pi / 180.0

LAYOUT_PLUS = 0
LAYOUT_X = 1
LAYOUTS = {LAYOUT_PLUS: "'+' cruciform: rudder pair and elevator pair", LAYOUT_X: "'x': four fins at 45 deg"}

ALLOC_CLIP = 0
ALLOC_SCALE = 1
ALLOCATIONS = {ALLOC_CLIP: "per-fin clipping", ALLOC_SCALE: "one common scale factor (keeps direction)"}

# paper notes §3: X-fin mixing matrix M (rows: fins 1..4; columns: d, e, r).
M_X = ((1.0, 1.0, -1.0), (1.0, 1.0, 1.0), (1.0, -1.0, 1.0), (1.0, -1.0, -1.0))
# Cruciform layout: rows fins 1..4 (upper rudder, lower rudder, starboard elevator, port elevator).
M_PLUS = ((1.0, 0.0, 1.0), (-1.0, 0.0, 1.0), (1.0, 1.0, 0.0), (-1.0, 1.0, 0.0))
# Pseudo-inverses (M'M)^-1 M' (rows: d, e, r; columns: fins 1..4).
M_X_PINV = tuple(tuple(M_X[j][i] / 4.0 for j in range(4)) for i in range(3))
M_PLUS_PINV = ((0.25, -0.25, 0.25, -0.25), (0.0, 0.0, 0.5, 0.5), (0.5, 0.5, 0.0, 0.0))


def mixing_matrix(layout):
    """(M, M+) for a layout, as tuples of rows."""
    require_choice("layout", layout, LAYOUTS)
    return (M_X, M_X_PINV) if layout == LAYOUT_X else (M_PLUS, M_PLUS_PINV)


def matvec(m, v):
    """Plain matrix-vector product for tuples of rows, summed left to right from 0.0 (not with
    ``sum()``, whose float rounding changed in CPython 3.12: results must not depend on the
    interpreter)."""
    out = []
    for row in m:
        acc = 0.0
        for a, b in zip(row, v):
            acc = acc + a * b
        out.append(acc)
    return out


def dead_zone(u, m_l, m_r, b_l, b_r):
    """Non-symmetric dead-zone DZ(u), eqs. (20)-(22) corrected (paper notes §3). Angles in rad."""
    if u >= b_r:
        return m_r * (u - b_r)
    if u <= -b_l:
        return m_l * (u + b_l)
    return 0.0


def dead_zone_sigma(u, m_l, m_r, b_l, b_r):
    """The disturbance-like term of (21)-(22): DZ(u) = m(u)*u + sigma(u) (paper notes §3)."""
    m = m_r if u > 0.0 else m_l
    return dead_zone(u, m_l, m_r, b_l, b_r) - m * u


def saturate(v, limit):
    """Saturation (35): clip ``v`` to ``[-limit, +limit]``."""
    if v > limit:
        return limit
    if v < -limit:
        return -limit
    return v


@dataclass(frozen=True)
class ActuatorParams:
    """Servo and fin parameters (SI). Defaults: Section 5 values (paper notes §3), '+' layout.

    m_l, m_r [1]: dead-zone slopes left/right (Section 5: 0.3, 0.12).
    b_l, b_r [rad]: dead-zone widths (Section 5: 1.3 deg, 1 deg).
    delta_max [rad]: mechanical stop (Section 5, eq. 35: 12 deg).
    tau_servo [s]: first-order servo lag, 0 = off (assumed default: off).
    rate_max [rad/s]: fin rate limit, 0 = off (assumed default: off).
    """

    layout: int = LAYOUT_PLUS
    allocation: int = ALLOC_CLIP
    m_l: float = 0.3
    m_r: float = 0.12
    b_l: float = 1.3 * DEG
    b_r: float = 1.0 * DEG
    delta_max: float = 12.0 * DEG
    tau_servo: float = 0.0
    rate_max: float = 0.0

    def check(self):
        require_choice("layout", self.layout, LAYOUTS)
        require_choice("allocation", self.allocation, ALLOCATIONS)
        require_range("m_l", self.m_l, low=0.0, low_open=True)
        require_range("m_r", self.m_r, low=0.0, low_open=True)
        require_range("b_l", self.b_l, low=0.0, high=math.pi / 2, unit="rad")
        require_range("b_r", self.b_r, low=0.0, high=math.pi / 2, unit="rad")
        require_range("delta_max", self.delta_max, low=0.0, high=math.pi / 2, low_open=True, unit="rad")
        require_range("tau_servo", self.tau_servo, low=0.0, unit="s")
        require_range("rate_max", self.rate_max, low=0.0, unit="rad/s")


def static_fins(p, d, e, r, m=None):
    """The static servo chain for all fins: returns (delta_fins, dz_fins).

    ``dz_fins`` is DZ(f) without stop or scaling, ``delta_fins`` what the fins deliver.
    ``m`` is the layout's mixing matrix (looked up when not given).
    """
    if m is None:
        m, _ = mixing_matrix(p.layout)
    f = [row[0] * d + row[1] * e + row[2] * r for row in m]
    dz = [dead_zone(fi, p.m_l, p.m_r, p.b_l, p.b_r) for fi in f]
    if p.allocation == ALLOC_SCALE:
        up = p.b_r + p.delta_max / p.m_r  # command at which DZ reaches +delta_max
        down = p.b_l + p.delta_max / p.m_l  # |command| at which DZ reaches -delta_max
        s = 1.0
        for fi in f:
            if fi > up:
                s = min(s, up / fi)
            elif fi < -down:
                s = min(s, down / -fi)
        fs = [s * fi for fi in f]
        delta = [saturate(dead_zone(fi, p.m_l, p.m_r, p.b_l, p.b_r), p.delta_max) for fi in fs]
    else:
        delta = [saturate(v, p.delta_max) for v in dz]
    return delta, dz


class Actuator:
    """Stateful actuator (the object the RudderActuator FMU wraps).

    Inputs: commanded equivalent deflections (delta_r, delta_e, delta_d) in rad.
    Outputs (:attr:`OUTPUT_NAMES`): ``fin1..fin4`` (rad), realised ``delta_r, delta_e, delta_d``
    (rad) and the saturation deficits ``du_r, du_e, du_d`` (rad).

    With servo dynamics off (default) the outputs are a static function of the current inputs
    (direct feedthrough). With ``tau_servo > 0`` or ``rate_max > 0`` the fin angles are states
    that follow the static target over each communication step (no feedthrough).

    :meth:`output_values` is the static servo chain of :func:`static_fins` and the pseudo-inverse
    written out for four fins (the same operations in the same order, hence the same numbers,
    without per-fin function calls and lists).
    """

    OUTPUT_NAMES = ("fin1", "fin2", "fin3", "fin4", "delta_r", "delta_e", "delta_d", "du_r", "du_e", "du_d")
    STATE_SCHEMA = {"fins": [float, 4]}

    def __init__(self, params=None):
        self.params = params if params is not None else ActuatorParams()
        self.params.check()
        p = self.params
        self.dynamic = p.tau_servo > 0.0 or p.rate_max > 0.0
        self.fins = [0.0, 0.0, 0.0, 0.0]  # servo states (used when dynamic)
        self._m, self._pinv = mixing_matrix(p.layout)
        self._flat_m = tuple(a for row in self._m for a in row)
        self._flat_pinv = tuple(a for row in self._pinv for a in row)
        self._clip = p.allocation == ALLOC_CLIP

    def output_values(self, cmd_r, cmd_e, cmd_d):
        """All outputs at the current time for the current commands, as a list in OUTPUT_NAMES order."""
        if not self._clip:
            target, dz = static_fins(self.params, cmd_d, cmd_e, cmd_r, self._m)
            t1, t2, t3, t4 = target
            z1, z2, z3, z4 = dz
        else:
            p = self.params
            m_l, m_r, b_r, lim = p.m_l, p.m_r, p.b_r, p.delta_max
            nb_l, nlim = -p.b_l, -lim
            b_l = p.b_l
            a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12 = self._flat_m
            # fin commands f = M [d, e, r]' (paper notes §3)
            f1 = a1 * cmd_d + a2 * cmd_e + a3 * cmd_r
            f2 = a4 * cmd_d + a5 * cmd_e + a6 * cmd_r
            f3 = a7 * cmd_d + a8 * cmd_e + a9 * cmd_r
            f4 = a10 * cmd_d + a11 * cmd_e + a12 * cmd_r
            # dead-zone (20)-(22) corrected, per fin
            z1 = m_r * (f1 - b_r) if f1 >= b_r else (m_l * (f1 + b_l) if f1 <= nb_l else 0.0)
            z2 = m_r * (f2 - b_r) if f2 >= b_r else (m_l * (f2 + b_l) if f2 <= nb_l else 0.0)
            z3 = m_r * (f3 - b_r) if f3 >= b_r else (m_l * (f3 + b_l) if f3 <= nb_l else 0.0)
            z4 = m_r * (f4 - b_r) if f4 >= b_r else (m_l * (f4 + b_l) if f4 <= nb_l else 0.0)
            # saturation (35), per fin
            t1 = lim if z1 > lim else (nlim if z1 < nlim else z1)
            t2 = lim if z2 > lim else (nlim if z2 < nlim else z2)
            t3 = lim if z3 > lim else (nlim if z3 < nlim else z3)
            t4 = lim if z4 > lim else (nlim if z4 < nlim else z4)
        if self.dynamic:
            t1, t2, t3, t4 = self.fins
        q1, q2, q3, q4, q5, q6, q7, q8, q9, q10, q11, q12 = self._flat_pinv
        # equivalent deflections M+ delta and deficits M+ (delta - DZ(f)) (rows: d, e, r)
        e1, e2, e3, e4 = t1 - z1, t2 - z2, t3 - z3, t4 - z4
        return [
            t1,
            t2,
            t3,
            t4,
            0.0 + q9 * t1 + q10 * t2 + q11 * t3 + q12 * t4,
            0.0 + q5 * t1 + q6 * t2 + q7 * t3 + q8 * t4,
            0.0 + q1 * t1 + q2 * t2 + q3 * t3 + q4 * t4,
            0.0 + q9 * e1 + q10 * e2 + q11 * e3 + q12 * e4,
            0.0 + q5 * e1 + q6 * e2 + q7 * e3 + q8 * e4,
            0.0 + q1 * e1 + q2 * e2 + q3 * e3 + q4 * e4,
        ]

    def outputs(self, cmd_r, cmd_e, cmd_d):
        """All outputs at the current time for the current commanded inputs, as a dict."""
        return dict(zip(self.OUTPUT_NAMES, self.output_values(cmd_r, cmd_e, cmd_d)))

    def initialize(self, cmd_r, cmd_e, cmd_d):
        """Start the servo states at the static target of the initial command."""
        self.fins, _ = static_fins(self.params, cmd_d, cmd_e, cmd_r, self._m)

    def step(self, t, h, cmd_r, cmd_e, cmd_d):
        """Advance the servo states over [t, t+h] with the commands held."""
        if not h > 0.0:
            require_range("step size", h, low=0.0, low_open=True, unit="s")
        require_all_finite(("delta_r_cmd", "delta_e_cmd", "delta_d_cmd"), (cmd_r, cmd_e, cmd_d))
        self.advance(t, h, cmd_r, cmd_e, cmd_d)

    def advance(self, t, h, cmd_r, cmd_e, cmd_d):
        """:meth:`step` without checking ``h`` and the commands."""
        if not self.dynamic:
            return
        p = self.params
        target, _ = static_fins(p, cmd_d, cmd_e, cmd_r, self._m)
        a = math.exp(-h / p.tau_servo) if p.tau_servo > 0.0 else 0.0
        for i in range(4):
            new = target[i] + (self.fins[i] - target[i]) * a
            if p.rate_max > 0.0:
                step_max = p.rate_max * h
                new = self.fins[i] + saturate(new - self.fins[i], step_max)
            self.fins[i] = new

    def get_state(self):
        return {"fins": list(self.fins)}

    def set_state(self, state):
        fins = [float(v) for v in state["fins"]]
        if len(fins) != 4:
            raise ParameterError(f"actuator state has {len(fins)} fins, expected 4")
        self.fins = fins
