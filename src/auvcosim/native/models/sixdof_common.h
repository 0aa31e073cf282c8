/* Helpers shared by the native 6-DOF plant (sixdof.c) and climb guidance (guidance.c).
 *
 * Messages. The Python models name a refused value with repr(): the shortest decimal string that
 * reads back as the same double, "1.0", "1e-05", "-inf", "nan". sixdof_repr() writes exactly that,
 * so that a C model's message is the Python model's message, character for character. The message
 * buffers are the caller's (no global state): sixdof_msg appends to one, truncating at its size and
 * always leaving it NUL-terminated.
 *
 * Static inline only: each model file stays self-contained and no symbol is exported from here.
 */
#ifndef SIXDOF_COMMON_H
#define SIXDOF_COMMON_H

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Bytes a repr of a double can take ("-2.2250738585072014e-308" is 24) plus the NUL. */
#define SIXDOF_REPR_SIZE 32

/* For sixdof_repr: when x is a power of two its rounding interval reaches twice as far above as
 * below, so the nearest prec-digit decimal (tmp, "d.ddde+XX") may miss it while the next one up
 * reads back as x; dtoa then gives that one. Replace tmp by it and return 1 if it reads back. */
static inline int sixdof_repr_round_up(char *tmp, double x)
{
    char up[SIXDOF_REPR_SIZE];
    char *e = strchr(tmp, 'e');
    int i, exp10 = atoi(e + 1);
    size_t len = (size_t)(e - tmp);
    memcpy(up, tmp, len);
    for (i = (int)len - 1; i >= 0; --i) { /* add one unit in the last digit, carrying */
        if (up[i] == '.')
            continue;
        if (up[i] != '9') {
            ++up[i];
            break;
        }
        up[i] = '0';
    }
    if (i < 0) { /* 9.99 -> 10.0: 1.00 with the exponent one up */
        up[0] = '1';
        ++exp10;
    }
    snprintf(up + len, sizeof up - len, "e%+03d", exp10);
    if (strtod(up, NULL) != x)
        return 0;
    strcpy(tmp, up);
    return 1;
}

/* Python's repr(float x) into buf (SIXDOF_REPR_SIZE bytes); returns buf.
 *
 * The digits are the shortest that round-trip (the first precision 1..17 whose %.*e reads back
 * as x: for every double that is a round-trippable string closest to x, which is what CPython's
 * dtoa mode 0 gives), laid out as float_repr_style 'short' does: fixed notation with at least one
 * digit after the point when the decimal exponent e (x = d.ddd * 10^e) is in [-4, 15], else
 * d.ddde+XX with at least two exponent digits. */
static inline const char *sixdof_repr(double x, char *buf)
{
    char tmp[SIXDOF_REPR_SIZE];
    char digits[20];
    int nd = 0, exp10 = 0, prec, i;
    char *p = buf;
    if (isnan(x)) {
        strcpy(buf, "nan");
        return buf;
    }
    if (isinf(x)) {
        strcpy(buf, x < 0 ? "-inf" : "inf");
        return buf;
    }
    if (signbit(x)) {
        *p++ = '-';
        x = -x;
    }
    if (x == 0.0) {
        strcpy(p, "0.0");
        return buf;
    }
    for (prec = 1; prec <= 17; ++prec) {
        snprintf(tmp, sizeof tmp, "%.*e", prec - 1, x);
        if (strtod(tmp, NULL) == x || sixdof_repr_round_up(tmp, x))
            break;
    }
    /* tmp = "d.ddde[+-]XX": collect the digits and the exponent */
    for (i = 0; tmp[i] != 'e'; ++i)
        if (tmp[i] != '.')
            digits[nd++] = tmp[i];
    exp10 = atoi(tmp + i + 1);
    while (nd > 1 && digits[nd - 1] == '0') /* %.*e may pad with zeros; repr does not */
        --nd;
    digits[nd] = '\0';
    if (exp10 < -4 || exp10 > 15) {
        *p++ = digits[0];
        if (nd > 1) {
            *p++ = '.';
            memcpy(p, digits + 1, (size_t)(nd - 1));
            p += nd - 1;
        }
        sprintf(p, "e%c%02d", exp10 < 0 ? '-' : '+', exp10 < 0 ? -exp10 : exp10);
    } else if (exp10 < 0) { /* 0.000ddd */
        *p++ = '0';
        *p++ = '.';
        for (i = 0; i < -exp10 - 1; ++i)
            *p++ = '0';
        memcpy(p, digits, (size_t)nd);
        p[nd] = '\0';
    } else if (exp10 + 1 < nd) { /* ddd.ddd */
        memcpy(p, digits, (size_t)(exp10 + 1));
        p += exp10 + 1;
        *p++ = '.';
        memcpy(p, digits + exp10 + 1, (size_t)(nd - exp10 - 1));
        p[nd - exp10 - 1] = '\0';
    } else { /* ddd000.0 */
        memcpy(p, digits, (size_t)nd);
        p += nd;
        for (i = 0; i < exp10 + 1 - nd; ++i)
            *p++ = '0';
        strcpy(p, ".0");
    }
    return buf;
}

/* Append printf-formatted text to the message msg of size n (nothing if msg is NULL or n is 0). */
static inline void sixdof_msg(char *msg, size_t n, const char *fmt, ...)
{
    size_t used;
    va_list ap;
    if (msg == NULL || n == 0)
        return;
    for (used = 0; used < n && msg[used] != '\0'; ++used)
        ;
    if (used >= n - 1) {
        msg[n - 1] = '\0';
        return;
    }
    va_start(ap, fmt);
    vsnprintf(msg + used, n - used, fmt, ap);
    va_end(ap);
}

/* Start a message: empty it (msg may be NULL). */
static inline void sixdof_msg_clear(char *msg, size_t n)
{
    if (msg != NULL && n > 0)
        msg[0] = '\0';
}

#endif /* SIXDOF_COMMON_H */
