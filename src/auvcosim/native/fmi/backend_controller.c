/* Backend of AttitudeControllerNative: the FMU variables of fmus/controller/AttitudeController.py
 * mapped to the native attitude controller (models/controller.h). */
#include "auv_common.h"
#include "backend_util.h"
#include "controller.h"

#define VARS(IN, PAR, OUT)                                                                                         \
    IN(angle) IN(rate) IN(regressor) IN(delta) IN(du) IN(setpoint)                                                 \
    PAR(law, INTEGER) PAR(mode, INTEGER) PAR(switching, INTEGER) PAR(sample_period, REAL) PAR(t_enable, REAL)      \
    PAR(wn_ref, REAL) PAR(lam, REAL) PAR(tau, REAL) PAR(k, REAL) PAR(phi, REAL) PAR(k1, REAL) PAR(k2, REAL)        \
    PAR(k3, REAL) PAR(k01, REAL) PAR(k02, REAL) PAR(k03, REAL) PAR(k04, REAL) PAR(k05, REAL) PAR(k06, REAL)        \
    PAR(k07, REAL) PAR(k08, REAL) PAR(kstar, REAL) PAR(iota, REAL) PAR(c3bar, REAL) PAR(kp, REAL) PAR(ki, REAL)    \
    PAR(kd, REAL) PAR(h1_0, REAL) PAR(h2_0, REAL) PAR(rho_0, REAL) PAR(b_0, REAL) PAR(g_0, REAL) PAR(mu_0, REAL)   \
    PAR(w_hat_0, REAL) PAR(D_hat_0, REAL) PAR(c3_hat_0, REAL) PAR(w_aw_0, REAL) PAR(b_min, REAL) PAR(b_max, REAL)  \
    PAR(c3_min, REAL) PAR(rho_max, REAL) PAR(sigma_rho, REAL) PAR(freeze_on_saturation, INTEGER)                   \
    PAR(setpoint_source, INTEGER) PAR(square_amplitude, REAL) PAR(square_period, REAL) PAR(du_source, INTEGER)     \
    PAR(dz_inverse, INTEGER) PAR(dzi_m_l, REAL) PAR(dzi_m_r, REAL) PAR(dzi_b_l, REAL) PAR(dzi_b_r, REAL)              \
    OUT(u) OUT(s) OUT(e) OUT(r) OUT(psi_d) OUT(psi_d_dot) OUT(psi_d_ddot) OUT(h_hat1) OUT(h_hat2) OUT(b_hat)       \
    OUT(rho_hat) OUT(D_hat) OUT(g_hat) OUT(mu_hat) OUT(c3_hat) OUT(w_hat) OUT(w_aw)

enum { VARS(NB_ENUM_IN, NB_ENUM_PAR, NB_ENUM_OUT) NVARS };
static const nb_var vars[] = {VARS(NB_VAR_IN, NB_VAR_PAR, NB_VAR_OUT)};

static int rc_of(int rc)
{
    /* DivergenceError is a ParameterError in the Python model */
    return rc == AUV_OK ? NB_RC_OK : (rc == AUV_E_PARAM || rc == AUV_E_DIVERGED) ? NB_RC_PARAM : NB_RC_INTERNAL;
}

/* AttitudeController.make_model: Controller(ControllerParams(...), t0=t0) */
static int make(void *model, const double *r, const int *iv, double t0, char *msg, size_t n)
{
    controller_params p;
    controller_default_params(&p);
    VARS(NB_NONE_IN, NB_COPY_PAR, NB_NONE_OUT)
    return rc_of(controller_init((controller_model *)model, &p, t0, msg, n));
}

/* model.output_values(inputs); its messages already name the Python exception type */
static int outputs(void *model, const double *in, double *out, char *msg, size_t n)
{
    return rc_of(controller_outputs((controller_model *)model, in, out, msg, n));
}

static int advance(void *model, double t, double h, const double *in, char *msg, size_t n)
{
    return rc_of(controller_advance((controller_model *)model, t, h, in, msg, n));
}

static void save(const void *model, void *state)
{
    memcpy(state, &((const controller_model *)model)->s, sizeof(controller_state));
}

static int restore(void *model, const void *state, char *msg, size_t n)
{
    controller_state s;
    (void)msg, (void)n;
    memcpy(&s, state, sizeof s);
    controller_set_state((controller_model *)model, &s);
    return NB_RC_OK;
}

const nb_backend nb_backend_controller = {
    "AttitudeController", vars, NVARS, VR_angle, 6, VR_u, 17, sizeof(controller_model), sizeof(controller_state),
    make, outputs, advance, save, restore,
};
