/*
 * The x87 precision of a win64 DLL, independent of its host. MinGW-w64's libm (sin, cos, exp, log,
 * pow, atan2, sqrt) computes on the x87 unit, in the precision its control word says: 64 bits in a
 * MinGW-w64 program (its start-up code sets it), 53 bits in a program built with MSVC (what the
 * Windows x64 calling convention prescribes at program start: Dymola, Simulink). The libm is written
 * for, and the DLLs are validated with, 64 bits (round to nearest): every call into a backend (the
 * one dispatch point, instance.c) saves the host's control word, sets that precision, and puts the
 * host's word back before it returns. SSE2 arithmetic does not depend on it; the exception masks are
 * left as the host set them. Elsewhere (Linux: glibc's libm on SSE2) these are no-ops.
 */
#ifndef NB_FPU_H
#define NB_FPU_H

#if defined(_WIN32) && (defined(__x86_64__) || defined(__i386__)) && defined(__GNUC__)
#define NB_FPU_GUARD 1
typedef unsigned short nb_fpu;

/* precision control (bits 8-9) 11 = 64-bit significand, rounding control (bits 10-11) 00 = to nearest */
#define NB_FPU_MODE_MASK 0x0F00u
#define NB_FPU_MODE 0x0300u

static inline nb_fpu nb_fpu_enter(void)
{
    nb_fpu host, ours;
    __asm__ __volatile__("fnstcw %0" : "=m"(host) : : "memory");
    ours = (nb_fpu)((host & ~NB_FPU_MODE_MASK) | NB_FPU_MODE);
    if (ours != host)
        __asm__ __volatile__("fldcw %0" : : "m"(ours) : "memory");
    return host;
}

static inline void nb_fpu_leave(nb_fpu host)
{
    nb_fpu now;
    __asm__ __volatile__("fnstcw %0" : "=m"(now) : : "memory");
    if (now != host)
        __asm__ __volatile__("fldcw %0" : : "m"(host) : "memory");
}
#else
#define NB_FPU_GUARD 0
typedef int nb_fpu;
static inline nb_fpu nb_fpu_enter(void) { return 0; }
static inline void nb_fpu_leave(nb_fpu host) { (void)host; }
#endif

#endif
