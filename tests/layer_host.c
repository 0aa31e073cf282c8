/*
 * An FMI 2.0 host in C for the C layer's handle, thread and unloading tests (tests/test_layer_registry.py
 * compile and run it; tests/c_host.c is the plain one).
 *
 *   layer_host MODE LIBRARY GUID RESOURCE_URI STEPS STEP_SIZE INPUT_VR OUTPUT_VRS PARAMS [THREADS]
 *
 * The arguments after RESOURCE_URI are those of tests/c_host.c (the scenario: PARAMS set in
 * initialization mode, the input 0.02 sin(0.3 k) before step k, OUTPUT_VRS read after it, each
 * row printed with 17 significant digits). MODE:
 *
 *   freed    a freed handle and a double free: "key status" lines. An instance is freed twice
 *            and then called; a second instance made after it (the reuse pool hands back the
 *            freed one's memory) is run while the stale handle is freed and called again, and
 *            made-up handles are called. Then the second instance's rows.
 *   threads  THREADS instances, each initialized and stepped by its own thread at the same time
 *            (with an FMU state saved, serialized, read back and restored at step 5, which
 *            changes nothing, and state bytes with a wrong checksum given back), while another thread instantiates and frees a further instance
 *            of the FMU again and again; then each thread's rows in thread order, headed
 *            "thread i".
 *   reload   instantiates "a" and initializes it, dlcloses the library, dlopens it again,
 *            instantiates "b", and steps both through the second dlopen's functions: the rows of
 *            b, a line "a", then the rows of a.
 *   unload   whether the library (and pythonfmu's beside it) is still loaded after the host's
 *            dlclose with an instance alive, and after that instance is freed and the library
 *            closed again: "key 0|1" lines.
 *
 * Exit status 0 when every call answered as expected (the output says what was answered), 1 on
 * an FMI failure, 2 on bad usage.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <math.h>
#include <pthread.h>
#include <stdint.h>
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

typedef struct {
    fmi2Component (*Instantiate)(const char *, int, const char *, const char *, const callbacks *, int, int);
    fmi2Status (*Setup)(fmi2Component, int, double, double, int, double);
    fmi2Status (*Enter)(fmi2Component);
    fmi2Status (*Exit)(fmi2Component);
    fmi2Status (*Terminate)(fmi2Component);
    void (*Free)(fmi2Component);
    fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference *, size_t, const double *);
    fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference *, size_t, double *);
    fmi2Status (*DoStep)(fmi2Component, double, double, int);
    fmi2Status (*GetState)(fmi2Component, void **);
    fmi2Status (*SetState)(fmi2Component, void *);
    fmi2Status (*FreeState)(fmi2Component, void **);
    fmi2Status (*StateSize)(fmi2Component, void *, size_t *);
    fmi2Status (*Serialize)(fmi2Component, void *, char *, size_t);
    fmi2Status (*DeSerialize)(fmi2Component, const char *, size_t, void **);
} api;

static int resolve(void *lib, api *f)
{
    struct {
        void **slot;
        const char *name;
    } t[] = {
        {(void **)&f->Instantiate, "fmi2Instantiate"},
        {(void **)&f->Setup, "fmi2SetupExperiment"},
        {(void **)&f->Enter, "fmi2EnterInitializationMode"},
        {(void **)&f->Exit, "fmi2ExitInitializationMode"},
        {(void **)&f->Terminate, "fmi2Terminate"},
        {(void **)&f->Free, "fmi2FreeInstance"},
        {(void **)&f->SetReal, "fmi2SetReal"},
        {(void **)&f->GetReal, "fmi2GetReal"},
        {(void **)&f->DoStep, "fmi2DoStep"},
        {(void **)&f->GetState, "fmi2GetFMUstate"},
        {(void **)&f->SetState, "fmi2SetFMUstate"},
        {(void **)&f->FreeState, "fmi2FreeFMUstate"},
        {(void **)&f->StateSize, "fmi2SerializedFMUstateSize"},
        {(void **)&f->Serialize, "fmi2SerializeFMUstate"},
        {(void **)&f->DeSerialize, "fmi2DeSerializeFMUstate"},
    };
    for (size_t i = 0; i < sizeof t / sizeof t[0]; i++) {
        *t[i].slot = dlsym(lib, t[i].name);
        if (!*t[i].slot) {
            fprintf(stderr, "missing %s\n", t[i].name);
            return -1;
        }
    }
    return 0;
}

/* the scenario of the command line */
static const char *guid, *resources;
static int nsteps;
static double h;
static fmi2ValueReference in_vr, out_vr[64], par_vr[64];
static double par[64];
static size_t nout, npar;
static callbacks cb = {logger, calloc, free, NULL, NULL};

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

#define CHECK(call)                                                                                                \
    do {                                                                                                           \
        fmi2Status s_ = (call);                                                                                    \
        if (s_ != 0) {                                                                                             \
            fprintf(stderr, "%s returned %d\n", #call, s_);                                                        \
            return -1;                                                                                             \
        }                                                                                                          \
    } while (0)

static fmi2Component make(const api *f, const char *name)
{
    fmi2Component c = f->Instantiate(name, 1, guid, resources, &cb, 0, 0);
    if (!c)
        fprintf(stderr, "fmi2Instantiate(%s) returned NULL\n", name);
    return c;
}

static int init(const api *f, fmi2Component c)
{
    CHECK(f->Setup(c, 0, 0.0, 0.0, 0, 0.0));
    CHECK(f->Enter(c));
    for (size_t i = 0; i < npar; i++)
        CHECK(f->SetReal(c, &par_vr[i], 1, &par[i]));
    CHECK(f->Exit(c));
    return 0;
}

/* step k of the scenario; the outputs into row */
static int step(const api *f, fmi2Component c, int k, double *row)
{
    double u = 0.02 * sin(0.3 * k);
    CHECK(f->SetReal(c, &in_vr, 1, &u));
    CHECK(f->DoStep(c, k * h, h, 1));
    CHECK(f->GetReal(c, out_vr, nout, row));
    return 0;
}

/* save, serialize, read back and restore the current state (changes nothing) */
static int state_round_trip(const api *f, fmi2Component c)
{
    void *s = NULL, *back = NULL;
    size_t size = 0;
    CHECK(f->GetState(c, &s));
    if (!s)
        return 0; /* a stand-in for pythonfmu's library that makes no states */
    CHECK(f->StateSize(c, s, &size));
    char *buf = (char *)malloc(size ? size : 1);
    if (!buf)
        return -1;
    CHECK(f->Serialize(c, s, buf, size));
    CHECK(f->DeSerialize(c, buf, size, &back));
    free(buf);
    CHECK(f->SetState(c, back));
    CHECK(f->FreeState(c, &back));
    CHECK(f->FreeState(c, &s));
    return 0;
}

/* serialized state bytes in the layer's format whose checksum is wrong: refused (fmi2Error) by
 * the layer when it checks the format, else read by the model into a state it will refuse */
static int bad_state_bytes(const api *f, fmi2Component c)
{
    static const char blob[24] = {'A', 'U', 'V', 'S', 1, 0, 4, 0, 0, 0, 0, 0, 4, 0, 0, 0,
                                  'X', 'X', 'X', 'X', '{', '}', ' ', ' '};
    void *s = NULL;
    fmi2Status st = f->DeSerialize(c, blob, sizeof blob, &s);
    if (st == 0 && s)
        return f->FreeState(c, &s);
    return st == 3 && !s ? 0 : -1;
}

static void print_row(const double *row)
{
    for (size_t i = 0; i < nout; i++)
        printf(i + 1 < nout ? "%.17g " : "%.17g\n", row[i]);
}

/* ------------------------------------------------------------------ freed */

static int mode_freed(const api *f)
{
    double row[64] = {0};
    fmi2ValueReference vr0 = out_vr[0];
    fmi2Component a = make(f, "same");
    if (!a)
        return 1;
    f->Free(a);
    f->Free(a); /* double free */
    printf("step_after_free %d\n", f->DoStep(a, 0.0, h, 1));
    printf("setup_after_free %d\n", f->Setup(a, 0, 0.0, 0.0, 0, 0.0));
    printf("get_after_free %d\n", f->GetReal(a, &vr0, 1, row));
    fmi2Component b = make(f, "same"); /* the reuse pool gives this name's freed instance back */
    if (!b)
        return 1;
    printf("handles_differ %d\n", a != b);
    if (init(f, b) != 0)
        return 1;
    f->Free(a); /* the stale handle: must not free b */
    printf("stale_step %d\n", f->DoStep(a, 0.0, h, 1));
    int bad = 0;
    uintptr_t made_up[] = {1u, 0x10000u, 0xfffffu, (uintptr_t)b ^ 0x10000u, (uintptr_t)&bad, (uintptr_t)row};
    for (size_t i = 0; i < sizeof made_up / sizeof made_up[0]; i++) {
        fmi2Component x = (fmi2Component)made_up[i];
        if (x == b)
            continue;
        bad += f->DoStep(x, 0.0, h, 1) != 3;
        bad += f->Terminate(x) != 3;
        f->Free(x);
    }
    printf("made_up_refused %d\n", bad == 0);
    for (int k = 0; k < nsteps; k++) {
        if (step(f, b, k, row) != 0)
            return 1;
        print_row(row);
    }
    if (f->Terminate(b) != 0)
        return 1;
    f->Free(b);
    printf("step_after_second_free %d\n", f->DoStep(b, 0.0, h, 1));
    return 0;
}

/* ------------------------------------------------------------------ threads */

typedef struct {
    const api *f;
    int index;
    double *rows;
    int failed;
} job;

static pthread_mutex_t churn_mutex = PTHREAD_MUTEX_INITIALIZER;
static int churn_stop;

static int churn_stopped(void)
{
    pthread_mutex_lock(&churn_mutex);
    int stop = churn_stop;
    pthread_mutex_unlock(&churn_mutex);
    return stop;
}

static void *worker(void *arg)
{
    job *j = (job *)arg;
    char name[32];
    snprintf(name, sizeof name, "thread%d", j->index);
    fmi2Component c = make(j->f, name);
    if (!c || init(j->f, c) != 0) {
        j->failed = 1;
        return NULL;
    }
    for (int k = 0; k < nsteps; k++) {
        if (k == 5 && (state_round_trip(j->f, c) != 0 || bad_state_bytes(j->f, c) != 0)) {
            j->failed = 1;
            break;
        }
        if (step(j->f, c, k, j->rows + (size_t)k * nout) != 0) {
            j->failed = 1;
            break;
        }
    }
    if (!j->failed && j->f->Terminate(c) != 0)
        j->failed = 1;
    j->f->Free(c);
    return NULL;
}

static void *churn(void *arg)
{
    const api *f = (const api *)arg;
    while (!churn_stopped()) {
        fmi2Component c = make(f, "churn");
        if (!c)
            break;
        f->Free(c);
    }
    return NULL;
}

static int mode_threads(const api *f, int nthreads)
{
    job jobs[16];
    pthread_t tid[16], churner;
    if (nthreads < 1 || nthreads > 16)
        return 2;
    for (int i = 0; i < nthreads; i++) {
        jobs[i].f = f;
        jobs[i].index = i;
        jobs[i].failed = 0;
        jobs[i].rows = (double *)calloc((size_t)nsteps * nout + 1, sizeof(double));
    }
    pthread_create(&churner, NULL, churn, (void *)f);
    for (int i = 0; i < nthreads; i++)
        pthread_create(&tid[i], NULL, worker, &jobs[i]);
    for (int i = 0; i < nthreads; i++)
        pthread_join(tid[i], NULL);
    pthread_mutex_lock(&churn_mutex);
    churn_stop = 1;
    pthread_mutex_unlock(&churn_mutex);
    pthread_join(churner, NULL);
    int failed = 0;
    for (int i = 0; i < nthreads; i++) {
        printf("thread %d\n", i);
        for (int k = 0; k < nsteps; k++)
            print_row(jobs[i].rows + (size_t)k * nout);
        failed |= jobs[i].failed;
        free(jobs[i].rows);
    }
    return failed;
}

/* ------------------------------------------------------------------ reload */

static int mode_reload(const char *path)
{
    api f1, f2;
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib || resolve(lib, &f1) != 0)
        return 1;
    fmi2Component a = make(&f1, "a");
    if (!a || init(&f1, a) != 0)
        return 1;
    dlclose(lib); /* the host unloads the FMU's library with the instance alive */
    lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib || resolve(lib, &f2) != 0)
        return 1;
    fmi2Component b = make(&f2, "b");
    if (!b || init(&f2, b) != 0)
        return 1;
    double ra[64], rb[64];
    double *rows_a = (double *)calloc((size_t)nsteps * nout + 1, sizeof(double));
    for (int k = 0; k < nsteps; k++) { /* both through the second copy's functions */
        if (step(&f2, a, k, ra) != 0 || step(&f2, b, k, rb) != 0)
            return 1;
        memcpy(rows_a + (size_t)k * nout, ra, nout * sizeof(double));
        print_row(rb);
    }
    printf("a\n");
    for (int k = 0; k < nsteps; k++)
        print_row(rows_a + (size_t)k * nout);
    free(rows_a);
    if (f2.Terminate(a) != 0 || f2.Terminate(b) != 0)
        return 1;
    f2.Free(a);
    f2.Free(b);
    dlclose(lib);
    return 0;
}

/* 1 if the library at path is loaded in the process (asked without loading it) */
static int is_loaded(const char *path)
{
    void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL | RTLD_NOLOAD);
    if (h)
        dlclose(h);
    return h != NULL;
}

static int mode_unload(const char *path)
{
    char inner[4096];
    size_t n = strlen(path);
    if (n < 4 || n + 20 > sizeof inner || strcmp(path + n - 3, ".so") != 0)
        return 2;
    memcpy(inner, path, n - 3);
    strcpy(inner + n - 3, "_pythonfmu.so");
    api f;
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib || resolve(lib, &f) != 0)
        return 1;
    fmi2Component a = make(&f, "a");
    if (!a || init(&f, a) != 0)
        return 1;
    dlclose(lib);
    printf("loaded_with_instance %d\n", is_loaded(path));
    printf("inner_loaded_with_instance %d\n", is_loaded(inner));
    lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib || resolve(lib, &f) != 0)
        return 1;
    double row[64];
    if (step(&f, a, 0, row) != 0 || f.Terminate(a) != 0)
        return 1;
    f.Free(a);
    dlclose(lib);
    printf("loaded_after_free %d\n", is_loaded(path));
    printf("inner_loaded_after_free %d\n", is_loaded(inner));
    return 0;
}

int main(int argc, char **argv)
{
    if (argc != 10 && argc != 11) {
        fprintf(stderr, "usage: layer_host MODE LIBRARY GUID RESOURCE_URI STEPS STEP_SIZE INPUT_VR OUTPUT_VRS "
                        "PARAMS [THREADS]\n");
        return 2;
    }
    const char *mode = argv[1];
    guid = argv[3];
    resources = argv[4];
    nsteps = atoi(argv[5]);
    h = strtod(argv[6], NULL);
    in_vr = (fmi2ValueReference)strtoul(argv[7], NULL, 10);
    nout = parse_list(argv[8], out_vr, NULL, 64);
    npar = parse_list(argv[9], par_vr, par, 64);
    if (nout == 0 || nsteps < 0)
        return 2;
    if (strcmp(mode, "reload") == 0)
        return mode_reload(argv[2]);
    if (strcmp(mode, "unload") == 0)
        return mode_unload(argv[2]);
    void *lib = dlopen(argv[2], RTLD_NOW | RTLD_LOCAL);
    api f;
    if (!lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 1;
    }
    if (resolve(lib, &f) != 0)
        return 1;
    int rc;
    if (strcmp(mode, "freed") == 0)
        rc = mode_freed(&f);
    else if (strcmp(mode, "threads") == 0)
        rc = mode_threads(&f, argc == 11 ? atoi(argv[10]) : 2);
    else
        rc = 2;
    dlclose(lib);
    return rc;
}
