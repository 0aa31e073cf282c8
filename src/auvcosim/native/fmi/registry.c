/* Live instances by handle: see registry.h. */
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

typedef struct {
    nb_instance *inst; /* NULL: free */
    uint64_t generation;
} slot;

static slot *slots;     /* guarded by registry_lock */
static size_t nslots, cap_slots;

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

void *nb_registry_add(nb_instance *inst)
{
    void *handle = NULL;
    lock();
    size_t i = 0;
    while (i < nslots && slots[i].inst)
        i++;
    if (i == nslots) {
        if (nslots == cap_slots) {
            size_t cap = cap_slots ? 2 * cap_slots : 16;
            slot *n = cap <= MAX_SLOTS ? (slot *)realloc(slots, cap * sizeof *n) : NULL;
            if (!n) {
                unlock();
                return NULL;
            }
            slots = n;
            cap_slots = cap;
        }
        slots[nslots].inst = NULL;
        slots[nslots].generation = 0;
        nslots++;
    }
    slots[i].generation = (slots[i].generation + 1) & ((UINT64_C(1) << (64 - SLOT_BITS)) - 1);
    if (slots[i].generation == 0)
        slots[i].generation = 1;
    slots[i].inst = inst;
    handle = (void *)(uintptr_t)(slots[i].generation << SLOT_BITS | (uint64_t)(i + 1));
    unlock();
    return handle;
}

nb_instance *nb_registry_get(const void *handle)
{
    size_t i;
    uint64_t gen;
    nb_instance *inst = NULL;
    if (!decode(handle, &i, &gen))
        return NULL;
    lock();
    if (i < nslots && slots[i].inst && slots[i].generation == gen)
        inst = slots[i].inst;
    unlock();
    return inst;
}

nb_instance *nb_registry_remove(const void *handle)
{
    size_t i;
    uint64_t gen;
    nb_instance *inst = NULL;
    if (!decode(handle, &i, &gen))
        return NULL;
    lock();
    if (i < nslots && slots[i].inst && slots[i].generation == gen) {
        inst = slots[i].inst;
        slots[i].inst = NULL; /* the generation moves on at the slot's next use */
    }
    unlock();
    return inst;
}
