/* A small native FMI 3.0 Co-Simulation FMU for the master's tests: arrays and several types.
 *
 *   vr 0  time  Float64    independent
 *   vr 1  k     Float64    parameter  gain, start 2
 *   vr 2  u     Float64    input      start 0
 *   vr 3  y     Float64[3] output     y[i] = k*u*(i+1)            (feedthrough from u)
 *   vr 4  v     Float64[3] input      start 0.5 0 0
 *   vr 5  s     Float64    output     v[0] + v[1] + v[2]          (feedthrough from v)
 *   vr 6  n     Int32      output     doStep calls so far
 *   vr 7  b     Boolean    input      start false
 *   vr 8  nb    Boolean    output     not b                       (feedthrough from b)
 *   vr 9  z     Float32    output     (float)(k*u)                (feedthrough from u)
 *   vr 10 x     Float64    output     x(t+h) = x(t) + h*u         (no feedthrough)
 *
 * The FMI 3.0 types and signatures of the functions used are declared here from the FMI 3.0
 * specification (section 2.2 and 4.2): getters and setters take nValues after the values, fmi3DoStep
 * returns its flags through pointers, the log callback has no instance name. FMI 3.0 requires every
 * API function to be exported; those this FMU does not support return fmi3Error (their arguments are
 * not used, so they are declared without them).
 */
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef unsigned int fmi3ValueReference;
typedef double fmi3Float64;
typedef float fmi3Float32;
typedef int32_t fmi3Int32;
typedef bool fmi3Boolean;
typedef const char *fmi3String;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String);
typedef void (*fmi3IntermediateUpdateCallback)(fmi3InstanceEnvironment, fmi3Float64, fmi3Boolean, fmi3Boolean,
                                               fmi3Boolean, fmi3Boolean, fmi3Boolean *, fmi3Float64 *);

#define EXPORT __attribute__((visibility("default")))

typedef struct {
    double t, k, u, y[3], v[3], x;
    int n;
    bool b;
    fmi3LogMessageCallback log;
    fmi3InstanceEnvironment env;
} Model;

static void reset_model(Model *m) {
    m->t = 0.0;
    m->k = 2.0;
    m->u = 0.0;
    m->v[0] = 0.5;
    m->v[1] = 0.0;
    m->v[2] = 0.0;
    m->x = 0.0;
    m->n = 0;
    m->b = false;
}

EXPORT const char *fmi3GetVersion(void) { return "3.0"; }

EXPORT fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources,
                                                fmi3Boolean visible, fmi3Boolean loggingOn,
                                                fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                                const fmi3ValueReference required[], size_t nRequired,
                                                fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                                fmi3IntermediateUpdateCallback update) {
    (void)name; (void)resources; (void)visible; (void)loggingOn; (void)required; (void)nRequired; (void)update;
    if (token == NULL || strcmp(token, TOKEN) != 0 || eventModeUsed || earlyReturnAllowed) {
        if (log) log(env, fmi3Error, "error", "native FMI 3.0 FMU: wrong instantiation token or mode");
        return NULL;
    }
    Model *m = calloc(1, sizeof *m);
    if (!m) return NULL;
    m->log = log;
    m->env = env;
    reset_model(m);
    return m;
}

EXPORT void fmi3FreeInstance(fmi3Instance c) { free(c); }
EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolDefined, fmi3Float64 tol,
                                              fmi3Float64 start, fmi3Boolean stopDefined, fmi3Float64 stop) {
    Model *m = c;
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    m->t = start;
    if (m->log) m->log(m->env, fmi3OK, "log", "native FMI 3.0 FMU: initialization mode");
    return fmi3OK;
}
EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { (void)c; return fmi3OK; }
EXPORT fmi3Status fmi3Terminate(fmi3Instance c) { (void)c; return fmi3OK; }
EXPORT fmi3Status fmi3Reset(fmi3Instance c) { reset_model(c); return fmi3OK; }
EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String cat[]) {
    (void)c; (void)on; (void)n; (void)cat;
    return fmi3OK;
}

EXPORT fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 v[],
                                 size_t nValues) {
    Model *m = c;
    size_t j = 0;
    for (size_t i = 0; i < nvr; i++) {
        size_t size = (vr[i] == 3 || vr[i] == 4) ? 3 : 1;
        if (j + size > nValues) return fmi3Error;
        switch (vr[i]) {
        case 0: v[j] = m->t; break;
        case 1: v[j] = m->k; break;
        case 2: v[j] = m->u; break;
        case 3: for (int e = 0; e < 3; e++) v[j + e] = m->k * m->u * (e + 1); break;
        case 4: for (int e = 0; e < 3; e++) v[j + e] = m->v[e]; break;
        case 5: v[j] = m->v[0] + m->v[1] + m->v[2]; break;
        case 10: v[j] = m->x; break;
        default: return fmi3Error;
        }
        j += size;
    }
    return j == nValues ? fmi3OK : fmi3Error;
}
EXPORT fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 v[],
                                 size_t nValues) {
    Model *m = c;
    size_t j = 0;
    for (size_t i = 0; i < nvr; i++) {
        size_t size = vr[i] == 4 ? 3 : 1;
        if (j + size > nValues) return fmi3Error;
        switch (vr[i]) {
        case 1: m->k = v[j]; break;
        case 2: m->u = v[j]; break;
        case 4: for (int e = 0; e < 3; e++) m->v[e] = v[j + e]; break;
        default: return fmi3Error;
        }
        j += size;
    }
    return j == nValues ? fmi3OK : fmi3Error;
}
EXPORT fmi3Status fmi3GetFloat32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float32 v[],
                                 size_t nValues) {
    Model *m = c;
    if (nvr != nValues) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] != 9) return fmi3Error;
        v[i] = (float)(m->k * m->u);
    }
    return fmi3OK;
}
EXPORT fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 v[],
                               size_t nValues) {
    Model *m = c;
    if (nvr != nValues) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] != 6) return fmi3Error;
        v[i] = m->n;
    }
    return fmi3OK;
}
EXPORT fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean v[],
                                 size_t nValues) {
    Model *m = c;
    if (nvr != nValues) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == 7) v[i] = m->b;
        else if (vr[i] == 8) v[i] = !m->b;
        else return fmi3Error;
    }
    return fmi3OK;
}
EXPORT fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Boolean v[],
                                 size_t nValues) {
    Model *m = c;
    if (nvr != nValues) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] != 7) return fmi3Error;
        m->b = v[i];
    }
    return fmi3OK;
}

EXPORT fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetPrior,
                             fmi3Boolean *eventNeeded, fmi3Boolean *terminate, fmi3Boolean *earlyReturn,
                             fmi3Float64 *lastTime) {
    Model *m = c;
    (void)noSetPrior;
    m->x += h * m->u;
    m->n += 1;
    m->t = t + h;
    *eventNeeded = false;
    *terminate = false;
    *earlyReturn = false;
    *lastTime = t + h;
    return fmi3OK;
}

/* The rest of the FMI 3.0 API: not supported by this FMU. */
#define UNSUPPORTED(name) \
    EXPORT fmi3Status name(void) { return fmi3Error; }
UNSUPPORTED(fmi3ActivateModelPartition)
UNSUPPORTED(fmi3CompletedIntegratorStep)
UNSUPPORTED(fmi3DeserializeFMUState)
UNSUPPORTED(fmi3EnterConfigurationMode)
UNSUPPORTED(fmi3EnterContinuousTimeMode)
UNSUPPORTED(fmi3EnterEventMode)
UNSUPPORTED(fmi3EnterStepMode)
UNSUPPORTED(fmi3EvaluateDiscreteStates)
UNSUPPORTED(fmi3ExitConfigurationMode)
UNSUPPORTED(fmi3FreeFMUState)
UNSUPPORTED(fmi3GetAdjointDerivative)
UNSUPPORTED(fmi3GetBinary)
UNSUPPORTED(fmi3GetClock)
UNSUPPORTED(fmi3GetContinuousStateDerivatives)
UNSUPPORTED(fmi3GetContinuousStates)
UNSUPPORTED(fmi3GetDirectionalDerivative)
UNSUPPORTED(fmi3GetEventIndicators)
UNSUPPORTED(fmi3GetFMUState)
UNSUPPORTED(fmi3GetInt16)
UNSUPPORTED(fmi3GetInt64)
UNSUPPORTED(fmi3GetInt8)
UNSUPPORTED(fmi3GetIntervalDecimal)
UNSUPPORTED(fmi3GetIntervalFraction)
UNSUPPORTED(fmi3GetNominalsOfContinuousStates)
UNSUPPORTED(fmi3GetNumberOfContinuousStates)
UNSUPPORTED(fmi3GetNumberOfEventIndicators)
UNSUPPORTED(fmi3GetNumberOfVariableDependencies)
UNSUPPORTED(fmi3GetOutputDerivatives)
UNSUPPORTED(fmi3GetShiftDecimal)
UNSUPPORTED(fmi3GetShiftFraction)
UNSUPPORTED(fmi3GetString)
UNSUPPORTED(fmi3GetUInt16)
UNSUPPORTED(fmi3GetUInt32)
UNSUPPORTED(fmi3GetUInt64)
UNSUPPORTED(fmi3GetUInt8)
UNSUPPORTED(fmi3GetVariableDependencies)
UNSUPPORTED(fmi3SerializeFMUState)
UNSUPPORTED(fmi3SerializedFMUStateSize)
UNSUPPORTED(fmi3SetBinary)
UNSUPPORTED(fmi3SetClock)
UNSUPPORTED(fmi3SetContinuousStates)
UNSUPPORTED(fmi3SetFMUState)
UNSUPPORTED(fmi3SetFloat32)
UNSUPPORTED(fmi3SetInt16)
UNSUPPORTED(fmi3SetInt32)
UNSUPPORTED(fmi3SetInt64)
UNSUPPORTED(fmi3SetInt8)
UNSUPPORTED(fmi3SetIntervalDecimal)
UNSUPPORTED(fmi3SetIntervalFraction)
UNSUPPORTED(fmi3SetShiftDecimal)
UNSUPPORTED(fmi3SetShiftFraction)
UNSUPPORTED(fmi3SetString)
UNSUPPORTED(fmi3SetTime)
UNSUPPORTED(fmi3SetUInt16)
UNSUPPORTED(fmi3SetUInt32)
UNSUPPORTED(fmi3SetUInt64)
UNSUPPORTED(fmi3SetUInt8)
UNSUPPORTED(fmi3UpdateDiscreteStates)
EXPORT void *fmi3InstantiateModelExchange(void) { return NULL; }
EXPORT void *fmi3InstantiateScheduledExecution(void) { return NULL; }
