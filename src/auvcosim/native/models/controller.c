/* Attitude controller, Sections 3 and 4 (PID, ASMC (13)-(14), ASMC + observer (26)-(30), ASMC +
 * observer + anti-windup (34)-(39), boundary layer (19), surface (7)-(8)), its sample-and-hold
 * and its reference filter: see controller.h and the Python twins auvcosim/models/controller.py,
 * sampling.py and reference.py, whose operations are repeated here in the same order. */
#include "controller.h"

#include <math.h>
#include <string.h>

#include "auv_common.h"

#define C3_NOMINAL (1.8207 * 180.0 / 3.141592653589793) /* 1/s^2, Section 5 in reading C */

static const char *const LAWS[4] = {"PID baseline", "ASMC (13)-(14)", "ASMC + disturbance observer (26)-(30)",
                                    "ASMC + observer + anti-windup (36)-(39)"};
static const char *const MODES[2] = {"literal (the paper as printed)",
                                     "robust (projection, leakage, linear anti-windup)"};
static const char *const SWITCHINGS[2] = {"sgn(s)", "boundary layer sat(s/phi), eq. (19)"};
static const char *const OFF_ON[2] = {"off", "on"};
static const char *const SETPOINT_SOURCES[2] = {"the setpoint input", "internal square wave (paper notes \xc2\xa7"
                                                                      "5)"};
static const char *const DU_SOURCES[2] = {"delta - u, the paper's input error (dead-zone and stop)",
                                          "the du input, the actuator's stop deficit sat(DZ(u)) - DZ(u)"};
static const char *const STATE_NAMES[CONTROLLER_N_STATES] = {
    "psi_d", "psi_d_dot", "h_hat1", "h_hat2", "b_hat", "rho_hat", "D_hat",
    "g_hat", "mu_hat",    "c3_hat", "w_hat",  "w_aw",  "int_e"};
static const char *const INPUT_NAMES[CONTROLLER_N_INPUTS] = {"angle", "rate", "regressor", "delta", "du", "setpoint"};

/* ControllerParams defaults: Section 5 gains and initial estimates, reading C; paper notes §5
 * (wn_ref, T), §2 (phi, c3bar = 2*c3); robust-mode bounds assumed (see controller.py). */
void controller_default_params(controller_params *p) {
    p->law = CONTROLLER_LAW_ASMC_DO_AW;
    p->mode = CONTROLLER_MODE_LITERAL;
    p->switching = CONTROLLER_SWITCH_SGN;
    p->sample_period = 1e-3;
    p->t_enable = 0.0;
    p->wn_ref = 0.3;
    p->lam = 1.0;
    p->tau = 20.0;
    p->k = 0.02;
    p->phi = 0.5;
    p->k1 = p->k2 = p->k3 = 60.0;
    p->k01 = p->k02 = p->k03 = p->k04 = p->k05 = 60.0;
    p->k06 = p->k07 = p->k08 = 1.0;
    p->kstar = 20.0;
    p->iota = 1e-4;
    p->c3bar = 2.0 * C3_NOMINAL;
    p->kp = 4.0;
    p->ki = 0.01;
    p->kd = 9.0;
    p->h1_0 = -1.0;
    p->h2_0 = 2.0;
    p->rho_0 = 0.5;
    p->b_0 = p->g_0 = p->mu_0 = p->w_hat_0 = 0.0;
    p->D_hat_0 = 0.6;
    p->c3_hat_0 = p->w_aw_0 = 0.0;
    p->b_min = 0.0;
    p->b_max = 1.0;
    p->c3_min = 0.0;
    p->rho_max = 2.0;
    p->sigma_rho = 0.1;
    p->freeze_on_saturation = 1;
    p->setpoint_source = CONTROLLER_SETPOINT_INPUT;
    p->square_amplitude = 0.5009;
    p->square_period = 100.0;
    p->du_source = CONTROLLER_DU_DEFICIT;
    p->dz_inverse = 0;
    p->dzi_m_l = 0.3;
    p->dzi_m_r = 0.12;
    p->dzi_b_l = 1.3 * (3.141592653589793 / 180.0); /* the actuator's 1.3*DEG */
    p->dzi_b_r = 1.0 * (3.141592653589793 / 180.0);
}

/* ControllerParams.check: the first parameter out of its allowed range is named. */
int controller_check(const controller_params *p, char *msg, size_t n) {
    const char *pos_names[7] = {"wn_ref", "lam", "tau", "phi", "iota", "c3bar", "kstar"};
    const double pos[7] = {p->wn_ref, p->lam, p->tau, p->phi, p->iota, p->c3bar, p->kstar};
    const char *nonneg_names[19] = {"k",   "k1",  "k2",  "k3",  "k01", "k02",   "k03",       "k04",     "k05",   "k06",
                                    "k07", "k08", "kp",  "ki",  "kd",  "rho_0", "sigma_rho", "rho_max", "c3_min"};
    const double nonneg[19] = {p->k,   p->k1,  p->k2, p->k3, p->k01, p->k02,   p->k03,       p->k04,     p->k05,   p->k06,
                               p->k07, p->k08, p->kp, p->ki, p->kd,  p->rho_0, p->sigma_rho, p->rho_max, p->c3_min};
    const char *fin_names[9] = {"h1_0", "h2_0", "b_0", "g_0", "mu_0", "w_hat_0", "D_hat_0", "c3_hat_0", "w_aw_0"};
    const double fin[9] = {p->h1_0,    p->h2_0,    p->b_0,     p->g_0,   p->mu_0,
                           p->w_hat_0, p->D_hat_0, p->c3_hat_0, p->w_aw_0};
    int i;
    if (auv_require_choice("law", p->law, LAWS, 4, msg, n) || auv_require_choice("mode", p->mode, MODES, 2, msg, n) ||
        auv_require_choice("switching", p->switching, SWITCHINGS, 2, msg, n) ||
        auv_require_choice("freeze_on_saturation", p->freeze_on_saturation, OFF_ON, 2, msg, n) ||
        auv_require_choice("setpoint_source", p->setpoint_source, SETPOINT_SOURCES, 2, msg, n) ||
        auv_require_choice("du_source", p->du_source, DU_SOURCES, 2, msg, n) ||
        auv_require_choice("dz_inverse", p->dz_inverse, OFF_ON, 2, msg, n) ||
        auv_require_range("dzi_m_l", p->dzi_m_l, 1, 0.0, 0, 0.0, 1, 0, "", msg, n) ||
        auv_require_range("dzi_m_r", p->dzi_m_r, 1, 0.0, 0, 0.0, 1, 0, "", msg, n) ||
        auv_require_range("dzi_b_l", p->dzi_b_l, 1, 0.0, 1, 3.141592653589793 / 2, 0, 0, "rad", msg, n) ||
        auv_require_range("dzi_b_r", p->dzi_b_r, 1, 0.0, 1, 3.141592653589793 / 2, 0, 0, "rad", msg, n) ||
        auv_require_finite("square_amplitude", p->square_amplitude, msg, n) ||
        auv_require_range("square_period", p->square_period, 1, 0.0, 0, 0.0, 1, 0, "s", msg, n) ||
        auv_require_range("sample_period", p->sample_period, 1, 0.0, 0, 0.0, 1, 0, "s", msg, n) ||
        auv_require_range("t_enable", p->t_enable, 1, 0.0, 0, 0.0, 0, 0, "s", msg, n))
        return AUV_E_PARAM;
    for (i = 0; i < 7; i++)
        if (auv_require_range(pos_names[i], pos[i], 1, 0.0, 0, 0.0, 1, 0, "", msg, n)) return AUV_E_PARAM;
    for (i = 0; i < 19; i++)
        if (auv_require_range(nonneg_names[i], nonneg[i], 1, 0.0, 0, 0.0, 0, 0, "", msg, n)) return AUV_E_PARAM;
    for (i = 0; i < 9; i++)
        if (auv_require_finite(fin_names[i], fin[i], msg, n)) return AUV_E_PARAM;
    if (auv_require_range("b_max", p->b_max, 1, p->b_min, 0, 0.0, 1, 0, "s2", msg, n) ||
        auv_require_range("b_min", p->b_min, 1, 0.0, 0, 0.0, 0, 0, "s2", msg, n) ||
        auv_require_range("c3_min", p->c3_min, 0, 0.0, 1, p->c3bar, 0, 1, "1/s2", msg, n))
        return AUV_E_PARAM;
    return AUV_OK;
}

/* controller.initial_state: reference filter at 0, Section 5 initial estimates. */
static void initial_state(const controller_params *p, double x[CONTROLLER_N_STATES]) {
    int i;
    for (i = 0; i < CONTROLLER_N_STATES; i++) x[i] = 0.0;
    x[CONTROLLER_I_H1] = p->h1_0;
    x[CONTROLLER_I_H2] = p->h2_0;
    x[CONTROLLER_I_B] = p->b_0;
    x[CONTROLLER_I_RHO] = p->rho_0;
    x[CONTROLLER_I_D] = p->D_hat_0;
    x[CONTROLLER_I_G] = p->g_0;
    x[CONTROLLER_I_MU] = p->mu_0;
    x[CONTROLLER_I_C3] = p->c3_hat_0;
    x[CONTROLLER_I_WHAT] = p->w_hat_0;
    x[CONTROLLER_I_WAW] = p->w_aw_0;
}

/* Controller.__init__ and SampledSystem.__init__: parameters, then a finite start time. */
int controller_init(controller_model *m, const controller_params *p, double t0, char *msg, size_t n) {
    if (controller_check(p, msg, n) || auv_require_finite("start time", t0, msg, n)) return AUV_E_PARAM;
    memset(m, 0, sizeof *m);
    m->p = *p;
    m->period = p->sample_period;
    m->tol = 1e-6 * p->sample_period; /* s: a time within this of a sample instant is on it */
    m->decay = exp(-p->wn_ref * p->sample_period); /* reference filter over one period */
    m->enable_from = p->t_enable - m->tol;       /* samples at or after this time are enabled */
    m->square = p->setpoint_source == CONTROLLER_SETPOINT_SQUARE;
    m->s.n = 0;
    m->s.t = t0;
    m->s.t0 = t0;
    m->s.held_valid = 0;
    m->s.cache_valid = 0;
    initial_state(p, m->s.x);
    return AUV_OK;
}

/* reference.square_wave (paper notes §5): +amplitude on [t0 + k*period, t0 + (k+1/2)*period),
 * -amplitude otherwise; the phase from an integer count of half periods. Python's math.floor
 * raises for an infinite or NaN count: AUV_E_INTERNAL with its message. */
int controller_square_wave(double t, double amplitude, double period, double t0, double *value, char *msg, size_t n) {
    double half = floor(2.0 * (t - t0) / period + 1e-12);
    if (!isfinite(half)) {
        if (msg && n)
            snprintf(msg, n, "%s",
                     isnan(half) ? "ValueError: cannot convert float NaN to integer"
                                 : "OverflowError: cannot convert float infinity to integer");
        return AUV_E_INTERNAL;
    }
    *value = fmod(half, 2.0) == 0.0 ? amplitude : -amplitude; /* half % 2 == 0 for any integer half */
    return AUV_OK;
}

/* reference.filter_step_exact: the critically damped filter over T with r held, exactly:
 * e = psi_d - r, B = psi_d_dot + wn*e0: e(T) = (e0 + B*T)*exp(-wn*T),
 * psi_d_dot(T) = (psi_d_dot0 - wn*B*T)*exp(-wn*T); decay = exp(-wn*T). */
void controller_filter_step_exact(const double x[2], double r, double wn, double T, double decay, double out[2]) {
    double e0 = x[0] - r;
    double b = x[1] + wn * e0;
    out[0] = r + (e0 + b * T) * decay;
    out[1] = (x[1] - wn * b * T) * decay;
}

/* controller.evaluate_outputs: outputs and the part of the state derivative that does not depend
 * on delta and du (u never depends on them: no algebraic loop through the actuator). */
/* controller.dead_zone_inverse: the inverse DZI of the dead-zone (20)-(22) (paper notes §3). */
static double dead_zone_inverse(double v, double m_l, double m_r, double b_l, double b_r) {
    if (v > 0.0) return v / m_r + b_r;
    if (v < 0.0) return v / m_l - b_l;
    return 0.0;
}

void controller_evaluate_outputs(const double x[CONTROLLER_N_STATES], double psi, double w, double beta, double r,
                                 const controller_params *p, int enabled, double out[CONTROLLER_N_OUTPUTS],
                                 double xdot[CONTROLLER_N_STATES]) {
    double psi_d = x[0], psi_d_dot = x[1], h1 = x[2], h2 = x[3], b_hat = x[4], rho = x[5], d_hat = x[6];
    double g_hat = x[7], mu_hat = x[8], c3_hat = x[9], w_hat = x[10], w_aw = x[11], int_e = x[12];
    double wn = p->wn_ref;
    double psi_d_ddot = wn * wn * (r - psi_d) - 2.0 * wn * psi_d_dot; /* reference filter (paper notes §5) */
    double e = psi - psi_d;
    double e_dot = w - psi_d_dot;
    double lam = p->lam;
    double s = e_dot + lam * e; /* sliding surface (7)-(8) */
    double dh1 = 0.0, dh2 = 0.0, db = 0.0, drho = 0.0, dd = 0.0, dg = 0.0, dmu = 0.0, dwhat = 0.0;
    double u;
    int law = p->law;
    if (law == CONTROLLER_LAW_PID) {
        u = -p->kp * e - p->ki * int_e - p->kd * e_dot; /* Section 5 PID baseline */
        if (p->dz_inverse) u = dead_zone_inverse(u, p->dzi_m_l, p->dzi_m_r, p->dzi_b_l, p->dzi_b_r); /* (DZI) */
    } else {
        double sw, hphi, common, big_l;
        /* switching function: sgn(s) or the boundary layer (19), sat(s/phi) */
        if (p->switching == CONTROLLER_SWITCH_BOUNDARY) {
            sw = s / p->phi;
            if (!(-1.0 <= sw && sw <= 1.0)) sw = sw > 0.0 ? 1.0 : -1.0;
        } else {
            sw = s > 0.0 ? 1.0 : (s < 0.0 ? -1.0 : 0.0);
        }
        hphi = h1 * w + h2 * beta;
        common = psi_d_ddot - lam * e_dot;
        if (law == CONTROLLER_LAW_ASMC) {
            big_l = -p->tau * s - (p->k + rho) * sw - hphi + common; /* (13) */
            u = b_hat * big_l;
            dh1 = p->k1 * w * s; /* (14) */
            dh2 = p->k1 * beta * s;
            db = -p->k2 * big_l * s;
            drho = p->k3 * fabs(s);
        } else {
            double w_tilde = w_hat - w;
            dd = -p->k06 * w_tilde;                /* (26)/(38) */
            dh1 = p->k01 * (w * s - w_tilde * w); /* (30)/(39) */
            dh2 = p->k01 * (beta * s - w_tilde * beta);
            drho = p->k03 * fabs(s);
            if (law == CONTROLLER_LAW_ASMC_DO) {
                big_l = -p->tau * s - (p->k + rho) * sw - g_hat - hphi - d_hat + common; /* (27)-(29) */
                u = b_hat * big_l;
                dwhat = d_hat + mu_hat * u + g_hat + hphi - p->k07 * w_tilde; /* (26) */
                db = -p->k02 * big_l * s;
                dg = p->k04 * (s - w_tilde);
                dmu = -p->k05 * w_tilde * u;
            } else {
                big_l = -p->tau * (s - w_aw) - (p->k + rho) * sw - hphi - d_hat + common; /* (37) */
                u = b_hat * big_l;
                dwhat = d_hat + hphi - p->k07 * w_tilde; /* (38) without c3_hat*delta */
                db = -p->k02 * big_l * s;
            }
        }
        if (p->mode == CONTROLLER_MODE_ROBUST) drho -= p->sigma_rho * (rho - p->rho_0);
    }
    if (!enabled) u = 0.0;
    out[0] = u;
    out[1] = s;
    out[2] = e;
    out[3] = r;
    out[4] = psi_d;
    out[5] = psi_d_dot;
    out[6] = psi_d_ddot;
    out[7] = h1;
    out[8] = h2;
    out[9] = b_hat;
    out[10] = rho;
    out[11] = d_hat;
    out[12] = g_hat;
    out[13] = mu_hat;
    out[14] = c3_hat;
    out[15] = w_hat;
    out[16] = w_aw;
    xdot[0] = 0.0;
    xdot[1] = 0.0;
    xdot[2] = dh1;
    xdot[3] = dh2;
    xdot[4] = db;
    xdot[5] = drho;
    xdot[6] = dd;
    xdot[7] = dg;
    xdot[8] = dmu;
    xdot[9] = 0.0;
    xdot[10] = dwhat;
    xdot[11] = 0.0;
    xdot[12] = e;
}

/* controller.feedback_rates: the terms driven by the realised deflection delta and the input
 * error: (38) c3_hat*delta, (39) c3_hat_dot, (36) or the linear anti-windup, and the robust-mode
 * freezing of b_hat and rho_hat during saturation (du != 0). */
int controller_feedback_rates(const double x[CONTROLLER_N_STATES], double xdot[CONTROLLER_N_STATES], double w,
                              double s, double u, double delta, double du, const controller_params *p, char *msg,
                              size_t n) {
    int robust = p->mode == CONTROLLER_MODE_ROBUST;
    if (p->law == CONTROLLER_LAW_ASMC_DO_AW) {
        double w_tilde = x[CONTROLLER_I_WHAT] - w;
        double w_aw = x[CONTROLLER_I_WAW];
        double d_u;
        xdot[CONTROLLER_I_WHAT] += x[CONTROLLER_I_C3] * delta;   /* (38) */
        xdot[CONTROLLER_I_C3] = -p->k08 * w_tilde * delta;      /* (39) */
        d_u = (robust && p->du_source == CONTROLLER_DU_DEFICIT) ? du : delta - u; /* Delta u of (34)-(36) */
        if (robust)
            xdot[CONTROLLER_I_WAW] = -p->kstar * w_aw + d_u;
        else if (fabs(w_aw) >= p->iota) { /* (36) */
            if (w_aw * w_aw == 0.0) { /* |w_aw|^2 underflows (iota < 1.5e-162): Python raises */
                if (msg && n) snprintf(msg, n, "ZeroDivisionError: float division by zero");
                return AUV_E_INTERNAL;
            }
            xdot[CONTROLLER_I_WAW] =
                -p->kstar * w_aw - (fabs(p->c3bar * s * d_u) + 0.5 * d_u * d_u) * w_aw / (w_aw * w_aw) + d_u;
        }
    }
    if (robust && p->law != CONTROLLER_LAW_PID && p->freeze_on_saturation && du != 0.0) {
        xdot[CONTROLLER_I_B] = 0.0;
        xdot[CONTROLLER_I_RHO] = 0.0;
    }
    return AUV_OK;
}

/* controller.advance: the exact reference-filter step, explicit Euler for the rest, then the
 * robust-mode projections clamp(v, lo, hi) = lo if v < lo else (hi if v > hi else v). */
void controller_advance_state(const double x[CONTROLLER_N_STATES], const double xdot[CONTROLLER_N_STATES], double r,
                              const controller_params *p, double decay, double out[CONTROLLER_N_STATES]) {
    double T = p->sample_period, lo, hi;
    int i;
    controller_filter_step_exact(x, r, p->wn_ref, T, decay, out);
    for (i = 2; i < CONTROLLER_N_STATES; i++) out[i] = x[i] + T * xdot[i];
    if (p->mode == CONTROLLER_MODE_ROBUST) {
        double *b_hat = &out[CONTROLLER_I_B], *c3_hat = &out[CONTROLLER_I_C3], *mu_hat = &out[CONTROLLER_I_MU];
        double *rho = &out[CONTROLLER_I_RHO];
        lo = p->b_min;
        hi = p->b_max;
        *b_hat = *b_hat < lo ? lo : (*b_hat > hi ? hi : *b_hat);
        lo = p->c3_min;
        hi = p->c3bar;
        *c3_hat = *c3_hat < lo ? lo : (*c3_hat > hi ? hi : *c3_hat);
        *mu_hat = *mu_hat < 0.0 ? 0.0 : (*mu_hat > hi ? hi : *mu_hat);
        hi = p->rho_max;
        *rho = *rho < 0.0 ? 0.0 : (*rho > hi ? hi : *rho);
    }
}

/* One key entry of Controller._evaluate's cache: Python's tuple equality (identity, then ==);
 * the same bits stand for the same object. */
static int key_equal(double a, double b) { return a == b || memcmp(&a, &b, sizeof a) == 0; }

/* Controller._evaluate: (setpoint used, outputs, xdot without the delta/du terms) at the sample
 * ts; cached per sample, so reading outputs and then stepping evaluates the law once. */
static int evaluate(controller_model *m, double ts, const double in[CONTROLLER_N_INPUTS], char *msg, size_t n) {
    controller_state *st = &m->s;
    double r;
    if (st->cache_valid && st->cache_n == st->n && key_equal(st->cache_key[0], in[0]) &&
        key_equal(st->cache_key[1], in[1]) && key_equal(st->cache_key[2], in[2]) &&
        (m->square || key_equal(st->cache_key[3], in[5])))
        return AUV_OK;
    if (m->square) {
        int rc = controller_square_wave(ts, m->p.square_amplitude, m->p.square_period, st->t0, &r, msg, n);
        if (rc) return rc;
    } else {
        r = in[5];
    }
    controller_evaluate_outputs(st->x, in[0], in[1], in[2], r, &m->p, ts >= m->enable_from, st->cache_out,
                                st->cache_xdot);
    st->cache_valid = 1;
    st->cache_n = st->n;
    st->cache_key[0] = in[0];
    st->cache_key[1] = in[1];
    st->cache_key[2] = in[2];
    st->cache_key[3] = m->square ? 0.0 : in[5];
    st->cache_r = r;
    return AUV_OK;
}

/* SampledSystem.output_values: the law at a pending sample instant, else the held outputs. */
int controller_outputs(controller_model *m, const double in[CONTROLLER_N_INPUTS], double out[CONTROLLER_N_OUTPUTS],
                       char *msg, size_t n) {
    controller_state *st = &m->s;
    double ts = st->t0 + (double)st->n * m->period;
    if (ts <= st->t + m->tol || !st->held_valid) {
        int rc = evaluate(m, ts, in, msg, n);
        if (rc) return rc;
        memcpy(out, st->cache_out, sizeof st->cache_out);
    } else {
        memcpy(out, st->held, sizeof st->held);
    }
    return AUV_OK;
}

/* Controller._process: one sample: the outputs (held), and the state advanced over one period. */
static int process(controller_model *m, double ts, const double in[CONTROLLER_N_INPUTS], char *msg, size_t n) {
    controller_state *st = &m->s;
    double out[CONTROLLER_N_OUTPUTS], xdot[CONTROLLER_N_STATES], nx[CONTROLLER_N_STATES], r, sum;
    int rc = evaluate(m, ts, in, msg, n), i;
    if (rc) return rc;
    memcpy(out, st->cache_out, sizeof out);
    memcpy(xdot, st->cache_xdot, sizeof xdot);
    r = st->cache_r;
    st->cache_valid = 0;
    if (ts >= m->enable_from) {
        if (controller_feedback_rates(st->x, xdot, in[1], out[1], out[0], in[3], in[4], &m->p, msg, n))
            return AUV_E_INTERNAL;
        controller_advance_state(st->x, xdot, r, &m->p, m->decay, nx);
        sum = 0.0; /* Python: math.isfinite(u + sum(new)); the partial sums decide finiteness */
        for (i = 0; i < CONTROLLER_N_STATES; i++) sum += nx[i];
        if (!isfinite(out[0] + sum)) {
            if (msg && n) {
                char rt[AUV_REPR_LEN], ru[AUV_REPR_LEN];
                size_t len = (size_t)snprintf(msg, n, "the control law diverged at the sample t = %s s: u = %s",
                                              py_repr(ts, rt), py_repr(out[0], ru));
                int first = 1;
                for (i = 0; i < CONTROLLER_N_STATES && len < n; i++) {
                    if (isfinite(nx[i])) continue;
                    len += (size_t)snprintf(msg + len, n - len, "%s%s", first ? ", non-finite states " : ", ",
                                            STATE_NAMES[i]);
                    first = 0;
                }
            }
            return AUV_E_DIVERGED;
        }
        memcpy(st->x, nx, sizeof nx);
    }
    memcpy(st->held, out, sizeof out);
    st->held_valid = 1;
    return AUV_OK;
}

/* SampledSystem.step: h > 0 and finite inputs, then advance; a refusal changes nothing. */
int controller_step(controller_model *m, double t, double h, const double in[CONTROLLER_N_INPUTS], char *msg,
                    size_t n) {
    if (auv_check_step_size(h, msg, n) || auv_require_all_finite(INPUT_NAMES, in, CONTROLLER_N_INPUTS, msg, n))
        return AUV_E_PARAM;
    return controller_advance(m, t, h, in, msg, n);
}

/* SampledSystem.advance: every sample instant in [t, t + h) with the inputs held; one that falls
 * on t + h (within tol) stays pending. Where t + h is not finite (t NaN or infinite, h infinite)
 * the Python loop never ends; here the step is refused (AUV_E_PARAM), nothing changed. */
int controller_advance(controller_model *m, double t, double h, const double in[CONTROLLER_N_INPUTS], char *msg,
                       size_t n) {
    controller_state *st = &m->s;
    double end = t + h;
    double limit = end - m->tol;
    double t0 = st->t0, period = m->period;
    if (!isfinite(end)) {
        char rt[AUV_REPR_LEN], rh[AUV_REPR_LEN];
        if (msg && n)
            snprintf(msg, n, "a step from t = %s s over h = %s s is not allowed: its end must be a finite time",
                     py_repr(t, rt), py_repr(h, rh));
        return AUV_E_PARAM;
    }
    for (;;) {
        double ts = t0 + (double)st->n * period;
        int rc;
        if (ts > limit) break;
        rc = process(m, ts, in, msg, n);
        if (rc) return rc;
        st->n += 1;
    }
    st->t = end;
    return AUV_OK;
}

/* Controller.set_state: the saved state back, the evaluation cache cleared. */
void controller_set_state(controller_model *m, const controller_state *s) {
    m->s = *s;
    m->s.cache_valid = 0;
}

size_t controller_model_size(void) { return sizeof(controller_model); }
