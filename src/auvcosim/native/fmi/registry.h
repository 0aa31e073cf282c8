/*
 * Live instances of a native FMU: the handle a host holds is not a pointer to memory but a slot
 * number and a generation, so a freed handle is recognised without relying on the allocator
 * (whatever it does with freed memory), a freed handle never aliases a later instance (its slot's
 * generation has moved on), and freeing twice is harmless. Adding and removing take a lock; a lookup
 * (every FMI call) does not (see registry.c).
 */
#ifndef NB_REGISTRY_H
#define NB_REGISTRY_H

#include "instance.h"

void *nb_registry_add(nb_instance *inst);        /* a new handle, or NULL (out of memory) */
nb_instance *nb_registry_get(const void *handle); /* the live instance, or NULL */
nb_instance *nb_registry_remove(const void *handle); /* the instance (now unreachable), or NULL */

#endif
