/*
 * auvcosim checking layer under a pythonfmu FMU (FMI 2.0 Co-Simulation).
 *
 * This library *is* binaries/<platform>/<modelIdentifier>.{so,dll} of the FMU. It exports the
 * complete FMI 2.0 Co-Simulation API, loads pythonfmu's library (shipped beside it as
 * <modelIdentifier>_pythonfmu.{so,dll}) privately (RTLD_LOCAL) by its own path and forwards every
 * call after checking in C what pythonfmu 0.7.0 does not check or cannot report:
 *
 *   - fmi2Instantiate: the GUID (compiled in, see SHIM_GUID), fmuType (Co-Simulation only), the
 *     callbacks and logger, the instance name, the resource location (a file URI or a path to a
 *     folder holding pythonfmu's slavemodule.txt);
 *   - every fmi2Get / fmi2Set of every type: each value reference against the model description's
 *     variables of that type (SHIM_VARS, generated at build time), NULL arrays, NULL strings, and
 *     for fmi2Set the FMI 2.0 rules on which variables may be set in which mode; a bad call
 *     fails with fmi2Error and a log message and nothing is forwarded (nothing changes);
 *   - fmi2DeSerializeFMUstate: the serialized-state format (magic, version, lengths, CRC-32,
 *     identity of the FMU build) before any byte reaches Python;
 *   - FMU states: only states this instance handed out are accepted;
 *   - lifecycle: NULL / freed components, calls out of order, and every call after pythonfmu
 *     returned fmi2Fatal (pythonfmu has then already released the instance's Python objects: a
 *     further call, even fmi2FreeInstance, would release them again and corrupt the interpreter),
 *     all answered here without calling into Python.
 *
 * pythonfmu can report only fmi2OK or (when a Python exception escapes) fmi2Fatal, so these
 * refusals could not come from the FMU's Python code. The layer also keeps freed pythonfmu
 * instances for reuse through pythonfmu's fmi2Reset (pythonfmu leaks memory and grows sys.path on
 * every fmi2Instantiate), keeps the logging switches and the status queries itself, and at exit
 * finalizes pythonfmu before pythonfmu's own static destructors run (pythonfmu 0.7.0's exit
 * handler otherwise reads its freed interpreter state). See docs/interop.md.
 *
 * On Linux, fmi2DoStep and the Real/Integer/Boolean gets and input sets of an instance whose
 * Python object is an auvcosim ModelSlave are served past pythonfmu's C++ wrapper through the
 * CPython stable ABI, found at run time (see "fast path" below; AUVCOSIM_SHIM_FAST=0 forwards
 * everything); every check above applies to them alike.
 *
 * Standard C plus dlfcn/pthreads (Linux) or the Win32 API; the library links no libpython. The
 * per-FMU data (GUID, identity, variable table) comes from a generated model.c linked with this file.
 */

#ifdef _WIN32
#define __USE_MINGW_ANSI_STDIO 1 /* C99 printf formats (%zu) */
#else
#define _GNU_SOURCE /* dladdr */
#endif
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
#define SHIM_EXPORT __declspec(dllexport)
#else
#include <dlfcn.h>
#include <pthread.h>
#define SHIM_EXPORT __attribute__((visibility("default")))
#if defined(__GLIBC__) && defined(__x86_64__)
/* glibc 2.34 moved dlopen & co. into libc under new symbol versions; binding the original ones
 * keeps the shim loadable wherever pythonfmu's own library loads (it needs glibc 2.32). */
__asm__(".symver dlopen,dlopen@GLIBC_2.2.5");
__asm__(".symver dlsym,dlsym@GLIBC_2.2.5");
__asm__(".symver dladdr,dladdr@GLIBC_2.2.5");
__asm__(".symver dlerror,dlerror@GLIBC_2.2.5");
__asm__(".symver dlclose,dlclose@GLIBC_2.2.5");
#endif
#endif

/* ---------------------------------------------------------------- FMI 2.0 types (ABI) */

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;

#define fmi2True 1
#define fmi2False 0

typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);

typedef struct {
    const fmi2CallbackLogger logger;
    const fmi2CallbackAllocateMemory allocateMemory;
    const fmi2CallbackFreeMemory freeMemory;
    const fmi2StepFinished stepFinished;
    const fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

/* the same layout with writable members, for the copies this layer owns */
typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} shim_callbacks;

/* ---------------------------------------------------------------- generated model data */

#include "shim.h"

/* ---------------------------------------------------------------- pythonfmu's library */

typedef fmi2Component (*f_instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions *,
                                       fmi2Boolean, fmi2Boolean);
typedef void (*f_free)(fmi2Component);
typedef fmi2Status (*f_debug)(fmi2Component, fmi2Boolean, size_t, const fmi2String[]);
typedef fmi2Status (*f_setup)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*f_c)(fmi2Component);
typedef fmi2Status (*f_get_r)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
typedef fmi2Status (*f_get_i)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Integer[]);
typedef fmi2Status (*f_get_s)(fmi2Component, const fmi2ValueReference[], size_t, fmi2String[]);
typedef fmi2Status (*f_set_r)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
typedef fmi2Status (*f_set_i)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Integer[]);
typedef fmi2Status (*f_set_s)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2String[]);
typedef fmi2Status (*f_state)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*f_set_state)(fmi2Component, fmi2FMUstate);
typedef fmi2Status (*f_state_size)(fmi2Component, fmi2FMUstate, size_t *);
typedef fmi2Status (*f_serialize)(fmi2Component, fmi2FMUstate, fmi2Byte[], size_t);
typedef fmi2Status (*f_deserialize)(fmi2Component, const fmi2Byte[], size_t, fmi2FMUstate *);
typedef fmi2Status (*f_step)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef void (*f_void)(void);

static struct {
    f_instantiate Instantiate;
    f_free FreeInstance;
    f_debug SetDebugLogging;
    f_setup SetupExperiment;
    f_c EnterInitializationMode, ExitInitializationMode, Terminate, Reset;
    f_get_r GetReal;
    f_get_i GetInteger, GetBoolean;
    f_get_s GetString;
    f_set_r SetReal;
    f_set_i SetInteger, SetBoolean;
    f_set_s SetString;
    f_state GetFMUstate, FreeFMUstate;
    f_set_state SetFMUstate;
    f_state_size SerializedFMUstateSize;
    f_serialize SerializeFMUstate;
    f_deserialize DeSerializeFMUstate;
    f_step DoStep;
    f_void finalize; /* pythonfmu's finalizePythonInterpreter (may be absent) */
} inner;

static void *inner_handle; /* pythonfmu's library */
static int inner_loaded;   /* 1 once every function above is resolved */
static int shim_exiting;   /* set by the teardown: nothing may call into pythonfmu any more */
static char inner_error[1024];

/* shim_mutex guards the layer's shared data and is held only briefly, never while calling the
 * dynamic loader (whose lock is held when this library's destructor takes shim_mutex) nor while
 * waiting for Python's GIL; load_mutex serializes the loading of pythonfmu's library. */
#ifdef _WIN32
static SRWLOCK shim_mutex = SRWLOCK_INIT, load_mutex = SRWLOCK_INIT;
static void lock(void) { AcquireSRWLockExclusive(&shim_mutex); }
static void unlock(void) { ReleaseSRWLockExclusive(&shim_mutex); }
static void load_lock(void) { AcquireSRWLockExclusive(&load_mutex); }
static void load_unlock(void) { ReleaseSRWLockExclusive(&load_mutex); }
#else
static pthread_mutex_t shim_mutex = PTHREAD_MUTEX_INITIALIZER, load_mutex = PTHREAD_MUTEX_INITIALIZER;
static void lock(void) { pthread_mutex_lock(&shim_mutex); }
static void unlock(void) { pthread_mutex_unlock(&shim_mutex); }
static void load_lock(void) { pthread_mutex_lock(&load_mutex); }
static void load_unlock(void) { pthread_mutex_unlock(&load_mutex); }
#endif

#ifndef _WIN32
static void shim_teardown(void); /* at exit and when this library is unloaded, see below */
#endif

static void *sym(void *lib, const char *name)
{
#ifdef _WIN32
    return (void *)GetProcAddress((HMODULE)lib, name);
#else
    return dlsym(lib, name);
#endif
}

/* Load pythonfmu's library from this library's folder; 0 on success, else inner_error says why. */
static int load_inner(void)
{
    int rc = 0;
    load_lock();
    if (inner_loaded) {
        load_unlock();
        return 0;
    }
    void *lib = NULL;
#ifdef _WIN32
    {
        HMODULE self = NULL;
        wchar_t path[32768];
        if (!GetModuleHandleExW(GET_MODULE_HANDLE_EX_FLAG_FROM_ADDRESS | GET_MODULE_HANDLE_EX_FLAG_UNCHANGED_REFCOUNT,
                                (LPCWSTR)(void *)&load_inner, &self)) {
            snprintf(inner_error, sizeof inner_error, "cannot find this library's own path (error %lu)",
                     (unsigned long)GetLastError());
            load_unlock();
            return -1;
        }
        DWORD n = GetModuleFileNameW(self, path, 32768);
        if (n == 0 || n >= 32768 - 200) {
            snprintf(inner_error, sizeof inner_error, "cannot read this library's own path");
            load_unlock();
            return -1;
        }
        while (n > 0 && path[n - 1] != L'\\' && path[n - 1] != L'/')
            n--;
        const char *tail = SHIM_INNER_LIBRARY;
        for (size_t i = 0; tail[i]; i++)
            path[n++] = (wchar_t)(unsigned char)tail[i];
        path[n] = 0;
        lib = (void *)LoadLibraryExW(path, NULL, LOAD_WITH_ALTERED_SEARCH_PATH);
        if (!lib) {
            snprintf(inner_error, sizeof inner_error, "cannot load pythonfmu's library %s beside this one (error %lu)",
                     tail, (unsigned long)GetLastError());
            load_unlock();
            return -1;
        }
    }
#else
    {
        Dl_info info;
        char path[4096];
        if (!dladdr((void *)&load_inner, &info) || !info.dli_fname) {
            snprintf(inner_error, sizeof inner_error, "dladdr cannot find this library's own path");
            load_unlock();
            return -1;
        }
        const char *slash = strrchr(info.dli_fname, '/');
        size_t dir = slash ? (size_t)(slash - info.dli_fname + 1) : 0;
        const char *tail = SHIM_INNER_LIBRARY;
        if (dir + strlen(tail) + 3 > sizeof path) {
            snprintf(inner_error, sizeof inner_error, "path of this library is too long");
            load_unlock();
            return -1;
        }
        memcpy(path, info.dli_fname, dir);
        strcpy(path + dir, tail);
        if (dir == 0) { /* loaded by a bare name: pythonfmu's library is beside it in the cwd */
            memmove(path + 2, path, strlen(path) + 1);
            memcpy(path, "./", 2);
        }
        lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
        if (!lib) {
            const char *err = dlerror();
            int no_python = err && strstr(err, "undefined symbol: Py") != NULL;
            no_python = no_python || (err && strstr(err, "undefined symbol: _Py") != NULL);
            snprintf(inner_error, sizeof inner_error, "cannot load pythonfmu's library: %s%s", err ? err : "?",
                     no_python ? " (the host process has no Python interpreter: run it with "
                                 "LD_PRELOAD=<path to libpython3.X.so>, see the FMU's documentation)"
                               : "");
            load_unlock();
            return -1;
        }
    }
#endif
#define RESOLVE(field, name)                                                                                        \
    do {                                                                                                            \
        *(void **)(&inner.field) = sym(lib, name);                                                                  \
        if (!inner.field) {                                                                                         \
            snprintf(inner_error, sizeof inner_error, "pythonfmu's library lacks %s", name);                        \
            rc = -1;                                                                                                \
        }                                                                                                           \
    } while (0)
    RESOLVE(Instantiate, "fmi2Instantiate");
    RESOLVE(FreeInstance, "fmi2FreeInstance");
    RESOLVE(SetDebugLogging, "fmi2SetDebugLogging");
    RESOLVE(SetupExperiment, "fmi2SetupExperiment");
    RESOLVE(EnterInitializationMode, "fmi2EnterInitializationMode");
    RESOLVE(ExitInitializationMode, "fmi2ExitInitializationMode");
    RESOLVE(Terminate, "fmi2Terminate");
    RESOLVE(Reset, "fmi2Reset");
    RESOLVE(GetReal, "fmi2GetReal");
    RESOLVE(GetInteger, "fmi2GetInteger");
    RESOLVE(GetBoolean, "fmi2GetBoolean");
    RESOLVE(GetString, "fmi2GetString");
    RESOLVE(SetReal, "fmi2SetReal");
    RESOLVE(SetInteger, "fmi2SetInteger");
    RESOLVE(SetBoolean, "fmi2SetBoolean");
    RESOLVE(SetString, "fmi2SetString");
    RESOLVE(GetFMUstate, "fmi2GetFMUstate");
    RESOLVE(SetFMUstate, "fmi2SetFMUstate");
    RESOLVE(FreeFMUstate, "fmi2FreeFMUstate");
    RESOLVE(SerializedFMUstateSize, "fmi2SerializedFMUstateSize");
    RESOLVE(SerializeFMUstate, "fmi2SerializeFMUstate");
    RESOLVE(DeSerializeFMUstate, "fmi2DeSerializeFMUstate");
    RESOLVE(DoStep, "fmi2DoStep");
#undef RESOLVE
    *(void **)(&inner.finalize) = sym(lib, "finalizePythonInterpreter");
    if (rc == 0) {
        inner_handle = lib;
        inner_loaded = 1;
#ifndef _WIN32
        /* pythonfmu's static constructors have run (dlopen returned): registered now, the
         * teardown runs before pythonfmu's static destructors at exit (atexit is LIFO) */
        atexit(shim_teardown);
#endif
    }
    load_unlock();
    return rc;
}

/* ---------------------------------------------------------------- instances */

enum phase { INSTANTIATED, INIT_MODE, STEP_MODE, TERMINATED, FATAL };
static const char *const phase_name[] = {"the instantiated state", "initialization mode", "step mode",
                                         "the terminated state", "the fatal state"};

typedef struct shim_instance {
    uintptr_t token;      /* the handle the host holds (see "instance registry"); 0: not registered */
    enum phase phase;
    fmi2Status worst;     /* the worst status the model logged during the current call */
    fmi2Component inner;  /* pythonfmu's component */
    shim_callbacks host;  /* copy of the host's callbacks */
    shim_callbacks own;   /* given to pythonfmu: logger -> shim_logger, environment -> this */
    char *name;           /* instance name */
    char *resources;      /* resource folder as a plain path */
    void *pin;            /* this instance's reference to this library (see "pinning") */
    int visible;
    int logging_on;
    char **categories;    /* NULL: every category (when logging is on) */
    size_t ncategories;
    double last_successful_time;
    int wants_to_terminate;
    fmi2FMUstate *states; /* FMU states handed out by this instance */
    size_t nstates, cap_states;
    struct shim_instance *next; /* pool link */
    /* fast path (see "fast path" below): strong references to the Python instance, its log queue
     * and two bound methods; NULL: every call is forwarded to pythonfmu */
    void *fast_slave, *fast_log, *fast_do_step, *fast_refresh;
    unsigned char *fast_table; /* 10 bytes per value reference (ModelSlave._fast_info) */
} shim_instance;

static shim_instance *pool;
static int pool_size;
static int pool_max = -1; /* from AUVCOSIM_SHIM_POOL, default 16; 0 disables reuse */

static char *dup_str(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = (char *)malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

/* FMI 2.0 logger messages are printf formats: a '%' from data must be doubled. */
static void escape_percent(char *out, size_t cap, const char *in)
{
    size_t j = 0;
    for (size_t i = 0; in[i] && j + 2 < cap; i++) {
        out[j++] = in[i];
        if (in[i] == '%')
            out[j++] = '%';
    }
    out[j] = 0;
}

/* A printable, bounded rendering of untrusted text (a GUID, a path, an identity) for messages:
 * non-printable bytes as \xNN, cut with "..." when longer than the buffer. */
static void quote(char *out, size_t cap, const char *in, size_t len)
{
    static const char hex[] = "0123456789abcdef";
    size_t j = 0;
    for (size_t i = 0; i < len; i++) {
        unsigned char ch = (unsigned char)in[i];
        if (j + 4 + 4 >= cap) { /* room for one escape, "..." and the terminator */
            memcpy(out + j, "...", 3);
            j += 3;
            break;
        }
        if (ch >= 0x20 && ch < 0x7f && ch != '\\') {
            out[j++] = (char)ch;
        } else {
            out[j++] = '\\';
            out[j++] = 'x';
            out[j++] = hex[ch >> 4];
            out[j++] = hex[ch & 15];
        }
    }
    out[j] = 0;
}

static const char *status_category(fmi2Status s)
{
    switch (s) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

/* Report a refusal of this layer; errors are logged whether or not debug logging is on. */
static void report(const shim_callbacks *cb, const char *instance, fmi2Status status, const char *fmt, ...)
{
    char raw[2048], msg[4096];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(raw, sizeof raw, fmt, ap);
    va_end(ap);
    if (cb && cb->logger) {
        escape_percent(msg, sizeof msg, raw);
        cb->logger(cb->componentEnvironment, instance ? instance : "", status, status_category(status), msg);
    } else {
        fprintf(stderr, "%s: %s\n", SHIM_MODEL_IDENTIFIER, raw);
    }
}

#define REPORT(inst, status, ...) report(&(inst)->host, (inst)->name, status, __VA_ARGS__)

static int category_enabled(const shim_instance *inst, fmi2String category)
{
    if (!inst->categories)
        return 1;
    for (size_t i = 0; i < inst->ncategories; i++)
        if (category && strcmp(inst->categories[i], category) == 0)
            return 1;
    return 0;
}

/* pythonfmu's messages arrive here (pythonfmu's own logging is always on); they go to the host's
 * logger with the host's environment, unchanged, when the host's logging switches allow it:
 * with logging on, the enabled categories; with logging off, errors and fatal errors only. */
static void shim_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                        fmi2String message, ...)
{
    shim_instance *inst = (shim_instance *)env;
    (void)name;
    if (!inst)
        return;
    if (status > inst->worst && status <= fmi2Fatal)
        inst->worst = status;
    if (!inst->host.logger || !message)
        return;
    if (inst->logging_on ? category_enabled(inst, category) : status >= fmi2Error)
        inst->host.logger(inst->host.componentEnvironment, inst->name, status, category, message);
}

static void clear_categories(shim_instance *inst)
{
    for (size_t i = 0; i < inst->ncategories; i++)
        free(inst->categories[i]);
    free(inst->categories);
    inst->categories = NULL;
    inst->ncategories = 0;
}

static void fast_drop(shim_instance *inst);

static void release_struct(shim_instance *inst)
{
    fast_drop(inst);
    free(inst->fast_table);
    inst->fast_table = NULL;
    clear_categories(inst);
    free(inst->states);
    free(inst->name);
    free(inst->resources);
    free(inst);
}

/* ---------------------------------------------------------------- instance registry
 *
 * The handle (fmi2Component) a host holds is not the instance's address but a token: a serial
 * number, never reused in the life of the process, times 2^16, plus the index of the instance's
 * slot in this table. Every entry point looks the handle up here, under the lock, before it
 * touches anything: a NULL, freed, foreign or made-up handle is not found and is answered without
 * reading any memory it points to, whatever the host's allocator does with freed blocks, and a
 * stale copy of a freed handle can never name a later instance (a reused slot, or an instance
 * taken back from the reuse pool, gets a new serial). At most 2^16 instances live at once. */

#define REG_SLOT_BITS 16u
#define REG_SLOT_MASK (((uintptr_t)1 << REG_SLOT_BITS) - 1u)

typedef struct {
    uintptr_t token;     /* 0: free slot */
    shim_instance *inst;
} reg_entry;

static reg_entry *reg_table;
static size_t reg_cap;
static uintptr_t reg_serial;

/* Register an instance: its new handle in inst->token, or 0 (out of slots or memory). */
static uintptr_t reg_add(shim_instance *inst)
{
    uintptr_t token = 0;
    lock();
    size_t slot = reg_cap;
    for (size_t i = 0; i < reg_cap; i++)
        if (!reg_table[i].token) {
            slot = i;
            break;
        }
    if (slot == reg_cap && reg_cap <= REG_SLOT_MASK) {
        size_t cap = reg_cap ? 2 * reg_cap : 16;
        if (cap > REG_SLOT_MASK + 1u)
            cap = REG_SLOT_MASK + 1u;
        reg_entry *t = (reg_entry *)realloc(reg_table, cap * sizeof *t);
        if (t) {
            memset(t + reg_cap, 0, (cap - reg_cap) * sizeof *t);
            reg_table = t;
            reg_cap = cap;
        }
    }
    if (slot < reg_cap && reg_serial < (UINTPTR_MAX >> REG_SLOT_BITS)) {
        token = (++reg_serial << REG_SLOT_BITS) | (uintptr_t)slot;
        reg_table[slot].token = token;
        reg_table[slot].inst = inst;
    }
    inst->token = token;
    unlock();
    return token;
}

/* The live instance of a handle (NULL if none); with remove, its entry is removed in the same
 * locked step, so two threads freeing one handle cannot both get it. */
static shim_instance *reg_find(fmi2Component c, int remove)
{
    uintptr_t token = (uintptr_t)c;
    size_t slot = (size_t)(token & REG_SLOT_MASK);
    shim_instance *inst = NULL;
    lock();
    if (token && slot < reg_cap && reg_table[slot].token == token) {
        inst = reg_table[slot].inst;
        if (remove) {
            reg_table[slot].token = 0;
            reg_table[slot].inst = NULL;
            inst->token = 0;
        }
    }
    unlock();
    return inst;
}

/* The instance behind a component handle, or NULL (reported) when the handle is not a live one. */
static shim_instance *live(fmi2Component c, const char *fn)
{
    shim_instance *inst = c ? reg_find(c, 0) : NULL;
    if (!c)
        fprintf(stderr, "%s: %s called with a NULL component\n", SHIM_MODEL_IDENTIFIER, fn);
    else if (!inst)
        fprintf(stderr, "%s: %s called with a component that is not a live instance of this FMU (freed, or never "
                "returned by this library's fmi2Instantiate)\n", SHIM_MODEL_IDENTIFIER, fn);
    return inst;
}

/* Common entry check: a live instance not after fmi2Fatal and not after the process began to exit. */
#define ENTER(fn)                                                                                                  \
    shim_instance *inst = live(c, fn);                                                                             \
    if (!inst)                                                                                                     \
        return fmi2Error;                                                                                          \
    inst->worst = fmi2OK;                                                                                          \
    if (inst->phase == FATAL) {                                                                                    \
        REPORT(inst, fmi2Fatal, "%s refused: this instance returned fmi2Fatal earlier; only fmi2FreeInstance is "  \
                                "allowed",                                                                         \
               fn);                                                                                                \
        return fmi2Fatal;                                                                                          \
    }                                                                                                              \
    if (shim_exiting) {                                                                                            \
        REPORT(inst, fmi2Error, "%s refused: the process is exiting", fn);                                         \
        return fmi2Error;                                                                                          \
    }

/* Every status pythonfmu returns passes here: fmi2Fatal makes the instance unusable. */
static fmi2Status track(shim_instance *inst, fmi2Status s)
{
    if (s == fmi2Fatal)
        inst->phase = FATAL;
    return s;
}

/* The status a forwarded call answers. pythonfmu can return only fmi2OK or fmi2Fatal, so the
 * model's refusals (a parameter out of range at the end of initialization, a state whose content
 * is not one of this model's, a set or get it rejects) reach the host as messages of status
 * fmi2Error or fmi2Fatal logged during the call, while pythonfmu says fmi2OK. Such a call answers
 * fmi2Error (the model's fatal messages too: it has handled the failure and keeps the instance
 * safe to call, with every fmi2DoStep then fmi2Discard). A status worse than fmi2Warning from
 * pythonfmu or the model (fmi2Discard of a refused step) is answered as it is. */
static fmi2Status decided(const shim_instance *inst, fmi2Status s)
{
    return (s <= fmi2Warning && inst->worst >= fmi2Error) ? fmi2Error : s;
}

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
 * The value references are checked above exactly as for the forwarded calls. Any thread may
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
static int py_syms;  /* 0: not looked up yet, 1: found, -1: missing (under load_mutex) */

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
static void fast_drop(shim_instance *inst)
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
static void fast_before_create(void)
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
static void fast_claim(shim_instance *inst)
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
static fmi2Status fast_do_step(shim_instance *inst, double t, double h)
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
static fmi2Status fast_get(shim_instance *inst, int type, const fmi2ValueReference vr[], size_t nvr, void *out)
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
static int fast_set(shim_instance *inst, int type, const fmi2ValueReference vr[], size_t nvr, const void *in,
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

/* ---------------------------------------------------------------- resource location */

static int hexval(char ch)
{
    if (ch >= '0' && ch <= '9')
        return ch - '0';
    if (ch >= 'a' && ch <= 'f')
        return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F')
        return ch - 'A' + 10;
    return -1;
}

/* The resource folder as a plain path (malloc'd), or NULL with *why set. Accepts file URIs
 * (file:///p, file://localhost/p, file:/p; percent-decoded) and plain paths. */
static char *resource_path(const char *loc, const char **why)
{
    size_t n = strlen(loc);
    char *out;
    if (n == 0) {
        *why = "it is empty";
        return NULL;
    }
    if (strncmp(loc, "file:", 5) == 0) {
        const char *p = loc + 5;
        if (strncmp(p, "//", 2) == 0) {
            p += 2;
            if (strncmp(p, "localhost/", 10) == 0)
                p += 9;
            else if (*p != '/') {
                *why = "a file URI with a host other than localhost is not a local folder";
                return NULL;
            }
        }
#ifdef _WIN32
        if (p[0] == '/' && p[1] && p[2] == ':') /* file:///C:/x -> C:/x */
            p++;
#endif
        out = (char *)malloc(strlen(p) + 1);
        if (!out) {
            *why = "out of memory";
            return NULL;
        }
        size_t j = 0;
        for (size_t i = 0; p[i]; i++) {
            if (p[i] == '%') {
                int hi = hexval(p[i + 1]), lo = hi < 0 ? -1 : hexval(p[i + 2]);
                if (hi < 0 || lo < 0 || (hi == 0 && lo == 0)) {
                    free(out);
                    *why = "it has a malformed percent escape";
                    return NULL;
                }
                out[j++] = (char)(hi * 16 + lo);
                i += 2;
            } else {
                out[j++] = p[i];
            }
        }
        out[j] = 0;
    } else {
        /* a scheme other than file: ("http://...", "ftp:...") is not a path */
        size_t k = 0;
        while (loc[k] && ((loc[k] >= 'a' && loc[k] <= 'z') || (loc[k] >= 'A' && loc[k] <= 'Z') ||
                          (k > 0 && ((loc[k] >= '0' && loc[k] <= '9') || loc[k] == '+' || loc[k] == '-' ||
                                     loc[k] == '.'))))
            k++;
#ifdef _WIN32
        int drive = (k == 1 && loc[1] == ':');
#else
        int drive = 0;
#endif
        if (k > 0 && loc[k] == ':' && !drive) {
            *why = "it is a URI of a scheme other than file";
            return NULL;
        }
        out = dup_str(loc);
        if (!out) {
            *why = "out of memory";
            return NULL;
        }
    }
    n = strlen(out);
    while (n > 1 && (out[n - 1] == '/' || out[n - 1] == '\\'))
        out[--n] = 0;
    if (n == 0) {
        free(out);
        *why = "it names no folder";
        return NULL;
    }
    if (strstr(out, "%20")) { /* pythonfmu turns every "%20" of the path into a space */
        free(out);
        *why = "the folder's path contains \"%20\", which pythonfmu would misread as a space";
        return NULL;
    }
    return out;
}

/* 0 when <folder>/slavemodule.txt names a module <folder>/<module>.py that exists, as pythonfmu
 * needs (it would crash on a folder without them), and the folder is this FMU's: the module is
 * this build's (SHIM_SLAVE_MODULE, "<modelidentifier>_<source hash>") and this build's script
 * (SHIM_BUNDLE_SCRIPT) is there. Another FMU's folder, or another build's of this FMU, would
 * otherwise have pythonfmu serve that other model under this FMU's GUID. */
static int check_resources(const char *folder, char *why, size_t cap)
{
    size_t n = strlen(folder);
    char *path = (char *)malloc(n + 300);
    char module[256];
    if (!path) {
        snprintf(why, cap, "out of memory");
        return -1;
    }
    snprintf(path, n + 300, "%s/slavemodule.txt", folder);
    FILE *f = fopen(path, "rb");
    if (!f) {
        snprintf(why, cap, "it has no readable slavemodule.txt (is it this FMU's resources folder?)");
        free(path);
        return -1;
    }
    size_t got = fread(module, 1, sizeof module - 1, f);
    fclose(f);
    module[got] = 0;
    module[strcspn(module, "\r\n")] = 0;
    if (module[0] == 0 || strlen(module) > 200 || strpbrk(module, "/\\")) {
        snprintf(why, cap, "its slavemodule.txt does not name a module");
        free(path);
        return -1;
    }
    if (SHIM_SLAVE_MODULE[0] && strcmp(module, SHIM_SLAVE_MODULE) != 0) {
        char q[220];
        quote(q, sizeof q, module, strlen(module));
        snprintf(why, cap, "it is the resources folder of another FMU or another build (its slavemodule.txt names "
                 "'%s', this binary of %s serves '%s')", q, SHIM_MODEL_IDENTIFIER, SHIM_SLAVE_MODULE);
        free(path);
        return -1;
    }
    if (SHIM_BUNDLE_SCRIPT[0]) {
        snprintf(path, n + 300, "%s/%s", folder, SHIM_BUNDLE_SCRIPT);
        f = fopen(path, "rb");
        if (!f) {
            snprintf(why, cap, "this FMU's script %s is missing from it", SHIM_BUNDLE_SCRIPT);
            free(path);
            return -1;
        }
        fclose(f);
    }
    snprintf(path, n + 300, "%s/%s.py", folder, module);
    f = fopen(path, "rb");
    if (!f) {
        snprintf(why, cap, "the module %s.py named by its slavemodule.txt is missing", module);
        free(path);
        return -1;
    }
    fclose(f);
    free(path);
    return 0;
}

/* ---------------------------------------------------------------- pinning
 *
 * While an instance exists, this library stays loaded whatever the host unloads: a host may
 * close the FMU's library while instances made through it live (the Ecos engine closes and
 * reopens it between two instantiations of one FMU) and then call them through the reopened
 * library. Unloading would run the teardown below, which finalizes pythonfmu's interpreter and
 * closes pythonfmu's library under the live instances, and the reopened library would be another
 * copy that knows none of them. So each instance holds a reference to this library (Linux: dlopen
 * of the name it was loaded under with RTLD_NOLOAD; Windows: GetModuleHandleEx, which counts one
 * more reference), released by fmi2FreeInstance; this library holds pythonfmu's. A reopened
 * library is then the same copy, with the same instances, registry and interpreter, and once the
 * last instance is freed the host's dlclose / FreeLibrary unloads both as before (a host that
 * extracts the FMU anew for each run does not accumulate copies). */

/* A new reference to this library, or NULL (reported: the host must then keep it loaded). */
static void *pin_self(void)
{
#ifdef _WIN32
    HMODULE h = NULL;
    if (!GetModuleHandleExW(GET_MODULE_HANDLE_EX_FLAG_FROM_ADDRESS, (LPCWSTR)(void *)&pin_self, &h))
        h = NULL;
    void *pin = (void *)h;
#else
    Dl_info info;
    void *pin = NULL;
    if (dladdr((void *)&pin_self, &info) && info.dli_fname)
        pin = dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD);
#endif
    if (!pin)
        fprintf(stderr, "%s: cannot hold a reference to this library; the host must not unload it while instances "
                "live\n", SHIM_MODEL_IDENTIFIER);
    return pin;
}

/* ---------------------------------------------------------------- instantiate / free */

static int pool_limit(void)
{
#ifdef _WIN32
    /* no reuse on Windows: freeing kept instances would need Python and FreeLibrary inside
     * DllMain (under the loader lock) when the host unloads this library */
    pool_max = 0;
#endif
    if (pool_max < 0) {
        const char *env = getenv("AUVCOSIM_SHIM_POOL");
        long v = 16;
        if (env && *env) {
            char *end;
            v = strtol(env, &end, 10);
            if (*end || v < 0)
                v = 16;
        }
        pool_max = v > 1024 ? 1024 : (int)v;
    }
    return pool_max;
}

static shim_instance *pool_take(const char *name, const char *resources, int visible)
{
    shim_instance **p = &pool, *found = NULL;
    for (; *p; p = &(*p)->next) {
        if ((*p)->visible == visible && strcmp((*p)->name, name) == 0 && strcmp((*p)->resources, resources) == 0) {
            found = *p;
            *p = found->next;
            found->next = NULL;
            pool_size--;
            break;
        }
    }
    return found;
}

SHIM_EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }

SHIM_EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

SHIM_EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                          fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn)
{
    shim_callbacks host;
    char q1[600], q2[600];
    const char *why = NULL;
    if (!functions || !functions->logger) {
        fprintf(stderr, "%s: fmi2Instantiate refused: %s\n", SHIM_MODEL_IDENTIFIER,
                functions ? "the callback functions have no logger (NULL)" : "the callback functions are NULL");
        return NULL;
    }
    memcpy(&host, functions, sizeof host);
    if (!instanceName || !*instanceName || strspn(instanceName, " \t\r\n") == strlen(instanceName)) {
        report(&host, "", fmi2Error, "fmi2Instantiate refused: the instance name is %s (FMI 2.0 requires a "
               "non-empty name)", instanceName ? "blank" : "NULL");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        report(&host, instanceName, fmi2Error, "fmi2Instantiate refused: fmuType %d (%s) is not supported; %s "
               "implements FMI 2.0 Co-Simulation only (fmi2CoSimulation = 1)", (int)fmuType,
               fmuType == fmi2ModelExchange ? "fmi2ModelExchange" : "unknown", SHIM_MODEL_IDENTIFIER);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, SHIM_GUID) != 0) {
        if (fmuGUID)
            quote(q1, sizeof q1, fmuGUID, strlen(fmuGUID));
        report(&host, instanceName, fmi2Error, "fmi2Instantiate refused: GUID %s%s%s given, this binary of %s has "
               "GUID %s (the modelDescription.xml the importer read does not belong to this binary)",
               fmuGUID ? "'" : "", fmuGUID ? q1 : "NULL", fmuGUID ? "'" : "", SHIM_MODEL_IDENTIFIER, SHIM_GUID);
        return NULL;
    }
    if (!fmuResourceLocation) {
        report(&host, instanceName, fmi2Error, "fmi2Instantiate refused: the resource location is NULL; %s needs "
               "its resources folder (a file URI or a path)", SHIM_MODEL_IDENTIFIER);
        return NULL;
    }
    char *resources = resource_path(fmuResourceLocation, &why);
    quote(q2, sizeof q2, fmuResourceLocation, strlen(fmuResourceLocation));
    if (!resources) {
        report(&host, instanceName, fmi2Error, "fmi2Instantiate refused: resource location '%s' is not usable: %s "
               "(expected a file URI such as file:///path/to/resources, or a path)", q2, why);
        return NULL;
    }
    {
        char reason[1024];
        if (check_resources(resources, reason, sizeof reason) != 0) {
            report(&host, instanceName, fmi2Error, "fmi2Instantiate refused: resource location '%s': %s", q2, reason);
            free(resources);
            return NULL;
        }
    }
    if (load_inner() != 0) {
        report(&host, instanceName, fmi2Fatal, "fmi2Instantiate failed: %s", inner_error);
        free(resources);
        return NULL;
    }
    if (shim_exiting) {
        report(&host, instanceName, fmi2Error, "fmi2Instantiate refused: the process is exiting");
        free(resources);
        return NULL;
    }

    lock();
    shim_instance *inst = pool_take(instanceName, resources, visible ? 1 : 0);
    unlock();
    if (inst) {
        /* a kept pythonfmu instance: fmi2Reset gives it a fresh Python instance of the same
         * class, exactly what pythonfmu's fmi2Instantiate would create */
        memcpy(&inst->host, &host, sizeof host);
        inst->logging_on = loggingOn ? 1 : 0;
        clear_categories(inst);
        fast_before_create();
        if (inner.Reset(inst->inner) != fmi2OK) {
            /* fmi2Fatal: pythonfmu released its objects already, do not free it; start afresh */
            fast_drop(inst);
            free(inst->fast_table);
            free(inst->name);
            free(inst->resources);
            free(inst->states);
            free(inst);
            inst = NULL;
        } else {
            fast_claim(inst);
        }
    }
    if (inst) {
        free(resources);
    } else {
        inst = (shim_instance *)calloc(1, sizeof *inst);
        if (!inst || !(inst->name = dup_str(instanceName))) {
            report(&host, instanceName, fmi2Fatal, "fmi2Instantiate failed: out of memory");
            if (inst)
                free(inst);
            free(resources);
            return NULL;
        }
        inst->resources = resources;
        inst->visible = visible ? 1 : 0;
        memcpy(&inst->host, &host, sizeof host);
        inst->own.logger = shim_logger;
        inst->own.allocateMemory = host.allocateMemory;
        inst->own.freeMemory = host.freeMemory;
        inst->own.stepFinished = NULL;
        inst->own.componentEnvironment = inst; /* messages during pythonfmu's instantiation pass shim_logger */
        inst->logging_on = loggingOn ? 1 : 0;
        fast_before_create();
        inst->inner = inner.Instantiate(instanceName, fmi2CoSimulation, SHIM_GUID, inst->resources,
                                        (const fmi2CallbackFunctions *)&inst->own, inst->visible, fmi2True);
        if (!inst->inner) {
            report(&host, instanceName, fmi2Fatal, "fmi2Instantiate failed: pythonfmu could not create the "
                   "instance from %s (see its message above)", inst->resources);
            release_struct(inst);
            return NULL;
        }
        fast_claim(inst);
    }
    inst->phase = INSTANTIATED;
    inst->logging_on = loggingOn ? 1 : 0;
    clear_categories(inst);
    inst->last_successful_time = 0.0;
    inst->wants_to_terminate = 0;
    inst->nstates = 0;
    if (!reg_add(inst)) {
        report(&host, instanceName, fmi2Error, "fmi2Instantiate refused: %u instances of %s are alive, no more can "
               "be registered", (unsigned)(REG_SLOT_MASK + 1u), SHIM_MODEL_IDENTIFIER);
        inner.FreeInstance(inst->inner);
        release_struct(inst);
        return NULL;
    }
    inst->pin = pin_self();
    return (fmi2Component)inst->token;
}

static void free_states(shim_instance *inst)
{
    for (size_t i = 0; i < inst->nstates; i++) {
        fmi2FMUstate s = inst->states[i];
        if (track(inst, inner.FreeFMUstate(inst->inner, &s)) == fmi2Fatal)
            break;
    }
    inst->nstates = 0;
}

/* fmi2FreeInstance but for the reference to this library: returned, to be released last. */
static void *free_instance(fmi2Component c)
{
    if (!c)
        return NULL;
    shim_instance *inst = reg_find(c, 1); /* unregistered here: no other call can find it any more */
    if (!inst) {
        fprintf(stderr, "%s: fmi2FreeInstance called with a component that is not a live instance (freed twice?); "
                "nothing done\n", SHIM_MODEL_IDENTIFIER);
        return NULL;
    }
    void *pin = inst->pin;
    inst->pin = NULL;
    if (shim_exiting) { /* the interpreter is gone: nothing may call into pythonfmu now */
        release_struct(inst);
        return NULL; /* and nothing is unloaded while the process exits */
    }
    if (inst->phase != FATAL)
        free_states(inst);
    if (inst->phase == FATAL) {
        /* pythonfmu released this instance's Python objects when it returned fmi2Fatal; its
         * fmi2FreeInstance would release them a second time. Its C++ object is left allocated. */
        release_struct(inst);
        return pin;
    }
    lock();
    if (pool_size < pool_limit() && !shim_exiting) {
        /* kept for reuse by the next fmi2Instantiate of the same name and folder (reset then):
         * pythonfmu's own fmi2Instantiate leaks and recompiles at every call */
        inst->logging_on = 0;
        clear_categories(inst);
        memset(&inst->host, 0, sizeof inst->host); /* messages of a kept instance go nowhere */
        inst->next = pool;
        pool = inst;
        pool_size++;
        unlock();
        return pin;
    }
    unlock();
    inner.FreeInstance(inst->inner);
    release_struct(inst);
    return pin;
}

SHIM_EXPORT void fmi2FreeInstance(fmi2Component c)
{
    void *pin = free_instance(c);
    /* The last statement, a tail call: when the host closed its own reference already, this may
     * unload the library, and nothing of it runs after the call. */
    if (pin)
#ifdef _WIN32
        FreeLibrary((HMODULE)pin);
#else
        dlclose(pin);
#endif
}

#ifndef _WIN32
/* At process exit and when the host unloads this library (once, whichever comes first).
 *
 * Registered with atexit right after pythonfmu's library was loaded, so at exit it runs before
 * pythonfmu's static destructors: pythonfmu 0.7.0 destroys its interpreter holder in a static
 * destructor and then, from an ELF destructor, assigns to the destroyed holder (reads freed
 * memory; now and then the process aborts with "corrupted double-linked list"). Releasing the
 * holder first with pythonfmu's own finalizePythonInterpreter leaves both later steps an empty
 * holder. Kept instances are freed while the interpreter still runs (Py_IsInitialized; at exit
 * of a Python host it is already finalized and they are left to the process's end), then
 * pythonfmu's library is closed. */
static void shim_teardown(void)
{
    lock();
    if (shim_exiting || !inner_loaded) {
        shim_exiting = 1;
        unlock();
        return;
    }
    shim_exiting = 1;
    shim_instance *kept = pool;
    pool = NULL;
    pool_size = 0;
    unlock();
    int (*py_is_initialized)(void) = NULL;
    *(void **)(&py_is_initialized) = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    int python_alive = py_is_initialized && py_is_initialized();
    while (kept) {
        shim_instance *next = kept->next;
        if (python_alive)
            inner.FreeInstance(kept->inner);
        release_struct(kept);
        kept = next;
    }
    if (inner.finalize)
        inner.finalize();
    dlclose(inner_handle);
}

__attribute__((destructor)) static void shim_unload(void) { shim_teardown(); }
#endif

/* ---------------------------------------------------------------- logging, setup, modes */

static int known_category(const char *cat)
{
    for (size_t i = 0; SHIM_LOG_CATEGORIES[i]; i++)
        if (strcmp(SHIM_LOG_CATEGORIES[i], cat) == 0)
            return 1;
    return 0;
}

SHIM_EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                           const fmi2String categories[])
{
    ENTER("fmi2SetDebugLogging");
    if (nCategories > 0 && !categories) {
        REPORT(inst, fmi2Error, "fmi2SetDebugLogging refused: nCategories = %zu with a NULL categories array",
               nCategories);
        return fmi2Error;
    }
    for (size_t i = 0; i < nCategories; i++) {
        if (!categories[i] || !known_category(categories[i])) {
            char q[300];
            if (categories[i])
                quote(q, sizeof q, categories[i], strlen(categories[i]));
            REPORT(inst, fmi2Error, "fmi2SetDebugLogging refused: category %s%s%s is not one of this FMU's log "
                   "categories (modelDescription.xml LogCategories)", categories[i] ? "'" : "",
                   categories[i] ? q : "NULL", categories[i] ? "'" : "");
            return fmi2Error;
        }
    }
    char **copy = NULL;
    if (nCategories > 0) {
        copy = (char **)calloc(nCategories, sizeof *copy);
        for (size_t i = 0; copy && i < nCategories; i++)
            if (!(copy[i] = dup_str(categories[i]))) {
                for (size_t k = 0; k < i; k++)
                    free(copy[k]);
                free(copy);
                copy = NULL;
            }
        if (!copy) {
            REPORT(inst, fmi2Error, "fmi2SetDebugLogging failed: out of memory");
            return fmi2Error;
        }
    }
    clear_categories(inst);
    inst->categories = copy;
    inst->ncategories = nCategories;
    inst->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

static int require_phase(shim_instance *inst, const char *fn, unsigned allowed, const char *need)
{
    if (allowed & (1u << inst->phase))
        return 1;
    REPORT(inst, fmi2Error, "%s refused: the instance is in %s; it must be %s", fn, phase_name[inst->phase], need);
    return 0;
}
#define P(x) (1u << (x))

SHIM_EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                           fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    ENTER("fmi2SetupExperiment");
    if (!require_phase(inst, "fmi2SetupExperiment", P(INSTANTIATED), "instantiated (before initialization)"))
        return fmi2Error;
    fmi2Status s = track(inst, inner.SetupExperiment(inst->inner, toleranceDefined, tolerance, startTime,
                                                     stopTimeDefined, stopTime));
    if (s <= fmi2Warning)
        inst->last_successful_time = startTime;
    return decided(inst, s);
}

SHIM_EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    ENTER("fmi2EnterInitializationMode");
    if (!require_phase(inst, "fmi2EnterInitializationMode", P(INSTANTIATED), "instantiated"))
        return fmi2Error;
    fmi2Status s = track(inst, inner.EnterInitializationMode(inst->inner));
    if (s <= fmi2Warning)
        inst->phase = INIT_MODE;
    return decided(inst, s);
}

SHIM_EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    ENTER("fmi2ExitInitializationMode");
    if (!require_phase(inst, "fmi2ExitInitializationMode", P(INIT_MODE),
                       "in initialization mode (after fmi2EnterInitializationMode)"))
        return fmi2Error;
    fmi2Status s = track(inst, inner.ExitInitializationMode(inst->inner));
    if (s <= fmi2Warning)
        inst->phase = STEP_MODE;
    return decided(inst, s);
}

SHIM_EXPORT fmi2Status fmi2Terminate(fmi2Component c)
{
    ENTER("fmi2Terminate");
    if (!require_phase(inst, "fmi2Terminate", P(INIT_MODE) | P(STEP_MODE), "in initialization or step mode"))
        return fmi2Error;
    fmi2Status s = track(inst, inner.Terminate(inst->inner));
    if (s <= fmi2Warning)
        inst->phase = TERMINATED;
    return decided(inst, s);
}

SHIM_EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    ENTER("fmi2Reset");
    fast_before_create();
    fmi2Status s = track(inst, inner.Reset(inst->inner));
    if (s <= fmi2Warning) {
        fast_claim(inst); /* pythonfmu created a new Python instance */
        inst->phase = INSTANTIATED;
        inst->last_successful_time = 0.0;
        inst->wants_to_terminate = 0;
    }
    return decided(inst, s);
}

/* ---------------------------------------------------------------- get / set */

static const char *const type_name[] = {"?", "Real", "Integer", "Boolean", "String"};
static const char *const a_type[] = {"?", "a Real", "an Integer", "a Boolean", "a String"};

/* 1 when every reference is a variable of `type` (and, for set, settable in the current phase);
 * else 0 with a message naming the first bad reference. */
static int check_refs(shim_instance *inst, const char *fn, const fmi2ValueReference vr[], size_t nvr,
                      const void *values, int type, int set)
{
    if (!vr || !values) {
        REPORT(inst, fmi2Error, "%s refused: nvr = %zu with a NULL %s array", fn, nvr,
               !vr ? "value reference" : "value");
        return 0;
    }
    unsigned need = 0;
    if (set && inst->phase == TERMINATED) {
        REPORT(inst, fmi2Error, "%s refused: the instance is terminated; nothing may be set (fmi2Reset first)", fn);
        return 0;
    }
    if (set)
        need = (inst->phase == STEP_MODE) ? SHIM_SET_IN_STEP : SHIM_SET_BEFORE_STEP;
    for (size_t i = 0; i < nvr; i++) {
        fmi2ValueReference r = vr[i];
        if (r < SHIM_NVR && SHIM_VARS[r].type == type) {
            if (!set || (SHIM_VARS[r].set & need))
                continue;
            REPORT(inst, fmi2Error, "%s refused: value reference %u (%s variable '%s') may not be set in %s (FMI 2.0: "
                   "%s); nothing was set", fn, r, type_name[type], SHIM_VARS[r].name, phase_name[inst->phase],
                   inst->phase == STEP_MODE ? "after initialization only inputs and tunable parameters"
                                            : "before and during initialization only inputs and variables with a "
                                              "start value (initial exact or approx)");
            return 0;
        }
        if (r < SHIM_NVR && SHIM_VARS[r].name) {
            REPORT(inst, fmi2Error, "%s refused: value reference %u is the %s variable '%s', not %s variable of %s; "
                   "nothing was %s", fn, r, type_name[SHIM_VARS[r].type], SHIM_VARS[r].name, a_type[type],
                   SHIM_MODEL_IDENTIFIER, set ? "set" : "read");
        } else {
            REPORT(inst, fmi2Error, "%s refused: value reference %u is not %s variable of %s (no variable has this "
                   "value reference); nothing was %s", fn, r, a_type[type], SHIM_MODEL_IDENTIFIER,
                   set ? "set" : "read");
        }
        return 0;
    }
    return 1;
}

#define GETTER(FN, CTYPE, TYPE, CALL)                                                                              \
    SHIM_EXPORT fmi2Status FN(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, CTYPE value[])           \
    {                                                                                                              \
        ENTER(#FN);                                                                                                \
        if (nvr == 0)                                                                                              \
            return fmi2OK;                                                                                         \
        if (!check_refs(inst, #FN, vr, nvr, value, TYPE, 0))                                                       \
            return fmi2Error;                                                                                      \
        return decided(inst, track(inst, inner.CALL(inst->inner, vr, nvr, value)));                               \
    }

/* the same, served by the fast path when the instance has one */
#define FAST_GETTER(FN, CTYPE, TYPE, CALL)                                                                         \
    SHIM_EXPORT fmi2Status FN(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, CTYPE value[])           \
    {                                                                                                              \
        ENTER(#FN);                                                                                                \
        if (nvr == 0)                                                                                              \
            return fmi2OK;                                                                                         \
        if (!check_refs(inst, #FN, vr, nvr, value, TYPE, 0))                                                       \
            return fmi2Error;                                                                                      \
        if (inst->fast_slave)                                                                                      \
            return decided(inst, track(inst, fast_get(inst, TYPE, vr, nvr, value)));                               \
        return decided(inst, track(inst, inner.CALL(inst->inner, vr, nvr, value)));                               \
    }

#define FAST_SETTER(FN, CTYPE, TYPE, CALL)                                                                         \
    SHIM_EXPORT fmi2Status FN(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const CTYPE value[])     \
    {                                                                                                              \
        ENTER(#FN);                                                                                                \
        if (nvr == 0)                                                                                              \
            return fmi2OK;                                                                                         \
        if (!check_refs(inst, #FN, vr, nvr, value, TYPE, 1))                                                       \
            return fmi2Error;                                                                                      \
        fmi2Status fs;                                                                                             \
        if (inst->fast_slave && fast_set(inst, TYPE, vr, nvr, value, &fs) == 0)                                   \
            return decided(inst, track(inst, fs));                                                                 \
        return decided(inst, track(inst, inner.CALL(inst->inner, vr, nvr, value)));                               \
    }

FAST_GETTER(fmi2GetReal, fmi2Real, SHIM_REAL, GetReal)
FAST_GETTER(fmi2GetInteger, fmi2Integer, SHIM_INTEGER, GetInteger)
FAST_GETTER(fmi2GetBoolean, fmi2Boolean, SHIM_BOOLEAN, GetBoolean)
GETTER(fmi2GetString, fmi2String, SHIM_STRING, GetString)
FAST_SETTER(fmi2SetReal, fmi2Real, SHIM_REAL, SetReal)
FAST_SETTER(fmi2SetInteger, fmi2Integer, SHIM_INTEGER, SetInteger)
FAST_SETTER(fmi2SetBoolean, fmi2Boolean, SHIM_BOOLEAN, SetBoolean)

SHIM_EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                     const fmi2String value[])
{
    ENTER("fmi2SetString");
    if (nvr == 0)
        return fmi2OK;
    for (size_t i = 0; value && vr && i < nvr; i++)
        if (!value[i]) {
            REPORT(inst, fmi2Error, "fmi2SetString refused: value %zu (value reference %u) is a NULL string; nothing "
                   "was set", i, vr[i]);
            return fmi2Error;
        }
    if (!check_refs(inst, "fmi2SetString", vr, nvr, value, SHIM_STRING, 1))
        return fmi2Error;
    return decided(inst, track(inst, inner.SetString(inst->inner, vr, nvr, value)));
}

/* ---------------------------------------------------------------- stepping and status */

SHIM_EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                                  fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    ENTER("fmi2DoStep");
    if (inst->phase != STEP_MODE) {
        REPORT(inst, fmi2Error, "fmi2DoStep refused: the instance is in %s; it must be initialized "
               "(fmi2ExitInitializationMode) and not terminated", phase_name[inst->phase]);
        return fmi2Error;
    }
    fmi2Status s = track(inst, inst->fast_slave ? fast_do_step(inst, currentCommunicationPoint, communicationStepSize)
                                                : inner.DoStep(inst->inner, currentCommunicationPoint,
                                                               communicationStepSize, noSetFMUStatePriorToCurrentPoint));
    if (s <= fmi2Warning) {
        inst->last_successful_time = currentCommunicationPoint + communicationStepSize;
    } else if (s == fmi2Discard) { /* pythonfmu's meaning of a refused step */
        inst->last_successful_time = currentCommunicationPoint;
        inst->wants_to_terminate = 1;
    }
    return decided(inst, s);
}

SHIM_EXPORT fmi2Status fmi2CancelStep(fmi2Component c)
{
    ENTER("fmi2CancelStep");
    REPORT(inst, fmi2Error, "fmi2CancelStep refused: %s never returns fmi2Pending (no asynchronous steps)",
           SHIM_MODEL_IDENTIFIER);
    return fmi2Error;
}

SHIM_EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    ENTER("fmi2GetStatus");
    (void)s;
    (void)value;
    REPORT(inst, fmi2Discard, "fmi2GetStatus: %s never returns fmi2Pending, so no step status is available",
           SHIM_MODEL_IDENTIFIER);
    return fmi2Discard;
}

SHIM_EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    ENTER("fmi2GetRealStatus");
    if (s != fmi2LastSuccessfulTime || !value) {
        REPORT(inst, fmi2Discard, "fmi2GetRealStatus: only fmi2LastSuccessfulTime (2) with a non-NULL value "
               "pointer is available (kind %d given)", (int)s);
        return fmi2Discard;
    }
    *value = inst->last_successful_time;
    return fmi2OK;
}

SHIM_EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    ENTER("fmi2GetIntegerStatus");
    (void)value;
    REPORT(inst, fmi2Discard, "fmi2GetIntegerStatus: no integer status (kind %d) is available", (int)s);
    return fmi2Discard;
}

SHIM_EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    ENTER("fmi2GetBooleanStatus");
    if (s != fmi2Terminated || !value) {
        REPORT(inst, fmi2Discard, "fmi2GetBooleanStatus: only fmi2Terminated (3) with a non-NULL value pointer is "
               "available (kind %d given)", (int)s);
        return fmi2Discard;
    }
    *value = inst->wants_to_terminate ? fmi2True : fmi2False;
    return fmi2OK;
}

SHIM_EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    ENTER("fmi2GetStringStatus");
    (void)value;
    REPORT(inst, fmi2Discard, "fmi2GetStringStatus: no string status (kind %d) is available", (int)s);
    return fmi2Discard;
}

SHIM_EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    ENTER("fmi2GetDirectionalDerivative");
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    REPORT(inst, fmi2Error, "fmi2GetDirectionalDerivative refused: %s does not provide directional derivatives "
           "(providesDirectionalDerivative=\"false\")", SHIM_MODEL_IDENTIFIER);
    return fmi2Error;
}

SHIM_EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[], const fmi2Real value[])
{
    ENTER("fmi2SetRealInputDerivatives");
    (void)vr, (void)nvr, (void)order, (void)value;
    REPORT(inst, fmi2Error, "fmi2SetRealInputDerivatives refused: %s cannot interpolate inputs "
           "(canInterpolateInputs=\"false\")", SHIM_MODEL_IDENTIFIER);
    return fmi2Error;
}

SHIM_EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[])
{
    ENTER("fmi2GetRealOutputDerivatives");
    (void)vr, (void)nvr, (void)order, (void)value;
    REPORT(inst, fmi2Error, "fmi2GetRealOutputDerivatives refused: %s provides no output derivatives "
           "(maxOutputDerivativeOrder=\"0\")", SHIM_MODEL_IDENTIFIER);
    return fmi2Error;
}

/* ---------------------------------------------------------------- FMU states */

static long find_state(const shim_instance *inst, fmi2FMUstate s)
{
    for (size_t i = 0; i < inst->nstates; i++)
        if (inst->states[i] == s)
            return (long)i;
    return -1;
}

static int add_state(shim_instance *inst, fmi2FMUstate s)
{
    if (inst->nstates == inst->cap_states) {
        size_t cap = inst->cap_states ? 2 * inst->cap_states : 8;
        fmi2FMUstate *n = (fmi2FMUstate *)realloc(inst->states, cap * sizeof *n);
        if (!n)
            return -1;
        inst->states = n;
        inst->cap_states = cap;
    }
    inst->states[inst->nstates++] = s;
    return 0;
}

static void drop_state(shim_instance *inst, long i)
{
    inst->states[i] = inst->states[--inst->nstates];
}

/* A state argument must be one this instance handed out and did not free. */
static int known_state(shim_instance *inst, const char *fn, fmi2FMUstate s)
{
    if (s && find_state(inst, s) >= 0)
        return 1;
    if (!s)
        REPORT(inst, fmi2Error, "%s refused: the FMU state is NULL", fn);
    else
        REPORT(inst, fmi2Error, "%s refused: the FMU state given is not one this instance created (or it was freed)",
               fn);
    return 0;
}

/* Store a new state from pythonfmu into *state: replaces *state when it is one of ours (FMI 2.0
 * allows updating a state in place), else adds it. */
static fmi2Status keep_state(shim_instance *inst, const char *fn, fmi2FMUstate fresh, fmi2FMUstate *state)
{
    long old = *state ? find_state(inst, *state) : -1;
    if (old >= 0) {
        fmi2FMUstate prev = inst->states[old];
        inst->states[old] = fresh;
        if (track(inst, inner.FreeFMUstate(inst->inner, &prev)) == fmi2Fatal) {
            *state = fresh;
            return fmi2Fatal;
        }
    } else if (add_state(inst, fresh) != 0) {
        inner.FreeFMUstate(inst->inner, &fresh);
        REPORT(inst, fmi2Error, "%s failed: out of memory", fn);
        return fmi2Error;
    }
    *state = fresh;
    return fmi2OK;
}

SHIM_EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    ENTER("fmi2GetFMUstate");
    if (!state) {
        REPORT(inst, fmi2Error, "fmi2GetFMUstate refused: the FMUstate pointer is NULL");
        return fmi2Error;
    }
    if (*state && find_state(inst, *state) < 0) {
        REPORT(inst, fmi2Error, "fmi2GetFMUstate refused: *FMUstate is neither NULL nor a state of this instance "
               "(initialize it to NULL for a new state)");
        return fmi2Error;
    }
    fmi2FMUstate fresh = NULL;
    fmi2Status s = track(inst, inner.GetFMUstate(inst->inner, &fresh));
    if (s > fmi2Warning)
        return s;
    fmi2Status k = keep_state(inst, "fmi2GetFMUstate", fresh, state);
    return k != fmi2OK ? k : decided(inst, s);
}

SHIM_EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    ENTER("fmi2SetFMUstate");
    if (!known_state(inst, "fmi2SetFMUstate", state))
        return fmi2Error;
    return decided(inst, track(inst, inner.SetFMUstate(inst->inner, state)));
}

SHIM_EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    ENTER("fmi2FreeFMUstate");
    if (!state) {
        REPORT(inst, fmi2Error, "fmi2FreeFMUstate refused: the FMUstate pointer is NULL");
        return fmi2Error;
    }
    if (!*state)
        return fmi2OK; /* FMI 2.0: ignored */
    long i = find_state(inst, *state);
    if (i < 0) {
        REPORT(inst, fmi2Error, "fmi2FreeFMUstate refused: the FMU state is not one this instance created (freed "
               "twice?)");
        return fmi2Error;
    }
    drop_state(inst, i);
    fmi2Status s = track(inst, inner.FreeFMUstate(inst->inner, state));
    *state = NULL;
    return decided(inst, s);
}

SHIM_EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    ENTER("fmi2SerializedFMUstateSize");
    if (!known_state(inst, "fmi2SerializedFMUstateSize", state))
        return fmi2Error;
    if (!size) {
        REPORT(inst, fmi2Error, "fmi2SerializedFMUstateSize refused: the size pointer is NULL");
        return fmi2Error;
    }
    return decided(inst, track(inst, inner.SerializedFMUstateSize(inst->inner, state, size)));
}

SHIM_EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte serializedState[],
                                             size_t size)
{
    ENTER("fmi2SerializeFMUstate");
    if (!known_state(inst, "fmi2SerializeFMUstate", state))
        return fmi2Error;
    if (!serializedState) {
        REPORT(inst, fmi2Error, "fmi2SerializeFMUstate refused: the byte array is NULL");
        return fmi2Error;
    }
    size_t need = 0;
    fmi2Status s = track(inst, inner.SerializedFMUstateSize(inst->inner, state, &need));
    if (s > fmi2Warning)
        return s;
    if (size < need) {
        REPORT(inst, fmi2Error, "fmi2SerializeFMUstate refused: the array has %zu bytes, the state needs %zu "
               "(fmi2SerializedFMUstateSize)", size, need);
        return fmi2Error;
    }
    /* exactly `need` bytes: pythonfmu copies `size` bytes from a buffer of `need` */
    return decided(inst, track(inst, inner.SerializeFMUstate(inst->inner, state, serializedState, need)));
}

static uint32_t crc_table[256];
static int crc_ready;

static uint32_t crc32_of(const unsigned char *p, size_t n)
{
    lock(); /* the table is complete before any thread reads it */
    if (!crc_ready) {
        for (uint32_t i = 0; i < 256; i++) {
            uint32_t v = i;
            for (int k = 0; k < 8; k++)
                v = (v & 1u) ? 0xEDB88320u ^ (v >> 1) : v >> 1; /* zlib's reflected polynomial */
            crc_table[i] = v;
        }
        crc_ready = 1;
    }
    unlock();
    uint32_t crc = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; i++)
        crc = crc_table[(crc ^ p[i]) & 0xFFu] ^ (crc >> 8);
    return crc ^ 0xFFFFFFFFu;
}

static uint32_t le32(const unsigned char *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

/* Check serialized bytes against the format of docs/interop.md; NULL when valid, else why not
 * (in buf). */
static const char *bad_state(const unsigned char *b, size_t size, char *buf, size_t cap)
{
    const char *identity = SHIM_STATE_IDENTITY;
    if (size < 16) {
        snprintf(buf, cap, "too short: %zu bytes, the header alone has 16", size);
        return buf;
    }
    if (memcmp(b, "AUVS", 4) != 0) {
        char q[40];
        quote(q, sizeof q, (const char *)b, 4);
        snprintf(buf, cap, "bad magic '%s' (expected 'AUVS'): not a serialized state of an auvcosim FMU", q);
        return buf;
    }
    unsigned version = (unsigned)b[4] | (unsigned)b[5] << 8;
    if (version != 1) {
        snprintf(buf, cap, "format version %u, this FMU reads version 1 only", version);
        return buf;
    }
    size_t lid = (size_t)b[6] | (size_t)b[7] << 8;
    uint32_t crc = le32(b + 8);
    size_t lp = le32(b + 12);
    if (16 + lid + lp != size) {
        snprintf(buf, cap, "length mismatch: the header announces 16 + %zu + %zu = %zu bytes, %zu given", lid, lp,
                 16 + lid + lp, size);
        return buf;
    }
    uint32_t got = crc32_of(b + 16, size - 16);
    if (got != crc) {
        snprintf(buf, cap, "checksum mismatch: CRC-32 of bytes 16..%zu is 0x%08x, the header says 0x%08x (the "
                 "bytes were altered)", size, (unsigned)got, (unsigned)crc);
        return buf;
    }
    if (lid != strlen(identity) || memcmp(b + 16, identity, lid) != 0) {
        char q[200];
        quote(q, sizeof q, (const char *)b + 16, lid);
        snprintf(buf, cap, "the state belongs to '%s', this FMU is '%s' (another FMU or another build)", q, identity);
        return buf;
    }
    return NULL;
}

SHIM_EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                               fmi2FMUstate *state)
{
    ENTER("fmi2DeSerializeFMUstate");
    if (!state) {
        REPORT(inst, fmi2Error, "fmi2DeSerializeFMUstate refused: the FMUstate pointer is NULL");
        return fmi2Error;
    }
    if (!serializedState) {
        REPORT(inst, fmi2Error, "fmi2DeSerializeFMUstate refused: the byte array is NULL");
        return fmi2Error;
    }
    if (*state && find_state(inst, *state) < 0) {
        REPORT(inst, fmi2Error, "fmi2DeSerializeFMUstate refused: *FMUstate is neither NULL nor a state of this "
               "instance (initialize it to NULL for a new state)");
        return fmi2Error;
    }
    if (SHIM_STATE_CHECK) {
        char why[600];
        if (bad_state((const unsigned char *)serializedState, size, why, sizeof why)) {
            REPORT(inst, fmi2Error, "fmi2DeSerializeFMUstate refused: %s; the instance is unchanged", why);
            return fmi2Error;
        }
    }
    fmi2FMUstate fresh = NULL;
    fmi2Status s = track(inst, inner.DeSerializeFMUstate(inst->inner, serializedState, size, &fresh));
    if (s > fmi2Warning)
        return s;
    fmi2Status k = keep_state(inst, "fmi2DeSerializeFMUstate", fresh, state);
    return k != fmi2OK ? k : decided(inst, s);
}
