/*
 * The checks the layer makes before a call reaches the model, for both FMI versions: value
 * references (exist, of the call's type, settable in the current phase), NULL arrays, and the
 * call sequence. A refused call is logged with a message naming the first bad reference or the
 * phase, and changes nothing. The wording is that of the pythonfmu FMUs' C layer.
 */
#ifndef NB_CHECKS_H
#define NB_CHECKS_H

#include <stddef.h>

#include "instance.h"

/* 1 when every reference is a variable of `type` (NB_REAL ... NB_STRING; for a set: settable in
 * the current phase), else 0 with a message; `type_name` is the FMI type name of the call */
int nb_check_refs(nb_instance *inst, const char *fn, const unsigned vr[], size_t nvr, const void *values, int type,
                  int set);

/* 1 when the instance's phase is one of `allowed` (a mask of 1 << enum nb_phase), else 0 with a
 * message saying what the call needs */
int nb_require_phase(nb_instance *inst, const char *fn, unsigned allowed, const char *need);

#define NB_P(x) (1u << (x))

extern const char *const nb_phase_name[];

#endif
