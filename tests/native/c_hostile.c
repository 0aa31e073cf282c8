/*
 * Hostile calls into a native FMU's C layer, linked with the FMU's sources (not dlopened) so that
 * AddressSanitizer and UndefinedBehaviorSanitizer see every access (test_native_sanitizers.py
 * compiles it with -fsanitize=address,undefined). Every call is made in a fixed order and its status
 * checked; exit status 0 when all are as expected, else 1 naming the first that is not.
 *
 *   c_hostile GUID RESOURCE_URI     (the heading plant: value reference 14 is the output psi,
 *                                    13 the Integer parameter n_substeps, 0 the input delta_r)
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *C;
typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *alloc, *free_, *step_finished, *env;
} callbacks;
static int nlog;
static void logger(void *e, const char *n, int s, const char *c, const char *m, ...)
{
    (void)e, (void)n, (void)s, (void)c;
    nlog += m != NULL;
}
C fmi2Instantiate(const char *, int, const char *, const char *, const callbacks *, int, int);
void fmi2FreeInstance(C);
int fmi2SetupExperiment(C, int, double, double, int, double);
int fmi2EnterInitializationMode(C);
int fmi2ExitInitializationMode(C);
int fmi2Terminate(C);
int fmi2Reset(C);
int fmi2SetReal(C, const unsigned *, size_t, const double *);
int fmi2GetReal(C, const unsigned *, size_t, double *);
int fmi2SetInteger(C, const unsigned *, size_t, const int *);
int fmi2GetString(C, const unsigned *, size_t, const char **);
int fmi2DoStep(C, double, double, int);
int fmi2GetFMUstate(C, void **);
int fmi2SetFMUstate(C, void *);
int fmi2FreeFMUstate(C, void **);
int fmi2SerializedFMUstateSize(C, void *, size_t *);
int fmi2SerializeFMUstate(C, void *, char *, size_t);
int fmi2DeSerializeFMUstate(C, const char *, size_t, void **);
int fmi2SetDebugLogging(C, int, size_t, const char *const *);

static int failures;
#define EXPECT(call, want)                                                                                         \
    do {                                                                                                           \
        int got_ = (call);                                                                                         \
        if (got_ != (want)) {                                                                                      \
            fprintf(stderr, "%s returned %d, expected %d\n", #call, got_, (want));                                 \
            failures++;                                                                                            \
        }                                                                                                          \
    } while (0)

int main(int argc, char **argv)
{
    if (argc != 3)
        return 2;
    callbacks cb = {logger, 0, 0, 0, 0};
    const char *guid = argv[1], *res = argv[2];
    if (fmi2Instantiate("x", 1, "{bad}", res, &cb, 0, 1) || fmi2Instantiate("x", 1, guid, "file:///nowhere", &cb, 0, 1) ||
        fmi2Instantiate(NULL, 1, guid, res, &cb, 0, 1) || fmi2Instantiate("x", 1, guid, res, NULL, 0, 1)) {
        fprintf(stderr, "a bad instantiation was accepted\n");
        return 1;
    }
    C c = fmi2Instantiate("x", 1, guid, res, &cb, 0, 1);
    if (!c)
        return 1;
    unsigned bad[3] = {0, 99999, 4000000000u}, psi = 14, nsub = 13, in = 0;
    double v[3] = {1, 2, 3};
    int iv[2] = {0, 8};
    const char *cats[2] = {"nope", NULL};
    EXPECT(fmi2SetReal(c, NULL, 3, v), 3);
    EXPECT(fmi2SetReal(c, bad, 3, NULL), 3);
    EXPECT(fmi2SetReal(c, bad, 3, v), 3);
    EXPECT(fmi2GetReal(c, bad + 1, 2, v), 3);
    EXPECT(fmi2GetString(c, bad, 1, NULL), 3);
    EXPECT(fmi2SetInteger(c, bad, 2, iv), 3);
    EXPECT(fmi2SetDebugLogging(c, 1, 2, cats), 3);
    EXPECT(fmi2SetDebugLogging(c, 1, 5, NULL), 3);
    EXPECT(fmi2DoStep(c, 0, 0.001, 1), 3);
    void *st = NULL;
    EXPECT(fmi2GetFMUstate(c, &st), 0); /* before initialization: a valid state */
    EXPECT(fmi2SetupExperiment(c, 0, 0, 0, 0, 0), 0);
    EXPECT(fmi2EnterInitializationMode(c), 0);
    EXPECT(fmi2SetInteger(c, &nsub, 1, iv), 0); /* n_substeps = 0: refused when initialization ends */
    EXPECT(fmi2GetReal(c, &psi, 1, v), 0);
    EXPECT(fmi2ExitInitializationMode(c), 3);
    EXPECT(fmi2DoStep(c, 0, 0.001, 1), 2);
    EXPECT(fmi2Reset(c), 0);
    EXPECT(fmi2SetupExperiment(c, 0, 0, 0, 0, 0), 0);
    EXPECT(fmi2EnterInitializationMode(c), 0);
    EXPECT(fmi2ExitInitializationMode(c), 0);
    EXPECT(fmi2DoStep(c, 0, -1, 1), 2);
    EXPECT(fmi2DoStep(c, 0, 1e-3, 1), 0);
    double nan = strtod("nan", NULL);
    EXPECT(fmi2SetReal(c, &in, 1, &nan), 0);
    EXPECT(fmi2DoStep(c, 0.001, 1e-3, 1), 2);
    EXPECT(fmi2SetReal(c, &in, 1, v), 0);
    size_t n = 0;
    EXPECT(fmi2SerializedFMUstateSize(c, st, &n), 0);
    char *b = (char *)malloc(n);
    EXPECT(fmi2SerializeFMUstate(c, st, b, n), 0);
    EXPECT(fmi2SerializeFMUstate(c, st, b, n - 1), 3);
    for (size_t cut = 0; cut < n; cut += 5) {
        void *s2 = NULL;
        EXPECT(fmi2DeSerializeFMUstate(c, b, cut, &s2), 3);
    }
    for (size_t k = 0; k < n; k++) { /* every byte altered: the CRC (or the header) refuses it */
        void *s2 = NULL;
        b[k] ^= 0x55;
        EXPECT(fmi2DeSerializeFMUstate(c, b, n, &s2), 3);
        b[k] ^= 0x55;
    }
    void *s3 = NULL;
    EXPECT(fmi2DeSerializeFMUstate(c, b, n, &s3), 0);
    EXPECT(fmi2SetFMUstate(c, s3), 0);
    EXPECT(fmi2SetFMUstate(c, (void *)0x1234), 3);
    EXPECT(fmi2FreeFMUstate(c, &st), 0);
    EXPECT(fmi2FreeFMUstate(c, &s3), 0);
    EXPECT(fmi2FreeFMUstate(c, &st), 0); /* NULL now: ignored */
    for (int k = 0; k < 200; k++)
        fmi2DoStep(c, k * 0.01, 0.01, 1);
    EXPECT(fmi2Terminate(c), 0);
    EXPECT(fmi2DoStep(c, 2, 0.01, 1), 3);
    fmi2FreeInstance(c);
    fmi2FreeInstance(c);
    EXPECT(fmi2DoStep(c, 2, 0.01, 1), 3);
    free(b);
    if (nlog < 10) {
        fprintf(stderr, "only %d messages logged\n", nlog);
        failures++;
    }
    return failures ? 1 : 0;
}
