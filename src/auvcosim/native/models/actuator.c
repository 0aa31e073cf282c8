/* Rudder actuator, eqs. (20)-(22), (35), X/+ mixing, allocation, servo lag and rate limit: see
 * actuator.h and the Python twin auvcosim/models/actuator.py. */
#include "actuator.h"

#include <math.h>

#include "auv_common.h"

#define PI 3.141592653589793
#define DEG (PI / 180.0)

/* paper notes §3: X-fin mixing matrix M (rows: fins 1..4; columns: d, e, r); M'M = 4 I. */
static const double M_X[4][3] = {{1.0, 1.0, -1.0}, {1.0, 1.0, 1.0}, {1.0, -1.0, 1.0}, {1.0, -1.0, -1.0}};
/* Cruciform layout: fins 1..4 = upper rudder, lower rudder, starboard elevator, port elevator. */
static const double M_PLUS[4][3] = {{1.0, 0.0, 1.0}, {-1.0, 0.0, 1.0}, {1.0, 1.0, 0.0}, {-1.0, 1.0, 0.0}};
/* Pseudo-inverse of the cruciform M (rows: d, e, r; columns: fins 1..4); M_X's is M_X'/4. */
static const double M_PLUS_PINV[3][4] = {{0.25, -0.25, 0.25, -0.25}, {0.0, 0.0, 0.5, 0.5}, {0.5, 0.5, 0.0, 0.0}};

static const char *const LAYOUTS[2] = {"'+' cruciform: rudder pair and elevator pair", "'x': four fins at 45 deg"};
static const char *const ALLOCATIONS[2] = {"per-fin clipping", "one common scale factor (keeps direction)"};

/* Section 5 values (paper notes §3), '+' layout, servo dynamics off: ActuatorParams defaults. */
void actuator_default_params(actuator_params *p) {
    p->layout = ACTUATOR_LAYOUT_PLUS;
    p->allocation = ACTUATOR_ALLOC_CLIP;
    p->m_l = 0.3;
    p->m_r = 0.12;
    p->b_l = 1.3 * DEG;
    p->b_r = 1.0 * DEG;
    p->delta_max = 12.0 * DEG;
    p->tau_servo = 0.0;
    p->rate_max = 0.0;
}

/* ActuatorParams.check, in its order. */
int actuator_check(const actuator_params *p, char *msg, size_t n) {
    if (auv_require_choice("layout", p->layout, LAYOUTS, 2, msg, n) ||
        auv_require_choice("allocation", p->allocation, ALLOCATIONS, 2, msg, n) ||
        auv_require_range("m_l", p->m_l, 1, 0.0, 0, 0.0, 1, 0, "", msg, n) ||
        auv_require_range("m_r", p->m_r, 1, 0.0, 0, 0.0, 1, 0, "", msg, n) ||
        auv_require_range("b_l", p->b_l, 1, 0.0, 1, PI / 2, 0, 0, "rad", msg, n) ||
        auv_require_range("b_r", p->b_r, 1, 0.0, 1, PI / 2, 0, 0, "rad", msg, n) ||
        auv_require_range("delta_max", p->delta_max, 1, 0.0, 1, PI / 2, 1, 0, "rad", msg, n) ||
        auv_require_range("tau_servo", p->tau_servo, 1, 0.0, 0, 0.0, 0, 0, "s", msg, n) ||
        auv_require_range("rate_max", p->rate_max, 1, 0.0, 0, 0.0, 0, 0, "rad/s", msg, n))
        return AUV_E_PARAM;
    return AUV_OK;
}

/* Actuator.__init__: checked parameters, the layout's M and M+, fins at 0. */
int actuator_init(actuator_model *m, const actuator_params *p, char *msg, size_t n) {
    int i, j;
    if (actuator_check(p, msg, n)) return AUV_E_PARAM;
    m->p = *p;
    m->dynamic = p->tau_servo > 0.0 || p->rate_max > 0.0;
    for (i = 0; i < 4; i++) {
        m->s.fins[i] = 0.0;
        for (j = 0; j < 3; j++) {
            m->m[i][j] = p->layout == ACTUATOR_LAYOUT_X ? M_X[i][j] : M_PLUS[i][j];
            m->pinv[j][i] = p->layout == ACTUATOR_LAYOUT_X ? M_X[i][j] / 4.0 : M_PLUS_PINV[j][i];
        }
    }
    return AUV_OK;
}

/* Non-symmetric dead-zone DZ(u), eqs. (20)-(22) corrected (paper notes §3). Angles in rad. */
double actuator_dead_zone(double u, double m_l, double m_r, double b_l, double b_r) {
    if (u >= b_r) return m_r * (u - b_r);
    if (u <= -b_l) return m_l * (u + b_l);
    return 0.0;
}

/* Saturation (35): clip v to [-limit, +limit]. */
double actuator_saturate(double v, double limit) {
    if (v > limit) return limit;
    if (v < -limit) return -limit;
    return v;
}

/* actuator.static_fins: delta = what the fins deliver, dz = DZ(f) without stop or scaling. */
void actuator_static_fins(const actuator_model *m, double d, double e, double r, double delta[4], double dz[4]) {
    const actuator_params *p = &m->p;
    double f[4];
    int i;
    for (i = 0; i < 4; i++) { /* fin commands f = M [d, e, r]' (paper notes §3) */
        f[i] = m->m[i][0] * d + m->m[i][1] * e + m->m[i][2] * r;
        dz[i] = actuator_dead_zone(f[i], p->m_l, p->m_r, p->b_l, p->b_r); /* (20)-(22) */
    }
    if (p->allocation == ACTUATOR_ALLOC_SCALE) {
        double up = p->b_r + p->delta_max / p->m_r;   /* command at which DZ reaches +delta_max */
        double down = p->b_l + p->delta_max / p->m_l; /* |command| at which DZ reaches -delta_max */
        double s = 1.0;
        for (i = 0; i < 4; i++) {
            if (f[i] > up)
                s = py_min(s, up / f[i]);
            else if (f[i] < -down)
                s = py_min(s, down / -f[i]);
        }
        for (i = 0; i < 4; i++) /* one common factor keeps the direction, then (20)-(22) and (35) */
            delta[i] = actuator_saturate(actuator_dead_zone(s * f[i], p->m_l, p->m_r, p->b_l, p->b_r), p->delta_max);
    } else {
        for (i = 0; i < 4; i++) delta[i] = actuator_saturate(dz[i], p->delta_max); /* (35) per fin */
    }
}

/* Actuator.initialize: servo states at the static target of the initial command. */
void actuator_initialize(actuator_model *m, double cmd_r, double cmd_e, double cmd_d) {
    double dz[4];
    actuator_static_fins(m, cmd_d, cmd_e, cmd_r, m->s.fins, dz);
}

/* Actuator.output_values: fins, equivalent deflections M+ delta and deficits M+ (delta - DZ(f)). */
void actuator_outputs(const actuator_model *m, double cmd_r, double cmd_e, double cmd_d,
                      double out[ACTUATOR_N_OUTPUTS]) {
    double t[4], z[4], e[4];
    const double(*q)[4] = m->pinv;
    int i;
    actuator_static_fins(m, cmd_d, cmd_e, cmd_r, t, z);
    if (m->dynamic)
        for (i = 0; i < 4; i++) t[i] = m->s.fins[i];
    for (i = 0; i < 4; i++) {
        out[i] = t[i];
        e[i] = t[i] - z[i];
    }
    /* rows of M+: d, e, r; outputs in the order r, e, d, summed from 0.0 left to right */
    out[4] = 0.0 + q[2][0] * t[0] + q[2][1] * t[1] + q[2][2] * t[2] + q[2][3] * t[3];
    out[5] = 0.0 + q[1][0] * t[0] + q[1][1] * t[1] + q[1][2] * t[2] + q[1][3] * t[3];
    out[6] = 0.0 + q[0][0] * t[0] + q[0][1] * t[1] + q[0][2] * t[2] + q[0][3] * t[3];
    out[7] = 0.0 + q[2][0] * e[0] + q[2][1] * e[1] + q[2][2] * e[2] + q[2][3] * e[3];
    out[8] = 0.0 + q[1][0] * e[0] + q[1][1] * e[1] + q[1][2] * e[2] + q[1][3] * e[3];
    out[9] = 0.0 + q[0][0] * e[0] + q[0][1] * e[1] + q[0][2] * e[2] + q[0][3] * e[3];
}

/* Actuator.step: h > 0 and finite commands, then advance; a refusal changes nothing. */
int actuator_step(actuator_model *m, double t, double h, double cmd_r, double cmd_e, double cmd_d, char *msg,
                  size_t n) {
    static const char *const names[3] = {"delta_r_cmd", "delta_e_cmd", "delta_d_cmd"};
    double u[3];
    u[0] = cmd_r;
    u[1] = cmd_e;
    u[2] = cmd_d;
    if (auv_check_step_size(h, msg, n) || auv_require_all_finite(names, u, 3, msg, n)) return AUV_E_PARAM;
    actuator_advance(m, t, h, cmd_r, cmd_e, cmd_d);
    return AUV_OK;
}

/* Actuator.advance: servo lag (exact over h) towards the static target, then the rate limit. */
void actuator_advance(actuator_model *m, double t, double h, double cmd_r, double cmd_e, double cmd_d) {
    const actuator_params *p = &m->p;
    double target[4], dz[4], a;
    int i;
    (void)t;
    if (!m->dynamic) return;
    actuator_static_fins(m, cmd_d, cmd_e, cmd_r, target, dz);
    a = p->tau_servo > 0.0 ? exp(-h / p->tau_servo) : 0.0;
    for (i = 0; i < 4; i++) {
        double nw = target[i] + (m->s.fins[i] - target[i]) * a;
        if (p->rate_max > 0.0) {
            double step_max = p->rate_max * h;
            nw = m->s.fins[i] + actuator_saturate(nw - m->s.fins[i], step_max);
        }
        m->s.fins[i] = nw;
    }
}

size_t actuator_model_size(void) { return sizeof(actuator_model); }
