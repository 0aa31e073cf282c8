/*
 * A minimal Windows FMI 2.0 host for the win64 C FMI layer (tests/test_win64.py compiles it with
 * MinGW-w64 and runs it under Wine).
 *
 *   win_host DLL GUID RESOURCE_URI
 *
 * Prints one line per check: "<name> <status or null/ok>", and the layer's log messages. The DLL is
 * first loaded and freed once without an instance ("loaded_after_free_unused": is it still loaded?),
 * and freed again after the checks ("loaded_after_free": the layer pins it at the first instantiation,
 * as -z nodelete does on Linux, so it must still be loaded).
 */
#include <stdio.h>
#include <string.h>
#include <windows.h>

typedef void *C;
typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, int);
    void *componentEnvironment;
} callbacks;

static void logger(void *env, const char *name, int status, const char *category, const char *message, ...)
{
    (void)env;
    (void)category;
    printf("log %s %d %s\n", name ? name : "", status, message ? message : "");
}

typedef C (*inst_t)(const char *, int, const char *, const char *, const callbacks *, int, int);
typedef void (*free_t)(C);
typedef int (*c_t)(C);
typedef int (*setup_t)(C, int, double, double, int, double);
typedef int (*real_t)(C, const unsigned *, size_t, double *);
typedef int (*step_t)(C, double, double, int);
typedef int (*deser_t)(C, const char *, size_t, void **);

int main(int argc, char **argv)
{
    if (argc != 4)
        return 2;
    HMODULE unused = LoadLibraryA(argv[1]);
    if (unused)
        FreeLibrary(unused);
    printf("loaded_after_free_unused %s\n", GetModuleHandleA(argv[1]) ? "yes" : "no");
    HMODULE lib = LoadLibraryA(argv[1]);
    if (!lib) {
        printf("load failed %lu\n", (unsigned long)GetLastError());
        return 1;
    }
    inst_t inst = (inst_t)(void *)GetProcAddress(lib, "fmi2Instantiate");
    free_t fr = (free_t)(void *)GetProcAddress(lib, "fmi2FreeInstance");
    setup_t setup = (setup_t)(void *)GetProcAddress(lib, "fmi2SetupExperiment");
    c_t enter = (c_t)(void *)GetProcAddress(lib, "fmi2EnterInitializationMode");
    c_t exit_ = (c_t)(void *)GetProcAddress(lib, "fmi2ExitInitializationMode");
    real_t set = (real_t)(void *)GetProcAddress(lib, "fmi2SetReal");
    real_t get = (real_t)(void *)GetProcAddress(lib, "fmi2GetReal");
    step_t step = (step_t)(void *)GetProcAddress(lib, "fmi2DoStep");
    deser_t deser = (deser_t)(void *)GetProcAddress(lib, "fmi2DeSerializeFMUstate");
    callbacks cb = {logger, NULL, NULL, NULL, NULL};

    printf("wrong_guid %s\n", inst("w", 1, "{not-the-guid}", argv[3], &cb, 0, 1) ? "instance" : "null");
    printf("model_exchange %s\n", inst("w", 0, argv[2], argv[3], &cb, 0, 1) ? "instance" : "null");
    C c = inst("win", 1, argv[2], argv[3], &cb, 0, 1);
    printf("instantiate %s\n", c ? "instance" : "null");
    if (!c) { /* no interpreter: the refusal and its message are what is checked */
        FreeLibrary(lib);
        printf("loaded_after_free %s\n", GetModuleHandleA(argv[1]) ? "yes" : "no");
        printf("done\n");
        return 0;
    }
    printf("setup %d\n", setup(c, 0, 0.0, 0.0, 0, 0.0));
    printf("step_before_init %d\n", step(c, 0.0, 1e-3, 1));
    printf("enter %d\n", enter(c));
    printf("exit %d\n", exit_(c));
    unsigned big = 2147483658u, zero = 0;
    double v = 1.0;
    printf("set_big_vr %d\n", set(c, &big, 1, &v));
    printf("get_vr0 %d\n", get(c, &zero, 1, &v));
    printf("step %d\n", step(c, 0.0, 1e-3, 1));
    void *state = NULL;
    printf("deserialize_garbage %d %s\n", deser(c, "garbage bytes here", 18, &state), state ? "touched" : "untouched");
    fr(c);
    FreeLibrary(lib);
    printf("loaded_after_free %s\n", GetModuleHandleA(argv[1]) ? "yes" : "no");
    printf("done\n");
    return 0;
}
