/* Reduced heading (yaw) plant of Sections 2.2 and 5: the C twin of auvcosim/models/heading.py.
 *
 *     psi_dot  = w                                       (4)
 *     w_dot    = c1*w + c2*beta + c3*delta_r + D         (5)  D = f + d(t)
 *     beta_dot = c4*w + c5*beta + c6*delta_r             (sideslip row from the v_z row of (3))
 *
 * State x = [psi, w, beta] (rad, rad/s, rad); inputs delta_r (rad) and D (rad/s^2); outputs psi, w,
 * beta and the Section 5 disturbance d (rad/s^2, 0 when off). Fixed-step classical RK4 with
 * n_substeps equal sub-steps per communication step, the same floating-point operations in the
 * same order as HeadingPlant.advance, so every result is the same to the last bit.
 *
 * API (for a C FMI layer; no allocation, no global state, one heading_model per instance):
 *
 *     heading_params p;  heading_default_params(&p);   then set fields from FMU parameters
 *     heading_check(&p, msg, n)          AUV_OK, or AUV_E_PARAM and a message naming the parameter
 *     heading_init(&m, &p, t0, msg, n)   heading_check + initial state checks; m ready at t0
 *     heading_outputs(&m, out, msg, n)   out[HEADING_N_OUTPUTS] = psi, w, beta, d at m.s.t
 *     heading_step(&m, t, h, delta_r, D, msg, n)   checks h and the inputs (state unchanged if refused),
 *                                                  then heading_advance
 *     heading_advance(&m, t, h, delta_r, D, msg, n)   RK4 over [t, t + h], no checks
 *
 * Every int function returns AUV_OK or an error code of auv_common.h with a one-line message in
 * msg: AUV_E_PARAM for a refused parameter or input, AUV_E_INTERNAL where Python raises another
 * exception (d(t) at an infinite time: math.sin raises "math domain error"); the state is then
 * unchanged.
 *
 * The state m.s (heading_state) is a plain struct: copy it to save an FMU state, copy it back to
 * restore; it holds everything the model needs to continue bit-identically (the d(t) cache is
 * an exact cache and may be copied or cleared, d_valid = 0, without changing any result).
 * Messages are those of the Python model (auvcosim/models/errors.py); n >= AUV_MSG_LEN never
 * truncates one.
 */
#ifndef AUV_HEADING_H
#define AUV_HEADING_H

#include <stddef.h>

#define HEADING_N_STATES 3
#define HEADING_N_OUTPUTS 4 /* psi, w, beta, d */
#define HEADING_PSI 0
#define HEADING_W 1
#define HEADING_BETA 2

typedef struct {
    double c1;                /* 1/s, yaw damping, eq. (5) */
    double c2;                /* 1/s^2, sideslip coupling, eq. (5) */
    double c3;                /* 1/s^2 per rad of rudder, eq. (5); > 0 (Assumption 2) */
    double c4;                /* 1, sideslip row */
    double c5;                /* 1/s, sideslip row */
    double c6;                /* 1/s per rad, sideslip row */
    int disturbance;          /* 1: add the Section 5 d(t) to D */
    double disturbance_scale; /* 1, d(t) multiplier (reading C: 1, U1: pi/180) */
    double psi0, w0, beta0;   /* rad, rad/s, rad: initial state */
    int n_substeps;           /* RK4 sub-steps per communication step, 1..100000 */
} heading_params;

typedef struct {
    double x[HEADING_N_STATES]; /* psi, w, beta */
    double t;                   /* s, current time */
    int d_valid;                /* d_time, d_value hold d(d_time) (HeadingPlant._d_time is not None) */
    double d_time;
    double d_value;
} heading_state;

typedef struct {
    heading_params p;
    heading_state s;
} heading_model;

void heading_default_params(heading_params *p);
int heading_check(const heading_params *p, char *msg, size_t n);
int heading_init(heading_model *m, const heading_params *p, double t0, char *msg, size_t n);
double heading_disturbance(double t, double scale);
int heading_rhs(const heading_params *p, double t, const double x[3], double delta_r, double d_in, double xdot[3],
                char *msg, size_t n);
int heading_outputs(heading_model *m, double out[HEADING_N_OUTPUTS], char *msg, size_t n);
int heading_step(heading_model *m, double t, double h, double delta_r, double d_in, char *msg, size_t n);
int heading_advance(heading_model *m, double t, double h, double delta_r, double d_in, char *msg, size_t n);
size_t heading_model_size(void);

#endif
