"""Parameters of the paper's 6-DOF AUV plant (Section 2.1, eqs. (1)-(3); Section 6, Table 1).

One frozen dataclass, :class:`SixDofParams`, holds every value the model uses, in SI units.
:data:`SIXDOF_UNITS` gives the unit and :data:`SIXDOF_SOURCES` the basis of each field
("Table 1", "paper notes §6: assumed because ...", "derived from c1 of Section 5 at V_REF (reading C)").
``docs/sixdof-parameters.md`` explains the choices at length.

Sign conventions (see :mod:`.sixdof`): body frame x forward, y up, z starboard (right-handed);
Table 1 coefficients keep their printed signs; hydrodynamic forces and moments enter eq. (3) as
``+ 0.5*rho*v^2*S*C`` and ``+ 0.5*rho*v^2*S*L*m`` (rates made dimensionless as omega*L/v).

The module also derives the reduced heading and pitch models of Sections 2.2 and 5 (paper notes §1)
from these parameters by linearising eq. (3) about straight level cruise:
:func:`reduced_yaw` and :func:`reduced_pitch`.

Standard library only (bundled into an FMU that runs in a bare CPython 3.9+).
"""

import math
from dataclasses import dataclass, fields

from .errors import ParameterError

# ---------------------------------------------------------------------------------------------
# Constants the defaults are derived from (each with unit and source)
# ---------------------------------------------------------------------------------------------

V_REF = 7.0
"""m/s. Speed at which the defaults reproduce the Section 5 reduced model (reading C, paper notes §4:
the implied vehicle moves at about 7 m/s). Used only to derive default coefficients."""

SECTION5_YAW = {
    "c1": -4.695,
    "c2": 10.735,
    "c3": 1.8207 * 180.0 / math.pi,
    "c4": 0.2623,
    "c5": -1.274,
    "c6": -0.102 * 180.0 / math.pi,
}
"""Section 5 nominal reduced yaw model in SI, reading C (paper notes §1 and §4): c1 [1/s], c2 [1/s^2],
c3 [1/s^2 per rad], c4 [-], c5 [1/s], c6 [1/s per rad]."""

LAMB_K1 = 0.0205
"""-. Lamb's longitudinal added-mass factor for a prolate body with L/D = 10 (paper notes §6)."""
LAMB_K2 = 0.961
"""-. Lamb's transverse added-mass factor for L/D = 10 (paper notes §6)."""
LAMB_KPRIME = 0.885
"""-. Lamb's rotational added-inertia factor for L/D = 10 (paper notes §6)."""

_L = 2.015  # m, Section 6 (length 2015 mm)
_D = 0.2  # m, Section 6 (diameter 200 mm)
_RHO = 1025.0  # kg/m^3, sea water (see SIXDOF_SOURCES["rho"])
_RHO_V = _RHO * math.pi * _D**2 / 4.0 * _L  # 64.89 kg, fluid in the L x D cylinder
_RHO_I = _RHO_V * (_L**2 / 12.0 + _D**2 / 16.0)  # 22.12 kg m^2, its transverse inertia


@dataclass(frozen=True)
class SixDofParams:
    """Every parameter of the 6-DOF plant (SI). Units in :data:`SIXDOF_UNITS`, basis in
    :data:`SIXDOF_SOURCES`.

    Naming follows the paper: ``C_y_alpha`` is C_y^alpha, ``m_z_omega_z`` is m_z^omega_z (per
    dimensionless rate omega*L/v), ``lambda26`` is lambda_26, ``delta_G`` is DeltaG = G - B.

    Examples
    --------
    >>> p = SixDofParams()
    >>> round(p.S, 5), p.delta_G
    (0.03142, 102.0)
    >>> import dataclasses
    >>> neutral = dataclasses.replace(p, delta_G=0.0)   # neutrally buoyant variant
    """

    # --- environment -----------------------------------------------------------------------
    rho: float = _RHO
    g: float = 9.81
    # --- geometry (Section 6) --------------------------------------------------------------
    L: float = _L
    D: float = _D
    # --- mass, inertia, CG ------------------------------------------------------------------
    m: float = 51.6
    J_x: float = 0.56
    J_y: float = 23.8
    J_z: float = 23.8
    x_c: float = 0.0
    y_c: float = -0.015
    z_c: float = 0.0
    delta_G: float = 102.0
    # --- added masses (Lamb's factors, paper notes §6) ---------------------------------------------
    lambda11: float = round(LAMB_K1 * _RHO_V, 2)  # 1.33 kg
    lambda22: float = round(LAMB_K2 * _RHO_V, 1)  # 62.4 kg
    lambda33: float = round(LAMB_K2 * _RHO_V, 1)  # 62.4 kg
    lambda44: float = 0.0
    lambda55: float = round(LAMB_KPRIME * _RHO_I, 1)  # 19.6 kg m^2
    lambda66: float = round(LAMB_KPRIME * _RHO_I, 1)  # 19.6 kg m^2
    lambda26: float = 0.0
    lambda35: float = 0.0
    # --- propulsion -------------------------------------------------------------------------
    thrust_default: float = 540.0
    M_xp: float = 0.0
    # --- axial force (Table 1) --------------------------------------------------------------
    C_xs: float = -0.45
    # --- normal force, vertical plane (Table 1) ---------------------------------------------
    C_y_alpha: float = 1.98
    C_y_delta_e: float = 4.62
    C_y_omega_z: float = 0.67
    # --- lateral force, horizontal plane (Table 1) ------------------------------------------
    C_z_beta: float = -1.92
    C_z_delta_r: float = -5.89
    C_z_omega_y: float = -0.67
    # --- roll moment (Table 1 unless noted) -------------------------------------------------
    m_x_beta: float = -0.01
    m_x_delta_r: float = 0.0
    m_x_delta_d: float = -0.04
    m_x_omega_x: float = -0.15
    m_x_omega_y: float = 0.002
    # --- yaw moment (assumed / derived: Table 1's m_y^beta = -0.01 is replaced) -------------
    m_y_beta: float = 0.31
    m_y_delta_r: float = 2.85
    m_y_omega_x: float = 0.0
    m_y_omega_y: float = -0.445
    # --- pitch moment (m_z^alpha from Table 1, the rest assumed / derived) ------------------
    m_z_alpha: float = 0.31
    m_z_delta_e: float = 2.24
    m_z_omega_z: float = -0.445

    @property
    def S(self):
        """Maximum cross-section pi*D^2/4 [m^2] (Section 2.1: reference area of eq. (3))."""
        return math.pi * self.D**2 / 4.0

    @property
    def G(self):
        """Weight m*g [N] (acts at the CG; eq. (3) restoring moments)."""
        return self.m * self.g

    def problems(self):
        """List of problems (empty when the set is usable); each names field, value and range."""
        return validate_params(self)

    def check(self):
        """Raise :class:`SixDofParameterError` (a ValueError) listing every problem, if any."""
        found = validate_params(self)
        if found:
            raise SixDofParameterError("SixDofParams: " + "; ".join(found))


class SixDofParameterError(ParameterError):
    """A 6-DOF parameter outside its allowed range (a ParameterError, hence a ValueError)."""


SIXDOF_UNITS: dict[str, str] = {
    "rho": "kg/m^3",
    "g": "m/s^2",
    "L": "m",
    "D": "m",
    "m": "kg",
    "J_x": "kg m^2",
    "J_y": "kg m^2",
    "J_z": "kg m^2",
    "x_c": "m",
    "y_c": "m",
    "z_c": "m",
    "delta_G": "N",
    "lambda11": "kg",
    "lambda22": "kg",
    "lambda33": "kg",
    "lambda44": "kg m^2",
    "lambda55": "kg m^2",
    "lambda66": "kg m^2",
    "lambda26": "kg m",
    "lambda35": "kg m",
    "thrust_default": "N",
    "M_xp": "N m",
    "C_xs": "1",
    "C_y_alpha": "1/rad",
    "C_y_delta_e": "1/rad",
    "C_y_omega_z": "1",
    "C_z_beta": "1/rad",
    "C_z_delta_r": "1/rad",
    "C_z_omega_y": "1",
    "m_x_beta": "1/rad",
    "m_x_delta_r": "1/rad",
    "m_x_delta_d": "1/rad",
    "m_x_omega_x": "1",
    "m_x_omega_y": "1",
    "m_y_beta": "1/rad",
    "m_y_delta_r": "1/rad",
    "m_y_omega_x": "1",
    "m_y_omega_y": "1",
    "m_z_alpha": "1/rad",
    "m_z_delta_e": "1/rad",
    "m_z_omega_z": "1",
}
"""Unit of every field of :class:`SixDofParams` (rate coefficients are per omega*L/v)."""

SIXDOF_SOURCES: dict[str, str] = {
    "rho": "assumed: sea water (paper notes §6 and the reading-C vehicle of paper notes §4 are sized with 1025); "
    "fresh water (1000) lowers every hydrodynamic term and added mass by 2.4 %",
    "g": "standard gravity, rounded",
    "L": "Section 6: length 2015 mm",
    "D": "Section 6: diameter 200 mm (S = pi*D^2/4 = 0.0314 m^2, paper notes §6)",
    "m": "derived from c4 of Section 5 (reading C): c4 = (m + 0.5*rho*S*L*C_z^omega_y)/(m + lambda33) "
    "= 0.2623 with Table 1 C_z^omega_y and Lamb's lambda33 gives 51.6 kg (paper notes §6: about 51 kg)",
    "J_x": "Table 1 (rigid-body roll moment of inertia; paper notes §7: not an added inertia)",
    "J_y": "Table 1 (rigid-body yaw moment of inertia)",
    "J_z": "Table 1 (rigid-body pitch moment of inertia)",
    "x_c": "paper notes §6: assumed 0 (CG and CB at the same station)",
    "y_c": "paper notes §6: assumed CG 1.5 cm below CB (middle of the 1-2 cm range); gives the "
    "roll/pitch restoring moments of eq. (3)",
    "z_c": "paper notes §6: assumed 0 (no lateral CG offset)",
    "delta_G": "Table 1: net weight G - B (positive: the vehicle is heavy and sinks at rest)",
    "lambda11": "paper notes §6: Lamb's k1 = 0.0205 times rho*pi*D^2/4*L (fluid in the L x D cylinder)",
    "lambda22": "paper notes §6: Lamb's k2 = 0.961 times rho*pi*D^2/4*L; "
    "also fits c4 and c6 of Section 5 at V_REF (see m)",
    "lambda33": "paper notes §6: = lambda22 (body of revolution)",
    "lambda44": "paper notes §6: assumed 0 (Lamb gives none for a body of revolution; fins neglected; "
    "the ECA A9 analog has 0.4)",
    "lambda55": "paper notes §6: Lamb's k' = 0.885 times the transverse inertia of the cylinder's fluid "
    "rho*V*(L^2/12 + D^2/16)",
    "lambda66": "paper notes §6: = lambda55 (body of revolution)",
    "lambda26": "assumed 0: origin at CB, taken as the centroid of the added-mass distribution "
    "(fore-aft symmetric hull); the model keeps the coupling if set",
    "lambda35": "assumed 0 (as lambda26; for a body of revolution lambda35 = -lambda26)",
    "thrust_default": "Table 1: T = 540 N (default of the thrust input)",
    "M_xp": "assumed 0: propeller reaction torque Delta M_xp of eq. (3) is not given",
    "C_xs": "Table 1 (-0.45, printed as C_XS^alpha): signed axial-force coefficient, the drag "
    "enters as +0.5*rho*v*v_x*S*C_xs (eq. (3) prints -C_xs: the sign is applied once)",
    "C_y_alpha": "Table 1",
    "C_y_delta_e": "Table 1",
    "C_y_omega_z": "Table 1",
    "C_z_beta": "Table 1",
    "C_z_delta_r": "Table 1",
    "C_z_omega_y": "Table 1",
    "m_x_beta": "Table 1",
    "m_x_delta_r": "assumed 0: with X fins the equivalent yaw deflection produces no roll "
    "moment by symmetry; not in Table 1",
    "m_x_delta_d": "Table 1 (negative: a positive delta_d rolls to port, see sixdof module)",
    "m_x_omega_x": "Table 1",
    "m_x_omega_y": "Table 1",
    "m_y_beta": "paper notes §6: printed -0.01 judged wrong (it repeats m_x^beta); axisymmetry gives "
    "m_y^beta = m_z^alpha = 0.31 in this frame, as C_z^beta = -1.92 ~ -C_y^alpha and "
    "C_z^omega_y = -C_y^omega_z; Section 5's c2 > 0 requires m_y^beta > 0",
    "m_y_delta_r": "derived from c3 of Section 5 (reading C) at V_REF: "
    "c3*(J_y + lambda55)/(0.5*rho*V_REF^2*S*L) = 2.85; lever arm "
    "m_y^delta_r/|C_z^delta_r| = 0.484 L (paper notes §4: about half the length)",
    "m_y_omega_x": "assumed 0: not in Table 1, not in the reduced model",
    "m_y_omega_y": "derived from c1 of Section 5 (reading C) at V_REF: "
    "c1*(J_y + lambda55)/(0.5*rho*V_REF*S*L^2) = -0.445",
    "m_z_alpha": "Table 1",
    "m_z_delta_e": "assumed: same fin lever arm as the rudder, 0.484 L * C_y^delta_e = 2.24 "
    "(positive: a positive delta_e pitches the bow up)",
    "m_z_omega_z": "assumed: = m_y^omega_y (axisymmetric hull and X fins)",
}
"""Basis of every field of :class:`SixDofParams`."""


_POSITIVE = ("rho", "g", "L", "D", "m", "J_x", "J_y", "J_z")
_NON_NEGATIVE = ("lambda11", "lambda22", "lambda33", "lambda44", "lambda55", "lambda66")


def validate_params(p):
    """Problems of a :class:`SixDofParams` as a list of messages (empty when usable).

    Checks: every field finite; rho, g, L, D, m and J positive; diagonal added masses
    non-negative; both coupled mass blocks of eq. (3) positive definite.
    """
    found: list[str] = []
    for f in fields(p):
        value = getattr(p, f.name)
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            found.append(f"{f.name} = {value!r} {SIXDOF_UNITS[f.name]} must be a finite real number")
    if found:
        return found
    for name in _POSITIVE:
        if getattr(p, name) <= 0.0:
            found.append(f"{name} = {getattr(p, name)!r} {SIXDOF_UNITS[name]} is out of range: allowed (0, +inf)")
    for name in _NON_NEGATIVE:
        if getattr(p, name) < 0.0:
            found.append(f"{name} = {getattr(p, name)!r} {SIXDOF_UNITS[name]} is out of range: allowed [0, +inf)")
    if found:
        return found
    a11, a12, a22 = mass_block_vertical(p)
    if a11 * a22 - a12 * a12 <= 0.0:
        found.append(
            f"m*x_c + lambda26 = {a12!r} kg m makes the (v_y, omega_z) mass matrix "
            f"singular: allowed |m*x_c + lambda26| < {math.sqrt(a11 * a22)!r}"
        )
    b11, b12, b22 = mass_block_horizontal(p)
    if b11 * b22 - b12 * b12 <= 0.0:
        found.append(
            f"m*x_c - lambda35 = {-b12!r} kg m makes the (v_z, omega_y) mass matrix "
            f"singular: allowed |m*x_c - lambda35| < {math.sqrt(b11 * b22)!r}"
        )
    return found


def mass_block_vertical(p):
    """Entries (a11, a12, a22) of the symmetric (v_y, omega_z) mass matrix of eq. (3)::

    [m + lambda22        m*x_c + lambda26] [v_y_dot    ]
    [m*x_c + lambda26    J_z + lambda66  ] [omega_z_dot]
    """
    return p.m + p.lambda22, p.m * p.x_c + p.lambda26, p.J_z + p.lambda66


def mass_block_horizontal(p):
    """Entries (b11, b12, b22) of the symmetric (v_z, omega_y) mass matrix of eq. (3)::

    [m + lambda33          -(m*x_c - lambda35)] [v_z_dot    ]
    [-(m*x_c - lambda35)    J_y + lambda55    ] [omega_y_dot]
    """
    return p.m + p.lambda33, -(p.m * p.x_c - p.lambda35), p.J_y + p.lambda55


def cruise_speed(p, thrust=None):
    """Thrust-drag balance speed v* = sqrt(2*T/(rho*S*|C_xs|)) [m/s] of the surge row of eq. (3).

    ``thrust`` [N] defaults to ``p.thrust_default`` (540 N: v* = 8.63 m/s).
    """
    t = p.thrust_default if thrust is None else thrust
    if t < 0.0:
        raise SixDofParameterError(f"thrust = {t!r} N is out of range: allowed [0, +inf) N")
    if p.C_xs >= 0.0:
        raise SixDofParameterError(
            f"C_xs = {p.C_xs!r} is out of range: allowed (-inf, 0) "
            "(a signed axial-force coefficient, negative for drag)"
        )
    return math.sqrt(2.0 * t / (p.rho * p.S * -p.C_xs))


# ---------------------------------------------------------------------------------------------
# Reduced models (Sections 2.2 and 5, paper notes §1) from the linearised eq. (3)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ReducedPlane:
    """Reduced attitude model of one plane, linearised about straight level cruise at ``v``.

    Yaw (paper notes §1, eqs. (4)-(5))::

        psi_dot  = w                      w = omega_y
        w_dot    = c1*w + c2*beta  + c3*delta_r + f1
        beta_dot = c4*w + c5*beta  + c6*delta_r + f2

    Pitch (same pattern, "pitch analogue")::

        theta_dot = w                     w = omega_z
        w_dot     = c1*w + c2*alpha + c3*delta_e + g1*theta + f1
        alpha_dot = c4*w + c5*alpha + c6*delta_e + g2*theta + f2

    c1 [1/s], c2 [1/s^2], c3 [1/s^2 per rad], c4 [-], c5 [1/s], c6 [1/s per rad],
    g1 [1/s^2] (restoring moment of the CG below the CB), g2 [1/s], f1 [rad/s^2] and f2 [rad/s]
    the constant terms at the linearisation point (net weight DeltaG; zero in yaw).
    ``v`` [m/s] is the speed it was derived at.
    """

    v: float
    c1: float
    c2: float
    c3: float
    c4: float
    c5: float
    c6: float
    g1: float = 0.0
    g2: float = 0.0
    f1: float = 0.0
    f2: float = 0.0

    def as_dict(self):
        """Fields as a plain dict."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _solve2(a11, a12, a22, r1, r2):
    """Solve the symmetric 2x2 system [[a11, a12], [a12, a22]] [y1, y2] = [r1, r2] (Cramer)."""
    det = a11 * a22 - a12 * a12
    return (a22 * r1 - a12 * r2) / det, (a11 * r2 - a12 * r1) / det


def reduced_yaw(p, v):
    """Reduced yaw model (c1..c6 of paper notes §1) of eq. (3) linearised about straight level cruise.

    The linearisation point is x = (v, 0, 0) body velocity, zero rates and angles, zero fins;
    beta ~ v_z/v. With the (v_z, omega_y) mass block M of :func:`mass_block_horizontal`::

        M [v_z_dot, omega_y_dot]' = [dF_z, dM_y]  per unit v_z, omega_y, delta_r
        c1 = d(omega_y_dot)/d(omega_y)      c2 = v * d(omega_y_dot)/d(v_z)
        c3 = d(omega_y_dot)/d(delta_r)
        c4 = d(v_z_dot)/d(omega_y) / v      c5 = d(v_z_dot)/d(v_z)
        c6 = d(v_z_dot)/d(delta_r) / v

    With x_c = lambda35 = 0 these reduce to c1 = 0.5*rho*v*S*L^2*m_y^omega_y/(J_y + lambda55),
    c2 = 0.5*rho*v^2*S*L*m_y^beta/(J_y + lambda55), c3 = 0.5*rho*v^2*S*L*m_y^delta_r/(J_y + lambda55),
    c4 = (m + 0.5*rho*S*L*C_z^omega_y)/(m + lambda33), c5 = 0.5*rho*v*S*C_z^beta/(m + lambda33),
    c6 = 0.5*rho*v*S*C_z^delta_r/(m + lambda33).

    Parameters
    ----------
    p : SixDofParams
    v : float
        Cruise speed [m/s], > 0.

    Examples
    --------
    >>> y = reduced_yaw(SixDofParams(), V_REF)
    >>> round(y.c1, 2), round(y.c3, 1), round(y.c4, 3)
    (-4.69, 104.4, 0.262)
    """
    if not v > 0.0:
        raise SixDofParameterError(f"v = {v!r} m/s is out of range: allowed (0, +inf) m/s")
    q_s = 0.5 * p.rho * v * v * p.S  # N per unit coefficient
    r_s = 0.5 * p.rho * v * p.S * p.L  # N s per unit rate coefficient (omega*L/v)
    b11, b12, b22 = mass_block_horizontal(p)
    # partial derivatives of (F_z, M_y) of eq. (3)
    fz_vz = q_s * p.C_z_beta / v
    fz_wy = p.m * v + r_s * p.C_z_omega_y
    fz_dr = q_s * p.C_z_delta_r
    my_vz = q_s * p.L * p.m_y_beta / v
    my_wy = -p.m * v * p.x_c + r_s * p.L * p.m_y_omega_y
    my_dr = q_s * p.L * p.m_y_delta_r
    vz_vz, wy_vz = _solve2(b11, b12, b22, fz_vz, my_vz)
    vz_wy, wy_wy = _solve2(b11, b12, b22, fz_wy, my_wy)
    vz_dr, wy_dr = _solve2(b11, b12, b22, fz_dr, my_dr)
    return ReducedPlane(v=v, c1=wy_wy, c2=v * wy_vz, c3=wy_dr, c4=vz_wy / v, c5=vz_vz, c6=vz_dr / v)


def reduced_pitch(p, v):
    """Pitch analogue of :func:`reduced_yaw`: eq. (3) linearised about straight level cruise.

    State (theta, omega_z, alpha), alpha ~ -v_y/v. With the (v_y, omega_z) mass block M of
    :func:`mass_block_vertical`::

        c1 = d(omega_z_dot)/d(omega_z)      c2 = -v * d(omega_z_dot)/d(v_y)
        c3 = d(omega_z_dot)/d(delta_e)      g1 = d(omega_z_dot)/d(theta)
        c4 = -d(v_y_dot)/d(omega_z) / v     c5 = d(v_y_dot)/d(v_y)
        c6 = -d(v_y_dot)/d(delta_e) / v     g2 = -d(v_y_dot)/d(theta) / v
        f1 = omega_z_dot and f2 = -v_y_dot / v at the linearisation point (net weight DeltaG)

    With x_c = lambda26 = 0: c4 = (m - 0.5*rho*S*L*C_y^omega_z)/(m + lambda22),
    c5 = -0.5*rho*v*S*C_y^alpha/(m + lambda22), c6 = -0.5*rho*v*S*C_y^delta_e/(m + lambda22),
    g1 = G*y_c/(J_z + lambda66) (negative: restoring), f2 = DeltaG/((m + lambda22)*v).
    """
    if not v > 0.0:
        raise SixDofParameterError(f"v = {v!r} m/s is out of range: allowed (0, +inf) m/s")
    q_s = 0.5 * p.rho * v * v * p.S
    r_s = 0.5 * p.rho * v * p.S * p.L
    a11, a12, a22 = mass_block_vertical(p)
    g_w = p.G
    # partial derivatives of (F_y, M_z) of eq. (3); d(alpha)/d(v_y) = -1/v
    fy_vy = -q_s * p.C_y_alpha / v
    fy_wz = -p.m * v + r_s * p.C_y_omega_z
    fy_de = q_s * p.C_y_delta_e
    fy_th = 0.0  # d(-DeltaG cos(theta))/d(theta) at theta = 0
    mz_vy = -q_s * p.L * p.m_z_alpha / v
    mz_wz = -p.m * v * p.x_c + r_s * p.L * p.m_z_omega_z
    mz_de = q_s * p.L * p.m_z_delta_e
    mz_th = g_w * p.y_c  # d(G*(y_c sin(theta) - x_c cos(theta)))/d(theta)
    vy_vy, wz_vy = _solve2(a11, a12, a22, fy_vy, mz_vy)
    vy_wz, wz_wz = _solve2(a11, a12, a22, fy_wz, mz_wz)
    vy_de, wz_de = _solve2(a11, a12, a22, fy_de, mz_de)
    vy_th, wz_th = _solve2(a11, a12, a22, fy_th, mz_th)
    vy_0, wz_0 = _solve2(a11, a12, a22, -p.delta_G, -g_w * p.x_c)
    return ReducedPlane(
        v=v,
        c1=wz_wz,
        c2=-v * wz_vy,
        c3=wz_de,
        c4=-vy_wz / v,
        c5=vy_vy,
        c6=-vy_de / v,
        g1=wz_th,
        g2=-vy_th / v,
        f1=wz_0,
        f2=-vy_0 / v,
    )
