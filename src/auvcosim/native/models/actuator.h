/* Rudder actuator: fin mixing, non-symmetric dead-zone, saturation, allocation, servo dynamics.
 * The C twin of auvcosim/models/actuator.py (same operations in the same order, same results
 * to the last bit).
 *
 * Per fin: delta = sat(DZ(f)), f = M [delta_d, delta_e, delta_r]' the fin commands.
 *     DZ(u) = m_r*(u - b_r) if u >= b_r;  0 if -b_l < u < b_r;  m_l*(u + b_l) if u <= -b_l   (20)-(22)
 *     sat(v) = clip(v, -delta_max, +delta_max)                                                (35)
 * Layouts ACTUATOR_LAYOUT_PLUS (cruciform) and ACTUATOR_LAYOUT_X (paper notes §3, the missing
 * eq. 48), allocation ACTUATOR_ALLOC_CLIP (per fin) or ACTUATOR_ALLOC_SCALE (one common factor),
 * optional servo lag tau_servo and rate limit rate_max (0 = off).
 *
 * Inputs: the commands delta_r_cmd, delta_e_cmd, delta_d_cmd (rad). Outputs, in this order
 * (ACTUATOR_N_OUTPUTS): fin1..fin4, delta_r, delta_e, delta_d (realised, M+ delta) and the
 * saturation deficits du_r, du_e, du_d (M+ (delta - DZ(f))), rad.
 *
 * API (for a C FMI layer; no allocation, no global state, one actuator_model per instance):
 *
 *     actuator_params p;  actuator_default_params(&p);   then set fields from FMU parameters
 *     actuator_check(&p, msg, n)          AUV_OK, or AUV_E_PARAM and a message naming the parameter
 *     actuator_init(&m, &p, msg, n)       actuator_check; fins at 0 (Actuator.__init__)
 *     actuator_initialize(&m, r, e, d)    servo states at the static target of the initial commands
 *                                         (the FMU calls it when initialization ends)
 *     actuator_outputs(&m, r, e, d, out)  every output for the current commands (direct
 *                                         feedthrough when the servo dynamics are off)
 *     actuator_step(&m, t, h, r, e, d, msg, n)   checks h and the commands, then actuator_advance
 *     actuator_advance(&m, t, h, r, e, d)        servo states over [t, t + h], no checks
 *
 * The state m.s (actuator_state: the four fin angles) is a plain struct: copy it to save an FMU
 * state, copy it back to restore.
 */
#ifndef AUV_ACTUATOR_H
#define AUV_ACTUATOR_H

#include <stddef.h>

#define ACTUATOR_LAYOUT_PLUS 0
#define ACTUATOR_LAYOUT_X 1
#define ACTUATOR_ALLOC_CLIP 0
#define ACTUATOR_ALLOC_SCALE 1
#define ACTUATOR_N_FINS 4
#define ACTUATOR_N_OUTPUTS 10 /* fin1..fin4, delta_r, delta_e, delta_d, du_r, du_e, du_d */

typedef struct {
    int layout;       /* ACTUATOR_LAYOUT_PLUS or ACTUATOR_LAYOUT_X */
    int allocation;   /* ACTUATOR_ALLOC_CLIP or ACTUATOR_ALLOC_SCALE */
    double m_l, m_r;  /* 1, dead-zone slopes left/right, > 0 (Section 5: 0.3, 0.12) */
    double b_l, b_r;  /* rad, dead-zone widths, [0, pi/2] (Section 5: 1.3 deg, 1 deg) */
    double delta_max; /* rad, mechanical stop, (0, pi/2] (Section 5, eq. 35: 12 deg) */
    double tau_servo; /* s, first-order servo lag, 0 = off */
    double rate_max;  /* rad/s, fin rate limit, 0 = off */
} actuator_params;

typedef struct {
    double fins[ACTUATOR_N_FINS]; /* servo states (rad), used when the servo dynamics are on */
} actuator_state;

typedef struct {
    actuator_params p;
    actuator_state s;
    int dynamic;       /* tau_servo > 0 or rate_max > 0 */
    double m[4][3];    /* mixing matrix M of the layout (rows fins, columns d, e, r) */
    double pinv[3][4]; /* its pseudo-inverse M+ (rows d, e, r) */
} actuator_model;

void actuator_default_params(actuator_params *p);
int actuator_check(const actuator_params *p, char *msg, size_t n);
int actuator_init(actuator_model *m, const actuator_params *p, char *msg, size_t n);
double actuator_dead_zone(double u, double m_l, double m_r, double b_l, double b_r);
double actuator_saturate(double v, double limit);
void actuator_static_fins(const actuator_model *m, double d, double e, double r, double delta[4], double dz[4]);
void actuator_initialize(actuator_model *m, double cmd_r, double cmd_e, double cmd_d);
void actuator_outputs(const actuator_model *m, double cmd_r, double cmd_e, double cmd_d,
                      double out[ACTUATOR_N_OUTPUTS]);
int actuator_step(actuator_model *m, double t, double h, double cmd_r, double cmd_e, double cmd_d, char *msg,
                  size_t n);
void actuator_advance(actuator_model *m, double t, double h, double cmd_r, double cmd_e, double cmd_d);
size_t actuator_model_size(void);

#endif
