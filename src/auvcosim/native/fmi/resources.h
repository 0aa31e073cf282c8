/*
 * The resource location a host passes at instantiation, tied to this FMU: it must name a folder
 * (a file URI or a path) holding this FMU's identity file NB_RESOURCE_FILE (fmu_table.h), whose
 * first line is NB_RESOURCE_ID: for a native FMU auvcosim-native.txt with its state identity, for a
 * Python FMU pythonfmu's slavemodule.txt with the build's module name. Another FMU's resources
 * folder, or another build's, is refused with a message saying whose it is.
 */
#ifndef NB_RESOURCES_H
#define NB_RESOURCES_H

#include <stddef.h>

/* 0 when `location` is this FMU's resources folder, else -1 with the reason in why; with `folder`
 * not NULL, *folder is then the folder as a plain path (malloc'd, the caller frees it) */
int nb_check_resources(const char *location, char *why, size_t cap, char **folder);

#endif
