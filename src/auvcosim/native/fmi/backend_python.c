/*
 * The python backend (ops.h) of a pythonfmu (FMI 2.0) or pythonfmu3 (FMI 3.0) FMU: the FMU's slave
 * class in its resources/ folder, called through the CPython stable ABI (python_api.h). The layer
 * does here what pythonfmu's and pythonfmu3's C++ wrappers did, so that neither is loaded:
 *
 *   - instantiate: the interpreter (python_api.c), the resources folder first on sys.path (once),
 *     the build's module (NB_PY_MODULE, the one its slavemodule.txt names) and class (NB_PY_CLASS),
 *     and an instance made as the wrappers make it: cls(instance_name=, resources=, visible=);
 *     fmiXReset makes a new one the same way;
 *   - every call: the method of the same name (setup_experiment, enter_initialization_mode,
 *     exit_initialization_mode, terminate, do_step, get_real / get_float64, set_real / set_float64,
 *     ..., _get_fmu_state, _set_fmu_state, and the class's _fmu_state_to_bytes /
 *     _fmu_state_from_bytes), with the GIL taken for the call; then the instance's log_queue goes to
 *     the host (status, category and message as the slave logged them; nb_emit_raw);
 *   - the model's own refusals, which the Python slave can only log: a call during which it logged
 *     a message of status Error or Fatal answers fmiXError (a refused parameter at the end of
 *     initialization, a state whose content it rejects); a Python exception that escapes the
 *     slave's code is logged and answers fmiXFatal (the instance is then unusable);
 *   - the fast path (FMI 2.0, an auvcosim ModelSlave: its _fast_info table): doStep and the Real,
 *     Integer and Boolean gets and input sets read and write the slave's value list (_vals) and
 *     stale flags (_stale) directly, exactly what its get_real / set_real would do once the layer's
 *     checks passed, and call its _fast_refresh for a stale output group. AUVCOSIM_FMU_FAST=0 at
 *     instantiation or reset calls the methods by name instead; AUVCOSIM_FMU_TRACE=1 prints which
 *     path each instance takes.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_table.h"
#include "instance.h"
#include "python_api.h"

#define P nb_py

typedef struct {
    PyObj *cls, *slave, *queue;
    PyObj *do_step, *refresh; /* the fast path's bound methods (NULL: off) */
    unsigned char *table;     /* the fast path's table: 10 bytes per value reference */
    int worst;                /* the worst status the slave logged during the current call */
    char *folder;
    int visible;
} py_data;

static PyObj *py_true;
enum {
    S_VALS, S_STALE, S_STATUS, S_CATEGORY, S_MSG, S_SETUP, S_ENTER, S_EXIT, S_TERMINATE, S_DO_STEP,
    S_GET_FMU_STATE, S_SET_FMU_STATE, S_TO_BYTES, S_FROM_BYTES, S_FAST_INFO, S_FAST_REFRESH, S_REAL, S_INTEGER,
    S_BOOLEAN, S_GET2_R, S_GET2_I, S_GET2_B, S_SET2_R, S_SET2_I, S_SET2_B, S_GET3_R, S_GET3_I, S_GET3_B, S_SET3_R,
    S_SET3_I, S_SET3_B, S_LOG_QUEUE, S_COUNT
};
static const char *const NAMES[S_COUNT] = {
    "_vals", "_stale", "status", "category", "msg", "setup_experiment", "enter_initialization_mode",
    "exit_initialization_mode", "terminate", "do_step", "_get_fmu_state", "_set_fmu_state", "_fmu_state_to_bytes",
    "_fmu_state_from_bytes", "_fast_info", "_fast_refresh", "Real", "Integer", "Boolean", "get_real", "get_integer",
    "get_boolean", "set_real", "set_integer", "set_boolean", "get_float64", "get_int32", "get_boolean", "set_float64",
    "set_int32", "set_boolean", "log_queue",
};
static PyObj *s[S_COUNT];
static int names_ready; /* under the GIL */

static py_data *D(nb_instance *inst) { return (py_data *)inst->py; }

static void clear(PyObj **p)
{
    if (*p) {
        P.DecRef(*p);
        *p = NULL;
    }
}

/* ---------------------------------------------------------------- messages */

static void flush_log(nb_instance *inst)
{
    py_data *d = D(inst);
    if (!d->queue)
        return;
    py_ssize n = P.ListSize(d->queue);
    for (py_ssize i = 0; i < n; i++) {
        PyObj *m = P.ListGetItem(d->queue, i), *st = NULL, *cat = NULL, *msg = NULL, *cb = NULL, *mb = NULL;
        long status = NB_ERROR;
        if (m && (st = P.GetAttr(m, s[S_STATUS])) != NULL)
            status = P.LongAsLong(st);
        if (m && (cat = P.GetAttr(m, s[S_CATEGORY])) != NULL && cat != P.None)
            cb = P.AsUTF8String(cat);
        if (m && (msg = P.GetAttr(m, s[S_MSG])) != NULL)
            mb = P.AsUTF8String(msg);
        if (P.ErrOccurred())
            P.ErrClear();
        if (status < NB_OK || status > NB_FATAL)
            status = NB_ERROR;
        if ((int)status > d->worst)
            d->worst = (int)status;
        nb_emit_raw(inst, (nb_status)status, cb ? P.BytesAsString(cb) : "", mb ? P.BytesAsString(mb) : "");
        PyObj *drop[] = {st, cat, msg, cb, mb};
        for (size_t k = 0; k < sizeof drop / sizeof drop[0]; k++)
            if (drop[k])
                P.DecRef(drop[k]);
    }
    if (n > 0)
        P.ListSetSlice(d->queue, 0, n, NULL);
    if (P.ErrOccurred())
        P.ErrClear();
}

/* A Python exception escaped the slave's code (never with auvcosim's error policy): logged with
 * what it says; the instance is unusable (NB_FATAL). The GIL is held. */
static int escaped(nb_instance *inst, const char *fn)
{
    PyObj *type = NULL, *value = NULL, *tb = NULL, *tname = NULL, *tb8 = NULL, *text = NULL, *vb8 = NULL;
    P.ErrFetch(&type, &value, &tb);
    if (type && (tname = P.GetAttrString(type, "__name__")) != NULL)
        tb8 = P.AsUTF8String(tname);
    if (value && (text = P.Str(value)) != NULL)
        vb8 = P.AsUTF8String(text);
    if (P.ErrOccurred())
        P.ErrClear();
    nb_layer_report(inst, NB_FATAL, "%s: a Python exception escaped the FMU's code: %s: %s; the instance is unusable",
                    fn, tb8 ? P.BytesAsString(tb8) : "?", vb8 ? P.BytesAsString(vb8) : "(no message)");
    PyObj *drop[] = {type, value, tb, tname, tb8, text, vb8};
    for (size_t i = 0; i < sizeof drop / sizeof drop[0]; i++)
        if (drop[i])
            P.DecRef(drop[i]);
    return NB_FATAL;
}

/* the GIL for a call (0 after a message when the interpreter is gone) */
static int begin(nb_instance *inst, const char *fn, int *gil)
{
    if (!nb_py_alive()) {
        nb_layer_report(inst, NB_ERROR, "%s refused: the Python interpreter of this process has been finalized", fn);
        return 0;
    }
    *gil = P.GILState_Ensure();
    D(inst)->worst = NB_OK;
    return 1;
}

/* the log queue to the host, the GIL given back; the call's status: a refusal the slave logged
 * (status Error or Fatal) makes an OK or Warning call fmiXError */
static int end(nb_instance *inst, int gil, int status)
{
    flush_log(inst);
    P.GILState_Release(gil);
    if (status <= NB_WARNING && D(inst)->worst >= NB_ERROR)
        return NB_ERROR;
    return status;
}

/* obj.name(args...) with the result dropped: NB_OK or the escaped exception */
static int call_method(nb_instance *inst, const char *fn, PyObj *name, PyObj *a, PyObj *b)
{
    PyObj *r = P.CallMethodObjArgs(D(inst)->slave, name, a, b, NULL);
    if (!r)
        return escaped(inst, fn);
    P.DecRef(r);
    return NB_OK;
}

/* ---------------------------------------------------------------- the slave */

static int fast_wanted(void)
{
    const char *env = getenv("AUVCOSIM_FMU_FAST");
    return !(env && strcmp(env, "0") == 0);
}

static void trace(const nb_instance *inst, const char *why_not)
{
    const char *env = getenv("AUVCOSIM_FMU_TRACE");
    if (env && strcmp(env, "1") == 0)
        fprintf(stderr, "%s: instance '%s': fast path %s%s\n", NB_MODEL_IDENTIFIER, inst->name,
                why_not ? "off: " : "on", why_not ? why_not : "");
}

static void drop_slave(py_data *d)
{
    clear(&d->slave);
    clear(&d->queue);
    clear(&d->do_step);
    clear(&d->refresh);
    free(d->table);
    d->table = NULL;
}

/* the fast path for an FMI 2.0 ModelSlave of this FMU (its _fast_info table), else off */
static void claim(nb_instance *inst)
{
    py_data *d = D(inst);
    const char *why_not = "the slave is not an auvcosim ModelSlave of this FMU";
    PyObj *ident = NULL, *info = NULL;
    if (inst->fmi != 2) {
        why_not = "FMI 3.0 calls the slave's methods";
        goto done;
    }
    if (!fast_wanted()) {
        why_not = "AUVCOSIM_FMU_FAST=0";
        goto done;
    }
    if (!(ident = P.UnicodeFromString(NB_PY_CLASS)))
        goto done;
    info = P.CallMethodObjArgs(d->slave, s[S_FAST_INFO], ident, NULL);
    if (!info)
        goto done;
    py_ssize n = P.BytesSize(info); /* -1 (TypeError) for None */
    if (n != (py_ssize)(10 * (size_t)NB_BACKEND->nvars) || n == 0)
        goto done;
    const char *b = P.BytesAsString(info);
    if (!b || !(d->table = (unsigned char *)malloc((size_t)n)))
        goto done;
    memcpy(d->table, b, (size_t)n);
    d->do_step = P.GetAttr(d->slave, s[S_DO_STEP]);
    d->refresh = P.GetAttr(d->slave, s[S_FAST_REFRESH]);
    if (!d->do_step || !d->refresh) {
        clear(&d->do_step);
        clear(&d->refresh);
        free(d->table);
        d->table = NULL;
        goto done;
    }
    why_not = NULL;
done:
    if (P.ErrOccurred())
        P.ErrClear();
    if (ident)
        P.DecRef(ident);
    if (info)
        P.DecRef(info);
    trace(inst, why_not);
}

/* a new slave object (instantiate, reset); NB_OK or the escaped exception. The GIL is held. */
static int make_slave(nb_instance *inst, const char *fn)
{
    py_data *d = D(inst);
    PyObj *args = P.TupleNew(0), *kwargs = P.DictNew(), *v;
    int ok = args && kwargs;
    if (ok && (v = P.UnicodeFromString(inst->name)) != NULL) {
        ok = P.DictSetItemString(kwargs, "instance_name", v) == 0;
        P.DecRef(v);
    } else {
        ok = 0;
    }
    if (ok && (v = P.UnicodeFromString(d->folder)) != NULL) {
        ok = P.DictSetItemString(kwargs, "resources", v) == 0;
        P.DecRef(v);
    } else {
        ok = 0;
    }
    if (ok && (v = P.BoolFromLong(d->visible)) != NULL) {
        ok = P.DictSetItemString(kwargs, "visible", v) == 0;
        P.DecRef(v);
    } else {
        ok = 0;
    }
    PyObj *slave = ok ? P.Call(d->cls, args, kwargs) : NULL;
    if (args)
        P.DecRef(args);
    if (kwargs)
        P.DecRef(kwargs);
    if (!slave)
        return escaped(inst, fn);
    PyObj *queue = P.GetAttr(slave, s[S_LOG_QUEUE]);
    if (!queue || P.ListSize(queue) < 0) {
        if (queue)
            P.DecRef(queue);
        P.DecRef(slave);
        return escaped(inst, fn);
    }
    drop_slave(d);
    d->slave = slave;
    d->queue = queue;
    claim(inst);
    return NB_OK;
}

/* the class from the build's module, the folder first on sys.path; the GIL is held */
static int load_class(nb_instance *inst, char *why, size_t cap)
{
    py_data *d = D(inst);
    if (!names_ready) {
        int ok = (py_true = P.BoolFromLong(1)) != NULL; /* kept: compared by identity with the stale flags */
        for (int i = 0; i < S_COUNT; i++)
            if (!(s[i] = P.InternFromString(NAMES[i])))
                ok = 0;
        if (!ok) {
            P.ErrClear();
            snprintf(why, cap, "the Python interpreter cannot make strings");
            return NB_ERROR;
        }
        names_ready = 1;
    }
    PyObj *path = P.SysGetObject("path"); /* borrowed */
    PyObj *folder = P.UnicodeFromString(d->folder);
    int rc = NB_ERROR;
    if (!path || !folder) {
        snprintf(why, cap, "the Python interpreter has no sys.path");
    } else {
        int has = P.SequenceContains(path, folder);
        if (has == 0 && P.ListInsert(path, 0, folder) != 0)
            has = -1;
        if (has < 0) {
            snprintf(why, cap, "the resources folder cannot be put on sys.path");
        } else {
            PyObj *module = P.ImportModule(NB_PY_MODULE);
            if (module) {
                d->cls = P.GetAttrString(module, NB_PY_CLASS);
                P.DecRef(module);
            }
            if (d->cls) {
                rc = NB_OK;
            } else {
                PyObj *type = NULL, *value = NULL, *tb = NULL, *text = NULL, *b8 = NULL;
                P.ErrFetch(&type, &value, &tb);
                if (value && (text = P.Str(value)) != NULL)
                    b8 = P.AsUTF8String(text);
                if (P.ErrOccurred())
                    P.ErrClear();
                snprintf(why, cap, "the FMU's Python code (module %s, class %s in %s) cannot be loaded by this "
                         "interpreter (CPython %.12s): %s", NB_PY_MODULE, NB_PY_CLASS, d->folder, P.GetVersion(),
                         b8 ? P.BytesAsString(b8) : "(no message)");
                PyObj *drop[] = {type, value, tb, text, b8};
                for (size_t i = 0; i < sizeof drop / sizeof drop[0]; i++)
                    if (drop[i])
                        P.DecRef(drop[i]);
            }
        }
    }
    if (folder)
        P.DecRef(folder);
    if (P.ErrOccurred())
        P.ErrClear();
    return rc;
}

static int p_instantiate(nb_instance *inst, const char *folder, int visible, char *why, size_t cap)
{
    if (nb_py_acquire(why, cap) != 0)
        return NB_ERROR;
    py_data *d = (py_data *)calloc(1, sizeof *d);
    size_t n = strlen(folder) + 1;
    if (!d || !(d->folder = (char *)malloc(n))) {
        free(d);
        snprintf(why, cap, "out of memory");
        return NB_ERROR;
    }
    memcpy(d->folder, folder, n);
    d->visible = visible;
    inst->py = d;
    int gil = P.GILState_Ensure();
    int rc = load_class(inst, why, cap);
    if (rc == NB_OK && make_slave(inst, "fmiInstantiate") != NB_OK) {
        snprintf(why, cap, "the FMU's Python class %s raised an exception when it was instantiated (see the message "
                 "before this one)", NB_PY_CLASS);
        rc = NB_ERROR;
    }
    if (rc == NB_OK)
        flush_log(inst);
    P.GILState_Release(gil);
    return rc;
}

static void p_destroy(nb_instance *inst)
{
    py_data *d = D(inst);
    if (!d)
        return;
    if (nb_py_alive()) { /* at a Python host's exit its objects are gone with it */
        int gil = P.GILState_Ensure();
        drop_slave(d);
        clear(&d->cls);
        P.GILState_Release(gil);
    }
    free(d->table);
    free(d->folder);
    free(d);
    inst->py = NULL;
}

static int p_reset(nb_instance *inst)
{
    int gil;
    if (!begin(inst, "fmiReset", &gil))
        return NB_ERROR;
    int rc = make_slave(inst, inst->fmi == 3 ? "fmi3Reset" : "fmi2Reset");
    return end(inst, gil, rc);
}

static int p_setup(nb_instance *inst, double t0, int has_stop, double stop, int has_tol, double tol)
{
    int gil;
    (void)has_stop, (void)stop, (void)has_tol, (void)tol;
    if (inst->fmi == 3) /* pythonfmu3's slaves take no start time: the adapter gets it at the first step */
        return NB_OK;
    if (!begin(inst, "fmi2SetupExperiment", &gil))
        return NB_ERROR;
    PyObj *pt = P.FloatFromDouble(t0);
    int rc = pt ? call_method(inst, "fmi2SetupExperiment", s[S_SETUP], pt, NULL) : escaped(inst, "fmi2SetupExperiment");
    if (pt)
        P.DecRef(pt);
    return end(inst, gil, rc);
}

static int simple(nb_instance *inst, const char *fn2, const char *fn3, int name)
{
    int gil;
    const char *fn = inst->fmi == 3 ? fn3 : fn2;
    if (!begin(inst, fn, &gil))
        return NB_ERROR;
    return end(inst, gil, call_method(inst, fn, s[name], NULL, NULL));
}

static int p_enter(nb_instance *inst)
{
    return simple(inst, "fmi2EnterInitializationMode", "fmi3EnterInitializationMode", S_ENTER);
}
static int p_exit(nb_instance *inst)
{
    return simple(inst, "fmi2ExitInitializationMode", "fmi3ExitInitializationMode", S_EXIT);
}
static int p_terminate(nb_instance *inst)
{
    if (!nb_py_alive()) /* a Python host terminating its FMUs after its interpreter ended (at exit): nothing left */
        return NB_OK;
    return simple(inst, "fmi2Terminate", "fmi3Terminate", S_TERMINATE);
}

/* ---------------------------------------------------------------- values */

static int group_of(const py_data *d, unsigned vr) { return (int)d->table[10 * (size_t)vr] - 1; }
static int is_input(const py_data *d, unsigned vr) { return d->table[10 * (size_t)vr + 1] != 0; }
static uint64_t mask_of(const py_data *d, unsigned vr)
{
    const unsigned char *p = d->table + 10 * (size_t)vr + 2;
    uint64_t m = 0;
    for (int i = 7; i >= 0; i--)
        m = m << 8 | p[i];
    return m;
}

static void zeros(int type, size_t n, void *values)
{
    if (type == NB_REAL)
        memset(values, 0, n * sizeof(double));
    else
        memset(values, 0, n * sizeof(int));
}

/* values[i] = the Python value v as the C value of type (Real: double; Integer, Boolean: int); an error is left set */
static void c_value(int type, PyObj *v, void *values, size_t i)
{
    if (type == NB_REAL)
        ((double *)values)[i] = P.FloatAsDouble(v);
    else if (type == NB_INTEGER)
        ((int *)values)[i] = (int)P.LongAsLong(v);
    else
        ((int *)values)[i] = P.IsTrue(v);
}

/* get of the fast path: the stale groups refreshed, then _vals read (GIL held) */
static int fast_get(nb_instance *inst, const char *fn, int type, const unsigned vr[], size_t nvr, void *values)
{
    py_data *d = D(inst);
    PyObj *stale = NULL, *vals = NULL;
    uint64_t needed = 0;
    int rc = NB_OK, failed = 0;
    for (size_t i = 0; i < nvr; i++) {
        int g = group_of(d, vr[i]);
        if (g >= 0)
            needed |= (uint64_t)1 << g;
    }
    if (needed) {
        if (!(stale = P.GetAttr(d->slave, s[S_STALE])))
            goto escaped;
        for (int g = 0; g < 64 && !failed; g++) {
            if (!((needed >> g) & 1u))
                continue;
            PyObj *flag = P.ListGetItem(stale, g);
            if (!flag)
                goto escaped;
            if (flag != py_true)
                continue;
            PyObj *pg = P.LongFromLong(g);
            PyObj *tname = s[type == NB_REAL ? S_REAL : type == NB_INTEGER ? S_INTEGER : S_BOOLEAN];
            PyObj *r = pg ? P.CallFunctionObjArgs(d->refresh, pg, tname, NULL) : NULL;
            if (pg)
                P.DecRef(pg);
            if (!r)
                goto escaped;
            failed = P.IsTrue(r) == 0; /* False: an internal error, logged by the slave; zeros returned */
            P.DecRef(r);
        }
    }
    if (failed) {
        zeros(type, nvr, values);
        goto finish;
    }
    if (!(vals = P.GetAttr(d->slave, s[S_VALS])))
        goto escaped;
    for (size_t i = 0; i < nvr; i++) {
        PyObj *v = P.ListGetItem(vals, (py_ssize)vr[i]);
        if (!v)
            goto escaped;
        c_value(type, v, values, i);
    }
    if (P.ErrOccurred())
        goto escaped;
    goto finish;
escaped:
    zeros(type, nvr, values);
    rc = escaped(inst, fn);
finish:
    if (stale)
        P.DecRef(stale);
    if (vals)
        P.DecRef(vals);
    return rc;
}

static PyObj *py_value(int type, const void *values, size_t i)
{
    if (type == NB_REAL)
        return P.FloatFromDouble(((const double *)values)[i]);
    if (type == NB_INTEGER)
        return P.LongFromLong(((const int *)values)[i]);
    return P.BoolFromLong(((const int *)values)[i]);
}

/* set of inputs on the fast path (GIL held): _vals written, the dependent groups marked stale */
static int fast_set(nb_instance *inst, const char *fn, int type, const unsigned vr[], size_t nvr, const void *values,
                    uint64_t dirty)
{
    py_data *d = D(inst);
    PyObj *vals = NULL, *stale = NULL;
    int rc = NB_OK;
    if (!(vals = P.GetAttr(d->slave, s[S_VALS])))
        goto escaped;
    for (size_t i = 0; i < nvr; i++) {
        PyObj *v = py_value(type, values, i);
        if (!v || P.ListSetItem(vals, (py_ssize)vr[i], v) != 0) /* steals v */
            goto escaped;
    }
    if (dirty) {
        if (!(stale = P.GetAttr(d->slave, s[S_STALE])))
            goto escaped;
        for (int g = 0; g < 64; g++) {
            if (!((dirty >> g) & 1u))
                continue;
            P.IncRef(py_true);
            if (P.ListSetItem(stale, g, py_true) != 0)
                goto escaped;
        }
    }
    goto finish;
escaped:
    rc = escaped(inst, fn);
finish:
    if (vals)
        P.DecRef(vals);
    if (stale)
        P.DecRef(stale);
    return rc;
}

static PyObj *vr_list(const unsigned vr[], size_t nvr)
{
    PyObj *list = P.ListNew((py_ssize)nvr);
    for (size_t i = 0; list && i < nvr; i++) {
        PyObj *v = P.LongFromLong((long)vr[i]);
        if (!v || P.ListSetItem(list, (py_ssize)i, v) != 0) {
            P.DecRef(list);
            return NULL;
        }
    }
    return list;
}

static int method_of(const nb_instance *inst, int type, int set)
{
    static const int m2[2][3] = {{S_GET2_R, S_GET2_I, S_GET2_B}, {S_SET2_R, S_SET2_I, S_SET2_B}};
    static const int m3[2][3] = {{S_GET3_R, S_GET3_I, S_GET3_B}, {S_SET3_R, S_SET3_I, S_SET3_B}};
    return (inst->fmi == 3 ? m3 : m2)[set][type - 1];
}

static int p_get(nb_instance *inst, const char *fn, int type, const unsigned vr[], size_t nvr, const unsigned idx[],
                 size_t nidx, void *values)
{
    int gil, rc = NB_OK;
    (void)idx;
    if (!begin(inst, fn, &gil)) {
        zeros(type, nidx, values);
        return NB_ERROR;
    }
    if (D(inst)->table) {
        rc = fast_get(inst, fn, type, vr, nvr, values);
        return end(inst, gil, rc);
    }
    PyObj *list = vr_list(vr, nvr), *r = NULL;
    if (list)
        r = P.CallMethodObjArgs(D(inst)->slave, s[method_of(inst, type, 0)], list, NULL);
    if (list)
        P.DecRef(list);
    if (!r || P.SequenceSize(r) != (py_ssize)nidx) {
        zeros(type, nidx, values);
        if (r) {
            P.DecRef(r);
            nb_layer_report(inst, NB_FATAL, "%s: the FMU's Python code returned a list of another length than %zu; "
                            "the instance is unusable", fn, nidx);
            rc = NB_FATAL;
        } else {
            rc = escaped(inst, fn);
        }
        return end(inst, gil, rc);
    }
    for (size_t i = 0; i < nidx; i++) {
        PyObj *v = P.SequenceGetItem(r, (py_ssize)i);
        if (!v)
            break;
        c_value(type, v, values, i);
        P.DecRef(v);
    }
    P.DecRef(r);
    if (P.ErrOccurred()) {
        zeros(type, nidx, values);
        rc = escaped(inst, fn);
    }
    return end(inst, gil, rc);
}

static int p_set(nb_instance *inst, const char *fn, int type, const unsigned vr[], size_t nvr, const unsigned idx[],
                 size_t nidx, const void *values)
{
    py_data *d = D(inst);
    int gil, rc = NB_OK;
    (void)idx;
    if (!begin(inst, fn, &gil))
        return NB_ERROR;
    if (d->table) {
        uint64_t dirty = 0;
        size_t i = 0;
        for (; i < nvr && is_input(d, vr[i]); i++)
            dirty |= mask_of(d, vr[i]);
        if (i == nvr) /* inputs only: the fast path; a parameter goes through set_<type> */
            return end(inst, gil, fast_set(inst, fn, type, vr, nvr, values, dirty));
    }
    PyObj *list = vr_list(vr, nvr), *vals = P.ListNew((py_ssize)nidx);
    int ok = list && vals;
    for (size_t i = 0; ok && i < nidx; i++) {
        PyObj *v = py_value(type, values, i);
        ok = v && P.ListSetItem(vals, (py_ssize)i, v) == 0;
    }
    rc = ok ? call_method(inst, fn, s[method_of(inst, type, 1)], list, vals) : escaped(inst, fn);
    if (list)
        P.DecRef(list);
    if (vals)
        P.DecRef(vals);
    return end(inst, gil, rc);
}

static int p_do_step(nb_instance *inst, double t, double h)
{
    py_data *d = D(inst);
    int gil, rc;
    const char *fn = inst->fmi == 3 ? "fmi3DoStep" : "fmi2DoStep";
    if (!begin(inst, fn, &gil))
        return NB_ERROR;
    PyObj *pt = P.FloatFromDouble(t), *ph = P.FloatFromDouble(h), *r = NULL;
    if (pt && ph)
        r = d->do_step ? P.CallFunctionObjArgs(d->do_step, pt, ph, NULL)
                       : P.CallMethodObjArgs(d->slave, s[S_DO_STEP], pt, ph, NULL);
    if (pt)
        P.DecRef(pt);
    if (ph)
        P.DecRef(ph);
    if (!r) {
        rc = escaped(inst, fn);
    } else {
        int ok = P.IsTrue(r);
        P.DecRef(r);
        rc = ok > 0 ? NB_OK : ok == 0 ? NB_DISCARD : escaped(inst, fn); /* False: the step was refused */
    }
    return end(inst, gil, rc);
}

/* ---------------------------------------------------------------- FMU states */

static int p_state_get(nb_instance *inst, const char *fn, nb_saved *st)
{
    int gil;
    if (!begin(inst, fn, &gil))
        return NB_ERROR;
    PyObj *obj = P.CallMethodObjArgs(D(inst)->slave, s[S_GET_FMU_STATE], NULL);
    if (!obj)
        return end(inst, gil, escaped(inst, fn));
    if (st->obj)
        P.DecRef((PyObj *)st->obj);
    st->obj = obj;
    return end(inst, gil, NB_OK);
}

static int p_state_set(nb_instance *inst, const char *fn, const nb_saved *st)
{
    int gil;
    if (!begin(inst, fn, &gil))
        return NB_ERROR;
    return end(inst, gil, call_method(inst, fn, s[S_SET_FMU_STATE], (PyObj *)st->obj, NULL));
}

static void p_state_free(nb_instance *inst, nb_saved *st)
{
    (void)inst;
    if (st->obj && nb_py_alive()) {
        int gil = P.GILState_Ensure();
        P.DecRef((PyObj *)st->obj);
        P.GILState_Release(gil);
    }
    st->obj = NULL;
}

static int p_state_bytes(nb_instance *inst, const char *fn, const nb_saved *st, unsigned char **bytes, size_t *size,
                         int *owned)
{
    int gil, rc = NB_OK;
    *bytes = NULL, *size = 0, *owned = 0;
    if (!begin(inst, fn, &gil))
        return NB_ERROR;
    PyObj *b = P.CallMethodObjArgs(D(inst)->cls, s[S_TO_BYTES], (PyObj *)st->obj, NULL);
    py_ssize n = b ? P.BytesSize(b) : -1;
    const char *p = n >= 0 ? P.BytesAsString(b) : NULL;
    if (!p) {
        rc = escaped(inst, fn);
    } else if (!(*bytes = (unsigned char *)malloc(n ? (size_t)n : 1))) {
        nb_layer_report(inst, NB_ERROR, "%s failed: out of memory", fn);
        rc = NB_ERROR;
    } else {
        memcpy(*bytes, p, (size_t)n);
        *size = (size_t)n;
        *owned = 1;
    }
    if (b)
        P.DecRef(b);
    return end(inst, gil, rc);
}

static int p_state_from_bytes(nb_instance *inst, const char *fn, const unsigned char *bytes, size_t size,
                              nb_saved *st)
{
    int gil;
    if (!begin(inst, fn, &gil))
        return NB_ERROR;
    PyObj *b = P.BytesFromStringAndSize((const char *)bytes, (py_ssize)size);
    PyObj *obj = b ? P.CallMethodObjArgs(D(inst)->cls, s[S_FROM_BYTES], b, NULL) : NULL;
    if (b)
        P.DecRef(b);
    if (!obj)
        return end(inst, gil, escaped(inst, fn));
    if (st->obj)
        P.DecRef((PyObj *)st->obj);
    st->obj = obj;
    return end(inst, gil, NB_OK);
}

const nb_ops nb_python_ops = {
    "python",    p_instantiate, p_destroy,   p_reset,      p_setup,       p_enter,           p_exit,
    p_terminate, p_get,         p_set,       p_do_step,    p_state_get,   p_state_set,       p_state_free,
    p_state_bytes, p_state_from_bytes,
};
