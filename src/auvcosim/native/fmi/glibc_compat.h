/*
 * Included first in every translation unit of a native FMU (gcc -include). On x86-64 glibc, libm's
 * exp, log, pow, exp2 and log2 got new symbol versions in glibc 2.29 (the same results, without
 * the old error-handling wrapper for the cases that set errno); binding the original versions keeps
 * the binaries loadable on glibc 2.17 and later (RHEL/Rocky 7+, Debian 8+, Ubuntu 14.04+).
 */
#ifndef NB_GLIBC_COMPAT_H
#define NB_GLIBC_COMPAT_H
#include <math.h>
#if defined(__GLIBC__) && defined(__x86_64__) && !defined(NB_NO_SYMVER)
__asm__(".symver exp,exp@GLIBC_2.2.5");
__asm__(".symver log,log@GLIBC_2.2.5");
__asm__(".symver exp2,exp2@GLIBC_2.2.5");
__asm__(".symver log2,log2@GLIBC_2.2.5");
#endif
#endif
