/*
 * The backend interface of the C FMI layer: what the FMI 2.0 and FMI 3.0 entry points (fmi2.c,
 * fmi3.c) ask of the code that computes an FMU's values, once the layer's checks (checks.c,
 * resources.c, registry.c, the call sequence) have passed. Two backends implement it:
 *
 *   - native (instance.c, state.c): a C model behind the nb_backend interface of backend.h;
 *   - python (backend_python.c, python_api.c): the slave object of a pythonfmu (FMI 2.0) or
 *     pythonfmu3 (FMI 3.0) FMU in its resources/ folder, served through the CPython stable ABI.
 *
 * The generated fmu_table.c of each FMU names its backend (NB_OPS). Values cross this interface as
 * double (Real / Float64) and int (Integer / Int32 / Boolean, 0 or 1). A get or set receives the
 * value references of the call as the host gave them (vr, nvr) and, already checked, the backend
 * variables they denote (idx, nidx: equal to vr for FMI 2.0; an FMI 3.0 array expands to its
 * elements, NB_TIME_SLOT is the independent variable). A hook that refuses or fails has logged
 * why; NB_FATAL makes the instance unusable (only fmiXFreeInstance is then allowed).
 */
#ifndef NB_OPS_H
#define NB_OPS_H

#include <stddef.h>

struct nb_instance;
struct nb_saved;

#define NB_TIME_SLOT 0xFFFFFFFFu

typedef struct nb_ops {
    const char *kind; /* "native" or "python" */
    /* the backend's part of a new instance, its resources folder as a plain path; NB_OK, or
     * NB_ERROR with the reason in why (the instance is then destroyed, nothing is returned) */
    int (*instantiate)(struct nb_instance *inst, const char *folder, int visible, char *why, size_t cap);
    void (*destroy)(struct nb_instance *inst); /* may be called after a failed instantiate */
    int (*reset)(struct nb_instance *inst);
    int (*setup)(struct nb_instance *inst, double t0, int has_stop, double stop, int has_tol, double tol);
    int (*enter_init)(struct nb_instance *inst);
    int (*exit_init)(struct nb_instance *inst);
    int (*terminate)(struct nb_instance *inst);
    int (*get)(struct nb_instance *inst, const char *fn, int type, const unsigned vr[], size_t nvr,
               const unsigned idx[], size_t nidx, void *values);
    int (*set)(struct nb_instance *inst, const char *fn, int type, const unsigned vr[], size_t nvr,
               const unsigned idx[], size_t nidx, const void *values);
    /* NB_OK, NB_WARNING (step taken, a warning logged) or NB_DISCARD (step not taken), NB_ERROR, NB_FATAL */
    int (*do_step)(struct nb_instance *inst, double t, double h);
    /* FMU states: the instance's state into s (replacing what s held), s into the instance */
    int (*state_get)(struct nb_instance *inst, const char *fn, struct nb_saved *s);
    int (*state_set)(struct nb_instance *inst, const char *fn, const struct nb_saved *s);
    void (*state_free)(struct nb_instance *inst, struct nb_saved *s);
    /* the serialized bytes of s (*owned: the caller frees them) */
    int (*state_bytes)(struct nb_instance *inst, const char *fn, const struct nb_saved *s, unsigned char **bytes,
                       size_t *size, int *owned);
    /* s from serialized bytes (their format already checked when the FMU's states are AUVS) */
    int (*state_from_bytes)(struct nb_instance *inst, const char *fn, const unsigned char *bytes, size_t size,
                            struct nb_saved *s);
} nb_ops;

extern const nb_ops nb_native_ops;
extern const nb_ops nb_python_ops;

#endif
