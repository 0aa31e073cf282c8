/* Backend of ClimbGuidanceNative: the FMU variables of fmus/guidance/ClimbGuidance.py mapped to the
 * native climb guidance (models/guidance.h). */
#include <math.h>
#include <stdio.h>

#include "backend_util.h"
#include "guidance.h"
#include "sixdof.h"

#define VARS(IN, PAR, OUT)                                                                                         \
    IN(y) IN(y_dot) IN(omega_z) IN(phi) IN(omega_x) IN(theta) IN(u_pitch) IN(u_yaw)                                \
    PAR(t_switch, REAL) PAR(y_d, REAL) PAR(theta_d, REAL) PAR(psi_d, REAL) PAR(k_y, REAL) PAR(k_ydot, REAL)        \
    PAR(k_wz, REAL) PAR(depth_law_sign, INTEGER) PAR(k_phi, REAL) PAR(k_wx, REAL) PAR(roll_law_sign, INTEGER)      \
    PAR(pre_switch_setpoint, INTEGER) PAR(sample_period, REAL)                                                     \
    OUT(delta_e_cmd) OUT(delta_r_cmd) OUT(delta_d_cmd) OUT(theta_setpoint) OUT(psi_setpoint) OUT(phase)

enum { VARS(NB_ENUM_IN, NB_ENUM_PAR, NB_ENUM_OUT) NVARS };
static const nb_var vars[] = {VARS(NB_VAR_IN, NB_VAR_PAR, NB_VAR_OUT)};

static int rc_of(int rc) { return rc == GUIDANCE_OK ? NB_RC_OK : rc == GUIDANCE_ERR_PARAM ? NB_RC_PARAM : NB_RC_INTERNAL; }

/* ClimbGuidance.make_model: ClimbGuidance(GuidanceParams(...), t0=t0) */
static int make(void *model, const double *r, const int *iv, double t0, char *msg, size_t n)
{
    guidance_params p;
    guidance_default_params(&p);
    VARS(NB_NONE_IN, NB_COPY_PAR, NB_NONE_OUT)
    return rc_of(guidance_init((guidance_model *)model, &p, t0, msg, n));
}

static int outputs(void *model, const double *in, double *out, char *msg, size_t n)
{
    guidance_model *g = (guidance_model *)model;
    (void)msg, (void)n;
    memcpy(g->u, in, sizeof g->u);
    guidance_outputs(g, out);
    return NB_RC_OK;
}

static int advance(void *model, double t, double h, const double *in, char *msg, size_t n)
{
    guidance_model *g = (guidance_model *)model;
    memcpy(g->u, in, sizeof g->u);
    if (!(t + h - g->tol < HUGE_VAL)) {
        /* the Python sample loop would never end here; the native one refuses the step */
        char r1[32], r2[32];
        snprintf(msg, n, "step from t = %s s by h = %s s does not end at a finite time: refused",
                 sixdof_format_real(t, r1), sixdof_format_real(h, r2));
        return NB_RC_PARAM;
    }
    guidance_advance(g, t, h);
    return NB_RC_OK;
}

static void save(const void *model, void *state)
{
    memcpy(state, &((const guidance_model *)model)->s, sizeof(guidance_state));
}

static int restore(void *model, const void *state, char *msg, size_t n)
{
    (void)msg, (void)n;
    memcpy(&((guidance_model *)model)->s, state, sizeof(guidance_state));
    return NB_RC_OK;
}

const nb_backend nb_backend_guidance = {
    "ClimbGuidance", vars, NVARS, VR_y, 8, VR_delta_e_cmd, 6, sizeof(guidance_model), sizeof(guidance_state),
    make, outputs, advance, save, restore,
};
