/*
 * FMI 2.0 Co-Simulation entry points of every FMU of this project: the host's calls, checked
 * (checks.c, resources.c), on the instance of instance.c found through the registry of live handles
 * (registry.c), served by the FMU's backend (ops.h: the native C model, or the Python slave object
 * of a pythonfmu FMU). Standard C; the only library functions used are the C library's and libm's
 * (and, in a Python FMU, the dynamic loader's: python_api.c).
 */
#ifdef _WIN32
#define __USE_MINGW_ANSI_STDIO 1
#endif
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "checks.h"
#include "fmu_table.h"
#include "instance.h"
#include "registry.h"
#include "resources.h"

#ifdef _WIN32
#define NB_EXPORT __declspec(dllexport)
#else
#define NB_EXPORT __attribute__((visibility("default")))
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
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

/* FMI 2.0 logger messages are printf formats: a '%' of the text is doubled */
static void host_log2(nb_instance *inst, nb_status status, const char *category, const char *message)
{
    char msg[2 * NB_MSG + 512];
    size_t j = 0;
    for (size_t i = 0; message[i] && j + 2 < sizeof msg; i++) {
        msg[j++] = message[i];
        if (message[i] == '%')
            msg[j++] = '%';
    }
    msg[j] = 0;
    ((fmi2CallbackLogger)inst->host_logger)(inst->host_env, inst->name, (fmi2Status)status, category, msg);
}

/* a message already in printf form (the Python model's own, see nb_emit_raw) */
static void host_log2_raw(nb_instance *inst, nb_status status, const char *category, const char *message)
{
    ((fmi2CallbackLogger)inst->host_logger)(inst->host_env, inst->name, (fmi2Status)status, category, message);
}

static void early(const fmi2CallbackFunctions *cb, const char *name, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
static void early(const fmi2CallbackFunctions *cb, const char *name, const char *fmt, ...)
{
    char raw[2048], msg[4200];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(raw, sizeof raw, fmt, ap);
    va_end(ap);
    size_t j = 0;
    for (size_t i = 0; raw[i] && j + 2 < sizeof msg; i++) {
        msg[j++] = raw[i];
        if (raw[i] == '%')
            msg[j++] = '%';
    }
    msg[j] = 0;
    if (cb && cb->logger)
        cb->logger(cb->componentEnvironment, name ? name : "", fmi2Error, "logStatusError", msg);
    else
        fprintf(stderr, "%s: %s\n", NB_MODEL_IDENTIFIER, raw);
}

static nb_instance *live(fmi2Component c, const char *fn)
{
    nb_instance *inst = c ? nb_registry_get(c) : NULL;
    if (!inst)
        fprintf(stderr, "%s: %s called with %s\n", NB_MODEL_IDENTIFIER, fn,
                c ? "a component that is not a live instance of this FMU (freed?)" : "a NULL component");
    return inst;
}

#define ENTER(fn)                                                                                                  \
    nb_instance *inst = live(c, fn);                                                                               \
    if (!inst)                                                                                                     \
        return fmi2Error;                                                                                          \
    if (inst->phase == NB_FATAL_PHASE) {                                                                           \
        nb_layer_report(inst, NB_FATAL, "%s refused: this instance returned fmi2Fatal earlier; only "              \
                        "fmi2FreeInstance is allowed", fn);                                                        \
        return fmi2Fatal;                                                                                          \
    }

NB_EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
NB_EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

NB_EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                        fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                        fmi2Boolean visible, fmi2Boolean loggingOn)
{
    char why[700];
    if (!functions || !functions->logger) {
        early(NULL, instanceName, "fmi2Instantiate refused: %s",
              functions ? "the callback functions have no logger (NULL)" : "the callback functions are NULL");
        return NULL;
    }
    if (!instanceName || !*instanceName || strspn(instanceName, " \t\r\n") == strlen(instanceName)) {
        early(functions, "", "fmi2Instantiate refused: the instance name is %s (FMI 2.0 requires a non-empty name)",
              instanceName ? "blank" : "NULL");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        early(functions, instanceName, "fmi2Instantiate refused: fmuType %d (%s) is not supported; %s implements FMI "
              "2.0 Co-Simulation only (fmi2CoSimulation = 1)", (int)fmuType,
              fmuType == fmi2ModelExchange ? "fmi2ModelExchange" : "unknown", NB_MODEL_IDENTIFIER);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, NB_GUID) != 0) {
        early(functions, instanceName, "fmi2Instantiate refused: GUID %s%.200s%s%s given, this binary of %s has GUID "
              "%s (the modelDescription.xml the importer read does not belong to this binary)", fmuGUID ? "'" : "",
              fmuGUID ? fmuGUID : "NULL", fmuGUID && strlen(fmuGUID) > 200 ? "..." : "", fmuGUID ? "'" : "",
              NB_MODEL_IDENTIFIER, NB_GUID);
        return NULL;
    }
    if (!fmuResourceLocation) {
        early(functions, instanceName, "fmi2Instantiate refused: the resource location is NULL; %s needs its "
              "resources folder (a file URI or a path)", NB_MODEL_IDENTIFIER);
        return NULL;
    }
    char *folder = NULL;
    if (nb_check_resources(fmuResourceLocation, why, sizeof why, &folder) != 0) {
        early(functions, instanceName, "fmi2Instantiate refused: resource location '%.400s': %s", fmuResourceLocation,
              why);
        return NULL;
    }
    nb_instance *inst = nb_create(instanceName, 2);
    if (!inst) {
        free(folder);
        early(functions, instanceName, "fmi2Instantiate failed: out of memory");
        return NULL;
    }
    inst->log = host_log2;
    inst->log_raw = host_log2_raw;
    inst->host_logger = (void (*)(void))functions->logger;
    inst->host_env = functions->componentEnvironment;
    inst->logging_on = loggingOn ? 1 : 0;
    int rc = inst->ops->instantiate(inst, folder, visible ? 1 : 0, why, sizeof why);
    free(folder);
    void *handle = rc == NB_OK ? nb_registry_add(inst) : NULL;
    if (!handle) {
        nb_release(inst);
        early(functions, instanceName, "fmi2Instantiate failed: %s", rc == NB_OK ? "out of memory" : why);
        return NULL;
    }
    return (fmi2Component)handle;
}

NB_EXPORT void fmi2FreeInstance(fmi2Component c)
{
    if (!c)
        return;
    nb_instance *inst = nb_registry_remove(c);
    if (!inst) {
        fprintf(stderr, "%s: fmi2FreeInstance called with a component that is not a live instance (freed twice?)\n",
                NB_MODEL_IDENTIFIER);
        return;
    }
    nb_release(inst);
}

/* a backend's status as the call's: NB_FATAL makes the instance unusable */
static fmi2Status result(nb_instance *inst, int s)
{
    if (s == NB_FATAL)
        inst->phase = NB_FATAL_PHASE;
    return (fmi2Status)s;
}

static int known_category(const char *cat)
{
    for (size_t i = 0; NB_LOG_CATEGORIES[i]; i++)
        if (strcmp(NB_LOG_CATEGORIES[i], cat) == 0)
            return 1;
    return 0;
}

NB_EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                         const fmi2String categories[])
{
    ENTER("fmi2SetDebugLogging");
    if (nCategories > 0 && !categories) {
        nb_layer_report(inst, NB_ERROR, "fmi2SetDebugLogging refused: nCategories = %zu with a NULL categories array",
                        nCategories);
        return fmi2Error;
    }
    for (size_t i = 0; i < nCategories; i++) {
        if (!categories[i] || !known_category(categories[i])) {
            nb_layer_report(inst, NB_ERROR, "fmi2SetDebugLogging refused: category %s%.200s%s is not one of this FMU's "
                            "log categories (modelDescription.xml LogCategories)", categories[i] ? "'" : "",
                            categories[i] ? categories[i] : "NULL", categories[i] ? "'" : "");
            return fmi2Error;
        }
    }
    if (nb_set_categories(inst, loggingOn, nCategories, (const char *const *)categories) != 0) {
        nb_layer_report(inst, NB_ERROR, "fmi2SetDebugLogging failed: out of memory");
        return fmi2Error;
    }
    return fmi2OK;
}

NB_EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                         fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    ENTER("fmi2SetupExperiment");
    if (!nb_require_phase(inst, "fmi2SetupExperiment", NB_P(NB_INSTANTIATED), "instantiated (before initialization)"))
        return fmi2Error;
    int s = inst->ops->setup(inst, startTime, stopTimeDefined ? 1 : 0, stopTime, toleranceDefined ? 1 : 0, tolerance);
    if (s <= NB_WARNING)
        inst->last_successful_time = startTime;
    return result(inst, s);
}

NB_EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    ENTER("fmi2EnterInitializationMode");
    if (!nb_require_phase(inst, "fmi2EnterInitializationMode", NB_P(NB_INSTANTIATED), "instantiated"))
        return fmi2Error;
    int s = inst->ops->enter_init(inst);
    if (s <= NB_WARNING)
        inst->phase = NB_INIT_MODE;
    return result(inst, s);
}

NB_EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    ENTER("fmi2ExitInitializationMode");
    if (!nb_require_phase(inst, "fmi2ExitInitializationMode", NB_P(NB_INIT_MODE),
                          "in initialization mode (after fmi2EnterInitializationMode)"))
        return fmi2Error;
    /* a refused parameter: fmi2Error, and the instance in step mode answers every doStep with
     * fmi2Discard and the message */
    int s = inst->ops->exit_init(inst);
    if (s != NB_FATAL)
        inst->phase = NB_STEP_MODE;
    return result(inst, s);
}

NB_EXPORT fmi2Status fmi2Terminate(fmi2Component c)
{
    ENTER("fmi2Terminate");
    if (!nb_require_phase(inst, "fmi2Terminate", NB_P(NB_INIT_MODE) | NB_P(NB_STEP_MODE),
                          "in initialization or step mode"))
        return fmi2Error;
    int s = inst->ops->terminate(inst);
    if (s <= NB_WARNING)
        inst->phase = NB_TERMINATED;
    return result(inst, s);
}

NB_EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    ENTER("fmi2Reset");
    int s = inst->ops->reset(inst);
    if (s <= NB_WARNING) {
        inst->phase = NB_INSTANTIATED;
        inst->last_successful_time = 0.0;
        inst->wants_to_terminate = 0;
    }
    return result(inst, s);
}

/* ---------------------------------------------------------------- get / set */

#define GETTER(FN, CTYPE, TYPE)                                                                                    \
    NB_EXPORT fmi2Status FN(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, CTYPE value[])             \
    {                                                                                                              \
        ENTER(#FN);                                                                                                \
        if (nvr == 0)                                                                                              \
            return fmi2OK;                                                                                         \
        if (!nb_check_refs(inst, #FN, vr, nvr, value, TYPE, 0))                                                    \
            return fmi2Error;                                                                                      \
        return result(inst, inst->ops->get(inst, #FN, TYPE, vr, nvr, vr, nvr, value));                            \
    }

#define SETTER(FN, CTYPE, TYPE)                                                                                    \
    NB_EXPORT fmi2Status FN(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const CTYPE value[])       \
    {                                                                                                              \
        ENTER(#FN);                                                                                                \
        if (nvr == 0)                                                                                              \
            return fmi2OK;                                                                                         \
        if (!nb_check_refs(inst, #FN, vr, nvr, value, TYPE, 1))                                                    \
            return fmi2Error;                                                                                      \
        return result(inst, inst->ops->set(inst, #FN, TYPE, vr, nvr, vr, nvr, value));                            \
    }

/* fmi2Integer and fmi2Boolean are int, as the backends' Integer and Boolean values */
GETTER(fmi2GetReal, fmi2Real, NB_REAL)
GETTER(fmi2GetInteger, fmi2Integer, NB_INTEGER)
GETTER(fmi2GetBoolean, fmi2Boolean, NB_BOOLEAN)
SETTER(fmi2SetReal, fmi2Real, NB_REAL)
SETTER(fmi2SetInteger, fmi2Integer, NB_INTEGER)
SETTER(fmi2SetBoolean, fmi2Boolean, NB_BOOLEAN)

/* no FMU of this project has a String variable: every reference is refused with its reason */
NB_EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    ENTER("fmi2GetString");
    if (nvr == 0)
        return fmi2OK;
    nb_check_refs(inst, "fmi2GetString", vr, nvr, value, NB_STRING, 0);
    return fmi2Error;
}

NB_EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                   const fmi2String value[])
{
    ENTER("fmi2SetString");
    if (nvr == 0)
        return fmi2OK;
    for (size_t i = 0; value && vr && i < nvr; i++)
        if (!value[i]) {
            nb_layer_report(inst, NB_ERROR, "fmi2SetString refused: value %zu (value reference %u) is a NULL string; "
                            "nothing was set", i, vr[i]);
            return fmi2Error;
        }
    nb_check_refs(inst, "fmi2SetString", vr, nvr, value, NB_STRING, 1);
    return fmi2Error;
}

/* ---------------------------------------------------------------- step and status */

NB_EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                                fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    ENTER("fmi2DoStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    if (inst->phase != NB_STEP_MODE) {
        nb_layer_report(inst, NB_ERROR, "fmi2DoStep refused: the instance is in %s; it must be initialized "
                        "(fmi2ExitInitializationMode) and not terminated", nb_phase_name[inst->phase]);
        return fmi2Error;
    }
    int s = inst->ops->do_step(inst, currentCommunicationPoint, communicationStepSize);
    if (s <= NB_WARNING) {
        inst->last_successful_time = currentCommunicationPoint + communicationStepSize;
    } else if (s == NB_DISCARD) {
        inst->last_successful_time = currentCommunicationPoint;
        inst->wants_to_terminate = 1;
    }
    return result(inst, s);
}

NB_EXPORT fmi2Status fmi2CancelStep(fmi2Component c)
{
    ENTER("fmi2CancelStep");
    nb_layer_report(inst, NB_ERROR, "fmi2CancelStep refused: %s never returns fmi2Pending (no asynchronous steps)",
                    NB_MODEL_IDENTIFIER);
    return fmi2Error;
}

NB_EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    ENTER("fmi2GetStatus");
    (void)s, (void)value;
    nb_layer_report(inst, NB_DISCARD, "fmi2GetStatus: %s never returns fmi2Pending, so no step status is available",
                    NB_MODEL_IDENTIFIER);
    return fmi2Discard;
}

NB_EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    ENTER("fmi2GetRealStatus");
    if (s != fmi2LastSuccessfulTime || !value) {
        nb_layer_report(inst, NB_DISCARD, "fmi2GetRealStatus: only fmi2LastSuccessfulTime (2) with a non-NULL value "
                        "pointer is available (kind %d given)", (int)s);
        return fmi2Discard;
    }
    *value = inst->last_successful_time;
    return fmi2OK;
}

NB_EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    ENTER("fmi2GetIntegerStatus");
    (void)value;
    nb_layer_report(inst, NB_DISCARD, "fmi2GetIntegerStatus: no integer status (kind %d) is available", (int)s);
    return fmi2Discard;
}

NB_EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    ENTER("fmi2GetBooleanStatus");
    if (s != fmi2Terminated || !value) {
        nb_layer_report(inst, NB_DISCARD, "fmi2GetBooleanStatus: only fmi2Terminated (3) with a non-NULL value "
                        "pointer is available (kind %d given)", (int)s);
        return fmi2Discard;
    }
    *value = inst->wants_to_terminate ? 1 : 0;
    return fmi2OK;
}

NB_EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    ENTER("fmi2GetStringStatus");
    (void)value;
    nb_layer_report(inst, NB_DISCARD, "fmi2GetStringStatus: no string status (kind %d) is available", (int)s);
    return fmi2Discard;
}

NB_EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                                  size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                                  size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    ENTER("fmi2GetDirectionalDerivative");
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    nb_layer_report(inst, NB_ERROR, "fmi2GetDirectionalDerivative refused: %s does not provide directional "
                    "derivatives (providesDirectionalDerivative=\"false\")", NB_MODEL_IDENTIFIER);
    return fmi2Error;
}

NB_EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                 const fmi2Integer order[], const fmi2Real value[])
{
    ENTER("fmi2SetRealInputDerivatives");
    (void)vr, (void)nvr, (void)order, (void)value;
    nb_layer_report(inst, NB_ERROR, "fmi2SetRealInputDerivatives refused: %s cannot interpolate inputs "
                    "(canInterpolateInputs=\"false\")", NB_MODEL_IDENTIFIER);
    return fmi2Error;
}

NB_EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                  const fmi2Integer order[], fmi2Real value[])
{
    ENTER("fmi2GetRealOutputDerivatives");
    (void)vr, (void)nvr, (void)order, (void)value;
    nb_layer_report(inst, NB_ERROR, "fmi2GetRealOutputDerivatives refused: %s provides no output derivatives "
                    "(maxOutputDerivativeOrder=\"0\")", NB_MODEL_IDENTIFIER);
    return fmi2Error;
}

/* ---------------------------------------------------------------- FMU states */

static long find_state(const nb_instance *inst, const void *s)
{
    for (size_t i = 0; i < inst->nstates; i++)
        if ((const void *)inst->states[i] == s)
            return (long)i;
    return -1;
}

/* a new, empty state in the instance's list, or NULL (reported) */
static nb_saved *new_state(nb_instance *inst, const char *fn)
{
    if (inst->nstates == inst->cap_states) {
        size_t cap = inst->cap_states ? 2 * inst->cap_states : 8;
        nb_saved **n = (nb_saved **)realloc(inst->states, cap * sizeof *n);
        if (!n) {
            nb_layer_report(inst, NB_ERROR, "%s failed: out of memory", fn);
            return NULL;
        }
        inst->states = n;
        inst->cap_states = cap;
    }
    nb_saved *saved = (nb_saved *)calloc(1, sizeof *saved);
    if (!saved) {
        nb_layer_report(inst, NB_ERROR, "%s failed: out of memory", fn);
        return NULL;
    }
    inst->states[inst->nstates++] = saved;
    return saved;
}

static void drop_state(nb_instance *inst, long i)
{
    inst->ops->state_free(inst, inst->states[i]);
    free(inst->states[i]);
    inst->states[i] = inst->states[--inst->nstates];
}

/* fill *state (in place when it is one of ours, else a new state) with fill(...); the status */
static int fill_state(nb_instance *inst, const char *fn, fmi2FMUstate *state, const unsigned char *bytes, size_t size)
{
    long old = *state ? find_state(inst, *state) : -1;
    nb_saved *target = old >= 0 ? inst->states[old] : new_state(inst, fn);
    if (!target)
        return NB_ERROR;
    int s = bytes ? inst->ops->state_from_bytes(inst, fn, bytes, size, target) : inst->ops->state_get(inst, fn, target);
    if (s > NB_WARNING && old < 0) {
        drop_state(inst, (long)inst->nstates - 1);
        return s;
    }
    if (s <= NB_WARNING)
        *state = (fmi2FMUstate)target;
    return s;
}

static int known_state(nb_instance *inst, const char *fn, fmi2FMUstate s, long *index)
{
    *index = s ? find_state(inst, s) : -1;
    if (*index >= 0)
        return 1;
    if (!s)
        nb_layer_report(inst, NB_ERROR, "%s refused: the FMU state is NULL", fn);
    else
        nb_layer_report(inst, NB_ERROR, "%s refused: the FMU state given is not one this instance created (or it was "
                        "freed)", fn);
    return 0;
}

NB_EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    ENTER("fmi2GetFMUstate");
    if (!state) {
        nb_layer_report(inst, NB_ERROR, "fmi2GetFMUstate refused: the FMUstate pointer is NULL");
        return fmi2Error;
    }
    if (*state && find_state(inst, *state) < 0) {
        nb_layer_report(inst, NB_ERROR, "fmi2GetFMUstate refused: *FMUstate is neither NULL nor a state of this "
                        "instance (initialize it to NULL for a new state)");
        return fmi2Error;
    }
    return result(inst, fill_state(inst, "fmi2GetFMUstate", state, NULL, 0));
}

NB_EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    ENTER("fmi2SetFMUstate");
    long i;
    if (!known_state(inst, "fmi2SetFMUstate", state, &i))
        return fmi2Error;
    return result(inst, inst->ops->state_set(inst, "fmi2SetFMUstate", inst->states[i]));
}

NB_EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    ENTER("fmi2FreeFMUstate");
    if (!state) {
        nb_layer_report(inst, NB_ERROR, "fmi2FreeFMUstate refused: the FMUstate pointer is NULL");
        return fmi2Error;
    }
    if (!*state)
        return fmi2OK; /* FMI 2.0: ignored */
    long i = find_state(inst, *state);
    if (i < 0) {
        nb_layer_report(inst, NB_ERROR, "fmi2FreeFMUstate refused: the FMU state is not one this instance created "
                        "(freed twice?)");
        return fmi2Error;
    }
    drop_state(inst, i);
    *state = NULL;
    return fmi2OK;
}

NB_EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    ENTER("fmi2SerializedFMUstateSize");
    long i;
    if (!known_state(inst, "fmi2SerializedFMUstateSize", state, &i))
        return fmi2Error;
    if (!size) {
        nb_layer_report(inst, NB_ERROR, "fmi2SerializedFMUstateSize refused: the size pointer is NULL");
        return fmi2Error;
    }
    unsigned char *bytes;
    int owned;
    int s = inst->ops->state_bytes(inst, "fmi2SerializedFMUstateSize", inst->states[i], &bytes, size, &owned);
    if (s <= NB_WARNING && owned)
        free(bytes);
    return result(inst, s);
}

NB_EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte serializedState[],
                                           size_t size)
{
    ENTER("fmi2SerializeFMUstate");
    long i;
    if (!known_state(inst, "fmi2SerializeFMUstate", state, &i))
        return fmi2Error;
    if (!serializedState) {
        nb_layer_report(inst, NB_ERROR, "fmi2SerializeFMUstate refused: the byte array is NULL");
        return fmi2Error;
    }
    unsigned char *bytes;
    size_t need;
    int owned;
    int s = inst->ops->state_bytes(inst, "fmi2SerializeFMUstate", inst->states[i], &bytes, &need, &owned);
    if (s > NB_WARNING)
        return result(inst, s);
    if (size < need) {
        nb_layer_report(inst, NB_ERROR, "fmi2SerializeFMUstate refused: the array has %zu bytes, the state needs %zu "
                        "(fmi2SerializedFMUstateSize)", size, need);
        s = NB_ERROR;
    } else {
        memcpy(serializedState, bytes, need);
    }
    if (owned)
        free(bytes);
    return result(inst, s);
}

NB_EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                             fmi2FMUstate *state)
{
    ENTER("fmi2DeSerializeFMUstate");
    char why[NB_MSG];
    if (!state) {
        nb_layer_report(inst, NB_ERROR, "fmi2DeSerializeFMUstate refused: the FMUstate pointer is NULL");
        return fmi2Error;
    }
    if (!serializedState) {
        nb_layer_report(inst, NB_ERROR, "fmi2DeSerializeFMUstate refused: the byte array is NULL");
        return fmi2Error;
    }
    if (*state && find_state(inst, *state) < 0) {
        nb_layer_report(inst, NB_ERROR, "fmi2DeSerializeFMUstate refused: *FMUstate is neither NULL nor a state of "
                        "this instance (initialize it to NULL for a new state)");
        return fmi2Error;
    }
    if (NB_STATE_CHECK && nb_state_format_problem((const unsigned char *)serializedState, size, why, sizeof why)) {
        nb_layer_report(inst, NB_ERROR, "fmi2DeSerializeFMUstate refused: %s; the instance is unchanged", why);
        return fmi2Error;
    }
    return result(inst, fill_state(inst, "fmi2DeSerializeFMUstate", state, (const unsigned char *)serializedState,
                                   size));
}
