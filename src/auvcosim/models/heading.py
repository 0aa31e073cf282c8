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

from .errors import require_all_finite, require_finite, require_range
from .integrators import rk4_integrate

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
    return scale * (
        0.55 * math.sin(0.01 * t)
        + 0.33 * math.sin(0.1 * t)
        + 0.25 * math.cos(0.02 * t)
        + 0.3 * math.sin(0.1 * t) * math.cos(0.2 * t)
    )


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
    """

    STATE_NAMES = ("psi", "w", "beta")

    def __init__(self, params=None, psi0=0.0, w0=0.0, beta0=0.0, substeps=1, t0=0.0):
        self.params = params if params is not None else HeadingParams()
        self.params.check()
        for name, value in (("psi0", psi0), ("w0", w0), ("beta0", beta0), ("t0", t0)):
            require_finite(name, value)
        require_range("n_substeps", substeps, low=1, high=100000)
        self.substeps = int(substeps)
        self.x = [float(psi0), float(w0), float(beta0)]
        self.t = float(t0)

    def outputs(self):
        """Outputs at the current time: psi, w, beta and the disturbance d(t) (no feedthrough)."""
        p = self.params
        d = disturbance(self.t, p.disturbance_scale) if p.disturbance else 0.0
        return {"psi": self.x[PSI], "w": self.x[W], "beta": self.x[BETA], "d": d}

    def step(self, t, h, delta_r, d_in):
        """Advance from ``t`` to ``t + h`` with inputs held; returns nothing."""
        if not h > 0.0:
            require_range("step size", h, low=0.0, low_open=True, unit="s")
        require_all_finite(("delta_r", "D"), (delta_r, d_in))
        self.x = rk4_integrate(rhs, t, self.x, (delta_r, d_in), self.params, h, self.substeps)
        self.t = t + h

    def get_state(self):
        return {"x": list(self.x), "t": self.t}

    def set_state(self, state):
        self.x = [float(v) for v in state["x"]]
        self.t = float(state["t"])
