/*
 * The resource location a host passes at instantiation, tied to this FMU: it must name a folder
 * (a file URI or a path) holding this FMU's identity file, RESOURCE_FILE, whose first line is the
 * FMU's state identity (NB_IDENTITY). Another FMU's resources folder, or another build's, is
 * refused with a message saying whose it is.
 */
#ifndef NB_RESOURCES_H
#define NB_RESOURCES_H

#include <stddef.h>

#define NB_RESOURCE_FILE "auvcosim-native.txt"

/* 0 when `location` is this FMU's resources folder, else -1 with the reason in why */
int nb_check_resources(const char *location, char *why, size_t cap);

#endif
