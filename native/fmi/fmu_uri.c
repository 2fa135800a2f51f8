/* Resource location URIs (RFC 8089 file URIs, as FMI 2.0 hosts write them) to file system paths. */
#include "fmu_framework.h"

#include <string.h>

static int hex_value(char c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    return -1;
}

static int is_drive(const char *p)
{
    return ((p[0] >= 'A' && p[0] <= 'Z') || (p[0] >= 'a' && p[0] <= 'z')) && p[1] == ':';
}

int fmu_uri_to_path(const char *uri, int windows, char *path, size_t size)
{
    const char *p;
    size_t n = 0;
    if (uri == NULL || path == NULL || size == 0) {
        return -1;
    }
    if (strncmp(uri, "file:", 5) != 0) {
        return -1;
    }
    p = uri + 5;
    if (strncmp(p, "//", 2) == 0) {
        const char *host = p + 2;
        const char *end = strchr(host, '/');
        if (end == NULL) {
            return -1;
        }
        if (end != host && !(end - host == 9 && strncmp(host, "localhost", 9) == 0)) {
            /* file://host/p: a path on another machine, reachable on Windows as //host/p;
             * elsewhere the host is dropped (a mounted share). */
            if (windows) {
                size_t length = (size_t)(end - host);
                if (length + 2 >= size) {
                    return -1;
                }
                path[n++] = '/';
                path[n++] = '/';
                memcpy(path + n, host, length);
                n += length;
            }
        }
        p = end;
    }
    if (*p != '/') {
        return -1;
    }
    if (windows && is_drive(p + 1)) {
        ++p;  /* file:///C:/p is C:/p */
    }
    while (*p != '\0' && *p != '?' && *p != '#') {
        char c = *p;
        if (c == '%') {
            const int high = hex_value(p[1]), low = high < 0 ? -1 : hex_value(p[2]);
            if (high < 0 || low < 0) {
                return -1;
            }
            c = (char)(high * 16 + low);
            if (c == '\0') {
                return -1;
            }
            p += 3;
        } else {
            ++p;
        }
        if (n + 1 >= size) {
            return -1;
        }
        path[n++] = c;
    }
    path[n] = '\0';
    return 0;
}
