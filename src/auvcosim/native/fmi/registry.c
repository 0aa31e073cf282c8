/* Live instances by handle: see registry.h.
 *
 * The table is a fixed array of chunk pointers; a chunk of slots, once allocated, never moves or
 * goes away, so a lookup (every FMI call) reads its slot without the lock (atomic loads). Adding
 * and removing take the lock. A slot's generation is stored before its instance pointer (release),
 * and a lookup loads the pointer before the generation (acquire): a lookup that sees a new instance
 * in a slot also sees its new generation, so a stale handle never matches it. */
#include "registry.h"

#include <stdint.h>
#include <stdlib.h>

#ifdef _WIN32
#include <windows.h>
static SRWLOCK registry_lock = SRWLOCK_INIT;
static void lock(void) { AcquireSRWLockExclusive(&registry_lock); }
static void unlock(void) { ReleaseSRWLockExclusive(&registry_lock); }
#else
#include <pthread.h>
static pthread_mutex_t registry_lock = PTHREAD_MUTEX_INITIALIZER;
static void lock(void) { pthread_mutex_lock(&registry_lock); }
static void unlock(void) { pthread_mutex_unlock(&registry_lock); }
#endif

/* handle = generation << SLOT_BITS | (slot + 1); never 0 (NULL) */
#define SLOT_BITS 20
#define MAX_SLOTS ((1u << SLOT_BITS) - 1u)
#define CHUNK_BITS 8
#define CHUNK_SIZE (1u << CHUNK_BITS)
#define MAX_CHUNKS ((MAX_SLOTS >> CHUNK_BITS) + 1u)
#define GEN_MASK ((UINT64_C(1) << (64 - SLOT_BITS)) - 1u)

typedef struct {
    nb_instance *inst; /* NULL: free */
    uint64_t generation;
} slot;

static slot *chunks[MAX_CHUNKS]; /* written under the lock, read with atomic loads */
static size_t nslots;            /* slots in use or used before; guarded by the lock */

static int decode(const void *handle, size_t *index, uint64_t *generation)
{
    uint64_t h = (uint64_t)(uintptr_t)handle;
    uint64_t s = h & MAX_SLOTS;
    if (s == 0)
        return 0;
    *index = (size_t)(s - 1);
    *generation = h >> SLOT_BITS;
    return 1;
}

static slot *slot_at(size_t i)
{
    slot *chunk = __atomic_load_n(&chunks[i >> CHUNK_BITS], __ATOMIC_ACQUIRE);
    return chunk ? &chunk[i & (CHUNK_SIZE - 1u)] : NULL;
}

void *nb_registry_add(nb_instance *inst)
{
    lock();
    size_t i = 0;
    slot *s = NULL;
    for (; i < nslots; i++) {
        s = slot_at(i);
        if (!__atomic_load_n(&s->inst, __ATOMIC_RELAXED))
            break;
    }
    if (i == nslots) {
        if (nslots >= MAX_SLOTS) {
            unlock();
            return NULL;
        }
        if (!chunks[i >> CHUNK_BITS]) {
            slot *chunk = (slot *)calloc(CHUNK_SIZE, sizeof(slot));
            if (!chunk) {
                unlock();
                return NULL;
            }
            __atomic_store_n(&chunks[i >> CHUNK_BITS], chunk, __ATOMIC_RELEASE);
        }
        nslots++;
        s = slot_at(i);
    }
    uint64_t gen = (s->generation + 1u) & GEN_MASK;
    if (gen == 0)
        gen = 1;
    __atomic_store_n(&s->generation, gen, __ATOMIC_RELEASE);
    __atomic_store_n(&s->inst, inst, __ATOMIC_RELEASE);
    unlock();
    return (void *)(uintptr_t)(gen << SLOT_BITS | (uint64_t)(i + 1));
}

nb_instance *nb_registry_get(const void *handle)
{
    size_t i;
    uint64_t gen;
    if (!decode(handle, &i, &gen) || (i >> CHUNK_BITS) >= MAX_CHUNKS)
        return NULL;
    slot *s = slot_at(i);
    if (!s)
        return NULL;
    nb_instance *inst = __atomic_load_n(&s->inst, __ATOMIC_ACQUIRE);
    if (inst && __atomic_load_n(&s->generation, __ATOMIC_ACQUIRE) == gen)
        return inst;
    return NULL;
}

nb_instance *nb_registry_remove(const void *handle)
{
    size_t i;
    uint64_t gen;
    nb_instance *inst = NULL;
    if (!decode(handle, &i, &gen) || (i >> CHUNK_BITS) >= MAX_CHUNKS)
        return NULL;
    lock();
    slot *s = i < nslots ? slot_at(i) : NULL;
    if (s && s->inst && s->generation == gen) {
        inst = s->inst;
        __atomic_store_n(&s->inst, (nb_instance *)NULL, __ATOMIC_RELEASE); /* its generation moves on at reuse */
    }
    unlock();
    return inst;
}
