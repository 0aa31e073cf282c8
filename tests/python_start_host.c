/*
 * Two different pythonfmu FMUs' libraries, each dlopen'd RTLD_LOCAL in a process without Python,
 * instantiated at the same moment on two threads: both libraries then find the interpreter not yet
 * started and start it (python_api.c serializes that start process-wide). tests/test_python_start.py
 * compiles it and runs it many times.
 *
 *   python_start_host LIB1 GUID1 RESOURCE_URI1 LIB2 GUID2 RESOURCE_URI2
 *
 * Each thread instantiates its FMU, sets up the experiment, enters and exits initialization mode,
 * takes five steps of 1 ms and frees the instance. Prints "thread <i> <call> <status>" for a call
 * that did not return fmi2OK, "ok" when every call did (exit status 0; 1 otherwise).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>

typedef void *C;
typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*alloc)(size_t, size_t);
    void (*free)(void *);
    void (*step_finished)(void *, int);
    void *env;
} callbacks;

static void logger(void *env, const char *name, int status, const char *category, const char *message, ...)
{
    (void)env, (void)category;
    if (status >= 1)
        fprintf(stderr, "[%s %d] %s\n", name ? name : "", status, message ? message : "");
}

static const callbacks cb = {logger, calloc, free, NULL, NULL};

typedef struct {
    int index;
    void *lib;
    const char *guid, *resource;
    int failed;
} job;

static volatile int go;

static int check(job *j, const char *call, int status)
{
    if (status == 0)
        return 0;
    printf("thread %d %s %d\n", j->index, call, status);
    j->failed = 1;
    return 1;
}

static void *run(void *arg)
{
    job *j = (job *)arg;
    C (*inst)(const char *, int, const char *, const char *, const callbacks *, int, int);
    int (*setup)(C, int, double, double, int, double);
    int (*enter)(C), (*exit_)(C);
    int (*step)(C, double, double, int);
    void (*fr)(C);
    *(void **)&inst = dlsym(j->lib, "fmi2Instantiate");
    *(void **)&setup = dlsym(j->lib, "fmi2SetupExperiment");
    *(void **)&enter = dlsym(j->lib, "fmi2EnterInitializationMode");
    *(void **)&exit_ = dlsym(j->lib, "fmi2ExitInitializationMode");
    *(void **)&step = dlsym(j->lib, "fmi2DoStep");
    *(void **)&fr = dlsym(j->lib, "fmi2FreeInstance");
    if (!inst || !setup || !enter || !exit_ || !step || !fr) {
        printf("thread %d missing functions\n", j->index);
        j->failed = 1;
        return NULL;
    }
    __atomic_add_fetch(&go, 1, __ATOMIC_SEQ_CST);
    while (__atomic_load_n(&go, __ATOMIC_SEQ_CST) < 2) /* both threads call in at once */
        ;
    C c = inst(j->index ? "second" : "first", 1, j->guid, j->resource, &cb, 0, 0);
    if (!c) {
        printf("thread %d instantiate null\n", j->index);
        j->failed = 1;
        return NULL;
    }
    if (!check(j, "setup", setup(c, 0, 0.0, 0.0, 0, 0.0)) && !check(j, "enter", enter(c)) &&
        !check(j, "exit", exit_(c)))
        for (int k = 0; k < 5 && !check(j, "doStep", step(c, k * 1e-3, 1e-3, 1)); k++)
            ;
    fr(c);
    return NULL;
}

int main(int argc, char **argv)
{
    if (argc != 7) {
        fprintf(stderr, "usage: python_start_host LIB1 GUID1 RESOURCE_URI1 LIB2 GUID2 RESOURCE_URI2\n");
        return 2;
    }
    job jobs[2];
    pthread_t threads[2];
    for (int i = 0; i < 2; i++) {
        jobs[i].index = i;
        jobs[i].guid = argv[2 + 3 * i];
        jobs[i].resource = argv[3 + 3 * i];
        jobs[i].failed = 0;
        jobs[i].lib = dlopen(argv[1 + 3 * i], RTLD_NOW | RTLD_LOCAL);
        if (!jobs[i].lib) {
            fprintf(stderr, "%s\n", dlerror());
            return 1;
        }
    }
    for (int i = 0; i < 2; i++)
        if (pthread_create(&threads[i], NULL, run, &jobs[i]) != 0)
            return 1;
    for (int i = 0; i < 2; i++)
        pthread_join(threads[i], NULL);
    if (jobs[0].failed || jobs[1].failed)
        return 1;
    printf("ok\n");
    return 0;
}
