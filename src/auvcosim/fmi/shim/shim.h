/*
 * The per-FMU data of the auvcosim checking layer (shim.c and the files beside it): declared here, defined by the model.c
 * that auvcosim.fmi.shim generates for each FMU from its modelDescription.xml.
 */
#ifndef AUVCOSIM_SHIM_H
#define AUVCOSIM_SHIM_H

enum { SHIM_REAL = 1, SHIM_INTEGER = 2, SHIM_BOOLEAN = 3, SHIM_STRING = 4 };
/* FMI 2.0 rules for fmi2Set (section 2.2.7 and the Co-Simulation state machine, 4.2.4):
 * SET_BEFORE_STEP: settable when instantiated and in initialization mode (inputs, and variables
 * with a start value: initial exact or approx); SET_IN_STEP: settable after initialization
 * (inputs and tunable parameters). */
enum { SHIM_SET_BEFORE_STEP = 1, SHIM_SET_IN_STEP = 2 };

typedef struct {
    const char *name;   /* NULL: no variable has this value reference */
    unsigned char type; /* SHIM_REAL ... SHIM_STRING */
    unsigned char set;  /* SHIM_SET_* flags */
} shim_var;

extern const char SHIM_MODEL_IDENTIFIER[]; /* modelIdentifier */
extern const char SHIM_GUID[];             /* the GUID of the FMU's modelDescription.xml */
extern const char SHIM_INNER_LIBRARY[];    /* file name of pythonfmu's library beside the shim */
extern const int SHIM_STATE_CHECK;         /* 1: fmi2DeSerializeFMUstate checks the AUVS format */
extern const char SHIM_STATE_IDENTITY[];   /* "<modelIdentifier>:<12-hex source hash>" */
extern const char SHIM_SLAVE_MODULE[];     /* the module this build's slavemodule.txt names ("": not checked) */
extern const char SHIM_BUNDLE_SCRIPT[];    /* this build's FMU script, relative to resources ("": not checked) */
extern const unsigned SHIM_NVR;            /* entries of SHIM_VARS: value references 0..SHIM_NVR-1 */
extern const shim_var SHIM_VARS[];
extern const char *const SHIM_LOG_CATEGORIES[]; /* NULL-terminated */

#endif
