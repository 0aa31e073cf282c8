/* Small helpers shared by the heading, actuator and controller models (static inline only).
 *
 * Status codes returned by every checking function of these models, and the message helpers that
 * write the same one-line messages as auvcosim/models/errors.py (require_finite, require_range,
 * require_choice), with numbers printed as Python's repr() prints them, so that a refusal reads
 * the same whichever twin made it.
 *
 * Python semantics that C does not share, spelled out here once:
 *   py_min(a, b)   min(a, b): a unless b < a (so a NaN in b is never chosen; a NaN in a is kept)
 *   py_repr(x)     repr(float): the shortest digits that read back as x, fixed notation for
 *                  decimal exponents -5 < E < 16, else d.ddde+XX; "nan", "inf", "-inf", "-0.0".
 */
#ifndef AUV_COMMON_H
#define AUV_COMMON_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define AUV_OK 0         /* success */
#define AUV_E_PARAM 1    /* a parameter or input refused (Python: ParameterError) */
#define AUV_E_DIVERGED 2 /* a state or output became NaN or infinite (Python: DivergenceError) */
#define AUV_E_INTERNAL 3 /* an error Python reports as another exception (e.g. OverflowError) */

#define AUV_REPR_LEN 32  /* enough for any py_repr() */
#define AUV_MSG_LEN 1024 /* enough for any message of these models */

/* Python's min(a, b) for two floats. */
static inline double py_min(double a, double b) { return b < a ? b : a; }

/* Python's repr() of a float into buf (at least AUV_REPR_LEN bytes); returns buf.
 * The digits are the shortest that read back as x and, of those, the closest to x (David Gay's
 * mode 0, what CPython uses): at each length the correctly rounded decimal is tried, then its
 * neighbour on the other side of x (needed where x is a power of two: the gap below x is half
 * the gap above it). */
static inline char *py_repr(double x, char *buf) {
    char tmp[48], digits[24];
    int p, e = 0, nd = 0, i, k, found = 0;
    const char *q;
    char *o = buf;
    if (isnan(x)) return strcpy(buf, "nan");
    if (isinf(x)) return strcpy(buf, x > 0 ? "inf" : "-inf");
    if (signbit(x)) *o++ = '-';
    x = fabs(x);
    if (x == 0.0) {
        strcpy(o, "0.0");
        return buf;
    }
    for (p = 0; p < 17 && !found; p++) {
        unsigned long long mant = 0, other;
        snprintf(tmp, sizeof tmp, "%.*e", p, x);
        nd = 0;
        for (q = tmp; *q && *q != 'e'; q++)
            if (*q >= '0' && *q <= '9') {
                digits[nd++] = *q;
                mant = 10 * mant + (unsigned long long)(*q - '0');
            }
        digits[nd] = '\0';
        e = atoi(q + 1);
        if (strtod(tmp, NULL) == x) {
            found = 1;
            break;
        }
        other = strtod(tmp, NULL) > x ? mant - 1 : mant + 1; /* the neighbour on the other side of x */
        snprintf(tmp, sizeof tmp, "%llue%d", other, e - p);
        if (strtod(tmp, NULL) == x) {
            nd = snprintf(digits, sizeof digits, "%llu", other);
            e = e - p + nd - 1;
            found = 1;
        }
    }
    while (nd > 1 && digits[nd - 1] == '0') nd--;
    digits[nd] = '\0';
    k = e + 1; /* position of the decimal point after the first k digits */
    if (k <= -4 || k > 16) {
        *o++ = digits[0];
        if (nd > 1) {
            *o++ = '.';
            for (i = 1; i < nd; i++) *o++ = digits[i];
        }
        sprintf(o, "e%c%02d", e < 0 ? '-' : '+', e < 0 ? -e : e);
    } else if (k <= 0) {
        *o++ = '0';
        *o++ = '.';
        for (i = 0; i < -k; i++) *o++ = '0';
        strcpy(o, digits);
    } else if (k >= nd) {
        strcpy(o, digits);
        o += nd;
        for (i = nd; i < k; i++) *o++ = '0';
        strcpy(o, ".0");
    } else {
        for (i = 0; i < k; i++) *o++ = digits[i];
        *o++ = '.';
        strcpy(o, digits + k);
    }
    return buf;
}

/* errors.require_finite: AUV_OK, or AUV_E_PARAM with the message in msg. */
static inline int auv_require_finite(const char *name, double value, char *msg, size_t n) {
    char r[AUV_REPR_LEN];
    if (isfinite(value)) return AUV_OK;
    if (msg && n) snprintf(msg, n, "%s = %s is not allowed: it must be a finite real number", name, py_repr(value, r));
    return AUV_E_PARAM;
}

/* errors.require_range for a float and float bounds (has_low / has_high 0: that end is None). */
static inline int auv_require_range(const char *name, double value, int has_low, double low, int has_high,
                                    double high, int low_open, int high_open, const char *unit, char *msg,
                                    size_t n) {
    char rv[AUV_REPR_LEN], rl[AUV_REPR_LEN], rh[AUV_REPR_LEN];
    int ok = 1;
    if (auv_require_finite(name, value, msg, n)) return AUV_E_PARAM;
    if (has_low) ok = ok && (low_open ? value > low : value >= low);
    if (has_high) ok = ok && (high_open ? value < high : value <= high);
    if (ok) return AUV_OK;
    if (msg && n) {
        const char *sp = (unit && unit[0]) ? " " : "";
        const char *u = unit ? unit : "";
        snprintf(msg, n, "%s = %s%s%s is out of range: allowed %s%s, %s%s%s%s", name, py_repr(value, rv), sp, u,
                 (low_open || !has_low) ? "(" : "[", has_low ? py_repr(low, rl) : "-inf",
                 has_high ? py_repr(high, rh) : "+inf", (high_open || !has_high) ? ")" : "]", sp, u);
    }
    return AUV_E_PARAM;
}

/* errors.require_range for an integer and closed integer bounds, no unit. */
static inline int auv_require_range_int(const char *name, long long value, long long low, long long high, char *msg,
                                        size_t n) {
    if (value >= low && value <= high) return AUV_OK;
    if (msg && n) snprintf(msg, n, "%s = %lld is out of range: allowed [%lld, %lld]", name, value, low, high);
    return AUV_E_PARAM;
}

/* errors.require_choice for an integer value and the choices 0..count-1 described by meaning[]. */
static inline int auv_require_choice(const char *name, long long value, const char *const *meaning, int count,
                                     char *msg, size_t n) {
    int i;
    size_t len;
    if (value >= 0 && value < count) return AUV_OK;
    if (msg && n) {
        len = (size_t)snprintf(msg, n, "%s = %lld is not allowed: allowed values are ", name, value);
        for (i = 0; i < count && len < n; i++)
            len += (size_t)snprintf(msg + len, n - len, "%s%d (%s)", i ? ", " : "", i, meaning[i]);
    }
    return AUV_E_PARAM;
}

/* errors.require_all_finite: the first non-finite value of values[0..count-1] is named. */
static inline int auv_require_all_finite(const char *const *names, const double *values, int count, char *msg,
                                         size_t n) {
    int i;
    for (i = 0; i < count; i++)
        if (auv_require_finite(names[i], values[i], msg, n)) return AUV_E_PARAM;
    return AUV_OK;
}

/* The check of a communication step size every model's step() makes first: ``if not h > 0.0:
 * require_range("step size", h, low=0.0, low_open=True, unit="s")`` (h = +inf passes, as in Python). */
static inline int auv_check_step_size(double h, char *msg, size_t n) {
    if (h > 0.0) return AUV_OK;
    return auv_require_range("step size", h, 1, 0.0, 0, 0.0, 1, 0, "s", msg, n);
}

#endif
