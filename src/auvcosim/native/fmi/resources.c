/* Resource location check: see resources.h. */
#include "resources.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_table.h"

static int hexval(char ch)
{
    if (ch >= '0' && ch <= '9')
        return ch - '0';
    if (ch >= 'a' && ch <= 'f')
        return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F')
        return ch - 'A' + 10;
    return -1;
}

/* the folder as a plain path (malloc'd), or NULL with *why set: file URIs (file:///p,
 * file://localhost/p, file:/p; percent-decoded) and plain paths */
static char *folder_path(const char *loc, const char **why)
{
    char *out;
    if (!*loc) {
        *why = "it is empty";
        return NULL;
    }
    if (strncmp(loc, "file:", 5) == 0) {
        const char *p = loc + 5;
        if (strncmp(p, "//", 2) == 0) {
            p += 2;
            if (strncmp(p, "localhost/", 10) == 0)
                p += 9;
            else if (*p != '/') {
                *why = "a file URI with a host other than localhost is not a local folder";
                return NULL;
            }
        }
#ifdef _WIN32
        if (p[0] == '/' && p[1] && p[2] == ':') /* file:///C:/x -> C:/x */
            p++;
#endif
        out = (char *)malloc(strlen(p) + 1);
        if (!out) {
            *why = "out of memory";
            return NULL;
        }
        size_t j = 0;
        for (size_t i = 0; p[i]; i++) {
            if (p[i] == '%') {
                int hi = hexval(p[i + 1]), lo = hi < 0 ? -1 : hexval(p[i + 2]);
                if (hi < 0 || lo < 0 || (hi == 0 && lo == 0)) {
                    free(out);
                    *why = "it has a malformed percent escape";
                    return NULL;
                }
                out[j++] = (char)(hi * 16 + lo);
                i += 2;
            } else {
                out[j++] = p[i];
            }
        }
        out[j] = 0;
    } else {
        size_t k = 0;
        while (loc[k] && ((loc[k] >= 'a' && loc[k] <= 'z') || (loc[k] >= 'A' && loc[k] <= 'Z') ||
                          (k > 0 && ((loc[k] >= '0' && loc[k] <= '9') || loc[k] == '+' || loc[k] == '-' ||
                                     loc[k] == '.'))))
            k++;
#ifdef _WIN32
        int drive = (k == 1 && loc[1] == ':');
#else
        int drive = 0;
#endif
        if (k > 0 && loc[k] == ':' && !drive) {
            *why = "it is a URI of a scheme other than file";
            return NULL;
        }
        out = (char *)malloc(strlen(loc) + 1);
        if (!out) {
            *why = "out of memory";
            return NULL;
        }
        strcpy(out, loc);
    }
    size_t n = strlen(out);
    while (n > 1 && (out[n - 1] == '/' || out[n - 1] == '\\'))
        out[--n] = 0;
    if (n == 0) {
        free(out);
        *why = "it names no folder";
        return NULL;
    }
    return out;
}

int nb_check_resources(const char *location, char *why, size_t cap, char **folder_out)
{
    const char *reason = NULL;
    char *folder = folder_path(location, &reason);
    if (!folder) {
        snprintf(why, cap, "%s (expected a file URI such as file:///path/to/resources, or a path)", reason);
        return -1;
    }
    size_t n = strlen(folder) + strlen(NB_RESOURCE_FILE) + 2;
    char *path = (char *)malloc(n);
    if (!path) {
        free(folder);
        snprintf(why, cap, "out of memory");
        return -1;
    }
    snprintf(path, n, "%s/%s", folder, NB_RESOURCE_FILE);
    FILE *f = fopen(path, "rb");
    free(path);
    if (!f) {
        free(folder);
        snprintf(why, cap, "it has no readable %s (is it this FMU's resources folder?)", NB_RESOURCE_FILE);
        return -1;
    }
    char line[256];
    size_t got = fread(line, 1, sizeof line - 1, f);
    fclose(f);
    line[got] = 0;
    line[strcspn(line, "\r\n")] = 0;
    for (size_t i = 0; line[i]; i++)
        if ((unsigned char)line[i] < 0x20 || (unsigned char)line[i] >= 0x7f)
            line[i] = '?';
    if (strcmp(line, NB_RESOURCE_ID) != 0) {
        free(folder);
        snprintf(why, cap, "it is the resources folder of '%s', this FMU is '%s' (another FMU or another build: its %s "
                 "says so)", line, NB_RESOURCE_ID, NB_RESOURCE_FILE);
        return -1;
    }
    if (folder_out)
        *folder_out = folder;
    else
        free(folder);
    return 0;
}
