/* Checks shared by the C tests: CHECK(cond) and CHECK_STATUS(call, expected) print the place,
 * the failed condition and the library's last error message, and count the failures in
 * `failures` (a test's exit status). Include once per test program. */
#ifndef VQ_CHECK_H
#define VQ_CHECK_H

#include "voronoi_quality.h"

#include <stdio.h>

static int failures = 0;

#define CHECK(cond)                                                                    \
    do {                                                                               \
        if (!(cond)) {                                                                 \
            fprintf(stderr, "%s:%d: check failed: %s (last error: %s)\n", __FILE__,    \
                    __LINE__, #cond, vq_last_error_message());                         \
            failures++;                                                                \
        }                                                                              \
    } while (0)

#define CHECK_STATUS(call, expected)                                                   \
    do {                                                                               \
        vq_status st_ = (call);                                                        \
        if (st_ != (expected)) {                                                       \
            fprintf(stderr, "%s:%d: %s returned %s, expected %s (last error: %s)\n",   \
                    __FILE__, __LINE__, #call, vq_status_name(st_),                    \
                    vq_status_name(expected), vq_last_error_message());                \
            failures++;                                                                \
        }                                                                              \
    } while (0)

#endif
