/*
 * auvcosim checking layer: the instances. The registry that turns handles into instances, the
 * instances kept for reuse, and the reference each instance holds to this library.
 */
#include "shim_internal.h"

/* ---------------------------------------------------------------- memory of an instance */

char *dup_str(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = (char *)malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

void clear_categories(shim_instance *inst)
{
    for (size_t i = 0; i < inst->ncategories; i++)
        free(inst->categories[i]);
    free(inst->categories);
    inst->categories = NULL;
    inst->ncategories = 0;
}

void release_struct(shim_instance *inst)
{
    fast_drop(inst);
    free(inst->fast_table);
    inst->fast_table = NULL;
    clear_categories(inst);
    free(inst->states);
    free(inst->name);
    free(inst->resources);
    free(inst);
}

/* ---------------------------------------------------------------- instance registry
 *
 * The handle (fmi2Component) a host holds is not the instance's address but a token: a serial
 * number, never reused in the life of the process, times 2^16, plus the index of the instance's
 * slot in this table. Every entry point looks the handle up here, under the lock, before it
 * touches anything: a NULL, freed, foreign or made-up handle is not found and is answered without
 * reading any memory it points to, whatever the host's allocator does with freed blocks, and a
 * stale copy of a freed handle can never name a later instance (a reused slot, or an instance
 * taken back from the reuse pool, gets a new serial). At most 2^16 instances live at once. */

#define REG_SLOT_BITS 16u /* 2^16 = REG_LIMIT */
#define REG_SLOT_MASK (((uintptr_t)1 << REG_SLOT_BITS) - 1u)

typedef struct {
    uintptr_t token;     /* 0: free slot */
    shim_instance *inst;
} reg_entry;

static reg_entry *reg_table;
static size_t reg_cap;
static uintptr_t reg_serial;

/* Register an instance: its new handle in inst->token, or 0 (out of slots or memory). */
uintptr_t reg_add(shim_instance *inst)
{
    uintptr_t token = 0;
    lock();
    size_t slot = reg_cap;
    for (size_t i = 0; i < reg_cap; i++)
        if (!reg_table[i].token) {
            slot = i;
            break;
        }
    if (slot == reg_cap && reg_cap <= REG_SLOT_MASK) {
        size_t cap = reg_cap ? 2 * reg_cap : 16;
        if (cap > REG_SLOT_MASK + 1u)
            cap = REG_SLOT_MASK + 1u;
        reg_entry *t = (reg_entry *)realloc(reg_table, cap * sizeof *t);
        if (t) {
            memset(t + reg_cap, 0, (cap - reg_cap) * sizeof *t);
            reg_table = t;
            reg_cap = cap;
        }
    }
    if (slot < reg_cap && reg_serial < (UINTPTR_MAX >> REG_SLOT_BITS)) {
        token = (++reg_serial << REG_SLOT_BITS) | (uintptr_t)slot;
        reg_table[slot].token = token;
        reg_table[slot].inst = inst;
    }
    inst->token = token;
    unlock();
    return token;
}

/* The live instance of a handle (NULL if none); with remove, its entry is removed in the same
 * locked step, so two threads freeing one handle cannot both get it. */
shim_instance *reg_find(fmi2Component c, int remove)
{
    uintptr_t token = (uintptr_t)c;
    size_t slot = (size_t)(token & REG_SLOT_MASK);
    shim_instance *inst = NULL;
    lock();
    if (token && slot < reg_cap && reg_table[slot].token == token) {
        inst = reg_table[slot].inst;
        if (remove) {
            reg_table[slot].token = 0;
            reg_table[slot].inst = NULL;
            inst->token = 0;
        }
    }
    unlock();
    return inst;
}

/* The instance behind a component handle, or NULL (reported) when the handle is not a live one. */
shim_instance *live(fmi2Component c, const char *fn)
{
    shim_instance *inst = c ? reg_find(c, 0) : NULL;
    if (!c)
        fprintf(stderr, "%s: %s called with a NULL component\n", SHIM_MODEL_IDENTIFIER, fn);
    else if (!inst)
        fprintf(stderr, "%s: %s called with a component that is not a live instance of this FMU (freed, or never "
                "returned by this library's fmi2Instantiate)\n", SHIM_MODEL_IDENTIFIER, fn);
    return inst;
}

/* Free the table when no instance is registered (the library is being unloaded). */
void reg_release(void)
{
    lock();
    int empty = 1;
    for (size_t i = 0; i < reg_cap; i++)
        if (reg_table[i].token)
            empty = 0;
    if (empty) {
        free(reg_table);
        reg_table = NULL;
        reg_cap = 0;
    }
    unlock();
}

/* ---------------------------------------------------------------- instances kept for reuse */

static shim_instance *pool;
static int pool_size;
static int pool_max = -1; /* from AUVCOSIM_SHIM_POOL, default 16; 0 disables reuse */

static int pool_limit(void)
{
#ifdef _WIN32
    /* no reuse on Windows: freeing kept instances would need Python and FreeLibrary inside
     * DllMain (under the loader lock) when the host unloads this library */
    pool_max = 0;
#endif
    if (pool_max < 0) {
        const char *env = getenv("AUVCOSIM_SHIM_POOL");
        long v = 16;
        if (env && *env) {
            char *end;
            v = strtol(env, &end, 10);
            if (*end || v < 0)
                v = 16;
        }
        pool_max = v > 1024 ? 1024 : (int)v;
    }
    return pool_max;
}

/* A kept instance of this name, resource folder and visibility (unlinked), or NULL. */
shim_instance *pool_take(const char *name, const char *resources, int visible)
{
    lock();
    shim_instance **p = &pool, *found = NULL;
    for (; *p; p = &(*p)->next) {
        if ((*p)->visible == visible && strcmp((*p)->name, name) == 0 && strcmp((*p)->resources, resources) == 0) {
            found = *p;
            *p = found->next;
            found->next = NULL;
            pool_size--;
            break;
        }
    }
    unlock();
    return found;
}

/* Keep a freed instance for reuse by the next fmi2Instantiate of the same name and folder (reset
 * then; pythonfmu's own fmi2Instantiate leaks and recompiles at every call): 1 if kept, 0 if the
 * pool is full or the process is exiting (the caller frees it). */
int pool_keep(shim_instance *inst)
{
    lock();
    if (pool_size < pool_limit() && !shim_exiting) {
        inst->logging_on = 0;
        clear_categories(inst);
        memset(&inst->host, 0, sizeof inst->host); /* messages of a kept instance go nowhere */
        inst->next = pool;
        pool = inst;
        pool_size++;
        unlock();
        return 1;
    }
    unlock();
    return 0;
}

/* Every kept instance (a list through ->next), the pool left empty; called with the lock held. */
shim_instance *pool_drain_locked(void)
{
    shim_instance *kept = pool;
    pool = NULL;
    pool_size = 0;
    return kept;
}

/* ---------------------------------------------------------------- pinning
 *
 * While an instance exists, this library stays loaded whatever the host unloads: a host may
 * close the FMU's library while instances made through it live (the Ecos engine closes and
 * reopens it between two instantiations of one FMU) and then call them through the reopened
 * library. Unloading would run the teardown (shim_forward.c), which finalizes pythonfmu's interpreter and
 * closes pythonfmu's library under the live instances, and the reopened library would be another
 * copy that knows none of them. So each instance holds a reference to this library (Linux: dlopen
 * of the name it was loaded under with RTLD_NOLOAD; Windows: GetModuleHandleEx, which counts one
 * more reference), released by fmi2FreeInstance; this library holds pythonfmu's. A reopened
 * library is then the same copy, with the same instances, registry and interpreter, and once the
 * last instance is freed the host's dlclose / FreeLibrary unloads both as before (a host that
 * extracts the FMU anew for each run does not accumulate copies). */

/* A new reference to this library, or NULL (reported: the host must then keep it loaded). */
void *pin_self(void)
{
#ifdef _WIN32
    HMODULE h = NULL;
    if (!GetModuleHandleExW(GET_MODULE_HANDLE_EX_FLAG_FROM_ADDRESS, (LPCWSTR)(void *)&pin_self, &h))
        h = NULL;
    void *pin = (void *)h;
#else
    Dl_info info;
    void *pin = NULL;
    if (dladdr((void *)&pin_self, &info) && info.dli_fname)
        pin = dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD);
#endif
    if (!pin)
        fprintf(stderr, "%s: cannot hold a reference to this library; the host must not unload it while instances "
                "live\n", SHIM_MODEL_IDENTIFIER);
    return pin;
}
