/* The master's compiled stepping loop, for systems whose FMUs are all native FMI 2.0 or 3.0 ones.
 *
 * It makes exactly the calls and element copies of the Python loop (loops.py over the phases of
 * phases.py), in the same order and with the same floating-point operations, for a range of macro
 * steps, and returns to Python at the end of the range, when the row buffer is full, or at the
 * first FMI call that does not return fmi2OK (docs/master.md, "Kernel"). It must be compiled
 * without fast-math and without contraction into fused multiply-adds (kernel.py does).
 *
 * The program is data: per phase of the rate pattern an array of operations, built by kernel.py
 * from the tuples phases.py generates. Nothing here allocates, and nothing keeps state between
 * calls but what the caller passes.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

typedef int (*auv_get_fn)(void *c, const unsigned int *vr, size_t n, void *values);
typedef int (*auv_set_fn)(void *c, const unsigned int *vr, size_t n, const void *values);
typedef int (*auv_step_fn)(void *c, double t, double h, int no_prior);
/* FMI 3.0: getters and setters take nValues; fmi3DoStep has four out-parameters */
typedef int (*auv_get3_fn)(void *c, const unsigned int *vr, size_t n, void *values, size_t n_values);
typedef int (*auv_set3_fn)(void *c, const unsigned int *vr, size_t n, const void *values, size_t n_values);
typedef int (*auv_step3_fn)(void *c, double t, double h, _Bool no_prior, _Bool *event, _Bool *terminate,
                            _Bool *early_return, double *last_time);

enum { AUV_SET = 0, AUV_GET = 1, AUV_STEP = 2, AUV_RECORD = 3, AUV_SET3 = 4, AUV_GET3 = 5, AUV_STEP3 = 6 };
enum { AUV_COPY_F64 = 0, AUV_COPY_I32 = 1, AUV_AFFINE_F64 = 2, AUV_COPY_I64 = 3 };
enum { AUV_DONE = 0, AUV_STATUS = 1, AUV_FULL = 2 };
/* fmi3DoStep succeeded but set terminateSimulation (fmitypes.TERMINATE_REQUESTED; not an FMI status) */
#define AUV_TERMINATE_REQUESTED 6

/* one element copied into an input buffer before its set call */
typedef struct {
    int64_t kind;    /* AUV_COPY_F64, AUV_COPY_I32, AUV_COPY_I64 or AUV_AFFINE_F64 */
    void *dst;
    const void *src;
    double a, b;     /* AUV_AFFINE_F64: dst = a * src + b */
} auv_copy;

typedef struct {
    int64_t kind;    /* AUV_SET, AUV_GET, AUV_STEP, AUV_RECORD; AUV_SET3, AUV_GET3, AUV_STEP3 (FMI 3.0) */
    void *fn;        /* the FMU's function */
    void *c;         /* its component */
    const unsigned int *vr;
    size_t n;
    void *values;
    const auv_copy *copies;  /* AUV_SET: made before the call */
    int64_t n_copies;
    double dt;       /* AUV_STEP: the communication step */
    size_t n_values; /* AUV_SET3, AUV_GET3: nValues (array elements included) */
} auv_op;

typedef struct {
    const auv_op *ops;
    int64_t n_ops;
} auv_phase;

typedef struct {
    const auv_phase *phases;  /* k < regular_until: phases[k % period]; else phases[tail + k - regular_until] */
    int64_t period, regular_until, tail;
    double t0, h;
    int64_t record_every, record_shift;  /* a row is recorded at AUV_RECORD when (k + shift) % every == 0 */
    void *const *views;       /* the buffers copied, one after the other, into a row */
    const size_t *view_bytes;
    int64_t n_views;
    size_t row_bytes;
    unsigned char *rows;      /* row buffer of the caller */
} auv_kernel;

/* where a call of auv_kernel_run stopped; k and op are also kept up to date before every FMI call,
 * so that another thread can tell which call hangs */
typedef struct {
    volatile int64_t k;
    volatile int64_t op;
    volatile int64_t rows;   /* rows written into the row buffer by this call */
    int64_t status;          /* AUV_STATUS: the FMI status returned */
} auv_where;

int64_t auv_kernel_run(const auv_kernel *K, int64_t k, int64_t op, int64_t k_end, int64_t capacity, auv_where *w);
int64_t auv_kernel_layout(void);

/* The sizes of the structures, checked by kernel.py against its own before the first call. */
int64_t auv_kernel_layout(void) {
    return (int64_t)(sizeof(auv_copy) + 1000 * sizeof(auv_op) + 1000000 * sizeof(auv_phase)) +
           (int64_t)1000000000 * (int64_t)(sizeof(auv_kernel) + 1000 * sizeof(auv_where));
}

/* Run macro steps k (from operation op) .. k_end - 1. Returns AUV_DONE (w->k = k_end), AUV_STATUS
 * (the call of operation w->op at step w->k returned w->status != fmi2OK) or AUV_FULL (capacity
 * rows written; resume at w->op of step w->k). */
int64_t auv_kernel_run(const auv_kernel *K, int64_t k, int64_t op, int64_t k_end, int64_t capacity, auv_where *w) {
    int64_t rows = 0;
    unsigned char *row = K->rows;
    w->rows = 0;
    for (; k < k_end; k++, op = 0) {
        const auv_phase *ph = k < K->regular_until ? &K->phases[k % K->period]
                                                   : &K->phases[K->tail + (k - K->regular_until)];
        const auv_op *ops = ph->ops;
        w->k = k;
        for (; op < ph->n_ops; op++) {
            const auv_op *o = &ops[op];
            int st;
            if (o->kind == AUV_SET || o->kind == AUV_SET3) {
                for (int64_t i = 0; i < o->n_copies; i++) {
                    const auv_copy *cp = &o->copies[i];
                    if (cp->kind == AUV_COPY_F64) {
                        *(double *)cp->dst = *(const double *)cp->src;
                    } else if (cp->kind == AUV_COPY_I32) {
                        *(int32_t *)cp->dst = *(const int32_t *)cp->src;
                    } else if (cp->kind == AUV_COPY_I64) {
                        *(int64_t *)cp->dst = *(const int64_t *)cp->src;
                    } else {
                        *(double *)cp->dst = cp->a * *(const double *)cp->src + cp->b;
                    }
                }
            }
            switch (o->kind) {
            case AUV_SET:
                w->op = op;
                st = ((auv_set_fn)o->fn)(o->c, o->vr, o->n, o->values);
                break;
            case AUV_GET:
                w->op = op;
                st = ((auv_get_fn)o->fn)(o->c, o->vr, o->n, o->values);
                break;
            case AUV_STEP:
                w->op = op;
                st = ((auv_step_fn)o->fn)(o->c, K->t0 + (double)k * K->h, o->dt, 1);
                break;
            case AUV_SET3:
                w->op = op;
                st = ((auv_set3_fn)o->fn)(o->c, o->vr, o->n, o->values, o->n_values);
                break;
            case AUV_GET3:
                w->op = op;
                st = ((auv_get3_fn)o->fn)(o->c, o->vr, o->n, o->values, o->n_values);
                break;
            case AUV_STEP3: {
                _Bool event = 0, terminate = 0, early = 0;
                double last = 0.0;
                w->op = op;
                st = ((auv_step3_fn)o->fn)(o->c, K->t0 + (double)k * K->h, o->dt, 1, &event, &terminate, &early, &last);
                if (st <= 1 && terminate) st = AUV_TERMINATE_REQUESTED;
                break;
            }
            default: /* AUV_RECORD */
                if ((k + K->record_shift) % K->record_every == 0) {
                    for (int64_t v = 0; v < K->n_views; v++) {
                        memcpy(row, K->views[v], K->view_bytes[v]);
                        row += K->view_bytes[v];
                    }
                    w->rows = ++rows;
                    if (rows == capacity) {
                        w->k = k;
                        w->op = op + 1;
                        return AUV_FULL;
                    }
                }
                continue;
            }
            if (st != 0) {
                w->k = k;
                w->op = op;
                w->status = st;
                return AUV_STATUS;
            }
        }
    }
    w->k = k;
    w->op = 0;
    return AUV_DONE;
}
