"""Reduced heading (yaw) plant of Sections 2.2 and 5.

Equations (paper notes §1; paper eqs. (4)-(5), erratum: (4) reads psi_dot = omega_y)::

    psi_dot  = w                                       (4)
    w_dot    = c1*w + c2*beta + c3*delta_r + D         (5)  D = f + d(t)
    beta_dot = c4*w + c5*beta + c6*delta_r             (sideslip row from the v_z row of (3))

State ``x = [psi, w, beta]`` (rad, rad/s, rad); input ``u = [delta_r, D_in]`` (rad, rad/s^2).
The Section 5 disturbance d(t) is added to ``D_in`` when ``HeadingParams.disturbance`` is on.
Reading C (SI) is the default: c3 and c6 are the printed per-degree values times 180/pi.
"""

import math
from dataclasses import dataclass

from .errors import ParameterError, require_all_finite, require_finite, require_range

PSI, W, BETA = 0, 1, 2
DELTA_R, D_IN = 0, 1

DEG = math.pi / 180.0  # rad per degree


@dataclass(frozen=True)
class HeadingParams:
    """Coefficients of the reduced heading model (SI, reading C of paper notes §4 by default).

    c1 [1/s], c2 [1/s^2], c3 [1/s^2 per rad of rudder], c4 [1], c5 [1/s], c6 [1/s per rad].
    Sources: Section 5 printed values; c3, c6 times 180/pi (reading C).
    """

    c1: float = -4.695
    c2: float = 10.735
    c3: float = 1.8207 / DEG  # 104.32 1/s^2: Section 5, per degree -> per rad (reading C)
    c4: float = 0.2623
    c5: float = -1.274
    c6: float = -0.102 / DEG  # -5.844 1/s: Section 5, per degree -> per rad (reading C)
    disturbance: bool = False  # add the Section 5 d(t) to D
    disturbance_scale: float = 1.0  # d(t) multiplier: 1 (reading C, rad/s^2), pi/180 (reading U1)

    def check(self):
        """Raise ParameterError for a non-finite coefficient or a non-positive c3 (Assumption 2)."""
        for name in ("c1", "c2", "c4", "c5", "c6", "disturbance_scale"):
            require_finite(name, getattr(self, name))
        require_range("c3", self.c3, low=0.0, low_open=True, unit="1/s2")


def disturbance(t, scale=1.0):
    """Section 5 disturbance d(t) [rad/s^2 in reading C]::

    d(t) = 0.55 sin(0.01 t) + 0.33 sin(0.1 t) + 0.25 cos(0.02 t) + 0.3 sin(0.1 t) cos(0.2 t)
    """
    s01 = math.sin(0.1 * t)  # appears twice; one evaluation gives the same number
    return scale * (0.55 * math.sin(0.01 * t) + 0.33 * s01 + 0.25 * math.cos(0.02 * t) + 0.3 * s01 * math.cos(0.2 * t))


def rhs(t, x, u, p):
    """Right-hand side of (4)-(5) and the sideslip row; see module docstring."""
    w = x[W]
    beta = x[BETA]
    delta_r = u[DELTA_R]
    d_total = u[D_IN]
    if p.disturbance:
        d_total += disturbance(t, p.disturbance_scale)
    return [w, p.c1 * w + p.c2 * beta + p.c3 * delta_r + d_total, p.c4 * w + p.c5 * beta + p.c6 * delta_r]


def state_matrices(p):
    """(A, B) of the linear model x_dot = A x + B [delta_r, D] (lists of rows), for closed-form checks."""
    a = [[0.0, 1.0, 0.0], [0.0, p.c1, p.c2], [0.0, p.c4, p.c5]]
    b = [[0.0, 0.0], [p.c3, 1.0], [p.c6, 0.0]]
    return a, b


class HeadingPlant:
    """Stateful heading plant stepped in communication steps (the object an FMU wraps).

    Parameters
    ----------
    params : HeadingParams
    psi0, w0, beta0 : float
        Initial state (rad, rad/s, rad).
    substeps : int
        RK4 sub-steps per communication step (>= 1).

    ``step`` integrates (4)-(5) with the classical RK4 of :mod:`.integrators`, written out for
    the three states (no per-stage lists) with the same operations in the same order as
    ``rk4_step(rhs, ...)``, so the result is the same to the last bit. The disturbance d(t) is
    evaluated once per distinct stage time: RK4's two middle stages share t + h/2, and the end
    of a step is the start of the next whenever the two times are the same number.
    """

    STATE_NAMES = ("psi", "w", "beta")
    OUTPUT_NAMES = ("psi", "w", "beta", "d")
    STATE_SCHEMA = {"x": [float, 3], "t": float}

    def __init__(self, params=None, psi0=0.0, w0=0.0, beta0=0.0, substeps=1, t0=0.0):
        self.params = params if params is not None else HeadingParams()
        self.params.check()
        for name, value in (("psi0", psi0), ("w0", w0), ("beta0", beta0), ("t0", t0)):
            require_finite(name, value)
        require_range("n_substeps", substeps, low=1, high=100000)
        self.substeps = int(substeps)
        self.x = [float(psi0), float(w0), float(beta0)]
        self.t = float(t0)
        self._d_time = None  # the last time d(t) was evaluated at, and its value
        self._d_value = 0.0

    def _disturbance(self, t):
        """d(t) of the parameters' scale, remembered for the last time asked (an exact cache)."""
        if t != self._d_time:
            self._d_value = disturbance(t, self.params.disturbance_scale)
            self._d_time = t
        return self._d_value

    def disturbance_now(self):
        """The disturbance output d at the current time (0 when off) [rad/s^2]."""
        return self._disturbance(self.t) if self.params.disturbance else 0.0

    def outputs(self):
        """Outputs at the current time: psi, w, beta and the disturbance d(t) (no feedthrough)."""
        return {"psi": self.x[PSI], "w": self.x[W], "beta": self.x[BETA], "d": self.disturbance_now()}

    def step(self, t, h, delta_r, d_in):
        """Advance from ``t`` to ``t + h`` with inputs held; returns nothing."""
        if not h > 0.0:
            require_range("step size", h, low=0.0, low_open=True, unit="s")
        require_all_finite(("delta_r", "D"), (delta_r, d_in))
        self.advance(t, h, delta_r, d_in)

    def advance(self, t, h, delta_r, d_in):
        """:meth:`step` without checking ``h`` and the inputs (RK4, see the class docstring)."""
        p = self.params
        c1, c2, c4, c5 = p.c1, p.c2, p.c4, p.c5
        c3d = p.c3 * delta_r  # rudder terms of (5) and the sideslip row, constant over the step
        c6d = p.c6 * delta_r
        dist = self._disturbance if p.disturbance else None
        psi, w, beta = self.x
        n = self.substeps
        dt = h / n
        half = 0.5 * dt
        sixth = dt / 6.0
        for i in range(n):
            ts = t + i * dt
            if dist is None:
                d1 = d2 = d4 = d_in
            else:  # D = f + d(t), f = 0 in Section 5: eq. (5)
                d1 = d_in + dist(ts)
                d2 = d_in + dist(ts + half)
                d4 = d_in + dist(ts + dt)
            # k1 = rhs(ts, x): psi_dot = w (4), w_dot (5), beta_dot (sideslip row)
            w1 = c1 * w + c2 * beta + c3d + d1
            b1 = c4 * w + c5 * beta + c6d
            # k2 = rhs(ts + dt/2, x + dt/2 k1)
            wa, ba = w + half * w1, beta + half * b1
            w2 = c1 * wa + c2 * ba + c3d + d2
            b2 = c4 * wa + c5 * ba + c6d
            # k3 = rhs(ts + dt/2, x + dt/2 k2)
            wb, bb = w + half * w2, beta + half * b2
            w3 = c1 * wb + c2 * bb + c3d + d2
            b3 = c4 * wb + c5 * bb + c6d
            # k4 = rhs(ts + dt, x + dt k3)
            wc, bc = w + dt * w3, beta + dt * b3
            w4 = c1 * wc + c2 * bc + c3d + d4
            b4 = c4 * wc + c5 * bc + c6d
            # the psi stages of k1..k4 are w, wa, wb, wc
            psi = psi + sixth * (w + 2.0 * wa + 2.0 * wb + wc)
            w = w + sixth * (w1 + 2.0 * w2 + 2.0 * w3 + w4)
            beta = beta + sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        self.x = [psi, w, beta]
        self.t = t + h

    def get_state(self):
        return {"x": list(self.x), "t": self.t}

    def set_state(self, state):
        x = [float(v) for v in state["x"]]
        if len(x) != 3:
            raise ParameterError(f"heading plant state has {len(x)} entries, expected 3")
        self.x = x
        self.t = float(state["t"])
