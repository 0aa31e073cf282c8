/*
 * The CPython functions the python backend calls (backend_python.c): the stable ABI only
 * (Py_LIMITED_API: the functions and the one data symbol every CPython 3.10 and later exports under
 * these names), found at run time, so the FMU's library links no libpython and loads in any host.
 *
 * Which interpreter (nb_py_acquire, once per process):
 *   1. the process's own: a Python host (fmpy, our master, libcosimpy, the Ecos Python API), or a
 *      host that linked or preloaded a libpython; its symbols are found in the process
 *      (dlsym(RTLD_DEFAULT) / the loaded python3XX.dll);
 *   2. else the library named by the environment variable AUVCOSIM_LIBPYTHON (a path or a file
 *      name the dynamic loader finds);
 *   3. else the first of the known names that loads: libpython3.14.so.1.0 ... libpython3.10.so.1.0
 *      (Windows: python314.dll ... python310.dll).
 * It must be CPython 3.10 or later (Py_GetVersion). An interpreter the layer loaded is initialized
 * here without signal handlers (Py_InitializeEx(0): the host keeps its own) and its GIL released at
 * once, so that any thread of the host can then call in (every call takes the GIL with
 * PyGILState_Ensure and gives it back before it returns). It is never finalized: the process's end
 * ends it. Without a usable interpreter, nb_py_acquire says why and the FMU's instantiation fails
 * with that message. The start is serialized across every FMU library of the process (each has its
 * own copy of this code): a named mutex (Windows) or an abstract socket name (Linux) of the process
 * (python_api.c), so two FMUs instantiated at once on two threads never both initialize it.
 */
#ifndef NB_PYTHON_API_H
#define NB_PYTHON_API_H

#include <stddef.h>
#include <stdint.h>

typedef struct nb_pyobj PyObj; /* opaque: only pointers are handled */
typedef intptr_t py_ssize;

typedef struct {
    int (*IsInitialized)(void);
    void (*InitializeEx)(int);
    void *(*EvalSaveThread)(void);
    int (*GILState_Ensure)(void);
    void (*GILState_Release)(int);
    const char *(*GetVersion)(void);
    PyObj *(*ImportModule)(const char *);
    PyObj *(*GetAttrString)(PyObj *, const char *);
    PyObj *(*GetAttr)(PyObj *, PyObj *);
    PyObj *(*InternFromString)(const char *);
    PyObj *(*UnicodeFromString)(const char *);
    PyObj *(*AsUTF8String)(PyObj *);
    PyObj *(*Call)(PyObj *, PyObj *, PyObj *);
    PyObj *(*CallFunctionObjArgs)(PyObj *, ...);
    PyObj *(*CallMethodObjArgs)(PyObj *, PyObj *, ...);
    PyObj *(*TupleNew)(py_ssize);
    PyObj *(*DictNew)(void);
    int (*DictSetItemString)(PyObj *, const char *, PyObj *);
    PyObj *(*ListNew)(py_ssize);
    int (*ListInsert)(PyObj *, py_ssize, PyObj *);
    py_ssize (*ListSize)(PyObj *);
    PyObj *(*ListGetItem)(PyObj *, py_ssize);
    int (*ListSetItem)(PyObj *, py_ssize, PyObj *);
    int (*ListSetSlice)(PyObj *, py_ssize, py_ssize, PyObj *);
    int (*SequenceContains)(PyObj *, PyObj *);
    py_ssize (*SequenceSize)(PyObj *);
    PyObj *(*SequenceGetItem)(PyObj *, py_ssize);
    PyObj *(*FloatFromDouble)(double);
    double (*FloatAsDouble)(PyObj *);
    PyObj *(*LongFromLong)(long);
    long (*LongAsLong)(PyObj *);
    PyObj *(*BoolFromLong)(long);
    int (*IsTrue)(PyObj *);
    PyObj *(*ErrOccurred)(void);
    void (*ErrFetch)(PyObj **, PyObj **, PyObj **);
    void (*ErrClear)(void);
    PyObj *(*Str)(PyObj *);
    py_ssize (*BytesSize)(PyObj *);
    char *(*BytesAsString)(PyObj *);
    PyObj *(*BytesFromStringAndSize)(const char *, py_ssize);
    PyObj *(*SysGetObject)(const char *);
    void (*IncRef)(PyObj *);
    void (*DecRef)(PyObj *);
    PyObj *None; /* &_Py_NoneStruct */
} nb_python;

extern nb_python nb_py;

/* 0 when an interpreter runs and nb_py is filled, else -1 with the reason in why */
int nb_py_acquire(char *why, size_t cap);

/* 1 when nb_py_acquire succeeded once and the interpreter still runs (a Python host may have
 * finalized it at its exit: no Python object may then be touched) */
int nb_py_alive(void);

#endif
