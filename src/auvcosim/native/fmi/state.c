/*
 * FMU states of the native FMUs: the serialized format of every auvcosim FMU (see
 * auvcosim/fmi/state.py; integers little-endian):
 *
 *     offset   size  field
 *     0        4     magic "AUVS"
 *     4        2     format version, 1
 *     6        2     L_id: length of the identity
 *     8        4     CRC-32 (zlib's) of bytes [16, end)
 *     12       4     L_p: length of the payload
 *     16       L_id  identity "<modelIdentifier>:<12-hex hash>" (NB_IDENTITY)
 *     16+L_id  L_p   payload
 *
 * The payload of a native FMU is binary (a pythonfmu FMU's is JSON; the identities differ, so
 * neither accepts the other's):
 *
 *     u32 number of variables, u32 model state size, f64 t0, u8 initialized, u8 has_model,
 *     u8 phase-independent flags (0), u8 0, u32 error length, then every input and parameter in
 *     value-reference order (Real: f64, Integer and Boolean: i32), the error message, the model
 *     state (be->state_size bytes, present when has_model = 1).
 *
 * Restoring checks the header, the identity, every length and flag, makes a model from the saved
 * values (the model's own parameter checks) and hands it the saved model state (the backend's
 * checks) before anything of the instance changes: a refused state leaves it exactly as it was.
 * An in-memory FMU state (fmi2GetFMUstate) is the same bytes.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_table.h"
#include "instance.h"

#define HEADER 16
#define FIXED 24 /* payload bytes before the values */

static uint32_t crc32_of(const unsigned char *p, size_t n)
{
    uint32_t crc = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; i++) {
        crc ^= p[i];
        for (int k = 0; k < 8; k++)
            crc = (crc & 1u) ? 0xEDB88320u ^ (crc >> 1) : crc >> 1; /* zlib's reflected polynomial */
    }
    return crc ^ 0xFFFFFFFFu;
}

static void put16(unsigned char *p, unsigned v) { p[0] = (unsigned char)v, p[1] = (unsigned char)(v >> 8); }
static void put32(unsigned char *p, uint32_t v)
{
    for (int i = 0; i < 4; i++)
        p[i] = (unsigned char)(v >> (8 * i));
}
static uint32_t get32(const unsigned char *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}
static void put64(unsigned char *p, uint64_t v)
{
    for (int i = 0; i < 8; i++)
        p[i] = (unsigned char)(v >> (8 * i));
}
static uint64_t get64(const unsigned char *p)
{
    uint64_t v = 0;
    for (int i = 7; i >= 0; i--)
        v = v << 8 | p[i];
    return v;
}
static void putf(unsigned char *p, double x)
{
    uint64_t v;
    memcpy(&v, &x, 8);
    put64(p, v);
}
static double getf(const unsigned char *p)
{
    uint64_t v = get64(p);
    double x;
    memcpy(&x, &v, 8);
    return x;
}

static size_t values_size(const nb_backend *be)
{
    size_t n = 0;
    for (unsigned vr = 0; vr < be->nvars; vr++)
        if (be->vars[vr].kind != NB_OUTPUT)
            n += be->vars[vr].type == NB_REAL ? 8 : 4;
    return n;
}

int nb_state_save(nb_instance *inst, unsigned char **bytes, size_t *size)
{
    const nb_backend *be = inst->be;
    size_t lid = strlen(NB_IDENTITY);
    size_t lerr = inst->error ? strlen(inst->error) : 0;
    size_t lmodel = inst->has_model ? be->state_size : 0;
    size_t lp = FIXED + values_size(be) + lerr + lmodel;
    size_t total = HEADER + lid + lp;
    unsigned char *b = (unsigned char *)calloc(1, total);
    if (!b)
        return -1;
    memcpy(b, "AUVS", 4);
    put16(b + 4, 1);
    put16(b + 6, (unsigned)lid);
    put32(b + 12, (uint32_t)lp);
    memcpy(b + HEADER, NB_IDENTITY, lid);
    unsigned char *p = b + HEADER + lid;
    put32(p, be->nvars);
    put32(p + 4, (uint32_t)be->state_size);
    putf(p + 8, inst->t0);
    p[16] = (unsigned char)inst->initialized;
    p[17] = (unsigned char)inst->has_model;
    put32(p + 20, (uint32_t)lerr);
    p += FIXED;
    for (unsigned vr = 0; vr < be->nvars; vr++) {
        if (be->vars[vr].kind == NB_OUTPUT)
            continue;
        if (be->vars[vr].type == NB_REAL) {
            putf(p, inst->r[vr]);
            p += 8;
        } else {
            put32(p, (uint32_t)inst->iv[vr]);
            p += 4;
        }
    }
    if (lerr)
        memcpy(p, inst->error, lerr);
    p += lerr;
    if (lmodel) {
        /* the backend writes into a zeroed buffer, so padding bytes are zero */
        be->save(inst->model, p);
    }
    put32(b + 8, crc32_of(b + HEADER, total - HEADER));
    *bytes = b;
    *size = total;
    return 0;
}

static void quote(char *out, size_t cap, const unsigned char *in, size_t len)
{
    static const char hex[] = "0123456789abcdef";
    size_t j = 0;
    for (size_t i = 0; i < len; i++) {
        unsigned char ch = in[i];
        if (j + 8 >= cap) {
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

/* NULL when the bytes are a well-formed state of this FMU (header, lengths, CRC, identity), else
 * why not (in buf) */
const char *nb_state_format_problem(const unsigned char *b, size_t size, char *buf, size_t cap)
{
    if (size < HEADER) {
        snprintf(buf, cap, "too short: %zu bytes, the header alone has 16", size);
        return buf;
    }
    if (memcmp(b, "AUVS", 4) != 0) {
        char q[40];
        quote(q, sizeof q, b, 4);
        snprintf(buf, cap, "bad magic '%s' (expected 'AUVS'): not a serialized state of an auvcosim FMU", q);
        return buf;
    }
    unsigned version = (unsigned)b[4] | (unsigned)b[5] << 8;
    if (version != 1) {
        snprintf(buf, cap, "format version %u, this FMU reads version 1 only", version);
        return buf;
    }
    size_t lid = (size_t)b[6] | (size_t)b[7] << 8;
    uint32_t crc = get32(b + 8);
    size_t lp = get32(b + 12);
    if (HEADER + lid + lp != size) {
        snprintf(buf, cap, "length mismatch: the header announces 16 + %zu + %zu = %zu bytes, %zu given", lid, lp,
                 HEADER + lid + lp, size);
        return buf;
    }
    uint32_t got = crc32_of(b + HEADER, size - HEADER);
    if (got != crc) {
        snprintf(buf, cap,
                 "checksum mismatch: CRC-32 of bytes 16..%zu is 0x%08x, the header says 0x%08x (the bytes were altered)",
                 size, (unsigned)got, (unsigned)crc);
        return buf;
    }
    if (lid != strlen(NB_IDENTITY) || memcmp(b + HEADER, NB_IDENTITY, lid) != 0) {
        char q[200];
        quote(q, sizeof q, b + HEADER, lid);
        snprintf(buf, cap, "the state belongs to '%s', this FMU is '%s' (another FMU or another build)", q,
                 NB_IDENTITY);
        return buf;
    }
    return NULL;
}

int nb_state_load(nb_instance *inst, const unsigned char *b, size_t size, char *why, size_t cap)
{
    const nb_backend *be = inst->be;
    if (nb_state_format_problem(b, size, why, cap))
        return -1;
    size_t lid = (size_t)b[6] | (size_t)b[7] << 8;
    const unsigned char *p = b + HEADER + lid;
    size_t lp = size - HEADER - lid;
    size_t lvals = values_size(be);
    if (lp < FIXED + lvals) {
        snprintf(why, cap, "the payload has %zu bytes, a state of this FMU has at least %zu", lp, FIXED + lvals);
        return -1;
    }
    if (get32(p) != be->nvars || get32(p + 4) != be->state_size) {
        snprintf(why, cap, "the payload describes %u variables and a model state of %u bytes, this FMU has %u and %zu",
                 (unsigned)get32(p), (unsigned)get32(p + 4), be->nvars, be->state_size);
        return -1;
    }
    double t0 = getf(p + 8);
    int initialized = p[16], has_model = p[17];
    size_t lerr = get32(p + 20);
    if (initialized > 1 || has_model > 1 || p[18] || p[19]) {
        snprintf(why, cap, "the payload's flags are not 0 or 1");
        return -1;
    }
    size_t lmodel = has_model ? be->state_size : 0;
    if (lp != FIXED + lvals + lerr + lmodel) {
        snprintf(why, cap, "the payload has %zu bytes, its fields announce %zu", lp, FIXED + lvals + lerr + lmodel);
        return -1;
    }
    if (!isfinite(t0)) {
        snprintf(why, cap, "the start time is not finite");
        return -1;
    }
    if (lerr && has_model) {
        snprintf(why, cap, "inconsistent state: an unusable instance with a model state");
        return -1;
    }
    if (has_model && !initialized) {
        snprintf(why, cap, "inconsistent state: a model state before initialization ended");
        return -1;
    }
    const unsigned char *err = p + FIXED + lvals;
    for (size_t i = 0; i < lerr; i++)
        if (err[i] == 0) {
            snprintf(why, cap, "the error message holds a NUL byte");
            return -1;
        }
    double *r = (double *)malloc(be->nvars * sizeof(double));
    int *iv = (int *)malloc(be->nvars * sizeof(int));
    char *error = lerr ? (char *)malloc(lerr + 1) : NULL;
    if (!r || !iv || (lerr && !error)) {
        free(r), free(iv), free(error);
        snprintf(why, cap, "out of memory");
        return -1;
    }
    const unsigned char *q = p + FIXED;
    for (unsigned vr = 0; vr < be->nvars; vr++) {
        r[vr] = be->vars[vr].type == NB_REAL ? NB_TABLE[vr].start : 0.0;
        iv[vr] = be->vars[vr].type == NB_REAL ? 0 : (int)NB_TABLE[vr].start;
        if (be->vars[vr].kind == NB_OUTPUT)
            continue;
        if (be->vars[vr].type == NB_REAL) {
            r[vr] = getf(q);
            q += 8;
        } else {
            iv[vr] = (int)get32(q);
            q += 4;
            if (be->vars[vr].type == NB_BOOLEAN && iv[vr] != 0 && iv[vr] != 1) {
                snprintf(why, cap, "the Boolean %s holds %d", be->vars[vr].name, iv[vr]);
                free(r), free(iv), free(error);
                return -1;
            }
        }
    }
    if (error) {
        memcpy(error, err, lerr);
        error[lerr] = 0;
    }
    if (has_model) {
        /* the model from the saved values (its parameter checks), then the saved dynamic state */
        memset(inst->scratch, 0, be->model_size);
        inst->msg[0] = 0;
        int rc = be->make(inst->scratch, r, iv, t0, inst->msg, sizeof inst->msg);
        if (rc == NB_RC_OK)
            rc = be->restore(inst->scratch, q + lerr, inst->msg, sizeof inst->msg);
        if (rc != NB_RC_OK) {
            snprintf(why, cap, "the saved values do not make a model: %s", inst->msg);
            free(r), free(iv), free(error);
            return -1;
        }
    }
    /* everything checked: commit */
    for (unsigned vr = 0; vr < be->nvars; vr++) {
        if (be->vars[vr].kind == NB_OUTPUT)
            continue;
        inst->r[vr] = r[vr];
        inst->iv[vr] = iv[vr];
    }
    free(r), free(iv);
    free(inst->error);
    inst->error = error;
    inst->t0 = t0;
    inst->initialized = initialized;
    inst->has_model = has_model;
    if (has_model) {
        void *tmp = inst->model;
        inst->model = inst->scratch;
        inst->scratch = tmp;
    }
    /* ModelSlave._restore: outputs recomputed at the next read (not initialized: at every read) */
    memset(inst->stale, has_model || (!error && !initialized) ? 1 : 0, sizeof inst->stale);
    return 0;
}
