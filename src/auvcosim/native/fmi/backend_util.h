/*
 * Helpers of the backend_<model>.c files: the X-macro pattern that lists a model's variables once
 * (in value-reference order) and derives from that list the value-reference enum, the nb_var table
 * and the copying of parameter values into the model's parameter struct.
 *
 * A list is a macro taking three macros: IN(name), PAR(name, type) and OUT(name), with type REAL,
 * INTEGER or BOOLEAN; value references follow the order of the list.
 */
#ifndef NB_BACKEND_UTIL_H
#define NB_BACKEND_UTIL_H

#include <string.h>

#include "backend.h"

#define NB_T_REAL NB_REAL
#define NB_T_INTEGER NB_INTEGER
#define NB_T_BOOLEAN NB_BOOLEAN

#define NB_ENUM_IN(name) VR_##name,
#define NB_ENUM_PAR(name, type) VR_##name,
#define NB_ENUM_OUT(name) VR_##name,

#define NB_VAR_IN(name) {#name, NB_REAL, NB_INPUT},
#define NB_VAR_PAR(name, type) {#name, NB_T_##type, NB_PARAMETER},
#define NB_VAR_OUT(name) {#name, NB_REAL, NB_OUTPUT},

#define NB_NONE_IN(name)
#define NB_NONE_PAR(name, type)
#define NB_NONE_OUT(name)

/* p->name = the parameter's value: r[] for a Real, iv[] for an Integer or Boolean */
#define NB_GET_REAL(name) r[VR_##name]
#define NB_GET_INTEGER(name) iv[VR_##name]
#define NB_GET_BOOLEAN(name) (iv[VR_##name] != 0)
#define NB_COPY_PAR(name, type) p.name = NB_GET_##type(name);

#endif
