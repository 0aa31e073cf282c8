/* Reduced heading plant, eqs. (4)-(5) and the sideslip row: see heading.h and the Python twin
 * auvcosim/models/heading.py, whose operations are repeated here in the same order. */
#include "heading.h"

#include <math.h>

#include "auv_common.h"

#define DEG (3.141592653589793 / 180.0) /* rad per degree */

/* Section 5 values, reading C (c3, c6 per degree times 180/pi): HeadingParams defaults. */
void heading_default_params(heading_params *p) {
    p->c1 = -4.695;
    p->c2 = 10.735;
    p->c3 = 1.8207 / DEG;
    p->c4 = 0.2623;
    p->c5 = -1.274;
    p->c6 = -0.102 / DEG;
    p->disturbance = 0;
    p->disturbance_scale = 1.0;
    p->psi0 = 0.0;
    p->w0 = 0.0;
    p->beta0 = 0.0;
    p->n_substeps = 1;
}

/* HeadingParams.check: non-finite coefficients refused, c3 > 0 (Assumption 2). */
int heading_check(const heading_params *p, char *msg, size_t n) {
    if (auv_require_finite("c1", p->c1, msg, n) || auv_require_finite("c2", p->c2, msg, n) ||
        auv_require_finite("c4", p->c4, msg, n) || auv_require_finite("c5", p->c5, msg, n) ||
        auv_require_finite("c6", p->c6, msg, n) || auv_require_finite("disturbance_scale", p->disturbance_scale, msg, n))
        return AUV_E_PARAM;
    return auv_require_range("c3", p->c3, 1, 0.0, 0, 0.0, 1, 0, "1/s2", msg, n);
}

/* HeadingPlant.__init__: parameters, finite initial state and start time, 1 <= n_substeps <= 100000. */
int heading_init(heading_model *m, const heading_params *p, double t0, char *msg, size_t n) {
    if (heading_check(p, msg, n) || auv_require_finite("psi0", p->psi0, msg, n) ||
        auv_require_finite("w0", p->w0, msg, n) || auv_require_finite("beta0", p->beta0, msg, n) ||
        auv_require_finite("t0", t0, msg, n) || auv_require_range_int("n_substeps", p->n_substeps, 1, 100000, msg, n))
        return AUV_E_PARAM;
    m->p = *p;
    m->s.x[HEADING_PSI] = p->psi0;
    m->s.x[HEADING_W] = p->w0;
    m->s.x[HEADING_BETA] = p->beta0;
    m->s.t = t0;
    m->s.d_valid = 0;
    m->s.d_time = 0.0;
    m->s.d_value = 0.0;
    return AUV_OK;
}

/* Section 5 disturbance d(t) [rad/s^2 in reading C]:
 * d(t) = 0.55 sin(0.01 t) + 0.33 sin(0.1 t) + 0.25 cos(0.02 t) + 0.3 sin(0.1 t) cos(0.2 t) */
double heading_disturbance(double t, double scale) {
    double s01 = sin(0.1 * t); /* appears twice; one evaluation gives the same number */
    return scale * (0.55 * sin(0.01 * t) + 0.33 * s01 + 0.25 * cos(0.02 * t) + 0.3 * s01 * cos(0.2 * t));
}

/* math.sin and math.cos raise ValueError for an infinite argument (C returns NaN): d(t) at an
 * infinite t is that error, AUV_E_INTERNAL with Python's message. */
static int disturbance_domain(double t, char *msg, size_t n) {
    if (!isinf(t)) return AUV_OK;
    if (msg && n) snprintf(msg, n, "ValueError: math domain error");
    return AUV_E_INTERNAL;
}

/* Right-hand side of (4)-(5) and the sideslip row (heading.rhs). */
int heading_rhs(const heading_params *p, double t, const double x[3], double delta_r, double d_in, double xdot[3],
                char *msg, size_t n) {
    double w = x[HEADING_W], beta = x[HEADING_BETA], d_total = d_in;
    if (p->disturbance) {
        if (disturbance_domain(t, msg, n)) return AUV_E_INTERNAL;
        d_total += heading_disturbance(t, p->disturbance_scale);
    }
    xdot[0] = w;                                                        /* (4) */
    xdot[1] = p->c1 * w + p->c2 * beta + p->c3 * delta_r + d_total;     /* (5) */
    xdot[2] = p->c4 * w + p->c5 * beta + p->c6 * delta_r;               /* sideslip row */
    return AUV_OK;
}

/* d(t) remembered for the last time asked (HeadingPlant._disturbance, an exact cache). */
static int disturbance_cached(heading_model *m, double t, double *d, char *msg, size_t n) {
    if (!m->s.d_valid || t != m->s.d_time) {
        if (disturbance_domain(t, msg, n)) return AUV_E_INTERNAL;
        m->s.d_value = heading_disturbance(t, m->p.disturbance_scale);
        m->s.d_time = t;
        m->s.d_valid = 1;
    }
    *d = m->s.d_value;
    return AUV_OK;
}

/* Outputs at the current time: psi, w, beta and d(t) (0 when off); no feedthrough. */
int heading_outputs(heading_model *m, double out[HEADING_N_OUTPUTS], char *msg, size_t n) {
    double d = 0.0;
    if (m->p.disturbance && disturbance_cached(m, m->s.t, &d, msg, n)) return AUV_E_INTERNAL;
    out[0] = m->s.x[HEADING_PSI];
    out[1] = m->s.x[HEADING_W];
    out[2] = m->s.x[HEADING_BETA];
    out[3] = d;
    return AUV_OK;
}

/* HeadingPlant.step: h > 0 and finite inputs, then advance; a refusal changes nothing. */
int heading_step(heading_model *m, double t, double h, double delta_r, double d_in, char *msg, size_t n) {
    static const char *const names[2] = {"delta_r", "D"};
    double u[2];
    u[0] = delta_r;
    u[1] = d_in;
    if (auv_check_step_size(h, msg, n) || auv_require_all_finite(names, u, 2, msg, n)) return AUV_E_PARAM;
    return heading_advance(m, t, h, delta_r, d_in, msg, n);
}

/* HeadingPlant.advance: classical RK4 (integrators.rk4_step) over n equal sub-steps at the times
 * t + i*dt, written out for the three states. d(t) is evaluated once per distinct stage time. */
int heading_advance(heading_model *m, double t, double h, double delta_r, double d_in, char *msg, size_t n) {
    const heading_params *p = &m->p;
    double c1 = p->c1, c2 = p->c2, c4 = p->c4, c5 = p->c5;
    double c3d = p->c3 * delta_r; /* rudder terms of (5) and the sideslip row, constant over the step */
    double c6d = p->c6 * delta_r;
    int dist = p->disturbance;
    double psi = m->s.x[HEADING_PSI], w = m->s.x[HEADING_W], beta = m->s.x[HEADING_BETA];
    int nsub = p->n_substeps, i;
    double dt = h / (double)nsub;
    double half = 0.5 * dt;
    double sixth = dt / 6.0;
    for (i = 0; i < nsub; i++) {
        double ts = t + (double)i * dt;
        double d1, d2, d4, w1, b1, wa, ba, w2, b2, wb, bb, w3, b3, wc, bc, w4, b4;
        if (!dist) {
            d1 = d2 = d4 = d_in;
        } else { /* D = f + d(t), f = 0 in Section 5: eq. (5) */
            double da, db, dc;
            if (disturbance_cached(m, ts, &da, msg, n) || disturbance_cached(m, ts + half, &db, msg, n) ||
                disturbance_cached(m, ts + dt, &dc, msg, n))
                return AUV_E_INTERNAL; /* state unchanged, as when Python raises in the loop */
            d1 = d_in + da;
            d2 = d_in + db;
            d4 = d_in + dc;
        }
        /* k1 = rhs(ts, x): psi_dot = w (4), w_dot (5), beta_dot (sideslip row) */
        w1 = c1 * w + c2 * beta + c3d + d1;
        b1 = c4 * w + c5 * beta + c6d;
        /* k2 = rhs(ts + dt/2, x + dt/2 k1) */
        wa = w + half * w1;
        ba = beta + half * b1;
        w2 = c1 * wa + c2 * ba + c3d + d2;
        b2 = c4 * wa + c5 * ba + c6d;
        /* k3 = rhs(ts + dt/2, x + dt/2 k2) */
        wb = w + half * w2;
        bb = beta + half * b2;
        w3 = c1 * wb + c2 * bb + c3d + d2;
        b3 = c4 * wb + c5 * bb + c6d;
        /* k4 = rhs(ts + dt, x + dt k3) */
        wc = w + dt * w3;
        bc = beta + dt * b3;
        w4 = c1 * wc + c2 * bc + c3d + d4;
        b4 = c4 * wc + c5 * bc + c6d;
        /* the psi stages of k1..k4 are w, wa, wb, wc */
        psi = psi + sixth * (w + 2.0 * wa + 2.0 * wb + wc);
        w = w + sixth * (w1 + 2.0 * w2 + 2.0 * w3 + w4);
        beta = beta + sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
    }
    m->s.x[HEADING_PSI] = psi;
    m->s.x[HEADING_W] = w;
    m->s.x[HEADING_BETA] = beta;
    m->s.t = t + h;
    return AUV_OK;
}

size_t heading_model_size(void) { return sizeof(heading_model); }
