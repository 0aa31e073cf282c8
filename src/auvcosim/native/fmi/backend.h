/*
 * The interface a native model implements for the C FMI layer (one backend_<model>.c per model).
 *
 * A backend sees its FMU's variables as arrays indexed by value reference: `r[vr]` for Reals,
 * `iv[vr]` for Integers and Booleans. Its variables (nb_var: name, type, kind) are listed in
 * value-reference order and must equal the pythonfmu FMU's modelDescription.xml variable for
 * variable; the build (auvcosim/native/build.py) compares them and refuses to build an FMU whose
 * backend disagrees, and takes start values, units and bounds from that model description.
 *
 * Inputs and outputs are each one contiguous run of value references (as in the pythonfmu FMUs):
 * in_lo..in_lo+n_inputs-1 and out_lo..out_lo+n_outputs-1.
 *
 * Return codes of every hook: NB_RC_OK; NB_RC_PARAM (what the Python model raises as
 * ParameterError, msg its message); NB_RC_INTERNAL (another Python exception: msg is
 * "<ExceptionType>: <message>", as the Python FMU writes it); NB_RC_WARNING (advance only: the step
 * was taken, msg is a warning for the log).
 */
#ifndef NB_BACKEND_H
#define NB_BACKEND_H

#include <stddef.h>

enum { NB_REAL = 1, NB_INTEGER = 2, NB_BOOLEAN = 3, NB_STRING = 4 };
enum { NB_INPUT = 1, NB_PARAMETER = 2, NB_OUTPUT = 3 };
enum { NB_RC_OK = 0, NB_RC_PARAM = 1, NB_RC_INTERNAL = 2, NB_RC_WARNING = 3 };

typedef struct {
    const char *name;
    unsigned char type; /* NB_REAL, NB_INTEGER, NB_BOOLEAN */
    unsigned char kind; /* NB_INPUT, NB_PARAMETER, NB_OUTPUT */
} nb_var;

typedef struct nb_backend {
    const char *name;         /* the Python FMU class this backend twins, e.g. "AuvHeadingPlant" */
    const nb_var *vars;       /* every variable, index = value reference */
    unsigned nvars;
    unsigned in_lo, n_inputs; /* the inputs' value references */
    unsigned out_lo, n_outputs;
    size_t model_size;        /* bytes of the model object (zeroed before make) */
    size_t state_size;        /* bytes of the saved state (save/restore) */
    /* the model from every input and parameter value, at start time t0 (ModelSlave.make_model) */
    int (*make)(void *model, const double *r, const int *iv, double t0, char *msg, size_t n);
    /* every output for the inputs in[] (out[0..n_outputs-1]) */
    int (*outputs)(void *model, const double *in, double *out, char *msg, size_t n);
    /* advance from t to t + h with the inputs in[] held (checked finite; h > 0 and finite) */
    int (*advance)(void *model, double t, double h, const double *in, char *msg, size_t n);
    /* copy the model's complete dynamic state out, and back into a model made from the same values */
    void (*save)(const void *model, void *state);
    int (*restore)(void *model, const void *state, char *msg, size_t n);
} nb_backend;

#endif
