/*
 * What the files of the auvcosim checking layer share (see shim.c for the layer as a whole):
 *
 *   shim.c           the FMI 2.0 Co-Simulation entry points
 *   shim_checks.c    checks of arguments, value references, resource locations; messages
 *   shim_state.c     FMU states: those handed out per instance, the serialized-state format
 *   shim_registry.c  the instance registry (handles), instances kept for reuse, pinning
 *   shim_forward.c   pythonfmu's library: loading, its log messages, teardown at exit / unload
 *   shim_fast.c      the fast path through the CPython stable ABI
 *
 * Everything here has hidden visibility (-fvisibility=hidden; on Windows only dllexport is
 * exported): the library exports the 34 FMI functions and nothing else.
 */
#ifndef AUVCOSIM_SHIM_INTERNAL_H
#define AUVCOSIM_SHIM_INTERNAL_H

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

/* ---------------------------------------------------------------- pythonfmu's library (shim_forward.c) */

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

typedef struct {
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
} inner_api;

extern inner_api inner;     /* pythonfmu's functions */
extern void *inner_handle;  /* pythonfmu's library */
extern int shim_exiting;    /* set by the teardown: nothing may call into pythonfmu any more */
extern char inner_error[1024];

/* shim_mutex guards the layer's shared data and is held only briefly, never while calling the
 * dynamic loader (whose lock is held when this library's destructor takes shim_mutex) nor while
 * waiting for Python's GIL; load_mutex serializes the loading of pythonfmu's library and the
 * one-time look-up of the CPython functions. */
void lock(void);
void unlock(void);
void load_lock(void);
void load_unlock(void);

int load_inner(void); /* 0, or -1 with inner_error saying why */

/* ---------------------------------------------------------------- instances */

enum phase { INSTANTIATED, INIT_MODE, STEP_MODE, TERMINATED, FATAL };
extern const char *const phase_name[];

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
    /* fast path (see shim_fast.c): strong references to the Python instance, its log queue
     * and two bound methods; NULL: every call is forwarded to pythonfmu */
    void *fast_slave, *fast_log, *fast_do_step, *fast_refresh;
    unsigned char *fast_table; /* 10 bytes per value reference (ModelSlave._fast_info) */
} shim_instance;

/* pythonfmu's messages (and the fast path's) pass here on their way to the host */
void shim_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                 fmi2String message, ...);

/* ---------------------------------------------------------------- registry, reuse, pinning (shim_registry.c) */

char *dup_str(const char *s);
void clear_categories(shim_instance *inst);
void release_struct(shim_instance *inst);
uintptr_t reg_add(shim_instance *inst);
shim_instance *reg_find(fmi2Component c, int remove);
void reg_release(void);
shim_instance *live(fmi2Component c, const char *fn);
#define REG_LIMIT 65536u /* instances alive at once */
shim_instance *pool_take(const char *name, const char *resources, int visible);
int pool_keep(shim_instance *inst);
shim_instance *pool_drain_locked(void);
void *pin_self(void);

/* ---------------------------------------------------------------- checks and messages (shim_checks.c) */

void quote(char *out, size_t cap, const char *in, size_t len);
void report(const shim_callbacks *cb, const char *instance, fmi2Status status, const char *fmt, ...);
#define REPORT(inst, status, ...) report(&(inst)->host, (inst)->name, status, __VA_ARGS__)
char *resource_path(const char *loc, const char **why);
int check_resources(const char *folder, char *why, size_t cap);
int known_category(const char *cat);
int check_refs(shim_instance *inst, const char *fn, const fmi2ValueReference vr[], size_t nvr, const void *values,
               int type, int set);
int require_phase(shim_instance *inst, const char *fn, unsigned allowed, const char *need);
#define P(x) (1u << (x))

/* ---------------------------------------------------------------- FMU states (shim_state.c) */

long find_state(const shim_instance *inst, fmi2FMUstate s);
void drop_state(shim_instance *inst, long i);
int known_state(shim_instance *inst, const char *fn, fmi2FMUstate s);
fmi2Status keep_state(shim_instance *inst, const char *fn, fmi2FMUstate fresh, fmi2FMUstate *state);
void free_states(shim_instance *inst);
const char *bad_state(const unsigned char *b, size_t size, char *buf, size_t cap);

/* ---------------------------------------------------------------- fast path (shim_fast.c) */

void fast_drop(shim_instance *inst);
void fast_before_create(void);
void fast_claim(shim_instance *inst);
fmi2Status fast_do_step(shim_instance *inst, double t, double h);
fmi2Status fast_get(shim_instance *inst, int type, const fmi2ValueReference vr[], size_t nvr, void *out);
int fast_set(shim_instance *inst, int type, const fmi2ValueReference vr[], size_t nvr, const void *in,
             fmi2Status *status);

/* ---------------------------------------------------------------- statuses */

/* Every status pythonfmu returns passes here: fmi2Fatal makes the instance unusable. */
static inline fmi2Status track(shim_instance *inst, fmi2Status s)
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
static inline fmi2Status decided(const shim_instance *inst, fmi2Status s)
{
    return (s <= fmi2Warning && inst->worst >= fmi2Error) ? fmi2Error : s;
}

#endif
