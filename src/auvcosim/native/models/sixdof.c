/* The paper's 6-DOF AUV plant: kinematics (1)-(2) and simplified dynamics (3), Section 2.1,
 * with the Table 1 vehicle of Section 6 and the assumed values of sixdof_params.py.
 *
 * The twin of auvcosim/models/sixdof.py: every expression below is the Python one with the same
 * operands in the same order (C and Python both evaluate a + b + c as (a + b) + c and -a * b as
 * (-a) * b), compiled without contraction into fused multiply-adds, with the libm functions
 * math.sin, cos, atan2, sqrt call. So states and outputs are bit-for-bit those of the Python model
 * (tests/native/test_sixdof_b2b.py).
 *
 * Frame (sixdof.py): inertial X horizontal, Y up (depth = -Y), Z horizontal; body x forward,
 * y up, z starboard; R = R_y(psi) R_z(theta) R_x(phi); rates omega_x (roll), omega_y (yaw),
 * omega_z (pitch); alpha = -atan2(v_y, |v_x|), beta = atan2(v_z, sqrt(v_x^2 + v_y^2)).
 * Inputs u = [delta_r, delta_e, delta_d, T] (rad, rad, rad, N).
 *
 * Equations (3) as implemented (sixdof.py), q = rho*v^2/2, rates made dimensionless as omega*L/v:
 *
 *   (m + l11) vx'              = T + q*S*C_xs*(vx/v) - dG*sin(th)
 *   (m + l22) vy' + (m*xc + l26) wz' = -m*vx*wz + q*S*(C_y^a*a + C_y^de*de + C_y^wz*wz*L/v)
 *                                      - dG*cos(th)*cos(ph)
 *   (m + l33) vz' - (m*xc - l35) wy' =  m*vx*wy + q*S*(C_z^b*b + C_z^dr*dr + C_z^wy*wy*L/v)
 *                                      + dG*cos(th)*sin(ph)
 *   (Jx + l44) wx'             = m*vx*(yc*wy + zc*wz) + q*S*L*(m_x^b*b + m_x^dr*dr + m_x^dd*dd
 *                                 + (m_x^wx*wx + m_x^wy*wy)*L/v) + G*cos(th)*(yc*sin(ph) + zc*cos(ph))
 *                                 + M_xp
 *   (Jy + l55) wy' - (m*xc - l35) vz' = -m*vx*xc*wy + q*S*L*(m_y^b*b + m_y^dr*dr
 *                                 + (m_y^wx*wx + m_y^wy*wy)*L/v) - G*(xc*cos(th)*sin(ph) + zc*sin(th))
 *   (Jz + l66) wz' + (m*xc + l26) vy' = -m*vx*xc*wz + q*S*L*(m_z^a*a + m_z^de*de + m_z^wz*wz*L/v)
 *                                 + G*(yc*sin(th) - xc*cos(th)*cos(ph))
 *
 * The coupled pairs (v_y, omega_z) and (v_z, omega_y) are solved by Cramer's rule; the drag uses
 * v*v_x for v^2*(v_x/v) and no term divides by v, so the forces vanish smoothly at rest.
 */
#include "sixdof.h"

#include "sixdof_common.h"

/* x ** 2 in Python is libm's pow() (CPython's float ** calls it), so S = pi*D**2/4 calls pow()
 * too (glibc's pow is not x*x to the last bit in every case). On x86-64 glibc binds the oldest
 * version of pow, as the other libm functions here are: pow@GLIBC_2.29 is the same function
 * without the SVID error handling, which changes no finite result, and binding it would make the
 * library need glibc 2.29 where everything else needs 2.14. */
#if defined(__GLIBC__) && defined(__x86_64__) && defined(__GNUC__)
__asm__(".symver pow,pow@GLIBC_2.2.5");
#endif

#define PI 3.141592653589793 /* math.pi */
#define COS_THETA_MIN 1e-9   /* |cos(theta)| below this is the Euler singularity of eq. (2) (sixdof.py) */
#define THRUST_START 540.0   /* N, start value of the FMU's input T (Table 1: T = 540 N) */

/* Section 6 initial state (sixdof.py SECTION6_*) */
#define SECTION6_DEPTH 30.0 /* m, Section 6: the AUV starts at a depth of 30 m */

const char *const sixdof_state_names[SIXDOF_NX] = {"x", "y", "z", "psi", "theta", "phi",
                                                   "vx", "vy", "vz", "wx", "wy", "wz"};
const char *const sixdof_input_names[SIXDOF_NU] = {"delta_r", "delta_e", "delta_d", "T"};
const char *const sixdof_output_names[SIXDOF_NY] = {
    "x", "y", "z", "depth", "psi", "theta", "phi", "wx", "wy", "wz",
    "vx", "vy", "vz", "v", "alpha", "beta", "y_dot", "surfaced"};

/* SixDofParams field names and SIXDOF_UNITS, in the struct's order */
const char *const sixdof_param_names[SIXDOF_NPARAMS] = {
    "rho", "g", "L", "D", "m", "J_x", "J_y", "J_z", "x_c", "y_c", "z_c", "delta_G",
    "lambda11", "lambda22", "lambda33", "lambda44", "lambda55", "lambda66", "lambda26", "lambda35",
    "thrust_default", "M_xp", "C_xs", "C_y_alpha", "C_y_delta_e", "C_y_omega_z",
    "C_z_beta", "C_z_delta_r", "C_z_omega_y",
    "m_x_beta", "m_x_delta_r", "m_x_delta_d", "m_x_omega_x", "m_x_omega_y",
    "m_y_beta", "m_y_delta_r", "m_y_omega_x", "m_y_omega_y",
    "m_z_alpha", "m_z_delta_e", "m_z_omega_z"};
const char *const sixdof_param_units[SIXDOF_NPARAMS] = {
    "kg/m^3", "m/s^2", "m", "m", "kg", "kg m^2", "kg m^2", "kg m^2", "m", "m", "m", "N",
    "kg", "kg", "kg", "kg m^2", "kg m^2", "kg m^2", "kg m", "kg m",
    "N", "N m", "1", "1/rad", "1/rad", "1", "1/rad", "1/rad", "1",
    "1/rad", "1/rad", "1/rad", "1", "1", "1/rad", "1/rad", "1", "1",
    "1/rad", "1/rad", "1"};

const char *sixdof_format_real(double x, char *buf) { return sixdof_repr(x, buf); }

/* The parameters as an array in field order (the struct is 41 doubles, no padding). */
static const double *param_array(const sixdof_params *p) { return &p->rho; }

/* ------------------------------------------------------------------------------------------ */
/* Parameters (sixdof_params.py): Table 1, Section 6 and the assumptions of paper notes §6     */
/* ------------------------------------------------------------------------------------------ */

/* SixDofParams() defaults. Lamb's factors for L/D = 10 (paper notes §6): k1 = 0.0205, k2 = 0.961,
 * k' = 0.885, applied to the fluid of the L x D cylinder rho*pi*D^2/4*L = 64.8857 kg and its
 * transverse inertia rho*V*(L^2/12 + D^2/16) = 22.1164 kg m^2, rounded as sixdof_params.py does
 * (round(k1*rho*V, 2), round(k2*rho*V, 1), round(k'*rho*I, 1)). */
void sixdof_default_params(sixdof_params *p)
{
    /* environment */
    p->rho = 1025.0; /* kg/m^3, assumed: sea water (paper notes §6, reading C of paper notes §4) */
    p->g = 9.81;     /* m/s^2, standard gravity, rounded */
    /* geometry */
    p->L = 2.015; /* m, Section 6: length 2015 mm */
    p->D = 0.2;   /* m, Section 6: diameter 200 mm (S = pi*D^2/4) */
    /* mass, inertia, CG */
    p->m = 51.6;   /* kg, derived from c4 of Section 5 (reading C) with Table 1 C_z^omega_y and lambda33 */
    p->J_x = 0.56; /* kg m^2, Table 1 (rigid-body roll inertia; paper notes §7) */
    p->J_y = 23.8; /* kg m^2, Table 1 (rigid-body yaw inertia) */
    p->J_z = 23.8; /* kg m^2, Table 1 (rigid-body pitch inertia) */
    p->x_c = 0.0;     /* m, paper notes §6: assumed 0 (CG and CB at the same station) */
    p->y_c = -0.015;  /* m, paper notes §6: assumed CG 1.5 cm below CB (middle of 1-2 cm) */
    p->z_c = 0.0;     /* m, paper notes §6: assumed 0 (no lateral CG offset) */
    p->delta_G = 102.0; /* N, Table 1: net weight G - B (positive: heavy) */
    /* added masses (Lamb's factors, paper notes §6) */
    p->lambda11 = 1.33; /* kg, round(k1 * rho*V, 2) */
    p->lambda22 = 62.4; /* kg, round(k2 * rho*V, 1) */
    p->lambda33 = 62.4; /* kg, = lambda22 (body of revolution) */
    p->lambda44 = 0.0;  /* kg m^2, paper notes §6: assumed 0 (none for a body of revolution) */
    p->lambda55 = 19.6; /* kg m^2, round(k' * rho*I, 1) */
    p->lambda66 = 19.6; /* kg m^2, = lambda55 (body of revolution) */
    p->lambda26 = 0.0;  /* kg m, assumed 0: origin at CB, the added-mass centroid */
    p->lambda35 = 0.0;  /* kg m, assumed 0 (as lambda26) */
    /* propulsion */
    p->thrust_default = 540.0; /* N, Table 1: T = 540 N */
    p->M_xp = 0.0;             /* N m, assumed 0: propeller torque Delta M_xp of eq. (3) not given */
    /* axial force */
    p->C_xs = -0.45; /* 1, Table 1 (printed C_XS^alpha): signed, drag = +q*S*C_xs*v_x/v */
    /* normal force, vertical plane */
    p->C_y_alpha = 1.98;   /* 1/rad, Table 1 */
    p->C_y_delta_e = 4.62; /* 1/rad, Table 1 */
    p->C_y_omega_z = 0.67; /* 1 (per omega_z*L/v), Table 1 */
    /* lateral force, horizontal plane */
    p->C_z_beta = -1.92;    /* 1/rad, Table 1 */
    p->C_z_delta_r = -5.89; /* 1/rad, Table 1 */
    p->C_z_omega_y = -0.67; /* 1, Table 1 */
    /* roll moment */
    p->m_x_beta = -0.01;     /* 1/rad, Table 1 */
    p->m_x_delta_r = 0.0;    /* 1/rad, assumed 0: X fins' equivalent yaw deflection rolls nothing */
    p->m_x_delta_d = -0.04;  /* 1/rad, Table 1 (a positive delta_d rolls to port) */
    p->m_x_omega_x = -0.15;  /* 1, Table 1 */
    p->m_x_omega_y = 0.002;  /* 1, Table 1 */
    /* yaw moment */
    p->m_y_beta = 0.31;      /* 1/rad, paper notes §6: printed -0.01 judged wrong; = m_z^alpha by axisymmetry */
    p->m_y_delta_r = 2.85;   /* 1/rad, derived from c3 of Section 5 (reading C) at V_REF = 7 m/s */
    p->m_y_omega_x = 0.0;    /* 1, assumed 0: not in Table 1 nor the reduced model */
    p->m_y_omega_y = -0.445; /* 1, derived from c1 of Section 5 (reading C) at V_REF = 7 m/s */
    /* pitch moment */
    p->m_z_alpha = 0.31;     /* 1/rad, Table 1 */
    p->m_z_delta_e = 2.24;   /* 1/rad, assumed: the rudder's lever arm 0.484 L times C_y^delta_e */
    p->m_z_omega_z = -0.445; /* 1, assumed: = m_y^omega_y (axisymmetric hull, X fins) */
}

/* Mass blocks of eq. (3) (mass_block_vertical / mass_block_horizontal):
 *   [m + lambda22       m*x_c + lambda26] [v_y']      [m + lambda33         -(m*x_c - lambda35)] [v_z']
 *   [m*x_c + lambda26   J_z + lambda66  ] [omega_z']  [-(m*x_c - lambda35)   J_y + lambda55     ] [omega_y'] */
static void mass_block_vertical(const sixdof_params *p, double *a11, double *a12, double *a22)
{
    *a11 = p->m + p->lambda22;
    *a12 = p->m * p->x_c + p->lambda26;
    *a22 = p->J_z + p->lambda66;
}

static void mass_block_horizontal(const sixdof_params *p, double *b11, double *b12, double *b22)
{
    *b11 = p->m + p->lambda33;
    *b12 = -(p->m * p->x_c - p->lambda35);
    *b22 = p->J_y + p->lambda55;
}

/* S = pi*D^2/4 [m^2], reference area of eq. (3). D**2 is pow(D, 2.0) as CPython's float ** is;
 * the exponent is read through a volatile so that the compiler cannot replace the call by D*D,
 * which differs from glibc's pow(D, 2.0) in the last bit for about 1 D in 1000. */
static int area(const sixdof_params *p, double *s, char *msg, size_t n)
{
    volatile double two = 2.0;
    const double d2 = pow(p->D, two);
    if (isinf(d2) && isfinite(p->D)) { /* CPython's float ** raises OverflowError(ERANGE) here */
        sixdof_msg_clear(msg, n);
        sixdof_msg(msg, n, "(34, 'Numerical result out of range')");
        return SIXDOF_ERR_DOMAIN;
    }
    *s = PI * d2 / 4.0;
    return SIXDOF_OK;
}

/* validate_params() / SixDofParams.check(): every field finite; rho, g, L, D, m, J positive;
 * diagonal added masses non-negative; both mass blocks of eq. (3) positive definite.
 * On a refusal returns SIXDOF_ERR_PARAM, msg "SixDofParams: " + every problem joined by "; ". */
int sixdof_check_params(const sixdof_params *p, char *msg, size_t n)
{
    static const int positive[] = {0, 1, 2, 3, 4, 5, 6, 7};       /* rho, g, L, D, m, J_x, J_y, J_z */
    static const int non_negative[] = {12, 13, 14, 15, 16, 17}; /* lambda11 ... lambda66 */
    const double *v = param_array(p);
    char r[SIXDOF_REPR_SIZE], r2[SIXDOF_REPR_SIZE];
    int found = 0;
    size_t i;
    double a11, a12, a22, b11, b12, b22;
    sixdof_msg_clear(msg, n);
#define PROBLEM(...)                                                  \
    do {                                                              \
        sixdof_msg(msg, n, found++ ? "; " : "SixDofParams: ");      \
        sixdof_msg(msg, n, __VA_ARGS__);                              \
    } while (0)
    for (i = 0; i < SIXDOF_NPARAMS; ++i)
        if (!isfinite(v[i]))
            PROBLEM("%s = %s %s must be a finite real number", sixdof_param_names[i], sixdof_repr(v[i], r),
                    sixdof_param_units[i]);
    if (found)
        return SIXDOF_ERR_PARAM;
    for (i = 0; i < sizeof positive / sizeof positive[0]; ++i)
        if (v[positive[i]] <= 0.0)
            PROBLEM("%s = %s %s is out of range: allowed (0, +inf)", sixdof_param_names[positive[i]],
                    sixdof_repr(v[positive[i]], r), sixdof_param_units[positive[i]]);
    for (i = 0; i < sizeof non_negative / sizeof non_negative[0]; ++i)
        if (v[non_negative[i]] < 0.0)
            PROBLEM("%s = %s %s is out of range: allowed [0, +inf)", sixdof_param_names[non_negative[i]],
                    sixdof_repr(v[non_negative[i]], r), sixdof_param_units[non_negative[i]]);
    if (found)
        return SIXDOF_ERR_PARAM;
    mass_block_vertical(p, &a11, &a12, &a22);
    if (a11 * a22 - a12 * a12 <= 0.0)
        PROBLEM("m*x_c + lambda26 = %s kg m makes the (v_y, omega_z) mass matrix singular: "
                "allowed |m*x_c + lambda26| < %s",
                sixdof_repr(a12, r), sixdof_repr(sqrt(a11 * a22), r2));
    mass_block_horizontal(p, &b11, &b12, &b22);
    if (b11 * b22 - b12 * b12 <= 0.0)
        PROBLEM("m*x_c - lambda35 = %s kg m makes the (v_z, omega_y) mass matrix singular: "
                "allowed |m*x_c - lambda35| < %s",
                sixdof_repr(-b12, r), sixdof_repr(sqrt(b11 * b22), r2));
#undef PROBLEM
    return found ? SIXDOF_ERR_PARAM : SIXDOF_OK;
}

/* coefficients(): the parameters rhs uses, with the parameter-only products of eq. (3) once.
 * SIXDOF_ERR_DOMAIN where Python's D**2 overflows (|D| > 1.3e154 m); k is then incomplete. */
int sixdof_coefficients(const sixdof_params *p, sixdof_coeffs *k, char *msg, size_t n)
{
    double a11, a12, a22, b11, b12, b22;
    int rc;
    mass_block_vertical(p, &a11, &a12, &a22);
    mass_block_horizontal(p, &b11, &b12, &b22);
    k->half_rho = 0.5 * p->rho; /* 0.5*rho of q = rho*v^2/2 */
    if ((rc = area(p, &k->area, msg, n)) != SIXDOF_OK)
        return rc;
    k->length = p->L;
    k->m = p->m;
    k->neg_m = -p->m;
    k->g_w = p->m * p->g; /* weight G [N] */
    k->dg = p->delta_G;
    k->m11 = p->m + p->lambda11;
    k->c_xs = p->C_xs;
    k->c_y_alpha = p->C_y_alpha;
    k->c_y_delta_e = p->C_y_delta_e;
    k->c_y_omega_z = p->C_y_omega_z;
    k->c_z_beta = p->C_z_beta;
    k->c_z_delta_r = p->C_z_delta_r;
    k->c_z_omega_y = p->C_z_omega_y;
    k->m_x_beta = p->m_x_beta;
    k->m_x_delta_r = p->m_x_delta_r;
    k->m_x_delta_d = p->m_x_delta_d;
    k->m_x_omega_x = p->m_x_omega_x;
    k->m_x_omega_y = p->m_x_omega_y;
    k->m_y_beta = p->m_y_beta;
    k->m_y_delta_r = p->m_y_delta_r;
    k->m_y_omega_x = p->m_y_omega_x;
    k->m_y_omega_y = p->m_y_omega_y;
    k->m_z_alpha = p->m_z_alpha;
    k->m_z_delta_e = p->m_z_delta_e;
    k->m_z_omega_z = p->m_z_omega_z;
    k->x_c = p->x_c;
    k->y_c = p->y_c;
    k->z_c = p->z_c;
    k->m_xp = p->M_xp;
    k->j44 = p->J_x + p->lambda44;
    k->a11 = a11;
    k->a12 = a12;
    k->a22 = a22;
    k->det_a = a11 * a22 - a12 * a12;
    k->b11 = b11;
    k->b12 = b12;
    k->b22 = b22;
    k->det_b = b11 * b22 - b12 * b12;
    return SIXDOF_OK;
}

/* What CPython's math functions raise as ValueError for an argument outside their domain */
static int domain_error(char *msg, size_t n)
{
    sixdof_msg_clear(msg, n);
    sixdof_msg(msg, n, "math domain error");
    return SIXDOF_ERR_DOMAIN;
}

/* cruise_speed(): thrust-drag balance of the surge row of eq. (3), v* = sqrt(2*T/(rho*S*|C_xs|)) */
int sixdof_cruise_speed(const sixdof_params *p, double thrust, double *v, char *msg, size_t n)
{
    char r[SIXDOF_REPR_SIZE];
    double s, den, arg;
    int rc;
    sixdof_msg_clear(msg, n);
    if (thrust < 0.0) {
        sixdof_msg(msg, n, "thrust = %s N is out of range: allowed [0, +inf) N", sixdof_repr(thrust, r));
        return SIXDOF_ERR_PARAM;
    }
    if (p->C_xs >= 0.0) {
        sixdof_msg(msg, n,
                   "C_xs = %s is out of range: allowed (-inf, 0) (a signed axial-force coefficient, negative for drag)",
                   sixdof_repr(p->C_xs, r));
        return SIXDOF_ERR_PARAM;
    }
    /* rho and D are not checked here (as in Python): a zero divisor raises ZeroDivisionError and
     * math.sqrt of a negative number ValueError there */
    if ((rc = area(p, &s, msg, n)) != SIXDOF_OK)
        return rc;
    den = p->rho * s * -p->C_xs;
    if (den == 0.0) {
        sixdof_msg(msg, n, "float division by zero");
        return SIXDOF_ERR_DOMAIN;
    }
    arg = 2.0 * thrust / den;
    if (arg < 0.0)
        return domain_error(msg, n);
    *v = sqrt(arg);
    return SIXDOF_OK;
}

/* SixDofPlant.section6_state(): Section 6 start, depth 30 m, psi = 2.4 deg, theta = 0,
 * phi = -2.2 deg, body velocity (v*, 0, 0) at thrust_default, rates 0 (cruise_state()). */
int sixdof_section6_state(const sixdof_params *p, double x[SIXDOF_NX], char *msg, size_t n)
{
    double speed = 0.0;
    int i, rc = sixdof_cruise_speed(p, p->thrust_default, &speed, msg, n);
    if (rc != SIXDOF_OK)
        return rc;
    for (i = 0; i < SIXDOF_NX; ++i)
        x[i] = 0.0;
    x[SIXDOF_Y] = 0.0 - SECTION6_DEPTH;
    x[SIXDOF_PSI] = 2.4 * PI / 180.0; /* rad, Section 6: psi(0) = 2.4 deg */
    x[SIXDOF_VX] = speed;
    x[SIXDOF_PHI] = -2.2 * PI / 180.0; /* rad, Section 6: phi(0) = -2.2 deg */
    return SIXDOF_OK;
}

/* ------------------------------------------------------------------------------------------ */
/* Right-hand side: kinematics (1)-(2), dynamics (3) (rhs_k of sixdof.py)                      */
/* ------------------------------------------------------------------------------------------ */

int sixdof_rhs(double t, const double x[SIXDOF_NX], const double u[SIXDOF_NU], const sixdof_coeffs *k,
               double dx[SIXDOF_NX], char *msg, size_t n)
{
    const double psi = x[SIXDOF_PSI], theta = x[SIXDOF_THETA], phi = x[SIXDOF_PHI];
    const double vx = x[SIXDOF_VX], vy = x[SIXDOF_VY], vz = x[SIXDOF_VZ];
    const double wx = x[SIXDOF_WX], wy = x[SIXDOF_WY], wz = x[SIXDOF_WZ];
    const double d_r = u[SIXDOF_DELTA_R], d_e = u[SIXDOF_DELTA_E], d_d = u[SIXDOF_DELTA_D];
    const double thrust = u[SIXDOF_THRUST];
    const double half_rho = k->half_rho, length = k->length;
    double cth, sth, cph, sph, cps, sps, w_h, vxy, v, alpha, beta, q_s, r_s;
    double f_x, f_y, m_z, f_z, m_y, m_x;
    char r[SIXDOF_REPR_SIZE];
    (void)t; /* autonomous; kept for the common signature */

    if (isinf(theta) || isinf(phi)) /* math.cos raises ValueError on +-inf (C's gives NaN) */
        return domain_error(msg, n);
    cth = cos(theta);
    sth = sin(theta);
    cph = cos(phi);
    sph = sin(phi);
    if (fabs(cth) < COS_THETA_MIN) {
        sixdof_msg_clear(msg, n);
        sixdof_msg(msg, n, "theta = %s rad is at the Euler-angle singularity of eq. (2): allowed |theta| < pi/2",
                   sixdof_repr(theta, r));
        return SIXDOF_ERR_PARAM;
    }

    /* kinematics (1): inertial velocity = R * body velocity, R = R_y(psi) R_z(theta) R_x(phi) */
    if (isinf(psi))
        return domain_error(msg, n);
    cps = cos(psi);
    sps = sin(psi);
    dx[SIXDOF_X] = cth * cps * vx + (sps * sph - sth * cps * cph) * vy + (sps * cph + sth * cps * sph) * vz;
    dx[SIXDOF_Y] = sth * vx + cth * cph * vy + -cth * sph * vz;
    dx[SIXDOF_Z] = -cth * sps * vx + (cps * sph + sth * sps * cph) * vy + (cps * cph - sth * sps * sph) * vz;
    /* kinematics (2) */
    w_h = wy * cph - wz * sph;
    dx[SIXDOF_PSI] = w_h / cth;
    dx[SIXDOF_THETA] = wy * sph + wz * cph;
    dx[SIXDOF_PHI] = wx - sth / cth * w_h;

    /* flow and dynamic pressure (no division by v: the forces vanish smoothly at rest) */
    vxy = sqrt(vx * vx + vy * vy);
    v = sqrt(vxy * vxy + vz * vz);
    alpha = -atan2(vy, fabs(vx));
    beta = atan2(vz, vxy);
    q_s = half_rho * v * v * k->area;          /* q*S [N] */
    r_s = half_rho * v * k->area * length;     /* q*S*(L/v) [N s] */

    /* (3) surge: (m + l11) vx' = T + q S C_xs vx/v - dG sin(theta) */
    f_x = thrust + half_rho * v * vx * k->area * k->c_xs - k->dg * sth;
    dx[SIXDOF_VX] = f_x / k->m11;

    /* (3) vertical plane (v_y, omega_z), solved by Cramer's rule */
    f_y = k->neg_m * vx * wz + q_s * (k->c_y_alpha * alpha + k->c_y_delta_e * d_e) + r_s * k->c_y_omega_z * wz -
          k->dg * cth * cph;
    m_z = k->neg_m * vx * k->x_c * wz + q_s * length * (k->m_z_alpha * alpha + k->m_z_delta_e * d_e) +
          r_s * length * k->m_z_omega_z * wz + k->g_w * (k->y_c * sth - k->x_c * cth * cph);
    dx[SIXDOF_VY] = (k->a22 * f_y - k->a12 * m_z) / k->det_a;
    dx[SIXDOF_WZ] = (k->a11 * m_z - k->a12 * f_y) / k->det_a;

    /* (3) horizontal plane (v_z, omega_y) */
    f_z = k->m * vx * wy + q_s * (k->c_z_beta * beta + k->c_z_delta_r * d_r) + r_s * k->c_z_omega_y * wy +
          k->dg * cth * sph;
    m_y = k->neg_m * vx * k->x_c * wy + q_s * length * (k->m_y_beta * beta + k->m_y_delta_r * d_r) +
          r_s * length * (k->m_y_omega_x * wx + k->m_y_omega_y * wy) - k->g_w * (k->x_c * cth * sph + k->z_c * sth);
    dx[SIXDOF_VZ] = (k->b22 * f_z - k->b12 * m_y) / k->det_b;
    dx[SIXDOF_WY] = (k->b11 * m_y - k->b12 * f_z) / k->det_b;

    /* (3) roll */
    m_x = k->m * vx * (k->y_c * wy + k->z_c * wz) +
          q_s * length * (k->m_x_beta * beta + k->m_x_delta_r * d_r + k->m_x_delta_d * d_d) +
          r_s * length * (k->m_x_omega_x * wx + k->m_x_omega_y * wy) + k->g_w * cth * (k->y_c * sph + k->z_c * cph) +
          k->m_xp;
    dx[SIXDOF_WX] = m_x / k->j44;
    return SIXDOF_OK;
}

/* ------------------------------------------------------------------------------------------ */
/* Integration: classical RK4 (integrators.py rk4_step) with equal sub-steps (_integrate)      */
/* ------------------------------------------------------------------------------------------ */

/* One RK4 step of size h: stages x + (h/2)*k1, x + (h/2)*k2, x + h*k3, update
 * x + (h/6)*(k1 + 2*k2 + 2*k3 + k4), element by element in this order. out may alias x. */
int sixdof_rk4_step(double t, const double x[SIXDOF_NX], const double u[SIXDOF_NU], const sixdof_coeffs *k,
                    double h, double out[SIXDOF_NX], char *msg, size_t n)
{
    double k1[SIXDOF_NX], k2[SIXDOF_NX], k3[SIXDOF_NX], k4[SIXDOF_NX], xs[SIXDOF_NX];
    const double half = 0.5 * h;
    double sixth;
    int i, rc;
    if ((rc = sixdof_rhs(t, x, u, k, k1, msg, n)) != SIXDOF_OK)
        return rc;
    for (i = 0; i < SIXDOF_NX; ++i)
        xs[i] = x[i] + half * k1[i];
    if ((rc = sixdof_rhs(t + half, xs, u, k, k2, msg, n)) != SIXDOF_OK)
        return rc;
    for (i = 0; i < SIXDOF_NX; ++i)
        xs[i] = x[i] + half * k2[i];
    if ((rc = sixdof_rhs(t + half, xs, u, k, k3, msg, n)) != SIXDOF_OK)
        return rc;
    for (i = 0; i < SIXDOF_NX; ++i)
        xs[i] = x[i] + h * k3[i];
    if ((rc = sixdof_rhs(t + h, xs, u, k, k4, msg, n)) != SIXDOF_OK)
        return rc;
    sixth = h / 6.0;
    for (i = 0; i < SIXDOF_NX; ++i)
        out[i] = x[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    return SIXDOF_OK;
}

/* _integrate(): substeps equal RK4 steps of dt = h/substeps at times t + i*dt (no accumulated time) */
int sixdof_integrate(double t, const double x[SIXDOF_NX], const double u[SIXDOF_NU], const sixdof_coeffs *k,
                     double h, int substeps, double out[SIXDOF_NX], char *msg, size_t n)
{
    const double dt = h / substeps;
    int i, rc;
    for (i = 0; i < SIXDOF_NX; ++i)
        out[i] = x[i];
    for (i = 0; i < substeps; ++i)
        if ((rc = sixdof_rk4_step(t + i * dt, out, u, k, dt, out, msg, n)) != SIXDOF_OK)
            return rc;
    return SIXDOF_OK;
}

/* ------------------------------------------------------------------------------------------ */
/* The stateful plant stepped in communication steps (SixDofPlant, what the FMU wraps)         */
/* ------------------------------------------------------------------------------------------ */

static int require_finite(const char *name, const char *suffix, double value, char *msg, size_t n)
{
    char r[SIXDOF_REPR_SIZE];
    if (isfinite(value))
        return SIXDOF_OK;
    sixdof_msg_clear(msg, n);
    sixdof_msg(msg, n, "%s%s = %s is not allowed: it must be a finite real number", name, suffix,
               sixdof_repr(value, r));
    return SIXDOF_ERR_PARAM;
}

/* SixDofPlant.__init__: parameters (every problem), then x0, theta0, t0, n_substeps, on_surface,
 * the first problem only, in this order. pl is written only when everything is accepted. */
int sixdof_init(sixdof_plant *pl, const sixdof_params *p, const double x0[SIXDOF_NX], int substeps, double t0,
                int on_surface, char *msg, size_t n)
{
    char r[SIXDOF_REPR_SIZE];
    sixdof_coeffs k;
    int i, rc;
    if ((rc = sixdof_check_params(p, msg, n)) != SIXDOF_OK)
        return rc;
    for (i = 0; i < SIXDOF_NX; ++i)
        if ((rc = require_finite(sixdof_state_names[i], "0", x0[i], msg, n)) != SIXDOF_OK)
            return rc;
    if (!(-0.5 * PI < x0[SIXDOF_THETA] && x0[SIXDOF_THETA] < 0.5 * PI) || fabs(cos(x0[SIXDOF_THETA])) < COS_THETA_MIN) {
        sixdof_msg(msg, n,
                   "theta0 = %s rad is out of range: allowed (-pi/2, pi/2) rad, away from the Euler-angle "
                   "singularity of eq. (2)",
                   sixdof_repr(x0[SIXDOF_THETA], r));
        return SIXDOF_ERR_PARAM;
    }
    if ((rc = require_finite("t0", "", t0, msg, n)) != SIXDOF_OK)
        return rc;
    if (substeps < 1 || substeps > SIXDOF_MAX_SUBSTEPS) {
        sixdof_msg(msg, n, "n_substeps = %d is out of range: allowed integers [1, 100000]", substeps);
        return SIXDOF_ERR_PARAM;
    }
    if (on_surface != SIXDOF_SURFACE_FLAG && on_surface != SIXDOF_SURFACE_STOP) {
        sixdof_msg(msg, n,
                   "on_surface = %d is not allowed: allowed values are 0 (flag: output surfaced = 1 and a warning, "
                   "the run goes on), 1 (stop: the step that reaches depth <= 0 is refused)",
                   on_surface);
        return SIXDOF_ERR_PARAM;
    }
    if ((rc = sixdof_coefficients(p, &k, msg, n)) != SIXDOF_OK)
        return rc;
    pl->params = *p;
    pl->k = k;
    pl->substeps = substeps;
    pl->on_surface = on_surface;
    pl->u[SIXDOF_DELTA_R] = 0.0;
    pl->u[SIXDOF_DELTA_E] = 0.0;
    pl->u[SIXDOF_DELTA_D] = 0.0;
    pl->u[SIXDOF_THRUST] = THRUST_START;
    for (i = 0; i < SIXDOF_NX; ++i)
        pl->s.x[i] = x0[i];
    pl->s.t = t0;
    pl->s.surfaced = 0;
    pl->s.surfaced_at = 0.0;
    return SIXDOF_OK;
}

void sixdof_set_inputs(sixdof_plant *pl, double delta_r, double delta_e, double delta_d, double thrust)
{
    pl->u[SIXDOF_DELTA_R] = delta_r;
    pl->u[SIXDOF_DELTA_E] = delta_e;
    pl->u[SIXDOF_DELTA_D] = delta_d;
    pl->u[SIXDOF_THRUST] = thrust;
}

/* SixDofPlant.output_values(): outputs of the state (no feedthrough from the inputs), with
 * v, alpha, beta as _flow_angles(), y_dot the vertical row of the kinematics (1) and
 * surfaced = 1 while depth <= 0. */
void sixdof_outputs(const sixdof_plant *pl, double y[SIXDOF_NY])
{
    const double *x = pl->s.x;
    const double theta = x[SIXDOF_THETA], phi = x[SIXDOF_PHI];
    const double vx = x[SIXDOF_VX], vy = x[SIXDOF_VY], vz = x[SIXDOF_VZ];
    const double vxy = sqrt(vx * vx + vy * vy);
    const double cth = cos(theta);
    y[SIXDOF_OUT_X] = x[SIXDOF_X];
    y[SIXDOF_OUT_Y] = x[SIXDOF_Y];
    y[SIXDOF_OUT_Z] = x[SIXDOF_Z];
    y[SIXDOF_OUT_DEPTH] = -x[SIXDOF_Y];
    y[SIXDOF_OUT_PSI] = x[SIXDOF_PSI];
    y[SIXDOF_OUT_THETA] = theta;
    y[SIXDOF_OUT_PHI] = phi;
    y[SIXDOF_OUT_WX] = x[SIXDOF_WX];
    y[SIXDOF_OUT_WY] = x[SIXDOF_WY];
    y[SIXDOF_OUT_WZ] = x[SIXDOF_WZ];
    y[SIXDOF_OUT_VX] = vx;
    y[SIXDOF_OUT_VY] = vy;
    y[SIXDOF_OUT_VZ] = vz;
    y[SIXDOF_OUT_V] = sqrt(vxy * vxy + vz * vz);
    y[SIXDOF_OUT_ALPHA] = -atan2(vy, fabs(vx));
    y[SIXDOF_OUT_BETA] = atan2(vz, vxy);
    y[SIXDOF_OUT_Y_DOT] = sin(theta) * vx + cth * cos(phi) * vy + -cth * sin(phi) * vz;
    y[SIXDOF_OUT_SURFACED] = x[SIXDOF_Y] >= 0.0 ? 1.0 : 0.0;
}

/* SixDofPlant.step(): refuse a step size that is not finite and > 0 and a non-finite input,
 * then advance. */
int sixdof_step(sixdof_plant *pl, double t, double h, char *msg, size_t n)
{
    char r[SIXDOF_REPR_SIZE];
    int i, rc;
    sixdof_msg_clear(msg, n);
    if (!(isfinite(h) && h > 0.0)) {
        sixdof_msg_clear(msg, n);
        sixdof_msg(msg, n, "step size = %s s is out of range: allowed (0, +inf) s", sixdof_repr(h, r));
        return SIXDOF_ERR_PARAM;
    }
    for (i = 0; i < SIXDOF_NU; ++i)
        if ((rc = require_finite(sixdof_input_names[i], "", pl->u[i], msg, n)) != SIXDOF_OK)
            return rc;
    return sixdof_advance(pl, t, h, msg, n);
}

/* SixDofPlant.advance(): integrate from t to t + h with the inputs held; refuse a state that
 * became non-finite (naming the first such variable) and, with on_surface = stop, a step ending
 * at depth <= 0; otherwise take the step. */
int sixdof_advance(sixdof_plant *pl, double t, double h, char *msg, size_t n)
{
    double x[SIXDOF_NX];
    char r1[SIXDOF_REPR_SIZE], r2[SIXDOF_REPR_SIZE], r3[SIXDOF_REPR_SIZE];
    int i, rc, first;
    sixdof_msg_clear(msg, n);
    if ((rc = sixdof_integrate(t, pl->s.x, pl->u, &pl->k, h, pl->substeps, x, msg, n)) != SIXDOF_OK)
        return rc;
    for (i = 0; i < SIXDOF_NX; ++i)
        if (!isfinite(x[i])) {
            sixdof_msg_clear(msg, n);
            sixdof_msg(msg, n, "state %s = %s became non-finite over [%s, %s] s; step not taken", sixdof_state_names[i],
                       sixdof_repr(x[i], r1), sixdof_repr(t, r2), sixdof_repr(t + h, r3));
            return SIXDOF_ERR_DIVERGED;
        }
    first = 0;
    if (x[SIXDOF_Y] >= 0.0) { /* depth <= 0: the free surface the model does not have */
        if (pl->on_surface == SIXDOF_SURFACE_STOP) {
            sixdof_msg_clear(msg, n);
            sixdof_msg(msg, n,
                       "the vehicle reaches the free surface over [%s, %s] s (depth %s m): the 6-DOF model has no "
                       "free surface (on_surface = 1: stop); step not taken",
                       sixdof_repr(t, r1), sixdof_repr(t + h, r2), sixdof_repr(-x[SIXDOF_Y], r3));
            return SIXDOF_ERR_SURFACE;
        }
        if (!pl->s.surfaced) {
            pl->s.surfaced = 1;
            pl->s.surfaced_at = t + h;
            first = 1;
        }
    }
    for (i = 0; i < SIXDOF_NX; ++i)
        pl->s.x[i] = x[i];
    pl->s.t = t + h;
    if (first) { /* the warning the FMU logs once (fmus/plant6dof) */
        sixdof_msg_clear(msg, n);
        sixdof_msg(msg, n,
                   "the vehicle reached the free surface at t = %s s (depth %s m); the 6-DOF model has no free "
                   "surface, so what follows is outside its validity (output surfaced = 1; on_surface = 1 stops "
                   "the run instead)",
                   sixdof_repr(pl->s.surfaced_at, r1), sixdof_repr(-pl->s.x[SIXDOF_Y], r2));
        return SIXDOF_SURFACED;
    }
    return SIXDOF_OK;
}
