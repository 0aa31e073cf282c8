/* Backend of Auv6DofPlantNative: the FMU variables of fmus/plant6dof/Auv6DofPlant.py mapped to the
 * native 6-DOF plant (models/sixdof.h). */
#include <stdio.h>

#include "backend_util.h"
#include "sixdof.h"

#define VARS(IN, PAR, OUT)                                                                                         \
    IN(delta_r) IN(delta_e) IN(delta_d) IN(T)                                                                      \
    PAR(rho, REAL) PAR(g, REAL) PAR(L, REAL) PAR(D, REAL) PAR(m, REAL) PAR(J_x, REAL) PAR(J_y, REAL)               \
    PAR(J_z, REAL) PAR(x_c, REAL) PAR(y_c, REAL) PAR(z_c, REAL) PAR(delta_G, REAL) PAR(lambda11, REAL)             \
    PAR(lambda22, REAL) PAR(lambda33, REAL) PAR(lambda44, REAL) PAR(lambda55, REAL) PAR(lambda66, REAL)            \
    PAR(lambda26, REAL) PAR(lambda35, REAL) PAR(thrust_default, REAL) PAR(M_xp, REAL) PAR(C_xs, REAL)              \
    PAR(C_y_alpha, REAL) PAR(C_y_delta_e, REAL) PAR(C_y_omega_z, REAL) PAR(C_z_beta, REAL) PAR(C_z_delta_r, REAL)  \
    PAR(C_z_omega_y, REAL) PAR(m_x_beta, REAL) PAR(m_x_delta_r, REAL) PAR(m_x_delta_d, REAL)                       \
    PAR(m_x_omega_x, REAL) PAR(m_x_omega_y, REAL) PAR(m_y_beta, REAL) PAR(m_y_delta_r, REAL)                       \
    PAR(m_y_omega_x, REAL) PAR(m_y_omega_y, REAL) PAR(m_z_alpha, REAL) PAR(m_z_delta_e, REAL)                      \
    PAR(m_z_omega_z, REAL)                                                                                         \
    PAR(x0, REAL) PAR(y0, REAL) PAR(z0, REAL) PAR(psi0, REAL) PAR(theta0, REAL) PAR(phi0, REAL) PAR(vx0, REAL)     \
    PAR(vy0, REAL) PAR(vz0, REAL) PAR(wx0, REAL) PAR(wy0, REAL) PAR(wz0, REAL)                                     \
    PAR(n_substeps, INTEGER) PAR(on_surface, INTEGER)                                                              \
    OUT(x) OUT(y) OUT(z) OUT(depth) OUT(psi) OUT(theta) OUT(phi) OUT(wx) OUT(wy) OUT(wz) OUT(vx) OUT(vy) OUT(vz)   \
    OUT(v) OUT(alpha) OUT(beta) OUT(y_dot) OUT(surfaced)


enum { VARS(NB_ENUM_IN, NB_ENUM_PAR, NB_ENUM_OUT) NVARS };
static const nb_var vars[] = {VARS(NB_VAR_IN, NB_VAR_PAR, NB_VAR_OUT)};

/* SixDofParameterError (and its Divergence and Surface subclasses) are ParameterErrors; the
 * domain errors are what Python raises as ValueError or ZeroDivisionError */
static int rc_of(int rc, char *msg, size_t n)
{
    if (rc == SIXDOF_OK)
        return NB_RC_OK;
    if (rc == SIXDOF_SURFACED)
        return NB_RC_WARNING;
    if (rc == SIXDOF_ERR_DOMAIN && msg && n) {
        char text[1024];
        const char *type = strcmp(msg, "float division by zero") == 0                   ? "ZeroDivisionError"
                           : strcmp(msg, "(34, 'Numerical result out of range')") == 0 ? "OverflowError"
                                                                                        : "ValueError";
        snprintf(text, sizeof text, "%s: %s", type, msg);
        snprintf(msg, n, "%s", text);
        return NB_RC_INTERNAL;
    }
    return rc == SIXDOF_ERR_DOMAIN ? NB_RC_INTERNAL : NB_RC_PARAM;
}

/* Auv6DofPlant.make_model: SixDofPlant(SixDofParams(...), x0, substeps, t0, on_surface) */
static int make(void *model, const double *r, const int *iv, double t0, char *msg, size_t n)
{
    sixdof_params p;
    double x0[SIXDOF_NX];
    sixdof_default_params(&p);
    /* every field of sixdof_params, whose value references are VR_rho ... VR_m_z_omega_z in order */
    for (int i = 0; i < SIXDOF_NPARAMS; i++)
        ((double *)&p)[i] = r[VR_rho + i];
    for (int i = 0; i < SIXDOF_NX; i++)
        x0[i] = r[VR_x0 + i];
    return rc_of(sixdof_init((sixdof_plant *)model, &p, x0, iv[VR_n_substeps], t0, iv[VR_on_surface], msg, n), msg,
                 n);
}

static int outputs(void *model, const double *in, double *out, char *msg, size_t n)
{
    (void)in, (void)msg, (void)n;
    sixdof_outputs((const sixdof_plant *)model, out);
    return NB_RC_OK;
}

static int advance(void *model, double t, double h, const double *in, char *msg, size_t n)
{
    sixdof_plant *pl = (sixdof_plant *)model;
    sixdof_set_inputs(pl, in[0], in[1], in[2], in[3]);
    return rc_of(sixdof_advance(pl, t, h, msg, n), msg, n);
}

static void save(const void *model, void *state) { memcpy(state, &((const sixdof_plant *)model)->s, sizeof(sixdof_state)); }

static int restore(void *model, const void *state, char *msg, size_t n)
{
    (void)msg, (void)n;
    memcpy(&((sixdof_plant *)model)->s, state, sizeof(sixdof_state));
    return NB_RC_OK;
}

/* the loop in make() relies on these */
typedef char nb_check_params_are_doubles[sizeof(sixdof_params) == SIXDOF_NPARAMS * sizeof(double) ? 1 : -1];
typedef char nb_check_param_order[VR_m_z_omega_z - VR_rho + 1 == SIXDOF_NPARAMS ? 1 : -1];
typedef char nb_check_state_order[VR_wz0 - VR_x0 + 1 == SIXDOF_NX ? 1 : -1];

const nb_backend nb_backend_sixdof = {
    "Auv6DofPlant", vars, NVARS, VR_delta_r, 4, VR_x, 18, sizeof(sixdof_plant), sizeof(sixdof_state),
    make, outputs, advance, save, restore,
};
