/*
 * The per-FMU data of a native FMU: declared here, defined by the fmu_table.c that
 * auvcosim/native/build.py generates from the FMU's modelDescription.xml (start values, output
 * groups and feedthrough, GUID and instantiation token, state identity, log categories).
 */
#ifndef NB_FMU_TABLE_H
#define NB_FMU_TABLE_H

#include <stdint.h>

#include "backend.h"
#include "ops.h"

typedef struct {
    double start;      /* start value (Real; Integer and Boolean as an exact double) */
    int group;         /* output group of an output, -1 otherwise */
    uint64_t stale;    /* input: the output groups its value feeds through to (declared dependencies) */
} nb_table_entry;

extern const char NB_MODEL_IDENTIFIER[];       /* modelIdentifier, e.g. "AuvHeadingPlantNative" */
extern const char NB_GUID[];                   /* FMI 2.0 guid of modelDescription.xml */
extern const char NB_TOKEN[];                  /* FMI 3.0 instantiationToken */
extern const char NB_IDENTITY[];               /* serialized-state identity "<modelIdentifier>:<hash12>" */
extern const unsigned NB_NGROUPS;              /* output groups (at most 64) */
extern const nb_table_entry NB_TABLE[];        /* one entry per value reference */
extern const char *const NB_LOG_CATEGORIES[];  /* NULL-terminated */
extern const nb_backend *const NB_BACKEND;     /* the variables (and, native, the model's hooks) */
extern const nb_ops *const NB_OPS;             /* the backend: &nb_native_ops or &nb_python_ops */
extern const char NB_RESOURCE_FILE[];          /* the file of resources/ that names the FMU build ... */
extern const char NB_RESOURCE_ID[];            /* ... on its first line (resources.h) */
extern const int NB_STATE_CHECK;               /* 1: deserializing checks the AUVS format (state.c) first */

/* a Python FMU (backend_python.c): the module its resources/slavemodule.txt names and the class */
extern const char NB_PY_MODULE[];
extern const char NB_PY_CLASS[];

/* FMI 3.0 value references: variable i is the backend's variables first .. first + count - 1 (an
 * array has count > 1); count 0 is the independent variable time (read only) */
typedef struct {
    unsigned first, count;
} nb_fmi3_var;

extern const unsigned NB3_NVR; /* 0 in an FMI 2.0 FMU */
extern const nb_fmi3_var NB3_VARS[];

#endif
