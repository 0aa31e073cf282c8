/* Backend of RudderActuatorNative: the FMU variables of fmus/actuator/RudderActuator.py mapped to
 * the native rudder actuator (models/actuator.h). */
#include "actuator.h"
#include "auv_common.h"
#include "backend_util.h"

#define VARS(IN, PAR, OUT)                                                                                         \
    IN(delta_r_cmd) IN(delta_e_cmd) IN(delta_d_cmd)                                                                \
    PAR(layout, INTEGER) PAR(allocation, INTEGER) PAR(m_l, REAL) PAR(m_r, REAL) PAR(b_l, REAL) PAR(b_r, REAL)     \
    PAR(delta_max, REAL) PAR(tau_servo, REAL) PAR(rate_max, REAL)                                                  \
    OUT(fin1) OUT(fin2) OUT(fin3) OUT(fin4) OUT(delta_r) OUT(delta_e) OUT(delta_d) OUT(du_r) OUT(du_e) OUT(du_d)

enum { VARS(NB_ENUM_IN, NB_ENUM_PAR, NB_ENUM_OUT) NVARS };
static const nb_var vars[] = {VARS(NB_VAR_IN, NB_VAR_PAR, NB_VAR_OUT)};

static int rc_of(int rc) { return rc == AUV_OK ? NB_RC_OK : rc == AUV_E_PARAM ? NB_RC_PARAM : NB_RC_INTERNAL; }

/* RudderActuator.make_model: Actuator(p), then initialize() with the initial commands */
static int make(void *model, const double *r, const int *iv, double t0, char *msg, size_t n)
{
    actuator_model *m = (actuator_model *)model;
    actuator_params p;
    (void)t0;
    actuator_default_params(&p);
    VARS(NB_NONE_IN, NB_COPY_PAR, NB_NONE_OUT)
    int rc = actuator_init(m, &p, msg, n);
    if (rc != AUV_OK)
        return rc_of(rc);
    actuator_initialize(m, r[VR_delta_r_cmd], r[VR_delta_e_cmd], r[VR_delta_d_cmd]);
    return NB_RC_OK;
}

static int outputs(void *model, const double *in, double *out, char *msg, size_t n)
{
    (void)msg, (void)n;
    actuator_outputs((const actuator_model *)model, in[0], in[1], in[2], out);
    return NB_RC_OK;
}

static int advance(void *model, double t, double h, const double *in, char *msg, size_t n)
{
    (void)msg, (void)n;
    actuator_advance((actuator_model *)model, t, h, in[0], in[1], in[2]);
    return NB_RC_OK;
}

static void save(const void *model, void *state)
{
    memcpy(state, &((const actuator_model *)model)->s, sizeof(actuator_state));
}

static int restore(void *model, const void *state, char *msg, size_t n)
{
    (void)msg, (void)n;
    memcpy(&((actuator_model *)model)->s, state, sizeof(actuator_state));
    return NB_RC_OK;
}

const nb_backend nb_backend_actuator = {
    "RudderActuator", vars, NVARS, VR_delta_r_cmd, 3, VR_fin1, 10, sizeof(actuator_model), sizeof(actuator_state),
    make, outputs, advance, save, restore,
};
