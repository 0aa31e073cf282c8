/*
 * auvcosim checking layer: the fast path, fmi2DoStep and fmi2Get/Set of inputs and outputs
 * served through the CPython stable ABI past pythonfmu's C++ wrapper (see below).
 */
#include "shim_internal.h"

/* ---------------------------------------------------------------- fast path (CPython C API)
 *
 * fmi2DoStep and fmi2Get/Set of Reals, Integers and Booleans are served here, past pythonfmu's
 * C++ wrapper, by calling the instance's Python object (auvcosim.fmi.base.ModelSlave) directly:
 *
 *   - after pythonfmu's fmi2Instantiate or fmi2Reset created the Python instance, the layer takes
 *     it (with its per-value-reference table, ModelSlave._fast_info) from the registry every
 *     ModelSlave registers itself in (sys.modules["_auvcosim_fast_v1"].created, keyed by the
 *     creating thread's id: the thread that is calling here);
 *   - a get reads ModelSlave._vals (the list of every value by value reference) after
 *     ModelSlave._fast_refresh made each stale output group read current; a set of inputs writes
 *     _vals and marks stale the groups that depend on them (_stale), exactly what ModelSlave's
 *     get_real/set_real do; a set of anything else (parameters) is forwarded to pythonfmu;
 *   - fmi2DoStep calls ModelSlave.do_step (True: fmi2OK, False: fmi2Discard, as pythonfmu);
 *   - after each call the instance's log_queue goes to the host as pythonfmu sends it.
 *
 * The value references are checked (shim_checks.c) exactly as for the forwarded calls. Any thread may
 * call (PyGILState_Ensure/Release). The CPython functions (stable ABI only) are looked up at run
 * time in the running process (dlsym): the library does not link libpython. Without them, without
 * a running interpreter, for an instance that is not a ModelSlave of this FMU, on Windows, or with
 * AUVCOSIM_SHIM_FAST=0 in the environment at fmi2Instantiate or fmi2Reset, every call of that
 * instance is forwarded to pythonfmu. AUVCOSIM_SHIM_TRACE=1 prints the path each instance takes.
 *
 * Why it is exact: pythonfmu's wrapper does nothing else for these calls than build Python lists,
 * call the ModelSlave method by name, convert the results (PyFloat_AsDouble, PyLong_AsLong,
 * PyObject_IsTrue; a set passes Python floats, ints and bools) and pass the log queue to the
 * logger; ModelSlave's get_real/set_real only index _vals and _stale once the C checks passed,
 * which is what is done here with the same objects.
 */

typedef struct _py_object PyObj; /* opaque: only pointers are handled */
typedef intptr_t py_ssize;

static struct {
    int (*IsInitialized)(void);
    int (*GILState_Ensure)(void);
    void (*GILState_Release)(int);
    unsigned long (*ThreadIdent)(void);
    PyObj *(*ImportGetModuleDict)(void);
    PyObj *(*DictGetItemString)(PyObj *, const char *);
    PyObj *(*DictGetItem)(PyObj *, PyObj *);
    int (*DictDelItem)(PyObj *, PyObj *);
    PyObj *(*GetAttr)(PyObj *, PyObj *);
    int (*SetAttr)(PyObj *, PyObj *, PyObj *);
    PyObj *(*InternFromString)(const char *);
    PyObj *(*CallFunctionObjArgs)(PyObj *, ...);
    py_ssize (*ListSize)(PyObj *);
    PyObj *(*ListGetItem)(PyObj *, py_ssize);
    int (*ListSetItem)(PyObj *, py_ssize, PyObj *);
    int (*ListSetSlice)(PyObj *, py_ssize, py_ssize, PyObj *);
    py_ssize (*BytesSize)(PyObj *);
    char *(*BytesAsString)(PyObj *);
    PyObj *(*FloatFromDouble)(double);
    double (*FloatAsDouble)(PyObj *);
    PyObj *(*LongFromLong)(long);
    PyObj *(*LongFromUnsignedLong)(unsigned long);
    long (*LongAsLong)(PyObj *);
    PyObj *(*BoolFromLong)(long);
    int (*IsTrue)(PyObj *);
    PyObj *(*ErrOccurred)(void);
    void (*ErrFetch)(PyObj **, PyObj **, PyObj **);
    void (*ErrClear)(void);
    PyObj *(*Str)(PyObj *);
    PyObj *(*AsUTF8String)(PyObj *);
    void (*IncRef)(PyObj *);
    void (*DecRef)(PyObj *);
} py;

static int py_state; /* 0: not looked up yet, 1: usable, -1: not available (under load_mutex) */
#ifndef _WIN32
static int py_syms; /* 0: not looked up yet, 1: found, -1: missing (under load_mutex) */
#endif

static int py_state_now(void)
{
    load_lock();
    int state = py_state;
    load_unlock();
    return state;
}
static PyObj *py_true;
static PyObj *s_vals, *s_stale, *s_log_queue, *s_do_step, *s_fast_refresh, *s_fast_info, *s_created, *s_status,
    *s_category, *s_msg, *s_claims;
static PyObj *s_type_name[4]; /* "Real", "Integer", "Boolean" for _fast_refresh */

/* 1 when the CPython functions are found and an interpreter runs; looked up once. */
static int py_api(void)
{
#ifdef _WIN32
    return 0;
#else
    /* The caller may hold the GIL: load_mutex is taken here with it, but never held while the GIL
     * is awaited, and no holder of it waits for the GIL, so this cannot deadlock. */
    load_lock();
    int state = py_state;
    if (!state && !py_syms) {
        int ok = 1;
#define PYSYM(field, name)                                                                                          \
    do {                                                                                                            \
        void *p_ = dlsym(RTLD_DEFAULT, name);                                                                       \
        if (!p_ && inner_handle)                                                                                    \
            p_ = dlsym(inner_handle, name);                                                                         \
        *(void **)(&py.field) = p_;                                                                                 \
        if (!p_)                                                                                                    \
            ok = 0;                                                                                                 \
    } while (0)
    PYSYM(IsInitialized, "Py_IsInitialized");
    PYSYM(GILState_Ensure, "PyGILState_Ensure");
    PYSYM(GILState_Release, "PyGILState_Release");
    PYSYM(ThreadIdent, "PyThread_get_thread_ident");
    PYSYM(ImportGetModuleDict, "PyImport_GetModuleDict");
    PYSYM(DictGetItemString, "PyDict_GetItemString");
    PYSYM(DictGetItem, "PyDict_GetItem");
    PYSYM(DictDelItem, "PyDict_DelItem");
    PYSYM(GetAttr, "PyObject_GetAttr");
    PYSYM(SetAttr, "PyObject_SetAttr");
    PYSYM(InternFromString, "PyUnicode_InternFromString");
    PYSYM(CallFunctionObjArgs, "PyObject_CallFunctionObjArgs");
    PYSYM(ListSize, "PyList_Size");
    PYSYM(ListGetItem, "PyList_GetItem");
    PYSYM(ListSetItem, "PyList_SetItem");
    PYSYM(ListSetSlice, "PyList_SetSlice");
    PYSYM(BytesSize, "PyBytes_Size");
    PYSYM(BytesAsString, "PyBytes_AsString");
    PYSYM(FloatFromDouble, "PyFloat_FromDouble");
    PYSYM(FloatAsDouble, "PyFloat_AsDouble");
    PYSYM(LongFromLong, "PyLong_FromLong");
    PYSYM(LongFromUnsignedLong, "PyLong_FromUnsignedLong");
    PYSYM(LongAsLong, "PyLong_AsLong");
    PYSYM(BoolFromLong, "PyBool_FromLong");
    PYSYM(IsTrue, "PyObject_IsTrue");
    PYSYM(ErrOccurred, "PyErr_Occurred");
    PYSYM(ErrFetch, "PyErr_Fetch");
    PYSYM(ErrClear, "PyErr_Clear");
    PYSYM(Str, "PyObject_Str");
    PYSYM(AsUTF8String, "PyUnicode_AsUTF8String");
    PYSYM(IncRef, "Py_IncRef");
    PYSYM(DecRef, "Py_DecRef");
#undef PYSYM
        py_syms = ok ? 1 : -1;
        if (!ok)
            py_state = state = -1;
    }
    load_unlock();
    if (state)
        return state > 0;
    if (!py.IsInitialized())
        return 0; /* a host without Python: pythonfmu starts the interpreter in its first fmi2Instantiate */
    int g = py.GILState_Ensure();
    if (py_state_now() == 0) { /* the GIL serializes the first users */
        int ok;
        PyObj **names[] = {&s_vals,    &s_stale,  &s_log_queue, &s_do_step, &s_fast_refresh,
                           &s_fast_info, &s_created, &s_status,  &s_category, &s_msg,
                           &s_type_name[1], &s_type_name[2], &s_type_name[3], &s_claims};
        const char *text[] = {"_vals",  "_stale", "log_queue", "do_step", "_fast_refresh", "_fast_info", "created",
                              "status", "category", "msg", "Real", "Integer", "Boolean", "claims"};
        py_true = py.BoolFromLong(1); /* kept: compared by identity with the stale flags */
        ok = py_true != NULL;
        for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
            if (!(*names[i] = py.InternFromString(text[i])))
                ok = 0;
        if (!ok)
            py.ErrClear();
        load_lock();
        py_state = ok ? 1 : -1;
        load_unlock();
    }
    py.GILState_Release(g);
    return py_state_now() > 0;
#endif
}

static int fast_wanted(void)
{
    const char *env = getenv("AUVCOSIM_SHIM_FAST");
    return !(env && strcmp(env, "0") == 0);
}

static void py_clear(PyObj **p)
{
    if (*p) {
        py.DecRef(*p);
        *p = NULL;
    }
}

/* Drop the instance's Python references (the GIL is held). */
static void fast_drop_locked(shim_instance *inst)
{
    py_clear((PyObj **)&inst->fast_slave);
    py_clear((PyObj **)&inst->fast_log);
    py_clear((PyObj **)&inst->fast_do_step);
    py_clear((PyObj **)&inst->fast_refresh);
}

/* Drop the instance's Python references, when there are any and the interpreter still runs. */
void fast_drop(shim_instance *inst)
{
    if (!inst->fast_slave || py_state_now() <= 0 || !py.IsInitialized())
        return;
    int g = py.GILState_Ensure();
    fast_drop_locked(inst);
    py.GILState_Release(g);
}

/* The registry's dict of created instances (borrowed), or NULL; *module: the registry (borrowed). */
static PyObj *fast_registry(PyObj **module)
{
    PyObj *reg = py.DictGetItemString(py.ImportGetModuleDict(), "_auvcosim_fast_v1");
    if (module)
        *module = reg;
    if (!reg)
        return NULL;
    PyObj *created = py.GetAttr(reg, s_created);
    if (!created) {
        py.ErrClear();
        return NULL;
    }
    py.DecRef(created); /* the module keeps it */
    return created;
}

/* Before pythonfmu creates a Python instance in this thread: forget an older registration of
 * this thread, so that only the instance about to be created can be taken afterwards. */
void fast_before_create(void)
{
    if (!fast_wanted() || !py_api())
        return;
    int g = py.GILState_Ensure();
    PyObj *created = fast_registry(NULL);
    if (created) {
        PyObj *key = py.LongFromUnsignedLong(py.ThreadIdent());
        if (key && py.DictGetItem(created, key) && py.DictDelItem(created, key) != 0)
            py.ErrClear();
        if (key)
            py.DecRef(key);
    }
    py.GILState_Release(g);
}

/* With AUVCOSIM_SHIM_TRACE=1: one line on stderr per fmi2Instantiate and fmi2Reset saying which
 * path the instance takes (and why not the fast one). */
static void fast_trace(const shim_instance *inst, const char *why_not)
{
    const char *env = getenv("AUVCOSIM_SHIM_TRACE");
    if (env && strcmp(env, "1") == 0)
        fprintf(stderr, "%s: instance '%s': fast path %s%s\n", SHIM_MODEL_IDENTIFIER, inst->name,
                why_not ? "off: " : "on", why_not ? why_not : "");
}

/* After pythonfmu created the instance's Python object: take it for the fast path (or leave the
 * instance on the forwarded path). Each instance taken adds 1 to the registry's `claims`. */
void fast_claim(shim_instance *inst)
{
    fast_drop(inst);
    free(inst->fast_table);
    inst->fast_table = NULL;
    if (!fast_wanted()) {
        fast_trace(inst, "AUVCOSIM_SHIM_FAST=0");
        return;
    }
    if (!py_api()) {
        fast_trace(inst, py_state_now() < 0 ? "the CPython API is not in the process" : "no interpreter is running");
        return;
    }
    int g = py.GILState_Ensure();
    PyObj *module = NULL, *created = fast_registry(&module), *key = NULL, *ref = NULL, *slave = NULL, *info = NULL;
    PyObj *ident = NULL, *log = NULL, *step = NULL, *refresh = NULL;
    unsigned char *table = NULL;
    const char *why_not = "the Python instance is not an auvcosim ModelSlave of this FMU";
    if (!created || !(key = py.LongFromUnsignedLong(py.ThreadIdent())))
        goto done;
    ref = py.DictGetItem(created, key); /* borrowed */
    if (!ref)
        goto done;
    py.IncRef(ref);
    if (py.DictDelItem(created, key) != 0)
        goto done;
    if (!(slave = py.CallFunctionObjArgs(ref, NULL))) /* the weak reference's object (or None) */
        goto done;
    if (!(ident = py.InternFromString(SHIM_MODEL_IDENTIFIER)))
        goto done;
    PyObj *method = py.GetAttr(slave, s_fast_info); /* fails for None */
    if (!method)
        goto done;
    info = py.CallFunctionObjArgs(method, ident, NULL);
    py.DecRef(method);
    if (!info)
        goto done;
    py_ssize n = py.BytesSize(info); /* -1 (TypeError) for None */
    if (n != (py_ssize)(10 * (size_t)SHIM_NVR) || SHIM_NVR == 0)
        goto done;
    const unsigned char *b = (const unsigned char *)py.BytesAsString(info);
    if (!b || !(table = (unsigned char *)malloc((size_t)n)))
        goto done;
    memcpy(table, b, (size_t)n);
    if (!(log = py.GetAttr(slave, s_log_queue)) || py.ListSize(log) < 0)
        goto done;
    if (!(step = py.GetAttr(slave, s_do_step)) || !(refresh = py.GetAttr(slave, s_fast_refresh)))
        goto done;
    inst->fast_slave = slave;
    inst->fast_log = log;
    inst->fast_do_step = step;
    inst->fast_refresh = refresh;
    inst->fast_table = table;
    slave = log = step = refresh = NULL;
    table = NULL;
    why_not = NULL;
    PyObj *count = py.GetAttr(module, s_claims), *next = NULL;
    if (count && (next = py.LongFromLong(py.LongAsLong(count) + 1)) != NULL)
        py.SetAttr(module, s_claims, next);
    if (count)
        py.DecRef(count);
    if (next)
        py.DecRef(next);
done:
    if (py.ErrOccurred())
        py.ErrClear();
    fast_trace(inst, why_not);
    PyObj *drop[] = {key, ref, slave, info, ident, log, step, refresh};
    for (size_t i = 0; i < sizeof drop / sizeof drop[0]; i++)
        if (drop[i])
            py.DecRef(drop[i]);
    free(table);
    py.GILState_Release(g);
}

/* The table entry of value reference vr (checked: vr < SHIM_NVR). */
static int fast_group(const shim_instance *inst, fmi2ValueReference vr)
{
    return (int)inst->fast_table[10 * (size_t)vr] - 1;
}
static int fast_is_input(const shim_instance *inst, fmi2ValueReference vr)
{
    return inst->fast_table[10 * (size_t)vr + 1] != 0;
}
static uint64_t fast_mask(const shim_instance *inst, fmi2ValueReference vr)
{
    const unsigned char *p = inst->fast_table + 10 * (size_t)vr + 2;
    uint64_t m = 0;
    for (int i = 7; i >= 0; i--)
        m = m << 8 | p[i];
    return m;
}

/* UTF-8 text of a Python object's attribute (a new bytes object in *keep), or NULL. */
static const char *attr_text(PyObj *obj, PyObj *name, PyObj **keep)
{
    *keep = NULL;
    PyObj *v = py.GetAttr(obj, name);
    if (!v)
        return NULL;
    *keep = py.AsUTF8String(v); /* fails for None (a category of None: "") */
    py.DecRef(v);
    return *keep ? py.BytesAsString(*keep) : NULL;
}

/* Send the Python instance's queued log messages to the host as pythonfmu would (the GIL is held). */
static void fast_flush_log(shim_instance *inst)
{
    PyObj *queue = (PyObj *)inst->fast_log;
    py_ssize n = py.ListSize(queue);
    for (py_ssize i = 0; i < n; i++) {
        PyObj *m = py.ListGetItem(queue, i), *kc = NULL, *km = NULL;
        PyObj *st = py.GetAttr(m, s_status);
        long status = st ? py.LongAsLong(st) : (long)fmi2Error;
        if (st)
            py.DecRef(st);
        const char *cat = attr_text(m, s_category, &kc);
        const char *msg = attr_text(m, s_msg, &km);
        if (py.ErrOccurred())
            py.ErrClear();
        shim_logger(inst, inst->name, (fmi2Status)status, cat ? cat : "", msg ? msg : "");
        if (kc)
            py.DecRef(kc);
        if (km)
            py.DecRef(km);
    }
    if (n > 0)
        py.ListSetSlice(queue, 0, n, NULL);
    if (py.ErrOccurred())
        py.ErrClear();
}

/* A Python exception escaped into this layer (cannot happen with ModelSlave's error policy;
 * pythonfmu would answer fmi2Fatal): logged, the instance becomes unusable. */
static fmi2Status fast_escaped(shim_instance *inst, const char *fn)
{
    PyObj *type = NULL, *value = NULL, *tb = NULL, *text = NULL, *bytes = NULL;
    py.ErrFetch(&type, &value, &tb);
    if (value && (text = py.Str(value)) != NULL)
        bytes = py.AsUTF8String(text);
    if (py.ErrOccurred())
        py.ErrClear();
    REPORT(inst, fmi2Fatal, "%s: a Python exception escaped the FMU's code: %s; the instance is unusable", fn,
           bytes ? py.BytesAsString(bytes) : "(no message)");
    PyObj *drop[] = {type, value, tb, text, bytes};
    for (size_t i = 0; i < sizeof drop / sizeof drop[0]; i++)
        if (drop[i])
            py.DecRef(drop[i]);
    inst->phase = FATAL;
    return fmi2Fatal;
}

/* fmi2DoStep on the fast path (GIL taken here). */
fmi2Status fast_do_step(shim_instance *inst, double t, double h)
{
    int g = py.GILState_Ensure();
    fmi2Status s;
    PyObj *pt = py.FloatFromDouble(t), *ph = py.FloatFromDouble(h), *r = NULL;
    if (pt && ph)
        r = py.CallFunctionObjArgs((PyObj *)inst->fast_do_step, pt, ph, NULL);
    if (pt)
        py.DecRef(pt);
    if (ph)
        py.DecRef(ph);
    if (!r) {
        s = fast_escaped(inst, "fmi2DoStep");
    } else {
        int ok = py.IsTrue(r);
        py.DecRef(r);
        s = ok > 0 ? fmi2OK : ok == 0 ? fmi2Discard : fast_escaped(inst, "fmi2DoStep");
    }
    if (s != fmi2Fatal)
        fast_flush_log(inst);
    py.GILState_Release(g);
    return s;
}

/* fmi2Get<type> on the fast path (references checked; GIL taken here). out: double, int. */
fmi2Status fast_get(shim_instance *inst, int type, const fmi2ValueReference vr[], size_t nvr, void *out)
{
    int g = py.GILState_Ensure();
    fmi2Status s = fmi2OK;
    PyObj *slave = (PyObj *)inst->fast_slave, *stale = NULL, *vals = NULL;
    uint64_t needed = 0;
    for (size_t i = 0; i < nvr; i++) {
        int grp = fast_group(inst, vr[i]);
        if (grp >= 0)
            needed |= (uint64_t)1 << grp;
    }
    int failed = 0;
    if (needed) {
        if (!(stale = py.GetAttr(slave, s_stale)))
            goto escaped;
        for (int grp = 0; grp < 64 && !failed; grp++) {
            if (!((needed >> grp) & 1u))
                continue;
            PyObj *flag = py.ListGetItem(stale, grp);
            if (!flag)
                goto escaped;
            if (flag != py_true)
                continue;
            PyObj *pg = py.LongFromLong(grp);
            PyObj *r = pg ? py.CallFunctionObjArgs((PyObj *)inst->fast_refresh, pg, s_type_name[type], NULL) : NULL;
            if (pg)
                py.DecRef(pg);
            if (!r)
                goto escaped;
            failed = py.IsTrue(r) == 0; /* False: an internal error, logged; zeros are returned */
            py.DecRef(r);
        }
    }
    if (!failed) {
        if (!(vals = py.GetAttr(slave, s_vals)))
            goto escaped;
        for (size_t i = 0; i < nvr; i++) {
            PyObj *v = py.ListGetItem(vals, (py_ssize)vr[i]);
            if (!v)
                goto escaped;
            if (type == SHIM_REAL)
                ((fmi2Real *)out)[i] = py.FloatAsDouble(v);
            else if (type == SHIM_INTEGER)
                ((fmi2Integer *)out)[i] = (fmi2Integer)py.LongAsLong(v);
            else
                ((fmi2Boolean *)out)[i] = py.IsTrue(v);
        }
        if (py.ErrOccurred())
            goto escaped;
    } else {
        for (size_t i = 0; i < nvr; i++) {
            if (type == SHIM_REAL)
                ((fmi2Real *)out)[i] = 0.0;
            else
                ((int *)out)[i] = 0;
        }
    }
    goto finish;
escaped:
    s = fast_escaped(inst, type == SHIM_REAL ? "fmi2GetReal" : type == SHIM_INTEGER ? "fmi2GetInteger"
                                                                                        : "fmi2GetBoolean");
finish:
    if (stale)
        py.DecRef(stale);
    if (vals)
        py.DecRef(vals);
    if (s != fmi2Fatal)
        fast_flush_log(inst);
    py.GILState_Release(g);
    return s;
}

/* fmi2Set<type> of inputs on the fast path (references checked; GIL taken here); -1: not served
 * here (a reference is not an input: forward the call). */
int fast_set(shim_instance *inst, int type, const fmi2ValueReference vr[], size_t nvr, const void *in,
             fmi2Status *status)
{
    uint64_t dirty = 0;
    for (size_t i = 0; i < nvr; i++) {
        if (!fast_is_input(inst, vr[i]))
            return -1;
        dirty |= fast_mask(inst, vr[i]);
    }
    int g = py.GILState_Ensure();
    fmi2Status s = fmi2OK;
    PyObj *slave = (PyObj *)inst->fast_slave, *vals = NULL, *stale = NULL;
    if (!(vals = py.GetAttr(slave, s_vals)))
        goto escaped;
    for (size_t i = 0; i < nvr; i++) {
        PyObj *v;
        if (type == SHIM_REAL)
            v = py.FloatFromDouble(((const fmi2Real *)in)[i]);
        else if (type == SHIM_INTEGER)
            v = py.LongFromLong(((const fmi2Integer *)in)[i]);
        else
            v = py.BoolFromLong(((const fmi2Boolean *)in)[i]);
        if (!v || py.ListSetItem(vals, (py_ssize)vr[i], v) != 0) /* steals v */
            goto escaped;
    }
    if (dirty) {
        if (!(stale = py.GetAttr(slave, s_stale)))
            goto escaped;
        for (int grp = 0; grp < 64; grp++) {
            if (!((dirty >> grp) & 1u))
                continue;
            py.IncRef(py_true);
            if (py.ListSetItem(stale, grp, py_true) != 0)
                goto escaped;
        }
    }
    goto finish;
escaped:
    s = fast_escaped(inst, type == SHIM_REAL ? "fmi2SetReal" : type == SHIM_INTEGER ? "fmi2SetInteger"
                                                                                        : "fmi2SetBoolean");
finish:
    if (vals)
        py.DecRef(vals);
    if (stale)
        py.DecRef(stale);
    if (s != fmi2Fatal)
        fast_flush_log(inst);
    py.GILState_Release(g);
    *status = s;
    return 0;
}
