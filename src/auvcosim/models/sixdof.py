"""The paper's 6-DOF AUV plant: kinematics (1)-(2) and simplified dynamics (3), Section 2.1.

Frame and signs (paper Section 2.1 and Fig. 1; the matrices of (1)-(2) fix a right-handed frame):

- inertial frame: X horizontal, Y up (height; depth = -Y), Z horizontal, X-Y-Z right-handed;
- body frame at the centre of buoyancy: x forward, y up, z starboard (right-handed; the text
  says "z to port", which contradicts the matrices of (1)-(2) and the sign statements below);
- Euler angles, body -> inertial rotation R = R_y(psi) R_z(theta) R_x(phi):
  yaw psi about y (positive turning left), pitch theta about z (positive bow up),
  roll phi about x (positive: starboard side down, right-handed about x);
- body rates omega_x (roll), omega_y (yaw), omega_z (pitch); body velocities v_x, v_y, v_z;
- angle of attack alpha = -atan2(v_y, |v_x|), sideslip beta = atan2(v_z, sqrt(v_x^2 + v_y^2)),
  speed v = sqrt(v_x^2 + v_y^2 + v_z^2).

Fin and thrust inputs (equivalent deflections, rad; thrust, N), in this order:
``u = [delta_r, delta_e, delta_d, T]``. With the default parameters a positive delta_r gives a
positive yaw acceleration (turns left), a positive delta_e a positive pitch acceleration (bow up),
a positive delta_d a negative roll acceleration (Table 1: m_x^delta_d < 0, rolls to port).

Equations (3) as implemented, q = rho*v^2/2, rates made dimensionless as omega*L/v::

    (m + l11) vx'              = T + q*S*C_xs*(vx/v) - dG*sin(th)
    (m + l22) vy' + (m*xc + l26) wz' = -m*vx*wz + q*S*(C_y^a*a + C_y^de*de + C_y^wz*wz*L/v)
                                       - dG*cos(th)*cos(ph)
    (m + l33) vz' - (m*xc - l35) wy' =  m*vx*wy + q*S*(C_z^b*b + C_z^dr*dr + C_z^wy*wy*L/v)
                                       + dG*cos(th)*sin(ph)
    (Jx + l44) wx'             = m*vx*(yc*wy + zc*wz) + q*S*L*(m_x^b*b + m_x^dr*dr + m_x^dd*dd
                                  + (m_x^wx*wx + m_x^wy*wy)*L/v) + G*cos(th)*(yc*sin(ph) + zc*cos(ph))
                                  + M_xp
    (Jy + l55) wy' - (m*xc - l35) vz' = -m*vx*xc*wy + q*S*L*(m_y^b*b + m_y^dr*dr
                                  + (m_y^wx*wx + m_y^wy*wy)*L/v) - G*(xc*cos(th)*sin(ph) + zc*sin(th))
    (Jz + l66) wz' + (m*xc + l26) vy' = -m*vx*xc*wz + q*S*L*(m_z^a*a + m_z^de*de + m_z^wz*wz*L/v)
                                  + G*(yc*sin(th) - xc*cos(th)*cos(ph))

The two coupled pairs (v_y, omega_z) and (v_z, omega_y) are solved exactly (Cramer's rule).
Two guards for v -> 0, both equal to the paper's terms in forward flight: the drag uses v*v_x
instead of v^2 (it opposes v_x and vanishes when the vehicle does not move forward), and every
dynamic-pressure term is written without dividing by v, so the forces vanish smoothly at rest.

Standard library only (bundled into an FMU that runs in a bare CPython 3.9+).
"""

import math
from dataclasses import dataclass, fields

from .errors import DivergenceError
from .integrators import rk4_step
from .sixdof_params import SixDofParameterError, SixDofParams, cruise_speed, mass_block_horizontal, mass_block_vertical

__all__ = [
    "X",
    "Y",
    "Z",
    "PSI",
    "THETA",
    "PHI",
    "VX",
    "VY",
    "VZ",
    "WX",
    "WY",
    "WZ",
    "NX",
    "STATE_NAMES",
    "DELTA_R",
    "DELTA_E",
    "DELTA_D",
    "THRUST",
    "NU",
    "INPUT_NAMES",
    "SixDofParams",
    "SixDofOutputs",
    "rhs",
    "outputs",
    "rk4_step",
    "step",
    "cruise_state",
    "cruise_inputs",
    "level_trim",
    "mechanical_energy",
    "rotation_matrix",
]

# State indices: inertial position (m), Euler angles (rad), body velocities (m/s), body rates (rad/s)
X, Y, Z, PSI, THETA, PHI, VX, VY, VZ, WX, WY, WZ = range(12)
NX = 12
STATE_NAMES = ("x", "y", "z", "psi", "theta", "phi", "vx", "vy", "vz", "wx", "wy", "wz")

# Input indices: equivalent rudder, elevator, differential deflections (rad), thrust (N)
DELTA_R, DELTA_E, DELTA_D, THRUST = range(4)
NU = 4
INPUT_NAMES = ("delta_r", "delta_e", "delta_d", "T")

_COS_THETA_MIN = 1e-9  # |cos(theta)| below this is the Euler singularity of eq. (2)


def rotation_matrix(psi, theta, phi):
    """Body -> inertial rotation of eq. (1), R = R_y(psi) R_z(theta) R_x(phi), as 3 rows."""
    cps, sps = math.cos(psi), math.sin(psi)
    cth, sth = math.cos(theta), math.sin(theta)
    cph, sph = math.cos(phi), math.sin(phi)
    return (
        (cth * cps, sps * sph - sth * cps * cph, sps * cph + sth * cps * sph),
        (sth, cth * cph, -cth * sph),
        (-cth * sps, cps * sph + sth * sps * cph, cps * cph - sth * sps * sph),
    )


def _flow_angles(vx, vy, vz):
    """(v, alpha, beta): speed [m/s], angle of attack and sideslip [rad] (0 at rest)."""
    vxy = math.sqrt(vx * vx + vy * vy)
    v = math.sqrt(vxy * vxy + vz * vz)
    alpha = -math.atan2(vy, abs(vx))
    beta = math.atan2(vz, vxy)
    return v, alpha, beta


def coefficients(p):
    """The parameters of ``p`` that :func:`rhs` uses, with the parameter-only products of eq. (3)
    computed once (S, G, the two mass blocks and their determinants): a tuple for :func:`rhs_k`.

    Every entry is the very operation :func:`rhs` would otherwise repeat at each call, so the
    results are the same to the last bit.
    """
    a11, a12, a22 = mass_block_vertical(p)
    b11, b12, b22 = mass_block_horizontal(p)
    return (
        0.5 * p.rho,  # 0.5*rho of q = rho*v^2/2
        p.S,
        p.L,
        p.m,
        -p.m,
        p.m * p.g,  # weight G [N]
        p.delta_G,
        p.m + p.lambda11,
        p.C_xs,
        p.C_y_alpha,
        p.C_y_delta_e,
        p.C_y_omega_z,
        p.C_z_beta,
        p.C_z_delta_r,
        p.C_z_omega_y,
        p.m_x_beta,
        p.m_x_delta_r,
        p.m_x_delta_d,
        p.m_x_omega_x,
        p.m_x_omega_y,
        p.m_y_beta,
        p.m_y_delta_r,
        p.m_y_omega_x,
        p.m_y_omega_y,
        p.m_z_alpha,
        p.m_z_delta_e,
        p.m_z_omega_z,
        p.x_c,
        p.y_c,
        p.z_c,
        p.M_xp,
        p.J_x + p.lambda44,
        a11,
        a12,
        a22,
        a11 * a22 - a12 * a12,
        b11,
        b12,
        b22,
        b11 * b22 - b12 * b12,
    )


def rhs(t, x, u, p):
    """Right-hand side of the kinematics (1)-(2) and the dynamics (3).

    Parameters
    ----------
    t : float
        Time [s] (the model is autonomous; kept for the common signature).
    x : sequence of 12 floats
        State, indices :data:`X` ... :data:`WZ` (m, rad, m/s, rad/s).
    u : sequence of 4 floats
        Inputs ``[delta_r, delta_e, delta_d, T]`` (rad, rad, rad, N).
    p : SixDofParams

    Returns
    -------
    list of 12 floats
        dx/dt in the same order.

    Raises
    ------
    SixDofParameterError
        At the Euler-angle singularity |theta| = pi/2 of eq. (2).

    Examples
    --------
    >>> p = SixDofParams(delta_G=0.0)
    >>> rhs(0.0, [0.0] * 12, [0.0, 0.0, 0.0, 0.0], p) == [0.0] * 12
    True
    """
    return rhs_k(t, x, u, coefficients(p))


def rhs_k(t, x, u, k):
    """:func:`rhs` with the parameters given as ``k = coefficients(p)`` (what a plant computes once)."""
    (
        half_rho,
        area,
        length,
        m,
        neg_m,
        g_w,
        dg,
        m11,
        c_xs,
        c_y_alpha,
        c_y_delta_e,
        c_y_omega_z,
        c_z_beta,
        c_z_delta_r,
        c_z_omega_y,
        m_x_beta,
        m_x_delta_r,
        m_x_delta_d,
        m_x_omega_x,
        m_x_omega_y,
        m_y_beta,
        m_y_delta_r,
        m_y_omega_x,
        m_y_omega_y,
        m_z_alpha,
        m_z_delta_e,
        m_z_omega_z,
        x_c,
        y_c,
        z_c,
        m_xp,
        j44,
        a11,
        a12,
        a22,
        det_a,
        b11,
        b12,
        b22,
        det_b,
    ) = k
    psi, theta, phi = x[PSI], x[THETA], x[PHI]
    vx, vy, vz = x[VX], x[VY], x[VZ]
    wx, wy, wz = x[WX], x[WY], x[WZ]
    d_r, d_e, d_d, thrust = u[DELTA_R], u[DELTA_E], u[DELTA_D], u[THRUST]

    cth, sth = math.cos(theta), math.sin(theta)
    cph, sph = math.cos(phi), math.sin(phi)
    if abs(cth) < _COS_THETA_MIN:
        raise SixDofParameterError(
            f"theta = {theta!r} rad is at the Euler-angle singularity of eq. (2): allowed |theta| < pi/2"
        )

    # kinematics (1): inertial velocity = R * body velocity, R of rotation_matrix()
    cps, sps = math.cos(psi), math.sin(psi)
    dx = cth * cps * vx + (sps * sph - sth * cps * cph) * vy + (sps * cph + sth * cps * sph) * vz
    dy = sth * vx + cth * cph * vy + -cth * sph * vz
    dz = -cth * sps * vx + (cps * sph + sth * sps * cph) * vy + (cps * cph - sth * sps * sph) * vz
    # kinematics (2)
    w_h = wy * cph - wz * sph
    dpsi = w_h / cth
    dtheta = wy * sph + wz * cph
    dphi = wx - sth / cth * w_h

    # flow and dynamic pressure (no division by v: everything vanishes smoothly at rest), as _flow_angles()
    vxy = math.sqrt(vx * vx + vy * vy)
    v = math.sqrt(vxy * vxy + vz * vz)
    alpha = -math.atan2(vy, abs(vx))
    beta = math.atan2(vz, vxy)
    q_s = half_rho * v * v * area  # q*S [N]
    r_s = half_rho * v * area * length  # q*S*(L/v) [N s]

    # surge: (m + l11) vx' = T + q S C_xs vx/v - dG sin(theta)
    f_x = thrust + half_rho * v * vx * area * c_xs - dg * sth
    dvx = f_x / m11

    # vertical plane: (v_y, omega_z)
    f_y = neg_m * vx * wz + q_s * (c_y_alpha * alpha + c_y_delta_e * d_e) + r_s * c_y_omega_z * wz - dg * cth * cph
    m_z = (
        neg_m * vx * x_c * wz
        + q_s * length * (m_z_alpha * alpha + m_z_delta_e * d_e)
        + r_s * length * m_z_omega_z * wz
        + g_w * (y_c * sth - x_c * cth * cph)
    )
    dvy = (a22 * f_y - a12 * m_z) / det_a
    dwz = (a11 * m_z - a12 * f_y) / det_a

    # horizontal plane: (v_z, omega_y)
    f_z = m * vx * wy + q_s * (c_z_beta * beta + c_z_delta_r * d_r) + r_s * c_z_omega_y * wy + dg * cth * sph
    m_y = (
        neg_m * vx * x_c * wy
        + q_s * length * (m_y_beta * beta + m_y_delta_r * d_r)
        + r_s * length * (m_y_omega_x * wx + m_y_omega_y * wy)
        - g_w * (x_c * cth * sph + z_c * sth)
    )
    dvz = (b22 * f_z - b12 * m_y) / det_b
    dwy = (b11 * m_y - b12 * f_z) / det_b

    # roll
    m_x = (
        m * vx * (y_c * wy + z_c * wz)
        + q_s * length * (m_x_beta * beta + m_x_delta_r * d_r + m_x_delta_d * d_d)
        + r_s * length * (m_x_omega_x * wx + m_x_omega_y * wy)
        + g_w * cth * (y_c * sph + z_c * cph)
        + m_xp
    )
    dwx = m_x / j44

    return [dx, dy, dz, dpsi, dtheta, dphi, dvx, dvy, dvz, dwx, dwy, dwz]


@dataclass(frozen=True)
class SixDofOutputs:
    """Outputs of the plant at one state (SI: m, rad, m/s, rad/s).

    Position in the inertial frame (``y`` is height, ``depth = -y``), Euler angles, body rates,
    body velocities, speed ``v``, angle of attack ``alpha`` and sideslip ``beta``.
    """

    x: float
    y: float
    z: float
    depth: float
    psi: float
    theta: float
    phi: float
    wx: float
    wy: float
    wz: float
    vx: float
    vy: float
    vz: float
    v: float
    alpha: float
    beta: float

    def as_dict(self):
        """Fields as a plain dict (name -> value)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def outputs(x, p=None):
    """Outputs of state ``x`` (no feedthrough from the inputs); ``p`` is unused, kept for symmetry.

    Examples
    --------
    >>> o = outputs([0.0, -30.0, 0.0, 0.0, 0.0, 0.0, 8.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    >>> o.depth, o.v, o.alpha, o.beta
    (30.0, 8.0, -0.0, 0.0)
    """
    v, alpha, beta = _flow_angles(x[VX], x[VY], x[VZ])
    return SixDofOutputs(
        x=x[X],
        y=x[Y],
        z=x[Z],
        depth=-x[Y],
        psi=x[PSI],
        theta=x[THETA],
        phi=x[PHI],
        wx=x[WX],
        wy=x[WY],
        wz=x[WZ],
        vx=x[VX],
        vy=x[VY],
        vz=x[VZ],
        v=v,
        alpha=alpha,
        beta=beta,
    )


def step(t, x, u, p, h, substeps=1):
    """Advance the 6-DOF plant from ``t`` to ``t + h`` with ``substeps`` equal RK4 steps.

    Inputs ``u`` are held (zero-order hold, as over an FMI communication step). Sub-step times
    are ``t + i*h/substeps`` (no accumulated float time). Returns the new state as a list.

    With the default parameters the roll-damping pole is about -150 1/s at 8.6 m/s, so RK4
    needs sub-steps of at most about 10 ms (``h/substeps <= 0.01``).
    """
    if not (isinstance(h, (int, float)) and math.isfinite(h) and h > 0.0):
        raise SixDofParameterError(f"h = {h!r} s is out of range: allowed (0, +inf) s")
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise SixDofParameterError(f"substeps = {substeps!r} is out of range: allowed integers >= 1")
    if len(x) != NX:
        raise SixDofParameterError(f"len(x) = {len(x)} is not allowed: the state has {NX} entries")
    if len(u) != NU:
        raise SixDofParameterError(f"len(u) = {len(u)} is not allowed: the input has {NU} entries {INPUT_NAMES}")
    return _integrate(t, x, u, coefficients(p), h, substeps)


def _integrate(t, x, u, k, h, substeps):
    dt = h / substeps
    x = list(x)
    for i in range(substeps):
        x = rk4_step(rhs_k, t + i * dt, x, u, k, dt)
    return x


def cruise_state(p, v=None, depth=0.0, psi=0.0):
    """Straight level cruise state: body velocity (v, 0, 0), zero rates and angles but ``psi``.

    ``v`` [m/s] defaults to the thrust-drag balance speed of ``p.thrust_default``;
    ``depth`` [m] sets y = -depth.
    """
    speed = cruise_speed(p) if v is None else float(v)
    x = [0.0] * NX
    x[Y] = 0.0 - float(depth)
    x[PSI] = float(psi)
    x[VX] = speed
    return x


def cruise_inputs(p, thrust=None):
    """Inputs ``[0, 0, 0, T]`` with T = ``p.thrust_default`` unless given [N]."""
    return [0.0, 0.0, 0.0, p.thrust_default if thrust is None else float(thrust)]


def level_trim(p, thrust=None, depth=0.0, psi=0.0, tol=1e-13, max_iter=200):
    """Trimmed straight level flight of eq. (3): returns ``(x, u)`` with rhs = 0 but d(x, z)/dt.

    Unknowns speed v, angle of attack a (= theta, level path) and elevator delta_e, with
    omega = 0, phi = 0, the other fins 0 and thrust T (default ``p.thrust_default``)::

        T - 0.5*rho*S*|C_xs|*v^2*cos(a) - DeltaG*sin(a)       = 0     (surge)
        q*S*(C_y^alpha*a + C_y^delta_e*delta_e) - DeltaG*cos(a) = 0     (heave)
        q*S*L*(m_z^alpha*a + m_z^delta_e*delta_e) + G*(y_c*sin(a) - x_c*cos(a)) = 0   (pitch)

    solved by fixed-point iteration (the heave/pitch pair is linear in (a, delta_e) once the
    trigonometric terms are frozen). With DeltaG = 0 this is the straight cruise at v*.
    Raises :class:`SixDofParameterError` when no trim is found.
    """
    t = p.thrust_default if thrust is None else float(thrust)
    k_drag = 0.5 * p.rho * p.S * -p.C_xs
    v = cruise_speed(p, t)
    if not v > 0.0:
        raise SixDofParameterError(f"thrust = {t!r} N is out of range for a level trim: allowed (0, +inf) N")
    a = 0.0
    d_e = 0.0
    g_w = p.m * p.g
    for _ in range(max_iter):
        q_s = 0.5 * p.rho * v * v * p.S
        # [C_y^a  C_y^de ] [a ]   [DeltaG cos(a)/(qS)                          ]
        # [m_z^a  m_z^de ] [de] = [-G (y_c sin(a) - x_c cos(a))/(qSL)           ]
        r1 = p.delta_G * math.cos(a) / q_s
        r2 = -g_w * (p.y_c * math.sin(a) - p.x_c * math.cos(a)) / (q_s * p.L)
        det = p.C_y_alpha * p.m_z_delta_e - p.C_y_delta_e * p.m_z_alpha
        if det == 0.0:
            raise SixDofParameterError(
                "level trim: C_y^alpha*m_z^delta_e - C_y^delta_e*m_z^alpha = 0, "
                "the elevator cannot trim the pitch moment"
            )
        a_new = (r1 * p.m_z_delta_e - p.C_y_delta_e * r2) / det
        d_e_new = (p.C_y_alpha * r2 - p.m_z_alpha * r1) / det
        v2 = (t - p.delta_G * math.sin(a_new)) / (k_drag * math.cos(a_new))
        if not (v2 > 0.0 and abs(a_new) < 0.5 * math.pi):
            raise SixDofParameterError(f"level trim not found for thrust = {t!r} N (iterate: alpha = {a_new!r} rad)")
        v_new = math.sqrt(v2)
        done = abs(a_new - a) < tol and abs(d_e_new - d_e) < tol and abs(v_new - v) < tol * v
        a, d_e, v = a_new, d_e_new, v_new
        if done:
            break
    else:
        raise SixDofParameterError(f"level trim did not converge in max_iter = {max_iter} iterations")
    x = [0.0] * NX
    x[Y] = 0.0 - float(depth)
    x[PSI] = float(psi)
    x[THETA] = a
    x[VX] = v * math.cos(a)
    x[VY] = -v * math.sin(a)
    return x, [0.0, d_e, 0.0, t]


def mechanical_energy(x, p):
    """Kinetic plus potential energy [J] (a diagnostic of eq. (3)).

    Kinetic: 1/2 of the body velocity-rate vector through the symmetric mass matrix of (3)
    (rigid body plus added masses, couplings included). Potential, from the weight G at the
    CG and the buoyancy G - DeltaG at the CB: DeltaG*y + G*(R r_c)_Y, whose gradient gives
    exactly the gravity forces and moments of (3).
    """
    vx, vy, vz, wx, wy, wz = x[VX], x[VY], x[VZ], x[WX], x[WY], x[WZ]
    a11, a12, a22 = mass_block_vertical(p)
    b11, b12, b22 = mass_block_horizontal(p)
    kinetic = 0.5 * (
        (p.m + p.lambda11) * vx * vx
        + (p.J_x + p.lambda44) * wx * wx
        + a11 * vy * vy
        + 2.0 * a12 * vy * wz
        + a22 * wz * wz
        + b11 * vz * vz
        + 2.0 * b12 * vz * wy
        + b22 * wy * wy
    )
    r = rotation_matrix(x[PSI], x[THETA], x[PHI])
    cg_height = r[1][0] * p.x_c + r[1][1] * p.y_c + r[1][2] * p.z_c
    return kinetic + p.delta_G * x[Y] + p.m * p.g * cg_height


# ---------------------------------------------------------------------------------------------
# Stateful plant stepped in communication steps (the object the Auv6DofPlant FMU wraps)
# ---------------------------------------------------------------------------------------------

__all__ += [
    "SixDofPlant",
    "SixDofDivergenceError",
    "SixDofSurfaceError",
    "SURFACE_FLAG",
    "SURFACE_STOP",
    "SECTION6_DEPTH",
    "SECTION6_PSI0",
    "SECTION6_PHI0",
]

SECTION6_DEPTH = 30.0
"""m. Section 6: the AUV starts at a depth of 30 m (y0 = -30 m) and keeps it for 4 s."""
SECTION6_PSI0 = 2.4 * math.pi / 180.0
"""rad. Section 6: psi(0) = 2.4 deg."""
SECTION6_PHI0 = -2.2 * math.pi / 180.0
"""rad. Section 6: phi(0) = -2.2 deg (theta(0) = 0)."""


class SixDofDivergenceError(SixDofParameterError, DivergenceError):
    """The 6-DOF state became NaN or infinite over a step (a ParameterError, hence a ValueError)."""


class SixDofSurfaceError(SixDofParameterError):
    """The vehicle reached the free surface (depth <= 0), which the model does not have."""


SURFACE_FLAG, SURFACE_STOP = 0, 1
SURFACE_ACTIONS = {
    SURFACE_FLAG: "flag: output surfaced = 1 and a warning, the run goes on",
    SURFACE_STOP: "stop: the step that reaches depth <= 0 is refused",
}


class SixDofPlant:
    """The 6-DOF plant of eqs. (1)-(3) as a stateful object, stepped in communication steps.

    Same pattern as :class:`auvcosim.models.heading.HeadingPlant`: ``outputs()`` gives the
    outputs of the current state (no direct feedthrough), ``step(t, h, ...)`` integrates from
    ``t`` to ``t + h`` with ``substeps`` equal RK4 steps and the inputs held, ``get_state()`` and
    ``set_state()`` save and restore everything as JSON-compatible data.

    The model has no free surface: eq. (3) knows no air, waves, wave drag or loss of buoyancy,
    so a state with depth <= 0 is outside its validity. ``on_surface`` says what happens when a
    step ends there: :data:`SURFACE_FLAG` (default) lets the run go on, records the first such
    time in :attr:`surfaced_at` and sets the output ``surfaced`` to 1 while depth <= 0;
    :data:`SURFACE_STOP` refuses the step with :class:`SixDofSurfaceError` (the state stays at
    the last point below the surface).

    Parameters
    ----------
    params : SixDofParams, optional
        Defaults to ``SixDofParams()``; checked (:class:`SixDofParameterError` lists every problem).
    x0 : sequence of 12 floats, optional
        Initial state in :data:`STATE_NAMES` order. Defaults to :meth:`section6_state`: the
        Section 6 experiment (depth 30 m, psi = 2.4 deg, theta = 0, phi = -2.2 deg, body velocity
        (v*, 0, 0) with v* the thrust-drag balance speed of ``params.thrust_default``, rates 0).
    substeps : int
        RK4 sub-steps per communication step, 1 ... 100000. Keep ``h/substeps <= 10 ms``
        (roll-damping pole about -150 1/s at cruise, see :func:`step`).
    t0 : float
        Start time [s].
    on_surface : int
        :data:`SURFACE_FLAG` (0, default) or :data:`SURFACE_STOP` (1).

    Examples
    --------
    >>> plant = SixDofPlant()
    >>> round(plant.outputs()["depth"], 1), round(plant.outputs()["v"], 2)
    (30.0, 8.63)
    >>> plant.step(0.0, 0.001, 0.0, 0.0, 0.0, 540.0)
    >>> plant.t
    0.001
    """

    STATE_NAMES = STATE_NAMES
    OUTPUT_NAMES = (
        "x",
        "y",
        "z",
        "depth",
        "psi",
        "theta",
        "phi",
        "wx",
        "wy",
        "wz",
        "vx",
        "vy",
        "vz",
        "v",
        "alpha",
        "beta",
        "y_dot",
        "surfaced",
    )
    STATE_SCHEMA = {"x": [float, NX], "t": float, "surfaced_at": (None, float)}

    def __init__(self, params=None, x0=None, substeps=1, t0=0.0, on_surface=SURFACE_FLAG):
        self.params = params if params is not None else SixDofParams()
        self.params.check()
        x = self.section6_state(self.params) if x0 is None else list(x0)
        if len(x) != NX:
            raise SixDofParameterError(f"len(x0) = {len(x)} is not allowed: the state has {NX} entries {STATE_NAMES}")
        for name, value in zip(STATE_NAMES, x):
            _require_finite(f"{name}0", value)
        if not -0.5 * math.pi < x[THETA] < 0.5 * math.pi or abs(math.cos(x[THETA])) < _COS_THETA_MIN:
            raise SixDofParameterError(
                f"theta0 = {x[THETA]!r} rad is out of range: allowed (-pi/2, pi/2) rad, away from the "
                "Euler-angle singularity of eq. (2)"
            )
        _require_finite("t0", t0)
        if isinstance(substeps, bool) or not isinstance(substeps, int) or not 1 <= substeps <= 100000:
            raise SixDofParameterError(f"n_substeps = {substeps!r} is out of range: allowed integers [1, 100000]")
        if on_surface not in SURFACE_ACTIONS:
            allowed = ", ".join(f"{k} ({v})" for k, v in SURFACE_ACTIONS.items())
            raise SixDofParameterError(f"on_surface = {on_surface!r} is not allowed: allowed values are {allowed}")
        self.substeps = substeps
        self.on_surface = on_surface
        self.surfaced_at = None  # first time a step ended with depth <= 0 (flag mode)
        self.x = [float(v) for v in x]
        self.t = float(t0)
        self._k = coefficients(self.params)

    @staticmethod
    def section6_state(p):
        """Initial state of the Section 6 experiment (see the class docstring) for parameters ``p``."""
        x = cruise_state(p, depth=SECTION6_DEPTH, psi=SECTION6_PSI0)
        x[PHI] = SECTION6_PHI0
        return x

    def output_values(self):
        """Outputs of the current state as a list in :attr:`OUTPUT_NAMES` order (SI).

        ``y_dot`` is the inertial vertical speed dY/dt of the kinematics (1), from the state
        only: ``sin(th)*v_x + cos(th)*cos(ph)*v_y - cos(th)*sin(ph)*v_z``; ``surfaced`` is 1.0
        while depth <= 0 (outside the model's validity), else 0.0.
        """
        x = self.x
        theta, phi = x[THETA], x[PHI]
        vx, vy, vz = x[VX], x[VY], x[VZ]
        v, alpha, beta = _flow_angles(vx, vy, vz)
        cth = math.cos(theta)
        y_dot = math.sin(theta) * vx + cth * math.cos(phi) * vy + -cth * math.sin(phi) * vz
        y = x[Y]
        return [
            x[X],
            y,
            x[Z],
            -y,
            x[PSI],
            theta,
            phi,
            x[WX],
            x[WY],
            x[WZ],
            vx,
            vy,
            vz,
            v,
            alpha,
            beta,
            y_dot,
            1.0 if y >= 0.0 else 0.0,
        ]

    def outputs(self):
        """Outputs of the current state as a dict (names :attr:`OUTPUT_NAMES`, SI); see :meth:`output_values`."""
        return dict(zip(self.OUTPUT_NAMES, self.output_values()))

    def step(self, t, h, delta_r, delta_e, delta_d, thrust):
        """Advance from ``t`` to ``t + h`` [s] with the inputs held (rad, rad, rad, N).

        Raises :class:`SixDofParameterError` (a ParameterError, hence a ValueError) for a
        non-positive or non-finite ``h``, a non-finite input or the Euler-angle singularity,
        :class:`SixDofDivergenceError` (also a DivergenceError) for a state that becomes
        non-finite and, with ``on_surface = SURFACE_STOP``, :class:`SixDofSurfaceError` for a step
        that ends at depth <= 0; the state is then left unchanged.
        """
        if not (isinstance(h, (int, float)) and math.isfinite(h) and h > 0.0):
            raise SixDofParameterError(f"step size = {h!r} s is out of range: allowed (0, +inf) s")
        u = (delta_r, delta_e, delta_d, thrust)
        for name, value in zip(INPUT_NAMES, u):
            _require_finite(name, value)
        self.advance(t, h, u)

    def advance(self, t, h, u):
        """:meth:`step` without checking ``h`` and the inputs ``u = (delta_r, delta_e, delta_d, T)``."""
        new = _integrate(t, self.x, u, self._k, h, self.substeps)
        if not math.isfinite(sum(new)):
            for name, value in zip(STATE_NAMES, new):
                if not math.isfinite(value):
                    raise SixDofDivergenceError(
                        f"state {name} = {value!r} became non-finite over [{t!r}, {t + h!r}] s; step not taken"
                    )
        if new[Y] >= 0.0:  # depth <= 0: the free surface the model does not have
            if self.on_surface == SURFACE_STOP:
                raise SixDofSurfaceError(
                    f"the vehicle reaches the free surface over [{t!r}, {t + h!r}] s (depth {-new[Y]!r} m): "
                    "the 6-DOF model has no free surface (on_surface = 1: stop); step not taken"
                )
            if self.surfaced_at is None:
                self.surfaced_at = t + h
        self.x = new
        self.t = t + h

    def get_state(self):
        """JSON-compatible copy of the complete state."""
        return {"x": list(self.x), "t": self.t, "surfaced_at": self.surfaced_at}

    def set_state(self, state):
        """Restore a state saved by :meth:`get_state`."""
        x = [float(v) for v in state["x"]]
        if len(x) != NX:
            raise SixDofParameterError(f"plant state has {len(x)} entries, expected {NX}")
        surfaced_at = state.get("surfaced_at")
        self.x = x
        self.t = float(state["t"])
        self.surfaced_at = None if surfaced_at is None else float(surfaced_at)


def _require_finite(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SixDofParameterError(f"{name} = {value!r} is not allowed: it must be a finite real number")
