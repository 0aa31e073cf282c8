/*
 * A minimal FMI 2.0 Co-Simulation host in C (tests/test_c_host.py compiles and runs it).
 *
 *   c_host LIBRARY GUID RESOURCE_URI STEPS STEP_SIZE INPUT_VR OUTPUT_VRS PARAMS
 *
 * OUTPUT_VRS: comma-separated value references of Real outputs; PARAMS: comma-separated
 * vr=value Real parameters set in initialization mode ("-" for none). dlopens the FMU's binary,
 * instantiates it, sets the parameters, steps STEPS times with the input 0.02 sin(0.3 k) and
 * prints the outputs after each step with 17 significant digits, then terminates, frees,
 * dlcloses and returns from main (a normal exit). Exit status 0 on success, 1 on an FMI error.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef int fmi2Status;
typedef struct {
    void (*logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} callbacks;

static void logger(void *env, const char *name, fmi2Status status, const char *category, const char *message, ...)
{
    (void)env;
    fprintf(stderr, "[%s %d %s] %s\n", name ? name : "", status, category ? category : "", message ? message : "");
}

#define SYM(T, name)                                                                                               \
    T name = (T)dlsym(lib, #name);                                                                                 \
    if (!name) {                                                                                                   \
        fprintf(stderr, "missing %s\n", #name);                                                                    \
        return 1;                                                                                                  \
    }
#define CHECK(call)                                                                                                \
    do {                                                                                                           \
        fmi2Status s_ = (call);                                                                                    \
        if (s_ != 0) {                                                                                             \
            fprintf(stderr, "%s returned %d\n", #call, s_);                                                        \
            return 1;                                                                                              \
        }                                                                                                          \
    } while (0)

static size_t parse_list(const char *text, fmi2ValueReference *vr, double *val, size_t cap)
{
    size_t n = 0;
    if (strcmp(text, "-") == 0)
        return 0;
    char *copy = strdup(text), *save = NULL;
    for (char *tok = strtok_r(copy, ",", &save); tok && n < cap; tok = strtok_r(NULL, ",", &save)) {
        char *eq = strchr(tok, '=');
        vr[n] = (fmi2ValueReference)strtoul(tok, NULL, 10);
        if (val)
            val[n] = eq ? strtod(eq + 1, NULL) : 0.0;
        n++;
    }
    free(copy);
    return n;
}

int main(int argc, char **argv)
{
    if (argc != 9) {
        fprintf(stderr, "usage: c_host LIBRARY GUID RESOURCE_URI STEPS STEP_SIZE INPUT_VR OUTPUT_VRS PARAMS\n");
        return 2;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 1;
    }
    typedef fmi2Component (*inst_t)(const char *, int, const char *, const char *, const callbacks *, int, int);
    typedef fmi2Status (*setup_t)(fmi2Component, int, double, double, int, double);
    typedef fmi2Status (*c_t)(fmi2Component);
    typedef void (*free_t)(fmi2Component);
    typedef fmi2Status (*real_t)(fmi2Component, const fmi2ValueReference *, size_t, double *);
    typedef fmi2Status (*step_t)(fmi2Component, double, double, int);
    SYM(inst_t, fmi2Instantiate)
    SYM(setup_t, fmi2SetupExperiment)
    SYM(c_t, fmi2EnterInitializationMode)
    SYM(c_t, fmi2ExitInitializationMode)
    SYM(c_t, fmi2Terminate)
    SYM(free_t, fmi2FreeInstance)
    SYM(real_t, fmi2SetReal)
    SYM(real_t, fmi2GetReal)
    SYM(step_t, fmi2DoStep)

    callbacks cb = {logger, calloc, free, NULL, NULL};
    int steps = atoi(argv[4]);
    double h = strtod(argv[5], NULL);
    fmi2ValueReference in_vr = (fmi2ValueReference)strtoul(argv[6], NULL, 10);
    fmi2ValueReference out_vr[64], par_vr[64];
    double out[64], par[64];
    size_t nout = parse_list(argv[7], out_vr, NULL, 64);
    size_t npar = parse_list(argv[8], par_vr, par, 64);

    fmi2Component c = fmi2Instantiate("chost", 1, argv[2], argv[3], &cb, 0, 1);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate returned NULL\n");
        return 1;
    }
    CHECK(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0));
    CHECK(fmi2EnterInitializationMode(c));
    for (size_t i = 0; i < npar; i++)
        CHECK(fmi2SetReal(c, &par_vr[i], 1, &par[i]));
    CHECK(fmi2ExitInitializationMode(c));
    for (int k = 0; k < steps; k++) {
        double u = 0.02 * sin(0.3 * k);
        CHECK(fmi2SetReal(c, &in_vr, 1, (double *)&u));
        CHECK(fmi2DoStep(c, k * h, h, 1));
        CHECK(fmi2GetReal(c, out_vr, nout, out));
        for (size_t i = 0; i < nout; i++)
            printf(i + 1 < nout ? "%.17g " : "%.17g\n", out[i]);
    }
    CHECK(fmi2Terminate(c));
    fmi2FreeInstance(c);
    dlclose(lib);
    return 0;
}
