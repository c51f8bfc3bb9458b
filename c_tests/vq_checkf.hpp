// CHECK(cond, printf-format, ...) for the C++ comparison tests: prints the place and the
// formatted figures when `cond` fails and counts the failures in `g_failures` (the test's exit
// status). Include once per test program.
#ifndef VQ_CHECKF_HPP
#define VQ_CHECKF_HPP

#include <cstdio>

static int g_failures = 0;

#define CHECK(cond, ...)                                       \
    do {                                                       \
        if (!(cond)) {                                         \
            std::printf("  FAIL %s:%d: ", __FILE__, __LINE__); \
            std::printf(__VA_ARGS__);                          \
            std::printf("\n");                                 \
            g_failures++;                                      \
        }                                                      \
    } while (0)

#endif
