/* Section 6 climb guidance (paper notes §6): the AUV keeps its depth for t_switch = 4 s with a
 * fixed depth law, then climbs with the pitch controller (theta_d = 40 deg); yaw held at psi_d by
 * the yaw controller, roll by a PD law; the laws run every 0.1 s with zero-order hold.
 *
 * The twin of auvcosim/models/guidance.py (laws, phase, outputs) and of the sample-and-hold of
 * auvcosim/models/sampling.py (SampledSystem): same operations, same order, same messages.
 *
 * Laws (Section 6) with a sign factor each (guidance.py explains why -1 is the default):
 *   depth keeping (t < t_switch):  delta_e = s_y * (k_y*(y - y_d) + k_ydot*y_dot + k_wz*omega_z)
 *   roll PD (always):              delta_d = s_phi * (k_phi*phi + k_wx*omega_x)
 * Outputs: delta_e_cmd (depth law in phase 0, u_pitch in phase 1), delta_r_cmd = u_yaw,
 * delta_d_cmd, theta_setpoint (theta before t_switch with SETPOINT_TRACK, else theta_d),
 * psi_setpoint = psi_d, phase (0 depth keeping, 1 climb).
 */
#include "guidance.h"

#include "sixdof_common.h"

#define PI 3.141592653589793 /* math.pi */
#define DEG (PI / 180.0)     /* rad per degree (guidance.py DEG) */

const char *const guidance_input_names[GUIDANCE_NU] = {"y", "y_dot", "omega_z", "phi",
                                                       "omega_x", "theta", "u_pitch", "u_yaw"};
const char *const guidance_output_names[GUIDANCE_NY] = {"delta_e_cmd", "delta_r_cmd", "delta_d_cmd",
                                                        "theta_setpoint", "psi_setpoint", "phase"};

/* GuidanceParams() defaults: Section 6; the signs and the pre-switch setpoint are our choices */
void guidance_default_params(guidance_params *p)
{
    p->t_switch = 4.0;        /* s, Section 6: depth keeping for the first 4 s */
    p->y_d = -30.0;           /* m, Section 6: depth 30 m (y is height) */
    p->theta_d = 40.0 * DEG;  /* rad, Section 6: climb with theta_d = 40 deg */
    p->psi_d = 0.0;           /* rad, Section 6: desired yaw 0 */
    p->k_y = 0.25;            /* rad/m, Section 6 depth law, coefficient of (y - y_d) */
    p->k_ydot = 0.1;          /* rad s/m, Section 6 depth law, coefficient of y_dot */
    p->k_wz = 0.2;            /* s, Section 6 depth law, coefficient of omega_z */
    p->depth_law_sign = -1;   /* 1, +1 as printed; -1 stabilises our 6-DOF frame (guidance.py) */
    p->k_phi = -0.5;          /* 1, Section 6 roll PD, coefficient of phi */
    p->k_wx = 0.1;            /* s, Section 6 roll PD, coefficient of omega_x */
    p->roll_law_sign = -1;    /* 1, +1 as printed; -1 stabilises our 6-DOF frame (guidance.py) */
    p->pre_switch_setpoint = GUIDANCE_SETPOINT_TRACK;
    p->sample_period = 0.1;   /* s, Section 6: "the control implements every 0.1 s" */
}

/* errors.require_finite */
static int require_finite(const char *name, double value, char *msg, size_t n)
{
    char r[SIXDOF_REPR_SIZE];
    if (isfinite(value))
        return GUIDANCE_OK;
    sixdof_msg_clear(msg, n);
    sixdof_msg(msg, n, "%s = %s is not allowed: it must be a finite real number", name, sixdof_repr(value, r));
    return GUIDANCE_ERR_PARAM;
}

/* errors.require_range with open bounds (low, high); high = +inf stands for "no upper bound" */
static int require_open_range(const char *name, double value, double low, double high, const char *unit, char *msg,
                              size_t n)
{
    char r[SIXDOF_REPR_SIZE], lo[SIXDOF_REPR_SIZE], hi[SIXDOF_REPR_SIZE];
    int rc = require_finite(name, value, msg, n);
    if (rc != GUIDANCE_OK)
        return rc;
    if (value > low && (isinf(high) || value < high))
        return GUIDANCE_OK;
    sixdof_msg_clear(msg, n);
    sixdof_msg(msg, n, "%s = %s %s is out of range: allowed (%s, %s) %s", name, sixdof_repr(value, r), unit,
               sixdof_repr(low, lo), isinf(high) ? "+inf" : sixdof_repr(high, hi), unit);
    return GUIDANCE_ERR_PARAM;
}

/* errors.require_choice for the sign factors (SIGNS) */
static int require_sign(const char *name, int value, char *msg, size_t n)
{
    if (value == 1 || value == -1)
        return GUIDANCE_OK;
    sixdof_msg_clear(msg, n);
    sixdof_msg(msg, n, "%s = %d is not allowed: allowed values are 1 (as printed in Section 6), -1 (reversed)", name,
               value);
    return GUIDANCE_ERR_PARAM;
}

/* GuidanceParams.check(): the first parameter out of its allowed range, in this order */
int guidance_check_params(const guidance_params *p, char *msg, size_t n)
{
    const char *names[] = {"y_d", "theta_d", "psi_d", "k_y", "k_ydot", "k_wz", "k_phi", "k_wx"};
    const double values[] = {p->y_d, p->theta_d, p->psi_d, p->k_y, p->k_ydot, p->k_wz, p->k_phi, p->k_wx};
    int i, rc;
    sixdof_msg_clear(msg, n);
    if ((rc = require_open_range("sample_period", p->sample_period, 0.0, HUGE_VAL, "s", msg, n)) != GUIDANCE_OK)
        return rc;
    if ((rc = require_finite("t_switch", p->t_switch, msg, n)) != GUIDANCE_OK)
        return rc;
    for (i = 0; i < 8; ++i)
        if ((rc = require_finite(names[i], values[i], msg, n)) != GUIDANCE_OK)
            return rc;
    if ((rc = require_open_range("theta_d", p->theta_d, -PI / 2, PI / 2, "rad", msg, n)) != GUIDANCE_OK)
        return rc;
    if ((rc = require_sign("depth_law_sign", p->depth_law_sign, msg, n)) != GUIDANCE_OK)
        return rc;
    if ((rc = require_sign("roll_law_sign", p->roll_law_sign, msg, n)) != GUIDANCE_OK)
        return rc;
    if (p->pre_switch_setpoint != GUIDANCE_SETPOINT_THETA_D && p->pre_switch_setpoint != GUIDANCE_SETPOINT_TRACK) {
        sixdof_msg(msg, n,
                   "pre_switch_setpoint = %d is not allowed: allowed values are 0 (theta_d always), "
                   "1 (the measured pitch before t_switch, theta_d after)",
                   p->pre_switch_setpoint);
        return GUIDANCE_ERR_PARAM;
    }
    return GUIDANCE_OK;
}

/* Section 6 depth law: delta_e = depth_law_sign * (k_y*(y - y_d) + k_ydot*y_dot + k_wz*omega_z) [rad] */
double guidance_depth_law(double y, double y_dot, double omega_z, const guidance_params *p)
{
    return p->depth_law_sign * (p->k_y * (y - p->y_d) + p->k_ydot * y_dot + p->k_wz * omega_z);
}

/* Section 6 roll PD: delta_d = roll_law_sign * (k_phi*phi + k_wx*omega_x) [rad] */
double guidance_roll_law(double phi, double omega_x, const guidance_params *p)
{
    return p->roll_law_sign * (p->k_phi * phi + p->k_wx * omega_x);
}

/* Phase of the sample instant ts: climb when ts >= t_switch - tol */
int guidance_phase_at(double ts, const guidance_params *p, double tol)
{
    return ts >= p->t_switch - tol ? GUIDANCE_PHASE_CLIMB : GUIDANCE_PHASE_DEPTH;
}

/* evaluate_values(): the outputs at the sample instant ts for the inputs in (GUIDANCE_IN_* order) */
void guidance_evaluate(double ts, const double in[GUIDANCE_NU], const guidance_params *p, double tol,
                       double out[GUIDANCE_NY])
{
    const int phase = guidance_phase_at(ts, p, tol);
    const int climb = phase == GUIDANCE_PHASE_CLIMB;
    if (climb)
        out[GUIDANCE_OUT_DELTA_E_CMD] = in[GUIDANCE_IN_U_PITCH];
    else
        out[GUIDANCE_OUT_DELTA_E_CMD] = guidance_depth_law(in[GUIDANCE_IN_Y], in[GUIDANCE_IN_Y_DOT], in[GUIDANCE_IN_WZ], p);
    out[GUIDANCE_OUT_DELTA_R_CMD] = in[GUIDANCE_IN_U_YAW];
    out[GUIDANCE_OUT_DELTA_D_CMD] = guidance_roll_law(in[GUIDANCE_IN_PHI], in[GUIDANCE_IN_WX], p);
    if (climb || p->pre_switch_setpoint == GUIDANCE_SETPOINT_THETA_D)
        out[GUIDANCE_OUT_THETA_SETPOINT] = p->theta_d;
    else
        out[GUIDANCE_OUT_THETA_SETPOINT] = in[GUIDANCE_IN_THETA];
    out[GUIDANCE_OUT_PSI_SETPOINT] = p->psi_d;
    out[GUIDANCE_OUT_PHASE] = (double)phase;
}

/* ClimbGuidance.__init__ / SampledSystem.__init__: parameters, then the start time */
int guidance_init(guidance_model *g, const guidance_params *p, double t0, char *msg, size_t n)
{
    int i, rc;
    if ((rc = guidance_check_params(p, msg, n)) != GUIDANCE_OK)
        return rc;
    if ((rc = require_finite("start time", t0, msg, n)) != GUIDANCE_OK)
        return rc;
    g->params = *p;
    g->period = p->sample_period;
    g->tol = 1e-6 * p->sample_period;
    for (i = 0; i < GUIDANCE_NU; ++i)
        g->u[i] = 0.0;
    g->s.n = 0;
    g->s.t = t0;
    g->s.t0 = t0;
    g->s.has_held = 0;
    for (i = 0; i < GUIDANCE_NY; ++i)
        g->s.held[i] = 0.0;
    return GUIDANCE_OK;
}

/* SampledSystem.output_values(): at a sample instant (t_n = t0 + n*T within tol of the current
 * time, or before the first sample) the outputs of the current inputs, else the held ones */
void guidance_outputs(const guidance_model *g, double out[GUIDANCE_NY])
{
    const double ts = g->s.t0 + g->s.n * g->period;
    int i;
    if (ts <= g->s.t + g->tol || !g->s.has_held) {
        guidance_evaluate(ts, g->u, &g->params, g->tol, out);
        return;
    }
    for (i = 0; i < GUIDANCE_NY; ++i)
        out[i] = g->s.held[i];
}

/* SampledSystem.step(): refuse a step size that is not > 0 and a non-finite input, as the Python
 * model does; also refuse a step whose end t + h is not finite, on which the Python model's
 * sample loop never ends (it does not refuse it); then advance. */
int guidance_step(guidance_model *g, double t, double h, char *msg, size_t n)
{
    char r1[SIXDOF_REPR_SIZE], r2[SIXDOF_REPR_SIZE];
    int i, rc;
    sixdof_msg_clear(msg, n);
    if (!(h > 0.0) && (rc = require_open_range("step size", h, 0.0, HUGE_VAL, "s", msg, n)) != GUIDANCE_OK)
        return rc;
    for (i = 0; i < GUIDANCE_NU; ++i)
        if ((rc = require_finite(guidance_input_names[i], g->u[i], msg, n)) != GUIDANCE_OK)
            return rc;
    if (!(t + h - g->tol < HUGE_VAL)) {
        sixdof_msg(msg, n, "step from t = %s s by h = %s s does not end at a finite time: refused",
                   sixdof_repr(t, r1), sixdof_repr(h, r2));
        return GUIDANCE_ERR_PARAM;
    }
    guidance_advance(g, t, h);
    return GUIDANCE_OK;
}

/* SampledSystem.advance(): process every sample instant in [t, t + h) with the inputs held
 * (a sample instant within tol of t + h stays pending), then the time is t + h */
void guidance_advance(guidance_model *g, double t, double h)
{
    const double end = t + h;
    const double limit = end - g->tol;
    const double t0 = g->s.t0, period = g->period;
    double ts;
    for (;;) {
        ts = t0 + g->s.n * period;
        if (ts > limit)
            break;
        guidance_evaluate(ts, g->u, &g->params, g->tol, g->s.held);
        g->s.has_held = 1;
        g->s.n += 1;
    }
    g->s.t = end;
}
