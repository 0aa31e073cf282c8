/* The model-facing half of the native FMI layer: see instance.h. */
#include "instance.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "auv_common.h"
#include "fmu_table.h"

#ifdef _WIN32
#define WIN32_LEAN_AND_MEAN
#include <windows.h>

#include "fpu.h"

/* Keep this DLL loaded for the life of the process, as -z nodelete does on Linux: a host that calls
 * FreeLibrary and LoadLibrary again while an instance exists (the Ecos command line does so between
 * two instances of one FMU) then finds the same copy, its registry of live handles and the instance.
 * Pinning is idempotent; done at the first instantiation, by the address of this function. */
static void pin_this_library(void)
{
    static volatile LONG pinned = 0;
    HMODULE self = NULL;
    if (pinned)
        return;
    if (GetModuleHandleExW(GET_MODULE_HANDLE_EX_FLAG_PIN | GET_MODULE_HANDLE_EX_FLAG_FROM_ADDRESS,
                           (LPCWSTR)(void *)&pin_this_library, &self))
        InterlockedExchange(&pinned, 1);
}

/* The one dispatch point into the backend on Windows: every hook under the FMU's x87 precision (fpu.h),
 * the host's control word restored on return. */
#define NB_GUARDED(call)                                                                                           \
    nb_fpu host_ = nb_fpu_enter();                                                                                 \
    inst->host_fpu = host_, inst->in_hook++;                                                                       \
    int rc_ = (call);                                                                                              \
    inst->in_hook--;                                                                                               \
    nb_fpu_leave(host_);                                                                                           \
    return rc_

/* a call back into the host (its logger) from inside a hook runs under the host's own control word */
#define NB_HOST_CALL(inst, call)                                                                                   \
    do {                                                                                                           \
        if ((inst)->in_hook > 0) {                                                                                 \
            nb_fpu ours_ = nb_fpu_enter();                                                                         \
            nb_fpu_leave((inst)->host_fpu);                                                                        \
            call;                                                                                                  \
            nb_fpu_leave(ours_);                                                                                   \
        } else                                                                                                     \
            call;                                                                                                  \
    } while (0)

static int g_instantiate(nb_instance *inst, const char *folder, int visible, char *why, size_t cap)
{
    NB_GUARDED(NB_OPS->instantiate(inst, folder, visible, why, cap));
}
static void g_destroy(nb_instance *inst)
{
    nb_fpu host = nb_fpu_enter();
    inst->host_fpu = host, inst->in_hook++;
    NB_OPS->destroy(inst);
    inst->in_hook--;
    nb_fpu_leave(host);
}
static int g_reset(nb_instance *inst) { NB_GUARDED(NB_OPS->reset(inst)); }
static int g_setup(nb_instance *inst, double t0, int has_stop, double stop, int has_tol, double tol)
{
    NB_GUARDED(NB_OPS->setup(inst, t0, has_stop, stop, has_tol, tol));
}
static int g_enter_init(nb_instance *inst) { NB_GUARDED(NB_OPS->enter_init(inst)); }
static int g_exit_init(nb_instance *inst) { NB_GUARDED(NB_OPS->exit_init(inst)); }
static int g_terminate(nb_instance *inst) { NB_GUARDED(NB_OPS->terminate(inst)); }
static int g_get(nb_instance *inst, const char *fn, int type, const unsigned vr[], size_t nvr, const unsigned idx[],
                 size_t nidx, void *values)
{
    NB_GUARDED(NB_OPS->get(inst, fn, type, vr, nvr, idx, nidx, values));
}
static int g_set(nb_instance *inst, const char *fn, int type, const unsigned vr[], size_t nvr, const unsigned idx[],
                 size_t nidx, const void *values)
{
    NB_GUARDED(NB_OPS->set(inst, fn, type, vr, nvr, idx, nidx, values));
}
static int g_do_step(nb_instance *inst, double t, double h) { NB_GUARDED(NB_OPS->do_step(inst, t, h)); }
static int g_state_get(nb_instance *inst, const char *fn, nb_saved *s) { NB_GUARDED(NB_OPS->state_get(inst, fn, s)); }
static int g_state_set(nb_instance *inst, const char *fn, const nb_saved *s)
{
    NB_GUARDED(NB_OPS->state_set(inst, fn, s));
}
static void g_state_free(nb_instance *inst, nb_saved *s)
{
    nb_fpu host = nb_fpu_enter();
    inst->host_fpu = host, inst->in_hook++;
    NB_OPS->state_free(inst, s);
    inst->in_hook--;
    nb_fpu_leave(host);
}
static int g_state_bytes(nb_instance *inst, const char *fn, const nb_saved *s, unsigned char **bytes, size_t *size,
                         int *owned)
{
    NB_GUARDED(NB_OPS->state_bytes(inst, fn, s, bytes, size, owned));
}
static int g_state_from_bytes(nb_instance *inst, const char *fn, const unsigned char *bytes, size_t size, nb_saved *s)
{
    NB_GUARDED(NB_OPS->state_from_bytes(inst, fn, bytes, size, s));
}

static const nb_ops guarded_ops = {
    "guarded",   g_instantiate, g_destroy, g_reset,     g_setup,       g_enter_init,  g_exit_init,       g_terminate,
    g_get,       g_set,         g_do_step, g_state_get, g_state_set,   g_state_free,  g_state_bytes,     g_state_from_bytes,
};
#endif

const char *nb_repr(double x, char *buf) { return py_repr(x, buf); }

static char *dup_str(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = (char *)malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

nb_instance *nb_create(const char *name, int fmi)
{
    const nb_backend *be = NB_BACKEND;
    nb_instance *inst = (nb_instance *)calloc(1, sizeof *inst);
    if (!inst)
        return NULL;
    inst->be = be;
#ifdef _WIN32
    pin_this_library();
    inst->ops = &guarded_ops;
#else
    inst->ops = NB_OPS;
#endif
    inst->fmi = fmi;
    inst->name = dup_str(name);
    inst->r = (double *)calloc(be->nvars, sizeof(double));
    inst->iv = (int *)calloc(be->nvars, sizeof(int));
    inst->model = calloc(1, be->model_size ? be->model_size : 1);
    inst->scratch = calloc(1, be->model_size ? be->model_size : 1);
    inst->out_tmp = (double *)calloc(be->n_outputs ? be->n_outputs : 1, sizeof(double));
    if (!inst->name || !inst->r || !inst->iv || !inst->model || !inst->scratch || !inst->out_tmp) {
        nb_destroy(inst);
        return NULL;
    }
    nb_restart(inst);
    return inst;
}

static void clear_categories(nb_instance *inst)
{
    for (size_t i = 0; i < inst->ncategories; i++)
        free(inst->categories[i]);
    free(inst->categories);
    inst->categories = NULL;
    inst->ncategories = 0;
}

void nb_destroy(nb_instance *inst)
{
    if (!inst)
        return;
    for (size_t i = 0; i < inst->nstates; i++) {
        free(inst->states[i]->bytes);
        free(inst->states[i]);
    }
    free(inst->states);
    clear_categories(inst);
    free(inst->error);
    free(inst->name);
    free(inst->r);
    free(inst->iv);
    free(inst->model);
    free(inst->scratch);
    free(inst->out_tmp);
    free(inst);
}

void nb_release(nb_instance *inst)
{
    if (!inst)
        return;
    for (size_t i = 0; i < inst->nstates; i++)
        inst->ops->state_free(inst, inst->states[i]);
    inst->ops->destroy(inst);
    nb_destroy(inst);
}

void nb_restart(nb_instance *inst)
{
    const nb_backend *be = inst->be;
    for (unsigned vr = 0; vr < be->nvars; vr++) {
        double s = NB_TABLE[vr].start;
        inst->r[vr] = be->vars[vr].type == NB_REAL ? s : 0.0;
        inst->iv[vr] = be->vars[vr].type == NB_REAL ? 0 : (int)s;
    }
    /* before initialization ends every group is computed afresh at each read (refresh below) */
    memset(inst->stale, 1, sizeof inst->stale);
    inst->t0 = 0.0;
    inst->initialized = 0;
    free(inst->error);
    inst->error = NULL;
    inst->has_model = 0;
    memset(inst->model, 0, be->model_size);
    inst->phase = NB_INSTANTIATED;
    inst->last_successful_time = 0.0;
    inst->wants_to_terminate = 0;
}

/* ---------------------------------------------------------------- logging */

static const char *status_category(nb_status s)
{
    switch (s) {
    case NB_WARNING: return "logStatusWarning";
    case NB_DISCARD: return "logStatusDiscard";
    case NB_ERROR: return "logStatusError";
    case NB_FATAL: return "logStatusFatal";
    default: return "logAll";
    }
}

static int category_enabled(const nb_instance *inst, const char *category)
{
    if (!inst->categories)
        return 1;
    for (size_t i = 0; i < inst->ncategories; i++)
        if (strcmp(inst->categories[i], category) == 0)
            return 1;
    return 0;
}

#ifndef _WIN32
#define NB_HOST_CALL(inst, call) call
#endif

static void emit(nb_instance *inst, nb_status status, const char *text)
{
    const char *cat = status_category(status);
    if (inst->logging_on ? category_enabled(inst, cat) : status >= NB_ERROR) {
        if (inst->log && inst->host_logger)
            NB_HOST_CALL(inst, inst->log(inst, status, cat, text));
    }
}

void nb_emit_raw(nb_instance *inst, nb_status status, const char *category, const char *message)
{
    const char *cat = category ? category : "";
    if (inst->logging_on ? category_enabled(inst, cat) : status >= NB_ERROR) {
        if (inst->log_raw && inst->host_logger)
            NB_HOST_CALL(inst, inst->log_raw(inst, status, cat, message ? message : ""));
    }
}

void nb_layer_report(nb_instance *inst, nb_status status, const char *fmt, ...)
{
    char text[NB_MSG];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    emit(inst, status, text);
}

static void model_vreport(nb_instance *inst, nb_status status, const char *fmt, va_list ap)
{
    char text[NB_MSG + 256];
    int k = snprintf(text, sizeof text, "%s: ", inst->name);
    if (k < 0)
        k = 0;
    vsnprintf(text + k, sizeof text - (size_t)k, fmt, ap);
    emit(inst, status, text);
}

void nb_model_report(nb_instance *inst, nb_status status, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    model_vreport(inst, status, fmt, ap);
    va_end(ap);
}

/* ModelSlave._fail: the instance becomes unusable, the outputs keep their last values */
void nb_fail(nb_instance *inst, nb_status status, const char *fmt, ...)
{
    char text[NB_MSG + 256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    free(inst->error);
    inst->error = dup_str(text);
    inst->has_model = 0;
    memset(inst->stale, 0, sizeof inst->stale);
    nb_model_report(inst, status, "%s", text);
}

int nb_set_categories(nb_instance *inst, int on, size_t n, const char *const categories[])
{
    char **copy = NULL;
    if (n > 0) {
        copy = (char **)calloc(n, sizeof *copy);
        if (!copy)
            return -1;
        for (size_t i = 0; i < n; i++) {
            if (!(copy[i] = dup_str(categories[i]))) {
                for (size_t k = 0; k < i; k++)
                    free(copy[k]);
                free(copy);
                return -1;
            }
        }
    }
    clear_categories(inst);
    inst->categories = copy;
    inst->ncategories = n;
    inst->logging_on = on ? 1 : 0;
    return 0;
}

/* ---------------------------------------------------------------- values */

static void mark_stale(nb_instance *inst, unsigned vr)
{
    uint64_t m = NB_TABLE[vr].stale;
    for (unsigned g = 0; m && g < NB_NGROUPS; g++, m >>= 1)
        if (m & 1u)
            inst->stale[g] = 1;
}

void nb_write_reals(nb_instance *inst, const unsigned vr[], size_t n, const double values[])
{
    for (size_t i = 0; i < n; i++) {
        inst->r[vr[i]] = values[i];
        mark_stale(inst, vr[i]);
    }
}

void nb_write_ints(nb_instance *inst, const unsigned vr[], size_t n, const int values[])
{
    for (size_t i = 0; i < n; i++) {
        inst->iv[vr[i]] = values[i];
        mark_stale(inst, vr[i]);
    }
}

static void copy_group(nb_instance *inst, unsigned g, const double *from_outputs, int starts)
{
    const nb_backend *be = inst->be;
    for (unsigned k = 0; k < be->n_outputs; k++) {
        unsigned vr = be->out_lo + k;
        if (NB_TABLE[vr].group == (int)g)
            inst->r[vr] = starts ? NB_TABLE[vr].start : from_outputs[k];
    }
}

/* ModelSlave._refresh(g) */
static nb_status refresh(nb_instance *inst, unsigned g, const char *fn)
{
    const nb_backend *be = inst->be;
    const double *in = inst->r + be->in_lo;
    int rc;
    if (inst->has_model) {
        inst->stale[g] = 0;
        inst->msg[0] = 0;
        rc = be->outputs(inst->model, in, inst->out_tmp, inst->msg, sizeof inst->msg);
        if (rc != NB_RC_OK) {
            nb_fail(inst, NB_FATAL, "internal error in %s: %s", fn, inst->msg);
            return NB_ERROR;
        }
        copy_group(inst, g, inst->out_tmp, 0);
    } else if (!inst->initialized && !inst->error) {
        /* a model made for this read only, from the values set so far (stays stale) */
        memset(inst->scratch, 0, be->model_size);
        inst->msg[0] = 0;
        rc = be->make(inst->scratch, inst->r, inst->iv, inst->t0, inst->msg, sizeof inst->msg);
        if (rc == NB_RC_PARAM) {
            copy_group(inst, g, NULL, 1);
            return NB_OK;
        }
        if (rc == NB_RC_OK)
            rc = be->outputs(inst->scratch, in, inst->out_tmp, inst->msg, sizeof inst->msg);
        if (rc != NB_RC_OK) {
            nb_fail(inst, NB_FATAL, "internal error in %s: %s", fn, inst->msg);
            return NB_ERROR;
        }
        copy_group(inst, g, inst->out_tmp, 0);
    } else {
        inst->stale[g] = 0;
    }
    return NB_OK;
}

nb_status nb_refresh_for(nb_instance *inst, const unsigned vr[], size_t n, const char *fn)
{
    uint64_t needed = 0;
    for (size_t i = 0; i < n; i++) {
        int g = NB_TABLE[vr[i]].group;
        if (g >= 0)
            needed |= (uint64_t)1 << g;
    }
    for (unsigned g = 0; needed && g < NB_NGROUPS; g++) {
        if (!((needed >> g) & 1u) || !inst->stale[g])
            continue;
        if (refresh(inst, g, fn) != NB_OK)
            return NB_ERROR;
    }
    return NB_OK;
}

/* ---------------------------------------------------------------- initialization, step */

/* ModelSlave.exit_initialization_mode */
nb_status nb_exit_initialization(nb_instance *inst)
{
    const nb_backend *be = inst->be;
    inst->initialized = 1;
    memset(inst->model, 0, be->model_size);
    inst->msg[0] = 0;
    int rc = be->make(inst->model, inst->r, inst->iv, inst->t0, inst->msg, sizeof inst->msg);
    if (rc == NB_RC_PARAM) {
        nb_fail(inst, NB_ERROR, "parameter error: %s; the instance cannot be used", inst->msg);
        return NB_ERROR;
    }
    if (rc != NB_RC_OK) {
        nb_fail(inst, NB_FATAL, "internal error at initialization: %s", inst->msg);
        return NB_ERROR;
    }
    inst->has_model = 1;
    memset(inst->stale, 1, sizeof inst->stale);
    return NB_OK;
}

/* ModelSlave.do_step: NB_OK, NB_WARNING (step taken, a warning logged) or NB_DISCARD */
nb_status nb_do_step(nb_instance *inst, double t, double h)
{
    const nb_backend *be = inst->be;
    char r1[AUV_REPR_LEN], r2[AUV_REPR_LEN];
    if (!inst->has_model) {
        nb_model_report(inst, NB_ERROR, "%s", inst->error ? inst->error : "doStep called before initialization");
        return NB_DISCARD;
    }
    if (!(h > 0.0 && isfinite(h))) {
        nb_model_report(inst, NB_ERROR, "communication step size = %s s is not allowed: it must be > 0 and finite",
                        py_repr(h, r1));
        return NB_DISCARD;
    }
    const double *in = inst->r + be->in_lo;
    for (unsigned k = 0; k < be->n_inputs; k++) {
        if (!isfinite(in[k])) {
            nb_model_report(inst, NB_ERROR,
                            "input %s = %s at t = %s s is not allowed: it must be a finite real number; step not taken",
                            be->vars[be->in_lo + k].name, py_repr(in[k], r1), py_repr(t, r2));
            return NB_DISCARD;
        }
    }
    inst->msg[0] = 0;
    int rc = be->advance(inst->model, t, h, in, inst->msg, sizeof inst->msg);
    if (rc == NB_RC_PARAM) {
        nb_model_report(inst, NB_ERROR, "at t = %s s: %s; step not taken", py_repr(t, r1), inst->msg);
        return NB_DISCARD;
    }
    if (rc == NB_RC_INTERNAL) {
        nb_fail(inst, NB_FATAL, "internal error at t = %s s: %s", py_repr(t, r1), inst->msg);
        return NB_DISCARD;
    }
    memset(inst->stale, 1, sizeof inst->stale);
    if (rc == NB_RC_WARNING) {
        nb_model_report(inst, NB_WARNING, "%s", inst->msg);
        return NB_OK; /* the Python FMU logs the warning and returns fmi2OK */
    }
    return NB_OK;
}

/* ---------------------------------------------------------------- the native backend (ops.h) */

static int n_instantiate(nb_instance *inst, const char *folder, int visible, char *why, size_t cap)
{
    (void)inst, (void)folder, (void)visible, (void)why, (void)cap;
    return NB_OK;
}

static void n_destroy(nb_instance *inst) { (void)inst; }

static int n_reset(nb_instance *inst)
{
    nb_restart(inst);
    return NB_OK;
}

static int n_setup(nb_instance *inst, double t0, int has_stop, double stop, int has_tol, double tol)
{
    (void)has_stop, (void)stop, (void)has_tol, (void)tol;
    inst->t0 = t0;
    return NB_OK;
}

static int n_nothing(nb_instance *inst)
{
    (void)inst;
    return NB_OK;
}

static int n_get(nb_instance *inst, const char *fn, int type, const unsigned vr[], size_t nvr, const unsigned idx[],
                 size_t nidx, void *values)
{
    unsigned buf[64], *refs = buf;
    size_t m = 0;
    (void)vr, (void)nvr;
    if (nidx > 64 && !(refs = (unsigned *)malloc(nidx * sizeof *refs))) {
        nb_layer_report(inst, NB_ERROR, "%s failed: out of memory", fn);
        return NB_ERROR;
    }
    for (size_t i = 0; i < nidx; i++) /* the output groups to refresh (time is no output) */
        if (idx[i] != NB_TIME_SLOT)
            refs[m++] = idx[i];
    int s = nb_refresh_for(inst, refs, m, fn);
    if (refs != buf)
        free(refs);
    for (size_t i = 0; i < nidx; i++) {
        unsigned j = idx[i];
        if (type == NB_REAL)
            ((double *)values)[i] = s != NB_OK ? 0.0 : j == NB_TIME_SLOT ? inst->last_successful_time : inst->r[j];
        else
            ((int *)values)[i] = s != NB_OK ? 0 : type == NB_BOOLEAN ? inst->iv[j] != 0 : inst->iv[j];
    }
    return s;
}

static int n_set(nb_instance *inst, const char *fn, int type, const unsigned vr[], size_t nvr, const unsigned idx[],
                 size_t nidx, const void *values)
{
    (void)fn, (void)vr, (void)nvr;
    if (type == NB_REAL) {
        nb_write_reals(inst, idx, nidx, (const double *)values);
        return NB_OK;
    }
    for (size_t i = 0; i < nidx; i++) {
        /* a Boolean: any non-zero value is true (stored as 1, as Python's bool() does) */
        int v = type == NB_BOOLEAN ? ((const int *)values)[i] != 0 : ((const int *)values)[i];
        nb_write_ints(inst, &idx[i], 1, &v);
    }
    return NB_OK;
}

static int n_state_get(nb_instance *inst, const char *fn, nb_saved *s)
{
    unsigned char *bytes;
    size_t size;
    if (nb_state_save(inst, &bytes, &size) != 0) {
        nb_layer_report(inst, NB_ERROR, "%s failed: out of memory", fn);
        return NB_ERROR;
    }
    free(s->bytes);
    s->bytes = bytes;
    s->size = size;
    return NB_OK;
}

static int n_state_set(nb_instance *inst, const char *fn, const nb_saved *s)
{
    char why[NB_MSG];
    if (nb_state_load(inst, s->bytes, s->size, why, sizeof why) != 0) {
        nb_model_report(inst, NB_ERROR, "%s refused, the instance is unchanged: %s", fn, why);
        return NB_ERROR;
    }
    return NB_OK;
}

static void n_state_free(nb_instance *inst, nb_saved *s)
{
    (void)inst;
    free(s->bytes);
    s->bytes = NULL;
    s->size = 0;
}

static int n_state_bytes(nb_instance *inst, const char *fn, const nb_saved *s, unsigned char **bytes, size_t *size,
                         int *owned)
{
    (void)inst, (void)fn;
    *bytes = s->bytes;
    *size = s->size;
    *owned = 0;
    return NB_OK;
}

static int n_state_from_bytes(nb_instance *inst, const char *fn, const unsigned char *bytes, size_t size, nb_saved *s)
{
    unsigned char *copy = (unsigned char *)malloc(size ? size : 1);
    if (!copy) {
        nb_layer_report(inst, NB_ERROR, "%s failed: out of memory", fn);
        return NB_ERROR;
    }
    memcpy(copy, bytes, size);
    free(s->bytes);
    s->bytes = copy;
    s->size = size;
    return NB_OK;
}

static int nb_exit_initialization_op(nb_instance *inst) { return (int)nb_exit_initialization(inst); }
static int nb_do_step_op(nb_instance *inst, double t, double h) { return (int)nb_do_step(inst, t, h); }

const nb_ops nb_native_ops = {
    "native",     n_instantiate, n_destroy, n_reset,     n_setup,       n_nothing,          nb_exit_initialization_op,
    n_nothing,    n_get,         n_set,     nb_do_step_op, n_state_get, n_state_set,        n_state_free,
    n_state_bytes, n_state_from_bytes,
};
