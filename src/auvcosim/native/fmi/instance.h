/*
 * The instance every native FMU shares between its FMI 2.0 and FMI 3.0 entry points, and the
 * model-facing half of the layer (instance.c): values by value reference, output refresh, the
 * end of initialization, the step, and the error policy of the pythonfmu FMUs
 * (auvcosim/fmi/base.py), message for message:
 *
 *   - a parameter refused when initialization ends: "parameter error: <the model's message>; the
 *     instance cannot be used", status Error; every later doStep returns Discard with it again;
 *   - a NaN or infinite input, a communication step that is not > 0 and finite, a refusal of the
 *     model inside a step: logged with status Error, doStep returns Discard, nothing changed;
 *   - what the Python model reports as another exception: logged with status Fatal as "internal
 *     error ...", the instance becomes unusable (doStep: Discard).
 *
 * Messages decided by the model start with the instance name, as the Python FMU writes them;
 * the layer's own refusals (checks.c) are worded as the pythonfmu FMUs' C layer words them.
 */
#ifndef NB_INSTANCE_H
#define NB_INSTANCE_H

#include <stddef.h>

#include "backend.h"
#include "ops.h"

typedef enum { NB_OK = 0, NB_WARNING = 1, NB_DISCARD = 2, NB_ERROR = 3, NB_FATAL = 4 } nb_status;

enum nb_phase { NB_INSTANTIATED, NB_INIT_MODE, NB_STEP_MODE, NB_TERMINATED, NB_FATAL_PHASE };

#define NB_MSG 2048
#define NB_MAX_GROUPS 64

struct nb_instance;

/* an FMU state in memory: its serialized bytes (native backend, state.c) or the Python object the
 * slave's _get_fmu_state returned (python backend) */
typedef struct nb_saved {
    unsigned char *bytes;
    size_t size;
    void *obj;
} nb_saved;

/* the entry points' adapter to the host's logger (FMI 2.0: printf format, FMI 3.0: plain text) */
typedef void (*nb_log_fn)(struct nb_instance *inst, nb_status status, const char *category, const char *message);

typedef struct nb_instance {
    const nb_backend *be;    /* the variables (for a Python FMU: only the table, no model hooks) */
    const nb_ops *ops;       /* the backend (ops.h) */
    void *py;                /* the python backend's data (backend_python.c) */
    char *name;
    int fmi;                 /* 2 or 3 */
    nb_log_fn log;
    nb_log_fn log_raw;       /* the same without the FMI 2.0 '%' escaping */
    void (*host_logger)(void); /* the host's callback (cast back to its type by `log`) */
    void *host_env;          /* the host's environment pointer */
    int logging_on;
    char **categories;       /* NULL: every category (when logging is on) */
    size_t ncategories;
    int phase;               /* enum nb_phase */
    double *r;               /* Real values by value reference */
    int *iv;                 /* Integer and Boolean values by value reference */
    unsigned char stale[NB_MAX_GROUPS];
    double t0;               /* start time of setupExperiment / enterInitializationMode */
    int initialized;         /* initialization ended (parameters fixed) */
    char *error;             /* not NULL: the message that makes the instance unusable */
    int has_model;
    void *model;             /* be->model_size bytes */
    void *scratch;           /* a throw-away model for output reads before initialization ends */
    double *out_tmp;         /* be->n_outputs */
    double last_successful_time;
    int wants_to_terminate;
    struct nb_saved **states; /* FMU states handed out by this instance */
    size_t nstates, cap_states;
    char msg[NB_MSG];        /* message buffer of the model's hooks */
#ifdef _WIN32
    unsigned short host_fpu; /* the host's x87 control word while a backend hook runs (instance.c, fpu.h) */
    int in_hook;             /* > 0: inside a backend hook, under the DLL's x87 precision */
#endif
} nb_instance;

nb_instance *nb_create(const char *name, int fmi);
/* the instance's FMU states, its backend's part, then the instance (fmiXFreeInstance) */
void nb_release(nb_instance *inst);
void nb_destroy(nb_instance *inst);
void nb_restart(nb_instance *inst); /* every value at its start, no model (instantiate, reset) */

/* logging: nb_layer_report for the layer's refusals, nb_model_report for the model's messages
 * (prefixed with the instance name); errors are logged whether or not debug logging is on */
void nb_layer_report(nb_instance *inst, nb_status status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
void nb_model_report(nb_instance *inst, nb_status status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
/* a message the model wrote itself (the Python backend's log queue): passed on unchanged (FMI 2.0:
 * it is already a printf format) under its own category, when the logging switches allow it */
void nb_emit_raw(nb_instance *inst, nb_status status, const char *category, const char *message);
int nb_set_categories(nb_instance *inst, int on, size_t n, const char *const categories[]);
void nb_fail(nb_instance *inst, nb_status status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* values (references already checked, see checks.h) */
void nb_write_reals(nb_instance *inst, const unsigned vr[], size_t n, const double values[]);
void nb_write_ints(nb_instance *inst, const unsigned vr[], size_t n, const int values[]);
nb_status nb_refresh_for(nb_instance *inst, const unsigned vr[], size_t n, const char *fn);

nb_status nb_exit_initialization(nb_instance *inst);
nb_status nb_do_step(nb_instance *inst, double t, double h);

/* FMU states (state.c) */
int nb_state_save(nb_instance *inst, unsigned char **bytes, size_t *size);
int nb_state_load(nb_instance *inst, const unsigned char *bytes, size_t size, char *why, size_t cap);
const char *nb_state_format_problem(const unsigned char *b, size_t size, char *buf, size_t cap);

/* the repr() of a float as Python writes it (for messages) */
const char *nb_repr(double x, char *buf);

#endif
