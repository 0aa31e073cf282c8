/* One-channel attitude controller (yaw; pitch uses the same pattern), Sections 3 and 4: the C twin
 * of auvcosim/models/controller.py with its sample-and-hold (sampling.py) and reference filter
 * (reference.py); the same operations in the same order, so the same results to the last bit.
 *
 * Surface (7)-(8): s = (w - psi_d_dot) + lam*e, e = psi - psi_d. Switching sgn(s) or the boundary
 * layer (19) sat(s/phi). Laws: CONTROLLER_LAW_PID (Section 5 baseline), CONTROLLER_LAW_ASMC
 * (13)-(14), CONTROLLER_LAW_ASMC_DO (23), (26)-(30), CONTROLLER_LAW_ASMC_DO_AW (34)-(39); modes
 * CONTROLLER_MODE_LITERAL (the paper as printed) and CONTROLLER_MODE_ROBUST (projection, leakage,
 * freezing during saturation, linear anti-windup). See controller.py for the equations in full.
 *
 * Sampled data: period T = sample_period, sample instants t0 + n*T (integer counter). At a sample
 * instant the outputs are computed from the inputs present then (direct feedthrough); the state
 * (reference filter: exact over T; estimates, observer, integrator, anti-windup: explicit Euler
 * over T) advances once per sample instant in [t, t + h) of a step; between samples every output
 * holds its value of the last sample.
 *
 * Inputs, in this order (CONTROLLER_N_INPUTS): angle psi (rad), rate w (rad/s), regressor beta
 * (rad), realised deflection delta (rad), stop deficit du (rad), setpoint (rad). Outputs, in this
 * order (CONTROLLER_N_OUTPUTS): u, s, e, r, psi_d, psi_d_dot, psi_d_ddot, h_hat1, h_hat2, b_hat,
 * rho_hat, D_hat, g_hat, mu_hat, c3_hat, w_hat, w_aw.
 *
 * API (for a C FMI layer; no allocation, no global state, one controller_model per instance):
 *
 *     controller_params p;  controller_default_params(&p);   then set fields from FMU parameters
 *     controller_check(&p, msg, n)        AUV_OK, or AUV_E_PARAM and a message naming the parameter
 *     controller_init(&m, &p, t0, msg, n) controller_check + start time; initial estimates
 *     controller_outputs(&m, in, out, msg, n)   outputs at m.s.t for the inputs in[] (AUV_OK, or
 *                                         AUV_E_INTERNAL when the square-wave phase overflows)
 *     controller_step(&m, t, h, in, msg, n)     checks h and the inputs (state unchanged if refused),
 *                                         then controller_advance
 *     controller_advance(&m, t, h, in, msg, n)  every sample instant in [t, t + h), no input checks;
 *                                         AUV_E_DIVERGED (a state or u not finite: that sample is not
 *                                         taken, the samples before it are, m.s.t is not moved);
 *                                         AUV_E_PARAM if t + h is not finite (Python's loop would never
 *                                         end there; the FMU layer refuses such steps before)
 *     controller_set_state(&m, &saved)    restore a saved m.s (clears the evaluation cache, as
 *                                         Controller.set_state does)
 *
 * Every int function returns AUV_OK or an error code of auv_common.h with a one-line message in
 * msg; AUV_E_INTERNAL stands where Python raises another exception than ParameterError (the
 * square-wave phase overflowing math.floor; (36) dividing by |w_aw|^2 = 0 when iota < 1.5e-162),
 * with Python's "<Exception>: <text>".
 *
 * The state m.s (controller_state) is a plain struct: copy it to save an FMU state; restore it with
 * controller_set_state. It holds the sample clock (n, t, t0, held outputs), the 13 internal states
 * (CONTROLLER_STATE_NAMES order of controller.py) and the evaluation of the pending sample (an
 * exact cache of the law, keyed by the sample and the inputs it used, as in Controller._evaluate).
 */
#ifndef AUV_CONTROLLER_H
#define AUV_CONTROLLER_H

#include <stddef.h>

#define CONTROLLER_LAW_PID 0
#define CONTROLLER_LAW_ASMC 1
#define CONTROLLER_LAW_ASMC_DO 2
#define CONTROLLER_LAW_ASMC_DO_AW 3
#define CONTROLLER_MODE_LITERAL 0
#define CONTROLLER_MODE_ROBUST 1
#define CONTROLLER_SWITCH_SGN 0
#define CONTROLLER_SWITCH_BOUNDARY 1
#define CONTROLLER_SETPOINT_INPUT 0
#define CONTROLLER_SETPOINT_SQUARE 1
#define CONTROLLER_DU_PAPER 0
#define CONTROLLER_DU_DEFICIT 1

#define CONTROLLER_N_INPUTS 6
#define CONTROLLER_N_OUTPUTS 17
#define CONTROLLER_N_STATES 13

/* internal states (controller.STATE_NAMES) */
enum {
    CONTROLLER_I_PSI_D,
    CONTROLLER_I_PSI_D_DOT,
    CONTROLLER_I_H1,
    CONTROLLER_I_H2,
    CONTROLLER_I_B,
    CONTROLLER_I_RHO,
    CONTROLLER_I_D,
    CONTROLLER_I_G,
    CONTROLLER_I_MU,
    CONTROLLER_I_C3,
    CONTROLLER_I_WHAT,
    CONTROLLER_I_WAW,
    CONTROLLER_I_INT
};

/* Field order and meaning of controller.ControllerParams (SI). */
typedef struct {
    int law, mode, switching;
    double sample_period; /* s */
    double t_enable;      /* s, u held at 0 before this time */
    double wn_ref;        /* rad/s, reference filter */
    double lam;           /* 1/s, surface (7) */
    double tau;           /* 1/s, reaching law */
    double k;             /* rad/s^2, switching gain */
    double phi;           /* rad/s, boundary layer (19) */
    double k1, k2, k3;    /* (14) */
    double k01, k02, k03, k04, k05, k06, k07, k08; /* (30)/(39); k08 the implicit 1 of c3_hat_dot */
    double kstar;         /* 1/s, anti-windup (36) */
    double iota;          /* rad/s, dead band of (36) */
    double c3bar;         /* 1/s^2, Assumption 2 upper bound */
    double kp, ki, kd;    /* PID */
    double h1_0, h2_0, rho_0, b_0, g_0, mu_0, w_hat_0, D_hat_0, c3_hat_0, w_aw_0; /* initial estimates */
    double b_min, b_max;  /* s^2, robust projection of b_hat */
    double c3_min;        /* 1/s^2, robust projection lower bound for c3_hat */
    double rho_max;       /* rad/s^2, bound on rho_hat */
    double sigma_rho;     /* 1/s, leakage of rho_hat */
    int freeze_on_saturation;
    int setpoint_source;
    double square_amplitude; /* rad */
    double square_period;    /* s */
    int du_source;
    int dz_inverse;          /* PID only: 1 = the command through the nominal dead-zone inverse (DZI) */
    double dzi_m_l, dzi_m_r; /* 1, nominal dead-zone slopes of DZI, Section 5 (20)-(22) */
    double dzi_b_l, dzi_b_r; /* rad, nominal dead-zone widths of DZI, Section 5 */
} controller_params;

typedef struct {
    /* sample clock (sampling.SampledSystem) */
    long long n;                           /* index of the next sample instant t0 + n*T */
    double t, t0;                          /* s */
    int held_valid;                        /* held holds the outputs of the last processed sample */
    double held[CONTROLLER_N_OUTPUTS];
    double x[CONTROLLER_N_STATES];         /* internal states */
    /* evaluation of the pending sample (Controller._cache) */
    int cache_valid;
    long long cache_n;
    double cache_key[4];                   /* psi, w, beta, setpoint input (unused with the square wave) */
    double cache_r;                        /* setpoint used */
    double cache_out[CONTROLLER_N_OUTPUTS];
    double cache_xdot[CONTROLLER_N_STATES];
} controller_state;

typedef struct {
    controller_params p;
    controller_state s;
    double period, tol, decay, enable_from; /* T, 1e-6*T, exp(-wn_ref*T), t_enable - tol */
    int square;                             /* setpoint_source == CONTROLLER_SETPOINT_SQUARE */
} controller_model;

void controller_default_params(controller_params *p);
int controller_check(const controller_params *p, char *msg, size_t n);
int controller_init(controller_model *m, const controller_params *p, double t0, char *msg, size_t n);
int controller_square_wave(double t, double amplitude, double period, double t0, double *value, char *msg, size_t n);
void controller_filter_step_exact(const double x[2], double r, double wn, double T, double decay, double out[2]);
void controller_evaluate_outputs(const double x[CONTROLLER_N_STATES], double psi, double w, double beta, double r,
                                 const controller_params *p, int enabled, double out[CONTROLLER_N_OUTPUTS],
                                 double xdot[CONTROLLER_N_STATES]);
int controller_feedback_rates(const double x[CONTROLLER_N_STATES], double xdot[CONTROLLER_N_STATES], double w,
                              double s, double u, double delta, double du, const controller_params *p, char *msg,
                              size_t n);
void controller_advance_state(const double x[CONTROLLER_N_STATES], const double xdot[CONTROLLER_N_STATES], double r,
                              const controller_params *p, double decay, double out[CONTROLLER_N_STATES]);
int controller_outputs(controller_model *m, const double in[CONTROLLER_N_INPUTS], double out[CONTROLLER_N_OUTPUTS],
                       char *msg, size_t n);
int controller_step(controller_model *m, double t, double h, const double in[CONTROLLER_N_INPUTS], char *msg,
                    size_t n);
int controller_advance(controller_model *m, double t, double h, const double in[CONTROLLER_N_INPUTS], char *msg,
                       size_t n);
void controller_set_state(controller_model *m, const controller_state *s);
size_t controller_model_size(void);

#endif
