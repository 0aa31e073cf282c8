/*
 * auvcosim checking layer: FMU states. The states each instance handed out (only those are
 * accepted back), and the serialized-state format checked before any byte reaches Python.
 */
#include "shim_internal.h"

/* ---------------------------------------------------------------- states handed out */

long find_state(const shim_instance *inst, fmi2FMUstate s)
{
    for (size_t i = 0; i < inst->nstates; i++)
        if (inst->states[i] == s)
            return (long)i;
    return -1;
}

static int add_state(shim_instance *inst, fmi2FMUstate s)
{
    if (inst->nstates == inst->cap_states) {
        size_t cap = inst->cap_states ? 2 * inst->cap_states : 8;
        fmi2FMUstate *n = (fmi2FMUstate *)realloc(inst->states, cap * sizeof *n);
        if (!n)
            return -1;
        inst->states = n;
        inst->cap_states = cap;
    }
    inst->states[inst->nstates++] = s;
    return 0;
}

void drop_state(shim_instance *inst, long i)
{
    inst->states[i] = inst->states[--inst->nstates];
}

/* A state argument must be one this instance handed out and did not free. */
int known_state(shim_instance *inst, const char *fn, fmi2FMUstate s)
{
    if (s && find_state(inst, s) >= 0)
        return 1;
    if (!s)
        REPORT(inst, fmi2Error, "%s refused: the FMU state is NULL", fn);
    else
        REPORT(inst, fmi2Error, "%s refused: the FMU state given is not one this instance created (or it was freed)",
               fn);
    return 0;
}

/* Store a new state from pythonfmu into *state: replaces *state when it is one of ours (FMI 2.0
 * allows updating a state in place), else adds it. */
fmi2Status keep_state(shim_instance *inst, const char *fn, fmi2FMUstate fresh, fmi2FMUstate *state)
{
    long old = *state ? find_state(inst, *state) : -1;
    if (old >= 0) {
        fmi2FMUstate prev = inst->states[old];
        inst->states[old] = fresh;
        if (track(inst, inner.FreeFMUstate(inst->inner, &prev)) == fmi2Fatal) {
            *state = fresh;
            return fmi2Fatal;
        }
    } else if (add_state(inst, fresh) != 0) {
        inner.FreeFMUstate(inst->inner, &fresh);
        REPORT(inst, fmi2Error, "%s failed: out of memory", fn);
        return fmi2Error;
    }
    *state = fresh;
    return fmi2OK;
}

void free_states(shim_instance *inst)
{
    for (size_t i = 0; i < inst->nstates; i++) {
        fmi2FMUstate s = inst->states[i];
        if (track(inst, inner.FreeFMUstate(inst->inner, &s)) == fmi2Fatal)
            break;
    }
    inst->nstates = 0;
}

/* ---------------------------------------------------------------- serialized-state format (docs/interop.md) */

static uint32_t crc_table[256];
static int crc_ready;

static uint32_t crc32_of(const unsigned char *p, size_t n)
{
    lock(); /* the table is complete before any thread reads it */
    if (!crc_ready) {
        for (uint32_t i = 0; i < 256; i++) {
            uint32_t v = i;
            for (int k = 0; k < 8; k++)
                v = (v & 1u) ? 0xEDB88320u ^ (v >> 1) : v >> 1; /* zlib's reflected polynomial */
            crc_table[i] = v;
        }
        crc_ready = 1;
    }
    unlock();
    uint32_t crc = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; i++)
        crc = crc_table[(crc ^ p[i]) & 0xFFu] ^ (crc >> 8);
    return crc ^ 0xFFFFFFFFu;
}

static uint32_t le32(const unsigned char *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

/* Check serialized bytes against the format of docs/interop.md; NULL when valid, else why not
 * (in buf). */
const char *bad_state(const unsigned char *b, size_t size, char *buf, size_t cap)
{
    const char *identity = SHIM_STATE_IDENTITY;
    if (size < 16) {
        snprintf(buf, cap, "too short: %zu bytes, the header alone has 16", size);
        return buf;
    }
    if (memcmp(b, "AUVS", 4) != 0) {
        char q[40];
        quote(q, sizeof q, (const char *)b, 4);
        snprintf(buf, cap, "bad magic '%s' (expected 'AUVS'): not a serialized state of an auvcosim FMU", q);
        return buf;
    }
    unsigned version = (unsigned)b[4] | (unsigned)b[5] << 8;
    if (version != 1) {
        snprintf(buf, cap, "format version %u, this FMU reads version 1 only", version);
        return buf;
    }
    size_t lid = (size_t)b[6] | (size_t)b[7] << 8;
    uint32_t crc = le32(b + 8);
    size_t lp = le32(b + 12);
    if (16 + lid + lp != size) {
        snprintf(buf, cap, "length mismatch: the header announces 16 + %zu + %zu = %zu bytes, %zu given", lid, lp,
                 16 + lid + lp, size);
        return buf;
    }
    uint32_t got = crc32_of(b + 16, size - 16);
    if (got != crc) {
        snprintf(buf, cap, "checksum mismatch: CRC-32 of bytes 16..%zu is 0x%08x, the header says 0x%08x (the "
                 "bytes were altered)", size, (unsigned)got, (unsigned)crc);
        return buf;
    }
    if (lid != strlen(identity) || memcmp(b + 16, identity, lid) != 0) {
        char q[200];
        quote(q, sizeof q, (const char *)b + 16, lid);
        snprintf(buf, cap, "the state belongs to '%s', this FMU is '%s' (another FMU or another build)", q, identity);
        return buf;
    }
    return NULL;
}
