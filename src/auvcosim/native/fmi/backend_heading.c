/* Backend of AuvHeadingPlantNative: the FMU variables of fmus/plant/AuvHeadingPlant.py mapped to
 * the native heading plant (models/heading.h). */
#include "backend_util.h"
#include "auv_common.h"
#include "heading.h"

#define VARS(IN, PAR, OUT)                                                                                         \
    IN(delta_r) IN(D)                                                                                              \
    PAR(c1, REAL) PAR(c2, REAL) PAR(c3, REAL) PAR(c4, REAL) PAR(c5, REAL) PAR(c6, REAL)                            \
    PAR(disturbance, BOOLEAN) PAR(disturbance_scale, REAL) PAR(psi0, REAL) PAR(w0, REAL) PAR(beta0, REAL)         \
    PAR(n_substeps, INTEGER)                                                                                       \
    OUT(psi) OUT(w) OUT(beta) OUT(d)

enum { VARS(NB_ENUM_IN, NB_ENUM_PAR, NB_ENUM_OUT) NVARS };
static const nb_var vars[] = {VARS(NB_VAR_IN, NB_VAR_PAR, NB_VAR_OUT)};

static int rc_of(int rc) { return rc == AUV_OK ? NB_RC_OK : rc == AUV_E_PARAM ? NB_RC_PARAM : NB_RC_INTERNAL; }

/* AuvHeadingPlant.make_model */
static int make(void *model, const double *r, const int *iv, double t0, char *msg, size_t n)
{
    heading_params p;
    heading_default_params(&p);
    VARS(NB_NONE_IN, NB_COPY_PAR, NB_NONE_OUT)
    return rc_of(heading_init((heading_model *)model, &p, t0, msg, n));
}

/* groups (psi, w, beta) = model.x and (d,) = model.disturbance_now(); AUV_E_INTERNAL messages
 * already name Python's exception type */
static int outputs(void *model, const double *in, double *out, char *msg, size_t n)
{
    (void)in;
    return rc_of(heading_outputs((heading_model *)model, out, msg, n));
}

static int advance(void *model, double t, double h, const double *in, char *msg, size_t n)
{
    return rc_of(heading_advance((heading_model *)model, t, h, in[0], in[1], msg, n));
}

static void save(const void *model, void *state) { memcpy(state, &((const heading_model *)model)->s, sizeof(heading_state)); }

static int restore(void *model, const void *state, char *msg, size_t n)
{
    (void)msg, (void)n;
    memcpy(&((heading_model *)model)->s, state, sizeof(heading_state));
    return NB_RC_OK;
}

const nb_backend nb_backend_heading = {
    "AuvHeadingPlant", vars, NVARS, VR_delta_r, 2, VR_psi, 4, sizeof(heading_model), sizeof(heading_state),
    make, outputs, advance, save, restore,
};
