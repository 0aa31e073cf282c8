/*
 * A C host of the heading system (tests/native/test_native_c_system.py compiles and runs it): the
 * plant, actuator and controller FMUs (FMI 2.0) in a Gauss-Seidel loop, in a process without Python.
 *
 *   c_host_native STEPS H PLANT ACTUATOR CONTROLLER
 *
 * each FMU given as "library|guid|resource-uri|vr,vr,...": the plant's psi, w, beta, delta_r; the
 * actuator's delta_r_cmd, delta_r, du_r; the controller's angle, rate, regressor, delta, du, u.
 * Every FMU keeps its start values. Per step: controller inputs from the plant and actuator outputs,
 * controller step, actuator input u, actuator step, plant input delta_r, plant step; prints
 * "t psi w beta u" after each step, doubles in C99 hex (%a).
 *
 * Before the run it unloads and reloads the plant's library while an instance exists (dlclose, then
 * dlopen of the same path, as the Ecos command line does between two instances of one FMU) and
 * keeps using the instance made before. Exit status 0, or 1 on any FMI error.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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
    fprintf(stderr, "[%s %d] %s\n", name ? name : "", status, message ? message : "");
}

typedef struct {
    void *lib;
    C c;
    unsigned vr[8];
    C (*instantiate)(const char *, int, const char *, const char *, const callbacks *, int, int);
    int (*setup)(C, int, double, double, int, double);
    int (*enter)(C);
    int (*exit_)(C);
    int (*set)(C, const unsigned *, size_t, const double *);
    int (*get)(C, const unsigned *, size_t, double *);
    int (*step)(C, double, double, int);
    void (*free_)(C);
} fmu;

static const callbacks cb = {logger, calloc, free, NULL, NULL};

static int bind(fmu *f, const char *path)
{
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) {
        fprintf(stderr, "%s\n", dlerror());
        return 1;
    }
#define B(field, name)                                                                                             \
    *(void **)(&f->field) = dlsym(f->lib, name);                                                                   \
    if (!f->field) {                                                                                               \
        fprintf(stderr, "missing %s\n", name);                                                                     \
        return 1;                                                                                                  \
    }
    B(instantiate, "fmi2Instantiate")
    B(setup, "fmi2SetupExperiment")
    B(enter, "fmi2EnterInitializationMode")
    B(exit_, "fmi2ExitInitializationMode")
    B(set, "fmi2SetReal")
    B(get, "fmi2GetReal")
    B(step, "fmi2DoStep")
    B(free_, "fmi2FreeInstance")
    return 0;
}

static int open_fmu(fmu *f, char *spec, const char *name, int reload)
{
    char *path = strtok(spec, "|"), *guid = strtok(NULL, "|"), *uri = strtok(NULL, "|"), *vrs = strtok(NULL, "|");
    if (!path || !guid || !uri || !vrs)
        return 1;
    for (int i = 0; i < 8 && vrs && *vrs; i++) {
        f->vr[i] = (unsigned)strtoul(vrs, &vrs, 10);
        if (*vrs == ',')
            vrs++;
    }
    if (bind(f, path))
        return 1;
    f->c = f->instantiate(name, 1, guid, uri, &cb, 0, 0);
    if (!f->c)
        return 1;
    if (reload) { /* unload and load again with the instance alive; the old handle must stay valid */
        dlclose(f->lib);
        if (bind(f, path))
            return 1;
    }
    return f->setup(f->c, 0, 0.0, 0.0, 0, 0.0) || f->enter(f->c) || f->exit_(f->c);
}

int main(int argc, char **argv)
{
    if (argc != 6) {
        fprintf(stderr, "usage: c_host_native STEPS H PLANT ACTUATOR CONTROLLER\n");
        return 2;
    }
    long n = atol(argv[1]);
    double h = strtod(argv[2], NULL);
    fmu plant, act, ctl;
    if (open_fmu(&plant, argv[3], "plant", 1) || open_fmu(&act, argv[4], "actuator", 0) ||
        open_fmu(&ctl, argv[5], "controller", 0)) {
        fprintf(stderr, "initialization failed\n");
        return 1;
    }
    double y[3], a[2], u;
    if (plant.get(plant.c, plant.vr, 3, y) || act.get(act.c, act.vr + 1, 2, a))
        return 1;
    for (long k = 0; k < n; k++) {
        double t = (double)k * h;
        double cin[5] = {y[0], y[1], y[2], a[0], a[1]};
        if (ctl.set(ctl.c, ctl.vr, 5, cin) || ctl.step(ctl.c, t, h, 1) || ctl.get(ctl.c, ctl.vr + 5, 1, &u))
            return 1;
        if (act.set(act.c, act.vr, 1, &u) || act.step(act.c, t, h, 1) || act.get(act.c, act.vr + 1, 2, a))
            return 1;
        if (plant.set(plant.c, plant.vr + 3, 1, &a[0]) || plant.step(plant.c, t, h, 1) || plant.get(plant.c, plant.vr, 3, y))
            return 1;
        printf("%a %a %a %a %a\n", t + h, y[0], y[1], y[2], u);
    }
    plant.free_(plant.c);
    act.free_(act.c);
    ctl.free_(ctl.c);
    return 0;
}
