/* A small native FMI 1.0 Co-Simulation FMU for the master's tests.
 *
 * Model: gain, integrator, boolean negation, step counter (FMI 1.0 value references are per type):
 *   Real    vr 0  k      parameter  gain, start 1
 *   Real    vr 1  u      input      start 0
 *   Real    vr 2  y      output     y = k*u
 *   Real    vr 3  x      output     x(t+h) = x(t) + h*u, x(t0) = 0
 *   Boolean vr 0  flag   input      start false
 *   Boolean vr 1  nflag  output     not flag
 *   Integer vr 0  n      output     doStep calls so far
 *
 * The FMI 1.0 types and the Co-Simulation function signatures are declared here from the FMI 1.0
 * for Co-Simulation specification (section 3.3): fmiBoolean is a char, the callback structure is
 * passed by value to fmiInstantiateSlave, every function carries the modelIdentifier prefix.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmiComponent;
typedef unsigned int fmiValueReference;
typedef double fmiReal;
typedef int fmiInteger;
typedef char fmiBoolean;
typedef const char *fmiString;
typedef enum { fmiOK, fmiWarning, fmiDiscard, fmiError, fmiFatal, fmiPending } fmiStatus;
typedef enum { fmiDoStepStatus, fmiPendingStatus, fmiLastSuccessfulTime } fmiStatusKind;
typedef void (*fmiCallbackLogger)(fmiComponent, fmiString, fmiStatus, fmiString, fmiString, ...);
typedef struct {
    fmiCallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmiComponent, fmiStatus);
} fmiCallbackFunctions;

#define EXPORT __attribute__((visibility("default")))
#define CAT(a, b) a##b
#define XCAT(a, b) CAT(a, b)
#define F(name) XCAT(MODEL_IDENTIFIER, XCAT(_, name))

typedef struct {
    double r[4];
    int flag, n;
    fmiCallbackFunctions cb;
    char name[128];
} Model;

static void reset_model(Model *m) {
    memset(m->r, 0, sizeof m->r);
    m->r[0] = 1.0;
    m->flag = 0;
    m->n = 0;
}

EXPORT const char *F(fmiGetTypesPlatform)(void) { return "standard32"; }
EXPORT const char *F(fmiGetVersion)(void) { return "1.0"; }

EXPORT fmiComponent F(fmiInstantiateSlave)(fmiString name, fmiString guid, fmiString location, fmiString mime,
                                           fmiReal timeout, fmiBoolean visible, fmiBoolean interactive,
                                           fmiCallbackFunctions functions, fmiBoolean loggingOn) {
    (void)location; (void)mime; (void)timeout; (void)visible; (void)interactive; (void)loggingOn;
    if (guid == NULL || strcmp(guid, GUID) != 0) {
        if (functions.logger) functions.logger(NULL, name, fmiError, "error", "native FMI 1.0 FMU: wrong GUID");
        return NULL;
    }
    Model *m = calloc(1, sizeof *m);
    if (!m) return NULL;
    m->cb = functions;
    snprintf(m->name, sizeof m->name, "%s", name ? name : "native1");
    reset_model(m);
    return m;
}

EXPORT fmiStatus F(fmiInitializeSlave)(fmiComponent c, fmiReal tStart, fmiBoolean stopDefined, fmiReal tStop) {
    Model *m = c;
    (void)tStart; (void)stopDefined; (void)tStop;
    m->r[3] = 0.0;
    if (m->cb.logger) m->cb.logger(m, m->name, fmiOK, "log", "native FMI 1.0 FMU: initialized");
    return fmiOK;
}
EXPORT fmiStatus F(fmiTerminateSlave)(fmiComponent c) { (void)c; return fmiOK; }
EXPORT fmiStatus F(fmiResetSlave)(fmiComponent c) { reset_model(c); return fmiOK; }
EXPORT void F(fmiFreeSlaveInstance)(fmiComponent c) { free(c); }
EXPORT fmiStatus F(fmiSetDebugLogging)(fmiComponent c, fmiBoolean on) { (void)c; (void)on; return fmiOK; }

EXPORT fmiStatus F(fmiSetReal)(fmiComponent c, const fmiValueReference vr[], size_t n, const fmiReal v[]) {
    Model *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] > 1) return fmiError; /* only k and u can be set */
        m->r[vr[i]] = v[i];
    }
    return fmiOK;
}
EXPORT fmiStatus F(fmiGetReal)(fmiComponent c, const fmiValueReference vr[], size_t n, fmiReal v[]) {
    Model *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] > 3) return fmiError;
        v[i] = vr[i] == 2 ? m->r[0] * m->r[1] : m->r[vr[i]];
    }
    return fmiOK;
}
EXPORT fmiStatus F(fmiSetInteger)(fmiComponent c, const fmiValueReference vr[], size_t n, const fmiInteger v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmiError : fmiOK;
}
EXPORT fmiStatus F(fmiGetInteger)(fmiComponent c, const fmiValueReference vr[], size_t n, fmiInteger v[]) {
    Model *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return fmiError;
        v[i] = m->n;
    }
    return fmiOK;
}
EXPORT fmiStatus F(fmiSetBoolean)(fmiComponent c, const fmiValueReference vr[], size_t n, const fmiBoolean v[]) {
    Model *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return fmiError;
        m->flag = v[i] != 0;
    }
    return fmiOK;
}
EXPORT fmiStatus F(fmiGetBoolean)(fmiComponent c, const fmiValueReference vr[], size_t n, fmiBoolean v[]) {
    Model *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] > 1) return fmiError;
        v[i] = (char)(vr[i] == 0 ? m->flag : !m->flag);
    }
    return fmiOK;
}
EXPORT fmiStatus F(fmiSetString)(fmiComponent c, const fmiValueReference vr[], size_t n, const fmiString v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmiError : fmiOK;
}
EXPORT fmiStatus F(fmiGetString)(fmiComponent c, const fmiValueReference vr[], size_t n, fmiString v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmiError : fmiOK;
}

EXPORT fmiStatus F(fmiDoStep)(fmiComponent c, fmiReal t, fmiReal h, fmiBoolean newStep) {
    Model *m = c;
    (void)t; (void)newStep;
    m->r[3] += h * m->r[1];
    m->n += 1;
    return fmiOK;
}

/* Not supported (declared false in the model description's capabilities). */
EXPORT fmiStatus F(fmiSetRealInputDerivatives)(fmiComponent c, const fmiValueReference vr[], size_t n,
                                               const fmiInteger o[], const fmiReal v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v;
    return fmiError;
}
EXPORT fmiStatus F(fmiGetRealOutputDerivatives)(fmiComponent c, const fmiValueReference vr[], size_t n,
                                                const fmiInteger o[], fmiReal v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v;
    return fmiError;
}
EXPORT fmiStatus F(fmiCancelStep)(fmiComponent c) { (void)c; return fmiError; }
EXPORT fmiStatus F(fmiGetStatus)(fmiComponent c, const fmiStatusKind s, fmiStatus *v) {
    (void)c; (void)s; (void)v;
    return fmiDiscard;
}
EXPORT fmiStatus F(fmiGetRealStatus)(fmiComponent c, const fmiStatusKind s, fmiReal *v) {
    (void)c; (void)s; (void)v;
    return fmiDiscard;
}
EXPORT fmiStatus F(fmiGetIntegerStatus)(fmiComponent c, const fmiStatusKind s, fmiInteger *v) {
    (void)c; (void)s; (void)v;
    return fmiDiscard;
}
EXPORT fmiStatus F(fmiGetBooleanStatus)(fmiComponent c, const fmiStatusKind s, fmiBoolean *v) {
    (void)c; (void)s; (void)v;
    return fmiDiscard;
}
EXPORT fmiStatus F(fmiGetStringStatus)(fmiComponent c, const fmiStatusKind s, fmiString *v) {
    (void)c; (void)s; (void)v;
    return fmiDiscard;
}
