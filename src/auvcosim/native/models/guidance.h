/* The Section 6 climb guidance in C99: phase switch, depth-keeping law, roll PD and the attitude
 * setpoints, sampled with zero-order hold. The twin of auvcosim/models/guidance.py and the
 * sample-and-hold of auvcosim/models/sampling.py: the same operations in the same order, so every
 * output is bit-for-bit the Python one (tests/native/test_guidance_b2b.py).
 *
 * API (what an FMI layer calls; reentrant, nothing allocated, no global state):
 *
 *   guidance_params p;  guidance_default_params(&p);    Section 6 values, SI
 *   guidance_model g;
 *   rc = guidance_init(&g, &p, t0, msg, n);             checks the parameters and t0
 *   g.u[GUIDANCE_IN_Y] = ...;                           inputs (GUIDANCE_IN_* order), held over a step
 *   guidance_outputs(&g, y);                            y[GUIDANCE_NY] at the current time for the
 *                                                       current inputs (direct feedthrough at a sample)
 *   rc = guidance_step(&g, t, h, msg, n);               checks h and the inputs, then advances
 *   guidance_advance(&g, t, h);                         the same without checks (the caller checked
 *                                                       h > 0, t + h finite and the inputs)
 *   saved = g.s;  ...  g.s = saved;                     FMU state save / restore: a plain struct
 *
 * Return codes: GUIDANCE_OK (0) or GUIDANCE_ERR_PARAM (-1: ParameterError, msg the Python model's
 * message, NUL-terminated, truncated to n bytes; msg may be NULL). A refused step changes nothing.
 */
#ifndef AUV_GUIDANCE_H
#define AUV_GUIDANCE_H

#include <stddef.h>

enum {
    GUIDANCE_IN_Y, GUIDANCE_IN_Y_DOT, GUIDANCE_IN_WZ, GUIDANCE_IN_PHI, GUIDANCE_IN_WX,
    GUIDANCE_IN_THETA, GUIDANCE_IN_U_PITCH, GUIDANCE_IN_U_YAW, GUIDANCE_NU
};
enum {
    GUIDANCE_OUT_DELTA_E_CMD, GUIDANCE_OUT_DELTA_R_CMD, GUIDANCE_OUT_DELTA_D_CMD,
    GUIDANCE_OUT_THETA_SETPOINT, GUIDANCE_OUT_PSI_SETPOINT, GUIDANCE_OUT_PHASE, GUIDANCE_NY
};

#define GUIDANCE_OK 0
#define GUIDANCE_ERR_PARAM (-1)

#define GUIDANCE_PHASE_DEPTH 0
#define GUIDANCE_PHASE_CLIMB 1
#define GUIDANCE_SETPOINT_THETA_D 0 /* theta_setpoint = theta_d always */
#define GUIDANCE_SETPOINT_TRACK 1   /* the measured pitch before t_switch, theta_d after */

/* GuidanceParams, field order and units of guidance.py */
typedef struct guidance_params {
    double t_switch;         /* s */
    double y_d;              /* m (height; depth = -y_d) */
    double theta_d;          /* rad, in (-pi/2, pi/2) */
    double psi_d;            /* rad */
    double k_y;              /* rad/m */
    double k_ydot;           /* rad s/m */
    double k_wz;             /* s */
    int depth_law_sign;      /* +1 or -1 */
    double k_phi;            /* 1 */
    double k_wx;             /* s */
    int roll_law_sign;       /* +1 or -1 */
    int pre_switch_setpoint; /* GUIDANCE_SETPOINT_THETA_D or GUIDANCE_SETPOINT_TRACK */
    double sample_period;    /* s, > 0 */
} guidance_params;

/* The sample clock and held outputs (SampledSystem.clock_state()): copy to save, back to restore. */
typedef struct guidance_state {
    long long n;              /* index of the next sample instant t0 + n*T */
    double t;                 /* s, current time */
    double t0;                /* s, start time */
    int has_held;             /* 0 until the first sample is processed (held is None) */
    double held[GUIDANCE_NY]; /* outputs of the last processed sample */
} guidance_state;

typedef struct guidance_model {
    guidance_params params;
    double period;         /* s, = params.sample_period */
    double tol;            /* s, 1e-6*T: a time within this of a sample instant is on it */
    double u[GUIDANCE_NU]; /* inputs; guidance_init sets 0 (the FMU's start values) */
    guidance_state s;
} guidance_model;

extern const char *const guidance_input_names[GUIDANCE_NU];
extern const char *const guidance_output_names[GUIDANCE_NY];

void guidance_default_params(guidance_params *p);
int guidance_check_params(const guidance_params *p, char *msg, size_t n);
double guidance_depth_law(double y, double y_dot, double omega_z, const guidance_params *p);
double guidance_roll_law(double phi, double omega_x, const guidance_params *p);
int guidance_phase_at(double ts, const guidance_params *p, double tol);
void guidance_evaluate(double ts, const double in[GUIDANCE_NU], const guidance_params *p, double tol,
                       double out[GUIDANCE_NY]);

int guidance_init(guidance_model *g, const guidance_params *p, double t0, char *msg, size_t n);
void guidance_outputs(const guidance_model *g, double out[GUIDANCE_NY]);
int guidance_step(guidance_model *g, double t, double h, char *msg, size_t n);
void guidance_advance(guidance_model *g, double t, double h);

#endif /* AUV_GUIDANCE_H */
