/* A small native FMI 2.0 Co-Simulation FMU for the master's tests (no Python inside).
 *
 * Model: gain and integrator.
 *   vr 0  k          parameter Real     gain, start 1
 *   vr 1  x0         parameter Real     initial state, start 0
 *   vr 2  u          input     Real     start 0
 *   vr 3  y          output    Real     y = k*u + u2   (direct feedthrough from u and u2)
 *   vr 4  x          output    Real     x(t+h) = x(t) + h*u, x(t0) = x0 (no feedthrough)
 *   vr 5  thread_log parameter Integer  1: every doStep logs from a thread of its own, then joins it
 *   vr 6  sleep_ms   parameter Integer  every doStep sleeps this long [ms] (a slow or hanging FMU)
 *   vr 7  fail_at    parameter Real     doStep returns fmi2Error once t >= fail_at, start 1e300
 *   vr 8  steps      output    Integer  doStep calls so far
 *   vr 9  abort_at   parameter Real     doStep calls abort() once t >= abort_at (a crashing FMU), start 1e300
 *   vr 10 hang_at    parameter Real     doStep sleeps for ever once t >= hang_at (a hung FMU), start 1e300
 *   vr 11 u2         input     Real     second input, added to y, start 0
 *   vr 12 warn_at    parameter Real     doStep logs a warning and returns fmi2Warning once t >= warn_at, start 1e300
 *   vr 13 fail_status parameter Integer the status doStep returns at fail_at (2 Discard, 3 Error, 4 Fatal), start 3
 *   vr 14 get_fail_at parameter Real    fmi2GetReal logs and returns fmi2Error once a step has ended at t >= get_fail_at,
 *                                       start 1e300
 *
 * The FMI types are declared here from the standard's specification (FMI 2.0, section 2.1.2).
 */
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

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

#define EXPORT __attribute__((visibility("default")))
#define NREAL 15

typedef struct {
    double r[NREAL];
    int thread_log, sleep_ms, steps, fail_status;
    double t; /* the end of the last step */
    fmi2CallbackFunctions cb;
    char name[128];
} Model;

static void logmsg(Model *m, fmi2Status s, const char *msg) {
    /* the message is the format itself (it holds no %): ctypes hosts cannot receive printf arguments */
    if (m->cb.logger) m->cb.logger(m->cb.componentEnvironment, m->name, s, "log", msg);
}

static void *thread_main(void *arg) {
    logmsg((Model *)arg, fmi2OK, "hello from a thread of the native FMU");
    return NULL;
}

static void reset_model(Model *m) {
    memset(m->r, 0, sizeof m->r);
    m->r[0] = 1.0;
    m->r[7] = 1e300;
    m->r[9] = 1e300;
    m->r[10] = 1e300;
    m->r[12] = 1e300;
    m->r[14] = 1e300;
    m->t = 0.0;
    m->fail_status = 3;
    m->thread_log = 0;
    m->sleep_ms = 0;
    m->steps = 0;
}

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                                     const fmi2CallbackFunctions *f, fmi2Boolean visible, fmi2Boolean logging) {
    (void)res; (void)visible; (void)logging;
    if (type != fmi2CoSimulation || f == NULL || guid == NULL || strcmp(guid, GUID) != 0) return NULL;
    Model *m = calloc(1, sizeof *m);
    if (!m) return NULL;
    m->cb = *f;
    snprintf(m->name, sizeof m->name, "%s", name ? name : "native");
    reset_model(m);
    return m;
}

EXPORT void fmi2FreeInstance(fmi2Component c) { free(c); }
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat;
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd,
                                      fmi2Real stop) {
    (void)td; (void)tol; (void)sd; (void)stop;
    ((Model *)c)->t = t0;
    return fmi2OK;
}
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Model *m = c;
    m->r[4] = m->r[1];
    return fmi2OK;
}
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
EXPORT fmi2Status fmi2Reset(fmi2Component c) { reset_model(c); return fmi2OK; }

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Model *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NREAL || vr[i] == 5 || vr[i] == 6 || vr[i] == 8 || vr[i] == 13) return fmi2Error;
        if (m->steps > 0 && m->t >= m->r[14]) {
            logmsg(m, fmi2Error, "native FMU: fmi2GetReal failing as asked (t >= get_fail_at)");
            return fmi2Error;
        }
        v[i] = vr[i] == 3 ? m->r[0] * m->r[2] + m->r[11] : m->r[vr[i]];
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Model *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NREAL || vr[i] == 3 || vr[i] == 4 || vr[i] == 5 || vr[i] == 6 || vr[i] == 8 || vr[i] == 13)
            return fmi2Error;
        m->r[vr[i]] = v[i];
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Model *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 5) v[i] = m->thread_log;
        else if (vr[i] == 6) v[i] = m->sleep_ms;
        else if (vr[i] == 8) v[i] = m->steps;
        else if (vr[i] == 13) v[i] = m->fail_status;
        else return fmi2Error;
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Model *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 5) m->thread_log = v[i];
        else if (vr[i] == 6) m->sleep_ms = v[i];
        else if (vr[i] == 13 && v[i] >= 2 && v[i] <= 4) m->fail_status = v[i];
        else return fmi2Error;
    }
    return fmi2OK;
}
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmi2Error : fmi2OK;
}
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmi2Error : fmi2OK;
}
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmi2Error : fmi2OK;
}
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmi2Error : fmi2OK;
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean flag) {
    (void)flag;
    Model *m = c;
    if (t >= m->r[7]) {
        logmsg(m, (fmi2Status)m->fail_status, "native FMU: failing as asked (t >= fail_at)");
        return (fmi2Status)m->fail_status;
    }
    if (t >= m->r[9]) {
        logmsg(m, fmi2Error, "native FMU: calling abort() as asked (t >= abort_at)");
        abort();
    }
    if (t >= m->r[10]) {
        logmsg(m, fmi2Warning, "native FMU: hanging as asked (t >= hang_at)");
        for (;;) {
            struct timespec ts = {3600, 0};
            nanosleep(&ts, NULL);
        }
    }
    if (m->sleep_ms > 0) {
        struct timespec ts = {m->sleep_ms / 1000, (long)(m->sleep_ms % 1000) * 1000000L};
        nanosleep(&ts, NULL);
    }
    if (m->thread_log) {
        pthread_t th;
        if (pthread_create(&th, NULL, thread_main, m) != 0) return fmi2Error;
        pthread_join(th, NULL);
    }
    m->r[4] += h * m->r[2];
    m->steps += 1;
    m->t = t + h;
    if (t >= m->r[12]) {
        logmsg(m, fmi2Warning, "native FMU: a warning as asked (t >= warn_at)");
        return fmi2Warning;
    }
    return fmi2OK;
}

/* Not supported by this FMU (declared false in its model description). */
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)c; (void)s; return fmi2Error; }
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    (void)c; (void)s; (void)n;
    return fmi2Error;
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    (void)c; (void)s; (void)b; (void)n;
    return fmi2Error;
}
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    (void)c; (void)b; (void)n; (void)s;
    return fmi2Error;
}
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference a[], size_t na,
                                               const fmi2ValueReference b[], size_t nb, const fmi2Real d[],
                                               fmi2Real r[]) {
    (void)c; (void)a; (void)na; (void)b; (void)nb; (void)d; (void)r;
    return fmi2Error;
}
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                              const fmi2Integer o[], const fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v;
    return fmi2Error;
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                               const fmi2Integer o[], fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v;
    return fmi2Error;
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    (void)c; (void)k; (void)v;
    return fmi2Error;
}
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    (void)c; (void)k; (void)v;
    return fmi2Error;
}
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) {
    (void)c; (void)k; (void)v;
    return fmi2Error;
}
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    (void)c; (void)k; (void)v;
    return fmi2Error;
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    (void)c; (void)k; (void)v;
    return fmi2Error;
}
