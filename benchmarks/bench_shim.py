#!/usr/bin/env python3
"""Benchmark: the checking layer's cost per FMI call, in ns, against calling pythonfmu directly.

    python benchmarks/bench_shim.py [--fmu AuvHeadingPlant] [--calls 200000] [--rounds 7]

Compiles a small C driver (gcc) that times fmi2GetReal (1 and 4 references), fmi2SetReal (1)
and fmi2DoStep on one instance through (a) the FMU's binary, i.e. the shim, and (b) the library
behind it called directly, in interleaved rounds, with the process CPU clock. Twice:

* with a do-nothing stand-in for pythonfmu's library (a C file that returns fmi2OK): the
  difference is the shim's own cost, free of Python's noise;
* with pythonfmu's real library (LD_PRELOAD of this interpreter's libpython): the cost a host
  actually sees, and the shim's share of it.

Prints the median over rounds of ns per call and the difference. Asserts nothing.
"""

import argparse
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

DRIVER = r"""
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
typedef void *C;
typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *a, *f, *s, *e;
} cbs;
static void logger(void *e, const char *n, int s, const char *c, const char *m, ...)
{ (void)e; (void)n; (void)s; (void)c; (void)m; }
typedef C (*inst_t)(const char *, int, const char *, const char *, const cbs *, int, int);
typedef int (*setup_t)(C, int, double, double, int, double);
typedef int (*c_t)(C);
typedef int (*real_t)(C, const unsigned *, size_t, double *);
typedef int (*step_t)(C, double, double, int);
typedef struct { real_t get, set; step_t step; C c; } fmu;
static double now(void)
{ struct timespec t; clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
static fmu open_fmu(const char *path, const char *guid, const char *res) {
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); exit(1); }
    static cbs cb = {logger, 0, 0, 0, 0};
    fmu f;
    C c = ((inst_t)dlsym(lib, "fmi2Instantiate"))("bench", 1, guid, res, (const cbs *)&cb, 0, 0);
    if (!c) { fprintf(stderr, "instantiate failed: %s\n", path); exit(1); }
    ((setup_t)dlsym(lib, "fmi2SetupExperiment"))(c, 0, 0.0, 0.0, 0, 0.0);
    ((c_t)dlsym(lib, "fmi2EnterInitializationMode"))(c);
    ((c_t)dlsym(lib, "fmi2ExitInitializationMode"))(c);
    f.get = (real_t)dlsym(lib, "fmi2GetReal"); f.set = (real_t)dlsym(lib, "fmi2SetReal");
    f.step = (step_t)dlsym(lib, "fmi2DoStep"); f.c = c;
    return f;
}
static int cmp(const void *a, const void *b)
{ double x = *(const double *)a, y = *(const double *)b; return (x > y) - (x < y); }
int main(int argc, char **argv) {
    /* argv: shim inner guid resources calls rounds input_vr out_vr1..4 */
    fmu f[2] = {open_fmu(argv[1], argv[3], argv[4]), open_fmu(argv[2], argv[3], argv[4])};
    long calls = atol(argv[5]); int rounds = atoi(argv[6]);
    unsigned in = (unsigned)atoi(argv[7]), out[4];
    for (int i = 0; i < 4; i++) out[i] = (unsigned)atoi(argv[8 + i]);
    const char *names[4] = {"fmi2GetReal, 1 ref", "fmi2GetReal, 4 refs", "fmi2SetReal, 1 ref", "fmi2DoStep"};
    double t[4][2][64];
    double v[4] = {0, 0, 0, 0}, u = 0.001;
    for (int r = 0; r < rounds; r++)
        for (int k = 0; k < 4; k++)
            for (int w = 0; w < 2; w++) {
                int which = (r % 2) ? 1 - w : w; /* interleave the order */
                fmu *p = &f[which];
                double t0 = now();
                for (long i = 0; i < calls; i++) {
                    if (k == 0) p->get(p->c, out, 1, v);
                    else if (k == 1) p->get(p->c, out, 4, v);
                    else if (k == 2) p->set(p->c, &in, 1, &u);
                    else p->step(p->c, i * 1e-3, 1e-3, 1);
                }
                t[k][which][r] = (now() - t0) / calls * 1e9;
            }
    for (int k = 0; k < 4; k++) {
        double a[64], b[64], d[64];
        for (int r = 0; r < rounds; r++) { a[r] = t[k][0][r]; b[r] = t[k][1][r]; d[r] = a[r] - b[r]; }
        qsort(a, rounds, sizeof *a, cmp); qsort(b, rounds, sizeof *b, cmp); qsort(d, rounds, sizeof *d, cmp);
        printf("  %-20s shim %10.1f ns   direct %10.1f ns   shim - direct %8.1f ns (rounds: %.1f .. %.1f)\n",
               names[k], a[rounds / 2], b[rounds / 2], d[rounds / 2], d[0], d[rounds - 1]);
    }
    return 0;
}
"""

STANDIN = r"""
#include <stddef.h>
static int dummy;
void *fmi2Instantiate(const char *n, int t, const char *g, const char *r, const void *c, int v, int l)
{ (void)n; (void)t; (void)g; (void)r; (void)c; (void)v; (void)l; return &dummy; }
void fmi2FreeInstance(void *c) { (void)c; }
#define F(name, ...) int name(__VA_ARGS__) { return 0; }
F(fmi2SetDebugLogging, void *c, int l, size_t n, const char *const *cat)
F(fmi2SetupExperiment, void *c, int a, double b, double d, int e, double f)
F(fmi2EnterInitializationMode, void *c)
F(fmi2ExitInitializationMode, void *c)
F(fmi2Terminate, void *c)
F(fmi2Reset, void *c)
F(fmi2GetReal, void *c, const unsigned *vr, size_t n, double *v)
F(fmi2GetInteger, void *c, const unsigned *vr, size_t n, int *v)
F(fmi2GetBoolean, void *c, const unsigned *vr, size_t n, int *v)
F(fmi2GetString, void *c, const unsigned *vr, size_t n, const char **v)
F(fmi2SetReal, void *c, const unsigned *vr, size_t n, const double *v)
F(fmi2SetInteger, void *c, const unsigned *vr, size_t n, const int *v)
F(fmi2SetBoolean, void *c, const unsigned *vr, size_t n, const int *v)
F(fmi2SetString, void *c, const unsigned *vr, size_t n, const char *const *v)
F(fmi2GetFMUstate, void *c, void **s)
F(fmi2SetFMUstate, void *c, void *s)
F(fmi2FreeFMUstate, void *c, void **s)
F(fmi2SerializedFMUstateSize, void *c, void *s, size_t *n)
F(fmi2SerializeFMUstate, void *c, void *s, char *b, size_t n)
F(fmi2DeSerializeFMUstate, void *c, const char *b, size_t n, void **s)
F(fmi2DoStep, void *c, double t, double h, int x)
"""


def gcc(src, out, *extra):
    subprocess.run(["gcc", "-O2", "-w", "-o", str(out), str(src), *extra], check=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu", default="AuvHeadingPlant", help="model identifier (default AuvHeadingPlant)")
    ap.add_argument("--calls", type=int, default=200000, help="calls per round with the stand-in (default 200000)")
    ap.add_argument("--rounds", type=int, default=7, help="interleaved rounds (default 7, at most 64)")
    args = ap.parse_args(argv)
    from fmpy import extract, read_model_description

    from auvcosim.build import build_fmu

    with tempfile.TemporaryDirectory(prefix="bench_shim_") as tmp:
        tmp = Path(tmp)
        fmu = build_fmu(args.fmu, tmp / "fmus", validate=False, platforms=("linux64",)).path
        unzip = Path(extract(str(fmu), unzipdir=str(tmp / "real")))
        md = read_model_description(str(unzip))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        outputs = [v.name for v in md.modelVariables if v.causality == "output"][:4]
        inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        driver = tmp / "driver"
        (tmp / "driver.c").write_text(DRIVER)
        gcc(tmp / "driver.c", driver, "-ldl")
        # the stand-in beside a copy of the shim
        stand = tmp / "standin"
        shutil.copytree(unzip, stand)
        lib = stand / "binaries" / "linux64"
        (tmp / "standin.c").write_text(STANDIN)
        gcc(tmp / "standin.c", lib / f"{args.fmu}_pythonfmu.so", "-shared", "-fPIC")
        tail = [str(vr[inputs[0]])] + [str(vr[o]) for o in (outputs * 4)[:4]]
        libpython = Path(sysconfig.get_config_var("LIBDIR") or "", sysconfig.get_config_var("INSTSONAME") or "")
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
        print(f"{args.fmu}: median of {args.rounds} interleaved rounds, process CPU time, gcc -O2 driver\n")
        for label, folder, calls, extra_env in (
            ("do-nothing stand-in for pythonfmu (the shim's own cost)", stand, args.calls, {}),
            (
                "pythonfmu 0.7.0 (what a host sees)",
                unzip,
                max(args.calls // 100, 200),
                {"LD_PRELOAD": str(libpython)} if libpython.is_file() else {},
            ),
        ):
            if folder is unzip and not libpython.is_file():
                print(f"{label}: skipped, no shared libpython to preload")
                continue
            print(f"{label}, {calls} calls per round:", flush=True)
            cmd = [
                str(driver),
                str(folder / "binaries" / "linux64" / f"{args.fmu}.so"),
                str(folder / "binaries" / "linux64" / f"{args.fmu}_pythonfmu.so"),
                md.guid,
                (folder / "resources").as_uri(),
                str(calls),
                str(min(args.rounds, 64)),
                *tail,
            ]
            subprocess.run(cmd, check=True, env={**env, **extra_env})
            print()


if __name__ == "__main__":
    main()
