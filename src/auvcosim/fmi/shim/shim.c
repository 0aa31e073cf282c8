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
 *     folder holding pythonfmu's slavemodule.txt, and this build's: SHIM_SLAVE_MODULE,
 *     SHIM_BUNDLE_SCRIPT);
 *   - every fmi2Get / fmi2Set of every type: each value reference against the model description's
 *     variables of that type (SHIM_VARS, generated at build time), NULL arrays, NULL strings, and
 *     for fmi2Set the FMI 2.0 rules on which variables may be set in which mode; a bad call
 *     fails with fmi2Error and a log message and nothing is forwarded (nothing changes);
 *   - fmi2DeSerializeFMUstate: the serialized-state format (magic, version, lengths, CRC-32,
 *     identity of the FMU build) before any byte reaches Python;
 *   - FMU states: only states this instance handed out are accepted;
 *   - lifecycle: NULL, freed, stale or made-up components (handles are registry tokens, never
 *     reused, looked up before anything is read: shim_registry.c), calls out of order, and every
 *     call after pythonfmu returned fmi2Fatal (pythonfmu has then already released the
 *     instance's Python objects: a further call, even fmi2FreeInstance, would release them again
 *     and corrupt the interpreter), all answered here without calling into Python;
 *   - the model's own refusals, which pythonfmu answers fmi2OK: a call during which the model
 *     logged an error answers fmi2Error (decided(), shim_internal.h).
 *
 * pythonfmu can report only fmi2OK or (when a Python exception escapes) fmi2Fatal, so these
 * refusals could not come from the FMU's Python code. The layer also keeps freed pythonfmu
 * instances for reuse through pythonfmu's fmi2Reset (pythonfmu leaks memory and grows sys.path on
 * every fmi2Instantiate), keeps the logging switches and the status queries itself, stays loaded
 * while an instance lives (a host may unload and reload it meanwhile), may be called for
 * different instances from different threads, and at exit finalizes pythonfmu before pythonfmu's
 * own static destructors run (pythonfmu 0.7.0's exit handler otherwise reads its freed
 * interpreter state). See docs/interop.md.
 *
 * On Linux, fmi2DoStep and the Real/Integer/Boolean gets and input sets of an instance whose
 * Python object is an auvcosim ModelSlave are served past pythonfmu's C++ wrapper through the
 * CPython stable ABI, found at run time (see shim_fast.c; AUVCOSIM_SHIM_FAST=0 forwards
 * everything); every check above applies to them alike.
 *
 * Standard C plus dlfcn/pthreads (Linux) or the Win32 API; the library links no libpython. The
 * per-FMU data (GUID, identity, variable table) comes from a generated model.c linked with the
 * layer's files (shim_internal.h lists them); this one holds the FMI entry points.
 */

#include "shim_internal.h"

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

/* ---------------------------------------------------------------- instantiate / free */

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

    shim_instance *inst = pool_take(instanceName, resources, visible ? 1 : 0);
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
               "be registered", REG_LIMIT, SHIM_MODEL_IDENTIFIER);
        inner.FreeInstance(inst->inner);
        release_struct(inst);
        return NULL;
    }
    inst->pin = pin_self();
    return (fmi2Component)inst->token;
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
    if (pool_keep(inst))
        return pin;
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

/* ---------------------------------------------------------------- logging, setup, modes */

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
