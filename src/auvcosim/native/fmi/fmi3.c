/*
 * FMI 3.0 Co-Simulation entry points of every FMU of this project, over the same instance, checks,
 * state format, registry and backends (ops.h) as fmi2.c. Value references are FMI 3.0's (fmu_table.c NB3_VARS: an array such as
 * the actuator's fin[4] is one value reference for several of the backend's scalars; the
 * independent variable time is read only). Model Exchange, Scheduled Execution, event mode,
 * clocks and the types the FMU has no variable of are refused with fmi3Error and a message.
 */
#ifdef _WIN32
#define __USE_MINGW_ANSI_STDIO 1
#endif
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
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

typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef void *fmi3FMUState;
typedef uint32_t fmi3ValueReference;
typedef double fmi3Float64;
typedef int32_t fmi3Int32;
typedef bool fmi3Boolean;
typedef const char *fmi3String;
typedef uint8_t fmi3Byte;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String);
typedef void (*fmi3IntermediateUpdateCallback)(fmi3InstanceEnvironment, fmi3Float64, fmi3Boolean, fmi3Boolean,
                                               fmi3Boolean, fmi3Boolean, fmi3Boolean *, fmi3Float64 *);

static void host_log3(nb_instance *inst, nb_status status, const char *category, const char *message)
{
    ((fmi3LogMessageCallback)inst->host_logger)(inst->host_env, (fmi3Status)status, category, message);
}

static nb_instance *live(fmi3Instance c, const char *fn)
{
    nb_instance *inst = c ? nb_registry_get(c) : NULL;
    if (!inst)
        fprintf(stderr, "%s: %s called with %s\n", NB_MODEL_IDENTIFIER, fn,
                c ? "an instance that is not a live instance of this FMU (freed?)" : "a NULL instance");
    return inst;
}

#define ENTER(fn)                                                                                                  \
    nb_instance *inst = live(c, fn);                                                                               \
    if (!inst)                                                                                                     \
        return fmi3Error;                                                                                          \
    if (inst->phase == NB_FATAL_PHASE) {                                                                           \
        nb_layer_report(inst, NB_FATAL, "%s refused: this instance returned fmi3Fatal earlier; only "              \
                        "fmi3FreeInstance is allowed", fn);                                                        \
        return fmi3Fatal;                                                                                          \
    }

NB_EXPORT const char *fmi3GetVersion(void) { return "3.0"; }

static void early(fmi3LogMessageCallback log, fmi3InstanceEnvironment env, const char *fmt, const char *a,
                  const char *b)
{
    char msg[2048];
    snprintf(msg, sizeof msg, fmt, a, b);
    if (log)
        log(env, fmi3Error, "logStatusError", msg);
    else
        fprintf(stderr, "%s: %s\n", NB_MODEL_IDENTIFIER, msg);
}

NB_EXPORT fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                                   fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                                   fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                                   const fmi3ValueReference requiredIntermediateVariables[],
                                                   size_t nRequiredIntermediateVariables,
                                                   fmi3InstanceEnvironment instanceEnvironment,
                                                   fmi3LogMessageCallback logMessage,
                                                   fmi3IntermediateUpdateCallback intermediateUpdate)
{
    char why[700];
    (void)earlyReturnAllowed, (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables, (void)intermediateUpdate;
    if (!instanceName || !*instanceName) {
        early(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation refused: the instance name is %s%s",
              instanceName ? "empty" : "NULL", "");
        return NULL;
    }
    if (NB3_NVR == 0 || !instantiationToken || strcmp(instantiationToken, NB_TOKEN) != 0) {
        early(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation refused: instantiation token '%.200s' "
              "given, this binary has '%s' (the modelDescription.xml the importer read does not belong to it)",
              instantiationToken ? instantiationToken : "NULL", NB_TOKEN);
        return NULL;
    }
    if (eventModeUsed) {
        early(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation refused: eventModeUsed = true, %s has no "
              "event mode (hasEventMode=\"false\")%s", NB_MODEL_IDENTIFIER, "");
        return NULL;
    }
    if (!resourcePath) {
        early(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation refused: the resource path is NULL; %s "
              "needs its resources folder%s", NB_MODEL_IDENTIFIER, "");
        return NULL;
    }
    char *folder = NULL;
    if (nb_check_resources(resourcePath, why, sizeof why, &folder) != 0) {
        early(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation refused: resource path '%.400s': %s",
              resourcePath, why);
        return NULL;
    }
    nb_instance *inst = nb_create(instanceName, 3);
    if (!inst) {
        free(folder);
        early(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation failed: out of memory%s%s", "", "");
        return NULL;
    }
    inst->log = host_log3;
    inst->log_raw = host_log3;
    inst->host_logger = (void (*)(void))logMessage;
    inst->host_env = instanceEnvironment;
    inst->logging_on = loggingOn ? 1 : 0;
    int rc = inst->ops->instantiate(inst, folder, visible ? 1 : 0, why, sizeof why);
    free(folder);
    void *handle = rc == NB_OK ? nb_registry_add(inst) : NULL;
    if (!handle) {
        nb_release(inst);
        early(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation failed: %s%s",
              rc == NB_OK ? "out of memory" : why, "");
        return NULL;
    }
    return (fmi3Instance)handle;
}

NB_EXPORT fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                                    fmi3String resourcePath, fmi3Boolean visible,
                                                    fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                                    fmi3LogMessageCallback logMessage)
{
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    early(logMessage, instanceEnvironment, "fmi3InstantiateModelExchange refused: %s implements FMI 3.0 "
          "Co-Simulation only%s", NB_MODEL_IDENTIFIER, "");
    return NULL;
}

NB_EXPORT fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                                         fmi3String resourcePath, fmi3Boolean visible,
                                                         fmi3Boolean loggingOn,
                                                         fmi3InstanceEnvironment instanceEnvironment,
                                                         fmi3LogMessageCallback logMessage, void *clockUpdate,
                                                         void *lockPreemption, void *unlockPreemption)
{
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    early(logMessage, instanceEnvironment, "fmi3InstantiateScheduledExecution refused: %s implements FMI 3.0 "
          "Co-Simulation only%s", NB_MODEL_IDENTIFIER, "");
    return NULL;
}

NB_EXPORT void fmi3FreeInstance(fmi3Instance c)
{
    if (!c)
        return;
    nb_instance *inst = nb_registry_remove(c);
    if (!inst) {
        fprintf(stderr, "%s: fmi3FreeInstance called with an instance that is not live (freed twice?)\n",
                NB_MODEL_IDENTIFIER);
        return;
    }
    nb_release(inst);
}

/* a backend's status as the call's: NB_FATAL makes the instance unusable */
static fmi3Status result(nb_instance *inst, int s)
{
    if (s == NB_FATAL)
        inst->phase = NB_FATAL_PHASE;
    return (fmi3Status)s;
}

static int known_category(const char *cat)
{
    for (size_t i = 0; NB_LOG_CATEGORIES[i]; i++)
        if (strcmp(NB_LOG_CATEGORIES[i], cat) == 0)
            return 1;
    return 0;
}

NB_EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                                         const fmi3String categories[])
{
    ENTER("fmi3SetDebugLogging");
    if (nCategories > 0 && !categories) {
        nb_layer_report(inst, NB_ERROR, "fmi3SetDebugLogging refused: nCategories = %zu with a NULL categories array",
                        nCategories);
        return fmi3Error;
    }
    for (size_t i = 0; i < nCategories; i++) {
        if (!categories[i] || !known_category(categories[i])) {
            nb_layer_report(inst, NB_ERROR, "fmi3SetDebugLogging refused: category '%.200s' is not one of this FMU's "
                            "log categories", categories[i] ? categories[i] : "NULL");
            return fmi3Error;
        }
    }
    if (nb_set_categories(inst, loggingOn, nCategories, categories) != 0) {
        nb_layer_report(inst, NB_ERROR, "fmi3SetDebugLogging failed: out of memory");
        return fmi3Error;
    }
    return fmi3OK;
}

NB_EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                                 fmi3Float64 startTime, fmi3Boolean stopTimeDefined,
                                                 fmi3Float64 stopTime)
{
    ENTER("fmi3EnterInitializationMode");
    if (!nb_require_phase(inst, "fmi3EnterInitializationMode", NB_P(NB_INSTANTIATED), "instantiated"))
        return fmi3Error;
    int s = inst->ops->setup(inst, startTime, stopTimeDefined ? 1 : 0, stopTime, toleranceDefined ? 1 : 0, tolerance);
    if (s <= NB_WARNING)
        s = inst->ops->enter_init(inst);
    if (s <= NB_WARNING) {
        inst->last_successful_time = startTime;
        inst->phase = NB_INIT_MODE;
    }
    return result(inst, s);
}

NB_EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    ENTER("fmi3ExitInitializationMode");
    if (!nb_require_phase(inst, "fmi3ExitInitializationMode", NB_P(NB_INIT_MODE),
                          "in initialization mode (after fmi3EnterInitializationMode)"))
        return fmi3Error;
    int s = inst->ops->exit_init(inst);
    if (s != NB_FATAL)
        inst->phase = NB_STEP_MODE;
    return result(inst, s);
}

NB_EXPORT fmi3Status fmi3EnterStepMode(fmi3Instance c)
{
    ENTER("fmi3EnterStepMode");
    nb_layer_report(inst, NB_ERROR, "fmi3EnterStepMode refused: %s has no event mode; it is in step mode after "
                    "fmi3ExitInitializationMode", NB_MODEL_IDENTIFIER);
    return fmi3Error;
}

NB_EXPORT fmi3Status fmi3Terminate(fmi3Instance c)
{
    ENTER("fmi3Terminate");
    if (!nb_require_phase(inst, "fmi3Terminate", NB_P(NB_INIT_MODE) | NB_P(NB_STEP_MODE),
                          "in initialization or step mode"))
        return fmi3Error;
    int s = inst->ops->terminate(inst);
    if (s <= NB_WARNING)
        inst->phase = NB_TERMINATED;
    return result(inst, s);
}

NB_EXPORT fmi3Status fmi3Reset(fmi3Instance c)
{
    ENTER("fmi3Reset");
    int s = inst->ops->reset(inst);
    if (s <= NB_WARNING) {
        inst->phase = NB_INSTANTIATED;
        inst->last_successful_time = 0.0;
        inst->wants_to_terminate = 0;
    }
    return result(inst, s);
}

/* ---------------------------------------------------------------- get / set */


/* The backend indices of the FMI 3.0 references (NB_TIME_SLOT for time) into *out (malloc'd when
 * more than `cap`); 1, or 0 after a message naming the first bad reference or a wrong nValues. */
static int expand(nb_instance *inst, const char *fn, const fmi3ValueReference vr[], size_t nvr, const void *values,
                  size_t nValues, int type, int set, unsigned *buf, size_t cap, unsigned **out)
{
    static const char *const tname[] = {"?", "Float64", "Int32", "Boolean", "String"};
    const nb_backend *be = inst->be;
    *out = buf;
    if ((nvr && !vr) || (nValues && !values)) {
        nb_layer_report(inst, NB_ERROR, "%s refused: nvr = %zu, nValues = %zu with a NULL %s array", fn, nvr, nValues,
                        !vr ? "value reference" : "value");
        return 0;
    }
    size_t total = 0;
    for (size_t i = 0; i < nvr; i++) {
        unsigned r = vr[i];
        if (r >= NB3_NVR) {
            nb_layer_report(inst, NB_ERROR, "%s refused: value reference %u is not a variable of %s (it has 0 to %u); "
                            "nothing was %s", fn, r, NB_MODEL_IDENTIFIER, NB3_NVR - 1, set ? "set" : "read");
            return 0;
        }
        const nb_fmi3_var *v = &NB3_VARS[r];
        int vtype = v->count ? be->vars[v->first].type : NB_REAL;
        const char *vname = v->count ? be->vars[v->first].name : "time";
        if (vtype != type) {
            nb_layer_report(inst, NB_ERROR, "%s refused: value reference %u is the %s variable '%s', not a %s variable; "
                            "nothing was %s", fn, r, tname[vtype], vname, tname[type], set ? "set" : "read");
            return 0;
        }
        if (set) {
            int kind = v->count ? be->vars[v->first].kind : NB_OUTPUT;
            if (inst->phase == NB_TERMINATED) {
                nb_layer_report(inst, NB_ERROR, "%s refused: the instance is terminated; nothing may be set (fmi3Reset "
                                "first)", fn);
                return 0;
            }
            if (!(kind == NB_INPUT || (kind == NB_PARAMETER && inst->phase != NB_STEP_MODE))) {
                nb_layer_report(inst, NB_ERROR, "%s refused: value reference %u (%s variable '%s') may not be set in "
                                "%s (FMI 3.0: %s); nothing was set", fn, r, tname[vtype], vname,
                                nb_phase_name[inst->phase], v->count == 0 ? "the independent variable is read only"
                                : inst->phase == NB_STEP_MODE ? "after initialization only inputs and tunable parameters"
                                                              : "only inputs and variables with a start value");
                return 0;
            }
        }
        total += v->count ? v->count : 1;
    }
    if (total != nValues) {
        nb_layer_report(inst, NB_ERROR, "%s refused: the %zu value references have %zu values, nValues = %zu; nothing "
                        "was %s", fn, nvr, total, nValues, set ? "set" : "read");
        return 0;
    }
    if (total > cap) {
        *out = (unsigned *)malloc(total * sizeof(unsigned));
        if (!*out) {
            nb_layer_report(inst, NB_ERROR, "%s failed: out of memory", fn);
            return 0;
        }
    }
    size_t k = 0;
    for (size_t i = 0; i < nvr; i++) {
        const nb_fmi3_var *v = &NB3_VARS[vr[i]];
        if (v->count == 0)
            (*out)[k++] = NB_TIME_SLOT;
        for (unsigned j = 0; j < v->count; j++)
            (*out)[k++] = v->first + j;
    }
    return 1;
}

/* the values of an FMI 3.0 call as the backends take them (double; int for Int32 and Boolean) */
static fmi3Status get_values(fmi3Instance c, const char *fn, const fmi3ValueReference vr[], size_t nvr, void *values,
                             size_t nValues, int type)
{
    ENTER(fn);
    unsigned buf[64], *idx;
    if (nvr == 0)
        return fmi3OK;
    if (!expand(inst, fn, vr, nvr, values, nValues, type, 0, buf, 64, &idx))
        return fmi3Error;
    int ibuf[64], *iv = ibuf;
    int s = NB_OK;
    if (type == NB_REAL) {
        s = inst->ops->get(inst, fn, type, vr, nvr, idx, nValues, values);
    } else if (nValues > 64 && !(iv = (int *)malloc(nValues * sizeof *iv))) {
        nb_layer_report(inst, NB_ERROR, "%s failed: out of memory", fn);
        s = NB_ERROR;
        iv = ibuf;
        memset(values, 0, nValues * (type == NB_INTEGER ? sizeof(fmi3Int32) : sizeof(fmi3Boolean)));
    } else {
        s = inst->ops->get(inst, fn, type, vr, nvr, idx, nValues, iv);
        for (size_t i = 0; i < nValues; i++) {
            if (type == NB_INTEGER)
                ((fmi3Int32 *)values)[i] = (fmi3Int32)iv[i];
            else
                ((fmi3Boolean *)values)[i] = iv[i] != 0;
        }
    }
    if (iv != ibuf)
        free(iv);
    if (idx != buf)
        free(idx);
    return result(inst, s);
}

static fmi3Status set_values(fmi3Instance c, const char *fn, const fmi3ValueReference vr[], size_t nvr,
                             const void *values, size_t nValues, int type)
{
    ENTER(fn);
    unsigned buf[64], *idx;
    if (nvr == 0)
        return fmi3OK;
    if (!expand(inst, fn, vr, nvr, values, nValues, type, 1, buf, 64, &idx))
        return fmi3Error;
    int ibuf[64], *iv = ibuf;
    int s;
    if (type == NB_REAL) {
        s = inst->ops->set(inst, fn, type, vr, nvr, idx, nValues, values);
    } else if (nValues > 64 && !(iv = (int *)malloc(nValues * sizeof *iv))) {
        nb_layer_report(inst, NB_ERROR, "%s failed: out of memory", fn);
        s = NB_ERROR;
        iv = ibuf;
    } else {
        for (size_t i = 0; i < nValues; i++)
            iv[i] = type == NB_INTEGER ? (int)((const fmi3Int32 *)values)[i] : ((const fmi3Boolean *)values)[i] ? 1 : 0;
        s = inst->ops->set(inst, fn, type, vr, nvr, idx, nValues, iv);
    }
    if (iv != ibuf)
        free(iv);
    if (idx != buf)
        free(idx);
    return result(inst, s);
}

NB_EXPORT fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                                    size_t nValues)
{
    return get_values(c, "fmi3GetFloat64", vr, nvr, values, nValues, NB_REAL);
}
NB_EXPORT fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                                  size_t nValues)
{
    return get_values(c, "fmi3GetInt32", vr, nvr, values, nValues, NB_INTEGER);
}
NB_EXPORT fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                                    size_t nValues)
{
    return get_values(c, "fmi3GetBoolean", vr, nvr, values, nValues, NB_BOOLEAN);
}
NB_EXPORT fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Float64 values[], size_t nValues)
{
    return set_values(c, "fmi3SetFloat64", vr, nvr, values, nValues, NB_REAL);
}
NB_EXPORT fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                                  size_t nValues)
{
    return set_values(c, "fmi3SetInt32", vr, nvr, values, nValues, NB_INTEGER);
}
NB_EXPORT fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Boolean values[], size_t nValues)
{
    return set_values(c, "fmi3SetBoolean", vr, nvr, values, nValues, NB_BOOLEAN);
}

/* every other get/set type, and the functions of interface types or features this FMU does not
 * have: refused (the first argument is the instance in each of them) */
#define REFUSE(FN, WHY)                                                                                            \
    NB_EXPORT fmi3Status FN(fmi3Instance c)                                                                        \
    {                                                                                                              \
        ENTER(#FN);                                                                                                \
        nb_layer_report(inst, NB_ERROR, "%s refused: %s %s", #FN, NB_MODEL_IDENTIFIER, WHY);                       \
        return fmi3Error;                                                                                          \
    }
#define NO_TYPE "has no variable of this type"
REFUSE(fmi3GetFloat32, NO_TYPE)
REFUSE(fmi3GetInt8, NO_TYPE)
REFUSE(fmi3GetUInt8, NO_TYPE)
REFUSE(fmi3GetInt16, NO_TYPE)
REFUSE(fmi3GetUInt16, NO_TYPE)
REFUSE(fmi3GetUInt32, NO_TYPE)
REFUSE(fmi3GetInt64, NO_TYPE)
REFUSE(fmi3GetUInt64, NO_TYPE)
REFUSE(fmi3GetString, NO_TYPE)
REFUSE(fmi3GetBinary, NO_TYPE)
REFUSE(fmi3GetClock, "has no clock")
REFUSE(fmi3SetFloat32, NO_TYPE)
REFUSE(fmi3SetInt8, NO_TYPE)
REFUSE(fmi3SetUInt8, NO_TYPE)
REFUSE(fmi3SetInt16, NO_TYPE)
REFUSE(fmi3SetUInt16, NO_TYPE)
REFUSE(fmi3SetUInt32, NO_TYPE)
REFUSE(fmi3SetInt64, NO_TYPE)
REFUSE(fmi3SetUInt64, NO_TYPE)
REFUSE(fmi3SetString, NO_TYPE)
REFUSE(fmi3SetBinary, NO_TYPE)
REFUSE(fmi3SetClock, "has no clock")
REFUSE(fmi3GetNumberOfVariableDependencies, "does not provide dependencies at run time (see modelDescription.xml)")
REFUSE(fmi3GetVariableDependencies, "does not provide dependencies at run time (see modelDescription.xml)")
REFUSE(fmi3GetDirectionalDerivative, "does not provide directional derivatives")
REFUSE(fmi3GetAdjointDerivative, "does not provide adjoint derivatives")
REFUSE(fmi3EnterConfigurationMode, "has no structural parameters")
REFUSE(fmi3ExitConfigurationMode, "has no structural parameters")
REFUSE(fmi3GetIntervalDecimal, "has no clock")
REFUSE(fmi3GetIntervalFraction, "has no clock")
REFUSE(fmi3GetShiftDecimal, "has no clock")
REFUSE(fmi3GetShiftFraction, "has no clock")
REFUSE(fmi3SetIntervalDecimal, "has no clock")
REFUSE(fmi3SetIntervalFraction, "has no clock")
REFUSE(fmi3SetShiftDecimal, "has no clock")
REFUSE(fmi3SetShiftFraction, "has no clock")
REFUSE(fmi3EvaluateDiscreteStates, "has no event mode")
REFUSE(fmi3UpdateDiscreteStates, "has no event mode")
REFUSE(fmi3EnterEventMode, "has no event mode")
REFUSE(fmi3EnterContinuousTimeMode, "implements Co-Simulation only")
REFUSE(fmi3CompletedIntegratorStep, "implements Co-Simulation only")
REFUSE(fmi3SetTime, "implements Co-Simulation only")
REFUSE(fmi3SetContinuousStates, "implements Co-Simulation only")
REFUSE(fmi3GetContinuousStateDerivatives, "implements Co-Simulation only")
REFUSE(fmi3GetEventIndicators, "implements Co-Simulation only")
REFUSE(fmi3GetContinuousStates, "implements Co-Simulation only")
REFUSE(fmi3GetNominalsOfContinuousStates, "implements Co-Simulation only")
REFUSE(fmi3GetNumberOfEventIndicators, "implements Co-Simulation only")
REFUSE(fmi3GetNumberOfContinuousStates, "implements Co-Simulation only")
REFUSE(fmi3GetOutputDerivatives, "provides no output derivatives")
REFUSE(fmi3ActivateModelPartition, "implements Co-Simulation only")

/* ---------------------------------------------------------------- step */

NB_EXPORT fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint,
                                fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                                fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    ENTER("fmi3DoStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    if (inst->phase != NB_STEP_MODE) {
        nb_layer_report(inst, NB_ERROR, "fmi3DoStep refused: the instance is in %s; it must be initialized "
                        "(fmi3ExitInitializationMode) and not terminated", nb_phase_name[inst->phase]);
        return fmi3Error;
    }
    int s = inst->ops->do_step(inst, currentCommunicationPoint, communicationStepSize);
    if (s <= NB_WARNING)
        inst->last_successful_time = currentCommunicationPoint + communicationStepSize;
    if (eventHandlingNeeded)
        *eventHandlingNeeded = false;
    if (terminateSimulation)
        *terminateSimulation = s == NB_DISCARD;
    if (earlyReturn)
        *earlyReturn = false;
    if (lastSuccessfulTime)
        *lastSuccessfulTime = inst->last_successful_time;
    return result(inst, s);
}

/* ---------------------------------------------------------------- FMU states */

static long find_state(const nb_instance *inst, const void *s)
{
    for (size_t i = 0; i < inst->nstates; i++)
        if ((const void *)inst->states[i] == s)
            return (long)i;
    return -1;
}

static void drop_state(nb_instance *inst, long i)
{
    inst->ops->state_free(inst, inst->states[i]);
    free(inst->states[i]);
    inst->states[i] = inst->states[--inst->nstates];
}

/* *state (in place when it is one of ours, else a new state) from the instance or from bytes */
static int fill_state(nb_instance *inst, const char *fn, fmi3FMUState *state, const unsigned char *bytes, size_t size)
{
    long old = *state ? find_state(inst, *state) : -1;
    nb_saved *target = old >= 0 ? inst->states[old] : NULL;
    if (!target) {
        if (inst->nstates == inst->cap_states) {
            size_t cap = inst->cap_states ? 2 * inst->cap_states : 8;
            nb_saved **n = (nb_saved **)realloc(inst->states, cap * sizeof *n);
            if (!n) {
                nb_layer_report(inst, NB_ERROR, "%s failed: out of memory", fn);
                return NB_ERROR;
            }
            inst->states = n;
            inst->cap_states = cap;
        }
        if (!(target = (nb_saved *)calloc(1, sizeof *target))) {
            nb_layer_report(inst, NB_ERROR, "%s failed: out of memory", fn);
            return NB_ERROR;
        }
        inst->states[inst->nstates++] = target;
    }
    int s = bytes ? inst->ops->state_from_bytes(inst, fn, bytes, size, target) : inst->ops->state_get(inst, fn, target);
    if (s > NB_WARNING && old < 0) {
        drop_state(inst, (long)inst->nstates - 1);
        return s;
    }
    if (s <= NB_WARNING)
        *state = (fmi3FMUState)target;
    return s;
}

static long known(nb_instance *inst, const char *fn, fmi3FMUState s)
{
    long i = s ? find_state(inst, s) : -1;
    if (i < 0)
        nb_layer_report(inst, NB_ERROR, "%s refused: the FMU state is %s", fn,
                        s ? "not one this instance created (or it was freed)" : "NULL");
    return i;
}

NB_EXPORT fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state)
{
    ENTER("fmi3GetFMUState");
    if (!state || (*state && find_state(inst, *state) < 0)) {
        nb_layer_report(inst, NB_ERROR, "fmi3GetFMUState refused: %s", !state ? "the FMUState pointer is NULL"
                        : "*FMUState is neither NULL nor a state of this instance");
        return fmi3Error;
    }
    return result(inst, fill_state(inst, "fmi3GetFMUState", state, NULL, 0));
}

NB_EXPORT fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state)
{
    ENTER("fmi3SetFMUState");
    long i = known(inst, "fmi3SetFMUState", state);
    if (i < 0)
        return fmi3Error;
    return result(inst, inst->ops->state_set(inst, "fmi3SetFMUState", inst->states[i]));
}

NB_EXPORT fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state)
{
    ENTER("fmi3FreeFMUState");
    if (!state || !*state)
        return fmi3OK;
    long i = known(inst, "fmi3FreeFMUState", *state);
    if (i < 0)
        return fmi3Error;
    drop_state(inst, i);
    *state = NULL;
    return fmi3OK;
}

NB_EXPORT fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size)
{
    ENTER("fmi3SerializedFMUStateSize");
    long i = known(inst, "fmi3SerializedFMUStateSize", state);
    if (i < 0)
        return fmi3Error;
    if (!size) {
        nb_layer_report(inst, NB_ERROR, "fmi3SerializedFMUStateSize refused: the size pointer is NULL");
        return fmi3Error;
    }
    unsigned char *bytes;
    int owned;
    int s = inst->ops->state_bytes(inst, "fmi3SerializedFMUStateSize", inst->states[i], &bytes, size, &owned);
    if (s <= NB_WARNING && owned)
        free(bytes);
    return result(inst, s);
}

NB_EXPORT fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte serializedState[], size_t size)
{
    ENTER("fmi3SerializeFMUState");
    long i = known(inst, "fmi3SerializeFMUState", state);
    if (i < 0)
        return fmi3Error;
    if (!serializedState) {
        nb_layer_report(inst, NB_ERROR, "fmi3SerializeFMUState refused: the array is NULL");
        return fmi3Error;
    }
    unsigned char *bytes;
    size_t need;
    int owned;
    int s = inst->ops->state_bytes(inst, "fmi3SerializeFMUState", inst->states[i], &bytes, &need, &owned);
    if (s > NB_WARNING)
        return result(inst, s);
    if (size < need) {
        nb_layer_report(inst, NB_ERROR, "fmi3SerializeFMUState refused: the array is smaller than "
                        "fmi3SerializedFMUStateSize (%zu bytes, %zu needed)", size, need);
        s = NB_ERROR;
    } else {
        memcpy(serializedState, bytes, need);
    }
    if (owned)
        free(bytes);
    return result(inst, s);
}

NB_EXPORT fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                             fmi3FMUState *state)
{
    ENTER("fmi3DeserializeFMUState");
    char why[NB_MSG];
    if (!state || !serializedState || (*state && find_state(inst, *state) < 0)) {
        nb_layer_report(inst, NB_ERROR, "fmi3DeserializeFMUState refused: %s", !state ? "the FMUState pointer is NULL"
                        : !serializedState ? "the byte array is NULL"
                                           : "*FMUState is neither NULL nor a state of this instance");
        return fmi3Error;
    }
    if (NB_STATE_CHECK && nb_state_format_problem(serializedState, size, why, sizeof why)) {
        nb_layer_report(inst, NB_ERROR, "fmi3DeserializeFMUState refused: %s; the instance is unchanged", why);
        return fmi3Error;
    }
    return result(inst, fill_state(inst, "fmi3DeserializeFMUState", state, serializedState, size));
}
