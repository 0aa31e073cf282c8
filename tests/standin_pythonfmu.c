/*
 * A do-nothing stand-in for pythonfmu's library (every FMI function returns fmi2OK), so that the
 * checking layer can be run where pythonfmu cannot (tests/test_win64.py: under Wine).
 */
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
