/*
 * auvcosim checking layer: pythonfmu's library, loaded from beside this one and resolved; the log
 * messages of its instances on their way to the host; the teardown at exit and at unload.
 */
#include "shim_internal.h"

/* ---------------------------------------------------------------- pythonfmu's library */

inner_api inner;
void *inner_handle;      /* pythonfmu's library */
static int inner_loaded; /* 1 once every function of `inner` is resolved */
int shim_exiting;        /* set by the teardown: nothing may call into pythonfmu any more */
char inner_error[1024];

#ifdef _WIN32
static SRWLOCK shim_mutex = SRWLOCK_INIT, load_mutex = SRWLOCK_INIT;
void lock(void) { AcquireSRWLockExclusive(&shim_mutex); }
void unlock(void) { ReleaseSRWLockExclusive(&shim_mutex); }
void load_lock(void) { AcquireSRWLockExclusive(&load_mutex); }
void load_unlock(void) { ReleaseSRWLockExclusive(&load_mutex); }
#else
static pthread_mutex_t shim_mutex = PTHREAD_MUTEX_INITIALIZER, load_mutex = PTHREAD_MUTEX_INITIALIZER;
void lock(void) { pthread_mutex_lock(&shim_mutex); }
void unlock(void) { pthread_mutex_unlock(&shim_mutex); }
void load_lock(void) { pthread_mutex_lock(&load_mutex); }
void load_unlock(void) { pthread_mutex_unlock(&load_mutex); }
#endif

#ifndef _WIN32
static void shim_teardown(void); /* at exit and when this library is unloaded, see below */
#endif

static void *sym(void *lib, const char *name)
{
#ifdef _WIN32
    return (void *)GetProcAddress((HMODULE)lib, name);
#else
    return dlsym(lib, name);
#endif
}

/* Load pythonfmu's library from this library's folder; 0 on success, else inner_error says why. */
int load_inner(void)
{
    int rc = 0;
    load_lock();
    if (inner_loaded) {
        load_unlock();
        return 0;
    }
    void *lib = NULL;
#ifdef _WIN32
    {
        HMODULE self = NULL;
        wchar_t path[32768];
        if (!GetModuleHandleExW(GET_MODULE_HANDLE_EX_FLAG_FROM_ADDRESS | GET_MODULE_HANDLE_EX_FLAG_UNCHANGED_REFCOUNT,
                                (LPCWSTR)(void *)&load_inner, &self)) {
            snprintf(inner_error, sizeof inner_error, "cannot find this library's own path (error %lu)",
                     (unsigned long)GetLastError());
            load_unlock();
            return -1;
        }
        DWORD n = GetModuleFileNameW(self, path, 32768);
        if (n == 0 || n >= 32768 - 200) {
            snprintf(inner_error, sizeof inner_error, "cannot read this library's own path");
            load_unlock();
            return -1;
        }
        while (n > 0 && path[n - 1] != L'\\' && path[n - 1] != L'/')
            n--;
        const char *tail = SHIM_INNER_LIBRARY;
        for (size_t i = 0; tail[i]; i++)
            path[n++] = (wchar_t)(unsigned char)tail[i];
        path[n] = 0;
        lib = (void *)LoadLibraryExW(path, NULL, LOAD_WITH_ALTERED_SEARCH_PATH);
        if (!lib) {
            snprintf(inner_error, sizeof inner_error, "cannot load pythonfmu's library %s beside this one (error %lu)",
                     tail, (unsigned long)GetLastError());
            load_unlock();
            return -1;
        }
    }
#else
    {
        Dl_info info;
        char path[4096];
        if (!dladdr((void *)&load_inner, &info) || !info.dli_fname) {
            snprintf(inner_error, sizeof inner_error, "dladdr cannot find this library's own path");
            load_unlock();
            return -1;
        }
        const char *slash = strrchr(info.dli_fname, '/');
        size_t dir = slash ? (size_t)(slash - info.dli_fname + 1) : 0;
        const char *tail = SHIM_INNER_LIBRARY;
        if (dir + strlen(tail) + 3 > sizeof path) {
            snprintf(inner_error, sizeof inner_error, "path of this library is too long");
            load_unlock();
            return -1;
        }
        memcpy(path, info.dli_fname, dir);
        strcpy(path + dir, tail);
        if (dir == 0) { /* loaded by a bare name: pythonfmu's library is beside it in the cwd */
            memmove(path + 2, path, strlen(path) + 1);
            memcpy(path, "./", 2);
        }
        lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
        if (!lib) {
            const char *err = dlerror();
            int no_python = err && strstr(err, "undefined symbol: Py") != NULL;
            no_python = no_python || (err && strstr(err, "undefined symbol: _Py") != NULL);
            snprintf(inner_error, sizeof inner_error, "cannot load pythonfmu's library: %s%s", err ? err : "?",
                     no_python ? " (the host process has no Python interpreter: run it with "
                                 "LD_PRELOAD=<path to libpython3.X.so>, see the FMU's documentation)"
                               : "");
            load_unlock();
            return -1;
        }
    }
#endif
#define RESOLVE(field, name)                                                                                        \
    do {                                                                                                            \
        *(void **)(&inner.field) = sym(lib, name);                                                                  \
        if (!inner.field) {                                                                                         \
            snprintf(inner_error, sizeof inner_error, "pythonfmu's library lacks %s", name);                        \
            rc = -1;                                                                                                \
        }                                                                                                           \
    } while (0)
    RESOLVE(Instantiate, "fmi2Instantiate");
    RESOLVE(FreeInstance, "fmi2FreeInstance");
    RESOLVE(SetDebugLogging, "fmi2SetDebugLogging");
    RESOLVE(SetupExperiment, "fmi2SetupExperiment");
    RESOLVE(EnterInitializationMode, "fmi2EnterInitializationMode");
    RESOLVE(ExitInitializationMode, "fmi2ExitInitializationMode");
    RESOLVE(Terminate, "fmi2Terminate");
    RESOLVE(Reset, "fmi2Reset");
    RESOLVE(GetReal, "fmi2GetReal");
    RESOLVE(GetInteger, "fmi2GetInteger");
    RESOLVE(GetBoolean, "fmi2GetBoolean");
    RESOLVE(GetString, "fmi2GetString");
    RESOLVE(SetReal, "fmi2SetReal");
    RESOLVE(SetInteger, "fmi2SetInteger");
    RESOLVE(SetBoolean, "fmi2SetBoolean");
    RESOLVE(SetString, "fmi2SetString");
    RESOLVE(GetFMUstate, "fmi2GetFMUstate");
    RESOLVE(SetFMUstate, "fmi2SetFMUstate");
    RESOLVE(FreeFMUstate, "fmi2FreeFMUstate");
    RESOLVE(SerializedFMUstateSize, "fmi2SerializedFMUstateSize");
    RESOLVE(SerializeFMUstate, "fmi2SerializeFMUstate");
    RESOLVE(DeSerializeFMUstate, "fmi2DeSerializeFMUstate");
    RESOLVE(DoStep, "fmi2DoStep");
#undef RESOLVE
    *(void **)(&inner.finalize) = sym(lib, "finalizePythonInterpreter");
    if (rc == 0) {
        inner_handle = lib;
        inner_loaded = 1;
#ifndef _WIN32
        /* pythonfmu's static constructors have run (dlopen returned): registered now, the
         * teardown runs before pythonfmu's static destructors at exit (atexit is LIFO) */
        atexit(shim_teardown);
#endif
    }
    load_unlock();
    return rc;
}

/* ---------------------------------------------------------------- log messages */

static int category_enabled(const shim_instance *inst, fmi2String category)
{
    if (!inst->categories)
        return 1;
    for (size_t i = 0; i < inst->ncategories; i++)
        if (category && strcmp(inst->categories[i], category) == 0)
            return 1;
    return 0;
}

/* pythonfmu's messages arrive here (pythonfmu's own logging is always on); they go to the host's
 * logger with the host's environment, unchanged, when the host's logging switches allow it:
 * with logging on, the enabled categories; with logging off, errors and fatal errors only. */
void shim_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                 fmi2String message, ...)
{
    shim_instance *inst = (shim_instance *)env;
    (void)name;
    if (!inst)
        return;
    if (status > inst->worst && status <= fmi2Fatal)
        inst->worst = status;
    if (!inst->host.logger || !message)
        return;
    if (inst->logging_on ? category_enabled(inst, category) : status >= fmi2Error)
        inst->host.logger(inst->host.componentEnvironment, inst->name, status, category, message);
}

/* ---------------------------------------------------------------- teardown */

#ifndef _WIN32
/* At process exit and when the host unloads this library (once, whichever comes first).
 *
 * Registered with atexit right after pythonfmu's library was loaded, so at exit it runs before
 * pythonfmu's static destructors: pythonfmu 0.7.0 destroys its interpreter holder in a static
 * destructor and then, from an ELF destructor, assigns to the destroyed holder (reads freed
 * memory; now and then the process aborts with "corrupted double-linked list"). Releasing the
 * holder first with pythonfmu's own finalizePythonInterpreter leaves both later steps an empty
 * holder. Kept instances are freed while the interpreter still runs (Py_IsInitialized; at exit
 * of a Python host it is already finalized and they are left to the process's end), then
 * pythonfmu's library is closed. */
static void shim_teardown(void)
{
    lock();
    if (shim_exiting || !inner_loaded) {
        shim_exiting = 1;
        unlock();
        return;
    }
    shim_exiting = 1;
    shim_instance *kept = pool_drain_locked();
    unlock();
    int (*py_is_initialized)(void) = NULL;
    *(void **)(&py_is_initialized) = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    int python_alive = py_is_initialized && py_is_initialized();
    while (kept) {
        shim_instance *next = kept->next;
        if (python_alive)
            inner.FreeInstance(kept->inner);
        release_struct(kept);
        kept = next;
    }
    if (inner.finalize)
        inner.finalize();
    dlclose(inner_handle);
    reg_release();
}

__attribute__((destructor)) static void shim_unload(void) { shim_teardown(); }
#else
/* no teardown on Windows (pythonfmu finalizes from its DllMain); the handle table is released */
__attribute__((destructor)) static void shim_unload(void) { reg_release(); }
#endif
