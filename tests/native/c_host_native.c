/*
 * A C host of a system of FMUs (FMI 2.0 or FMI 3.0 Co-Simulation), in a process without Python, on
 * Linux (dlopen) and on Windows (LoadLibrary; compiled with MinGW-w64). tests/native/host_plan.py
 * writes the plans; tests/native/test_native_c_system.py (Linux) and test_native_win64.py (the win64
 * DLLs under Wine, against the linux64 libraries on Linux) run them.
 *
 *   c_host_native [--x87 53|64] PLAN OUT [PLAN OUT ...]
 *
 * --x87 sets the x87 FPU's precision control before anything is loaded: 53 bits (control word 0x27f,
 * what the Windows x64 calling convention prescribes at program start, so what a host built with
 * MSVC gives the FMUs) or 64 bits (0x37f, what a MinGW-w64 program's start-up code and Linux set).
 * SSE2 arithmetic does not depend on it; MinGW-w64's libm (sin, exp, pow, ... in long double on
 * the x87) does. After every call into an FMU the host checks that its x87 control word is what it was
 * before (an FMU that sets its own precision must restore the host's), and so does each log callback
 * (a callback into the host runs under the host's word): a change fails the plan.
 *
 * A plan is a text file, one instruction per line, fields separated by tabs:
 *
 *   fmi     2 | 3
 *   h       <the macro step, the 16 hex digits of the double's bits>
 *   steps   <number of macro steps>
 *   fmu     <library> <GUID or instantiation token> <resource URI (FMI 2.0) or path (FMI 3.0)>
 *           <instance name> <reload: 1 unloads and reloads the library once the instance exists>
 *   par     <fmu> r|i|b <value reference> <value: hex bits for r, an integer for i and b>
 *   copy    <dst fmu> <dst vr> <src fmu> <src vr>     get one Real output, set it as an input
 *   step    <fmu> <period in macro steps>             doStep when k % period == 0, step period * h
 *   out     <fmu> <vr> <count>                        recorded after initialization and every step
 *
 * fmu lines number the FMUs from 0. Each FMU is instantiated, its parameters set, then initialized
 * (FMI 2.0: fmi2SetupExperiment, enter and exit initialization mode; FMI 3.0: enter and exit). Per
 * macro step k (t = k * h): the copy and step lines in the plan's order. OUT gets the recorded
 * values as raw little-endian doubles, steps + 1 rows of every out line's values; the same bits on
 * every platform, without any text formatting. Every plan runs, each announced on stderr as
 * "plan <index>"; the FMUs' log messages of status Warning and above go to stderr too. Exit status 0,
 * or 1 when a plan failed: a message on stderr names the call, the FMU and the step of any status
 * other than OK or Warning, and that plan stops there.
 *
 * A reload unloads the library while the instance made from it exists (dlclose or FreeLibrary), loads
 * it again and keeps using the instance made before (the Ecos command line does this between two
 * instances of one FMU).
 */
#ifndef _WIN32
#define _GNU_SOURCE
#endif
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#ifdef _WIN32
#include <windows.h>
#else
#include <dlfcn.h>
#endif

typedef void *C;
typedef unsigned char fmi3bool; /* C99 bool of the FMI 3.0 headers: one byte on both ABIs */

typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*alloc)(size_t, size_t);
    void (*free)(void *);
    void (*step_finished)(void *, int);
    void *env;
} callbacks2;

static unsigned short host_cw; /* the x87 control word the host runs with (main) */
static int logger_cw_changed;  /* a log callback ran under another control word than the host's */

static unsigned short x87_cw(void)
{
    unsigned short cw = 0;
#if defined(__x86_64__) || defined(__i386__)
    __asm__ volatile("fnstcw %0" : "=m"(cw));
#endif
    return cw;
}

static void logger2(void *env, const char *name, int status, const char *category, const char *message, ...)
{
    (void)env, (void)category;
    if (x87_cw() != host_cw)
        logger_cw_changed = 1;
    if (status >= 1)
        fprintf(stderr, "[%s %d] %s\n", name ? name : "", status, message ? message : "");
}

static void logger3(void *env, int status, const char *category, const char *message)
{
    (void)env, (void)category;
    if (x87_cw() != host_cw)
        logger_cw_changed = 1;
    if (status >= 1)
        fprintf(stderr, "[fmi3 %d] %s\n", status, message ? message : "");
}

static const callbacks2 cb2 = {logger2, calloc, free, NULL, NULL};

typedef struct {
    void *lib;
    C c;
    char *path, *guid, *resource, *name;
    int reload;
    /* FMI 2.0 */
    C (*instantiate2)(const char *, int, const char *, const char *, const callbacks2 *, int, int);
    int (*setup2)(C, int, double, double, int, double);
    int (*set_int2)(C, const unsigned *, size_t, const int *);
    int (*set_bool2)(C, const unsigned *, size_t, const int *);
    int (*step2)(C, double, double, int);
    /* FMI 3.0 */
    C (*instantiate3)(const char *, const char *, const char *, fmi3bool, fmi3bool, fmi3bool, fmi3bool,
                      const unsigned *, size_t, void *, void (*)(void *, int, const char *, const char *), void *);
    int (*enter3)(C, fmi3bool, double, double, fmi3bool, double);
    int (*set_int3)(C, const unsigned *, size_t, const int32_t *, size_t);
    int (*set_bool3)(C, const unsigned *, size_t, const fmi3bool *, size_t);
    int (*step3)(C, double, double, fmi3bool, fmi3bool *, fmi3bool *, fmi3bool *, double *);
    /* both (FMI 3.0's get/set of Float64 take nValues: called through the wrappers below) */
    int (*enter2)(C);
    int (*exit_)(C);
    void *set_real, *get_real;
    int (*terminate)(C);
    void (*free_)(C);
} fmu;

enum { OP_COPY, OP_STEP };
typedef struct {
    int kind, dst, src, period;
    unsigned dvr, svr;
} op;
typedef struct {
    int fmu;
    unsigned vr;
    size_t count;
} rec;

static int fmi3;

static void *open_lib(const char *path)
{
#ifdef _WIN32
    return (void *)LoadLibraryA(path);
#else
    return dlopen(path, RTLD_NOW | RTLD_LOCAL);
#endif
}

static void close_lib(void *lib)
{
#ifdef _WIN32
    FreeLibrary((HMODULE)lib);
#else
    dlclose(lib);
#endif
}

static void *sym(void *lib, const char *name)
{
#ifdef _WIN32
    return (void *)GetProcAddress((HMODULE)lib, name);
#else
    return dlsym(lib, name);
#endif
}

static int bind_fmu(fmu *f)
{
    f->lib = open_lib(f->path);
    if (!f->lib) {
#ifdef _WIN32
        fprintf(stderr, "%s: LoadLibrary failed (error %lu)\n", f->path, (unsigned long)GetLastError());
#else
        fprintf(stderr, "%s\n", dlerror());
#endif
        return 1;
    }
#define B(field, name)                                                                                             \
    *(void **)(&f->field) = sym(f->lib, name);                                                                     \
    if (!f->field) {                                                                                               \
        fprintf(stderr, "%s: missing %s\n", f->path, name);                                                        \
        return 1;                                                                                                  \
    }
    if (fmi3) {
        B(instantiate3, "fmi3InstantiateCoSimulation")
        B(enter3, "fmi3EnterInitializationMode")
        B(exit_, "fmi3ExitInitializationMode")
        B(set_real, "fmi3SetFloat64")
        B(get_real, "fmi3GetFloat64")
        B(set_int3, "fmi3SetInt32")
        B(set_bool3, "fmi3SetBoolean")
        B(step3, "fmi3DoStep")
        B(terminate, "fmi3Terminate")
        B(free_, "fmi3FreeInstance")
    } else {
        B(instantiate2, "fmi2Instantiate")
        B(setup2, "fmi2SetupExperiment")
        B(enter2, "fmi2EnterInitializationMode")
        B(exit_, "fmi2ExitInitializationMode")
        B(set_real, "fmi2SetReal")
        B(get_real, "fmi2GetReal")
        B(set_int2, "fmi2SetInteger")
        B(set_bool2, "fmi2SetBoolean")
        B(step2, "fmi2DoStep")
        B(terminate, "fmi2Terminate")
        B(free_, "fmi2FreeInstance")
    }
#undef B
    return 0;
}

static int get_real(fmu *f, const unsigned *vr, size_t n, double *v, size_t nv)
{
    if (fmi3)
        return ((int (*)(C, const unsigned *, size_t, double *, size_t))f->get_real)(f->c, vr, n, v, nv);
    return ((int (*)(C, const unsigned *, size_t, double *))f->get_real)(f->c, vr, n, v);
}

static int set_real(fmu *f, const unsigned *vr, size_t n, const double *v)
{
    if (fmi3)
        return ((int (*)(C, const unsigned *, size_t, const double *, size_t))f->set_real)(f->c, vr, n, v, n);
    return ((int (*)(C, const unsigned *, size_t, const double *))f->set_real)(f->c, vr, n, v);
}

/* 1 (and a message) when the call just made left the host's x87 control word changed */
static int fpu_changed(const char *call, const fmu *f, long k)
{
    unsigned short cw = x87_cw();
    if (cw == host_cw)
        return 0;
    fprintf(stderr, "%s of %s changed the host's x87 control word from 0x%x to 0x%x at step %ld\n", call, f->name,
            host_cw, cw, k);
    return 1;
}

static int failed(int status, const char *call, const fmu *f, long k)
{
    if (fpu_changed(call, f, k))
        return 1;
    if (logger_cw_changed) {
        fprintf(stderr, "%s of %s called the host's logger under another x87 control word than the host's\n", call,
                f->name);
        return 1;
    }
    if (status <= 1)
        return 0;
    fprintf(stderr, "%s of %s returned %d at step %ld\n", call, f->name, status, k);
    return 1;
}

static double from_bits(const char *hex)
{
    uint64_t bits = (uint64_t)strtoull(hex, NULL, 16);
    double x;
    memcpy(&x, &bits, sizeof x);
    return x;
}

static char *copy_string(const char *s)
{
    char *d = (char *)malloc(strlen(s) + 1);
    if (d)
        strcpy(d, s);
    return d;
}

#define MAXF 16
#define MAXOPS 256
#define MAXREC 256
#define MAXPAR 512

static int run(const char *plan_path, const char *out_path)
{
    static fmu fm[MAXF];
    static op ops[MAXOPS];
    static rec recs[MAXREC];
    static struct {
        int f;
        char type;
        unsigned vr;
        char value[32];
    } pars[MAXPAR];
    int nf = 0, nops = 0, nrec = 0, npar = 0;
    long steps = 0;
    double h = 0.0;
    char line[8192];
    FILE *plan = fopen(plan_path, "r");
    if (!plan) {
        fprintf(stderr, "%s: cannot open\n", plan_path);
        return 1;
    }
    memset(fm, 0, sizeof fm);
    fmi3 = 0;
    while (fgets(line, sizeof line, plan)) {
        char *field[8] = {0};
        int n = 0;
        for (char *p = strtok(line, "\t\r\n"); p && n < 8; p = strtok(NULL, "\t\r\n"))
            field[n++] = p;
        if (n == 0)
            continue;
        if (!strcmp(field[0], "fmi") && n == 2)
            fmi3 = atoi(field[1]) == 3;
        else if (!strcmp(field[0], "h") && n == 2)
            h = from_bits(field[1]);
        else if (!strcmp(field[0], "steps") && n == 2)
            steps = atol(field[1]);
        else if (!strcmp(field[0], "fmu") && n == 6 && nf < MAXF) {
            fmu *f = &fm[nf++];
            f->path = copy_string(field[1]), f->guid = copy_string(field[2]), f->resource = copy_string(field[3]), f->name = copy_string(field[4]);
            f->reload = atoi(field[5]);
        } else if (!strcmp(field[0], "par") && n == 5 && npar < MAXPAR) {
            pars[npar].f = atoi(field[1]), pars[npar].type = field[2][0];
            pars[npar].vr = (unsigned)strtoul(field[3], NULL, 10);
            strncpy(pars[npar].value, field[4], sizeof pars[npar].value - 1);
            npar++;
        } else if (!strcmp(field[0], "copy") && n == 5 && nops < MAXOPS) {
            op o = {OP_COPY, atoi(field[1]), atoi(field[3]), 0, (unsigned)strtoul(field[2], NULL, 10),
                    (unsigned)strtoul(field[4], NULL, 10)};
            ops[nops++] = o;
        } else if (!strcmp(field[0], "step") && n == 3 && nops < MAXOPS) {
            op o = {OP_STEP, atoi(field[1]), 0, atoi(field[2]), 0, 0};
            ops[nops++] = o;
        } else if (!strcmp(field[0], "out") && n == 4 && nrec < MAXREC) {
            recs[nrec].fmu = atoi(field[1]), recs[nrec].vr = (unsigned)strtoul(field[2], NULL, 10);
            recs[nrec].count = (size_t)strtoul(field[3], NULL, 10);
            nrec++;
        } else {
            fprintf(stderr, "%s: bad line starting '%s'\n", plan_path, field[0]);
            fclose(plan);
            return 1;
        }
    }
    fclose(plan);
    for (int i = 0; i < nops; i++)
        if (ops[i].dst < 0 || ops[i].dst >= nf || ops[i].src < 0 || ops[i].src >= nf ||
            (ops[i].kind == OP_STEP && ops[i].period < 1)) {
            fprintf(stderr, "%s: instruction %d names no FMU of the plan\n", plan_path, i);
            return 1;
        }
    for (int i = 0; i < nrec; i++)
        if (recs[i].fmu < 0 || recs[i].fmu >= nf || recs[i].count < 1 || recs[i].count > 64) {
            fprintf(stderr, "%s: out line %d names no FMU of the plan or a bad count\n", plan_path, i);
            return 1;
        }

    for (int i = 0; i < nf; i++) {
        fmu *f = &fm[i];
        if (bind_fmu(f))
            return 1;
        if (fmi3)
            f->c = f->instantiate3(f->name, f->guid, f->resource, 0, 0, 0, 0, NULL, 0, NULL, logger3, NULL);
        else
            f->c = f->instantiate2(f->name, 1, f->guid, f->resource, &cb2, 0, 0);
        if (fpu_changed("instantiate", f, 0))
            return 1;
        if (!f->c) {
            fprintf(stderr, "%s: instantiation failed\n", f->name);
            return 1;
        }
        if (f->reload) {
            close_lib(f->lib);
            if (bind_fmu(f))
                return 1;
        }
        if (!fmi3 && failed(f->setup2(f->c, 0, 0.0, 0.0, 0, 0.0), "fmi2SetupExperiment", f, 0))
            return 1;
    }
    for (int i = 0; i < npar; i++) {
        fmu *f = &fm[pars[i].f];
        unsigned vr = pars[i].vr;
        int st;
        if (pars[i].type == 'r') {
            double v = from_bits(pars[i].value);
            st = set_real(f, &vr, 1, &v);
        } else if (pars[i].type == 'i') {
            int v = atoi(pars[i].value);
            int32_t v3 = (int32_t)v;
            st = fmi3 ? f->set_int3(f->c, &vr, 1, &v3, 1) : f->set_int2(f->c, &vr, 1, &v);
        } else {
            int v = atoi(pars[i].value) != 0;
            fmi3bool v3 = (fmi3bool)v;
            st = fmi3 ? f->set_bool3(f->c, &vr, 1, &v3, 1) : f->set_bool2(f->c, &vr, 1, &v);
        }
        if (failed(st, "setting a parameter", f, 0))
            return 1;
    }
    for (int i = 0; i < nf; i++) {
        fmu *f = &fm[i];
        int st = fmi3 ? f->enter3(f->c, 0, 0.0, 0.0, 0, 0.0) : f->enter2(f->c);
        if (failed(st, "enter initialization mode", f, 0) || failed(f->exit_(f->c), "exit initialization mode", f, 0))
            return 1;
    }

    size_t width = 0;
    for (int i = 0; i < nrec; i++)
        width += recs[i].count;
    double *row = (double *)malloc((width ? width : 1) * sizeof(double));
    FILE *out = fopen(out_path, "wb");
    if (!row || !out) {
        fprintf(stderr, "%s: cannot write\n", out_path);
        return 1;
    }
    for (long k = 0; k <= steps; k++) {
        if (k > 0) {
            long j = k - 1; /* macro step j: from t_j to t_j + h */
            double t = (double)j * h;
            for (int i = 0; i < nops; i++) {
                fmu *d = &fm[ops[i].dst];
                if (ops[i].kind == OP_COPY) {
                    double v;
                    if (failed(get_real(&fm[ops[i].src], &ops[i].svr, 1, &v, 1), "get", &fm[ops[i].src], j) ||
                        failed(set_real(d, &ops[i].dvr, 1, &v), "set", d, j))
                        return 1;
                } else if (j % ops[i].period == 0) {
                    double hh = (double)ops[i].period * h;
                    fmi3bool event = 0, terminate = 0, early = 0;
                    double last = 0.0;
                    int st = fmi3 ? d->step3(d->c, t, hh, 1, &event, &terminate, &early, &last)
                                  : d->step2(d->c, t, hh, 1);
                    if (failed(st, "doStep", d, j))
                        return 1;
                }
            }
        }
        size_t at = 0;
        for (int i = 0; i < nrec; i++) {
            if (failed(get_real(&fm[recs[i].fmu], &recs[i].vr, 1, row + at, recs[i].count), "get", &fm[recs[i].fmu], k))
                return 1;
            at += recs[i].count;
        }
        if (fwrite(row, sizeof(double), width, out) != width) {
            fprintf(stderr, "%s: write failed\n", out_path);
            return 1;
        }
    }
    free(row);
    if (fclose(out) != 0)
        return 1;
    for (int i = 0; i < nf; i++) {
        if (failed(fm[i].terminate(fm[i].c), "terminate", &fm[i], steps))
            return 1;
        fm[i].free_(fm[i].c);
        if (fpu_changed("free instance", &fm[i], steps))
            return 1;
        free(fm[i].path), free(fm[i].guid), free(fm[i].resource), free(fm[i].name);
    }
    return 0;
}

int main(int argc, char **argv)
{
    int first = 1;
    if (argc > 2 && !strcmp(argv[1], "--x87")) {
#if defined(__x86_64__) || defined(__i386__)
        unsigned short cw = atoi(argv[2]) == 53 ? 0x27f : 0x37f;
        __asm__ volatile("fldcw %0" : : "m"(cw));
#endif
        first = 3;
    }
    host_cw = x87_cw();
    if (argc - first < 2 || (argc - first) % 2) {
        fprintf(stderr, "usage: c_host_native [--x87 53|64] PLAN OUT [PLAN OUT ...]\n");
        return 2;
    }
    int status = 0;
    for (int i = first; i < argc; i += 2) { /* every plan, even after one that failed */
        fprintf(stderr, "plan %d\n", (i - first) / 2);
        if (run(argv[i], argv[i + 1]))
            status = 1;
    }
    return status;
}
