/* The paper's 6-DOF AUV plant in C99: kinematics (1)-(2), simplified dynamics (3), Table 1
 * (Section 2.1, Section 6). The twin of auvcosim/models/sixdof.py and sixdof_params.py: the same
 * operations in the same order, so that every state and output is bit-for-bit the Python one.
 * Frame, signs and the equations as implemented: see sixdof.c and the Python module.
 *
 * API (what an FMI layer calls; every function is reentrant, nothing is allocated, no global state):
 *
 *   sixdof_params p;  sixdof_default_params(&p);      Table 1 and the assumed values, SI
 *   ... change fields of p ...                        (the FMU's parameters)
 *   double x0[SIXDOF_NX];  sixdof_section6_state(&p, x0, msg, n);   default initial state
 *   sixdof_plant pl;
 *   rc = sixdof_init(&pl, &p, x0, n_substeps, t0, on_surface, msg, n);   checks everything
 *   pl.u[SIXDOF_DELTA_R] = ...;  (or sixdof_set_inputs)    inputs, held over a step
 *   sixdof_outputs(&pl, y);                           y[SIXDOF_NY], SIXDOF_OUTPUT_NAMES order
 *   rc = sixdof_step(&pl, t, h, msg, n);              checks h and the inputs, then advances
 *   rc = sixdof_advance(&pl, t, h, msg, n);           the same without those checks (for a caller
 *                                                     that made them, as the FMU layer does)
 *   saved = pl.s;  ...  pl.s = saved;                 FMU state save / restore: a plain struct
 *
 * Return codes: SIXDOF_OK (0); SIXDOF_SURFACED (1, not an error: the step was taken and ended
 * at depth <= 0 for the first time with on_surface = SIXDOF_SURFACE_FLAG; msg holds the warning
 * the FMU logs); negative codes are refusals, with msg the Python model's exception message
 * (the FMU layer adds its own prefix): SIXDOF_ERR_PARAM (SixDofParameterError: a bad parameter,
 * initial state, step size or input, or the Euler-angle singularity of eq. (2) inside a step),
 * SIXDOF_ERR_DIVERGED (SixDofDivergenceError), SIXDOF_ERR_SURFACE (SixDofSurfaceError,
 * on_surface = SIXDOF_SURFACE_STOP), SIXDOF_ERR_DOMAIN ("math domain error", the ValueError the
 * Python model raises where it calls math.sin/cos on an infinite angle, i.e. when an RK4 stage
 * overflowed one, or math.sqrt on a negative number, i.e. cruise_speed of non-physical
 * parameters; there also "float division by zero", Python's ZeroDivisionError), or Python's
 * OverflowError of D**2 ("(34, 'Numerical result out of range')", |D| > 1.3e154 m, which the
 * parameter check accepts; sixdof_init returns it after every check, as the Python plant raises
 * it when it computes its coefficients). sixdof_rhs and
 * the integrators expect the coefficients of parameters sixdof_check_params accepts. A refused step leaves the plant unchanged.
 * msg (size n, may be NULL) is always NUL-terminated and truncated to n bytes.
 */
#ifndef AUV_SIXDOF_H
#define AUV_SIXDOF_H

#include <stddef.h>

/* state indices: inertial position (m), Euler angles (rad), body velocities (m/s), body rates (rad/s) */
enum {
    SIXDOF_X, SIXDOF_Y, SIXDOF_Z, SIXDOF_PSI, SIXDOF_THETA, SIXDOF_PHI,
    SIXDOF_VX, SIXDOF_VY, SIXDOF_VZ, SIXDOF_WX, SIXDOF_WY, SIXDOF_WZ,
    SIXDOF_NX
};
/* input indices: equivalent rudder, elevator, differential deflections (rad), thrust (N) */
enum { SIXDOF_DELTA_R, SIXDOF_DELTA_E, SIXDOF_DELTA_D, SIXDOF_THRUST, SIXDOF_NU };
/* output indices, SixDofPlant.OUTPUT_NAMES order */
enum {
    SIXDOF_OUT_X, SIXDOF_OUT_Y, SIXDOF_OUT_Z, SIXDOF_OUT_DEPTH, SIXDOF_OUT_PSI, SIXDOF_OUT_THETA,
    SIXDOF_OUT_PHI, SIXDOF_OUT_WX, SIXDOF_OUT_WY, SIXDOF_OUT_WZ, SIXDOF_OUT_VX, SIXDOF_OUT_VY,
    SIXDOF_OUT_VZ, SIXDOF_OUT_V, SIXDOF_OUT_ALPHA, SIXDOF_OUT_BETA, SIXDOF_OUT_Y_DOT,
    SIXDOF_OUT_SURFACED, SIXDOF_NY
};

#define SIXDOF_OK 0
#define SIXDOF_SURFACED 1
#define SIXDOF_ERR_PARAM (-1)
#define SIXDOF_ERR_DIVERGED (-2)
#define SIXDOF_ERR_SURFACE (-3)
#define SIXDOF_ERR_DOMAIN (-4)

#define SIXDOF_SURFACE_FLAG 0 /* output surfaced = 1 and a warning, the run goes on */
#define SIXDOF_SURFACE_STOP 1 /* the step that reaches depth <= 0 is refused */
#define SIXDOF_MAX_SUBSTEPS 100000

/* Every parameter of the plant (SI), in the field order of SixDofParams; units and sources at
 * sixdof_default_params() in sixdof.c. */
typedef struct sixdof_params {
    double rho, g, L, D;
    double m, J_x, J_y, J_z, x_c, y_c, z_c, delta_G;
    double lambda11, lambda22, lambda33, lambda44, lambda55, lambda66, lambda26, lambda35;
    double thrust_default, M_xp;
    double C_xs;
    double C_y_alpha, C_y_delta_e, C_y_omega_z;
    double C_z_beta, C_z_delta_r, C_z_omega_y;
    double m_x_beta, m_x_delta_r, m_x_delta_d, m_x_omega_x, m_x_omega_y;
    double m_y_beta, m_y_delta_r, m_y_omega_x, m_y_omega_y;
    double m_z_alpha, m_z_delta_e, m_z_omega_z;
} sixdof_params;

#define SIXDOF_NPARAMS 41

/* What the right-hand side uses, the parameter-only products computed once (coefficients()). */
typedef struct sixdof_coeffs {
    double half_rho, area, length, m, neg_m, g_w, dg, m11;
    double c_xs, c_y_alpha, c_y_delta_e, c_y_omega_z, c_z_beta, c_z_delta_r, c_z_omega_y;
    double m_x_beta, m_x_delta_r, m_x_delta_d, m_x_omega_x, m_x_omega_y;
    double m_y_beta, m_y_delta_r, m_y_omega_x, m_y_omega_y;
    double m_z_alpha, m_z_delta_e, m_z_omega_z;
    double x_c, y_c, z_c, m_xp, j44;
    double a11, a12, a22, det_a, b11, b12, b22, det_b;
} sixdof_coeffs;

/* Everything that changes over a run (SixDofPlant.get_state()): copy it to save, back to restore. */
typedef struct sixdof_state {
    double x[SIXDOF_NX]; /* state, SIXDOF_X ... SIXDOF_WZ */
    double t;            /* s, time of x */
    int surfaced;        /* 1 once a step ended at depth <= 0 (surfaced_at is not None) */
    double surfaced_at;  /* s, the first such time (0 while surfaced == 0) */
} sixdof_state;

/* One plant instance (SixDofPlant). */
typedef struct sixdof_plant {
    sixdof_params params;
    sixdof_coeffs k;
    int substeps;
    int on_surface;
    double u[SIXDOF_NU]; /* inputs held over the next step; sixdof_init sets 0, 0, 0, 540 N */
    sixdof_state s;
} sixdof_plant;

extern const char *const sixdof_param_names[SIXDOF_NPARAMS];
extern const char *const sixdof_param_units[SIXDOF_NPARAMS];
extern const char *const sixdof_state_names[SIXDOF_NX];
extern const char *const sixdof_input_names[SIXDOF_NU];
extern const char *const sixdof_output_names[SIXDOF_NY];

void sixdof_default_params(sixdof_params *p);
int sixdof_check_params(const sixdof_params *p, char *msg, size_t n);
int sixdof_coefficients(const sixdof_params *p, sixdof_coeffs *k, char *msg, size_t n);
int sixdof_cruise_speed(const sixdof_params *p, double thrust, double *v, char *msg, size_t n);
int sixdof_section6_state(const sixdof_params *p, double x[SIXDOF_NX], char *msg, size_t n);
int sixdof_rhs(double t, const double x[SIXDOF_NX], const double u[SIXDOF_NU], const sixdof_coeffs *k,
               double dx[SIXDOF_NX], char *msg, size_t n);
int sixdof_rk4_step(double t, const double x[SIXDOF_NX], const double u[SIXDOF_NU], const sixdof_coeffs *k,
                    double h, double out[SIXDOF_NX], char *msg, size_t n);
int sixdof_integrate(double t, const double x[SIXDOF_NX], const double u[SIXDOF_NU], const sixdof_coeffs *k,
                     double h, int substeps, double out[SIXDOF_NX], char *msg, size_t n);

int sixdof_init(sixdof_plant *pl, const sixdof_params *p, const double x0[SIXDOF_NX], int substeps, double t0,
                int on_surface, char *msg, size_t n);
void sixdof_set_inputs(sixdof_plant *pl, double delta_r, double delta_e, double delta_d, double thrust);
void sixdof_outputs(const sixdof_plant *pl, double y[SIXDOF_NY]);
int sixdof_step(sixdof_plant *pl, double t, double h, char *msg, size_t n);
int sixdof_advance(sixdof_plant *pl, double t, double h, char *msg, size_t n);

/* Python's repr() of a double into buf (at least 32 bytes), as the messages write values. */
const char *sixdof_format_real(double x, char *buf);

#endif /* AUV_SIXDOF_H */
