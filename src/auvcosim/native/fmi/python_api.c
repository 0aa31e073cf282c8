/* The CPython stable ABI, found at run time: see python_api.h. */
#if !defined(_WIN32) && !defined(_GNU_SOURCE)
#define _GNU_SOURCE /* SOCK_CLOEXEC, nanosleep */
#endif
#include "python_api.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
static SRWLOCK py_lock = SRWLOCK_INIT;
static void lock(void) { AcquireSRWLockExclusive(&py_lock); }
static void unlock(void) { ReleaseSRWLockExclusive(&py_lock); }
#else
#include <dlfcn.h>
#include <errno.h>
#include <pthread.h>
#include <stddef.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>
#if defined(__GLIBC__) && defined(__x86_64__)
/* glibc 2.34 moved these into libc under new symbol versions; the original ones keep the library
 * loadable on glibc 2.17 and later (libdl.so.2 stays NEEDED for the glibc releases before 2.34) */
__asm__(".symver dlopen,dlopen@GLIBC_2.2.5");
__asm__(".symver dlsym,dlsym@GLIBC_2.2.5");
__asm__(".symver dlerror,dlerror@GLIBC_2.2.5");
__asm__(".symver dladdr,dladdr@GLIBC_2.2.5");
#endif
static pthread_mutex_t py_lock = PTHREAD_MUTEX_INITIALIZER;
static void lock(void) { pthread_mutex_lock(&py_lock); }
static void unlock(void) { pthread_mutex_unlock(&py_lock); }
#endif

nb_python nb_py;

static int state;            /* 0: not found (yet; each instantiation tries again), 1: usable */
static char failure[1024];

static const char *const KNOWN[] = {
#ifdef _WIN32
    "python314.dll", "python313.dll", "python312.dll", "python311.dll", "python310.dll",
#else
    "libpython3.14.so.1.0", "libpython3.13.so.1.0", "libpython3.12.so.1.0", "libpython3.11.so.1.0",
    "libpython3.10.so.1.0",
#endif
};
#define NKNOWN (sizeof KNOWN / sizeof KNOWN[0])

static void *sym(void *lib, const char *name)
{
#ifdef _WIN32
    return (void *)GetProcAddress((HMODULE)lib, name);
#else
    return dlsym(lib, name);
#endif
}

/* every function of nb_py from lib; NULL, or the name of the first one missing */
static const char *resolve(void *lib)
{
#define PYSYM(field, name)                                                                                          \
    do {                                                                                                            \
        void *p_ = sym(lib, name);                                                                                  \
        if (!p_)                                                                                                    \
            return name;                                                                                            \
        memcpy((void *)&nb_py.field, &p_, sizeof p_);                                                               \
    } while (0)
    PYSYM(IsInitialized, "Py_IsInitialized");
    PYSYM(InitializeEx, "Py_InitializeEx");
    PYSYM(EvalSaveThread, "PyEval_SaveThread");
    PYSYM(GILState_Ensure, "PyGILState_Ensure");
    PYSYM(GILState_Release, "PyGILState_Release");
    PYSYM(GetVersion, "Py_GetVersion");
    PYSYM(ImportModule, "PyImport_ImportModule");
    PYSYM(GetAttrString, "PyObject_GetAttrString");
    PYSYM(GetAttr, "PyObject_GetAttr");
    PYSYM(InternFromString, "PyUnicode_InternFromString");
    PYSYM(UnicodeFromString, "PyUnicode_FromString");
    PYSYM(AsUTF8String, "PyUnicode_AsUTF8String");
    PYSYM(Call, "PyObject_Call");
    PYSYM(CallFunctionObjArgs, "PyObject_CallFunctionObjArgs");
    PYSYM(CallMethodObjArgs, "PyObject_CallMethodObjArgs");
    PYSYM(TupleNew, "PyTuple_New");
    PYSYM(DictNew, "PyDict_New");
    PYSYM(DictSetItemString, "PyDict_SetItemString");
    PYSYM(ListNew, "PyList_New");
    PYSYM(ListInsert, "PyList_Insert");
    PYSYM(ListSize, "PyList_Size");
    PYSYM(ListGetItem, "PyList_GetItem");
    PYSYM(ListSetItem, "PyList_SetItem");
    PYSYM(ListSetSlice, "PyList_SetSlice");
    PYSYM(SequenceContains, "PySequence_Contains");
    PYSYM(SequenceSize, "PySequence_Size");
    PYSYM(SequenceGetItem, "PySequence_GetItem");
    PYSYM(FloatFromDouble, "PyFloat_FromDouble");
    PYSYM(FloatAsDouble, "PyFloat_AsDouble");
    PYSYM(LongFromLong, "PyLong_FromLong");
    PYSYM(LongAsLong, "PyLong_AsLong");
    PYSYM(BoolFromLong, "PyBool_FromLong");
    PYSYM(IsTrue, "PyObject_IsTrue");
    PYSYM(ErrOccurred, "PyErr_Occurred");
    PYSYM(ErrFetch, "PyErr_Fetch");
    PYSYM(ErrClear, "PyErr_Clear");
    PYSYM(Str, "PyObject_Str");
    PYSYM(BytesSize, "PyBytes_Size");
    PYSYM(BytesAsString, "PyBytes_AsString");
    PYSYM(BytesFromStringAndSize, "PyBytes_FromStringAndSize");
    PYSYM(SysGetObject, "PySys_GetObject");
    PYSYM(IncRef, "Py_IncRef");
    PYSYM(DecRef, "Py_DecRef");
    PYSYM(None, "_Py_NoneStruct");
#undef PYSYM
    return NULL;
}

/* the process's own Python (a Python host, or a libpython linked or preloaded), or NULL */
static void *process_python(void)
{
#ifdef _WIN32
    for (size_t i = 0; i < NKNOWN; i++) {
        HMODULE h = GetModuleHandleA(KNOWN[i]);
        if (h && GetProcAddress(h, "Py_IsInitialized"))
            return (void *)h;
    }
    return NULL;
#else
    void *self = dlopen(NULL, RTLD_NOW); /* the global scope: the program and what it loaded globally */
    return self && dlsym(self, "Py_IsInitialized") ? self : NULL;
#endif
}

static void *load(const char *name, char *err, size_t cap)
{
#ifdef _WIN32
    void *h = (void *)LoadLibraryExA(name, NULL, strchr(name, '\\') || strchr(name, '/') ? LOAD_WITH_ALTERED_SEARCH_PATH
                                                                                         : 0);
    if (!h)
        snprintf(err, cap, "%s: error %lu", name, (unsigned long)GetLastError());
    return h;
#else
    /* RTLD_GLOBAL: the extension modules of the standard library find the interpreter's symbols */
    void *h = dlopen(name, RTLD_NOW | RTLD_GLOBAL);
    if (!h) {
        const char *e = dlerror();
        snprintf(err, cap, "%s", e ? e : name);
    }
    return h;
#endif
}

#ifndef _WIN32
/* Before the layer starts an interpreter itself: its home (the prefix of its standard library) is
 * where the loaded libpython's own standard library is, <prefix>/lib/python3.X/os.py next to or
 * above the library's folder, unless PYTHONHOME says otherwise. Otherwise CPython would take the
 * prefix of the first "python3" on PATH, possibly another installation. */
static void set_home(int minor)
{
    static wchar_t *home; /* kept: CPython keeps the pointer */
    void *(*decode)(const char *, size_t *) = NULL;
    void (*set)(const wchar_t *) = NULL;
    Dl_info info;
    char path[4096], probe[4200];
    if (home || (getenv("PYTHONHOME") && *getenv("PYTHONHOME")))
        return;
    void *p = dlsym(dlopen(NULL, RTLD_NOW), "Py_DecodeLocale");
    memcpy(&decode, &p, sizeof p);
    p = (void *)nb_py.GetVersion;
    if (!decode || !dladdr(p, &info) || !info.dli_fname || strlen(info.dli_fname) >= sizeof path)
        return;
    p = dlsym(dlopen(NULL, RTLD_NOW), "Py_SetPythonHome");
    memcpy(&set, &p, sizeof p);
    if (!set)
        return;
    strcpy(path, info.dli_fname);
    for (int up = 0; up < 4; up++) {
        char *slash = strrchr(path, '/');
        if (!slash)
            return;
        *slash = 0;
        snprintf(probe, sizeof probe, "%s/lib/python3.%d/os.py", path[0] ? path : "", minor);
        FILE *f = fopen(probe, "rb"); /* (stat: a symbol of glibc 2.33) */
        if (f) {
            fclose(f);
            home = (wchar_t *)decode(path[0] ? path : "/", NULL);
            if (home)
                set(home);
            return;
        }
    }
}
#endif

/* A lock of the whole process around the interpreter's start. Each FMU library has its own copy of
 * this file (py_lock is per library: two FMUs' libraries, each loaded RTLD_LOCAL or as its own DLL,
 * share nothing of it), so two of them starting the interpreter at once on two threads would both
 * find it not initialized and both call Py_InitializeEx. What every library of the process shares is
 * the kernel's view of the process: Windows, a named mutex of the session
 * ("Local\\auvcosim-python-start-<pid>"); Linux, a name in the abstract socket namespace
 * ("\\0auvcosim-python-start/<pid>"), which one socket at a time can be bound to (bind is atomic;
 * closing the socket frees the name, also when the process dies), taken by retrying every 0.2 ms.
 * Neither needs a file, a library beyond libc and KERNEL32, or symbols shared between the libraries.
 * PROCESS_WAIT_S bounds the wait (the start takes well under a second); the name carries the process
 * id, so only another process of the same id in the same network namespace (another PID namespace)
 * could hold it, and then only while it starts its interpreter. When the primitive cannot be made
 * (socket() refused, e.g. by a seccomp filter), the start is serialized within this library only. */
#define PROCESS_WAIT_S 60
#define PROCESS_WAIT_TEXT "60"
#ifdef _WIN32
typedef HANDLE process_lock_t;
#define NO_PROCESS_LOCK NULL
static process_lock_t process_lock(int *timed_out)
{
    char name[64];
    snprintf(name, sizeof name, "Local\\auvcosim-python-start-%lu", (unsigned long)GetCurrentProcessId());
    HANDLE h = CreateMutexA(NULL, FALSE, name);
    if (!h)
        return NO_PROCESS_LOCK;
    DWORD w = WaitForSingleObject(h, PROCESS_WAIT_S * 1000u);
    if (w != WAIT_OBJECT_0 && w != WAIT_ABANDONED) {
        CloseHandle(h);
        *timed_out = w == WAIT_TIMEOUT;
        return NO_PROCESS_LOCK;
    }
    return h;
}
static void process_unlock(process_lock_t h)
{
    if (h) {
        ReleaseMutex(h);
        CloseHandle(h);
    }
}
#else
typedef int process_lock_t;
#define NO_PROCESS_LOCK (-1)
static process_lock_t process_lock(int *timed_out)
{
    struct sockaddr_un a;
    memset(&a, 0, sizeof a);
    a.sun_family = AF_UNIX;
    int n = snprintf(a.sun_path + 1, sizeof a.sun_path - 1, "auvcosim-python-start/%ld", (long)getpid());
    socklen_t len = (socklen_t)(offsetof(struct sockaddr_un, sun_path) + 1 + (size_t)n);
    int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0)
        return NO_PROCESS_LOCK;
    const struct timespec pause = {0, 200000};
    for (long tries = 0; bind(fd, (struct sockaddr *)&a, len) != 0; tries++) {
        if (errno != EADDRINUSE || tries >= PROCESS_WAIT_S * 5000L) {
            *timed_out = errno == EADDRINUSE;
            close(fd);
            return NO_PROCESS_LOCK;
        }
        nanosleep(&pause, NULL);
    }
    return fd;
}
static void process_unlock(process_lock_t fd)
{
    if (fd >= 0)
        close(fd);
}
#endif

static int fail(const char *fmt, const char *a, const char *b)
{
    snprintf(failure, sizeof failure, fmt, a, b);
    return -1;
}

static int acquire_locked(void)
{
    char err[600] = "";
    const char *origin = "the host process's Python";
    void *lib = process_python();
    if (!lib) {
        const char *env = getenv("AUVCOSIM_LIBPYTHON");
        if (env && *env) {
            origin = "AUVCOSIM_LIBPYTHON";
            if (!(lib = load(env, err, sizeof err)))
                return fail("no Python interpreter: AUVCOSIM_LIBPYTHON names a library that does not load (%s)%s", err,
                            "");
        } else {
            for (size_t i = 0; i < NKNOWN && !lib; i++)
                lib = load(KNOWN[i], err, sizeof err);
            origin = "a libpython found by its name";
            if (!lib)
                return fail("no Python interpreter: the host process has none and no CPython 3.10 or later was found "
                            "(%s ... %s not loadable); install one, or set AUVCOSIM_LIBPYTHON to the path of its "
                            "shared library", KNOWN[NKNOWN - 1], KNOWN[0]);
        }
    }
    const char *missing = resolve(lib);
    if (missing)
        return fail("the Python interpreter (%s) lacks %s of the CPython stable ABI", origin, missing);
    const char *version = nb_py.GetVersion();
    int major = 0, minor = 0;
    if (!version || sscanf(version, "%d.%d", &major, &minor) != 2 || major != 3 || minor < 10) {
        char v[40];
        snprintf(v, sizeof v, "%.20s", version ? version : "?");
        return fail("the Python interpreter (%s) is CPython %s; this FMU needs CPython 3.10 or later", origin, v);
    }
    if (!nb_py.IsInitialized()) {
#ifndef _WIN32
        set_home(minor);
#endif
        nb_py.InitializeEx(0); /* no signal handlers: the host keeps its own */
        if (!nb_py.IsInitialized())
            return fail("the Python interpreter (%s) could not be initialized%s", origin, "");
        nb_py.EvalSaveThread(); /* the GIL is taken by each call, from whichever thread makes it */
    }
    state = 1;
    return 0;
}

int nb_py_acquire(char *why, size_t cap)
{
    lock();
    int rc = 0;
    if (state <= 0) {
        int timed_out = 0;
        process_lock_t held = process_lock(&timed_out);
        if (timed_out)
            rc = fail("the Python interpreter was not started: another FMU library of this process has been "
                      "starting it for more than %s s%s", PROCESS_WAIT_TEXT, "");
        else
            rc = acquire_locked();
        process_unlock(held);
    }
    unlock();
    if (rc != 0)
        snprintf(why, cap, "%s", failure);
    return rc;
}

int nb_py_alive(void)
{
    lock();
    int ok = state > 0;
    unlock();
    return ok && nb_py.IsInitialized();
}
