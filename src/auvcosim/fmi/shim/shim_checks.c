/*
 * auvcosim checking layer: the checks that need no instance state beyond the call's arguments
 * (resource locations, value references against SHIM_VARS, log categories, the call sequence)
 * and the messages that report a refusal.
 */
#include "shim_internal.h"

const char *const phase_name[] = {"the instantiated state", "initialization mode", "step mode",
                                  "the terminated state", "the fatal state"};

/* ---------------------------------------------------------------- messages */

/* FMI 2.0 logger messages are printf formats: a '%' from data must be doubled. */
static void escape_percent(char *out, size_t cap, const char *in)
{
    size_t j = 0;
    for (size_t i = 0; in[i] && j + 2 < cap; i++) {
        out[j++] = in[i];
        if (in[i] == '%')
            out[j++] = '%';
    }
    out[j] = 0;
}

/* A printable, bounded rendering of untrusted text (a GUID, a path, an identity) for messages:
 * non-printable bytes as \xNN, cut with "..." when longer than the buffer. */
void quote(char *out, size_t cap, const char *in, size_t len)
{
    static const char hex[] = "0123456789abcdef";
    size_t j = 0;
    for (size_t i = 0; i < len; i++) {
        unsigned char ch = (unsigned char)in[i];
        if (j + 4 + 4 >= cap) { /* room for one escape, "..." and the terminator */
            memcpy(out + j, "...", 3);
            j += 3;
            break;
        }
        if (ch >= 0x20 && ch < 0x7f && ch != '\\') {
            out[j++] = (char)ch;
        } else {
            out[j++] = '\\';
            out[j++] = 'x';
            out[j++] = hex[ch >> 4];
            out[j++] = hex[ch & 15];
        }
    }
    out[j] = 0;
}

static const char *status_category(fmi2Status s)
{
    switch (s) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

/* Report a refusal of this layer; errors are logged whether or not debug logging is on. */
void report(const shim_callbacks *cb, const char *instance, fmi2Status status, const char *fmt, ...)
{
    char raw[2048], msg[4096];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(raw, sizeof raw, fmt, ap);
    va_end(ap);
    if (cb && cb->logger) {
        escape_percent(msg, sizeof msg, raw);
        cb->logger(cb->componentEnvironment, instance ? instance : "", status, status_category(status), msg);
    } else {
        fprintf(stderr, "%s: %s\n", SHIM_MODEL_IDENTIFIER, raw);
    }
}

/* ---------------------------------------------------------------- resource location */

static int hexval(char ch)
{
    if (ch >= '0' && ch <= '9')
        return ch - '0';
    if (ch >= 'a' && ch <= 'f')
        return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F')
        return ch - 'A' + 10;
    return -1;
}

/* The resource folder as a plain path (malloc'd), or NULL with *why set. Accepts file URIs
 * (file:///p, file://localhost/p, file:/p; percent-decoded) and plain paths. */
char *resource_path(const char *loc, const char **why)
{
    size_t n = strlen(loc);
    char *out;
    if (n == 0) {
        *why = "it is empty";
        return NULL;
    }
    if (strncmp(loc, "file:", 5) == 0) {
        const char *p = loc + 5;
        if (strncmp(p, "//", 2) == 0) {
            p += 2;
            if (strncmp(p, "localhost/", 10) == 0)
                p += 9;
            else if (*p != '/') {
                *why = "a file URI with a host other than localhost is not a local folder";
                return NULL;
            }
        }
#ifdef _WIN32
        if (p[0] == '/' && p[1] && p[2] == ':') /* file:///C:/x -> C:/x */
            p++;
#endif
        out = (char *)malloc(strlen(p) + 1);
        if (!out) {
            *why = "out of memory";
            return NULL;
        }
        size_t j = 0;
        for (size_t i = 0; p[i]; i++) {
            if (p[i] == '%') {
                int hi = hexval(p[i + 1]), lo = hi < 0 ? -1 : hexval(p[i + 2]);
                if (hi < 0 || lo < 0 || (hi == 0 && lo == 0)) {
                    free(out);
                    *why = "it has a malformed percent escape";
                    return NULL;
                }
                out[j++] = (char)(hi * 16 + lo);
                i += 2;
            } else {
                out[j++] = p[i];
            }
        }
        out[j] = 0;
    } else {
        /* a scheme other than file: ("http://...", "ftp:...") is not a path */
        size_t k = 0;
        while (loc[k] && ((loc[k] >= 'a' && loc[k] <= 'z') || (loc[k] >= 'A' && loc[k] <= 'Z') ||
                          (k > 0 && ((loc[k] >= '0' && loc[k] <= '9') || loc[k] == '+' || loc[k] == '-' ||
                                     loc[k] == '.'))))
            k++;
#ifdef _WIN32
        int drive = (k == 1 && loc[1] == ':');
#else
        int drive = 0;
#endif
        if (k > 0 && loc[k] == ':' && !drive) {
            *why = "it is a URI of a scheme other than file";
            return NULL;
        }
        out = dup_str(loc);
        if (!out) {
            *why = "out of memory";
            return NULL;
        }
    }
    n = strlen(out);
    while (n > 1 && (out[n - 1] == '/' || out[n - 1] == '\\'))
        out[--n] = 0;
    if (n == 0) {
        free(out);
        *why = "it names no folder";
        return NULL;
    }
    if (strstr(out, "%20")) { /* pythonfmu turns every "%20" of the path into a space */
        free(out);
        *why = "the folder's path contains \"%20\", which pythonfmu would misread as a space";
        return NULL;
    }
    return out;
}

/* 0 when <folder>/slavemodule.txt names a module <folder>/<module>.py that exists, as pythonfmu
 * needs (it would crash on a folder without them), and the folder is this FMU's: the module is
 * this build's (SHIM_SLAVE_MODULE, "<modelidentifier>_<source hash>") and this build's script
 * (SHIM_BUNDLE_SCRIPT) is there. Another FMU's folder, or another build's of this FMU, would
 * otherwise have pythonfmu serve that other model under this FMU's GUID. */
int check_resources(const char *folder, char *why, size_t cap)
{
    size_t n = strlen(folder);
    char *path = (char *)malloc(n + 300);
    char module[256];
    if (!path) {
        snprintf(why, cap, "out of memory");
        return -1;
    }
    snprintf(path, n + 300, "%s/slavemodule.txt", folder);
    FILE *f = fopen(path, "rb");
    if (!f) {
        snprintf(why, cap, "it has no readable slavemodule.txt (is it this FMU's resources folder?)");
        free(path);
        return -1;
    }
    size_t got = fread(module, 1, sizeof module - 1, f);
    fclose(f);
    module[got] = 0;
    module[strcspn(module, "\r\n")] = 0;
    if (module[0] == 0 || strlen(module) > 200 || strpbrk(module, "/\\")) {
        snprintf(why, cap, "its slavemodule.txt does not name a module");
        free(path);
        return -1;
    }
    if (SHIM_SLAVE_MODULE[0] && strcmp(module, SHIM_SLAVE_MODULE) != 0) {
        char q[220];
        quote(q, sizeof q, module, strlen(module));
        snprintf(why, cap, "it is the resources folder of another FMU or another build (its slavemodule.txt names "
                 "'%s', this binary of %s serves '%s')", q, SHIM_MODEL_IDENTIFIER, SHIM_SLAVE_MODULE);
        free(path);
        return -1;
    }
    if (SHIM_BUNDLE_SCRIPT[0]) {
        snprintf(path, n + 300, "%s/%s", folder, SHIM_BUNDLE_SCRIPT);
        f = fopen(path, "rb");
        if (!f) {
            snprintf(why, cap, "this FMU's script %s is missing from it", SHIM_BUNDLE_SCRIPT);
            free(path);
            return -1;
        }
        fclose(f);
    }
    snprintf(path, n + 300, "%s/%s.py", folder, module);
    f = fopen(path, "rb");
    if (!f) {
        snprintf(why, cap, "the module %s.py named by its slavemodule.txt is missing", module);
        free(path);
        return -1;
    }
    fclose(f);
    free(path);
    return 0;
}

/* ---------------------------------------------------------------- log categories, call sequence */

int known_category(const char *cat)
{
    for (size_t i = 0; SHIM_LOG_CATEGORIES[i]; i++)
        if (strcmp(SHIM_LOG_CATEGORIES[i], cat) == 0)
            return 1;
    return 0;
}

int require_phase(shim_instance *inst, const char *fn, unsigned allowed, const char *need)
{
    if (allowed & (1u << inst->phase))
        return 1;
    REPORT(inst, fmi2Error, "%s refused: the instance is in %s; it must be %s", fn, phase_name[inst->phase], need);
    return 0;
}

/* ---------------------------------------------------------------- value references */

static const char *const type_name[] = {"?", "Real", "Integer", "Boolean", "String"};
static const char *const a_type[] = {"?", "a Real", "an Integer", "a Boolean", "a String"};

/* 1 when every reference is a variable of `type` (and, for set, settable in the current phase);
 * else 0 with a message naming the first bad reference. */
int check_refs(shim_instance *inst, const char *fn, const fmi2ValueReference vr[], size_t nvr, const void *values,
               int type, int set)
{
    if (!vr || !values) {
        REPORT(inst, fmi2Error, "%s refused: nvr = %zu with a NULL %s array", fn, nvr,
               !vr ? "value reference" : "value");
        return 0;
    }
    unsigned need = 0;
    if (set && inst->phase == TERMINATED) {
        REPORT(inst, fmi2Error, "%s refused: the instance is terminated; nothing may be set (fmi2Reset first)", fn);
        return 0;
    }
    if (set)
        need = (inst->phase == STEP_MODE) ? SHIM_SET_IN_STEP : SHIM_SET_BEFORE_STEP;
    for (size_t i = 0; i < nvr; i++) {
        fmi2ValueReference r = vr[i];
        if (r < SHIM_NVR && SHIM_VARS[r].type == type) {
            if (!set || (SHIM_VARS[r].set & need))
                continue;
            REPORT(inst, fmi2Error, "%s refused: value reference %u (%s variable '%s') may not be set in %s (FMI 2.0: "
                   "%s); nothing was set", fn, r, type_name[type], SHIM_VARS[r].name, phase_name[inst->phase],
                   inst->phase == STEP_MODE ? "after initialization only inputs and tunable parameters"
                                            : "before and during initialization only inputs and variables with a "
                                              "start value (initial exact or approx)");
            return 0;
        }
        if (r < SHIM_NVR && SHIM_VARS[r].name) {
            REPORT(inst, fmi2Error, "%s refused: value reference %u is the %s variable '%s', not %s variable of %s; "
                   "nothing was %s", fn, r, type_name[SHIM_VARS[r].type], SHIM_VARS[r].name, a_type[type],
                   SHIM_MODEL_IDENTIFIER, set ? "set" : "read");
        } else {
            REPORT(inst, fmi2Error, "%s refused: value reference %u is not %s variable of %s (no variable has this "
                   "value reference); nothing was %s", fn, r, a_type[type], SHIM_MODEL_IDENTIFIER,
                   set ? "set" : "read");
        }
        return 0;
    }
    return 1;
}
