/*
 * The libm functions the native models call, evaluated on the same arguments on every platform
 * (tests/native/test_native_win64.py compiles it with gcc for Linux and with MinGW-w64 for Windows,
 * runs the latter under Wine, and compares the results bit for bit, function by function).
 *
 *   libm_probe N OUT [53|64 [guarded]]
 *
 * guarded: each function is evaluated as the win64 DLLs evaluate it, between the layer's
 * nb_fpu_enter and nb_fpu_leave (src/auvcosim/native/fmi/fpu.h: the DLLs' own x87 precision, the
 * host's control word restored); exit status 3 when the control word after a call is not the one
 * before.
 * For each function of FUNCS, in order: N records of three little-endian doubles (x, y, f(x, y)),
 * y = 0 for the functions of one argument. The arguments come from a fixed splitmix64 sequence
 * mapped onto each function's range (exact IEEE operations, the same bits on every platform): the
 * ranges the models use (angles and the disturbance's arguments up to 0.2 * 200 s for sin and cos,
 * decay exponents for exp, velocities for atan2, the reference diameter squared for pow).
 * Compiled with the native FMUs' IEEE flags (-O2 -fno-fast-math -ffp-contract=off).
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <stdlib.h>

#include "fpu.h"

static uint64_t state = 0x9e3779b97f4a7c15u;

static double uniform(double lo, double hi) /* [lo, hi) */
{
    uint64_t z = (state += 0x9e3779b97f4a7c15u);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9u;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebu;
    z ^= z >> 31;
    double u = (double)(z >> 11) * (1.0 / 9007199254740992.0);
    return lo + (hi - lo) * u;
}

enum { F_SIN, F_COS, F_EXP, F_LOG, F_POW, F_POW2, F_ATAN2, F_SQRT, F_FMOD, F_FLOOR, F_ROUND, NFUNCS };
/* the order tests/native/test_native_win64.py reads them in */
static const char *const FUNCS[NFUNCS] = {"sin", "cos", "exp", "log", "pow", "pow(x, 2)", "atan2", "sqrt",
                                           "fmod", "floor", "round"};

int main(int argc, char **argv)
{
    if (argc < 3 || argc > 5)
        return 2;
    int guarded = argc == 5 && !strcmp(argv[4], "guarded");
    unsigned short before = 0, after = 0;
#if defined(__x86_64__) || defined(__i386__)
    if (argc >= 4) { /* x87 precision control: 53 or 64 bits (the control word 0x27f or 0x37f) */
        unsigned short cw = atoi(argv[3]) == 53 ? 0x27f : 0x37f;
        __asm__ volatile("fldcw %0" : : "m"(cw));
    }
#endif
    volatile double two = 2.0; /* a constant 2.0 would let the compiler write x * x instead of pow() */
    long n = atol(argv[1]);
    FILE *out = fopen(argv[2], "wb");
    if (!out || n < 1)
        return 1;
    for (int f = 0; f < NFUNCS; f++) {
        for (long i = 0; i < n; i++) {
            double x = 0.0, y = 0.0, r = 0.0;
#if defined(__x86_64__) || defined(__i386__)
            __asm__ volatile("fnstcw %0" : "=m"(before) : : "memory");
#endif
            nb_fpu host = guarded ? nb_fpu_enter() : (nb_fpu)0;
            switch (f) {
            case F_SIN: x = uniform(-50.0, 50.0), r = sin(x); break;
            case F_COS: x = uniform(-50.0, 50.0), r = cos(x); break;
            case F_EXP: x = uniform(-20.0, 20.0), r = exp(x); break;
            case F_LOG: x = ldexp(uniform(1.0, 2.0), (int)floor(uniform(-30.0, 30.0))), r = log(x); break;
            case F_POW: x = uniform(1e-3, 10.0), y = uniform(-3.0, 3.0), r = pow(x, y); break;
            case F_POW2: x = uniform(1e-3, 10.0), y = two, r = pow(x, y); break;
            case F_ATAN2: x = uniform(-10.0, 10.0), y = uniform(-10.0, 10.0), r = atan2(x, y); break;
            case F_SQRT: x = uniform(0.0, 100.0), r = sqrt(x); break;
            case F_FMOD: x = uniform(-100.0, 100.0), y = uniform(0.1, 10.0), r = fmod(x, y); break;
            case F_FLOOR: x = uniform(-1e6, 1e6), r = floor(x); break;
            default: x = uniform(-1e6, 1e6), r = round(x); break;
            }
            if (guarded)
                nb_fpu_leave(host);
#if defined(__x86_64__) || defined(__i386__)
            __asm__ volatile("fnstcw %0" : "=m"(after) : : "memory");
#endif
            if (after != before)
                return 3;
            double rec[3] = {x, y, r};
            if (fwrite(rec, sizeof rec[0], 3, out) != 3)
                return 1;
        }
    }
    (void)FUNCS;
    return fclose(out) != 0;
}
