/*
 * A minimal FMI 3.0 Co-Simulation host in C (tests/fmi3): loads an FMU's shared library with dlopen,
 * instantiates it, sets an array input, steps, and prints what it reads back. Built by the test
 * with gcc against the FMI 3.0 headers that pythonfmu3 installs; run without any Python in the
 * process (a pythonfmu3 FMU then needs LD_PRELOAD=libpython3.X.so and starts its own interpreter).
 *
 *     fmi3_host LIBRARY RESOURCE_DIR TOKEN STEPS
 *
 * Prints one line per call: "<call> <status>" and the values read.
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi3FunctionTypes.h"

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env;
    printf("log %d %s: %s\n", (int)status, category ? category : "", message ? message : "");
}

#define LOAD(name)                                                                                      \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name);                                                 \
    if (!name) {                                                                                        \
        printf("missing %s\n", #name);                                                                  \
        return 2;                                                                                       \
    }

int main(int argc, char **argv)
{
    if (argc != 5) {
        fprintf(stderr, "usage: %s LIBRARY RESOURCE_DIR TOKEN STEPS\n", argv[0]);
        return 2;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        printf("dlopen failed: %s\n", dlerror());
        return 2;
    }
    LOAD(fmi3InstantiateCoSimulation)
    LOAD(fmi3EnterInitializationMode)
    LOAD(fmi3ExitInitializationMode)
    LOAD(fmi3SetFloat64)
    LOAD(fmi3GetFloat64)
    LOAD(fmi3GetInt32)
    LOAD(fmi3DoStep)
    LOAD(fmi3Terminate)
    LOAD(fmi3FreeInstance)
    fmi3Instance inst = fmi3InstantiateCoSimulation("host", argv[3], argv[2], fmi3False, fmi3False, fmi3False,
                                                    fmi3False, NULL, 0, NULL, logger, NULL);
    printf("instantiate %s\n", inst ? "ok" : "failed");
    if (!inst)
        return 1;
    printf("enterInitializationMode %d\n", (int)fmi3EnterInitializationMode(inst, fmi3False, 0.0, 0.0, fmi3False, 0.0));
    printf("exitInitializationMode %d\n", (int)fmi3ExitInitializationMode(inst));
    const fmi3ValueReference cmd = 0, fin = 5, steps = 7;
    const fmi3Float64 values[3] = {0.5, 0.25, -0.5};
    printf("setFloat64 %d\n", (int)fmi3SetFloat64(inst, &cmd, 1, values, 3));
    int n = atoi(argv[4]);
    double t = 0.0;
    for (int k = 0; k < n; k++) {
        /* the output flags start as 7 so that the test sees whether the FMU writes them */
        fmi3Boolean event = 7, terminate = 7, early = 7;
        fmi3Float64 last = -1.0;
        fmi3Status s = fmi3DoStep(inst, t, 0.5, fmi3True, &event, &terminate, &early, &last);
        if (k == 0)
            printf("doStep %d eventHandlingNeeded %d terminateSimulation %d earlyReturn %d lastSuccessfulTime %.17g\n",
                   (int)s, (int)event, (int)terminate, (int)early, last);
        t += 0.5;
    }
    fmi3Float64 out[4] = {0};
    fmi3Status s = fmi3GetFloat64(inst, &fin, 1, out, 4);
    printf("getFloat64 %d", (int)s);
    for (int i = 0; i < 4; i++)
        printf(" %.17g", out[i]);
    fmi3Int32 count = -1;
    s = fmi3GetInt32(inst, &steps, 1, &count, 1);
    printf("\ngetInt32 %d %d\n", (int)s, (int)count);
    printf("terminate %d\n", (int)fmi3Terminate(inst));
    fmi3FreeInstance(inst);
    printf("freed\n");
    fflush(stdout);
    return 0;
}
